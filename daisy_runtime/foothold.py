"""Foothold prediction (Eq. 8), correction (Eq. 9-13) and body pose correction (Eq. 14).

Frames: the map and the field are in the odometry (world) frame; body-frame quantities use
x forward, y left. A leg's stroke is set in its track frame (kinematics.py): u backward along the
track from the joint-1 axis, the track at body-frame y = d_i. Moving a foothold forward by dX
(body frame) moves the stroke's back end by -dX in u; sideways by dY moves the track to d_i + dY.

Signs. Eq. 9 writes Delta X = zeta dP/dX and Eq. 11 adds it to m, the stroke's end measured in
the paper's backward-positive angles: together they move the foothold down the potential. Here
the foothold moves by -zeta grad P in the world (descent), which is the same thing stated in one
frame.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from daisy_runtime.cpg import CpgParameters
from daisy_runtime.kinematics import LegGeometry, elbow_ik, forward_kinematics
from daisy_runtime.locomotion import level_ground_offset, swing_track


@dataclass(frozen=True)
class Prediction:
    """Predicted touchdowns of the swing legs (world frame). Arrays (6, ...)."""

    foothold_xy_m: np.ndarray  # (6, 2), NaN for stance legs
    touchdown_in_s: np.ndarray  # (6,) time to touchdown, NaN for stance legs
    path_m: np.ndarray  # (6, K, 3) predicted foot centre path, NaN for stance legs
    on_map: np.ndarray  # (6,) bool: the path met the mapped ground (else: the swing's end)


def body_to_world(points_b: np.ndarray, position: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    return points_b @ rotation.T + position


def predict_footholds(
    geom_k: LegGeometry,
    params: CpgParameters,
    psi: np.ndarray,
    omega: np.ndarray,
    swing: np.ndarray,
    track_lift_m: np.ndarray,
    track_land_m: np.ndarray,
    foot_dz_m: float | None,
    position_m: np.ndarray,
    rotation: np.ndarray,
    velocity_body_mps: np.ndarray,
    height_at,
    foot_radius_m: float,
    samples: int = 16,
) -> Prediction:
    """Eq. 8: play each swing leg's limit cycle forward from its phase psi to the end of the
    swing (psi = pi), through the elbow IK and forward kinematics, with the body moving at
    constant velocity (quasi-static, purely kinematic, as the paper assumes), and intersect the
    foot's path with the elevation map `height_at(x, y)` (world, NaN where unknown). The track
    moves from track_lift_m to track_land_m over the swing, as the gait task moves it
    (`swing_track`).
    `geom_k` is the six legs tiled `samples` times (`tiled_legs`), so that every sample of
    every leg is one row of the vectorised IK and FK.

    The descending half of the swing (psi >= pi/2) is searched for the first sample whose
    foot bottom reaches the mapped ground; between samples the crossing is interpolated.
    """
    n = len(psi)
    frac = np.linspace(0.0, 1.0, samples)  # (K,)
    start = np.where(swing, psi, np.pi)
    psi_k = start[:, None] + (np.pi - start)[:, None] * frac[None, :]  # (6, K)
    theta1 = params.a[:, None] * np.cos(psi_k) + params.c_x[:, None]
    theta2 = params.b[:, None] * np.sin(psi_k) + params.c_y[:, None]
    theta2 = np.maximum(theta2, params.c_y[:, None])
    # the joint commands the gait task will send at those phases (same IK, same level clamp)
    flat1, flat2 = theta1.T.reshape(-1), theta2.T.reshape(-1)  # sample-major, leg-minor
    track_k = swing_track(track_lift_m[:, None], track_land_m[:, None], psi_k).T.reshape(-1)
    if foot_dz_m is not None:
        flat2 = flat2 + level_ground_offset(
            geom_k, flat1, np.tile(params.c_x, samples), track_k, foot_dz_m
        )
    theta3 = elbow_ik(geom_k, flat1, flat2, track_k).theta3
    feet_b = forward_kinematics(geom_k, np.stack([flat1, flat2, theta3], axis=1))
    feet_b = feet_b.reshape(samples, n, 3).transpose(1, 0, 2)  # (6, K, 3)
    dt = (psi_k - start[:, None]) / np.maximum(omega, 1e-6)[:, None]  # s until each sample
    moved = dt[..., None] * velocity_body_mps  # body displacement, body frame (6, K, 3)
    path = body_to_world(feet_b + moved, position_m, rotation)
    ground = height_at(path[..., 0], path[..., 1])
    clearance = path[..., 2] - foot_radius_m - ground  # (6, K), NaN where unknown
    descending = psi_k >= np.pi / 2
    hit = descending & (clearance <= 0.0)
    has_hit = hit.any(axis=1) & swing
    k = np.where(has_hit, hit.argmax(axis=1), samples - 1)
    rows = np.arange(n)
    k0 = np.maximum(k - 1, 0)
    c0, c1 = clearance[rows, k0], clearance[rows, k]
    w = np.where(has_hit & (k > 0) & (c0 > 0), c0 / np.where(c0 - c1 == 0, 1, c0 - c1), 1.0)
    w = np.clip(np.nan_to_num(w, nan=1.0), 0.0, 1.0)
    xy = path[rows, k0, :2] + w[:, None] * (path[rows, k, :2] - path[rows, k0, :2])
    t_td = dt[rows, k0] + w * (dt[rows, k] - dt[rows, k0])
    nan = np.full(n, np.nan)
    return Prediction(
        foothold_xy_m=np.where(swing[:, None], xy, np.nan),
        touchdown_in_s=np.where(swing, t_td, nan),
        path_m=np.where(swing[:, None, None], path, np.nan),
        on_map=has_hit,
    )


def tiled_legs(geom: LegGeometry, times: int) -> LegGeometry:
    """The same six legs repeated `times` times (so every sample of every leg is one row)."""
    return replace(
        geom,
        mount_angle_rad=np.tile(geom.mount_angle_rad, times),
        mount_radius_m=np.tile(geom.mount_radius_m, times),
    )


@dataclass(frozen=True)
class CorrectionLimits:
    zeta: float  # gradient step of Eq. 9 (m^4: the field P is in 1/m^2, its gradient 1/m^3)
    max_step_m: float  # largest correction of one foothold per tick
    max_offset_m: tuple[float, float]  # largest accumulated |dX|, |dY| per swing


def correction_step(
    grad_world: np.ndarray, yaw_rad: float, limits: CorrectionLimits
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 9: one descent step -zeta grad P per swing leg, in the BODY frame (6, 2) m, and a mask
    of the legs whose step was clipped to `max_step_m`."""
    step_w = -limits.zeta * np.nan_to_num(grad_world)
    norm = np.linalg.norm(step_w, axis=1)
    clipped = norm > limits.max_step_m
    scale = np.where(clipped, limits.max_step_m / np.maximum(norm, 1e-12), 1.0)
    step_w = step_w * scale[:, None]
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    step_b = np.stack(
        [c * step_w[:, 0] + s * step_w[:, 1], -s * step_w[:, 0] + c * step_w[:, 1]], 1
    )
    return step_b, clipped


ESCAPE_GRID_M = 0.02  # spacing of the offsets the local-optimum fallback tries (m)


def escape_candidates(
    clearance, xy_w: np.ndarray, offset_b: np.ndarray, legs: np.ndarray, yaw_rad: float,
    max_offset_m: tuple[float, float], required_m: float, spacing_m: float = ESCAPE_GRID_M,
) -> list[np.ndarray]:  # fmt: skip
    """The fallback for a foothold stuck in a local optimum of Eq. 7 (the paper's Section VI
    names the problem: a descent that ends on an unsafe spot, at a bound or on a crest).

    For each leg in `legs` (mask (6,)), every offset on a `spacing_m` grid inside the bounds
    +-max_offset_m (body frame) is scored by the clearance(x, y) (m, to the nearest dangerous
    cell) of the foothold it would give: the prediction xy_w (6, 2, world) moved by the change
    of offset from offset_b (6, 2). Returns one array per leg (empty for legs not asked, or
    when nothing beats the present spot): candidate offsets (M, 2), best first. Candidates
    with at least `required_m` clearance come first, nearest to the present offset first;
    failing those, the ones that gain at least half a grid step of clearance, clearest first.
    """
    mx, my = max_offset_m
    gx = np.arange(-mx, mx + 1e-9, spacing_m)
    gy = np.arange(-my, my + 1e-9, spacing_m)
    grid = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)  # (M, 2) body frame
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    rot = np.array([[c, -s], [s, c]])
    out: list[np.ndarray] = [np.empty((0, 2)) for _ in range(len(xy_w))]
    for i in np.flatnonzero(legs):
        move_w = (grid - offset_b[i]) @ rot.T
        clear = clearance(xy_w[i, 0] + move_w[:, 0], xy_w[i, 1] + move_w[:, 1])
        here = float(clearance(xy_w[i, :1], xy_w[i, 1:])[0])
        dist = np.linalg.norm(grid - offset_b[i], axis=1)
        safe = clear >= required_m
        if safe.any():
            order = np.flatnonzero(safe)[np.argsort(dist[safe], kind="stable")]
        else:
            better = np.flatnonzero(clear >= here + 0.5 * spacing_m)
            order = better[np.lexsort((dist[better], -clear[better]))]
        out[i] = grid[order]
    return out


def body_shift_needed(
    support_xy_b: np.ndarray, com_xy_b: np.ndarray, margin_m: float
) -> float | None:
    """Eq. 14's Delta R: the smallest shift of the body along its x axis (m) that puts the CoM
    at least margin_m inside the support polygon (the convex hull of support_xy_b, body frame).
    0 when it is already inside; None when no shift along x can (degenerate or too narrow)."""
    pts = support_xy_b[np.all(np.isfinite(support_xy_b), axis=1)]
    if len(pts) < 3:
        return None
    try:
        hull = ConvexHull(pts)
    except QhullError:
        return None
    normal, offset = hull.equations[:, :2], hull.equations[:, 2]  # n . p + o <= 0 inside
    # n . (c + (r, 0)) + o <= -margin  ->  n_x r <= -margin - o - n . c
    rhs = -margin_m - offset - normal @ com_xy_b
    lo, hi = -np.inf, np.inf
    for nx, b in zip(normal[:, 0], rhs, strict=True):
        if abs(nx) < 1e-12:
            if b < 0:
                return None  # an edge parallel to x that the CoM cannot reach by moving in x
        elif nx > 0:
            hi = min(hi, b / nx)
        else:
            lo = max(lo, b / nx)
    if lo > hi:
        return None
    return float(np.clip(0.0, lo, hi))
