"""Quasi-static load sharing: how much weight each grounded foot carries, and the joint efforts
that carry it (the feed-forward effort HEBI's kit sends with its position commands).

The body is treated as quasi-static and purely kinematic, as in the paper (Section IV-B).
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.constants import GRAVITY_MPS2
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import (
    LegGeometry,
    fk_jacobian_kernel,
    foot_jacobian,
    leg_reach,
    paper_from_actuator_kernel,
)
from daisy_runtime.core.rotations import quat_matrix


@kernel()
def load_share(theta2_raw, c_y, band_rad):
    """How much of its stance load each leg should take (6,), 0 (swing) .. 1 (stance), from
    the oscillators' theta2_raw (6,) and ground levels c_y (6,) rad (compiled).

    The CPG hands the load from one tripod to the other in an instant (the ground clamp at
    theta2 = c_y); real servos lag, so the feed-forward load ramps over +-band_rad of the
    oscillator around the ground level: both tripods carry half at the crossing.
    """
    return np.clip((band_rad - (theta2_raw - c_y)) / (2.0 * band_rad), 0.0, 1.0)


def support_forces(
    feet_xy_m: np.ndarray, share: np.ndarray, com_xy_m: np.ndarray, weight_n: float
) -> np.ndarray:
    """Vertical ground reaction (6,) N on each foot that balances the weight at com_xy_m.

    Force and moment balance about the centre of mass (three equations), minimising
    sum(f_i^2 / share_i): feet with share 0 carry nothing, partly loaded feet little. The
    closed form is f = D A^T (A D A^T)^-1 b with D = diag(share). A centre of mass outside the
    support polygon asks for a negative force somewhere: those are clipped to zero and the rest
    rescaled to carry the weight (the robot would tip; Eq. 14's body pose correction avoids it).
    """
    return _support_forces(
        np.ascontiguousarray(feet_xy_m, dtype=float),
        np.ascontiguousarray(share, dtype=float),
        float(com_xy_m[0]),
        float(com_xy_m[1]),
        float(weight_n),
    )


@kernel()
def _support_forces(feet_xy, share, com_x, com_y, weight):
    n = share.shape[0]
    forces = np.zeros(n)
    if not np.any(share > 0):
        return forces
    a = np.empty((3, n))  # force and moment balance about the CoM
    for i in range(n):
        a[0, i], a[1, i], a[2, i] = 1.0, feet_xy[i, 0] - com_x, feet_xy[i, 1] - com_y
    ad = a * share
    gram = ad @ a.T
    b = np.array([weight, 0.0, 0.0])
    if abs(np.linalg.det(gram)) > 1e-12 * max(1.0, np.abs(gram).max()) ** 3:
        f = ad.T @ np.linalg.solve(gram, b)
    else:  # fewer than three loaded feet, or collinear ones
        f = ad.T @ (np.linalg.pinv(gram) @ b)
    if np.any(f < 0) or abs(f.sum() - weight) > 1e-6 * weight:
        f = np.maximum(f, 0.0)
        total = f.sum()
        f = f * (weight / total) if total > 0 else share * (weight / share.sum())
    return f


def feed_forward_efforts(
    geom: LegGeometry,
    theta: np.ndarray,
    vertical_forces_n: np.ndarray,
    thigh_kg: float,
    shin_kg: float,
    down_b: np.ndarray | None = None,
) -> np.ndarray:
    """HEBI joint efforts (6, 3) N m that push each foot down with the given forces and hold
    the legs' own weight.

    Leg equilibrium: tau = dV/dtheta - J^T f_ground, with f_ground the ground reaction (along
    -down_b, the body-frame direction of gravity; straight down the body's z when not given),
    J the foot Jacobian and V the potential energy of the thigh and shin (masses lumped at their
    link midpoints, taken along the body's z). Converted to HEBI module angles by the per-joint
    sign of the mapping.
    """
    down = np.array([0.0, 0.0, -1.0]) if down_b is None else np.asarray(down_b, dtype=float)
    theta = np.ascontiguousarray(theta, dtype=float)
    return _efforts(
        foot_jacobian(geom, theta),
        theta,
        np.asarray(vertical_forces_n, dtype=float),
        down,
        geom.joint_signs,
        geom.upper_link_m,
        geom.lower_link_m,
        thigh_kg,
        shin_kg,
    )


@kernel()
def _efforts(jac, theta, forces, down, signs, l2, l3, thigh, shin):
    n = theta.shape[0]
    tau = np.empty((n, 3))
    for i in range(n):
        for j in range(3):  # tau_j = d foot / d q_j . f, f the force the foot applies
            tau[i, j] = (
                signs[i, j]
                * forces[i]
                * (jac[i, 0, j] * down[0] + jac[i, 1, j] * down[1] + jac[i, 2, j] * down[2])
            )
        t2, t3 = theta[i, 1], theta[i, 2]
        dz_elbow = l2 * np.cos(t2)  # d z_elbow / d theta2
        dz_foot2 = leg_reach(t2, t3, l2, l3)  # d z_foot / d theta2
        dz_foot3 = -l3 * np.cos(t2 + t3)  # d z_foot / d theta3
        dv2 = GRAVITY_MPS2 * (thigh * 0.5 * dz_elbow + shin * 0.5 * (dz_elbow + dz_foot2))
        dv3 = GRAVITY_MPS2 * shin * 0.5 * dz_foot3
        tau[i, 1] += dv2 * signs[i, 1]  # d theta / d q
        tau[i, 2] += dv3 * signs[i, 2]
    return tau


def feed_forward(
    geom: LegGeometry,
    q_measured: np.ndarray,
    share: np.ndarray,
    orientation_wxyz: np.ndarray | None,
    com_xy_m: np.ndarray,
    weight_n: float,
    thigh_kg: float,
    shin_kg: float,
) -> np.ndarray:
    """The 50 Hz task's feed-forward efforts (18,) N m in one compiled call: weight support
    (`support_forces`) through the measured pose q_measured (18,) HEBI rad, in the gravity
    frame when the IMU's orientation (w, x, y, z) is given (the CoM projected along gravity,
    each foot pushing along gravity: a pitched body's downhill legs carry more), and the leg
    efforts that carry it (`feed_forward_efforts`)."""
    use_imu = orientation_wxyz is not None
    quat = np.asarray(orientation_wxyz if use_imu else (1.0, 0.0, 0.0, 0.0), dtype=float)
    q = np.ascontiguousarray(q_measured, dtype=float).reshape(-1, 3)
    return feed_forward_kernel(
        q,
        np.ascontiguousarray(share, dtype=float),
        quat,
        use_imu,
        float(com_xy_m[0]),
        float(com_xy_m[1]),
        float(weight_n),
        float(thigh_kg),
        float(shin_kg),
        geom.mount_angle_rad,
        geom.joint_signs,
        *geom.kernel_args,
    ).reshape(-1)


@kernel()
def feed_forward_kernel(
    q,
    share,
    quat,
    use_imu,
    com_x,
    com_y,
    weight,
    thigh,
    shin,
    gamma,
    signs,
    base_x,
    base_y,
    side,
    f,
    l2,
    l3,
    z0,
):
    theta = paper_from_actuator_kernel(q, gamma, side)
    feet, jac = fk_jacobian_kernel(theta, base_x, base_y, side, f, l2, l3, z0)
    com = np.array([com_x, com_y, 0.0])
    down = np.array([0.0, 0.0, -1.0])
    if use_imu:
        r = quat_matrix(quat[0], quat[1], quat[2], quat[3])
        yaw = np.arctan2(r[1, 0], r[0, 0])  # keep roll and pitch only
        c, s = np.cos(yaw), np.sin(yaw)
        tilt = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]) @ r
        feet = feet @ tilt.T
        com = tilt @ com
        down = tilt.T @ down
    forces = _support_forces(np.ascontiguousarray(feet[:, :2]), share, com[0], com[1], weight)
    return _efforts(jac, theta, forces, down, signs, l2, l3, thigh, shin)
