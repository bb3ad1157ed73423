"""Everything `daisy-run --config FILE` needs on the real Daisy: the drivers and an observer.

From the robot file:

- actuators: `HebiActuators` (family and the 18 module names, gains XML, lifetime, feedback
  rate);
- IMU: the D435i's (`sensors.depth_camera.use_imu: true`) or the six HEBI base modules';
- odometry: the T265 (`sensors.odometry: t265`) or leg odometry (`legs`);
- depth camera: the D435i (or a recording of one, `depth_recording`), for the adaptive
  controller only: the open loop runs without it.

The runtime configures them in that order, so a robot that is not there (no HEBI modules on the
network) stops at the first step, before any sensor is opened and before anything is commanded.
All drivers stamp samples with `clock`, the runtime's clock.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from daisy_runtime.config import Robot, Scenario
from daisy_runtime.drivers.hebi_actuators import HebiActuators
from daisy_runtime.drivers.hebi_imu import HebiBaseImu
from daisy_runtime.drivers.interface import DriverSet
from daisy_runtime.drivers.realsense import D435iDepthCamera, D435iImu, T265Odometry


@dataclass
class RobotBackend:
    drivers: DriverSet


def sdk_problems(robot: Robot, controller: str | None = None) -> list[str]:
    """What the installed SDKs cannot drive in this robot file (each problem names the key and
    the fix); `controller`: the one to run (None: the robot file's own needs only)."""
    from daisy_runtime.drivers.realsense import (
        installed_sdk_version,
        t265_supported,
        t265_unsupported_message,
    )

    problems = []
    version = installed_sdk_version()
    sensors = robot.sensors
    install = "install it with pip install -e '.[robot]'"
    if sensors.odometry == "t265":
        if version is None:
            problems.append(
                f"sensors.odometry: t265 needs pyrealsense2 2.53.1, which is not "
                f"installed: {install} on Python 3.10, or use odometry: legs"
            )
        elif not t265_supported(version):
            problems.append(f"sensors.odometry: {t265_unsupported_message(version)}")
    if needs_camera(robot, controller) and version is None:
        problems.append(
            f"sensors.depth_camera: the D435i needs pyrealsense2, which is not installed: {install}"
        )
    return problems


def needs_camera(robot: Robot, controller: str | None) -> bool:
    """The D435i is needed by the adaptive controller (its map) and as the IMU
    (`sensors.depth_camera.use_imu`); the open loop runs without it (None: no controller
    named, as `--check-config`: the IMU's need only)."""
    return robot.sensors.depth_camera.use_imu or controller == "adaptive"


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
    scenario: Scenario,
    clock: Callable[[], float],
    controller: str = "open-loop",
    depth_recording: str | None = None,
    lookup=None,
    camera_device=None,
    legs: list[int] | None = None,
    monitor: bool = False,
    hebilog: Path | None = None,
) -> RobotBackend:
    """The robot's drivers for a scenario (nothing is opened until the runtime starts).
    lookup: a HEBI lookup to use instead of `hebi.Lookup()` and camera_device a pyrealsense2
    device instead of the connected ones (the rehearsal's simulated network and camera); legs,
    monitor, hebilog: see `HebiActuators`."""
    robot = scenario.robot
    sensors = robot.sensors
    actuators = HebiActuators(
        robot.hebi,
        scenario.safety,
        robot.rest_q(),
        1.0 / scenario.rates.base_rate_hz,
        np.tile(robot.joint_limits.effort_max_nm, 6),
        clock=clock,
        lookup=lookup,
        legs=legs,
        monitor=monitor,
        hebilog=hebilog,
    )
    mounts = np.radians(robot.geometry.mount_angle_deg)
    if sensors.depth_camera.use_imu:
        imu = D435iImu(sensors.depth_camera, clock=clock, device=camera_device)
    else:
        imu = HebiBaseImu(actuators.status, mounts, clock)
    odometry = None  # legs: the runtime's leg odometry estimates the pose
    if sensors.odometry == "t265":
        odometry = T265Odometry(sensors.tracking_camera, clock=clock)
    camera = None
    if needs_camera(robot, controller) and not monitor:
        camera = D435iDepthCamera(
            sensors.depth_camera, clock=clock, bag_path=depth_recording, device=camera_device
        )
    drivers = DriverSet(actuators=actuators, imu=imu, odometry=odometry, depth_camera=camera)
    return RobotBackend(drivers)
