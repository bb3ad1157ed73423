"""Foothold prediction (Eq. 8), correction (Eq. 9), body pose (Eq. 14) and attitude (c_y)."""

from __future__ import annotations

import numpy as np
import pytest

from daisy_runtime.core.attitude import AttitudeGains, attitude_step, roll_pitch
from daisy_runtime.core.kinematics import elbow_ik, forward_kinematics
from daisy_runtime.core.locomotion import (
    cpg_gains,
    level_ground_offset,
    nominal_parameters,
    stance_foot_dz,
)
from daisy_runtime.planning.foothold import (
    CorrectionLimits,
    body_shift_needed,
    correction_step,
    escape_candidates,
    predict_footholds,
    tiled_legs,
)
from daisy_runtime.planning.potential_field import FieldSpec, build_field

SAMPLES = 16


def flat(x, y):
    return np.zeros(np.broadcast(x, y).shape)


def swing_end_feet(stairs, geom, params):
    """FK of each leg at psi = pi (the end of the swing, on the ground)."""
    track = np.asarray(stairs.cpg.track_y_m)
    theta1 = params.c_x - params.a
    dz = stance_foot_dz(stairs.robot, stairs.cpg)
    theta2 = params.c_y + level_ground_offset(geom, theta1, params.c_x, track, dz)
    theta3 = elbow_ik(geom, theta1, theta2, track).theta3
    return forward_kinematics(geom, np.stack([theta1, theta2, theta3], axis=1))


@pytest.mark.parametrize("speed", [0.0, 0.04])
def test_prediction_over_flat_ground_lands_where_forward_kinematics_says(stairs, geom, speed):
    params = nominal_parameters(stairs.robot, stairs.cpg)
    omega = np.full(6, stairs.cpg.omega0_rad_s)
    psi = np.array([0.5, 4.0, 4.0, 1.2, 2.0, 4.0])  # legs 1, 4, 5 in swing
    swing = psi < np.pi
    h = stairs.cpg.body_height_m
    position = np.array([1.0, -0.5, h])
    pred = predict_footholds(
        tiled_legs(geom, SAMPLES),
        params,
        psi,
        omega,
        swing,
        np.asarray(stairs.cpg.track_y_m),
        np.asarray(stairs.cpg.track_y_m),
        stance_foot_dz(stairs.robot, stairs.cpg),
        position,
        np.eye(3),
        np.array([speed, 0.0, 0.0]),
        flat,
        stairs.robot.geometry.foot_radius_m,
        samples=SAMPLES,
    )
    assert np.all(np.isnan(pred.foothold_xy_m[~swing]))
    end = swing_end_feet(stairs, geom, params)
    t_remaining = (np.pi - psi) / omega
    expected = end[:, :2] + position[:2] + np.c_[speed * t_remaining, np.zeros(6)]
    np.testing.assert_allclose(pred.foothold_xy_m[swing], expected[swing], atol=1e-3)
    np.testing.assert_allclose(pred.touchdown_in_s[swing], t_remaining[swing], atol=0.25)
    # the path starts at the foot and rises above the ground before landing
    assert np.all(np.nanmax(pred.path_m[swing][..., 2], axis=1) > 0.05)


def test_prediction_meets_a_raised_step_early(stairs, geom):
    params = nominal_parameters(stairs.robot, stairs.cpg)
    psi = np.array([1.7, 4.0, 4.0, 1.7, 1.7, 4.0])
    swing = psi < np.pi
    position = np.array([0.0, 0.0, stairs.cpg.body_height_m])
    args = (
        tiled_legs(geom, SAMPLES),
        params,
        psi,
        np.ones(6),
        swing,
        np.asarray(stairs.cpg.track_y_m),
        np.asarray(stairs.cpg.track_y_m),
        stance_foot_dz(stairs.robot, stairs.cpg),
        position,
        np.eye(3),
        np.zeros(3),
    )
    low = predict_footholds(*args, flat, 0.025, samples=SAMPLES)
    step = predict_footholds(*args, lambda x, y: np.full(np.shape(x), 0.10), 0.025, samples=SAMPLES)
    assert np.all(step.on_map[swing])
    # on a 10 cm platform the foot lands sooner, behind the flat-ground foothold
    assert np.all(step.touchdown_in_s[swing] < low.touchdown_in_s[swing])
    assert np.all(step.foothold_xy_m[swing, 0] < low.foothold_xy_m[swing, 0] + 1e-9)


def step_field():
    """A 0.145 m step along x = 1.0 m on a 3 m map at 5 cm."""
    n, res = 60, 0.05
    origin = np.array([-0.5, -1.5])
    xc = origin[0] + (np.arange(n) + 0.5) * res
    height = np.where(xc[None, :] >= 1.0, 0.145, 0.0) * np.ones((n, 1))
    return build_field(height, origin, res, FieldSpec(kind="gradient", threshold=0.03))


@pytest.mark.parametrize("x0", [0.93, 0.97, 1.03, 1.08])
def test_one_correction_step_moves_a_foothold_off_the_edge(x0):
    field = step_field()
    foothold = np.array([[x0, 0.1]] + [[np.nan, np.nan]] * 5)
    p0, gx, gy = field.sample(foothold[:, 0], foothold[:, 1])
    limits = CorrectionLimits(zeta=1e-4, max_step_m=0.02, max_offset_m=(0.12, 0.08))
    step_b, _ = correction_step(np.c_[gx, gy], 0.0, limits)
    moved = foothold[0] + step_b[0]
    assert abs(moved[0] - 1.0) > abs(x0 - 1.0), "farther from the edge"
    assert abs(step_b[0, 1]) < 1e-9, "no sideways push along a straight edge"
    assert field.sample(moved[:1], moved[1:])[0][0] < p0[0], "down the potential"
    assert np.all(step_b[1:] == 0.0), "no step where there is no prediction"


def test_correction_steps_are_bounded_and_rotated_into_the_body_frame():
    limits = CorrectionLimits(zeta=1.0, max_step_m=0.02, max_offset_m=(0.1, 0.1))
    grad = np.zeros((6, 2))
    grad[0] = [-5.0, 0.0]  # P falls toward -x: the step goes +x in the world
    step_b, clipped = correction_step(grad, np.pi / 2, limits)  # body facing +y
    np.testing.assert_allclose(step_b[0], [0.0, -0.02], atol=1e-12)
    assert clipped[0] and not clipped[1:].any()


def test_body_shift_over_the_support_polygon():
    tripod = np.array([[0.5, 0.4], [0.05, -0.5], [-0.45, 0.33]])
    assert body_shift_needed(tripod, np.array([0.0, 0.0]), 0.03) == 0.0
    # the CoM well behind the back edge: move the body forward just enough
    shift = body_shift_needed(tripod, np.array([-0.4, 0.0]), 0.03)
    assert shift is not None and shift > 0
    edge_x = lambda y: -0.45 + (y - 0.33) * (0.05 + 0.45) / (-0.5 - 0.33)  # noqa: E731
    assert shift == pytest.approx(edge_x(0.0) - (-0.4), abs=0.06)
    assert body_shift_needed(tripod, np.array([0.0, 2.0]), 0.03) is None  # off to the side
    assert body_shift_needed(tripod[:2], np.zeros(2), 0.0) is None  # two feet: no polygon


def test_attitude_correction_signs_limits_and_restoring():
    feet = np.array(
        [[0.5, 0.4], [0.5, -0.4], [0.05, 0.5], [0.05, -0.5], [-0.45, 0.33], [-0.45, -0.33]]
    )
    reach = np.full(6, 0.3)
    gains = AttitudeGains(rate_per_s=2.0, restore_per_s=0.0, limit_rad=0.2)
    offset = np.zeros(6)
    for _ in range(10):  # body pitched nose down by 0.1 rad, target level
        offset, held = attitude_step(offset, 0.0, -0.1, feet, reach, gains, 0.02)
    assert np.all(offset[:2] < 0) and np.all(offset[4:] > 0), "front feet reach down, back up"
    for _ in range(500):
        offset, held = attitude_step(offset, 0.0, -0.1, feet, reach, gains, 0.02)
    assert np.all(np.abs(offset) <= 0.2 + 1e-12) and held.any()
    decay = AttitudeGains(rate_per_s=0.0, restore_per_s=1.0, limit_rad=0.2)
    for _ in range(300):
        offset, _ = attitude_step(offset, 0.0, 0.0, feet, reach, decay, 0.02)
    assert np.abs(offset).max() < 0.01, "the restoring term brings c_y back"
    roll, pitch = roll_pitch(np.array([np.cos(0.05), 0.0, np.sin(0.05), 0.0]))
    assert roll == pytest.approx(0.0) and pitch == pytest.approx(0.1)


def test_gains_match_the_paper(stairs):
    gains = cpg_gains(stairs.cpg)
    assert np.all(gains.beta > gains.alpha), "beta > alpha: converge along the vertical (IV-C)"


def box_field():
    """One 0.1 x 0.3 m box, 8 cm high, at x 1.0-1.1, y -0.15-0.15, in the height field."""
    n, res = 60, 0.05
    origin = np.array([-0.5, -1.5])
    xc = origin[0] + (np.arange(n) + 0.5) * res
    yc = origin[1] + (np.arange(n) + 0.5) * res
    box = ((xc[None, :] > 1.0) & (xc[None, :] < 1.1)) & (np.abs(yc[:, None]) < 0.15)
    height = np.where(box, 0.08, 0.0)
    return build_field(height, origin, res, FieldSpec(kind="height", threshold=0.03, eta_m2=0.02))


def test_clearance_is_the_distance_to_the_nearest_dangerous_cell():
    field = box_field()
    res, origin = field.resolution_m, field.origin_xy_m
    ny, nx = field.danger.shape
    yy, xx = np.meshgrid(np.arange(ny), np.arange(nx), indexing="ij")
    iy, ix = np.nonzero(field.danger > 0)
    brute = np.full((ny, nx), np.inf)
    for a, b in zip(iy, ix, strict=True):
        brute = np.minimum(brute, np.hypot(yy - a, xx - b) * res)
    np.testing.assert_allclose(field.clearance_m, np.maximum(brute - res / 2, 0.0), atol=1e-12)
    # read anywhere: 0 on the box, its border half a cell out, 0 off the grid (not clear)
    cx = origin[0] + (ix + 0.5) * res
    assert np.all(field.clearance(cx, origin[1] + (iy + 0.5) * res) < 1e-12)
    assert field.clearance(np.array([0.875]), np.array([0.0]))[0] == pytest.approx(0.125)
    assert field.clearance(np.array([9.0]), np.array([0.0]))[0] == 0.0
    flat_field = build_field(np.zeros((8, 8)), origin, res, FieldSpec(kind="height"))
    assert np.all(flat_field.clearance_m > 0.5), "nothing dangerous: everything is clear"


def test_a_foothold_stalled_at_its_bound_escapes_to_the_nearest_clear_offset():
    field = box_field()
    limits = CorrectionLimits(zeta=1e-4, max_step_m=0.02, max_offset_m=(0.12, 0.06))
    # nominally in the middle of the box; the descent has pushed it back to the bound (-0.12)
    offset = np.zeros((6, 2))
    offset[0] = [-0.12, 0.0]
    xy = np.full((6, 2), np.nan)
    xy[0] = [1.06 - 0.12, 0.0]
    p, gx, gy = field.sample(xy[:, 0], xy[:, 1])
    step_b, _ = correction_step(np.c_[gx, gy], 0.0, limits)
    bounded = np.clip(offset[0] + step_b[0], -0.12, 0.12) - offset[0]
    assert np.linalg.norm(bounded) < 0.005, "the descent is stalled at its bound"
    need = 0.07
    assert field.clearance(xy[:1, 0], xy[:1, 1])[0] < need, "and the foothold is not clear"
    legs = np.zeros(6, dtype=bool)
    legs[0] = True
    ranked = escape_candidates(field.clearance, xy, offset, legs, 0.0, (0.12, 0.06), need)
    assert all(len(r) == 0 for r in ranked[1:]), "only the legs asked"
    best = ranked[0][0]
    landing = xy[0] + (best - offset[0])
    assert field.clearance(landing[:1], landing[1:])[0] >= need
    assert np.all(np.abs(best) <= [0.12 + 1e-9, 0.06 + 1e-9]), "inside the bounds"
    # the nearest clear offset on the grid: past the box's far side
    gx_, gy_ = np.meshgrid(np.arange(-0.12, 0.1201, 0.02), np.arange(-0.06, 0.0601, 0.02))
    grid = np.c_[gx_.ravel(), gy_.ravel()]
    land = xy[0] + grid - offset[0]
    clear = field.clearance(land[:, 0], land[:, 1]) >= need
    nearest = np.linalg.norm(grid[clear] - offset[0], axis=1).min()
    assert np.linalg.norm(best - offset[0]) == pytest.approx(nearest)
    assert landing[0] >= 1.1 + need - 1e-9, "the escape crosses the box: forward, not back"


def test_a_foothold_on_the_crest_of_a_step_edge_escapes_off_the_edge():
    field = step_field()  # the ridge of danger along x = 1.0
    xy = np.full((6, 2), np.nan)
    xy[0] = [1.004, 0.1]  # on the crest: grad P nearly vanishes across the edge
    _, gx, gy = field.sample(xy[:, 0], xy[:, 1])
    limits = CorrectionLimits(zeta=1e-4, max_step_m=0.02, max_offset_m=(0.12, 0.08))
    step_b, _ = correction_step(np.c_[gx, gy], 0.0, limits)
    assert np.linalg.norm(step_b[0]) < 0.005, "plain descent stalls on the crest"
    legs = np.zeros(6, dtype=bool)
    legs[0] = True
    ranked = escape_candidates(field.clearance, xy, np.zeros((6, 2)), legs, 0.0, (0.12, 0.08), 0.03)
    landing = xy[0] + ranked[0][0]
    assert abs(landing[0] - 1.0) >= 0.03 + 0.05, "off the edge's dangerous band, with clearance"
    assert field.sample(landing[:1], landing[1:])[0][0] < field.sample(xy[:1, 0], xy[:1, 1])[0][0]


def test_nothing_clear_within_reach_gives_no_escape():
    field = step_field()
    xy = np.full((6, 2), np.nan)
    xy[0] = [1.004, 0.1]
    legs = np.zeros(6, dtype=bool)
    legs[0] = True
    tiny = (0.01, 0.01)  # the bounds keep it on the band
    ranked = escape_candidates(field.clearance, xy, np.zeros((6, 2)), legs, 0.0, tiny, 0.03)
    assert len(ranked[0]) == 0


def test_triangle_edges_are_the_hull_equations():
    """The tripod's fast path gives ConvexHull's half-planes (any order, either winding)."""
    from scipy.spatial import ConvexHull

    from daisy_runtime.planning.foothold import _triangle_edges, body_shift_needed

    rng = np.random.default_rng(8)
    for _ in range(50):
        pts = rng.uniform(-0.5, 0.5, (3, 2))
        normal, offset, ok = _triangle_edges(pts)
        eq = ConvexHull(pts).equations
        assert ok
        got = {tuple(np.round(r, 9)) for r in np.column_stack([normal, offset])}
        assert got == {tuple(np.round(r, 9)) for r in eq}
        com = rng.uniform(-0.3, 0.3, 2)
        four = np.vstack([pts, pts.mean(axis=0)])  # same hull, through ConvexHull
        fast, hull = body_shift_needed(pts, com, 0.02), body_shift_needed(four, com, 0.02)
        assert (fast is None and hull is None) or fast == pytest.approx(hull, abs=1e-12)
    assert not _triangle_edges(np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]))[2]


def test_compiled_stroke_reachable_is_the_ik_of_the_stroke(stairs):
    """GaitTask.stroke_reachable (compiled) against its definition in numpy: the stroke's
    stance parameters, elbow IK at both ends and the apex, the grounded reach at both ends."""
    from daisy_runtime.core.kinematics import elbow_ik
    from daisy_runtime.core.locomotion import StanceGeometry, stance_cpg_parameters
    from daisy_runtime.core.robot_model import RobotModel
    from daisy_runtime.runtime.gait_task import GaitTask

    gait = GaitTask(stairs, RobotModel.of(stairs.robot), adaptive=True)
    rng = np.random.default_rng(6)
    seen = set()
    for _ in range(200):
        dx, dy = rng.uniform(-0.12, 0.12, 6), rng.uniform(-0.12, 0.12, 6)
        n, p, g = gait.nominal, gait.nominal_params, gait.geom
        moved = StanceGeometry(n.u_back_m - dx, n.stride_m, n.track_y_m + dy)
        sp = stance_cpg_parameters(g, moved, p.b, p.c_y)
        ok = np.ones(6, dtype=bool)
        for t1, t2 in ((sp.c_x - sp.a, sp.c_y), (sp.c_x + sp.a, sp.c_y), (sp.c_x, sp.c_y + sp.b)):
            ok &= elbow_ik(g, t1, t2, moved.track_y_m).reachable
        v = g.track_v(moved.track_y_m)
        for t1 in (sp.c_x - sp.a, sp.c_x + sp.a):
            ok &= (v - g.foot_forward_offset_m * np.sin(t1)) / np.cos(t1) >= gait.min_reach_m
        np.testing.assert_array_equal(gait.stroke_reachable(dx, dy), ok)
        seen.update(ok.tolist())
    assert seen == {True, False}  # both outcomes exercised
