"""The open loop's fixed body pitch: the paper's baseline of Section V, whose "body-pose
correction" is fixed "to match the stairs' average slope".

`controller.fixed_pitch_deg` names the pitch (a number, or `terrain`: the stairs' average slope,
rise over run of the whole flight, nose up); the open loop reaches it with the adaptive
controller's attitude correction through c_y (attitude.py, the paper's IV-D and [20]: the same
gains, rates and limit, roll toward level), from the moment its own pose estimate puts its front
at the first riser on, and holds the body level before. There is no foothold correction and
no Eq. 14 body shift: the open loop predicts no footholds for them to act on.

Frames: the odometry frame, which starts at the robot's start pose (the world frame of
sim/terrain.py, where the robot starts at the origin facing +x and the first riser stands at
x = `run_up_m`). Pitch is ZYX, > 0 nose down, as everywhere here (attitude.py).
"""

from __future__ import annotations

import math

import numpy as np

from daisy_runtime.config import Scenario, Stairs
from daisy_runtime.core.kinematics import elbow_ik, forward_kinematics
from daisy_runtime.core.locomotion import nominal_parameters
from daisy_runtime.core.robot_model import leg_geometry


def fixed_pitch_rad(scenario: Scenario) -> float | None:
    """The open loop's pitch target (rad, ZYX, > 0 nose down) from `controller.fixed_pitch_deg`:
    None (no pose correction), the number given, or for `terrain` the stairs' average slope
    with the nose up (the schema refuses `terrain` on any other terrain)."""
    value = scenario.controller.fixed_pitch_deg
    if value is None:
        return None
    if value == "terrain":
        terrain = scenario.scenario.terrain
        assert isinstance(terrain, Stairs)  # Scenario's validator says so
        return -math.radians(terrain.average_slope_deg)  # climbing: nose up, a negative pitch
    return math.radians(value)


def first_riser_x_m(scenario: Scenario) -> float:
    """Where the fixed pitch starts (m, odometry frame x): the stairs' first riser, `run_up_m`
    ahead of the start; on a terrain without risers, the start itself (0)."""
    terrain = scenario.scenario.terrain
    return float(terrain.run_up_m) if isinstance(terrain, Stairs) else 0.0


def front_reach_m(scenario: Scenario) -> float:
    """The robot's front (m, body frame x): its farthest forward nominal foothold, the front
    end of the front legs' strokes in the stance of Eq. 15 (about 0.59 m on Daisy)."""
    geom = leg_geometry(scenario.robot)
    params = nominal_parameters(scenario.robot, scenario.cpg)
    track = np.asarray(scenario.cpg.track_y_m, dtype=float)
    front = -math.inf
    for end in (-1.0, 1.0):  # theta1 = c_x -+ a, the two ends of every stroke
        theta1 = params.c_x + end * params.a
        theta3 = elbow_ik(geom, theta1, params.c_y, track).theta3
        feet = forward_kinematics(geom, np.stack([theta1, params.c_y, theta3], axis=1))
        front = max(front, float(feet[:, 0].max()))
    return front


class FixedPitch:
    """The open loop's pitch target over a run: level until the pose estimate first puts the
    front at the first riser, the fixed pitch from then on (latched: odometry noise at the
    riser does not flip it back)."""

    def __init__(self, scenario: Scenario):
        self.pitch_rad = fixed_pitch_rad(scenario)
        self.from_x_m = first_riser_x_m(scenario)
        self.front_m = front_reach_m(scenario)
        self.reached = False

    def target_rad(self, position_m: np.ndarray, rot: np.ndarray) -> float:
        """The pitch target (rad) for the body at position_m (3,) with rotation rot (3, 3),
        body to odometry frame; 0 (level) before the riser and with no fixed pitch."""
        if self.pitch_rad is None:
            return 0.0
        front_x = float(position_m[0] + rot[0, 0] * self.front_m)  # the front along x
        self.reached = self.reached or front_x >= self.from_x_m
        return self.pitch_rad if self.reached else 0.0
