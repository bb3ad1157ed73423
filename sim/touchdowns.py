"""The feet's touchdowns as the simulated world scores them: counted without end, the newest
KEPT of them kept (a long run, or a rehearsal that runs until stopped, does not grow by them;
the first one dropped is logged)."""

from __future__ import annotations

import collections
import logging
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)

KEPT = 20_000  # about one a second while walking: 5.5 h of them (~5 MB)


@dataclass(frozen=True)
class Touchdown:
    """A foot landing: where, when, and whether the ground there is dangerous."""

    time_s: float
    leg: int  # 0..5
    position_m: np.ndarray  # foot centre, world frame
    dangerous: bool


class Touchdowns:
    """Iterates over the touchdowns kept, oldest first; `count` and `dangerous` are of all."""

    def __init__(self) -> None:
        self._kept: collections.deque[Touchdown] = collections.deque(maxlen=KEPT)
        self.count = 0
        self.dangerous = 0  # on dangerous ground

    def add(self, td: Touchdown) -> None:
        if self.count == self._kept.maxlen:
            log.warning(
                "t=%.1f s: %d touchdowns: the oldest are dropped from now on, the newest %d kept "
                "(SimWorld.touchdowns); the counts go on",
                td.time_s,
                self.count,
                self.count,
            )
        self._kept.append(td)
        self.count += 1
        self.dangerous += td.dangerous

    @property
    def dropped(self) -> int:
        return self.count - len(self._kept)

    def __iter__(self) -> Iterator[Touchdown]:
        return iter(self._kept)

    def __len__(self) -> int:
        return len(self._kept)
