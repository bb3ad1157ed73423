"""The 50 Hz commands as the modules receive them: at the feedback rate, interpolated.

The CPG ticks at the base rate; HEBI's modules take commands at 200 Hz (the kit's rate). A
command written at t_k starts a segment that goes linearly from the previous target to it over
one base period (position, velocity and effort alike), so the targets the joints see never
step at 50 Hz; they lag the 50 Hz command by up to one period. A segment is streamed until
`hold_s` after it began: when the 50 Hz task stops writing (a stall, a crash) the stream stops
too, and the modules' command lifetime lets them go, as it would without the stream.
NaN entries ("not commanded") are never blended: where either end is NaN the newest value goes.
"""

from __future__ import annotations

import threading

import numpy as np

from daisy_runtime.core.kernels import kernel
from daisy_runtime.messages import ActuatorCommand


@kernel()
def blend(x: float, y: float, w: float) -> float:
    """x + w (y - x); y itself where x or y is NaN ("not commanded")."""
    return y if np.isnan(x) or np.isnan(y) else x + w * (y - x)


@kernel()
def blend_commands(a_pos, a_vel, a_eff, b_pos, b_vel, b_eff, times_s, t0_s, period_s):
    """(len(times_s), 3, n): at each time t, rows position, velocity, effort of `blend` from
    command a to command b at w = (t - t0_s) / period_s clipped to [0, 1], elementwise. One
    call for all the samples until the next 50 Hz command (the simulated modules), or for one
    (the feedback thread, at 200 Hz)."""
    n = b_pos.size
    out = np.empty((times_s.size, 3, n))
    for k in range(times_s.size):
        w = min(max((times_s[k] - t0_s) / period_s, 0.0), 1.0)
        for i in range(n):
            out[k, 0, i] = blend(a_pos[i], b_pos[i], w)
            out[k, 1, i] = blend(a_vel[i], b_vel[i], w)
            out[k, 2, i] = blend(a_eff[i], b_eff[i], w)
    return out


class CommandStream:
    """Thread-safe: `push` from the 50 Hz task, `at` from the SDK's feedback thread."""

    def __init__(self, period_s: float, hold_s: float | None = None):
        """period_s: the base period (s); hold_s: how long a segment is streamed after it
        began (default two periods)."""
        self.period_s = float(period_s)
        self.hold_s = 2.0 * self.period_s if hold_s is None else float(hold_s)
        self._lock = threading.Lock()
        self._from: ActuatorCommand | None = None
        self._to: ActuatorCommand | None = None
        self._t0 = -np.inf
        zero = np.zeros(18)
        blend_commands(zero, zero, zero, zero, zero, zero, np.zeros(1), 0.0, 1.0)  # loaded here

    def push(self, command: ActuatorCommand, t_s: float) -> None:
        """A new 50 Hz command, written at t_s (s): the segment from where the stream is now
        to it begins."""
        with self._lock:
            if self._to is None or t_s - self._t0 > self.hold_s:
                start = command  # nothing live to blend from: the command itself
            else:
                (start,) = self._samples((min(t_s, self._t0 + self.period_s),))
            self._from, self._to, self._t0 = start, command, float(t_s)

    def at(self, t_s: float) -> ActuatorCommand | None:
        """The command to send at t_s, or None: no segment live (nothing written for hold_s)."""
        return self.at_times((t_s,))[0]

    def at_times(self, times_s) -> list[ActuatorCommand | None]:
        """`at` of each of times_s (s), blended in one call."""
        with self._lock:
            if self._to is None:
                return [None] * len(times_s)
            start, end = self._t0, self._t0 + self.hold_s
            sampled = self._samples(times_s)
            return [c if start <= t <= end else None for c, t in zip(sampled, times_s, strict=True)]

    def clear(self) -> None:
        """Stop streaming at once (the modules' lifetime then lets them go)."""
        with self._lock:
            self._from = self._to = None
            self._t0 = -np.inf

    def _samples(self, times_s) -> list[ActuatorCommand]:
        a, b = self._from, self._to
        assert a is not None and b is not None  # sampled only while streaming
        out = blend_commands(
            a.position_rad,
            a.velocity_rad_s,
            a.effort_nm,
            b.position_rad,
            b.velocity_rad_s,
            b.effort_nm,
            np.array(times_s, dtype=float),
            self._t0,
            self.period_s,
        )
        return [ActuatorCommand(pos, vel, eff) for pos, vel, eff in out]
