"""The runtime's read step: each driver read at most once per tick, whatever asks for it.

A task declares what it reads (`reads`: names in ports.READABLE). At tick t_s the first task
asking for a sample reads the driver; every later one at the same tick gets the same sample.
On the real-time clock the tasks' threads share the cache of the last few ticks under a lock.
Every driver read also tells the start-up wait (start_wait.py) what came: a source's first
sample ends its wait.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable
from typing import TYPE_CHECKING

from daisy_runtime.drivers.interface import DriverSet
from daisy_runtime.ports import READABLE

if TYPE_CHECKING:
    from daisy_runtime.runtime.start_wait import FirstSamples

_TICKS_KEPT = 4  # a slower task's thread may still be at an older tick than the 50 Hz one


class TickReader:
    def __init__(
        self,
        drivers: DriverSet,
        teleop=None,
        estimated: Callable | None = None,
        first: FirstSamples | None = None,
    ):
        """teleop: the operator's command source (`latest(t_s)`); estimated: the odometry
        estimate to hand out when there is no odometry driver (leg odometry); first: the
        start-up wait every driver read reports to."""
        self.drivers = drivers
        self.teleop = teleop
        self.estimated = estimated
        self.first = first
        self._ticks: OrderedDict[float, dict] = OrderedDict()
        self._lock = threading.Lock()

    def read(self, t_s: float, names: tuple[str, ...]) -> dict:
        """{name: sample} for each declared name at tick t_s."""
        with self._lock:
            cache = self._ticks.get(t_s)
            if cache is None:
                cache = self._ticks[t_s] = {}
                while len(self._ticks) > _TICKS_KEPT:
                    self._ticks.popitem(last=False)
            out = {}
            for name in names:
                if name == "odometry" and self.drivers.odometry is None:
                    # the estimator's port: it changes within the tick (after the gait task)
                    out[name] = self.estimated() if self.estimated is not None else None
                    continue
                if name not in cache:
                    cache[name] = self._read(name, t_s)
                    if self.first is not None:
                        self.first.seen(name, cache[name], t_s)
                out[name] = cache[name]
            return out

    def poll(self, names: list[str], t_s: float) -> None:
        """Read each of `names` once, outside any tick (the start-up wait before the first one);
        what came goes to the start-up wait only (a depth frame taken here is not fused)."""
        with self._lock:
            for name in names:
                sample = self._read(name, t_s)
                if self.first is not None:
                    self.first.seen(name, sample, t_s)

    def _read(self, name: str, t_s: float):
        d = self.drivers
        if name == "feedback":
            return d.actuators.read()
        if name == "status":
            return d.actuators.status()
        if name == "imu":
            return d.imu.read()
        if name == "odometry":
            return d.odometry.read()
        if name == "depth":
            return d.depth_camera.read() if d.depth_camera is not None else None
        if name == "teleop":
            return self.teleop.latest(t_s) if self.teleop is not None else None
        raise KeyError(f"{name!r} is not readable; expected one of {READABLE}")
