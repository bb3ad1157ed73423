"""The compiled walking tick sends exactly what its parts, called one by one, would send: the CPG
step, the per-swing foothold offsets, the walking command (joints, attitude, feed-forward) and
the command gate with its accounting. The gait task is driven and read through its public
interface only: `request_go`, `update`, its snapshots, `cpg_targets` and `feed_forward_ramp`."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from daisy_runtime.core.cpg import step
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.walk_tick import foothold_offsets, walk_command
from daisy_runtime.messages import ActuatorFeedback, ImuSample
from daisy_runtime.ports import GaitTargets, Inputs
from daisy_runtime.runtime.gait_task import LOAD_BAND_RAD, GaitTask
from daisy_runtime.runtime.safety import Watchdogs

TILTED = np.array([0.995, 0.03, -0.08, 0.01]) / np.linalg.norm([0.995, 0.03, -0.08, 0.01])


def _feedback(q, t_s):
    return ActuatorFeedback(q, np.zeros(18), np.zeros(18), np.ones(18, bool), t_s)


def _walking_gait(stairs, rng, walk_ticks: int = 7):
    """A gait task stood up and `walk_ticks` into the walk (the joints follow each command
    exactly, the IMU tilted so the attitude correction is at work), its last snapshot and the
    inputs of its next tick: noisy feedback and foothold targets for the legs in swing."""
    model = RobotModel.of(stairs.robot)
    gait = GaitTask(stairs, model, Watchdogs(stairs.safety), adaptive=True)
    gait.request_go()  # walk once standing
    q, t, walked, snap = model.rest_q.copy(), 0.0, 0, None
    while walked < walk_ticks:
        imu = ImuSample(TILTED, np.zeros(3), np.zeros(3), t)
        snap = gait.update(t, gait.dt, Inputs(t, feedback=_feedback(q, t), imu=imu))
        if snap.command is not None:
            q = snap.command.position_rad
        walked += snap.walking
        t += gait.dt
        assert t < 60.0, "the gait never walked"
    swing = ~snap.output.stance
    targets = GaitTargets(
        dx_m=np.where(swing, rng.uniform(-0.04, 0.04, 6), 0.0),
        dy_m=np.where(swing, rng.uniform(-0.02, 0.02, 6), 0.0),
        swing_id=snap.swing_id.copy(),
        body_shift_m=0.01,
        pitch_target_rad=0.05,
    )
    fb = _feedback(q + rng.normal(0.0, 0.02, 18), t)
    imu = ImuSample(TILTED, np.zeros(3), np.zeros(3), t)
    return gait, snap, Inputs(t, feedback=fb, imu=imu, targets=targets)


def _sent(snap):
    (command,) = [value for kind, value in snap.effects if kind == "command"]
    return command


@pytest.mark.parametrize("max_rate", [50.0, 0.1])  # 0.1 rad/s: the gate cuts steps
def test_walk_tick_is_its_parts_one_by_one(stairs, max_rate):
    rng = np.random.default_rng(4)
    stairs = stairs.model_copy(
        update={"safety": stairs.safety.model_copy(update={"max_target_rate_rad_s": max_rate})}
    )
    gait, before, inputs = _walking_gait(stairs, rng)
    assert np.any(before.c_y_offset != 0.0)  # the attitude correction is in the command
    ref = copy.deepcopy(gait)  # the same state, stepped by hand below
    t, fb, imu, targets = inputs.t_s, inputs.feedback, inputs.imu, inputs.targets
    after = gait.update(t, gait.dt, inputs)
    sent = _sent(after)

    # By hand: the CPG toward Eq. 10-11's targets, the offsets, the command, the gate.
    state, out = step(ref.state, ref.cpg_targets(targets), ref.gains, ref.dt)
    swing_id, landed_dx, landed_dy, lift_dy, active_dx, active_dy = foothold_offsets(
        out.stance,
        before.output.stance,
        before.swing_id,
        targets.swing_id,
        targets.dx_m,
        targets.dy_m,
        before.landed_dx_m,
        before.landed_dy_m,
        before.track_lift_m - before.track_y_m,
    )
    model, a, p = RobotModel.of(stairs.robot), ref.attitude_gains, state.params
    g = model.geom
    _, q6, _, offset, _, _, effort = walk_command(
        out.theta1,
        out.theta2,
        out.phase,
        np.ascontiguousarray(state.theta[:, 1]),
        p.c_x,
        p.c_y,
        before.track_y_m + lift_dy,
        before.track_y_m + active_dy,
        True,
        float(before.foot_dz_m),
        True,
        imu.orientation_wxyz,
        True,
        targets.pitch_target_rad,
        before.c_y_offset,
        a.rate_per_s,
        a.restore_per_s,
        a.limit_rad,
        ref.dt,
        LOAD_BAND_RAD,
        fb.position_rad.reshape(6, 3),
        float(model.com_xy[0]),
        float(model.com_xy[1]),
        model.weight_n,
        model.thigh_kg,
        model.shin_kg,
        g.mount_angle_rad,
        g.joint_signs,
        *g.kernel_args,
    )
    gate = ref.gate
    safe = gate.check(q6.reshape(-1), t)
    velocity = gate.velocity((safe - before.command.position_rad) / ref.dt, t)
    ramp = ref.feed_forward_ramp(t)  # startup.feed_forward with_load: 1 once standing

    np.testing.assert_array_equal(gait.state.theta, state.theta)
    np.testing.assert_array_equal(after.params.as_array(), state.params.as_array())
    for name, value in [
        ("swing_id", swing_id),
        ("landed_dx_m", landed_dx),
        ("landed_dy_m", landed_dy),
        ("active_dx_m", active_dx),
        ("active_dy_m", active_dy),
        ("track_lift_m", before.track_y_m + lift_dy),
    ]:
        np.testing.assert_array_equal(getattr(after, name), value, err_msg=name)
    np.testing.assert_array_equal(after.c_y_offset, offset)
    np.testing.assert_array_equal(sent.position_rad, safe)
    np.testing.assert_array_equal(sent.velocity_rad_s, velocity)
    np.testing.assert_allclose(sent.effort_nm, ramp * effort.reshape(-1), rtol=1e-15, atol=0)
    assert after.gate_counts == gate.counts
    if max_rate < 1:
        assert gate.counts.step_limited > 0  # the case exercised the step limit


def test_non_finite_command_holds_the_last_good(stairs):
    """A NaN reaching the walking tick's gate sends the last good command, counted."""
    rng = np.random.default_rng(5)
    gait, before, inputs = _walking_gait(stairs, rng)
    nan_before = before.gate_counts.nan_commands
    gait.state = replace(gait.state, theta=np.full((6, 2), np.nan))
    after = gait.update(inputs.t_s, gait.dt, inputs)
    sent = _sent(after)
    np.testing.assert_array_equal(sent.position_rad, before.command.position_rad)
    assert after.gate_counts.nan_commands == nan_before + 1
    assert np.isfinite(sent.velocity_rad_s).all() and np.isfinite(sent.effort_nm).all()
