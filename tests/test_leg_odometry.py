"""Leg kinematic odometry: exact on rigid feet, and close to MuJoCo's ground truth walking."""

from __future__ import annotations

import numpy as np
import pytest

from daisy_runtime.config import load_scenario
from daisy_runtime.perception.leg_odometry import LegOdometryEstimator, leg_odometry_step
from daisy_runtime.runtime.runtime import Runtime

from .conftest import CONFIGS


def rot_z(yaw):
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def test_feet_that_stay_put_give_the_body_motion_exactly():
    rng = np.random.default_rng(0)
    feet_w = np.c_[rng.uniform(-0.5, 0.5, (6, 2)), np.zeros(6)]  # fixed in the world
    stance = np.array([True, False, False, True, True, False])
    state, body = None, np.array([0.0, 0.0, 0.3])
    for k in range(40):
        body = body + np.array([0.01, 0.002, 0.0])
        rot = rot_z(0.01 * k)
        feet_b = (feet_w - body) @ rot  # world to body: R^T (f - p)
        state = leg_odometry_step(state, feet_b, rot, stance, foot_radius_m=0.0, settle=2)
    # the odometry starts on the ground under the first body position
    start = np.array([0.01, 0.002, 0.0])
    np.testing.assert_allclose(state.position_m, body - start, atol=1e-12)
    assert state.travelled_m == pytest.approx(39 * np.hypot(0.01, 0.002))


def test_feet_in_the_air_or_just_landed_say_nothing():
    feet_b = np.tile([0.3, 0.0, -0.3], (6, 1))
    stance = np.ones(6, dtype=bool)
    state = leg_odometry_step(None, feet_b, np.eye(3), stance, settle=3)
    moved = feet_b + [0.05, 0.0, 0.0]  # the feet slide forward, but nobody is settled yet
    air = np.zeros(6, dtype=bool)
    state = leg_odometry_step(state, moved, np.eye(3), air, settle=3)
    np.testing.assert_allclose(state.position_m, [0.0, 0.0, 0.3])
    assert np.all(np.isnan(state.anchors_m))


def test_leg_odometry_follows_the_simulated_robot(tmp_path):
    from daisy_runtime.sim.launch import make_sim

    robot = (
        (CONFIGS / "daisy.yaml")
        .read_text()
        .replace("gains_file: gains/", f"gains_file: {CONFIGS}/gains/")
    )
    assert "odometry: legs" in robot  # the shipped robot file's odometry
    (tmp_path / "daisy.yaml").write_text(robot)
    flat = (CONFIGS / "flat.yaml").read_text()
    (tmp_path / "flat.yaml").write_text(flat)
    scenario = load_scenario(tmp_path / "flat.yaml")
    assert scenario.robot.sensors.odometry == "legs"
    backend = make_sim(scenario, seed=1, depth_camera=False)
    assert backend.drivers.odometry is None  # no odometry device: the runtime estimates it
    rt = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 1, progress=False)
    assert isinstance(rt.estimator, LegOdometryEstimator)
    rt.start()
    truth, odo = [], []
    try:
        for _ in range(30):  # 30 s: stand up, then about 1 m of walking
            rt.scheduler.run_stepped(50, advance=backend.world.step_to)
            sample = rt.odometry
            if sample is not None:
                truth.append(backend.world.body_pose()[0])
                odo.append(sample.position_m)
    finally:
        rt.shutdown()
    truth = np.array(truth) - truth[0]
    odo = np.array(odo) - odo[0]
    walked = truth[-1, 0]
    assert walked > 0.8
    err = np.linalg.norm(odo[-1, :2] - truth[-1, :2])
    assert err < 0.05 * walked, f"{err:.3f} m after {walked:.2f} m"
    assert abs(odo[-1, 2] - truth[-1, 2]) < 0.05
