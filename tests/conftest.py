"""Shared fixtures: the repository's configs and the geometry they describe."""

from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend at import: headless machines need EGL (set before any import).
os.environ.setdefault("MUJOCO_GL", "egl")

from pathlib import Path  # noqa: E402

import pytest

from daisy_runtime.config import Scenario, load_robot, load_scenario
from daisy_runtime.core.kinematics import LegGeometry
from daisy_runtime.core.robot_model import leg_geometry

REPO = Path(__file__).resolve().parent.parent
CONFIGS = REPO / "configs"


@pytest.fixture(scope="session")
def stairs() -> Scenario:
    return load_scenario(CONFIGS / "stairs.yaml")


@pytest.fixture(scope="session")
def flat() -> Scenario:
    return load_scenario(CONFIGS / "flat.yaml")


@pytest.fixture(scope="session")
def obstacles() -> Scenario:
    return load_scenario(CONFIGS / "obstacles.yaml")


@pytest.fixture(scope="session")
def robot():
    return load_robot(CONFIGS / "daisy.yaml")


@pytest.fixture(scope="session")
def geom(robot) -> LegGeometry:
    return leg_geometry(robot)


def ideal(scenario):
    """The scenario with the simulator's ideal sensors (exact orientation, Gaussian depth noise
    only): for tests of a mechanism that need exact inputs."""
    return scenario.model_copy(update={"sim": scenario.sim.model_copy(update={"sensors": "ideal"})})
