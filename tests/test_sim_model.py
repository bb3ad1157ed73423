"""The MuJoCo model of Daisy: generated from the robot file, consistent with the kinematics,
and every scene steps cleanly (MuJoCo Menagerie's model test)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from daisy_runtime.config import Slope, load_scenario
from daisy_runtime.core.kinematics import forward_kinematics, paper_from_actuator
from daisy_runtime.core.robot_model import leg_geometry
from daisy_runtime.sim.model import BASE_BODY, build_model, model_files
from daisy_runtime.sim.terrain import build_terrain

from .conftest import CONFIGS

SCENES = ["flat.yaml", "obstacles.yaml", "stairs.yaml", "slope"]


def scene(name):
    if name == "slope":
        cfg = load_scenario(CONFIGS / "flat.yaml")
        return cfg, build_terrain(Slope(kind="slope", course_length_m=3.0, angle_deg=12.0), 0)
    cfg = load_scenario(CONFIGS / name)
    return cfg, build_terrain(cfg.scenario.terrain, 3)


@pytest.mark.parametrize("name", SCENES)
def test_every_scene_steps_2s_without_warnings_or_nan(name):
    cfg, terrain = scene(name)
    model = build_model(cfg, terrain.mjcf)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    home = data.qpos[7:].copy()
    kp, kd = 30.0, 2.0
    for _ in range(int(2.0 / model.opt.timestep)):
        q, qd = data.qpos[7:], data.qvel[6:]
        data.ctrl[:] = kp * (home - q) - kd * qd  # hold the pose: load on every joint
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))


def test_model_matches_the_robot_file(stairs):
    model = build_model(stairs, "")
    robot = stairs.robot
    assert model.nu == 18 and model.njnt == 19  # free joint and 18 hinges
    names = [model.joint(i).name for i in range(1, 19)]
    assert names == list(robot.hebi.module_names)
    assert model.body(BASE_BODY).id == 1
    total = model.body_subtreemass[model.body(BASE_BODY).id]
    assert total == pytest.approx(robot.masses.total_kg(), rel=1e-9)
    lim = robot.joint_limits
    np.testing.assert_allclose(
        model.jnt_range[1:4], np.c_[lim.position_min_rad, lim.position_max_rad]
    )
    np.testing.assert_allclose(model.actuator_ctrlrange[:3, 1], lim.effort_max_nm)
    feet = [model.geom(f"L{i}_foot").size[0] for i in range(1, 7)]
    assert feet == [robot.geometry.foot_radius_m] * 6


def test_mujoco_feet_equal_the_controllers_forward_kinematics(stairs):
    model = build_model(stairs, "")
    data = mujoco.MjData(model)
    geom = leg_geometry(stairs.robot)
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.uniform(-1.2, 1.2, 18)
        data.qpos[:7] = [0.3, -0.2, 0.5, 1, 0, 0, 0]
        data.qpos[7:] = q
        mujoco.mj_kinematics(model, data)
        sites = np.array([data.site(f"L{i}_foot").xpos for i in range(1, 7)])
        fk = forward_kinematics(geom, paper_from_actuator(geom, q.reshape(6, 3)))
        np.testing.assert_allclose(sites, fk + [0.3, -0.2, 0.5], atol=1e-9)


def test_home_keyframe_stands_on_flat_ground(stairs):
    model = build_model(stairs, "")
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_kinematics(model, data)
    feet_z = np.array([data.site(f"L{i}_foot").xpos[2] for i in range(1, 7)])
    np.testing.assert_allclose(feet_z, stairs.robot.geometry.foot_radius_m, atol=0.002)
    assert data.qpos[2] == pytest.approx(stairs.cpg.body_height_m, abs=0.002)


def test_scene_file_includes_the_robot_file(stairs):
    files = model_files(stairs, "")
    assert '<include file="daisy.xml"/>' in files["scene.xml"]
    for cls in ('class="visual"', 'class="collision"', 'class="foot"', '<key name="home"'):
        assert cls in files["daisy.xml"]
