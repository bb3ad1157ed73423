"""The bare baselines `daisy-bench` judges its timings against, each measured interleaved with
the figure it judges, in the same run: the machine is shared and its speed moves by the hour,
so a figure alone cannot tell a regression from a noisy hour, a ratio to a baseline can.

- `lateness_windows`: the real-time 50 Hz task's lateness against a bare thread of the same
  scheduler loop (same process, priority, spin) running a task that does nothing, in
  alternating windows of the same length.
- `tick_overhead`: the replayed 50 Hz tick against the compiled calls it made, with the same
  arguments, back to back and nothing around them.
- The stepped simulation against bare `mj_step` of its own model: `sim/bare_physics.py`;
  `compiled_floor`: the lowest ratio the run's own compiled calls allow.
"""

from __future__ import annotations

import copy
import os
import statistics
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from daisy_runtime.core.kernels import compiled_kernels
from daisy_runtime.runtime.scheduler import Scheduler, TaskSpec
from daisy_runtime.runtime.thread_plan import START_LEAD_S, SWITCH_INTERVAL_S

RATIO_FLOOR_MS = 0.1  # lateness ratios are (x + floor) / (bare + floor): 0 against 0 is 1


def floored_ratio(x_ms: float, bare_ms: float, floor_ms: float = RATIO_FLOOR_MS) -> float:
    """(x + floor) / (bare + floor), for lateness (ms), where both may be near zero."""
    return (x_ms + floor_ms) / (bare_ms + floor_ms)


def tail(samples_ms: np.ndarray) -> dict:
    """p99 and p99.9 (ms) of lateness samples, and how many."""
    p99, p999 = np.percentile(samples_ms, [99.0, 99.9])
    return {"p99": float(p99), "p99_9": float(p999), "n": int(samples_ms.size)}


def bare_lateness(
    rate_hz: float, duration_s: float, fifo_priority: int | None, spin_s: float
) -> tuple[np.ndarray, dict]:
    """The scheduler's own loop with a task that does nothing, at rate_hz (Hz) for duration_s
    (s), its thread at fifo_priority (None: unprioritised) spinning the last spin_s (s) before
    each deadline, under the runtime's switch interval and start lead (`thread_plan`): its
    lateness samples (ms) and whether it got SCHED_FIFO."""
    sched = Scheduler(rate_hz, [TaskSpec("cpg", rate_hz, lambda t_s: None)])
    switch = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        sched.run_realtime(
            duration_s,
            fifo_priority=None if fifo_priority is None else {"cpg": fifo_priority},
            spin_s={"cpg": spin_s},
            lead_s=START_LEAD_S,
        )
    finally:
        sys.setswitchinterval(switch)
    return sched.lateness_ms("cpg"), dict(sched.fifo_status)


def lateness_windows(
    windows: int,
    bare: Callable[[float], np.ndarray],
    run: Callable[[], tuple[np.ndarray, float]],
) -> dict:
    """`windows` alternating windows: a real-time run (run() returns its lateness samples (ms)
    and how long it ran (s)), then the bare loop for as long (bare(s) returns its samples).
    Per window p99 and p99.9 of both (ms), their medians over the windows, and each ratio with
    the floor (`floored_ratio`)."""
    rows = []
    for _ in range(windows):
        samples, seconds = run()
        rows.append({"runtime": tail(samples), "bare": tail(bare(seconds)), "window_s": seconds})
    out: dict = {"windows": rows, "floor_ms": RATIO_FLOOR_MS}
    for stat in ("p99", "p99_9"):
        b = statistics.median(r["bare"][stat] for r in rows)
        x = statistics.median(r["runtime"][stat] for r in rows)
        out[stat] = {"value": floored_ratio(x, b), "runtime_ms": x, "bare_ms": b}
    return out


# --- the 50 Hz tick against its compiled calls -------------------------------------------------


@contextmanager
def _kernel_calls_wrapped(around: Callable) -> Iterator[None]:
    """While open, every call of one of the package's compiled kernels from Python goes through
    around(kernel, entry, args, call): `entry` the callable its arguments chose for a kernel
    built ahead of time (None under the JIT), call() the call as it would have been. The kernels'
    class is what is wrapped, not the modules' globals: a kernel compiled meanwhile still sees
    its callees as kernels (calls between kernels, inside compiled code, are not Python calls)."""
    kernels = compiled_kernels().values()
    ours = {id(k) for k in kernels}
    saved = []
    for cls in {type(k) for k in kernels}:
        call = cls.__call__

        def wrapped(self, *args, _call=call, **kwargs):
            if id(self) not in ours:
                return _call(self, *args, **kwargs)
            entry = self.entry(args) if hasattr(self, "entry") else None
            return around(self, entry, args, lambda: _call(self, *args, **kwargs))

        saved.append((cls, cls.__dict__.get("__call__")))
        cls.__call__ = wrapped
    try:
        yield
    finally:
        for cls, own in saved:
            if own is None:
                del cls.__call__
            else:
                cls.__call__ = own


@contextmanager
def kernel_calls_recorded(calls: list) -> Iterator[None]:
    """While open, every call of one of the package's compiled kernels from Python is appended
    to `calls` as (kernel, a deep copy of its arguments) before it runs; for a kernel built ahead
    of time, the entry its arguments chose (`_kernel_calls_wrapped`)."""

    def record(kernel, entry, args, call):
        calls.append((kernel if entry is None else entry, copy.deepcopy(args)))
        return call()

    with _kernel_calls_wrapped(record):
        yield


@contextmanager
def kernel_time_summed(acc: dict) -> Iterator[None]:
    """While open, the time (s) the opening thread spends inside the package's compiled kernels
    called from Python, summed into acc["kernels"], their number into acc["kernel_calls"]: for a
    kernel built ahead of time the entry's call alone (the argument check that picks it is
    left out), under the JIT numba's dispatcher's call."""
    thread = threading.get_ident()
    acc.setdefault("kernels", 0.0)
    acc.setdefault("kernel_calls", 0)

    def timed(kernel, entry, args, call):
        if threading.get_ident() != thread:
            return call()
        t0 = time.perf_counter()
        try:
            return call() if entry is None else entry(*args)
        finally:
            acc["kernels"] += time.perf_counter() - t0
            acc["kernel_calls"] += 1

    with _kernel_calls_wrapped(timed):
        yield


def time_calls(per_tick: list[list[tuple]]) -> list[float]:
    """Each tick's compiled calls, back to back with their recorded arguments: seconds a tick."""
    out = []
    for calls in per_tick:
        t0 = time.perf_counter()
        for kernel, args in calls:
            kernel(*args)
        out.append(time.perf_counter() - t0)
    return out


# --- the stepped run's compiled floor ----------------------------------------------------------


def compiled_floor(config: Path, duration_s: float, bare_rtf: float, seed: int = 1) -> dict:
    """The same stepped run again, instrumented: the time per 50 Hz tick spent inside compiled
    code alone (the package's kernels' entries, mj_step, the caller's half of the camera's
    ray cast), from the first physics step on. No Python around those calls can make the run
    cheaper than that: `ratio` is the lowest `sim_overhead_ratio` the run's own compiled work
    allows, against bare mj_step at `bare_rtf` (x real time)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from daisy_runtime.apps.scenarios import load_scenario
    from daisy_runtime.runtime.runtime import Runtime
    from daisy_runtime.sim.bare_physics import vendor_calls_timed
    from daisy_runtime.sim.launch import make_sim

    scenario = load_scenario(config)
    backend = make_sim(scenario, seed)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "adaptive", seed, progress=False)
    acc: dict = {}
    start: list[dict] = []

    def advance(t_s: float) -> None:
        if not start:  # after the kernels' warm-up
            start.append(dict(acc))
        backend.world.step_to(t_s)

    with kernel_time_summed(acc), vendor_calls_timed(acc):
        summary = runtime.run_stepped(duration_s, advance)
    ticks = summary["sim_time_s"] * scenario.rates.base_rate_hz
    spent = {k: (v - start[0][k]) / ticks for k, v in acc.items()}
    calls = spent.pop("kernel_calls")
    floor_s = sum(spent.values())
    bare_tick_s = 1.0 / (scenario.rates.base_rate_hz * bare_rtf)
    return {
        "ratio": floor_s / bare_tick_s,
        "us_per_tick": floor_s * 1e6,
        "parts_us_per_tick": {k: v * 1e6 for k, v in spent.items()},
        "kernel_calls_per_tick": calls,
        "bare_us_per_tick": bare_tick_s * 1e6,
        "sim_time_s": summary["sim_time_s"],
    }
