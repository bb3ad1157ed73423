"""Watchdogs and their reactions: the pure bookkeeping, then each reaction in the simulator
with a driver made to fail (a thin wrapper around the MuJoCo fake)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from daisy_runtime.config import Safety
from daisy_runtime.drivers.interface import ImuSample, OdometrySample
from daisy_runtime.runtime.gait_guards import watched_error
from daisy_runtime.runtime.gait_task import Phase
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.runtime.safety import (
    RECOVER_S,
    Watchdogs,
    module_reports,
    tilt_deg,
    worst_abs,
)


def odo(t, position=(0.0, 0.0, 0.3), confidence=1.0):
    return OdometrySample(
        np.array(position, float), np.array([1.0, 0, 0, 0]), np.eye(6), confidence, t
    )


def imu(t, roll=0.0):
    return ImuSample(
        np.array([np.cos(roll / 2), np.sin(roll / 2), 0, 0]), np.zeros(3), np.zeros(3), t
    )


def test_tilt_of_a_quaternion():
    assert tilt_deg(imu(0, 0.0).orientation_wxyz) == pytest.approx(0.0)
    assert tilt_deg(imu(0, np.radians(40)).orientation_wxyz) == pytest.approx(40.0)


def test_depth_trips_after_its_timeout_and_clears_after_recovering():
    w = Watchdogs(Safety(depth_timeout_s=1.0))
    w.depth_frame_seen(0.0)
    assert w.check(0.9, odo(0.9), imu(0.9), camera_present=True) == []
    (e,) = w.check(1.1, odo(1.1), imu(1.1), camera_present=True)
    assert e.watchdog == "depth" and e.tripped and "open loop" in e.reaction
    assert not w.vision_ok
    w.depth_frame_seen(1.5)
    assert w.check(1.5, odo(1.5), imu(1.5), camera_present=True) == []  # good, not long enough
    (e,) = w.check(1.5 + RECOVER_S, odo(2.5), imu(2.5), camera_present=True)
    assert e.watchdog == "depth" and not e.tripped and w.vision_ok
    assert [x.tripped for x in w.events] == [True, False]


@pytest.mark.parametrize(
    "sample, why",
    [
        (None, "no odometry pose"),
        (odo(5.0, position=(np.nan, 0, 0)), "not finite"),
        (odo(4.0), "old"),
        (odo(5.0, confidence=0.1), "confidence"),
    ],
)
def test_odometry_lost_nan_stale_or_unsure_trips(sample, why):
    w = Watchdogs(Safety(odometry_timeout_s=0.5, odometry_min_confidence=0.3))
    (e,) = w.check(5.0, sample, imu(5.0), camera_present=False)
    assert e.watchdog == "odometry" and why in e.detail


def test_tilt_and_feedback_trip_and_stay_tripped():
    w = Watchdogs(Safety(tilt_limit_deg=30.0, feedback_timeout_s=0.1))
    (e,) = w.check(1.0, odo(1.0), imu(1.0, np.radians(31)), camera_present=False)
    assert e.watchdog == "tilt" and "lower the body" in e.reaction
    assert w.check(5.0, odo(5.0), imu(5.0), camera_present=False) == []  # no "clear": walk over
    assert w.feedback(1.0, 0.05) is None
    e = w.feedback(1.02, 0.12)
    assert e.watchdog == "feedback" and "hold" in e.reaction


class Wrapped:
    """A fake driver that fails from `after_s` on (sim time): read() returns `failed(sample)`."""

    def __init__(self, driver, world, after_s, failed):
        self._driver, self._world, self._after, self._failed = driver, world, after_s, failed
        self._frozen = None

    def __getattr__(self, name):
        return getattr(self._driver, name)

    def read(self):
        sample = self._driver.read()
        if self._world.time_s < self._after:
            self._frozen = sample
            return sample
        return self._failed(self)


def run_with(scenario_fixture, seconds, wrap, controller="adaptive"):
    from daisy_runtime.sim.launch import make_sim

    backend = make_sim(scenario_fixture, seed=1)
    wrap(backend)
    rt = Runtime(scenario_fixture, backend.drivers, backend.observer, controller, 1, progress=False)
    rt.start()
    trace = []
    try:
        for _ in range(int(seconds * 10)):
            rt.scheduler.run_stepped(5, advance=backend.world.step_to)
            trace.append(
                (
                    backend.world.time_s,
                    rt.gait.phase,
                    rt.fallback,
                    rt.planner.stats.corrections,
                    rt.mapper.stats.map_updates,
                )
            )
    finally:
        rt.shutdown()
    return rt, trace


def test_a_stalled_depth_camera_freezes_the_map_and_opens_the_loop(obstacles):
    stall = 12.0

    def wrap(b):
        b.drivers.depth_camera = Wrapped(b.drivers.depth_camera, b.world, stall, lambda w: None)

    rt, trace = run_with(obstacles, 18.0, wrap)
    (e,) = [x for x in rt.watchdogs.events if x.watchdog == "depth"]
    timeout = obstacles.safety.depth_timeout_s
    # the map task polls the camera at 2 Hz, the supervisor checks at 10 Hz
    poll = 1.0 / obstacles.rates.map_rate_hz
    assert stall - poll + timeout <= e.time_s <= stall + timeout + 0.11, "within its deadline"
    after = [t for t in trace if t[0] > e.time_s + 0.2]
    assert all(t[2] == "depth watchdog" for t in after)
    assert after[0][3] == after[-1][3], "no corrections with the loop open"
    assert after[0][4] == after[-1][4], "the map is frozen"
    assert all(t[1] is Phase.WALK for t in after), "the robot walks on, open loop"
    # the swings in the air when it tripped landed with their corrections; every swing since
    # has had none
    newer = rt.gait.swing_id > rt.gait.targets.swing_id
    assert newer.any()
    assert np.all(rt.gait.active_dx[newer] == 0) and np.all(rt.gait.active_dy[newer] == 0)


def test_stale_actuator_feedback_holds_the_last_command(flat):
    stall = 6.0
    sent = []

    def wrap(b):
        b.drivers.actuators = Wrapped(b.drivers.actuators, b.world, stall, lambda w: w._frozen)
        real_write = b.drivers.actuators._driver.write

        def write(cmd):
            sent.append((b.world.time_s, cmd.position_rad.copy()))
            return real_write(cmd)

        b.drivers.actuators._driver.write = write

    rt, trace = run_with(flat, 8.0, wrap, controller="open-loop")
    (e,) = [x for x in rt.watchdogs.events if x.watchdog == "feedback"]
    assert stall < e.time_s <= stall + flat.safety.feedback_timeout_s + 0.03
    assert rt.gait.phase is Phase.HOLD
    held = [q for t, q in sent if t > e.time_s + 0.02]
    assert len(held) > 50, "the command keeps coming (the lifetime stays alive)"
    assert all(np.array_equal(q, held[0]) for q in held), "and it is the same command"


def test_a_tilted_body_stops_walking_and_sits_down(flat):
    tilt_at = 6.0

    def tilted(w):
        s = w._driver.read()
        roll = np.radians(flat.safety.tilt_limit_deg + 5)
        q = np.array([np.cos(roll / 2), np.sin(roll / 2), 0.0, 0.0])
        return ImuSample(q, s.angular_velocity_rad_s, s.linear_acceleration_mps2, s.stamp_s)

    def wrap(b):
        b.drivers.imu = Wrapped(b.drivers.imu, b.world, tilt_at, tilted)

    rt, trace = run_with(flat, 10.0, wrap, controller="open-loop")
    (e,) = [x for x in rt.watchdogs.events if x.watchdog == "tilt"]
    assert tilt_at <= e.time_s <= tilt_at + 0.15
    phases = [p for t, p, *_ in trace if t > e.time_s + 0.1]
    assert Phase.WALK not in phases and phases[-1] in (Phase.SIT_DOWN, Phase.DONE)


_reading = st.one_of(st.floats(-50.0, 200.0), st.just(np.nan), st.just(np.inf), st.just(-np.inf))
_readings = st.lists(_reading, min_size=18, max_size=18).map(np.array)
_flags = st.lists(st.booleans(), min_size=18, max_size=18).map(np.array)


@settings(max_examples=200, deadline=None)
@given(pressed=_flags, voltage=_readings, temperature=_readings, locked=_flags)
def test_the_modules_reports_are_summed_as_numpy_s_nan_reductions_sum_them(
    pressed, voltage, temperature, locked
):
    """The compiled summary the watchdogs judge: NaN ignored, infinities kept, nothing judged
    without one finite reading, the first of equal maxima named."""
    n_pressed, low, hot, n_locked = module_reports(pressed, voltage, temperature, locked)
    assert (n_pressed, n_locked) == (pressed.sum(), locked.sum())
    if np.isfinite(voltage).any():
        assert low == np.nanmin(voltage)
    else:
        assert np.isnan(low)
    assert hot == (int(np.nanargmax(temperature)) if np.isfinite(temperature).any() else -1)


@settings(max_examples=200, deadline=None)
@given(position=_readings, sent=_readings, watched=st.lists(st.booleans(), min_size=6, max_size=6))
def test_the_tracking_error_is_numpy_s_on_the_watched_legs(position, sent, watched):
    watched = np.array(watched)
    err, worst = watched_error(position, sent, watched)
    with np.errstate(invalid="ignore"):  # inf - inf: NaN, as the kernel's
        expected = np.where(np.repeat(watched, 3), np.abs(position - sent), np.nan)
    np.testing.assert_array_equal(err, expected)
    assert worst == (float(np.nanmax(expected)) if np.isfinite(expected).any() else 0.0)
    i, e = worst_abs(expected)
    finite = np.where(np.isfinite(expected), np.abs(expected), 0.0)
    assert (i, e) == (int(np.argmax(finite)), float(finite.max()))
