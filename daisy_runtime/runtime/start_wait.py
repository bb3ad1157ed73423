"""The start-up wait for each sensor's first sample, a step of its own.

Each source the drivers give (actuator feedback, the IMU, the odometry driver's pose, depth
frames) is waited for from `begin`: one line says so per source, one when its first sample
arrives (`seen`, fed by every read). Until then the source is its own: its watchdog does not
count (`waiting`) and the drivers' "nothing yet" faults are the wait's (`owns`), so a slow
start is quiet. A source asked for that has not delivered within `timeout_s` is `overdue`:
once, and the runtime then refuses to stand up or stops safely (runtime.py).

On the wall clock the runtime waits here before the first tick: nothing is commanded, the
devices stream already (a simulated world steps from `Runtime.started` on, so its clock never
lags the first tick's), and a sensor silent past the timeout refuses the start as a driver's
refusal does. On the stepped clock the sources arrive within the first ticks and the wait runs
alongside them.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from daisy_runtime.core.edges import Edges
from daisy_runtime.drivers.interface import DriverSet, StartupCheck
from daisy_runtime.runtime.gait_task import Phase

log = logging.getLogger(__name__)

FIRST_SAMPLE_TIMEOUT_S = 5.0  # a T265 tracks and a D435i streams well within this
POLL_S = 0.01  # how often the wall-clock wait reads the sources still waited for
# the port each source is read through -> what its first sample is called
SOURCES = {
    "feedback": "actuator feedback",
    "imu": "IMU sample",
    "odometry": "odometry pose",
    "depth": "depth frame",
}
# the drivers' "nothing has arrived yet" fault codes (drivers/, sim/fake_drivers.py)
NOT_YET = frozenset({"no_feedback", "no_sample", "no_pose"})


class StartupError(RuntimeError):
    """A driver refused to configure or activate (the message lists its faults), or a sensor
    gave nothing within its start-up wait (the message names it)."""


def sources_of(drivers: DriverSet) -> dict[str, str]:
    """{port: device name} of every source the drivers give (leg odometry is no driver's)."""
    out = {"feedback": drivers.actuators.name, "imu": drivers.imu.name}
    if drivers.odometry is not None:
        out["odometry"] = drivers.odometry.name
    if drivers.depth_camera is not None:
        out["depth"] = drivers.depth_camera.name
    return out


class FirstSamples:
    """Which sources have delivered since `begin`; times are the caller's clock (s)."""

    def __init__(self, sources: dict[str, str], timeout_s: float = FIRST_SAMPLE_TIMEOUT_S):
        self.sources = dict(sources)
        self.timeout_s = timeout_s
        self.devices = frozenset(sources.values())
        self.began_s: float | None = None
        self.arrived_s: dict[str, float] = {}  # port -> when its first sample came
        self._pending: dict[str, float | None] = {}  # port -> first asked for (None: not yet)
        self._edges = Edges()
        self._lock = threading.Lock()

    def begin(self, t_s: float) -> None:
        """The wait begins: one line per source."""
        with self._lock:
            self.began_s = t_s
            self._pending = dict.fromkeys(self.sources)
        for port in self.sources:
            log.info("waiting for the first %s (at most %g s)", SOURCES[port], self.timeout_s)

    @property
    def pending(self) -> list[str]:
        """The ports still waited for."""
        return list(self._pending)

    def waiting(self, legs: bool = False) -> frozenset[str]:
        """The ports whose watchdogs do not count yet (no first sample); legs: the odometry is
        the leg odometry's, which has no pose before both its sources (feedback, IMU)."""
        out = frozenset(self._pending)
        return out | {"odometry"} if legs and out & {"feedback", "imu"} else out

    def seen(self, port: str, sample: object, t_s: float) -> None:
        """A read of `port` at t_s gave `sample` (None: nothing yet)."""
        if port not in self._pending:  # the common case: arrived long ago, or not a source
            return
        with self._lock:
            if port not in self._pending:
                return
            if sample is None:
                if self._pending[port] is None:
                    self._pending[port] = t_s
                return
            del self._pending[port]
            self.arrived_s[port] = t_s
        log.info("first %s after %.2f s", SOURCES[port], t_s - (self.began_s or 0.0))

    def owns(self, fault) -> bool:
        """A driver's "nothing yet" fault about a source the wait covers (its lines say it)."""
        return self.began_s is not None and fault.code in NOT_YET and fault.device in self.devices

    def overdue(self, t_s: float) -> list[str]:
        """The ports asked for that gave nothing within timeout_s of being asked; each once."""
        with self._lock:
            late = [
                port
                for port, asked in self._pending.items()
                if asked is not None and t_s - max(asked, self.began_s or 0.0) >= self.timeout_s
            ]
        return [port for port in late if self._edges.rise("start", port)]

    def what(self, ports: list[str]) -> str:
        """The sources named: "IMU sample (imu), depth frame (depth_camera)"."""
        return ", ".join(f"{SOURCES[p]} ({self.sources[p]})" for p in ports)

    def missing(self, ports: list[str]) -> str:
        """What the error says: "no IMU sample (imu), no depth frame (depth_camera) within 5 s
        of the start"."""
        what = ", ".join(f"no {SOURCES[p]} ({self.sources[p]})" for p in ports)
        return f"{what} within {self.timeout_s:g} s of the start"


def wait_first_samples(
    first: FirstSamples,
    poll: Callable[[list[str], float], None],
    stopped: Callable[[], str | None],
) -> str | None:
    """The wall clock's start-up step: `poll(ports, t_s)` reads the sources still waited for
    until each has delivered. None when all did; else why not (nothing within the timeout, or
    `stopped()`'s reason: Ctrl-C while waiting)."""
    t0 = time.monotonic()
    first.begin(0.0)
    while True:
        t_s = time.monotonic() - t0
        poll(first.pending, t_s)
        if not first.pending:
            return None
        late = first.overdue(t_s)
        if late:
            return first.missing(first.pending)
        why = stopped()
        if why is not None:
            return f"stopped ({why}) waiting for the first {first.what(first.pending)}"
        time.sleep(POLL_S)


class StartWait:
    """The Runtime's start-up wait: before the first tick on the wall clock, alongside the
    first ticks on the stepped one (the supervisor asks `first_samples.overdue`)."""

    def _await_first_samples(self) -> None:
        """Wall clock: every sensor's first sample before the first tick (nothing commanded
        meanwhile; the simulated world and the drivers' clocks already run). One that gives
        nothing within the timeout refuses the start as a driver's refusal does."""
        why = wait_first_samples(
            self.first_samples,
            self.reader.poll,
            lambda: self._stopped_by or ("aborted" if self._aborted else None),
        )
        first = self.first_samples
        if why is None:
            came = ", ".join(f"{p} {t:.2f} s" for p, t in first.arrived_s.items())
            self._sensor_checks.append(StartupCheck("first_samples", True, came))
            return
        self._sensor_checks.append(StartupCheck("first_samples", False, why))
        self._refuse(why)  # as a driver's refusal (runtime.py)

    def _first_samples_late(self, t_s: float, late: list[str]) -> None:
        """Sensors asked for that gave nothing within the start-up timeout: one error; the run
        ends if nothing was commanded yet, else the robot stops walking and sits down."""
        if not late:
            return
        why = self.first_samples.missing(late)
        if self.gait.last_command is None:
            log.error("t=%.2f s: %s: nothing was commanded, the run ends", t_s, why)
            self._start_failed = why
        else:
            log.error("t=%.2f s: %s: stop walking, sit down", t_s, why)
            if self.gait.phase is not Phase.DONE:
                self.request_stop(why)

    def _finished_summary(self) -> dict:
        out = self._finish(self.scheduler.now_s)
        if self._start_failed is not None:
            out["startup_error"] = self._start_failed
        return out
