"""The figures of `daisy-bench` timed in-process: the stepped loops, the field, the map update.

Each function returns a JSON-ready dict. Times come from `time.perf_counter` around the real
code (the same functions the runtime calls), after a warm-up; percentiles are over all the
repetitions. The machine is shared and noisy: the judged figures are ratios to a bare baseline
measured interleaved in the same run (`bench_baselines.py`, `sim/bare_physics.py`).

- `bench_loops`: one stepped run of Daisy climbing the stairs, adaptive controller, depth camera
  on: the 10 Hz foothold task while walking (prediction, field lookups, correction, body pose),
  the run's real-time factor against bare `mj_step` of its model before and after
  (`sim_overhead_ratio`), and the 50 Hz task as it ran there, between the simulator's physics
  steps (`cpg_tick_in_run_us`: CPG integration, IK, attitude, command gate, command assembly,
  and the fake drivers' read and write, on caches the physics has just emptied). The run's
  50 Hz inputs (feedback, IMU sample, the controller's targets) are recorded, then
  `replay_ticks` replays them through fresh 50 Hz tasks, timing each tick: `cpg_tick_us`; the
  replay must send the very commands the run sent (the tick is deterministic), or the bench
  fails. `tick_overhead` times the replay against the compiled calls it made, alone:
  `cpg_tick_overhead_ratio`. `compiled_floor` runs it once more, timing only what is compiled
  (kernels, mj_step, the ray cast): the lowest `sim_overhead_ratio` those calls allow.
- `bench_field`: Eq. 7's field and gradient from a 60 x 60 map with 200 dangerous cells, against
  `paper_reference_field`, the same field built the way the paper's code builds it.
- `bench_map_update`: one 411 x 240 depth frame (the D435i's fov at 240 rows, ~99k rays ray
  cast by the simulator onto the stairs) fused: deprojection, self filter, transform, fusion.
"""

from __future__ import annotations

import math
import os
import statistics
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from daisy_runtime.apps.bench_baselines import compiled_floor, kernel_calls_recorded, time_calls
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.config import Scenario
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.sample_stats import stats
from daisy_runtime.messages import ActuatorCommand
from daisy_runtime.planning.potential_field import FieldSpec, build_field, danger_map
from daisy_runtime.runtime.gait_task import GaitTask
from daisy_runtime.runtime.runtime import Runtime, blas_threads_limited
from daisy_runtime.runtime.safety import Watchdogs

PACED_TICKS = 500  # ticks of cpg_tick_paced_us (10 s at 50 Hz)
OVERHEAD_ROUNDS = 3  # interleaved rounds of the tick against its compiled calls


def _timed(samples: list[float], fn: Callable, keep: Callable[[], bool] | None = None):
    def run(*args):
        t0 = time.perf_counter()
        try:
            return fn(*args)
        finally:
            if keep is None or keep():
                samples.append(time.perf_counter() - t0)

    return run


def _sim():
    os.environ.setdefault("MUJOCO_GL", "egl")
    from daisy_runtime.sim import launch

    return launch


# --- the stepped loops ---------------------------------------------------------------------------


@dataclass
class TickRecord:
    """The 50 Hz task's inputs and what it wrote at one tick of a run."""

    t_s: float
    period_s: float
    inputs: object  # ports.Inputs
    stop_requested: bool
    sent: ActuatorCommand | None = None


def _commands(snap) -> list:
    return [value for kind, value in snap.effects if kind == "command"]


def replay_ticks(
    scenario: Scenario,
    observer,
    records: list[TickRecord],
    passes: int,
    pace_s: float = 0.0,
    calls_per_tick: list | None = None,
) -> dict:
    """The recorded ticks through `passes` fresh 50 Hz tasks (watchdogs on, as in the run),
    each tick timed; the first pass warms up and is not counted (unless there is one pass).
    With `pace_s`, the task sleeps that long before each tick, as it does between real-time
    ticks. With `calls_per_tick`, each tick's compiled calls are appended to it, a list a
    tick (`kernel_calls_recorded`; that pass's times include the recording). Raises when a
    replayed tick sends anything but what the run sent."""
    samples: list[float] = []
    model = RobotModel.of(scenario.robot)
    for k in range(passes):
        gait = GaitTask(
            scenario,
            model,
            Watchdogs(scenario.safety),
            adaptive=True,
            carrying=scenario.robot.sensors.odometry == "legs",
        )
        gait.request_go()  # as the recorded --sim run's
        gait.warm_up()
        for rec in records:
            if rec.stop_requested:
                gait.request_stop()
            if pace_s:
                time.sleep(pace_s)
            t0 = time.perf_counter()
            if calls_per_tick is None:
                snap = gait.update(rec.t_s, rec.period_s, rec.inputs)
            else:
                calls_per_tick.append([])
                with kernel_calls_recorded(calls_per_tick[-1]):
                    snap = gait.update(rec.t_s, rec.period_s, rec.inputs)
            dt = time.perf_counter() - t0
            if k or passes == 1:
                samples.append(dt)
            sent = _commands(snap)
            if not _same_command(sent[0] if sent else None, rec.sent):
                raise RuntimeError(f"replayed 50 Hz tick at t={rec.t_s:.2f} s sent another command")
    return {**stats(samples, 1e6), "passes": max(1, passes - 1), "ticks_per_pass": len(records)}


def tick_overhead(run: RecordedRun, rounds: int = OVERHEAD_ROUNDS) -> dict:
    """The replayed 50 Hz tick against the compiled calls it made, with the same arguments,
    back to back and nothing around them, in `rounds` interleaved rounds: the median over
    rounds of each round's p50 tick over p50 calls (`value`), and the same of p99."""
    per_tick: list[list[tuple]] = []
    replay_ticks(run.scenario, run.observer, run.ticks, 1, calls_per_tick=per_tick)
    rows = []
    for _ in range(rounds):
        tick = replay_ticks(run.scenario, run.observer, run.ticks, 2)
        bare = stats(time_calls(per_tick), 1e6)
        rows.append(
            {
                "tick_us": tick,
                "calls_us": bare,
                "p50": tick["p50"] / bare["p50"],
                "p99": tick["p99"] / bare["p99"],
            }
        )
    return {
        "cpg_tick_overhead_ratio": {
            "value": statistics.median(r["p50"] for r in rows),
            "p99": statistics.median(r["p99"] for r in rows),
            "kernel_calls_per_tick": statistics.mean(len(c) for c in per_tick),
            "rounds": rows,
        }
    }


def _same_command(a: ActuatorCommand | None, b: ActuatorCommand | None) -> bool:
    if a is None or b is None:
        return a is b
    return all(
        np.array_equal(x, y)
        for x, y in zip(
            (a.position_rad, a.velocity_rad_s, a.effort_nm),
            (b.position_rad, b.velocity_rad_s, b.effort_nm),
            strict=True,
        )
    )


@dataclass
class RecordedRun:
    """A stepped run with its 50 Hz inputs and outputs recorded (`record_run`)."""

    scenario: Scenario
    observer: object
    summary: dict
    cpg_s: list[float]  # each 50 Hz tick's time in the run (s)
    foothold_s: list[float]  # each 10 Hz step's time while walking (s)
    ticks: list[TickRecord]
    world: object  # the run's SimWorld, as the run left it


def record_run(config: Path, duration_s: float, seed: int = 1) -> RecordedRun:
    """One stepped adaptive run of `config`, each task of interest timed, each 50 Hz tick's
    inputs and sent command recorded."""
    launch = _sim()
    scenario = load_scenario(config)
    backend = launch.make_sim(scenario, seed)
    cpg: list[float] = []
    foothold: list[float] = []
    records: list[TickRecord] = []
    holder: list[Runtime] = []

    def recorded(update):
        def run(t_s, period_s, inputs):
            gait = holder[0].gait
            rec = TickRecord(t_s, period_s, inputs, gait.stop_requested)
            snap = update(t_s, period_s, inputs)
            sent = _commands(snap)
            rec.sent = sent[0] if sent else None
            records.append(rec)
            return snap

        return run

    def wrap(name, fn):
        if name == "cpg":
            return _timed(cpg, fn)
        if name == "foothold":
            return _timed(foothold, fn, keep=lambda: holder[0].gait.walking)
        return fn

    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        "adaptive",
        seed,
        progress=False,
        wrap_task=wrap,
    )
    holder.append(runtime)
    runtime.gait.update = recorded(runtime.gait.update)
    first_step: list[float] = []

    def advance(t_s: float) -> None:
        if not first_step:
            first_step.append(time.perf_counter())
        backend.world.step_to(t_s)

    summary = runtime.run_stepped(duration_s, advance)
    # the stepping alone: from the first physics step (after the kernels' warm-up) to the end
    summary["stepping_wall_s"] = time.perf_counter() - first_step[0]
    return RecordedRun(scenario, backend.observer, summary, cpg, foothold, records, backend.world)


def bench_loops(
    config: Path, duration_s: float, seed: int = 1, passes: int = 4, bare_steps: int = 20_000
) -> dict:
    """One stepped adaptive run of `config` (the stairs): the 50 Hz tick in the run and
    replayed (`replay_ticks`, `tick_overhead`), the 10 Hz foothold step while walking, and the
    real-time factor of the whole run against bare `mj_step` of the same model (`bare_steps`
    steps on a fresh world before the run and on the run's world after it)."""
    from daisy_runtime.sim.bare_physics import bare_real_time_factor

    fresh = _sim().make_sim(load_scenario(config), seed).world
    before = bare_real_time_factor(fresh, bare_steps)
    run = record_run(config, duration_s, seed)
    after = bare_real_time_factor(run.world, bare_steps)
    summary = run.summary
    bare_rtf = 0.5 * (before["real_time_factor"] + after["real_time_factor"])
    stepping_rtf = summary["sim_time_s"] / summary["stepping_wall_s"]
    warm = int(run.scenario.rates.base_rate_hz)  # the first second: imports, caches, first calls
    return {
        "cpg_tick_us": replay_ticks(run.scenario, run.observer, run.ticks, passes),
        "cpg_tick_in_run_us": stats(run.cpg_s[warm:], 1e6),
        # The same ticks, each after the 20 ms sleep a real-time task has between ticks (one
        # pass over the first `PACED_TICKS`: what the tick costs when it starts cold).
        "cpg_tick_paced_us": replay_ticks(
            run.scenario,
            run.observer,
            run.ticks[:PACED_TICKS],
            1,
            1.0 / run.scenario.rates.base_rate_hz,
        ),
        **tick_overhead(run),
        "foothold_step_us": stats(run.foothold_s[5:], 1e6),
        "sim_real_time_factor": {
            "value": stepping_rtf,
            "with_start_up": summary["real_time_factor"],
            "sim_time_s": summary["sim_time_s"],
            "wall_time_s": summary["stepping_wall_s"],
            "distance_m": summary["distance_m"],
            "fell": summary["fell"],
        },
        "sim_overhead_ratio": {
            "value": bare_rtf / stepping_rtf,
            "bare_real_time_factor": bare_rtf,
            "bare_before": before,
            "bare_after": after,
            "runtime_real_time_factor": stepping_rtf,
            "compiled_floor": compiled_floor(config, duration_s, bare_rtf, seed),
        },
    }


# --- telemetry -----------------------------------------------------------------------------------


def bench_telemetry(config: Path, duration_s: float, seed: int = 1) -> dict:
    """One stepped adaptive run of `config` logging to an MCAP file: what the 50 Hz task pays
    for telemetry (the tap after each tick: references into the queue), whether the writer
    kept up (drops), and the run's real-time factor with the writer thread working."""
    import tempfile

    from daisy_runtime.telemetry.telemetry import Telemetry
    from daisy_runtime.telemetry.telemetry_mcap import FoxgloveSink

    launch = _sim()
    scenario = load_scenario(config)
    backend = launch.make_sim(scenario, seed)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        telemetry = Telemetry(
            FoxgloveSink(scenario, "adaptive", seed, path=path),
            queue_size=scenario.telemetry.queue_size,
        )
        runtime = Runtime(
            scenario,
            backend.drivers,
            backend.observer,
            "adaptive",
            seed,
            progress=False,
            telemetry=telemetry,
        )
        taps: list[float] = []
        runtime.tap._after_cpg = _timed(taps, runtime.tap._after_cpg)
        summary = runtime.run_stepped(duration_s, backend.world.step_to)
        size_mb = path.stat().st_size / 1e6
    warm = int(scenario.rates.base_rate_hz)
    stats_ = telemetry.stats
    return {
        "telemetry_tick_us": stats(taps[warm:], 1e6),
        "telemetry_log": {
            "records": stats_.queued,
            "written": stats_.written,
            "dropped": stats_.dropped,
            "file_mb": size_mb,
            "mb_per_min": size_mb / summary["sim_time_s"] * 60.0,
            "real_time_factor": summary["real_time_factor"],
        },
    }


# --- the potential field -------------------------------------------------------------------------


def field_test_map(n: int = 60, dangerous: int = 200, seed: int = 0) -> np.ndarray:
    """A flat n x n height map (m) with `dangerous` random cells raised 4-30 cm: as many
    dangerous cells for the height field, each with its own g (and sigma)."""
    rng = np.random.default_rng(seed)
    h = np.zeros((n, n))
    h.flat[rng.choice(n * n, dangerous, replace=False)] = rng.uniform(0.04, 0.30, dangerous)
    h.setflags(write=False)  # as a map snapshot's: the kernels' entries are built for those
    return h


def paper_reference_field(height_m, resolution_m: float, spec: FieldSpec, ground_m=None):
    """Eq. 7 as the paper's code builds it: per dangerous cell, a grid of cell coordinates and a
    full-grid bivariate normal (with its correlation term, here 0) added to the cost map; then
    the gradient by finite differences (`np.gradient`). (P, dP/dX, dP/dY), 1/m^2 and 1/m^3."""
    danger = danger_map(height_m, resolution_m, spec, ground_m)
    ny, nx = danger.shape
    cost = np.zeros((ny, nx))
    for iy, ix in zip(*np.nonzero(danger), strict=True):
        var = spec.eta_m2 / danger[iy, ix] / resolution_m**2  # cells^2
        rows, cols = np.meshgrid(
            np.linspace(0, ny - 1, ny), np.linspace(0, nx - 1, nx), indexing="ij"
        )
        sx = sy = math.sqrt(var)
        r = 0.0  # correlation
        coeff = 1.0 / (2 * math.pi * sx * sy * math.sqrt(1 - r * r))
        q = (rows - iy) ** 2 / var - 2 * r * (rows - iy) * (cols - ix) / (sx * sy)
        q += (cols - ix) ** 2 / var
        cost = coeff * np.exp(-q / (2 * (1 - r * r))) + cost
    cost /= resolution_m**2
    dy, dx = np.gradient(cost, resolution_m)
    return cost, dx, dy


def bench_field(reps: int, ref_reps: int) -> dict:
    """Both builds with the BLAS threads the runtime uses (`blas_threads_limited`)."""
    with blas_threads_limited():
        return _bench_field(reps, ref_reps)


def _bench_field(reps: int, ref_reps: int) -> dict:
    h = field_test_map()
    spec = FieldSpec(kind="height", threshold=0.03, eta_m2=0.02)
    origin, res = (-1.5, -1.5), 0.05
    fast: list[float] = []
    ref: list[float] = []
    build = _timed(fast, build_field)
    reference = _timed(ref, paper_reference_field)
    for _ in range(5):
        build_field(h, origin, res, spec, 0.0)
    paper_reference_field(h, res, spec, 0.0)
    # Interleaved, one reference build then its share of the fast ones, so that both meet the
    # same machine: on a shared VM a slow minute would otherwise fall on one side of the ratio.
    per_round = max(1, reps // ref_reps)
    for _ in range(ref_reps):
        reference(h, res, spec, 0.0)
        for _ in range(per_round):
            build(h, origin, res, spec, 0.0)
    field = build_field(h, origin, res, spec, 0.0)
    p_ref = paper_reference_field(h, res, spec, 0.0)[0]
    fast_ms, ref_ms = stats(fast, 1e3), stats(ref, 1e3)
    return {
        "field_build_ms": {**fast_ms, "dangerous_cells": int((field.danger > 0).sum())},
        "field_build_reference_ms": ref_ms,
        "field_build_speedup": {
            "value": ref_ms["p50"] / fast_ms["p50"],
            "max_abs_difference_of_p": float(np.abs(field.p - p_ref).max() / p_ref.max()),
        },
    }


# --- the map update ------------------------------------------------------------------------------


def _with_depth_rows(scenario: Scenario, rows: int) -> Scenario:
    return scenario.model_copy(
        update={"sim": scenario.sim.model_copy(update={"depth_height_px": rows})}
    )


@contextmanager
def standing_frame(scenario: Scenario, seed: int = 1) -> Iterator[tuple]:
    """The robot standing on the scenario's terrain, fed back, and the simulated D435i's first
    frame: (frame, odometry, the mapper's `fuse_frame`), until the block ends."""
    launch = _sim()
    backend = launch.make_sim(scenario, seed)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "adaptive", seed, progress=False)
    runtime.start()
    try:
        runtime.scheduler.run_stepped(50, advance=backend.world.step_to)  # standing, fed back
        camera, frame = backend.drivers.depth_camera, None
        for k in range(51, 200):
            backend.world.step_to(k / scenario.rates.base_rate_hz)
            frame = camera.read()
            if frame is not None:
                break
        if frame is None:
            raise RuntimeError("the simulated D435i gave no frame in 3 s")
        yield frame, runtime.odometry, runtime.mapper.fuse_frame
    finally:
        runtime.shutdown()


def fused_ms(frame, odo, fuse, reps: int) -> dict:
    """`fuse(frame, odo)` timed `reps` times after a warm-up (ms), with the frame's size."""
    for _ in range(3):
        fuse(frame, odo)
    samples: list[float] = []
    timed = _timed(samples, fuse)
    for _ in range(reps):
        timed(frame, odo)
    h, w = frame.depth_m.shape
    return {
        **stats(samples, 1e3),
        "image": f"{w}x{h}",
        "points": int(np.count_nonzero(frame.depth_m > 0)),
    }


def bench_map_update(config: Path, reps: int, seed: int = 1) -> dict:
    """One full-resolution depth frame of the stairs, fused `reps` times into the map."""
    with standing_frame(_with_depth_rows(load_scenario(config), 240), seed) as (frame, odo, fuse):
        return {"map_update_ms": fused_ms(frame, odo, fuse, reps)}
