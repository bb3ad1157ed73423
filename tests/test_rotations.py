"""Quaternion to rotation matrix (rotations.py) against scipy's Rotation."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from daisy_runtime.core.rotations import quat_to_matrix


def test_quat_to_matrix_is_scipy_s_rotation():
    rng = np.random.default_rng(11)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        expect = Rotation.from_quat(q[[1, 2, 3, 0]]).as_matrix()
        np.testing.assert_allclose(quat_to_matrix(q), expect, atol=1e-12)
    # any sequence of four numbers, read-only or not, gives the same matrix
    q = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    ro = q.copy()
    ro.setflags(write=False)
    np.testing.assert_array_equal(quat_to_matrix(ro), quat_to_matrix(tuple(q)))
