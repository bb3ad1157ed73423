"""The T265 tracking camera's odometry driver (pyrealsense2 2.53.1 is the last to drive it)."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from daisy_runtime.core.rotations import (
    matrix_to_quat,
)
from daisy_runtime.drivers.interface import (
    FaultSeverity,
    Odometry,
    OdometrySample,
)

if TYPE_CHECKING:
    from daisy_runtime import config

import daisy_runtime.drivers.realsense as helpers  # looked up at call time (tests patch it)
from daisy_runtime.drivers.realsense import (
    Clock,
    _profiles,
    _RealSenseDriver,
    body_from_t265,
    level_origin,
    t265_body_pose,
    t265_supported,
    t265_unsupported_message,
)
from daisy_runtime.drivers.realsense_conventions import (
    PATH_STEP_M,
    t265_covariance,
    tracker_confidence,
)


class T265Odometry(_RealSenseDriver, Odometry):
    """The body's pose from a T265's 6-DoF pose stream.

    Poses arrive through the pose sensor's callback at 200 Hz. The odometry frame is the body
    frame at the first pose the T265 tracks (confidence above 0), levelled: origin at the body's
    start position, x along its start heading, z up (the T265's reference is gravity-aligned).
    Confidence: the tracker's 0..3 as 0..1; covariance: `t265_covariance` (the T265 reports
    none). Needs pyrealsense2 2.53.1 or older: configure() fails with one fault otherwise.
    """

    PATH_STEP_M = PATH_STEP_M  # the path length grows in steps at least this long

    def __init__(
        self,
        cfg: config.TrackingCamera,
        name: str = "odometry",
        clock: Clock = time.monotonic,
        device: Any = None,
    ):
        """`cfg`: the robot file's `sensors.tracking_camera`; `clock`: stamps poses at arrival
        (s); `device`: a pyrealsense2 device to use instead of the connected ones (tests)."""
        super().__init__(name, clock)
        self.cfg = cfg
        self._device = device
        self._mount = body_from_t265(cfg.position_m, cfg.pitch_down_rad)
        self._sensor: Any = None
        self._profile: Any = None
        self._origin: np.ndarray | None = None
        self._path_m = 0.0
        self._path_from: np.ndarray | None = None
        self._sample: OdometrySample | None = None

    def read(self) -> OdometrySample | None:
        """The newest pose, or None (a warning fault) before the first one."""
        return self._newest_sample("no_pose", "no tracked T265 pose yet")

    def _on_configure(self) -> bool:
        if not self._load_sdk():
            return False
        version = helpers.installed_sdk_version()
        version = version or str(getattr(self._rs, "__version__", "unknown"))
        try:
            supported = t265_supported(version)
        except ValueError:
            supported = False
        if not supported:
            self.fault(self._clock(), "t265_unsupported", t265_unsupported_message(version))
            return False
        rs = self._rs
        device = self._find_device(
            self._device, "T265", self.cfg.serial, "sensors.tracking_camera.serial"
        )
        if device is None:
            return False
        modes = _profiles(device, rs.stream.pose, rs.format.six_dof)
        if not modes:
            self.fault(self._clock(), "no_stream", "the T265 offers no 6-DoF pose stream")
            return False
        self._sensor, self._profile = max(modes, key=lambda sp: sp[1].fps())
        return True

    def _on_activate(self) -> bool:
        with self._lock:
            self._origin, self._sample, self._path_from, self._path_m = None, None, None, 0.0
        self._sensor.open(self._profile)
        self._sensor.start(self._on_pose)
        return True

    def _on_shutdown(self) -> bool:
        self._sensor = self._profile = None
        return True

    def _on_pose(self, frame: Any) -> None:
        stamp = self._clock()
        try:
            pose = frame.as_pose_frame().get_pose_data()
            level = int(pose.tracker_confidence)
            t, r = pose.translation, pose.rotation
            zup_body = t265_body_pose((t.x, t.y, t.z), (r.w, r.x, r.y, r.z), self._mount)
            with self._lock:
                if self._origin is None:
                    if level == 0:  # not tracking yet: no origin to anchor the frame to
                        return
                    self._origin = level_origin(zup_body)
                body = self._origin @ zup_body
                position = body[:3, 3].copy()
                if self._path_from is None:
                    self._path_from = position
                step = float(np.linalg.norm(position - self._path_from))
                if step >= self.PATH_STEP_M:
                    self._path_m += step
                    self._path_from = position
                self._sample = OdometrySample(
                    position_m=position,
                    orientation_wxyz=matrix_to_quat(body[:3, :3]),
                    covariance=t265_covariance(level, self._path_m),
                    confidence=tracker_confidence(level),
                    stamp_s=stamp,
                )
        except Exception as exc:  # never raise into the SDK's thread
            self._queue_fault("pose_error", f"{type(exc).__name__}: {exc}", FaultSeverity.ERROR)
