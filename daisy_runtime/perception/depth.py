"""Depth images to points: one deprojection and one validity rule for every consumer.

A pixel is valid when its depth is finite and positive (0 is the camera's "no return"). Points
leave in the camera's optical frame (x right, y down, z forward, m) or, through the mount and
the body pose, in the world, with the points on the robot's own legs dropped.
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import forward_kinematics, paper_from_actuator
from daisy_runtime.messages import DepthFrame

SELF_FILTER_M = 0.06  # points closer than this to a leg segment are the robot itself
_NO_SEGMENTS = np.zeros((0, 3))


def leg_segments_body(geom, q_hebi: np.ndarray, mount_height_m: float, shoulder_m: float):
    """(6, 3, 3) body-frame points hip (joint 2), elbow (joint 3) and foot of each leg."""
    theta = paper_from_actuator(geom, q_hebi.reshape(6, 3))
    feet = forward_kinematics(geom, theta)
    t1, t2 = theta[:, 0], theta[:, 1]
    base = geom.base_xy_m
    hip = np.column_stack([base, np.full(6, mount_height_m + shoulder_m)])
    r = geom.upper_link_m * np.cos(t2)
    elbow_u, elbow_v = r * np.sin(t1), r * np.cos(t1)
    elbow = np.column_stack(
        [
            base[:, 0] - elbow_u,
            base[:, 1] + geom.side * elbow_v,
            hip[:, 2] + geom.upper_link_m * np.sin(t2),
        ]
    )
    return np.stack([hip, elbow, feet], axis=1)


@kernel(nogil=True)
def cloud_to_world(depth, fx, fy, cx, cy, body_from_camera, rot, pos, seg_a, seg_b, reach):
    """A depth image (h, w) m (0: no return) to world points (m, 3): deprojected through the
    pinhole intrinsics (`DepthFrame.points`), to the body frame by body_from_camera (4, 4),
    points within `reach` of a leg segment seg_a[k]-seg_b[k] (body frame) dropped
    (the nearest point of each segment), to the world by rot (3, 3) and pos (3,). Compiled:
    ~100k points per frame."""
    h, w = depth.shape
    out = np.empty((h * w, 3))
    r = body_from_camera
    n_seg = seg_a.shape[0]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)  # the legs' bounding box, grown by reach
    for s in range(n_seg):
        for j in range(3):
            lo[j] = min(lo[j], seg_a[s, j], seg_b[s, j])
            hi[j] = max(hi[j], seg_a[s, j], seg_b[s, j])
    lo -= reach
    hi += reach
    m = 0
    for v in range(h):
        for u in range(w):
            z = float(depth[v, u])
            if not (z > 0.0 and z < np.inf):  # no return (0), or a NaN or inf pixel
                continue
            x, y = (u - cx) * z / fx, (v - cy) * z / fy
            b0 = r[0, 0] * x + r[0, 1] * y + r[0, 2] * z + r[0, 3]
            b1 = r[1, 0] * x + r[1, 1] * y + r[1, 2] * z + r[1, 3]
            b2 = r[2, 0] * x + r[2, 1] * y + r[2, 2] * z + r[2, 3]
            if (lo[0] <= b0 <= hi[0]) and (lo[1] <= b1 <= hi[1]) and (lo[2] <= b2 <= hi[2]):
                mine = False
                for s in range(n_seg):  # nearest point of the segment, clamped to its ends
                    d0 = seg_b[s, 0] - seg_a[s, 0]
                    d1 = seg_b[s, 1] - seg_a[s, 1]
                    d2 = seg_b[s, 2] - seg_a[s, 2]
                    p0, p1, p2 = b0 - seg_a[s, 0], b1 - seg_a[s, 1], b2 - seg_a[s, 2]
                    t = (p0 * d0 + p1 * d1 + p2 * d2) / max(d0 * d0 + d1 * d1 + d2 * d2, 1e-12)
                    t = min(max(t, 0.0), 1.0)
                    e0, e1, e2 = p0 - t * d0, p1 - t * d1, p2 - t * d2
                    if e0 * e0 + e1 * e1 + e2 * e2 <= reach * reach:
                        mine = True
                        break
                if mine:
                    continue
            for j in range(3):
                out[m, j] = rot[j, 0] * b0 + rot[j, 1] * b1 + rot[j, 2] * b2 + pos[j]
            m += 1
    return out[:m]


def camera_points(frame: DepthFrame) -> np.ndarray:
    """(N, 3) the frame's valid points in its optical frame, m, row by row."""
    k = frame.intrinsics
    return cloud_to_world(
        frame.depth_m,
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        np.eye(4),
        np.eye(3),
        np.zeros(3),
        _NO_SEGMENTS,
        _NO_SEGMENTS,
        0.0,
    )
