"""The robot file's schema: geometry, joint limits, HEBI names and gains, masses and sensor
mounts; no defaults, every number is a fact about the robot."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    field_validator,
    model_validator,
)

N_LEGS = 6


JOINTS_PER_LEG = 3


def _as_tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _n_tuple(item: Any, n: int, **constraints: Any) -> Any:
    """A YAML list of exactly n items, each validated as `item` with the given bounds."""
    return Annotated[
        tuple[Annotated[item, Field(**constraints)], ...],
        BeforeValidator(_as_tuple),
        Field(min_length=n, max_length=n),
    ]


if TYPE_CHECKING:  # what the validated fields hold; pydantic sees the constrained forms
    PerLeg = tuple[float, ...]
    PerJoint = tuple[float, ...]
    PositivePerJoint = tuple[float, ...]
    Vec3 = tuple[float, float, float]
else:
    PerLeg = _n_tuple(float, N_LEGS)
    PerJoint = _n_tuple(float, JOINTS_PER_LEG)
    PositivePerJoint = _n_tuple(float, JOINTS_PER_LEG, gt=0)
    Vec3 = _n_tuple(float, 3)


class Model(BaseModel):
    """Base of every config section: frozen, strict types, unknown keys rejected."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class Geometry(Model):
    """Leg mounts and links (daisy-facts.md; HEBI robot_model for the chain offsets)."""

    mount_angle_deg: _n_tuple(float, N_LEGS, ge=-180, le=180)
    mount_radius_m: _n_tuple(float, N_LEGS, gt=0, le=1.0)
    mount_height_m: float = Field(ge=-0.5, le=0.5)
    shoulder_height_m: float = Field(ge=0, le=0.5)
    foot_forward_offset_m: float = Field(ge=-0.2, le=0.2)
    upper_link_m: float = Field(gt=0, le=1.0)
    lower_link_m: float = Field(gt=0, le=1.0)
    foot_radius_m: float = Field(gt=0, le=0.1)

    @field_validator("mount_angle_deg")
    @classmethod
    def _paper_leg_order(cls, angles: tuple[float, ...]) -> tuple[float, ...]:
        # Paper order: odd legs (1, 3, 5) on the left (y > 0), even legs on the right.
        sides = [math.sin(math.radians(g)) for g in angles]
        bad = [i + 1 for i, s in enumerate(sides) if (s > 0) != (i % 2 == 0) or abs(s) < 1e-6]
        if bad:
            raise ValueError(
                f"legs {bad} are on the wrong side: legs 1, 3, 5 must be mounted on the left "
                "(angle in (0, 180) deg) and legs 2, 4, 6 on the right (angle in (-180, 0) deg)"
            )
        return angles


class JointLimits(Model):
    """Limits in actuator (HEBI module) angles, per joint of a leg: base, shoulder, elbow."""

    position_min_rad: _n_tuple(float, JOINTS_PER_LEG, ge=-math.pi, le=math.pi)
    position_max_rad: _n_tuple(float, JOINTS_PER_LEG, ge=-math.pi, le=math.pi)
    velocity_max_rad_s: PositivePerJoint
    effort_max_nm: PositivePerJoint

    @model_validator(mode="after")
    def _ordered(self) -> JointLimits:
        bad = [j for j in range(3) if self.position_min_rad[j] >= self.position_max_rad[j]]
        if bad:
            raise ValueError(f"position_min_rad must be below position_max_rad for joints {bad}")
        return self


class Hebi(Model):
    """Names, module types and gains of HEBI's Daisy kit."""

    family: str = Field(min_length=1)
    module_names: Annotated[
        tuple[Annotated[str, Field(min_length=1)], ...],
        BeforeValidator(_as_tuple),
        Field(min_length=N_LEGS * JOINTS_PER_LEG, max_length=N_LEGS * JOINTS_PER_LEG),
    ]
    actuator_types: Annotated[
        tuple[Literal["X8-3", "X8-9", "X8-16", "X5-1", "X5-4", "X5-9"], ...],
        BeforeValidator(_as_tuple),
        Field(min_length=3, max_length=3),
    ]
    bracket_type: Literal["X5-HeavyBracket"]
    link_type: Literal["X5", "X8"]
    command_lifetime_s: float = Field(gt=0, le=1.0)
    feedback_rate_hz: float = Field(gt=0, le=1000)
    # HEBI gains XML (every loop's gains, the one source for the robot, the rehearsal and the
    # simulator), sent with acknowledgement before anything moves; relative to the robot file
    gains_file: str
    # The motor line the simulated servos run (sim/servo.py), per joint of a leg: torque at
    # stall and speed at no load (estimates; the robot file cites them)
    stall_torque_nm: PositivePerJoint
    no_load_speed_rad_s: PositivePerJoint
    # `daisy-run --legs`: the commanded legs' modules limited to this torque (N m) on the
    # modules themselves (their effort safety limits and position loop output)
    torque_cap_nm: PositivePerJoint
    lookup_timeout_s: float = Field(default=5.0, gt=0, le=60)  # to find the 18 modules

    @field_validator("gains_file")
    @classmethod
    def _gains_exist(cls, path: str) -> str:
        if not Path(path).is_file():
            raise ValueError(f"no such gains file: {path}")
        problem = gains_xml_problem(Path(path))
        if problem:
            raise ValueError(f"{path}: not a HEBI gains file for 18 modules: {problem}")
        return path

    @field_validator("module_names")
    @classmethod
    def _unique(cls, names: tuple[str, ...]) -> tuple[str, ...]:
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"module names must be unique; repeated: {dup}")
        return names


class JointDynamics(Model):
    """Passive joint properties, per joint of a leg (for the simulator)."""

    damping_nm_s: PositivePerJoint  # viscous, N m s / rad (the authors' URDF: 0.1)
    friction_nm: _n_tuple(float, JOINTS_PER_LEG, ge=0)  # Coulomb (URDF: 0.2)
    armature_kgm2: PositivePerJoint  # reflected rotor inertia of the geared module


class Masses(Model):
    """Masses and the chassis' shape, for the simulator and the feed-forward efforts.

    Legs: HEBI's robot_model element masses grouped by the body they ride on (hip: X8-9 and
    bracket; thigh: X8-16 and X5 link; shin: X8-9 and X5 link). Chassis: the rest of the 21 kg
    HEBI's kit assumes (batteries, computer, cameras included).
    """

    body_kg: float = Field(gt=0, le=100)
    body_com_m: Vec3
    body_size_m: _n_tuple(float, 3, gt=0, le=2)  # chassis box (x, y, z) for collisions, inertia
    leg_segments_kg: _n_tuple(float, 3, gt=0, le=20)  # hip, thigh, shin

    def total_kg(self) -> float:
        return self.body_kg + N_LEGS * sum(self.leg_segments_kg)


class DepthCamera(Model):
    """The D435i: mount in the body frame and its optics."""

    model: Literal["D435i"]
    position_m: Vec3
    pitch_down_rad: float = Field(ge=-math.pi / 2, le=math.pi / 2)
    range_min_m: float = Field(gt=0)
    range_max_m: float = Field(gt=0, le=20)
    fov_deg: _n_tuple(float, 2, gt=0, lt=180)
    # The depth error the map assumes, sigma(z) = noise_at_1m_m * z^2 (m at 1 m): stereo's
    # z^2 s / (f B) at the stream's focal length f (configs/daisy.yaml shows the working)
    noise_at_1m_m: float = Field(gt=0, le=0.1)
    # The robot's device (the simulator ignores these): serial number (None: the only D435i
    # connected), depth stream (a D435i mode), the SDK filters before the point cloud, and
    # whether the D435i's own IMU is the body IMU (else the HEBI base modules' IMUs are).
    serial: str | None = None
    stream: _n_tuple(int, 3, gt=0, le=1280) = (424, 240, 30)  # width, height, fps
    decimation: int = Field(default=2, ge=1, le=8)
    spatial_filter: bool = True
    temporal_filter: bool = True
    use_imu: bool = False

    @model_validator(mode="after")
    def _range(self) -> DepthCamera:
        if self.range_min_m >= self.range_max_m:
            raise ValueError("range_min_m must be below range_max_m")
        return self


class TrackingCamera(Model):
    """The T265 (or other odometry source) mount in the body frame."""

    model: Literal["T265"]
    position_m: Vec3
    pitch_down_rad: float = Field(ge=-math.pi / 2, le=math.pi / 2)
    serial: str | None = None  # None: the only T265 connected


class Sensors(Model):
    depth_camera: DepthCamera
    tracking_camera: TrackingCamera
    # t265: the tracking camera's pose; legs: kinematic odometry from the joints, the feet on
    # the ground and the IMU (no tracking camera needed; in sim too)
    odometry: Literal["t265", "legs"] = "legs"


def gains_xml_problem(path: Path) -> str | None:
    """What is wrong with a HEBI gains XML file (None: it is well formed): the root is
    <group_gains>, and every value is a list of 1 or 18 numbers or booleans."""
    import xml.etree.ElementTree as ET

    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        return f"XML error at line {exc.position[0]}, column {exc.position[1]}"
    if root.tag != "group_gains":
        return f"the root element is <{root.tag}>, expected <group_gains>"
    leaves = [e for e in root.iter() if len(e) == 0 and e is not root]
    if not leaves:
        return "no gains in it"
    for leaf in leaves:
        words = (leaf.text or "").split()
        if len(words) not in (0, 1, 18):  # 0: an empty section (the modules keep theirs)
            return f"<{leaf.tag}> has {len(words)} values, expected 1 or 18"
        for w in words:
            if w.lower() not in ("true", "false", "nan", "inf", "-inf"):
                try:
                    float(w)
                except ValueError:
                    return f"<{leaf.tag}> holds {w!r}, expected numbers"
    return None


class Robot(Model):
    """A robot file."""

    name: str = Field(min_length=1)
    geometry: Geometry
    joint_limits: JointLimits
    # the pose the robot sits in, chassis on the ground: per leg (base, shoulder, elbow), rad
    rest_pose_rad: _n_tuple(_n_tuple(float, JOINTS_PER_LEG, ge=-math.pi, le=math.pi), N_LEGS)
    joint_dynamics: JointDynamics
    hebi: Hebi
    masses: Masses
    sensors: Sensors

    @model_validator(mode="after")
    def _rest_pose_in_limits(self) -> Robot:
        lim = self.__dict__.get("joint_limits")  # absent in the placeholder of a bad robot file
        if lim is None:
            return self
        for leg, pose in enumerate(self.rest_pose_rad):
            for j, q in enumerate(pose):
                if not lim.position_min_rad[j] <= q <= lim.position_max_rad[j]:
                    raise ValueError(
                        f"rest_pose_rad: leg {leg + 1} joint {j + 1} at {q} rad is outside the "
                        f"joint limits [{lim.position_min_rad[j]}, {lim.position_max_rad[j]}]"
                    )
        return self

    @model_validator(mode="after")
    def _speed_limit_under_no_load_speed(self) -> Robot:
        lim, hebi = self.__dict__.get("joint_limits"), self.__dict__.get("hebi")
        if lim is None or hebi is None:
            return self
        for j, (v, w) in enumerate(
            zip(lim.velocity_max_rad_s, hebi.no_load_speed_rad_s, strict=True)
        ):
            if v > w:  # the motor line gives no torque at its no-load speed
                raise ValueError(
                    f"joint_limits.velocity_max_rad_s: joint {j + 1}'s {v} rad/s exceeds the "
                    f"module's no-load speed hebi.no_load_speed_rad_s {w} rad/s"
                )
        return self

    def rest_q(self) -> np.ndarray:
        """(18,) the rest pose in module order, rad."""
        return np.asarray(self.rest_pose_rad, dtype=float).reshape(-1)
