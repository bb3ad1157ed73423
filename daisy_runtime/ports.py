"""The declared ports between the runtime and its tasks: frozen snapshots, replaced whole.

The runtime reads every driver at most once per tick into `Inputs` (what a task due at that
tick declared in `reads`), adds the newest snapshot of every port (`GaitSnapshot` from the gait
task, `GaitTargets` from the planner, `Perception` from the map, the odometry estimate) and
hands that to each task as `update(t_s, period_s, inputs)`. A task returns its port's new
snapshot; the runtime publishes it and writes the gait task's effects (commands, LEDs) to the
actuators. No task holds a driver or another task.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from daisy_runtime.core.command_gate import GateCounts
from daisy_runtime.core.cpg import CpgOutput, CpgParameters
from daisy_runtime.messages import (
    ActuatorCommand,
    ActuatorFeedback,
    DepthFrame,
    ImuSample,
    ModuleStatus,
    OdometrySample,
    TeleopCommand,
)

# what a task may declare in `reads`: the drivers' samples the runtime reads for it
READABLE = ("feedback", "status", "imu", "odometry", "depth", "teleop")


@dataclass(frozen=True)
class GaitTargets:
    """What the planner hands to the gait task (an immutable snapshot).

    Foothold corrections are per swing: `dx_m`, `dy_m` (body frame, m) apply to leg i only while
    `swing_id[i]` matches the swing the leg is in (a leg's corrections are reset at the start
    of each flight phase, Section IV-C); a grounded leg keeps the offsets it landed with.
    `body_shift_m` (Eq. 14) moves the body forward over all feet.
    """

    dx_m: np.ndarray = field(default_factory=lambda: np.zeros(6))
    dy_m: np.ndarray = field(default_factory=lambda: np.zeros(6))
    swing_id: np.ndarray = field(default_factory=lambda: np.zeros(6, dtype=int))
    body_shift_m: float = 0.0
    pitch_target_rad: float = 0.0  # attitude target (adaptive; the open loop's fixed pitch)

    def __post_init__(self):
        # one dtype and layout each, as the compiled walking tick takes them
        for name, dtype in (("dx_m", float), ("dy_m", float), ("swing_id", np.int64)):
            object.__setattr__(self, name, np.ascontiguousarray(getattr(self, name), dtype))
        object.__setattr__(self, "body_shift_m", float(self.body_shift_m))
        object.__setattr__(self, "pitch_target_rad", float(self.pitch_target_rad))


@dataclass(frozen=True)
class GaitReference:
    """What the operator asks of the gait, from the teleop task (`runtime/gait_reference.py`).

    holding: stand where it is, the CPG paused (the rest is then not read); omega0_rad_s the
    CPG frequency (Eq. 3); forward_mps, sideways_mps (body frame) and turn_rad_s (left
    positive) the twist the gait splits into per-leg strides (core/steering.py), within its
    limits; body_height_m the body height already ramped; gait the gait to change to (None:
    keep)."""

    holding: bool
    omega0_rad_s: float
    forward_mps: float
    sideways_mps: float
    turn_rad_s: float
    body_height_m: float
    gait: str | None


@dataclass(frozen=True)
class GaitSnapshot:
    """What the gait task published after its tick at `t_s`: arrays (6,) per leg unless noted,
    body frame, m and rad. Arrays are the task's own, replaced (never changed) by later ticks."""

    t_s: float
    phase: str  # the gait task's phase (`Phase.value`)
    walking: bool
    carrying: np.ndarray  # bool: the feet carrying the body (leg odometry's anchors)
    output: CpgOutput | None  # the CPG's last observation (None before walking)
    params: CpgParameters  # the CPG's parameters now
    nominal: CpgParameters  # the nominal stance's parameters (b, c_y at the body height)
    u_back_m: np.ndarray  # the nominal strokes' back ends (Eq. 15)
    track_y_m: np.ndarray  # the nominal tracks d_i
    stride_m: float  # the nominal stride s (cpg.stride_m)
    stride_target_m: np.ndarray  # the stride each leg's next swing lands with (m, forward)
    lateral_target_m: np.ndarray  # and the lateral one (m, core/steering.py)
    c_y_offset: np.ndarray  # the attitude correction on c_y, rad
    swing_id: np.ndarray  # swings started, per leg
    active_dx_m: np.ndarray  # the offsets of the foothold each leg stands on or swings to
    active_dy_m: np.ndarray
    landed_dx_m: np.ndarray  # the offsets each grounded leg landed with
    landed_dy_m: np.ndarray
    track_lift_m: np.ndarray  # y of the track each leg lifted off from
    track_land_m: np.ndarray  # y of the track each leg stands on or swings to
    foot_dz_m: float | None  # the level stance's foot height (None: off)
    omega0_rad_s: float
    speed_mps: float  # the nominal stride's speed at omega0_rad_s
    velocity_mps: tuple[float, float]  # the body velocity the strides walk (body x, y)
    turn_rad_s: float  # and the turn (rad/s, > 0 left)
    gait: str  # the gait walking (or the one a change under way ramps to)
    first_pose_q: np.ndarray  # (18,) the gait's first pose, rad
    targets: GaitTargets  # the targets this tick walked toward
    feedback: ActuatorFeedback | None  # the feedback the tick used (missing modules filled)
    imu: ImuSample | None  # the IMU sample it used (None: none, or not finite)
    command: ActuatorCommand | None  # the last command sent
    gate_counts: GateCounts  # the gate's counts so far (a copy)
    ik_unreachable: int  # walking ticks with a foot out of reach, so far
    # what happened this tick, in order, for the listeners: ("start_walking" | "stop_walking"
    # | "walk_tick")
    events: tuple[str, ...] = ()
    # what the runtime writes to the actuators, in order: ("led", state) | ("command", cmd)
    effects: tuple[tuple[str, Any], ...] = ()


@dataclass(frozen=True)
class Inputs:
    """One task's view at one tick: the drivers' samples it declared (read once per tick by the
    runtime; None where not declared or nothing came) and the newest snapshot of every port."""

    t_s: float
    feedback: ActuatorFeedback | None = None
    status: ModuleStatus | None = None
    imu: ImuSample | None = None
    odometry: OdometrySample | None = None  # the driver's, or the leg odometry's estimate
    depth: DepthFrame | None = None
    teleop: TeleopCommand | None = None
    gait: GaitSnapshot | None = None
    targets: GaitTargets = field(default_factory=GaitTargets)
    perception: Any = None  # perception.mapping.Perception
