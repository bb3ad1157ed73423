"""The D435i's own IMU (BMI055) as the body IMU: gyro and accelerometer through the
complementary filter."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import numpy as np

from daisy_runtime.drivers.interface import (
    FaultSeverity,
)

if TYPE_CHECKING:
    from daisy_runtime import config

from daisy_runtime.drivers.interface import Imu, ImuSample
from daisy_runtime.drivers.realsense import (  # noqa: F401
    Clock,
    ComplementaryFilter,
    _profiles,
    _RealSenseDriver,
    body_from_optical,
)


class D435iImu(_RealSenseDriver, Imu):
    """The D435i's accelerometer and gyro as the body IMU (`cfg.use_imu`).

    The SDK reports both in the depth camera's optical frame (accelerometer: specific force,
    reads -g along y when the camera is level); the mount's rotation takes them to the body
    frame (the lever arm between the IMU and the body origin is ignored). Orientation comes from
    a `ComplementaryFilter` stepped at each gyro sample with the newest accelerometer sample,
    using the device's timestamps for the step; yaw starts at 0 and drifts with the gyro's bias.
    """

    MAX_STEP_S = 0.1  # a longer gap between gyro samples is not integrated (samples were lost)

    def __init__(
        self,
        cfg: config.DepthCamera,
        name: str = "imu",
        clock: Clock = time.monotonic,
        device: Any = None,
        tau_s: float = 1.0,
    ):
        """`cfg`: the robot file's `sensors.depth_camera` (mount and serial); `clock`: stamps
        samples at arrival (s); `device`: a pyrealsense2 device to use instead of the connected
        ones (tests); `tau_s`: the complementary filter's time constant (s)."""
        super().__init__(name, clock)
        self.cfg = cfg
        self._device = device
        self._body_from_imu = body_from_optical(cfg.position_m, cfg.pitch_down_rad)[:3, :3]
        self._tau_s = tau_s
        self._filter = ComplementaryFilter(tau_s)
        self._sensor: Any = None
        self._streams: list[Any] = []
        self._accel: np.ndarray | None = None
        self._gyro_ms: float | None = None
        self._sample: ImuSample | None = None

    def read(self) -> ImuSample | None:
        """The newest sample, or None (a warning fault) before the first one."""
        return self._newest_sample("no_sample", "no IMU sample yet")

    def _on_configure(self) -> bool:
        if not self._load_sdk():
            return False
        rs = self._rs
        device = self._find_device(
            self._device, "D435I", self.cfg.serial, "sensors.depth_camera.serial"
        )
        if device is None:
            return False
        chosen = []
        for stream in (rs.stream.accel, rs.stream.gyro):
            modes = _profiles(device, stream, rs.format.motion_xyz32f)
            if not modes:
                self.fault(
                    self._clock(), "no_stream", f"the D435i offers no {stream} stream (a D435?)"
                )
                return False
            chosen.append(max(modes, key=lambda sp: sp[1].fps()))  # the fastest rate
        (accel_sensor, accel), (gyro_sensor, gyro) = chosen
        if accel_sensor.get_info(rs.camera_info.name) != gyro_sensor.get_info(rs.camera_info.name):
            self.fault(self._clock(), "no_stream", "accel and gyro are on different sensors")
            return False
        self._sensor, self._streams = accel_sensor, [accel, gyro]
        return True

    def _on_activate(self) -> bool:
        with self._lock:
            self._filter = ComplementaryFilter(self._tau_s)
            self._accel = self._gyro_ms = self._sample = None
        self._sensor.open(self._streams)
        self._sensor.start(self._on_motion)
        return True

    def _on_shutdown(self) -> bool:
        self._sensor, self._streams = None, []
        return True

    def _on_motion(self, frame: Any) -> None:
        stamp = self._clock()
        try:
            data = frame.as_motion_frame().get_motion_data()
            body = self._body_from_imu @ np.array([data.x, data.y, data.z], dtype=float)
            is_accel = frame.profile.stream_type() == self._rs.stream.accel
            t_ms = float(frame.get_timestamp())
            with self._lock:
                if is_accel:
                    self._accel = body
                    return
                if self._accel is None:  # the first orientation needs gravity
                    return
                dt = 0.0 if self._gyro_ms is None else (t_ms - self._gyro_ms) / 1000.0
                self._gyro_ms = t_ms
                if not 0.0 <= dt <= self.MAX_STEP_S:
                    dt = 0.0
                q = self._filter.update(body, self._accel, dt)
                self._sample = ImuSample(
                    orientation_wxyz=q,
                    angular_velocity_rad_s=body,
                    linear_acceleration_mps2=self._accel.copy(),
                    stamp_s=stamp,
                )
        except Exception as exc:  # never raise into the SDK's thread
            self._queue_fault("sample_error", f"{type(exc).__name__}: {exc}", FaultSeverity.ERROR)
