"""Fixed-rate scheduler: a base tick and tasks whose rates divide it into whole ticks.

Tick k is scheduled at t_s = k / base_rate_hz seconds (computed from k, never accumulated). A
task of rate r runs every divisor = base_rate_hz / r ticks (a whole number), at the ticks with
k % divisor == 0, called with that tick's t_s. The tick counter persists, so a later run continues
the grid. `run_stepped` is single threaded and deterministic; `run_realtime` gives every task its
own thread, waking at absolute deadlines t_start + (k - k0) / base_rate_hz on the injected clock
(never "sleep one period after finishing": nothing drifts, and no task delays another).

Overrun policy (real time). An invocation still running when its next deadline passes is an
overrun. If it missed only that one deadline, the next invocation starts as soon as the late one
returns (late: its lateness records by how much). If it missed two or more deadlines, all the
missed ticks are skipped (counted in `skipped`, never run in a burst to catch up) and the task
resumes at the next grid point in the future: the schedule stays on the absolute grid. In stepped
mode an overrun is an invocation whose execution time exceeded the task's period (reported for
benchmarks; nothing is skipped).

Measurements: lateness = actual start - scheduled deadline (ms, on the injected clock; 0 in
stepped mode); exec = duration of `run` (ms, `time.perf_counter`). Statistics are over every
invocation of a task, in constant memory: its newest _RING samples are kept in a ring (exact
percentiles while a task has run at most _RING times: the ring holds them all), and every full
ring is folded into a histogram of log-spaced bins 1 % wide, from which the percentiles of a
longer run are read (a bin's geometric centre: within 0.5 % of the exact value, clamped to the
exact minimum and maximum). Maxima and totals are exact. (The percentiles were over the newest
100 000 invocations, a ring grown by doubling: 1.6 MB a task, still filling, and so growing the
process, half an hour into a run.) An invocation that raises is recorded in `errors()`, not in
the statistics.
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass

import numpy as np

from daisy_runtime.core.edges import Edges

log = logging.getLogger(__name__)

_RATE_TOL = 1e-9  # relative tolerance on base_rate / rate being a whole number
_RING = 8192  # newest samples kept per task (128 KB; 164 s of a 50 Hz task): see the docstring
# the histogram of the samples folded out of the ring: bin 0 below _HIST_LO_MS (0 included), then
# bins _HIST_RATIO wide up to _HIST_HI_MS, the last bin everything above (33 KB a task)
_HIST_LO_MS = 1e-4
_HIST_HI_MS = 1e5
_HIST_RATIO = 1.01
_LOG_RATIO = math.log(_HIST_RATIO)
_HIST_BINS = 2 + math.ceil(math.log(_HIST_HI_MS / _HIST_LO_MS) / _LOG_RATIO)
# what a bin reports: its geometric centre (bin 0: 0; the last: inf, i.e. the maximum)
_HIST_VALUE_MS = np.concatenate(
    [[0.0], _HIST_LO_MS * _HIST_RATIO ** (np.arange(1, _HIST_BINS - 1) - 0.5), [np.inf]]
)
_POLL_S = 0.005  # s, how often run_realtime looks at the caller's stop_event
_EPS = 1e-9  # slack, in periods, when counting grid points


@dataclass(frozen=True)
class TaskSpec:
    """A periodic task: `run(t_s)` is called at `rate_hz` (Hz) with the tick's scheduled time t_s
    (seconds on the scheduler's clock)."""

    name: str
    rate_hz: float
    run: Callable[[float], None]


@dataclass(frozen=True)
class TaskStats:
    """A snapshot of one task's statistics over all its invocations (percentiles exact up to
    _RING of them, within 0.5 % beyond: the module docstring). Times in milliseconds; 0.0 while
    ticks == 0."""

    name: str
    rate_hz: float
    ticks: int  # invocations completed
    overruns: int  # invocations that outlived their period (see the module docstring)
    skipped: int  # ticks not run because of overruns (real time only)
    lateness_p50_ms: float
    lateness_p99_ms: float
    lateness_max_ms: float
    exec_p50_ms: float
    exec_p99_ms: float
    exec_max_ms: float
    exec_total_s: float = 0.0  # sum of all invocations' execution times (for benchmarks)

    def as_dict(self) -> dict[str, float | int]:
        """JSON-ready mapping of every field except `name`."""
        d = asdict(self)
        del d["name"]
        return d


def _bins(ms: np.ndarray) -> np.ndarray:
    """The histogram bin of each sample (ms)."""
    out = np.zeros(ms.shape, dtype=np.intp)
    above = ms >= _HIST_LO_MS
    out[above] = 1 + np.floor(np.log(ms[above] / _HIST_LO_MS) / _LOG_RATIO).astype(np.intp)
    return np.minimum(out, _HIST_BINS - 1, out=out)


def _hist_percentiles(counts: np.ndarray, q: Sequence[float], lo: float, hi: float) -> np.ndarray:
    """Percentiles q (0-100) of the samples counted in `counts` (n > 0; lo and hi: their exact
    minimum and maximum), interpolated between ranks as np.percentile does, each rank read as
    its bin's value clamped to [lo, hi]."""
    cum = np.cumsum(counts)
    pos = np.asarray(q, dtype=float) / 100.0 * (cum[-1] - 1)
    below = np.floor(pos)
    ranks = np.stack([below, np.ceil(pos)])
    value = np.clip(_HIST_VALUE_MS[np.searchsorted(cum, ranks, side="right")], lo, hi)
    return value[0] + (value[1] - value[0]) * (pos - below)


class _Recorder:
    """One task's counters, the ring of its newest lateness and execution times (ms) and the
    histogram of the older ones (see the module docstring): bounded from the start."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.ms = np.zeros((2, _RING))  # rows: lateness, exec; whole: no allocation per tick
        self.ticks = self.overruns = self.skipped = 0
        self.exec_total_s = 0.0
        self._hist: np.ndarray | None = None  # (2, _HIST_BINS) counts of the rings folded
        self._min = np.full(2, np.inf)  # per row, of the samples folded
        self._max = np.full(2, -np.inf)

    def add(self, lateness_s: float, exec_s: float, overrun: bool, skipped: int) -> None:
        with self.lock:
            self.ms[:, self.ticks % _RING] = lateness_s * 1e3, exec_s * 1e3
            self.exec_total_s += exec_s
            self.ticks += 1
            self.overruns += int(overrun)
            self.skipped += skipped
            if self.ticks % _RING == 0:  # the ring holds _RING new samples: fold them
                self._fold(self.ms)

    def _fold(self, ms: np.ndarray) -> None:
        if self._hist is None:
            self._hist = np.zeros((2, _HIST_BINS), dtype=np.int64)
        for row in range(2):
            self._hist[row] += np.bincount(_bins(ms[row]), minlength=_HIST_BINS)
        np.minimum(self._min, ms.min(axis=1), out=self._min)
        np.maximum(self._max, ms.max(axis=1), out=self._max)

    def snapshot(self, spec: TaskSpec) -> TaskStats:
        with self.lock:
            counts = self.ticks, self.overruns, self.skipped
            total = self.exec_total_s
            if self.ticks <= _RING:  # every sample is in the ring
                ms, hist = self.ms[:, : self.ticks].copy(), None
            else:  # the histogram (folded at the ring's first fill), and the samples since
                assert self._hist is not None
                ms = self.ms[:, : self.ticks % _RING].copy()
                hist = self._hist.copy()
                lo, hi = self._min.copy(), self._max.copy()
        summary = np.zeros((2, 3))  # [p50, p99, max] per row
        if hist is not None:
            if ms.size:
                for row in range(2):
                    hist[row] += np.bincount(_bins(ms[row]), minlength=_HIST_BINS)
                lo, hi = np.minimum(lo, ms.min(axis=1)), np.maximum(hi, ms.max(axis=1))
            for row in range(2):
                summary[row, :2] = _hist_percentiles(hist[row], [50.0, 99.0], lo[row], hi[row])
            summary[:, 2] = hi
        elif ms.size:
            summary[:, :2] = np.percentile(ms, [50.0, 99.0], axis=1).T
            summary[:, 2] = ms.max(axis=1)
        return TaskStats(
            spec.name, float(spec.rate_hz), *counts, *map(float, summary.ravel()), total
        )


def _divisor(spec: TaskSpec, base_rate_hz: float) -> int:
    rate = float(spec.rate_hz)
    ratio = base_rate_hz / rate if math.isfinite(rate) and rate > 0.0 else math.nan
    n = round(ratio) if math.isfinite(ratio) else 0
    if n < 1 or abs(ratio - n) > _RATE_TOL * n:
        raise ValueError(
            f"task {spec.name!r}: rate {spec.rate_hz} Hz must be positive, at most the base rate "
            f"{base_rate_hz} Hz and divide it into a whole number of ticks"
        )
    return n


def _set_fifo(priority: int, name: str, edges: Edges) -> bool | str:
    """The calling thread to SCHED_FIFO at `priority`: True, or why not (logged once per run
    and reason, for the first task refused: every task's thread meets the same refusal)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (AttributeError, OSError, ValueError) as exc:  # not Linux, not permitted, bad value
        why = f"{type(exc).__name__}: {exc}"
        if edges.rise("SCHED_FIFO", why):
            log.warning(
                "task %r: SCHED_FIFO priority %d refused (%s); the tasks refused run "
                "unprioritised (Scheduler.fifo_status)",
                name,
                priority,
                why,
            )
        return why


def _is_set(stop: threading.Event, stop_event: threading.Event | None) -> bool:
    return stop.is_set() or (stop_event is not None and stop_event.is_set())


class Scheduler:
    """Runs `tasks` on the grid of a `base_rate_hz` (Hz) tick, stepped or in real time."""

    def __init__(self, base_rate_hz: float, tasks: Sequence[TaskSpec]) -> None:
        base = float(base_rate_hz)
        if not (math.isfinite(base) and base > 0.0):
            raise ValueError(f"base rate {base_rate_hz} Hz must be positive")
        self._base = base
        self._tasks = tuple(tasks)
        self._div: dict[str, int] = {}
        for spec in self._tasks:
            if spec.name in self._div:
                raise ValueError(f"duplicate task name {spec.name!r}")
            self._div[spec.name] = _divisor(spec, base)
        self._rec = {spec.name: _Recorder() for spec in self._tasks}
        self._errors: list[tuple[str, BaseException]] = []
        self._lock = threading.Lock()  # guards _errors and _running
        self._running = False
        self._tick = 0  # index of the next base tick
        self._now_s = 0.0
        self._rt: tuple[Callable[[], float], float, float] | None = None  # clock, start, t0_s
        self._fifo_wanted: dict[str, int] = {}
        self._fifo_edges = Edges()  # a refusal is logged once per run
        self._spin_s: dict[str, float] = {}
        self._phase_s: dict[str, float] = {}
        self.fifo_status: dict[str, bool | str] = {}  # per task of the last real-time run

    @property
    def tick_period_s(self) -> float:
        """Base tick period (s)."""
        return 1.0 / self._base

    def divisor(self, name: str) -> int:
        """Base ticks per period of task `name`."""
        if name not in self._div:
            raise KeyError(f"no task named {name!r}")
        return self._div[name]

    @property
    def now_s(self) -> float:
        """Scheduled time (s) of the last tick run (stepped), or elapsed time (s) in real time."""
        rt = self._rt
        if rt is not None:
            clock, t_start, t0_s = rt
            return t0_s + max(0.0, clock() - t_start)  # not before the grid (its lead)
        return self._now_s

    def stats(self) -> list[TaskStats]:
        """A snapshot per task, in the given order; safe to call while running."""
        return [self._rec[spec.name].snapshot(spec) for spec in self._tasks]

    def lateness_ms(self, name: str) -> np.ndarray:
        """Task `name`'s lateness samples (ms) kept: the newest _RING (8192), in ring order
        (for percentiles, not a time series)."""
        rec = self._rec[name]
        with rec.lock:
            return rec.ms[0, : min(rec.ticks, _RING)].copy()

    def errors(self) -> list[tuple[str, BaseException]]:
        """(task name, exception) for every invocation that raised, oldest first."""
        with self._lock:
            return list(self._errors)

    def run_stepped(
        self,
        n_ticks: int,
        advance: Callable[[float], None] | None = None,
        stop: Callable[[], bool] | None = None,
    ) -> int:
        """Run `n_ticks` base ticks on a stepped clock and return how many ran.

        Per tick k (continuing the scheduler's counter): `stop()` is checked first (True ends the
        run), then `advance(t_s)` with t_s = k / base_rate_hz (s), then every task due at k, in
        order. A task that raises is recorded in `errors()` and the exception propagates.
        """
        if n_ticks < 0:
            raise ValueError(f"n_ticks must be >= 0, got {n_ticks}")
        self._enter()
        try:
            due = [(spec, self._div[spec.name], self._rec[spec.name]) for spec in self._tasks]
            for ran in range(n_ticks):
                if stop is not None and stop():
                    return ran
                k = self._tick
                t_s = k / self._base
                if advance is not None:
                    advance(t_s)
                self._tick, self._now_s = k + 1, t_s
                for spec, div, rec in due:
                    if k % div:
                        continue
                    t0 = time.perf_counter()
                    try:
                        spec.run(t_s)
                    except BaseException as exc:
                        self._record_error(spec.name, exc)
                        raise
                    exec_s = time.perf_counter() - t0
                    rec.add(0.0, exec_s, exec_s > div / self._base, 0)
            return n_ticks
        finally:
            self._exit()

    def run_realtime(
        self,
        duration_s: float | None,
        stop_event: threading.Event | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], object] | None = None,
        join_timeout_s: float = 1.0,
        fifo_priority: Mapping[str, int] | None = None,
        spin_s: Mapping[str, float] | None = None,
        phase_s: Mapping[str, float] | None = None,
        lead_s: float = 0.0,
    ) -> None:
        """Run every task in its own thread at absolute deadlines until `duration_s` (s, on
        `clock`) has elapsed or `stop_event` is set.

        Deadlines at or after `duration_s` are not run; an invocation in progress finishes.
        `sleep(timeout_s)` waits between deadlines (default: an internal `threading.Event.wait`,
        woken at once on stop; inject it with `clock` to run on virtual time). Threads are joined
        within `join_timeout_s` (s) of being told to stop, else RuntimeError naming them. A task's
        exception is recorded, stops all tasks and is re-raised here after joining.

        fifo_priority: task name -> SCHED_FIFO priority (1-99) that task's thread asks for at
        its start (Linux; needs CAP_SYS_NICE or an rtprio limit). Whether each got it is in
        `fifo_status` (True, or the reason it did not); a refusal is logged once per run and
        reason (not per task), the task runs on.
        spin_s: task name -> seconds before each deadline that task's thread stops sleeping
        and polls the clock instead: a timed sleep wakes up to ~1 ms late on a virtual
        machine, polling is exact (it costs that much CPU per period).
        phase_s: task name -> seconds (in [0, the task's period)) its deadlines lie after the
        grid's: released between another task's deadlines, its Python does not hold the
        interpreter's lock when they come (their lateness). The tick a deadline runs is still
        the grid's (the task's time argument).
        lead_s: the grid starts this long (s) after the call, so that the threads have started
        before its first deadline (`duration_s` counts from there).
        """
        if duration_s is not None and not duration_s >= 0.0:
            raise ValueError(f"duration_s must be >= 0 or None, got {duration_s}")
        self._enter()
        try:
            # a fresh event per run: a thread left over from an earlier run stays stopped
            stop = threading.Event()
            n_errors = len(self.errors())
            if not lead_s >= 0.0:
                raise ValueError(f"lead_s must be >= 0, got {lead_s}")
            tick0, t_start = self._tick, clock() + lead_s
            t_end = None if duration_s is None else t_start + duration_s
            self._rt = (clock, t_start, tick0 / self._base)
            self._fifo_wanted = dict(fifo_priority or {})
            self._fifo_edges = Edges()
            self._spin_s = {k: float(v) for k, v in (spin_s or {}).items()}
            self._phase_s = self._phases(phase_s or {})
            self.fifo_status = {}
            wait = stop.wait if sleep is None else sleep
            grid = (tick0, t_start, t_end, clock, wait, stop, stop_event)
            threads = {
                threading.Thread(
                    target=self._task_loop,
                    args=(spec, grid),
                    daemon=True,
                    name=f"scheduler-{spec.name}",
                ): spec.name
                for spec in self._tasks
            }
            for th in threads:
                th.start()
            natural = False  # the threads reached duration_s by themselves
            try:
                while any(th.is_alive() for th in threads):
                    if _is_set(stop, stop_event) or (
                        t_end is not None and clock() >= t_end + join_timeout_s
                    ):
                        break
                    stop.wait(_POLL_S)
                else:
                    natural = duration_s is not None and not _is_set(stop, stop_event)
            finally:
                stop.set()
                limit = time.monotonic() + join_timeout_s
                for th in threads:
                    th.join(max(0.0, limit - time.monotonic()))
                elapsed = clock() - t_start
                self._rt = None
                self._now_s = tick0 / self._base + elapsed
                if natural:  # every tick before duration_s
                    self._tick = tick0 + math.ceil(duration_s * self._base - _EPS)
                else:  # every tick up to now may have run
                    self._tick = tick0 + math.floor(elapsed * self._base + _EPS) + 1
        finally:
            self._exit()
        failed = self.errors()[n_errors:]
        stuck = [name for th, name in threads.items() if th.is_alive()]
        if stuck:
            raise RuntimeError(
                f"task thread(s) did not stop within {join_timeout_s} s: {', '.join(stuck)}"
            ) from (failed[0][1] if failed else None)
        if failed:
            raise failed[0][1]

    def _task_loop(self, spec: TaskSpec, grid: tuple) -> None:
        """One task's thread; grid = (tick0, t_start, t_end, clock, sleep, stop, stop_event)."""
        tick0, t_start, t_end, clock, sleep, stop, stop_event = grid
        base, div, rec = self._base, self._div[spec.name], self._rec[spec.name]
        period = div / base
        if spec.name in self._fifo_wanted:
            wanted = self._fifo_wanted[spec.name]
            self.fifo_status[spec.name] = _set_fifo(wanted, spec.name, self._fifo_edges)
        spin_s = self._spin_s.get(spec.name, 0.0)
        phase_s = self._phase_s.get(spec.name, 0.0)
        j = -(-tick0 // div) * div  # first tick of this task's grid at or after tick0
        while not _is_set(stop, stop_event):
            deadline = t_start + (j - tick0) / base + phase_s
            if t_end is not None and deadline >= t_end:
                return
            now = clock()
            while now < deadline:
                if deadline - now > spin_s:  # sleep, then spin the last spin_s (see run_realtime)
                    sleep(deadline - now - spin_s)
                if _is_set(stop, stop_event):
                    return
                now = clock()
            t0 = time.perf_counter()
            try:
                spec.run(j / base)
            except BaseException as exc:
                self._record_error(spec.name, exc)
                stop.set()
                return
            exec_s = time.perf_counter() - t0
            # grid points after `deadline` that passed while running
            missed = max(0, math.ceil((clock() - deadline) / period - _EPS) - 1)
            skipped = 0
            if missed >= 2:
                skipped = missed
                if t_end is not None:  # only ticks inside the run count as skipped
                    in_run = math.ceil((t_end - deadline) / period - _EPS) - 1
                    skipped = min(missed, max(0, in_run))
                j += missed * div
            rec.add(now - deadline, exec_s, missed >= 1, skipped)
            j += div

    @property
    def task_names(self) -> list[str]:
        return list(self._div)

    def _phases(self, phase_s: Mapping[str, float]) -> dict[str, float]:
        out = {}
        for name, value in phase_s.items():
            if name not in self._div:
                raise ValueError(
                    f"phase_s: no task named {name!r}; expected one of {list(self._div)}"
                )
            period = self._div[name] / self._base
            if not 0.0 <= value < period:
                raise ValueError(
                    f"phase_s[{name!r}] = {value} s: expected 0 <= phase < the task's period "
                    f"{period} s"
                )
            out[name] = float(value)
        return out

    def _record_error(self, name: str, exc: BaseException) -> None:
        with self._lock:
            self._errors.append((name, exc))

    def _enter(self) -> None:
        with self._lock:
            if self._running:
                raise RuntimeError("the scheduler is already running")
            self._running = True

    def _exit(self) -> None:
        with self._lock:
            self._running = False
