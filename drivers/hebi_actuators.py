"""The 18 HEBI X-series modules of Daisy through hebi-py, and the body IMU their base modules give.

`HebiActuators` is the robot's `Actuators` driver:

- configure: find the group by the config's family and 18 module names within
  `lookup_timeout_s` (on failure: a fault that lists what the network has and what is missing;
  nothing is commanded), set the feedback frequency and the command lifetime (the modules stop
  by themselves when commands stop arriving), send the gains XML with acknowledgement, start
  the feedback thread and wait for feedback from every module;
- activate: the start-up checks of HEBI's Daisy kit: every module sends feedback, no M-stop is
  triggered, every base joint is inside +-pi/2;
- read: the newest feedback, copied out of buffers that a feedback handler fills on the SDK's
  thread at the feedback frequency from the SDK's reused `hebi.GroupFeedback` (no allocation
  per message; `read` never waits for a message);
- write: position, velocity and feed-forward effort through one reused `hebi.GroupCommand`
  (NaN entries are not commanded);
- faults while running: M-stop pressed, a module over temperature or in its thermal limit,
  modules missing from a feedback message, an expired command lifetime.

Only modules named in the config are ever commanded: the group is made from those names and
nothing else. `hebi` is imported here and in no runtime module.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import Hebi as HebiConfig
from daisy_runtime.drivers.interface import (
    N_JOINTS,
    ActuatorCommand,
    ActuatorFeedback,
    Actuators,
    FaultSeverity,
    Imu,
    ImuSample,
)

log = logging.getLogger(__name__)

BASE_JOINTS = np.arange(0, N_JOINTS, 3)  # L1_J1_base, L2_J1_base, ...
BASE_LIMIT_RAD = np.pi / 2  # the kit refuses to start with a base joint outside +-pi/2
FIRST_FEEDBACK_TIMEOUT_S = 1.0
GAINS_ACK_TIMEOUT_MS = 500


@dataclass(frozen=True)
class ModuleStatus:
    """What the modules report beside the joint state. Arrays (18,) unless noted."""

    orientation_wxyz: np.ndarray  # (18, 4) each module's IMU orientation, module to world
    gyro_rad_s: np.ndarray  # (18, 3) module frame
    accel_mps2: np.ndarray  # (18, 3) module frame
    mstop_triggered: np.ndarray  # bool
    winding_temperature_c: np.ndarray
    thermal_limited: np.ndarray  # bool: the module limits its output to protect itself
    lifetime_expired: np.ndarray  # bool: the command lifetime ran out (no command arrived)
    stamp_s: float


def describe_lookup(entries, family: str, names: list[str]) -> tuple[list[str], list[str]]:
    """From a lookup's entry list: the modules found on the network ("family/name") and the
    configured names not found in `family`."""
    found = sorted(f"{e.family}/{e.name}" for e in entries)
    have = {(e.family, e.name) for e in entries}
    missing = [n for n in names if (family, n) not in have]
    return found, missing


class HebiActuators(Actuators):
    """Daisy's 18 modules. `group` (tests: `hebi.util.create_imitation_group(18)`) skips the
    lookup; `lookup` replaces `hebi.Lookup()`. `clock` stamps samples (s, the runtime's)."""

    def __init__(
        self,
        cfg: HebiConfig,
        name: str = "actuators",
        clock: Callable[[], float] = time.monotonic,
        group=None,
        lookup=None,
    ):
        super().__init__(name)
        self.cfg = cfg
        self.clock = clock
        self.names = list(cfg.module_names)
        self._group = group
        self._lookup = lookup
        self._cmd = None
        self._lock = threading.Lock()
        # written by the feedback thread, copied out by read(); one lock held for a copy
        self._pos = np.full(N_JOINTS, np.nan)
        self._vel = np.full(N_JOINTS, np.nan)
        self._eff = np.full(N_JOINTS, np.nan)
        self._orient = np.full((N_JOINTS, 4), np.nan)
        self._gyro = np.full((N_JOINTS, 3), np.nan)
        self._accel = np.full((N_JOINTS, 3), np.nan)
        self._mstop = np.zeros(N_JOINTS, dtype=bool)
        self._temp = np.full(N_JOINTS, np.nan)
        self._thermal = np.zeros(N_JOINTS, dtype=bool)
        self._expired = np.zeros(N_JOINTS, dtype=bool)
        self._stamp: float | None = None
        self._messages = 0
        self._raised: dict[str, np.ndarray] = {}  # per fault kind, the modules reported

    # --- lifecycle ---

    def _on_configure(self) -> bool:
        import hebi

        group = self._group if self._group is not None else self._find_group(hebi)
        if group is None:
            return False
        if group.size != N_JOINTS:
            self.fault(self.clock(), "group_size", f"group has {group.size} modules, not 18")
            return False
        self._group = group
        group.feedback_frequency = float(self.cfg.feedback_rate_hz)
        group.command_lifetime = int(round(self.cfg.command_lifetime_s * 1000.0))  # ms
        self._cmd = hebi.GroupCommand(N_JOINTS)
        if self.cfg.gains_file is not None and not self._send_gains(hebi):
            return False
        group.add_feedback_handler(self._on_feedback)
        return self._wait_first_feedback()

    def _find_group(self, hebi):
        lookup = self._lookup if self._lookup is not None else hebi.Lookup()
        fam = self.cfg.family
        timeout_ms = self.cfg.lookup_timeout_s * 1000.0
        group = lookup.get_group_from_names([fam], self.names, timeout_ms=timeout_ms)
        if group is None:
            found, missing = describe_lookup(lookup.entrylist or [], fam, self.names)
            self.fault(
                self.clock(),
                "lookup_failed",
                f"HEBI lookup found no group of family {fam!r} with all 18 modules within "
                f"{self.cfg.lookup_timeout_s:g} s; on the network: "
                f"{', '.join(found) if found else 'no modules at all'}; missing from {fam!r}: "
                f"{', '.join(missing)}",
            )
        return group

    def _send_gains(self, hebi) -> bool:
        gains = hebi.GroupCommand(N_JOINTS)
        try:
            gains.read_gains(self.cfg.gains_file)
        except Exception as exc:  # hebi raises plain exceptions for unreadable XML
            self.fault(
                self.clock(),
                "bad_gains",
                f"{self.cfg.gains_file}: not a HEBI gains file for 18 modules ({exc})",
            )
            return False
        if not self._group.send_command_with_acknowledgement(
            gains, timeout_ms=GAINS_ACK_TIMEOUT_MS
        ):
            self.fault(
                self.clock(),
                "gains_not_acknowledged",
                f"the modules did not acknowledge the gains of {self.cfg.gains_file} within "
                f"{GAINS_ACK_TIMEOUT_MS} ms",
            )
            return False
        return True

    def _wait_first_feedback(self) -> bool:
        deadline = time.monotonic() + FIRST_FEEDBACK_TIMEOUT_S
        while time.monotonic() < deadline:
            with self._lock:
                if self._stamp is not None and np.all(np.isfinite(self._pos)):
                    return True
            time.sleep(0.005)
        with self._lock:
            silent = [self.names[i] for i in np.flatnonzero(~np.isfinite(self._pos))]
        self.fault(
            self.clock(),
            "no_feedback",
            f"no feedback within {FIRST_FEEDBACK_TIMEOUT_S:g} s from {', '.join(silent)}",
        )
        return False

    def _on_activate(self) -> bool:
        """The kit's start-up checks, on the newest feedback."""
        with self._lock:
            pos, mstop = self._pos.copy(), self._mstop.copy()
        ok = True
        if not np.all(np.isfinite(pos)):
            silent = [self.names[i] for i in np.flatnonzero(~np.isfinite(pos))]
            self.fault(self.clock(), "no_feedback", f"no feedback from {', '.join(silent)}")
            ok = False
        if mstop.any():
            pressed = [self.names[i] for i in np.flatnonzero(mstop)]
            self.fault(
                self.clock(), "mstop", f"M-stop triggered on {', '.join(pressed)}: release it"
            )
            ok = False
        base = pos[BASE_JOINTS]
        out = np.flatnonzero(~(np.abs(base) <= BASE_LIMIT_RAD))
        if out.size:
            detail = ", ".join(f"{self.names[BASE_JOINTS[i]]} {base[i]:+.2f} rad" for i in out)
            self.fault(
                self.clock(),
                "base_out_of_range",
                f"base joints outside +-pi/2: {detail}; move the legs by hand before starting",
            )
            ok = False
        return ok

    def _on_deactivate(self) -> bool:
        # no more targets: the modules stop when the command lifetime runs out
        return True

    def _on_shutdown(self) -> bool:
        if self._group is not None:
            self._group.clear_feedback_handlers()
        return True

    # --- feedback ---

    def _on_feedback(self, fbk) -> None:
        """The SDK's feedback handler (its thread): copy the message into the buffers."""
        now = self.clock()
        with self._lock:
            np.copyto(self._pos, fbk.position)
            np.copyto(self._vel, fbk.velocity)
            np.copyto(self._eff, fbk.effort)
            np.copyto(self._orient, fbk.orientation)
            np.copyto(self._gyro, fbk.gyro)
            np.copyto(self._accel, fbk.accelerometer)
            np.not_equal(fbk.mstop_state, 0, out=self._mstop)
            np.copyto(self._temp, fbk.motor_winding_temperature)
            np.not_equal(fbk.temperature_state, 0, out=self._thermal)
            np.not_equal(fbk.command_lifetime_state, 0, out=self._expired)
            self._stamp = now
            self._messages += 1
        self._check(now)

    def _check(self, now: float) -> None:
        """Faults from one feedback message: each (kind, module) once, again after it cleared."""
        for code, bad, what in (
            ("mstop", self._mstop, "M-stop triggered"),
            ("over_temperature", self._thermal, "in its thermal limit"),
            ("module_silent", ~np.isfinite(self._pos), "missing from the feedback"),
        ):
            raised = self._raised.setdefault(code, np.zeros(N_JOINTS, dtype=bool))
            for i in np.flatnonzero(bad & ~raised):
                self.fault(now, code, f"{self.names[i]}: {what}")
            np.copyto(raised, bad)

    def read(self) -> ActuatorFeedback | None:
        with self._lock:
            if self._stamp is None:
                stamp = None
            else:
                stamp = self._stamp
                pos, vel, eff = self._pos.copy(), self._vel.copy(), self._eff.copy()
                healthy = np.isfinite(pos) & ~self._mstop & ~self._thermal
        if stamp is None:
            self.fault(
                self.clock(), "no_feedback", "no feedback received yet", FaultSeverity.WARNING
            )
            return None
        return ActuatorFeedback(pos, vel, eff, healthy, stamp)

    def status(self) -> ModuleStatus | None:
        """The module IMUs, M-stop, temperatures and command-lifetime state of the newest
        feedback (None before the first)."""
        with self._lock:
            if self._stamp is None:
                return None
            return ModuleStatus(
                self._orient.copy(), self._gyro.copy(), self._accel.copy(), self._mstop.copy(),
                self._temp.copy(), self._thermal.copy(), self._expired.copy(), self._stamp,
            )  # fmt: skip

    @property
    def messages(self) -> int:
        """Feedback messages received so far."""
        return self._messages

    # --- commands ---

    def _send(self, command: ActuatorCommand) -> bool:
        cmd = self._cmd
        cmd.position = command.position_rad
        cmd.velocity = command.velocity_rad_s
        cmd.effort = command.effort_nm
        if not self._group.send_command(cmd):
            self.fault(self.clock(), "send_failed", "the group refused the command")
            return False
        return True


def base_module_to_body(mount_angle_rad: np.ndarray) -> np.ndarray:
    """(6, 3, 3) rotations from each base module's frame to the body frame: the base modules
    stand upright on the chassis, their x axis along the leg's mount direction (assumed: the
    kit's documentation gives no module frames)."""
    c, s = np.cos(mount_angle_rad), np.sin(mount_angle_rad)
    rot = np.zeros((len(mount_angle_rad), 3, 3))
    rot[:, 0, 0], rot[:, 0, 1], rot[:, 1, 0], rot[:, 1, 1], rot[:, 2, 2] = c, -s, s, c, 1.0
    return rot


class HebiBaseImu(Imu):
    """The body IMU from the six base modules, which are fixed to the chassis: their
    orientations, each turned into the body frame by its mount, averaged (scipy's rotation
    mean); rate and specific force averaged the same way. Shares `HebiActuators`' feedback."""

    def __init__(self, actuators: HebiActuators, mount_angle_rad, name: str = "imu"):
        super().__init__(name)
        self.actuators = actuators
        self._body_from_module = base_module_to_body(np.asarray(mount_angle_rad, float))

    def read(self) -> ImuSample | None:
        from scipy.spatial.transform import Rotation

        st = self.actuators.status()
        if st is None:
            self.fault(self.actuators.clock(), "no_sample", "no module feedback yet",
                       FaultSeverity.WARNING)  # fmt: skip
            return None
        q = st.orientation_wxyz[BASE_JOINTS]
        ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
        if not ok.any():
            self.fault(st.stamp_s, "nan", "no base module reports an orientation")
            return None
        module_to_world = Rotation.from_quat(q[ok][:, [1, 2, 3, 0]])
        body_to_module = Rotation.from_matrix(self._body_from_module[ok].transpose(0, 2, 1))
        body = (module_to_world * body_to_module).mean()
        x, y, z, w = body.as_quat()
        to_body = self._body_from_module[ok]
        gyro = np.einsum("kij,kj->ki", to_body, st.gyro_rad_s[BASE_JOINTS][ok]).mean(axis=0)
        acc = np.einsum("kij,kj->ki", to_body, st.accel_mps2[BASE_JOINTS][ok]).mean(axis=0)
        return ImuSample(np.array([w, x, y, z]), gyro, acc, st.stamp_s)
