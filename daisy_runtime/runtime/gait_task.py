"""The 50 Hz task: stand up, walk on the CPG, sit down; every tick ends in one gated command.

Phases, as HEBI's Daisy kit does its soft start:

    STAND_UP  interpolate (smoothstep) from the present pose to the gait's first pose,
              feed-forward efforts ramping in over `effort_ramp_s`
    WALK      integrate the CPG toward the high-level controller's latest targets (an
              immutable snapshot, replaced by reference), elbow IK, level ground clamp
    SIT_DOWN  interpolate from the last command to the rest pose
    DONE      nothing more is sent; the runtime deactivates the drivers

Feed-forward efforts carry the body's weight on the grounded feet (`statics`), computed from
the measured joint angles, shared between tripods around each hand-over.
"""

from __future__ import annotations

import logging

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.core.attitude import AttitudeGains
from daisy_runtime.core.command_gate import CommandGate
from daisy_runtime.core.cpg import (
    CpgOutput,
    initial_state,
    observe,
    stepped_state,
)
from daisy_runtime.core.fixed_pose import fixed_pitch_rad
from daisy_runtime.core.locomotion import (
    cpg_gains,
    initial_phases,
    lateral_shift,
    nominal_parameters,
    nominal_stance,
    stance_foot_dz,
    tracks_in_use,
    walking_speed,
)
from daisy_runtime.core.posture import (
    RESYNC_HOLD_S,
    legs_loaded,
)
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.stroke import reachable
from daisy_runtime.core.walk_tick import GateArgs, walk_tick
from daisy_runtime.messages import ActuatorCommand, ActuatorFeedback, ImuSample
from daisy_runtime.ports import GaitSnapshot, GaitTargets, Inputs
from daisy_runtime.runtime.gait_guards import GaitGuards
from daisy_runtime.runtime.gait_modulation import GaitModulation
from daisy_runtime.runtime.gait_offsets import GaitOffsets
from daisy_runtime.runtime.gait_phase import (  # noqa: F401 (moved there)
    HANDOVER_S,
    LEGS_MOVE_S,
    LEGS_PERIOD_S,
    LOAD_BAND_RAD,
    Phase,
)
from daisy_runtime.runtime.gait_posture import GaitPosture
from daisy_runtime.runtime.safety import Watchdogs, imu_finite
from daisy_runtime.runtime.teleop import GaitRamp

log = logging.getLogger(__name__)

_NO_TILT = np.array([1.0, 0.0, 0.0, 0.0])  # the orientation passed when there is no IMU sample


def smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


_NO_PHASE = np.zeros(6)
_ALL_DOWN = np.ones(6, dtype=bool)
_NO_FEET = np.zeros(6, dtype=bool)


class GaitTask(GaitOffsets, GaitPosture, GaitModulation, GaitGuards):
    """Owns the CPG state and the command path to the actuators."""

    reads = ("feedback", "status", "imu")

    def __init__(
        self,
        scenario: Scenario,
        model: RobotModel,
        watchdogs: Watchdogs | None = None,
        adaptive: bool = False,
        legs: list[int] | None = None,
        carrying: bool = False,
    ):
        """Standing, it walks once `request_go` was called (taken once). legs: `--legs`
        (1-based legs to sweep in the air), None: stand up and walk. watchdogs: the feedback,
        modules' and tracking watchdogs (None: none). carrying: publish the feet carrying the
        body in every snapshot (leg odometry reads them)."""
        self.scenario = scenario
        self.model = model
        self.adaptive = adaptive
        self.carrying = carrying
        robot, cpg = scenario.robot, scenario.cpg
        self.geom = model.geom
        self.gains = cpg_gains(cpg)
        self.dt = 1.0 / scenario.rates.base_rate_hz
        self.nominal = nominal_stance(self.geom, cpg)
        self.nominal_params = nominal_parameters(robot, cpg)
        self.targets = GaitTargets()
        self.state = initial_state(self.nominal_params, initial_phases(cpg.gait))
        self.foot_dz = stance_foot_dz(robot, cpg) if cpg.level_stance else None
        self.speed_mps = walking_speed(cpg.stride_m, cpg.omega0_rad_s, self.gains.duty)
        self.gate = CommandGate(
            model.q_min,
            model.q_max,
            list(model.names),
            max_step_rad=scenario.safety.max_target_rate_rad_s * self.dt,
            v_max=model.v_max,
        )
        self.weight_n = model.weight_n
        self.com_xy = model.com_xy
        self.thigh_kg, self.shin_kg = model.thigh_kg, model.shin_kg
        st = scenario.startup
        self.stand_up_s, self.sit_down_s, self.ramp_s = (
            st.stand_up_s,
            st.sit_down_s,
            st.effort_ramp_s,
        )
        att = scenario.controller.attitude
        # the open loop corrects its attitude only toward a fixed pitch (core/fixed_pose.py)
        fixed = fixed_pitch_rad(scenario) is not None
        self.attitude_on = att.enabled and (adaptive or fixed)
        self.min_reach_m = scenario.controller.min_reach_m
        self.attitude_gains = AttitudeGains(
            att.rate_per_s, att.restore_per_s, float(np.radians(att.limit_deg))
        )
        self.c_y_offset = np.zeros(6)
        self.attitude_held = 0  # ticks with some leg's c_y correction at its limit
        self._ik_logged = np.zeros(6, dtype=bool)
        self.phase = Phase.STAND_UP
        self.watchdogs = watchdogs
        self.ik_unreachable = 0  # walking ticks with a foot out of reach
        self._effects: list = []  # this tick's writes, in order (the runtime makes them)
        self._events: list[str] = []  # this tick's walk events, in order (the listeners')
        self._status = None  # the modules' status this tick
        self._last_cmd: ActuatorCommand | None = None
        self.swing_id = np.zeros(6, dtype=np.int64)  # swings started, per leg
        self._landed_dx = np.zeros(6)  # offsets each grounded leg landed with
        self._landed_dy = np.zeros(6)
        self.active_dx = np.zeros(6)  # offsets of the foothold each leg stands on or swings to
        self.active_dy = np.zeros(6)
        self.lift_dy = np.zeros(6)  # dY of the track each leg lifted off from (stance: its own)
        self.last_output = None
        self.last_feedback = None
        self.last_imu = None  # the IMU sample the last tick read (telemetry)
        self._last_finite_q: np.ndarray | None = None  # for modules missing from feedback
        self._init_steering()  # per-leg strides (gait_modulation.py)
        self.holding = False  # teleop: every joint where it is, the CPG paused
        self._gait_ramp: GaitRamp | None = None  # a gait change under way
        self.gait_name = scenario.cpg.gait
        self._stance_before = np.ones(6, dtype=bool)  # at the last reference
        self.body_height_m = float(cpg.body_height_m)
        self.blended_resets = scenario.controller.blended_resets  # read every tick (offsets)
        self._silent_logged = False
        self._stance = observe(self.state, self.gains).stance
        self._phase_start_s: float | None = None
        self._from_q: np.ndarray | None = None
        self._last_q: np.ndarray | None = None
        self._stop_requested = False
        self._first_tick_s = 0.0
        self.first_pose_q = self._cpg_pose(self.state).reshape(-1)
        self.rest_q = model.rest_q
        self.go_requested, self.abort_requested = False, False
        self.foot_radius_m = model.foot_radius_m
        self.chassis_bottom_m = model.chassis_bottom_m  # the ground under the sitting robot
        self.sitting_foot_z_m = model.sitting_foot_z_m  # where the rest pose has the feet
        self.lifetime_s = model.lifetime_s
        self._stand = None  # the stand-up under way (posture.StandUp)
        self._ff_start_s: float | None = None  # `after_standing`: when the ramp began
        self._now_s = 0.0
        self._last_sent_s: float | None = None
        self._sent_before: np.ndarray | None = None  # the command before the newest (tracking)
        self.tracking_max_rad: dict[str, float] = {}  # per phase, the worst joint error
        self.handover_peak_rad_s = 0.0  # fastest joint in the first HANDOVER_S of a walk
        self.standing_height_m: float | None = None  # the body's height when walking began
        self.phases: list[tuple[float, str]] = []  # (t_s, phase entered), in order
        self._sit_then_wait = False  # the sit-down under way is a re-sync's: then SITTING
        self.legs = legs
        self._legs_q: np.ndarray | None = None
        self._legs_mask = np.zeros(18, dtype=bool)
        for leg in legs or ():
            self._legs_mask[3 * (leg - 1) : 3 * leg] = True
        self._legs_centre = self._mid_stroke_pose().reshape(-1)
        self._legs_amplitude = np.zeros((6, 3))
        self._legs_amplitude[:, 0] = self.nominal_params.a
        self._legs_amplitude = self._legs_amplitude.reshape(-1)
        # The walking tick's constant arguments, assembled once (see walk_tick.walk_tick).
        self._cpg_args = self.gains.step_args(self.dt)
        self._walk_args = self._build_walk_args()
        gate = self.gate
        self._gate_args = GateArgs(gate.q_min, gate.q_max, gate.max_step_rad, gate.v_max)

    @property
    def walking(self) -> bool:
        return self.phase is Phase.WALK

    def stance_now(self) -> np.ndarray:
        """(6,) the feet carrying the body: the CPG's stance while walking; all six standing;
        standing up or sitting down, those not stepping once the chassis is off the ground;
        none otherwise (sitting, limp, legs in the air: no foot is an anchor)."""
        out, phase = self.last_output, self.phase
        if phase is Phase.WALK and out is not None:
            return out.stance.copy()
        if phase in (Phase.STANDING, Phase.HOLD):
            return np.ones(6, dtype=bool)
        if phase in (Phase.STAND_UP, Phase.SIT_DOWN) and self._last_q is not None:
            elapsed = self._now_s - self._phase_start_s
            carried = legs_loaded(
                self.geom, self._last_q, self.foot_radius_m, self.chassis_bottom_m
            )
            return ~self._stand.lifted(elapsed) & (carried > 0.5)
        return np.zeros(6, dtype=bool)

    @property
    def track_lift(self) -> np.ndarray:
        """(6,) body-frame y (m) of the track each leg lifted off from (stance: its own)."""
        return self.nominal.track_y_m + self.lift_dy

    @property
    def track_land(self) -> np.ndarray:
        """(6,) body-frame y (m) of the track each leg stands on or swings to: d_i + dY_i."""
        return self.nominal.track_y_m + self.active_dy

    def track_at(self, phase: np.ndarray) -> np.ndarray:
        """(6,) the tracks in use at these phases: a swing moves its foot from track_lift to
        track_land (`swing_track`), a grounded foot stays on its own. A reset or correction
        of dY thus never moves a foot sideways at lift-off (the elbow would jump)."""
        phase = np.asarray(phase, float)
        lateral = lateral_shift(phase, self.lateral_landed, self.lateral_target)
        return tracks_in_use(self.track_lift, self.track_land, phase) + lateral

    # --- poses ---

    # --- the controller's corrections, turned into CPG parameter targets ---

    def stroke_reachable(self, dx_m: np.ndarray, dy_m: np.ndarray) -> np.ndarray:
        """(6,) `stroke.reachable` for these foothold offsets on the gait as it is now."""
        return reachable(self.snapshot(self._now_s), self.geom, dx_m, dy_m, self.min_reach_m)

    def _walk_kernel(self, targets: GaitTargets, imu, q_measured: np.ndarray, ramp: float):
        """`walk_tick.walk_tick` on the present state toward `targets`: changes nothing."""
        quat = _NO_TILT if imu is None else np.ascontiguousarray(imu.orientation_wxyz, float)
        gate, last_q = self.gate, self._last_q
        return walk_tick(
            self.state.theta,
            self.state.params.as_array(),
            self._stroke_now(targets.body_shift_m),
            self._cpg_args,
            self._stance,
            self.swing_id,
            targets.swing_id,
            targets.dx_m,
            targets.dy_m,
            self._landed_dx,
            self._landed_dy,
            self.lift_dy,
            self.nominal.track_y_m,
            self.lateral_landed,
            self.lateral_target,
            quat,
            imu is not None,
            targets.pitch_target_rad,
            self.c_y_offset,
            np.ascontiguousarray(q_measured, float),
            gate.last_good,
            gate.has_last,
            gate.last_good if last_q is None else last_q,
            last_q is not None,
            ramp,
            self._walk_args,
            self._gate_args,
        )

    def _walk(self, t_s: float, fb: ActuatorFeedback, imu) -> np.ndarray:
        """One walking tick, sent: the CPG toward the latest targets (one snapshot for the
        tick), the foothold offsets, the joint command with attitude and feed-forward, the
        gate. Returns the joint targets before the gate (18,) rad."""
        targets = self.targets
        cpg, offsets, command, gated = self._walk_kernel(
            targets, imu, fb.position_rad, self.feed_forward_ramp(t_s)
        )
        theta, p, n_sub, observed = cpg
        self.state = stepped_state(self.state, theta, p, self.dt)
        out = CpgOutput.of(observed, n_sub)
        self._take_offsets(offsets)
        self._latch_strides(self._stance, out.stance)
        self._stance = out.stance
        self.last_output = out
        q, reachable, offset, held = command
        if not reachable.all():
            self._unreachable(t_s, reachable)
        if self.attitude_on and imu is not None:
            self.c_y_offset = offset
            self.attitude_held += int(held.any())
        self._events.append("walk_tick")
        safe, limited, stepped, finite, velocity, safe_velocity, clamped, effort = gated
        safe = self.gate.accept(q, safe, limited, stepped, finite, t_s)
        if safe is not None:
            self._send(
                safe, self.gate.accept_velocity(velocity, safe_velocity, clamped, t_s), effort
            )
        return q

    def _send(self, safe: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> None:
        """Send a gated command (rad, rad/s, N m; (18,) each)."""
        self._last_q = safe
        self._last_cmd = ActuatorCommand(safe, velocity, effort)
        self._last_sent_s = self._now_s
        self._effects.append(("command", self._last_cmd))

    def _hold(self) -> None:
        """The last command again, at rest: every joint where it was sent (already gated)."""
        effort = self._last_cmd.effort_nm if self._last_cmd is not None else np.zeros(18)
        self._send(self._last_q, np.zeros(18), effort)

    @property
    def last_command(self) -> ActuatorCommand | None:
        """The last command sent (gated), None before the first."""
        return self._last_cmd

    # --- control ---

    def set_targets(self, targets: GaitTargets) -> None:
        """The planner's targets in force (what `update` takes from its inputs)."""
        self.targets = targets

    @property
    def stop_requested(self) -> bool:
        return self._stop_requested

    def request_stop(self) -> None:
        """Finish walking and sit down (the robot's answer to Ctrl-C, SIGTERM, duration end)."""
        self._stop_requested = True

    @property
    def done(self) -> bool:
        return self.phase is Phase.DONE

    def update(self, t_s: float, period_s: float, inputs: Inputs) -> GaitSnapshot:
        """One tick on the inputs the runtime read (feedback, status, IMU, the planner's
        targets); returns the snapshot with this tick's effects for the runtime to write."""
        self._effects, self._events = [], []
        self._status = inputs.status
        self.targets = inputs.targets
        self._run(t_s, inputs.feedback, inputs.imu)
        return self.snapshot(t_s)

    def snapshot(self, t_s: float) -> GaitSnapshot:
        """The gait's state after the tick at t_s, with the tick's effects and events."""
        n = self.nominal
        return GaitSnapshot(
            t_s=t_s,
            phase=self.phase.value,
            walking=self.phase is Phase.WALK,
            carrying=self.stance_now() if self.carrying else _NO_FEET,
            output=self.last_output,
            params=self.state.params,
            nominal=self.nominal_params,
            u_back_m=n.u_back_m,
            track_y_m=n.track_y_m,
            stride_m=float(n.stride_m),
            stride_target_m=self.stride_target,
            lateral_target_m=self.lateral_target,
            c_y_offset=self.c_y_offset,
            swing_id=self.swing_id,
            active_dx_m=self.active_dx,
            active_dy_m=self.active_dy,
            landed_dx_m=self._landed_dx,
            landed_dy_m=self._landed_dy,
            # where the swings lift off and land, the lateral strides' ends included
            track_lift_m=self.track_lift - 0.5 * self.lateral_landed,
            track_land_m=self.track_land + 0.5 * self.lateral_target,
            foot_dz_m=self.foot_dz,
            omega0_rad_s=float(self.gains.omega0_rad_s),
            speed_mps=float(self.speed_mps),
            velocity_mps=self.velocity_mps,
            turn_rad_s=self.turn_rad_s,
            gait=self.gait_name,
            first_pose_q=self.first_pose_q,
            targets=self.targets,
            feedback=self.last_feedback,
            imu=self.last_imu,
            command=self._last_cmd,
            gate_counts=self.gate.counts,  # frozen: the gate replaces it as it counts
            ik_unreachable=self.ik_unreachable,
            events=tuple(self._events),
            effects=tuple(self._effects),
        )

    def _run(self, t_s: float, fb: ActuatorFeedback | None, imu: ImuSample | None) -> None:
        self._now_s = t_s
        if imu is not None and not imu_finite(imu):
            imu = None  # never used: the attitude correction holds (the imu watchdog acts)
        self.last_imu = imu
        if fb is None:
            return  # nothing measured yet: send nothing (the modules stay idle)
        fb = self._fill_silent(t_s, fb)
        if self._feedback_stale(t_s, fb):
            return
        self.last_feedback = fb
        if self._phase_start_s is None:  # first feedback: start from the present pose
            self._first_tick_s = t_s
            if self.legs is not None:
                self._enter(Phase.LEGS, t_s, fb.position_rad)
            else:
                self._stand_up(t_s, fb.position_rad)
        if self._modules_check(t_s, fb) or self.phase is Phase.DONE:
            return
        self._resync_after_gap(t_s, fb)
        elapsed = t_s - self._phase_start_s
        effort = None
        if self.phase is Phase.STAND_UP:
            q = self._stand.at(elapsed)
            effort = self._load_effort(q, fb, imu)
            if elapsed >= self._stand.duration_s:
                self._enter(Phase.STANDING, t_s, q)
                self._ff_start_s = t_s
        elif self.phase is Phase.RESYNC:
            q = self._from_q  # where the joints were found: nothing jumps
            effort = self._load_effort(q, fb, imu)  # the weight on the feet it stands on
            if elapsed >= RESYNC_HOLD_S:  # to the rest pose, the one known way up
                self._sit_down(t_s, q, then_wait=True)
        elif self.phase is Phase.SITTING:
            if self.go_requested and not self._stop_requested:
                # nothing was sent while sitting: the modules hold nothing, start afresh
                self.gate.reset()
                self._last_q = self._sent_before = self._last_sent_s = None
                self._stand_up(t_s, fb.position_rad)  # the go stays: it walks once standing
            elif self._stop_requested:
                self._enter(Phase.DONE, t_s, fb.position_rad)
                self._led("off")
            return  # sitting: nothing is sent, the modules rest on the chassis
        elif self.phase is Phase.STANDING:
            q = self.first_pose_q
            if self.go_requested and not self._stop_requested:
                self.go_requested = False
                self._enter(Phase.WALK, t_s, q)
                self._events.append("start_walking")
                self._led("walking")
        elif self.phase is Phase.WALK:
            if self.holding and self._last_q is not None and not self._stop_requested:
                self._hold()  # teleop: stand where it is, the CPG paused
                return
            q = self._walk(t_s, fb, imu)  # gated and sent in the compiled tick
            self._track(t_s, fb)
            if self.phase is not Phase.WALK:  # the tracking watchdog sat it down
                return
            if elapsed <= HANDOVER_S:  # the hand-over from standing: no joint may snap
                speed = float(np.max(np.abs(fb.velocity_rad_s)))
                self.handover_peak_rad_s = max(self.handover_peak_rad_s, speed)
            if self._stop_requested:
                self._events.append("stop_walking")
                self._sit_down(t_s, q)
            return
        elif self.phase is Phase.SIT_DOWN:
            q = self._stand.at(elapsed)
            effort = self._load_effort(q, fb, imu)  # the chassis takes the weight as it lands
            if elapsed >= self.sit_down_s:
                waits = self._sit_then_wait and not self._stop_requested
                self._enter(Phase.SITTING if waits else Phase.DONE, t_s, q)
                self._led("standing" if waits else "off")
                return
        elif self.phase is Phase.LEGS:
            self._legs_tick(t_s, elapsed, fb)
            return
        else:
            return
        if self.phase in (Phase.STAND_UP, Phase.STANDING, Phase.RESYNC) and self._stop_requested:
            self._sit_down(t_s, fb.position_rad)
        self._send_pose(t_s, q, fb, imu, effort)
        self._track(t_s, fb)

    # --- the phases around the walk ---

    def request_go(self) -> None:
        """Walk when standing (`--go`, the teleop walk command): taken once."""
        self.go_requested = True

    def _led(self, state: str) -> None:
        self._effects.append(("led", state))

    def _enter(self, phase: Phase, t_s: float, q: np.ndarray) -> None:
        log.info("t=%.2f s: %s -> %s", t_s, self.phase.value, phase.value)
        self.phases.append((round(t_s, 3), phase.value))
        self.phase, self._phase_start_s, self._from_q = phase, t_s, np.array(q, dtype=float)
