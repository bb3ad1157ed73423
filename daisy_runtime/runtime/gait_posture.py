"""The phases around the walk: the kit's stand-up and sit-down with their weight feed-forward, a
restart of the gait after a re-sync, and the kernels' warm-up."""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.command_gate import CommandGate
from daisy_runtime.core.cpg import (
    initial_state,
    observe,
    step,
)
from daisy_runtime.core.finite import all_finite
from daisy_runtime.core.kinematics import (
    actuator_from_paper,
    elbow_ik,
)
from daisy_runtime.core.locomotion import (
    initial_phases,
    joint_command,
)
from daisy_runtime.core.posture import (
    kit_sit_down,
    kit_stand_up,
    legs_loaded,
)
from daisy_runtime.core.statics import feed_forward
from daisy_runtime.messages import ActuatorFeedback, ImuSample
from daisy_runtime.runtime.gait_guards import watched_error
from daisy_runtime.runtime.gait_phase import (  # noqa: F401 (moved there)
    HANDOVER_S,
    LEGS_MOVE_S,
    LEGS_PERIOD_S,
    LOAD_BAND_RAD,
    Phase,
)
from daisy_runtime.runtime.safety import imu_finite, module_reports, worst_abs


class GaitPosture:
    def _cpg_pose(self, state) -> np.ndarray:
        out = observe(state, self.gains)
        c_x = state.params.c_x
        return joint_command(self.geom, out, self.nominal.track_y_m, c_x, self.foot_dz).q

    def _mid_stroke_pose(self) -> np.ndarray:
        """(6, 3) HEBI angles with every foot at its stroke's centre, at the stance height."""
        p, track = self.nominal_params, self.nominal.track_y_m
        theta3 = elbow_ik(self.geom, p.c_x, p.c_y, track).theta3
        return actuator_from_paper(self.geom, np.stack([p.c_x, p.c_y, theta3], axis=1))

    def feed_forward_ramp(self, t_s: float) -> float:
        """The weight feed-forward's scale in [0, 1]: 1 once phased in with the load during the
        stand-up (`with_load`); with `after_standing` (HEBI's kit) 0 until standing, then a
        linear ramp over `effort_ramp_s`."""
        if self.scenario.startup.feed_forward == "with_load":
            return 1.0
        if self._ff_start_s is None:
            return 0.0
        return min(1.0, (t_s - self._ff_start_s) / self.ramp_s) if self.ramp_s > 0 else 1.0

    def warm_up(self) -> None:
        """Run the tick's compiled kernels once (CPG step, joint command, the walking tick,
        feed-forward, gate, stroke check) on the nominal gait, sending nothing and changing no
        state: their first call loads them from numba's cache (~20 ms in all) or, on the first
        run after an install, compiles them (~20 s); neither may happen inside a 20 ms tick."""
        _, out = step(self.state, self.state.params, self.gains, self.dt)
        q = joint_command(
            self.geom, out, self.track_at(out.phase), self.state.params.c_x, self.foot_dz
        ).q.reshape(-1)
        self._feed_forward(q, np.ones(6), None)
        fake_imu = ImuSample(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), 0.0)
        imu_finite(fake_imu), all_finite((q,))
        legs, flags = np.ones(6, dtype=bool), np.zeros(18, dtype=bool)  # the guards' checks
        module_reports(flags, q, q, flags), worst_abs(watched_error(q, q, legs)[0])
        for imu in (None, fake_imu):
            self._walk_kernel(self.targets, imu, q, 1.0)
        self.stroke_reachable(np.zeros(6), np.zeros(6))
        spare = CommandGate(self.gate.q_min, self.gate.q_max, self.gate.names)  # counts nothing
        spare.velocity(np.zeros(18), 0.0), spare.check(q, 0.0)
        for make in (kit_stand_up, kit_sit_down):  # the stand-up's and sit-down's IK and FK
            make(self.geom, self.rest_q, self.first_pose_q, self.sitting_foot_z_m, 1.0).at(0.5)
        legs_loaded(self.geom, self.rest_q, self.foot_radius_m, self.chassis_bottom_m)

    def _restart_gait(self) -> None:
        """The CPG back at its first pose (the one the stand-up ends in), no foothold offsets
        or attitude correction carried over: a walk after a re-sync starts as the first did.
        The swing counters go on (the planner's snapshots refer to them)."""
        self.state = initial_state(self.nominal_params, initial_phases(self.gait_name))
        self._stance = observe(self.state, self.gains).stance
        self.last_output = None
        zero = np.zeros(6)
        self._landed_dx, self._landed_dy, self.lift_dy = zero.copy(), zero.copy(), zero.copy()
        self.active_dx, self.active_dy, self.c_y_offset = zero.copy(), zero.copy(), zero.copy()
        self.first_pose_q = self._cpg_pose(self.state).reshape(-1)

    def _stand_up(self, t_s: float, from_q: np.ndarray) -> None:
        """The stand-up (posture.kit_stand_up) from from_q to the gait's first pose."""
        if self.phases:  # a stand-up after a re-sync: the gait starts over
            self._restart_gait()
        self._stand = kit_stand_up(
            self.geom, from_q, self.first_pose_q, self.sitting_foot_z_m, self.stand_up_s
        )
        self._enter(Phase.STAND_UP, t_s, from_q)
        self._led("standing")

    def _load_effort(self, q: np.ndarray, fb: ActuatorFeedback, imu) -> np.ndarray:
        """The feed-forward while the body goes up or down on the ground: the legs' own weight,
        and the body's phased in as the feet take it, the commanded pose q (18,) saying when
        (`posture.legs_loaded`: the measured one lags it by the very error the feed-forward
        is there to remove); with `after_standing` (HEBI's kit) the body's only once
        standing, ramped."""
        carried = legs_loaded(self.geom, q, self.foot_radius_m, self.chassis_bottom_m)
        if self.scenario.startup.feed_forward == "after_standing":
            carried = self.feed_forward_ramp(self._now_s) if self.phase is Phase.SIT_DOWN else 0.0
        # all six feet share it: the body goes up and down on all six (posture.kit_stand_up)
        return self._feed_forward(fb.position_rad, np.ones(6), imu, carried).reshape(-1)

    def _sit_down(self, t_s: float, from_q: np.ndarray, then_wait: bool = False) -> None:
        """Sit down from from_q (18,) rad: the stand-up backwards (posture.kit_sit_down);
        then_wait: then sit and wait for go (a re-sync), else the run is done."""
        self._sit_then_wait = then_wait
        self._stand = kit_sit_down(
            self.geom, from_q, self.rest_q, self.sitting_foot_z_m, self.sit_down_s
        )
        self._enter(Phase.SIT_DOWN, t_s, from_q)
        self._led("standing")

    def _send_pose(self, t_s, q, fb, imu, effort) -> None:
        """A pose command through the gate; effort: (18,) N m, a scale of the full weight
        feed-forward, or None for the full one (ramped in after standing)."""
        safe = self.gate.check(q, t_s)
        if safe is None:
            return
        if effort is None or np.ndim(effort) == 0:
            scale = self.feed_forward_ramp(t_s) if effort is None else float(effort)
            effort = scale * self._feed_forward(fb.position_rad, np.ones(6), imu).reshape(-1)
        velocity = np.zeros(18) if self._last_q is None else (safe - self._last_q) / self.dt
        self._send(safe, self.gate.velocity(velocity, t_s), effort)

    def _feed_forward(
        self, q_measured: np.ndarray, share: np.ndarray, imu, weight_scale: float = 1.0
    ) -> np.ndarray:
        """Weight support through the measured pose, in the gravity frame when the IMU knows it
        (statics.feed_forward): `weight_scale` of the body's weight on the feet, the legs' own
        weight always."""
        return feed_forward(
            self.geom,
            q_measured,
            share,
            None if imu is None else imu.orientation_wxyz,
            self.com_xy,
            self.weight_n * weight_scale,
            self.thigh_kg,
            self.shin_kg,
        )
