"""`daisy-experiment ... --ablate`: the adaptive controller with each mechanism beyond the
paper turned off in turn, and with all of them off (`paper`), beside the full controller and
the open loop. Each row is a set of config overrides, so a row is also a scenario a user can
write. Mechanisms beyond the paper that have no switch yet are named in `NO_SWITCH`."""

from __future__ import annotations

import math

from daisy_runtime.config.profiles import PAPER_FORM

# row -> the overrides that turn the mechanism off (the paper's form, config/profiles.py)
ABLATIONS: dict[str, tuple[tuple[str, object], ...]] = {
    f"{name} off": tuple((f"{section}.{key}", value) for section, key, value in keys)
    for name, keys in PAPER_FORM.items()
}
ABLATIONS["paper"] = tuple(o for row in list(ABLATIONS.values()) for o in row)
NO_SWITCH: tuple[str, ...] = ()  # every mechanism beyond the paper has its switch
KEY = "ablate"  # the sweep key a row's trials carry


def row_overrides(name: str) -> tuple[tuple[str, object], ...]:
    return ABLATIONS[name]


def _fmt(stat: dict | None, digits: int = 1) -> str:
    if not stat or stat.get("mean") is None or not math.isfinite(stat["mean"]):
        return "-"
    return f"{stat['mean']:.{digits}f} ({stat.get('std', 0.0):.{digits}f})"


def ablation_table(aggregates: dict, paper: dict) -> list[str]:
    """report.md's ablation table: one row per run set, the paper's figures last."""
    unswitched = (
        f" Mechanisms with no switch yet, so not ablated: {', '.join(NO_SWITCH)}."
        if NO_SWITCH
        else ""
    )
    lines = [
        "## Ablation",
        "",
        "Each adaptive row turns one mechanism beyond the paper off (`paper`: all of them). "
        f"Acceleration from the simulator's ground truth (`body_acc_true_*`).{unswitched}",
        "",
        "| row | success | failed footholds | time to goal (s) | acc. mean (m/s^2) | "
        "acc. peak, mean of trials (m/s^2) | note |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, a in aggregates.items():
        sweep = a["sweep"]
        label = name if sweep is None else f"adaptive, {sweep['value']}"
        walked = a.get("walked", a["trials"])
        note = "" if walked == a["trials"] else f"{a['trials'] - walked} trials did not walk"
        lines.append(
            f"| {label} | {a['success_rate']:.0%} | {_fmt(a['failed_footholds'])} | "
            f"{_fmt(a['time_to_goal_s'])} | {_fmt(a.get('body_acc_true_mean_mps2'), 3)} | "
            f"{_fmt(a.get('body_acc_true_peak_mps2'), 2)} | {note} |"
        )
    for controller, figures in paper.items():
        if isinstance(figures, dict):
            cells = ", ".join(f"{k} {v}" for k, v in figures.items())
            lines.append(f"| paper: {controller} | | | | | | {cells} |")
    return lines + [""]
