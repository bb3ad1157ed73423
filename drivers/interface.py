"""The driver interface: the only thing the runtime talks to.

Four devices, each a `Driver` with a lifecycle like ros2_control's hardware components:

    UNCONFIGURED --configure()--> INACTIVE --activate()--> ACTIVE
         ^                          |  ^                      |
         +------- shutdown() <------+  +---- deactivate() ----+
                  (FINALIZED)

Commands are accepted only when ACTIVE. Drivers never raise from their read or write paths:
they return None / False and record a `Fault`, which the runtime collects with `faults()` and
turns into a defined safe reaction. Lifecycle calls return False (and record a fault) when the
transition is not allowed or the device refuses it.

The samples the drivers return, their units and frames are in daisy_runtime/messages.py.
"""

from __future__ import annotations

import abc
import enum
from dataclasses import dataclass, field

from daisy_runtime.messages import (  # noqa: F401 (the interface's samples)
    N_JOINTS,
    ActuatorCommand,
    ActuatorFeedback,
    CameraIntrinsics,
    DepthFrame,
    Fault,
    FaultSeverity,
    ImuSample,
    ModuleStatus,
    OdometrySample,
)


class LifecycleState(enum.Enum):
    UNCONFIGURED = "unconfigured"
    INACTIVE = "inactive"
    ACTIVE = "active"
    FINALIZED = "finalized"


# --- drivers -------------------------------------------------------------------------------------


@dataclass
class _FaultLog:
    entries: list[Fault] = field(default_factory=list)
    limit: int = 1000  # keep the newest; the count of dropped ones is kept too
    dropped: int = 0

    def add(self, fault: Fault) -> None:
        self.entries.append(fault)
        if len(self.entries) > self.limit:
            self.entries.pop(0)
            self.dropped += 1


class Driver(abc.ABC):
    """Lifecycle and fault reporting shared by every device driver; each device class has its
    `read` abstract (an ABC: a driver missing one cannot be built)."""

    def __init__(self, name: str):
        self.name = name
        self._state = LifecycleState.UNCONFIGURED
        self._faults = _FaultLog()
        self._unread: list[Fault] = []

    @property
    def state(self) -> LifecycleState:
        return self._state

    @abc.abstractmethod
    def read(self):
        """The device's newest sample, or None (and a fault) when there is none to give."""

    @property
    def active(self) -> bool:
        return self._state is LifecycleState.ACTIVE

    def fault(self, stamp_s: float, code: str, message: str, severity=FaultSeverity.ERROR) -> None:
        """Record a fault (drivers call this instead of raising)."""
        f = Fault(stamp_s, self.name, code, message, severity)
        self._faults.add(f)
        self._unread.append(f)

    def faults(self) -> list[Fault]:
        """Faults recorded since the last call (newest last)."""
        out, self._unread = self._unread, []
        return out

    def fault_history(self) -> list[Fault]:
        return list(self._faults.entries)

    # Lifecycle: the public calls check the transition, the _on_* hooks do the device's work.
    def configure(self) -> bool:
        return self._transition(
            {LifecycleState.UNCONFIGURED}, LifecycleState.INACTIVE, self._on_configure
        )

    def activate(self) -> bool:
        return self._transition({LifecycleState.INACTIVE}, LifecycleState.ACTIVE, self._on_activate)

    def deactivate(self) -> bool:
        return self._transition(
            {LifecycleState.ACTIVE}, LifecycleState.INACTIVE, self._on_deactivate
        )

    def shutdown(self) -> bool:
        if self._state is LifecycleState.FINALIZED:
            return True
        if self._state is LifecycleState.ACTIVE:
            self.deactivate()
        ok = self._safe_call(self._on_shutdown)
        self._state = LifecycleState.FINALIZED
        return ok

    def _transition(self, allowed, target: LifecycleState, hook) -> bool:
        if self._state not in allowed:
            self.fault(
                float("nan"),
                "bad_transition",
                f"cannot go to {target.value} from {self._state.value}",
            )
            return False
        if not self._safe_call(hook):
            return False
        self._state = target
        return True

    def _safe_call(self, hook) -> bool:
        try:
            ok = hook()
        except Exception as exc:  # a vendor SDK may raise anything; report it, never propagate
            self.fault(float("nan"), "exception", f"{type(exc).__name__}: {exc}")
            return False
        return ok is not False

    def _on_configure(self) -> bool | None:
        return True

    def _on_activate(self) -> bool | None:
        return True

    def _on_deactivate(self) -> bool | None:
        return True

    def _on_shutdown(self) -> bool | None:
        return True


@dataclass(frozen=True)
class StartupCheck:
    """One start-up check of the robot path and what it found."""

    name: str  # lookup, feedback, mstop, lifetime_lock, temperature, voltage, ...
    ok: bool
    detail: str


class Actuators(Driver):
    """The 18 joint modules."""

    #: the start-up checks run so far (robot and rehearsal: HebiActuators)
    startup_checks: list[StartupCheck]

    def __init__(self, name: str):
        super().__init__(name)
        self.startup_checks = []

    def status(self) -> ModuleStatus | None:
        """The modules' newest status (None: not known yet, or this device reports none)."""
        return None

    def set_led(self, state: str) -> None:
        """Show a run state on the modules' LEDs (`LED_STATES`); a no-op where there are none."""

    @property
    def commands_sent(self) -> int:
        """Messages sent to the modules: motion and gains (LED messages apart)."""
        return 0

    @property
    def led_messages(self) -> int:
        return 0

    @property
    def feedback_messages(self) -> int:
        return 0

    @abc.abstractmethod
    def read(self) -> ActuatorFeedback | None:
        """The newest feedback, or None (and a fault) when there is none to give."""

    def write(self, command: ActuatorCommand) -> bool:
        """Send a command; refused (False, fault 'not_active') unless ACTIVE."""
        if not self.active:
            self.fault(float("nan"), "not_active", f"command refused in state {self.state.value}")
            return False
        return self._send(command)

    @abc.abstractmethod
    def _send(self, command: ActuatorCommand) -> bool:
        """Device-specific send; called only when ACTIVE."""


# the run states the modules' LEDs show, as HEBI's kit shows them where it shows one (blue:
# looking for the Mobile IO; red: refused) and module colours for the rest
LED_STATES = {
    "searching": "blue",
    "refused": "red",
    "standing": "yellow",
    "walking": "green",
    "fault": "magenta",
    "off": "transparent",  # back to the module's own LED
}


class Imu(Driver):
    @abc.abstractmethod
    def read(self) -> ImuSample | None:
        """The newest sample, or None."""


class Odometry(Driver):
    @abc.abstractmethod
    def read(self) -> OdometrySample | None:
        """The newest pose, or None."""


class DepthCamera(Driver):
    @abc.abstractmethod
    def read(self) -> DepthFrame | None:
        """A frame newer than the last one returned, or None when there is none yet."""


@dataclass
class DriverSet:
    """The drivers one runtime uses. The runtime knows nothing else about the hardware."""

    actuators: Actuators
    imu: Imu
    odometry: Odometry | None = None  # None: the runtime's leg odometry estimates the pose
    depth_camera: DepthCamera | None = None

    def all(self) -> list[Driver]:
        drivers: list[Driver | None] = [self.actuators, self.imu, self.odometry, self.depth_camera]
        return [d for d in drivers if d is not None]
