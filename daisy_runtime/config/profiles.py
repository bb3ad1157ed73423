"""`controller.profile`: `default` keeps every mechanism beyond the paper that the code has;
`paper` turns each of them off, the paper's form (PAPER_FORM: mechanism -> the keys it sets).
The ablation (`daisy-experiment --ablate`) turns them off one at a time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

PAPER_FORM: dict[str, tuple[tuple[str, str, Any], ...]] = {
    "comoving parameters": (("cpg", "comoving_parameters", False),),
    "level-stance offset": (("cpg", "level_stance", False),),
    "descent clearance": (("controller", "descent_clearance_m", 0.0),),
    "escape search": (("controller", "safe_clearance_m", 0.0),),
    "blended resets": (("controller", "blended_resets", False),),
    "support veto": (("controller", "support_veto", False),),
    "normalised Eq. 3 phase": (("cpg", "normalised_phase", False),),
}


def apply_profile(path: Path, data: dict) -> list[str]:
    """With `controller.profile: paper`, the paper's form of every mechanism written into the
    scenario's data (before validation); a file that also sets one of those keys otherwise is a
    problem naming both, never silently overridden."""
    controller = data.get("controller")
    if not isinstance(controller, dict) or controller.get("profile") != "paper":
        return []
    problems = []
    for section, key, value in (o for row in PAPER_FORM.values() for o in row):
        part = data.setdefault(section, {})
        if not isinstance(part, dict):
            continue  # the schema reports a section that is not a mapping
        if key in part and part[key] != value:
            problems.append(
                f"{path}: {section}.{key}: controller.profile: paper sets it to {value!r}, "
                f"the file to {part[key]!r} (remove one)"
            )
        part[key] = value
    return problems
