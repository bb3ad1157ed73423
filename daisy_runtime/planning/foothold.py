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

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from daisy_runtime.core.cpg import CpgParameters
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import LegGeometry, elbow_theta3, foot_point
from daisy_runtime.core.locomotion import level_offset, swing_track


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
    yaw_rate_rad_s: float = 0.0,
) -> Prediction:
    """Eq. 8: play each swing leg's limit cycle forward from its phase psi to the end of the
    swing (psi = pi), through the elbow IK and forward kinematics, with the body moving at
    constant velocity (quasi-static, purely kinematic, as the paper assumes), and intersect the
    foot's path with the elevation map `height_at(x, y)` (world, NaN where unknown); turning
    at yaw_rate_rad_s (steering), the body's path is the twist's arc. The track
    moves from track_lift_m to track_land_m over the swing, as the gait task moves it
    (`swing_track`).
    `geom_k` is the six legs tiled `samples` times (`tiled_legs`), so that every sample of
    every leg is one row of the vectorised IK and FK.

    The descending half of the swing (psi >= pi/2) is searched for the first sample whose
    foot bottom reaches the mapped ground; between samples the crossing is interpolated.
    """
    start = np.where(swing, psi, np.pi)
    path, dt, psi_k = _swing_paths(
        params.as_array(),
        np.ascontiguousarray(start, dtype=float),
        np.ascontiguousarray(omega, dtype=float),
        np.asarray(track_lift_m, float),
        np.asarray(track_land_m, float),
        foot_dz_m is not None,
        0.0 if foot_dz_m is None else float(foot_dz_m),
        np.asarray(position_m, float),
        np.ascontiguousarray(rotation, dtype=float),
        np.asarray(velocity_body_mps, float),
        float(yaw_rate_rad_s),
        samples,
        *geom_k.kernel_args,
    )
    ground = height_at(path[..., 0], path[..., 1])
    xy, t_td, has_hit = _first_contact(
        path, dt, psi_k, ground, np.asarray(swing, np.bool_), float(foot_radius_m)
    )
    return Prediction(
        foothold_xy_m=xy,
        touchdown_in_s=t_td,
        path_m=np.where(swing[:, None, None], path, np.nan),
        on_map=has_hit,
    )


@kernel()
def _first_contact(path, dt, psi_k, ground, swing, foot_radius):
    """Where each swing leg's path first meets the mapped ground in the descending half of the
    swing (psi >= pi/2; between samples the crossing is interpolated), else the swing's end:
    footholds (n, 2) m and times to touchdown (n,) s (NaN for stance legs), and whether the
    ground was met (n,)."""
    n, samples = dt.shape
    xy = np.full((n, 2), np.nan)
    t_td = np.full(n, np.nan)
    met = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        if not swing[i]:
            continue
        k = samples - 1
        for j in range(samples):
            clear = path[i, j, 2] - foot_radius - ground[i, j]  # NaN where unknown
            if psi_k[i, j] >= np.pi / 2 and clear <= 0.0:
                k, met[i] = j, True
                break
        k0 = max(k - 1, 0)
        c0 = path[i, k0, 2] - foot_radius - ground[i, k0]
        c1 = path[i, k, 2] - foot_radius - ground[i, k]
        w = 1.0
        if met[i] and k > 0 and c0 > 0:
            w = c0 / (c0 - c1) if c0 != c1 else c0
        if not np.isfinite(w):
            w = 1.0
        w = min(max(w, 0.0), 1.0)
        for d in range(2):
            xy[i, d] = path[i, k0, d] + w * (path[i, k, d] - path[i, k0, d])
        t_td[i] = dt[i, k0] + w * (dt[i, k] - dt[i, k0])
    return xy, t_td, met


@kernel()
def _swing_paths(
    p,
    start,
    omega,
    lift,
    land,
    level,
    foot_dz,
    pos,
    rot,
    vel,
    yaw_rate,
    samples,
    base_x,
    base_y,
    side,
    f,
    l2,
    l3,
    z0,
):
    """Eq. 8's foot paths, compiled: for each leg from phase start[i] to pi in `samples` steps,
    the joint commands the gait task will send at those phases (the ground clamp, the swing
    track `swing_track`, the level offset `level_ground_offset` when `level`, the elbow IK),
    the foot by forward kinematics, moved with the body at vel (body frame) turning at
    yaw_rate (rad/s) for the time to each sample (`_moved`), in the world (rotation rot,
    position pos). Geometry rows are the tiled legs
    (sample-major). Returns path (n, K, 3) m, dt (n, K) s, psi (n, K) rad."""
    n = start.shape[0]
    path = np.empty((n, samples, 3))
    dt = np.empty((n, samples))
    psi_k = np.empty((n, samples))
    for i in range(n):
        a, b, c_x, c_y = p[0, i], p[1, i], p[2, i], p[3, i]
        w = max(omega[i], 1e-6)
        for k in range(samples):
            row = k * n + i
            psi = start[i] + (np.pi - start[i]) * (k / (samples - 1) if samples > 1 else 0.0)
            psi_k[i, k] = psi
            t1 = a * np.cos(psi) + c_x
            t2 = max(b * np.sin(psi) + c_y, c_y)
            track = swing_track(lift[i], land[i], psi)
            v = side[row] * (track - base_y[row])
            if level:
                t2 += level_offset(t1, c_x, v, f, foot_dz, l2, l3)
            t3 = elbow_theta3(t1, t2, v, f, l2, l3)[0]
            x, y, z = foot_point(t1, t2, t3, base_x[row], base_y[row], side[row], f, l2, l3, z0)
            dt[i, k] = (psi - start[i]) / w  # s until this sample
            bx, by, bz = _moved(x, y, z, vel, yaw_rate, dt[i, k])
            for j in range(3):
                path[i, k, j] = rot[j, 0] * bx + rot[j, 1] * by + rot[j, 2] * bz + pos[j]
    return path, dt, psi_k


@kernel()
def _moved(x, y, z, vel, yaw_rate, t):
    """A body-frame point (m) seen from where the body will be after t (s) of the twist (vel
    body frame m/s, yaw_rate rad/s), in the body frame of now: the arc, or the line at 0."""
    if yaw_rate == 0.0:
        return x + t * vel[0], y + t * vel[1], z + t * vel[2]
    c, s = np.cos(yaw_rate * t), np.sin(yaw_rate * t)
    dx = (vel[0] * s - vel[1] * (1.0 - c)) / yaw_rate
    dy = (vel[0] * (1.0 - c) + vel[1] * s) / yaw_rate
    return c * x - s * y + dx, s * x + c * y + dy, z + t * vel[2]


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
    step_w = -limits.zeta * np.where(np.isfinite(grad_world), grad_world, 0.0)
    norm = np.hypot(step_w[:, 0], step_w[:, 1])
    clipped = norm > limits.max_step_m
    scale = np.where(clipped, limits.max_step_m / np.maximum(norm, 1e-12), 1.0)
    step_w = step_w * scale[:, None]
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    step_b = np.stack(
        [c * step_w[:, 0] + s * step_w[:, 1], -s * step_w[:, 0] + c * step_w[:, 1]], 1
    )
    return step_b, clipped


ESCAPE_GRID_M = 0.02  # spacing of the offsets the local-optimum fallback tries (m)


def escape_candidates(
    clearance,
    xy_w: np.ndarray,
    offset_b: np.ndarray,
    legs: np.ndarray,
    yaw_rad: float,
    max_offset_m: tuple[float, float],
    required_m: float,
    spacing_m: float = ESCAPE_GRID_M,
) -> list[np.ndarray]:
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


@kernel()
def _triangle_edges(pts):
    """Outward unit normals (3, 2) and offsets (3,) of a triangle's edges, n . p + o <= 0
    inside (as `ConvexHull.equations`); ok False when it is degenerate."""
    ax, ay = pts[0, 0], pts[0, 1]
    area2 = (pts[1, 0] - ax) * (pts[2, 1] - ay) - (pts[1, 1] - ay) * (pts[2, 0] - ax)
    scale = max(pts[:, 0].max() - pts[:, 0].min(), pts[:, 1].max() - pts[:, 1].min(), 1e-12)
    normal, offset = np.zeros((3, 2)), np.zeros(3)
    if abs(area2) <= 1e-9 * scale * scale:
        return normal, offset, False
    order = (0, 1, 2) if area2 > 0 else (2, 1, 0)  # counter-clockwise
    for e in range(3):
        i, j = order[e], order[(e + 1) % 3]
        dx, dy = pts[j, 0] - pts[i, 0], pts[j, 1] - pts[i, 1]
        length = np.sqrt(dx * dx + dy * dy)
        normal[e, 0], normal[e, 1] = dy / length, -dx / length
        offset[e] = -(normal[e, 0] * pts[i, 0] + normal[e, 1] * pts[i, 1])
    return normal, offset, True


@kernel()
def _shift_interval(normal, offset, com, margin):
    """Eq. 14's Delta R from the polygon's half-planes n . p + o <= 0: the shift r along x
    nearest 0 with n . (c + (r, 0)) + o <= -margin for every edge; (r, ok)."""
    lo, hi = -np.inf, np.inf
    for e in range(normal.shape[0]):
        nx = normal[e, 0]
        b = -margin - offset[e] - (normal[e, 0] * com[0] + normal[e, 1] * com[1])
        if abs(nx) < 1e-12:
            if b < 0:
                return 0.0, False  # an edge parallel to x the CoM cannot reach along x
        elif nx > 0:
            hi = min(hi, b / nx)
        else:
            lo = max(lo, b / nx)
    if lo > hi:
        return 0.0, False
    return min(max(0.0, lo), hi), True


def body_shift_needed(
    support_xy_b: np.ndarray, com_xy_b: np.ndarray, margin_m: float
) -> float | None:
    """Eq. 14's Delta R: the smallest shift of the body along its x axis (m) that puts the CoM
    at least margin_m inside the support polygon (the convex hull of support_xy_b, body frame).
    0 when it is already inside; None when no shift along x can (degenerate or too narrow)."""
    pts = support_xy_b[np.all(np.isfinite(support_xy_b), axis=1)]
    if len(pts) < 3:
        return None
    if len(pts) == 3:  # a tripod's landing legs: the triangle is its own hull (~10x faster)
        normal, offset, ok = _triangle_edges(np.ascontiguousarray(pts, dtype=float))
        if not ok:
            return None
    else:
        try:
            hull = ConvexHull(pts)
        except QhullError:
            return None
        normal = np.ascontiguousarray(hull.equations[:, :2])
        offset = np.ascontiguousarray(hull.equations[:, 2])
    shift, ok = _shift_interval(normal, offset, np.asarray(com_xy_b, float), float(margin_m))
    return float(shift) if ok else None
