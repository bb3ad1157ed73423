"""The run summary: what a run achieved, as the JSON `daisy-run --summary` writes.

Robot-side numbers come from the drivers (IMU acceleration, the command gate's counts). Course
numbers (distance, heading, falls, touchdowns, the goal) come from an `Observer`: in simulation
the world's ground truth, on the robot the odometry (which knows no touchdowns and no goal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from daisy_runtime.core.constants import GRAVITY_MPS2
from daisy_runtime.core.rotations import quat_to_matrix, yaw_of  # noqa: F401
from daisy_runtime.drivers.interface import ImuSample

GRAVITY = np.array([0.0, 0.0, -GRAVITY_MPS2])


class Observer(Protocol):
    """Where the body is and what its feet did, from whatever knows best."""

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Body origin (3,) m and orientation (w, x, y, z) in a fixed world/odometry frame."""

    def fallen(self) -> bool:
        """Body touched the ground or tilted past the limit."""

    def touchdown_counts(self) -> tuple[int, int]:
        """(touchdowns, failed footholds) so far; (0, 0) where nobody can tell."""

    def goal(self) -> tuple[float | None, tuple[tuple[str, float], ...]]:
        """Goal x (m, start frame) and stage ends ((name, x), ...); None when there is none."""

    def walking_started(self) -> None:
        """The robot stands and walks: a chassis contact from now on is a fall."""

    def true_imu(self) -> ImuSample | None:
        """The body IMU's exact sample now (simulator ground truth); None where unknown."""


def body_acceleration(imu: ImuSample) -> float:
    """|acceleration| of the body (m/s^2): specific force rotated to the world, plus gravity."""
    f = quat_to_matrix(imu.orientation_wxyz) @ imu.linear_acceleration_mps2 + GRAVITY
    return math.sqrt(float(f @ f))


class Samples:
    """A run's 50 Hz series (hours of it on the robot) summarised as it comes, in constant
    memory: count, mean and standard deviation (Welford's update in float64: numpy's over the
    whole series to ~1e-13, relative) and peak. The values themselves are kept only once `keep()`
    is called (an experiment's trace: a run of a set duration), as float64 (8 bytes each)."""

    def __init__(self) -> None:
        self._n = 0
        self._mean = 0.0
        self._m2 = 0.0  # sum of squared distances from the mean
        self._peak = -math.inf
        self._a: np.ndarray | None = None  # the values, when kept

    def keep(self) -> None:
        """Keep every value from now on (call before the first)."""
        if self._n:
            raise RuntimeError("Samples.keep: values already came and were not kept")
        if self._a is None:
            self._a = np.empty(1024)

    @property
    def kept(self) -> bool:
        return self._a is not None

    def append(self, x: float) -> None:
        n = self._n + 1
        delta = x - self._mean
        self._mean += delta / n
        self._m2 += delta * (x - self._mean)
        if self._peak == self._peak and not x <= self._peak:  # a NaN stays, as in numpy's max
            self._peak = x
        if self._a is not None:
            if self._n == self._a.size:
                self._a = np.concatenate([self._a, np.empty(self._a.size)])
            self._a[self._n] = x
        self._n = n

    def __len__(self) -> int:
        return self._n

    @property
    def mean(self) -> float:
        return self._mean

    @property
    def std(self) -> float:
        """Population standard deviation (numpy's default, ddof 0)."""
        return math.sqrt(self._m2 / self._n) if self._n else 0.0

    @property
    def peak(self) -> float:
        return self._peak if self._n else 0.0

    def _values(self) -> np.ndarray:
        if self._a is None:
            raise RuntimeError("Samples: the values were not kept (Samples.keep)")
        return self._a[: self._n]

    def __iter__(self):
        return iter(self._values().tolist())

    def __array__(self, dtype=None) -> np.ndarray:
        return self._values().astype(dtype or float, copy=True)


@dataclass
class RunSummary:
    """Accumulates a run; `as_dict` gives the JSON summary (keys documented in README)."""

    scenario: str
    controller: str
    seed: int
    observer: Observer
    acc_samples: Samples = field(default_factory=Samples)
    acc_true_samples: Samples = field(default_factory=Samples)  # from the exact IMU sample
    nan_commands: int = 0
    limit_violations: int = 0
    step_limited: int = 0
    velocity_limited: int = 0
    ik_unreachable: int = 0  # walking ticks where some foot track was out of the elbow's reach
    walking_since_s: float | None = None
    time_to_goal_s: float | None = None
    stage_times_s: dict[str, float] = field(default_factory=dict)
    fell: bool = False
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    loops: dict[str, dict] = field(default_factory=dict)
    _start_pos: np.ndarray | None = None
    _start_yaw: float = 0.0
    _touchdowns_at_walk: tuple[int, int] = (0, 0)
    _touchdowns_at_stop: tuple[int, int] | None = None

    def start_walking(self, t_s: float) -> None:
        """Walking begins; distance and time count from the first walk of the run (a walk
        resumed after a stop, on a new go, goes on counting)."""
        self.observer.walking_started()
        if self._start_pos is not None:
            self._touchdowns_at_stop = None
            return
        pos, quat = self.observer.body_pose()
        self._start_pos, self._start_yaw = pos.copy(), yaw_of(quat)
        self.walking_since_s = t_s
        self._touchdowns_at_walk = self.observer.touchdown_counts()

    def stop_walking(self, t_s: float) -> None:
        """Walking ends (sitting down): later foot contacts are not footholds of the walk."""
        if self._touchdowns_at_stop is None:
            self._touchdowns_at_stop = self.observer.touchdown_counts()

    def on_tick(self, t_s: float, imu: ImuSample | None) -> None:
        """Called by the 50 Hz task while walking: the body acceleration (sampled at 50 Hz as
        in the paper's Table III)."""
        if self.walking_since_s is None:
            return
        if imu is not None:
            self.acc_samples.append(body_acceleration(imu))
        true = self.observer.true_imu()
        if true is not None:
            self.acc_true_samples.append(body_acceleration(true))

    def on_supervise(self, t_s: float) -> None:
        """Called by the supervisor (10 Hz) while walking: goal and stage times, falls."""
        if self.walking_since_s is None:
            return
        if self.observer.fallen():
            self.fell = True
        goal_x, stages = self.observer.goal()
        x = self.progress()[0]
        for name, end_x in stages:
            if name not in self.stage_times_s and x >= end_x:
                self.stage_times_s[name] = t_s - self.walking_since_s
        if goal_x is not None and self.time_to_goal_s is None and x >= goal_x and not self.fell:
            self.time_to_goal_s = t_s - self.walking_since_s

    def progress(self) -> tuple[float, float]:
        """(distance along the start heading (m), heading change (deg)) since walking began."""
        if self._start_pos is None:
            return 0.0, 0.0
        pos, quat = self.observer.body_pose()
        heading = np.array([math.cos(self._start_yaw), math.sin(self._start_yaw)])
        dist = float((pos[:2] - self._start_pos[:2]) @ heading)
        drift = math.degrees(math.remainder(yaw_of(quat) - self._start_yaw, 2 * math.pi))
        return dist, drift

    @property
    def success(self) -> bool:
        return self.time_to_goal_s is not None and not self.fell

    def as_dict(self) -> dict:
        dist, drift = self.progress()
        touchdowns, failed = self._touchdowns_at_stop or self.observer.touchdown_counts()
        t0, f0 = self._touchdowns_at_walk
        acc = self.acc_samples  # no samples: 0.0 each, as the mean of one zero
        true = self.acc_true_samples if self.acc_true_samples else None
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "seed": self.seed,
            "sim_time_s": round(self.sim_time_s, 6),
            "wall_time_s": round(self.wall_time_s, 3),
            "real_time_factor": round(self.sim_time_s / self.wall_time_s, 3)
            if self.wall_time_s > 0
            else None,
            "distance_m": dist,
            "heading_drift_deg": drift,
            "fell": self.fell,
            "success": self.success,
            "time_to_goal_s": self.time_to_goal_s,
            "stage_times_s": dict(self.stage_times_s),
            "touchdowns": touchdowns - t0,
            "failed_footholds": failed - f0,
            "body_acc_mean_mps2": acc.mean,
            "body_acc_std_mps2": acc.std,
            "body_acc_peak_mps2": acc.peak,
            # from the simulator's exact body motion (None on the robot)
            "body_acc_true_mean_mps2": None if true is None else true.mean,
            "body_acc_true_std_mps2": None if true is None else true.std,
            "body_acc_true_peak_mps2": None if true is None else true.peak,
            "nan_commands": self.nan_commands,
            "limit_violations": self.limit_violations,
            "step_limited": self.step_limited,
            "velocity_limited": self.velocity_limited,
            "ik_unreachable": self.ik_unreachable,
            "loops": self.loops,
        }
