"""The simulated modules' supply voltage and winding temperatures, and the faults on them.

Voltage: the bus at `NOMINAL_V` (HEBI rates the X-series at 24 V), or the `low_voltage` fault's
`voltage_v`. Winding temperature: a first-order thermal model, T' = (T_amb + k tau^2 - T) /
TAU_TH, and the `winding_hot` fault's `rise_c` on the failing module. HEBI publishes neither
the thermal time constant nor the rise per torque: TAU_TH = 60 s and k = 80 C at 40 % of the
stall torque are estimates, so a standing robot warms by a few degrees, not tens.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from daisy_runtime.config.faults import param
from daisy_runtime.core.kernels import kernel

NOMINAL_V = 24.0
AMBIENT_C = 30.0
TAU_TH_S = 60.0
RISE_AT_40_PCT_C = 80.0
FAILING_MODULE = 7  # L3_J2_shoulder, as the other module faults
CRITICAL_C = 150.0  # winding temperature at which a simulated module limits its output


@kernel()
def warm(winding_c, k, torque_nm, rate):
    """winding_c (18,) deg C moved by `rate` (dt / TAU_TH_S, at most 1) toward its steady state
    under torque_nm (18,) N m: T_amb + k tau^2 (in place: the physics steps at 200 Hz)."""
    for i in range(winding_c.size):
        target = AMBIENT_C + k[i] * torque_nm[i] * torque_nm[i]
        winding_c[i] += (target - winding_c[i]) * rate


class ModuleHealth:
    def __init__(self, stall_torque_nm: np.ndarray, faults, clock: Callable[[], float]):
        """faults: the world's SimFaults; clock: the time they are scheduled on (s)."""
        self.k = RISE_AT_40_PCT_C / (0.4 * np.asarray(stall_torque_nm, float)) ** 2
        self.faults = faults
        self.clock = clock
        self._winding = np.full(len(self.k), AMBIENT_C)
        self._nominal = np.full(len(self.k), NOMINAL_V)
        warm(self._winding.copy(), self.k, np.zeros(len(self.k)), 0.0)  # loaded before a step

    def update(self, dt_s: float, torque_nm: np.ndarray) -> None:
        """Advance the thermal model by dt_s under these output torques (18,) N m."""
        warm(self._winding, self.k, torque_nm, min(1.0, dt_s / TAU_TH_S))

    def voltage_v(self) -> np.ndarray:
        """(18,) bus voltage each module measures (V)."""
        spec = self.faults.active("low_voltage", self.clock()) if self.faults else None
        if spec is None:
            return self._nominal.copy()
        return np.full(len(self.k), param(spec, "voltage_v"))

    def winding_c(self) -> np.ndarray:
        """(18,) estimated winding temperatures (deg C)."""
        out = self._winding.copy()
        spec = self.faults.active("winding_hot", self.clock()) if self.faults else None
        if spec is not None:
            out[FAILING_MODULE] += param(spec, "rise_c")
        return out
