"""The last check before a command leaves for the joints: nothing unsafe is ever sent.

- NaN or infinite targets: the whole command is replaced by the last good one (counted).
- Positions outside the joint limits: clamped to the limit (counted, and logged once per joint
  and run, so a persistent violation cannot flood the log).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)


@dataclass
class GateCounts:
    nan_commands: int = 0
    limit_violations: int = 0  # (tick, joint) pairs clamped


class CommandGate:
    def __init__(self, q_min: np.ndarray, q_max: np.ndarray, names: list[str]):
        self.q_min = np.asarray(q_min, dtype=float)
        self.q_max = np.asarray(q_max, dtype=float)
        self.names = names
        self.counts = GateCounts()
        self._last_good: np.ndarray | None = None
        self._logged: set[int] = set()

    def check(self, q: np.ndarray, t_s: float) -> np.ndarray | None:
        """The position targets (18,) safe to send, or None when there is nothing safe yet."""
        q = np.asarray(q, dtype=float)
        if not np.all(np.isfinite(q)):
            self.counts.nan_commands += 1
            bad = [self.names[i] for i in np.flatnonzero(~np.isfinite(q))]
            log.error("t=%.3f s: non-finite joint targets for %s; holding the last good", t_s, bad)
            return None if self._last_good is None else self._last_good.copy()
        clamped = np.clip(q, self.q_min, self.q_max)
        outside = np.flatnonzero(clamped != q)
        if outside.size:
            self.counts.limit_violations += int(outside.size)
            for i in outside:
                if i not in self._logged:
                    self._logged.add(int(i))
                    log.warning(
                        "t=%.3f s: %s target %.4f rad outside [%.4f, %.4f]; clamped",
                        t_s,
                        self.names[i],
                        q[i],
                        self.q_min[i],
                        self.q_max[i],
                    )
        self._last_good = clamped
        return clamped.copy()
