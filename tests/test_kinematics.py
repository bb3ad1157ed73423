"""Daisy kinematics: frames, HEBI cross-check, elbow IK (Eq. 5 / 12) and stance geometry (Eq. 11)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hebi import robot_model

from daisy_runtime.core.kinematics import (
    actuator_from_paper,
    actuator_jacobian,
    elbow_ik,
    foot_jacobian,
    forward_kinematics,
    paper_from_actuator,
    stance_back_end,
    stance_parameters,
    theta1_for_track_point,
)

LEFT = np.array([0, 2, 4])
RIGHT = np.array([1, 3, 5])


def hebi_leg(robot_cfg, geom, leg: int) -> robot_model.RobotModel:
    """HEBI's own model of one Daisy leg, built from the same robot file."""
    h = robot_cfg.hebi
    model = robot_model.RobotModel()
    gamma = geom.mount_angle_rad[leg]
    base = np.eye(4)
    base[:2, :2] = [[np.cos(gamma), -np.sin(gamma)], [np.sin(gamma), np.cos(gamma)]]
    base[:3, 3] = [*geom.base_xy_m[leg], geom.mount_height_m]
    model.base_frame = base
    mount = "left-inside" if geom.side[leg] > 0 else "right-inside"
    model.add_actuator(h.actuator_types[0])
    model.add_bracket(h.bracket_type, mount)
    model.add_actuator(h.actuator_types[1])
    model.add_link(h.link_type, robot_cfg.geometry.upper_link_m, np.pi)
    model.add_actuator(h.actuator_types[2])
    model.add_link(h.link_type, robot_cfg.geometry.lower_link_m, 0.0)
    return model


def random_theta(rng, n=6):
    return np.stack(
        [rng.uniform(-0.9, 0.9, n), rng.uniform(-0.6, 1.0, n), rng.uniform(0.4, 2.9, n)], axis=1
    )


def test_forward_kinematics_matches_hebi_robot_model(robot, geom):
    rng = np.random.default_rng(7)
    models = [hebi_leg(robot, geom, i) for i in range(6)]
    worst = 0.0
    for _ in range(40):
        theta = random_theta(rng)
        ours = forward_kinematics(geom, theta)
        q = actuator_from_paper(geom, theta)
        for i, model in enumerate(models):
            theirs = model.get_forward_kinematics("output", q[i])[-1][:3, 3]
            worst = max(worst, float(np.abs(ours[i] - theirs).max()))
    assert worst < 1e-6, f"FK differs from hebi.robot_model by {worst} m"


def test_hebi_home_pose_points_each_leg_radially(robot, geom):
    # All HEBI angles zero: the stretched leg along its mount angle, foot 0.0625 m ahead of the
    # leg plane, i.e. counter-clockwise-negative on the left and positive on the right.
    for i in range(6):
        foot = hebi_leg(robot, geom, i).get_forward_kinematics("output", np.zeros(3))[-1][:3, 3]
        radial = foot[:2] - geom.base_xy_m[i]
        gamma = geom.mount_angle_rad[i]
        along = radial @ [np.cos(gamma), np.sin(gamma)]
        across = radial @ [-np.sin(gamma), np.cos(gamma)]
        assert along == pytest.approx(0.65, abs=1e-4)
        assert across == pytest.approx(-0.0625 * geom.side[i], abs=1e-4)


def test_body_frame_conventions(stance_pose_fixture):
    geom, feet = stance_pose_fixture
    # x forward, y left, leg 1 left front ... leg 6 right back.
    assert np.all(feet[LEFT, 1] > 0.2) and np.all(feet[RIGHT, 1] < -0.2)
    # Eq. 15's c_x0 on the tracks d_i: front feet near x = 0.44 m, middle 0.06, back -0.2.
    assert np.all(feet[[0, 1], 0] > 0.3), "legs 1 and 2 are the front legs"
    assert np.all(feet[[4, 5], 0] < -0.15), "legs 5 and 6 are the back legs"
    assert np.all(np.abs(feet[[2, 3], 0]) < 0.15), "legs 3 and 4 are the middle legs"
    assert np.all(feet[:, 2] < -0.15), "z up: the standing feet are below the body"
    # left/right mirror symmetry of the nominal stance
    np.testing.assert_allclose(feet[LEFT, 0], feet[RIGHT, 0], atol=1e-12)
    np.testing.assert_allclose(feet[LEFT, 1], -feet[RIGHT, 1], atol=1e-12)


@pytest.fixture
def stance_pose_fixture(stairs, geom):
    from daisy_runtime.core.locomotion import nominal_parameters

    p = nominal_parameters(stairs.robot, stairs.cpg)
    track = np.asarray(stairs.cpg.track_y_m)
    theta3 = elbow_ik(geom, p.c_x, p.c_y, track).theta3
    return geom, forward_kinematics(geom, np.stack([p.c_x, p.c_y, theta3], axis=1))


def test_joint_directions_in_paper_space(geom):
    theta = np.tile([0.1, 0.1, 1.6], (6, 1))
    base = forward_kinematics(geom, theta)
    eps = 1e-4
    d1 = forward_kinematics(geom, theta + [eps, 0, 0]) - base
    d2 = forward_kinematics(geom, theta + [0, eps, 0]) - base
    d3 = forward_kinematics(geom, theta + [0, 0, eps]) - base
    assert np.all(d1[:, 0] < 0), "positive theta1 moves every foot backward (-x)"
    assert np.all(d2[:, 2] > 0), "positive theta2 lifts every foot"
    outward = d3[:, 1] * geom.side
    assert np.all(outward > 0), "opening the elbow (theta3 up) moves every foot outward"


def test_actuator_mapping_round_trip(geom):
    theta = random_theta(np.random.default_rng(3))
    np.testing.assert_allclose(paper_from_actuator(geom, actuator_from_paper(geom, theta)), theta)


def test_elbow_ik_round_trip_puts_foot_on_the_track(geom):
    rng = np.random.default_rng(11)
    for _ in range(50):
        theta1 = rng.uniform(-0.7, 0.7, 6)
        theta2 = rng.uniform(-0.3, 0.9, 6)
        track = geom.side * rng.uniform(0.3, 0.55, 6)
        sol = elbow_ik(geom, theta1, theta2, track)
        feet = forward_kinematics(geom, np.stack([theta1, theta2, sol.theta3], axis=1))
        ok = sol.reachable
        assert ok.any()
        np.testing.assert_allclose(feet[ok, 1], track[ok], atol=1e-9)


def test_elbow_ik_reports_unreachable_tracks(geom):
    sol = elbow_ik(geom, np.zeros(6), np.zeros(6), geom.side * 1.5)
    assert not sol.reachable.any()


def test_ik_reduces_to_paper_eq5_without_foot_offset(geom):
    g0 = replace(geom, foot_forward_offset_m=0.0)
    theta1, theta2 = np.full(6, 0.3), np.full(6, 0.2)
    track = geom.side * 0.45
    d = g0.track_v(track)  # the paper's d_i: track distance from the joint-1 axis
    L2, L3 = g0.upper_link_m, g0.lower_link_m
    eq5 = np.pi / 2 + np.arcsin(d / (L3 * np.cos(theta1)) - L2 * np.cos(theta2) / L3) - theta2
    np.testing.assert_allclose(elbow_ik(g0, theta1, theta2, track).theta3, eq5)


def test_eq11_closed_form_without_foot_offset(geom):
    g0 = replace(geom, foot_forward_offset_m=0.0)
    m, s, track = np.full(6, 0.05), 0.13, geom.side * 0.45
    d = g0.track_v(track)
    sp = stance_parameters(g0, m, s, track)
    eq11 = 0.5 * (np.arctan(m / d) + np.arctan((m - s) / d))
    np.testing.assert_allclose(sp.c_x, eq11)


def test_track_point_inverse(geom):
    rng = np.random.default_rng(5)
    theta1 = rng.uniform(-0.8, 0.8, 6)
    rho = rng.uniform(0.15, 0.6, 6)
    from daisy_runtime.core.kinematics import foot_track_uv

    u, v = foot_track_uv(geom, theta1, rho)
    np.testing.assert_allclose(theta1_for_track_point(geom, u, v), theta1, atol=1e-12)


@pytest.mark.parametrize("dx", [-0.05, 0.0, 0.04])
@pytest.mark.parametrize("dy", [-0.03, 0.0, 0.03])
def test_stance_parameters_keep_stride_and_place_the_stroke(geom, dx, dy):
    """Eq. 10-11: the stroke theta1 = c_x -/+ a lands at u = m + dX - s and m + dX on d + dY."""
    s, m = 0.13, np.full(6, 0.06)
    track = geom.side * 0.45 + dy
    sp = stance_parameters(geom, m + dx, s, track)
    theta2 = np.zeros(6)
    ends = []
    for theta1 in (sp.c_x - sp.a, sp.c_x + sp.a):
        theta3 = elbow_ik(geom, theta1, theta2, track).theta3
        ends.append(forward_kinematics(geom, np.stack([theta1, theta2, theta3], axis=1)))
    front, back = ends
    np.testing.assert_allclose(front[:, 0] - back[:, 0], s, atol=1e-9)  # stride kept
    u_back = geom.base_xy_m[:, 0] - back[:, 0]
    np.testing.assert_allclose(u_back, m + dx, atol=1e-9)  # moved by Delta X
    np.testing.assert_allclose(back[:, 1], track, atol=1e-9)  # on d + Delta Y


def test_stance_back_end_inverts_eq11(stairs, geom):
    c_x0 = np.radians(stairs.cpg.c_x0_deg)
    track = np.asarray(stairs.cpg.track_y_m)
    m = stance_back_end(geom, c_x0, stairs.cpg.stride_m, track)
    sp = stance_parameters(geom, m, stairs.cpg.stride_m, track)
    np.testing.assert_allclose(sp.c_x, c_x0, atol=1e-12)
    assert np.all(sp.a > 0)


def test_jacobians_match_finite_differences(geom):
    theta = random_theta(np.random.default_rng(9))
    eps = 1e-6
    jac = foot_jacobian(geom, theta)
    for k in range(3):
        step = np.zeros(3)
        step[k] = eps
        fd = (forward_kinematics(geom, theta + step) - forward_kinematics(geom, theta - step)) / (
            2 * eps
        )
        np.testing.assert_allclose(jac[:, :, k], fd, atol=1e-8)
    q = actuator_from_paper(geom, theta)
    jq = actuator_jacobian(geom, theta)
    for k in range(3):
        step = np.zeros(3)
        step[k] = eps
        plus = forward_kinematics(geom, paper_from_actuator(geom, q + step))
        minus = forward_kinematics(geom, paper_from_actuator(geom, q - step))
        np.testing.assert_allclose(jq[:, :, k], (plus - minus) / (2 * eps), atol=1e-8)
