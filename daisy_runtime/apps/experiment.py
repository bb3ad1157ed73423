"""`daisy-experiment`: the paper's Tables II and III and Fig. 3, regenerated in simulation.

    daisy-experiment {obstacles,stairs,limit-cycle} [--trials N] [--seed-base S] [--out DIR]
                     [--workers K] [--ray [ADDRESS]] [--sweep KEY=V1,V2,...] [--duration S]

`obstacles` (Table II) and `stairs` (Table III) run N seeds (seed-base .. seed-base + N - 1) of
the open-loop and the adaptive controller on the stepped simulator, each trial a fresh process
task (a local process pool of K workers, or Ray), and write to DIR:

- `results.json`: every trial's summary and trace, and the aggregates per controller (and per
  sweep value). Wall times live under each trial's `timing` only: the rest is a function of the
  seeds and the code (tested).
- `report.md`: the tables beside the paper's numbers, and where ours differ, why.
- PNG plots: body paths over the terrain with the footholds (failed ones marked), the body
  acceleration traces, and for `limit-cycle` Fig. 3.

Ray is an optional extra (`pip install -e '.[ray]'`); without `--ray` nothing imports it.
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import os
import sys
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from daisy_runtime.apps.cli import DEFAULT_CONFIG
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.config import ConfigError, Scenario

CONTROLLERS = ("open-loop", "adaptive")
CONFIGS = {"obstacles": "obstacles.yaml", "stairs": "stairs.yaml"}
DURATION_S = {"obstacles": 150.0, "stairs": 150.0}
EXIT_OK, EXIT_USAGE = 0, 2
TIMING_KEYS = ("wall_time_s", "real_time_factor", "loops")  # machine-bound: not reproducible

# The paper's numbers (Section V, Tables II and III; ../shared/robot/daisy-facts.md).
PAPER = {
    "obstacles": {
        "open-loop": {"time_s": 83.2, "failed_footholds": 10, "control_hz": 50},
        "adaptive": {"time_s": 86.6, "failed_footholds": 0, "control_hz": 50},
    },
    "stairs": {
        "open-loop": {
            "17deg_s": (151.2, 4.58),
            "17deg_success": 1.0,
            "26deg_s": (140.3, 30.62),
            "26deg_success": 0.6,
            "acc_mean": (0.0698, 0.0181),
            "acc_peak": 1.0632,
        },
        "adaptive": {
            "17deg_s": (117.4, 8.89),
            "17deg_success": 1.0,
            "26deg_s": (109.2, 16.87),
            "26deg_success": 1.0,
            "acc_mean": (0.0611, 0.0132),
            "acc_peak": 0.6803,
        },
    },
}


# --- config overrides (--sweep) ------------------------------------------------------------------


def parse_sweep(text: str) -> tuple[str, list]:
    """'controller.zeta_m4=1e-4,2e-4' -> ('controller.zeta_m4', [1e-4, 2e-4]) (YAML scalars)."""
    import yaml

    key, sep, values = text.partition("=")
    if not sep or not key or not values:
        raise ValueError(
            f"--sweep {text!r}: expected KEY=V1,V2,... (e.g. controller.zeta_m4=1e-4,2e-4)"
        )

    def scalar(v: str):
        value = yaml.safe_load(v)
        if isinstance(value, str):  # YAML 1.1 reads 1e-4 (no dot) as a string
            try:
                return float(value)
            except ValueError:
                return value
        return value

    return key.strip(), [scalar(v) for v in values.split(",")]


def with_override(scenario: Scenario, key: str, value) -> Scenario:
    """The scenario with the dotted `key` set to `value`, validated again; ValueError naming
    the key when it does not exist or the value is refused."""
    data = scenario.model_dump()
    node = data
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            where = ".".join(parts[:i]) or "the scenario"
            near = difflib.get_close_matches(part, list(node) if isinstance(node, dict) else [])
            hint = f" (did you mean {'.'.join([*parts[:i], near[0]])}?)" if near else ""
            raise ValueError(f"--sweep {key}: no key {part!r} in {where}{hint}")
        if i < len(parts) - 1:
            node = node[part]
    node[parts[-1]] = value
    try:
        return type(scenario).model_validate(data)
    except Exception as exc:  # pydantic's ValidationError: say which key and value
        raise ValueError(f"--sweep {key}={value!r}: {exc}") from None


# --- one trial (in a worker process) -------------------------------------------------------------


def run_trial(task: dict) -> dict:
    """One stepped run; `task` = experiment, config, controller, seed, duration_s, sweep (key,
    value or None). Returns the run's summary with `trace` (body path at 10 Hz, footholds, body
    acceleration at 50 Hz) and `timing` (wall-clock figures)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import logging

    # a trial's warnings and watchdog trips are results: its summary counts and lists them
    logging.getLogger("daisy_runtime").setLevel(logging.CRITICAL)
    from daisy_runtime.runtime.runtime import Runtime, after_task
    from daisy_runtime.sim.launch import make_sim

    scenario = load_scenario(task["config"])
    if task["sweep"] is not None:
        scenario = with_override(scenario, *task["sweep"])
    backend = make_sim(scenario, task["seed"])
    path: list[tuple[float, float, float]] = []
    holder: list = []

    def sample(t_s):
        pos, _ = backend.observer.body_pose()
        path.append((round(t_s, 3), round(float(pos[0]), 4), round(float(pos[1]), 4)))

    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        task["controller"],
        task["seed"],
        progress=False,
        wrap_task=after_task("supervisor", sample),
    )
    holder.append(runtime)
    summary = runtime.run_stepped(task["duration_s"], backend.world.step_to)
    footholds = [
        {
            "t_s": round(td.time_s, 3),
            "leg": td.leg + 1,
            "xy_m": [round(float(td.position_m[0]), 4), round(float(td.position_m[1]), 4)],
            "dangerous": bool(td.dangerous),
        }
        for td in backend.world.touchdowns
    ]
    acc = [round(float(a), 5) for a in runtime.summary.acc_samples]
    # the 50 Hz task's achieved rate: ticks per simulated second (stepped: by construction)
    summary["control_hz"] = summary["loops"]["cpg"]["ticks"] / summary["sim_time_s"]
    timing = {k: summary.pop(k) for k in TIMING_KEYS if k in summary}
    return {
        **{k: task[k] for k in ("experiment", "controller", "seed")},
        "sweep": None
        if task["sweep"] is None
        else {"key": task["sweep"][0], "value": task["sweep"][1]},
        "summary": summary,
        "trace": {"body_path": path, "footholds": footholds, "body_acc_mps2_50hz": acc},
        "timing": timing,
    }


# --- running many ---------------------------------------------------------------------------------


def _progress(done: int, total: int, started: float, out=sys.stderr) -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    elapsed = time.perf_counter() - started
    eta = elapsed / done * (total - done) if done else float("nan")
    print(
        f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials, "
        f"{elapsed:.0f} s, eta {eta:.0f} s",
        end="" if done < total else "\n",
        file=out,
        flush=True,
    )


def run_local(tasks: list[dict], workers: int, progress: Callable = _progress) -> list[dict]:
    """Every task on a pool of `workers` processes (spawned: no forked MuJoCo or numba state);
    results in task order."""
    results: list[dict | None] = [None] * len(tasks)
    started = time.perf_counter()
    progress(0, len(tasks), started)
    if workers <= 1:
        for i, task in enumerate(tasks):
            results[i] = run_trial(task)
            progress(i + 1, len(tasks), started)
        return results  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_trial, t): i for i, t in enumerate(tasks)}
        for n, fut in enumerate(as_completed(futures), start=1):
            results[futures[fut]] = fut.result()
            progress(n, len(tasks), started)
    return results  # type: ignore[return-value]


def run_ray(tasks: list[dict], address: str | None, progress: Callable = _progress) -> list[dict]:
    """Every task as a Ray task: a local instance (address None) or the cluster at `address`."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install -e '.[ray]'") from None
    ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    try:
        remote = ray.remote(run_trial)
        refs = [remote.remote(t) for t in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[dict | None] = [None] * len(tasks)
        started, pending = time.perf_counter(), list(refs)
        progress(0, len(tasks), started)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            results[index[ready[0]]] = ray.get(ready[0])
            progress(len(tasks) - len(pending), len(tasks), started)
    finally:
        ray.shutdown()  # disconnects; a local instance started here stops with it
    return results  # type: ignore[return-value]


# --- aggregation ---------------------------------------------------------------------------------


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
        ("peak body acceleration (mean of the trials' peaks)",
         lambda a: a["body_acc_peak_mps2"]["mean"], False),
        ("time to goal (mean, trials that got there)", lambda a: a["time_to_goal_s"]["mean"],
         False),
    ]  # fmt: skip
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
            "- Body acceleration: the simulated IMU's body acceleration with gravity "
            "removed, at 50 Hz, includes impacts that MuJoCo's rigid contacts make "
            "sharper than the real robot's; compare controllers, not absolute values.",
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
        "sim.start_jitter_m and start_jitter_yaw_deg) and the sensors' noise; the open loop "
        "ignores the sensors, so its spread comes from the start alone. The paper's trials "
        "were 5 per controller on one robot; ours are many, on one model of it."
    )
    for key, a in aggregates.items():
        if a["failures"]:
            causes = ", ".join(f"{n} {cause}" for cause, n in a["failures"].items())
            lines.append(f"- {key}: {a['trials'] - round(a['success_rate'] * a['trials'])} "
                         f"of {a['trials']} trials did not reach the goal: {causes}.")  # fmt: skip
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


# --- the command ---------------------------------------------------------------------------------


def tasks_for(
    experiment: str,
    config: Path,
    trials: int,
    seed_base: int,
    duration_s: float,
    sweep: tuple[str, list] | None,
) -> list[dict]:
    values = [None] if sweep is None else [(sweep[0], v) for v in sweep[1]]
    return [
        {
            "experiment": experiment,
            "config": str(config),
            "controller": c,
            "seed": seed,
            "duration_s": duration_s,
            "sweep": v,
        }
        for v in values
        for c in CONTROLLERS
        for seed in range(seed_base, seed_base + trials)
    ]


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="daisy-experiment", description=__doc__.splitlines()[0])
    p.add_argument("experiment", choices=("obstacles", "stairs", "limit-cycle"))
    p.add_argument("--trials", type=int, default=5, metavar="N", help="seeds per controller")
    p.add_argument("--seed-base", type=int, default=1, metavar="S", help="first seed")
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: experiments/<experiment>)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        metavar="K",
        help="local worker processes",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run the trials on Ray: a local instance, or join the cluster at ADDRESS",
    )
    p.add_argument(
        "--sweep",
        default=None,
        metavar="KEY=V1,V2,...",
        help="repeat over config values, e.g. controller.zeta_m4=1e-4,2e-4",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated seconds per trial (default 150)",
    )
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="scenario file (default: configs/obstacles.yaml or stairs.yaml)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    ap = parser()
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    out = args.out or Path("experiments") / args.experiment
    if args.trials < 1 or args.workers < 1:
        ap.error("--trials and --workers must be at least 1")
    if args.experiment == "limit-cycle":
        return _limit_cycle(out)
    config = args.config or DEFAULT_CONFIG.parent / CONFIGS[args.experiment]
    try:
        scenario = load_scenario(config)
        sweep = None if args.sweep is None else parse_sweep(args.sweep)
        if sweep is not None:
            for value in sweep[1]:
                with_override(scenario, sweep[0], value)  # every value checked before any run
    except ConfigError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        print(f"daisy-experiment: {exc}", file=sys.stderr)
        return EXIT_USAGE
    duration = args.duration or DURATION_S[args.experiment]
    tasks = tasks_for(args.experiment, config, args.trials, args.seed_base, duration, sweep)
    started = time.perf_counter()
    try:
        if args.ray is not None:
            results = run_ray(tasks, args.ray or None)
        else:
            results = run_local(tasks, min(args.workers, len(tasks)))
    except RuntimeError as exc:
        print(f"daisy-experiment: {exc}", file=sys.stderr)
        return EXIT_USAGE
    elapsed = time.perf_counter() - started
    out.mkdir(parents=True, exist_ok=True)
    aggregates = aggregate(results)
    seeds = f"{args.seed_base}-{args.seed_base + args.trials - 1}"
    doc = {
        "experiment": args.experiment,
        "config": str(config),
        "trials": args.trials,
        "seeds": seeds,
        "duration_s": duration,
        "sweep": None if sweep is None else {"key": sweep[0], "values": sweep[1]},
        "aggregates": aggregates,
        "paper": PAPER[args.experiment],
        "results": results,
    }
    (out / "results.json").write_text(json.dumps(doc, indent=1) + "\n")
    (out / "report.md").write_text(report(args.experiment, aggregates, args.trials, seeds, elapsed))
    written = [out / "results.json", out / "report.md"]
    try:
        written += plots(args.experiment, results, out)
    except ImportError:
        print(
            "daisy-experiment: no plots (needs matplotlib: pip install -e '.[plot]')",
            file=sys.stderr,
        )
    print(
        f"daisy-experiment {args.experiment}: {len(results)} trials in {elapsed:.0f} s; wrote "
        + ", ".join(str(p) for p in written)
    )
    for key, a in aggregates.items():
        print(
            f"  {key}: success {a['success_rate']:.0%}, failed footholds "
            f"{_fmt(a['failed_footholds'])}, time to goal {_fmt(a['time_to_goal_s'])} s, "
            f"peak acc. {a['body_acc_peak_mps2']['mean']:.3f} m/s^2"
        )
    return EXIT_OK


def _limit_cycle(out: Path) -> int:
    from daisy_runtime.core.limit_cycle import plot, simulate

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print(
            "daisy-experiment limit-cycle: needs matplotlib: pip install -e '.[plot]'",
            file=sys.stderr,
        )
        return EXIT_USAGE
    out.mkdir(parents=True, exist_ok=True)
    res = simulate(20.0, 4 * math.pi)
    plot(res, out / "limit_cycle.png", plt)
    doc = {
        "experiment": "limit-cycle",
        "settle_s": res["settle_s"],
        "before": res["before"].round(5).tolist(),
        "after": res["after"].round(5).tolist(),
    }
    (out / "results.json").write_text(json.dumps(doc) + "\n")
    (out / "report.md").write_text(
        "# daisy-experiment limit-cycle (Fig. 3)\n\nOne oscillator switched at t1 = 20 s from "
        "a=2, b=6, c_x=0 to a=1.5, b=6, c_x=2 (oscillator units, Table I gains): the state "
        f"reaches the new cycle (|H - 1| < 0.05 for good) {res['settle_s']:.2f} s after the "
        "switch. The paper's Fig. 3 shows the same switch converging within about one period "
        f"({2 * math.pi:.2f} s). Plot: limit_cycle.png\n"
    )
    print(
        f"daisy-experiment limit-cycle: settles {res['settle_s']:.2f} s after the switch; "
        f"wrote {out}/limit_cycle.png, report.md, results.json"
    )
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
