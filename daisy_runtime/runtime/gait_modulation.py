"""What the operator's reference (`ports.GaitReference`) does to the gait (speed, heading,
gait and body height) and the walking tick's constant arguments rebuilt for it."""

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
from daisy_runtime.ports import GaitReference
from daisy_runtime.runtime.gait_phase import LOAD_BAND_RAD
from daisy_runtime.runtime.teleop import GaitRamp, turn_strides


class GaitModulation:
    def set_reference(self, ref: GaitReference, t_s: float) -> None:
        """The operator's reference into the gait: hold or walk, speed through omega_0,
        heading through per-leg strides (taken at each leg's next lift-off), a gait change
        started at the next touchdown and ramped along `GaitRamp`."""
        self.holding = ref.holding
        if self.holding:
            return
        if ref.body_height_m != self.body_height_m:
            self.set_body_height(ref.body_height_m)
        omega = ref.omega0_rad_s
        if omega != self.gains.omega0_rad_s:
            self._set_gains(replace(self.gains, omega0_rad_s=omega))
        width = float(np.mean(np.abs(self.nominal.track_y_m))) * 2.0
        duty = self.gains.duty
        self.stride_target = np.asarray(
            turn_strides(
                float(self.nominal.stride_m),
                ref.heading_rate_rad_s,
                omega * (1 - duty) / duty,
                width,
                tuple(self.geom.side),
            ),
            dtype=float,
        )
        self._turning = bool(np.any(self.stride_landed != self.stride_target))
        out = self.last_output
        if ref.gait is not None and ref.gait != self.gait_name and self._gait_ramp is None:
            if out is not None and np.any(out.stance & ~self._stance_before):
                self._gait_ramp = GaitRamp.between(self.gait_name, ref.gait, t_s)
                self.gait_name = ref.gait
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
