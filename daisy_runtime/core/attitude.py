"""Body attitude from the IMU through the CPG's c_y (Sartoretti et al. [20], the paper's IV-D).

c_y_i is the ground level of leg i's oscillator, in shoulder angle: raising it by d lifts the
grounded foot by about rho_i d (rho_i its horizontal reach), which lowers the body at that leg.
To turn the body by small angles (roll r about x, pitch p about y, right-handed, p > 0 nose
down), the body at leg i (x_i, y_i) must move by dz_i = y_i r - x_i p, so
d c_y_i = -dz_i / rho_i. The correction integrates the attitude error, decays back to zero
(the restoring term) and stays within +-limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daisy_runtime.core.kernels import kernel


@dataclass(frozen=True)
class AttitudeGains:
    rate_per_s: float  # integral gain on the attitude error (1/s)
    restore_per_s: float  # decay of the correction toward zero (1/s)
    limit_rad: float  # |c_y offset| bound per leg


def roll_pitch(q_wxyz: np.ndarray) -> tuple[float, float]:
    """Roll and pitch (rad) of a body-to-world quaternion (w, x, y, z)."""
    w, x, y, z = (float(c) for c in q_wxyz)
    return roll_pitch_of(w, x, y, z)


@kernel()
def roll_pitch_of(w, x, y, z):
    """`roll_pitch` from the quaternion's components (compiled, scalars)."""
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(min(max(2 * (w * y - z * x), -1.0), 1.0))
    return roll, pitch


def attitude_step(
    offset_rad: np.ndarray,
    roll_err_rad: float,
    pitch_err_rad: float,
    feet_xy_b: np.ndarray,
    reach_m: np.ndarray,
    gains: AttitudeGains,
    dt_s: float,
) -> tuple[np.ndarray, np.ndarray]:
    """New c_y offsets (6,) and the mask of legs held at the limit.

    roll_err / pitch_err: the rotation still to make (target minus measured), rad.
    """
    return attitude_step_kernel(
        np.asarray(offset_rad, float),
        float(roll_err_rad),
        float(pitch_err_rad),
        np.ascontiguousarray(feet_xy_b, dtype=float),
        np.asarray(reach_m, float),
        gains.rate_per_s,
        gains.restore_per_s,
        gains.limit_rad,
        float(dt_s),
    )


@kernel()
def attitude_step_kernel(offset, roll_err, pitch_err, feet_xy, reach, rate, restore, limit, dt):
    n = offset.shape[0]
    new, held = np.empty(n), np.empty(n, dtype=np.bool_)
    for i in range(n):
        dz = feet_xy[i, 1] * roll_err - feet_xy[i, 0] * pitch_err  # body lift wanted at leg i
        d_cy = -dz / max(reach[i], 0.05)
        value = offset[i] + dt * (rate * d_cy - restore * offset[i])
        held[i] = abs(value) > limit
        new[i] = min(max(value, -limit), limit)
    return new, held
