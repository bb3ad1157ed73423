"""Every compiled kernel of the project: built ahead of time by `daisy-build-kernels`, or
compiled by numba's JIT at the first run.

`kernel(**options)` decorates a nopython function. Which compiler serves the package is decided
once, at the first decoration (`mode()`), from `DAISY_KERNELS`:

- unset: the ahead-of-time modules when their manifest was built from these very sources on a
  CPU like this one, else numba's JIT (`mode()` says why; so does the warm-up's line when it
  compiles);
- "aot": the ahead-of-time modules, else an error naming what is missing or stale;
- "jit": numba's JIT (the builder itself, and tests that compare the two).

With the ahead-of-time modules a kernel is a `Kernel`: its calls go to the built entry whose
argument types (`describe`) match, and a call matching none compiles that kernel with numba
(logged once per kernel and types). numba is then imported only for such a call.

The tasks call their kernels once before the first tick (`warm_up` methods) so that no
compilation or first load happens inside a tick; `signatures` tells which argument types each
kernel has been called with (or, under the JIT, loaded), so a test can check that a run's ticks
add none and the start-up can say how far the loading is.
"""

from __future__ import annotations

import importlib
import json
import logging
import os
import sys
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

from daisy_runtime.core.kernel_types import describe, fast_check, from_json
from daisy_runtime.core.sources import cpu_digest, source_digest

log = logging.getLogger(__name__)

PACKAGE = "daisy_runtime"
MODE_ENV = "DAISY_KERNELS"
# the built extension modules (the kernels that release the GIL apart) and their manifest, in
# the package directory: part of the install, not a cache
AOT_MODULES = {False: "_kernels_aot", True: "_kernels_aot_nogil"}
MANIFEST = Path(__file__).resolve().parents[1] / "_kernels_aot.json"

_mode: tuple[str, str] | None = None  # ("aot" | "jit", why)
_entries: dict[str, list[tuple[Any, Callable]]] = {}  # kernel name -> (argument types, entry)


def _decide() -> tuple[str, str]:
    wanted = os.environ.get(MODE_ENV, "")
    if wanted not in ("", "aot", "jit"):
        raise ValueError(f"{MODE_ENV}={wanted!r}: expected 'aot', 'jit' or unset")
    if wanted == "jit":
        return "jit", f"{MODE_ENV}=jit"
    why = _aot_unusable()
    if why is None:
        return "aot", f"built ahead of time ({MANIFEST.name})"
    if wanted == "aot":
        raise RuntimeError(f"{MODE_ENV}=aot: {why}; run daisy-build-kernels")
    return "jit", why


def _aot_unusable() -> str | None:
    """Why the built modules cannot serve these sources, or None (and the entries loaded)."""
    try:
        manifest = json.loads(MANIFEST.read_text())
    except FileNotFoundError:
        return "no kernels built ahead of time (daisy-build-kernels was not run)"
    except (OSError, ValueError) as exc:
        return f"{MANIFEST}: unreadable ({exc})"
    if manifest.get("digest") != source_digest():
        return f"{MANIFEST.name}: built from other sources than these (run daisy-build-kernels)"
    if manifest.get("cpu") != cpu_digest():  # built for the host CPU's instruction set
        return f"{MANIFEST.name}: built on another CPU than this one (run daisy-build-kernels)"
    modules = {}
    for nogil, name in AOT_MODULES.items():
        try:
            modules[nogil] = importlib.import_module(f"{PACKAGE}.{name}")
        except ImportError as exc:
            return f"{PACKAGE}.{name}: {exc}"
    found: dict[str, list] = {}
    try:
        for entry in manifest["entries"]:
            fn = getattr(modules[entry["nogil"]], entry["symbol"], None)
            if fn is None:
                return f"{MANIFEST.name}: {entry['symbol']} is not in the built modules (rebuild)"
            found.setdefault(entry["kernel"], []).append((from_json(entry["args"]), fn))
    except (KeyError, TypeError) as exc:
        return f"{MANIFEST}: malformed ({type(exc).__name__}: {exc})"
    _entries.update(found)
    return None


def mode() -> tuple[str, str]:
    """("aot" or "jit", why): which compiler serves the package's kernels."""
    global _mode
    if _mode is None:
        _mode = _decide()
    return _mode


def kernel(**options: Any) -> Callable[[Callable], Callable]:
    """Decorator: `fn` compiled in nopython mode (numba's `njit` options, e.g. nogil=True)."""

    def wrap(fn: Callable) -> Callable:
        if mode()[0] == "jit":
            from numba import njit

            return njit(cache=True, **options)(fn)
        name = f"{fn.__module__}.{fn.__name__}"
        return Kernel(fn, options, _entries.get(name, []))

    return wrap


class Kernel:
    """A kernel built ahead of time: each call goes to the entry built for its argument types;
    a call matching none compiles the kernel with numba (its callees too) and logs it once."""

    def __init__(self, py_func: Callable, options: dict, entries: list) -> None:
        self.py_func = py_func
        self.__name__ = py_func.__name__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func
        self._options = options
        self._cold = dict(entries)  # argument types -> entry, not called yet
        self._hot: dict[tuple, Callable] = {}  # called at least once
        # (check, entry) of every entry called, newest first: call sites may alternate types
        self._fast: tuple[tuple[Callable[[tuple], bool], Callable], ...] = ()
        self._jit: Callable | None = None

    @property
    def signatures(self) -> list[tuple]:
        """The argument types called so far, built entries and numba-compiled alike."""
        return list(self._hot)

    def entry(self, args: tuple) -> Callable:
        """The compiled callable for these arguments (compiling it if no entry matches)."""
        key = tuple(map(describe, args))
        fn = self._hot.get(key)
        if fn is None:
            fn = self._cold.pop(key, None)
            if fn is None:
                log.warning(
                    "kernel %s.%s: no entry built ahead of time for arguments %s; compiling it "
                    "with numba (add the call to the recorded signatures: "
                    "daisy-build-kernels --record)",
                    self.py_func.__module__,
                    self.__name__,
                    key,
                )
                fn = self.dispatcher()
            self._hot[key] = fn
            # one predicate per argument types, made once (exec)
            self._fast = ((fast_check(key), fn), *self._fast)
        return fn

    def __call__(self, *args: object) -> object:
        for check, fn in self._fast:  # a call site passes the same types tick after tick
            if check(args):
                return fn(*args)
        return self.entry(args)(*args)

    def dispatcher(self) -> Callable:
        """numba's dispatcher of this kernel, its callees seen as their own dispatchers."""
        if self._jit is None:
            from numba import njit

            f = self.py_func
            scope = dict(f.__globals__)
            for name in _names(f.__code__):
                callee = scope.get(name)
                if isinstance(callee, Kernel) and callee is not self:
                    scope[name] = callee.dispatcher()
            clone = types.FunctionType(f.__code__, scope, f.__name__, f.__defaults__, f.__closure__)
            clone.__qualname__, clone.__module__ = f.__qualname__, f.__module__
            self._jit = njit(cache=True, **self._options)(clone)
        return self._jit


def _names(code: types.CodeType) -> set[str]:
    """The global names a function's code (its nested code included) refers to."""
    names = set(code.co_names)
    for const in code.co_consts:
        if isinstance(const, types.CodeType):
            names |= _names(const)
    return names


def compiled_kernels() -> dict[str, object]:
    """The kernels defined in the package's imported modules, by "module.name"."""
    found: dict[str, object] = {}
    for module_name, module in list(sys.modules.items()):
        if module is None or not module_name.startswith(PACKAGE + "."):
            continue
        for name, obj in vars(module).items():
            py_func = getattr(obj, "py_func", None)
            if py_func is not None and hasattr(obj, "signatures"):
                if py_func.__module__ == module_name:  # defined here, not imported
                    found[f"{module_name}.{name}"] = obj
    return found


def signatures() -> dict[str, tuple]:
    """Each kernel's argument types called (or loaded) so far (empty: not yet called)."""
    return {name: tuple(k.signatures) for name, k in compiled_kernels().items()}  # type: ignore[attr-defined]
