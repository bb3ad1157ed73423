"""The fixed-rate scheduler: whole-tick divisors, stepped determinism, absolute deadlines,
overrun skipping and error propagation. Real-time behaviour uses a virtual clock where possible."""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest

from daisy_runtime.runtime.scheduler import Scheduler, TaskSpec, TaskStats


class VirtualClock:
    """A clock that only moves when a (single) task thread sleeps or spends time."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t

    def sleep(self, dt: float) -> None:
        self.t += dt

    def spend(self, dt: float) -> None:
        self.t += dt


def logging_task(name, rate_hz, log, clock=None):
    def run(t_s: float) -> None:
        log.append((name, t_s) if clock is None else (name, t_s, clock()))

    return TaskSpec(name, rate_hz, run)


def stats_of(sched: Scheduler) -> dict[str, TaskStats]:
    return {s.name: s for s in sched.stats()}


# --- construction -------------------------------------------------------------------------------


def test_divisors_and_period():
    sched = Scheduler(50.0, [TaskSpec("a", 10.0, print), TaskSpec("b", 2.0, print)])
    assert sched.tick_period_s == pytest.approx(0.02)
    assert sched.divisor("a") == 5 and sched.divisor("b") == 25
    assert Scheduler(50.0, [TaskSpec("third", 50.0 / 3.0, print)]).divisor("third") == 3
    with pytest.raises(KeyError):
        sched.divisor("nope")


@pytest.mark.parametrize("rate_hz", [7.0, 100.0, 0.0, -10.0, float("nan")])
def test_bad_rates_raise_naming_the_task(rate_hz):
    with pytest.raises(ValueError, match="bad_task"):
        Scheduler(50.0, [TaskSpec("ok", 10.0, print), TaskSpec("bad_task", rate_hz, print)])


def test_duplicate_names_and_bad_base_rate_raise():
    with pytest.raises(ValueError, match="twice"):
        Scheduler(50.0, [TaskSpec("twice", 10.0, print), TaskSpec("twice", 5.0, print)])
    with pytest.raises(ValueError):
        Scheduler(0.0, [])


# --- stepped ------------------------------------------------------------------------------------


def test_stepped_ticks_times_and_order():
    log: list = []
    # the slow task is given first: order within a tick is the given order, not by rate
    sched = Scheduler(50.0, [logging_task("slow", 2.0, log), logging_task("fast", 10.0, log)])
    assert sched.run_stepped(51) == 51
    fast = [t for name, t in log if name == "fast"]
    slow = [t for name, t in log if name == "slow"]
    assert fast == [k / 50.0 for k in range(0, 51, 5)]  # exact floats, no accumulation
    assert slow == [k / 50.0 for k in range(0, 51, 25)]
    for t in slow:  # at a shared tick the slow task (given first) runs first
        i = log.index(("slow", t))
        assert log[i + 1] == ("fast", t)
    assert sched.now_s == 50 / 50.0
    st = stats_of(sched)
    assert st["fast"].ticks == 11 and st["slow"].ticks == 3
    assert st["fast"].lateness_max_ms == 0.0 and st["fast"].skipped == 0


def test_stepped_is_deterministic_and_continues_across_calls():
    def make(log):
        return Scheduler(50.0, [logging_task("a", 10.0, log), logging_task("b", 50.0, log)])

    one: list = []
    make(one).run_stepped(60)
    split: list = []
    sched = make(split)
    assert sched.run_stepped(13) == 13
    assert sched.now_s == 12 / 50.0
    assert sched.run_stepped(47) == 47
    assert split == one
    again: list = []
    make(again).run_stepped(60)
    assert again == one


def test_stepped_advance_before_tasks_and_stop():
    log: list = []
    sched = Scheduler(50.0, [logging_task("task", 25.0, log)])
    ran = sched.run_stepped(
        100, advance=lambda t: log.append(("advance", t)), stop=lambda: len(log) >= 10
    )
    # ticks 0..6: advance at each, the task at even ticks -> 7 + 4 = 11 entries; stop is checked
    # before each tick, so the 8th tick never starts
    assert ran == 7
    assert [e for e in log if e[0] == "advance"] == [("advance", k / 50.0) for k in range(7)]
    for name, t in log:
        if name == "task":
            assert log.index(("advance", t)) < log.index(("task", t))
    assert sched.run_stepped(1, advance=lambda t: log.append(("advance", t))) == 1
    assert log[-1] == ("advance", 7 / 50.0)  # the tick counter continued


def test_stepped_overruns_are_exec_longer_than_period():
    calls = []

    def run(t_s: float) -> None:
        calls.append(t_s)
        if len(calls) % 3 == 0:
            time.sleep(0.002)  # 20 periods of the 10 kHz task

    sched = Scheduler(10_000.0, [TaskSpec("busy", 10_000.0, run)])
    assert sched.run_stepped(9) == 9
    st = sched.stats()[0]
    assert st.ticks == 9 and st.skipped == 0
    assert 3 <= st.overruns <= 9
    assert st.exec_max_ms >= 2.0 and st.lateness_max_ms == 0.0


def test_stepped_exception_is_recorded_and_raised():
    def boom(t_s: float) -> None:
        if t_s >= 0.1:
            raise ZeroDivisionError("boom")

    sched = Scheduler(50.0, [TaskSpec("boom", 10.0, boom)])
    with pytest.raises(ZeroDivisionError, match="boom"):
        sched.run_stepped(50)
    ((name, exc),) = sched.errors()
    assert name == "boom" and isinstance(exc, ZeroDivisionError)


def test_stats_as_dict_is_json_ready():
    sched = Scheduler(50.0, [TaskSpec("a", 10.0, lambda t: None)])
    assert sched.stats()[0].ticks == 0 and sched.stats()[0].exec_p99_ms == 0.0
    sched.run_stepped(10)
    d = sched.stats()[0].as_dict()
    assert set(d) == {
        "rate_hz",
        "ticks",
        "overruns",
        "skipped",
        "lateness_p50_ms",
        "lateness_p99_ms",
        "lateness_max_ms",
        "exec_p50_ms",
        "exec_p99_ms",
        "exec_max_ms",
        "exec_total_s",
    }
    assert json.loads(json.dumps(d)) == d
    assert d["ticks"] == 2 and d["rate_hz"] == 10.0
    assert 0.0 <= d["exec_total_s"] <= 2 * d["exec_max_ms"] / 1e3 + 1e-12


# --- real time on a virtual clock ---------------------------------------------------------------


def test_realtime_virtual_count_matches_duration_times_rate():
    clock, log = VirtualClock(), []
    sched = Scheduler(50.0, [logging_task("a", 10.0, log)])
    sched.run_realtime(1.0, clock=clock, sleep=clock.sleep)
    assert [t for _, t in log] == [k / 10.0 for k in range(10)]
    assert sched.stats()[0].ticks == 10


def test_realtime_absolute_deadlines_with_variable_exec_time():
    clock, starts = VirtualClock(), []
    spend = [0.01, 0.08, 0.03, 0.099, 0.0, 0.05] * 5  # all shorter than the 0.1 s period

    def run(t_s: float) -> None:
        starts.append((t_s, clock()))
        clock.spend(spend[len(starts) - 1])

    sched = Scheduler(50.0, [TaskSpec("var", 10.0, run)])
    sched.run_realtime(3.0, clock=clock, sleep=clock.sleep)
    assert len(starts) == 30
    for k, (t_s, started) in enumerate(starts):
        assert t_s == k / 10.0
        assert started == pytest.approx(k * 0.1, abs=1e-9)  # no drift from "sleep after run"
    st = sched.stats()[0]
    assert st.overruns == 0 and st.skipped == 0 and st.lateness_max_ms < 1e-6


def test_realtime_overrun_skips_whole_missed_periods():
    clock, ticks = VirtualClock(), []

    def run(t_s: float) -> None:
        k = round(t_s * 10.0)
        ticks.append((k, clock()))
        clock.spend(0.25 if k % 5 == 1 else 0.01)  # 2.5 periods every 5th tick

    sched = Scheduler(10.0, [TaskSpec("slow", 10.0, run)])
    sched.run_realtime(2.0, clock=clock, sleep=clock.sleep)
    # ticks 1, 6, 11, 16 overrun by 2.5 periods: the two ticks after each are skipped, and the
    # task resumes on the grid (no burst of late invocations)
    assert [k for k, _ in ticks] == [0, 1, 4, 5, 6, 9, 10, 11, 14, 15, 16, 19]
    for k, started in ticks:
        assert started == pytest.approx(k * 0.1, abs=1e-9)
    st = sched.stats()[0]
    assert (st.ticks, st.overruns, st.skipped) == (12, 4, 8)
    assert st.lateness_max_ms < 1e-6


def test_realtime_single_missed_deadline_runs_immediately():
    clock, ticks = VirtualClock(), []

    def run(t_s: float) -> None:
        ticks.append((round(t_s * 10.0), clock()))
        clock.spend(0.15 if len(ticks) == 1 else 0.01)  # the first call takes 1.5 periods

    sched = Scheduler(10.0, [TaskSpec("late", 10.0, run)])
    sched.run_realtime(0.5, clock=clock, sleep=clock.sleep)
    assert [k for k, _ in ticks] == [0, 1, 2, 3, 4]
    assert ticks[1][1] == pytest.approx(0.15)  # started as soon as tick 0 returned
    assert ticks[2][1] == pytest.approx(0.2)  # and back on the grid
    st = sched.stats()[0]
    assert (st.overruns, st.skipped) == (1, 0)
    assert st.lateness_max_ms == pytest.approx(50.0)


def test_realtime_continues_the_stepped_grid():
    clock, log = VirtualClock(), []
    sched = Scheduler(10.0, [logging_task("a", 10.0, log)])
    sched.run_stepped(3)
    sched.run_realtime(0.5, clock=clock, sleep=clock.sleep)
    sched.run_stepped(1)
    assert [t for _, t in log] == [k / 10.0 for k in range(9)]


def test_realtime_stop_event_ends_the_run():
    clock, stop, log = VirtualClock(), threading.Event(), []

    def run(t_s: float) -> None:
        log.append(t_s)
        if len(log) == 4:
            stop.set()

    sched = Scheduler(50.0, [TaskSpec("a", 50.0, run)])
    sched.run_realtime(None, stop_event=stop, clock=clock, sleep=clock.sleep)
    assert log == [k / 50.0 for k in range(4)]
    assert sched.errors() == []


# --- real time on the real clock ----------------------------------------------------------------


@pytest.mark.wallclock
def test_slow_task_does_not_delay_fast_one():
    fast: list = []
    seen: list = []

    def slow(t_s: float) -> None:
        seen.append(stats_of(sched)["fast"].ticks)  # stats are readable while running
        time.sleep(0.3)

    sched = Scheduler(50.0, [TaskSpec("slow", 2.0, slow), TaskSpec("fast", 50.0, fast.append)])
    t0 = time.monotonic()
    sched.run_realtime(0.6)
    assert time.monotonic() - t0 < 1.5
    st = stats_of(sched)
    # 0.6 s at 50 Hz, undisturbed by the 0.3 s calls (a task blocking the other would leave the
    # fast one near 0); ticks lost to a stall of the whole machine are counted as skipped
    assert 25 <= len(fast) <= 31, st["fast"]
    assert abs(st["fast"].ticks + st["fast"].skipped - 30) <= 1, st["fast"]
    assert st["slow"].ticks == 2 and st["slow"].overruns == 0, st["slow"]  # 0.3 s < 0.5 s
    assert st["fast"].ticks == len(fast)
    assert seen[0] <= 2 and seen[1] >= 15, seen
    assert st["fast"].lateness_p50_ms < 10.0  # generous: starts near its absolute deadlines


@pytest.mark.wallclock
def test_exception_stops_all_tasks_and_is_reraised():
    other: list = []

    def boom(t_s: float) -> None:
        if t_s >= 0.04:
            raise RuntimeError("task failed on purpose")

    sched = Scheduler(50.0, [TaskSpec("boom", 50.0, boom), TaskSpec("other", 10.0, other.append)])
    t0 = time.monotonic()
    with pytest.raises(RuntimeError, match="on purpose"):
        sched.run_realtime(5.0)
    assert time.monotonic() - t0 < 1.0  # stopped long before the 5 s duration
    ((name, exc),) = sched.errors()
    assert name == "boom" and "on purpose" in str(exc)
    assert not [th for th in threading.enumerate() if th.name.startswith("scheduler-")]


@pytest.mark.wallclock
def test_thread_that_does_not_stop_is_named():
    release, calls = threading.Event(), []

    def stuck(t_s: float) -> None:
        calls.append(t_s)
        release.wait(2.0)

    sched = Scheduler(50.0, [TaskSpec("stuck", 10.0, stuck)])
    try:
        with pytest.raises(RuntimeError, match="stuck"):
            sched.run_realtime(0.05, join_timeout_s=0.1)
    finally:
        release.set()
    sched.run_stepped(0)  # the scheduler is usable again
    time.sleep(0.02)
    assert calls == [0.0]  # the straggler, once released, did not carry on


def test_realtime_spin_polls_the_last_stretch_before_each_deadline():
    """With spin_s the thread sleeps only until spin_s before the deadline, then polls the
    clock (each poll advances this clock by 1 ms): the ticks keep their grid."""
    polls = {"n": 0}

    class PollingClock(VirtualClock):
        def __call__(self) -> float:
            polls["n"] += 1
            self.t += 0.001  # time passes while polling
            return self.t

    clock, log, slept = PollingClock(), [], []

    def sleep(dt: float) -> None:
        slept.append(dt)
        clock.sleep(dt)

    sched = Scheduler(50.0, [logging_task("a", 10.0, log, clock)])
    sched.run_realtime(1.0, clock=clock, sleep=sleep, spin_s={"a": 0.01})
    assert [t for _, t, _ in log] == [k / 10.0 for k in range(10)]
    # every sleep ends at least 10 ms before a deadline; the rest is polled (1 ms steps)
    assert slept and all(dt > 0 for dt in slept)
    for _, t_s, started in log[1:]:
        assert t_s <= started < t_s + 0.0025
    assert polls["n"] >= 9 * 10  # ~10 polls in each spin window


def test_realtime_phase_releases_a_task_after_its_grid_deadlines():
    """phase_s moves a task's deadlines (not its tick times) by that much; lateness is taken
    from the moved deadline; a phase outside [0, period) or of an unknown task is refused."""
    clock, log = VirtualClock(), []
    sched = Scheduler(50.0, [logging_task("slow", 10.0, log, clock)])
    sched.run_realtime(0.5, clock=clock, sleep=clock.sleep, phase_s={"slow": 0.01})
    assert [t for _, t, _ in log] == [k / 10.0 for k in range(5)]
    assert all(at == pytest.approx(t + 0.01) for _, t, at in log)
    assert stats_of(sched)["slow"].lateness_max_ms < 1e-6
    for bad, why in (({"slow": 0.1}, "period"), ({"slow": -0.01}, "period"), ({"x": 0.0}, "'x'")):
        with pytest.raises(ValueError, match=why):
            sched.run_realtime(0.1, clock=clock, sleep=clock.sleep, phase_s=bad)


def test_realtime_lead_starts_the_grid_after_the_call():
    """lead_s: the first deadline that long after the call; the duration counts from it."""
    clock, log = VirtualClock(), []
    clock.t = 1.0
    sched = Scheduler(50.0, [logging_task("a", 10.0, log, clock)])
    sched.run_realtime(0.3, clock=clock, sleep=clock.sleep, lead_s=0.005)
    assert [t for _, t, _ in log] == [0.0, 0.1, 0.2]
    assert [at for _, _, at in log] == pytest.approx([1.005, 1.105, 1.205])
    with pytest.raises(ValueError, match="lead_s"):
        sched.run_realtime(0.1, clock=clock, sleep=clock.sleep, lead_s=-1.0)


def test_recorder_is_exact_while_its_ring_holds_every_sample(monkeypatch):
    from daisy_runtime.runtime import scheduler as sch

    monkeypatch.setattr(sch, "_RING", 4096)
    rec = sch._Recorder()
    spec = TaskSpec("t", 10.0, lambda t: None)
    assert rec.ms.shape == (2, 4096)  # allocated whole: it never grows
    for k in range(4096):
        rec.add(k * 1e-3, 2e-3, False, 0)
    snap = rec.snapshot(spec)
    assert snap.ticks == 4096 and rec.ms.shape == (2, 4096)
    ms = np.arange(4096) * 1e-3 * 1e3  # as recorded (s to ms)
    assert snap.lateness_max_ms == ms.max()
    assert snap.lateness_p50_ms == np.percentile(ms, 50)
    assert snap.lateness_p99_ms == np.percentile(ms, 99)
    assert snap.exec_p50_ms == snap.exec_p99_ms == snap.exec_max_ms == 2.0


def test_recorder_past_its_ring_keeps_every_sample_in_its_histogram(monkeypatch):
    from daisy_runtime.runtime import scheduler as sch

    monkeypatch.setattr(sch, "_RING", 4096)
    rec = sch._Recorder()
    spec = TaskSpec("t", 10.0, lambda t: None)
    rng = np.random.default_rng(5)
    # a tail early in the run: a ring of the newest samples alone would have forgotten it
    late = np.concatenate([rng.lognormal(1.0, 0.5, 500), rng.lognormal(-2.0, 1.0, 19_500)])
    exe = rng.lognormal(-1.0, 0.3, late.size)
    exe[100] = 80.0  # one long invocation, long ago
    for a, b in zip(late, exe, strict=True):
        rec.add(a * 1e-3, b * 1e-3, False, 0)
    snap = rec.snapshot(spec)
    assert snap.ticks == late.size and rec.ms.shape == (2, 4096)
    for got, want in [
        (snap.lateness_p50_ms, np.percentile(late, 50)),
        (snap.lateness_p99_ms, np.percentile(late, 99)),
        (snap.exec_p50_ms, np.percentile(exe, 50)),
        (snap.exec_p99_ms, np.percentile(exe, 99)),
    ]:
        assert got == pytest.approx(want, rel=0.006)  # bins 1 % wide, read at their centres
    assert snap.lateness_max_ms == pytest.approx(late.max()) and snap.exec_max_ms == 80.0
    assert snap.exec_total_s == pytest.approx(exe.sum() * 1e-3)
    # the lateness samples kept for the benchmarks: the newest _RING
    sched = Scheduler(10.0, [spec])
    sched._rec["t"] = rec
    kept = sched.lateness_ms("t")
    assert kept.size == 4096 and set(kept) == set(late[-4096:] * 1e-3 * 1e3)


def test_recorder_past_its_ring_stays_exact_at_zero_and_at_a_constant(monkeypatch):
    from daisy_runtime.runtime import scheduler as sch

    monkeypatch.setattr(sch, "_RING", 1024)
    rec = sch._Recorder()
    for _ in range(5000):  # stepped: lateness exactly 0
        rec.add(0.0, 3e-3, False, 0)
    snap = rec.snapshot(TaskSpec("t", 10.0, lambda t: None))
    assert (snap.lateness_p50_ms, snap.lateness_p99_ms, snap.lateness_max_ms) == (0.0, 0.0, 0.0)
    assert snap.exec_p50_ms == snap.exec_p99_ms == snap.exec_max_ms == pytest.approx(3.0)
