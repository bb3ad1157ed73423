"""MuJoCo-backed fakes of every driver, behaving like the hardware they stand in for.

- `SimActuators`: HEBI-like group: commands reach the servos at the feedback rate, interpolated
  between the 50 Hz commands as the HEBI driver streams them, after the command latency;
  feedback arrives at the group's feedback rate after the feedback latency; NaN fields mean
  "not commanded"; no command for longer than the command lifetime lets the modules go. The
  modules' own reports (M-stop, lifetime lock, supply, windings) through `status()`.
- `SimImu`: orientation, angular rate and specific force from MuJoCo's sensors, with noise;
  with `sim.sensors: realistic` the robot's IMU source's errors (sim/imu_model.py): the
  orientation an attitude filter would estimate, the gyro's bias, the sensor's low-pass.
- `SimOdometry`: a T265-like pose: ground truth plus white noise and a drift that grows with the
  distance walked (position random walk and yaw bias per metre), covariance growing with it;
  with `sim.sensors: realistic` also the T265's failure modes (sim/odometry_model.py): a
  distance-proportional drift, relocalisation jumps, confidence drops, roll and pitch error,
  reported as the real driver reports them.
- `SimDepthCamera`: D435i depth frames rendered by ray casting at the camera's frame rate.

Timestamps are the simulation clock. The runtime never sees MuJoCo: only these drivers.
"""

from __future__ import annotations

import math

import numpy as np

from daisy_runtime.config.faults import param as fault_param
from daisy_runtime.core.command_stream import CommandStream
from daisy_runtime.core.edges import Edges
from daisy_runtime.core.rotations import quat_mul, yaw_quat
from daisy_runtime.drivers.interface import (
    ActuatorCommand,
    ActuatorFeedback,
    Actuators,
    DepthCamera,
    DepthFrame,
    DriverSet,
    FaultSeverity,
    Imu,
    ImuSample,
    ModuleStatus,
    Odometry,
    OdometrySample,
)
from daisy_runtime.drivers.realsense_conventions import (
    PATH_STEP_M,
    t265_covariance,
    tracker_confidence,
)
from daisy_runtime.sim.imu_model import (
    HEBI_BASE_MODULES,
    ImuErrorState,
    imu_error_params,
    imu_step,
    new_imu_state,
    rotvec_quat,
)
from daisy_runtime.sim.module_health import CRITICAL_C
from daisy_runtime.sim.odometry_model import T265State, new_t265_state, t265_step
from daisy_runtime.sim.world import SimWorld


def _own_rng(rng: np.random.Generator, tag: int) -> np.random.Generator:
    """A generator of its own, seeded from `rng`'s state without drawing from it: the
    realistic sensors' randomness leaves every existing stream as it was (same seed, same
    draws; `ideal` stays bit for bit as before)."""
    return np.random.default_rng([rng.bit_generator.state["state"]["state"], tag])


def _latest(driver, channel, code: str, what: str):
    """The newest sample a world channel lets through now, or None with a warning fault: once
    until a sample comes, however often it is read (as the real drivers report it)."""
    now = driver.world.time_s
    sample = channel.latest(now)
    if driver.edges.update(driver.name, code, sample is None) and sample is None:
        driver.fault(now, code, f"no {what} received yet", FaultSeverity.WARNING)
    return sample


SILENT = 7  # the module the module faults are about: L3_J2_shoulder


class SimActuators(Actuators):
    def __init__(self, world: SimWorld, name: str = "actuators"):
        super().__init__(name)
        self.world = world
        self._stream = CommandStream(1.0 / world.scenario.rates.base_rate_hz)
        self._last = None  # the newest feedback delivered (a lost link repeats it)
        self.edges = Edges()  # conditions reported and not yet cleared (faults once each)

    def _on_configure(self) -> bool:
        if self.world.faults.active("module_missing", self.world.time_s) is not None:
            self.fault(
                self.world.time_s,
                "lookup",
                "1 of 18 modules not found: L3_J2_shoulder (family Daisy)",
            )
            return False
        return True

    def read(self) -> ActuatorFeedback | None:
        now, faults = self.world.time_s, self.world.faults
        if faults and faults.active("feedback_loss", now) is not None:
            sample = self._last  # nothing new arrives
        elif faults and (late := faults.all_active("feedback_latency", now)):
            latency = max(fault_param(spec, "latency_s") for spec in late)  # overlapping: worst
            sample = self.world.feedback.latest(now - latency) or self._last
        else:
            sample = _latest(self, self.world.feedback, "no_feedback", "feedback")
        if sample is None:
            return None
        self._last = sample
        pos, vel, eff, stamp = sample
        healthy = np.ones(18, dtype=bool)
        if faults:
            healthy = self._module_faults(now, healthy)
            if faults.active("module_missing", now) is not None:  # gone silent while running
                pos, vel, eff = pos.copy(), vel.copy(), eff.copy()
                pos[SILENT], vel[SILENT], eff[SILENT] = np.nan, np.nan, np.nan
                healthy[SILENT] = False
                if self.edges.rise(self.name, "module_silent"):  # once: it never comes back
                    self.fault(now, "module_silent", "L3_J2_shoulder: missing from the feedback")
        return ActuatorFeedback(
            position_rad=pos.copy(),
            velocity_rad_s=vel.copy(),
            effort_nm=eff.copy(),
            healthy=healthy,
            stamp_s=stamp,
        )

    def _module_faults(self, now: float, healthy: np.ndarray) -> np.ndarray:
        """M-stop and over-temperature as the HEBI driver reports them: an error fault once
        per kind until it clears, the modules concerned unhealthy."""
        for code, module, what in (
            ("mstop", slice(None), "M-stop triggered"),
            ("over_temperature", SILENT, "L3_J2_shoulder: in its thermal limit"),
        ):
            on = self.world.faults.active(code, now) is not None
            if self.edges.update(self.name, code, on) and on:  # once per kind until it clears
                # the M-stop is its watchdog's (safety.py): a warning here
                severity = FaultSeverity.WARNING if code == "mstop" else FaultSeverity.ERROR
                self.fault(now, code, what, severity)
            if on:
                healthy = healthy.copy()
                healthy[module] = False
        return healthy

    def status(self) -> ModuleStatus | None:
        """The modules' reports as HEBI's would be: M-stop, lifetime lock, supply, windings
        (sim/module_health.py), each module's own IMU."""
        w = self.world
        t = w.fault_clock()
        on = (lambda kind: w.faults.active(kind, t) is not None) if w.faults else (lambda k: False)
        quat, gyro, acc = w.module_imu()
        winding = w.health.winding_c()
        full = lambda v: np.ones(18, dtype=bool) if v else np.zeros(18, dtype=bool)  # noqa: E731
        return ModuleStatus(
            orientation_wxyz=quat,
            gyro_rad_s=gyro,
            accel_mps2=acc,
            mstop_pressed=full(on("mstop")),
            thermal_limited=winding >= CRITICAL_C,
            winding_temperature_c=winding,
            voltage_v=w.health.voltage_v(),
            locked_by_other=full(on("lifetime_locked")),
            held_by_us=full(not w.lifetime_expired(w.time_s)),
            outside_limits=np.zeros(18, dtype=bool),
            stamp_s=w.time_s,
        )

    def _send(self, command: ActuatorCommand) -> bool:
        """Into the world as the modules receive it: at the feedback rate, interpolated
        between the 50 Hz commands (daisy_runtime/core/command_stream.py, the HEBI driver's)."""
        w = self.world
        if w.faults and w.faults.active("lifetime_locked", w.fault_clock()) is not None:
            return True  # another program holds the modules: they ignore us
        now = w.time_s
        self._stream.push(command, now)
        period = 1.0 / w.scenario.robot.hebi.feedback_rate_hz
        n = max(1, int(round(self._stream.period_s / period)))
        # what the feedback-driven stream sends until the next tick
        times = [now + k * period for k in range(1, n + 1)]
        for stamp, sent in zip(times, self._stream.at_times(times), strict=True):
            w.submit(sent, stamp, copy=False)  # the stream's own arrays: nobody else holds them
        return True


class SimImu(Imu):
    def __init__(self, world: SimWorld, name: str = "imu"):
        super().__init__(name)
        self.world = world
        self.edges = Edges()  # "no sample yet" reported once
        sim = world.scenario.sim
        self._gyro_sigma = sim.imu_gyro_noise_rad_s
        self._acc_sigma = sim.imu_accel_noise_mps2
        self._rng = np.random.default_rng(world.rng.integers(2**63))
        self._sample: ImuSample | None = None
        self._real: ImuErrorState | None = None  # sensors: realistic (sim/imu_model.py)
        if sim.sensors == "realistic":
            # the D435i's one BMI055, or the six HEBI base modules averaged (drivers/robot.py)
            d435i = world.scenario.robot.sensors.depth_camera.use_imu
            self._real_params = imu_error_params(sim.imu_model, 1 if d435i else HEBI_BASE_MODULES)
            spare = np.random.default_rng(0)  # the kernels loaded now, on a throw-away state
            at_rest = (np.array([1.0, 0.0, 0.0, 0.0]), np.zeros(3), np.array([0.0, 0.0, 9.81]))
            imu_step(
                new_imu_state(self._real_params, spare), self._real_params, *at_rest, 0.0, spare
            )
            self._real_rng = _own_rng(self._rng, 0x1A0)
            self._real = new_imu_state(self._real_params, self._real_rng)

    def read(self) -> ImuSample | None:
        """The newest sample. Its noise is drawn once per sample, as a real sensor's is: reading
        twice gives the same sample, and how often the runtime reads changes nothing."""
        sample = _latest(self, self.world.imu, "no_sample", "IMU sample")
        if sample is None:
            return None
        quat, gyro, acc, stamp = sample
        if self.world.faults and self.world.faults.active("imu_nan", self.world.time_s):
            nan = np.full(3, np.nan)
            return ImuSample(np.full(4, np.nan), nan, nan.copy(), stamp)
        if self._real is not None and (self._sample is None or self._sample.stamp_s != stamp):
            q, w, a = imu_step(
                self._real, self._real_params, quat, gyro, acc, stamp, self._real_rng
            )
            self._sample = ImuSample(q, w, a, stamp)
        if self._sample is None or self._sample.stamp_s != stamp:
            self._sample = ImuSample(
                orientation_wxyz=quat.copy(),
                angular_velocity_rad_s=gyro + self._rng.normal(0.0, self._gyro_sigma, 3),
                linear_acceleration_mps2=acc + self._rng.normal(0.0, self._acc_sigma, 3),
                stamp_s=stamp,
            )
        return self._sample


class SimOdometry(Odometry):
    """Odometry frame = the world frame at the start; drift accumulates with distance."""

    def __init__(self, world: SimWorld, name: str = "odometry"):
        super().__init__(name)
        self.world = world
        self.edges = Edges()  # "no pose yet" reported once
        sim = world.scenario.sim
        self._noise = sim.odometry_noise_m
        self._drift_per_m = sim.odometry_drift_per_m
        self._yaw_per_m = sim.odometry_yaw_drift_rad_per_m
        self._rng = np.random.default_rng(world.rng.integers(2**63))
        self._yaw_bias = self._rng.normal(0.0, 1.0) * self._yaw_per_m  # rad per metre walked
        self._drift = np.zeros(3)
        self._yaw = 0.0
        self._travel = 0.0
        self._last_true = world.body_pose()[0]  # drift accumulates along the path from here
        quat_mul(rotvec_quat(np.zeros(3)), yaw_quat(0.0))  # kernels loaded now, not in a tick
        self._last_stamp = None
        self._sample: OdometrySample | None = None
        self._real: T265State | None = None  # sensors: realistic (sim/odometry_model.py)
        if sim.sensors == "realistic":
            self._real_params = sim.odometry_model
            self._real_rng = _own_rng(self._rng, 0x0D0)
            self._real = new_t265_state(self._real_params, self._real_rng, world.time_s)
            self._path_m, self._path_from = 0.0, None  # as the real driver measures its path

    def read(self) -> OdometrySample | None:
        sample = _latest(self, self.world.odometry, "no_pose", "odometry pose")
        if sample is None:
            return None
        pos, quat, stamp = sample
        faults, now = self.world.faults, self.world.time_s
        if faults and faults.active("odometry_nan", now) is not None:
            return OdometrySample(np.full(3, np.nan), np.full(4, np.nan), np.eye(6), 0.0, stamp)
        if self._last_stamp == stamp:  # noise and drift once per pose, however often it is read
            return self._sample
        step = math.hypot(pos[0] - self._last_true[0], pos[1] - self._last_true[1])
        self._travel += step
        self._drift += self._rng.normal(0.0, self._drift_per_m * math.sqrt(step + 1e-12), 3)
        self._yaw += self._yaw_bias * step
        self._last_true, self._last_stamp = pos.copy(), stamp
        sigma_p = self._noise + self._drift_per_m * self._travel
        sigma_yaw = 1e-3 + self._yaw_per_m * self._travel
        cov = np.diag([sigma_p**2] * 3 + [1e-6, 1e-6, sigma_yaw**2])
        c, s = math.cos(self._yaw), math.sin(self._yaw)
        drifted = np.array([c * pos[0] - s * pos[1], s * pos[0] + c * pos[1], pos[2]])
        jump = faults.odometry_offset(now) if faults else 0.0
        ideal = OdometrySample(
            position_m=drifted + self._drift + jump + self._rng.normal(0.0, self._noise, 3),
            orientation_wxyz=quat_mul(yaw_quat(self._yaw), quat),
            covariance=cov,
            confidence=1.0,
            stamp_s=stamp,
        )
        self._sample = ideal if self._real is None else self._t265(ideal, pos, stamp)
        return self._sample

    def _t265(self, ideal: OdometrySample, true_pos, stamp: float) -> OdometrySample | None:
        """The ideal pose with the T265's errors, reported as drivers/realsense_t265.py
        reports a pose: confidence and covariance from the tracker's level and the path the
        reported positions made; during a confidence drop no new pose (the last one stays,
        with its stamp, as the real driver's newest sample does)."""
        assert self._real is not None
        fresh, level, dpos, tilt = t265_step(
            self._real, self._real_params, true_pos, stamp, self._real_rng
        )
        if not fresh:
            return self._sample
        position = ideal.position_m + dpos
        if self._path_from is None:
            self._path_from = position
        step = float(np.linalg.norm(position - self._path_from))
        if step >= PATH_STEP_M:
            self._path_m += step
            self._path_from = position
        tilt_q = rotvec_quat(np.array([tilt[0], tilt[1], 0.0]))  # world-frame roll, pitch error
        return OdometrySample(
            position_m=position,
            orientation_wxyz=quat_mul(tilt_q, ideal.orientation_wxyz),
            covariance=t265_covariance(level, self._path_m),
            confidence=tracker_confidence(level),
            stamp_s=stamp,
        )


class SimDepthCamera(DepthCamera):
    def __init__(self, world: SimWorld, intrinsics, name: str = "depth_camera"):
        super().__init__(name)
        self.world = world
        self.intrinsics = intrinsics
        self._body_from_camera = world.body_from_camera()
        self._last_stamp = None

    def read(self) -> DepthFrame | None:
        sample = self.world.depth_frame()
        if sample is None or sample[1] == self._last_stamp:
            return None
        depth, stamp = sample
        self._last_stamp = stamp
        if self.world.faults:
            depth = self.world.faults.depth(self.world.time_s, depth)
            if depth is None:
                return None  # stalled: the frame never comes
        return DepthFrame(
            depth_m=depth,
            intrinsics=self.intrinsics,
            body_from_camera=self._body_from_camera.copy(),
            stamp_s=stamp,
        )


def sim_drivers(world: SimWorld, depth_intrinsics=None) -> DriverSet:
    """The DriverSet the runtime uses in simulation."""
    camera = SimDepthCamera(world, depth_intrinsics) if depth_intrinsics is not None else None
    return DriverSet(
        actuators=SimActuators(world),
        imu=SimImu(world),
        odometry=SimOdometry(world),
        depth_camera=camera,
    )
