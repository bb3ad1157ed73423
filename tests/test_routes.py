"""Steering on the paper's courses, the adaptive controller, the reporting seeds the issue
names: the box field walked with turns in its route against the straight one (seeds
2000-2009), and the stairs approached at an angle, turned to face, climbed (seeds 1000-1004).
Realistic sensors and physics, as the experiments (`daisy-experiment`'s trial function)."""

from __future__ import annotations

import pytest

from daisy_runtime.apps.experiment import run_local

from .conftest import CONFIGS

pytestmark = pytest.mark.slow


def _trials(config: str, seeds, experiment: str, duration_s: float = 150.0) -> list[dict]:
    tasks = [
        {
            "experiment": experiment,
            "config": str(CONFIGS / config),
            "controller": "adaptive",
            "seed": seed,
            "duration_s": duration_s,
            "sweep": None,
        }
        for seed in seeds
    ]
    return [r["summary"] for r in run_local(tasks, workers=2, progress=lambda *a: None)]


def test_turns_in_the_box_field_cost_at_most_a_failed_foothold_per_run():
    """Failed footholds with the route's turns (14 deg left, 28 right, 14 left) within 1 per
    run of the straight walk's on the same seeds, every run at the goal, no fall."""
    seeds = range(2000, 2010)
    straight = _trials("obstacles.yaml", seeds, "obstacles")
    turning = _trials("obstacles_route.yaml", seeds, "obstacles")
    mean = lambda runs: sum(r["failed_footholds"] for r in runs) / len(runs)  # noqa: E731
    print(f"failed footholds: straight {mean(straight):.2f}, with turns {mean(turning):.2f}")
    assert all(r["success"] and not r["fell"] for r in straight + turning)
    assert abs(mean(turning) - mean(straight)) <= 1.0
    assert all(abs(r["heading_drift_deg"]) < 5 for r in turning)  # back on the start's heading


def test_the_stairs_approached_at_an_angle_turned_to_and_climbed():
    runs = _trials("stairs_route.yaml", range(1000, 1005), "stairs")
    print("stairs route:", [(r["seed"], r["success"], r["failed_footholds"]) for r in runs])
    assert all(r["success"] and not r["fell"] for r in runs)
