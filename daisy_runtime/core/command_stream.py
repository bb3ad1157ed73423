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
def blend_command(a_pos, a_vel, a_eff, b_pos, b_vel, b_eff, w):
    """(3, n): rows position, velocity, effort of `blend` from command a to command b at w,
    elementwise. One call per sample: the feedback thread streams at 200 Hz."""
    n = b_pos.size
    out = np.empty((3, n))
    for i in range(n):
        out[0, i] = blend(a_pos[i], b_pos[i], w)
        out[1, i] = blend(a_vel[i], b_vel[i], w)
        out[2, i] = blend(a_eff[i], b_eff[i], w)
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
        blend_command(zero, zero, zero, zero, zero, zero, 0.5)  # loaded here, not in a stream

    def push(self, command: ActuatorCommand, t_s: float) -> None:
        """A new 50 Hz command, written at t_s (s): the segment from where the stream is now
        to it begins."""
        with self._lock:
            if self._to is None or t_s - self._t0 > self.hold_s:
                start = command  # nothing live to blend from: the command itself
            else:
                start = self._sample(min(t_s, self._t0 + self.period_s))
            self._from, self._to, self._t0 = start, command, float(t_s)

    def at(self, t_s: float) -> ActuatorCommand | None:
        """The command to send at t_s, or None: no segment live (nothing written for hold_s)."""
        with self._lock:
            if self._to is None or not (self._t0 <= t_s <= self._t0 + self.hold_s):
                return None
            return self._sample(t_s)

    def clear(self) -> None:
        """Stop streaming at once (the modules' lifetime then lets them go)."""
        with self._lock:
            self._from = self._to = None
            self._t0 = -np.inf

    def _sample(self, t_s: float) -> ActuatorCommand:
        w = min(max((t_s - self._t0) / self.period_s, 0.0), 1.0)
        a, b = self._from, self._to
        assert a is not None and b is not None  # sampled only while streaming
        pos, vel, eff = blend_command(
            a.position_rad,
            a.velocity_rad_s,
            a.effort_nm,
            b.position_rad,
            b.velocity_rad_s,
            b.effort_nm,
            w,
        )
        return ActuatorCommand(pos, vel, eff)
