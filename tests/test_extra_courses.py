"""The courses beyond the paper's (configs/stairs_steep.yaml, stairs_mixed.yaml,
obstacles_dense.yaml): they load and pass the fit check, are what their comments say, carry the
settings of the paper's course of their kind unchanged, run under `daisy-experiment`, and the
robot stands up and walks onto the first step or into the field without a fall."""

from __future__ import annotations

import logging
from fnmatch import fnmatch

import numpy as np
import pytest

from daisy_runtime.apps import experiment
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.core.robot_model import fit_problems
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.sim.launch import make_sim
from daisy_runtime.sim.terrain import build_terrain

from .conftest import CONFIGS, REPO

# each new course and the paper's course of its kind, whose settings it copies
COURSES = {
    "stairs_steep.yaml": "stairs.yaml",
    "stairs_mixed.yaml": "stairs.yaml",
    "obstacles_dense.yaml": "obstacles.yaml",
}
EXPERIMENT = {"stairs": "stairs", "boxes": "obstacles"}
WALK_S = 20.0  # simulated seconds: the stand-up, then the front feet reach the first step


@pytest.mark.parametrize("name", sorted(COURSES))
def test_each_course_loads_and_passes_the_fit_check(name):
    scenario = load_scenario(CONFIGS / name)  # the entry points' loader: schema and fit check
    assert fit_problems(scenario) == []
    assert scenario.scenario.name == name.removesuffix(".yaml")
    first = (CONFIGS / name).read_text().splitlines()[0]
    assert first.startswith("# "), "the file starts with a comment saying what it is"


def test_the_courses_ship_as_package_data():
    """`daisy-experiment --config` finds them in an installed wheel too (the shipped configs)."""
    tomllib = pytest.importorskip("tomllib")  # Python 3.11 on (the package allows 3.10)
    pyproject = tomllib.loads((REPO / "pyproject.toml").read_text())
    globs = pyproject["tool"]["setuptools"]["package-data"]["daisy_runtime"]
    for name in COURSES:
        assert any(fnmatch(f"configs/{name}", g) for g in globs), name


@pytest.mark.parametrize("name", sorted(COURSES))
def test_only_the_course_differs_from_the_papers(name):
    """Not tuned on: the robot, rates, CPG, controller and sim settings are the paper's course's
    of the same kind; only the terrain's dimensions (and the scenario's name) differ, and on
    the steep flight the tilt watchdog's limit (its slope is 28 deg: stairs_steep.yaml)."""
    ours = load_scenario(CONFIGS / name).model_dump()
    paper = load_scenario(CONFIGS / COURSES[name]).model_dump()
    assert ours["scenario"]["terrain"]["kind"] == paper["scenario"]["terrain"]["kind"]
    assert ours["scenario"]["terrain"] != paper["scenario"]["terrain"]
    for d in (ours, paper):
        del d["scenario"]
    changed = sorted(
        f"{section}.{key}"
        for section in paper
        for key in (paper[section] if isinstance(paper[section], dict) else [None])
        if (ours[section] if key is None else ours[section].get(key))
        != (paper[section] if key is None else paper[section][key])
    )
    allowed = ["safety.tilt_limit_deg"] if name == "stairs_steep.yaml" else []
    assert changed == allowed, f"{name} no longer has {COURSES[name]}'s {changed}: copy them over"


def test_the_steep_flight_has_short_treads_and_high_risers(stairs):
    t = load_scenario(CONFIGS / "stairs_steep.yaml").scenario.terrain
    assert 4 <= len(t.step_heights_m) <= 5
    assert max(t.tread_depths_m) < 0.35  # the issue: treads shorter than 35 cm
    assert min(t.step_heights_m) >= 0.16  # and risers of 16 cm or more
    assert len(set(t.tread_depths_m)) > 1 and len(set(t.step_heights_m)) > 1  # irregular
    # below the riser the paper's comment says the foot's lift clears (about 0.23 m), and no
    # higher than 1 cm above the paper's highest (16 cm), which the robot climbs
    assert max(t.step_heights_m) <= max(stairs.scenario.terrain.step_heights_m) + 0.01
    # every tread keeps at least 0.15 m clear of the dangerous bands at its two edges
    built = build_terrain(t, 0)
    assert min(t.tread_depths_m) - 2 * built.danger_margin_m >= 0.15 - 1e-9
    paper_slope = build_terrain(stairs.scenario.terrain, 0).average_slope_deg
    assert built.average_slope_deg > paper_slope + 5.0  # steeper than the paper's flight


def test_the_mixed_flight_has_other_risers_and_treads(stairs):
    t = load_scenario(CONFIGS / "stairs_mixed.yaml").scenario.terrain
    paper = stairs.scenario.terrain
    assert not set(t.step_heights_m) & set(paper.step_heights_m)  # none of the paper's risers
    assert max(t.tread_depths_m) > max(paper.tread_depths_m)  # longer treads than the paper's
    h = np.asarray(t.step_heights_m)
    assert np.any(np.diff(h) < 0) and np.any(np.diff(h) > 0)  # risers go down as well as up
    assert max(h) <= max(paper.step_heights_m)  # no higher than the robot climbs on the paper's


def test_the_dense_field_has_more_boxes_of_the_papers_size(obstacles):
    dense = load_scenario(CONFIGS / "obstacles_dense.yaml").scenario.terrain
    paper = obstacles.scenario.terrain
    assert dense.boxes_per_m2 > paper.boxes_per_m2
    assert dense.box_size_m == pytest.approx((0.16, 0.095, 0.08))  # Section V's box
    assert dense.area_m == paper.area_m and dense.course_length_m == paper.course_length_m
    for seed in (1, 2, 3):  # it can be placed, and every seed places more boxes
        n_dense, n_paper = (
            len(build_terrain(dense, seed).boxes),
            len(build_terrain(paper, seed).boxes),
        )
        assert n_dense == round(dense.boxes_per_m2 * dense.area_m[0] * dense.area_m[1]) > n_paper


@pytest.mark.parametrize(
    ("experiment_name", "name"),
    [("obstacles", "stairs_steep.yaml"), ("stairs", "obstacles_dense.yaml")],
)
def test_daisy_experiment_refuses_a_course_of_the_other_kind(
    experiment_name, name, tmp_path, capsys
):
    """The experiment scores and reports its own terrain: a course of the other kind exits 2
    before any trial, naming the experiment that runs it."""
    out = tmp_path / "x"
    argv = [experiment_name, "--config", str(CONFIGS / name), "--trials", "1", "--out", str(out)]
    assert experiment.main(argv) == 2
    right = EXPERIMENT[load_scenario(CONFIGS / name).scenario.terrain.kind]
    assert f"daisy-experiment {right} --config" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize("name", sorted(COURSES))
def test_daisy_experiment_accepts_each_course(name):
    """Each course is a course of its experiment's kind, and its report names it."""
    scenario = load_scenario(CONFIGS / name)
    kind = EXPERIMENT[scenario.scenario.terrain.kind]
    assert experiment.course_problem(kind, scenario, CONFIGS / name) is None
    note = experiment.course_note(kind, scenario, CONFIGS / name)
    assert name in note and "not the paper's" in note


def _walk(name: str):
    """WALK_S of the adaptive controller on the course (seed 3): the summary and the world."""
    package_log = logging.getLogger("daisy_runtime")
    level = package_log.level
    package_log.setLevel(logging.CRITICAL)
    try:
        scenario = load_scenario(CONFIGS / name)
        backend = make_sim(scenario, 3)
        runtime = Runtime(
            scenario, backend.drivers, backend.observer, "adaptive", 3, progress=False
        )
        return runtime.run_stepped(WALK_S, backend.world.step_to), backend.world, scenario
    finally:
        package_log.setLevel(level)  # the other tests' log checks in this worker


@pytest.mark.parametrize("name", ["stairs_steep.yaml", "stairs_mixed.yaml"])
def test_the_robot_walks_onto_the_first_step(name):
    summary, world, scenario = _walk(name)
    t = scenario.scenario.terrain
    assert not summary["fell"]
    first = (t.run_up_m, t.run_up_m + t.tread_depths_m[0])
    foot = scenario.robot.geometry.foot_radius_m
    on_first = [
        td
        for td in world.touchdowns
        if first[0] < td.position_m[0] < first[1]
        and abs(td.position_m[2] - foot - t.step_heights_m[0]) < 0.02
    ]
    assert on_first, "no foot landed on the first tread"
    assert not [w for w in summary["safety_events"] if w.get("tripped")]


def test_the_robot_walks_into_the_dense_field():
    summary, world, scenario = _walk("obstacles_dense.yaml")
    assert not summary["fell"]
    assert summary["distance_m"] > 0.3  # walked, not stood
    # feet landed among the boxes: beyond the start disc, where they begin (sim/terrain.py)
    assert sum(td.position_m[0] > 0.7 for td in world.touchdowns) >= 2
    assert not [w for w in summary["safety_events"] if w.get("tripped")]
