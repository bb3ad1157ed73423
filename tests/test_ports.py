"""Tasks exchange frozen snapshots through declared ports, and only the runtime touches the
drivers: a run with drivers that record every call, and the snapshots a run publishes."""

from __future__ import annotations

import dataclasses
import enum
import inspect
import json
import subprocess
import sys

import numpy as np
import pytest

from daisy_runtime.config import load_scenario
from daisy_runtime.core import kernels
from daisy_runtime.drivers.interface import Driver
from daisy_runtime.planning.planner import FootholdPlanner
from daisy_runtime.ports import GaitSnapshot, GaitTargets
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.sim.launch import make_sim
from daisy_runtime.testing.recording import record_calls

from .conftest import CONFIGS

# the modules that own read -> update -> write; a driver may also call itself
RUNTIME_OWNERS = {"daisy_runtime.runtime.runtime", "daisy_runtime.runtime.reader"}


@pytest.fixture(scope="module")
def recorded_stairs_run():
    scenario = load_scenario(CONFIGS / "stairs.yaml")
    backend = make_sim(scenario, 1)
    calls = record_calls(backend.drivers)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "adaptive", 1, progress=False)
    snapshots: list[GaitSnapshot] = []
    runtime.gait_listeners.append(snapshots.append)
    summary = runtime.run_stepped(12.0, backend.world.step_to)
    return runtime, calls, snapshots, summary


def test_only_the_runtime_calls_the_drivers(recorded_stairs_run):
    runtime, calls, _, _ = recorded_stairs_run
    assert runtime.planner.stats.predictions > 0  # the planner ran (and read no driver)
    seen = {(c.device, c.method) for c in calls}
    for wanted in [("actuators", "read"), ("actuators", "write"), ("imu", "read")]:
        assert wanted in seen
    assert ("depth_camera", "read") in seen
    strangers = {
        c.caller
        for c in calls
        if c.caller not in RUNTIME_OWNERS
        and not c.caller.startswith(("daisy_runtime.drivers.", "daisy_runtime.sim."))
    }
    assert not strangers, strangers


def test_each_driver_is_read_at_most_once_per_tick(recorded_stairs_run):
    runtime, calls, snapshots, _ = recorded_stairs_run
    walked = [s for s in snapshots if "walk_tick" in s.events]
    reads = sum(1 for c in calls if c.device == "actuators" and c.method == "read")
    # the gait task's 50 Hz ticks read the actuators; the supervisor reuses that tick's read
    assert len(walked) > 100 and reads <= len(snapshots) + 1


def test_no_task_holds_a_driver(recorded_stairs_run):
    runtime, _, _, _ = recorded_stairs_run
    tasks = [runtime.gait, runtime.mapper, runtime.planner, runtime.estimator]
    for task in (t for t in tasks if t is not None):
        for name, value in vars(task).items():
            assert not isinstance(value, Driver), f"{type(task).__name__}.{name} is a driver"


def test_the_planner_is_built_from_the_scenario_and_the_robot_model_alone():
    params = list(inspect.signature(FootholdPlanner).parameters)
    assert params == ["scenario", "model", "adaptive"]


def _plain(value, where: str) -> None:
    """Arrays, scalars, strings, enums and frozen dataclasses of them: no task, no driver."""
    if value is None or isinstance(value, (bool, int, float, str, np.generic, enum.Enum)):
        return
    if isinstance(value, np.ndarray):
        assert value.dtype != object, where
        return
    if isinstance(value, tuple):
        for i, v in enumerate(value):
            _plain(v, f"{where}[{i}]")
        return
    assert dataclasses.is_dataclass(value), f"{where}: {type(value).__name__}"
    params = type(value).__dataclass_params__
    assert params.frozen, f"{where}: {type(value).__name__} is not frozen"
    for f in dataclasses.fields(value):
        _plain(getattr(value, f.name), f"{where}.{f.name}")


def test_the_gait_snapshot_is_a_frozen_record_of_arrays_and_scalars(recorded_stairs_run):
    _, _, snapshots, _ = recorded_stairs_run
    assert dataclasses.fields(GaitSnapshot) and GaitSnapshot.__dataclass_params__.frozen
    assert GaitTargets.__dataclass_params__.frozen
    for snap in snapshots[:: max(len(snapshots) // 50, 1)]:
        _plain(snap, "GaitSnapshot")
    with pytest.raises(dataclasses.FrozenInstanceError):
        snapshots[-1].speed_mps = 0.0  # type: ignore[misc]


# A fresh process: kernels other tests loaded would hide one the warm-up misses.
WARM_UP_CHECK = """
import json, sys
from daisy_runtime.config import load_scenario
from daisy_runtime.core import kernels
from daisy_runtime.core.kernels import compiled_kernels, mode, signatures
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.sim.launch import make_sim
config, controller, seed = sys.argv[1], sys.argv[2], int(sys.argv[3])
scenario = load_scenario(config)
backend = make_sim(scenario, seed)
runtime = Runtime(scenario, backend.drivers, backend.observer, controller, seed, progress=False)
runtime.run_stepped(10.0, backend.world.step_to)
warm = runtime.kernels_warm
new = {k: sorted(map(str, set(v) - set(warm.get(k, ())))) for k, v in signatures().items()}
fell_back = sorted(n for n, k in compiled_kernels().items() if getattr(k, "_jit", None))
print(json.dumps({"loaded": sum(1 for v in warm.values() if v), "mode": mode()[0],
                  "new": {k: v for k, v in new.items() if v}, "fell_back": fell_back}))
"""


@pytest.mark.parametrize(
    ("config", "controller"),
    # the stairs' open loop runs the attitude correction toward its fixed pitch
    [("stairs", "adaptive"), ("obstacles", "open-loop"), ("stairs", "open-loop")],
)
def test_no_tick_loads_or_compiles_a_kernel_the_warm_up_did_not(config, controller):
    """The warm-up calls every kernel a run's ticks call, with the same argument types: a
    kernel first met inside a tick is loaded from numba's cache (ms) or compiled (s) there.
    Built ahead of time, no call of the run falls back to numba (the recorded signatures
    cover it)."""
    args = [sys.executable, "-c", WARM_UP_CHECK, str(CONFIGS / f"{config}.yaml"), controller, "2"]
    out = subprocess.run(args, capture_output=True, text=True, timeout=240, check=True)
    result = json.loads(out.stdout.strip().splitlines()[-1])
    # how many depends on the cache: a kernel loaded as part of another has no signature
    assert result["loaded"] >= 10
    assert result["new"] == {}
    assert result["fell_back"] == []
    assert result["mode"] == kernels.mode()[0]
