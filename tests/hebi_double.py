"""A thin double around HEBI's own imitation group, only for what the imitation cannot do.

`hebi.util.create_imitation_group(18)` takes real `hebi.GroupCommand` objects and gives real
`hebi.GroupFeedback`, at the feedback frequency through feedback handlers. It does not report
a measured position when the last command had none (a gains command), has no M-stop, thermal
state or module IMU to set, and never loses a module. `DaisyDouble` forwards everything to it
and adds exactly those: held positions, injected M-stop / thermal / orientation / dropouts, a
switch that refuses acknowledgements, and a record of the commands sent.
"""

from __future__ import annotations

import hebi
import numpy as np


class _FeedbackView:
    """The fields the driver reads, from the real GroupFeedback with the double's overrides."""

    def __init__(self, fbk, double: DaisyDouble):
        self._fbk, self._d = fbk, double

    def __getattr__(self, name):
        d = self._d
        value = getattr(self._fbk, name)
        if name == "position":
            value = np.where(np.isnan(value), d.held_position, value)
            value = np.where(d.dropped, np.nan, value)
        elif name in ("velocity", "effort"):
            value = np.where(d.dropped, np.nan, np.nan_to_num(value))
        elif name == "mstop_state":
            value = d.mstop.astype(int)
        elif name == "temperature_state":
            value = d.thermal.astype(int)
        elif name == "orientation" and d.orientation is not None:
            value = d.orientation
        return value


class DaisyDouble:
    def __init__(self, size: int = 18, position=None):
        self.group = hebi.util.create_imitation_group(size)
        self.size = size
        self.held_position = np.zeros(size) if position is None else np.asarray(position, float)
        self.mstop = np.zeros(size, dtype=bool)
        self.thermal = np.zeros(size, dtype=bool)
        self.dropped = np.zeros(size, dtype=bool)
        self.orientation: np.ndarray | None = None
        self.acknowledge = True
        self.acknowledged: list[hebi.GroupCommand] = []
        self.sent = 0

    # forwarded group API
    @property
    def feedback_frequency(self):
        return self.group.feedback_frequency

    @feedback_frequency.setter
    def feedback_frequency(self, hz):
        self.group.feedback_frequency = hz

    @property
    def command_lifetime(self):
        return self.group.command_lifetime

    @command_lifetime.setter
    def command_lifetime(self, ms):
        self.group.command_lifetime = ms

    def add_feedback_handler(self, handler):
        self.group.add_feedback_handler(lambda fbk: handler(_FeedbackView(fbk, self)))

    def clear_feedback_handlers(self):
        self.group.clear_feedback_handlers()

    def send_command(self, cmd) -> bool:
        self.sent += 1
        ok = self.group.send_command(cmd)
        p = np.asarray(cmd.position, float)
        self.held_position = np.where(np.isnan(p), self.held_position, p)
        return ok

    def send_command_with_acknowledgement(self, cmd, timeout_ms=None) -> bool:
        if not self.acknowledge:
            return False
        copy = hebi.GroupCommand(self.size)
        copy.copy_from(cmd)
        self.acknowledged.append(copy)
        return self.group.send_command_with_acknowledgement(cmd)


class FakeLookup:
    """A lookup whose network holds `entries` ((family, name) pairs) and no complete group."""

    class _Entry:
        def __init__(self, family, name):
            self.family, self.name = family, name

    def __init__(self, entries=(), group=None):
        self.entrylist = [self._Entry(f, n) for f, n in entries]
        self.group = group
        self.asked: list[tuple[list[str], list[str]]] = []

    def get_group_from_names(self, families, names, timeout_ms=None):
        self.asked.append((list(families), list(names)))
        return self.group
