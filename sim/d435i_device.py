"""A simulated D435i as a real pyrealsense2 device, for `daisy-run --rehearse`.

`SimD435i` registers a `pyrealsense2.software_device` that looks like a D435i to
`drivers/realsense.py: D435iDepthCamera` (name "Intel RealSense D435I", a serial, a
"Stereo Module" sensor with one z16 depth stream of exactly the robot file's
`sensors.depth_camera.stream` mode and the `depth_units` option) and feeds it, from a daemon
thread, with the MuJoCo world's depth frames. The driver then opens it like the robot's camera
(`D435iDepthCamera(cfg, device=sim.device)`) and its frames go through the SDK's real
processing: its filters (decimation, threshold, spatial, temporal), intrinsics and depth units.

The image: the simulator's ray-cast depth (`SimWorld.depth_frame()`: `sim.depth_height_px`
rows, 52 by default, and the width that fits the 87 deg fov; depth along the optical axis, with
the simulator's noise and range gate) resampled to the stream's W x H by nearest neighbour. Both
images are pinholes with the same optical centre and axis and (nearly) the same fov, so each
stream pixel takes the depth of the ray-cast pixel whose centre is nearest to it on the image
plane (per axis: x = (u - cx) / fx is the tangent of the pixel's angle off the axis); a stream
pixel whose ray falls outside the ray-cast image gets 0. The depth along the axis of a
neighbouring ray is kept as it is, so the resampled image is blocky (each ray-cast pixel becomes
about 5 x 5 stream pixels at 240 rows from 52), not finer: the stream has the real camera's
mode, not its detail.

Rate: a frame is injected at the world's depth rate (`sim.depth_rate_hz`, 6 Hz by default, on
the wall clock), whenever the world has a frame with a new stamp, not at the stream's nominal
fps (30): ray casting the stream's full 424 x 240 (~100k rays, ~40 ms a frame at the ray
caster's ~0.4 us a ray) at 30 fps would take more than a CPU core away from the physics and the
runtime it is rehearsing; the mode's fps is only the profile's label (a software device does
not pace frames). The SDK calls the driver's frame callback, filters and all, on the injecting
thread: the feeder's, so the driver's filtering costs the feeder, not the SDK's threads.

Units: z16 in `DEPTH_UNITS_M` (1 mm, the D435i's default); 0 where there is no return or the
depth does not fit z16 (non-finite, <= 0 or above 65.535 m). The camera's range gate is the
driver's threshold filter's job, as on the robot (the ray caster already gates at the same
range). Frame numbers count the injected frames from 1; timestamps are the world's frame
stamps in ms (the simulator's clock stands for the device's hardware clock). Frames injected
while the driver's sensor is not streaming are dropped by the SDK.
"""

from __future__ import annotations

import math
import threading
import time
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from daisy_runtime.drivers.interface import CameraIntrinsics
from daisy_runtime.sim.model import CAMERA

if TYPE_CHECKING:
    from daisy_runtime import config
    from daisy_runtime.sim.world import SimWorld


def _sdk():
    """pyrealsense2, or an ImportError that says how to install it."""
    try:
        import pyrealsense2 as rs
    except ImportError as exc:
        raise ImportError(
            "the simulated D435i needs the RealSense SDK's Python package "
            "`pyrealsense2`: pip install 'daisy-runtime[realsense]'"
        ) from exc
    return rs


DEVICE_NAME = "Intel RealSense D435I"
FAKE_SERIAL = "000000004351"  # when the robot file names no serial
SENSOR_NAME = "Stereo Module"
DEPTH_UNITS_M = 0.001
_Z16_MAX = 65535
# pixel buffers kept alive after injection: the SDK holds frames in its queues and filters
# without copying them (at 6 Hz, over 2 s of frames)
KEEP_FRAMES = 16


def pinhole(width: int, height: int, fov_deg: tuple[float, float]) -> CameraIntrinsics:
    """A pinhole of `width` x `height` px with full fov (horizontal, vertical) deg: fx =
    (W/2)/tan(hfov/2), fy = (H/2)/tan(vfov/2), the principal point at the image centre with
    pixel centres at integer coordinates ((W-1)/2, (H-1)/2), as the simulator's camera."""
    fx = (width / 2) / math.tan(math.radians(fov_deg[0]) / 2)
    fy = (height / 2) / math.tan(math.radians(fov_deg[1]) / 2)
    return CameraIntrinsics(width, height, fx, fy, (width - 1) / 2, (height - 1) / 2)


def nearest_indices(
    dst: int, dst_f: float, dst_c: float, src: int, src_f: float, src_c: float
) -> np.ndarray:
    """(dst,) index of the nearest source pixel along one axis for each destination pixel of
    two pinholes sharing an optical axis (focal lengths f, principal points c, px); -1 where
    the destination pixel's ray falls outside the source image."""
    tangent = (np.arange(dst) - dst_c) / dst_f
    idx = np.rint(src_c + src_f * tangent).astype(np.int64)
    return np.where((idx >= 0) & (idx < src), idx, -1)


def to_z16(depth_m: np.ndarray, units_m: float = DEPTH_UNITS_M) -> np.ndarray:
    """uint16 depth in `units_m` of `depth_m` (m); 0 where non-finite, <= 0 or too far for z16."""
    with np.errstate(invalid="ignore"):
        z = np.rint(np.asarray(depth_m, dtype=np.float64) / units_m)
        ok = np.isfinite(z) & (z > 0) & (z <= _Z16_MAX)
    return np.where(ok, z, 0).astype(np.uint16)


class SimD435i:
    """A `software_device` D435i fed with the world's ray-cast depth (see the module docstring).

    Attributes: `device` (hand it to `D435iDepthCamera(cfg, device=...)`), `sensor`,
    `profile` (the z16 stream), `intrinsics` (the stream's, a `CameraIntrinsics`), `serial`;
    counters `frames_sent` and `send_s` (wall time spent resampling and injecting, s; with a
    started driver it includes the driver's filters, which the SDK runs in the injecting call);
    `failure`: the exception that ended the feeder thread, or None.
    """

    def __init__(self, world: SimWorld, cfg: config.DepthCamera, rate_hz: float | None = None):
        """`world`: the simulated world (its depth renderer must be on); `cfg`: the robot file's
        `sensors.depth_camera`; `rate_hz`: how often the feeder asks the world for a frame
        (default the world's `sim.depth_rate_hz`)."""
        rs = _sdk()

        self._rs = rs
        self.world = world
        self.cfg = cfg
        width, height, fps = (int(v) for v in cfg.stream)
        self.serial = cfg.serial or FAKE_SERIAL
        self.intrinsics = pinhole(width, height, tuple(cfg.fov_deg))
        self.rate_hz = float(rate_hz or world.scenario.sim.depth_rate_hz)

        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.name, DEVICE_NAME)
        self.device.register_info(rs.camera_info.serial_number, self.serial)
        self.sensor = self.device.add_sensor(SENSOR_NAME)
        k = self.intrinsics
        rk = rs.intrinsics()
        rk.width, rk.height, rk.fx, rk.fy, rk.ppx, rk.ppy = width, height, k.fx, k.fy, k.cx, k.cy
        rk.model, rk.coeffs = rs.distortion.brown_conrady, [0.0] * 5
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid = rs.stream.depth, 0, 1
        vs.width, vs.height, vs.fps = width, height, fps
        vs.bpp, vs.fmt, vs.intrinsics = 2, rs.format.z16, rk
        self.profile = self.sensor.add_video_stream(vs, True).as_video_stream_profile()
        self.sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNITS_M)

        self.frames_sent = 0
        self.send_s = 0.0
        self.failure: BaseException | None = None
        self._keep: list[np.ndarray] = []
        self._maps: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self._last_stamp: float | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # --- the image ------------------------------------------------------------------------------

    def source_intrinsics(self, height: int, width: int) -> CameraIntrinsics:
        """The pinhole of the world's ray-cast image of `height` x `width` px: the world's
        `depth_spec` when it has one of that size, else square pixels from the model camera's
        vertical fov (what both depth back ends require of it)."""
        spec = getattr(self.world, "depth_spec", None)
        if spec is not None and (spec.height, spec.width) == (height, width):
            return spec.intrinsics()
        model = self.world.model
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA)
        fy = (height / 2) / math.tan(math.radians(float(model.cam_fovy[cam])) / 2)
        return CameraIntrinsics(width, height, fy, fy, (width - 1) / 2, (height - 1) / 2)

    def resample(self, depth_m: np.ndarray) -> np.ndarray:
        """(H, W) uint16 z16 stream image of a ray-cast depth image (h, w) metres: nearest
        neighbour on the image plane (module docstring), 0 outside it and where invalid."""
        h, w = depth_m.shape
        maps = self._maps.get((h, w))
        if maps is None:
            s, k = self.source_intrinsics(h, w), self.intrinsics
            rows = nearest_indices(k.height, k.fy, k.cy, h, s.fy, s.cy)
            cols = nearest_indices(k.width, k.fx, k.cx, w, s.fx, s.cx)
            maps = self._maps[(h, w)] = (rows[:, None], cols[None, :])
        padded = np.zeros((h + 1, w + 1), np.uint16)  # index -1: the zero row / column
        padded[:h, :w] = to_z16(depth_m)
        return np.ascontiguousarray(padded[maps])

    def send(self, depth_m: np.ndarray, stamp_s: float) -> None:
        """Inject one frame: the ray-cast image `depth_m` (m) taken at `stamp_s` (s)."""
        rs = self._rs
        t0 = time.perf_counter()
        pixels = self.resample(depth_m)
        self._keep = [*self._keep[-(KEEP_FRAMES - 1) :], pixels]
        self.frames_sent += 1
        f = rs.software_video_frame()  # a fresh one each time: the SDK takes it over
        f.pixels, f.bpp, f.stride = pixels, 2, pixels.shape[1] * 2
        f.timestamp, f.domain = stamp_s * 1000.0, rs.timestamp_domain.hardware_clock
        f.frame_number, f.profile, f.depth_units = self.frames_sent, self.profile, DEPTH_UNITS_M
        self.sensor.on_video_frame(f)
        self.send_s += time.perf_counter() - t0

    # --- the feeder thread ------------------------------------------------------------------

    def start(self) -> None:
        """Feed the device from a daemon thread until `close()`."""
        if self._thread is not None:
            raise RuntimeError("SimD435i already started")
        self._stop.clear()
        self._thread = threading.Thread(target=self._feed, name="sim-d435i", daemon=True)
        self._thread.start()

    def close(self, timeout_s: float = 5.0) -> None:
        """Stop the feeder and wait for it (the pixel buffers stay with this object)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None

    def poll(self) -> bool:
        """Inject the world's newest depth frame if its stamp is new; whether one was sent."""
        got = self.world.depth_frame()
        if got is None:
            return False
        image, stamp = got
        if self._last_stamp is not None and stamp <= self._last_stamp + 1e-9:
            return False
        self.send(image, stamp)
        self._last_stamp = stamp
        return True

    def _feed(self) -> None:
        period = 1.0 / self.rate_hz
        deadline = time.monotonic()
        try:
            while not self._stop.is_set():
                self.poll()
                deadline += period
                now = time.monotonic()
                if deadline < now - period:  # fell behind (a stall): do not catch up in bursts
                    deadline = now
                self._stop.wait(max(0.0, deadline - now))
        except BaseException as exc:  # never raise into the thread: the owner checks `failure`
            self.failure = exc
