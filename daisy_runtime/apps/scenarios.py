"""Scenario files as the entry points load them: the schema's validation and the robot model's
fit check (the stance must be reachable within the joint limits), every problem at once."""

from __future__ import annotations

from pathlib import Path

from daisy_runtime.config import ConfigError, Robot, Scenario, load_robot
from daisy_runtime.config import load_scenario as load_unchecked
from daisy_runtime.config.loading import _read_yaml
from daisy_runtime.core.robot_model import fit_problems

CHECKS = (fit_problems,)


def load_scenario(path: str | Path) -> Scenario:
    """A scenario file and its robot file, validated and checked; raises ConfigError."""
    return load_unchecked(path, checks=CHECKS)


def load_config(path: str | Path) -> Scenario | Robot:
    """A scenario file (it has a `robot:` key) or a robot file (it has `geometry:`)."""
    path = Path(path)
    data = _read_yaml(path)
    if "robot" in data:
        return load_scenario(path)
    if "geometry" in data:
        return load_robot(path)
    raise ConfigError(
        [
            f"{path}: (top level): neither a scenario file (needs key 'robot', the robot file) "
            "nor a robot file (needs key 'geometry')"
        ]
    )
