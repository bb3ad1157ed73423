"""Teleoperation: the operator's commands, their expiry, and what they do to the gait.

A `TeleopCommand` carries its time stamp (the runtime's clock, s). A source (`TeleopSource`:
a scripted route here, the terminal's keys in cli.py, HEBI's Mobile IO in drivers/mobile_io.py)
hands over its newest; only the newest counts, and one older than `expiry_s` means stop walking
and hold (`effective`): a stale command is never replayed.

What a command does (`gait_reference.TeleopModulation`, then the gait's `set_reference`):

- speed (a fraction of the scenario's nominal speed, within [0, SPEED_MAX]) scales the CPG's
  frequency omega_0 (Eq. 3): the stride stays the paper's;
- the twist (forward, sideways, turn or an arc's radius) steers in joint space
  (core/steering.py): per-leg forward strides split between the sides down to opposite signs
  (a turn in place) and lateral strides that shift each track across its stroke in stance,
  each leg taking its new strides at its next lift-off, so a grounded foot never slides; the
  limits follow from the stroke, the gait and the speed; a heading loop on the IMU's yaw
  (`HeadingHold`) makes up what the model misses and holds the heading when walking straight;
  foothold corrections (dX, dY) shift strokes on top of it as before;
- gait (tripod, tetrapod, wave) ramps the Kuramoto phase matrix (Eq. 4) and the duty factor
  (cpg.py: 1/2, 2/3, 5/6) to the new gait's along `gaits.transition` (through patterns that
  keep the support; `GaitRamp`), starting at the next touchdown: the phases walk over smoothly
  instead of being yanked. A swing takes the same time in every gait, so the slower gaits walk
  slower: a tetrapod at 1/2 and a wave at 1/5 of the tripod's speed at the same omega_0;
- body height (within BODY_HEIGHT_RANGE_M of cpg.body_height_m, ramped at
  BODY_HEIGHT_RATE_MPS): the ground level c_y and the level-stance foot height of Eq. 15's
  stance at that height;
- walk false, or an expired command: hold, every joint where it is, the CPG paused; a fresh
  walking command resumes from the same phases.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, replace
from typing import Protocol

from daisy_runtime.core.gaits import lag_steps, transition
from daisy_runtime.messages import (  # noqa: F401 (the command and its limits)
    BODY_HEIGHT_RANGE_M,
    SPEED_MAX,
    TELEOP_GAITS,
    TeleopCommand,
)

GAIT_RAMP_S = 4.0  # a gait change moves the phase lags over this long
# and the duty factor over this long per 1/6: a duty change moves the locking phases of legs at
# different psi by up to 2 pi x the change (cpg.py), and the coupling that catches up speeds
# the swings: ramped faster, an elbow goes past its speed limit
GAIT_RAMP_PER_SIXTH_S = 4.0
BODY_HEIGHT_RATE_MPS = 0.02  # and moving at most this fast


@dataclass(frozen=True)
class GaitRamp:
    """A gait change under way: `gaits.transition`'s waypoints from `start_s` on, each segment
    GAIT_RAMP_S (lags) or GAIT_RAMP_PER_SIXTH_S per 1/6 of duty factor long."""

    points: tuple  # ((lags (6,), duty), ...), the start first
    start_s: float

    @classmethod
    def between(cls, gait_from: str, gait_to: str, start_s: float) -> GaitRamp:
        return cls(tuple(transition(gait_from, gait_to)), start_s)

    @staticmethod
    def segment_s(p, q) -> float:
        if abs(q[1] - p[1]) > 1e-9:
            return GAIT_RAMP_PER_SIXTH_S * abs(q[1] - p[1]) * 6.0
        return GAIT_RAMP_S

    def at(self, t_s: float) -> tuple:
        """(lags (6,), duty, done) at time t_s."""
        elapsed = t_s - self.start_s
        for p, q in itertools.pairwise(self.points):
            length = self.segment_s(p, q)
            if elapsed < length:
                k = max(elapsed, 0.0) / length
                return p[0] + k * lag_steps(p[0], q[0]), p[1] + k * (q[1] - p[1]), False
            elapsed -= length
        return self.points[-1][0], self.points[-1][1], True


HOLD = TeleopCommand(stamp_s=-math.inf, walk=False)


class TeleopSource(Protocol):
    """Where commands come from; `latest(now_s)` is the newest, or None before the first."""

    name: str

    def latest(self, now_s: float) -> TeleopCommand | None: ...


def clamped(cmd: TeleopCommand) -> tuple[TeleopCommand, list[str]]:
    """The command's speed and body height within their bounds, and what was clamped (for a
    log line); the twist's limits depend on the speed (the teleop task: core/steering.py)."""
    said = []
    speed = min(max(cmd.speed, 0.0), SPEED_MAX)
    if speed != cmd.speed:
        said.append(f"speed {cmd.speed:g} -> {speed:g}")
    height = cmd.body_height_m
    if height is not None and abs(height) > BODY_HEIGHT_RANGE_M:
        height = math.copysign(BODY_HEIGHT_RANGE_M, height)
        said.append(f"body height {cmd.body_height_m:+g} -> {height:+g} m")
    return replace(cmd, speed=speed, body_height_m=height), said


def effective(
    cmd: TeleopCommand | None, now_s: float, expiry_s: float
) -> tuple[TeleopCommand, bool]:
    """The command to act on now and whether it expired: none yet or too old -> hold."""
    if cmd is None:
        return HOLD, False
    if now_s - cmd.stamp_s > expiry_s:
        return HOLD, True
    return cmd, False


HEADING_KP = 0.3  # 1/s: heading error -> extra turn rate (the strides answer half a cycle late)
HEADING_ERROR_MAX = 0.1  # rad: the error the correction acts on is clipped (0.2 overshot 11 deg)
# rad: the target runs at most this far ahead of the measured heading: a turn the strides could
# not keep up with is finished afterwards, up to this much, never wound up further (the strides
# answer up to a cycle late: speed 1.5's turn in place lags by 0.7 rad; 0.6 lost 5 deg of it)
HEADING_LEAD_MAX = 1.0


@dataclass
class HeadingHold:
    """Closes the loop on heading: the commanded rate integrates into a target heading, and
    the rate sent to the strides is the command plus HEADING_KP x the error to the measured
    heading (the IMU's yaw), the error clipped to HEADING_ERROR_MAX. The stride model
    (core/steering.py) alone turns slower than commanded (front and rear feet slip where their
    lateral stride is clipped, and a tripod pushes with 2 legs on one side, 1 on the other),
    and walking straight it drifts; with the loop, the route is followed. While the strides
    saturate the target keeps what was asked (a 90 degree turn ends at 90 degrees), up to
    HEADING_LEAD_MAX ahead."""

    target_rad: float | None = None
    last_s: float | None = None

    def rate(self, t_s: float, commanded: float, yaw_rad: float | None, walking: bool) -> float:
        if yaw_rad is None or not walking:
            self.target_rad, self.last_s = None, None  # re-anchor when walking resumes
            return commanded
        if self.target_rad is None:
            self.target_rad, self.last_s = yaw_rad, t_s
        self.target_rad += commanded * (t_s - self.last_s)
        self.last_s = t_s
        lead = math.remainder(self.target_rad - yaw_rad, 2 * math.pi)
        if abs(lead) > HEADING_LEAD_MAX:  # stuck, or far behind: do not wind up further
            lead = math.copysign(HEADING_LEAD_MAX, lead)
            self.target_rad = yaw_rad + lead
        error = min(max(lead, -HEADING_ERROR_MAX), HEADING_ERROR_MAX)
        return commanded + HEADING_KP * error


class ScriptedRoute:
    """A route from the scenario's `teleop.route`: each step from `at_s` on, freshly stamped
    at every read (a script does not go stale), until a step with `silent: true`: from then
    on the source says nothing new, as a lost link would."""

    name = "scripted"

    def __init__(self, steps):
        self.steps = sorted(steps, key=lambda s: s.at_s)
        self._last: TeleopCommand | None = None

    def latest(self, now_s: float) -> TeleopCommand | None:
        step = None
        for s in self.steps:
            if s.at_s <= now_s + 1e-9:
                step = s
        if step is None:
            return None
        if step.silent:
            return self._last  # the newest it ever gave: it will expire
        self._last = TeleopCommand(
            stamp_s=now_s,
            walk=step.walk,
            speed=step.speed,
            forward_mps=step.forward_mps,
            sideways_mps=step.sideways_mps,
            turn_rad_s=step.turn_rad_s,
            radius_m=step.radius_m,
            gait=step.gait,
            body_height_m=step.body_height_m,
        )
        return self._last


def scripted_source(scenario) -> ScriptedRoute | None:
    """The scenario's scripted route as a source (None unless `teleop.source: scripted`)."""
    if scenario.teleop.source != "scripted":
        return None
    return ScriptedRoute(scenario.teleop.route)


TURN_STEP_RAD_S = 0.02  # a turn key's step (rad/s); the teleop task clamps to the limit
SIDEWAYS_STEP_MPS = 0.005  # a sideways key's step (m/s)
FORWARD_STEP_MPS = 0.01  # a forward or backward key's step (m/s)
KEY_TWIST_MAX = 1.0  # the keys stop adding beyond this (m/s or rad/s); the task clamps far below

KEYS = {
    " ": "walk or stop",
    "w": "faster cadence (+0.25 x)",
    "s": "slower cadence (-0.25 x)",
    "a": f"turn left (+{TURN_STEP_RAD_S:g} rad/s)",
    "d": f"turn right (-{TURN_STEP_RAD_S:g} rad/s)",
    "j": f"sideways left (+{SIDEWAYS_STEP_MPS:g} m/s)",
    "l": f"sideways right (-{SIDEWAYS_STEP_MPS:g} m/s)",
    "i": f"forward (+{FORWARD_STEP_MPS:g} m/s)",
    "k": f"backward (-{FORWARD_STEP_MPS:g} m/s)",
    "o": "forward as fast as the turn leaves",
    "q": "straight: no turn, no sideways",
    "r": "body up (+0.01 m)",
    "f": "body down (-0.01 m)",
    "1": "tripod",
    "2": "tetrapod",
    "3": "wave",
}


def _stepped(value: float, step: float) -> float:
    return round(min(max(value + step, -KEY_TWIST_MAX), KEY_TWIST_MAX), 6)


class KeyboardTeleop:
    """The terminal's keys (`daisy-run --teleop keyboard`): each key changes the command (KEYS);
    the terminal reader calls `heartbeat` while it runs, which stamps the command fresh, so the
    runtime holds the robot as soon as the reader stops (a closed terminal, a dead thread)."""

    name = "keyboard"

    def __init__(self):
        self._cmd = TeleopCommand(stamp_s=-math.inf, walk=False)

    def on_key(self, key: str, now_s: float) -> None:
        c = self._cmd
        if key == " ":
            c = replace(c, walk=not c.walk)
        elif key in ("w", "s"):
            c = replace(
                c, speed=min(max(c.speed + (0.25 if key == "w" else -0.25), 0.0), SPEED_MAX)
            )
        elif key in ("a", "d"):
            step = TURN_STEP_RAD_S if key == "a" else -TURN_STEP_RAD_S
            c = replace(c, turn_rad_s=_stepped(c.turn_rad_s, step))
        elif key in ("j", "l"):
            step = SIDEWAYS_STEP_MPS if key == "j" else -SIDEWAYS_STEP_MPS
            c = replace(c, sideways_mps=_stepped(c.sideways_mps, step))
        elif key in ("i", "k"):
            step = FORWARD_STEP_MPS if key == "i" else -FORWARD_STEP_MPS
            c = replace(c, forward_mps=_stepped(c.forward_mps or 0.0, step))
        elif key == "o":
            c = replace(c, forward_mps=None)
        elif key == "q":
            c = replace(c, turn_rad_s=0.0, sideways_mps=0.0)
        elif key in ("r", "f"):
            h = (c.body_height_m or 0.0) + (0.01 if key == "r" else -0.01)
            c = replace(
                c, body_height_m=round(min(max(h, -BODY_HEIGHT_RANGE_M), BODY_HEIGHT_RANGE_M), 6)
            )
        elif key in ("1", "2", "3"):
            c = replace(c, gait=TELEOP_GAITS[int(key) - 1])
        else:
            return
        self._cmd = replace(c, stamp_s=now_s)

    def heartbeat(self, now_s: float) -> None:
        self._cmd = replace(self._cmd, stamp_s=now_s)

    def latest(self, now_s: float) -> TeleopCommand | None:
        return self._cmd if self._cmd.stamp_s > -math.inf else None
