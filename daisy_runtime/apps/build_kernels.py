"""`daisy-build-kernels`: every kernel compiled ahead of time (numba's pycc) into the package.

The argument types come from `core/kernel_signatures.json`, recorded by `--record` from the
calls the runtime makes from Python in simulated runs of the shipped scenarios. Two extension
modules are written beside the package's sources: one for the kernels that release the GIL
(`nogil=True`, the map and field kernels that run beside the 50 Hz thread) and one for the
others, then a manifest naming each entry and the digest of the sources they were built from
(`core/kernels.py` uses them only while the sources are those).

    daisy-build-kernels            build (about a minute on two cores)
    daisy-build-kernels --record   rerun the recording workloads, rewrite the signature list
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import logging
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Iterator
from pathlib import Path

from daisy_runtime.core.sources import cpu_digest, source_digest

SIGNATURES = Path(__file__).resolve().parents[1] / "core" / "kernel_signatures.json"
# in-process `daisy-run` runs whose Python-side kernel calls are recorded: long enough to walk
_CONFIGS = Path(__file__).resolve().parents[1] / "configs"
RECORD_RUNS = (
    ["--sim", "--headless", "--duration", "10"],
    *(
        [mode, "--duration", "12", "--config", str(_CONFIGS / f"{name}.yaml"), "--controller", c]
        for mode, name, c in (
            ("--sim", "stairs", "adaptive"),
            ("--sim", "stairs", "open-loop"),
            ("--sim", "obstacles", "adaptive"),
            ("--rehearse", "stairs", "adaptive"),
        )
    ),
)

log = logging.getLogger(__name__)


def _jit_only() -> None:
    """The builder compiles the kernels' Python functions: the package must be on numba's JIT."""
    os.environ["DAISY_KERNELS"] = "jit"
    from daisy_runtime.core import kernels

    if kernels.mode()[0] != "jit":
        raise RuntimeError("daisy-build-kernels: the kernels were loaded ahead of time already")


def numba_type(desc: list | tuple):
    """numba's type for a `kernel_types.describe` tuple (lists where it came through JSON)."""
    import numpy as np
    from numba import from_dtype, types

    kind = desc[0]
    if kind == "array":
        _, dtype, ndim, layout, writeable = desc
        return types.Array(from_dtype(np.dtype(dtype)), ndim, layout, readonly=not writeable)
    if kind == "tuple":
        return types.Tuple(tuple(numba_type(d) for d in desc[1:]))
    if kind == "namedtuple":
        module, qualname = desc[1].split(":")
        cls = getattr(importlib.import_module(module), qualname)
        fields = [numba_type(d) for d in desc[2:]]
        if fields and all(f == fields[0] for f in fields):
            return types.NamedUniTuple(fields[0], len(fields), cls)
        return types.NamedTuple(fields, cls)
    if kind == "none":
        return types.none
    if kind == "bool":
        return types.boolean
    if kind == "python":
        raise ValueError(f"a Python object ({desc[1]}) cannot be an argument built ahead of time")
    return from_dtype(np.dtype(kind))


@contextlib.contextmanager
def _gil_released(release: bool) -> Iterator[None]:
    """pycc has no nogil option: its exports are compiled with these flags, the GIL released
    around each call as numba's `nogil=True` does."""
    from numba.pycc import compiler

    base = compiler.Flags
    if release:

        class Flags(base):  # type: ignore[misc,valid-type]
            def __init__(self, *args, **kwargs) -> None:
                super().__init__(*args, **kwargs)
                self.release_gil = True

        compiler.Flags = Flags
    try:
        yield
    finally:
        compiler.Flags = base


def build(out_dir: Path | None = None) -> dict:
    """Compiles every recorded (kernel, argument types) and writes the modules and manifest
    into `out_dir` (default: the package directory). Returns the manifest."""
    _jit_only()
    from daisy_runtime.core.kernels import AOT_MODULES, MANIFEST

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending deprecation: no replacement exists yet
        from numba.pycc import CC
    out = Path(out_dir) if out_dir is not None else MANIFEST.parent
    recorded = json.loads(SIGNATURES.read_text())["calls"]
    with tempfile.TemporaryDirectory(dir=out, prefix=".kernels-build-") as tmp:
        ccs = {}
        for nogil, name in AOT_MODULES.items():
            cc = CC(name)
            cc.output_dir = tmp  # built aside, then moved in: a running process keeps its copy
            cc.target_cpu = "host"  # as numba's JIT: the machine it runs on
            cc.verbose = False
            ccs[nogil] = cc
        entries = []
        for i, call in enumerate(recorded):
            module, name = call["kernel"].rsplit(".", 1)
            dispatcher = getattr(importlib.import_module(module), name)
            nogil = bool(dispatcher.targetoptions.get("nogil", False))
            symbol = f"k{i}_{name.lstrip('_')}"
            args = tuple(numba_type(d) for d in call["args"])
            ccs[nogil].export(symbol, args)(dispatcher.py_func)
            entries.append({**call, "symbol": symbol, "nogil": nogil})
        timings = {}
        for nogil, cc in ccs.items():
            t0 = time.perf_counter()
            with _gil_released(nogil):
                cc.compile()
            timings[AOT_MODULES[nogil]] = round(time.perf_counter() - t0, 1)
        import numba

        manifest = {
            "digest": source_digest(),
            "cpu": cpu_digest(),
            "numba": numba.__version__,
            "python": sys.version.split()[0],
            "compile_s": timings,
            "entries": entries,
        }
        (Path(tmp) / MANIFEST.name).write_text(json.dumps(manifest, indent=1) + "\n")
        # the old manifest goes first and the new one last: a process starting in between
        # finds none and runs on the JIT, never an old manifest with new modules
        (out / MANIFEST.name).unlink(missing_ok=True)
        for built in Path(tmp).iterdir():
            if built.suffix in (".so", ".pyd"):  # the extension modules
                os.replace(built, out / built.name)
        os.replace(Path(tmp) / MANIFEST.name, out / MANIFEST.name)
    return manifest


def record() -> dict:
    """Runs RECORD_RUNS in this process on numba's JIT, recording the argument types of every
    kernel call made from Python; writes SIGNATURES and returns its content."""
    _jit_only()
    from daisy_runtime.apps.cli import main as daisy_run
    from daisy_runtime.core.kernel_types import as_json, describe
    from daisy_runtime.core.kernels import compiled_kernels

    seen: dict[tuple, None] = {}
    for argv in RECORD_RUNS:
        # kernels are found after each run: a run's modules are imported by the run itself
        with _calls_described(seen, compiled_kernels, describe):
            rc = daisy_run(argv)
        if rc not in (0, None):
            raise RuntimeError(f"recording run {' '.join(argv)} exited {rc}")
    calls = [{"kernel": k, "args": as_json(a)} for k, a in sorted(seen, key=repr)]
    runs = [" ".join(a).replace(str(_CONFIGS) + "/", "") for a in RECORD_RUNS]
    content = {"runs": runs, "calls": calls}
    lines = ",\n  ".join(json.dumps(c) for c in calls)  # a call a line: diffs show what changed
    runs = json.dumps(runs, indent=2)
    SIGNATURES.write_text(f'{{\n "runs": {runs},\n "calls": [\n  {lines}\n ]\n}}\n')
    return content


@contextlib.contextmanager
def _calls_described(seen: dict, compiled_kernels, describe) -> Iterator[None]:
    """Every call from Python of a numba dispatcher defined in the package, described."""
    from numba.core.registry import CPUDispatcher

    call = CPUDispatcher.__call__
    names: dict[int, str] = {}

    def described(self, *args, **kwargs):
        if id(self) not in names:
            names.update({id(k): n for n, k in compiled_kernels().items()})
        name = names.get(id(self))
        if name is not None:
            seen[(name, tuple(map(describe, args)))] = None
        return call(self, *args, **kwargs)

    CPUDispatcher.__call__ = described
    try:
        yield
    finally:
        CPUDispatcher.__call__ = call


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="daisy-build-kernels",
        description="compile the runtime's kernels ahead of time into the installed package",
    )
    parser.add_argument(
        "--record",
        action="store_true",
        help=f"rerun the recording workloads and rewrite {SIGNATURES.name} (no build)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    t0 = time.perf_counter()
    try:
        if args.record:
            content = record()
            print(f"daisy-build-kernels: {len(content['calls'])} calls recorded in {SIGNATURES}")
            return 0
        manifest = build()
    except Exception as exc:  # the install must say why it failed
        print(f"daisy-build-kernels: failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(
        f"daisy-build-kernels: {len(manifest['entries'])} entries built in "
        f"{time.perf_counter() - t0:.0f} s ({manifest['compile_s']})"
    )
    return 0
