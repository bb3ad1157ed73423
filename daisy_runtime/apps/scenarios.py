"""Scenario files as the entry points load them: the schema's validation and the robot model's
fit check (the stance must be reachable within the joint limits), every problem at once."""

from __future__ import annotations

from pathlib import Path

from daisy_runtime.config import Robot, Scenario
from daisy_runtime.config import load_config as load_any
from daisy_runtime.config import load_scenario as load_unchecked
from daisy_runtime.core.robot_model import fit_problems

CHECKS = (fit_problems,)


def load_scenario(path: str | Path) -> Scenario:
    """A scenario file and its robot file, validated and checked; raises ConfigError."""
    return load_unchecked(path, checks=CHECKS)


def load_config(path: str | Path) -> Scenario | Robot:
    """A scenario file, checked, or a robot file; raises ConfigError."""
    return load_any(path, checks=CHECKS)
