"""The 10 Hz foothold planner (Section IV-B, IV-C): corrections handed to the gait as targets.

From the gait's latest snapshot, predict each swing leg's touchdown (Eq. 8), take one correction
step down the potential (Eq. 9) per swing leg whose predicted foothold lies near a dangerous cell
(within `descent_clearance_m`, when set; a clear foothold is left where it is), bounded, and,
once the corrections have converged, shift the body over the support polygon of the predicted
footholds (Eq. 14). The result is a new `GaitTargets` (the 50 Hz task never waits). The open
loop runs the same map task (as in the paper) but not this one: with `controller.fixed_pitch_deg`
set, the task gives it only its fixed body pitch target (core/fixed_pose.py).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.core.fixed_pose import FixedPitch, fixed_pitch_rad
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.rotations import quat_to_matrix, yaw_of
from daisy_runtime.core.stroke import landing_params, reachable
from daisy_runtime.perception.mapping import usable
from daisy_runtime.planning.foothold import (
    CorrectionLimits,
    Prediction,
    body_shift_needed,
    correction_step,
    escape_candidates,
    predict_footholds,
    tiled_legs,
)
from daisy_runtime.planning.potential_field import PotentialField
from daisy_runtime.ports import GaitSnapshot, GaitTargets, Inputs

log = logging.getLogger(__name__)

ESCAPE_TRIES = 8  # fallback candidates checked for reach, best first


@dataclass
class PlannerStats:
    predictions: int = 0
    corrections: int = 0
    descent_steps: int = 0  # Eq. 9 steps computed for active footholds (before any veto)
    clipped_steps: int = 0  # of them, cut to max_step_m
    clamped_offsets: int = 0
    body_shifts: int = 0
    unsupported: int = 0  # predicted support polygons no x-shift could fix
    unreachable: int = 0  # correction steps refused: the corrected stroke is out of reach
    escapes: int = 0  # stalled unsafe footholds sent to a clear spot inside the bounds

    @property
    def clipped_fraction(self) -> float | None:
        """How often Eq. 9's step was cut to max_step_m (None: no step yet)."""
        return self.clipped_steps / self.descent_steps if self.descent_steps else None


class FootholdPlanner:
    """The foothold task: `update(t_s, period_s, inputs)` at the foothold rate."""

    reads = ("odometry",)

    def __init__(self, scenario: Scenario, model: RobotModel, adaptive: bool):
        self.scenario = scenario
        self.model = model
        self.adaptive = adaptive
        ctrl = scenario.controller
        self.geom = model.geom
        self.geom_k = tiled_legs(self.geom, ctrl.prediction_samples)
        # Eq. 9 in the paper's per-cell units: a step of zeta dP/dX cells over cell indices is
        # zeta res^4 dP/dX metres with P in 1/m^2 (potential_field.FieldSpec.per_cell)
        zeta_m4 = ctrl.zeta * scenario.map.resolution_m**4
        self.limits = CorrectionLimits(zeta_m4, ctrl.max_step_m, tuple(ctrl.max_offset_m))
        self.prediction: Prediction | None = None
        # the last step's footholds, world xy (6, 2): predicted moved by the step taken (NaN:
        # no prediction; telemetry)
        self.corrected_xy_m: np.ndarray | None = None
        self.stats = PlannerStats()
        self.fallback: str | None = None  # why the loop is open (the watchdogs)
        self._gait: GaitSnapshot | None = None
        self._targets: GaitTargets | None = None
        self._dx = np.zeros(6)
        self._dy = np.zeros(6)
        self._swing_id = np.zeros(6, dtype=np.int64)
        self._last_step = np.full(6, np.inf)
        self._escape_to = np.full((6, 2), np.nan)  # latched fallback offsets (body frame)
        self._escaped = np.zeros(6, dtype=bool)  # the fallback is tried once per swing
        self._body_shift = 0.0
        self._shift_target = 0.0
        # the open loop's fixed body pitch (None: no pose correction, or adaptive)
        open_pose = not adaptive and fixed_pitch_rad(scenario) is not None
        self.fixed_pitch = FixedPitch(scenario) if open_pose else None

    def _reachable(self, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
        return reachable(self._gait, self.geom, dx, dy, self.scenario.controller.min_reach_m)

    def warm_up(self, gait: GaitSnapshot, phase: np.ndarray, stance: np.ndarray, height_at) -> None:
        """Call the planner's compiled kernels once on throw-away data (nothing changes):
        gait, a snapshot before the first tick; phase, stance: the CPG's first observation."""
        predict_footholds(
            self.geom_k,
            gait.params,
            phase,
            np.ones(6),
            ~stance,
            gait.track_lift_m,
            gait.track_land_m,
            gait.foot_dz_m,
            np.zeros(3),
            np.eye(3),
            np.zeros(3),
            height_at,
            self.model.foot_radius_m,
            samples=self.scenario.controller.prediction_samples,
        )
        reachable(gait, self.geom, np.zeros(6), np.zeros(6), 0.0)
        square = np.array([[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]])
        body_shift_needed(square[:3], np.zeros(2), 0.02)
        body_shift_needed(square, np.zeros(2), 0.02)
        quat_to_matrix(np.array([1.0, 0.0, 0.0, 0.0]))

    def update(self, t_s: float, period_s: float, inputs: Inputs) -> GaitTargets | None:
        """One foothold step on the inputs (the pose, the map, the gait's snapshot and the
        targets in force); returns new targets, or None when it takes no step."""
        gait, perception = inputs.gait, inputs.perception
        if self.fallback is not None or gait is None or not gait.walking:
            return None
        if not self.adaptive:
            return self._open_loop_pose(inputs)
        if perception is None:
            return None
        odo = inputs.odometry
        out = gait.output
        if not usable(odo) or out is None:
            return None
        self._gait, self._targets = gait, inputs.targets
        ctrl = self.scenario.controller
        swing = ~out.stance
        new_swing = gait.swing_id != self._swing_id
        self._dx[new_swing] = 0.0  # reset at the start of each flight phase (Section IV-C)
        self._dy[new_swing] = 0.0
        self._last_step[new_swing] = np.inf
        self._escape_to[new_swing] = np.nan
        self._escaped[new_swing] = False
        self._swing_id = gait.swing_id.copy()
        rot = quat_to_matrix(odo.orientation_wxyz)
        targets = inputs.targets
        pred = predict_footholds(
            self.geom_k,
            landing_params(gait, self.geom),
            out.phase,
            # the locked frequency: the instantaneous Eq. 3 omega swings with every phase error
            # (even below zero), which would put touchdowns hours away
            np.full(6, gait.omega0_rad_s),  # teleop may have changed it
            swing,
            gait.track_lift_m,
            gait.track_land_m,
            gait.foot_dz_m,
            odo.position_m,
            rot,
            np.array([*gait.velocity_mps, 0.0]),  # the strides' twist (steering)
            perception.snapshot.height_at,
            self.model.foot_radius_m,
            samples=ctrl.prediction_samples,
            yaw_rate_rad_s=gait.turn_rad_s,
        )
        self.prediction = pred
        self.stats.predictions += 1
        early = out.phase < ctrl.correct_until_swing * np.pi
        active = swing & early & np.all(np.isfinite(pred.foothold_xy_m), axis=1)
        field = perception.field
        if ctrl.descent_clearance_m > 0:  # Eq. 9 only for footholds near a dangerous cell
            xy = pred.foothold_xy_m
            active &= field.clearance(xy[:, 0], xy[:, 1]) < ctrl.descent_clearance_m
        _, gx, gy = field.sample(pred.foothold_xy_m[:, 0], pred.foothold_xy_m[:, 1])
        grad = np.where(active[:, None], np.stack([gx, gy], axis=1), 0.0)
        yaw = yaw_of(odo.orientation_wxyz)
        step_b, clipped = correction_step(grad, yaw, self.limits)
        step_b = self._escape(field, pred, active, step_b, yaw)
        self.stats.clipped_steps += int((clipped & active).sum())
        self.stats.descent_steps += int(active.sum())
        dx = self._dx + step_b[:, 0]
        dy = self._dy + step_b[:, 1]
        max_dx, max_dy = self.limits.max_offset_m
        clamped = (np.abs(dx) > max_dx) | (np.abs(dy) > max_dy)
        if np.any(clamped & active):
            self.stats.clamped_offsets += int((clamped & active).sum())
            log.debug(
                "t=%.2f s: foothold offsets clamped on legs %s", t_s, np.flatnonzero(clamped) + 1
            )
        dx, dy = np.clip(dx, -max_dx, max_dx), np.clip(dy, -max_dy, max_dy)
        reachable = self._reachable(dx, dy)
        self.stats.unreachable += int((active & ~reachable).sum())
        active = active & reachable  # a step the leg could not follow is not taken
        if ctrl.support_veto:
            active = self._keep_support(pred, active, step_b, dx, dy, odo, rot)
        c, s_ = np.cos(yaw), np.sin(yaw)
        step_w = np.where(active[:, None], step_b @ np.array([[c, s_], [-s_, c]]), 0.0)
        self.corrected_xy_m = pred.foothold_xy_m + step_w
        self._dx = np.where(active, dx, self._dx)
        self._dy = np.where(active, dy, self._dy)
        self._last_step = np.where(active, np.linalg.norm(step_b, axis=1), self._last_step)
        self.stats.corrections += int(active.sum())
        self._body_pose(t_s, pred, active, odo, rot)
        return replace(
            targets,
            dx_m=self._dx.copy(),
            dy_m=self._dy.copy(),
            swing_id=self._swing_id.copy(),
            body_shift_m=self._body_shift,
            pitch_target_rad=perception.ground_pitch_rad
            if ctrl.attitude.pitch_target == "map_slope"
            else 0.0,
        )

    def _open_loop_pose(self, inputs: Inputs) -> GaitTargets | None:
        """The open loop's only target: its fixed body pitch (rad), once the pose estimate puts
        the front at the first riser, level before (core/fixed_pose.py); None: unchanged."""
        odo = inputs.odometry
        if self.fixed_pitch is None or not usable(odo):
            return None
        pitch = self.fixed_pitch.target_rad(odo.position_m, quat_to_matrix(odo.orientation_wxyz))
        if pitch == inputs.targets.pitch_target_rad:
            return None
        return replace(inputs.targets, pitch_target_rad=pitch)

    def _escape(self, field: PotentialField, pred: Prediction, active, step_b, yaw) -> np.ndarray:
        """The local-optimum fallback (`escape_candidates`): a leg whose bounded descent step
        has stalled (at a bound, or on a crest where grad P vanishes) on a foothold without
        safe clearance gets, once per swing, the nearest reachable clear offset inside the
        bounds; until it gets there its steps (at most max_step_m) go straight to it instead of
        down the gradient. Returns the steps (6, 2), body frame."""
        offset = np.column_stack([self._dx, self._dy])
        arrived = np.linalg.norm(self._escape_to - offset, axis=1) < 1e-9
        self._escape_to[arrived] = np.nan  # there: the descent takes over again
        latched = np.isfinite(self._escape_to[:, 0])
        bound = np.asarray(self.limits.max_offset_m)
        moved = np.clip(offset + step_b, -bound, bound) - offset
        stalled = np.linalg.norm(moved, axis=1) < 0.25 * self.limits.max_step_m
        xy = pred.foothold_xy_m
        need = self.scenario.controller.safe_clearance_m
        ask = active & stalled & ~latched & ~self._escaped
        ask &= field.clearance(xy[:, 0], xy[:, 1]) < need
        if ask.any():
            ranked = escape_candidates(
                field.clearance, xy, offset, ask, yaw, self.limits.max_offset_m, need
            )
            for i in np.flatnonzero(ask):
                self._escaped[i] = True
                for cand in ranked[i][:ESCAPE_TRIES]:
                    dx, dy = self._dx.copy(), self._dy.copy()
                    dx[i], dy[i] = cand
                    if self._reachable(dx, dy)[i]:
                        self._escape_to[i] = cand
                        self.stats.escapes += 1
                        log.debug("leg %d: foothold stalled unsafe; escaping to %s", i + 1, cand)
                        break
        go = active & np.isfinite(self._escape_to[:, 0])
        if not go.any():
            return step_b
        to = np.nan_to_num(self._escape_to - offset)
        norm = np.linalg.norm(to, axis=1, keepdims=True)
        to = to * np.minimum(1.0, self.limits.max_step_m / np.maximum(norm, 1e-12))
        return np.where(go[:, None], to, step_b)

    def _keep_support(self, pred, active, step_b, dx, dy, odo, rot) -> np.ndarray:
        """Refuse this tick's steps when they would leave the landing legs a support polygon that
        no body shift within body_shift_max_m can put the CoM over (Eq. 14's limit)."""
        landing = np.all(np.isfinite(pred.foothold_xy_m), axis=1)
        if not active.any() or landing.sum() < 3:
            return active
        yaw = yaw_of(odo.orientation_wxyz)
        c, s = np.cos(yaw), np.sin(yaw)
        moved_b = np.where(active[:, None], np.column_stack([dx - self._dx, dy - self._dy]), 0.0)
        moved_w = np.column_stack(
            [c * moved_b[:, 0] - s * moved_b[:, 1], s * moved_b[:, 0] + c * moved_b[:, 1]]
        )
        after = pred.foothold_xy_m + moved_w
        t_td = float(np.nanmax(pred.touchdown_in_s[landing]))
        shift = self._support_shift(after[landing], t_td, odo, rot)
        limit = self.scenario.controller.body_shift_max_m
        if shift is None or abs(self._body_shift + shift) > limit:
            before = self._support_shift(pred.foothold_xy_m[landing], t_td, odo, rot)
            if before is not None and abs(self._body_shift + before) <= limit:
                self.stats.unsupported += int(active.sum())
                return np.zeros_like(active)
        return active

    def _support_shift(self, footholds_xy_w: np.ndarray, t_td: float, odo, rot) -> float | None:
        """Eq. 14's Delta R for landing footholds (k, 2, world): how far the body must move along
        its x axis for the downward projection (along gravity) of the CoM at touchdown to lie
        body_margin_m inside their support polygon; None when no such shift exists."""
        # the body is where odometry says (shifts so far included); by touchdown it walks on
        assert self._gait is not None  # set by the step that calls this
        vx, vy = self._gait.velocity_mps
        com_b = self.model.body_com_m + np.array([vx * t_td, vy * t_td, 0.0])
        com_w = rot @ com_b + odo.position_m  # projected along gravity: drop z
        yaw = yaw_of(odo.orientation_wxyz)
        c, s = np.cos(yaw), np.sin(yaw)
        rel = footholds_xy_w - com_w[:2]
        heading = np.column_stack([c * rel[:, 0] + s * rel[:, 1], -s * rel[:, 0] + c * rel[:, 1]])
        return body_shift_needed(heading, np.zeros(2), self.scenario.controller.body_margin_m)

    def _body_pose(self, t_s, pred: Prediction, active, odo, rot) -> None:
        """Eq. 14: once the swing footholds have converged, shift the body along its x axis so
        the CoM stays over the support polygon the landing legs will form. The target holds
        until the next prediction."""
        ctrl = self.scenario.controller
        dt = 1.0 / self.scenario.rates.foothold_rate_hz
        landing = np.all(np.isfinite(pred.foothold_xy_m), axis=1)
        converged = landing.any() and np.all(self._last_step[active] < ctrl.converged_step_m)
        if converged:
            t_td = float(np.nanmax(pred.touchdown_in_s[landing]))
            shift = self._support_shift(pred.foothold_xy_m[landing], t_td, odo, rot)
            if shift is None:
                self.stats.unsupported += 1
            else:
                wanted = self._body_shift + shift
                self._shift_target = float(
                    np.clip(wanted, -ctrl.body_shift_max_m, ctrl.body_shift_max_m)
                )
                self.stats.body_shifts += int(shift != 0.0)
        elif not landing.any():
            self._shift_target = 0.0  # all feet down: nothing to prepare for
        rate = ctrl.body_shift_rate_mps * dt
        self._body_shift += float(np.clip(self._shift_target - self._body_shift, -rate, rate))
