"""The kernels built ahead of time (`daisy-build-kernels`): chosen by numba's own typing of the
arguments, the same results as numba's JIT, the GIL released where the kernel asks for it, and
a clear reason whenever the JIT serves instead."""

from __future__ import annotations

import json
import logging
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numba
import numpy as np
import pytest

from daisy_runtime.apps import build_kernels
from daisy_runtime.core import kernel_types, kernels
from daisy_runtime.core.kinematics import GeometryArgs
from daisy_runtime.core.sources import cpu_digest, source_digest

BUILT = kernels.mode()[0] == "aot"
needs_built = pytest.mark.skipif(not BUILT, reason=f"kernels on the JIT: {kernels.mode()[1]}")

_a = np.arange(12.0).reshape(3, 4)
_ro = np.zeros(6)
_ro.setflags(write=False)
VALUES = [
    np.zeros(6),
    _a,
    np.asfortranarray(_a),
    _a[:, ::2],  # neither C nor F contiguous
    _ro,
    np.zeros(6, dtype=bool),
    np.zeros(6, dtype=np.int64),
    np.zeros(3, dtype=np.float32),
    1.5,
    np.float64(2.0),
    3,
    np.int64(3),
    True,
    None,
    (np.zeros(2), np.ones(2)),
    (1.0, np.zeros(2), False),
    (np.zeros(2), np.ones(2, dtype=bool)),  # a plain tuple is checked element by element
    (np.zeros(2), (1.0, np.ones(1))),
    GeometryArgs(np.zeros(6), np.zeros(6), np.ones(6), 0.1, 0.3, 0.3, 0.0),
]


@pytest.mark.parametrize("value", VALUES, ids=lambda v: type(v).__name__)
def test_an_argument_is_described_as_numba_types_it(value):
    """The entry a call takes is chosen by `describe`: it must type a value as numba.typeof
    does, or an entry built for one type would be handed another."""
    desc = kernel_types.describe(value)
    as_read = kernel_types.from_json(json.loads(json.dumps(kernel_types.as_json(desc))))
    assert as_read == desc  # through the manifest's JSON and back
    assert build_kernels.numba_type(kernel_types.as_json(desc)) == numba.typeof(value)
    # the fast path takes exactly these arguments, and no value of another description
    check = kernel_types.fast_check((desc,))
    assert check((value,))
    for other in VALUES:
        if kernel_types.describe(other) != desc:
            assert not check((other,)), other
    assert not check((value, value))


def test_every_recorded_call_has_a_buildable_type():
    calls = json.loads(build_kernels.SIGNATURES.read_text())["calls"]
    assert len(calls) >= 30
    for call in calls:
        for arg in call["args"]:
            build_kernels.numba_type(arg)  # raises for a Python object


def test_the_jit_serves_and_says_why_without_a_matching_build(tmp_path, monkeypatch):
    monkeypatch.setattr(kernels, "MANIFEST", tmp_path / "_kernels_aot.json")
    monkeypatch.delenv(kernels.MODE_ENV, raising=False)
    assert kernels._decide() == (
        "jit",
        "no kernels built ahead of time (daisy-build-kernels was not run)",
    )
    kernels.MANIFEST.write_text(json.dumps({"digest": "0" * 40, "entries": []}))
    compiler, why = kernels._decide()
    assert compiler == "jit" and "built from other sources" in why
    kernels.MANIFEST.write_text(json.dumps({"digest": source_digest(), "cpu": "0", "entries": []}))
    compiler, why = kernels._decide()
    assert compiler == "jit" and "built on another CPU" in why
    monkeypatch.setenv(kernels.MODE_ENV, "aot")
    with pytest.raises(RuntimeError, match="DAISY_KERNELS=aot: .*run daisy-build-kernels"):
        kernels._decide()
    monkeypatch.setenv(kernels.MODE_ENV, "fast")
    with pytest.raises(ValueError, match="DAISY_KERNELS='fast'"):
        kernels._decide()
    monkeypatch.setenv(kernels.MODE_ENV, "jit")
    assert kernels._decide() == ("jit", "DAISY_KERNELS=jit")


@needs_built
def test_a_manifest_naming_an_entry_the_modules_lack_is_not_used(tmp_path, monkeypatch):
    """A manifest and modules from two builds (one replaced while the other was read)."""
    monkeypatch.setattr(kernels, "MANIFEST", tmp_path / "_kernels_aot.json")
    monkeypatch.delenv(kernels.MODE_ENV, raising=False)
    entry = {"kernel": "m.k", "args": [], "symbol": "k999_gone", "nogil": False}
    manifest = {"digest": source_digest(), "cpu": cpu_digest(), "entries": [entry]}
    kernels.MANIFEST.write_text(json.dumps(manifest))
    compiler, why = kernels._decide()
    assert compiler == "jit" and "k999_gone is not in the built modules" in why
    assert "m.k" not in kernels._entries


@needs_built
def test_the_kernels_that_ask_for_it_release_the_gil():
    """pycc has no nogil option; the build sets numba's release_gil flag for the module of
    the nogil kernels (the map and field kernels beside the 50 Hz thread), and only there."""
    modules = {
        nogil: __import__(f"daisy_runtime.{m}", fromlist=["x"])
        for nogil, m in kernels.AOT_MODULES.items()
    }
    calls = {
        nogil: Path(m.__file__).read_bytes().count(b"PyEval_SaveThread")
        for nogil, m in modules.items()
    }
    assert calls[True] > 0 and calls[False] == 0
    manifest = json.loads(kernels.MANIFEST.read_text())
    nogil = {e["kernel"] for e in manifest["entries"] if e["nogil"]}
    assert "daisy_runtime.perception.elevation_map._fuse" in nogil
    assert "daisy_runtime.core.walk_tick.walk_tick" not in nogil


@needs_built
def test_a_call_no_entry_was_built_for_compiles_with_numba_and_says_so_once(caplog):
    from daisy_runtime.core.rotations import quat_matrix

    assert isinstance(quat_matrix, kernels.Kernel)
    caplog.set_level(logging.WARNING, logger=kernels.__name__)
    built = quat_matrix(0.5, 0.5, 0.5, 0.5)  # floats: recorded, built
    assert caplog.records == []
    as_ints = quat_matrix(1, 0, 0, 0)  # ints: never recorded
    quat_matrix(1, 0, 0, 0)
    (said,) = [r.getMessage() for r in caplog.records]
    assert "rotations.quat_matrix: no entry built ahead of time" in said and "int64" in said
    np.testing.assert_allclose(as_ints, np.eye(3))
    np.testing.assert_allclose(built @ built.T, np.eye(3), atol=1e-12)


@needs_built
def test_steady_calls_take_the_fast_path_alternating_and_on_foreign_dtypes(monkeypatch):
    """Two call sites alternating argument types, and an array whose dtype equals float64
    without being numpy's own object (as a kernel's output carries): after the first call
    of each, no call describes its arguments again (the slow path is `Kernel.entry`)."""
    from daisy_runtime.core.finite import all_finite

    foreign = np.zeros(3).astype(pickle.loads(pickle.dumps(np.dtype(float))))
    assert foreign.dtype == np.float64 and foreign.dtype is not np.dtype(np.float64)
    imu = (np.zeros(4), foreign, np.ones(3))
    one = (foreign,)
    all_finite(imu), all_finite(one)
    slow: list[tuple] = []
    entry = kernels.Kernel.entry
    monkeypatch.setattr(kernels.Kernel, "entry", lambda self, a: slow.append(a) or entry(self, a))
    for _ in range(3):
        assert all_finite(imu) and all_finite(one)
    assert not all_finite((np.array([0.0, np.nan, 1.0]),))
    assert slow == []


# A run's summary under each compiler, in a fresh process each (the compiler is per process).
RUN = """
import json, sys
from daisy_runtime.apps.cli import main
from daisy_runtime.core.kernels import compiled_kernels, mode
main(["--sim", "--headless", "--duration", "14", "--config", sys.argv[1],
      "--controller", "adaptive", "--summary", sys.argv[2]])
fell_back = sorted(n for n, k in compiled_kernels().items() if getattr(k, "_jit", None))
print(json.dumps({"mode": mode()[0], "fell_back": fell_back}))
"""
TIMING = {"wall_time_s", "real_time_factor"}


def _without_timing(value):
    if isinstance(value, dict):
        return {
            k: _without_timing(v)
            for k, v in value.items()
            if k not in TIMING and "exec_" not in k and "lateness" not in k
        }
    if isinstance(value, list):
        return [_without_timing(v) for v in value]
    return value


@needs_built
@pytest.mark.slow
def test_the_built_kernels_run_the_robot_as_numba_s_jit_does(tmp_path):
    """The same stairs run (adaptive: the map, the field and the foothold steps) on the built
    kernels and on numba's JIT: the same summary, to the last bit, and no call fell back."""
    config = Path(kernels.__file__).parents[1] / "configs" / "stairs.yaml"
    out = {}
    for mode in ("aot", "jit"):
        env = {**os.environ, kernels.MODE_ENV: mode, "MUJOCO_GL": "egl"}
        summary = tmp_path / f"{mode}.json"
        done = subprocess.run(
            [sys.executable, "-c", RUN, str(config), str(summary)],
            env=env,
            capture_output=True,
            text=True,
            timeout=280,
            check=True,
        )
        said = json.loads(done.stdout.strip().splitlines()[-1])
        assert said["mode"] == mode
        out[mode] = (json.loads(summary.read_text()), said["fell_back"])
    assert out["aot"][1] == []  # the recorded signatures cover the run
    assert out["aot"][0]["distance_m"] > 0.1
    assert _without_timing(out["aot"][0]) == _without_timing(out["jit"][0])
