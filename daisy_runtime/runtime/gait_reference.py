"""The teleop task: an operator's command made a `GaitReference` for the gait.

The newest command counts, an expired one holds (the teleop watchdog says so once); a
command beyond the limits is clamped with a log line (the steering limits follow from the
strides at the command's speed and the gait: core/steering.py); the walk command's rising
edge is the go. While walking, the heading loop sets the turn rate, the command's speed
becomes the CPG frequency, its body height a ramp at BODY_HEIGHT_RATE_MPS, walk false or
zero speed a hold; the twist and the gait are passed on (the gait splits the strides and
times the gait change to its touchdowns).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.core.gaits import duty_factor
from daisy_runtime.core.locomotion import nominal_stance
from daisy_runtime.core.robot_model import leg_geometry
from daisy_runtime.core.steering import (
    SteeringLimits,
    Twist,
    resolve_twist,
    steering_limits,
    stroke_centres_xy,
)
from daisy_runtime.messages import TeleopCommand
from daisy_runtime.ports import GaitReference
from daisy_runtime.runtime.safety import Watchdogs
from daisy_runtime.runtime.teleop import BODY_HEIGHT_RATE_MPS, HeadingHold, clamped, effective

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Steering:
    """A scenario's steering geometry: the nominal stride s (m), the feet at their strokes'
    centres (6, 2) (m, body frame), the nominal CPG frequency (rad/s) and gait."""

    stride_m: float
    feet_xy_m: np.ndarray
    omega0_rad_s: float
    gait: str

    @classmethod
    def of(cls, scenario: Scenario) -> Steering:
        cpg = scenario.cpg
        geom = leg_geometry(scenario.robot)
        feet = stroke_centres_xy(geom, nominal_stance(geom, cpg))
        return cls(float(cpg.stride_m), feet, float(cpg.omega0_rad_s), cpg.gait)

    def limits(self, speed: float, gait: str | None = None) -> SteeringLimits:
        """The limits at this speed (x the nominal CPG frequency) in this gait (None: the
        scenario's)."""
        duty = duty_factor(gait or self.gait)
        return steering_limits(self.stride_m, self.feet_xy_m, self.omega0_rad_s * speed, duty)


class TeleopModulation:
    """The reference from each command; it holds the body-height ramp.

    nominal_omega_rad_s and nominal_height_m are the scenario's (cpg.omega0_rad_s,
    cpg.body_height_m): speed 1 and a body-height offset of 0."""

    def __init__(self, nominal_omega_rad_s: float, nominal_height_m: float):
        self.nominal_omega_rad_s = float(nominal_omega_rad_s)
        self.nominal_height_m = float(nominal_height_m)
        self.body_height_m = float(nominal_height_m)
        self._last_t: float | None = None

    def reference(self, cmd: TeleopCommand, twist: Twist, t_s: float) -> GaitReference:
        """The gait's reference for `cmd` at t_s (s), walking `twist` (within its limits)."""
        # the height ramps by at most its rate over the time since the last call (a task
        # period; never more, so a long hold is not made up in one step)
        dt = min(t_s - self._last_t, 0.1) if self._last_t is not None else 0.1
        self._last_t = t_s
        omega = self.nominal_omega_rad_s * cmd.speed
        holding = not cmd.walk or cmd.speed <= 0.0
        if not holding:
            wanted = self.nominal_height_m + (cmd.body_height_m or 0.0)
            if abs(wanted - self.body_height_m) > 1e-6:
                step = BODY_HEIGHT_RATE_MPS * dt
                change = float(np.clip(wanted - self.body_height_m, -step, step))
                self.body_height_m = self.body_height_m + change
        return GaitReference(
            holding=holding,
            omega0_rad_s=omega,
            forward_mps=twist.forward_mps,
            sideways_mps=twist.sideways_mps,
            turn_rad_s=twist.turn_rad_s,
            body_height_m=self.body_height_m,
            gait=cmd.gait,
        )


class TeleopTask:
    """The operator's commands at the supervisor's rate. `update` returns (go, reference):
    go when the walk command turns on (taken once standing), the reference while walking."""

    def __init__(self, scenario: Scenario, source_name: str, watchdogs: Watchdogs):
        self.expiry_s = scenario.teleop.expiry_s
        self.source_name = source_name
        self.watchdogs = watchdogs
        self.modulation = TeleopModulation(scenario.cpg.omega0_rad_s, scenario.cpg.body_height_m)
        self.heading = HeadingHold()
        self.steering = Steering.of(scenario)
        self.first_s: float | None = None  # when the first command was seen
        self._last_clamped: TeleopCommand | None = None
        self._walk_was_on = False  # the operator's last walk command (a go is its rising edge)

    def update(
        self,
        t_s: float,
        cmd: TeleopCommand | None,
        walking: bool,
        yaw_rad: float | None,
        gait: str | None = None,
    ) -> tuple[bool, GaitReference | None]:
        """cmd: the newest command (None: none yet); walking: the gait walks; yaw_rad: the
        IMU's yaw (None: no IMU sample); gait: the gait walking now (None: the scenario's)."""
        if cmd is not None and self.first_s is None:
            self.first_s = t_s
        eff, expired = effective(cmd, t_s, self.expiry_s)
        age = t_s - cmd.stamp_s if cmd is not None else float("inf")
        event = self.watchdogs.teleop(t_s, expired, age)
        if event is not None:
            level = logging.ERROR if event.tripped else logging.WARNING
            log.log(
                level,
                "t=%.2f s: teleop watchdog (%s): %s: %s",
                t_s,
                self.source_name,
                event.detail,
                event.reaction,
            )
        eff, clamped_said = clamped(eff)
        # the slower of the gait walking and the one asked for: a gait change ramps between
        limits = self.steering.limits(eff.speed, _slower(gait, eff.gait, self.steering.gait))
        twist, said = resolve_twist(
            eff.forward_mps, eff.sideways_mps, eff.turn_rad_s, eff.radius_m, limits
        )
        clamped_said += said
        if clamped_said and eff != self._last_clamped:
            log.warning("t=%.2f s: teleop command clamped: %s", t_s, "; ".join(clamped_said))
        self._last_clamped = eff
        on = eff.walk and eff.speed > 0
        # a walk command left on after a re-sync is not a new go (the operator turns it off
        # and on again), nor is one that comes back with a link that dropped
        go = on and not self._walk_was_on
        if not expired:
            self._walk_was_on = on
        if not walking:
            return go, None
        rate = self.heading.rate(t_s, twist.turn_rad_s, yaw_rad, on)
        # the loop's correction saturates at the strides' limit (the operator's turn was
        # already held within it, with a log line)
        bound = limits.turn_max(twist.forward_mps)
        twist = Twist(twist.forward_mps, twist.sideways_mps, float(np.clip(rate, -bound, bound)))
        return go, self.modulation.reference(eff, twist, t_s)


def _slower(walking: str | None, asked: str | None, default: str) -> str:
    """Of the gait walking and the one asked for, the one with the larger duty factor (the
    longer stance: the smaller limits)."""
    gaits = [g for g in (walking, asked) if g is not None] or [default]
    return max(gaits, key=duty_factor)
