"""The compiled kernels loaded before the first tick, and what the operator is told meanwhile.

Built ahead of time (`daisy-build-kernels`), they are loaded with the package. Otherwise numba
compiles them: a warm cache loads them all in about a second; the first run after an edit (or
with an empty `NUMBA_CACHE_DIR`) compiles them, about a minute on a 2-core machine. Once loading has
taken SLOW_S, one line says kernels are compiling; then each part that took long says it is
ready and how many kernels are loaded of how many there are.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence

from daisy_runtime.core.kernels import compiled_kernels, mode, signatures

log = logging.getLogger(__name__)

SLOW_S = 2.0  # s: a warm cache is done by then


def warm_up(parts: Sequence[tuple[str, Callable[[], object]]]) -> dict[str, tuple]:
    """Calls each part (name, warm-up) in order; returns every kernel's loaded signatures."""
    why = mode()[1]
    total = len(compiled_kernels())
    t0 = time.perf_counter()
    said = threading.Event()

    def compiling() -> None:
        said.set()
        log.info(
            "compiling kernels (%s; the first run after an install or an edit, or with an "
            "empty NUMBA_CACHE_DIR; about a minute, once): %d kernels",
            why,
            total,
        )

    timer = threading.Timer(SLOW_S, compiling)
    timer.daemon = True
    timer.start()
    try:
        for name, fn in parts:
            started = time.perf_counter()
            fn()
            if said.is_set() and time.perf_counter() - started > SLOW_S:
                loaded = sum(1 for s in signatures().values() if s)
                log.info(
                    "compiling kernels: %s ready, %d of %d loaded, %.0f s",
                    name,
                    loaded,
                    total,
                    time.perf_counter() - t0,
                )
    finally:
        timer.cancel()
    sigs = signatures()
    log.log(
        logging.INFO if said.is_set() else logging.DEBUG,  # a warm start says nothing
        "%d compiled kernels ready in %.1f s",
        sum(1 for s in sigs.values() if s),
        time.perf_counter() - t0,
    )
    return sigs
