"""The 50 Hz walking tick's numerics, from the CPG step to the gated command, in one compiled call.

`walk_tick` is the whole tick: the CPG step (`cpg._step`), the per-swing foothold offsets of
Section IV-C (`foothold_offsets`), `walk_command`, and the command gate's position and velocity
checks (`command_gate.gate_positions`, `gate_velocities`). The Python side keeps only what
must be Python: the state's dataclasses, the gate's counts and log lines, the driver calls.

`walk_command` composes, leg by leg and with the same compiled formulas as the functions it
names: the tracks in use (`tracks_in_use`, as `GaitTask.track_at`), the joint command
(`joint_command`: level-ground offset, elbow IK of Eq. 5 / 12, HEBI mapping), the attitude
correction through c_y (`attitude_step`, from the IMU's roll and pitch, the feet by forward
kinematics and their reach), the load share of the stance hand-over (`load_share`) and the
feed-forward efforts through the measured pose (`statics.feed_forward`). One call instead of
~40 numpy calls on 6-element arrays: the tick's budget is 200 us (daisy-bench cpg_tick_us).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from daisy_runtime.core.attitude import attitude_step_kernel, roll_pitch_of
from daisy_runtime.core.command_gate import gate_positions, gate_velocities
from daisy_runtime.core.cpg import _step
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import GeometryArgs, foot_points_kernel, leg_reach
from daisy_runtime.core.locomotion import (
    joint_command_kernel,
    lateral_shift,
    shifted_track_theta1,
    tracks_in_use,
)
from daisy_runtime.core.statics import feed_forward_kernel, load_share


class WalkArgs(NamedTuple):
    """The walking tick's constant arguments: fixed while the gait, the body height, the
    attitude gains and the robot stay the same."""

    level: bool  # the level-ground stance offset is on
    foot_dz: float  # its foot height offset, m
    attitude_on: bool
    att_rate: float  # the attitude correction's rate, 1/s
    att_restore: float  # its restore rate without IMU, 1/s
    att_limit: float  # its c_y limit, rad
    band: float  # the stance hand-over's load band, rad
    com_x: float  # the centre of mass in the body frame, m
    com_y: float
    weight: float  # the robot's weight, N
    thigh: float  # link masses, kg
    shin: float
    gamma: np.ndarray  # (6,) leg mount angles, rad
    signs: np.ndarray  # (18,) HEBI joint signs
    geometry: GeometryArgs


class GateArgs(NamedTuple):
    """The command gate's limits: joint range (18,) rad, step per tick rad, velocity rad/s."""

    q_min: np.ndarray
    q_max: np.ndarray
    max_step: float
    v_max: float


@kernel()
def walk_command(
    theta1,
    theta2,
    phase,
    theta2_raw,
    c_x,
    c_y,
    track_lift,
    track_land,
    level,
    foot_dz,
    attitude_on,
    quat,
    have_imu,
    pitch_target,
    c_y_offset,
    att_rate,
    att_restore,
    att_limit,
    dt,
    band,
    q_measured,
    com_x,
    com_y,
    weight,
    thigh,
    shin,
    gamma,
    signs,
    base_x,
    base_y,
    side,
    f,
    l2,
    l3,
    z0,
):
    """Returns theta (6, 3) and q (6, 3) rad, reachable (6,), the new c_y offsets (6,) rad and
    the legs held at their limit (6,), the load share (6,) and the efforts (6, 3) N m.

    theta1, theta2: the CPG's commanded outputs (theta2 clamped), phase (6,) rad; theta2_raw:
    the oscillators' theta2 before the clamp; c_x, c_y the parameters in force (rad); tracks
    (m, body y); quat (w, x, y, z) of the body when have_imu; q_measured (6, 3) HEBI rad."""
    n = theta1.shape[0]
    track = tracks_in_use(track_lift, track_land, phase)
    theta, q, reachable = joint_command_kernel(
        theta1, theta2, c_x, track, level, foot_dz, gamma, base_x, base_y, side, f, l2, l3, z0
    )
    offset, held = c_y_offset.copy(), np.zeros(n, dtype=np.bool_)
    if attitude_on and have_imu:
        roll, pitch = roll_pitch_of(quat[0], quat[1], quat[2], quat[3])
        feet = foot_points_kernel(theta, base_x, base_y, side, f, l2, l3, z0)
        reach = np.empty(n)
        for i in range(n):
            reach[i] = leg_reach(theta[i, 1], theta[i, 2], l2, l3)
        offset, held = attitude_step_kernel(
            c_y_offset,
            -roll,
            pitch_target - pitch,
            np.ascontiguousarray(feet[:, :2]),
            reach,
            att_rate,
            att_restore,
            att_limit,
            dt,
        )
    share = load_share(theta2_raw, c_y, band)
    effort = feed_forward_kernel(
        q_measured,
        share,
        quat,
        have_imu,
        com_x,
        com_y,
        weight,
        thigh,
        shin,
        gamma,
        signs,
        base_x,
        base_y,
        side,
        f,
        l2,
        l3,
        z0,
    )
    return theta, q, reachable, offset, held, share, effort


@kernel()
def foothold_offsets(
    stance,
    was_stance,
    swing_id,
    target_swing_id,
    target_dx,
    target_dy,
    landed_dx,
    landed_dy,
    lift_dy,
):
    """Section IV-C's per-swing corrections, (6,) each, offsets in m (body frame).

    A leg lifting off (stance -> swing) starts swing swing_id + 1 and lifts from the track it
    landed on; the controller's (target_dx, target_dy) apply to leg i only while
    target_swing_id[i] is its swing (a leg's corrections reset at each lift-off); a leg landing
    keeps the offsets it landed with until it lifts again. Returns the new (swing_id,
    landed_dx, landed_dy, lift_dy) and the offsets in force (active_dx, active_dy): the landed
    ones in stance, the swing's own in flight."""
    n = stance.shape[0]
    new_id, new_ldx, new_ldy = swing_id.copy(), landed_dx.copy(), landed_dy.copy()
    new_lift, active_dx, active_dy = lift_dy.copy(), np.empty(n), np.empty(n)
    for i in range(n):
        if was_stance[i] and not stance[i]:  # lift-off
            new_id[i] += 1
            new_lift[i] = landed_dy[i]
        mine = target_swing_id[i] == new_id[i]
        swing_dx = target_dx[i] if mine else 0.0
        swing_dy = target_dy[i] if mine else 0.0
        if stance[i] and not was_stance[i]:  # touchdown
            new_ldx[i], new_ldy[i] = swing_dx, swing_dy
        if stance[i]:
            active_dx[i], active_dy[i] = new_ldx[i], new_ldy[i]
            new_lift[i] = new_ldy[i]
        else:
            active_dx[i], active_dy[i] = swing_dx, swing_dy
    return new_id, new_ldx, new_ldy, new_lift, active_dx, active_dy


@kernel()
def walk_tick(
    theta,
    p_rad,
    stroke_rad,
    cpg_args,
    was_stance,
    swing_id,
    target_swing_id,
    target_dx,
    target_dy,
    landed_dx,
    landed_dy,
    lift_dy,
    track_y,
    lateral_landed,
    lateral_target,
    quat,
    have_imu,
    pitch_target,
    c_y_offset,
    q_measured,
    last_good,
    have_last_good,
    last_q,
    have_last_q,
    ramp,
    walk_args,
    gate_args,
):
    """One walking tick. theta (6, 2), p_rad (4, 6) the CPG state (rad); its targets are
    stroke_rad (6, 6: a, b, c_x, c_y, rad, and the steering map of `stroke_now_kernel`) with
    c_y_offset (6,) added to c_y; cpg_args =
    `CpgGains.step_args(dt)`; the offsets' state as `foothold_offsets`; track_y (6,) the
    nominal tracks (m); lateral_landed, lateral_target (6,) the lateral strides a leg stands
    on and its next swing lands with (m, `locomotion.lateral_shift`); quat (w, x, y, z) when
    have_imu; q_measured (18,), last_good (18,) the gate's last command, last_q (18,) the last
    command sent (rad); ramp the feed-forward ramp in [0, 1]; walk_args a `WalkArgs`,
    gate_args a `GateArgs`.

    Returns (CPG: theta, p, substeps, the observed outputs), (offsets: as
    `foothold_offsets`), (command: q (18,) before the gate, reachable, the new c_y offsets,
    the legs held at their attitude limit), (gate: safe (18,), limited, stepped, finite, the
    velocity before its check, the safe velocity, clamped, effort (18,) N m)."""
    dt = cpg_args.dt
    target_rad = stroke_rad[:4].copy()
    target_rad[3] += c_y_offset  # the attitude correction through c_y
    x, p, n_sub, observed = _step(
        theta,
        p_rad,
        target_rad,
        cpg_args.k,
        dt,
        cpg_args.tau,
        cpg_args.max_substeps,
        cpg_args.comoving,
        cpg_args.gains,
    )
    theta1, theta2, psi, _, stance, _, _ = observed
    # the steered stroke (stroke.stroke_now_kernel): the nominal one's when not steering
    c_x = p[2] + stroke_rad[4]
    theta1 = theta1 + stroke_rad[4] + (stroke_rad[5] - 1.0) * (theta1 - p[2])
    offsets = foothold_offsets(
        stance,
        was_stance,
        swing_id,
        target_swing_id,
        target_dx,
        target_dy,
        landed_dx,
        landed_dy,
        lift_dy,
    )
    lift, active_dy = offsets[3], offsets[5]
    # steering's lateral strides move the track under stance and swing alike (swing_track is
    # affine, so adding them to both ends adds them to every track in use)
    # a leg touching down this tick stands on its swing's lateral stride (the gait task
    # latches it after the tick)
    landed_now = np.where(stance & ~was_stance, lateral_target, lateral_landed)
    lateral = lateral_shift(psi, landed_now, lateral_target)
    w, g = walk_args, walk_args.geometry
    track = tracks_in_use(track_y + lift, track_y + active_dy, psi)
    theta1 = shifted_track_theta1(theta1, track, lateral, g.base_y, g.side, g.f)
    _, q6, reachable, offset, held, _, effort6 = walk_command(
        theta1,
        theta2,
        psi,
        np.ascontiguousarray(x[:, 1]),
        c_x,
        p[3],
        track_y + lift + lateral,
        track_y + active_dy + lateral,
        w.level,
        w.foot_dz,
        w.attitude_on,
        quat,
        have_imu,
        pitch_target,
        c_y_offset,
        w.att_rate,
        w.att_restore,
        w.att_limit,
        dt,
        w.band,
        q_measured.reshape(6, 3),
        w.com_x,
        w.com_y,
        w.weight,
        w.thigh,
        w.shin,
        w.gamma,
        w.signs,
        g.base_x,
        g.base_y,
        g.side,
        g.f,
        g.l2,
        g.l3,
        g.z0,
    )
    q = q6.reshape(-1)
    safe, limited, stepped, finite = gate_positions(
        q, gate_args.q_min, gate_args.q_max, last_good, have_last_good, gate_args.max_step
    )
    velocity = (safe - last_q) / dt if have_last_q else np.zeros_like(safe)
    safe_velocity, clamped = gate_velocities(velocity, gate_args.v_max)
    effort = ramp * effort6.reshape(-1)
    return (
        (x, p, n_sub, observed),
        offsets,
        (q, reachable, offset, held),
        (safe, limited, stepped, finite, velocity, safe_velocity, clamped, effort),
    )
