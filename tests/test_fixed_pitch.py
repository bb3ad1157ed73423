"""The open loop's fixed body pitch (controller.fixed_pitch_deg, core/fixed_pose.py): the
paper's baseline of Section V, its body-pose correction fixed to the stairs' average slope."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daisy_runtime.config import ConfigError, load_scenario
from daisy_runtime.core.attitude import roll_pitch
from daisy_runtime.core.fixed_pose import FixedPitch, fixed_pitch_rad, front_reach_m
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.planning.planner import FootholdPlanner
from daisy_runtime.runtime.gait_task import GaitTask
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.sim.launch import make_sim
from daisy_runtime.sim.terrain import build_terrain

from .conftest import CONFIGS


def _with_fixed_pitch(tmp_path, name: str, value: str):
    """A shipped scenario with `controller.fixed_pitch_deg: value`, written to tmp_path."""
    text = (CONFIGS / f"{name}.yaml").read_text()
    text = text.replace("robot: daisy.yaml", f"robot: {CONFIGS / 'daisy.yaml'}")
    text = text.replace("  fixed_pitch_deg: terrain\n", "")
    path = tmp_path / f"{name}.yaml"
    path.write_text(text.replace("controller:\n", f"controller:\n  fixed_pitch_deg: {value}\n", 1))
    return path


def test_terrain_is_the_stairs_average_slope_nose_up(stairs):
    """`terrain`: rise over run of the whole flight, the simulator's own figure, as a ZYX pitch
    (> 0 nose down): climbing is nose up, negative."""
    t = stairs.scenario.terrain
    slope = math.atan(sum(t.step_heights_m) / sum(t.tread_depths_m))
    assert stairs.controller.fixed_pitch_deg == "terrain"
    assert fixed_pitch_rad(stairs) == pytest.approx(-slope, abs=1e-12)
    sim_slope = build_terrain(t, 0).average_slope_deg
    assert math.degrees(slope) == pytest.approx(sim_slope, abs=1e-9)
    assert math.degrees(slope) == pytest.approx(19.6, abs=0.05)


def test_terrain_on_a_course_without_stairs_is_refused_naming_the_key(tmp_path):
    with pytest.raises(ConfigError) as exc:
        load_scenario(_with_fixed_pitch(tmp_path, "flat", "terrain"))
    (problem,) = exc.value.problems
    assert "controller.fixed_pitch_deg" in problem and "'flat'" in problem
    flat = load_scenario(_with_fixed_pitch(tmp_path, "flat", "-5.0"))  # a number is fine
    assert fixed_pitch_rad(flat) == pytest.approx(math.radians(-5.0))
    with pytest.raises(ConfigError, match="controller.fixed_pitch_deg"):
        load_scenario(_with_fixed_pitch(tmp_path, "flat", "60"))  # beyond 45 deg


def test_the_target_is_level_until_the_front_reaches_the_first_riser_then_latched(stairs):
    fixed = FixedPitch(stairs)
    riser, front = stairs.scenario.terrain.run_up_m, front_reach_m(stairs)
    assert 0.5 < front < 0.7  # the front legs' foothold, ahead of the 0.46 m chassis
    level = np.eye(3)
    assert fixed.target_rad(np.array([riser - front - 0.01, 0.0, 0.3]), level) == 0.0
    assert fixed.target_rad(np.array([riser - front, 0.0, 0.3]), level) == fixed.pitch_rad
    # latched: odometry noise back across the riser does not level the body again
    assert fixed.target_rad(np.array([0.0, 0.0, 0.3]), level) == fixed.pitch_rad


def test_only_the_open_loop_takes_the_fixed_pitch(stairs, obstacles):
    model = RobotModel.of(stairs.robot)
    assert FootholdPlanner(stairs, model, adaptive=False).fixed_pitch is not None
    assert FootholdPlanner(stairs, model, adaptive=True).fixed_pitch is None
    assert FootholdPlanner(obstacles, model, adaptive=False).fixed_pitch is None  # no key
    assert GaitTask(stairs, model, adaptive=False).attitude_on  # the correction reaches it
    assert not GaitTask(obstacles, model, adaptive=False).attitude_on  # today's open loop


@pytest.fixture(scope="module")
def open_loop_climb():
    """The open loop on the stairs (seed 1) until its body is on the first treads: (t_s, true
    body x, true front x, true pitch, pitch target) at 5 Hz while walking."""
    scenario = load_scenario(CONFIGS / "stairs.yaml")
    backend = make_sim(scenario, 1)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 1, progress=False)
    front = front_reach_m(scenario)
    rows = []

    def sample(snap):
        if "walk_tick" in snap.events and int(round(snap.t_s * 50)) % 10 == 0:
            pos, quat = backend.observer.body_pose()
            _, pitch = roll_pitch(quat)
            x = float(pos[0])
            rows.append((snap.t_s, x, x + front, pitch, snap.targets.pitch_target_rad))

    runtime.gait_listeners.append(sample)
    summary = runtime.run_stepped(45.0, backend.world.step_to)
    return scenario, np.array(rows), summary


def test_the_open_loop_pitches_to_the_flights_slope_past_the_first_riser(open_loop_climb):
    """Level before its front reaches the first riser; on the flight (body past the riser) its
    pitch within 2 deg of the flight's slope. Between the two (front on the stairs, body still
    on the run-up) the correction holds it nose up by more than the first step alone tilts it
    (about 8 deg without the fixed pitch: the 14.5 cm riser under a 1 m stance)."""
    scenario, rows, summary = open_loop_climb
    assert not summary["fell"]
    t, x, front_x, pitch, target = rows.T
    riser, slope = scenario.scenario.terrain.run_up_m, fixed_pitch_rad(scenario)
    before = front_x < riser - 0.05  # the odometry's start and drift: a margin
    assert before.sum() > 10 and np.abs(np.degrees(pitch[before])).max() < 2.0
    assert np.all(target[before] == 0.0)
    on_flight = x > riser + 0.05
    assert on_flight.sum() > 20  # a few seconds of the flight
    assert abs(math.degrees(np.median(pitch[on_flight]) - slope)) < 2.0
    assert np.all(target[on_flight] == slope)
    approach = (front_x > riser + 0.15) & (x < riser - 0.1)
    assert approach.sum() > 10 and np.degrees(np.median(pitch[approach])) < -12.0
