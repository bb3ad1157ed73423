"""The robot model: built once from a scenario and handed to every consumer.

Geometry (the kinematics' LegGeometry), the nominal stance and CPG parameters of Eq. 15, joint
limits, masses, the rest pose and the module names: what the gait task, the planner, the map,
the telemetry and the simulator all read, from one place. `fit_problems` says whether the
scenario's stance fits the robot at all (the checked loader, apps/scenarios.py, runs it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import Robot, Scenario
from daisy_runtime.core.constants import GRAVITY_MPS2
from daisy_runtime.core.kinematics import (
    LegGeometry,
    actuator_from_paper,
    elbow_ik,
    forward_kinematics,
    paper_from_actuator,
    stance_back_end,
    stance_parameters,
)


def leg_geometry(robot: Robot) -> LegGeometry:
    """The kinematics' LegGeometry from a robot file."""
    g = robot.geometry
    return LegGeometry(
        mount_angle_rad=np.radians(g.mount_angle_deg),
        mount_radius_m=np.asarray(g.mount_radius_m),
        mount_height_m=g.mount_height_m,
        shoulder_height_m=g.shoulder_height_m,
        foot_forward_offset_m=g.foot_forward_offset_m,
        upper_link_m=g.upper_link_m,
        lower_link_m=g.lower_link_m,
    )


@dataclass(frozen=True)
class RobotModel:
    """What the controller needs to know about the robot, in SI units; arrays are read only."""

    geom: LegGeometry
    names: tuple[str, ...]  # the 18 modules, in module order
    q_min: np.ndarray  # (18,) joint limits, rad
    q_max: np.ndarray
    v_max: np.ndarray  # (18,) rad/s
    rest_q: np.ndarray  # (18,) the pose it sits in, rad
    weight_n: float  # the whole robot's weight, N
    com_xy: np.ndarray  # (2,) body CoM, body frame, m
    thigh_kg: float
    shin_kg: float
    foot_radius_m: float
    chassis_bottom_m: float  # the chassis' underside, body frame z, m
    sitting_foot_z_m: float  # the feet's mean body-frame z in the rest pose, m
    mount_height_m: float
    shoulder_height_m: float
    body_com_m: np.ndarray  # (3,)
    lifetime_s: float  # the modules' command lifetime, s

    @classmethod
    def of(cls, robot: Robot) -> RobotModel:
        geom = leg_geometry(robot)
        lim, m, g = robot.joint_limits, robot.masses, robot.geometry
        rest = robot.rest_q()
        feet = forward_kinematics(geom, paper_from_actuator(geom, rest.reshape(6, 3)))
        return cls(
            geom=geom,
            names=tuple(robot.hebi.module_names),
            q_min=np.tile(lim.position_min_rad, 6),
            q_max=np.tile(lim.position_max_rad, 6),
            v_max=np.tile(lim.velocity_max_rad_s, 6),
            rest_q=rest,
            weight_n=m.total_kg() * GRAVITY_MPS2,
            com_xy=np.asarray(m.body_com_m[:2]),
            thigh_kg=m.leg_segments_kg[1],
            shin_kg=m.leg_segments_kg[2],
            foot_radius_m=g.foot_radius_m,
            chassis_bottom_m=m.body_com_m[2] - m.body_size_m[2] / 2,
            sitting_foot_z_m=float(feet[:, 2].mean()),
            mount_height_m=g.mount_height_m,
            shoulder_height_m=g.shoulder_height_m,
            body_com_m=np.asarray(m.body_com_m, float),
            lifetime_s=robot.hebi.command_lifetime_s,
        )


def fit_problems(scenario: Scenario) -> list[str]:
    """Problems of the scenario on its robot: the CPG's stance must be reachable within limits.

    Checked at the two ends and the middle of every stance stroke, with the elbow IK of Eq. 5 and
    the robot's joint limits, so a scenario that would command an impossible pose fails before
    anything starts.
    """
    geom = leg_geometry(scenario.robot)
    cpg = scenario.cpg
    track = np.asarray(cpg.track_y_m)
    c_x = np.radians(cpg.c_x0_deg)
    c_y = np.radians(cpg.c_y0_deg)
    problems = []
    v = geom.track_v(track)
    if np.any(v <= 0):
        legs = (np.flatnonzero(v <= 0) + 1).tolist()
        return [f"cpg.track_y_m: legs {legs}: the track must lie outside the leg's joint-1 axis"]
    u_back = stance_back_end(geom, c_x, cpg.stride_m, track)
    stance = stance_parameters(geom, u_back, cpg.stride_m, track)
    lim = scenario.robot.joint_limits
    lo, hi = np.asarray(lim.position_min_rad), np.asarray(lim.position_max_rad)
    for frac in (-1.0, 0.0, 1.0):
        theta1 = stance.c_x + frac * stance.a
        sol = elbow_ik(geom, theta1, c_y, track)
        if not sol.reachable.all():
            legs = (np.flatnonzero(~sol.reachable) + 1).tolist()
            problems.append(
                f"cpg: legs {legs}: the stance track (track_y_m, c_x0_deg, stride_m) is out of "
                "the leg's reach"
            )
            break
        q = actuator_from_paper(geom, np.stack([theta1, c_y, sol.theta3], axis=1))
        outside = (q < lo) | (q > hi)
        if outside.any():
            legs, joints = np.nonzero(outside)
            pairs = [f"leg {i + 1} joint {j + 1}" for i, j in zip(legs, joints, strict=True)]
            problems.append(
                f"cpg: the stance (c_x0_deg, stride_m, track_y_m) leaves the joint limits of "
                f"{', '.join(pairs)}"
            )
            break
    return problems
