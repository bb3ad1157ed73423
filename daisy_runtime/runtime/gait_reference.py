"""The teleop task's side of the gait: an operator's command made a `GaitReference`.

The command's speed becomes the CPG frequency, its body height a ramp at
BODY_HEIGHT_RATE_MPS, walk false or zero speed a hold; the heading rate and the gait are
passed on (the gait splits the strides and times the gait change to its touchdowns).
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.messages import TeleopCommand
from daisy_runtime.ports import GaitReference
from daisy_runtime.runtime.teleop import BODY_HEIGHT_RATE_MPS


class TeleopModulation:
    """The reference from each command; it holds the body-height ramp.

    nominal_omega_rad_s and nominal_height_m are the scenario's (cpg.omega0_rad_s,
    cpg.body_height_m): speed 1 and a body-height offset of 0."""

    def __init__(self, nominal_omega_rad_s: float, nominal_height_m: float):
        self.nominal_omega_rad_s = float(nominal_omega_rad_s)
        self.nominal_height_m = float(nominal_height_m)
        self.body_height_m = float(nominal_height_m)
        self._last_t: float | None = None

    def reference(self, cmd: TeleopCommand, t_s: float) -> GaitReference:
        """The gait's reference for `cmd` at t_s (s)."""
        # the height ramps by at most its rate over the time since the last call (a task
        # period; never more, so a long hold is not made up in one step)
        dt = min(t_s - self._last_t, 0.1) if self._last_t is not None else 0.1
        self._last_t = t_s
        omega = self.nominal_omega_rad_s * cmd.speed
        holding = not cmd.walk or cmd.speed <= 0.0
        if not holding:
            wanted = self.nominal_height_m + (cmd.body_height_m or 0.0)
            if abs(wanted - self.body_height_m) > 1e-6:
                step = BODY_HEIGHT_RATE_MPS * dt
                change = float(np.clip(wanted - self.body_height_m, -step, step))
                self.body_height_m = self.body_height_m + change
        return GaitReference(
            holding=holding,
            omega0_rad_s=omega,
            heading_rate_rad_s=cmd.heading_rate_rad_s,
            body_height_m=self.body_height_m,
            gait=cmd.gait,
        )
