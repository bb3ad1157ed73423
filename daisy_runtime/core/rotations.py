"""Rotations, one module: quaternions (w, x, y, z, as the driver interface has them), matrices,
yaw and Euler angles.

`quat_matrix` is compiled and takes the four components as floats, so the compiled kernels
(the feed-forward's gravity frame) and Python callers (`quat_to_matrix`) share one formula and
numba sees a single type signature whatever array the quaternion came in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from daisy_runtime.core.kernels import kernel


@kernel()
def quat_matrix(w, x, y, z):
    """(3, 3) rotation of the unit quaternion w + x i + y j + z k (body to world)."""
    r = np.empty((3, 3))
    r[0, 0], r[0, 1], r[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r[1, 0], r[1, 1], r[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r[2, 0], r[2, 1], r[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return r


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation from a (w, x, y, z) unit quaternion."""
    w, x, y, z = np.asarray(q, dtype=np.float64).tolist()
    return quat_matrix(w, x, y, z)


def yaw_of(q: np.ndarray) -> float:
    """Yaw (rad) of a (w, x, y, z) quaternion: the heading of its x axis about z."""
    w, x, y, z = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def yaw_quat(yaw: float) -> np.ndarray:
    """(4,) the rotation by yaw (rad) about z."""
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


@kernel()
def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(4,) the Hamilton product a b of two (w, x, y, z) quaternions ((4,) float arrays)."""
    w1, x1, y1, z1 = a[0], a[1], a[2], a[3]
    w2, x2, y2, z2 = b[0], b[1], b[2], b[3]
    out = np.empty(4)
    out[0] = w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2
    out[1] = w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2
    out[2] = w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2
    out[3] = w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2
    return out


# Rotations through scipy (well tested, handles the near-singular cases); quaternions here are
# (w, x, y, z) as in the driver interface, scipy's are (x, y, z, w).
def unit_quat_to_matrix(q_wxyz: Sequence[float]) -> np.ndarray:
    """(3, 3) rotation of a quaternion (w, x, y, z), normalised first (a sensor's)."""
    w, x, y, z = q_wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def matrix_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of a (3, 3) rotation matrix."""
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    out = np.array([w, x, y, z])
    return -out if out[0] < 0 else out


def euler_zyx(r: np.ndarray) -> tuple[float, float, float]:
    """(roll, pitch, yaw) rad of a rotation R = Rz(yaw) Ry(pitch) Rx(roll)."""
    yaw, pitch, roll = Rotation.from_matrix(r).as_euler("ZYX")
    return float(roll), float(pitch), float(yaw)


def matrix_from_euler_zyx(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """(3, 3) rotation Rz(yaw) Ry(pitch) Rx(roll)."""
    return Rotation.from_euler("ZYX", [yaw, pitch, roll]).as_matrix()
