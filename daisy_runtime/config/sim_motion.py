"""The simulated IMU's and odometry's errors with `sim.sensors: realistic` (the schema of
`sim.imu_model` and `sim.odometry_model`); every value cites its source."""

from __future__ import annotations

from daisy_runtime.config.robot import Model


class ImuRealism(Model):
    """The orientation estimate's and the rates' errors of the robot file's IMU source."""


class OdometryRealism(Model):
    """The T265-like pose's errors (drift, relocalisation jumps, confidence drops) and the
    roll and pitch error of any pose source."""
