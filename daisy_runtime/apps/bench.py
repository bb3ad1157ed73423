"""`daisy-bench`: the runtime's costs, each judged as a ratio to a bare baseline measured in the
same run, or as a quantity of the machine itself (`bench_goals.GOALS`).

    daisy-bench [--json PATH] [--markdown PATH] [--quick] [--strict]
    daisy-bench sim [--config FILE] [--duration S] [--repeat N] [--no-camera] [--json PATH]
    daisy-bench scaling [--json PATH] [--plot PATH.png] [--quick]   (bench_scaling.py)

The first form runs `benchmarks.py` (the 50 Hz tick against its compiled calls, the foothold
step, the stepped sim against bare `mj_step`, the field build against the paper's method, the
map update) and `bench_realtime.py` (the real-time scheduler against its bare loop, the
runtime's share of a core in a rehearsal, peak memory, the cold start); it prints each goal's
figure, goal and verdict, then the absolute figures as information. `--json` writes every
figure (judged keys with `value`, `goal`, `verdict`), `--markdown` the goals' table, `--strict`
exits 1 when a goal is not met. `--quick` shortens the runs (the same keys; for tests and a
first look); the figures to quote come from a full run.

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
WINDOWS = 5  # alternating windows of the scheduler against its bare loop


def suite(quick: bool, progress=print) -> dict:
    """Every figure of daisy-bench; `progress(text)` hears what runs."""
    from daisy_runtime.apps import bench_realtime as rt
    from daisy_runtime.apps import benchmarks as b

    machine = {"cpus": os.cpu_count(), "python": sys.version.split()[0]}
    out: dict = {"quick": quick, "machine": machine}
    steps = [
        (
            "the 50 Hz tick against its compiled calls, the foothold step, the stepped sim "
            "against bare mj_step (stairs, adaptive, camera on)",
            lambda: b.bench_loops(
                STAIRS, 20.0 if quick else 60.0, bare_steps=5_000 if quick else 20_000
            ),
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
            f"the real-time scheduler against its bare loop, {WINDOWS} alternating windows",
            lambda: rt.bench_scheduler(STAIRS, WINDOWS, 2.0 if quick else 20.0, FIFO_PRIORITY),
        ),
        (
            "telemetry: a logged stepped run (stairs, adaptive)",
            lambda: b.bench_telemetry(STAIRS, 20.0 if quick else 60.0),
        ),
        (
            "the runtime's share of a core: daisy-run --rehearse (stairs, adaptive, logged)",
            lambda: rt.bench_cpu(STAIRS, 15.0 if quick else 60.0),
        ),
        ("what each dependency's import costs in memory", rt.bench_imports),
        (
            "peak memory of a headless sim run",
            lambda: rt.bench_rss(STAIRS, 20.0 if quick else 60.0),
        ),
        (
            "memory growth: a long headless daisy-run --sim (flat, adaptive)",
            lambda: rt.bench_rss_growth(DEFAULT_CONFIG, 60.0 if quick else 1800.0),
        ),
        (
            "a cold start: daisy-run --sim with an empty kernel cache",
            lambda: rt.bench_cold_start(DEFAULT_CONFIG, jit_too=not quick),
        ),
    ]
    for what, run in steps:
        progress(f"  ... {what}")
        out.update(run())
    return out


def print_table(figures: dict, rows, out=None) -> None:
    """The judged figures (`bench_goals.judge`'s rows) beside their goals, then information."""
    from daisy_runtime.apps.bench_goals import GOALS

    out = sys.stdout if out is None else out
    print(f"{'judged figure':32s} {'value':>10s}   goal      verdict", file=out)
    for key, value, goal, verdict in rows:
        shown = f"{value:10.3f}" if value is not None else f"{'-':>10s}"
        print(f"{key:32s} {shown}   {goal:9s} {verdict}  ({GOALS[key][2]})", file=out)
    tick, in_run = figures["cpg_tick_us"], figures["cpg_tick_in_run_us"]
    over = figures["cpg_tick_overhead_ratio"]
    print(
        f"  cpg_tick_us p50 {tick['p50']:.1f}, p99 {tick['p99']:.1f} us ({tick['passes']} replays "
        f"of the run's {tick['ticks_per_pass']} ticks, each sending the run's very commands; "
        f"{over['kernel_calls_per_tick']:.1f} compiled calls a tick); in the run, between "
        f"physics steps: p50 {in_run['p50']:.1f}, p99 {in_run['p99']:.1f} us",
        file=out,
    )
    sim = figures["sim_overhead_ratio"]
    print(
        f"  stepped run {sim['runtime_real_time_factor']:.1f}x real time, bare mj_step "
        f"{sim['bare_real_time_factor']:.1f}x (timestep {sim['bare_before']['timestep_s']} s)",
        file=out,
    )
    floor = sim["compiled_floor"]
    parts = ", ".join(f"{k} {v:.0f}" for k, v in floor["parts_us_per_tick"].items())
    print(
        f"  of a stepped tick, {floor['us_per_tick']:.0f} us are compiled calls ({parts}) "
        f"against bare mj_step's {floor['bare_us_per_tick']:.0f} us: sim_overhead_ratio cannot "
        f"go below {floor['ratio']:.2f} while they stay",
        file=out,
    )
    sched, ratio = figures["scheduler_lateness_ms"], figures["scheduler_lateness_ratio"]
    print(
        f"  scheduler lateness (ms, median of windows): p99 {ratio['p99']['runtime_ms']:.3f} "
        f"against bare {ratio['p99']['bare_ms']:.3f}, p99.9 {ratio['p99_9']['runtime_ms']:.3f} "
        f"against {ratio['p99_9']['bare_ms']:.3f}; pooled max {sched['max']:.3f}, "
        f"{sched['ticks']} ticks, missed {sched['missed_ticks']}, SCHED_FIFO "
        f"{'used' if sched['sched_fifo'] else 'not used'} {sched['sched_fifo_status']}",
        file=out,
    )
    cpu, cold = figures["cpu_core_fraction"], figures["cold_start_s"]
    print(
        f"  cpu: the process {cpu['process_core_fraction']:.2f} of a core, of which the "
        f"simulator's threads {cpu['excluded_cpu_s']} s in {cpu['wall_s']:.1f} s; cold start "
        f"{cold['value']:.1f} s, warm {cold['warm_start_s']:.1f} s",
        file=out,
    )
    imports = figures["rss_imports_mb"]
    print(
        "  memory: a bare interpreter "
        f"{imports['interpreter']:.0f} MB; each import above it: "
        + ", ".join(f"{k} {v:.0f}" for k, v in imports.items() if k != "interpreter")
        + f" MB; the run's peak {figures['rss_mb']['value']:.0f} MB",
        file=out,
    )
    ref, tel, log = (
        figures[k] for k in ("field_build_reference_ms", "telemetry_tick_us", "telemetry_log")
    )
    print(
        f"  field_build_ms p99 {figures['field_build_ms']['p99']:.3f} (paper's method "
        f"{ref['p99']:.2f}); map_update_ms p99 {figures['map_update_ms']['p99']:.2f} for "
        f"{figures['map_update_ms']['points']} points; foothold_step_us p99 "
        f"{figures['foothold_step_us']['p99']:.0f}; telemetry_tick_us p99 {tel['p99']:.1f}, "
        f"{log['dropped']} records dropped",
        file=out,
    )


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "scaling":
        from daisy_runtime.apps import bench_scaling

        return bench_scaling.main(argv[1:])
    if not argv or argv[0] != "sim":
        return main_suite(argv)
    return main_sim(argv)


def main_suite(argv: list[str]) -> int:
    from daisy_runtime.apps.bench_goals import all_met, judge, markdown_table

    parser = argparse.ArgumentParser(prog="daisy-bench", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--json", type=Path, default=None, metavar="PATH", help="write every figure as JSON"
    )
    parser.add_argument("--quick", action="store_true", help="short runs (a first look, tests)")
    parser.add_argument("--strict", action="store_true", help="exit 1 when a goal is not met")
    parser.add_argument(
        "--markdown", type=Path, default=None, metavar="PATH", help="the goals' table as Markdown"
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)
    print(f"daisy-bench{' --quick' if args.quick else ''}: {os.cpu_count()} CPUs", flush=True)
    figures = suite(args.quick, progress=lambda text: print(text, flush=True))
    rows = judge(figures)
    print_table(figures, rows)
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    if args.markdown is not None:
        args.markdown.write_text(markdown_table(rows, args.quick))
    return 1 if args.strict and not all_met(rows) else 0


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
