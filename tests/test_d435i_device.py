"""The simulated D435i (`sim/d435i_device.py`): the real RealSense driver, through the real SDK,
receives the MuJoCo world's ray-cast depth from a `software_device` fed on the wall clock."""

from __future__ import annotations

import time

import numpy as np
import pytest

rs = pytest.importorskip("pyrealsense2")
pytest.importorskip("mujoco")

from daisy_runtime.drivers.realsense import D435iDepthCamera  # noqa: E402
from daisy_runtime.sim.d435i_device import (  # noqa: E402
    DEPTH_UNITS_M,
    FAKE_SERIAL,
    SimD435i,
    nearest_indices,
    pinhole,
    to_z16,
)
from daisy_runtime.sim.launch import make_sim  # noqa: E402


@pytest.fixture(scope="module")
def world(flat):
    return make_sim(flat, seed=0).world


def test_z16_conversion_and_nearest_indices():
    z = to_z16(np.array([0.0, -1.0, np.nan, np.inf, 1.2344, 1.2346, 65.535, 70.0]))
    np.testing.assert_array_equal(z, [0, 0, 0, 0, 1234, 1235, 65535, 0])
    # the same pinhole at 5x the resolution: each source pixel covers 5 destination pixels
    idx = nearest_indices(50, 50.0, 24.5, 10, 10.0, 4.5)
    np.testing.assert_array_equal(idx, np.repeat(np.arange(10), 5))
    # twice the fov at the same focal length: the destination's edges see past the source
    idx = nearest_indices(20, 10.0, 9.5, 10, 10.0, 4.5)
    np.testing.assert_array_equal(idx, [-1] * 5 + list(range(10)) + [-1] * 5)


def test_device_looks_like_the_robot_files_d435i(world, flat):
    cfg = flat.robot.sensors.depth_camera
    sim = SimD435i(world, cfg)
    dev = sim.device
    assert dev.get_info(rs.camera_info.name) == "Intel RealSense D435I"
    assert dev.get_info(rs.camera_info.serial_number) == (cfg.serial or FAKE_SERIAL)
    (sensor,) = dev.query_sensors()
    assert sensor.get_option(rs.option.depth_units) == pytest.approx(DEPTH_UNITS_M)
    (profile,) = sensor.get_stream_profiles()
    v = profile.as_video_stream_profile()
    w, h, fps = cfg.stream
    assert (v.width(), v.height(), profile.fps(), profile.format()) == (w, h, fps, rs.format.z16)
    k = v.get_intrinsics()
    ref = pinhole(w, h, cfg.fov_deg)
    assert (k.fx, k.fy, k.ppx, k.ppy) == pytest.approx((ref.fx, ref.fy, (w - 1) / 2, (h - 1) / 2))
    assert k.model == rs.distortion.brown_conrady and list(k.coeffs) == [0.0] * 5
    # a wall: the whole ray-cast image at 1.5 m is the whole stream image at 1500 mm
    img = world.depth_frame()[0]
    z16 = sim.resample(np.full(img.shape, 1.5, np.float32))
    assert z16.shape == (h, w) and z16.dtype == np.uint16 and np.all(z16 == 1500)


@pytest.mark.wallclock
def test_the_driver_receives_the_worlds_depth(world, flat):
    """Ray-cast frames, fed at the world's depth rate, reach `D435iDepthCamera.read()` through
    the SDK's filter chain of the robot file (decimation 2, threshold, spatial, temporal)."""
    cfg = flat.robot.sensors.depth_camera
    assert cfg.decimation == 2
    sim = SimD435i(world, cfg)
    camera = D435iDepthCamera(cfg, device=sim.device)
    assert camera.configure(), camera.faults()
    assert camera.activate(), camera.faults()
    sim.start()
    frame, t = None, world.time_s
    try:
        end = time.monotonic() + 5.0
        while time.monotonic() < end:
            t += 0.02
            world.step_to(t)  # the world follows the wall clock, roughly
            time.sleep(0.02)
            got = camera.read()
            if got is not None and sim.frames_sent >= 3:  # the temporal filter has settled
                frame = got
                break
    finally:
        sim.close()
        camera.shutdown()
    assert sim.failure is None
    assert frame is not None, (sim.frames_sent, camera.frames_received, camera.faults())
    assert camera.frames_lost == 0

    w, h, _ = cfg.stream
    k = frame.intrinsics
    full = pinhole(w, h, cfg.fov_deg)
    assert frame.depth_m.shape == (h // 2, w // 2) == (k.height, k.width)
    assert (k.fx, k.fy) == pytest.approx((full.fx / 2, full.fy / 2))
    assert (k.cx, k.cy) == pytest.approx((full.cx / 2, full.cy / 2))  # the SDK's scaling

    ray_cast = world.depth_frame()[0]  # the robot sits still: the scene of every frame
    truth = ray_cast[ray_cast > 0]
    got = frame.depth_m[frame.depth_m > 0]
    assert cfg.range_min_m <= np.median(truth) <= cfg.range_max_m
    assert np.median(got) == pytest.approx(np.median(truth), rel=0.05)
    assert got.min() >= cfg.range_min_m - 1e-3 and got.max() <= cfg.range_max_m + 1e-3
    # the same part of the image has returns (the ground, below the horizon)
    assert (frame.depth_m > 0).mean() == pytest.approx((ray_cast > 0).mean(), abs=0.05)
    ms = 1e3 * sim.send_s / sim.frames_sent
    print(f"{sim.frames_sent} frames injected, {ms:.2f} ms each (resample, inject, filters)")
