"""Injected faults' parameters and time windows: what the simulator injects and the judge
(apps/faults.py) weighs, read from a `FaultSpec`."""

from __future__ import annotations

import math

from daisy_runtime.config.schema import FaultSpec

DEFAULTS = {
    "feedback_latency": {"latency_s": 0.3},
    "depth_nan": {"fraction": 0.3},
    "odometry_jump": {"offset_m": 0.3},
    "cpu_stall": {"stall_s": 0.2},
    "shove": {"force_n": 100.0, "direction_deg": 90.0},
    "low_voltage": {"voltage_v": 18.0},
    "winding_hot": {"rise_c": 130.0},
}
PERMANENT = ("module_missing", "odometry_jump")  # once begun, they do not end


def param(spec: FaultSpec, name: str) -> float:
    """A fault's parameter, or its default."""
    return float(spec.params.get(name, DEFAULTS[spec.kind][name]))


def window(spec: FaultSpec) -> tuple[float, float]:
    """[start, end) of a fault in run time (s)."""
    if spec.kind in PERMANENT:
        return spec.start_s, math.inf
    if spec.kind == "cpu_stall":
        return spec.start_s, spec.start_s + param(spec, "stall_s")
    return spec.start_s, spec.start_s + spec.duration_s
