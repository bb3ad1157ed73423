"""The D435i depth camera driver: the depth stream through the SDK's own processing."""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from daisy_runtime.core.edges import Edges
from daisy_runtime.drivers.interface import (
    CameraIntrinsics,
    DepthCamera,
    DepthFrame,
    FaultSeverity,
)

if TYPE_CHECKING:
    from daisy_runtime import config

from daisy_runtime.drivers.realsense import (  # noqa: F401
    Clock,
    _depth_scale,
    _describe,
    _info,
    _profiles,
    _RealSenseDriver,
    body_from_optical,
)


class D435iDepthCamera(_RealSenseDriver, DepthCamera):
    """Depth frames from a D435i, or from a recording of one, through the SDK's filters.

    The chain, in the order Intel recommends: decimation (`cfg.decimation`, when above 1),
    threshold (`cfg.range_min_m` .. `cfg.range_max_m`: pixels outside become 0), spatial and
    temporal (when enabled). Frames are filtered on the SDK's thread as they arrive (the
    temporal filter needs every frame, in order, whatever rate the runtime reads at) and kept
    as the newest `DepthFrame`, with the filtered frame's own intrinsics (decimation scales them)
    and the depth scale of the device's depth sensor. `read()` hands each frame over once.

    Decimation by 3, 4 or 8 gives an image the SDK pads with empty columns (0, no return) to a
    width that is a multiple of 4; by 2 it halves 424x240 exactly. The SDK scales the principal
    point as cx / n, a quarter pixel from the decimated blocks' centres at n = 2: a few mm at
    3 m, kept as is (it is the SDK's own intrinsics, which `rs.pointcloud` uses too).

    Counters: `frames_received`; `frames_unread` (replaced by a newer frame before `read()` took
    them: normal when the runtime reads slower than the camera streams); `frames_lost` (gaps in
    the SDK's frame numbers: lost on USB or in the SDK's queues; a warning fault on the next
    `read()`, once per run of reads that find new losses, not at every one); `dropped_frames`,
    their sum.
    """

    def __init__(
        self,
        cfg: config.DepthCamera,
        name: str = "depth_camera",
        clock: Clock = time.monotonic,
        bag_path: str | None = None,
        device: Any = None,
    ):
        """`cfg`: the robot file's `sensors.depth_camera`. `clock`: the runtime's clock (s),
        stamps frames at arrival. `bag_path`: play this recording once, in real time, instead of
        a live camera (`.bag`, or `.db3`, the ROS 2 files recent librealsense releases record);
        `cfg.serial` and `cfg.stream` are then ignored. `device`: use this pyrealsense2 device (a
        `software_device` in tests) instead of the connected ones."""
        super().__init__(name, clock)
        self.cfg = cfg
        self.bag_path = bag_path
        self._device = device
        self.body_from_camera = body_from_optical(cfg.position_m, cfg.pitch_down_rad)
        self._sensor: Any = None  # live: the depth sensor and its profile
        self._profile: Any = None
        self._pipeline: Any = None  # recording: the playback pipeline and its config
        self._pipeline_cfg: Any = None
        self._playback: Any = None
        self._stopping = False
        self._filters: list[Any] = []
        self._depth_scale_m: float | None = None
        self._newest: DepthFrame | None = None
        self._last_number: int | None = None
        self._lost_reported = 0  # frames_lost when the last fault was recorded
        self._lost_read = 0  # frames_lost at the last read
        self.edges = Edges()
        self.frames_received = 0
        self.frames_unread = 0
        self.frames_lost = 0

    @property
    def dropped_frames(self) -> int:
        """Frames that never reached `read()` (unread plus lost)."""
        return self.frames_unread + self.frames_lost

    def read(self) -> DepthFrame | None:
        """The newest frame not returned yet, or None; never waits for one."""
        self._flush()
        if not self.active:
            self._not_active()
            return None
        with self._lock:
            frame, self._newest = self._newest, None
            lost = self.frames_lost
        losing = lost > self._lost_read  # new losses since the last read
        self._lost_read = lost
        if self.edges.update(self.name, "frames_lost", losing) and losing:
            self.fault(  # every loss since the last fault (the unreported rest of that run too)
                self._clock(),
                "frames_lost",
                f"{lost - self._lost_reported} depth frames lost ({lost} since activation)",
                FaultSeverity.WARNING,
            )
            self._lost_reported = lost
        return frame

    # --- lifecycle -------------------------------------------------------------------------

    def _on_configure(self) -> bool:
        if not self._load_sdk():
            return False
        ok = self._open_recording() if self.bag_path is not None else self._open_live()
        if not ok:
            return False
        self._filters = self._filter_chain()
        return True

    def _open_live(self) -> bool:
        rs = self._rs
        device = self._find_device(
            self._device, "D435I", self.cfg.serial, "sensors.depth_camera.serial"
        )
        if device is None:
            return False
        width, height, fps = self.cfg.stream
        modes = _profiles(device, rs.stream.depth)
        for sensor, profile in _profiles(device, rs.stream.depth, rs.format.z16):
            v = profile.as_video_stream_profile()
            if (v.width(), v.height(), profile.fps()) == (width, height, fps):
                self._sensor, self._profile = sensor, profile
                self._depth_scale_m = _depth_scale(rs, sensor)
                return True
        offered = sorted({_describe(p) for _, p in modes}) or ["no depth stream"]
        self.fault(
            self._clock(),
            "no_stream",
            f"the D435i has no depth mode z16 {width}x{height} @ {fps} fps "
            f"(sensors.depth_camera.stream); it offers: {', '.join(offered)}",
        )
        return False

    def _open_recording(self) -> bool:
        rs = self._rs
        path = Path(self.bag_path)  # type: ignore[arg-type]
        if not path.is_file():
            self.fault(self._clock(), "no_file", f"no such recording: {path}")
            return False
        pipeline, request = rs.pipeline(), rs.config()
        request.enable_device_from_file(str(path), repeat_playback=False)
        # Resolved with no stream requested, the profile lists every stream in the file.
        recorded = request.resolve(rs.pipeline_wrapper(pipeline))
        streams = list(recorded.get_streams())
        if not any(
            p.stream_type() == rs.stream.depth and p.format() == rs.format.z16 for p in streams
        ):
            held = ", ".join(_describe(p) for p in streams) or "no streams"
            self.fault(
                self._clock(),
                "recording_streams",
                f"{path} has no z16 depth stream to play back; it holds: {held}",
            )
            return False
        request.enable_stream(rs.stream.depth, rs.format.z16, 0)  # only depth is decoded
        for sensor, _ in _profiles(recorded.get_device(), rs.stream.depth):
            self._depth_scale_m = _depth_scale(rs, sensor)
        self._pipeline, self._pipeline_cfg = pipeline, request
        return True

    def _filter_chain(self) -> list[Any]:
        rs, cfg = self._rs, self.cfg
        chain = []
        if cfg.decimation > 1:
            chain.append(rs.decimation_filter(float(cfg.decimation)))
        chain.append(rs.threshold_filter(cfg.range_min_m, cfg.range_max_m))
        # Both on depth, not disparity: the disparity transform needs the stereo baseline,
        # which recordings and software devices may lack; Intel's defaults otherwise.
        if cfg.spatial_filter:
            chain.append(rs.spatial_filter())
        if cfg.temporal_filter:
            chain.append(rs.temporal_filter())
        return chain

    def _on_activate(self) -> bool:
        with self._lock:
            self._newest, self._last_number = None, None
        self._stopping = False
        if self._pipeline is not None:
            started = self._pipeline.start(self._pipeline_cfg, self._on_frame)
            # Kept: the callback lives only as long as this playback object does.
            self._playback = started.get_device().as_playback()
            self._playback.set_status_changed_callback(self._on_playback_status)
        else:
            self._sensor.open(self._profile)
            self._sensor.start(self._on_frame)
        return True

    def _on_deactivate(self) -> bool:
        self._stopping = True
        if self._pipeline is not None:
            self._pipeline.stop()
        else:
            self._sensor.stop()
            self._sensor.close()
        return True

    def _on_shutdown(self) -> bool:
        self._sensor = self._profile = self._pipeline = self._pipeline_cfg = None
        self._playback = None
        self._filters = []
        return True

    # --- SDK thread ------------------------------------------------------------------------

    def _on_frame(self, frame: Any) -> None:
        stamp = self._clock()
        try:
            if frame.is_frameset():  # the playback pipeline delivers framesets
                frame = frame.as_frameset().get_depth_frame()
                if not frame:
                    return
            number = int(frame.get_frame_number())
            for f in self._filters:
                frame = f.process(frame)
            depth = frame.as_depth_frame()
            k = depth.profile.as_video_stream_profile().get_intrinsics()
            scale = self._depth_scale_m or depth.get_units()
            out = DepthFrame(
                # a copy: the SDK reuses the frame's memory once the callback returns
                depth_m=np.asanyarray(depth.get_data()).astype(np.float32) * np.float32(scale),
                intrinsics=CameraIntrinsics(
                    int(k.width), int(k.height), float(k.fx), float(k.fy), k.ppx, k.ppy
                ),
                body_from_camera=self.body_from_camera.copy(),
                stamp_s=stamp,
            )
        except Exception as exc:  # never raise into the SDK's thread
            self._queue_fault("frame_error", f"{type(exc).__name__}: {exc}", FaultSeverity.ERROR)
            return
        with self._lock:
            self.frames_received += 1
            if self._last_number is not None and number > self._last_number + 1:
                self.frames_lost += number - self._last_number - 1
            self._last_number = number
            if self._newest is not None:
                self.frames_unread += 1
            self._newest = out

    def _on_playback_status(self, status: Any) -> None:
        if status == self._rs.playback_status.stopped and not self._stopping:
            self._queue_fault("recording_ended", f"{self.bag_path} played to its end")
