"""The body IMU from the six HEBI base modules (L1_J1_base, L2_J1_base, ...), which are fixed
to the chassis.

- Tilt (roll, pitch) from the modules' gravity direction: each module's world up in its own
  frame, turned into the body frame by its mount and averaged (`tilt_from_modules`).
- Yaw from the body-frame gyro integrated (`YawIntegrator`): relative to the start (0 at the
  first sample) and drifting with the gyro's bias, b rad/s giving b t rad (0.1 deg/s is
  6 deg per minute).
- The modules' orientations are never averaged as rotations: each module's world frame has its
  own, arbitrary yaw reference, so a mean over them gives an arbitrary yaw, which jumps when
  a module drops out.

Rate and specific force are the base modules' readings turned into the body frame and
averaged. The driver has no threads and no vendor imports: it reads whatever `status()` gives
(the actuators driver's newest module feedback).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from daisy_runtime.core.body_attitude import (
    YawIntegrator,
    accel_to_body,
    base_module_to_body,
    body_quaternion,
    gyro_to_body,
    tilt_from_modules,
    valid_orientations,
)
from daisy_runtime.core.edges import Edges
from daisy_runtime.drivers import hebi_conventions as conv
from daisy_runtime.drivers.interface import FaultSeverity, Imu, ImuSample


class HebiBaseImu(Imu):
    """ImuSample from the base modules of the newest module feedback.

    status: zero-argument callable returning None (no feedback yet) or an object with
    `orientation_wxyz` (18, 4) module to its world, `gyro_rad_s` (18, 3) and `accel_mps2`
    (18, 3) in module frames, and `stamp_s`. mount_angle_rad (6,): each leg's mount angle
    about body z (the base module's frame is the body frame turned by it). clock(): the
    runtime's time in s, for fault stamps.

    The yaw integrates once per new status stamp; reading again at the same stamp returns
    the same attitude. Each fault is recorded once when its condition begins, not at every
    read while it lasts (no feedback yet; no base module with an orientation).
    """

    def __init__(
        self,
        status: Callable[[], Any],
        mount_angle_rad,
        clock: Callable[[], float],
        name: str = "imu",
        max_gap_s: float = 0.1,
    ):
        super().__init__(name)
        self.status = status
        self.clock = clock
        mount = np.asarray(mount_angle_rad, dtype=float).reshape(-1)
        if mount.shape != (len(conv.BASE_JOINTS),):
            raise ValueError(f"need {len(conv.BASE_JOINTS)} mount angles, got {mount.shape}")
        self._body_from_module = base_module_to_body(mount)
        self.yaw = YawIntegrator(max_gap_s=max_gap_s)
        self.edges = Edges()

    def read(self) -> ImuSample | None:
        st = self.status()
        if self.edges.update(self.name, "no_sample", st is None) and st is None:
            self.fault(self.clock(), "no_sample", "no module feedback yet", FaultSeverity.WARNING)
        if st is None:
            return None
        q = np.asarray(st.orientation_wxyz, dtype=float)[conv.BASE_JOINTS]
        ok = valid_orientations(q)
        if self.edges.update(self.name, "nan", not ok.any()) and not ok.any():
            self.fault(self.clock(), "nan", "no base module reports an orientation")
        if not ok.any():
            return None
        to_body = self._body_from_module[ok]
        roll, pitch, _ = tilt_from_modules(q[ok], to_body)
        gyro = gyro_to_body(np.asarray(st.gyro_rad_s, dtype=float)[conv.BASE_JOINTS][ok], to_body)
        acc = accel_to_body(np.asarray(st.accel_mps2, dtype=float)[conv.BASE_JOINTS][ok], to_body)
        stamp = float(st.stamp_s)
        yaw = self.yaw.update(gyro, roll, pitch, stamp)
        return ImuSample(body_quaternion(roll, pitch, yaw), gyro, acc, stamp)
