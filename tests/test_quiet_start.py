"""A quiet start: each sensor's first sample is a start-up step of its own.

A slow real-time start (the physics' first step late, as when the viewer's window takes a
while to open on a loaded machine) used to log one warning per task per check ("no feedback
received yet") and trip the feedback watchdog before the robot stood. Now: one waiting line
and one arrival line per sensor, no watchdog before the first sample, and a sensor that never
delivers is one error naming it, with nothing commanded (or the robot sat down)."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest

from daisy_runtime.config import FaultSpec, load_scenario
from daisy_runtime.core.edges import Edges
from daisy_runtime.drivers.hebi_imu import HebiBaseImu
from daisy_runtime.drivers.interface import FaultSeverity, Imu, LifecycleState
from daisy_runtime.runtime.runtime import Runtime, StartupError
from daisy_runtime.runtime.start_wait import SOURCES

from .conftest import CONFIGS

MOUNT = np.radians([30.0, 90.0, 150.0, -150.0, -90.0, -30.0])


def quick(scenario, odometry="t265"):
    """A 2 s stand-up on rigid servos, with a T265-like odometry driver: every source."""
    robot = scenario.robot
    sensors = robot.sensors.model_copy(update={"odometry": odometry})
    return scenario.model_copy(
        update={
            "startup": scenario.startup.model_copy(update={"stand_up_s": 2.0, "sit_down_s": 1.0}),
            "sim": scenario.sim.model_copy(update={"physics": "ideal"}),
            "robot": robot.model_copy(update={"sensors": sensors}),
        }
    )


def lines(caplog, level=logging.INFO, runtime_only: bool = False) -> list[str]:
    """The messages at `level` or above; runtime_only: the runtime's (runtime/), not the gate's
    joint-limit lines, which a 2 s stand-up meets."""
    return [
        r.getMessage()
        for r in caplog.records
        if r.levelno >= level and (not runtime_only or r.name.startswith("daisy_runtime.runtime"))
    ]


NAMED = SOURCES.items()  # port, what its first sample is called


def waiting_and_first(caplog) -> tuple[dict[str, int], dict[str, int]]:
    """How often each source's waiting line and its arrival line were logged."""
    text = lines(caplog)
    waits = {p: sum(m.startswith(f"waiting for the first {w} ") for m in text) for p, w in NAMED}
    firsts = {p: sum(m.startswith(f"first {w} after ") for m in text) for p, w in NAMED}
    return waits, firsts


def about_nothing_yet(caplog) -> list[str]:
    """Warnings about a sample not there yet (the flood this file is about)."""
    return [m for m in lines(caplog, logging.WARNING) if "yet" in m or "no_sample" in m]


class SilentImu(Imu):
    """An IMU that never delivers; like drivers/realsense.py's `_newest_sample` it records its
    "nothing yet" fault at every read."""

    def __init__(self):
        super().__init__("imu")
        self.reads = 0

    def read(self):
        self.reads += 1
        self.fault(0.0, "no_sample", "no IMU sample yet", FaultSeverity.WARNING)
        return None


class LateStart(threading.Event):
    """`Runtime.started` as a physics thread sees it when its viewer is still opening: the
    first time it is found set, `delay_s` later (the world then lags the runtime's clock)."""

    def __init__(self, delay_s: float):
        super().__init__()
        self.delay_s, self._late = delay_s, True

    def wait(self, timeout=None):
        ok = super().wait(timeout)
        if ok and self._late and threading.current_thread() is not threading.main_thread():
            self._late = False
            time.sleep(self.delay_s)
        return ok


# --- the edge-triggered helper and the drivers' faults -------------------------------------------


def test_an_outage_over_many_checks_is_one_line_and_its_recovery_one(caplog):
    edges, log = Edges(), logging.getLogger("test.edges")
    with caplog.at_level(logging.INFO, logger="test.edges"):
        for check in range(300):  # 100 good checks, 100 checks of an outage, 100 good again
            out = 100 <= check < 200
            if edges.update("imu", "no_sample", out):
                log.warning("imu: no sample" if out else "imu: samples again")
    assert lines(caplog) == ["imu: no sample", "imu: samples again"]
    assert not edges.on("imu", "no_sample") and not edges.fall("imu", "no_sample")
    assert edges.rise("imu", "no_sample") and not edges.rise("imu", "no_sample")
    assert edges.rise("depth_camera", "no_sample"), "each (source, condition) its own"
    assert edges.fall("depth_camera", "no_sample") and edges.on("imu", "no_sample")


def test_a_driver_with_nothing_yet_records_it_once_until_its_first_sample():
    """The HEBI base-module IMU before the first module feedback, read 200 times: one fault;
    the same again for a run of feedback without any orientation."""
    status = [None]
    imu = HebiBaseImu(lambda: status[0], MOUNT, clock=lambda: 1.0)
    for _ in range(200):
        assert imu.read() is None
    assert [f.code for f in imu.faults()] == ["no_sample"]

    class Feedback:
        orientation_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (18, 1))
        gyro_rad_s = np.zeros((18, 3))
        accel_mps2 = np.tile([0.0, 0.0, 9.81], (18, 1))
        stamp_s = 2.0

    status[0] = Feedback()
    assert imu.read() is not None
    Feedback.orientation_wxyz = np.full((18, 4), np.nan)
    for _ in range(50):
        assert imu.read() is None
    Feedback.orientation_wxyz = np.tile([1.0, 0.0, 0.0, 0.0], (18, 1))
    assert imu.read() is not None
    Feedback.orientation_wxyz = np.full((18, 4), np.nan)
    assert imu.read() is None
    assert [f.code for f in imu.faults()] == ["nan", "nan"], "once per outage"


@pytest.mark.wallclock
def test_a_scheduling_refusal_every_task_meets_is_logged_once(caplog):
    """SCHED_FIFO refused to each of five task threads (an invalid priority): one line, and
    each task's refusal still in `fifo_status`."""
    from daisy_runtime.runtime.scheduler import Scheduler, TaskSpec

    names = [f"task{i}" for i in range(5)]
    sched = Scheduler(50.0, [TaskSpec(n, 50.0, lambda t: None) for n in names])
    with caplog.at_level(logging.WARNING, logger="daisy_runtime"):
        sched.run_realtime(0.05, fifo_priority=dict.fromkeys(names, 0))
    assert sum("SCHED_FIFO" in m for m in lines(caplog, logging.WARNING)) == 1
    assert set(sched.fifo_status) == set(names)
    assert all(v is not True for v in sched.fifo_status.values())


# --- the stepped clock ---------------------------------------------------------------------------


def test_a_stepped_run_logs_one_waiting_and_one_first_line_per_sensor(caplog, flat):
    from daisy_runtime.sim.launch import make_sim

    scenario = quick(flat)
    backend = make_sim(scenario, 0)
    rt = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    with caplog.at_level(logging.INFO, logger="daisy_runtime"):
        summary = rt.run_stepped(1.0, backend.world.step_to)
    waits, firsts = waiting_and_first(caplog)
    assert waits == dict.fromkeys(SOURCES, 1) and firsts == dict.fromkeys(SOURCES, 1)
    # the first tick reads before the first samples' latency: that is the wait's, not a warning
    assert about_nothing_yet(caplog) == [], lines(caplog)
    assert [e for e in summary["safety_events"] if e["time_s"] < 1.0] == []
    assert "startup_error" not in summary
    assert rt.first_samples.arrived_s["feedback"] <= 0.05


def test_a_sensor_silent_while_the_legs_stand_is_one_error_and_the_robot_sits(caplog, flat):
    """Stepped: the feedback came (it stands up), the IMU never does: its watchdog does not
    trip on a source that never started; the start-up timeout is one error naming it, and the
    robot stops and sits down."""
    from daisy_runtime.sim.launch import make_sim

    scenario = quick(flat, odometry="legs")
    backend = make_sim(scenario, 0, depth_camera=False)
    imu = backend.drivers.imu = SilentImu()
    rt = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    rt.first_samples.timeout_s = 1.0
    with caplog.at_level(logging.INFO, logger="daisy_runtime"):
        summary = rt.run_stepped(30.0, backend.world.step_to)
    errors = lines(caplog, logging.ERROR)
    assert len(errors) == 1 and "no IMU sample (imu) within 1 s" in errors[0], errors
    assert imu.reads > 50 and about_nothing_yet(caplog) == [], "no fault per read"
    assert [e for e in summary["safety_events"] if e["watchdog"] == "imu"] == []
    assert [p["phase"] for p in summary["phases"]][-2:] == ["sit_down", "done"]
    assert summary["sim_time_s"] < 1.0 + 1.0 + 0.5, "sat down after the timeout, then ended"


def test_feedback_that_never_comes_ends_the_run_with_nothing_commanded(caplog, flat):
    """Stepped, the fakes' `feedback_loss` from the start (docs/faults.md): no silent run to
    the duration; one error naming the actuator feedback, the run ends, nothing was sent."""
    from daisy_runtime.sim.launch import make_sim

    scenario = quick(flat).model_copy(
        update={"faults": [FaultSpec(kind="feedback_loss", start_s=0.0, duration_s=60.0)]}
    )
    backend = make_sim(scenario, 0, depth_camera=False)
    rt = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    rt.first_samples.timeout_s = 1.0
    with caplog.at_level(logging.INFO, logger="daisy_runtime"):
        summary = rt.run_stepped(30.0, backend.world.step_to)
    errors = lines(caplog, logging.ERROR)
    assert len(errors) == 1 and "no actuator feedback (actuators)" in errors[0], errors
    assert "nothing was commanded" in errors[0]
    assert "no actuator feedback (actuators)" in summary["startup_error"]
    assert 1.0 <= summary["sim_time_s"] <= 1.2 and rt.gait.last_command is None
    assert np.all(np.isnan(backend.world.commanded_position)), "no command reached the servos"


# --- the wall clock ------------------------------------------------------------------------------


@pytest.mark.wallclock
def test_a_slow_real_time_start_waits_quietly_and_trips_no_watchdog(caplog):
    """Real time, the physics' first step 0.6 s late: one waiting and one arrival line per
    sensor, no warning while waiting, no watchdog tripped, and the robot stands up from the
    first tick (before: 60 warnings, the feedback watchdog tripped, and it held, never
    standing)."""
    from daisy_runtime.sim.launch import make_sim, run_realtime

    scenario = quick(load_scenario(CONFIGS / "flat.yaml"))
    backend = make_sim(scenario, 0)
    rt = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    rt.started = LateStart(0.6)
    with caplog.at_level(logging.INFO, logger="daisy_runtime"):
        summary = run_realtime(rt, backend, duration_s=1.0)
    waits, firsts = waiting_and_first(caplog)
    assert waits == dict.fromkeys(SOURCES, 1) and firsts == dict.fromkeys(SOURCES, 1)
    assert rt.first_samples.arrived_s["feedback"] >= 0.5, "the wait was the slow start's"
    start = [m for m in lines(caplog, logging.WARNING, runtime_only=True) if "t=0." in m]
    assert about_nothing_yet(caplog) == [] and start == [], start
    assert [e for e in summary["safety_events"] if e["time_s"] < 1.0] == []
    assert summary["phases"][0] == {"time_s": 0.0, "phase": "stand_up"}
    assert "hold" not in [p["phase"] for p in summary["phases"]]
    check = {c.name: c for c in rt.startup_checks}["first_samples"]
    assert check.ok and "feedback" in check.detail


@pytest.mark.wallclock
def test_a_sensor_that_never_delivers_refuses_the_real_time_start(caplog):
    """Real time, an IMU that never delivers: StartupError naming it after the timeout, as a
    refused driver's; nothing commanded, every driver shut down, the refusal LED."""
    from daisy_runtime.sim.launch import make_sim, run_realtime

    scenario = quick(load_scenario(CONFIGS / "flat.yaml"))
    backend = make_sim(scenario, 0)
    backend.drivers.imu = SilentImu()
    leds = []
    set_led = backend.drivers.actuators.set_led
    backend.drivers.actuators.set_led = lambda s: (leds.append(s), set_led(s))
    rt = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    rt.first_samples.timeout_s = 0.5
    t0 = time.monotonic()
    with caplog.at_level(logging.INFO, logger="daisy_runtime"):
        with pytest.raises(StartupError, match=r"no IMU sample \(imu\) within 0.5 s"):
            run_realtime(rt, backend, duration_s=5.0)
    assert time.monotonic() - t0 < 60.0, "bounded: not a hang"
    assert lines(caplog, logging.WARNING) == [], "the per-read faults are the wait's"
    assert rt.gait.last_command is None and np.all(np.isnan(backend.world.commanded_position))
    assert leds == ["refused"]
    assert all(d.state is LifecycleState.FINALIZED for d in backend.drivers.all())
    assert {c.name: c.ok for c in rt.startup_checks}["first_samples"] is False
