"""What each joint module's own IMU reads, from the bodies MuJoCo has just stepped.

A module's housing sits on a body (base modules on the chassis, shoulders on the hip, elbows on
the thigh) turned by a fixed rotation (its leg's mount angle): housing-to-world R = R_body
R_turn. Compiled: the 50 Hz task reads the modules' status every tick.
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.rotations import quat_mul


@kernel()
def module_imu(xquat, xmat, cvel, bodies, turn_quat, turn_mat, gravity):
    """(orientation (n, 4) wxyz housing to world, gyro (n, 3) rad/s, accelerometer (n, 3)
    m/s^2, housing frame) of n modules on bodies (n,) (body ids): xquat (nbody, 4), xmat
    (nbody, 9) and cvel (nbody, 6) MjData's (cvel rotational part first, world axes),
    turn_quat (n, 4) and turn_mat (n, 3, 3) each housing in its body, gravity (3,) m/s^2.
    The accelerometer reads the specific force at rest: the body's own acceleration is left
    out."""
    n = bodies.shape[0]
    quat, gyro, acc = np.empty((n, 4)), np.empty((n, 3)), np.empty((n, 3))
    for k in range(n):
        b = bodies[k]
        quat[k] = quat_mul(xquat[b], turn_quat[k])
        for i in range(3):
            g = w = 0.0
            for j in range(3):
                # R[j, i] of R_body R_turn: the housing's axis i in world axes, component j
                r = 0.0
                for m in range(3):
                    r += xmat[b, 3 * j + m] * turn_mat[k, m, i]
                w += r * cvel[b, j]
                g -= r * gravity[j]
            gyro[k, i], acc[k, i] = w, g
    return quat, gyro, acc
