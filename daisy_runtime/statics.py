"""Quasi-static load sharing: how much weight each grounded foot carries, and the joint efforts
that carry it (the feed-forward effort HEBI's kit sends with its position commands).

The body is treated as quasi-static and purely kinematic, as in the paper (Section IV-B).
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.kinematics import LegGeometry, actuator_jacobian, horizontal_reach

GRAVITY_MPS2 = 9.81


def load_share(theta2_raw: np.ndarray, c_y: np.ndarray, band_rad: float) -> np.ndarray:
    """How much of its stance load each leg should take (6,), 0 (swing) .. 1 (stance).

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
    forces = np.zeros(len(share))
    if not np.any(share > 0):
        return forces
    rel = feet_xy_m - com_xy_m
    a = np.vstack([np.ones(len(share)), rel[:, 0], rel[:, 1]])  # (3, 6)
    b = np.array([weight_n, 0.0, 0.0])
    ad = a * share
    gram = ad @ a.T
    try:
        f = ad.T @ np.linalg.solve(gram, b)
    except np.linalg.LinAlgError:  # fewer than three loaded feet, or collinear ones
        f = ad.T @ (np.linalg.pinv(gram) @ b)
    if np.any(f < 0) or abs(f.sum() - weight_n) > 1e-6 * weight_n:
        f = np.clip(f, 0.0, None)
        total = f.sum()
        f = f * (weight_n / total) if total > 0 else share * (weight_n / share.sum())
    forces[:] = f
    return forces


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
    f = vertical_forces_n[:, None] * down[None, :]  # the force each foot applies to the ground
    tau = np.einsum("lij,li->lj", actuator_jacobian(geom, theta), f)
    t2, t3 = theta[:, 1], theta[:, 2]
    dz_elbow = geom.upper_link_m * np.cos(t2)  # d z_elbow / d theta2
    dz_foot2 = horizontal_reach(geom, t2, t3)  # d z_foot / d theta2
    dz_foot3 = -geom.lower_link_m * np.cos(t2 + t3)  # d z_foot / d theta3
    dv2 = GRAVITY_MPS2 * (thigh_kg * 0.5 * dz_elbow + shin_kg * 0.5 * (dz_elbow + dz_foot2))
    dv3 = GRAVITY_MPS2 * shin_kg * 0.5 * dz_foot3
    signs = geom.joint_signs  # d theta / d q
    tau[:, 1] += dv2 * signs[:, 1]
    tau[:, 2] += dv3 * signs[:, 2]
    return tau
