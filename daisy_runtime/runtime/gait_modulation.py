"""What the operator's reference (`ports.GaitReference`) does to the gait (speed, steering,
gait and body height) and the walking tick's constant arguments rebuilt for it."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from daisy_runtime.core.gaits import phase_matrix_of
from daisy_runtime.core.locomotion import (
    nominal_parameters,
    stance_foot_dz,
    walking_speed,
)
from daisy_runtime.core.steering import Twist, leg_strides, stroke_centres_xy
from daisy_runtime.core.walk_tick import WalkArgs
from daisy_runtime.ports import GaitReference
from daisy_runtime.runtime.gait_phase import LOAD_BAND_RAD
from daisy_runtime.runtime.teleop import GaitRamp

log = logging.getLogger(__name__)


class GaitModulation:
    def _init_steering(self) -> None:
        """Per-leg strides (core/steering.py): the forward and lateral ones each leg stands on
        (landed), those its swing lands with (target, taken from the command at lift-off:
        a reference arriving mid-swing never moves a foot in the air), and the commanded
        ones; nominal until a reference steers."""
        self.feet_xy_m = stroke_centres_xy(self.geom, self.nominal)
        self._strides_clipped = False  # logged once per run of clipped references
        self.stride_command = np.full(6, float(self.nominal.stride_m))
        self.stride_target = self.stride_command.copy()
        self.stride_landed = self.stride_command.copy()
        self.lateral_command = np.zeros(6)
        self.lateral_target = np.zeros(6)
        self.lateral_landed = np.zeros(6)
        self.velocity_mps = (float(self.speed_mps), 0.0)
        self.turn_rad_s = 0.0
        self._turning = False  # some leg's strides differ from the command or its target

    def _latch_strides(self, stance_before: np.ndarray, stance: np.ndarray) -> None:
        """Legs lifting off take the commanded strides; legs touching down stand on them."""
        if self._turning:
            lift, touch = stance_before & ~stance, stance & ~stance_before
            self.stride_target = np.where(lift, self.stride_command, self.stride_target)
            self.lateral_target = np.where(lift, self.lateral_command, self.lateral_target)
            self.stride_landed = np.where(touch, self.stride_target, self.stride_landed)
            self.lateral_landed = np.where(touch, self.lateral_target, self.lateral_landed)
            self._turning = self._strides_differ()

    def _strides_differ(self) -> bool:
        return bool(
            np.any(self.stride_landed != self.stride_command)
            or np.any(self.stride_target != self.stride_command)
            or np.any(self.lateral_landed != self.lateral_command)
            or np.any(self.lateral_target != self.lateral_command)
        )

    def set_reference(self, ref: GaitReference, t_s: float) -> None:
        """The operator's reference into the gait: hold or walk, speed through omega_0, the
        twist through per-leg strides (taken at each leg's next lift-off), a gait change
        started at the next touchdown and ramped along `GaitRamp`."""
        self.holding = ref.holding
        if self.holding:
            return
        if ref.body_height_m != self.body_height_m:
            self.set_body_height(ref.body_height_m)
        omega = ref.omega0_rad_s
        if omega != self.gains.omega0_rad_s:
            self._set_gains(replace(self.gains, omega0_rad_s=omega))
        twist = Twist(ref.forward_mps, ref.sideways_mps, ref.turn_rad_s)
        self.stride_command, self.lateral_command, clipped = leg_strides(
            twist, self.feet_xy_m, omega, self.gains.duty, float(self.nominal.stride_m)
        )
        if clipped and not self._strides_clipped:  # the teleop task's limits were another gait's
            log.warning(
                "t=%.2f s: strides beyond the legs' bounds (s = %.3f m) for forward %+.4f m/s, "
                "turn %+.4f rad/s at this gait; clipped",
                t_s,
                self.nominal.stride_m,
                twist.forward_mps,
                twist.turn_rad_s,
            )
        self._strides_clipped = clipped
        self.velocity_mps = (float(ref.forward_mps), float(ref.sideways_mps))
        self.turn_rad_s = float(ref.turn_rad_s)
        self._turning = self._strides_differ()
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
