"""The 50 Hz walking tick's numerics after the CPG step, in one compiled call.

`walk_command` composes, leg by leg and with the same compiled formulas as the functions it
names: the tracks in use (`tracks_in_use`, as `GaitTask.track_at`), the joint command
(`joint_command`: level-ground offset, elbow IK of Eq. 5 / 12, HEBI mapping), the attitude
correction through c_y (`attitude_step`, from the IMU's roll and pitch, the feet by forward
kinematics and their reach), the load share of the stance hand-over (`load_share`) and the
feed-forward efforts through the measured pose (`statics.feed_forward`). One call instead of
~40 numpy calls on 6-element arrays: the tick's budget is 200 us (daisy-bench cpg_tick_us).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from daisy_runtime.attitude import attitude_step_kernel, roll_pitch_of
from daisy_runtime.kinematics import foot_points_kernel, leg_reach
from daisy_runtime.locomotion import joint_command_kernel, tracks_in_use
from daisy_runtime.statics import feed_forward_kernel, load_share


@njit(cache=True)
def walk_command(theta1, theta2, phase, theta2_raw, c_x, c_y, track_lift, track_land, level,
                 foot_dz, attitude_on, quat, have_imu, pitch_target, c_y_offset, att_rate,
                 att_restore, att_limit, dt, band, q_measured, com_x, com_y, weight, thigh, shin,
                 gamma, signs, base_x, base_y, side, f, l2, l3,
                 z0):  # fmt: skip  # pragma: no cover
    """Returns theta (6, 3) and q (6, 3) rad, reachable (6,), the new c_y offsets (6,) rad and
    the legs held at their limit (6,), the load share (6,) and the efforts (6, 3) N m.

    theta1, theta2: the CPG's commanded outputs (theta2 clamped), phase (6,) rad; theta2_raw:
    the oscillators' theta2 before the clamp; c_x, c_y the parameters in force (rad); tracks
    (m, body y); quat (w, x, y, z) of the body when have_imu; q_measured (6, 3) HEBI rad."""
    n = theta1.shape[0]
    track = tracks_in_use(track_lift, track_land, phase)
    theta, q, reachable = joint_command_kernel(theta1, theta2, c_x, track, level, foot_dz, gamma,
                                               base_x, base_y, side, f, l2, l3, z0)  # fmt: skip
    offset, held = c_y_offset.copy(), np.zeros(n, dtype=np.bool_)
    if attitude_on and have_imu:
        roll, pitch = roll_pitch_of(quat[0], quat[1], quat[2], quat[3])
        feet = foot_points_kernel(theta, base_x, base_y, side, f, l2, l3, z0)
        reach = np.empty(n)
        for i in range(n):
            reach[i] = leg_reach(theta[i, 1], theta[i, 2], l2, l3)
        offset, held = attitude_step_kernel(c_y_offset, -roll, pitch_target - pitch,
                                            np.ascontiguousarray(feet[:, :2]), reach, att_rate,
                                            att_restore, att_limit, dt)  # fmt: skip
    share = load_share(theta2_raw, c_y, band)
    effort = feed_forward_kernel(q_measured, share, quat, have_imu, com_x, com_y, weight, thigh,
                                 shin, gamma, signs, base_x, base_y, side, f, l2, l3,
                                 z0)  # fmt: skip
    return theta, q, reachable, offset, held, share, effort
