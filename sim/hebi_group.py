"""A simulated HEBI network for `daisy-run --rehearse`: Daisy's 18 modules as hebi-py shows them.

`SimLookup` and `SimGroup` have the parts of `hebi.Lookup` and `hebi.Group` the robot driver
uses, with hebi's semantics: the lookup's entry list can be iterated once, a failed
`get_group_from_names` returns None after its whole timeout, `command_lifetime` is in ms,
feedback handlers are called on the group's own thread at `feedback_frequency` (wall clock)
with a new feedback object per message. Commands are real `hebi.GroupCommand` objects, read
field by field as a module would: a set position, velocity or effort makes a motion command
(NaN: that target off), gains and safety limits go to the simulated servos (`sim/servo.py`),
LED colours are recorded. Feedback comes from the MuJoCo world: joint state, each module's own
IMU, and these enum fields with hebi's documented values (drivers/hebi_conventions.py, checked
against the installed hebi in tests/test_hebi_conventions.py):

    mstop_state             Triggered (0) while the `mstop` fault is on, else NotTriggered (1)
    command_lifetime_state  LockedByOther (1) while `lifetime_locked` is on (commands are then
                            ignored), LockedBySender (2) while a command of ours is live,
                            else Unlocked (0)
    temperature_state       Critical (1) with a winding at or above CRITICAL_C, else Normal (0)
    position_limit_state    Below / Inside / Above (0 / 2 / 4) against the joint limits

Each module reports its orientation in its own world frame, whose yaw reference is drawn per
module from the seed (as a real module's filter starts wherever it starts).
"""

from __future__ import annotations

import collections
import threading
import time
from dataclasses import dataclass, fields

import numpy as np
from hebi._internal.ffi import _marshalling, api
from hebi._internal.ffi._message_types import CommandHighResAngleField, CommandLedField
from hebi._internal.ffi.ctypes_utils import c_bool_p

import daisy_runtime.drivers.hebi_conventions as conv
from daisy_runtime.config.faults import param as fault_param
from daisy_runtime.drivers.interface import ActuatorCommand
from daisy_runtime.sim.module_health import CRITICAL_C, FAILING_MODULE
from daisy_runtime.sim.servo import ServoGains
from daisy_runtime.sim.world import SimWorld


def _has(cmd, offset: int, field) -> np.ndarray:
    """Which modules have this field set in a hebi.GroupCommand. hebi-py's getter reads an
    unset position as 0, so this asks the C API (the call hebi's own `has_*` helpers make)."""
    out = np.empty(cmd.size, dtype=bool)
    api.hwCommandHasField(out.ctypes.data_as(c_bool_p), cmd._refs, cmd.size, offset + int(field))
    return out


def position_set(cmd) -> np.ndarray:
    """(n,) bool: a position target is set (NaN counts: hebi sends it as "no target")."""
    md = _marshalling._command_metadata
    return _has(cmd, md.high_res_angle_field_bitfield_offset_, CommandHighResAngleField.Position)


def led_set(cmd) -> np.ndarray:
    md = _marshalling._command_metadata
    return _has(cmd, md.led_field_bitfield_offset_, CommandLedField.Led)


@dataclass
class SimFeedbackState:
    """The enum fields the simulated modules report, (n,) int32 raw values."""

    mstop_state: np.ndarray
    command_lifetime_state: np.ndarray
    temperature_state: np.ndarray
    position_limit_state: np.ndarray

    @classmethod
    def nominal(cls, n: int) -> SimFeedbackState:
        """Modules powered, released M-stop, nobody holding them, cool, inside their limits."""
        full = lambda v: np.full(n, v, dtype=np.int32)  # noqa: E731
        return cls(
            full(conv.MSTOP_NOT_TRIGGERED),
            full(conv.LIFETIME_UNLOCKED),
            full(conv.TEMPERATURE_NORMAL),
            full(conv.POSITION_INSIDE),
        )


class SimGroupFeedback:
    """One feedback message, with hebi.GroupFeedback's field names, dtypes and units."""

    def __init__(self, size: int, **values):
        self.size = size
        for name, value in values.items():
            setattr(self, name, value)


class _Entry:
    def __init__(self, family: str, name: str, mac: str):
        self.family, self.name, self.mac_address = family, name, mac
        self.is_stale = False


class _EntryList:
    """Iterable once, as hebi's EntryList."""

    def __init__(self, entries):
        self._it = iter(list(entries))

    def __iter__(self):
        return self._it


class SimLookup:
    """The network: the modules present (a missing one is left out) and the group of them."""

    def __init__(self, group: SimGroup, present: list[bool] | None = None):
        self.group = group
        self.present = [True] * group.size if present is None else list(present)
        self.asked = 0

    @property
    def entrylist(self) -> _EntryList:
        g = self.group
        return _EntryList(
            _Entry(g.family, name, f"02:00:00:00:00:{i:02X}")
            for i, name in enumerate(g.names)
            if self.present[i]
        )

    def get_group_from_names(self, families, names, timeout_ms=None) -> SimGroup | None:
        self.asked += 1
        family = families[0] if isinstance(families, list | tuple) else families
        have = {n for n, p in zip(self.group.names, self.present, strict=True) if p}
        if (
            family == self.group.family
            and list(names) == self.group.names
            and all(n in have for n in names)
        ):
            self.group.start()
            return self.group
        time.sleep((500 if timeout_ms is None else timeout_ms) / 1000.0)  # hebi waits it out
        return None


class SimGroup:
    """Daisy's 18 modules on the simulated network."""

    def __init__(self, world: SimWorld, seed: int):
        robot = world.scenario.robot
        self.world = world
        self.family = robot.hebi.family
        self.names = list(robot.hebi.module_names)
        self.size = len(self.names)
        self._frequency = 100.0  # hebi's default until the driver sets it
        self._handlers: list = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        rng = np.random.default_rng([seed, 0x4EB1])
        yaw = rng.uniform(-np.pi, np.pi, self.size)  # each module's own yaw reference
        self._world_turn = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
        lim = robot.joint_limits
        self._q_min = np.tile(lim.position_min_rad, 6)
        self._q_max = np.tile(lim.position_max_rad, 6)
        self._gains = ServoGains.off()
        self._effort_limit = np.full(self.size, np.inf)
        # what reached the modules (the rehearsal's ground truth of what was commanded)
        self.messages = 0
        self.motion_messages = 0
        self.gains_messages = 0
        self.led_messages = 0
        self.ignored_messages = 0  # arrived while another program held the modules
        self.position_commanded = np.zeros(self.size, dtype=bool)  # ever a finite target
        self.recent = collections.deque(maxlen=256)  # (wall time s, positions) of motion messages
        self.led = ["module"] * self.size  # colour each module's LED shows
        self.feedback_sent = 0

    # --- hebi.Group's interface ---

    @property
    def feedback_frequency(self) -> float:
        return self._frequency

    @feedback_frequency.setter
    def feedback_frequency(self, hz: float) -> None:
        self._frequency = float(hz)

    @property
    def command_lifetime(self) -> int:
        return int(round(self.world.command_lifetime_s * 1000.0))

    @command_lifetime.setter
    def command_lifetime(self, ms: int) -> None:
        self.world.command_lifetime_s = float(ms) / 1000.0

    def add_feedback_handler(self, handler) -> None:
        with self._lock:
            if handler not in self._handlers:
                self._handlers.append(handler)

    def clear_feedback_handlers(self) -> None:
        with self._lock:
            self._handlers = []

    def send_command(self, cmd) -> bool:
        self._receive(cmd)
        return True

    def send_command_with_acknowledgement(self, cmd, timeout_ms=None) -> bool:
        self._receive(cmd)
        return True  # every simulated module answers

    def get_next_feedback(self, timeout_ms=None, reuse_fbk=None):
        return self._feedback()

    # --- the modules ---

    def locked_out(self) -> bool:
        w = self.world
        return bool(w.faults) and w.faults.active("lifetime_locked", w.fault_clock()) is not None

    def _receive(self, cmd) -> None:
        self.messages += 1
        if self.locked_out():
            self.ignored_messages += 1
            return
        if led_set(cmd).any():
            self.led_messages += 1
            colours = cmd.led.color
            self.led = ["module" if c.a == 0 else (c.r, c.g, c.b) for c in colours]
        gains = [np.asarray(getattr(cmd, f.name), float) for f in fields(ServoGains)]
        limits = [np.asarray(cmd.effort_limit_min, float), np.asarray(cmd.effort_limit_max, float)]
        if any(np.isfinite(g).any() for g in gains + limits):
            self.gains_messages += 1
            self._gains = self._gains.updated(cmd)
            if np.isfinite(limits[1]).any():
                self._effort_limit = np.where(np.isnan(limits[1]), self._effort_limit, limits[1])
            self.world.set_gains(self._gains, self._effort_limit)
        has_p = position_set(cmd)
        pos = np.where(has_p, np.asarray(cmd.position, float), np.nan)
        vel = np.asarray(cmd.velocity, float)
        eff = np.asarray(cmd.effort, float)
        if has_p.any() or np.isfinite(vel).any() or np.isfinite(eff).any():
            self.motion_messages += 1
            self.position_commanded |= np.isfinite(pos)
            self.recent.append((time.monotonic(), pos))
            self.world.submit(ActuatorCommand(pos, vel, eff), self.world.time_s)

    def _feedback(self) -> SimGroupFeedback:
        w = self.world
        t_fault = w.fault_clock()
        late = w.faults.all_active("feedback_latency", t_fault) if w.faults else []
        latency = max((fault_param(spec, "latency_s") for spec in late), default=0.0)
        pos, vel, eff, _ = w.feedback.latest(w.time_s - latency) or w.feedback.latest(w.time_s)
        if w.faults and w.faults.active("module_missing", t_fault) is not None:
            pos, vel, eff = pos.copy(), vel.copy(), eff.copy()  # the module went silent
            pos[FAILING_MODULE] = vel[FAILING_MODULE] = eff[FAILING_MODULE] = np.nan
        quat, gyro, acc = w.module_imu()
        turned = np.empty_like(quat)
        for i in range(self.size):  # each module's world has its own yaw reference
            a, b = self._world_turn[i], quat[i]
            turned[i] = (
                a[0] * b[0] - a[3] * b[3],
                a[0] * b[1] - a[3] * b[2],
                a[0] * b[2] + a[3] * b[1],
                a[0] * b[3] + a[3] * b[0],
            )
        state = SimFeedbackState.nominal(self.size)
        if w.faults and w.faults.active("mstop", t_fault) is not None:
            state.mstop_state[:] = conv.MSTOP_TRIGGERED
        if self.locked_out():
            state.command_lifetime_state[:] = conv.LIFETIME_LOCKED_BY_OTHER
        elif not w.lifetime_expired(w.time_s):
            state.command_lifetime_state[:] = conv.LIFETIME_LOCKED_BY_SENDER
        winding = w.health.winding_c()
        state.temperature_state[winding >= CRITICAL_C] = 1  # Critical
        state.position_limit_state[pos < self._q_min] = conv.POSITION_BELOW
        state.position_limit_state[pos > self._q_max] = conv.POSITION_ABOVE
        f32 = lambda a: np.asarray(a, dtype=np.float32)  # noqa: E731 - hebi's dtypes
        return SimGroupFeedback(
            self.size,
            position=np.asarray(pos, np.float64),
            velocity=f32(vel),
            effort=f32(eff),
            orientation=f32(turned),
            gyro=f32(gyro),
            accelerometer=f32(acc),
            motor_winding_temperature=f32(winding),
            voltage=f32(w.health.voltage_v()),
            **{f.name: getattr(state, f.name) for f in fields(state)},
        )

    # --- the group's feedback thread ---

    def start(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="sim-hebi-feedback", daemon=True)
            self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self) -> None:
        next_t = time.perf_counter()
        while not self._stop.is_set():
            period = 1.0 / self._frequency
            next_t += period
            with self._lock:
                handlers = list(self._handlers)
            w = self.world
            lost = w.faults and w.faults.active("feedback_loss", w.fault_clock()) is not None
            if handlers and not lost and w.feedback.latest(w.time_s) is not None:
                fbk = self._feedback()
                self.feedback_sent += 1
                for handler in handlers:
                    handler(fbk)
            delay = next_t - time.perf_counter()
            if delay > 0:
                self._stop.wait(delay)
            elif delay < -0.1:  # far behind (a stall): start afresh, as a network would
                next_t = time.perf_counter()


def simulated_network(world: SimWorld, seed: int, missing: list[str] = ()) -> SimLookup:
    """The lookup of a simulated network holding Daisy's modules but `missing`."""
    group = SimGroup(world, seed)
    return SimLookup(group, [name not in missing for name in group.names])
