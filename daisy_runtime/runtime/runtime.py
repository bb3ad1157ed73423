"""The runtime: configuration, drivers and tasks wired together, on either clock.

    start    configure and activate every driver (a refusal stops here, drivers shut down)
    wait     each sensor's first sample (start_wait.py; on the wall clock before the first
             tick: a sensor silent past the timeout refuses the start, nothing commanded)
    run      the scheduler runs the tasks: the gait task at the base rate, the supervisor
             (faults, falls, goal, duration) and the progress line at 1 Hz
    stop     the gait task sits the robot down; then drivers are deactivated and shut down

Each tick is read -> update -> write, as ros2_control's controller manager does it: the runtime
reads each driver a task due at that tick declares (`reads`) once into a frozen `Inputs` with
the newest snapshot of every port, calls the task's `update(t_s, period_s, inputs)`, publishes
what it returns and writes the gait task's effects (the gated command, the LEDs) to the
actuators. Tasks hold no driver and no other task (ports.py). The run summary and telemetry
listen to the same snapshots.

Two clocks, the same tasks: `run_stepped` advances simulated time one base tick at a time
(the caller's `advance` steps the physics there first) on one thread, deterministic;
`run_realtime` gives each task its own thread at absolute deadlines on the wall clock.
The runtime never imports a simulator: it sees only the `DriverSet` and an `Observer`.
"""

from __future__ import annotations

import gc
import logging
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import replace
from typing import NoReturn

from threadpoolctl import threadpool_limits

from daisy_runtime.config import Scenario
from daisy_runtime.core.cpg import observe
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.rotations import yaw_of
from daisy_runtime.drivers.interface import (
    DriverSet,
    FaultSeverity,
    StartupCheck,
)
from daisy_runtime.perception.leg_odometry import LegOdometryEstimator
from daisy_runtime.perception.mapping import ElevationMapper
from daisy_runtime.planning.planner import FootholdPlanner
from daisy_runtime.ports import GaitSnapshot, GaitTargets, Inputs
from daisy_runtime.runtime.gait_reference import TeleopTask
from daisy_runtime.runtime.gait_task import GaitTask, Phase
from daisy_runtime.runtime.observers import OdometryObserver
from daisy_runtime.runtime.reader import TickReader
from daisy_runtime.runtime.record import RunRecord
from daisy_runtime.runtime.run_report import RunReport
from daisy_runtime.runtime.safety import Watchdogs
from daisy_runtime.runtime.scheduler import Scheduler, TaskSpec
from daisy_runtime.runtime.start_wait import FirstSamples, StartupError, StartWait, sources_of
from daisy_runtime.runtime.summary import Observer, RunSummary
from daisy_runtime.runtime.teleop import TeleopSource
from daisy_runtime.runtime.thread_plan import (
    START_LEAD_S,
    SWITCH_INTERVAL_S,
    fifo_priorities,
    release_phases,
)
from daisy_runtime.runtime.warm_up import warm_up
from daisy_runtime.telemetry.telemetry import Tap, Telemetry

log = logging.getLogger(__name__)

CONTROLLERS = ("open-loop", "adaptive")
MODES = ("sim", "rehearsal", "robot")
SUPERVISOR_RATE_HZ = 10.0
PROGRESS_RATE_HZ = 1.0
# BLAS threads while the runtime runs. OpenBLAS would split the field's matrix products over
# both cores with threads that spin while they wait: on 2 cores they took the 50 Hz task's
# core, and for a 60 x 60 field one thread is faster anyway (daisy-bench field_build_ms).
BLAS_THREADS = 1


def blas_threads_limited():
    """Context: BLAS libraries (numpy's, scipy's and so numba's) on BLAS_THREADS threads."""
    return threadpool_limits(limits=BLAS_THREADS, user_api="blas")


def after_task(name: str, hook: Callable[[float], None]):
    """A Runtime `wrap_task` that calls hook(t_s) after each run of the task `name` (a trace
    sampled at that task's rate); the other tasks run as they are."""

    def wrap(task: str, fn: Callable[[float], None]) -> Callable[[float], None]:
        if task != name:
            return fn

        def run(t_s: float) -> None:
            fn(t_s)
            hook(t_s)

        return run

    return wrap


class Runtime(RunReport, StartWait):
    def __init__(
        self,
        scenario: Scenario,
        drivers: DriverSet,
        observer: Observer | None,
        controller: str,
        seed: int,
        progress: bool = True,
        wrap_task: Callable[[str, Callable[[float], None]], Callable[[float], None]] | None = None,
        telemetry: Telemetry | None = None,
        teleop: TeleopSource | None = None,
        mode: str = "sim",
        go: bool | None = None,
        legs: list[int] | None = None,
    ):
        """wrap_task(name, run) -> run: replaces each task's function (benchmarks time them);
        telemetry: where the tasks' results are logged (telemetry.py), started and stopped with
        the run; teleop: the operator's commands (teleop.py; None: the gait walks as
        configured, as in the paper's experiments). mode: `sim`, `rehearsal` or `robot` (the
        summary's `mode`); go: walk once standing (default: in `sim` only; the robot and the
        rehearsal wait for `go()`, the teleop walk command or `--go`), taken once: after the
        modules let go (M-stop, a stall) the robot stands again and waits; legs: `--legs`.
        observer: who judges the course (the simulator's ground truth); None: the odometry."""
        if controller not in CONTROLLERS:
            raise ValueError(f"controller {controller!r}: expected one of {CONTROLLERS}")
        if mode not in MODES:
            raise ValueError(f"mode {mode!r}: expected one of {MODES}")
        self.mode = mode
        self.scenario = scenario
        self.drivers = drivers
        self.model = RobotModel.of(scenario.robot)  # built once, every task reads it
        # leg odometry (no odometry driver): an estimator task at the base rate
        self.estimator = (
            LegOdometryEstimator(self.model.geom, self.model.foot_radius_m)
            if drivers.odometry is None
            else None
        )
        # the ports: the newest snapshot each task published (ports.py)
        self.gait_snapshot: GaitSnapshot | None = None
        # called with every snapshot the gait publishes, after the run summary
        self.gait_listeners: list[Callable[[GaitSnapshot], None]] = []
        self.kernels_warm: dict[str, tuple] = {}  # set by the warm-up
        self.targets = GaitTargets()
        self.odometry = None  # the newest pose: the odometry driver's or the estimator's
        if observer is None:
            observer = OdometryObserver(lambda: self.odometry)
        self.observer = observer
        self.summary = RunSummary(
            scenario=scenario.scenario.name, controller=controller, seed=seed, observer=observer
        )
        adaptive = controller == "adaptive"
        self.watchdogs = Watchdogs(scenario.safety)
        self.gait = GaitTask(
            scenario,
            self.model,
            self.watchdogs,
            adaptive=adaptive,
            legs=legs,
            carrying=self.estimator is not None,
        )
        if (mode == "sim") if go is None else go:  # once: after a re-sync it waits for another
            self.gait.request_go()
        # Both controllers build the map, as in the paper; only the adaptive one corrects.
        self.mapper = ElevationMapper(scenario, self.model, adaptive=adaptive)
        self.planner = FootholdPlanner(scenario, self.model, adaptive=adaptive)
        self.first_samples = FirstSamples(sources_of(drivers))  # the start-up wait
        self.reader = TickReader(
            drivers, teleop, estimated=lambda: self.odometry, first=self.first_samples
        )
        self.standing_height_m: float | None = None  # the body's height when walking began
        self.progress = progress
        self.teleop = teleop
        self.duration_s = float("inf")
        self._wall_start = 0.0
        self._last_print = 0.0
        self._stopped_by: str | None = None
        self.started = threading.Event()  # set when start() has activated every driver
        self.driver_faults: list[tuple[float, str, str]] = []  # (t_s, device, code), errors
        self.fell_at_s: float | None = None
        self.teleop_task = (
            None if teleop is None else TeleopTask(scenario, teleop.name, self.watchdogs)
        )
        self._aborted = False
        self._start_failed: str | None = None  # a sensor gave nothing in its start-up wait
        self._sensor_checks: list[StartupCheck] = []
        base = scenario.rates.base_rate_hz
        tasks = [TaskSpec("cpg", base, self._gait_tick)]
        if self.estimator is not None:  # kinematic odometry: every base tick
            tasks.append(TaskSpec("odometry", base, self._odometry_tick))
        tasks += [
            TaskSpec("foothold", scenario.rates.foothold_rate_hz, self._foothold_tick),
            TaskSpec("map", scenario.rates.map_rate_hz, self._map_tick),
            TaskSpec("supervisor", SUPERVISOR_RATE_HZ, self._supervise),
            *([TaskSpec("teleop", SUPERVISOR_RATE_HZ, self._teleop)] if self.teleop else []),
            TaskSpec("progress", PROGRESS_RATE_HZ, self._progress),
        ]
        self.telemetry = telemetry
        self._period_s = 1.0 / base
        self.supervisor_inputs = Inputs(0.0)
        # apps/faults.py's judge of injected faults (`judge(run_record) -> summary["faults"]`),
        # set by the entry point that injected them
        self.judge: Callable[[RunRecord], list[dict]] | None = None
        self.tap = None if telemetry is None else Tap(telemetry, self)
        if self.tap is not None:
            tasks = [TaskSpec(t.name, t.rate_hz, self.tap.wrap(t.name, t.run)) for t in tasks]
        if wrap_task is not None:
            tasks = [TaskSpec(t.name, t.rate_hz, wrap_task(t.name, t.run)) for t in tasks]
        self.scheduler = Scheduler(scenario.rates.base_rate_hz, tasks)

    # --- lifecycle ---

    @property
    def startup_checks(self) -> list[StartupCheck]:
        """The actuators' start-up checks and the sensors' (robot and rehearsal)."""
        return [*self.drivers.actuators.startup_checks, *self._sensor_checks]

    def start(self) -> None:
        if self.telemetry is not None:
            self.telemetry.start()
        for step in ("configure", "activate"):
            if step == "activate":
                # The compiled kernels, once every device is found (a missing robot is
                # reported at once) and before any is active (the first run after an install
                # compiles them, ~20 s, which no activated device should wait through).
                self._warm_up()
            for driver in self.drivers.all():
                if not getattr(driver, step)():
                    faults = "; ".join(f"{f.code}: {f.message}" for f in driver.faults())
                    if step == "configure" and driver is not self.drivers.actuators:
                        self._sensor_checks.append(
                            StartupCheck("sensors", False, f"{driver.name}: {faults}")
                        )
                    self._refuse(f"{driver.name} refused to {step}: {faults}")
            if step == "configure":
                others = [d.name for d in self.drivers.all()[1:]]
                self._sensor_checks.append(
                    StartupCheck("sensors", True, ", ".join(others) + " configured")
                )
        # Everything built so far (models, compiled kernels, configuration) lives as long as
        # the run: freeze it out of the garbage collector's sight, or each full collection
        # scans it all again (it cost the 50 Hz tick ~30 % on average, daisy-bench).
        gc.collect()
        gc.freeze()
        self.started.set()

    def _refuse(self, why: str) -> NoReturn:
        """The start refused: the LED says so (where the modules were found), all shut down."""
        self.drivers.actuators.set_led("refused")
        self.shutdown()
        raise StartupError(why)

    def shutdown(self) -> None:
        for driver in self.drivers.all():
            driver.shutdown()
        if self.telemetry is not None:
            self.telemetry.stop()  # what is queued is written, the log closed

    def go(self) -> None:
        """Walk once standing (the robot and the rehearsal wait for it)."""
        self.gait.request_go()

    def request_stop(self, reason: str) -> None:
        if self._stopped_by is None:
            self._stopped_by = reason
            log.info("stop requested: %s", reason)
        self.gait.request_stop()

    def abort(self, reason: str) -> None:
        """Stop at once (a second Ctrl-C): the loops end, the drivers are deactivated and the
        modules stop by themselves when their command lifetime runs out."""
        log.error("aborted: %s; no more commands (the modules stop on their lifetime)", reason)
        self._aborted = True

    @property
    def finished(self) -> bool:
        ended = self._aborted or self._start_failed is not None or self.gait.done
        return ended or self.summary.fell or self.gait.abort_requested

    def _warm_up(self) -> None:
        """Every task's compiled kernels, once, on throw-away data (nothing changes); then
        `kernels_warm` holds what was loaded (core/kernels.py), which no tick should add to."""

        def map_and_planner() -> None:
            snap = self.mapper.warm_up(self.gait.first_pose_q)
            out = observe(self.gait.state, self.gait.gains)
            self.planner.warm_up(self.gait.snapshot(0.0), out.phase, out.stance, snap.height_at)

        parts = [("the gait", self.gait.warm_up)]
        if self.estimator is not None:
            parts.append(("the odometry", self.estimator.warm_up))
        self.kernels_warm = warm_up([*parts, ("the map and the planner", map_and_planner)])

    # --- tasks: read -> update -> write ---

    def _inputs(self, t_s: float, reads: tuple[str, ...]) -> Inputs:
        samples = self.reader.read(t_s, reads)
        if self.estimator is None and "odometry" in samples:  # the driver's pose is the port's
            self.odometry = samples["odometry"]
        return Inputs(
            t_s,
            **samples,
            gait=self.gait_snapshot,
            targets=self.targets,
            perception=self.mapper.perception,
        )

    def _gait_tick(self, t_s: float) -> None:
        snap = self.gait.update(t_s, self._period_s, self._inputs(t_s, GaitTask.reads))
        self.gait_snapshot = snap
        actuators = self.drivers.actuators
        for kind, value in snap.effects:  # in the order the task made them
            if kind == "command":
                actuators.write(value)
            else:
                actuators.set_led(value)
        self._on_gait(snap)
        for listener in self.gait_listeners:
            listener(snap)

    def _on_gait(self, snap: GaitSnapshot) -> None:
        """The run summary, listening to the gait's snapshots."""
        s = self.summary
        for event in snap.events:
            if event == "walk_tick":
                s.on_tick(snap.t_s, snap.imu)
            elif event == "start_walking":
                if self.standing_height_m is None:
                    self.standing_height_m = float(self.observer.body_pose()[0][2])
                s.start_walking(snap.t_s)
            elif event == "stop_walking":
                s.stop_walking(snap.t_s)
        c = snap.gate_counts
        s.nan_commands, s.limit_violations = c.nan_commands, c.limit_violations
        s.step_limited, s.velocity_limited = c.step_limited, c.velocity_limited
        s.ik_unreachable = snap.ik_unreachable

    def _odometry_tick(self, t_s: float) -> None:
        est = self.estimator.update(t_s, self._period_s, self._inputs(t_s, self.estimator.reads))
        if est is not None:
            self.odometry = est

    def _foothold_tick(self, t_s: float) -> None:
        inputs = self._inputs(t_s, FootholdPlanner.reads)
        targets = self.planner.update(t_s, 1.0 / self.scenario.rates.foothold_rate_hz, inputs)
        if targets is not None:
            self.targets = targets

    def _map_tick(self, t_s: float) -> None:
        inputs = self._inputs(t_s, ElevationMapper.reads)
        if self.mapper.wants_depth(inputs):  # a frame is taken only when it can be used
            inputs = replace(inputs, depth=self.reader.read(t_s, ("depth",))["depth"])
        self.mapper.update(t_s, 1.0 / self.scenario.rates.map_rate_hz, inputs)

    def set_fallback(self, reason: str | None, clear_map: bool = False) -> None:
        """Freeze the map and open the loop (reason given), or resume (None): the safety
        reaction to a stalled depth camera or lost odometry. Open, no correction is made or
        changed: the legs in the air land where their corrections were taking them, every
        later swing runs the nominal CPG and the body shift stays as it is."""
        self.mapper.set_fallback(reason, clear_map)
        self.planner.fallback = reason

    @property
    def fallback(self) -> str | None:
        return self.mapper.fallback

    def _faults(self) -> list:
        faults = [f for driver in self.drivers.all() for f in driver.faults()]
        return faults + (self.estimator.faults() if self.estimator is not None else [])

    def _supervise(self, t_s: float) -> None:
        for fault in self._faults():
            if self.first_samples.owns(fault):
                continue  # "nothing yet": the start-up wait's lines say it (start_wait.py)
            level = logging.ERROR if fault.severity is FaultSeverity.ERROR else logging.WARNING
            log.log(level, "t=%.2f s: %s %s: %s", t_s, fault.device, fault.code, fault.message)
            if fault.severity is FaultSeverity.ERROR:
                self.driver_faults.append((t_s, fault.device, fault.code))
                if self.gait.phase is not Phase.DONE:
                    self.request_stop(f"fault {fault.device}/{fault.code}")
        inputs = self._inputs(t_s, ("odometry", "imu", "status"))
        self.supervisor_inputs = inputs
        self._first_samples_late(t_s, self.first_samples.overdue(t_s))
        self._watch_sensors(t_s)
        if self.gait.phase is Phase.WALK:
            self.summary.on_supervise(t_s)
        if self.observer.fallen() and self.gait.phase is Phase.WALK:
            self.summary.fell = True
            self.request_stop("fall")
        if self.summary.fell and self.fell_at_s is None:
            self.fell_at_s = t_s
        if self.summary.time_to_goal_s is not None:
            self.request_stop("goal reached")
        if t_s >= self.duration_s:
            self.request_stop("duration")

    def _teleop(self, t_s: float) -> None:
        """The operator's newest command into the gait (runtime/gait_reference.py)."""
        cmd = self.reader.read(t_s, ("teleop",))["teleop"]
        imu = self.gait_snapshot.imu if self.gait_snapshot is not None else None
        yaw = None if imu is None else yaw_of(imu.orientation_wxyz)
        gait = None if self.gait_snapshot is None else self.gait_snapshot.gait
        go, ref = self.teleop_task.update(t_s, cmd, self.gait.phase is Phase.WALK, yaw, gait)
        if go:
            self.gait.request_go()
        if ref is not None:
            self.gait.set_reference(ref, t_s)

    @property
    def teleop_first_s(self) -> float | None:
        """When the first teleop command was seen (s; None: none yet, or no teleop)."""
        return None if self.teleop_task is None else self.teleop_task.first_s

    def _watch_sensors(self, t_s: float) -> None:
        """The supervisor's watchdogs (safety.py) and their reactions."""
        if self.mapper.last_frame_s is not None:
            self.watchdogs.depth_frame_seen(self.mapper.last_frame_s)
        inputs = self.supervisor_inputs
        events = self.watchdogs.check(
            t_s,
            inputs.odometry,
            inputs.imu,
            camera_present=self.drivers.depth_camera is not None,
            waiting=self.first_samples.waiting(legs=self.estimator is not None),
        )
        for e in events:
            level = logging.ERROR if e.tripped else logging.WARNING
            log.log(level, "t=%.2f s: %s watchdog: %s: %s", t_s, e.watchdog, e.detail, e.reaction)
            if e.watchdog in ("tilt", "imu") and e.tripped and self.gait.phase is not Phase.DONE:
                self.request_stop(f"{e.watchdog}: {e.detail}")
        ok = self.watchdogs.vision_ok
        if not ok and self.fallback is None:
            why = [n for n in ("depth", "odometry") if self.watchdogs.tripped[n]]
            self.set_fallback(f"{' and '.join(why)} watchdog")
        elif ok and self.fallback is not None:
            # the odometry frame may have moved under a frozen map: rebuild it
            self.set_fallback(None, clear_map="odometry" in self.fallback)

    # --- clocks ---

    def run_stepped(self, duration_s: float, advance: Callable[[float], None]) -> dict:
        """Stepped clock: deterministic, as fast as the machine allows."""
        self.duration_s = duration_s
        self._wall_start = time.perf_counter()
        self.start()
        self.first_samples.begin(0.0)  # the sources arrive within the first ticks
        try:
            limit = int(round((duration_s + self._tail_s()) * self.scenario.rates.base_rate_hz))
            with blas_threads_limited():
                self.scheduler.run_stepped(limit, advance=advance, stop=lambda: self.finished)
        finally:
            self.shutdown()
        return self._finished_summary()

    def run_realtime(self, duration_s: float, stop_event: threading.Event | None = None) -> dict:
        """Real time: one thread per task at absolute deadlines (the robot, the viewer)."""
        self.duration_s = duration_s
        self._wall_start = time.perf_counter()
        self.start()
        self._await_first_samples()
        stop_event = stop_event or threading.Event()
        watcher = threading.Thread(target=self._watch, args=(stop_event,), daemon=True)
        watcher.start()
        switch = sys.getswitchinterval()
        sys.setswitchinterval(SWITCH_INTERVAL_S)
        try:
            spin = self.scenario.rates.spin_ms / 1e3
            with blas_threads_limited():
                self.scheduler.run_realtime(
                    duration_s + self._tail_s(),
                    stop_event=stop_event,
                    fifo_priority=fifo_priorities(self.scenario.rates),
                    spin_s={"cpg": spin},  # alone: a second poller holds the GIL at deadlines
                    phase_s=release_phases(self.scenario.rates, self.scheduler.task_names),
                    lead_s=START_LEAD_S,
                )
        finally:
            sys.setswitchinterval(switch)
            stop_event.set()
            self.shutdown()
        return self._finished_summary()

    def _watch(self, stop_event: threading.Event) -> None:
        while not stop_event.is_set():
            if self.finished:
                stop_event.set()
            stop_event.wait(0.05)

    def _tail_s(self) -> float:
        return self.scenario.startup.sit_down_s + 1.0
