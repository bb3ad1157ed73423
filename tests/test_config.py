"""Config validation: good files load; bad files fail with ALL errors, each naming file and key."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from daisy_runtime.apps.cli import main
from daisy_runtime.apps.scenarios import load_config, load_scenario
from daisy_runtime.config import ConfigError
from daisy_runtime.config.names import GAIT_NAMES, SHIPPED_DANGER_FIELDS

from .conftest import CONFIGS

SCENARIOS = ["flat.yaml", "obstacles.yaml", "stairs.yaml"]


def read(name: str) -> dict:
    return yaml.safe_load((CONFIGS / name).read_text())


def write_pair(tmp: Path, scenario: dict, robot: dict | None = None) -> Path:
    """A scenario and its robot file (and the gains file it names) in tmp; returns the
    scenario path."""
    (tmp / "gains").mkdir(exist_ok=True)
    (tmp / "gains" / "daisy_gains.xml").write_text(
        (CONFIGS / "gains" / "daisy_gains.xml").read_text()
    )
    (tmp / "daisy.yaml").write_text(
        yaml.safe_dump(robot if robot is not None else read("daisy.yaml"))
    )
    path = tmp / "scenario.yaml"
    path.write_text(yaml.safe_dump(scenario))
    return path


def problems_of(path: Path) -> list[str]:
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    return info.value.problems


@pytest.mark.parametrize("name", SCENARIOS)
def test_repository_scenarios_load_with_their_robot(name):
    cfg = load_scenario(CONFIGS / name)
    assert cfg.robot.name == "daisy"
    assert cfg.robot_file == "daisy.yaml"
    assert cfg.rates.base_rate_hz == 50 and cfg.rates.foothold_rate_hz == 10
    assert cfg.scenario.name == name.removesuffix(".yaml")


def test_models_are_frozen():
    cfg = load_scenario(CONFIGS / "stairs.yaml")
    with pytest.raises(ValidationError, match="frozen"):
        cfg.cpg.stride_m = 1.0  # type: ignore[misc]


def set_key(d: dict, dotted: str, value):
    keys = dotted.split(".")
    for k in keys[:-1]:
        d = d[k]
    d[keys[-1]] = value


def del_key(d: dict, dotted: str):
    keys = dotted.split(".")
    for k in keys[:-1]:
        d = d[k]
    del d[keys[-1]]


# (description, which file, mutation, expected fragments of one problem line)
SCENARIO_CASES = [
    ("unknown key", lambda s: set_key(s, "cpg.strid_m", 0.1), ["cpg.strid_m", "unknown key"]),
    (
        "string for a number",
        lambda s: set_key(s, "rates.base_rate_hz", "fifty"),
        ["rates.base_rate_hz", "number"],
    ),
    ("boolean for a number", lambda s: set_key(s, "cpg.alpha", True), ["cpg.alpha", "number"]),
    (
        "negative stride",
        lambda s: set_key(s, "cpg.stride_m", -0.1),
        ["cpg.stride_m", "greater than 0"],
    ),
    (
        "rate not dividing 50 Hz",
        lambda s: set_key(s, "rates.foothold_rate_hz", 7),
        ["rates", "foothold_rate_hz = 7", "whole number"],
    ),
    (
        "rate above the base",
        lambda s: set_key(s, "rates.map_rate_hz", 100),
        ["rates", "map_rate_hz = 100"],
    ),
    (
        "per-leg list too short",
        lambda s: set_key(s, "cpg.c_x0_deg", [0, 0, 0, 0, 0]),
        ["cpg.c_x0_deg", "at least 6"],
    ),
    (
        "per-leg value out of range",
        lambda s: set_key(s, "cpg.c_x0_deg", [0, 0, 95, 0, 0, 0]),
        ["cpg.c_x0_deg[2]", "less than or equal to 80"],
    ),
    (
        "track on the wrong side",
        lambda s: set_key(s, "cpg.track_y_m", [0.4, 0.4, 0.5, -0.5, 0.3, -0.3]),
        ["cpg.track_y_m", "legs [2]"],
    ),
    ("unknown gait", lambda s: set_key(s, "cpg.gait", "gallop"), ["cpg.gait", "tripod"]),
    (
        "missing controller",
        lambda s: del_key(s, "controller"),
        ["controller", "required key is missing"],
    ),
    (
        "unknown field kind",
        lambda s: set_key(s, "controller.field", "curvature"),
        ["controller.field", "registered fields"],
    ),
    (
        "unknown terrain",
        lambda s: set_key(s, "scenario.terrain.kind", "lava"),
        ["scenario.terrain", "lava"],
    ),
    (
        "treads do not match steps",
        lambda s: set_key(s, "scenario.terrain.tread_depths_m", [0.4, 0.4]),
        ["scenario.terrain", "one tread per step"],
    ),
    (
        "map not whole cells",
        lambda s: set_key(s, "map", {"size_m": 3.0, "resolution_m": 0.07}),
        ["map", "whole number"],
    ),
    ("missing robot file key", lambda s: del_key(s, "robot"), ["robot: required key is missing"]),
    (
        "the loader's own key",
        lambda s: set_key(s, "robot_file", "x.yaml"),
        ["robot_file: unknown key"],
    ),
    (
        "robot file does not exist",
        lambda s: set_key(s, "robot", "nowhere.yaml"),
        ["nowhere.yaml", "cannot read", "named by"],
    ),
    (
        "unreachable stance",
        lambda s: set_key(s, "cpg.track_y_m", [1.2, -1.2, 1.2, -1.2, 1.2, -1.2]),
        ["cpg", "out of the leg's reach"],
    ),
    (
        "stance outside joint limits",
        lambda s: set_key(s, "cpg.c_x0_deg", [40, -30, 0, 0, 15, 15]),
        ["cpg", "joint limits of leg 1 joint 1"],
    ),
]


@pytest.mark.parametrize("case", SCENARIO_CASES, ids=[c[0] for c in SCENARIO_CASES])
def test_bad_scenario_files(tmp_path, case):
    _, mutate, fragments = case
    scenario = read("stairs.yaml")
    mutate(scenario)
    path = write_pair(tmp_path, scenario)
    problems = problems_of(path)
    matching = [p for p in problems if all(f in p for f in fragments)]
    assert matching, f"no problem line contains {fragments}: {problems}"
    assert all(str(tmp_path) in p for p in problems), "every line names its file"


ROBOT_CASES = [
    (
        "zero link",
        lambda r: set_key(r, "geometry.upper_link_m", 0),
        ["geometry.upper_link_m", "greater than 0"],
    ),
    (
        "leg on the wrong side",
        lambda r: set_key(r, "geometry.mount_angle_deg", [-30, 30, 90, -90, 150, -150]),
        ["geometry.mount_angle_deg", "legs [1, 2]"],
    ),
    (
        "duplicate module name",
        lambda r: r["hebi"]["module_names"].__setitem__(3, "L1_J1_base"),
        ["hebi.module_names", "L1_J1_base"],
    ),
    (
        "17 module names",
        lambda r: r["hebi"]["module_names"].pop(),
        ["hebi.module_names", "at least 18"],
    ),
    (
        "unknown actuator",
        lambda r: set_key(r, "hebi.actuator_types", ["X8-9", "X9-99", "X8-9"]),
        ["hebi.actuator_types[1]"],
    ),
    (
        "limits inverted",
        lambda r: set_key(r, "joint_limits.position_min_rad", [2.0, -1.5, -3.0]),
        ["joint_limits", "joints [0]"],
    ),
    (
        "camera range inverted",
        lambda r: set_key(r, "sensors.depth_camera.range_min_m", 5.0),
        ["sensors.depth_camera", "range_min_m"],
    ),
]


@pytest.mark.parametrize("case", ROBOT_CASES, ids=[c[0] for c in ROBOT_CASES])
def test_bad_robot_files_are_named_as_the_robot_file(tmp_path, case):
    _, mutate, fragments = case
    robot = read("daisy.yaml")
    mutate(robot)
    problems = problems_of(write_pair(tmp_path, read("stairs.yaml"), robot))
    robot_path = str((tmp_path / "daisy.yaml").resolve())
    matching = [p for p in problems if p.startswith(robot_path) and all(f in p for f in fragments)]
    assert matching, f"no robot-file problem contains {fragments}: {problems}"


def test_all_errors_of_both_files_are_reported_at_once(tmp_path):
    scenario = read("stairs.yaml")
    set_key(scenario, "cpg.stride_m", -1)
    set_key(scenario, "rates.foothold_rate_hz", 7)
    set_key(scenario, "controller.zeta", "big")
    robot = read("daisy.yaml")
    set_key(robot, "geometry.lower_link_m", -0.3)
    del_key(robot, "masses")
    problems = problems_of(write_pair(tmp_path, scenario, robot))
    for fragment in [
        "cpg.stride_m",
        "rates",
        "controller.zeta",
        "geometry.lower_link_m",
        "masses",
    ]:
        assert any(fragment in p for p in problems), (fragment, problems)
    assert len(problems) == 5


def test_yaml_syntax_error_names_the_file_and_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("robot: daisy.yaml\ncpg: {stride_m: 0.1\n")
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert str(path) in info.value.problems[0] and "line" in info.value.problems[0]


def test_duplicate_keys_are_rejected(tmp_path):
    text = (CONFIGS / "stairs.yaml").read_text() + "\ncpg:\n  stride_m: 0.2\n"
    path = tmp_path / "dup.yaml"
    (tmp_path / "daisy.yaml").write_text((CONFIGS / "daisy.yaml").read_text())
    (tmp_path / "gains").mkdir()
    (tmp_path / "gains" / "daisy_gains.xml").write_text(
        (CONFIGS / "gains" / "daisy_gains.xml").read_text()
    )
    path.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_scenario(path)
    assert "duplicate key 'cpg'" in info.value.problems[0]


def test_neither_scenario_nor_robot(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("hello: 1\n")
    with pytest.raises(ConfigError, match="neither a scenario file"):
        load_config(path)


def leaf_paths(d, prefix=()):
    for k, v in d.items():
        if isinstance(v, dict):
            yield from leaf_paths(v, prefix + (k,))
        else:
            yield prefix + (k,)


RESOLVED = load_scenario(CONFIGS / "stairs.yaml").model_dump(mode="json")
NULLABLE_KEYS = {
    "serial",
    "gains_file",
    "estop_key",
    "fifo_priority",
    "directory",
    "fixed_pitch_deg",
    "stereo_width_px",
}  # null: "none" / "any" / "the default"
ROBOT_LEAVES = sorted(leaf_paths(RESOLVED["robot"]))
SCENARIO_LEAVES = sorted(
    p for p in leaf_paths({k: v for k, v in RESOLVED.items() if k not in ("robot", "robot_file")})
)


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    in_robot=st.booleans(),
    index=st.integers(0, 10_000),
    bad=st.sampled_from([{"nested": 1}, None, [[1, 2]], "not-a-value-of-this-key"]),
)
def test_any_corrupted_key_is_named(tmp_path, in_robot, index, bad):
    """Property: corrupt any one value of either resolved file; the error names that key."""
    scenario = {
        k: copy.deepcopy(v) for k, v in RESOLVED.items() if k not in ("robot", "robot_file")
    }
    scenario["robot"] = "daisy.yaml"
    robot = copy.deepcopy(RESOLVED["robot"])
    leaves = ROBOT_LEAVES if in_robot else SCENARIO_LEAVES
    path = leaves[index % len(leaves)]
    target = robot if in_robot else scenario
    node = target
    for k in path[:-1]:
        node = node[k]
    if isinstance(bad, str) and (isinstance(node[path[-1]], str) or path[-1] in NULLABLE_KEYS):
        bad = 12345  # a string is a valid value for string keys; use a number there
    if bad is None and path[-1] in NULLABLE_KEYS:
        bad = {"nested": 1}  # null is valid there
    node[path[-1]] = bad
    problems = problems_of(write_pair(tmp_path, scenario, robot))
    dotted = ".".join(path)
    if path[-1] == "kind":
        dotted = ".".join(path[:-1])  # a bad discriminator is reported at its union
    assert any(dotted in p for p in problems), (dotted, problems)


def test_cli_check_config_prints_resolved_yaml(capsys):
    assert main(["--check-config", str(CONFIGS / "stairs.yaml")]) == 0
    out = capsys.readouterr().out
    resolved = yaml.safe_load(out)
    assert resolved["cpg"]["beta"] == 150.0  # a Table I default, filled in
    assert resolved["robot"]["hebi"]["family"] == "Daisy"  # the robot file, resolved
    assert resolved["scenario"]["terrain"]["step_heights_m"] == [0.145, 0.145, 0.145, 0.16, 0.16]
    assert resolved["sim"]["sensors"] == "realistic"  # the simulator's default: the robot's errors
    assert resolved["controller"]["zeta"] == 0.25 and resolved["controller"]["eta"] == 0.05


def test_cli_check_config_accepts_a_robot_file(capsys):
    assert main(["--check-config", str(CONFIGS / "daisy.yaml")]) == 0
    assert yaml.safe_load(capsys.readouterr().out)["hebi"]["module_names"][0] == "L1_J1_base"


def test_cli_bad_config_exits_2_before_anything_starts(tmp_path, capsys):
    scenario = read("stairs.yaml")
    set_key(scenario, "cpg.stride_m", -1)
    set_key(scenario, "rates.map_rate_hz", 3)
    path = write_pair(tmp_path, scenario)
    for argv in (["--check-config", str(path)], ["--dry-run", "--config", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert "2 problems" in err and "cpg.stride_m" in err and "map_rate_hz" in err


def test_the_schemas_names_are_the_algorithms():
    """The schema imports no algorithm: its gait and field names are kept equal to theirs."""
    from daisy_runtime.core.gaits import GAIT_LAGS
    from daisy_runtime.planning.potential_field import DANGER_FIELDS

    assert set(GAIT_NAMES) == set(GAIT_LAGS)
    assert set(SHIPPED_DANGER_FIELDS) <= set(DANGER_FIELDS)  # each shipped name has its field


def test_the_paper_profile_turns_every_mechanism_beyond_the_paper_off(tmp_path):
    from daisy_runtime.config.profiles import PAPER_FORM

    text = (
        (CONFIGS / "stairs.yaml")
        .read_text()
        .replace("robot: daisy.yaml", f"robot: {CONFIGS / 'daisy.yaml'}")
    )
    paper = tmp_path / "paper.yaml"
    paper.write_text(
        text.replace("controller:\n", "controller:\n  profile: paper\n", 1)
        .replace("  descent_clearance_m: 0.06\n", "")
        .replace("  safe_clearance_m: 0.0\n", "")
    )
    default, off = load_scenario(CONFIGS / "stairs.yaml"), load_scenario(paper)
    assert off.controller.profile == "paper" and default.controller.profile == "default"
    for section, key, value in (o for row in PAPER_FORM.values() for o in row):
        assert getattr(getattr(off, section), key) == value
    assert default.controller.descent_clearance_m != off.controller.descent_clearance_m
    # a file that sets one of the profile's keys otherwise is refused, naming both
    clash = tmp_path / "clash.yaml"
    clash.write_text(text.replace("controller:\n", "controller:\n  profile: paper\n", 1))
    with pytest.raises(ConfigError) as exc:
        load_scenario(clash)
    assert any(
        "controller.descent_clearance_m: controller.profile: paper sets it to 0.0, the file to 0.06"
        in p
        for p in exc.value.problems
    )
