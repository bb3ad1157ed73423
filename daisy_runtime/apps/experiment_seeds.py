"""Which seeds serve development and which are reported, and the code a report was made from.

Development (any tuning, any trace) uses seeds 1-999. The reported tables use
REPORTING_SEEDS, the same for both controllers, and only through `--reporting`: a seed in
the reporting range asked for by hand is refused, so nothing is tuned on them by accident.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

DEVELOPMENT_SEEDS = range(1, 1000)
REPORTING_SEEDS = {"stairs": range(1000, 1020), "obstacles": range(2000, 2020)}


def seed_problem(experiment: str, seed_base: int, trials: int, reporting: bool) -> str | None:
    """What is wrong with running `trials` seeds from `seed_base` (None: nothing)."""
    seeds = range(seed_base, seed_base + trials)
    if reporting:
        wanted = REPORTING_SEEDS[experiment]
        if seeds != wanted:
            return (
                f"--reporting runs seeds {wanted.start}-{wanted.stop - 1} "
                f"(--trials {len(wanted)} from --seed-base {wanted.start}), not "
                f"{seeds.start}-{seeds.stop - 1}"
            )
        return None
    for name, kept in REPORTING_SEEDS.items():
        if set(seeds) & set(kept):
            return (
                f"seeds {kept.start}-{kept.stop - 1} are the {name} experiment's reporting "
                "seeds: run them with --reporting; develop on seeds 1-999"
            )
    return None


def code_version(where: Path | None = None) -> dict:
    """The commit the run's code is from, and whether the checkout had changes (a wheel
    install outside a checkout: None, None)."""
    where = where or Path(__file__).resolve().parent

    def git(*args: str) -> str | None:
        try:
            out = subprocess.run(
                ["git", *args], cwd=where, capture_output=True, text=True, timeout=10
            )
        except (OSError, subprocess.TimeoutExpired):
            return None
        return out.stdout.strip() if out.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    if commit is None:
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": bool(git("status", "--porcelain", "--untracked-files=no"))}
