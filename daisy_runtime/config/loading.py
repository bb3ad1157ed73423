"""Loading: YAML read safely (duplicate keys rejected), validated, every problem named by its
file and key."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml
from pydantic import (
    ValidationError,
)

from daisy_runtime.config.profiles import apply_profile
from daisy_runtime.config.schema import FaultSpec, Robot, Scenario  # noqa: F401

# the robot and scenario files shipped in the package (package data)
SHIPPED_CONFIGS = Path(__file__).resolve().parent.parent / "configs"
DEFAULT_CONFIG = SHIPPED_CONFIGS / "flat.yaml"

# --- loading --------------------------------------------------------------------------------------


class ConfigError(Exception):
    """A configuration that failed validation; `problems` holds one line per problem."""

    def __init__(self, problems: list[str]):
        self.problems = problems
        super().__init__("\n".join(problems))


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that rejects duplicate keys instead of keeping the last one."""


def _construct_mapping(loader: _UniqueKeyLoader, node: yaml.MappingNode, deep: bool = False):
    seen: set[Any] = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r}", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError([f"{path}: cannot read the file: {exc.strerror}"]) from None
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as exc:
        raise ConfigError([f"{path}: not valid YAML: {exc}"]) from None
    if not isinstance(data, dict):
        kind = type(data).__name__
        raise ConfigError([f"{path}: expected a mapping of keys at the top, got {kind}"])
    return data


def _key_path(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in ("flat", "boxes", "stairs", "slope") and out.endswith("terrain"):
            continue  # the discriminator's branch name is not a key of the file
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def _problems(path: Path, error: ValidationError, prefix: tuple[Any, ...] = ()) -> list[str]:
    lines = []
    for err in error.errors(include_url=False):
        loc = tuple(err["loc"])
        if prefix and loc[: len(prefix)] == prefix:
            loc = loc[len(prefix) :]
        where = _key_path(loc)
        msg = err["msg"].removeprefix("Value error, ")
        if err["type"] == "missing":
            lines.append(f"{path}: {where}: required key is missing")
        elif err["type"] == "extra_forbidden":
            lines.append(f"{path}: {where}: unknown key")
        elif not loc:  # a check across sections: its message names its keys, the input is all
            lines.append(f"{path}: {msg}")
        else:
            lines.append(f"{path}: {where}: {msg} (got {err['input']!r})")
    return lines


def _resolve_files(robot_path: Path, data: dict[str, Any]) -> None:
    """Make the files a robot file names absolute (they are relative to the robot file)."""
    hebi = data.get("hebi")
    if isinstance(hebi, dict) and isinstance(hebi.get("gains_file"), str):
        hebi["gains_file"] = str((robot_path.parent / hebi["gains_file"]).resolve())


def load_robot(path: str | Path) -> Robot:
    """Load and validate a robot file; raises ConfigError with every problem."""
    path = Path(path)
    data = _read_yaml(path)
    _resolve_files(path, data)
    try:
        return Robot.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_problems(path, exc)) from None


def load_scenario(
    path: str | Path, checks: tuple[Callable[[Scenario], list[str]], ...] = ()
) -> Scenario:
    """Load a scenario file and the robot file it names; raises ConfigError with every problem
    of both files and those `checks` find in how they fit together (each returns problems
    naming their keys; `daisy_runtime.apps.scenarios.load_scenario` passes the robot model's)."""
    path = Path(path)
    data = _read_yaml(path)
    problems: list[str] = []
    if "robot_file" in data:  # filled in by the loader; a file must not set it
        problems.append(f"{path}: robot_file: unknown key (name the robot file with 'robot:')")
        del data["robot_file"]
    problems.extend(apply_profile(path, data))
    robot_ref = data.pop("robot", None)
    robot_data: Any = None
    if robot_ref is None:
        problems.append(f"{path}: robot: required key is missing (the robot file, e.g. daisy.yaml)")
    elif not isinstance(robot_ref, str):
        problems.append(f"{path}: robot: expected the path of a robot file, got {robot_ref!r}")
    else:
        robot_path = (path.parent / robot_ref).resolve()
        try:
            robot_data = _read_yaml(robot_path)
            _resolve_files(robot_path, robot_data)
        except ConfigError as exc:
            problems.extend(f"{p} (named by {path}: robot)" for p in exc.problems)
    robot_model: Robot | None = None
    if robot_data is not None:
        try:
            robot_model = Robot.model_validate(robot_data)
        except ValidationError as exc:
            problems.extend(_problems(robot_path, exc))
    # Validate the scenario's own keys even when the robot failed, so every problem is reported.
    try:
        scenario = Scenario.model_validate(
            {**data, "robot_file": str(robot_ref), "robot": robot_model or _placeholder_robot()}
        )
    except ValidationError as exc:
        problems.extend(_problems(path, exc))
        scenario = None
    if scenario is not None and robot_model is not None:
        for check in checks:
            problems.extend(f"{path}: {p}" for p in check(scenario))
    if problems:
        raise ConfigError(problems)
    assert scenario is not None
    return scenario


def _placeholder_robot() -> Robot:
    """A structurally valid robot, used only to validate a scenario whose robot file failed."""
    return Robot.model_construct()


def load_config(
    path: str | Path, checks: tuple[Callable[[Scenario], list[str]], ...] = ()
) -> Scenario | Robot:
    """Load a scenario file (it has a `robot:` key; `checks` as `load_scenario`'s) or a robot
    file (it has `geometry:`)."""
    path = Path(path)
    data = _read_yaml(path)
    if "robot" in data:
        return load_scenario(path, checks)
    if "geometry" in data:
        return load_robot(path)
    raise ConfigError(
        [
            f"{path}: (top level): neither a scenario file (needs key 'robot', the robot file) "
            "nor a robot file (needs key 'geometry')"
        ]
    )
