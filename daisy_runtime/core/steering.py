"""Steering in joint space: a body twist (forward, sideways, turn) made per-leg strides.

Body frame: x forward, y left, z up; a positive turn is to the left. Each grounded foot moves
relative to the body opposite to the body's motion at that foot, v + w x r_i, over the stance
time T (`stance_s`), so its stride (the ground displacement the stance takes up, positive
backward) is

    forward_i = (v_x - w y_i) T        lateral_i = (v_y + w x_i) T

with (x_i, y_i) the foot at its stroke's centre. The forward stride is Eq. 10-11's stroke
along the leg's track (the sides split down to opposite signs: a turn in place); the lateral
one shifts the track across the stroke during stance and back during the swing (the gait's
`lateral_shift`). The stroke's reach bounds both: |forward_i| <= the scenario's stride s
(cpg.stride_m) walking straight, and in a turn each leg's longer reach STRIDE_MAX_M (the
outer legs stride beyond s; the middle legs, widest apart, bound the turn), and
|lateral_i| <= LATERAL_STRIDE_MAX_M (per leg). The bounds make the limits (`SteeringLimits`) of
a speed: forward s / T, and the turn rate that leaves every forward stride within its bound,
min_i (S_i / T - |v_x|) / |y_i|. Front and rear feet would need a lateral stride for the turn
beyond the bound at the faster rates; it is clipped there (those feet slip a little, the
heading loop on the yaw estimate makes up the rest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# m, per leg (front, front, middle, middle, rear, rear): a track within half of it of d_i plus
# the foothold correction's +-0.06 (controller.max_offset_m) keeps every stroke of +-s within
# the elbow IK's reach (tests/test_steering.py checks it); the middle legs reach less inward,
# the rear legs 0.125; the front legs' 0.17 holds the turn in place's lateral part at speed 1.5
LATERAL_STRIDE_MAX_M = np.array([0.17, 0.17, 0.08, 0.08, 0.12, 0.12])
# m, per leg: the longest forward stroke a turn may give a leg, within the same reach (the
# rear legs reach 0.14 with those margins, the others more; tests/test_steering.py checks
# it); 0.16 on the middle legs sets the turn in place's rate at 0.16 / (T 0.51 m)
STRIDE_MAX_M = np.array([0.16, 0.16, 0.16, 0.16, 0.14, 0.14])


def stride_bounds(stride_m: float) -> np.ndarray:
    """(6,) m: each leg's forward stride bound with the scenario's stride s (m): its reach,
    never less than s."""
    return np.maximum(STRIDE_MAX_M, stride_m)


@dataclass(frozen=True)
class Twist:
    """A body velocity: forward and sideways (m/s, body frame, left positive) and the turn
    (rad/s, left positive)."""

    forward_mps: float = 0.0
    sideways_mps: float = 0.0
    turn_rad_s: float = 0.0


def stance_s(omega0_rad_s: float, duty: float) -> float:
    """How long a foot stands (s): its oscillator turns pi in stance at (1 - duty) / duty
    omega_0 (cpg.py); inf when the CPG stands still."""
    if omega0_rad_s <= 0:
        return math.inf
    return duty * math.pi / ((1.0 - duty) * omega0_rad_s)


@dataclass(frozen=True)
class SteeringLimits:
    """What the strides allow at one CPG frequency: forward and sideways (m/s) alone, and the
    turn rate (rad/s) beside a forward speed (`turn_max`). leg_mps: each leg's stride bound
    over the stance time (m/s); y_abs_m: each foot's |y| (m)."""

    forward_mps: float
    sideways_mps: float
    leg_mps: tuple[float, ...]
    y_abs_m: tuple[float, ...]

    def turn_max(self, forward_mps: float = 0.0) -> float:
        """The turn rate (rad/s) that keeps every leg's forward stride within its bound at
        this forward speed (m/s): the turn in place's at 0."""
        v = abs(forward_mps)
        return max(float(np.min((np.array(self.leg_mps) - v) / np.array(self.y_abs_m))), 0.0)

    def forward_beside(self, turn_rad_s: float) -> float:
        """The fastest forward speed (m/s) this turn rate (rad/s) leaves: every leg's
        |v_x| + |w| |y_i| within its bound, v_x within the forward limit."""
        w = abs(turn_rad_s)
        room = float(np.min(np.array(self.leg_mps) - w * np.array(self.y_abs_m)))
        return max(min(self.forward_mps, room), 0.0)

    def arc_forward_max(self, radius_m: float) -> float:
        """The fastest forward speed (m/s) on an arc of this radius (m): each leg's
        v (1 + |y_i| / R) within its bound, v within the forward limit."""
        r = abs(radius_m)
        legs = float(np.min(np.array(self.leg_mps) / (1.0 + np.array(self.y_abs_m) / r)))
        return min(self.forward_mps, legs)


def steering_limits(
    stride_m: float, feet_xy_m: np.ndarray, omega0_rad_s: float, duty: float
) -> SteeringLimits:
    """The limits at CPG frequency omega0_rad_s and duty factor `duty`, for strokes of
    stride_m (m) walking straight (`stride_bounds` in a turn) with feet at feet_xy_m (6, 2) (m,
    body frame, stroke centres)."""
    t = stance_s(omega0_rad_s, duty)
    y_abs = tuple(float(y) for y in np.abs(feet_xy_m[:, 1]))
    if not math.isfinite(t):
        return SteeringLimits(0.0, 0.0, (0.0,) * 6, y_abs)
    legs = tuple(float(b) / t for b in stride_bounds(stride_m))
    return SteeringLimits(stride_m / t, float(LATERAL_STRIDE_MAX_M.min()) / t, legs, y_abs)


def stroke_centres_xy(geom, stance) -> np.ndarray:
    """(6, 2) body-frame x, y (m) of each foot at its nominal stroke's centre, from a
    `LegGeometry` and a `StanceGeometry` (the track frame's u runs backward from the joint-1
    axis: x = base x - u)."""
    u_centre = stance.u_back_m - 0.5 * stance.stride_m
    return np.stack([geom.base_xy_m[:, 0] - u_centre, stance.track_y_m], axis=1)


def leg_strides(
    twist: Twist, feet_xy_m: np.ndarray, omega0_rad_s: float, duty: float, stride_m: float
) -> tuple[np.ndarray, np.ndarray, bool]:
    """(forward (6,), lateral (6,), clipped): the strides (m, positive backward and
    rightward: what the stance takes up) of a twist, with the scenario's stride s = stride_m
    (m). The turn's lateral part is clipped to LATERAL_STRIDE_MAX_M with the sideways one (by
    design: front and rear feet slip there); a forward stride beyond its leg's bound
    (`stride_bounds`: a twist beyond this gait's limits) is clipped too, and says so
    (`clipped`)."""
    t = stance_s(omega0_rad_s, duty)
    if not math.isfinite(t):
        return np.zeros(6), np.zeros(6), False
    x, y = feet_xy_m[:, 0], feet_xy_m[:, 1]
    forward = (twist.forward_mps - twist.turn_rad_s * y) * t
    lateral = (twist.sideways_mps + twist.turn_rad_s * x) * t
    # a hair of slack: limits computed at this gait give strides of s up to rounding
    bound = stride_bounds(stride_m)
    clipped = bool(np.any(np.abs(forward) > bound * (1 + 1e-9)))
    forward = np.clip(forward, -bound, bound)
    return forward, np.clip(lateral, -LATERAL_STRIDE_MAX_M, LATERAL_STRIDE_MAX_M), clipped


def clamp_twist(twist: Twist, limits: SteeringLimits) -> tuple[Twist, list[str]]:
    """The twist within the limits, and what was clamped (for a log line): forward and
    sideways each to their bound, then the turn to what the forward speed leaves."""
    said = []
    fwd = float(np.clip(twist.forward_mps, -limits.forward_mps, limits.forward_mps))
    if fwd != twist.forward_mps:
        said.append(f"forward_mps {twist.forward_mps:+.4f} -> {fwd:+.4f}")
    side = float(np.clip(twist.sideways_mps, -limits.sideways_mps, limits.sideways_mps))
    if side != twist.sideways_mps:
        said.append(f"sideways_mps {twist.sideways_mps:+.4f} -> {side:+.4f}")
    bound = limits.turn_max(fwd)
    turn = float(np.clip(twist.turn_rad_s, -bound, bound))
    if turn != twist.turn_rad_s:
        said.append(f"turn_rad_s {twist.turn_rad_s:+.4f} -> {turn:+.4f}")
    return Twist(fwd, side, turn), said


def resolve_twist(
    forward_mps: float | None,
    sideways_mps: float,
    turn_rad_s: float,
    radius_m: float | None,
    limits: SteeringLimits,
) -> tuple[Twist, list[str]]:
    """The twist a command asks for, within the limits, and what was clamped. forward_mps
    None: as fast as the turn leaves (`forward_beside`), or as the arc allows; an arc
    (radius_m, m, > 0 left) keeps its radius when its speed is clamped."""
    if radius_m is None:
        if forward_mps is None:
            forward_mps = limits.forward_beside(turn_rad_s)
        return clamp_twist(Twist(forward_mps, sideways_mps, turn_rad_s), limits)
    fastest = limits.arc_forward_max(radius_m)
    said = []
    if forward_mps is None:
        forward_mps = fastest
    elif abs(forward_mps) > fastest:
        said.append(
            f"forward_mps {forward_mps:+.4f} -> {math.copysign(fastest, forward_mps):+.4f} "
            f"(radius_m {radius_m:g})"
        )
        forward_mps = math.copysign(fastest, forward_mps)
    twist, more = clamp_twist(Twist(forward_mps, sideways_mps, forward_mps / radius_m), limits)
    return twist, said + more
