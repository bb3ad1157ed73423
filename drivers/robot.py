"""Everything `daisy-run --config FILE` needs on the real Daisy: the drivers and an observer.

From the robot file:

- actuators: `HebiActuators` (family and the 18 module names, gains XML, lifetime, feedback
  rate);
- IMU: the D435i's (`sensors.depth_camera.use_imu: true`) or the six HEBI base modules';
- odometry: the T265 (`sensors.odometry: t265`) or leg odometry (`legs`);
- depth camera: the D435i (or a recording of one, `depth_recording`).

The runtime configures them in that order, so a robot that is not there (no HEBI modules on the
network) stops at the first step, before any sensor is opened and before anything is commanded.
All drivers stamp samples with `clock`, the runtime's clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import Scenario, leg_geometry
from daisy_runtime.drivers.hebi_actuators import HebiActuators, HebiBaseImu
from daisy_runtime.drivers.interface import DriverSet, Odometry
from daisy_runtime.drivers.realsense import D435iDepthCamera, D435iImu, T265Odometry
from daisy_runtime.leg_odometry import LegOdometry


class RobotObserver:
    """What the summary can know on the robot: the odometry's pose, nothing about touchdowns
    or goals. Falls are the tilt watchdog's business (it stops and lowers the body)."""

    def __init__(self, odometry: Odometry):
        self.odometry = odometry

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        sample = self.odometry.read()
        if sample is None:
            return np.full(3, np.nan), np.array([1.0, 0.0, 0.0, 0.0])
        return sample.position_m, sample.orientation_wxyz

    def fallen(self) -> bool:
        return False

    def touchdown_counts(self) -> tuple[int, int]:
        return 0, 0

    def goal(self) -> tuple[float | None, tuple[tuple[str, float], ...]]:
        return None, ()


@dataclass
class RobotBackend:
    drivers: DriverSet
    observer: RobotObserver


def recording_problem(scenario: Scenario, path: str) -> str | None:
    """What keeps a depth recording from standing in for the camera (None: it can): opened,
    its streams checked and closed again, before anything else starts."""
    camera = D435iDepthCamera(scenario.robot.sensors.depth_camera, bag_path=path)
    try:
        if camera.configure():
            return None
        return "; ".join(f.message for f in camera.faults()) or "the recording would not open"
    finally:
        camera.shutdown()


def make_robot(
    scenario: Scenario, clock: Callable[[], float], depth_recording: str | None = None
) -> RobotBackend:
    """The real robot's drivers for a scenario (nothing is opened until the runtime starts)."""
    robot = scenario.robot
    sensors = robot.sensors
    actuators = HebiActuators(robot.hebi, clock=clock)
    if sensors.depth_camera.use_imu:
        imu = D435iImu(sensors.depth_camera, clock=clock)
    else:
        imu = HebiBaseImu(actuators, np.radians(robot.geometry.mount_angle_deg))
    if sensors.odometry == "t265":
        odometry = T265Odometry(sensors.tracking_camera, clock=clock)
    else:
        odometry = LegOdometry(actuators, imu, leg_geometry(robot), robot.geometry.foot_radius_m)
    camera = D435iDepthCamera(sensors.depth_camera, clock=clock, bag_path=depth_recording)
    drivers = DriverSet(actuators=actuators, imu=imu, odometry=odometry, depth_camera=camera)
    return RobotBackend(drivers, RobotObserver(odometry))
