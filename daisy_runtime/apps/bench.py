"""`daisy-bench`: every loop of the runtime measured, each figure printed beside its target.

    daisy-bench [--json PATH] [--quick]
    daisy-bench sim [--config FILE] [--duration S] [--repeat N] [--no-camera] [--json PATH]

The first form runs the suite of `daisy_runtime/apps/benchmarks.py` (the 50 Hz tick, the foothold
step, the field build against the paper's method, the map update, the stepped sim's speed, the
real-time scheduler's lateness, peak memory); `--quick` shortens the runs (for tests and a
first look), the figures to quote come from a full run.

`daisy-bench sim` runs a controller headless on the stepped clock, pinned to one CPU core, N times,
and prints the real-time factor (best and median) and where the wall time of one simulated
second goes: physics (MuJoCo stepping and the servo law), the depth camera's ray casting, the
50 Hz task and the rest (scheduler, supervisor, summary). Machines are shared and noisy: quote
figures from one run, and compare ratios measured together.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import statistics
import sys
import time
from pathlib import Path

from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.config import DEFAULT_CONFIG, SHIPPED_CONFIGS, ConfigError
from daisy_runtime.runtime.runtime import Runtime


class _Timed:
    """Wraps a callable and adds up its wall time."""

    def __init__(self, fn):
        self.fn = fn
        self.total_s = 0.0

    def __call__(self, *args):
        t0 = time.perf_counter()
        try:
            return self.fn(*args)
        finally:
            self.total_s += time.perf_counter() - t0


def bench_sim(
    config: Path, duration_s: float, camera: bool, seed: int = 0, controller: str = "open-loop"
) -> dict:
    """One stepped run of a controller; figures of where the time went."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from daisy_runtime.sim.launch import make_sim

    scenario = load_scenario(config)
    backend = make_sim(scenario, seed, depth_camera=camera)
    world = backend.world
    render = None
    if camera:
        render = _Timed(world._depth.render)
        world._depth.render = render
    runtime = Runtime(scenario, backend.drivers, backend.observer, controller, seed, progress=False)
    advance = _Timed(world.step_to)
    summary = runtime.run_stepped(duration_s, advance)
    sim_s, wall_s = summary["sim_time_s"], summary["wall_time_s"]
    camera_s = render.total_s if render else 0.0
    tasks_s = {s.name: s.exec_total_s for s in runtime.scheduler.stats()}
    per_sim_s = {
        "physics_ms": 1000 * (advance.total_s - camera_s) / sim_s,
        "depth_camera_ms": 1000 * camera_s / sim_s,
        "cpg_task_ms": 1000 * tasks_s["cpg"] / sim_s,
        "foothold_task_ms": 1000 * tasks_s["foothold"] / sim_s,
        "map_task_ms": 1000 * tasks_s["map"] / sim_s,
        "other_tasks_ms": 1000 * (tasks_s["supervisor"] + tasks_s["progress"]) / sim_s,
        "other_ms": 1000 * (wall_s - advance.total_s - sum(tasks_s.values())) / sim_s,
    }
    loops = {s.name: s for s in runtime.scheduler.stats()}
    return {
        "sim_time_s": sim_s,
        "wall_time_s": wall_s,
        "real_time_factor": sim_s / wall_s,
        "per_simulated_second": per_sim_s,
        "fell": summary["fell"],
        "distance_m": summary["distance_m"],
        "exec_p99_ms": {name: st.exec_p99_ms for name, st in loops.items()},
        "exec_max_ms": {name: st.exec_max_ms for name, st in loops.items()},
    }


def pin_to_one_core() -> str:
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        return f"pinned to CPU {cpu}"
    return "not pinned (no sched_setaffinity here)"


STAIRS = SHIPPED_CONFIGS / "stairs.yaml"
FIFO_PRIORITY = 80


def suite(quick: bool, progress=print) -> dict:
    """Every figure of daisy-bench; `progress(text)` hears what runs."""
    from daisy_runtime.apps import benchmarks as b

    machine = {"cpus": os.cpu_count(), "python": sys.version.split()[0]}
    out: dict = {"quick": quick, "machine": machine}
    steps = [
        (
            "the 50 Hz tick, the foothold step, the stepped sim (stairs, adaptive, camera on)",
            lambda: b.bench_loops(STAIRS, 20.0 if quick else 60.0),
        ),
        (
            "the potential field against the paper's method",
            lambda: b.bench_field(200 if quick else 2000, 5 if quick else 30),
        ),
        (
            "the map update (one full-resolution frame)",
            lambda: b.bench_map_update(STAIRS, 20 if quick else 200),
        ),
        (
            "the real-time scheduler (stairs, adaptive, camera on)",
            lambda: b.bench_scheduler(STAIRS, 10.0 if quick else 60.0, FIFO_PRIORITY),
        ),
        (
            "telemetry: a logged stepped run (stairs, adaptive)",
            lambda: b.bench_telemetry(STAIRS, 20.0 if quick else 60.0),
        ),
        ("peak memory of a headless sim run", lambda: b.bench_rss(STAIRS, 20.0 if quick else 60.0)),
    ]
    for what, run in steps:
        progress(f"  ... {what}")
        out.update(run())
    return out


def print_table(figures: dict, out=None) -> None:
    from daisy_runtime.apps.benchmarks import TARGETS, verdict

    out = sys.stdout if out is None else out
    print(f"{'figure':24s} {'p50':>10s} {'p99':>10s} {'max':>10s}   target", file=out)
    for key in TARGETS:
        f = figures[key]
        value, target, met = verdict(key, figures)
        stat, _, kind = TARGETS[key]
        cols = [f.get(k) for k in ("p50", "p99", "max")] if "p99" in f else [None, None, None]
        if "p99" not in f:
            cols[1] = value
        text = " ".join(f"{c:10.3f}" if isinstance(c, float) else f"{'':10s}" for c in cols)
        bound = f"{stat} {'<=' if kind == 'max' else '>='} {target:g}"
        if key == "scheduler_lateness_ms":
            bound += ", max <= 2, no missed tick"
        flag = "met" if met else "NOT MET"
        print(f"{key:24s} {text}   {bound}: {flag}", file=out)
    tick, in_run = figures["cpg_tick_us"], figures["cpg_tick_in_run_us"]
    paced = figures["cpg_tick_paced_us"]
    print(
        f"  cpg_tick_us: {tick['passes']} replays of the run's {tick['ticks_per_pass']} ticks, "
        f"each sending the run's very commands; in the run itself, between physics steps "
        f"(cpg_tick_in_run_us): p50 {in_run['p50']:.1f}, p99 {in_run['p99']:.1f} us; each "
        f"after a 20 ms sleep (cpg_tick_paced_us): p50 {paced['p50']:.1f}, p99 "
        f"{paced['p99']:.1f} us",
        file=out,
    )
    ref = figures["field_build_reference_ms"]
    sched = figures["scheduler_lateness_ms"]
    hand = figures["handover_us"]
    print(
        f"  field_build_reference_ms p50 {ref['p50']:.2f}, p99 {ref['p99']:.2f} (the paper's "
        f"method); map update of {figures['map_update_ms']['points']} points "
        f"({figures['map_update_ms']['image']})",
        file=out,
    )
    tel, log = figures["telemetry_tick_us"], figures["telemetry_log"]
    print(
        f"  telemetry_tick_us (the 50 Hz task's cost of logging): p50 {tel['p50']:.1f}, p99 "
        f"{tel['p99']:.1f} us; {log['written']} records written, {log['dropped']} dropped, "
        f"{log['mb_per_min']:.1f} MB per simulated minute, the logged run at "
        f"{log['real_time_factor']:.1f}x real time",
        file=out,
    )
    print(
        f"  scheduler: {sched['ticks']} ticks in {sched['duration_s']:.1f} s, missed "
        f"{sched['missed_ticks']}, overruns {sched['overruns']}, max {sched['max']:.3f} ms "
        f"(target <= 2), SCHED_FIFO {'used' if sched['sched_fifo'] else 'not used'} "
        f"{sched['sched_fifo_status']}; hand-over to the 50 Hz task p99 {hand['p99']:.1f} us, "
        f"max {hand['max']:.1f} us",
        file=out,
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] != "sim":
        return main_suite(argv)
    return main_sim(argv)


def main_suite(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="daisy-bench", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--json", type=Path, default=None, metavar="PATH", help="write every figure as JSON"
    )
    parser.add_argument("--quick", action="store_true", help="short runs (a first look, tests)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    print(f"daisy-bench{' --quick' if args.quick else ''}: {os.cpu_count()} CPUs", flush=True)
    figures = suite(args.quick, progress=lambda text: print(text, flush=True))
    print_table(figures)
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    return 0


def main_sim(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="daisy-bench", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="what", required=True)
    sim = sub.add_parser("sim", help="real-time factor of the stepped simulation")
    sim.add_argument("--config", type=Path, default=DEFAULT_CONFIG, metavar="FILE")
    sim.add_argument("--duration", type=float, default=30.0, metavar="S")
    sim.add_argument("--repeat", type=int, default=3, metavar="N")
    sim.add_argument("--no-camera", action="store_true", help="without the depth camera")
    sim.add_argument("--controller", choices=("open-loop", "adaptive"), default="open-loop")
    sim.add_argument("--json", type=Path, default=None, metavar="PATH")
    args = parser.parse_args(argv)
    if args.duration <= 0 or args.repeat < 1:
        parser.error("--duration must be positive and --repeat at least 1")
    try:
        load_scenario(args.config)
    except ConfigError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return 2
    logging.basicConfig(level=logging.ERROR)  # the runs' start-up warnings are not the point
    pinned = pin_to_one_core()
    runs = [
        bench_sim(args.config, args.duration, not args.no_camera, controller=args.controller)
        for _ in range(args.repeat)
    ]
    rtf = [r["real_time_factor"] for r in runs]
    best = max(runs, key=lambda r: r["real_time_factor"])
    print(
        f"daisy-bench sim: {args.config.name}, {args.controller}, depth camera "
        f"{'off' if args.no_camera else 'on'}, {pinned}, {args.repeat} runs of "
        f"{best['sim_time_s']:.1f} s simulated"
    )
    print(
        f"  real-time factor: best {max(rtf):.1f}x, median {statistics.median(rtf):.1f}x, "
        f"worst {min(rtf):.1f}x"
    )
    print("  wall time per simulated second (best run):")
    for key, ms in best["per_simulated_second"].items():
        print(f"    {key.removesuffix('_ms'):14s} {ms:6.1f} ms")
    print("  task execution time p99 / max (best run):")
    for name, p99 in best["exec_p99_ms"].items():
        print(f"    {name:14s} {p99:6.2f} / {best['exec_max_ms'][name]:6.2f} ms")
    if args.json is not None:
        args.json.write_text(json.dumps({"runs": runs, "pinned": pinned}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
