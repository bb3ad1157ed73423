"""Faults: what each kind means, the runtime's defined reaction, its deadline, and the check
that the reaction happened (the summary's `faults`).

A fault is scheduled by the scenario's `faults:` list or `--fault KIND@T[:DURATION]`; in
simulation the fakes carry it out (sim/faults.py). `evaluate` reads what the run recorded
(watchdog events, driver faults, the end of the run) and says, per fault, whether its reaction
came within its deadline.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass

from daisy_runtime.config import FAULT_KINDS, FaultSpec, Rates, Safety
from daisy_runtime.config.faults import param, window
from daisy_runtime.runtime.record import RunRecord
from daisy_runtime.runtime.runtime import SUPERVISOR_RATE_HZ

SLACK_S = 0.05  # scheduling slack on top of a deadline


@dataclass(frozen=True)
class Periods:
    """The task periods a reaction waits on (s), from the scenario's rates."""

    tick_s: float  # the gait task's: feedback is checked every tick
    check_s: float  # the supervisor's and the teleop task's: watchdogs are checked this often
    map_s: float  # the map task's: depth frames are looked at this often

    @classmethod
    def of(cls, rates: Rates) -> Periods:
        return cls(1.0 / rates.base_rate_hz, 1.0 / SUPERVISOR_RATE_HZ, 1.0 / rates.map_rate_hz)


@dataclass(frozen=True)
class Reaction:
    text: str
    # what shows it: a watchdog trip, a driver fault code, the start-up refused, or nothing
    # to see but a run that goes on (tolerated faults)
    watchdog: str | None = None
    fault_code: str | None = None
    startup: bool = False
    also: tuple[str, ...] = ()  # other watchdogs whose trip is the same reaction


# on at start-up: the start-up checks refuse to start (nothing is commanded)
REFUSED_AT_START = ("module_missing", "mstop", "low_voltage", "winding_hot", "lifetime_locked")


def reaction_of(spec: FaultSpec) -> Reaction:
    """The defined reaction to a fault (docs/faults.md's table): a module missing at start refuses
    the start-up (as an M-stop pressed, a low supply, a hot winding or a lock held by another
    program); one that goes silent while running is an error fault."""
    if spec.kind in REFUSED_AT_START and spec.start_s == 0:
        return Reaction(f"start-up refused ({spec.kind}), nothing commanded (exit 1)", startup=True)
    if spec.kind == "module_missing":
        return MODULE_SILENT
    return REACTIONS[spec.kind]


REACTIONS = {
    "feedback_loss": Reaction(
        "feedback watchdog: hold the last command, stop walking; sit down when feedback is back",
        watchdog="feedback",
    ),
    "feedback_latency": Reaction(
        "as feedback_loss, when feedback is older than feedback_timeout_s", watchdog="feedback"
    ),
    "module_missing": Reaction(
        "at start: start-up refused, nothing commanded (exit 1); later: an error fault "
        "(the module is missing from the feedback): stop walking, sit down",
        startup=True,
    ),
    "mstop": Reaction(
        "mstop watchdog: the modules have let go: walking stops, nothing is sent while "
        "pressed; on release held where it lies for 2 s, then it sits down and waits for go",
        watchdog="mstop",
    ),
    "over_temperature": Reaction(
        "error fault: stop walking, sit down", fault_code="over_temperature"
    ),
    "depth_stall": Reaction(
        "depth watchdog: freeze the map, open loop; the adaptive "
        "controller resumes after 1 s of frames",
        watchdog="depth",
    ),
    "depth_empty": Reaction(
        "a frame without returns counts as none: as depth_stall", watchdog="depth"
    ),
    "depth_nan": Reaction("non-finite pixels dropped in the deprojection; the map goes on"),
    "odometry_jump": Reaction(
        "odometry watchdog: freeze the map, open loop; the map is rebuilt when it clears",
        watchdog="odometry",
    ),
    "odometry_nan": Reaction("odometry watchdog: freeze the map, open loop", watchdog="odometry"),
    "imu_nan": Reaction(
        "non-finite samples never used (attitude held); imu watchdog after "
        "imu_timeout_s: stop walking, sit down",
        watchdog="imu",
    ),
    "cpu_stall": Reaction(
        "the ticks of the stall are skipped, not caught up; within the command lifetime the "
        "gate limits the first step after; past it the modules let go and the runtime "
        "re-syncs as after an M-stop release"
    ),
    "teleop_loss": Reaction(
        "teleop watchdog: the newest command older than teleop.expiry_s: "
        "stop walking and hold; a fresh command walks on",
        watchdog="teleop",
    ),
    "tracking_error": Reaction(
        "tracking watchdog: a joint beyond tracking_error_rad of its command for "
        "tracking_time_s (or the tilt watchdog, when the body tips first): stop walking, "
        "sit down",
        watchdog="tracking",
        also=("tilt",),
    ),
    "low_voltage": Reaction(
        "voltage watchdog: the supply below min_voltage_v: stop walking, sit down",
        watchdog="voltage",
    ),
    "winding_hot": Reaction(
        "winding_temperature watchdog: a winding above max_winding_temp_c: stop walking, sit down",
        watchdog="winding_temperature",
    ),
    "lifetime_locked": Reaction(
        "lifetime_lock watchdog: another program holds the modules, nothing sent reaches "
        "them: stop at once",
        watchdog="lifetime_lock",
    ),
    "shove": Reaction(
        "tilt watchdog past tilt_limit_deg (or the tracking watchdog, when the legs are pushed "
        "off their commands): stop walking, lower the body; a smaller push is walked through",
        watchdog="tilt",
        also=("tracking",),
    ),
}
assert set(REACTIONS) == set(FAULT_KINDS)
MODULE_SILENT = Reaction(
    "error fault (a module missing from the feedback): stop walking, sit down",
    fault_code="module_silent",
)


EDGE = "edge"  # a fault at the edge of what its watchdog can see: not judged either way


def deadline_s(
    spec: FaultSpec, safety: Safety, periods: Periods, teleop_expiry_s: float = 0.5
) -> float | str | None:
    """How long after the fault begins its reaction must be seen; None: no reaction is due,
    the fault is walked through (shorter than its watchdog's timeout, or nothing to trip);
    EDGE: within one check period of the timeout, so it may trip or not (not judged)."""

    def timed(length: float, timeout: float, granularity: float, after: float):
        if length <= timeout:
            return None
        return EDGE if length <= timeout + granularity else timeout + after

    kind, d = spec.kind, spec.duration_s
    tick, check, map_ = periods.tick_s, periods.check_s, periods.map_s
    if kind == "feedback_loss":
        return timed(d, safety.feedback_timeout_s, 2 * tick, 2 * tick + SLACK_S)
    if kind == "feedback_latency":  # the age grows only as long as the fault lasts
        age = min(d, param(spec, "latency_s"))
        return timed(age, safety.feedback_timeout_s, 2 * tick, 2 * tick + SLACK_S)
    if kind in ("depth_stall", "depth_empty"):  # frames are looked at at the map rate
        return timed(d, safety.depth_timeout_s, map_ + check, map_ + check + SLACK_S)
    if kind == "imu_nan":
        return timed(d, safety.imu_timeout_s, check + tick, check + SLACK_S)
    if kind == "odometry_jump":  # seen at the next check if beyond the jump bound
        jump = abs(param(spec, "offset_m"))
        if jump <= safety.odometry_max_jump_m:
            return None
        return EDGE if jump <= safety.odometry_max_jump_m + 0.03 else check + SLACK_S
    if kind == "tracking_error":  # the joint must drift off first: the watchdog's time on top
        return timed(d, safety.tracking_time_s, 0.5, safety.tracking_time_s + 0.5 + SLACK_S)
    if kind in (
        "odometry_nan",
        "mstop",
        "over_temperature",
        "low_voltage",
        "winding_hot",
        "lifetime_locked",
    ) or (kind == "module_missing" and spec.start_s > 0):
        if d < tick:
            return None  # shorter than a tick: the runtime may never see it
        return EDGE if d < check else check + SLACK_S  # seen by a check, or not
    if kind in REFUSED_AT_START:
        return 0.0
    if kind == "teleop_loss":  # checked by the teleop task
        return timed(d, teleop_expiry_s, check, check + SLACK_S)
    return None  # depth_nan, cpu_stall, shove: walked through, or the tilt watchdog's call


def _stalled_s(spec: FaultSpec, specs: list[FaultSpec], upto: float) -> float:
    """How long cpu stalls stopped the process between the fault's start and `upto` (no
    reaction can come while nothing runs)."""
    total = 0.0
    for other in specs:
        if other.kind == "cpu_stall":
            s0, s1 = window(other)
            total += max(0.0, min(s1, upto) - max(s0, spec.start_s))
    return total


AFTER_S = 2.0  # a tolerated fault is walked through: no fall from its start to this after it


def evaluate(
    specs: list[FaultSpec], safety: Safety, periods: Periods, run: RunRecord
) -> list[dict]:
    """The summary's `faults`: per fault, its reaction, when it was seen and `handled`: True
    when the reaction came within its deadline (a tolerated fault: no fall from its start to
    AFTER_S past its end), False when it did not, None when it cannot be judged (the run ended
    first, or the device the fault is about is not there)."""
    out = []
    for spec in specs:
        r = reaction_of(spec)
        due = deadline_s(spec, safety, periods, run.teleop_expiry_s or 0.5)
        if isinstance(due, float):
            due += _stalled_s(spec, specs, spec.start_s + due + 1.0)
        start, end = window(spec)
        seen = _in_force(spec, r, specs, run)
        if seen is None:
            seen = _seen(spec, r, run)
        if (
            (spec.kind.startswith("depth") and not run.camera_present)
            or (spec.kind.startswith("odometry") and not run.tracking_camera)
            or (spec.kind == "teleop_loss" and run.teleop_expiry_s is None)
        ):
            handled = None  # no such device in this run
        elif r.startup:
            handled = not run.started and not run.commanded
        elif due == EDGE:
            handled, due = None, None
        elif seen is not None and isinstance(due, float) and run.started:
            handled = seen - spec.start_s <= due  # (a reaction may end the run at once)
        elif not run.started or start >= run.end_s:
            handled = None  # it never happened
        elif spec.kind == "teleop_loss" and (
            run.teleop_first_s is None or start < run.teleop_first_s + periods.check_s
        ):
            handled = None  # no command had come yet: nothing to lose (it stood, holding)
        elif spec.kind == "odometry_jump" and start < 2 * periods.check_s:
            handled = None  # before the first pose checked: no jump to see
        elif due is None:
            fell = run.fell_at_s is not None and start <= run.fell_at_s <= end + AFTER_S
            if spec.kind == "shove" and seen is not None:
                handled = True  # a push that tipped the body: the tilt watchdog's call
            elif run.fell_at_s is not None and run.fell_at_s < start:
                handled = None  # already down
            elif not fell and min(end, 1e9) + AFTER_S > run.end_s:
                handled = None  # the run ended before the walk-through could be seen
            else:
                handled = not fell
        elif seen is not None:
            handled = seen - spec.start_s <= due
        else:
            handled = None if spec.start_s + due > run.end_s else False
        out.append(
            {
                "kind": spec.kind,
                "time_s": spec.start_s,
                "duration_s": spec.duration_s,
                "params": dict(spec.params),
                "reaction": r.text,
                "deadline_s": due,
                "reacted_s": seen,
                "handled": handled,
            }
        )
    return out


def _in_force(spec: FaultSpec, r: Reaction, specs: list[FaultSpec], run: RunRecord):
    """The fault's start when its reaction is already in force then (the same watchdog still
    tripped by an earlier fault, or an earlier fault of the same kind still on): None else."""
    if r.watchdog is not None:
        before = [
            e
            for e in run.safety_events
            if e.watchdog == r.watchdog and e.time_s <= spec.start_s + 1e-9
        ]
        return spec.start_s if before and before[-1].tripped else None
    for other in specs:
        if other is not spec and other.kind == spec.kind:
            o_start, o_end = window(other)
            if o_start < spec.start_s < o_end:
                return spec.start_s
    return None


def _seen(spec: FaultSpec, r: Reaction, run: RunRecord) -> float | None:
    """When the reaction's sign was first seen at or after the fault began."""
    if r.watchdog is not None:
        signs = (r.watchdog, *r.also)
        times = [
            e.time_s
            for e in run.safety_events
            if e.watchdog in signs and e.tripped and e.time_s >= spec.start_s - 1e-9
        ]
        return min(times) if times else None
    if r.fault_code is not None:
        times = [
            t
            for t, _, code in run.driver_faults
            if code == r.fault_code and t >= spec.start_s - 1e-9
        ]
        return min(times) if times else None
    return None


_ARG = re.compile(r"^(?P<kind>[a-z_]+)@(?P<start>[0-9.]+)(?::(?P<duration>[0-9.]+))?$")


def parse_fault_arg(text: str) -> FaultSpec:
    """`KIND@T[:DURATION]` (s) -> FaultSpec; ValueError saying what was expected."""
    m = _ARG.match(text.strip())
    if m is None:
        raise ValueError(f"--fault {text!r}: expected KIND@T[:DURATION], e.g. depth_stall@10:2")
    kind = m["kind"]
    if kind not in FAULT_KINDS:
        raise ValueError(
            f"--fault {text!r}: unknown kind {kind!r}; one of {', '.join(FAULT_KINDS)}"
        )
    fields = {"kind": kind, "start_s": float(m["start"])}
    if m["duration"] is not None:
        fields["duration_s"] = float(m["duration"])
        if kind == "cpu_stall":  # a stall's length is its parameter
            fields["params"] = {"stall_s": float(m["duration"])}
    return FaultSpec(**fields)


def judge(scenario) -> Callable[[RunRecord], list[dict]]:
    """The Runtime's `judge` for a scenario's injected faults: the summary's `faults`."""
    periods = Periods.of(scenario.rates)
    return lambda record: evaluate(scenario.faults, scenario.safety, periods, record)
