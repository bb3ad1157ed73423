"""The simulator's bare baseline: `mj_step` of a world's own model, nothing around it.

`daisy-bench` judges the stepped simulation's real-time factor as a ratio to this figure,
measured in the same run: the same compiled model (robot, terrain, timestep), the robot passive
(no servo torque), from the world's own state, on a copy of its data so the world is untouched.
`vendor_calls_timed` sums the time a run spends inside MuJoCo's costly calls: with the kernels'
(`apps/bench_baselines.kernel_time_summed`), the part of a stepped tick no Python can remove.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco

TIMED_CALLS = ("mj_step", "mj_multiRay")  # the physics step, the simulated camera's ray cast


def bare_real_time_factor(world, steps: int) -> dict:
    """`steps` bare `mj_step` calls of `world`'s model from a copy of its data: steps per
    second of wall time and the real-time factor they make (simulated s per wall s)."""
    model = world.model
    with world.lock:
        data = mujoco.MjData(model)
        mujoco.mj_copyData(data, model, world.data)
    data.ctrl[:] = 0.0
    t0 = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    wall_s = time.perf_counter() - t0
    per_s = steps / wall_s
    return {
        "steps_per_s": per_s,
        "real_time_factor": per_s * model.opt.timestep,
        "timestep_s": float(model.opt.timestep),
        "steps": steps,
    }


@contextmanager
def vendor_calls_timed(acc: dict) -> Iterator[None]:
    """While open, the time (s) the opening thread spends inside each of `TIMED_CALLS`, summed
    into acc[name]. Other threads' calls (the split ray cast's worker) are not counted: they
    overlap this thread's."""
    thread = threading.get_ident()
    saved = {name: getattr(mujoco, name) for name in TIMED_CALLS}

    def timed(name, fn):
        def call(*args):
            if threading.get_ident() != thread:
                return fn(*args)
            t0 = time.perf_counter()
            try:
                return fn(*args)
            finally:
                acc[name] += time.perf_counter() - t0

        return call

    for name, fn in saved.items():
        acc.setdefault(name, 0.0)
        setattr(mujoco, name, timed(name, fn))
    try:
        yield
    finally:
        for name, fn in saved.items():
            setattr(mujoco, name, fn)
