"""Intel RealSense drivers: the D435i depth camera (and its IMU) and the T265 tracking camera.

The vendor SDK, `pyrealsense2`, is imported only inside functions here, so this module imports
without it; a driver that needs it and cannot find it records one fault naming the package and
the install extra (`pip install 'daisy-runtime[realsense]'`).

- `D435iDepthCamera`: depth frames from a live D435i (picked by serial) or from a recording
  (`bag_path`), through the SDK's filters (decimation, threshold, spatial, temporal) on the
  SDK's thread; `read()` returns the newest frame not yet returned and never blocks.
- `D435iImu`: the D435i's accelerometer and gyro, with a complementary filter for orientation
  (roll and pitch from gravity, yaw integrated from the gyro), in the body frame.
- `T265Odometry`: the T265's pose stream through a sensor callback (all 200 Hz; a synchronous
  `wait_for_frames` loop would tie it to the caller's rate), as the body's pose in an
  odometry frame that is the body frame at the start, levelled (z up). librealsense 2.54.1
  dropped the T265: on a newer SDK, configure() fails with one fault saying what to do.

Frames (see `drivers/interface.py`): body x forward, y left, z up; the D435i's optical frame
(depth and IMU data) x right, y down, z forward; the T265's device and pose frames x right,
y up, z backward. Both cameras are mounted at `position_m` (body frame, m) looking along body
+x, pitched nose-down by `pitch_down_rad`, exactly as the simulator mounts its camera
(`sim/world.py: SimWorld.body_from_camera`).

Timestamps: every sample is stamped with the driver's `clock` (the runtime's clock, seconds)
when it arrives from the SDK, not with the device's hardware clock (which is another clock).
Callbacks run on the SDK's threads; they never raise and never call `fault()` directly (the
fault log is not thread-safe): they queue faults that the driver moves to its log on the
caller's thread (in `read()` and `faults()`).
"""

from __future__ import annotations

import collections
import math
import re
import threading
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from daisy_runtime.core.constants import GRAVITY_MPS2
from daisy_runtime.core.rotations import (
    euler_zyx,
    matrix_from_euler_zyx,
    matrix_to_quat,
    unit_quat_to_matrix,
)
from daisy_runtime.drivers.interface import (
    Driver,
    Fault,
    FaultSeverity,
)
from daisy_runtime.drivers.realsense_conventions import (  # noqa: F401 (the tests' names)
    t265_covariance,
    tracker_confidence,
)

if TYPE_CHECKING:
    pass

SDK_PACKAGE = "pyrealsense2"
INSTALL_HINT = "pip install 'daisy-runtime[realsense]'"
# librealsense 2.54.1 removed the T265; 2.53.1 is the last release that drives it.
T265_FIRST_UNSUPPORTED = (2, 54, 1)

Clock = Callable[[], float]


class SdkMissingError(ImportError):
    """pyrealsense2 is not installed."""


def import_sdk() -> Any:
    """The pyrealsense2 module; raises SdkMissingError with the install command if absent."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise SdkMissingError(
            f"the RealSense SDK's Python package `{SDK_PACKAGE}` is not installed: {INSTALL_HINT}"
        ) from exc
    return rs


# --- pure helpers: versions ----------------------------------------------------------------------


def parse_version(text: str) -> tuple[int, int, int]:
    """(major, minor, patch) of a version string such as '2.53.1' or '2.59.1.11053'."""
    match = re.match(r"\s*(\d+)\.(\d+)\.(\d+)", text)
    if match is None:
        raise ValueError(f"not a version: {text!r}")
    major, minor, patch = (int(g) for g in match.groups())
    return major, minor, patch


def t265_supported(version: str) -> bool:
    """Whether pyrealsense2 `version` still drives the T265 (releases before 2.54.1)."""
    return parse_version(version) < T265_FIRST_UNSUPPORTED


def t265_unsupported_message(version: str) -> str:
    """The one fault message for a pyrealsense2 too new for the T265, with the way out."""
    return (
        f"the T265 needs pyrealsense2 2.53.1 or older (librealsense 2.54.1 dropped the T265), "
        f"but pyrealsense2 {version} is installed: use pyrealsense2 2.53.1 on Python 3.10, "
        f"or `sensors.odometry: legs` (leg odometry)"
    )


def installed_sdk_version() -> str | None:
    """The installed pyrealsense2's version, or None when it is not installed."""
    from importlib import metadata

    try:
        return metadata.version(SDK_PACKAGE)
    except metadata.PackageNotFoundError:
        pass
    try:  # a source build without package metadata still carries __version__
        return str(import_sdk().__version__)
    except (SdkMissingError, AttributeError):
        return None


# --- pure helpers: frames ------------------------------------------------------------------------

# T265 reference axes (x right, y up, z backward) to z-up axes (x forward, y left, z up).
ZUP_FROM_T265 = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
# D435i optical axes (y down, z forward) to T265 device axes (y up, z backward).
_FLIP_YZ = np.diag([1.0, -1.0, -1.0])


def body_from_optical(position_m: Sequence[float], pitch_down_rad: float) -> np.ndarray:
    """(4, 4) transform from the optical frame (x right, y down, z forward) of a camera at
    `position_m` (body frame, m) looking along body +x pitched nose-down by `pitch_down_rad`
    to the body frame (x forward, y left, z up). Its columns are the optical axes in the body
    frame; it equals the simulator's `SimWorld.body_from_camera` for the same mount."""
    c, s = math.cos(pitch_down_rad), math.sin(pitch_down_rad)
    t = np.eye(4)
    t[:3, 0] = (0.0, -1.0, 0.0)  # image right = body right
    t[:3, 1] = (-s, 0.0, -c)  # image down: body down, tilted back as the nose goes down
    t[:3, 2] = (c, 0.0, -s)  # the optical axis: body forward, pitched down
    t[:3, 3] = np.asarray(position_m, dtype=float)
    return t


def body_from_t265(position_m: Sequence[float], pitch_down_rad: float) -> np.ndarray:
    """(4, 4) transform from the T265's device frame (x right, y up, z backward) of a T265
    mounted like `body_from_optical` to the body frame."""
    t = body_from_optical(position_m, pitch_down_rad)
    t[:3, :3] = t[:3, :3] @ _FLIP_YZ
    return t


def t265_body_pose(
    translation_m: Sequence[float], rotation_wxyz: Sequence[float], body_from_device: np.ndarray
) -> np.ndarray:
    """(4, 4) pose of the body in the T265's reference frame re-expressed with z-up axes.

    `translation_m`, `rotation_wxyz`: the T265's pose (its device frame in its reference frame,
    both x right, y up, z backward; the reference is gravity-aligned, its origin where tracking
    started). `body_from_device`: the mount (`body_from_t265`). The result's frame has its
    origin at the T265's start and axes x = the T265's initial heading, y left, z up.
    """
    ref_from_device = np.eye(4)
    ref_from_device[:3, :3] = unit_quat_to_matrix(rotation_wxyz)
    ref_from_device[:3, 3] = translation_m
    zup_from_ref = np.eye(4)
    zup_from_ref[:3, :3] = ZUP_FROM_T265
    return zup_from_ref @ ref_from_device @ np.linalg.inv(body_from_device)


def level_origin(start_pose: np.ndarray) -> np.ndarray:
    """(4, 4) transform that makes `start_pose` (a body pose in a z-up frame) the odometry
    frame's origin: at the body's start position, x along its start heading, z still up (the
    body's start roll and pitch stay in the poses; only position and yaw are removed)."""
    yaw = euler_zyx(start_pose[:3, :3])[2]
    origin = np.eye(4)
    origin[:3, :3] = matrix_from_euler_zyx(0.0, 0.0, yaw)
    origin[:3, 3] = start_pose[:3, 3]
    return np.linalg.inv(origin)


# --- pure helpers: devices -----------------------------------------------------------------------


def select_device(
    found: Sequence[tuple[str, str]], model: str, serial: str | None, serial_key: str
) -> tuple[int | None, str]:
    """Index of the device to use among `found` (name, serial) pairs and "", or None and why.

    `serial`: the configured serial (None: the only `model` connected); `serial_key`: its key in
    the robot file, named in the message."""
    listing = ", ".join(f"{name} (serial {s})" for name, s in found) or "no RealSense devices"
    if serial is not None:
        hits = [i for i, (_, s) in enumerate(found) if s == serial]
        if not hits:
            return None, f"no RealSense with serial {serial} ({serial_key}); found: {listing}"
        name = found[hits[0]][0]
        if model.upper() not in name.upper():
            return None, f"the device with serial {serial} is a {name}, not a {model}"
        return hits[0], ""
    hits = [i for i, (name, _) in enumerate(found) if model.upper() in name.upper()]
    if len(hits) == 1:
        return hits[0], ""
    if not hits:
        return None, f"no {model} connected; found: {listing}"
    return None, f"{len(hits)} {model} connected ({listing}): set {serial_key} to choose one"


# --- pure helpers: IMU ---------------------------------------------------------------------------


def tilt_from_gravity(specific_force: Sequence[float]) -> tuple[float, float]:
    """(roll, pitch) rad of a body at rest from its specific force (body frame, reads +g up)."""
    fx, fy, fz = specific_force
    return math.atan2(fy, fz), math.atan2(-fx, math.hypot(fy, fz))


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class ComplementaryFilter:
    """Orientation (body to world, z up) from a gyro and an accelerometer in the body frame.

    The gyro is integrated; roll and pitch are pulled toward the tilt the accelerometer sees
    with time constant `tau_s`, only while the specific force is within `gravity_tolerance`
    (fraction) of g (otherwise the body is accelerating and the accelerometer is not a level);
    yaw is the gyro's alone (nothing observes it). The first sample sets roll and pitch from
    gravity, yaw 0.
    """

    def __init__(self, tau_s: float = 1.0, gravity_tolerance: float = 0.15):
        self.tau_s = tau_s
        self.gravity_tolerance = gravity_tolerance
        self._r: np.ndarray | None = None

    @property
    def orientation_wxyz(self) -> np.ndarray | None:
        return None if self._r is None else matrix_to_quat(self._r)

    def update(self, gyro_rad_s: np.ndarray, accel_mps2: np.ndarray, dt_s: float) -> np.ndarray:
        """Advance by `dt_s` s with body rates `gyro_rad_s` and specific force `accel_mps2`;
        returns the orientation (w, x, y, z)."""
        if self._r is None:
            roll, pitch = tilt_from_gravity(accel_mps2)
            self._r = matrix_from_euler_zyx(roll, pitch, 0.0)
            return matrix_to_quat(self._r)
        angle = float(np.linalg.norm(gyro_rad_s)) * dt_s
        if angle > 0.0:
            axis = np.asarray(gyro_rad_s, dtype=float) / np.linalg.norm(gyro_rad_s)
            half = 0.5 * angle
            dq = np.concatenate([[math.cos(half)], math.sin(half) * axis])
            self._r = self._r @ unit_quat_to_matrix(dq)  # body rates: rotate in the body frame
        roll, pitch, yaw = euler_zyx(self._r)
        g = float(np.linalg.norm(accel_mps2))
        if abs(g - GRAVITY_MPS2) < self.gravity_tolerance * GRAVITY_MPS2 and dt_s > 0.0:
            roll_a, pitch_a = tilt_from_gravity(accel_mps2)
            k = dt_s / (self.tau_s + dt_s)
            roll = roll + k * _wrap(roll_a - roll)
            pitch = pitch + k * _wrap(pitch_a - pitch)
        self._r = matrix_from_euler_zyx(roll, pitch, yaw)
        return matrix_to_quat(self._r)


# --- the drivers ---------------------------------------------------------------------------------


class _RealSenseDriver(Driver):
    """What the three drivers share: the lazy SDK, device lookup and the faults that SDK
    callbacks queue from their threads."""

    def _on_deactivate(self) -> bool:
        """A streaming sensor (the IMU's, the T265's) stopped and closed; the depth camera,
        which may play a recording, has its own."""
        self._sensor.stop()
        self._sensor.close()
        return True

    def __init__(self, name: str, clock: Clock):
        super().__init__(name)
        self._clock = clock
        self._rs: Any = None
        self._lock = threading.Lock()
        # Bounded: a callback failing on every frame must not grow memory without end.
        self._queued: collections.deque[tuple[float, str, str, FaultSeverity]] = collections.deque(
            maxlen=200
        )

    def faults(self) -> list[Fault]:
        self._flush()
        return super().faults()

    def fault_history(self) -> list[Fault]:
        self._flush()
        return super().fault_history()

    def _queue_fault(
        self, code: str, message: str, severity: FaultSeverity = FaultSeverity.WARNING
    ) -> None:
        """Record a fault from an SDK thread (moved to the log on the caller's thread)."""
        self._queued.append((self._clock(), code, message, severity))

    def _flush(self) -> None:
        while True:
            try:
                stamp, code, message, severity = self._queued.popleft()
            except IndexError:
                return
            self.fault(stamp, code, message, severity)

    def _load_sdk(self) -> bool:
        try:
            self._rs = import_sdk()
        except SdkMissingError as exc:
            self.fault(self._clock(), "sdk_missing", str(exc))
            return False
        return True

    def _find_device(self, device: Any, model: str, serial: str | None, serial_key: str) -> Any:
        """The device to use (`device` itself when given, e.g. a software_device in tests,
        else one of those connected), or None with a fault naming what was found."""
        rs = self._rs
        devices = [device] if device is not None else list(rs.context().query_devices())
        found = [
            (_info(d, rs.camera_info.name), _info(d, rs.camera_info.serial_number)) for d in devices
        ]
        index, why = select_device(found, model, serial, serial_key)
        if index is None:
            self.fault(self._clock(), "no_device", why)
            return None
        return devices[index]

    def _newest_sample(self, code: str, missing: str) -> Any:
        """`self._sample` (set by the SDK callback), or None with a warning fault when the
        driver is not active or nothing has arrived yet."""
        self._flush()
        if not self.active:
            self._not_active()
            return None
        with self._lock:
            sample = self._sample
        if sample is None:
            self.fault(self._clock(), code, missing, FaultSeverity.WARNING)
        return sample

    def _not_active(self) -> None:
        self.fault(
            self._clock(), "not_active", f"read in state {self.state.value}", FaultSeverity.WARNING
        )


def _info(device: Any, key: Any) -> str:
    return device.get_info(key) if device.supports(key) else "?"


def _profiles(device: Any, stream: Any, fmt: Any = None) -> list[tuple[Any, Any]]:
    """(sensor, profile) for every profile of `stream` (in format `fmt`, None: any) the device
    offers. Sensors are found by their streams, not by their extension (a software_device's
    sensors have none)."""
    return [
        (sensor, profile)
        for sensor in device.query_sensors()
        for profile in sensor.get_stream_profiles()
        if profile.stream_type() == stream and (fmt is None or profile.format() == fmt)
    ]


def _describe(profile: Any) -> str:
    """'depth z16 424x240 @ 30 fps' for a stream profile."""
    kind = str(profile.stream_type()).split(".")[-1]
    fmt = str(profile.format()).split(".")[-1]
    if profile.is_video_stream_profile():
        v = profile.as_video_stream_profile()
        return f"{kind} {fmt} {v.width()}x{v.height()} @ {profile.fps()} fps"
    return f"{kind} {fmt} @ {profile.fps()} fps"


def _depth_scale(rs: Any, sensor: Any) -> float | None:
    """Metres per z16 unit of a depth sensor, or None when it does not say."""
    if sensor.is_depth_sensor():
        return float(sensor.as_depth_sensor().get_depth_scale())
    if sensor.supports(rs.option.depth_units):
        return float(sensor.get_option(rs.option.depth_units))
    return None


# the T265 lives in its own module, which builds on this one's helpers
from daisy_runtime.drivers.realsense_depth import D435iDepthCamera  # noqa: E402, F401
from daisy_runtime.drivers.realsense_imu import D435iImu  # noqa: E402, F401
from daisy_runtime.drivers.realsense_t265 import (  # noqa: E402, F401
    T265Odometry,
)
