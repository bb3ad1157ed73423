"""Body attitude from the six HEBI base modules' IMUs (pure numpy, no vendor imports).

Each HEBI module reports an onboard orientation estimate, module frame to *its own* world
frame. Every module's world frame has z up (along gravity), but its yaw reference is arbitrary
and independent of the other modules', so the orientations cannot be averaged as rotations:
that mixes six unrelated yaw references and, through the mean, corrupts the tilt as well.
What the modules agree on is gravity:

- tilt: each module's "world up" in its own frame (R_module^T e_z, independent of its yaw
  reference), turned into the body frame by the module's mount and averaged, gives the body's
  up vector, and roll and pitch from it (`tilt_from_modules`);
- yaw: the body-frame rate (the modules' gyros, turned into the body frame and averaged,
  `gyro_to_body`) integrated as the ZYX Euler yaw rate (`YawIntegrator`). It is relative to
  the start (yaw 0 at the first sample) and drifts with the gyro's bias: a bias b rad/s drifts
  b t rad, e.g. 0.1 deg/s gives 6 deg per minute.

Conventions: body frame x forward, y left, z up; quaternions (w, x, y, z), body to world;
Euler angles ZYX, R = Rz(yaw) Ry(pitch) Rx(roll).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def base_module_to_body(mount_angle_rad: np.ndarray) -> np.ndarray:
    """(k, 3, 3) rotations from each base module's frame to the body frame: the base modules
    stand upright on the chassis, their x axis along the leg's mount direction, so
    body_from_module[k] = Rz(mount_k) (assumed: the kit's documentation gives no module
    frames)."""
    mount = np.asarray(mount_angle_rad, dtype=float).reshape(-1)
    c, s = np.cos(mount), np.sin(mount)
    rot = np.zeros((len(mount), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    return rot


def valid_orientations(orientation_wxyz: np.ndarray) -> np.ndarray:
    """(k,) bool: the quaternion is finite and of norm > 0.5 (a module that reports none sends
    NaN or zeros)."""
    q = np.asarray(orientation_wxyz, dtype=float).reshape(-1, 4)
    finite = np.all(np.isfinite(q), axis=1)
    norm = np.linalg.norm(np.where(finite[:, None], q, 0.0), axis=1)
    return finite & (norm > 0.5)


def tilt_from_modules(
    orientation_wxyz: np.ndarray, body_from_module: np.ndarray
) -> tuple[float, float, np.ndarray]:
    """Roll and pitch (rad, ZYX) of the body and the world's up direction in the body frame.

    orientation_wxyz (k, 4): each module's orientation, module to its own world frame (z up,
    any yaw reference). body_from_module (k, 3, 3): each module's frame to the body frame.
    For each valid module (`valid_orientations`) the world's up in the module frame,
    R_module^T e_z (the third row of R_module), is turned into the body frame; their mean,
    normalised, is up_body = R_body^T e_z = (-sin p, sin r cos p, cos r cos p).

    Returns (nan, nan, [nan]*3) when no module is valid (or the up vectors cancel).
    """
    q = np.asarray(orientation_wxyz, dtype=float).reshape(-1, 4)
    to_body = np.asarray(body_from_module, dtype=float).reshape(-1, 3, 3)
    ok = valid_orientations(q)
    nan3 = np.full(3, np.nan)
    if not ok.any():
        return math.nan, math.nan, nan3
    q = q[ok] / np.linalg.norm(q[ok], axis=1, keepdims=True)
    w, x, y, z = q.T
    up_module = np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], 1)
    up = np.einsum("kij,kj->i", to_body[ok], up_module)
    norm = float(np.linalg.norm(up))
    if not norm > 1e-9:
        return math.nan, math.nan, nan3
    up = up / norm
    roll = math.atan2(up[1], up[2])
    pitch = math.atan2(-up[0], math.hypot(up[1], up[2]))
    return roll, pitch, up


def _mean_in_body(vec_module: np.ndarray, body_from_module: np.ndarray) -> np.ndarray:
    v = np.asarray(vec_module, dtype=float).reshape(-1, 3)
    to_body = np.asarray(body_from_module, dtype=float).reshape(-1, 3, 3)
    ok = np.all(np.isfinite(v), axis=1)
    if not ok.any():
        return np.full(3, np.nan)
    return np.einsum("kij,kj->ki", to_body[ok], v[ok]).mean(axis=0)


def gyro_to_body(gyro_module: np.ndarray, body_from_module: np.ndarray) -> np.ndarray:
    """(3,) body-frame angular velocity: the mean of each module's rate (k, 3), turned into the
    body frame by body_from_module (k, 3, 3). Rows with a non-finite entry are left out; all
    NaN when none is left. The base modules are rigid with the chassis, so each one measures
    the body's rate in its own frame."""
    return _mean_in_body(gyro_module, body_from_module)


def accel_to_body(accel_module: np.ndarray, body_from_module: np.ndarray) -> np.ndarray:
    """(3,) body-frame specific force, the same mean as `gyro_to_body` (the modules sit a few
    cm from the body origin; their centripetal terms are not corrected)."""
    return _mean_in_body(accel_module, body_from_module)


@dataclass
class YawIntegrator:
    """The body's yaw from its body-frame rate, integrated.

    The ZYX Euler yaw rate is yaw_dot = (sin(roll) w_y + cos(roll) w_z) / cos(pitch), taken at
    each new sample over the time since the previous one. The yaw starts at 0: it is relative
    to the start, and drifts with the gyro's bias (a bias b rad/s drifts b t rad, e.g.
    0.1 deg/s gives 6 deg per minute). It is not wrapped (continuous through +-pi).

    - the first sample only sets the stamp;
    - a stamp not after the last one adds nothing (an earlier one becomes the new reference,
      e.g. after a clock reset);
    - a gap longer than `max_gap_s` is not integrated (the rate over it is unknown) and is
      counted in `gaps`;
    - a non-finite rate, tilt or stamp adds nothing and is counted in `invalid`.

    Undefined at pitch +-90 deg (gimbal lock), far outside what the hexapod reaches.
    """

    yaw_rad: float = 0.0
    last_stamp_s: float | None = None
    max_gap_s: float = 0.1
    gaps: int = 0
    invalid: int = 0

    def update(self, gyro_body_rad_s, roll: float, pitch: float, stamp_s: float) -> float:
        stamp = float(stamp_s)
        if not math.isfinite(stamp):
            self.invalid += 1
            return self.yaw_rad
        last, dt = self.last_stamp_s, 0.0
        if last is not None:
            dt = stamp - last
            if dt == 0.0:
                return self.yaw_rad  # the same sample again
        self.last_stamp_s = stamp
        if last is None or dt < 0.0:
            return self.yaw_rad
        if dt > self.max_gap_s:
            self.gaps += 1
            return self.yaw_rad
        w = np.asarray(gyro_body_rad_s, dtype=float).reshape(3)
        yaw_dot = (math.sin(roll) * w[1] + math.cos(roll) * w[2]) / math.cos(pitch)
        if not math.isfinite(yaw_dot):
            self.invalid += 1
            return self.yaw_rad
        self.yaw_rad += yaw_dot * dt
        return self.yaw_rad

    def reset(self, yaw_rad: float = 0.0) -> None:
        """Start again from `yaw_rad`; the next sample only sets the stamp."""
        self.yaw_rad, self.last_stamp_s = float(yaw_rad), None


def body_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(4,) (w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll), body to world."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
    )
