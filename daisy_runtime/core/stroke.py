"""Eq. 10-11's stroke geometry as pure functions: the gait task and the planner both call them.

A stroke is (a, b, c_x, c_y) per leg (`kinematics.stroke_stack`): for foothold offsets
(dX, dY, body frame, m), a body shift (Eq. 14, m) and a stride, Eq. 11 gives the stroke's centre
c_x and half-amplitude a on the track d_i + dY_i. Arrays are (6,) per leg.

A stride other than the nominal s (steering, core/steering.py; negative walks backward) keeps
the stroke's centre where the nominal one has it: its back end moves by half the difference.
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.cpg import CpgParameters
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import elbow_theta3, stroke_parameters, stroke_stack


@kernel()
def stroke_reachable_kernel(u_back, stride, v, b, c_y, f, l2, l3, min_reach):
    # stride (n,) m
    """`reachable` compiled (the planner asks it for every step): the
    stroke's (c_x, a) (Eq. 10-11), the elbow IK at both ends on the ground and at the apex,
    the grounded foot's reach at both ends."""
    n = u_back.shape[0]
    ok = np.ones(n, dtype=np.bool_)
    for i in range(n):
        c_x, a = stroke_parameters(u_back[i], stride[i], v[i], f)
        for t1, t2 in ((c_x - a, c_y[i]), (c_x + a, c_y[i]), (c_x, c_y[i] + b[i])):
            ok[i] &= elbow_theta3(t1, t2, v[i], f, l2, l3)[1]
        for t1 in (c_x - a, c_x + a):
            ok[i] &= (v[i] - f * np.sin(t1)) / np.cos(t1) >= min_reach
    return ok


@kernel()
def stroke_now_kernel(
    phase,
    stance,
    landed_dx,
    active_dx,
    lift_dy,
    active_dy,
    stride_landed,
    stride_target,
    stride_nominal,
    u_back,
    body_shift,
    track_y,
    base_y,
    side,
    b,
    c_y,
    f,
):
    """The strokes in force now (the gait task's CPG targets): per leg the offsets and stride
    blended from lift-off's to the swing's own with (1 - cos psi) / 2 (grounded legs: their
    own), then Eq. 10-11. Returns (6, n): rows 0-3 the CPG's a, b, c_x, c_y for the nominal
    stride (stride_nominal, m), rows 4-5 the map from its theta1 to the steered stroke's
    (centred as the nominal one): the centre's shift (rad) and the amplitude's scale.

    The oscillator keeps the nominal stroke so that a stride through zero (a turn in place
    reverses one side) never collapses Eq. 1's ellipse (its state is divided by a); the
    steered stroke is theta1 = c_x + shift + scale (theta1_cpg - c_x). Unsteered, the shift is
    0 and the scale 1 exactly: the paper's CPG output, bit for bit."""
    n = phase.shape[0]
    out = np.empty((6, n))
    for i in range(n):
        w = 1.0 if stance[i] else 0.5 * (1.0 - np.cos(min(phase[i], np.pi)))
        dx = landed_dx[i] + w * (active_dx[i] - landed_dx[i])
        dy = lift_dy[i] + w * (active_dy[i] - lift_dy[i])
        stride = stride_landed[i] + w * (stride_target[i] - stride_landed[i])
        v = side[i] * (track_y[i] + dy - base_y[i])
        back = u_back[i] - dx + body_shift
        c_x, a = stroke_parameters(back, stride_nominal, v, f)
        steered_c_x, steered_a = stroke_parameters(
            back + 0.5 * (stride - stride_nominal), stride, v, f
        )
        out[0, i], out[1, i], out[2, i], out[3, i] = a, b[i], c_x, c_y[i]
        out[4, i], out[5, i] = steered_c_x - c_x, steered_a / a
    return out


def _centred_back(gait, dx_m: np.ndarray) -> np.ndarray:
    """(6,) the strokes' back ends (track u, m) for these offsets, the latest body shift and
    the strides the swings land with, each centred as the nominal stride's."""
    return (
        gait.u_back_m
        - dx_m
        + gait.targets.body_shift_m
        + 0.5 * (gait.stride_target_m - gait.stride_m)
    )


def landing_stack(gait, geom, dx_m: np.ndarray, dy_m: np.ndarray) -> np.ndarray:
    """(4, 6) Eq. 10-11 for these offsets (m), the gait's latest body shift and the strides its
    swings land with; c_y nominal. gait: a `GaitSnapshot` (or anything with its fields)."""
    return stroke_stack(
        _centred_back(gait, dx_m),
        np.ascontiguousarray(gait.stride_target_m, dtype=float),
        geom.track_v(gait.track_y_m + dy_m),
        gait.nominal.b,
        gait.nominal.c_y,
        geom.foot_forward_offset_m,
    )


def landing_params(gait, geom) -> CpgParameters:
    """The parameters the swings land with: Eq. 10-11 for the offsets in force and the latest
    body shift, c_y with the attitude correction (what foothold prediction plays forward: Eq.
    8's touchdown is where the corrected stroke puts the foot)."""
    stack = landing_stack(gait, geom, gait.active_dx_m, gait.active_dy_m)
    stack[3] += gait.c_y_offset
    return CpgParameters.from_array(stack, copy=False)


def reachable(gait, geom, dx_m: np.ndarray, dy_m: np.ndarray, min_reach_m: float) -> np.ndarray:
    """(6,) whether each leg could follow the stroke with these foothold offsets: both ends on
    the ground and the swing's apex (theta2 = c_y + b at the stroke's centre) within the elbow
    IK's reach, and the grounded foot no closer to its joint-1 axis than min_reach_m (a folded
    leg under load buckles)."""
    return stroke_reachable_kernel(
        _centred_back(gait, dx_m),
        np.ascontiguousarray(gait.stride_target_m, dtype=float),
        geom.track_v(gait.track_y_m + dy_m),
        gait.nominal.b,
        gait.nominal.c_y + gait.c_y_offset,
        geom.foot_forward_offset_m,
        geom.upper_link_m,
        geom.lower_link_m,
        min_reach_m,
    )
