"""What differs from one Daisy and one run to the next, drawn from the seed (`sim.body_model`,
config/sim_body.py): the modules' spring stiffness, the chassis' mass and centre of mass, the
friction, and the compliance of the feet; written into the compiled MuJoCo model.

Each draw has its own random stream from the seed, so realistic physics leaves every other
stream (terrain, start pose, sensors) as it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from daisy_runtime.config.sim_body import BodyRealism

_STREAM = 0xB0D1  # this module's random stream, beside the seed
N_MODULES = 18


@dataclass(frozen=True)
class BodyDraw:
    """One seed's robot: ground truth, never seen by controller code."""

    k_low_nm_rad: np.ndarray  # (18,) spring stiffness at rest
    k_full_nm_rad: np.ndarray  # (18,) at the peak torque
    mass_scale: float  # the chassis' mass over the robot file's
    com_offset_m: np.ndarray  # (2,) x, y shift of the chassis' centre of mass, body frame
    friction: float  # sliding friction of every contact


def draw_body(realism: BodyRealism, seed: int, half_size_m) -> BodyDraw:
    """The seed's draw; half_size_m: the chassis' half-length and half-width (m)."""
    rng = np.random.default_rng([seed, _STREAM])
    return BodyDraw(
        k_low_nm_rad=rng.uniform(*realism.spring_stiffness_low_nm_rad, N_MODULES),
        k_full_nm_rad=rng.uniform(*realism.spring_stiffness_full_nm_rad, N_MODULES),
        mass_scale=float(1.0 + rng.uniform(-realism.mass_fraction, realism.mass_fraction)),
        com_offset_m=rng.uniform(-1.0, 1.0, 2) * realism.com_fraction * np.asarray(half_size_m),
        friction=float(rng.uniform(*realism.friction)),
    )


def apply_body(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    draw: BodyDraw,
    realism: BodyRealism,
    base_body: int,
    foot_geoms: list[int],
    dofs: np.ndarray,
) -> None:
    """Writes the draw and the realistic contacts into the compiled model, then recomputes the
    model's derived constants. dofs (18,): the modules' joint dofs, whose armature moves to
    the motor side of the spring but for `output_armature_fraction`."""
    model.body_mass[base_body] *= draw.mass_scale
    model.body_inertia[base_body] *= draw.mass_scale
    model.body_ipos[base_body, :2] += draw.com_offset_m
    # MuJoCo takes the larger friction of two touching geoms: one value for every geom
    model.geom_friction[:, 0] = draw.friction
    model.geom_solref[foot_geoms] = realism.foot_solref
    model.geom_solimp[foot_geoms, :3] = realism.foot_solimp
    model.dof_armature[dofs] *= realism.output_armature_fraction
    # the output carries the spring's torque, which may exceed the motor's peak in an impact
    model.actuator_ctrllimited[:] = 0
    mujoco.mj_setConst(model, data)
