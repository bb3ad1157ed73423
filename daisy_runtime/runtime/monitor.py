"""`daisy-run --monitor`: watch the robot and send it nothing at all.

The actuators driver is configured in monitor mode (lookup, feedback; no gains, no LED, no
command of any kind) and read at 10 Hz: a table of every joint's angle, each foot's position
from the kinematics, the body's tilt (the base modules' IMU), and the modules' M-stop,
temperatures, supply and who holds the command lifetime lock. The same goes to telemetry
(/joints/feedback, /imu, /modules). Ends on Ctrl-C or after the duration.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import TextIO

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.core.kinematics import forward_kinematics, paper_from_actuator
from daisy_runtime.core.robot_model import leg_geometry
from daisy_runtime.drivers.interface import Actuators, Imu, ModuleStatus
from daisy_runtime.runtime.safety import tilt_deg

RATE_HZ = 10.0


@dataclass(frozen=True)
class MonitorRow:
    """What one refresh shows."""

    t_s: float
    q_rad: np.ndarray  # (18,)
    feet_m: np.ndarray  # (6, 3) body frame
    tilt_deg: float | None
    status: ModuleStatus | None


def lock_holder(status: ModuleStatus | None) -> str:
    if status is None:
        return "?"
    if status.locked_by_other.any():
        return f"ANOTHER PROGRAM ({int(status.locked_by_other.sum())} modules)"
    return "us" if status.held_by_us.any() else "nobody"


def format_row(row: MonitorRow, names: list[str]) -> str:
    """The table for one refresh, one line a leg and a status line."""
    lines = [f"t {row.t_s:6.1f} s   leg    base  shoulder   elbow   rad |  foot x     y      z  m"]
    q = row.q_rad.reshape(6, 3)
    for leg in range(6):
        x, y, z = row.feet_m[leg]
        lines.append(
            f"{'':14s}L{leg + 1}  {q[leg, 0]:+7.3f} {q[leg, 1]:+8.3f} {q[leg, 2]:+8.3f}"
            f"   | {x:+6.3f} {y:+6.3f} {z:+6.3f}"
        )
    st = row.status
    tilt = "?" if row.tilt_deg is None else f"{row.tilt_deg:.1f} deg"
    if st is None:
        lines.append(f"{'':14s}tilt {tilt}; no module status yet")
    else:
        pressed = [names[i] for i in np.flatnonzero(st.mstop_pressed)]
        hot = int(np.nanargmax(st.winding_temperature_c))
        lines.append(
            f"{'':14s}tilt {tilt}  M-stop {'PRESSED' if pressed else 'released'}  winding max "
            f"{st.winding_temperature_c[hot]:.0f} C ({names[hot]})  supply min "
            f"{np.nanmin(st.voltage_v):.1f} V  lifetime lock: {lock_holder(st)}"
        )
    return "\n".join(lines)


def monitor(
    scenario: Scenario,
    actuators: Actuators,
    imu: Imu,
    duration_s: float,
    out: TextIO,
    stop: threading.Event,
    telemetry=None,
    clock=time.monotonic,
) -> list[MonitorRow]:
    """Refresh at RATE_HZ until duration_s (s) or `stop`; the drivers are already configured.
    Returns the rows shown."""
    geom = leg_geometry(scenario.robot)
    names = list(scenario.robot.hebi.module_names)
    rows: list[MonitorRow] = []
    t0 = clock()
    k = 0
    while not stop.is_set():
        t = clock() - t0
        if t >= duration_s:
            break
        fb, sample, status = actuators.read(), imu.read(), actuators.status()
        if fb is not None:
            q = np.nan_to_num(fb.position_rad)
            feet = forward_kinematics(geom, paper_from_actuator(geom, q.reshape(6, 3)))
            tilt = None if sample is None else tilt_deg(sample.orientation_wxyz)
            row = MonitorRow(t, fb.position_rad, feet, tilt, status)
            rows.append(row)
            print(format_row(row, names), file=out, flush=True)
            if telemetry is not None:
                telemetry.put("/joints/feedback", t, fb)
                if sample is not None:
                    telemetry.put("/imu", t, sample)
                if status is not None:
                    telemetry.put("/modules", t, status)
        k += 1
        stop.wait(max(0.0, t0 + k / RATE_HZ - clock()))
    return rows
