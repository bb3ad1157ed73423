"""The start-up checks HebiActuators runs on the modules' first feedback, before any command.

Each check takes the feedback fields (arrays over the 18 modules, in hebi-py's units and enum
values), the module names and the safety limits, and returns (check name, passed, detail); the
detail names the modules at fault and what to do.
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.config import Safety
from daisy_runtime.drivers import hebi_conventions as conv

Check = tuple[str, bool, str]

BASE_LIMIT_RAD = np.pi / 2  # the kit refuses to start with a base joint outside +-pi/2
LOCK_CAUSE = (
    "another program is commanding them: HEBI's Daisy demo service or HEBI Scope; "
    "stop it (docs/robot.md, step 1)"
)


def module_names(names: list[str], mask: np.ndarray) -> str:
    return ", ".join(names[i] for i in np.flatnonzero(mask))


def _mstop(f, names, safety, rest_q) -> Check:
    pressed = f["mstop_state"] == conv.MSTOP_TRIGGERED
    return (
        "mstop",
        not pressed.any(),
        "released"
        if not pressed.any()
        else f"M-stop pressed (reported by {module_names(names, pressed)}): "
        "release it before starting",
    )


def _lock(f, names, safety, rest_q) -> Check:
    other = f["command_lifetime_state"] == conv.LIFETIME_LOCKED_BY_OTHER
    return (
        "lifetime_lock",
        not other.any(),
        "no other program holds the modules"
        if not other.any()
        else f"modules locked by another program ({module_names(names, other)}): {LOCK_CAUSE}",
    )


def _heat(f, names, safety, rest_q) -> Check:
    limited = f["temperature_state"] != conv.TEMPERATURE_NORMAL
    hot = ~(f["motor_winding_temperature"] <= safety.max_winding_temp_c)
    if not (limited | hot).any():
        top = float(np.nanmax(f["motor_winding_temperature"]))
        return ("temperature", True, f"windings at most {top:.0f} C")
    detail = "; ".join(
        [f"in their thermal limit: {module_names(names, limited)}"] * bool(limited.any())
        + [
            f"windings above {safety.max_winding_temp_c:g} C (safety."
            f"max_winding_temp_c): {module_names(names, hot)}"
        ]
        * bool(hot.any())
    )
    return ("temperature", False, detail + "; let them cool")


def _voltage(f, names, safety, rest_q) -> Check:
    v = f["voltage"]
    low = ~(v >= safety.min_voltage_v)
    return (
        "voltage",
        not low.any(),
        f"supply {float(np.nanmin(v)):.1f} V"
        if not low.any()
        else f"supply below {safety.min_voltage_v:g} V "
        f"(safety.min_voltage_v) at {module_names(names, low)} "
        f"(lowest {float(np.nanmin(v)):.1f} V): charge or change the "
        "battery",
    )


def _base(f, names, safety, rest_q) -> Check:
    base = f["position"][conv.BASE_JOINTS]
    out = np.flatnonzero(~(np.abs(base) <= BASE_LIMIT_RAD))
    detail = ", ".join(f"{names[conv.BASE_JOINTS[i]]} {base[i]:+.2f} rad" for i in out)
    return (
        "base_range",
        out.size == 0,
        "every base joint within +-pi/2"
        if not out.size
        else f"base joints outside +-pi/2: {detail}; move the legs by hand before starting",
    )


def _zeroing(f, names, safety, rest_q) -> Check:
    err = f["position"] - rest_q
    bad = np.flatnonzero(~(np.abs(err) <= safety.zeroing_tolerance_rad))
    if bad.size == 0:
        return (
            "zeroing",
            True,
            f"every joint within {float(np.abs(err).max()):.2f} rad of the rest pose",
        )
    detail = ", ".join(
        f"{names[i]} reads {f['position'][i]:+.2f} rad, expected {rest_q[i]:+.2f}" for i in bad
    )
    return (
        "zeroing",
        False,
        f"not in the rest pose within "
        f"{safety.zeroing_tolerance_rad:g} rad (safety."
        f"zeroing_tolerance_rad): {detail}; set the robot down in its rest "
        "pose, or check the modules' zero",
    )


def feedback_checks(
    f: dict[str, np.ndarray], names: list[str], safety: Safety, rest_q: np.ndarray
) -> list[Check]:
    """Every check on one feedback, in the order HebiActuators reports them (rest_q: rad)."""
    return [
        check(f, names, safety, rest_q)
        for check in (_mstop, _lock, _heat, _voltage, _base, _zeroing)
    ]
