"""Steering on the paper's courses, the adaptive controller, the reporting seeds the issue
names: the box field walked with turns in its route against the straight one (seeds
2000-2009), and the stairs approached at an angle, turned to face, climbed (seeds 1000-1004).
Realistic sensors and physics, as the experiments (`daisy-experiment`'s trial function)."""

from __future__ import annotations

import pytest

from daisy_runtime.apps.experiment import run_local

from .conftest import CONFIGS

pytestmark = pytest.mark.slow


def _task(config: str, seed: int, experiment: str) -> dict:
    return {
        "experiment": experiment,
        "config": str(CONFIGS / config),
        "controller": "adaptive",
        "seed": seed,
        "duration_s": 150.0,
        "sweep": None,
    }


BOX_SEEDS = range(2000, 2010)
STAIRS_SEEDS = range(1000, 1005)


@pytest.fixture(scope="module")
def runs() -> dict[str, list[dict]]:
    """Every trial of this module in one pool of two workers (the longest, the stairs, first)."""
    tasks = [_task("stairs_route.yaml", s, "stairs") for s in STAIRS_SEEDS]
    tasks += [_task("obstacles_route.yaml", s, "obstacles") for s in BOX_SEEDS]
    tasks += [_task("obstacles.yaml", s, "obstacles") for s in BOX_SEEDS]
    out = [r["summary"] for r in run_local(tasks, workers=2, progress=lambda *a: None)]
    n = len(STAIRS_SEEDS)
    return {"stairs": out[:n], "turning": out[n : n + 10], "straight": out[n + 10 :]}


def test_turns_in_the_box_field_cost_at_most_a_failed_foothold_per_run(runs):
    """Failed footholds with the route's turns (14 deg left, 28 right, 14 left) within 1 per
    run of the straight walk's on the same seeds, every run at the goal, no fall."""
    straight, turning = runs["straight"], runs["turning"]
    mean = lambda rs: sum(r["failed_footholds"] for r in rs) / len(rs)  # noqa: E731
    print(f"failed footholds: straight {mean(straight):.2f}, with turns {mean(turning):.2f}")
    assert all(r["success"] and not r["fell"] for r in straight + turning)
    assert abs(mean(turning) - mean(straight)) <= 1.0
    assert all(abs(r["heading_drift_deg"]) < 5 for r in turning)  # back on the start's heading


def test_the_stairs_approached_at_an_angle_turned_to_and_climbed(runs):
    print(
        "stairs route:", [(r["seed"], r["success"], r["failed_footholds"]) for r in runs["stairs"]]
    )
    assert all(r["success"] and not r["fell"] for r in runs["stairs"])
