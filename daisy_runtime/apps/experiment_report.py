"""The experiments' results: aggregates per controller, the report beside the paper's tables,
the plots."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from daisy_runtime.apps.experiment_paper import PAPER
from daisy_runtime.runtime.runtime import CONTROLLERS


def _mean_std(values: Iterable[float | None]) -> dict:
    v = [float(x) for x in values if x is not None]
    if not v:
        return {"mean": None, "std": None, "n": 0}
    return {
        "mean": float(np.mean(v)),
        "std": float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
        "n": len(v),
    }


def aggregate(trials: list[dict]) -> dict:
    """Per controller (and sweep value): the Table II / III figures over the trials."""
    groups: dict[str, list[dict]] = {}
    for t in trials:
        sweep = t["sweep"]
        key = (
            t["controller"]
            if sweep is None
            else f"{t['controller']} {sweep['key']}={sweep['value']}"
        )
        groups.setdefault(key, []).append(t)
    out = {}
    for key, group in groups.items():
        s = [t["summary"] for t in group]
        n = len(s)
        stage17 = [x["stage_times_s"].get("17deg") for x in s]
        stage26 = [
            x["stage_times_s"]["26deg"] - x["stage_times_s"]["17deg"]
            if "26deg" in x["stage_times_s"] and "17deg" in x["stage_times_s"]
            else None
            for x in s
        ]
        out[key] = {
            "trials": n,
            "controller": group[0]["controller"],
            "sweep": group[0]["sweep"],
            "time_to_goal_s": _mean_std(x["time_to_goal_s"] for x in s),
            "success_rate": sum(bool(x["success"]) for x in s) / n,
            "fell": sum(bool(x["fell"]) for x in s),
            "failed_footholds": _mean_std(x["failed_footholds"] for x in s),
            "failed_footholds_total": int(sum(x["failed_footholds"] for x in s)),
            "touchdowns": _mean_std(x["touchdowns"] for x in s),
            "control_hz": _mean_std(x["control_hz"] for x in s),
            "stage_17deg_s": _mean_std(stage17),
            "stage_17deg_success": sum(v is not None for v in stage17) / n,
            "stage_26deg_s": _mean_std(stage26),
            "stage_26deg_success": sum(v is not None for v in stage26) / n,
            "body_acc_mean_mps2": _mean_std(x["body_acc_mean_mps2"] for x in s),
            "body_acc_std_mps2": _mean_std(x["body_acc_std_mps2"] for x in s),
            "body_acc_peak_mps2": {
                "mean": float(np.mean([x["body_acc_peak_mps2"] for x in s])),
                "max": float(np.max([x["body_acc_peak_mps2"] for x in s])),
            },
            # the peak is one sample; the 99th percentile says whether the run as a whole is
            # rougher (not in the paper: ours, beside its figure)
            # from the simulator's ground truth (no sensor in the figure)
            "body_acc_true_mean_mps2": _mean_std(x.get("body_acc_true_mean_mps2") for x in s),
            "body_acc_true_peak_mps2": _mean_std(x.get("body_acc_true_peak_mps2") for x in s),
            "walked": sum(
                x.get("distance_m", 1.0) > 0.1 for x in s
            ),  # trials that stood and walked
            "body_acc_p99_mps2": _mean_std(
                float(np.percentile(t["trace"]["body_acc_mps2_50hz"] or [0.0], 99)) for t in group
            ),
            # the command gate cutting what the controller asked for (0 is a feasible gait)
            "step_limited": _mean_std(x["step_limited"] for x in s),
            "velocity_limited": _mean_std(x["velocity_limited"] for x in s),
            "failures": _failure_causes(s),
        }
    return out


def _failure_causes(summaries: list[dict]) -> dict[str, int]:
    """Why the unsuccessful trials ended, counted: the tilt watchdog stopped the walk, the
    body fell (touched the ground or tipped), or time ran out short of the goal."""
    out: dict[str, int] = {}
    for x in summaries:
        if x["success"]:
            continue
        tilt = any(e["watchdog"] == "tilt" and e["tripped"] for e in x.get("safety_events", []))
        cause = "fell" if x["fell"] else "tilt watchdog" if tilt else "out of time"
        out[cause] = out.get(cause, 0) + 1
    return dict(sorted(out.items()))


def verdict(experiment: str, aggregates: dict) -> list[str]:
    """The issue's claims, adaptive against open loop, each said true or not with its numbers
    (per sweep value when there is a sweep). Lower is better but for success rate."""
    claims = [
        ("failed footholds (mean)", lambda a: a["failed_footholds"]["mean"], False),
        ("success rate", lambda a: a["success_rate"], True),
        (
            "peak body acceleration (mean of the trials' peaks)",
            lambda a: a["body_acc_peak_mps2"]["mean"],
            False,
        ),
        (
            "time to goal (mean, trials that got there)",
            lambda a: a["time_to_goal_s"]["mean"],
            False,
        ),
    ]
    pairs: dict[str, dict] = {}
    for a in aggregates.values():
        sweep = "" if a["sweep"] is None else f" at {a['sweep']['key']}={a['sweep']['value']}"
        pairs.setdefault(sweep, {})[a["controller"]] = a
    lines = []
    for sweep, pair in pairs.items():
        if set(pair) != set(CONTROLLERS):
            continue
        for name, get, higher_better in claims:
            ours, theirs = get(pair["adaptive"]), get(pair["open-loop"])
            if ours is None or theirs is None:
                lines.append(f"- {name}{sweep}: not comparable (no trial reached the goal)")
                continue
            better = ours > theirs if higher_better else ours < theirs
            word = "better" if better else ("the same" if ours == theirs else "WORSE")
            lines.append(
                f"- {name}{sweep}: adaptive {ours:.3g} vs open loop {theirs:.3g}: adaptive {word}"
            )
    return lines


def _fmt(ms: dict, digits: int = 1) -> str:
    if ms.get("mean") is None:
        return "-"
    return f"{ms['mean']:.{digits}f} ({ms['std']:.{digits}f})"


def report(experiment: str, aggregates: dict, trials: int, seeds: str, elapsed_s: float) -> str:
    """report.md: our aggregates beside the paper's Table II or III, and the differences."""
    lines = [
        f"# daisy-experiment {experiment}",
        "",
        f"{trials} trials per controller, seeds {seeds}, stepped MuJoCo simulation "
        f"({elapsed_s:.0f} s wall in all). Mean (std) over trials; the paper's numbers "
        "are from its Section V (one robot, real terrain).",
        "",
    ]
    paper = PAPER[experiment]
    if experiment == "obstacles":
        lines += [
            "| controller | time to traverse (s) | failed footholds | success | control (Hz) "
            "| paper: time (s) | paper: failed | paper: Hz |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for key, a in aggregates.items():
            p = paper[a["controller"]]
            lines.append(
                f"| {key} | {_fmt(a['time_to_goal_s'])} | {_fmt(a['failed_footholds'])} "
                f"(total {a['failed_footholds_total']}) | {a['success_rate']:.0%} | "
                f"{_fmt(a['control_hz'], 0)} | {p['time_s']} | {p['failed_footholds']} "
                f"| {p['control_hz']} |"
            )
        lines += _common(experiment, aggregates)
        lines += [
            "- Times: our box field, gait frequency and stride are the scenario's "
            "(configs/obstacles.yaml), not the authors' exact course; compare the two "
            "controllers with each other, not with the paper's seconds.",
            "- Control frequency: the stepped simulator runs every 50 Hz tick by "
            "construction; the compute per tick is in daisy-bench (cpg_tick_us).",
            "- Failed footholds are counted from the simulator's ground truth (a touchdown on "
            "a part of the terrain the terrain marks dangerous), not by eye as in the paper.",
        ]
    else:
        lines += [
            "| controller | 17 deg (s) | 17 deg success | 26 deg (s) | 26 deg success | "
            "acc. mean (std) (m/s^2) | acc. peak (m/s^2) | failed footholds |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for key, a in aggregates.items():
            lines.append(
                f"| {key} | {_fmt(a['stage_17deg_s'])} | {a['stage_17deg_success']:.0%} | "
                f"{_fmt(a['stage_26deg_s'])} | {a['stage_26deg_success']:.0%} | "
                f"{_fmt(a['body_acc_mean_mps2'], 4)} | "
                f"{a['body_acc_peak_mps2']['mean']:.4f} (max "
                f"{a['body_acc_peak_mps2']['max']:.4f}) | {_fmt(a['failed_footholds'])} |"
            )
        for c in CONTROLLERS:
            p = paper[c]
            lines.append(
                f"| paper: {c} | {p['17deg_s'][0]} ({p['17deg_s'][1]}) | "
                f"{p['17deg_success']:.0%} | {p['26deg_s'][0]} ({p['26deg_s'][1]}) | "
                f"{p['26deg_success']:.0%} | {p['acc_mean'][0]} ({p['acc_mean'][1]}) | "
                f"{p['acc_peak']} | - |"
            )
        lines += _common(experiment, aggregates)
        lines += [
            "- Part times: our stairs follow the paper's description (5 steps, 14.5 and "
            "16 cm risers, 35-52 cm treads) but not its exact course, gait speed or "
            "start; a part's time is from walking start to the first riser of the 26 deg "
            "part, then from there to the top.",
            "- Body acceleration: the table's is the simulated IMU's, gravity removed, at "
            "50 Hz; the ground truth's (`body_acc_true_*` in results.json, what the claims "
            "are judged on) comes from `python -m daisy_runtime.apps.experiment_claims`.",
            "- A trial that does not reach a part's end counts as a failure of that part "
            "(and of every later one).",
        ]
        pair = {a["controller"]: a for a in aggregates.values() if a["sweep"] is None}
        if set(pair) == set(CONTROLLERS) and (
            pair["adaptive"]["success_rate"] < pair["open-loop"]["success_rate"]
        ):
            lines.append(
                "- Success rate: the paper has the adaptive controller at 100 % and the open "
                "loop at 60 % on the 26 deg part; here the adaptive one reaches the top less "
                "often (why each trial failed is counted above; the trial's body path and "
                "footholds are in the plots)."
            )
    return "\n".join(lines) + "\n"


def _common(experiment: str, aggregates: dict) -> list[str]:
    """The rows both reports share: the gate and roughness table, the verdict, and the
    differences that follow from them."""
    lines = [
        "",
        "Beside the paper's figures (ours only): the command gate's cuts per run (steps beyond "
        "max_target_rate_rad_s, velocities beyond the joint limit; 0 means the gait asked for "
        "nothing the actuators cannot do) and the 99th percentile of the 50 Hz body acceleration "
        "(the peak is a single sample).",
        "",
        "| controller | gate: steps cut | gate: velocities cut | acc. p99 (m/s^2) |",
        "|---|---|---|---|",
    ]
    for key, a in aggregates.items():
        lines.append(
            f"| {key} | {_fmt(a['step_limited'])} | {_fmt(a['velocity_limited'])} | "
            f"{_fmt(a['body_acc_p99_mps2'], 2)} |"
        )
    lines += ["", "Adaptive against open loop, the issue's claims (computed from the table):", ""]
    lines += verdict(experiment, aggregates)
    lines += ["", "Differences from the paper and why:", ""]
    lines.append(
        "- Trials: a seed draws where the robot is put down (the scenario's "
        "sim.start_jitter_m and start_jitter_yaw_deg), the sensors' noise and, with "
        "sim.physics realistic, the body's draws; the open loop reads no sensor but the IMU and "
        "its pose estimate, for its fixed pitch (controller.fixed_pitch_deg, when set). The "
        "paper's trials were 5 per controller on one robot; ours are many, on one model of it."
    )
    for key, a in aggregates.items():
        if a["failures"]:
            causes = ", ".join(f"{n} {cause}" for cause, n in a["failures"].items())
            lines.append(
                f"- {key}: {a['trials'] - round(a['success_rate'] * a['trials'])} "
                f"of {a['trials']} trials did not reach the goal: {causes}."
            )
    return lines


def plots(experiment: str, results: list[dict], out: Path) -> list[Path]:
    """Body paths with footholds (failed ones marked) and acceleration traces, per
    controller; PNG files in out. Needs matplotlib (the `plot` extra)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    fig, axes = plt.subplots(1, 2, figsize=(14, 5), sharey=True)
    for ax, controller in zip(axes, CONTROLLERS, strict=True):
        for t in (t for t in results if t["controller"] == controller):
            path = np.asarray(t["trace"]["body_path"]).reshape(-1, 3)
            ax.plot(path[:, 1], path[:, 2], lw=0.8, label=f"seed {t['seed']}")
            feet = [f for f in t["trace"]["footholds"]]
            xy = np.asarray([f["xy_m"] for f in feet]).reshape(-1, 2)
            bad = np.asarray([f["dangerous"] for f in feet], dtype=bool)
            ax.plot(xy[~bad, 0], xy[~bad, 1], ".", ms=2, color="0.6")
            ax.plot(xy[bad, 0], xy[bad, 1], "x", ms=6, color="red")
        ax.set_title(f"{experiment}, {controller}: body paths, footholds (x: failed)")
        ax.set_xlabel("x (m)")
        ax.set_aspect("equal", adjustable="datalim")
    axes[0].set_ylabel("y (m)")
    axes[0].legend(fontsize=6, loc="upper left")
    written.append(out / f"{experiment}_paths.png")
    fig.savefig(written[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    fig, axes = plt.subplots(2, 1, figsize=(12, 6), sharex=True, sharey=True)
    for ax, controller in zip(axes, CONTROLLERS, strict=True):
        for t in (t for t in results if t["controller"] == controller):
            acc = np.asarray(t["trace"]["body_acc_mps2_50hz"])
            ax.plot(np.arange(acc.size) / 50.0, acc, lw=0.5)
        ax.set_title(f"{controller}: body acceleration at 50 Hz (gravity removed)")
        ax.set_ylabel("m/s^2")
    axes[1].set_xlabel("time since walking began (s)")
    written.append(out / f"{experiment}_acceleration.png")
    fig.savefig(written[-1], dpi=110, bbox_inches="tight")
    plt.close(fig)
    return written
