"""An audit of every command that reaches an actuators driver (daisy-fuzz, the fault tests).

It checks what the modules would get, after the runtime's gate, against the robot's own
limits from the config: never NaN or inf, inside the joint range, a position step within the
gate's bound, a velocity within the joint's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.drivers.interface import ActuatorCommand, Actuators

EPS = 1e-9


@dataclass
class AuditCounts:
    commands: int = 0
    non_finite: int = 0  # commands with a NaN or inf position or velocity
    out_of_limits: int = 0  # commands with a position outside [q_min, q_max]
    step_too_large: int = 0  # commands whose position moved more than max_step from the last
    too_fast: int = 0  # commands with a velocity beyond the joint's limit

    @property
    def unsafe(self) -> int:
        return self.non_finite + self.out_of_limits + self.step_too_large + self.too_fast


RESYNC_BOUND_RAD = 0.05  # a command after the modules let go: this close to where they are


class CommandAudit:
    """Wraps an actuators driver's `write`: every command sent is checked (counts only; the
    command goes through unchanged). A step is judged against the last command while the
    modules hold it; once its lifetime ran out (they let go) against the measured position."""

    def __init__(self, actuators: Actuators, scenario: Scenario, clock=None):
        """clock(): the runtime's time (s); default the driver's world's (the sim fakes)."""
        self.actuators = actuators
        self.clock = clock or (lambda: actuators.world.time_s)
        self.lifetime_s = scenario.robot.hebi.command_lifetime_s
        self._last_s = -np.inf
        lim = scenario.robot.joint_limits
        self.q_min = np.tile(np.asarray(lim.position_min_rad, float), 6)
        self.q_max = np.tile(np.asarray(lim.position_max_rad, float), 6)
        self.v_max = np.tile(np.asarray(lim.velocity_max_rad_s, float), 6)
        self.max_step = scenario.safety.max_target_rate_rad_s / scenario.rates.base_rate_hz
        self.counts = AuditCounts()
        self._last: np.ndarray | None = None
        self._write = actuators.write
        actuators.write = self.write

    def write(self, command: ActuatorCommand) -> bool:
        c, q, v = self.counts, command.position_rad, command.velocity_rad_s
        c.commands += 1
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            c.non_finite += 1
        else:
            c.out_of_limits += int(np.any(q < self.q_min - EPS) or np.any(q > self.q_max + EPS))
            c.too_fast += int(np.any(np.abs(v) > self.v_max + EPS))
            now = self.clock()
            if self._last is not None and now - self._last_s <= self.lifetime_s + EPS:
                c.step_too_large += int(np.any(np.abs(q - self._last) > self.max_step + EPS))
            elif self._last is not None:  # the modules let go: start from where they are
                fb = self.actuators.read()
                off = np.abs(q - fb.position_rad) if fb is not None else np.zeros_like(q)
                c.step_too_large += int(np.any(off > RESYNC_BOUND_RAD + EPS))
            self._last, self._last_s = q.copy(), now
        return self._write(command)
