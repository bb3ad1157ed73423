"""daisy-runtime: the joint-space CPG controller of Sun and Sartoretti for the HEBI Daisy hexapod.

Pure algorithms (kinematics, cpg, gaits), the validated configuration (config) and the
entry points (cli). Drivers are installed as `daisy_runtime.drivers`, the simulator as
`daisy_runtime.sim`.
"""

import os
import shutil
import sys
import time
from pathlib import Path

__version__ = "0.1.0"

from daisy_runtime.core.sources import source_digest  # noqa: E402


def _numba_cache_dir() -> None:
    """Key numba's on-disk cache by this package's sources.

    numba invalidates a cached kernel when its own file changes, not when a kernel it calls
    from another file does: after an edit of locomotion.py, walk_tick.py's cached tick kept
    running the old joint command. A cache directory per hash of the sources cannot go stale.
    An explicit NUMBA_CACHE_DIR is left alone. Caches of versions unused for a week are
    removed when a new one starts.
    """
    if "NUMBA_CACHE_DIR" in os.environ:
        return
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    cache = base / "daisy-runtime" / f"numba-{source_digest()[:16]}"
    os.environ["NUMBA_CACHE_DIR"] = str(cache)
    if not cache.exists():  # a new version: drop the caches of versions unused for a week
        for old in cache.parent.glob("numba-*"):
            try:
                if time.time() - old.stat().st_mtime > 7 * 86400:
                    shutil.rmtree(old, ignore_errors=True)
            except OSError:
                pass
    if "numba" in sys.modules:  # imported first: its config has read the environment already
        sys.modules["numba"].config.CACHE_DIR = str(cache)


_numba_cache_dir()
