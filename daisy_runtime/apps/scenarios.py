"""Scenario files as the entry points load them: the schema's validation and the robot model's
fit check (the stance must be reachable within the joint limits), every problem at once."""

from __future__ import annotations

from pathlib import Path

from daisy_runtime.config import Robot, Scenario
from daisy_runtime.config import load_config as load_any
from daisy_runtime.config import load_scenario as load_unchecked
from daisy_runtime.core.robot_model import fit_problems
from daisy_runtime.core.steering import resolve_twist
from daisy_runtime.runtime.gait_reference import Steering


def route_problems(scenario: Scenario) -> list[str]:
    """Every scripted route step whose twist is beyond the strides' limits at its speed and
    gait (core/steering.py), naming the step and the key."""
    route = scenario.teleop.route
    if not route:
        return []
    steering, gait, out = Steering.of(scenario), scenario.cpg.gait, []
    for i, step in sorted(enumerate(route), key=lambda item: item[1].at_s):
        gait = step.gait or gait
        limits = steering.limits(step.speed, gait)
        _, said = resolve_twist(
            step.forward_mps, step.sideways_mps, step.turn_rad_s, step.radius_m, limits
        )
        if said and step.walk and step.speed > 0:
            out.append(
                f"teleop.route[{i}] (at_s {step.at_s:g}): beyond the strides' limits at speed "
                f"{step.speed:g} ({gait}: forward {limits.forward_mps:.4f} m/s, sideways "
                f"{limits.sideways_mps:.4f} m/s, turn {limits.turn_max():.4f} rad/s in place): "
                + "; ".join(said)
            )
    return out


CHECKS = (fit_problems, route_problems)


def load_scenario(path: str | Path) -> Scenario:
    """A scenario file and its robot file, validated and checked; raises ConfigError."""
    return load_unchecked(path, checks=CHECKS)


def load_config(path: str | Path) -> Scenario | Robot:
    """A scenario file, checked, or a robot file; raises ConfigError."""
    return load_any(path, checks=CHECKS)
