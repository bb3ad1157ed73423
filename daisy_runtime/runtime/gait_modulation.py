"""What a teleop command does to the gait (speed, heading, gait and body height) and the
walking tick's constant arguments rebuilt for it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from daisy_runtime.core.gaits import phase_matrix_of
from daisy_runtime.core.locomotion import (
    nominal_parameters,
    stance_foot_dz,
    walking_speed,
)
from daisy_runtime.core.walk_tick import WalkArgs
from daisy_runtime.runtime.gait_phase import LOAD_BAND_RAD
from daisy_runtime.runtime.teleop import BODY_HEIGHT_RATE_MPS, GaitRamp, turn_strides


class GaitModulation:
    def apply_teleop(self, cmd, t_s: float) -> None:
        """A teleop command (teleop.py) into the gait: hold or walk, speed through omega_0,
        heading through per-leg strides (taken at each leg's next lift-off), a gait change
        started at the next touchdown and ramped along `GaitRamp`."""
        # the height ramps by at most its rate over the time since the last call (a task
        # period; never more, so a long hold is not made up in one step)
        dt = min(t_s - self._height_t, 0.1) if self._height_t is not None else 0.1
        self._height_t = t_s
        self.holding = not cmd.walk or cmd.speed <= 0.0
        if self.holding:
            return
        wanted = self.scenario.cpg.body_height_m + (cmd.body_height_m or 0.0)
        if abs(wanted - self.body_height_m) > 1e-6:
            step = BODY_HEIGHT_RATE_MPS * dt
            change = float(np.clip(wanted - self.body_height_m, -step, step))
            self.set_body_height(self.body_height_m + change)
        omega = self.scenario.cpg.omega0_rad_s * cmd.speed
        if omega != self.gains.omega0_rad_s:
            self._set_gains(replace(self.gains, omega0_rad_s=omega))
        width = float(np.mean(np.abs(self.nominal.track_y_m))) * 2.0
        duty = self.gains.duty
        self.stride_target = np.asarray(
            turn_strides(
                float(self.nominal.stride_m),
                cmd.heading_rate_rad_s,
                omega * (1 - duty) / duty,
                width,
                tuple(self.geom.side),
            ),
            dtype=float,
        )
        self._turning = bool(np.any(self.stride_landed != self.stride_target))
        out = self.last_output
        if cmd.gait is not None and cmd.gait != self.gait_name and self._gait_ramp is None:
            if out is not None and np.any(out.stance & ~self._stance_before):
                self._gait_ramp = GaitRamp.between(self.gait_name, cmd.gait, t_s)
                self.gait_name = cmd.gait
        if out is not None:
            self._stance_before = out.stance
        if self._gait_ramp is not None:
            lags, duty, done = self._gait_ramp.at(t_s)
            self._set_gains(replace(self.gains, phase_matrix=phase_matrix_of(lags), duty=duty))
            if done:
                self._gait_ramp = None

    def _build_walk_args(self) -> WalkArgs:
        g, a = self.geom, self.attitude_gains
        return WalkArgs(
            self.foot_dz is not None,
            0.0 if self.foot_dz is None else float(self.foot_dz),
            bool(self.attitude_on),
            float(a.rate_per_s),
            float(a.restore_per_s),
            float(a.limit_rad),
            LOAD_BAND_RAD,
            float(self.com_xy[0]),
            float(self.com_xy[1]),
            float(self.weight_n),
            float(self.thigh_kg),
            float(self.shin_kg),
            g.mount_angle_rad,
            g.joint_signs,
            g.kernel_args,
        )

    def set_body_height(self, height_m: float) -> None:
        """Walk at this body height (m): the ground level c_y of every leg and the level-stance
        foot height for it (Eq. 15's stance at the new height). Callers ramp it."""
        cpg = self.scenario.cpg.model_copy(update={"body_height_m": float(height_m)})
        robot = self.scenario.robot
        self.nominal_params = nominal_parameters(robot, cpg)
        self.foot_dz = stance_foot_dz(robot, cpg) if cpg.level_stance else None
        self._walk_args = self._build_walk_args()
        self.body_height_m = float(height_m)

    def _set_gains(self, gains) -> None:
        """New CPG gains (teleop: speed, gait) and the body speed they walk at."""
        self.gains = gains
        self._cpg_args = gains.step_args(self.dt)
        self.speed_mps = walking_speed(float(self.nominal.stride_m), gains.omega0_rad_s, gains.duty)
