"""Joint trajectories outside the gait: the stand-up, a re-sync from a limp pose, the one-leg
sweep, and how much of the body the legs carry. Pure functions over (18,) module-order arrays
in rad.

HEBI's Daisy kit stands up in 4.5 s from the measured pose: legs 1, 4 and 5 (tripod A) move
first, through a waypoint half-way where the foot is lifted (shoulder -0.3 rad, elbow -0.15 rad
from the end pose on the kit's left legs; mirrored on the right legs, as module angles are),
then tripod B. Departure from the kit: the kit's tripods each go straight to the standing
stance, so the first tripod alone lifts the body; at this robot's stance (the paper's 0.325 m
height, feet 0.4-0.5 m out) that needs 23.5 N m on an X8-16 shoulder (statics at the first
pose), beyond the 20 N m the kit's gains let its effort loop aim for. Here each tripod sets
its feet down at the stance's x and y but at the sitting height (the kit's sequence, 4.5 s),
and then all six raise the body together (3.5 s more), at most 10.8 N m a shoulder. Each move
is a minimum-jerk blend plus a bump 64 s^3 (1 - s)^3 through the lifted waypoint (zero speed
and acceleration at both ends, as the kit's waypoints).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import (
    LegGeometry,
    actuator_from_paper,
    forward_kinematics,
    leg_plane_ik,
    paper_from_actuator,
)

TRIPOD_A = np.array([True, False, False, True, True, False])  # legs 1, 4, 5 stand first
LIFT_RAD = np.array([0.0, -0.3, -0.15])  # the kit's mid-waypoint offsets (left legs)
RESYNC_HOLD_S = 2.0  # after the modules let go: held where they lie this long, then the rise


@kernel()
def minimum_jerk(s: float) -> float:
    """10 s^3 - 15 s^4 + 6 s^5 on s clipped to [0, 1] (a float)."""
    s = min(max(s, 0.0), 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


@kernel()
def bump(s: float) -> float:
    """64 s^3 (1 - s)^3 on s clipped to [0, 1]: 1 at s = 1/2, zero with its first two
    derivatives at 0 and 1."""
    s = min(max(s, 0.0), 1.0)
    return 64.0 * (s * (1.0 - s)) ** 3


@kernel()
def moves_at(poses, joints, lifts, starts, ends, frac):
    """(18,) rad: from poses[0], each move k that has begun at `frac` (of the whole) takes its
    joints (joints[k], (18,) bool) from poses[k] toward poses[k + 1] by a minimum-jerk blend,
    through a waypoint lifts[k] (18,) above poses[k + 1] half-way; moves over
    [starts[k], ends[k]], in order (a move starts where the one before left its legs)."""
    q = poses[0].copy()
    for k in range(starts.size):
        if frac <= starts[k]:
            break
        s = min((frac - starts[k]) / (ends[k] - starts[k]), 1.0)
        blend, lift = minimum_jerk(s), bump(s)
        a, b = poses[k], poses[k + 1]
        for j in range(q.size):
            if joints[k, j]:
                q[j] = (
                    a[j] + (b[j] - a[j]) * blend + (b[j] + lifts[k, j] - 0.5 * (a[j] + b[j])) * lift
                )
    return q


@dataclass(frozen=True)
class Move:
    """Some legs from one pose to another over [start, end] (fractions of the stand-up), the
    feet carried through a waypoint `lift` (18,) above the end pose half-way."""

    legs: np.ndarray  # (6,) bool
    start: float
    end: float
    lift: np.ndarray

    @cached_property
    def lifting(self) -> bool:
        """The feet pass a lifted waypoint (in the air half-way)."""
        return bool(np.any(self.lift != 0))


@dataclass(frozen=True)
class StandUp:
    """A stand-up from `poses[0]` through one pose per move (18,) rad over `duration_s`."""

    poses: tuple[np.ndarray, ...]
    moves: tuple[Move, ...]
    duration_s: float

    def at(self, t_s: float) -> np.ndarray:
        """(18,) targets t_s after the start (`moves_at`)."""
        return moves_at(*self._arrays, t_s / self.duration_s)

    @cached_property
    def _arrays(self) -> tuple[np.ndarray, ...]:
        """`moves_at`'s poses, joints, lifts, starts and ends."""
        m = self.moves
        return (
            np.array(self.poses, dtype=float),
            np.array([np.repeat(move.legs, 3) for move in m]),
            np.array([move.lift for move in m], dtype=float),
            np.array([move.start for move in m], dtype=float),
            np.array([move.end for move in m], dtype=float),
        )

    def lifted(self, t_s: float) -> np.ndarray:
        """(6,) the legs whose feet are in the air t_s after the start (in a lifting move)."""
        frac = t_s / self.duration_s
        out = np.zeros(6, dtype=bool)
        for move in self.moves:
            if move.start < frac < move.end and move.lifting:
                out |= move.legs
        return out

    @property
    def lift(self) -> np.ndarray:
        return np.max([np.abs(m.lift) for m in self.moves], axis=0)


def sitting_stance(geom: LegGeometry, stance_q: np.ndarray, foot_z_m: float) -> np.ndarray:
    """(18,) the pose with every foot where `stance_q` (18,) puts it in x and y but at height
    foot_z_m (body frame, m): the stance, still sitting."""
    theta = paper_from_actuator(geom, np.reshape(stance_q, (6, 3)))
    l2, l3 = geom.upper_link_m, geom.lower_link_m
    rho = l2 * np.cos(theta[:, 1]) + l3 * np.cos(theta[:, 1] + theta[:, 2] - np.pi)
    dz = foot_z_m - geom.mount_height_m - geom.shoulder_height_m
    t2, t3 = leg_plane_ik(geom, rho, np.full(6, dz))
    return actuator_from_paper(geom, np.stack([theta[:, 0], t2, t3], axis=1)).reshape(-1)


LOAD_TRAVEL_M = 0.01  # feet this far below the chassis carry the whole body


def legs_loaded(
    geom: LegGeometry, q: np.ndarray, foot_radius_m: float, chassis_bottom_m: float
) -> float:
    """How much of the body's weight the legs carry in pose q (18,) rad: as the lowest feet
    reach below the chassis' underside (chassis_bottom_m, body frame z < 0) the chassis lifts
    off and they take it all, over LOAD_TRAVEL_M. Level ground under a level body is assumed
    (the stand-up and the sit-down happen on the ground the robot sits on)."""
    feet = forward_kinematics(geom, paper_from_actuator(geom, np.reshape(q, (6, 3))))
    lowest = float((feet[:, 2] - foot_radius_m).min())
    return minimum_jerk((chassis_bottom_m - lowest) / LOAD_TRAVEL_M)


# the six legs begin to raise the body at this fraction of a stand-up: the first 4.5 s of the
# default 8 s are the kit's two tripod moves (2.25 s each, as the kit's), the last 3.5 s the rise
RISE_START = 4.5 / 8.0


def kit_stand_up(
    geom: LegGeometry, start: np.ndarray, stand: np.ndarray, foot_z_m: float, duration_s: float
) -> StandUp:
    """The stand-up from `start` (18,) rad, sitting, to `stand`: HEBI's two-tripod sequence to
    the stance at the sitting height (feet at foot_z_m, body frame), tripod A then B, then all
    six legs raise the body (from RISE_START of the duration)."""
    sit = sitting_stance(geom, stand, foot_z_m)
    half = np.where(np.repeat(TRIPOD_A, 3), sit, np.asarray(start, float))
    lift = _lift(geom)
    mid = RISE_START / 2
    moves = (
        Move(TRIPOD_A, 0.0, mid, lift),
        Move(~TRIPOD_A, mid, RISE_START, lift),
        Move(np.ones(6, dtype=bool), RISE_START, 1.0, np.zeros(18)),
    )
    return StandUp(
        (np.asarray(start, float), half, sit, np.asarray(stand, float)), moves, float(duration_s)
    )


def kit_sit_down(
    geom: LegGeometry, start: np.ndarray, rest: np.ndarray, foot_z_m: float, duration_s: float
) -> StandUp:
    """The stand-up backwards: all six lower the body from `start` (18,) rad until the chassis
    sits, the feet where they stand; then tripod A, then B, step to the rest pose `rest`."""
    sit = sitting_stance(geom, start, foot_z_m)
    half = np.where(np.repeat(TRIPOD_A, 3), rest, sit)
    lift = _lift(geom)
    low = 1.0 - RISE_START
    moves = (
        Move(np.ones(6, dtype=bool), 0.0, low, np.zeros(18)),
        Move(TRIPOD_A, low, low + RISE_START / 2, lift),
        Move(~TRIPOD_A, low + RISE_START / 2, 1.0, lift),
    )
    return StandUp(
        (np.asarray(start, float), sit, half, np.asarray(rest, float)), moves, float(duration_s)
    )


def _lift(geom: LegGeometry) -> np.ndarray:
    """(18,) the kit's lifted-waypoint offsets, mirrored on the right legs."""
    return (np.asarray(geom.side, float)[:, None] * LIFT_RAD[None, :]).reshape(-1)


def ramp_to(start: np.ndarray, end: np.ndarray, t_s: float, duration_s: float) -> np.ndarray:
    """(18,) a minimum-jerk move from start to end, t_s into a move of duration_s."""
    return start + (end - start) * minimum_jerk(t_s / duration_s)


def leg_sweep(
    centre: np.ndarray, amplitude_rad: np.ndarray, t_s: float, period_s: float
) -> np.ndarray:
    """(18,) the `--legs` sweep: each leg's base joint swings +-amplitude (18,) about `centre`
    (18,) with period_s, starting at the centre with zero speed's ramp-in over one period."""
    envelope = minimum_jerk(t_s / period_s)
    return centre + envelope * amplitude_rad * np.sin(2.0 * np.pi * t_s / period_s)
