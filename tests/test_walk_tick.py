"""The compiled walking tick sends exactly what its parts, called one by one, would send: the CPG
step, the per-swing foothold offsets, the walking command (joints, attitude, feed-forward) and
the command gate with its accounting."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

from daisy_runtime.core.command_gate import CommandGate
from daisy_runtime.core.cpg import step
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.walk_tick import walk_command
from daisy_runtime.messages import ActuatorFeedback, ImuSample
from daisy_runtime.ports import GaitTargets, Inputs
from daisy_runtime.runtime.gait_task import LOAD_BAND_RAD, GaitTask, Phase
from daisy_runtime.runtime.safety import Watchdogs


def _walking_gait(stairs, rng):
    """A gait task part way through a stride and the inputs of its next tick."""
    gait = GaitTask(stairs, RobotModel.of(stairs.robot), Watchdogs(stairs.safety), adaptive=True)
    for _ in range(7):  # into the walk, part way through a stride
        gait.state, out = step(gait.state, gait.nominal_params, gait.gains, gait.dt)
        gait._offsets(out.stance)
    gait.phase, gait._phase_start_s, gait._first_tick_s = Phase.WALK, 0.0, 0.0
    q = gait.first_pose_q + rng.normal(0.0, 0.01, 18)
    gait._last_q, gait.gate._last_good = q, q.copy()
    gait.c_y_offset = rng.uniform(-0.03, 0.03, 6)
    swing = ~gait._stance
    targets = GaitTargets(
        dx_m=np.where(swing, rng.uniform(-0.04, 0.04, 6), 0.0),
        dy_m=np.where(swing, rng.uniform(-0.02, 0.02, 6), 0.0),
        swing_id=gait.swing_id.copy(),
        body_shift_m=0.01,
        pitch_target_rad=0.05,
    )
    gait.set_targets(targets)
    quat = np.array([0.995, 0.03, -0.08, 0.01])
    imu = ImuSample(quat / np.linalg.norm(quat), np.zeros(3), np.zeros(3), 0.1)
    fb = ActuatorFeedback(
        q + rng.normal(0.0, 0.02, 18), np.zeros(18), np.zeros(18), np.ones(18, bool), 0.1
    )
    return gait, Inputs(0.1, feedback=fb, imu=imu, targets=targets)


def _sent(snap):
    (command,) = [value for kind, value in snap.effects if kind == "command"]
    return command


@pytest.mark.parametrize("max_rate", [50.0, 0.1])  # 0.1 rad/s: the gate cuts steps
def test_walk_tick_is_its_parts_one_by_one(stairs, max_rate):
    rng = np.random.default_rng(4)
    stairs = stairs.model_copy(
        update={"safety": stairs.safety.model_copy(update={"max_target_rate_rad_s": max_rate})}
    )
    gait, inputs = _walking_gait(stairs, rng)
    ref = copy.deepcopy(gait)  # the same state, stepped by hand below
    fb, imu = inputs.feedback, inputs.imu
    sent = _sent(gait.update(0.1, gait.dt, inputs))

    # By hand: the CPG toward Eq. 10-11's targets, the offsets, the command, the gate.
    ref.state, out = step(ref.state, ref._targets_now(), ref.gains, ref.dt)
    ref._offsets(out.stance)
    g, a, p = ref.geom, ref.attitude_gains, ref.state.params
    _, q6, _, offset, _, _, effort = walk_command(
        out.theta1,
        out.theta2,
        out.phase,
        np.ascontiguousarray(ref.state.theta[:, 1]),
        p.c_x,
        p.c_y,
        ref.track_lift,
        ref.track_land,
        True,
        float(ref.foot_dz),
        True,
        imu.orientation_wxyz,
        True,
        0.05,
        ref.c_y_offset,
        a.rate_per_s,
        a.restore_per_s,
        a.limit_rad,
        ref.dt,
        LOAD_BAND_RAD,
        fb.position_rad.reshape(6, 3),
        float(ref.com_xy[0]),
        float(ref.com_xy[1]),
        ref.weight_n,
        ref.thigh_kg,
        ref.shin_kg,
        g.mount_angle_rad,
        g.joint_signs,
        *g.kernel_args,
    )
    gate: CommandGate = ref.gate
    safe = gate.check(q6.reshape(-1), 0.1)
    velocity = gate.velocity((safe - ref._last_q) / ref.dt, 0.1)
    ramp = ref._ramp(0.1)  # startup.feed_forward with_load: 1 once standing

    np.testing.assert_array_equal(gait.state.theta, ref.state.theta)
    np.testing.assert_array_equal(gait.state.params.as_array(), ref.state.params.as_array())
    for name in ("swing_id", "active_dx", "active_dy", "lift_dy", "_landed_dx", "_landed_dy"):
        np.testing.assert_array_equal(getattr(gait, name), getattr(ref, name), err_msg=name)
    np.testing.assert_array_equal(gait.c_y_offset, offset)
    np.testing.assert_array_equal(sent.position_rad, safe)
    np.testing.assert_array_equal(sent.velocity_rad_s, velocity)
    np.testing.assert_allclose(sent.effort_nm, ramp * effort.reshape(-1), rtol=1e-15, atol=0)
    assert gait.gate.counts == gate.counts
    if max_rate < 1:
        assert gate.counts.step_limited > 0  # the case exercised the step limit


def test_non_finite_command_holds_the_last_good(stairs):
    """A NaN reaching the walking tick's gate sends the last good command, counted."""
    rng = np.random.default_rng(5)
    gait, inputs = _walking_gait(stairs, rng)
    last = gait.gate.last_good.copy()
    gait.state = replace(gait.state, theta=np.full((6, 2), np.nan))
    sent = _sent(gait.update(0.1, gait.dt, inputs))
    np.testing.assert_array_equal(sent.position_rad, last)
    assert gait.gate.counts.nan_commands == 1
    assert np.isfinite(sent.velocity_rad_s).all() and np.isfinite(sent.effort_nm).all()
