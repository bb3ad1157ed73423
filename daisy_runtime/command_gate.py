"""The last check before a command leaves for the joints: nothing unsafe is ever sent.

- NaN or infinite targets: the whole command is replaced by the last good one (counted).
- Positions outside the joint limits: clamped to the limit.
- A position step from the last command larger than `max_step_rad`: limited to that step (a
  jump in the targets, whatever its cause, reaches the joints as a bounded move).
- Velocities beyond the joints' limits (and non-finite ones): clamped (NaN: zero).

Each intervention is counted; each kind is logged once per joint and run, so a persistent
violation cannot flood the log.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

log = logging.getLogger(__name__)


@dataclass
class GateCounts:
    nan_commands: int = 0
    limit_violations: int = 0  # (tick, joint) pairs clamped to the position limits
    step_limited: int = 0  # (tick, joint) pairs whose step from the last command was cut
    velocity_limited: int = 0  # (tick, joint) pairs whose velocity was clamped


class CommandGate:
    def __init__(
        self,
        q_min: np.ndarray,
        q_max: np.ndarray,
        names: list[str],
        max_step_rad: float = np.inf,
        v_max: np.ndarray | float = np.inf,
    ):
        self.q_min = np.asarray(q_min, dtype=float)
        self.q_max = np.asarray(q_max, dtype=float)
        self.names = names
        self.max_step_rad = float(max_step_rad)
        self.v_max = np.broadcast_to(np.asarray(v_max, dtype=float), self.q_min.shape)
        self.counts = GateCounts()
        self._last_good: np.ndarray | None = None
        self._logged: set[tuple[str, int]] = set()

    def check(self, q: np.ndarray, t_s: float) -> np.ndarray | None:
        """The position targets (18,) safe to send, or None when there is nothing safe yet."""
        q = np.asarray(q, dtype=float)
        if not np.isfinite(q).all():
            self.counts.nan_commands += 1
            bad = [self.names[i] for i in np.flatnonzero(~np.isfinite(q))]
            log.error("t=%.3f s: non-finite joint targets for %s; holding the last good", t_s, bad)
            return None if self._last_good is None else self._last_good.copy()
        # np.minimum / np.maximum: np.clip's Python wrapper costs more than the work here
        safe = np.minimum(np.maximum(q, self.q_min), self.q_max)
        changed = safe != q
        outside = np.flatnonzero(changed) if changed.any() else ()
        self.counts.limit_violations += len(outside)
        for i in outside:
            self._log_once("limit", i, t_s, "target %.4f rad outside [%.4f, %.4f]; clamped",
                           q[i], self.q_min[i], self.q_max[i])  # fmt: skip
        if self._last_good is not None:
            lo, hi = self._last_good - self.max_step_rad, self._last_good + self.max_step_rad
            stepped = np.minimum(np.maximum(safe, lo), hi)
            changed = stepped != safe
            cut = np.flatnonzero(changed) if changed.any() else ()
            self.counts.step_limited += len(cut)
            for i in cut:
                self._log_once("step", i, t_s, "step %.4f rad beyond %.4f rad; limited",
                               safe[i] - self._last_good[i], self.max_step_rad)  # fmt: skip
            safe = stepped
        self._last_good = safe
        return safe.copy()

    def velocity(self, v: np.ndarray, t_s: float) -> np.ndarray:
        """The velocity targets (18,) within the joints' limits (non-finite entries: 0)."""
        v = np.asarray(v, dtype=float)
        finite = v if not np.isnan(v).any() else np.where(np.isnan(v), 0.0, v)
        safe = np.minimum(np.maximum(finite, -self.v_max), self.v_max)
        kept = safe == v  # False where clamped or not finite
        changed = () if kept.all() else np.flatnonzero(~kept)
        self.counts.velocity_limited += len(changed)
        for i in changed:
            self._log_once("velocity", i, t_s, "velocity %.3f rad/s beyond %.3f; clamped",
                           v[i], self.v_max[i])  # fmt: skip
        return safe

    def _log_once(self, kind: str, i: int, t_s: float, fmt: str, *args) -> None:
        if (kind, int(i)) not in self._logged:
            self._logged.add((kind, int(i)))
            log.warning("t=%.3f s: %s " + fmt, t_s, self.names[i], *args)
