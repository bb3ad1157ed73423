"""Every numba-compiled kernel of the project, found by looking, not by a hand-kept list.

The tasks call their kernels once before the first tick (`warm_up` methods) so that neither a
compilation nor a load from numba's cache happens inside a tick; `signatures` tells which
kernels have been loaded and with which argument types, so a test can check that a run's
ticks add none and the start-up can say how far the loading is.
"""

from __future__ import annotations

import sys

PACKAGE = "daisy_runtime"


def compiled_kernels() -> dict[str, object]:
    """The numba dispatchers defined in the package's imported modules, by "module.name"."""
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
    """Each kernel's argument types loaded so far (empty: not yet called)."""
    return {name: tuple(k.signatures) for name, k in compiled_kernels().items()}  # type: ignore[attr-defined]
