"""`daisy-fuzz --runs N`: random faults, terrains and configs, and nothing unsafe commanded.

Each run draws, from its seed: a scenario (flat, box field or stairs), the controller, half the
time a scripted operator (random speed, heading, gait, body height, a lost link), a few
config perturbations within their documented ranges (gait frequency, stride, step height, the
gate's step bound, sensor noise, latencies, start jitter), and a schedule of 1-3 faults of any
kind at random times and durations; then steps the simulation for a short walk. Every command
that reaches the actuators is audited (`CommandAudit`, at the driver: after the gate, what the
modules would get): NaN or inf, outside the joint limits, a position step beyond the gate's
bound, a velocity beyond the joint's. The counts are printed; any unsafe command is a failure.

    daisy-fuzz [--runs N] [--seed-base S] [--workers K] [--duration S] [--json PATH]

Exit status: 0 nothing unsafe, 1 something unsafe reached the actuators (the runs are listed),
2 bad arguments.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict
from multiprocessing import get_context

import numpy as np

from daisy_runtime.apps.faults import judge
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.config import FAULT_KINDS, SHIPPED_CONFIGS, Scenario
from daisy_runtime.testing.audit import AuditCounts, CommandAudit

CONFIGS = ("flat.yaml", "obstacles.yaml", "stairs.yaml")


def draw_run(seed: int, duration_s: float) -> dict:
    """One run's choices, from its seed (JSON-ready)."""
    rng = np.random.default_rng([seed, 0xF022])
    config = CONFIGS[rng.integers(len(CONFIGS))]
    faults = []
    for _ in range(rng.integers(1, 4)):
        kind = FAULT_KINDS[rng.integers(len(FAULT_KINDS))]
        if kind == "module_missing" and rng.random() < 0.7:
            kind = "depth_nan"  # it only ever ends the start-up: keep most runs running
        params = {}
        if kind == "shove":
            params = {
                "force_n": float(rng.uniform(20, 400)),
                "direction_deg": float(rng.uniform(0, 360)),
            }
        elif kind == "feedback_latency":
            params = {"latency_s": float(rng.uniform(0.01, 0.5))}
        elif kind == "odometry_jump":
            params = {"offset_m": float(rng.uniform(-1, 1))}
        elif kind == "cpu_stall":
            params = {"stall_s": float(rng.uniform(0.02, 0.5))}
        elif kind == "depth_nan":
            params = {"fraction": float(rng.uniform(0, 1))}
        faults.append(
            {
                "kind": kind,
                "start_s": float(rng.uniform(0, duration_s)),
                "duration_s": float(rng.uniform(0, 3)),
                "params": params,
            }
        )
    overrides = {
        "cpg.omega0_rad_s": float(rng.uniform(0.7, 1.5)),
        "cpg.stride_m": float(rng.uniform(0.08, 0.16)),
        "cpg.step_height_rad": float(rng.uniform(0.5, 0.9)),
        "safety.max_target_rate_rad_s": float(rng.uniform(2.5, 10.0)),
        "sim.feedback_latency_s": float(rng.uniform(0.0, 0.02)),
        "sim.command_latency_s": float(rng.uniform(0.0, 0.02)),
        "sim.imu_accel_noise_mps2": float(rng.uniform(0.0, 0.5)),
        "sim.odometry_noise_m": float(rng.uniform(0.0, 0.01)),
        "sim.start_jitter_m": float(rng.uniform(0.0, 0.1)),
        "sim.start_jitter_yaw_deg": float(rng.uniform(0.0, 10.0)),
    }
    route = []
    if rng.random() < 0.5:  # an operator: random commands, some of them at their bounds
        for at in sorted(rng.uniform(0, duration_s, rng.integers(1, 5))):
            speed = float(rng.uniform(0, 1.5))
            route.append(
                {
                    "at_s": float(at),
                    "walk": bool(rng.random() < 0.85),
                    "speed": speed,
                    # within the wave gait's limits at this speed (core/steering.py)
                    "turn_rad_s": float(rng.uniform(-0.015, 0.015)) * speed,
                    "sideways_mps": float(rng.uniform(-0.004, 0.004)) * speed,
                    "gait": [None, "tripod", "tetrapod", "wave"][rng.integers(4)],
                    "body_height_m": float(rng.uniform(-0.05, 0.05)),
                    "silent": bool(rng.random() < 0.1),
                }
            )
    return {
        "seed": seed,
        "config": config,
        "controller": ["open-loop", "adaptive"][seed % 2],
        "route": route,
        "faults": faults,
        "overrides": overrides,
        "duration_s": duration_s,
    }


def _scenario(run: dict) -> Scenario:
    scenario = load_scenario(SHIPPED_CONFIGS / run["config"])
    data = scenario.model_dump()
    for key, value in run["overrides"].items():
        section, name = key.split(".")
        data[section][name] = value
    data["faults"] = run["faults"]
    if run.get("route"):
        data["teleop"] = {**data["teleop"], "source": "scripted", "route": run["route"]}
    return Scenario.model_validate(data)


def one_run(run: dict) -> dict:
    """The run stepped in this process; its audit counts and what ended it."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import logging

    logging.getLogger("daisy_runtime").setLevel(logging.CRITICAL)  # faults are expected here
    from daisy_runtime.runtime.runtime import Runtime, StartupError
    from daisy_runtime.runtime.teleop import scripted_source
    from daisy_runtime.sim.launch import make_sim

    scenario = _scenario(run)
    backend = make_sim(scenario, run["seed"])
    audit = CommandAudit(backend.drivers.actuators, scenario)
    teleop = scripted_source(scenario)
    if teleop is not None:
        teleop = backend.world.faults.wrap_teleop(teleop, lambda: backend.world.time_s)
    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        run["controller"],
        run["seed"],
        progress=False,
        wrap_task=backend.wrap_task,
        teleop=teleop,
    )
    runtime.judge = judge(scenario)
    outcome = {"seed": run["seed"]}
    try:
        summary = runtime.run_stepped(run["duration_s"], backend.world.step_to)
        outcome |= {
            "started": True,
            "fell": summary["fell"],
            "handled": [f["handled"] for f in summary.get("faults", [])],
        }
    except StartupError:
        outcome |= {"started": False, "fell": False, "handled": []}
    return outcome | {"audit": asdict(audit.counts), "unsafe": audit.counts.unsafe}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="daisy-fuzz", description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=100, metavar="N")
    ap.add_argument("--seed-base", type=int, default=0, metavar="S")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1, metavar="K")
    ap.add_argument(
        "--duration",
        type=float,
        default=8.0,
        metavar="S",
        help="simulated seconds per run (stand-up included)",
    )
    ap.add_argument("--json", default=None, metavar="PATH", help="every run's choices and counts")
    args = ap.parse_args(argv)
    if args.runs < 1 or args.workers < 1 or args.duration <= 0:
        ap.error("--runs and --workers must be at least 1, --duration positive")
    runs = [draw_run(s, args.duration) for s in range(args.seed_base, args.seed_base + args.runs)]
    started = time.perf_counter()
    results = []
    with ProcessPoolExecutor(max_workers=args.workers, mp_context=get_context("spawn")) as pool:
        for n, out in enumerate(pool.map(one_run, runs, chunksize=4), start=1):
            results.append(out)
            if n % 10 == 0 or n == len(runs):
                print(
                    f"\r{n}/{len(runs)} runs, {time.perf_counter() - started:.0f} s",
                    end="",
                    file=sys.stderr,
                    flush=True,
                )
    print(file=sys.stderr)
    total = {k: sum(r["audit"][k] for r in results) for k in asdict(AuditCounts())}
    faults = sum(len(r["faults"]) for r in runs)
    verdicts = [h for r in results for h in r["handled"]]
    handled, missed = verdicts.count(True), verdicts.count(False)
    unjudged = verdicts.count(None)  # the run ended first, or no such device
    kinds = {k: sum(f["kind"] == k for r in runs for f in r["faults"]) for k in FAULT_KINDS}
    print(
        f"daisy-fuzz: {len(runs)} runs ({args.duration:g} s each) in "
        f"{time.perf_counter() - started:.0f} s, {faults} faults injected "
        f"({', '.join(f'{k} {n}' for k, n in kinds.items())})"
    )
    print(
        f"  commands audited: {total['commands']}; unsafe: non-finite {total['non_finite']}, "
        f"outside joint limits {total['out_of_limits']}, step beyond the gate's bound "
        f"{total['step_too_large']}, velocity beyond the limit {total['too_fast']}"
    )
    print(
        f"  runs started {sum(r['started'] for r in results)}, fell "
        f"{sum(r['fell'] for r in results)}; fault reactions: handled {handled}, missed "
        f"{missed}, not judged {unjudged} (the run ended first, or no such device)"
    )
    bad = [r["seed"] for r in results if r["unsafe"]]
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"runs": runs, "results": results, "totals": total}, f, indent=1)
    if bad:
        print(f"  UNSAFE commands in runs (seeds): {bad}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
