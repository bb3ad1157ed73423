"""The observer on the robot: what the summary can know there is the odometry's pose."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from daisy_runtime.messages import ImuSample, OdometrySample


class OdometryObserver:
    """The `summary.Observer` of a run without ground truth: the pose the runtime estimates,
    nothing about touchdowns or goals. Falls are the tilt watchdog's business."""

    def __init__(self, pose: Callable[[], OdometrySample | None]):
        self.pose = pose

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        sample = self.pose()
        if sample is None:
            return np.full(3, np.nan), np.array([1.0, 0.0, 0.0, 0.0])
        return sample.position_m, sample.orientation_wxyz

    def fallen(self) -> bool:
        return False

    def touchdown_counts(self) -> tuple[int, int]:
        return 0, 0

    def goal(self) -> tuple[float | None, tuple[tuple[str, float], ...]]:
        return None, ()

    def walking_started(self) -> None:
        pass

    def true_imu(self) -> ImuSample | None:
        return None  # no ground truth on the robot
