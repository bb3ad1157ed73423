"""The simulated world: MuJoCo physics of Daisy on a terrain, HEBI-like servos, sensor channels.

`SimWorld.step_to(t)` advances the physics to time t in fixed steps. At every physics step the
18 servos run HEBI's strategy 4 (`sim/servo.py`, the robot's gains file) on the newest command
that has reached them, NaN fields meaning "not commanded" (as in a HEBI command); once the
command lifetime has expired they hold no target (PWM 0: only the motors' back-EMF brakes),
and with the M-stop pressed they let go entirely. Every run starts from the `rest` keyframe:
the robot sitting on the ground. Measurements are pushed into channels at their rates and
become readable after their latency, as over the robot's network.

Ground truth for scoring (never for the controller): body pose, foot touchdowns (MuJoCo touch
sensors on the feet) classified against the terrain's dangerous ground, chassis contacts and
falls. Touchdowns are counted without end, the newest kept (sim/touchdowns.py).
"""

from __future__ import annotations

import collections
import math
import threading
from collections.abc import Callable

import mujoco
import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.drivers.interface import ActuatorCommand
from daisy_runtime.sim.body_draws import BodyDraw, apply_body, draw_body
from daisy_runtime.sim.faults import SimFaults
from daisy_runtime.sim.measurements import (
    BASE_POS,
    BASE_QUAT,
    CHASSIS_TOUCHES,
    FEET_CHANGED,
    IMU_ACC,
    IMU_GYRO,
    IMU_QUAT,
    JOINT_Q,
    JOINT_TAU,
    JOINT_V,
    Channel,
    Latency,
    measure,
)
from daisy_runtime.sim.model import (
    BASE_BODY,
    CAMERA,
    REST_KEY,
    STAND,
    STAND_HEIGHT_M,
    build_model,
)
from daisy_runtime.sim.module_health import FAILING_MODULE, ModuleHealth
from daisy_runtime.sim.module_imu import module_imu
from daisy_runtime.sim.series_spring import SeriesSpring
from daisy_runtime.sim.servo import ServoGains, Strategy4
from daisy_runtime.sim.touchdowns import Touchdown, Touchdowns

_EPS = 1e-9
# A landing counts as a touchdown after this long in the air: shorter contacts are scuffs and
# stance chatter, not footholds (a swing lasts pi / omega, about 3 s).
MIN_AIR_TIME_S = 0.3


def _place(data: mujoco.MjData, sim, seed: int) -> tuple[float, float, float]:
    """Turns the keyframe's body to `sim.start_yaw_deg` and moves it by the start jitter drawn
    from `seed` (its own stream: the sensors' noise does not depend on it); returns (dx m,
    dy m, yaw rad). The free joint's qpos is [x, y, z, qw, qx, qy, qz] first (sim/model.py's
    keyframe)."""
    if sim.start_jitter_m == 0 and sim.start_jitter_yaw_deg == 0 and sim.start_yaw_deg == 0:
        return (0.0, 0.0, 0.0)
    rng = np.random.default_rng([seed, 0x57A27])
    dx, dy = rng.uniform(-sim.start_jitter_m, sim.start_jitter_m, 2)
    jitter = rng.uniform(-sim.start_jitter_yaw_deg, sim.start_jitter_yaw_deg)
    yaw = math.radians(sim.start_yaw_deg + jitter)
    data.qpos[0] += dx
    data.qpos[1] += dy
    data.qpos[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
    return (float(dx), float(dy), yaw)


class SimWorld:
    """Physics, servos and measurement channels for one scenario on one terrain."""

    def __init__(
        self,
        scenario: Scenario,
        terrain,
        seed: int,
        depth_renderer_factory=None,
        gains: ServoGains | None = None,
    ):
        """gains: the servos' gains to start with (default: the robot's gains file, as the
        driver would have sent them; the rehearsal's modules start with none and take the
        driver's)."""
        self.scenario = scenario
        self.terrain = terrain
        self.rng = np.random.default_rng(seed)
        self.lock = threading.RLock()  # MjData: one thread at a time (step_to)
        self.model = build_model(scenario, terrain.mjcf)
        realistic = scenario.sim.physics == "realistic"
        # realistic: the seed's robot (sim/body_draws.py) and the modules' series springs
        self.body_draw = self._realistic_body(scenario.sim.body_model, seed) if realistic else None
        self.data = mujoco.MjData(self.model)
        rest = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, REST_KEY)
        mujoco.mj_resetDataKeyframe(self.model, self.data, rest)
        self.start_offset = _place(self.data, scenario.sim, seed)
        self.faults = SimFaults(scenario.faults, seed)
        # the time faults are scheduled on: the world's own, or (the rehearsal) the runtime's
        self.fault_clock: Callable[[], float] = lambda: self.data.time
        mujoco.mj_forward(self.model, self.data)
        self._views(self.data)
        m = self.model
        robot = scenario.robot
        names = robot.hebi.module_names
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jids])
        q0, v0 = int(self._qadr[0]), int(self._vadr[0])
        if list(self._qadr) != list(range(q0, q0 + 18)) or list(self._vadr) != list(
            range(v0, v0 + 18)
        ):
            raise RuntimeError("sim model: the joints are not contiguous in HEBI module order")
        # views of the joints' positions and speeds in MjData, read by every physics step
        self._joint_q, self._joint_v = self._qpos[q0 : q0 + 18], self._qvel[v0 : v0 + 18]
        aids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in names]
        if aids != list(range(18)):
            raise RuntimeError("sim model: actuators are not in HEBI module order")
        tile = lambda v: np.tile(np.asarray(v, dtype=float), 6)  # noqa: E731 - per joint kind
        self.servo = Strategy4(
            ServoGains.read(robot.hebi.gains_file) if gains is None else gains,
            tile(robot.hebi.stall_torque_nm),
            tile(robot.hebi.no_load_speed_rad_s),
            tile(robot.joint_limits.effort_max_nm),
        )
        self.servo.warm_up()
        self.health = ModuleHealth(
            tile(robot.hebi.stall_torque_nm), self.faults, lambda: self.fault_clock()
        )
        self.effort_limit = np.full(18, np.inf)  # the modules' effort safety limit (N m)
        self._motor_limit = self.servo.peak.copy()  # the lower of the peak and that limit
        self._no_targets = (np.full(18, np.nan),) * 3  # the lifetime expired: PWM 0
        self.on_stand = False  # another program holds the modules: our commands are ignored
        self.command_lifetime_s = robot.hebi.command_lifetime_s
        sim = scenario.sim
        self._pending: collections.deque = collections.deque()
        self._cmd_pos = np.full(18, np.nan)
        self._cmd_vel = np.full(18, np.nan)
        self._cmd_eff = np.full(18, np.nan)
        self._cmd_time = -np.inf
        self._apply(self._cmd_pos, self._cmd_vel, self._cmd_eff)
        jitter = sim.body_model.latency_jitter_s if realistic else 0.0
        links = np.random.default_rng([seed, 0x1A7E]).spawn(4)  # their own streams
        self.command_link = Latency(sim.command_latency_s, jitter, links[0])
        self.feedback = Channel(Latency(sim.feedback_latency_s, jitter, links[1]))
        self.imu = Channel(Latency(sim.feedback_latency_s, jitter, links[2]))
        self.odometry = Channel(Latency(sim.feedback_latency_s, jitter, links[3]))
        self.spring: SeriesSpring | None = None
        if self.body_draw is not None:
            draw, realism = self.body_draw, sim.body_model
            motor_inertia = (1.0 - realism.output_armature_fraction) * tile(
                robot.joint_dynamics.armature_kgm2
            )
            peak = tile(robot.joint_limits.effort_max_nm)
            self.spring = SeriesSpring(draw.k_low_nm_rad, draw.k_full_nm_rad, peak, motor_inertia)
            self.spring.reset(self.data.qpos[self._qadr], self.data.qvel[self._vadr])
            self.spring.stiffness(self.spring.torque(np.zeros(18)))  # loads both curve kernels
        self._depth_period = 1.0 / sim.depth_rate_hz
        self._depth_frame = None  # (depth image, stamp) of the newest frame rendered
        self._periods = {
            "feedback": 1.0 / robot.hebi.feedback_rate_hz,
            "imu": 1.0 / sim.imu_rate_hz,
            "odometry": 1.0 / sim.odometry_rate_hz,
        }
        self._next = dict.fromkeys(self._periods, 0.0)
        self._depth = depth_renderer_factory(self.model) if depth_renderer_factory else None
        self._base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
        self._cam = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA)
        self._module_body = self._module_bodies(robot)
        self._module_ids = np.array([body for body, _ in self._module_body])
        self._module_turn = np.array([turn for _, turn in self._module_body])
        self._module_turn_mat = np.empty((18, 3, 3))
        for i, turn in enumerate(self._module_turn):
            mat = np.empty(9)
            mujoco.mju_quat2Mat(mat, turn)
            self._module_turn_mat[i] = mat.reshape(3, 3)
        self._gravity = self.model.opt.gravity  # (3,) m/s^2, a view of the model's
        self._module_imu()  # its kernel loaded here, not in the first tick
        self._foot_sites = [
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"L{i + 1}_foot") for i in range(6)
        ]
        touch = [
            m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n)]
            for n in [f"L{i + 1}_touch" for i in range(6)] + ["chassis_touch"]
        ]
        if touch != list(range(touch[0], touch[0] + 7)):
            raise RuntimeError("sim model: touch sensors are not contiguous")
        self._touch = self._sensordata[touch[0] : touch[0] + 7]  # a view: read each step
        self._in_contact = np.zeros(6, dtype=bool)
        self._air_since = np.zeros(6)
        self.touchdowns = Touchdowns()
        self.chassis_contact = False
        self._imu_adr = np.array(
            [
                m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)]
                for name in ("imu_quat", "imu_gyro", "imu_acc")
            ]
        )
        self._base_pos, self._base_quat = self._xpos[self._base], self._xquat[self._base]
        self._feedback_period = self._periods["feedback"]
        self._samplers = tuple(
            (name, period, getattr(self, f"_sample_{name}"))
            for name, period in self._periods.items()
        )
        self._sample(self._measure()[0], force=True)

    def _realistic_body(self, realism, seed: int) -> BodyDraw:
        """The seed's mass, centre of mass, friction and spring stiffness, and compliant feet,
        written into the model before any data is made from it."""
        m, robot = self.model, self.scenario.robot
        half = np.asarray(robot.masses.body_size_m[:2], float) / 2
        draw = draw_body(realism, seed, half)
        ids = lambda kind, names: [mujoco.mj_name2id(m, kind, n) for n in names]  # noqa: E731
        feet = ids(mujoco.mjtObj.mjOBJ_GEOM, [f"L{i + 1}_foot" for i in range(6)])
        joints = ids(mujoco.mjtObj.mjOBJ_JOINT, robot.hebi.module_names)
        base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
        dofs = np.array([m.jnt_dofadr[j] for j in joints])
        apply_body(m, mujoco.MjData(m), draw, realism, base, feet, dofs)
        return draw

    def _module_bodies(self, robot) -> list[tuple[int, np.ndarray]]:
        """Per module: the body its housing is fixed to and the turn (wxyz) from that body."""
        m = self.model
        out = []
        for leg in range(6):
            base_turn = np.empty(4)
            angle = np.radians(robot.geometry.mount_angle_deg[leg])
            mujoco.mju_axisAngle2Quat(base_turn, np.array([0.0, 0.0, 1.0]), angle)
            hip = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"L{leg + 1}_hip")
            thigh = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"L{leg + 1}_thigh")
            unit = np.array([1.0, 0.0, 0.0, 0.0])
            out += [(self._base, base_turn), (hip, unit), (thigh, unit)]
        return out

    # --- time and commands ----------------------------------------------------------------------

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def submit(self, command: ActuatorCommand, stamp_s: float, copy: bool = True) -> None:
        """A command sent at stamp_s; it reaches the servos after the command link's latency.
        copy=False: its arrays are float and nobody writes them later (taken as they are)."""
        fields = (command.position_rad, command.velocity_rad_s, command.effort_nm)
        if copy:
            fields = tuple(np.array(f, dtype=float) for f in fields)
        self._pending.append((self.command_link.arrival(stamp_s), *fields))

    def step_to(self, t_s: float) -> None:
        """Advance the physics in whole steps until time t_s. Each step holds `lock`: in real
        time the physics thread steps while task threads ray cast and read the same MjData
        (MuJoCo releases the GIL, so unguarded they would run at once: a crash)."""
        dt = self.model.opt.timestep
        while self.data.time < t_s - 0.5 * dt:
            with self.lock:
                self._step()

    def _step(self) -> None:
        d = self.data
        now = d.time
        pending = self._pending
        while pending and pending[0][0] <= now + _EPS:
            self._apply(*pending.popleft()[1:])
            self._cmd_time = now
        faults = self.faults
        fault_now = self.fault_clock() if faults else now
        if not faults or faults.active("mstop", fault_now) is None:
            self.servo_torque(now, fault_now, out=self._ctrl)
        else:  # M-stop: let go
            self._ctrl[:] = 0.0
            if self.spring is not None:  # unpowered, the spring relaxes
                self.spring.reset(self._joint_q, self._joint_v)
        if faults:
            w, x, y, z = d.xquat[self._base]
            yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
            force = faults.body_force(fault_now, yaw)
            d.xfrc_applied[self._base, :3] = 0.0 if force is None else force
        mujoco.mj_step(self.model, d)
        now = d.time
        values, contacts = self._measure()
        if contacts & CHASSIS_TOUCHES:
            self.chassis_contact = True
        if contacts & FEET_CHANGED:
            self._contacts_changed(now)
        if now >= self._next_sample - _EPS:
            self._sample(values)

    def _measure(self) -> tuple[np.ndarray, int]:
        return measure(
            self._joint_q,
            self._joint_v,
            self._force,
            self._sensordata,
            self._imu_adr,
            self._base_pos,
            self._base_quat,
            self._touch,
            self._in_contact,
        )

    def _views(self, d: mujoco.MjData) -> None:
        """The MjData arrays each physics step reads or writes, as views made once (MjData's
        buffers live as long as it does; each attribute access would make a new array)."""
        self._qpos, self._qvel, self._ctrl = d.qpos, d.qvel, d.ctrl
        self._force, self._sensordata = d.actuator_force, d.sensordata
        self._xpos, self._xquat = d.xpos, d.xquat
        self._xmat, self._cvel = d.xmat, d.cvel

    def _apply(self, pos: np.ndarray, vel: np.ndarray, eff: np.ndarray) -> None:
        """A command reaches the servos: NaN fields are "not commanded", as in a HEBI command."""
        self._cmd_pos, self._cmd_vel, self._cmd_eff = pos, vel, eff

    def set_gains(self, gains: ServoGains, effort_limit_nm: np.ndarray | None = None) -> None:
        """New servo gains (and effort safety limits, N m; inf: none) from a gains command."""
        self.servo.gains = gains
        if effort_limit_nm is not None:
            self.effort_limit = np.asarray(effort_limit_nm, float)
            self._motor_limit = np.minimum(self.servo.peak, self.effort_limit)

    @property
    def commanded_position(self) -> np.ndarray:
        """(18,) the position targets the servos hold now (NaN: none)."""
        return self._cmd_pos.copy()

    def lifetime_expired(self, now_s: float) -> bool:
        return now_s - self._cmd_time > self.command_lifetime_s

    def servo_torque(
        self, now_s: float, fault_now_s: float | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """HEBI strategy 4 on the current command (18,) N m at the outputs, into out (default:
        a new array). With series springs this is the physics step's: it advances the motor
        sides by one timestep."""
        q, qd = self._joint_q, self._joint_v  # views: read by the kernel, never kept
        if self.lifetime_expired(now_s):  # no live target: PWM 0
            targets = self._no_targets
        else:
            targets = (self._cmd_pos, self._cmd_vel, self._cmd_eff)
        out = np.empty(18) if out is None else out
        # the peak torque and the effort limit bound the motor (with springs, the output
        # feels the spring's torque instead)
        limit = self._motor_limit
        if self.spring is None:
            tau = self.servo.run(q, qd, targets, limit, out)
        else:
            tau = self.spring.step(self.servo, q, qd, targets, self.model.opt.timestep, limit, out)
        if self.faults:  # a module whose drive failed: its joint goes slack, untracked
            t = self.data.time if fault_now_s is None else fault_now_s
            if self.faults.active("tracking_error", t) is not None:
                tau[FAILING_MODULE] = 0.0
        return tau

    # --- measurements ---------------------------------------------------------------------------

    def _sample(self, values: np.ndarray, force: bool = False) -> None:
        """Push `measure`'s values into the channels due (force: all, restarting their clocks)."""
        now = self.data.time
        due = self._next
        for name, period, sample in self._samplers:
            if force or now >= due[name] - _EPS:
                due[name] = now + period if force else due[name] + period
                sample(now, values)
        self._next_sample = min(due.values())

    def _sample_feedback(self, now: float, values: np.ndarray) -> None:
        tau = values[JOINT_TAU]
        self.health.update(self._feedback_period, tau)
        self.feedback.push(now, (values[JOINT_Q], values[JOINT_V], tau, now))

    def _sample_imu(self, now: float, values: np.ndarray) -> None:
        self.imu.push(now, (values[IMU_QUAT], values[IMU_GYRO], values[IMU_ACC], now))

    def _sample_odometry(self, now: float, values: np.ndarray) -> None:
        self.odometry.push(now, (values[BASE_POS], values[BASE_QUAT], now))

    def depth_frame(self):
        """The newest depth frame (image, stamp) of a camera streaming at depth_rate_hz, or None.

        Rendered when asked for, at most once per frame period, and stamped with the frame time
        (the last multiple of the period): frames nobody reads are never ray cast. The image
        shows the scene at the time of the request, up to one period after its stamp (at
        Daisy's 0.04 m/s, under 7 mm of body motion at 6 Hz).
        """
        if self._depth is None:
            return None
        with self.lock:
            stamp = np.floor(self.data.time / self._depth_period + 1e-9) * self._depth_period
            if self._depth_frame is None or stamp > self._depth_frame[1] + _EPS:
                self._depth_frame = (self._depth.render(self.data, self.rng), float(stamp))
            return self._depth_frame

    # --- ground truth ---------------------------------------------------------------------------

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Body origin (3,) m and orientation (w, x, y, z), world frame."""
        with self.lock:
            return self.data.xpos[self._base].copy(), self.data.xquat[self._base].copy()

    def body_from_camera(self) -> np.ndarray:
        """(4, 4) optical frame (x right, y down, z forward) to body frame."""
        m = self.model
        t = np.eye(4)
        # camera in body: cam_pos/cam_quat are relative to the parent body
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, m.cam_quat[self._cam])
        # MuJoCo camera axes (x right, y up, -z forward) to optical (x right, y down, z forward)
        t[:3, :3] = rot.reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
        t[:3, 3] = m.cam_pos[self._cam]
        return t

    def foot_positions(self) -> np.ndarray:
        return np.array([self.data.site_xpos[s] for s in self._foot_sites])

    def _contacts_changed(self, now: float) -> None:
        """A foot touched down or lifted off in the step that ended at now (s)."""
        touching = self._touch[:6] > 0.0
        landed = touching & ~self._in_contact & (now - self._air_since > MIN_AIR_TIME_S)
        for leg in np.flatnonzero(landed):
            p = self.data.site_xpos[self._foot_sites[leg]].copy()
            danger = bool(self.terrain.dangerous(np.array([p[0]]), np.array([p[1]]))[0])
            self.touchdowns.add(Touchdown(now, int(leg), p, danger))
        lifted = ~touching & self._in_contact
        self._air_since[lifted] = now
        self._in_contact = touching

    def tilt_deg(self) -> float:
        """Angle between the body's z axis and the world's vertical (deg)."""
        zz = self.data.xmat[self._base][8]
        return float(np.degrees(np.arccos(np.clip(zz, -1.0, 1.0))))

    def move_joint_by_hand(self, module: int, angle_rad: float) -> None:
        """Sets module `module`'s joint (0..17) to angle_rad as a hand would, the module
        unpowered: with series springs the motor side turns with it (the spring relaxed)."""
        with self.lock:
            self.data.qpos[self._qadr[module]] = angle_rad
            if self.spring is not None:
                self.spring.theta_m[module] = angle_rad  # views of its state
                self.spring.omega_m[module] = self.data.qvel[self._vadr[module]]
            mujoco.mj_forward(self.model, self.data)

    def joint_dof(self, module: int) -> int:
        """The dof address of module `module`'s joint (0..17, module order)."""
        return int(self._vadr[module])

    def put_on_stand(self) -> None:
        """Lift the chassis onto a stand (`--legs`): held at STAND_HEIGHT_M, level, every foot
        in the air; the legs keep their pose."""
        with self.lock:
            m, d = self.model, self.data
            stand = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, STAND)
            d.qpos[2] = STAND_HEIGHT_M
            d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
            # weld data: anchor (3), the world's pose in the body's frame (3 + 4), torque scale
            m.eq_data[stand, :10] = (0, 0, 0, -d.qpos[0], -d.qpos[1], -STAND_HEIGHT_M, 1, 0, 0, 0)
            d.eq_active[stand] = 1
            mujoco.mj_forward(m, d)
            self.on_stand = True

    def arm_fall_detection(self) -> None:
        """From now on a chassis contact is a fall (the robot starts sitting on its chassis)."""
        self.chassis_contact = False

    def fallen(self) -> bool:
        return self.chassis_contact or self.tilt_deg() > self.scenario.sim.fall_tilt_deg

    def module_imu(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What each module's own IMU would read now, in its housing's frame: orientation
        (18, 4) wxyz to the world, gyro (18, 3) rad/s, accelerometer (18, 3) m/s^2 (specific
        force). Base modules sit on the chassis turned by their leg's mount angle; shoulder
        modules ride on the hip, elbow modules on the thigh."""
        with self.lock:
            return self._module_imu()

    def _module_imu(self):
        return module_imu(
            self._xquat,
            self._xmat,
            self._cvel,
            self._module_ids,
            self._module_turn,
            self._module_turn_mat,
            self._gravity,
        )
