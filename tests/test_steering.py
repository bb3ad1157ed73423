"""Steering in joint space (core/steering.py): the strides of a twist, their limits, the
route's keys, and what the simulated robot does with them on flat ground (true body pose)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daisy_runtime.apps.scenarios import load_scenario as load_checked
from daisy_runtime.config import ConfigError, RouteStep, load_scenario
from daisy_runtime.core.kinematics import track_point_theta1
from daisy_runtime.core.locomotion import lateral_shift, nominal_stance, shifted_track_theta1
from daisy_runtime.core.robot_model import leg_geometry
from daisy_runtime.core.steering import (
    LATERAL_STRIDE_MAX_M,
    Twist,
    leg_strides,
    resolve_twist,
    stride_bounds,
)
from daisy_runtime.core.stroke import stroke_reachable_kernel
from daisy_runtime.runtime.gait_reference import Steering

from .conftest import CONFIGS
from .test_teleop import S, at, drive


@pytest.fixture(scope="module")
def steering():
    return Steering.of(load_scenario(CONFIGS / "flat.yaml"))


def _fitted_twist(feet_xy, forward, lateral, stance_s):
    """The rigid body motion (vx, vy, w) that best explains the stance feet's strides."""
    rows, rhs = [], []
    for (x, y), sx, sy in zip(feet_xy, forward, lateral, strict=True):
        rows += [[1.0, 0.0, -y], [0.0, 1.0, x]]
        rhs += [sx / stance_s, sy / stance_s]
    return np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]


def test_the_strides_of_a_twist_move_the_body_rigidly(steering):
    """Forward, sideways and a turn within the lateral bound: each tripod's stance strides are
    one rigid motion, the twist asked for (so no foot slides)."""
    lim = steering.limits(1.0)
    t_stance = math.pi  # tripod at omega_0 1 rad/s
    for twist in (Twist(0.03, 0.0, 0.0), Twist(0.0, 0.02, 0.0), Twist(0.0, 0.0, 0.04)):
        fwd, lat, clipped = leg_strides(twist, steering.feet_xy_m, 1.0, 0.5, 0.13)
        assert not clipped and np.all(np.abs(lat) <= LATERAL_STRIDE_MAX_M)
        for tripod in ([0, 3, 4], [1, 2, 5]):
            fit = _fitted_twist(steering.feet_xy_m[tripod], fwd[tripod], lat[tripod], t_stance)
            np.testing.assert_allclose(
                fit, [twist.forward_mps, twist.sideways_mps, twist.turn_rad_s], atol=1e-12
            )
    # a turn in place at the limit: the sides stride in opposite directions, and the middle
    # legs (widest apart) at their bound, the others within theirs
    w = lim.turn_max()
    fwd, _, clipped = leg_strides(Twist(0.0, 0.0, w), steering.feet_xy_m, 1.0, 0.5, 0.13)
    bounds = stride_bounds(0.13)
    assert not clipped and np.all(np.abs(fwd) <= bounds + 1e-12)
    np.testing.assert_allclose(np.abs(fwd[2:4]), bounds[2:4])
    assert np.all(np.sign(fwd) == -np.sign(steering.feet_xy_m[:, 1]))
    _, _, clipped = leg_strides(Twist(0.0, 0.0, 1.02 * w), steering.feet_xy_m, 1.0, 0.5, 0.13)
    assert clipped  # beyond the limit the gait says so (and logs it)


def _at_bound(twist, steering, speed=1.0):
    """Whether a twist's strides are within every leg's bound with one leg at it (or the
    forward speed at its limit)."""
    omega = steering.omega0_rad_s * speed
    fwd, _, clipped = leg_strides(twist, steering.feet_xy_m, omega, 0.5, steering.stride_m)
    slack = np.min(stride_bounds(steering.stride_m) - np.abs(fwd))
    at_forward = twist.forward_mps == pytest.approx(steering.limits(speed).forward_mps)
    return not clipped and slack > -1e-12 and (slack < 1e-12 or at_forward)


def test_the_limits_follow_from_the_stroke_the_gait_and_the_speed(steering):
    one, fast, wave = steering.limits(1.0), steering.limits(1.5), steering.limits(1.0, "wave")
    assert one.forward_mps == pytest.approx(0.13 / math.pi)  # the nominal stride's speed
    assert fast.turn_max() == pytest.approx(1.5 * one.turn_max())
    assert wave.forward_mps == pytest.approx(one.forward_mps / 5)  # stance 5x as long
    # the turn in place, at 1.5 faster than 0.13 m strides on the widest track allow
    assert fast.turn_max() > 0.13 / (2 * math.pi / 3) / np.max(np.abs(steering.feet_xy_m[:, 1]))
    assert _at_bound(Twist(0.0, 0.0, one.turn_max()), steering)
    # full speed ahead leaves only what the legs' reach beyond s gives, at their bounds
    beside = one.turn_max(one.forward_mps)
    assert 0 < beside < 0.2 * one.turn_max()
    assert _at_bound(Twist(one.forward_mps, 0.0, beside), steering)
    # an arc keeps its radius when its speed is clamped; forward None: as fast as it allows
    arc, said = resolve_twist(None, 0.0, 0.0, 1.0, one)
    assert not said and arc.forward_mps / arc.turn_rad_s == pytest.approx(1.0)
    assert _at_bound(arc, steering)
    fast_arc, said = resolve_twist(0.05, 0.0, 0.0, -1.0, one)
    assert said and fast_arc.forward_mps / fast_arc.turn_rad_s == pytest.approx(-1.0)
    turn, said = resolve_twist(None, 0.0, 0.5, None, one)
    assert turn.forward_mps == 0.0 and turn.turn_rad_s == pytest.approx(one.turn_max())
    assert said == [f"turn_rad_s +0.5000 -> {one.turn_max():+.4f}"]
    gentle, _ = resolve_twist(None, 0.0, 0.2 * one.turn_max(), None, one)
    assert _at_bound(gentle, steering)  # forward None beside a turn: as fast as it leaves


def test_the_strides_bounds_keep_every_stroke_reachable():
    """Strokes of s and of +-each leg's bound (`stride_bounds`) with the tracks moved by half the lateral bound either way, and the
    foothold correction's dY (controller.max_offset_m) on top, stay within the elbow IK's reach
    and the minimum reach (the planner vets larger offsets itself)."""
    for name in ("flat", "stairs", "obstacles"):
        sc = load_scenario(CONFIGS / f"{name}.yaml")
        g = leg_geometry(sc.robot)
        from daisy_runtime.core.locomotion import nominal_parameters

        p, st = nominal_parameters(sc.robot, sc.cpg), nominal_stance(g, sc.cpg)
        max_dy = sc.controller.max_offset_m[1]
        bounds = stride_bounds(st.stride_m)
        for stride in (np.full(6, st.stride_m), bounds, -bounds, np.zeros(6)):
            back = st.u_back_m + 0.5 * (stride - st.stride_m)
            for half in (-0.5, 0.5):
                for dy in (-max_dy, 0.0, max_dy):
                    shift = half * LATERAL_STRIDE_MAX_M + dy
                    ok = stroke_reachable_kernel(
                        back,
                        stride,
                        g.track_v(st.track_y_m + shift),
                        p.b,
                        p.c_y,
                        g.foot_forward_offset_m,
                        g.upper_link_m,
                        g.lower_link_m,
                        sc.controller.min_reach_m,
                    )
                    assert ok.all(), (name, stride, half, dy, ok)


def test_the_lateral_shift_is_continuous_and_moves_feet_straight_across():
    """Through a whole cycle with a new lateral stride taken at lift-off, the track moves
    without a jump (touchdown: +l/2, lift-off: -l/2), and the moved track keeps the foot's place
    along it (u)."""
    psi = np.linspace(0.0, 2 * np.pi, 2001)
    n = psi.size
    landed = np.where(psi >= np.pi, 0.08, 0.04)  # the gait latches it at touchdown
    shift = lateral_shift(psi, landed, np.full(n, 0.08))
    assert np.max(np.abs(np.diff(shift))) < 1e-3
    assert shift[0] == pytest.approx(-0.02) and shift[1000] == pytest.approx(0.04)
    assert shift[-1] == pytest.approx(-0.04)  # stood on the new stride (landed = target)
    f, v = 0.05, 0.3
    theta = np.array([track_point_theta1(0.12, v, f)])
    moved = shifted_track_theta1(theta, np.array([v]), np.array([0.04]), np.zeros(1), np.ones(1), f)
    assert moved[0] == pytest.approx(track_point_theta1(0.12, v + 0.04, f))
    same = shifted_track_theta1(theta, np.array([v]), np.zeros(1), np.zeros(1), np.ones(1), f)
    assert same[0] == theta[0]  # unsteered: theta1 exactly as the CPG gives it


def test_a_route_beyond_the_limits_or_with_two_turns_is_refused(tmp_path):
    base = (
        (CONFIGS / "flat.yaml")
        .read_text()
        .replace("robot: daisy.yaml", f"robot: {CONFIGS / 'daisy.yaml'}")
    )
    bad = tmp_path / "fast.yaml"
    bad.write_text(
        base
        + "\nteleop:\n  source: scripted\n  route:\n    - {at_s: 0, speed: 1.0}\n"
        + "    - {at_s: 5, speed: 1.0, forward_mps: 0.0, turn_rad_s: 0.5}\n"
    )
    with pytest.raises(ConfigError, match=r"teleop.route\[1\] \(at_s 5\).*turn_rad_s \+0.5000"):
        load_checked(bad)
    both = tmp_path / "both.yaml"
    both.write_text(
        base
        + "\nteleop:\n  source: scripted\n  route:\n    - {at_s: 3, turn_rad_s: 0.01, radius_m: 1}\n"
    )
    with pytest.raises(ConfigError, match="the step at 3 s gives turn_rad_s and radius_m"):
        load_checked(both)
    with pytest.raises(ConfigError, match="heading_rate_rad_s"):  # the old key is no key
        (tmp_path / "old.yaml").write_text(
            base
            + "\nteleop:\n  source: scripted\n  route:\n    - {at_s: 0, heading_rate_rad_s: 0.01}\n"
        )
        load_checked(tmp_path / "old.yaml")


def _no_cuts(summary):
    assert not summary["fell"]
    assert summary["step_limited"] == 0 and summary["velocity_limited"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["open-loop", "adaptive"])
def test_a_turn_in_place_then_sideways_then_backward(controller, steering):
    """At speed 1.5, 5 s into the walk: a 90 deg turn in place at the limit's rate, then
    sideways to the left at the limit's speed, then (speed 1) backward. Measured (seed 0):
    83.8 deg (open loop) and 84.3 (adaptive) 15 s after the command, the body's centre within
    0.05 m. Stated: within 10 deg of 90 at 15 s and still at the sideways step, the centre
    within 0.15 m; sideways 0.3 m within 15 s with under 0.1 m forward and 5 deg of heading
    drift; backward 0.3 m with under 5 deg."""
    fast = steering.limits(1.5)
    rate = fast.turn_max()
    t_turn = 8.0 + S
    t_side = t_turn + 25.0
    t_back = t_side + 18.0
    side_v = fast.sideways_mps
    route = [
        RouteStep(at_s=0, speed=1.5, forward_mps=0.0),
        RouteStep(at_s=t_turn, speed=1.5, forward_mps=0.0, turn_rad_s=rate),
        RouteStep(at_s=t_turn + math.pi / 2 / rate, speed=1.5, forward_mps=0.0),
        RouteStep(at_s=t_side, speed=1.5, forward_mps=0.0, sideways_mps=side_v),
        RouteStep(at_s=t_back, speed=1.0, forward_mps=-steering.limits(1.0).forward_mps),
    ]
    trace, runtime, summary = drive(route, t_back + 16.0, controller=controller)
    yaw0, x0, y0 = (at(trace, t_turn, c) for c in (3, 1, 2))
    turned = lambda t: math.degrees(at(trace, t, 3) - yaw0)  # noqa: E731
    print(
        f"{controller}: turned {turned(t_turn + 15):.1f} deg at 15 s, {turned(t_turn + 20):.1f} at 20 s"
    )
    assert abs(turned(t_turn + 15) - 90) < 10 and abs(turned(t_side) - 90) < 10
    during = (trace[:, 0] >= t_turn) & (trace[:, 0] <= t_side)
    assert np.max(np.hypot(trace[during, 1] - x0, trace[during, 2] - y0)) < 0.15
    assert at(trace, t_side, 6) == 0 and not summary["fell"]  # the turn: no gate cut
    # sideways, in the body's frame at the start of the segment
    yaw_s = at(trace, t_side, 3)
    c, s = math.cos(yaw_s), math.sin(yaw_s)

    def body_frame(t):
        dx, dy = at(trace, t, 1) - at(trace, t_side, 1), at(trace, t, 2) - at(trace, t_side, 2)
        return c * dx + s * dy, -s * dx + c * dy

    ahead, left = body_frame(t_side + 15)
    print(f"{controller}: sideways {left:.3f} m, forward drift {ahead:.3f} m")
    assert left > 0.3 and abs(ahead) < 0.1
    assert abs(math.degrees(at(trace, t_side + 15, 3) - yaw_s)) < 5
    yaw_b = at(trace, t_back, 3)
    back = -math.cos(yaw_b) * (at(trace, t_back + 15, 1) - at(trace, t_back, 1)) - math.sin(
        yaw_b
    ) * (at(trace, t_back + 15, 2) - at(trace, t_back, 2))
    print(
        f"{controller}: backward {back:.3f} m; gate cuts after the turn {summary['velocity_limited']}"
    )
    assert back > 0.3 and abs(math.degrees(at(trace, t_back + 15, 3) - yaw_b)) < 5
    # sideways at speed 1.5 a shoulder may touch its 1.571 rad/s: the gate holds it (logged)
    assert summary["step_limited"] == 0 and summary["velocity_limited"] <= 3


@pytest.mark.slow
def test_a_turn_in_place_at_speed_one(steering):
    """Speed 1, 5 s into the walk, the limit's rate for 90 deg: within 10 deg of 90 at 25 s
    after the command and 7 s later (measured 81.9 and 92.7), the centre within 0.15 m."""
    rate = steering.limits(1.0).turn_max()
    t0 = 8.0 + S
    route = [
        RouteStep(at_s=0, forward_mps=0.0),
        RouteStep(at_s=t0, forward_mps=0.0, turn_rad_s=rate),
        RouteStep(at_s=t0 + math.pi / 2 / rate, forward_mps=0.0),
    ]
    trace, runtime, summary = drive(route, t0 + 32.0)
    turned = [math.degrees(at(trace, t0 + dt, 3) - at(trace, t0, 3)) for dt in (25.0, 32.0)]
    print(f"speed 1: turned {turned[0]:.1f} deg at 25 s, {turned[1]:.1f} at 32 s")
    assert all(abs(a - 90) < 10 for a in turned)
    during = trace[:, 0] >= t0
    x0, y0 = at(trace, t0, 1), at(trace, t0, 2)
    assert np.max(np.hypot(trace[during, 1] - x0, trace[during, 2] - y0)) < 0.15
    _no_cuts(summary)


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["open-loop", "adaptive"])
def test_an_arc_of_one_metre_for_a_quarter_turn(controller, steering):
    """Speed 1, radius 1 m (as fast as the strides allow on it), a quarter turn: the fitted
    circle's radius within 20 % of 1 m."""
    lim = steering.limits(1.0)
    v = lim.arc_forward_max(1.0)
    t0 = 5.0 + S
    route = [RouteStep(at_s=0), RouteStep(at_s=t0, radius_m=1.0)]
    trace, runtime, summary = drive(route, t0 + (math.pi / 2) / v + 4.0, controller=controller)
    arc = trace[trace[:, 0] >= t0 + 4.0]  # once every leg walks the arc
    x, y = arc[:, 1], arc[:, 2]
    # algebraic circle fit: x^2 + y^2 + D x + E y + F = 0
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    d, e, f = np.linalg.lstsq(a, -(x * x + y * y), rcond=None)[0]
    radius = math.sqrt(d * d / 4 + e * e / 4 - f)
    turned = math.degrees(arc[-1, 3] - arc[0, 3])
    print(f"{controller}: arc radius {radius:.3f} m over {turned:.0f} deg")
    assert radius == pytest.approx(1.0, rel=0.2) and turned > 60
    _no_cuts(summary)
