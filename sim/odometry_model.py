"""The T265's pose errors with `sim.sensors: realistic`: pure numpy, arrays in and arrays out.

On top of the ideal pose (the simulator's with `sim.odometry_*` noise and drift), per pose:

- drift: the path comes out `drift_per_m` short (each step's displacement scaled by
  1 - drift_per_m), so the error grows as that fraction of the distance travelled;
- relocalisation jumps: at Poisson times, the position (translation only) is offset by
  `jump_m` in a random horizontal direction and stays offset; confidence still High;
- confidence drops: at Poisson times the tracker reports Low (level 1), then delivers no pose
  for a time drawn in `drop_s`; poses resume at High;
- roll and pitch error: a first-order Gauss-Markov process per axis.

`t265_step` returns what the device would deliver: whether a new pose arrives, its tracker
level (0..3 as the SDK's `tracker_confidence`), the position error and the roll and pitch
error. The fake turns the level into the confidence and covariance as the real driver does
(drivers/realsense_conventions.py: tracker_confidence, t265_covariance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from daisy_runtime.config.sim_motion import OdometryRealism

HIGH, LOW = 3, 1  # the SDK's tracker confidence levels (rs_types.h: 0 failed .. 3 high)


@dataclass
class T265State:
    next_jump_s: float
    next_drop_s: float
    drift_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    jump_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    tilt_rad: np.ndarray = field(default_factory=lambda: np.zeros(2))
    drop_until_s: float = -math.inf
    last_true_m: np.ndarray | None = None
    stamp_s: float | None = None
    jumps: int = 0
    drops: int = 0


def _wait(rate_per_s: float, rng: np.random.Generator) -> float:
    return math.inf if rate_per_s <= 0.0 else float(rng.exponential(1.0 / rate_per_s))


def new_t265_state(p: OdometryRealism, rng: np.random.Generator, start_s: float = 0.0) -> T265State:
    """A tracker starting at `start_s`: its first jump and drop drawn; roll and pitch error
    drawn from the stationary distribution."""
    s = T265State(
        next_jump_s=start_s + _wait(p.jump_rate_per_s, rng),
        next_drop_s=start_s + _wait(p.drop_rate_per_s, rng),
    )
    s.tilt_rad = rng.normal(0.0, p.tilt_error_rad, 2)
    return s


def t265_step(
    s: T265State,
    p: OdometryRealism,
    true_position_m: np.ndarray,
    stamp_s: float,
    rng: np.random.Generator,
) -> tuple[bool, int, np.ndarray, np.ndarray]:
    """(pose delivered, tracker level 0..3, position error (3,) m, roll and pitch error (2,)
    rad) of the pose at `stamp_s`, the body truly at `true_position_m`; advances `s`."""
    dt = 0.0 if s.stamp_s is None else max(stamp_s - s.stamp_s, 0.0)
    s.stamp_s = stamp_s
    if s.last_true_m is not None:  # the path comes out short by drift_per_m
        s.drift_m = s.drift_m - p.drift_per_m * (true_position_m - s.last_true_m)
    s.last_true_m = np.array(true_position_m, dtype=float)
    if dt > 0.0:
        a = math.exp(-dt / p.tilt_error_tau_s)
        s.tilt_rad = a * s.tilt_rad + rng.normal(0.0, p.tilt_error_rad * math.sqrt(1 - a * a), 2)
    while stamp_s >= s.next_jump_s:  # relocalised to the wrong place: translation only
        heading = rng.uniform(-math.pi, math.pi)
        s.jump_m = s.jump_m + p.jump_m * np.array([math.cos(heading), math.sin(heading), 0.0])
        s.jumps += 1
        s.next_jump_s += _wait(p.jump_rate_per_s, rng)
    level = HIGH
    if stamp_s >= s.next_drop_s and stamp_s >= s.drop_until_s:
        s.drop_until_s = stamp_s + float(rng.uniform(*p.drop_s))
        s.next_drop_s = s.drop_until_s + _wait(p.drop_rate_per_s, rng)
        s.drops += 1
        level = LOW  # the last pose before the gap reads Low
    elif stamp_s < s.drop_until_s:
        return False, LOW, s.drift_m + s.jump_m, s.tilt_rad.copy()
    return True, level, s.drift_m + s.jump_m, s.tilt_rad.copy()
