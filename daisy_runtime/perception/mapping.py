"""The 2 Hz map task's work (Section IV-A): the robot-centric elevation map on the odometry pose.

Each step recentres the map on the pose (growing the variance by the odometry's added
uncertainty), fuses the newest depth frame (points on the robot's own legs removed, from the
gait's newest feedback), builds the potential field once (Eq. 6-7; adaptive only) and returns
both as one immutable `Perception`. Both controllers build the map, as in the paper.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeGuard

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.rotations import quat_to_matrix, yaw_of
from daisy_runtime.messages import ActuatorFeedback, DepthFrame, OdometrySample
from daisy_runtime.perception.depth import SELF_FILTER_M, cloud_to_world, leg_segments_body
from daisy_runtime.perception.elevation_map import ElevationMap, MapSnapshot, MapSpec
from daisy_runtime.planning.potential_field import FieldSpec, PotentialField, build_field
from daisy_runtime.ports import Inputs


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
class MapStats:
    map_updates: int = 0
    frames_fused: int = 0


def usable(odo: OdometrySample | None) -> TypeGuard[OdometrySample]:
    """A pose to build on: present and finite."""
    return (
        odo is not None
        and bool(np.all(np.isfinite(odo.position_m)))
        and bool(np.all(np.isfinite(odo.orientation_wxyz)))
    )


def _has_returns(frame: DepthFrame | None) -> bool:
    """A frame with at least one finite, positive depth: what the depth watchdog counts."""
    if frame is None:
        return False
    d = frame.depth_m
    return bool(np.any((d > 0) & np.isfinite(d)))


class ElevationMapper:
    """The map task: `update(t_s, period_s, inputs)` at the map rate."""

    reads = ("odometry",)  # and a depth frame when `wants_depth` says (the runtime reads it)

    def __init__(self, scenario: Scenario, model: RobotModel, adaptive: bool):
        self.scenario = scenario
        self.model = model
        self.adaptive = adaptive
        self.geom = model.geom
        ctrl = scenario.controller
        self.map = ElevationMap(
            MapSpec(
                size_m=scenario.map.size_m,
                resolution_m=scenario.map.resolution_m,
                noise_at_1m_m=scenario.robot.sensors.depth_camera.noise_at_1m_m,
            )
        )
        self.field_spec = FieldSpec.per_cell(  # Eq. 6-7 in the paper's per-cell units
            ctrl.field,
            ctrl.danger_threshold_m,
            ctrl.eta,
            scenario.map.resolution_m,
            ctrl.unknown_danger,
        )
        self.perception: Perception | None = None
        self.last_frame: DepthFrame | None = None  # the last depth frame fused (telemetry)
        self.last_frame_s: float | None = None  # when the newest depth frame arrived
        self.stats = MapStats()
        self.fallback: str | None = None  # why the map is frozen (the watchdogs)
        self._feedback: ActuatorFeedback | None = None
        self._last_var = 0.0
        self._prior_done = False

    def warm_up(self, first_pose_q: np.ndarray) -> MapSnapshot:
        """Call the map's compiled kernels once on throw-away data (nothing here changes)."""
        m = self.model
        cloud_to_world(
            np.ones((2, 2), np.float32),
            1.0,
            1.0,
            0.5,
            0.5,
            np.eye(4),
            np.eye(3),
            np.zeros(3),
            np.zeros((1, 3)),
            np.ones((1, 3)),
            0.1,
        )
        leg_segments_body(self.geom, first_pose_q, m.mount_height_m, m.shoulder_height_m)
        scratch = ElevationMap(self.map.spec)
        scratch.fuse(
            np.array([[0.1, 0.1, 0.0], [np.nan, 0.0, 0.0]]), np.array([0.0, 0.0, 1.0]), 0.0
        )
        heights = np.zeros((8, 8))
        heights[3, 3] = 1.0
        heights.setflags(write=False)  # as a map snapshot's: numba compiles read-only apart
        field = build_field(heights, (0.0, 0.0), 0.05, self.field_spec, 0.0)
        field.sample(np.zeros(6), np.zeros(6))
        field.clearance(np.zeros(6), np.zeros(6))
        return scratch.snapshot(0.0)

    def set_fallback(self, reason: str | None, clear_map: bool = False) -> None:
        """Freeze the map (reason given) or resume (None): the safety reaction to a stalled
        depth camera or lost odometry. `clear_map` (on resuming): start the map again, empty
        (odometry that jumped or was lost may have moved its frame under the old one)."""
        if reason is None and clear_map:
            self.map = ElevationMap(self.map.spec, centre_xy_m=self.map.centre_xy_m)
            self._prior_done = False
            self.perception = None
        self.fallback = reason

    def wants_depth(self, inputs: Inputs) -> bool:
        """Whether this step takes a depth frame: frozen, to see the camera come back; else
        once the pose is usable (a frame taken before it would be lost)."""
        return self.fallback is not None or usable(inputs.odometry)

    def update(self, t_s: float, period_s: float, inputs: Inputs) -> Perception | None:
        """One map step on the inputs (the pose, the newest depth frame, the gait's newest
        feedback); returns the new snapshot, or None when there is none this tick."""
        self._feedback = None if inputs.gait is None else inputs.gait.feedback
        if self.fallback is not None:  # frozen: only watch for the camera coming back
            if _has_returns(inputs.depth):
                self.last_frame_s = t_s
            return None
        odo = inputs.odometry
        if not usable(odo):  # none yet, or broken (the odometry watchdog will say so)
            return None
        if not self._prior_done:
            self._ground_prior(odo)
        var = float(odo.covariance[0, 0] + odo.covariance[1, 1]) / 2
        self.map.move_to(odo.position_m[:2], max(var - self._last_var, 0.0))
        self._last_var = var
        frame = inputs.depth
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
        return self.perception

    def _ground_prior(self, odo: OdometrySample) -> None:
        """The ground under the stance, which the camera cannot see: where the feet stand (their
        forward kinematics from the measured joints, placed by the odometry pose)."""
        fb = self._feedback
        if fb is None:
            return
        m = self.model
        feet_b = leg_segments_body(
            self.geom, fb.position_rad, m.mount_height_m, m.shoulder_height_m
        )[:, 2]
        feet_w = feet_b @ quat_to_matrix(odo.orientation_wxyz).T + odo.position_m
        ground = float(np.median(feet_w[:, 2]) - m.foot_radius_m)
        self.map.set_known_ground(odo.position_m[:2], 0.6, ground, 1e-4)
        self._prior_done = True

    def fuse_frame(self, frame: DepthFrame, odo: OdometrySample) -> None:
        """Fuse one depth frame into the map: deproject, drop the robot's own legs (from the
        newest joint feedback), transform camera -> body -> odometry frame, fuse."""
        m = self.model
        fb = self._feedback
        if fb is not None:  # the robot's own legs, to drop
            seg = leg_segments_body(
                self.geom, fb.position_rad, m.mount_height_m, m.shoulder_height_m
            )
            a = np.ascontiguousarray(seg[:, :2].reshape(-1, 3))
            b = np.ascontiguousarray(seg[:, 1:].reshape(-1, 3))
        else:
            a = b = np.zeros((0, 3))
        rot = quat_to_matrix(odo.orientation_wxyz)
        k = frame.intrinsics
        world = cloud_to_world(
            frame.depth_m,
            k.fx,
            k.fy,
            k.cx,
            k.cy,
            np.ascontiguousarray(frame.body_from_camera),
            np.ascontiguousarray(rot),
            np.asarray(odo.position_m, float),
            a,
            b,
            SELF_FILTER_M + m.foot_radius_m,
        )
        self.last_frame = frame
        if len(world) == 0:
            return
        origin = rot @ frame.body_from_camera[:3, 3] + odo.position_m
        self.map.fuse(world, origin, frame.stamp_s)
        self.stats.frames_fused += 1
