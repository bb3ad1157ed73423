"""The messages the drivers and the runtime exchange: time-stamped samples, commands, and the
operator's teleop commands. A leaf: it imports nothing of the project.

Samples are immutable and time-stamped in seconds on the runtime's clock (`stamp_s`); arrays
are numpy and never shared with the driver after they are returned. Joint arrays are (18,) in
module order: leg 1 joints 1-3, leg 2 joints 1-3, ... (the HEBI Daisy kit's order), in HEBI
module angles (rad), velocities (rad/s) and efforts (N m).

Frames: body frame x forward, y left, z up. Quaternions are (w, x, y, z), rotating body
vectors into the parent frame (world / odometry). The depth camera reports in its optical frame,
the RealSense convention: x right, y down, z forward (along the optical axis).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

N_JOINTS = 18


class FaultSeverity(enum.Enum):
    WARNING = "warning"  # degraded but usable (a dropped frame, a late sample)
    ERROR = "error"  # the device cannot be trusted: the runtime must react


@dataclass(frozen=True)
class Fault:
    """A problem a driver saw, recorded instead of raised."""

    stamp_s: float
    device: str  # driver name, e.g. "actuators" or "hebi:Daisy/L1_J2_shoulder"
    code: str  # short machine-readable reason, e.g. "timeout", "not_active", "nan"
    message: str
    severity: FaultSeverity = FaultSeverity.ERROR


@dataclass(frozen=True)
class ActuatorCommand:
    """18 joint targets. NaN in any entry means "not commanded" for that joint and quantity."""

    position_rad: np.ndarray
    velocity_rad_s: np.ndarray
    effort_nm: np.ndarray


@dataclass(frozen=True)
class ActuatorFeedback:
    position_rad: np.ndarray  # (18,)
    velocity_rad_s: np.ndarray  # (18,)
    effort_nm: np.ndarray  # (18,)
    healthy: np.ndarray  # (18,) bool: the module reported and none of its faults is set
    stamp_s: float


@dataclass(frozen=True)
class ModuleStatus:
    """What the joint modules report beside their joint state, (18,) unless noted; booleans
    already decoded from the vendor's enums (drivers/hebi_conventions.py)."""

    orientation_wxyz: np.ndarray  # (18, 4) each module's own orientation estimate, to its world
    gyro_rad_s: np.ndarray  # (18, 3) module frame
    accel_mps2: np.ndarray  # (18, 3) module frame
    mstop_pressed: np.ndarray  # bool
    thermal_limited: np.ndarray  # bool: the module limits its output to protect itself
    winding_temperature_c: np.ndarray  # deg C
    voltage_v: np.ndarray  # bus voltage, V
    locked_by_other: np.ndarray  # bool: another program holds the command lifetime lock
    held_by_us: np.ndarray  # bool: this group holds it (a command of ours is live)
    outside_limits: np.ndarray  # bool: past a position safety limit (the module drives back)
    stamp_s: float


@dataclass(frozen=True)
class ImuSample:
    orientation_wxyz: np.ndarray  # (4,) body to world
    angular_velocity_rad_s: np.ndarray  # (3,) body frame
    linear_acceleration_mps2: np.ndarray  # (3,) body frame, specific force (reads +g at rest)
    stamp_s: float


@dataclass(frozen=True)
class OdometrySample:
    position_m: np.ndarray  # (3,) body origin in the odometry frame
    orientation_wxyz: np.ndarray  # (4,) body to odometry frame
    covariance: np.ndarray  # (6, 6) pose covariance, (x, y, z, roll, pitch, yaw)
    confidence: float  # 0 (lost) .. 1 (high), as the T265 reports it
    stamp_s: float


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float


@dataclass(frozen=True)
class DepthFrame:
    """One depth image. depth_m (height, width) float32 metres along the optical axis, 0 where
    there is no valid return (out of range, no surface)."""

    depth_m: np.ndarray
    intrinsics: CameraIntrinsics
    body_from_camera: np.ndarray  # (4, 4) optical frame to body frame
    stamp_s: float


# --- teleop --------------------------------------------------------------------------------------

# The gaits a command may switch to (core/gaits.py: lags and duty factors).
TELEOP_GAITS = ("tripod", "tetrapod", "wave")
SPEED_MAX = 1.5  # x the nominal speed (omega_0 x 1.5: the joints' speed limits still hold)
BODY_HEIGHT_RANGE_M = 0.05  # the body within +-this of the configured cpg.body_height_m


@dataclass(frozen=True)
class TeleopCommand:
    """The operator's command. speed scales the CPG's frequency; the twist (body frame, left
    positive) is forward_mps (None: as fast as the turn, or the arc, leaves the strides),
    sideways_mps and either turn_rad_s or an arc's radius_m (> 0 turns left). The teleop
    task holds it within the strides' limits at its speed (core/steering.py)."""

    stamp_s: float  # when the operator gave it (runtime clock, s)
    walk: bool = True
    speed: float = 1.0  # fraction of the nominal CPG frequency
    forward_mps: float | None = None
    sideways_mps: float = 0.0
    turn_rad_s: float = 0.0  # > 0 turns left
    radius_m: float | None = None  # an arc instead of turn_rad_s
    gait: str | None = None  # None: keep the gait
    body_height_m: float | None = None  # offset from cpg.body_height_m (m); None: keep

    def __post_init__(self):
        if self.gait is not None and self.gait not in TELEOP_GAITS:
            raise ValueError(f"teleop gait {self.gait!r}: expected one of {TELEOP_GAITS}")
        if self.radius_m is not None and (self.turn_rad_s != 0.0 or self.radius_m == 0.0):
            raise ValueError(
                f"teleop command: radius_m {self.radius_m!r} with turn_rad_s "
                f"{self.turn_rad_s!r}: expected a nonzero radius and no turn rate beside it"
            )
