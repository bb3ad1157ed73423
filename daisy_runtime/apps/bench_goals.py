"""`daisy-bench`'s goals: which figures are judged, against what, and the verdicts.

A judged figure is a ratio to a bare baseline measured in the same run, or a quantity of the
machine that is its own baseline (seconds to a first walking tick, a share of a core, memory);
every other figure stays in the JSON as information. Each judged key's dict gets `goal` (as
text: "<= 3") and `verdict` ("met" / "not met") beside its `value`; a key with parts
(`scheduler_lateness_ratio`: `p99`, `p99_9`) gets them on each part.
"""

from __future__ import annotations

# key (or "key.part") -> (comparison, goal, what bounds it)
GOALS: dict[str, tuple[str, float, str]] = {
    "scheduler_lateness_ratio.p99": (
        "<=",
        1.5,
        "the 50 Hz task's lateness p99 against a bare loop's",
    ),
    "scheduler_lateness_ratio.p99_9": ("<=", 1.5, "the same at p99.9"),
    "sim_overhead_ratio": ("<=", 3.0, "bare mj_step's real-time factor over the stepped run's"),
    "sim_real_time_factor": (">=", 20.0, "the stepped run itself, so a slow baseline cannot pass"),
    "cpg_tick_overhead_ratio": ("<=", 3.0, "the 50 Hz tick against its compiled calls alone"),
    "field_build_speedup": (">=", 100.0, "the field build against the paper's method"),
    "cold_start_s": (
        "<=",
        10.0,
        "daisy-run --sim with an empty kernel cache to its first walking tick",
    ),
    "command_stream_jitter_ratio": (
        "<=",
        1.5,
        "the 200 Hz stream's jitter p99 against its feedback messages'",
    ),
    "cpu_core_fraction": ("<=", 0.5, "the runtime's CPU time over wall time in a rehearsal"),
    "rss_mb": ("<=", 250.0, "peak memory of a headless daisy-run --sim"),
    "rss_growth_mb_per_h": ("<=", 5.0, "its memory's growth per simulated hour, 30 min stepped"),
}


def _part(figures: dict, key: str) -> dict | None:
    top, _, part = key.partition(".")
    got = figures.get(top)
    if got is None:
        return None
    return got.get(part) if part else got


def judge(figures: dict) -> list[tuple[str, float | None, str, str]]:
    """Writes `goal` and `verdict` into each judged figure present; returns (key, value,
    goal text, verdict) for every goal, "not measured" where the figure is missing."""
    rows = []
    for key, (cmp, goal, _) in GOALS.items():
        text = f"{cmp} {goal:g}"
        entry = _part(figures, key)
        if entry is None or entry.get("value") is None:
            rows.append((key, None, text, "not measured"))
            continue
        value = float(entry["value"])
        met = value <= goal if cmp == "<=" else value >= goal
        entry["goal"], entry["verdict"] = text, "met" if met else "not met"
        rows.append((key, value, text, entry["verdict"]))
    return rows


def all_met(rows) -> bool:
    return all(verdict == "met" for *_, verdict in rows)


def markdown_table(rows, quick: bool) -> str:
    """The judged figures as a Markdown table (README's Performance section)."""
    lines = [
        f"| figure{' (--quick)' if quick else ''} | value | goal | verdict | what it compares |",
        "|---|---|---|---|---|",
    ]
    for key, value, goal, verdict in rows:
        shown = "-" if value is None else f"{value:.3g}"
        lines.append(f"| `{key}` | {shown} | {goal} | {verdict} | {GOALS[key][2]} |")
    return "\n".join(lines) + "\n"
