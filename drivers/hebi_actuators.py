"""The 18 HEBI X-series modules of Daisy through hebi-py.

`HebiActuators` is the robot's `Actuators` driver. `configure()` runs every start-up check
that needs no command, in this order, and sends the gains only when all of them pass, so a
refused start-up has commanded nothing (LED colours apart):

    lookup        the family and the 18 names within `lookup_timeout_s`; on failure the
                  modules the network has and exactly those missing (the entry list is read
                  once: hebi's can be iterated only once)
    feedback      a message from every module within FIRST_FEEDBACK_TIMEOUT_S
    mstop         no M-stop pressed (mstop_state 0 is Triggered)
    lifetime_lock no module held by another program (command_lifetime_state LockedByOther:
                  the kit's demo service or HEBI Scope)
    temperature   no module in its thermal limit, no winding above max_winding_temp_c
    voltage       every bus voltage at or above min_voltage_v
    base_range    every base joint within +-pi/2 (HEBI's kit refuses outside)
    zeroing       every joint within zeroing_tolerance_rad of the rest pose
    gains_ack     the gains file acknowledged (the kit's 4000 ms, two tries), with the
                  modules' effort safety limits at their peak torques; with `legs`, the
                  tested legs' limits and position loop output at the torque cap (the other
                  legs get the gains but no command)

With `monitor` the checks are run and reported, never acted on.

Commands: the 50 Hz `write` feeds a `CommandStream`; the feedback handler (the SDK's thread, at
the feedback rate) sends the stream's interpolated command with every feedback message, through
one reused `hebi.GroupCommand`. With `monitor`, nothing at all is ever sent: no gains, no LED.
Only modules named in the config are ever commanded. `hebi` is imported here and in `sim/`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from daisy_runtime.config import Hebi as HebiConfig
from daisy_runtime.config import Safety
from daisy_runtime.core.command_stream import CommandStream
from daisy_runtime.drivers import hebi_conventions as conv
from daisy_runtime.drivers.hebi_startup_checks import feedback_checks, module_names
from daisy_runtime.drivers.interface import (
    LED_STATES,
    N_JOINTS,
    ActuatorCommand,
    ActuatorFeedback,
    Actuators,
    FaultSeverity,
    ModuleStatus,
    StartupCheck,
)
from daisy_runtime.drivers.stream_timing import StreamTiming

log = logging.getLogger(__name__)

FIRST_FEEDBACK_TIMEOUT_S = 1.0
GAINS_ACK_TIMEOUT_MS = 4000  # HEBI's C++ Daisy kit
GAINS_TRIES = 2  # the kit sends the gains twice when the first is not acknowledged


def describe_lookup(entries, family: str, names: list[str]) -> tuple[list[str], list[str]]:
    """From a lookup's entry list (iterated once): the modules found on the network
    ("family/name") and the configured names not found in `family`."""
    have = {(e.family, e.name) for e in entries if e is not None}
    found = sorted(f"{f}/{n}" for f, n in have)
    missing = [n for n in names if (family, n) not in have]
    return found, missing


class HebiActuators(Actuators):
    """Daisy's 18 modules. `group` (tests) skips the lookup; `lookup` replaces `hebi.Lookup()`
    (the rehearsal's simulated network). `clock` stamps samples (s, the runtime's)."""

    def __init__(
        self,
        cfg: HebiConfig,
        safety: Safety,
        rest_q: np.ndarray,
        base_period_s: float,
        peak_nm: np.ndarray,
        name: str = "actuators",
        clock: Callable[[], float] = time.monotonic,
        group=None,
        lookup=None,
        legs: list[int] | None = None,
        monitor: bool = False,
        hebilog: Path | None = None,
    ):
        """rest_q (18,): the rest pose the zeroing check compares with (rad); base_period_s:
        the 50 Hz task's period; peak_nm (18,): the modules' peak torques, their effort safety
        limits; legs: 1-based legs commanded alone (`--legs`), None: all; monitor: send
        nothing, ever (the checks are reported only); hebilog: HEBI's own log file, started
        after the lookup."""
        super().__init__(name)
        self.cfg, self.safety = cfg, safety
        self.clock = clock
        self.names = list(cfg.module_names)
        self.rest_q = np.asarray(rest_q, float)
        self.peak_nm = np.asarray(peak_nm, float)
        self.legs = legs
        self.monitor = monitor
        self.hebilog = hebilog
        self._group = group
        self._lookup = lookup
        self._hebi = None
        self._cmd = None
        self._led_cmd = None
        self._stream = CommandStream(base_period_s)
        self.stream_timing = StreamTiming(1.0 / float(cfg.feedback_rate_hz))
        self._lock = threading.Lock()
        self._fbk: dict[str, np.ndarray] = {}  # the newest message's fields, copied out
        self._stamp: float | None = None
        self._messages = 0
        self._sent = 0
        self._led_sent = 0
        self._led_state: str | None = None
        self._failed = False  # the feedback handler failed once: it streams nothing more
        self._raised: dict[str, np.ndarray] = {}

    # --- lifecycle ---

    def _check(self, name: str, ok: bool, detail: str) -> bool:
        self.startup_checks.append(StartupCheck(name, bool(ok), detail))
        if not ok:
            self.fault(self.clock(), name, detail)
        return ok

    def _on_configure(self) -> bool:
        import hebi

        self._hebi = hebi
        group = self._group if self._group is not None else self._find_group(hebi)
        if group is None:
            return False
        if group.size != N_JOINTS:
            return self._check("lookup", False, f"group has {group.size} modules, not 18")
        self._group = group
        self._cmd = hebi.GroupCommand(N_JOINTS)
        self._led_cmd = hebi.GroupCommand(N_JOINTS)
        if self.hebilog is not None:
            try:
                path = group.start_log(str(self.hebilog.parent), self.hebilog.name, mkdirs=True)
            except OSError as exc:  # hebi raises IOError when it cannot log
                return self._check(
                    "lookup",
                    False,
                    f"--hebilog {self.hebilog}: HEBI could not start its log ({exc})",
                )
            log.info("HEBI log: %s", path)
        group.feedback_frequency = float(self.cfg.feedback_rate_hz)
        group.command_lifetime = int(round(self.cfg.command_lifetime_s * 1000.0))  # ms
        group.add_feedback_handler(self._on_feedback)
        if not self._wait_first_feedback():
            return False
        with self._lock:
            f = {k: v.copy() for k, v in self._fbk.items()}
        checks = feedback_checks(f, self.names, self.safety, self.rest_q)
        ok = all([self._check(name, passed, detail) for name, passed, detail in checks])
        if self.monitor:  # the checks are reported, never acted on: a monitor sends nothing
            self.faults()
            return True
        return ok and self._send_gains(hebi)

    def _find_group(self, hebi):
        lookup = self._lookup if self._lookup is not None else hebi.Lookup()
        fam = self.cfg.family
        timeout_ms = self.cfg.lookup_timeout_s * 1000.0
        group = lookup.get_group_from_names([fam], self.names, timeout_ms=timeout_ms)
        if group is not None:
            self._check("lookup", True, f"18 modules of family {fam!r}")
            return group
        found, missing = describe_lookup(lookup.entrylist or [], fam, self.names)
        self._check(
            "lookup",
            False,
            f"HEBI lookup found no group of family {fam!r} with all 18 modules within "
            f"{self.cfg.lookup_timeout_s:g} s; missing from {fam!r} ({len(missing)}): "
            f"{', '.join(missing)}; on the network: "
            f"{', '.join(found) if found else 'no modules at all'}",
        )
        return None

    def _wait_first_feedback(self) -> bool:
        deadline = time.monotonic() + FIRST_FEEDBACK_TIMEOUT_S
        while time.monotonic() < deadline:
            with self._lock:
                if self._stamp is not None and np.all(np.isfinite(self._fbk["position"])):
                    return self._check("feedback", True, "every module reports")
            time.sleep(0.005)
        with self._lock:
            pos = self._fbk.get("position", np.full(N_JOINTS, np.nan))
        silent = module_names(self.names, ~np.isfinite(pos))
        return self._check(
            "feedback", False, f"no feedback within {FIRST_FEEDBACK_TIMEOUT_S:g} s from {silent}"
        )

    def _gains_command(self, hebi):
        gains = hebi.GroupCommand(N_JOINTS)
        gains.read_gains(self.cfg.gains_file)
        # the effort safety limits, every run: the modules' peak torques, or the torque cap on
        # the tested legs (the modules keep what they were last sent)
        limit = self.peak_nm.copy()
        if self.legs is not None:
            cap = np.tile(np.asarray(self.cfg.torque_cap_nm, float), 6)
            on = np.zeros(N_JOINTS, dtype=bool)
            for leg in self.legs:
                on[3 * (leg - 1) : 3 * leg] = True
            limit = np.where(on, cap, limit)
            gains.position_min_output = np.where(on, -cap, gains.position_min_output)
            gains.position_max_output = np.where(on, cap, gains.position_max_output)
        gains.effort_limit_min, gains.effort_limit_max = -limit, limit
        return gains

    def _send_gains(self, hebi) -> bool:
        try:
            gains = self._gains_command(hebi)
        except Exception as exc:  # hebi raises plain exceptions for unreadable XML
            return self._check(
                "gains_ack",
                False,
                f"{self.cfg.gains_file}: not a HEBI gains file for 18 modules ({exc})",
            )
        for _ in range(GAINS_TRIES):
            self._sent += 1
            if self._group.send_command_with_acknowledgement(
                gains, timeout_ms=GAINS_ACK_TIMEOUT_MS
            ):
                return self._check(
                    "gains_ack", True, f"{Path(self.cfg.gains_file).name} acknowledged"
                )
        return self._check(
            "gains_ack",
            False,
            f"the modules did not acknowledge the gains of "
            f"{self.cfg.gains_file} within {GAINS_ACK_TIMEOUT_MS} ms, "
            f"{GAINS_TRIES} tries",
        )

    def _on_activate(self) -> bool:
        return not self.monitor  # a monitor never commands

    def _on_deactivate(self) -> bool:
        self._stream.clear()  # no more targets: the modules stop when the lifetime runs out
        return True

    def _on_shutdown(self) -> bool:
        self._stream.clear()
        if self._group is not None:
            self._group.clear_feedback_handlers()
            if self.hebilog is not None:
                self._group.stop_log()
        return True

    # --- feedback (the SDK's thread) ---

    FIELDS = (
        "position",
        "velocity",
        "effort",
        "orientation",
        "gyro",
        "accelerometer",
        "mstop_state",
        "temperature_state",
        "command_lifetime_state",
        "position_limit_state",
        "motor_winding_temperature",
        "voltage",
    )

    def _on_feedback(self, fbk) -> None:
        """Copy the message out (hebi frees it when the handler returns), then send the
        stream's command for now. Never raises into the SDK's thread: a failure is an error
        fault (the walk stops) and the stream is dropped (the modules let go on their
        lifetime)."""
        now = float("nan")
        try:
            now = self.clock()
            self.stream_timing.arrived(now)
            with self._lock:
                before = self._stamp
                for name in self.FIELDS:
                    self._fbk[name] = np.array(getattr(fbk, name), dtype=float)
                self._stamp = now
                self._messages += 1
            if before is not None and now - before > self.cfg.command_lifetime_s:
                # no feedback, so no command, for longer than the lifetime: the modules have
                # let go; what was streaming before the gap is not sent to them now
                self._stream.clear()
            self._report(now)
            command = self._stream.at(now) if self.active and not self._failed else None
            if command is not None:
                self._transmit(command)
                self.stream_timing.sent(now)
        except Exception as exc:  # the SDK's thread must survive; the runtime must know
            self._failed = True  # nothing more is streamed: the modules let go on the lifetime
            self._stream.clear()
            self._queue(
                now, "feedback_handler", f"{type(exc).__name__}: {exc}", FaultSeverity.ERROR
            )

    def _report(self, now: float) -> None:
        """Module faults from one message: each (kind, module) once, again after it cleared.
        The M-stop, the lock and the supply are the watchdogs' (safety.py): warnings here."""
        f = self._fbk
        for code, bad, what, severity in (
            (
                "mstop",
                f["mstop_state"] == conv.MSTOP_TRIGGERED,
                "M-stop pressed",
                FaultSeverity.WARNING,
            ),
            (
                "over_temperature",
                f["temperature_state"] != conv.TEMPERATURE_NORMAL,
                "in its thermal limit",
                FaultSeverity.ERROR,
            ),
            (
                "module_silent",
                ~np.isfinite(f["position"]),
                "missing from the feedback",
                FaultSeverity.ERROR,
            ),
        ):
            raised = self._raised.setdefault(code, np.zeros(N_JOINTS, dtype=bool))
            for i in np.flatnonzero(bad & ~raised):
                self._queue(now, code, f"{self.names[i]}: {what}", severity)
            np.copyto(raised, bad)

    def _queue(self, now, code, message, severity) -> None:
        self.fault(now, code, message, severity)  # from the SDK's thread: list appends only

    def read(self) -> ActuatorFeedback | None:
        with self._lock:
            stamp = self._stamp
            if stamp is not None:
                f = self._fbk
                pos, vel, eff = f["position"].copy(), f["velocity"].copy(), f["effort"].copy()
                healthy = (
                    np.isfinite(pos)
                    & (f["mstop_state"] != conv.MSTOP_TRIGGERED)
                    & (f["temperature_state"] == conv.TEMPERATURE_NORMAL)
                )
        if stamp is None:
            return None  # before the first message (configure() waits for it)
        self.stream_timing.read(stamp)
        return ActuatorFeedback(pos, vel, eff, healthy, stamp)

    def status(self) -> ModuleStatus | None:
        with self._lock:
            if self._stamp is None:
                return None
            f = self._fbk
            limit = f["position_limit_state"]
            return ModuleStatus(
                orientation_wxyz=f["orientation"].copy(),
                gyro_rad_s=f["gyro"].copy(),
                accel_mps2=f["accelerometer"].copy(),
                mstop_pressed=f["mstop_state"] == conv.MSTOP_TRIGGERED,
                thermal_limited=f["temperature_state"] != conv.TEMPERATURE_NORMAL,
                winding_temperature_c=f["motor_winding_temperature"].copy(),
                voltage_v=f["voltage"].copy(),
                locked_by_other=f["command_lifetime_state"] == conv.LIFETIME_LOCKED_BY_OTHER,
                held_by_us=f["command_lifetime_state"] == conv.LIFETIME_LOCKED_BY_SENDER,
                outside_limits=(limit == conv.POSITION_BELOW) | (limit == conv.POSITION_ABOVE),
                stamp_s=self._stamp,
            )

    @property
    def feedback_messages(self) -> int:
        return self._messages

    @property
    def commands_sent(self) -> int:
        return self._sent

    @property
    def led_messages(self) -> int:
        return self._led_sent

    # --- commands ---

    def _send(self, command: ActuatorCommand) -> bool:
        """Into the stream; the feedback handler sends it, interpolated, at the feedback rate."""
        self._stream.push(command, self.clock())
        self.stream_timing.commanded()
        return True

    def _transmit(self, command: ActuatorCommand) -> None:
        cmd = self._cmd
        cmd.position = command.position_rad
        cmd.velocity = command.velocity_rad_s
        cmd.effort = command.effort_nm
        self._sent += 1
        if not self._group.send_command(cmd):
            self._queue(
                self.clock(), "send_failed", "the group refused the command", FaultSeverity.ERROR
            )

    def set_led(self, state: str) -> None:
        """The run state on every module's LED (once per change; never in monitor mode)."""
        if self.monitor or self._led_cmd is None or state == self._led_state:
            return
        self._led_state = state
        self._led_cmd.led.color = LED_STATES[state]
        self._led_sent += 1
        self._group.send_command(self._led_cmd)
