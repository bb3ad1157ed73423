"""Telemetry: what the runtime's tasks did, handed to a log writer that never blocks them.

The tasks do not know about it. `Tap.wrap` wraps each task's function (as the runtime builds
its tasks) so that after the task ran, references to what it produced (the joint
command, the feedback it read, the CPG state, the predicted and corrected footholds, the map
snapshot, the scheduler's statistics) go into a bounded queue: no copy, no encoding, no I/O in
the task's thread. These objects are replaced, never changed in place, by their producers, so
a reference is a snapshot. A writer thread drains the queue into a `Sink` (telemetry_mcap.py:
MCAP file and Foxglove live view), which does the encoding. A full queue drops the record and
counts it (`dropped`): a slow disk never stalls the 50 Hz task.

Topics and rates (the runtime's task rates; `TOPICS`):

    /config              once        the resolved scenario (JSON)
    /joints/command      50 Hz       position, velocity, effort (18 each)
    /joints/feedback     50 Hz       position, velocity, effort
    /cpg                 50 Hz       phase, a, b, c_x, c_y, omega, stance per leg
    /imu                 50 Hz       orientation, angular velocity, specific force
    /odometry            10 Hz       pose, confidence
    /tf                  10 Hz       odom -> body, body -> foot i and camera (FrameTransforms)
    /footholds           10 Hz       predicted and corrected footholds, support polygon
    /map/elevation       map rate    the elevation map (Grid)
    /map/potential       map rate    the potential field P (Grid; adaptive only)
    /depth/points        1 Hz        the depth frame's points, every 4th (PointCloud)
    /gate                on change   the command gate's interventions
    /watchdog            on event    watchdog trips and clears
    /scheduler           1 Hz        per-task statistics, telemetry drops
    /modules             10 Hz       the modules' M-stop, temperatures, voltage, lifetime lock
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any, Protocol

log = logging.getLogger(__name__)

TOPICS = (
    "/config",
    "/joints/command",
    "/joints/feedback",
    "/cpg",
    "/imu",
    "/odometry",
    "/tf",
    "/footholds",
    "/map/elevation",
    "/map/potential",
    "/depth/points",
    "/gate",
    "/watchdog",
    "/scheduler",
    "/modules",
)
DEPTH_RATE_HZ = 1.0  # point clouds are large: one frame a second is enough to look at
DEPTH_POINT_STRIDE = 4  # and every 4th of its points
FLUSH_PERIOD_S = 0.5  # the sink's data reaches the file at least this often (crash: < 1 s lost)
DRAIN_PERIOD_S = 0.05  # the writer wakes this often and writes what came in the meantime


class Sink(Protocol):
    """Where records go (the writer thread is its only caller)."""

    def write(self, topic: str, t_s: float, payload: Any) -> None: ...

    def flush(self) -> None: ...

    def close(self) -> None: ...


@dataclass
class TelemetryStats:
    queued: int = 0
    written: int = 0
    dropped: int = 0  # the queue was full: the record was not kept
    failed: int = 0  # the sink raised on the record (logged once per topic)
    per_topic: dict[str, int] = field(default_factory=dict)


class Telemetry:
    """A bounded queue and the thread that drains it into `sink`.

    put() never blocks and wakes nobody: the writer thread drains the queue every
    DRAIN_PERIOD_S in one batch (waking it at each record cost the 50 Hz task tens of
    microseconds per tick in thread hand-overs on this VM: daisy-bench telemetry_tick_us).
    start() / stop() bracket the run; stop() writes what is queued and closes the sink.
    """

    def __init__(self, sink: Sink, queue_size: int = 8192, flush_period_s: float = FLUSH_PERIOD_S):
        self.sink = sink
        self.stats = TelemetryStats()
        self._queue: collections.deque = collections.deque()
        self._max = queue_size
        self._flush_period_s = flush_period_s
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._failed_topics: set[str] = set()

    # --- producers (any thread) ---

    def put(self, topic: str, t_s: float, payload: Any) -> bool:
        """Queue one record; False (and counted in `dropped`) when the queue is full."""
        if len(self._queue) >= self._max:
            self.stats.dropped += 1
            return False
        self._queue.append((topic, t_s, payload))  # atomic: no lock, no wake-up
        self.stats.queued += 1
        return True

    # --- the writer ---

    def start(self) -> None:
        self._thread = threading.Thread(target=self._drain, name="telemetry", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Write what is queued, then close the sink (again: nothing)."""
        if self._stop.is_set():
            return
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        else:
            self._write_all()  # never started (a failed start-up): what was queued still
        self.sink.close()
        if self.stats.dropped:
            log.warning("telemetry: %d records dropped (queue full)", self.stats.dropped)

    def _drain(self) -> None:
        last_flush = time.monotonic()
        while not self._stop.is_set():
            self._write_all()
            now = time.monotonic()
            if now - last_flush >= self._flush_period_s:
                self.sink.flush()
                last_flush = now
            self._stop.wait(DRAIN_PERIOD_S)
        self._write_all()
        self.sink.flush()

    def _write_all(self) -> None:
        queue_ = self._queue
        while queue_:
            self._write(*queue_.popleft())

    def _write(self, topic: str, t_s: float, payload: Any) -> None:
        try:
            self.sink.write(topic, t_s, payload)
        except Exception:  # a bad record must not end the log: count it, say it once
            self.stats.failed += 1
            if topic not in self._failed_topics:
                self._failed_topics.add(topic)
                log.exception("telemetry: could not write a %s record", topic)
            return
        self.stats.written += 1
        self.stats.per_topic[topic] = self.stats.per_topic.get(topic, 0) + 1


# --- what each task's tick hands over -------------------------------------------------------


@dataclass(frozen=True)
class CpgTick:
    """The 50 Hz task's tick: references, encoded by the sink."""

    command: Any  # ActuatorCommand | None
    feedback: Any  # ActuatorFeedback | None
    params: Any  # CpgParameters
    output: Any  # CpgOutput | None
    imu: Any  # ImuSample | None


@dataclass(frozen=True)
class FootholdTick:
    """The 10 Hz tick: the pose, the measured joints (feet and support polygon) and, for the
    adaptive controller, the predicted and corrected footholds (world xy, NaN = none)."""

    odometry: Any  # OdometrySample
    feedback: Any  # ActuatorFeedback | None
    stance: Any  # (6,) bool | None
    predicted_xy_m: Any  # (6, 2) | None
    corrected_xy_m: Any  # (6, 2) | None


class Tap:
    """Wraps the runtime's tasks to hand their results to `telemetry` (see the module doc).

    `runtime` is read only: its ports (the gait's snapshot, the odometry, the map and the
    planner's footholds), the watchdogs, the scheduler. Records carry the task's time t_s (s
    since the run began).
    """

    def __init__(self, telemetry: Telemetry, runtime):
        self.telemetry = telemetry
        self.runtime = runtime
        self._gate_seen: tuple = ()
        self._events_seen = 0
        self._perception = None
        self._frame_stamp = None
        self._next_depth_s = 0.0
        self._config_sent = False

    def wrap(self, name: str, run: Callable[[float], None]) -> Callable[[float], None]:
        """`run` followed by this tap's `_after_<name>` (looked up at each call, so that
        daisy-bench can time it), or `run` itself for a task the tap does not follow."""
        attr = f"_after_{name}"
        if not hasattr(self, attr):
            return run

        def tapped(t_s: float) -> None:
            run(t_s)
            getattr(self, attr)(t_s)

        return tapped

    def _after_cpg(self, t_s: float) -> None:
        gait, put = self.runtime.gait_snapshot, self.telemetry.put
        if not self._config_sent:
            self._config_sent = True
            put("/config", t_s, self.runtime.scenario)  # once, at the first tick
        fb = gait.feedback
        if fb is None:
            return
        put("/cpg", t_s, CpgTick(gait.command, fb, gait.params, gait.output, gait.imu))
        c = gait.gate_counts
        seen = (c.nan_commands, c.limit_violations, c.step_limited, c.velocity_limited)
        if seen != self._gate_seen:
            put("/gate", t_s, asdict(c))
            self._gate_seen = seen

    def _after_foothold(self, t_s: float) -> None:
        rt = self.runtime
        odo, gait, planner = rt.odometry, rt.gait_snapshot, rt.planner
        if odo is None or gait is None:
            return
        out = gait.output
        pred = planner.prediction if planner.adaptive else None
        self.telemetry.put(
            "/footholds",
            t_s,
            FootholdTick(
                odo,
                gait.feedback,
                None if out is None else out.stance,
                None if pred is None else pred.foothold_xy_m,
                planner.corrected_xy_m,
            ),
        )

    def _after_map(self, t_s: float) -> None:
        mapper = self.runtime.mapper
        perception = mapper.perception
        if perception is not None and perception is not self._perception:
            self._perception = perception
            self.telemetry.put("/map", t_s, perception)
        frame = mapper.last_frame
        if frame is not None and frame.stamp_s != self._frame_stamp and t_s >= self._next_depth_s:
            self._frame_stamp = frame.stamp_s
            self._next_depth_s = t_s + 1.0 / DEPTH_RATE_HZ
            self.telemetry.put("/depth/points", t_s, frame)

    def _after_supervisor(self, t_s: float) -> None:
        events = self.runtime.watchdogs.events
        for e in events[self._events_seen :]:
            self.telemetry.put("/watchdog", e.time_s, e)
        self._events_seen = len(events)
        status = self.runtime.supervisor_inputs.status
        if status is not None:
            self.telemetry.put("/modules", t_s, status)

    def _after_progress(self, t_s: float) -> None:
        stats = self.telemetry.stats
        self.telemetry.put(
            "/scheduler",
            t_s,
            {
                "tasks": [s.as_dict() | {"name": s.name} for s in self.runtime.scheduler.stats()],
                "telemetry": {
                    "queued": stats.queued,
                    "written": stats.written,
                    "dropped": stats.dropped,
                    "failed": stats.failed,
                },
            },
        )
