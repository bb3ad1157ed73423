"""The high-level vision-based controller (Section IV): two tasks over the driver interface.

- `map_task` (`map_rate_hz`, 2 Hz): recentre the robot-centric elevation map on the odometry
  pose (growing the variance by the odometry's added uncertainty), fuse the newest depth frame
  (points on the robot's own legs removed), build the potential field once (Eq. 6-7; adaptive
  only) and publish both as one immutable snapshot.
- `foothold_task` (`foothold_rate_hz`, 10 Hz): from the gait task's latest CPG state, predict
  each swing leg's touchdown (Eq. 8), take one correction step down the potential (Eq. 9) per
  swing leg whose predicted foothold lies near a dangerous cell (within `descent_clearance_m`,
  when set; a clear foothold is left where it is), bounded, and, once the corrections have
  converged, shift the body over the support polygon of the predicted footholds (Eq. 14);
  hand the result to the gait task as a new `GaitTargets` (a reference swap: the 50 Hz task
  never waits).

The open-loop baseline runs the same map task (as in the paper) but not the foothold task.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, replace

import numpy as np
from numba import njit

from daisy_runtime.config import Scenario, leg_geometry
from daisy_runtime.core.cpg import observe
from daisy_runtime.core.kinematics import forward_kinematics, paper_from_actuator
from daisy_runtime.core.rotations import quat_to_matrix
from daisy_runtime.drivers.interface import DepthFrame, DriverSet, OdometrySample
from daisy_runtime.perception.elevation_map import ElevationMap, MapSnapshot, MapSpec
from daisy_runtime.planning.foothold import (
    CorrectionLimits,
    Prediction,
    body_shift_needed,
    correction_step,
    escape_candidates,
    predict_footholds,
    tiled_legs,
)
from daisy_runtime.planning.potential_field import FieldSpec, PotentialField, build_field
from daisy_runtime.runtime.gait_task import GaitTask
from daisy_runtime.runtime.summary import yaw_of

log = logging.getLogger(__name__)

SELF_FILTER_M = 0.06  # points closer than this to a leg segment are the robot itself
ESCAPE_TRIES = 8  # fallback candidates checked for reach, best first


@dataclass(frozen=True)
class Perception:
    """What the map task publishes."""

    snapshot: MapSnapshot
    field: PotentialField | None  # None for the open loop
    stamp_s: float
    ground_pitch_rad: float = 0.0  # slope of the mapped ground under the robot, along its heading


def ground_pitch(snap: MapSnapshot, position_m: np.ndarray, yaw_rad: float) -> float:
    """Pitch (rad, > 0 nose down) of a body lying parallel to the mapped ground under it: a
    least-squares plane through the known cells of the robot's footprint (1.4 m x 1 m)."""
    x, y = snap.cell_centres()
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    u = c * (x - position_m[0]) + s * (y - position_m[1])
    v = -s * (x - position_m[0]) + c * (y - position_m[1])
    mask = snap.known() & (np.abs(u) <= 0.7) & (np.abs(v) <= 0.5)
    if mask.sum() < 20 or np.ptp(u[mask]) < 0.5:
        return 0.0
    a = np.column_stack([np.ones(mask.sum()), u[mask], v[mask]])
    coef, *_ = np.linalg.lstsq(a, snap.height_m[mask], rcond=None)
    return float(-np.arctan(coef[1]))


@dataclass
class ControllerStats:
    map_updates: int = 0
    frames_fused: int = 0
    predictions: int = 0
    corrections: int = 0
    clipped_steps: int = 0
    clamped_offsets: int = 0
    body_shifts: int = 0
    unsupported: int = 0  # predicted support polygons no x-shift could fix
    unreachable: int = 0  # correction steps refused: the corrected stroke is out of reach
    escapes: int = 0  # stalled unsafe footholds sent to a clear spot inside the bounds


def _usable(odo: OdometrySample | None) -> bool:
    """A pose to build on: present and finite."""
    return (odo is not None and bool(np.all(np.isfinite(odo.position_m)))
            and bool(np.all(np.isfinite(odo.orientation_wxyz))))  # fmt: skip


def _has_returns(frame: DepthFrame | None) -> bool:
    """A frame with at least one finite, positive depth: what the depth watchdog counts."""
    if frame is None:
        return False
    d = frame.depth_m
    return bool(np.any((d > 0) & np.isfinite(d)))


def leg_segments_body(geom, q_hebi: np.ndarray, mount_height_m: float, shoulder_m: float):
    """(6, 3, 3) body-frame points hip (joint 2), elbow (joint 3) and foot of each leg."""
    theta = paper_from_actuator(geom, q_hebi.reshape(6, 3))
    feet = forward_kinematics(geom, theta)
    t1, t2 = theta[:, 0], theta[:, 1]
    base = geom.base_xy_m
    hip = np.column_stack([base, np.full(6, mount_height_m + shoulder_m)])
    r = geom.upper_link_m * np.cos(t2)
    elbow_u, elbow_v = r * np.sin(t1), r * np.cos(t1)
    elbow = np.column_stack(
        [
            base[:, 0] - elbow_u,
            base[:, 1] + geom.side * elbow_v,
            hip[:, 2] + geom.upper_link_m * np.sin(t2),
        ]
    )
    return np.stack([hip, elbow, feet], axis=1)


@njit(cache=True, nogil=True)
def cloud_to_world(depth, fx, fy, cx, cy, body_from_camera, rot, pos, seg_a, seg_b,
                   reach):  # fmt: skip  # pragma: no cover
    """A depth image (h, w) m (0: no return) to world points (m, 3): deprojected through the
    pinhole intrinsics (`DepthFrame.points`), to the body frame by body_from_camera (4, 4),
    points within `reach` of a leg segment seg_a[k]-seg_b[k] (body frame) dropped
    (the nearest point of each segment), to the world by rot (3, 3) and pos (3,). Compiled:
    ~100k points per frame."""
    h, w = depth.shape
    out = np.empty((h * w, 3))
    r = body_from_camera
    n_seg = seg_a.shape[0]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)  # the legs' bounding box, grown by reach
    for s in range(n_seg):
        for j in range(3):
            lo[j] = min(lo[j], seg_a[s, j], seg_b[s, j])
            hi[j] = max(hi[j], seg_a[s, j], seg_b[s, j])
    lo -= reach
    hi += reach
    m = 0
    for v in range(h):
        for u in range(w):
            z = float(depth[v, u])
            if not (z > 0.0 and z < np.inf):  # no return (0), or a NaN or inf pixel
                continue
            x, y = (u - cx) * z / fx, (v - cy) * z / fy
            b0 = r[0, 0] * x + r[0, 1] * y + r[0, 2] * z + r[0, 3]
            b1 = r[1, 0] * x + r[1, 1] * y + r[1, 2] * z + r[1, 3]
            b2 = r[2, 0] * x + r[2, 1] * y + r[2, 2] * z + r[2, 3]
            if (lo[0] <= b0 <= hi[0]) and (lo[1] <= b1 <= hi[1]) and (lo[2] <= b2 <= hi[2]):
                mine = False
                for s in range(n_seg):  # nearest point of the segment, clamped to its ends
                    d0 = seg_b[s, 0] - seg_a[s, 0]
                    d1 = seg_b[s, 1] - seg_a[s, 1]
                    d2 = seg_b[s, 2] - seg_a[s, 2]
                    p0, p1, p2 = b0 - seg_a[s, 0], b1 - seg_a[s, 1], b2 - seg_a[s, 2]
                    t = (p0 * d0 + p1 * d1 + p2 * d2) / max(d0 * d0 + d1 * d1 + d2 * d2, 1e-12)
                    t = min(max(t, 0.0), 1.0)
                    e0, e1, e2 = p0 - t * d0, p1 - t * d1, p2 - t * d2
                    if e0 * e0 + e1 * e1 + e2 * e2 <= reach * reach:
                        mine = True
                        break
                if mine:
                    continue
            for j in range(3):
                out[m, j] = rot[j, 0] * b0 + rot[j, 1] * b1 + rot[j, 2] * b2 + pos[j]
            m += 1
    return out[:m]


class VisionController:
    def __init__(self, scenario: Scenario, drivers: DriverSet, gait: GaitTask, adaptive: bool):
        self.scenario = scenario
        self.drivers = drivers
        self.gait = gait
        self.adaptive = adaptive
        robot, ctrl = scenario.robot, scenario.controller
        self.geom = leg_geometry(robot)
        self.geom_k = tiled_legs(self.geom, ctrl.prediction_samples)
        cam = robot.sensors.depth_camera
        self.map = ElevationMap(
            MapSpec(
                size_m=scenario.map.size_m,
                resolution_m=scenario.map.resolution_m,
                noise_at_1m_m=scenario.sim.depth_noise_at_1m_m,
            )
        )
        self.max_range_m = cam.range_max_m
        self.field_spec = FieldSpec(
            kind=ctrl.field,
            threshold=ctrl.danger_threshold,
            eta_m2=ctrl.eta_m2,
            unknown_g=ctrl.unknown_danger,
        )
        self.limits = CorrectionLimits(ctrl.zeta_m4, ctrl.max_step_m, tuple(ctrl.max_offset_m))
        self.perception: Perception | None = None
        self.prediction: Prediction | None = None
        # the last step's footholds, world xy (6, 2): predicted moved by the step taken (NaN:
        # no prediction), and the last depth frame fused (both read by telemetry)
        self.corrected_xy_m: np.ndarray | None = None
        self.last_frame: DepthFrame | None = None
        self.stats = ControllerStats()
        self._dx = np.zeros(6)
        self._dy = np.zeros(6)
        self._swing_id = gait.swing_id.copy()
        self._last_step = np.full(6, np.inf)
        self._escape_to = np.full((6, 2), np.nan)  # latched fallback offsets (body frame)
        self._escaped = np.zeros(6, dtype=bool)  # the fallback is tried once per swing
        self._body_shift = 0.0
        self._shift_target = 0.0
        self._last_var = 0.0
        self._prior_done = False
        self.fallback: str | None = None  # why the map is frozen and the loop open (watchdogs)
        self.last_frame_s: float | None = None  # when the newest depth frame arrived

    # --- 2 Hz: the map -----------------------------------------------------------------------

    def warm_up(self) -> None:
        """Call every compiled kernel of the map and foothold tasks once, on throw-away data
        (nothing here changes): their first call loads or compiles them, which must happen
        before the task threads start (tens of ms each, and numba's first dispatch is not safe
        from two threads at once)."""
        g = self.scenario.robot.geometry
        cloud_to_world(np.ones((2, 2), np.float32), 1.0, 1.0, 0.5, 0.5, np.eye(4), np.eye(3),
                       np.zeros(3), np.zeros((1, 3)), np.ones((1, 3)), 0.1)  # fmt: skip
        leg_segments_body(self.geom, self.gait.first_pose_q, g.mount_height_m,
                          g.shoulder_height_m)  # fmt: skip
        scratch = ElevationMap(self.map.spec)
        scratch.fuse(np.array([[0.1, 0.1, 0.0], [np.nan, 0.0, 0.0]]), np.array([0.0, 0.0, 1.0]),
                     0.0)  # fmt: skip
        snap = scratch.snapshot(0.0)
        heights = np.zeros((8, 8))
        heights[3, 3] = 1.0
        field = build_field(heights, (0.0, 0.0), 0.05, self.field_spec, 0.0)
        field.sample(np.zeros(6), np.zeros(6))
        field.clearance(np.zeros(6), np.zeros(6))
        out = observe(self.gait.state, self.gait.gains)
        predict_footholds(
            self.geom_k, self.gait.state.params, out.phase, np.ones(6), ~out.stance,
            self.gait.track_lift, self.gait.track_land, self.gait.foot_dz, np.zeros(3),
            np.eye(3), np.zeros(3), snap.height_at, g.foot_radius_m,
            samples=self.scenario.controller.prediction_samples,
        )  # fmt: skip
        self.gait.stroke_reachable(np.zeros(6), np.zeros(6))
        square = np.array([[0.3, 0.2], [0.3, -0.2], [-0.3, -0.2], [-0.3, 0.2]])
        body_shift_needed(square[:3], np.zeros(2), 0.02)
        body_shift_needed(square, np.zeros(2), 0.02)

    def set_fallback(self, reason: str | None, clear_map: bool = False) -> None:
        """Freeze the map and open the loop (reason given), or resume (None): the safety
        reaction to a stalled depth camera or lost odometry. Open, no correction is made or
        changed: the legs in the air land where their corrections were taking them (dropping
        them mid-swing moved the feet at once: elbow steps the gate had to cut), every later
        swing runs the nominal CPG (its swing has no correction), and the body shift stays
        as it is. `clear_map` (on resuming): start the map again, empty (odometry that
        jumped or was lost may have moved its frame under the old one)."""
        if reason is None and clear_map:
            self.map = ElevationMap(self.map.spec, centre_xy_m=self.map.centre_xy_m)
            self._prior_done = False
            self.perception = None
        self.fallback = reason

    def map_task(self, t_s: float) -> None:
        if self.fallback is not None:  # frozen: only watch for the camera coming back
            camera = self.drivers.depth_camera
            if camera is not None and _has_returns(camera.read()):
                self.last_frame_s = t_s
            return
        odo = self.drivers.odometry.read()
        if not _usable(odo):  # none yet, or broken (the odometry watchdog will say so)
            return
        if not self._prior_done:
            self._ground_prior(odo)
        var = float(odo.covariance[0, 0] + odo.covariance[1, 1]) / 2
        self.map.move_to(odo.position_m[:2], max(var - self._last_var, 0.0))
        self._last_var = var
        camera = self.drivers.depth_camera
        frame = camera.read() if camera is not None else None
        if _has_returns(frame):  # an empty (or all non-finite) frame is no frame
            self.last_frame_s = t_s
        if frame is not None:
            self.fuse_frame(frame, odo)
        snap = self.map.snapshot(t_s)
        # The field serves only foothold correction, which the open loop does not run (the
        # paper: both controllers build the map; the open loop runs no foothold mechanism).
        field = (
            build_field(snap.height_m, snap.origin_xy_m, snap.resolution_m, self.field_spec)
            if self.adaptive
            else None
        )
        pitch = ground_pitch(snap, odo.position_m, yaw_of(odo.orientation_wxyz))
        self.perception = Perception(
            snapshot=snap, field=field, stamp_s=t_s, ground_pitch_rad=pitch
        )
        self.stats.map_updates += 1

    def _ground_prior(self, odo: OdometrySample) -> None:
        """The ground under the stance, which the camera cannot see: where the feet stand (their
        forward kinematics from the measured joints, placed by the odometry pose)."""
        fb = self.gait.last_feedback
        if fb is None:
            return
        g = self.scenario.robot.geometry
        feet_b = leg_segments_body(
            self.geom, fb.position_rad, g.mount_height_m, g.shoulder_height_m
        )[:, 2]
        feet_w = feet_b @ quat_to_matrix(odo.orientation_wxyz).T + odo.position_m
        ground = float(np.median(feet_w[:, 2]) - g.foot_radius_m)
        self.map.set_known_ground(odo.position_m[:2], 0.6, ground, 1e-4)
        self._prior_done = True

    def fuse_frame(self, frame: DepthFrame, odo: OdometrySample) -> None:
        """Fuse one depth frame into the map: deproject, drop the robot's own legs (from the
        newest joint feedback), transform camera -> body -> odometry frame, fuse."""
        g = self.scenario.robot.geometry
        fb = self.gait.last_feedback
        if fb is not None:  # the robot's own legs, to drop
            seg = leg_segments_body(
                self.geom, fb.position_rad, g.mount_height_m, g.shoulder_height_m
            )
            a = np.ascontiguousarray(seg[:, :2].reshape(-1, 3))
            b = np.ascontiguousarray(seg[:, 1:].reshape(-1, 3))
        else:
            a = b = np.zeros((0, 3))
        rot = quat_to_matrix(odo.orientation_wxyz)
        k = frame.intrinsics
        world = cloud_to_world(
            frame.depth_m, k.fx, k.fy, k.cx, k.cy, np.ascontiguousarray(frame.body_from_camera),
            np.ascontiguousarray(rot), np.asarray(odo.position_m, float), a, b,
            SELF_FILTER_M + g.foot_radius_m,
        )  # fmt: skip
        self.last_frame = frame
        if len(world) == 0:
            return
        origin = rot @ frame.body_from_camera[:3, 3] + odo.position_m
        self.map.fuse(world, origin, frame.stamp_s)
        self.stats.frames_fused += 1

    # --- 10 Hz: footholds ---------------------------------------------------------------------

    def foothold_task(self, t_s: float) -> None:
        if not self.adaptive or self.perception is None or not self.gait.walking:
            return
        if self.fallback is not None:
            return
        odo = self.drivers.odometry.read()
        out = self.gait.last_output
        if not _usable(odo) or out is None:
            return
        ctrl = self.scenario.controller
        swing = ~out.stance
        new_swing = self.gait.swing_id != self._swing_id
        self._dx[new_swing] = 0.0  # reset at the start of each flight phase (Section IV-C)
        self._dy[new_swing] = 0.0
        self._last_step[new_swing] = np.inf
        self._escape_to[new_swing] = np.nan
        self._escaped[new_swing] = False
        self._swing_id = self.gait.swing_id.copy()
        rot = quat_to_matrix(odo.orientation_wxyz)
        targets = self.gait.targets
        pred = predict_footholds(
            self.geom_k,
            self.gait.landing_params(),
            out.phase,
            # the locked frequency: the instantaneous Eq. 3 omega swings with every phase error
            # (even below zero), which would put touchdowns hours away
            np.full(6, self.gait.gains.omega0_rad_s),  # teleop may have changed it
            swing,
            self.gait.track_lift,
            self.gait.track_land,
            self.gait.foot_dz,
            odo.position_m,
            rot,
            np.array([self.gait.speed_mps, 0.0, 0.0]),
            self.perception.snapshot.height_at,
            self.scenario.robot.geometry.foot_radius_m,
            samples=ctrl.prediction_samples,
        )
        self.prediction = pred
        self.stats.predictions += 1
        early = out.phase < ctrl.correct_until_swing * np.pi
        active = swing & early & np.all(np.isfinite(pred.foothold_xy_m), axis=1)
        field = self.perception.field
        if ctrl.descent_clearance_m > 0:  # Eq. 9 only for footholds near a dangerous cell
            xy = pred.foothold_xy_m
            active &= field.clearance(xy[:, 0], xy[:, 1]) < ctrl.descent_clearance_m
        _, gx, gy = field.sample(pred.foothold_xy_m[:, 0], pred.foothold_xy_m[:, 1])
        grad = np.where(active[:, None], np.stack([gx, gy], axis=1), 0.0)
        yaw = yaw_of(odo.orientation_wxyz)
        step_b, clipped = correction_step(grad, yaw, self.limits)
        step_b = self._escape(field, pred, active, step_b, yaw)
        self.stats.clipped_steps += int((clipped & active).sum())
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
        reachable = self.gait.stroke_reachable(dx, dy)
        self.stats.unreachable += int((active & ~reachable).sum())
        active = active & reachable  # a step the leg could not follow is not taken
        active = self._keep_support(pred, active, step_b, dx, dy, odo, rot)
        c, s_ = np.cos(yaw), np.sin(yaw)
        step_w = np.where(active[:, None], step_b @ np.array([[c, s_], [-s_, c]]), 0.0)
        self.corrected_xy_m = pred.foothold_xy_m + step_w
        self._dx = np.where(active, dx, self._dx)
        self._dy = np.where(active, dy, self._dy)
        self._last_step = np.where(active, np.linalg.norm(step_b, axis=1), self._last_step)
        self.stats.corrections += int(active.sum())
        self._body_pose(t_s, pred, active, odo, rot)
        self.gait.set_targets(
            replace(
                targets,
                dx_m=self._dx.copy(),
                dy_m=self._dy.copy(),
                swing_id=self._swing_id.copy(),
                body_shift_m=self._body_shift,
                pitch_target_rad=self.perception.ground_pitch_rad
                if ctrl.attitude.pitch_target == "map_slope"
                else 0.0,
            )
        )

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
                    if self.gait.stroke_reachable(dx, dy)[i]:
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
        com_b = np.asarray(self.scenario.robot.masses.body_com_m) + [
            self.gait.speed_mps * t_td,
            0.0,
            0.0,
        ]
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
