"""The 200 Hz command stream's timing as the feedback handler sends it.

- `interval_ms`: between consecutive commands sent (the feedback rate's period, 5 ms for the
  kit), and `jitter_ms`: each interval's distance from that period; `feedback_jitter_ms`, the
  same of the feedback messages' arrivals, the stream's baseline (a command is sent from the
  handler of each message, so the stream cannot be steadier than the messages);
- `latency_ms`: from a feedback message's arrival to the first command sent after the 50 Hz
  command computed from it (that message being the newest when the tick read the feedback).
  The stream then blends toward the new command over one base period (core/command_stream.py):
  the figure is when the new command starts reaching the modules, not when it is reached.

Bounded: the newest RING samples of each are kept.
"""

from __future__ import annotations

import threading

import numpy as np

from daisy_runtime.core.sample_stats import stats

RING = 60_000  # samples kept: five minutes of 200 Hz commands


class _Ring:
    """The newest RING samples (s) of one series."""

    def __init__(self) -> None:
        self._a = np.zeros(RING)
        self._n = 0

    def add(self, x: float) -> None:
        self._a[self._n % RING] = x
        self._n += 1

    def values(self) -> np.ndarray:
        return self._a[: min(self._n, RING)].copy()


class StreamTiming:
    """Thread-safe: `read` and `commanded` from the 50 Hz task, `arrived` and `sent` from the
    SDK's thread. Times in seconds on the driver's clock."""

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)  # the stream's nominal interval (the feedback period)
        self._lock = threading.Lock()
        self._interval, self._latency, self._arrival = _Ring(), _Ring(), _Ring()
        self._last_sent: float | None = None
        self._last_arrival: float | None = None
        self._read: float | None = None  # arrival of the newest message the 50 Hz task read
        self._pending: float | None = None  # arrival of the message the newest command used

    def arrived(self, t_s: float) -> None:
        """A feedback message arrived at t_s."""
        with self._lock:
            if self._last_arrival is not None:
                self._arrival.add(t_s - self._last_arrival)
            self._last_arrival = t_s

    def read(self, stamp_s: float) -> None:
        """The 50 Hz task read the feedback message that arrived at stamp_s."""
        with self._lock:
            self._read = stamp_s

    def commanded(self) -> None:
        """The 50 Hz task wrote a command computed from what it read last."""
        with self._lock:
            self._pending = self._read

    def sent(self, t_s: float) -> None:
        """The stream sent a command at t_s."""
        with self._lock:
            if self._last_sent is not None:
                self._interval.add(t_s - self._last_sent)
            self._last_sent = t_s
            if self._pending is not None:
                self._latency.add(t_s - self._pending)
                self._pending = None

    def summary(self) -> dict:
        """interval_ms, jitter_ms (|interval - period|), feedback_jitter_ms, latency_ms: p50,
        p99, max and n of each."""
        with self._lock:
            interval, latency = self._interval.values(), self._latency.values()
            arrival = self._arrival.values()
        return {
            "period_ms": self.period_s * 1e3,
            "interval_ms": stats(interval, 1e3),
            "jitter_ms": stats(np.abs(interval - self.period_s), 1e3),
            "feedback_jitter_ms": stats(np.abs(arrival - self.period_s), 1e3),
            "latency_ms": stats(latency, 1e3),
        }
