"""Rotation matrices from the driver interface's (w, x, y, z) quaternions.

`quat_matrix` is compiled and takes the four components as floats, so the compiled kernels
(the feed-forward's gravity frame) and Python callers (`quat_to_matrix`) share one formula and
numba sees a single type signature whatever array the quaternion came in.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def quat_matrix(w, x, y, z):  # pragma: no cover
    """(3, 3) rotation of the unit quaternion w + x i + y j + z k (body to world)."""
    r = np.empty((3, 3))
    r[0, 0], r[0, 1], r[0, 2] = 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)
    r[1, 0], r[1, 1], r[1, 2] = 2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)
    r[2, 0], r[2, 1], r[2, 2] = 2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)
    return r


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(3, 3) rotation from a (w, x, y, z) unit quaternion."""
    w, x, y, z = (float(c) for c in q)
    return quat_matrix(w, x, y, z)
