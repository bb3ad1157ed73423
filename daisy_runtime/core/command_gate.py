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
from dataclasses import dataclass, replace

import numpy as np

from daisy_runtime.core.kernels import kernel

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GateCounts:
    """The gate's interventions so far (replaced, never changed: a snapshot may hold it)."""

    nan_commands: int = 0
    limit_violations: int = 0  # (tick, joint) pairs clamped to the position limits
    step_limited: int = 0  # (tick, joint) pairs whose step from the last command was cut
    velocity_limited: int = 0  # (tick, joint) pairs whose velocity was clamped


@kernel()
def gate_positions(q, q_min, q_max, last_good, have_last, max_step):
    """The position check, (18,) arrays in rad: (safe, limited, stepped, finite). q clamped to
    [q_min, q_max] (`limited` marks the joints), then, when `have_last`, to within max_step of
    last_good (`stepped`). A non-finite q gives (a copy of last_good, none, none, False)."""
    n = q.shape[0]
    limited, stepped = np.zeros(n, dtype=np.bool_), np.zeros(n, dtype=np.bool_)
    if not np.isfinite(q).all():
        return last_good.copy(), limited, stepped, False
    safe = np.empty(n)
    for i in range(n):
        s = min(max(q[i], q_min[i]), q_max[i])
        limited[i] = s != q[i]
        if have_last:
            cut = min(max(s, last_good[i] - max_step), last_good[i] + max_step)
            stepped[i] = cut != s
            s = cut
        safe[i] = s
    return safe, limited, stepped, True


@kernel()
def gate_velocities(v, v_max):
    """The velocity check, (18,) in rad/s: (safe, clamped). NaN -> 0, then clamped to
    +-v_max; `clamped` marks every entry that changed (a NaN included)."""
    n = v.shape[0]
    safe, clamped = np.empty(n), np.zeros(n, dtype=np.bool_)
    for i in range(n):
        x = 0.0 if np.isnan(v[i]) else v[i]
        safe[i] = min(max(x, -v_max[i]), v_max[i])
        clamped[i] = not (safe[i] == v[i])
    return safe, clamped


class CommandGate:
    """The gate's state (the last good command) and its accounting; the checks themselves are
    the compiled `gate_positions` and `gate_velocities`, which the walking tick also calls
    inside its own compiled call and hands back here (`accept`, `accept_velocity`)."""

    def __init__(
        self,
        q_min: np.ndarray,
        q_max: np.ndarray,
        names: list[str],
        max_step_rad: float = np.inf,
        v_max: np.ndarray | float = np.inf,
    ):
        self.q_min = np.ascontiguousarray(q_min, dtype=float)
        self.q_max = np.ascontiguousarray(q_max, dtype=float)
        self.names = names
        self.max_step_rad = float(max_step_rad)
        self.v_max = np.array(np.broadcast_to(np.asarray(v_max, dtype=float), self.q_min.shape))
        self.counts = GateCounts()
        self._last_good: np.ndarray | None = None
        self._no_last = np.zeros_like(self.q_min)
        self._logged: set[tuple[str, int]] = set()

    @property
    def last_good(self) -> np.ndarray:
        """(18,) the last command let through (zeros before the first: see `has_last`)."""
        return self._no_last if self._last_good is None else self._last_good

    @property
    def has_last(self) -> bool:
        return self._last_good is not None

    def reset(self) -> None:
        """Forget the last command (the modules let go: the next one starts from where they
        are, not from what was last sent)."""
        self._last_good = None

    def check(self, q: np.ndarray, t_s: float) -> np.ndarray | None:
        """The position targets (18,) safe to send, or None when there is nothing safe yet."""
        q = np.ascontiguousarray(q, dtype=float)
        safe, limited, stepped, finite = gate_positions(
            q, self.q_min, self.q_max, self.last_good, self.has_last, self.max_step_rad
        )
        return self.accept(q, safe, limited, stepped, finite, t_s)

    def accept(self, q, safe, limited, stepped, finite: bool, t_s: float) -> np.ndarray | None:
        """Count and log what `gate_positions(q, ...)` returned and keep its result as the
        last good command; returns what check returns."""
        if not finite:
            self._count(nan_commands=1)
            bad = [self.names[i] for i in np.flatnonzero(~np.isfinite(q))]
            log.error("t=%.3f s: non-finite joint targets for %s; holding the last good", t_s, bad)
            return None if self._last_good is None else safe
        if limited.any():
            self._count(limit_violations=int(limited.sum()))
            for i in np.flatnonzero(limited):
                self._log_once(
                    "limit",
                    i,
                    t_s,
                    "target %.4f rad outside [%.4f, %.4f]; clamped",
                    q[i],
                    self.q_min[i],
                    self.q_max[i],
                )
        if stepped.any():
            last = self.last_good
            self._count(step_limited=int(stepped.sum()))
            for i in np.flatnonzero(stepped):
                self._log_once(
                    "step",
                    i,
                    t_s,
                    "step %.4f rad beyond %.4f rad; limited",
                    min(max(q[i], self.q_min[i]), self.q_max[i]) - last[i],
                    self.max_step_rad,
                )
        self._last_good = safe
        return safe.copy()

    def _count(self, **added: int) -> None:
        """A new GateCounts with `added` on: each snapshot holds the counts of its tick."""
        c = self.counts
        self.counts = replace(c, **{k: getattr(c, k) + n for k, n in added.items()})

    def velocity(self, v: np.ndarray, t_s: float) -> np.ndarray:
        """The velocity targets (18,) within the joints' limits (non-finite entries: 0)."""
        v = np.ascontiguousarray(v, dtype=float)
        safe, clamped = gate_velocities(v, self.v_max)
        return self.accept_velocity(v, safe, clamped, t_s)

    def accept_velocity(self, v, safe, clamped, t_s: float) -> np.ndarray:
        """Count and log what `gate_velocities(v, ...)` returned; returns safe."""
        if clamped.any():
            self._count(velocity_limited=int(clamped.sum()))
            for i in np.flatnonzero(clamped):
                self._log_once(
                    "velocity",
                    i,
                    t_s,
                    "velocity %.3f rad/s beyond %.3f; clamped",
                    v[i],
                    self.v_max[i],
                )
        return safe

    def _log_once(self, kind: str, i: int, t_s: float, fmt: str, *args) -> None:
        if (kind, int(i)) not in self._logged:
            self._logged.add((kind, int(i)))
            log.warning("t=%.3f s: %s " + fmt, t_s, self.names[i], *args)
