"""The simulator's bare baseline: `mj_step` of a world's own model, nothing around it.

`daisy-bench` judges the stepped simulation's real-time factor as a ratio to this figure,
measured in the same run: the same compiled model (robot, terrain, timestep), the robot passive
(no servo torque), from the world's own state, on a copy of its data so the world is untouched.
"""

from __future__ import annotations

import time

import mujoco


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
