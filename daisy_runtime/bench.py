"""`daisy-bench`: measured speed of the stepped simulation, printed as figures.

    daisy-bench sim [--config FILE] [--duration S] [--repeat N] [--no-camera] [--json PATH]

Runs the open-loop controller headless on the stepped clock, pinned to one CPU core, N times,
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

from daisy_runtime.cli import DEFAULT_CONFIG
from daisy_runtime.config import ConfigError, load_scenario
from daisy_runtime.runtime import Runtime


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


def main(argv: list[str] | None = None) -> int:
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
