"""Watchdogs: stale or broken sensor data and a tilting body, each with its defined reaction.

- feedback: actuator feedback older than `feedback_timeout_s` (the 50 Hz task checks its own
  feedback every tick) -> hold the last command and stop walking; sit down once it is back.
- depth: no new depth frame for `depth_timeout_s` -> freeze the map, open loop.
- odometry: no pose for `odometry_timeout_s`, a non-finite pose, or a confidence below
  `odometry_min_confidence` -> freeze the map, open loop.
- odometry also trips when the pose moves farther than `odometry_max_jump_m` between two
  checks (a relocalisation or a glitch); when it clears, the map is rebuilt from scratch.
- tilt: the body (IMU) tilted beyond `tilt_limit_deg` -> stop walking, lower the body.
- imu: no finite IMU sample for `imu_timeout_s` (the tilt is then unobservable) -> stop
  walking, sit down. A non-finite sample is never used (the attitude correction holds).
- teleop: the newest operator command older than `teleop.expiry_s` -> stop walking and hold;
  the next fresh command clears it.
- mstop: a module reports its M-stop pressed (the modules have let go) -> walking stops and
  nothing is commanded; on release the robot stands up from where it lies, waits for go.
- voltage: a module's bus below `min_voltage_v` -> stop walking, sit down.
- winding_temperature: a winding above `max_winding_temp_c` -> stop walking, sit down.
- lifetime_lock: another program holds the modules (nothing sent reaches them) -> stop at once.
- tracking: a joint further than `tracking_error_rad` from its command for `tracking_time_s`
  -> stop walking, sit down from where the joints are.

The depth and odometry reactions are undone when the source has been good again for
RECOVER_S: the adaptive controller resumes (said in the log too). A source still in its
start-up wait (runtime/start_wait.py) has no watchdog yet: the wait's timeout is its check.
`Watchdogs.check` is pure bookkeeping over the samples it is given; the runtime applies the
reactions. Every watchdog reports its edges only: one event when it trips, one when it clears.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from daisy_runtime.config import Safety
from daisy_runtime.core.finite import all_finite
from daisy_runtime.core.kernels import kernel
from daisy_runtime.drivers.interface import ImuSample, OdometrySample

WATCHDOGS = (
    "feedback",
    "depth",
    "odometry",
    "tilt",
    "imu",
    "teleop",
    "mstop",
    "voltage",
    "winding_temperature",
    "lifetime_lock",
    "tracking",
)
RECOVER_S = 1.0  # a source must be good this long before the controller trusts it again
HOLD = "hold the last command, stop walking"
FALLBACK = "freeze the map, open loop"
LOWER = "stop walking, lower the body"
BLIND = "stop walking, sit down (tilt unobservable)"
STALE = "stop walking and hold"
LIMP = "walking stops, nothing commanded; on release stand up and wait for go"
SIT = "stop walking, sit down"
ABORT = "stop at once: nothing sent reaches the modules"
TRACK = "stop walking, sit down from where the joints are"


@dataclass(frozen=True)
class SafetyEvent:
    """A watchdog that tripped or cleared."""

    time_s: float
    watchdog: str  # feedback | depth | odometry | tilt | imu
    tripped: bool  # False: cleared
    reaction: str
    detail: str


def tilt_deg(orientation_wxyz: np.ndarray) -> float:
    """Angle (deg) between the body's z axis and the vertical."""
    w, x, y, z = orientation_wxyz
    cos_tilt = 1.0 - 2.0 * (x * x + y * y)  # R[2, 2] of the unit quaternion
    return float(np.degrees(np.arccos(np.clip(cos_tilt, -1.0, 1.0))))


@dataclass
class Watchdogs:
    cfg: Safety
    tripped: dict[str, bool] = field(default_factory=lambda: dict.fromkeys(WATCHDOGS, False))
    _good_since: dict[str, float] = field(default_factory=dict)
    _last_depth_s: float | None = None
    _last_pose: np.ndarray | None = None  # the last finite odometry position checked
    _last_imu_s: float | None = None  # when a finite IMU sample was last seen
    _off_since: dict[str, float] = field(default_factory=dict)  # tracking: error since
    events: list[SafetyEvent] = field(default_factory=list)

    def depth_frame_seen(self, t_s: float) -> None:
        self._last_depth_s = t_s

    def check(
        self,
        t_s: float,
        odometry: OdometrySample | None,
        imu: ImuSample | None,
        camera_present: bool,
        started_s: float = 0.0,
        waiting: frozenset[str] = frozenset(),
    ) -> list[SafetyEvent]:
        """The events of this check (trips and clears), also kept in `events`. `started_s`:
        when the sources were expected to start (sensors get that long to deliver); waiting:
        the sources ("depth", "odometry", "imu") still in their start-up wait (start_wait.py),
        whose watchdogs do not count until their first sample."""
        c, out = self.cfg, []
        if camera_present and "depth" not in waiting:
            last = self._last_depth_s if self._last_depth_s is not None else started_s
            age = t_s - last
            why = f"no depth frame for {age:.2f} s"
            self._update(out, t_s, "depth", age > c.depth_timeout_s, FALLBACK, why)
        if "odometry" not in waiting:
            bad, why = _odometry_bad(t_s, odometry, c, started_s)
            if not bad and odometry is not None:
                jump = self._jump(odometry.position_m)
                if jump > c.odometry_max_jump_m:
                    bad, why = True, f"odometry jumped {jump:.3f} m between checks"
            self._update(out, t_s, "odometry", bad, FALLBACK, why)
        if imu is not None and imu_finite(imu):
            self._last_imu_s = t_s
            tilt = tilt_deg(imu.orientation_wxyz)
            why = f"body tilted {tilt:.1f} deg (limit {c.tilt_limit_deg:g})"
            self._update(out, t_s, "tilt", tilt > c.tilt_limit_deg, LOWER, why)
        if "imu" not in waiting:
            last = self._last_imu_s if self._last_imu_s is not None else started_s
            why = f"no finite IMU sample for {t_s - last:.2f} s"
            self._update(out, t_s, "imu", t_s - last > c.imu_timeout_s, BLIND, why)
        return out

    def _jump(self, position_m: np.ndarray) -> float:
        """How far the pose moved since the last finite one checked (m)."""
        p = np.asarray(position_m, float)
        last, self._last_pose = self._last_pose, p
        return 0.0 if last is None else float(np.linalg.norm(p - last))

    def teleop(self, t_s: float, expired: bool, age_s: float) -> SafetyEvent | None:
        """The teleop task's check of its newest command (teleop.py): expired -> hold; it
        clears with the next fresh command (walking resumes)."""
        out: list[SafetyEvent] = []
        why = f"newest teleop command {age_s:.2f} s old"
        was = self.tripped["teleop"]
        self._update(out, t_s, "teleop", expired, STALE, why)
        if was and not expired:  # a fresh command: resume at once (the operator is back)
            self.tripped["teleop"] = False
            event = SafetyEvent(t_s, "teleop", False, "walking resumes", "fresh command")
            self.events.append(event)
            out.append(event)
        return out[0] if out else None

    def modules(self, t_s: float, status, names) -> list[SafetyEvent]:
        """The 50 Hz task's check of the modules' own reports (a ModuleStatus; names: the
        modules' names, for the detail)."""
        c, out = self.cfg, []
        pressed = status.mstop_pressed
        n_pressed, low, hot, n_other = module_reports(
            pressed, status.voltage_v, status.winding_temperature_c, status.locked_by_other
        )
        if n_pressed or self.tripped["mstop"]:
            who = ", ".join(names[i] for i in np.flatnonzero(pressed))
            self._update(out, t_s, "mstop", n_pressed > 0, LIMP, f"M-stop pressed ({who})")
            if self.tripped["mstop"] and not n_pressed:  # released: clears at once
                self.tripped["mstop"] = False
                self._add(
                    out,
                    SafetyEvent(t_s, "mstop", False, "stand up, wait for go", "M-stop released"),
                )
        if low == low:  # a finite supply reading (NaN: none)
            self._update(
                out,
                t_s,
                "voltage",
                low < c.min_voltage_v,
                SIT,
                lambda: f"supply {low:.1f} V (limit {c.min_voltage_v:g})",
            )
        if hot >= 0:  # a finite winding reading
            temp = float(status.winding_temperature_c[hot])
            self._update(
                out,
                t_s,
                "winding_temperature",
                temp > c.max_winding_temp_c,
                SIT,
                lambda: f"{names[hot]} winding {temp:.0f} C (limit {c.max_winding_temp_c:g})",
            )
        self._update(
            out,
            t_s,
            "lifetime_lock",
            n_other > 0,
            ABORT,
            lambda: f"{n_other} modules held by another program",
        )
        return out

    def tracking(self, t_s: float, error_rad: np.ndarray, names) -> SafetyEvent | None:
        """A joint further than tracking_error_rad from its command (error (18,) rad, NaN:
        not commanded) for tracking_time_s."""
        c, out = self.cfg, []
        worst, err = worst_abs(error_rad)
        if err > c.tracking_error_rad:
            self._off_since.setdefault("tracking", t_s)
        else:
            self._off_since.pop("tracking", None)
        since = self._off_since.get("tracking")
        bad = since is not None and t_s - since >= c.tracking_time_s
        self._update(
            out,
            t_s,
            "tracking",
            bad,
            TRACK,
            lambda: (
                f"{names[worst]} {err:.2f} rad "
                f"from its command for {0.0 if since is None else t_s - since:.2f} s "
                f"(limit {c.tracking_error_rad:g} rad, {c.tracking_time_s:g} s)"
            ),
        )
        return out[0] if out else None

    def _add(self, out, event: SafetyEvent) -> None:
        out.append(event)
        self.events.append(event)

    def feedback(self, t_s: float, age_s: float) -> SafetyEvent | None:
        """The 50 Hz task's own check of its feedback's age."""
        out: list[SafetyEvent] = []
        why = f"actuator feedback {age_s * 1000:.0f} ms old"
        self._update(out, t_s, "feedback", age_s > self.cfg.feedback_timeout_s, HOLD, why)
        return out[0] if out else None

    @property
    def vision_ok(self) -> bool:
        return not (self.tripped["depth"] or self.tripped["odometry"])

    def _update(self, out, t_s, name, bad, reaction, detail: str | Callable[[], str]) -> None:
        """An edge of watchdog `name`, if any, into `out` and `events`; a callable detail is
        formatted only for an edge (the 50 Hz checks run every tick, edges are rare)."""
        was, event = self.tripped[name], None
        if bad:
            self._good_since.pop(name, None)
            if not was:
                self.tripped[name] = True
                event = SafetyEvent(t_s, name, True, reaction, _text(detail))
        elif was:
            since = self._good_since.setdefault(name, t_s)
            # feedback, tilt and imu stay tripped: their reactions end the walk
            if name in ("depth", "odometry") and t_s - since >= RECOVER_S:
                self.tripped[name] = False
                event = SafetyEvent(t_s, name, False, "adaptive controller resumes", "good again")
        if event is not None:
            out.append(event)
            self.events.append(event)


def _text(detail: str | Callable[[], str]) -> str:
    return detail if isinstance(detail, str) else detail()


@kernel()
def module_reports(pressed, voltage_v, temperature_c, locked):
    """The modules' reports summed up, as numpy's nan-reductions give them ((18,) each):
    (M-stops pressed, the lowest supply (V) ignoring NaN (NaN: no finite reading), the
    hottest winding's index ignoring NaN (-1: no finite reading), modules held by another
    program). Compiled: the 50 Hz task asks every tick."""
    n_pressed = n_locked = 0
    for i in range(pressed.size):
        n_pressed += pressed[i]
        n_locked += locked[i]
    any_finite = False
    low = np.nan
    for v in voltage_v:
        any_finite = any_finite or np.isfinite(v)
        if v == v and not (v >= low):  # NaN skipped; the first reading starts it
            low = v
    if not any_finite:
        low = np.nan
    any_finite = False
    hot = -1
    for i in range(temperature_c.size):
        t = temperature_c[i]
        any_finite = any_finite or np.isfinite(t)
        if t == t and (hot < 0 or t > temperature_c[hot]):  # the first of equal maxima
            hot = i
    return n_pressed, low, hot if any_finite else -1, n_locked


@kernel()
def worst_abs(error_rad):
    """(index, |error|) of the largest finite |error| ((18,) rad, non-finite counted as 0;
    (0, 0.0) when none is finite, as numpy's argmax of the zeros)."""
    worst, err = 0, 0.0
    for i in range(error_rad.size):
        e = abs(error_rad[i])
        if np.isfinite(e) and e > err:
            worst, err = i, e
    return worst, err


def imu_finite(imu: ImuSample) -> bool:
    """Every field of the sample finite (a NaN sample is never used; compiled: the 50 Hz task
    asks every tick)."""
    return all_finite(
        (imu.orientation_wxyz, imu.angular_velocity_rad_s, imu.linear_acceleration_mps2)
    )


def _odometry_bad(t_s, odo: OdometrySample | None, c: Safety, started_s: float):
    if odo is None:
        age = t_s - started_s
        return age > c.odometry_timeout_s, f"no odometry pose for {age:.2f} s"
    if not (np.all(np.isfinite(odo.position_m)) and np.all(np.isfinite(odo.orientation_wxyz))):
        return True, "odometry pose is not finite"
    age = t_s - odo.stamp_s
    if age > c.odometry_timeout_s:
        return True, f"odometry pose {age:.2f} s old"
    if odo.confidence < c.odometry_min_confidence:
        return True, f"tracking confidence {odo.confidence:.2f} below {c.odometry_min_confidence:g}"
    return False, "ok"
