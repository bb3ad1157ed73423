"""Whether measurements are finite: a NaN or infinite reading is never used.

Compiled: the 50 Hz task and the leg odometry ask every tick.
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.kernels import kernel


@kernel()
def all_finite(arrays):
    """Every entry of every array of the tuple `arrays` finite (a tuple, not star arguments:
    kernels built ahead of time take a fixed argument list)."""
    for a in arrays:
        for x in a.flat:
            if not np.isfinite(x):
                return False
    return True
