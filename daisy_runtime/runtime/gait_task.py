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

import enum
import logging
from dataclasses import replace

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.core.attitude import AttitudeGains
from daisy_runtime.core.command_gate import CommandGate
from daisy_runtime.core.cpg import (
    CpgOutput,
    CpgParameters,
    initial_state,
    observe,
    step,
    stepped_state,
)
from daisy_runtime.core.gaits import phase_matrix_of
from daisy_runtime.core.kinematics import (
    actuator_from_paper,
    elbow_ik,
)
from daisy_runtime.core.locomotion import (
    cpg_gains,
    initial_phases,
    joint_command,
    nominal_parameters,
    nominal_stance,
    stance_foot_dz,
    tracks_in_use,
    walking_speed,
)
from daisy_runtime.core.posture import (
    RESYNC_HOLD_S,
    kit_sit_down,
    kit_stand_up,
    leg_sweep,
    legs_loaded,
    ramp_to,
)
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.statics import feed_forward
from daisy_runtime.core.stroke import reachable, stroke_now_kernel
from daisy_runtime.core.walk_tick import foothold_offsets, walk_tick
from daisy_runtime.messages import ActuatorCommand, ActuatorFeedback, ImuSample
from daisy_runtime.ports import GaitSnapshot, GaitTargets, Inputs
from daisy_runtime.runtime.safety import Watchdogs, all_finite, imu_finite
from daisy_runtime.runtime.teleop import BODY_HEIGHT_RATE_MPS, GaitRamp, turn_strides

log = logging.getLogger(__name__)

LOAD_BAND_RAD = 0.1  # half-width of the load hand-over around the ground level (theta2 - c_y)
_NO_TILT = np.array([1.0, 0.0, 0.0, 0.0])  # the orientation passed when there is no IMU sample


class Phase(enum.Enum):
    STAND_UP = "stand_up"
    STANDING = "standing"  # stood up: waits for go
    WALK = "walk"
    HOLD = "hold"  # feedback went stale: the last command held until it is back
    SIT_DOWN = "sit_down"
    LIMP = "limp"  # the M-stop is pressed: the modules have let go, nothing is sent
    RESYNC = "resync"  # they are back: held where they were found, then a sit-down
    SITTING = "sitting"  # sat down after a re-sync: a new go stands it up and walks
    LEGS = "legs"  # `--legs`: the chosen legs sweep in the air, the others get nothing
    DONE = "done"


HANDOVER_S = 1.0  # after go: the hand-over from standing to walking
LEGS_MOVE_S = 3.0  # `--legs`: from where the leg hangs to the stroke's centre
LEGS_PERIOD_S = 4.0  # one sweep across the stroke and back


def smoothstep(x: float) -> float:
    x = min(max(x, 0.0), 1.0)
    return x * x * (3.0 - 2.0 * x)


_NO_PHASE = np.zeros(6)
_ALL_DOWN = np.ones(6, dtype=bool)
_NO_FEET = np.zeros(6, dtype=bool)


class GaitTask:
    """Owns the CPG state and the command path to the actuators."""

    reads = ("feedback", "status", "imu")

    def __init__(
        self, scenario: Scenario, model: RobotModel, watchdogs: Watchdogs | None = None,
        adaptive: bool = False, legs: list[int] | None = None, carrying: bool = False,
    ):  # fmt: skip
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
            model.q_min, model.q_max, list(model.names),
            max_step_rad=scenario.safety.max_target_rate_rad_s * self.dt, v_max=model.v_max,
        )  # fmt: skip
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
        self.attitude_on = adaptive and att.enabled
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
        # Teleop (teleop.py): per-leg strides, the one each leg stands on and the one its next
        # swing lands with; holding: every joint where it is, the CPG paused.
        self.stride_target = np.full(6, float(self.nominal.stride_m))
        self.stride_landed = self.stride_target.copy()
        self.holding = False
        self._turning = False  # some leg stands on another stride than its next swing's
        self._gait_ramp: GaitRamp | None = None  # a gait change under way
        self.gait_name = scenario.cpg.gait
        self._stance_before = np.ones(6, dtype=bool)  # at the last teleop command
        self.body_height_m = float(cpg.body_height_m)
        self._height_t: float | None = None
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
            self._legs_mask[3 * (leg - 1): 3 * leg] = True
        self._legs_centre = self._mid_stroke_pose().reshape(-1)
        self._legs_amplitude = np.zeros((6, 3))
        self._legs_amplitude[:, 0] = self.nominal_params.a
        self._legs_amplitude = self._legs_amplitude.reshape(-1)
        # The walking tick's constant arguments, assembled once (see walk_tick.walk_tick).
        self._cpg_args = self.gains.step_args(self.dt)
        self._walk_args = self._build_walk_args()
        gate = self.gate
        self._gate_args = (gate.q_min, gate.q_max, gate.max_step_rad, gate.v_max)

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
            carried = legs_loaded(self.geom, self._last_q, self.foot_radius_m,
                                  self.chassis_bottom_m)  # fmt: skip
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
        return tracks_in_use(self.track_lift, self.track_land, np.asarray(phase, float))

    # --- poses ---

    def _cpg_pose(self, state) -> np.ndarray:
        out = observe(state, self.gains)
        c_x = state.params.c_x
        return joint_command(self.geom, out, self.nominal.track_y_m, c_x, self.foot_dz).q

    def _mid_stroke_pose(self) -> np.ndarray:
        """(6, 3) HEBI angles with every foot at its stroke's centre, at the stance height."""
        p, track = self.nominal_params, self.nominal.track_y_m
        theta3 = elbow_ik(self.geom, p.c_x, p.c_y, track).theta3
        return actuator_from_paper(self.geom, np.stack([p.c_x, p.c_y, theta3], axis=1))

    # --- the controller's corrections, turned into CPG parameter targets ---

    def _offsets(self, stance: np.ndarray) -> None:
        """Per-leg foothold offsets in force after a tick with this stance, with the resets
        and latches of IV-C (`walk_tick.foothold_offsets`, which the walking tick calls)."""
        t = self.targets
        self._take_offsets(foothold_offsets(
            stance, self._stance, self.swing_id, t.swing_id, t.dx_m, t.dy_m, self._landed_dx,
            self._landed_dy, self.lift_dy))  # fmt: skip
        self._stance = stance

    def _take_offsets(self, offsets: tuple) -> None:
        # New arrays, each assigned whole: other tasks may be reading the old ones.
        (self.swing_id, self._landed_dx, self._landed_dy, self.lift_dy, self.active_dx,
         self.active_dy) = offsets  # fmt: skip

    def _stroke_now(self, body_shift_m: float) -> np.ndarray:
        """(4, 6) a, b, c_x (Eq. 10-11, for the offsets in force now and this body shift, m) and
        the nominal c_y, rad: the CPG's targets but the attitude correction. Recomputed only
        when an offset, a swing's progress or the shift changes (do not modify the array).

        A grounded leg's stroke is Eq. 11's for the offsets it landed with. A swing's offsets
        go from those it lifted off with to its own corrected ones with the (1 - cos psi) / 2
        profile of its theta1 sweep, as its track does (`swing_track`): the stroke under a
        lifting foot is the one it stood on, the stroke under a landing foot the corrected
        one. Eq. 11's stroke switched at lift-off instead (the reset of IV-C) moved the
        lifting foot by the whole reset within the CPG's tau: on the stairs, elbow commands of
        7.5 rad/s against the X-series' 2.2, which the command gate cut."""
        out = self.last_output
        n, p, g = self.nominal, self.nominal_params, self.geom
        return stroke_now_kernel(
            _NO_PHASE if out is None else out.phase, _ALL_DOWN if out is None else out.stance,
            self._landed_dx, self.active_dx, self.lift_dy, self.active_dy, self.stride_landed,
            self.stride_target, n.u_back_m, float(body_shift_m), n.track_y_m, g.base_xy_m[:, 1],
            g.side, p.b, p.c_y, float(g.foot_forward_offset_m),
        )  # fmt: skip

    def _targets_now(self, targets: GaitTargets | None = None) -> CpgParameters:
        """The CPG's parameter targets now: c_x and a (Eq. 10-11, `_stroke_now`) and the body
        shift of `targets` (default: the latest), c_y with the attitude correction (the walking
        tick adds it in its compiled call, the same sum)."""
        stack = self._stroke_now((self.targets if targets is None else targets).body_shift_m)
        stack = stack.copy()
        stack[3] += self.c_y_offset
        return CpgParameters.from_array(stack, copy=False)

    def stroke_reachable(self, dx_m: np.ndarray, dy_m: np.ndarray) -> np.ndarray:
        """(6,) `stroke.reachable` for these foothold offsets on the gait as it is now."""
        return reachable(self.snapshot(self._now_s), self.geom, dx_m, dy_m, self.min_reach_m)

    def _walk_kernel(self, targets: GaitTargets, imu, q_measured: np.ndarray, ramp: float):
        """`walk_tick.walk_tick` on the present state toward `targets`: changes nothing."""
        quat = _NO_TILT if imu is None else np.ascontiguousarray(imu.orientation_wxyz, float)
        gate, last_q = self.gate, self._last_q
        return walk_tick(
            self.state.theta, self.state.params.as_array(), self._stroke_now(targets.body_shift_m),
            self._cpg_args, self._stance, self.swing_id, targets.swing_id, targets.dx_m,
            targets.dy_m, self._landed_dx, self._landed_dy, self.lift_dy, self.nominal.track_y_m,
            quat, imu is not None, targets.pitch_target_rad, self.c_y_offset,
            np.ascontiguousarray(q_measured, float), gate.last_good, gate.has_last,
            gate.last_good if last_q is None else last_q, last_q is not None, ramp,
            self._walk_args, self._gate_args,
        )  # fmt: skip

    def _walk(self, t_s: float, fb: ActuatorFeedback, imu) -> np.ndarray:
        """One walking tick, sent: the CPG toward the latest targets (one snapshot for the
        tick), the foothold offsets, the joint command with attitude and feed-forward, the
        gate. Returns the joint targets before the gate (18,) rad."""
        targets = self.targets
        cpg, offsets, command, gated = self._walk_kernel(targets, imu, fb.position_rad,
                                                         self._ramp(t_s))  # fmt: skip
        theta, p, n_sub, observed = cpg
        self.state = stepped_state(self.state, theta, p, self.dt)
        out = CpgOutput(*observed, substeps=n_sub)
        self._take_offsets(offsets)
        if self._turning:  # a landing leg stands on the stride its swing took
            touch = out.stance & ~self._stance
            self.stride_landed = np.where(touch, self.stride_target, self.stride_landed)
            self._turning = bool(np.any(self.stride_landed != self.stride_target))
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
            self._send(safe, self.gate.accept_velocity(velocity, safe_velocity, clamped, t_s),
                       effort)  # fmt: skip
        else:
            self._gate_counts()
        return q

    def _ramp(self, t_s: float) -> float:
        """The weight feed-forward's scale in [0, 1]: 1 once phased in with the load during the
        stand-up (`with_load`); with `after_standing` (HEBI's kit) 0 until standing, then a
        linear ramp over `effort_ramp_s`."""
        if self.scenario.startup.feed_forward == "with_load":
            return 1.0
        if self._ff_start_s is None:
            return 0.0
        return min(1.0, (t_s - self._ff_start_s) / self.ramp_s) if self.ramp_s > 0 else 1.0

    def _send(self, safe: np.ndarray, velocity: np.ndarray, effort: np.ndarray) -> None:
        """Send a gated command (rad, rad/s, N m; (18,) each)."""
        self._gate_counts()
        self._last_q = safe
        self._last_cmd = ActuatorCommand(safe, velocity, effort)
        self._last_sent_s = self._now_s
        self._effects.append(("command", self._last_cmd))

    def _hold(self) -> None:
        """The last command again, at rest: every joint where it was sent (already gated)."""
        effort = self._last_cmd.effort_nm if self._last_cmd is not None else np.zeros(18)
        self._send(self._last_q, np.zeros(18), effort)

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
        self.stride_target = np.asarray(turn_strides(
            float(self.nominal.stride_m), cmd.heading_rate_rad_s, omega * (1 - duty) / duty,
            width, tuple(self.geom.side)), dtype=float)  # fmt: skip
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

    def _build_walk_args(self) -> tuple:
        g, a = self.geom, self.attitude_gains
        return (
            self.foot_dz is not None, 0.0 if self.foot_dz is None else float(self.foot_dz),
            bool(self.attitude_on), float(a.rate_per_s), float(a.restore_per_s),
            float(a.limit_rad), LOAD_BAND_RAD, float(self.com_xy[0]), float(self.com_xy[1]),
            float(self.weight_n), float(self.thigh_kg), float(self.shin_kg),
            g.mount_angle_rad, g.joint_signs, *g.kernel_args,
        )  # fmt: skip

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
        self.speed_mps = walking_speed(
            float(self.nominal.stride_m), gains.omega0_rad_s, gains.duty)

    @property
    def last_command(self) -> ActuatorCommand | None:
        """The last command sent (gated), None before the first."""
        return self._last_cmd

    # --- control ---

    @property
    def stop_requested(self) -> bool:
        return self._stop_requested

    def request_stop(self) -> None:
        """Finish walking and sit down (the robot's answer to Ctrl-C, SIGTERM, duration end)."""
        self._stop_requested = True

    @property
    def done(self) -> bool:
        return self.phase is Phase.DONE

    def warm_up(self) -> None:
        """Run the tick's compiled kernels once (CPG step, joint command, the walking tick,
        feed-forward, gate, stroke check) on the nominal gait, sending nothing and changing no
        state: their first call loads them from numba's cache (~20 ms in all) or, on the first
        run after an install, compiles them (~20 s); neither may happen inside a 20 ms tick."""
        _, out = step(self.state, self.state.params, self.gains, self.dt)
        q = joint_command(self.geom, out, self.track_at(out.phase), self.state.params.c_x,
                          self.foot_dz).q.reshape(-1)  # fmt: skip
        self._feed_forward(q, np.ones(6), None)
        fake_imu = ImuSample(np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.zeros(3), 0.0)
        imu_finite(fake_imu), all_finite(q)
        for imu in (None, fake_imu):
            self._walk_kernel(self.targets, imu, q, 1.0)
        self.stroke_reachable(np.zeros(6), np.zeros(6))
        spare = CommandGate(self.gate.q_min, self.gate.q_max, self.gate.names)  # counts nothing
        spare.velocity(np.zeros(18), 0.0), spare.check(q, 0.0)
        for make in (kit_stand_up, kit_sit_down):  # the stand-up's and sit-down's IK and FK
            make(self.geom, self.rest_q, self.first_pose_q, self.sitting_foot_z_m, 1.0).at(0.5)
        legs_loaded(self.geom, self.rest_q, self.foot_radius_m, self.chassis_bottom_m)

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
            t_s=t_s, phase=self.phase.value, walking=self.phase is Phase.WALK,
            carrying=self.stance_now() if self.carrying else _NO_FEET,
            output=self.last_output, params=self.state.params, nominal=self.nominal_params,
            u_back_m=n.u_back_m, track_y_m=n.track_y_m, stride_target_m=self.stride_target,
            c_y_offset=self.c_y_offset, swing_id=self.swing_id, active_dx_m=self.active_dx,
            active_dy_m=self.active_dy, track_lift_m=self.track_lift,
            track_land_m=self.track_land, foot_dz_m=self.foot_dz,
            omega0_rad_s=float(self.gains.omega0_rad_s), speed_mps=float(self.speed_mps),
            first_pose_q=self.first_pose_q, targets=self.targets, feedback=self.last_feedback,
            imu=self.last_imu, command=self._last_cmd, gate_counts=self.gate.counts,
            ik_unreachable=self.ik_unreachable, events=tuple(self._events),
            effects=tuple(self._effects),
        )  # fmt: skip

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
        self._stand = kit_stand_up(self.geom, from_q, self.first_pose_q, self.sitting_foot_z_m,
                                   self.stand_up_s)  # fmt: skip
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
            carried = self._ramp(self._now_s) if self.phase is Phase.SIT_DOWN else 0.0
        # all six feet share it: the body goes up and down on all six (posture.kit_stand_up)
        return self._feed_forward(fb.position_rad, np.ones(6), imu, carried).reshape(-1)

    def _sit_down(self, t_s: float, from_q: np.ndarray, then_wait: bool = False) -> None:
        """Sit down from from_q (18,) rad: the stand-up backwards (posture.kit_sit_down);
        then_wait: then sit and wait for go (a re-sync), else the run is done."""
        self._sit_then_wait = then_wait
        self._stand = kit_sit_down(self.geom, from_q, self.rest_q, self.sitting_foot_z_m,
                                   self.sit_down_s)  # fmt: skip
        self._enter(Phase.SIT_DOWN, t_s, from_q)
        self._led("standing")

    def _send_pose(self, t_s, q, fb, imu, effort) -> None:
        """A pose command through the gate; effort: (18,) N m, a scale of the full weight
        feed-forward, or None for the full one (ramped in after standing)."""
        safe = self.gate.check(q, t_s)
        if safe is None:
            self._gate_counts()
            return
        if effort is None or np.ndim(effort) == 0:
            scale = self._ramp(t_s) if effort is None else float(effort)
            effort = scale * self._feed_forward(fb.position_rad, np.ones(6), imu).reshape(-1)
        velocity = np.zeros(18) if self._last_q is None else (safe - self._last_q) / self.dt
        self._send(safe, self.gate.velocity(velocity, t_s), effort)

    def _led(self, state: str) -> None:
        self._effects.append(("led", state))

    def _modules_check(self, t_s: float, fb: ActuatorFeedback) -> bool:
        """The modules' own reports (M-stop, supply, windings, the lifetime lock) through
        their watchdogs, and the reactions; True: nothing is to be sent this tick."""
        status = self._status
        if status is None or self.watchdogs is None:
            return False
        for e in self.watchdogs.modules(t_s, status, self.gate.names):
            log.log(logging.ERROR if e.tripped else logging.WARNING, "t=%.2f s: %s watchdog: "
                    "%s: %s", t_s, e.watchdog, e.detail, e.reaction)  # fmt: skip
            if not e.tripped:
                continue
            if e.watchdog in ("voltage", "winding_temperature"):
                self._stop_requested = True
            elif e.watchdog == "lifetime_lock":
                self._led("fault")
                self.abort_requested = True
                self._enter(Phase.DONE, t_s, fb.position_rad)
        if self.watchdogs.tripped["mstop"]:
            if self.phase is not Phase.LIMP:
                if self.phase is Phase.WALK:
                    self._events.append("stop_walking")
                self._enter(Phase.LIMP, t_s, fb.position_rad)
                self._led("fault")
            return True  # the modules have let go: nothing is sent
        if self.phase is Phase.LIMP:  # released
            if self._stop_requested:
                self._enter(Phase.DONE, t_s, fb.position_rad)  # already down
                return True
            if self.legs is not None:  # one-leg tests: the legs start again from where they hang
                self.gate.reset()
                self._last_q = self._sent_before = self._last_sent_s = None
                self._enter(Phase.LEGS, t_s, fb.position_rad)
                return False
            self._resync(t_s, fb)
        return False

    def _resync(self, t_s: float, fb: ActuatorFeedback) -> None:
        """The modules went limp (M-stop, a stall past the command lifetime): for
        RESYNC_HOLD_S the measured pose is held (nothing jumps), with the weight feed-forward
        of the feet it stands on; then it sits down (the rest pose is the one start the
        stand-up is known from) and waits for a new go; no ramp carries over."""
        self.gate.reset()
        self._last_q = self._sent_before = self._last_sent_s = None
        self._ff_start_s = None  # the feed-forward ramps in afresh
        self._enter(Phase.RESYNC, t_s, fb.position_rad)
        self._led("standing")
        self.go_requested = False  # it walks again only on a new go

    def _resync_after_gap(self, t_s: float, fb: ActuatorFeedback) -> None:
        """No command for longer than the modules' lifetime (the process stalled): they let
        go; re-sync from where they are before moving."""
        last = self._last_sent_s
        moving = (Phase.RESYNC, Phase.STAND_UP, Phase.STANDING, Phase.WALK, Phase.SIT_DOWN,
                  Phase.LEGS)  # fmt: skip
        if last is None or self.phase not in moving or t_s - last <= self.lifetime_s:
            return
        log.error("t=%.2f s: no command for %.2f s (lifetime %.2f s): the modules let go; "
                  "re-syncing", t_s, t_s - last, self.lifetime_s)  # fmt: skip
        if self.phase is Phase.WALK:
            self._events.append("stop_walking")
        self.gate.reset()
        self._last_q = self._sent_before = self._last_sent_s = None
        if self.phase is Phase.SIT_DOWN:  # on down from where it is
            self._sit_down(t_s, fb.position_rad, then_wait=self._sit_then_wait)
        elif self.phase is Phase.LEGS:  # the legs start again from where they hang
            self._enter(Phase.LEGS, t_s, fb.position_rad)
        else:
            self._resync(t_s, fb)

    def _track(self, t_s: float, fb: ActuatorFeedback) -> None:
        """The tracking watchdog on the command the modules are reaching now (the one before
        the newest: the stream lags it by a period), while walking on the grounded legs only,
        not while sitting down;
        the worst error per phase is kept."""
        sent = self._sent_before
        self._sent_before = self._last_q if self.phase is not Phase.LEGS else self._legs_q
        if sent is None or self.watchdogs is None:
            return
        err = np.abs(fb.position_rad - sent)
        out = self.last_output
        if self.phase is Phase.WALK and out is not None:
            # a swing that meets an obstacle is the terrain's, not a module's: the legs that
            # carry the body are watched
            err = np.where(np.repeat(out.stance, 3), err, np.nan)
        key = self.phase.value
        worst = float(np.nanmax(err)) if np.isfinite(err).any() else 0.0
        self.tracking_max_rad[key] = max(self.tracking_max_rad.get(key, 0.0), worst)
        if self.phase is Phase.SIT_DOWN:
            # sitting down is the watchdog's reaction already; from a walking pose (a tripod
            # in the air, on steps) the ground stops feet the plan lowers, not a failed module
            err = np.full(18, np.nan)
        event = self.watchdogs.tracking(t_s, err, self.gate.names)
        if event is not None and event.tripped:
            log.error("t=%.2f s: tracking watchdog: %s: %s", t_s, event.detail, event.reaction)
            if self.phase is Phase.LEGS:  # a leg in the air: stop commanding it, no sit-down
                self._enter(Phase.DONE, t_s, fb.position_rad)
                return
            if self.phase is Phase.WALK:
                self._events.append("stop_walking")
            self._stop_requested = True
            if self.phase is not Phase.SIT_DOWN:
                self._sit_down(t_s, fb.position_rad)

    def _legs_tick(self, t_s: float, elapsed: float, fb: ActuatorFeedback) -> None:
        """`--legs`: the chosen legs move from where they hang to the stroke's centre lifted
        clear, then sweep their base joint across the stroke; the others get no position."""
        on = self._legs_mask
        centre = self._legs_centre
        if elapsed < LEGS_MOVE_S:
            q = ramp_to(self._from_q, centre, elapsed, LEGS_MOVE_S)
        else:
            q = leg_sweep(centre, self._legs_amplitude, elapsed - LEGS_MOVE_S, LEGS_PERIOD_S)
        if self._stop_requested:
            self._enter(Phase.DONE, t_s, fb.position_rad)
            return
        full = np.where(on, q, fb.position_rad)
        safe = self.gate.check(full, t_s)
        if safe is None:
            return
        velocity = np.zeros(18) if self._last_q is None else (safe - self._last_q) / self.dt
        velocity = self.gate.velocity(velocity, t_s)
        nan = np.full(18, np.nan)
        self._legs_q = np.where(on, safe, np.nan)
        self._gate_counts()
        self._last_q = safe
        self._last_cmd = ActuatorCommand(self._legs_q, np.where(on, velocity, np.nan), nan)
        self._last_sent_s = t_s
        self._effects.append(("command", self._last_cmd))
        self._track(t_s, fb)

    def _fill_silent(self, t_s: float, fb: ActuatorFeedback) -> ActuatorFeedback:
        """Feedback with the modules missing from it (NaN, as HEBI reports them) filled from the
        last finite measurement, else the last command, else zero: the statics and IK need
        every joint. The driver's error fault stops the walk; this only keeps the tick safe."""
        q = fb.position_rad
        if all_finite(q):
            self._last_finite_q = q
            return fb
        bad = ~np.isfinite(q)
        fill = self._last_finite_q if self._last_finite_q is not None else self._last_q
        fill = np.zeros(18) if fill is None else fill
        if not self._silent_logged:
            log.error("t=%.2f s: no position from modules %s: their last known angles are used",
                      t_s, [self.gate.names[i] for i in np.flatnonzero(bad)])  # fmt: skip
            self._silent_logged = True
        return replace(
            fb, position_rad=np.where(bad, fill, q),
            velocity_rad_s=np.where(np.isfinite(fb.velocity_rad_s), fb.velocity_rad_s, 0.0),
            effort_nm=np.where(np.isfinite(fb.effort_nm), fb.effort_nm, 0.0),
        )  # fmt: skip

    def _feedback_stale(self, t_s: float, fb) -> bool:
        """The feedback watchdog (safety.py), every tick: stale feedback holds the last command
        (walking stops); when feedback is back the robot sits down from where it stands."""
        if self.watchdogs is None:
            return False
        age = t_s - fb.stamp_s
        event = self.watchdogs.feedback(t_s, age)
        if event is not None:
            log.error("t=%.2f s: %s: %s", t_s, event.detail, event.reaction)
        stale = age > self.watchdogs.cfg.feedback_timeout_s
        if stale and self.phase in (Phase.STAND_UP, Phase.STANDING, Phase.WALK, Phase.SIT_DOWN,
                                    Phase.RESYNC, Phase.LEGS):  # fmt: skip
            if self.phase is Phase.WALK:
                self._events.append("stop_walking")
            held = self._last_q if self._last_q is not None else fb.position_rad
            self._enter(Phase.HOLD, t_s, held)
        if self.phase is not Phase.HOLD:
            return False
        if stale:
            last = self._last_cmd
            if last is not None:  # the same targets, still: the command lifetime stays alive
                self._effects.append(("command", replace(last, velocity_rad_s=np.zeros(18))))
            return True
        # feedback is back: sit down from where the joints are (on the robot no command went
        # out without feedback, so the modules may have let go: nothing carries over)
        self._stop_requested = True
        self.gate.reset()
        self._last_q = self._sent_before = self._last_sent_s = None
        if self.legs is not None:
            self._enter(Phase.DONE, t_s, fb.position_rad)  # a leg in the air: no sit-down
        else:
            self._sit_down(t_s, fb.position_rad)
        return False

    def _gate_counts(self) -> None:
        """The gate's counts reach the listeners through every snapshot."""

    def _unreachable(self, t_s: float, reachable: np.ndarray) -> None:
        """The IK took the nearest angle, or the level stance's the least knee bend
        (`JointCommand.reachable`): counted, and logged once per leg and run."""
        self.ik_unreachable += 1
        for leg in np.flatnonzero(~reachable & ~self._ik_logged):
            log.warning(
                "t=%.2f s: leg %d: foot out of the leg's reach; nearest angle", t_s, leg + 1
            )
        self._ik_logged |= ~reachable

    def _enter(self, phase: Phase, t_s: float, q: np.ndarray) -> None:
        log.info("t=%.2f s: %s -> %s", t_s, self.phase.value, phase.value)
        self.phases.append((round(t_s, 3), phase.value))
        self.phase, self._phase_start_s, self._from_q = phase, t_s, np.array(q, dtype=float)

    def _feed_forward(self, q_measured: np.ndarray, share: np.ndarray, imu,
                      weight_scale: float = 1.0) -> np.ndarray:  # fmt: skip
        """Weight support through the measured pose, in the gravity frame when the IMU knows it
        (statics.feed_forward): `weight_scale` of the body's weight on the feet, the legs' own
        weight always."""
        return feed_forward(
            self.geom, q_measured, share, None if imu is None else imu.orientation_wxyz,
            self.com_xy, self.weight_n * weight_scale, self.thigh_kg, self.shin_kg,
        )  # fmt: skip
