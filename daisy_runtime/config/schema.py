"""The typed, validated schema of every YAML file, and the one place defaults live.

Two kinds of file live in configs/:

* a robot file (`configs/daisy.yaml`): geometry, joint limits, HEBI names and gains, masses and
  sensor mounts; no defaults, every number is a fact about the robot;
* a scenario file (`flat.yaml`, `obstacles.yaml`, `stairs.yaml`): names its robot file
  (`robot:`, relative to the scenario file) and adds loop rates, CPG and controller settings, the
  elevation map and the terrain. The paper's Table I values are the defaults here.

Names carry their units (`stride_m`, `rate_hz`, `c_x0_deg`). Loading (`load_scenario`,
`load_robot`) reads with yaml.safe_load (duplicate keys rejected) and raises `ConfigError`
holding ALL problems found, each naming the file, the key path and what was expected.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import (
    BeforeValidator,
    Field,
    field_validator,
    model_validator,
)

from daisy_runtime.config.names import GAIT_NAMES, danger_field_names
from daisy_runtime.config.robot import (  # noqa: F401 (moved there)
    JOINTS_PER_LEG,
    N_LEGS,
    DepthCamera,
    Geometry,
    Hebi,
    JointDynamics,
    JointLimits,
    Masses,
    Model,
    PerJoint,
    PerLeg,
    PositivePerJoint,
    Robot,
    Sensors,
    TrackingCamera,
    Vec3,
    _as_tuple,
    _n_tuple,
    gains_xml_problem,
)
from daisy_runtime.config.sim_body import BodyRealism
from daisy_runtime.config.sim_depth import DepthRealism
from daisy_runtime.config.sim_motion import ImuRealism, OdometryRealism

# --- robot file -----------------------------------------------------------------------------------


# --- scenario file --------------------------------------------------------------------------------


class Rates(Model):
    """Loop rates; every task rate must divide the base (CPG) rate into whole ticks."""

    base_rate_hz: float = Field(default=50.0, gt=0, le=1000)
    foothold_rate_hz: float = Field(default=10.0, gt=0)
    map_rate_hz: float = Field(default=2.0, gt=0)
    # Real time only: SCHED_FIFO priority of the base-rate tasks' threads (the foothold, map and
    # supervisor threads get 10, 20 and 5 less); null: the default scheduler. Needs
    # CAP_SYS_NICE or an rtprio limit; refused, it is logged and the tasks run unprioritised.
    fifo_priority: int | None = Field(default=None, ge=21, le=99)
    # Real time only: the base-rate tasks stop sleeping this long before each deadline and
    # poll the clock (a timed sleep wakes up to ~1 ms late on a VM; daisy-bench measures it);
    # it costs that CPU time per tick. 0: sleep all the way.
    spin_ms: float = Field(default=0.5, ge=0.0, le=5.0)

    @model_validator(mode="after")
    def _divides(self) -> Rates:
        problems = []
        for name in ("foothold_rate_hz", "map_rate_hz"):
            rate = getattr(self, name)
            ratio = self.base_rate_hz / rate
            if rate > self.base_rate_hz or abs(ratio - round(ratio)) > 1e-9:
                problems.append(
                    f"{name} = {rate:g} must divide base_rate_hz = {self.base_rate_hz:g} "
                    "into a whole number of ticks"
                )
        if problems:
            raise ValueError("; ".join(problems))
        return self


class Cpg(Model):
    """Joint-space CPG settings (Eq. 1-5, Table I, Eq. 15)."""

    gait: Literal[GAIT_NAMES] = "tripod"  # type: ignore[valid-type]
    omega0_rad_s: float = Field(default=1.0, gt=0, le=20)
    alpha: float = Field(default=0.3, ge=0, le=1e4)
    beta: float = Field(default=150.0, gt=0, le=1e4)
    mu: float = Field(default=1.0, gt=0, le=10)
    coupling: float = Field(default=3.0, ge=0, le=100)
    oscillator_scale: float = Field(default=10.0, gt=0, le=1000)
    parameter_tau_s: float = Field(default=0.1, gt=0, le=10)
    # carry the oscillator state with its limit cycle as a, b, c_x, c_y change (see cpg.py);
    # false is the paper's literal dynamics, where a change of c_x shifts the phase
    comoving_parameters: bool = True
    # Eq. 3 couples the ellipse's normalised phase, so legs with different a lock in step
    # (core/cpg.py); false: the paper's raw arctan((theta2 - c_y) / (theta1 - c_x))
    normalised_phase: bool = True
    step_height_rad: float = Field(default=0.8, gt=0, le=1.5)  # b
    stride_m: float = Field(default=0.13, gt=0, le=0.5)  # s
    # Centre of each stroke (deg, paper joint space). Eq. 15 gives -30, -30, 0, 0, 15, 15; read
    # in this joint space that puts the back feet under the back mounts (x = -0.2 m) and Daisy
    # tips backward in simulation. Default: the authors' nominal stance (daisy-facts.md: foot x
    # 0.516, 0.0575, -0.458 m) placed on the tracks d_i.
    c_x0_deg: _n_tuple(float, N_LEGS, ge=-80, le=80) = (-39.1, -39.1, 0.9, 0.9, 62.5, 62.5)
    # Eq. 15's c_y0, an offset (deg) on the ground level that stands the body level at
    # body_height_m (the facts' h); level_stance keeps grounded feet at that height along the
    # whole stroke (locomotion.level_ground_offset); false is the paper's literal clamp.
    c_y0_deg: _n_tuple(float, N_LEGS, ge=-60, le=60) = (0.0,) * N_LEGS
    body_height_m: float = Field(default=0.3249, gt=0.05, le=0.7)
    level_stance: bool = True
    # d_i, body-frame y of each grounded foot track (daisy-facts.md)
    track_y_m: _n_tuple(float, N_LEGS, ge=-1.5, le=1.5) = (
        0.40145,
        -0.40145,
        0.5125,
        -0.5125,
        0.32105,
        -0.32105,
    )

    @field_validator("track_y_m")
    @classmethod
    def _track_sides(cls, ys: tuple[float, ...]) -> tuple[float, ...]:
        bad = [i + 1 for i, y in enumerate(ys) if (y > 0) != (i % 2 == 0)]
        if bad:
            raise ValueError(
                f"legs {bad}: tracks of legs 1, 3, 5 lie at y > 0 (left), of 2, 4, 6 at y < 0"
            )
        return ys


class Attitude(Model):
    """IMU attitude correction through c_y (the paper's IV-D, [20])."""

    enabled: bool = True
    rate_per_s: float = Field(default=1.0, ge=0, le=50)
    restore_per_s: float = Field(default=0.1, ge=0, le=50)
    limit_deg: float = Field(default=12.0, gt=0, le=45)
    # level: roll and pitch to zero; map_slope: pitch matched to the mapped ground's slope
    pitch_target: Literal["level", "map_slope"] = "level"


class Controller(Model):
    """High-level vision-based controller (Section IV, Table I)."""

    field: str = Field(min_length=1)  # a potential field registered by name (Eq. 6-7)
    # paper: every mechanism beyond the paper off (config/profiles.py: PAPER_FORM)
    profile: Literal["default", "paper"] = "default"
    # Eq. 6-7 and 9 in the paper's units, those of its released code, which works on the map's
    # grid indices: the threshold in metres (of height change per cell for the gradient field,
    # above the ground for the height field), Eq. 7's sigma^2 = eta / g in cells^2 with g in
    # metres per cell, Eq. 9's step zeta dP/dX in cells. Table I: eta 0.05, zeta 0.25.
    danger_threshold_m: float = Field(default=0.03, gt=0, le=1)
    eta: float = Field(default=0.05, gt=0, le=10)
    zeta: float = Field(default=0.25, gt=0, le=1000)
    unknown_danger: float = Field(default=0.0, ge=0, le=100)  # g of never-seen cells
    max_step_m: float = Field(default=0.02, gt=0, le=0.2)  # per foothold and tick
    max_offset_m: _n_tuple(float, 2, gt=0, le=0.5) = (0.12, 0.06)  # |dX|, |dY| per swing
    min_reach_m: float = Field(default=0.2, ge=0, le=0.6)  # grounded foot from its joint-1 axis
    prediction_samples: int = Field(default=16, ge=4, le=200)
    converged_step_m: float = Field(default=0.003, gt=0, le=0.1)
    # corrections stop once a swing passes this fraction of its flight (the paper: footholds
    # converge within the first half of the swing), so nothing moves just before touchdown
    correct_until_swing: float = Field(default=0.5, gt=0, le=1)
    # the local-optimum fallback: a descent stalled on a foothold closer than this to a
    # dangerous cell (m, the foot radius and the touchdown's scatter) searches the bounds once
    safe_clearance_m: float = Field(default=0.06, ge=0, le=0.5)
    # Eq. 9 repels footholds from the dangerous cells (Eq. 7's mu_i): a predicted foothold at
    # least this far from every dangerous cell (m) is already safe and takes no descent step,
    # so the wide tails of the Gaussians do not drag safe footholds to their bounds. 0: every
    # foothold descends (the paper's literal Eq. 9).
    descent_clearance_m: float = Field(default=0.0, ge=0, le=0.5)
    # Beyond the paper, each with its paper form off (config/profiles.py): a swing's stroke goes
    # from the one it lifted off with to its corrected one with the theta1 sweep (off: Eq. 11's
    # stroke switched at lift-off, the reset of IV-C); steps that would leave the landing legs
    # no support polygon Eq. 14's shift can reach are refused (off: taken)
    blended_resets: bool = True
    support_veto: bool = True
    # The open loop's body pitch (the paper's Section V baseline, its body-pose correction
    # "fixed to match the stairs' average slope"; core/fixed_pose.py): deg, ZYX, > 0 nose down,
    # or `terrain`, the stairs' average slope nose up; reached through `attitude` from the
    # first riser on, level before. null: no pose correction. The adaptive controller ignores it.
    fixed_pitch_deg: Annotated[float, Field(ge=-45, le=45)] | Literal["terrain"] | None = None
    body_margin_m: float = Field(default=0.08, ge=0, le=0.3)  # Eq. 14: CoM inside by this
    body_shift_max_m: float = Field(default=0.10, ge=0, le=0.5)
    body_shift_rate_mps: float = Field(default=0.05, gt=0, le=1)
    attitude: Attitude = Attitude()

    @field_validator("field")
    @classmethod
    def _registered(cls, name: str) -> str:
        if name not in danger_field_names():
            known = sorted(danger_field_names())
            raise ValueError(f"unknown field {name!r}; registered fields: {known}")
        return name


class ElevationMap(Model):
    """Robot-centric elevation map."""

    size_m: float = Field(default=3.0, gt=0, le=20)
    resolution_m: float = Field(default=0.05, gt=0, le=1)

    @model_validator(mode="after")
    def _whole_cells(self) -> ElevationMap:
        cells = self.size_m / self.resolution_m
        if abs(cells - round(cells)) > 1e-6:
            raise ValueError("size_m must be a whole number of resolution_m cells")
        return self


class FlatTerrain(Model):
    kind: Literal["flat"]
    course_length_m: float = Field(gt=0, le=100)


class BoxField(Model):
    """The paper's obstacle experiment: boxes placed at random from the run's seed."""

    kind: Literal["boxes"]
    course_length_m: float = Field(gt=0, le=100)
    box_size_m: _n_tuple(float, 3, gt=0, le=1) = (0.16, 0.095, 0.08)
    area_m: _n_tuple(float, 2, gt=0, le=100)
    boxes_per_m2: float = Field(gt=0, le=50)


class Stairs(Model):
    """The paper's stairs: irregular steps, then a top platform."""

    kind: Literal["stairs"]
    run_up_m: float = Field(gt=0, le=10)
    step_heights_m: Annotated[
        tuple[Annotated[float, Field(gt=0, le=0.5)], ...],
        BeforeValidator(_as_tuple),
        Field(min_length=1, max_length=50),
    ]
    tread_depths_m: Annotated[
        tuple[Annotated[float, Field(gt=0, le=5)], ...],
        BeforeValidator(_as_tuple),
        Field(min_length=1, max_length=50),
    ]
    platform_m: float = Field(gt=0, le=10)

    @model_validator(mode="after")
    def _one_tread_per_step(self) -> Stairs:
        if len(self.tread_depths_m) != len(self.step_heights_m):
            raise ValueError(
                f"tread_depths_m has {len(self.tread_depths_m)} entries but step_heights_m has "
                f"{len(self.step_heights_m)}: one tread per step"
            )
        return self

    @property
    def average_slope_deg(self) -> float:
        """The flight's average slope (deg): atan(sum of the rises / sum of the treads)."""
        return math.degrees(math.atan2(sum(self.step_heights_m), sum(self.tread_depths_m)))


class Slope(Model):
    kind: Literal["slope"]
    course_length_m: float = Field(gt=0, le=100)
    angle_deg: float = Field(ge=-45, le=45)


Terrain = Annotated[FlatTerrain | BoxField | Stairs | Slope, Field(discriminator="kind")]


class ScenarioSettings(Model):
    name: str = Field(min_length=1)
    terrain: Terrain


class Simulation(Model):
    """How the MuJoCo fakes behave like the hardware (used only with --sim)."""

    timestep_s: float = Field(default=0.005, gt=0, le=0.01)
    command_latency_s: float = Field(default=0.004, ge=0, le=0.1)  # command to servo
    feedback_latency_s: float = Field(default=0.002, ge=0, le=0.1)  # measurement to read()
    imu_rate_hz: float = Field(default=200.0, gt=0, le=2000)
    imu_gyro_noise_rad_s: float = Field(default=0.005, ge=0)
    imu_accel_noise_mps2: float = Field(default=0.05, ge=0)
    odometry_rate_hz: float = Field(default=200.0, gt=0, le=2000)
    odometry_noise_m: float = Field(default=0.002, ge=0)
    odometry_drift_per_m: float = Field(default=0.01, ge=0, le=1)  # position drift / distance
    odometry_yaw_drift_rad_per_m: float = Field(default=0.005, ge=0, le=1)
    depth_rate_hz: float = Field(default=6.0, gt=0, le=90)  # a D435i mode: 6, 15, 30, 60, 90
    depth_height_px: int = Field(default=52, ge=8, le=720)  # width follows from the 87 deg fov
    # sigma(z) = this * z^2: stereo error z^2 * subpixel / (f * baseline) for the D435i's
    # 0.08 px, 50 mm, f = 447 px at 848 px wide
    depth_noise_at_1m_m: float = Field(default=0.0036, ge=0, le=0.1)
    foot_friction: float = Field(default=1.0, gt=0, le=5)
    fall_tilt_deg: float = Field(default=45.0, gt=0, le=90)
    # Where the robot is put down, drawn from the seed as an operator places a real robot: body
    # x and y each uniform in +-start_jitter_m, yaw in +-start_jitter_yaw_deg. Without it every
    # open-loop trial on a fixed course (the stairs) is the same run.
    start_jitter_m: float = Field(default=0.0, ge=0, le=0.2)
    start_jitter_yaw_deg: float = Field(default=0.0, ge=0, le=20)
    start_yaw_deg: float = Field(default=0.0, ge=-90, le=90)  # put down facing this way (+ left)
    # realistic: the sensors above with the artefacts and errors of the models below (the
    # robot's); ideal: as above only (exact orientation, Gaussian depth noise), for tests that
    # need exact inputs
    sensors: Literal["realistic", "ideal"] = "realistic"
    depth_model: DepthRealism = Field(default_factory=DepthRealism)
    imu_model: ImuRealism = Field(default_factory=ImuRealism)
    odometry_model: OdometryRealism = Field(default_factory=OdometryRealism)
    # realistic: the X-series' series springs, compliant feet, and per-seed mass, centre of
    # mass, friction and latency jitter (the model below); ideal: rigid servos and contacts,
    # `foot_friction` and the latencies above exactly, for tests that need exact physics
    physics: Literal["realistic", "ideal"] = "realistic"
    body_model: BodyRealism = Field(default_factory=BodyRealism)


class TelemetryConfig(Model):
    """MCAP logs and the Foxglove live view (telemetry.py); `daisy-run --log` / `--live` too."""

    # every run logs to <directory>/daisy-<mode>-<scenario>-<UTC time>.mcap (relative: to the
    # working directory); null: only with --log in --sim, and on the robot and in the rehearsal
    # the user's state directory (~/.local/state/daisy-runtime/logs)
    directory: str | None = Field(default=None, min_length=1)
    # the oldest run logs in the directory are removed beyond this much (MB), never the running
    quota_mb: float = Field(default=2000.0, gt=0)
    queue_size: int = Field(default=8192, ge=16, le=1_000_000)  # records; beyond: dropped, counted
    live_port: int = Field(default=8765, ge=0, le=65535)  # 0: any free port


class Safety(Model):
    """Watchdogs and the command gate's bounds, with the reaction each one triggers."""

    feedback_timeout_s: float = Field(default=0.1, gt=0, le=5)  # -> hold, stop walking
    depth_timeout_s: float = Field(default=1.0, gt=0, le=30)  # -> freeze map, open loop
    odometry_timeout_s: float = Field(default=0.5, gt=0, le=30)  # -> freeze map, open loop
    odometry_min_confidence: float = Field(default=0.3, ge=0, le=1)  # below: lost
    tilt_limit_deg: float = Field(default=35.0, gt=0, le=90)  # -> stop, lower the body
    # a pose that moves farther than this between two samples jumped: -> freeze map, open loop
    odometry_max_jump_m: float = Field(default=0.15, gt=0, le=10)
    imu_timeout_s: float = Field(default=0.5, gt=0, le=30)  # no finite IMU sample -> stop, sit
    # The command gate: a joint target moves at most this fast (rad/s; 0.1 rad per 50 Hz tick),
    # whatever the controller asks; the joints' speed limit is joint_limits.velocity_max_rad_s
    max_target_rate_rad_s: float = Field(default=5.0, gt=0, le=50)
    # Before any motion the modules must read the rest pose within this (rad): a module zeroed
    # wrong, or a leg not set down as it should be, is refused (no vendor figure: 20 deg)
    zeroing_tolerance_rad: float = Field(default=0.35, gt=0, le=3.2)
    # A joint further than this from its command (rad) for longer than tracking_time_s ->
    # hold and sit down (HEBI's kit has no such check; twice the 0.15 rad the stand-up keeps)
    tracking_error_rad: float = Field(default=0.3, gt=0, le=3.2)
    tracking_time_s: float = Field(default=0.5, gt=0, le=10)
    # Supply voltage (V) below which start-up is refused and a running robot sits down: HEBI
    # rates the X-series at 24 V and publishes no minimum; 20 V is a 6S lithium pack near
    # empty (3.3 V a cell), an estimate
    min_voltage_v: float = Field(default=20.0, gt=0, le=60)
    # Winding temperature (deg C) above which start-up is refused and a running robot sits
    # down: HEBI's own simulation of its modules derates toward 155 C (no datasheet figure);
    # this leaves 15 C of margin
    max_winding_temp_c: float = Field(default=140.0, gt=0, le=200)
    estop_key: str | None = Field(default="x", min_length=1, max_length=1)  # in a terminal


class Startup(Model):
    """Soft start and stop, as HEBI's Daisy kit does them."""

    # HEBI's kit's 4.5 s tripod sequence, then 3.5 s for six legs to raise the body
    # (posture.kit_stand_up says why); the sit-down is the same backwards
    stand_up_s: float = Field(default=8.0, gt=0, le=60)
    effort_ramp_s: float = Field(default=2.0, ge=0, le=30)  # the kit: 2 s, linear
    sit_down_s: float = Field(default=8.0, gt=0, le=60)
    # Weight feed-forward during the stand-up: `after_standing` as HEBI's kit (none while
    # standing up, then ramped in over effort_ramp_s), or `with_load`: phased in as the feet
    # take the body's weight (docs/robot.md has the comparison)
    feed_forward: Literal["after_standing", "with_load"] = "with_load"


class RouteStep(Model):
    """One step of a scripted teleop route: from `at_s` (run time) on, this command. The
    twist's limits depend on the speed and the gait (core/steering.py): the loader's check
    refuses a step beyond them, naming the key (apps/scenarios.py)."""

    at_s: float = Field(ge=0)
    walk: bool = True
    speed: float = Field(default=1.0, ge=0, le=1.5)  # x the nominal CPG frequency
    # m/s, body frame; None: as fast as the turn or the arc leaves the strides
    forward_mps: float | None = None
    sideways_mps: float = 0.0  # m/s, > 0: left
    turn_rad_s: float = 0.0  # rad/s, > 0: left
    radius_m: float | None = None  # an arc (m, > 0: left) instead of turn_rad_s
    gait: Literal["tripod", "tetrapod", "wave"] | None = None
    body_height_m: float | None = Field(default=None, ge=-0.05, le=0.05)  # offset, m
    silent: bool = False  # from here the source says nothing new (a lost link)

    @model_validator(mode="after")
    def _one_turn(self) -> RouteStep:
        if self.radius_m is not None and self.turn_rad_s != 0.0:
            raise ValueError(
                f"the step at {self.at_s:g} s gives turn_rad_s and radius_m: expected one of them"
            )
        if self.radius_m == 0.0:
            raise ValueError(f"the step at {self.at_s:g} s: radius_m 0: expected a nonzero radius")
        return self


class MobileIoConfig(Model):
    """HEBI's Mobile IO app, found by family and name (as HEBI's own Daisy software does)."""

    family: str = Field(default="Daisy", min_length=1)  # HEBI's Daisy kit's
    name: str = Field(default="mobileIO", min_length=1)
    lookup_timeout_s: float = Field(default=5.0, gt=0, le=60)


class TeleopConfig(Model):
    """The operator's commands (teleop.py): none (walk the scenario as it is), a scripted
    route, the terminal's keys, or HEBI's Mobile IO app (`daisy-run --teleop` overrides)."""

    source: Literal["none", "scripted", "keyboard", "mobile-io"] = "none"
    expiry_s: float = Field(default=0.5, gt=0, le=10)  # older: stop walking and hold
    route: list[RouteStep] = Field(default_factory=list)
    mobile_io: MobileIoConfig = MobileIoConfig()


FAULT_KINDS = (
    "feedback_loss",
    "module_missing",
    "feedback_latency",
    "mstop",
    "over_temperature",
    "depth_stall",
    "depth_nan",
    "depth_empty",
    "odometry_jump",
    "odometry_nan",
    "imu_nan",
    "cpu_stall",
    "shove",
    "teleop_loss",
    "tracking_error",
    "low_voltage",
    "winding_hot",
    "lifetime_locked",
)


class FaultSpec(Model):
    """One injected fault (simulation only; daisy_runtime/apps/faults.py has the reactions)."""

    kind: Literal[FAULT_KINDS]  # type: ignore[valid-type]
    start_s: float = Field(ge=0, le=1e6)  # run time it begins
    duration_s: float = Field(default=0.5, ge=0, le=1e6)  # 0: an instant (a jump, a stall)
    # kind-specific: feedback_latency latency_s; odometry_jump offset_m; cpu_stall stall_s;
    # shove force_n and direction_deg (in the body's xy plane, 90 = to the left)
    params: dict[str, float] = Field(default_factory=dict)


class Scenario(Model):
    """A scenario file with its robot file resolved into `robot`."""

    robot_file: str
    robot: Robot
    scenario: ScenarioSettings
    rates: Rates = Rates()
    cpg: Cpg = Cpg()
    controller: Controller
    map: ElevationMap = ElevationMap()
    startup: Startup = Startup()
    safety: Safety = Safety()
    sim: Simulation = Simulation()
    telemetry: TelemetryConfig = TelemetryConfig()
    faults: list[FaultSpec] = Field(default_factory=list)  # injected in simulation only
    teleop: TeleopConfig = TeleopConfig()

    @model_validator(mode="after")
    def _pitch_from_terrain(self) -> Scenario:
        kind = self.scenario.terrain.kind
        if self.controller.fixed_pitch_deg == "terrain" and kind != "stairs":
            raise ValueError(
                f"controller.fixed_pitch_deg: 'terrain' is the stairs' average slope, but "
                f"scenario.terrain is {kind!r} (give the pitch in degrees, or null)"
            )
        return self
