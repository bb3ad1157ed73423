"""The summary every timing in the project is reported with: p50, p99, max and count."""

from __future__ import annotations

import numpy as np


def stats(samples, scale: float = 1.0) -> dict:
    """p50, p99, max and count of `samples`, each multiplied by `scale` (e.g. 1e3: s to ms);
    None for each figure when there are none."""
    a = np.asarray(samples, float) * scale
    if a.size == 0:
        return {"p50": None, "p99": None, "max": None, "n": 0}
    p50, p99 = np.percentile(a, [50.0, 99.0])
    return {"p50": float(p50), "p99": float(p99), "max": float(a.max()), "n": int(a.size)}
