"""The RealSense drivers through the real SDK: synthetic z16 frames from a
`pyrealsense2.software_device` (a D435i-like depth sensor, a motion sensor, a T265-like pose
sensor) go through the drivers' filters and intrinsics; recordings are made with the SDK's
recorder and played back; the frame conversions and the T265 version check are pure."""

from __future__ import annotations

import ast
import math
import sys
import time
import types
from pathlib import Path

import numpy as np
import pytest

rs = pytest.importorskip("pyrealsense2")

from daisy_runtime.core.rotations import (  # noqa: E402
    euler_zyx,
    matrix_from_euler_zyx,
    matrix_to_quat,
)
from daisy_runtime.core.rotations import unit_quat_to_matrix as quat_to_matrix  # noqa: E402
from daisy_runtime.drivers import realsense  # noqa: E402
from daisy_runtime.drivers.interface import FaultSeverity, LifecycleState  # noqa: E402
from daisy_runtime.drivers.realsense import (  # noqa: E402
    ComplementaryFilter,
    D435iDepthCamera,
    D435iImu,
    T265Odometry,
    body_from_optical,
    body_from_t265,
    level_origin,
    parse_version,
    select_device,
    t265_body_pose,
    t265_covariance,
    t265_supported,
    t265_unsupported_message,
    tilt_from_gravity,
    tracker_confidence,
)
from daisy_runtime.perception.depth import camera_points  # noqa: E402

from .conftest import REPO  # noqa: E402

SERIAL = "012345678901"
W, H = 424, 240  # the config's default depth mode
FX = FY = 212.0
CX, CY = 211.5, 119.5
DEPTH_UNITS_M = 0.001
G = 9.80665


# --- fake devices --------------------------------------------------------------------------------


class FakeD435i:
    """A software_device that looks like a D435i: a depth sensor with one z16 mode (and
    optionally a motion sensor, or a colour stream instead of depth)."""

    def __init__(self, serial: str = SERIAL, imu: bool = False, colour_only: bool = False):
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.name, "Intel RealSense D435I")
        self.device.register_info(rs.camera_info.serial_number, serial)
        self._keep: list[np.ndarray] = []  # pixel buffers stay alive while the SDK holds them
        self.number = 0
        sensor_name = "RGB Camera" if colour_only else "Stereo Module"
        self.sensor = self.device.add_sensor(sensor_name)
        k = rs.intrinsics()
        k.width, k.height, k.fx, k.fy, k.ppx, k.ppy = W, H, FX, FY, CX, CY
        k.model, k.coeffs = rs.distortion.brown_conrady, [0.0] * 5
        vs = rs.video_stream()
        vs.type = rs.stream.color if colour_only else rs.stream.depth
        vs.index, vs.uid, vs.width, vs.height, vs.fps = 0, 1, W, H, 30
        vs.bpp, vs.fmt = (3, rs.format.rgb8) if colour_only else (2, rs.format.z16)
        vs.intrinsics = k
        self.profile = self.sensor.add_video_stream(vs, True).as_video_stream_profile()
        if not colour_only:
            self.sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNITS_M)
        if imu:
            self.motion = self.device.add_sensor("Motion Module")
            self.accel = self._motion(rs.stream.accel, 2, 250)
            self.gyro = self._motion(rs.stream.gyro, 3, 400)

    def _motion(self, stream, uid: int, fps: int):
        ms = rs.motion_stream()
        ms.type, ms.index, ms.uid, ms.fps, ms.fmt = stream, 0, uid, fps, rs.format.motion_xyz32f
        return self.motion.add_motion_stream(ms, True).as_motion_stream_profile()

    def send_depth(self, depth_m: np.ndarray, number: int | None = None) -> None:
        """Inject one z16 frame of `depth_m` (H, W) metres (0: no return)."""
        self.number = self.number + 1 if number is None else number
        z16 = np.round(np.nan_to_num(depth_m) / DEPTH_UNITS_M)
        pixels = np.where((z16 > 0) & (z16 < 65535), z16, 0).astype(np.uint16)
        self._keep = [*self._keep[-7:], pixels]
        f = rs.software_video_frame()
        f.pixels, f.bpp, f.stride = pixels, 2, W * 2
        f.timestamp, f.domain = self.number * 1000.0 / 30, rs.timestamp_domain.hardware_clock
        f.frame_number, f.profile, f.depth_units = self.number, self.profile, DEPTH_UNITS_M
        self.sensor.on_video_frame(f)

    def send_colour(self) -> None:
        self.number += 1
        pixels = np.zeros((H, W, 3), np.uint8)
        self._keep = [*self._keep[-7:], pixels]
        f = rs.software_video_frame()
        f.pixels, f.bpp, f.stride = pixels, 3, W * 3
        f.timestamp, f.domain = self.number * 1000.0 / 30, rs.timestamp_domain.hardware_clock
        f.frame_number, f.profile = self.number, self.profile
        self.sensor.on_video_frame(f)

    def send_motion(self, profile, xyz, t_ms: float, number: int) -> None:
        f = rs.software_motion_frame()
        v = rs.vector()
        v.x, v.y, v.z = (float(c) for c in xyz)
        f.data, f.timestamp, f.domain = v, t_ms, rs.timestamp_domain.hardware_clock
        f.frame_number, f.profile = number, profile
        self.motion.on_motion_frame(f)


class FakeT265:
    """A software_device that looks like a T265: one 6-DoF pose stream at 200 Hz."""

    def __init__(self, serial: str = "905312110999"):
        self.device = rs.software_device()
        self.device.register_info(rs.camera_info.name, "Intel RealSense T265")
        self.device.register_info(rs.camera_info.serial_number, serial)
        self.sensor = self.device.add_sensor("Tracking Module")
        ps = rs.pose_stream()
        ps.type, ps.index, ps.uid, ps.fps, ps.fmt = rs.stream.pose, 0, 7, 200, rs.format.six_dof
        self.profile = self.sensor.add_pose_stream(ps, True).as_pose_stream_profile()
        self.number = 0

    def send_pose(self, translation, rotation_wxyz, confidence: int = 3) -> None:
        self.number += 1
        pose = rs.pose()
        t, q = rs.vector(), rs.quaternion()
        t.x, t.y, t.z = (float(c) for c in translation)
        q.w, q.x, q.y, q.z = (float(c) for c in rotation_wxyz)
        pose.translation, pose.rotation = t, q
        pose.tracker_confidence, pose.mapper_confidence = confidence, confidence
        f = rs.software_pose_frame()
        f.data, f.timestamp, f.domain = pose, self.number * 5.0, rs.timestamp_domain.hardware_clock
        f.frame_number, f.profile = self.number, self.profile
        self.sensor.on_pose_frame(f)


def wait_for(predicate, timeout_s: float = 2.0) -> bool:
    """Poll `predicate` until it holds (the SDK may deliver on its own thread)."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if predicate():
            return True
        time.sleep(0.002)
    return predicate()


def codes(driver) -> list[str]:
    return [f.code for f in driver.faults()]


# --- synthetic scenes ----------------------------------------------------------------------------


def rays() -> np.ndarray:
    """(H, W, 3) optical-frame rays with z = 1 through every pixel centre."""
    v, u = np.mgrid[0:H, 0:W].astype(float)
    return np.stack([(u - CX) / FX, (v - CY) / FY, np.ones_like(u)], axis=-1)


def floor_depth(body_from_cam: np.ndarray, floor_z_m: float) -> np.ndarray:
    """(H, W) depth (m along the optical axis) of the plane body z = floor_z_m; 0 where a ray
    never meets it (at and above the horizon)."""
    d = rays() @ body_from_cam[:3, :3].T  # ray directions in the body frame
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (floor_z_m - body_from_cam[2, 3]) / d[..., 2]
    return np.where((d[..., 2] < 0) & (t < 60.0), t, 0.0)


@pytest.fixture
def cam_cfg(robot):
    """The robot file's D435i, with the filters off unless a test turns them on."""
    return robot.sensors.depth_camera.model_copy(
        update={"decimation": 1, "spatial_filter": False, "temporal_filter": False}
    )


def started(camera) -> None:
    assert camera.configure(), camera.faults()
    assert camera.activate(), camera.faults()


# --- pure helpers --------------------------------------------------------------------------------


def test_optical_to_body_axes():
    level = body_from_optical((0.0, 0.0, 0.0), 0.0)
    np.testing.assert_allclose(level[:3, :3], [[0, 0, 1], [-1, 0, 0], [0, -1, 0]], atol=1e-12)
    t = body_from_optical((0.1, 0.0, 0.3), 0.2)
    assert np.allclose(t[:3, :3].T @ t[:3, :3], np.eye(3)) and np.isclose(
        np.linalg.det(t[:3, :3]), 1.0
    )
    # 1 m along the optical axis: ahead of the camera and below it, by the pitch
    p = t @ np.array([0.0, 0.0, 1.0, 1.0])
    np.testing.assert_allclose(p[:3], [0.1 + math.cos(0.2), 0.0, 0.3 - math.sin(0.2)])
    # the image's right edge is the robot's right (-y); its top leans forward
    np.testing.assert_allclose(t[:3, 0], [0, -1, 0], atol=1e-12)
    assert t[0, 1] < 0 and t[2, 1] < 0


def test_optical_to_body_matches_the_simulator(stairs):
    mujoco = pytest.importorskip("mujoco")
    from daisy_runtime.sim.model import CAMERA, build_model
    from daisy_runtime.sim.world import SimWorld

    model = build_model(stairs, "")
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA)
    sim = SimWorld.body_from_camera(types.SimpleNamespace(model=model, _cam=cam))
    c = stairs.robot.sensors.depth_camera
    np.testing.assert_allclose(body_from_optical(c.position_m, c.pitch_down_rad), sim, atol=1e-9)


def test_quaternion_helpers_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        q = q if q[0] >= 0 else -q
        np.testing.assert_allclose(matrix_to_quat(quat_to_matrix(q)), q, atol=1e-12)
        roll, pitch, yaw = rng.uniform(-1.4, 1.4, 3)
        r = matrix_from_euler_zyx(roll, pitch, yaw)
        np.testing.assert_allclose(euler_zyx(r), (roll, pitch, yaw), atol=1e-12)


@pytest.mark.parametrize(
    ("version", "supported"),
    [
        ("2.53.1", True),
        ("2.53.1.5154", True),
        ("2.50.0", True),
        ("2.54.1", False),
        ("2.54.2.5684", False),
        ("2.55.1", False),
        ("2.59.1.11053", False),
        ("3.0.0", False),
        ("2.100.0", False),  # numeric, not lexical
    ],
)
def test_t265_version_check(version, supported):
    assert t265_supported(version) is supported


def test_parse_version_rejects_garbage():
    assert parse_version("2.53.1.5154") == (2, 53, 1)
    with pytest.raises(ValueError):
        parse_version("unknown")


def test_t265_message_names_the_version_and_the_ways_out():
    msg = t265_unsupported_message("2.59.1")
    assert "pyrealsense2 2.59.1" in msg
    assert "pyrealsense2 2.53.1 on Python 3.10, or `sensors.odometry: legs` (leg odometry)" in msg


def test_t265_mount_flips_the_optical_axes():
    t = body_from_t265((0.1, 0.0, 0.25), 0.3)
    o = body_from_optical((0.1, 0.0, 0.25), 0.3)
    np.testing.assert_allclose(t[:3, 0], o[:3, 0])  # x right in both
    np.testing.assert_allclose(t[:3, 1], -o[:3, 1])  # y up, not down
    np.testing.assert_allclose(t[:3, 2], -o[:3, 2])  # z backward, not forward
    np.testing.assert_allclose(t[:3, 3], o[:3, 3])


def _rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _odometry(poses, mount):
    """Body poses in the odometry frame from T265 (translation, R) poses, as the driver does."""
    zup = [t265_body_pose(t, matrix_to_quat(r), mount) for t, r in poses]
    origin = level_origin(zup[0])
    return [origin @ p for p in zup]


def test_t265_poses_by_hand():
    """A T265 level at the body origin: its moves, in its own axes, as body moves."""
    mount = body_from_t265((0.0, 0.0, 0.0), 0.0)
    start = ((0, 0, 0), np.eye(3))
    cases = [
        (((0, 0, -1), np.eye(3)), (1, 0, 0)),  # T265 forward (-z): body forward (+x)
        (((-1, 0, 0), np.eye(3)), (0, 1, 0)),  # T265 left (-x): body left (+y)
        (((0, 1, 0), np.eye(3)), (0, 0, 1)),  # T265 up (+y): body up (+z)
    ]
    for pose, expected in cases:
        body = _odometry([start, pose], mount)[1]
        np.testing.assert_allclose(body[:3, 3], expected, atol=1e-12)
        np.testing.assert_allclose(body[:3, :3], np.eye(3), atol=1e-12)
    # turning left about the T265's up axis is a positive body yaw
    body = _odometry([start, ((0, 0, 0), _rot_y(0.5))], mount)[1]
    np.testing.assert_allclose(euler_zyx(body[:3, :3]), (0, 0, 0.5), atol=1e-12)


def test_t265_pitched_mount_with_lever_arm():
    """The T265 0.1 m ahead of the body origin, pitched down 0.3 rad, on a level body: the start
    is the origin and level; walking 1 m forward moves the camera along its level heading; a
    90 degree turn about the body origin swings the camera round."""
    pitch = 0.3
    mount = body_from_t265((0.1, 0.0, 0.25), pitch)
    tilt = _rot_x(-pitch)  # the T265's reported attitude: nose (-z) down, in its gravity frame
    start = ((0, 0, 0), tilt)
    forward = ((0, 0, -1.0), tilt)
    # the camera goes from 0.1 m ahead to 0.1 m left of the body origin: dx_O = -0.1, dy_O = 0.1
    turned = ((-0.1, 0.0, 0.1), _rot_y(math.pi / 2) @ tilt)
    out = _odometry([start, forward, turned], mount)
    np.testing.assert_allclose(out[0], np.eye(4), atol=1e-12)
    np.testing.assert_allclose(out[1][:3, 3], (1, 0, 0), atol=1e-12)
    np.testing.assert_allclose(out[1][:3, :3], np.eye(3), atol=1e-12)
    np.testing.assert_allclose(out[2][:3, 3], (0, 0, 0), atol=1e-12)
    np.testing.assert_allclose(euler_zyx(out[2][:3, :3]), (0, 0, math.pi / 2), atol=1e-12)


def test_t265_odometry_frame_ignores_where_the_t265_started():
    """The same motion seen from a T265 reference frame that is shifted and turned about the
    vertical (it started elsewhere) gives the same body poses; a body that starts rolled
    keeps its roll (the frame is levelled, not the body)."""
    rng = np.random.default_rng(7)
    mount = body_from_t265((0.1, 0.0, 0.25), 0.2)
    poses = [(rng.normal(size=3), quat_to_matrix(rng.normal(size=4))) for _ in range(5)]
    # start roughly upright (a robot on its feet), any heading
    poses[0] = (poses[0][0], _rot_y(1.0) @ _rot_x(-0.25) @ matrix_from_euler_zyx(0, 0, 0.1))
    yaw, shift = _rot_y(rng.uniform(-3, 3)), rng.normal(size=3)
    moved = [(yaw @ t + shift, yaw @ r) for t, r in poses]
    a, b = _odometry(poses, mount), _odometry(moved, mount)
    for pa, pb in zip(a, b, strict=True):
        np.testing.assert_allclose(pa, pb, atol=1e-9)
    np.testing.assert_allclose(a[0][:3, 3], 0, atol=1e-12)
    roll, pitch, yaw0 = euler_zyx(a[0][:3, :3])
    assert abs(yaw0) < 1e-12 and abs(roll) > 0.05  # the start's tilt stays


def test_confidence_and_covariance():
    assert [tracker_confidence(c) for c in range(4)] == [0.0, 1 / 3, 2 / 3, 1.0]
    assert tracker_confidence(7) == 1.0
    variances = [t265_covariance(c, 0.0)[0, 0] for c in range(4)]
    assert variances == sorted(variances, reverse=True)  # less confident, more uncertain
    assert t265_covariance(3, 10.0)[0, 0] > t265_covariance(3, 0.0)[0, 0]  # drift grows


def test_select_device():
    d435i = ("Intel RealSense D435I", "111")
    t265 = ("Intel RealSense T265", "222")
    key = "sensors.depth_camera.serial"
    assert select_device([t265, d435i], "D435I", None, key) == (1, "")
    assert select_device([t265, d435i], "D435I", "111", key) == (1, "")
    index, why = select_device([d435i, ("Intel RealSense D435I", "333")], "D435I", None, key)
    assert index is None and "111" in why and "333" in why and key in why
    index, why = select_device([t265], "D435I", None, key)
    assert index is None and "222" in why
    index, why = select_device([d435i], "D435I", "999", key)
    assert index is None and "999" in why and "111" in why
    index, why = select_device([t265], "D435I", "222", key)
    assert index is None and "T265" in why
    index, why = select_device([], "D435I", None, key)
    assert index is None and "no RealSense" in why


def test_complementary_filter():
    # at rest, rolled 0.3 rad: the first sample sets the tilt, yaw 0
    f_body = quat_to_matrix(matrix_to_quat(matrix_from_euler_zyx(0.3, 0, 0))).T @ [0, 0, G]
    np.testing.assert_allclose(tilt_from_gravity(f_body), (0.3, 0.0), atol=1e-12)
    cf = ComplementaryFilter(tau_s=0.5)
    q = cf.update(np.zeros(3), f_body, 0.0)
    np.testing.assert_allclose(euler_zyx(quat_to_matrix(q)), (0.3, 0, 0), atol=1e-9)
    # a constant yaw rate is integrated; roll and pitch stay where gravity says
    for _ in range(400):
        q = cf.update(np.array([0.0, 0.0, 0.5]) @ matrix_from_euler_zyx(0.3, 0, 0), f_body, 0.0025)
    roll, pitch, yaw = euler_zyx(quat_to_matrix(q))
    assert abs(yaw - 0.5) < 1e-3 and abs(roll - 0.3) < 1e-3 and abs(pitch) < 1e-3
    # a gyro bias in roll is held off by gravity (bounded error), not integrated away
    cf = ComplementaryFilter(tau_s=0.5)
    level = np.array([0.0, 0.0, G])
    for _ in range(4000):
        q = cf.update(np.array([0.02, 0.0, 0.0]), level, 0.0025)
    assert abs(euler_zyx(quat_to_matrix(q))[0]) < 0.02  # 0.02 rad/s x 0.5 s = 0.01 rad


def test_vendor_sdk_imported_only_inside_functions():
    """Importing the drivers without pyrealsense2 must work: no module-level import of it."""
    tree = ast.parse((REPO / "drivers" / "realsense.py").read_text())
    for node in tree.body:
        names = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [node.module or ""]
        assert not any(n.split(".")[0] == "pyrealsense2" for n in names)


def test_missing_sdk_is_one_clear_fault(monkeypatch, robot, cam_cfg):
    monkeypatch.setitem(sys.modules, "pyrealsense2", None)  # import pyrealsense2 -> ImportError
    for driver in (
        D435iDepthCamera(cam_cfg),
        D435iImu(cam_cfg),
        T265Odometry(robot.sensors.tracking_camera),
    ):
        assert not driver.configure()
        faults = driver.faults()
        assert [f.code for f in faults] == ["sdk_missing"]
        assert "pyrealsense2" in faults[0].message
        assert "pip install 'daisy-runtime[realsense]'" in faults[0].message
        assert driver.state is LifecycleState.UNCONFIGURED


# --- the depth camera through the SDK ------------------------------------------------------------


def test_flat_wall_through_the_sdk(cam_cfg):
    """A wall 1 m ahead, square to the camera: every pixel 1 m, intrinsics as the device's."""
    fake = FakeD435i()
    camera = D435iDepthCamera(cam_cfg, device=fake.device, clock=lambda: 12.5)
    started(camera)
    assert camera.read() is None  # nothing yet, and it does not wait
    fake.send_depth(np.full((H, W), 1.0))
    assert wait_for(lambda: camera.frames_received == 1)
    frame = camera.read()
    assert frame.depth_m.dtype == np.float32 and frame.depth_m.shape == (H, W)
    np.testing.assert_allclose(frame.depth_m, 1.0, atol=1e-6)
    k = frame.intrinsics
    assert (k.width, k.height, k.fx, k.fy, k.cx, k.cy) == (W, H, FX, FY, CX, CY)
    pts = camera_points(frame)
    assert len(pts) == W * H
    np.testing.assert_allclose(pts[:, 2], 1.0, atol=1e-6)
    np.testing.assert_allclose(pts[:, 0].max(), (W - 1 - CX) / FX, atol=1e-6)
    assert frame.stamp_s == 12.5  # the runtime's clock at arrival
    np.testing.assert_array_equal(
        frame.body_from_camera, body_from_optical(cam_cfg.position_m, cam_cfg.pitch_down_rad)
    )
    assert camera.read() is None  # handed over once
    assert camera.deactivate() and camera.shutdown()
    assert camera.state is LifecycleState.FINALIZED


def test_threshold_removes_what_is_out_of_range(cam_cfg):
    """Columns at 0.2 m, 1 m and 5 m; the range is 0.3 .. 3 m."""
    fake = FakeD435i()
    camera = D435iDepthCamera(cam_cfg, device=fake.device)
    started(camera)
    depth = np.full((H, W), 1.0)
    depth[:, :100], depth[:, -100:] = 0.2, 5.0
    fake.send_depth(depth)
    assert wait_for(lambda: camera.frames_received == 1)
    out = camera.read().depth_m
    assert np.all(out[:, :100] == 0) and np.all(out[:, -100:] == 0)
    np.testing.assert_allclose(out[:, 100:-100], 1.0, atol=1e-6)
    camera.shutdown()


@pytest.mark.parametrize("decimation", [2, 3, 4])
def test_decimation_divides_the_image_and_its_intrinsics(cam_cfg, decimation):
    """Decimation 2 halves the image; for other factors the SDK pads the decimated image up to
    a width that is a multiple of 4 with empty (0, no return) columns."""
    fake = FakeD435i()
    camera = D435iDepthCamera(
        cam_cfg.model_copy(update={"decimation": decimation}), device=fake.device
    )
    started(camera)
    fake.send_depth(np.full((H, W), 2.0))
    assert wait_for(lambda: camera.frames_received == 1)
    frame = camera.read()
    h, w = H // decimation, W // decimation
    if decimation == 2:
        assert frame.depth_m.shape == (H // 2, W // 2)
    assert frame.depth_m.shape == (h, -(-w // 4) * 4)
    k = frame.intrinsics
    assert (k.height, k.width) == frame.depth_m.shape
    assert k.fx == pytest.approx(FX / decimation) and k.fy == pytest.approx(FY / decimation)
    assert k.cx == pytest.approx(CX / decimation) and k.cy == pytest.approx(CY / decimation)
    np.testing.assert_allclose(frame.depth_m[:, :w], 2.0, atol=1e-6)
    assert np.all(frame.depth_m[:, w:] == 0)
    camera.shutdown()


@pytest.mark.parametrize(
    ("filters", "median_m", "max_m"),
    [
        ({"decimation": 1, "spatial_filter": False, "temporal_filter": False}, 0.0005, 0.001),
        ({}, 0.008, 0.02),  # the robot file's chain: decimation 2, spatial, temporal
    ],
)
def test_floor_seen_by_the_pitched_camera(robot, filters, median_m, max_m):
    """The robot file's mount (0.3 m up, pitched down 0.2 rad) over a floor 0.3 m below the
    body origin: every point lands on the floor, nothing beyond 3 m survives.

    Undecimated, only the z16 millimetre steps remain. Decimated, two errors add up to a few
    millimetres at 1-3 m: a 2x2 block's median is not the depth of its centre ray on a slanted
    floor, and the SDK scales the principal point as cx / 2, where the block centres put it at
    (cx + 0.5) / 2 - 0.5 (0.25 px off, 2.4 mrad at this resolution)."""
    cfg = robot.sensors.depth_camera.model_copy(update=filters)
    body_from_cam = body_from_optical(cfg.position_m, cfg.pitch_down_rad)
    floor_z = -0.3
    truth = floor_depth(body_from_cam, floor_z)
    far = truth > cfg.range_max_m
    assert far.mean() > 0.1 and (truth == 0).mean() > 0.1  # the scene exercises the threshold
    fake = FakeD435i()
    camera = D435iDepthCamera(cfg, device=fake.device)
    started(camera)
    for _ in range(3):  # the temporal filter sees a steady scene
        fake.send_depth(truth)
    assert wait_for(lambda: camera.frames_received == 3)
    frame = camera.read()
    assert frame.depth_m.shape == (H // cfg.decimation, W // cfg.decimation)
    valid = frame.depth_m > 0
    d = frame.depth_m[valid]
    assert d.min() >= cfg.range_min_m - 1e-6 and d.max() <= cfg.range_max_m + 1e-6
    # about as many valid pixels as the truth has in range (edges of the band may differ)
    in_range = (truth >= cfg.range_min_m) & (truth <= cfg.range_max_m)
    assert valid.mean() == pytest.approx(in_range.mean(), abs=0.02)
    if cfg.decimation == 1:
        np.testing.assert_array_equal(valid, in_range)
    pts = camera_points(frame)
    body = pts @ frame.body_from_camera[:3, :3].T + frame.body_from_camera[:3, 3]
    error = np.abs(body[:, 2] - floor_z)
    assert np.median(error) < median_m and error.max() < max_m
    assert abs(np.median(body[:, 1])) < 0.01  # centred
    # the near edge of the view: where the lowest ray meets the floor, 0.6 m below the camera
    assert body[:, 0].min() == pytest.approx(
        0.1 + 0.6 / math.tan(0.2 + math.atan((H - 1 - CY) / FY)), abs=0.02
    )
    camera.shutdown()


def test_read_returns_the_newest_and_counts_drops(cam_cfg):
    fake = FakeD435i()
    camera = D435iDepthCamera(cam_cfg, device=fake.device)
    started(camera)
    for depth in (1.0, 1.5, 2.0):
        fake.send_depth(np.full((H, W), depth))
    assert wait_for(lambda: camera.frames_received == 3)
    np.testing.assert_allclose(camera.read().depth_m, 2.0, atol=1e-6)
    assert camera.read() is None
    assert (camera.frames_unread, camera.frames_lost, camera.dropped_frames) == (2, 0, 2)
    assert codes(camera) == []
    fake.send_depth(np.full((H, W), 2.5), number=fake.number + 3)  # two frames never came
    assert wait_for(lambda: camera.frames_received == 4)
    np.testing.assert_allclose(camera.read().depth_m, 2.5, atol=1e-6)
    assert (camera.frames_lost, camera.dropped_frames) == (2, 4)
    faults = camera.faults()
    assert [f.code for f in faults] == ["frames_lost"]
    assert faults[0].severity is FaultSeverity.WARNING
    camera.shutdown()


def test_read_when_not_active_is_a_fault_not_an_exception(cam_cfg):
    camera = D435iDepthCamera(cam_cfg, device=FakeD435i().device)
    assert camera.read() is None
    assert codes(camera) == ["not_active"]


def test_serial_that_is_not_there(cam_cfg):
    fake = FakeD435i()
    camera = D435iDepthCamera(cam_cfg.model_copy(update={"serial": "999"}), device=fake.device)
    assert not camera.configure()
    faults = camera.faults()
    assert [f.code for f in faults] == ["no_device"]
    assert "999" in faults[0].message and SERIAL in faults[0].message
    ok = D435iDepthCamera(cam_cfg.model_copy(update={"serial": SERIAL}), device=fake.device)
    assert ok.configure(), ok.faults()


def test_depth_mode_the_camera_does_not_offer(cam_cfg):
    camera = D435iDepthCamera(
        cam_cfg.model_copy(update={"stream": (640, 480, 30)}), device=FakeD435i().device
    )
    assert not camera.configure()
    faults = camera.faults()
    assert [f.code for f in faults] == ["no_stream"]
    assert "640x480 @ 30" in faults[0].message and "depth z16 424x240 @ 30 fps" in faults[0].message


# --- recordings ----------------------------------------------------------------------------------


def record(fake: FakeD435i, tmp_path: Path, send) -> Path:
    """Record what `send` injects into `fake` with the SDK's recorder. Recent librealsense
    releases (2.59 here) write ROS 2 `.db3` files and refuse a `.bag` name; older ones `.bag`."""
    path = tmp_path / "depth.bag"
    try:
        recorder = rs.recorder(str(path), fake.device)
    except RuntimeError as exc:
        if ".db3" not in str(exc):
            raise
        path = path.with_suffix(".db3")
        recorder = rs.recorder(str(path), fake.device)
    sensor = recorder.query_sensors()[0]
    sensor.open(sensor.get_stream_profiles()[0])
    sensor.start(lambda frame: None)
    send()
    sensor.stop()
    sensor.close()
    del sensor, recorder  # the file is finished when the recorder goes
    return path


def test_recording_plays_back_through_the_driver(cam_cfg, tmp_path):
    fake = FakeD435i()
    depths = (1.0, 1.2, 1.4, 1.6)

    def send():
        for depth in depths:
            fake.send_depth(np.full((H, W), depth))
            time.sleep(1 / 30)  # playback is in real time: frames keep their spacing

    path = record(fake, tmp_path, send)
    camera = D435iDepthCamera(cam_cfg, bag_path=str(path))
    started(camera)
    seen = []

    def collect():
        frame = camera.read()
        if frame is not None:
            seen.append(frame)
        return "recording_ended" in [f.code for f in camera.fault_history()]

    assert wait_for(collect, timeout_s=5.0)
    collect()
    assert seen, camera.fault_history()
    assert camera.frames_received == len(depths)
    np.testing.assert_allclose(seen[-1].depth_m, depths[-1], atol=1e-6)
    k = seen[-1].intrinsics
    assert (k.width, k.height, k.fx, k.cx) == (W, H, FX, CX)
    ended = [f for f in camera.faults() if f.code == "recording_ended"]
    assert len(ended) == 1 and ended[0].severity is FaultSeverity.WARNING
    assert str(path) in ended[0].message
    assert camera.deactivate() and camera.shutdown()


def test_recording_without_depth_is_a_clear_fault(cam_cfg, tmp_path):
    fake = FakeD435i(colour_only=True)
    path = record(fake, tmp_path, lambda: [fake.send_colour() for _ in range(2)])
    camera = D435iDepthCamera(cam_cfg, bag_path=str(path))
    assert not camera.configure()
    faults = camera.faults()
    assert [f.code for f in faults] == ["recording_streams"]
    assert str(path) in faults[0].message and "color rgb8 424x240 @ 30 fps" in faults[0].message


def test_missing_recording(cam_cfg, tmp_path):
    camera = D435iDepthCamera(cam_cfg, bag_path=str(tmp_path / "nothing.bag"))
    assert not camera.configure()
    assert codes(camera) == ["no_file"]


# --- the D435i's IMU -----------------------------------------------------------------------------


def test_d435i_imu_in_the_body_frame(cam_cfg):
    """The camera pitched down 0.2 rad on a level body, turning left at 0.5 rad/s for 1 s: the
    body is level, its specific force is +g up, its yaw rate 0.5 rad/s about body z."""
    fake = FakeD435i(imu=True)
    imu = D435iImu(cam_cfg, device=fake.device, clock=lambda: 3.0)
    assert imu.configure(), imu.faults()
    assert imu.activate(), imu.faults()
    assert imu.read() is None and codes(imu) == ["no_sample"]
    optical_from_body = body_from_optical(cam_cfg.position_m, cam_cfg.pitch_down_rad)[:3, :3].T
    accel = optical_from_body @ [0.0, 0.0, G]
    assert accel[1] < -9  # the SDK's convention: a level D435i reads about -g along y
    gyro = optical_from_body @ [0.0, 0.0, 0.5]
    for i in range(401):  # 400 Hz for 1 s, accelerometer at 200 Hz
        t_ms = i * 2.5
        if i % 2 == 0:
            fake.send_motion(fake.accel, accel, t_ms, i // 2 + 1)
        fake.send_motion(fake.gyro, gyro, t_ms, i + 1)

    def turned() -> bool:  # every gyro sample integrated (the SDK may deliver on its thread)
        s = imu.read()
        return s is not None and abs(euler_zyx(quat_to_matrix(s.orientation_wxyz))[2] - 0.5) < 1e-3

    assert wait_for(turned)
    sample = imu.read()
    np.testing.assert_allclose(sample.linear_acceleration_mps2, [0, 0, G], atol=1e-5)
    np.testing.assert_allclose(sample.angular_velocity_rad_s, [0, 0, 0.5], atol=1e-6)
    roll, pitch, yaw = euler_zyx(quat_to_matrix(sample.orientation_wxyz))
    assert abs(roll) < 1e-5 and abs(pitch) < 1e-5 and yaw == pytest.approx(0.5, abs=1e-3)
    assert sample.stamp_s == 3.0
    assert imu.shutdown()


# --- the T265 ------------------------------------------------------------------------------------


def test_t265_refused_on_this_sdk(robot):
    """pyrealsense2 here is newer than 2.53.1: one fault, naming the version and the way out."""
    version = realsense.installed_sdk_version()
    assert version is not None and not t265_supported(version)
    odometry = T265Odometry(robot.sensors.tracking_camera, device=FakeT265().device)
    assert not odometry.configure()
    faults = odometry.faults()
    assert len(faults) == 1 and faults[0].code == "t265_unsupported"
    assert version in faults[0].message
    assert "pyrealsense2 2.53.1 on Python 3.10, or `sensors.odometry: legs` (leg odometry)" in (
        faults[0].message
    )
    assert odometry.state is LifecycleState.UNCONFIGURED


def test_t265_pose_callback_path(monkeypatch, robot):
    """The streaming path, on a software pose sensor, as it would run on pyrealsense2 2.53.1
    (the version check is the only thing patched)."""
    monkeypatch.setattr(realsense, "installed_sdk_version", lambda: "2.53.1")
    cfg = robot.sensors.tracking_camera.model_copy(update={"pitch_down_rad": 0.3})
    fake = FakeT265()
    odometry = T265Odometry(cfg, device=fake.device, clock=lambda: 7.0)
    assert odometry.configure(), odometry.faults()
    assert odometry.activate(), odometry.faults()
    assert odometry.read() is None and codes(odometry) == ["no_pose"]
    tilt = matrix_to_quat(_rot_x(-0.3))
    fake.send_pose((0, 0, 0), (1, 0, 0, 0), confidence=0)  # not tracking: no origin yet
    assert odometry.read() is None
    fake.send_pose((0, 0, 0), tilt, confidence=3)
    fake.send_pose((0, 0, -1.0), tilt, confidence=2)
    assert wait_for(lambda: odometry.read() is not None and odometry.read().confidence < 1)
    sample = odometry.read()
    np.testing.assert_allclose(sample.position_m, (1, 0, 0), atol=1e-6)
    np.testing.assert_allclose(sample.orientation_wxyz, (1, 0, 0, 0), atol=1e-6)
    assert sample.confidence == pytest.approx(2 / 3) and sample.stamp_s == 7.0
    assert sample.covariance.shape == (6, 6)
    assert sample.covariance[0, 0] == pytest.approx(t265_covariance(2, 1.0)[0, 0])
    assert odometry.shutdown()


def test_deactivate_stops_the_stream_and_activate_restarts_it(cam_cfg):
    fake = FakeD435i()
    camera = D435iDepthCamera(cam_cfg, device=fake.device)
    started(camera)
    fake.send_depth(np.full((H, W), 1.0))
    assert wait_for(lambda: camera.frames_received == 1)
    assert camera.deactivate()
    fake.send_depth(np.full((H, W), 1.5))  # the sensor is stopped: nothing arrives
    time.sleep(0.05)
    assert camera.frames_received == 1 and camera.read() is None
    assert codes(camera) == ["not_active"]
    assert camera.activate(), camera.faults()
    assert camera.read() is None  # a frame from before deactivation is not handed over
    fake.send_depth(np.full((H, W), 2.0))
    assert wait_for(lambda: camera.frames_received == 2)
    np.testing.assert_allclose(camera.read().depth_m, 2.0, atol=1e-6)
    assert camera.shutdown() and camera.state is LifecycleState.FINALIZED
