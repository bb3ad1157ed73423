"""Conditions reported on their edges: once when a condition begins, once when it ends.

A condition that holds over many checks (a sensor with nothing to give at every read, a run of
lost frames, a scheduler refusal every task thread meets) is keyed by (source, condition):
`rise` answers True only at the check where it begins and `fall` only at the one where it
ends, so whoever logs or records it does so once per outage and once per recovery, however
often it is checked. Drivers, the scheduler and the runtime's start-up wait share this one
mechanism instead of a flag each. Thread safe: the real-time tasks' threads share instances.
"""

from __future__ import annotations

import threading


class Edges:
    """The conditions on now, keyed by (source, condition)."""

    def __init__(self) -> None:
        self._on: set[tuple[str, str]] = set()
        self._lock = threading.Lock()

    def rise(self, source: str, condition: str) -> bool:
        """The condition holds now: True when it did not before (the edge to report)."""
        key = (source, condition)
        with self._lock:
            if key in self._on:
                return False
            self._on.add(key)
            return True

    def fall(self, source: str, condition: str) -> bool:
        """The condition no longer holds: True when it did (the recovery to report)."""
        if not self._on:  # the common case, every good read: no lock taken
            return False
        key = (source, condition)
        with self._lock:
            if key not in self._on:
                return False
            self._on.discard(key)
            return True

    def update(self, source: str, condition: str, on: bool) -> bool:
        """`rise` when `on`, else `fall`: True at either edge."""
        return self.rise(source, condition) if on else self.fall(source, condition)

    def on(self, source: str, condition: str) -> bool:
        """Whether the condition holds (it rose and has not fallen)."""
        with self._lock:
            return (source, condition) in self._on
