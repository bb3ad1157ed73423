"""The body IMU's errors with `sim.sensors: realistic`: arrays in and arrays out, compiled.

What the controller reads on the robot is an estimate: the rates and the specific force through
the sensor's own low-pass filter with its noise and the gyro's bias, and an orientation from an
attitude filter fed with those (the runtime's ComplementaryFilter for the D435i's BMI055; the
HEBI modules' onboard filter, not published, modelled the same way). `imu_step` makes that
estimate from the simulator's exact sample.

The orientation: the simulator's exact orientation turned by the complementary filter's error,
a small rotation `err` (world frame, rad) that evolves as the filter's linearised error does:

- roll and pitch (err x, y): d err/dt = (R b)_xy + gyro noise - (err - ref) / tau, where b is
  the gyro's bias, R the body's orientation and ref the tilt error of the accelerometer's own
  reading (its noise and the body's acceleration, which tip the gravity it sees); the pull
  only acts while |specific force| is within the filter's gravity tolerance of g, as in
  drivers/realsense.ComplementaryFilter;
- yaw (err z): the integrated (R b)_z and gyro noise, unobserved (nothing pulls it back).

Why the error and not the filter itself on the noisy rates: the fake sees the simulator's
samples only when the runtime reads them (50 Hz, not the gyro's 400 Hz), and integrating the
rates at the read rate would add an integration error the robot's filter does not have. The
error dynamics are integrated exactly over any step (constant inputs over it), so the
estimate's statistics do not depend on how often the runtime reads.

A steady bias gives a steady tilt error of tau |b_xy| (`tilt_error_bound_rad` adds the noise
terms); walking adds the accelerometer's tilt reading error, low-passed by tau.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from daisy_runtime.config.sim_motion import ImuRealism
from daisy_runtime.core.constants import GRAVITY_MPS2
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.rotations import quat_matrix, quat_mul, quat_to_matrix

HEBI_BASE_MODULES = 6  # the body IMU averages the six base modules (drivers/hebi_imu.py)


@dataclass(frozen=True)
class ImuErrorParams:
    """The error model's figures for one body IMU (independent units averaged: /sqrt(n))."""

    gyro_sigma_rad_s: float  # per-sample white noise: density * sqrt(bandwidth)
    accel_sigma_mps2: float
    gyro_density: float  # rad/s/sqrt(Hz), drives the attitude's random walk
    gyro_bandwidth_hz: float
    accel_bandwidth_hz: float
    bias_sigma_rad_s: float  # the constant bias's standard deviation, per axis
    bias_walk: float  # rad/s^2/sqrt(Hz)
    tau_s: float
    gravity_tolerance: float

    @cached_property
    def kernel_args(self) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """`_estimate`'s p_rates and p_filter, made once (the same tuples every sample)."""
        rates = (self.bias_walk, self.gyro_bandwidth_hz, self.accel_bandwidth_hz)
        return (
            (*rates, self.gyro_sigma_rad_s),
            (self.accel_sigma_mps2, self.gravity_tolerance, self.tau_s, self.gyro_density),
        )


def imu_error_params(cfg: ImuRealism, units: int = 1) -> ImuErrorParams:
    """The figures of `cfg` for a body IMU averaging `units` independent sensors."""
    k = 1.0 / math.sqrt(units)
    return ImuErrorParams(
        gyro_sigma_rad_s=k * cfg.gyro_noise_density * math.sqrt(cfg.gyro_bandwidth_hz),
        accel_sigma_mps2=k * cfg.accel_noise_density * math.sqrt(cfg.accel_bandwidth_hz),
        gyro_density=k * cfg.gyro_noise_density,
        gyro_bandwidth_hz=cfg.gyro_bandwidth_hz,
        accel_bandwidth_hz=cfg.accel_bandwidth_hz,
        bias_sigma_rad_s=k * cfg.gyro_bias_rad_s,
        bias_walk=k * cfg.gyro_bias_walk,
        tau_s=cfg.filter_tau_s,
        gravity_tolerance=cfg.gravity_tolerance,
    )


@dataclass
class ImuErrorState:
    bias_rad_s: np.ndarray  # (3,) body frame
    err_rad: np.ndarray = field(default_factory=lambda: np.zeros(3))  # world-frame rotation
    gyro_lp: np.ndarray | None = None  # the sensor's low-passed rate (bias included)
    accel_lp: np.ndarray | None = None
    stamp_s: float | None = None
    started: bool = False  # the filter has seen gravity once


def new_imu_state(p: ImuErrorParams, rng: np.random.Generator) -> ImuErrorState:
    """A sensor as switched on: its constant bias drawn (per seed through `rng`)."""
    return ImuErrorState(bias_rad_s=rng.normal(0.0, p.bias_sigma_rad_s, 3))


@kernel()
def low_pass(y: np.ndarray, x: np.ndarray, bandwidth_hz: float, dt_s: float) -> np.ndarray:
    """One step of a first-order low-pass at `bandwidth_hz` (-3 dB), exact for an input held
    at `x` over `dt_s`: a unit step reaches 1 - exp(-2 pi f t)."""
    return y + (1.0 - math.exp(-2.0 * math.pi * bandwidth_hz * dt_s)) * (x - y)


@kernel()
def accel_tilt_error(r_true: np.ndarray, accel_mps2: np.ndarray) -> np.ndarray:
    """(3,) world-frame rotation (z = 0) that would take the up the accelerometer reads onto
    the true up: the tilt error of an accelerometer-only level."""
    a = accel_mps2
    norm = max(math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]), 1e-9)
    up = np.zeros(2)
    for i in range(2):
        up[i] = (r_true[i, 0] * a[0] + r_true[i, 1] * a[1] + r_true[i, 2] * a[2]) / norm
    return np.array([up[1], -up[0], 0.0])


@kernel()
def rotvec_quat(rotvec: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation vector (rad)."""
    angle = math.sqrt(rotvec[0] * rotvec[0] + rotvec[1] * rotvec[1] + rotvec[2] * rotvec[2])
    out = np.zeros(4)
    out[0] = 1.0
    if angle > 0.0:
        out[0] = math.cos(angle / 2)
        out[1:] = (math.sin(angle / 2) / angle) * rotvec
    return out


def imu_step(
    s: ImuErrorState,
    p: ImuErrorParams,
    quat_wxyz: np.ndarray,
    gyro_rad_s: np.ndarray,
    accel_mps2: np.ndarray,
    stamp_s: float,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The estimate (orientation w, x, y, z; rate rad/s; specific force m/s^2, body frame) from
    the exact sample at `stamp_s`; advances `s` by the time since its last sample."""
    dt = 0.0 if s.stamp_s is None else max(stamp_s - s.stamp_s, 0.0)
    s.stamp_s = stamp_s
    n = rng.standard_normal(12)  # bias walk, rate noise, force noise, attitude noise
    first = s.gyro_lp is None or s.accel_lp is None
    quat, gyro, acc, s.bias_rad_s, s.gyro_lp, s.accel_lp, s.err_rad, s.started = _estimate(
        np.ascontiguousarray(quat_wxyz, float),
        np.ascontiguousarray(gyro_rad_s, float),
        np.ascontiguousarray(accel_mps2, float),
        dt,
        n,
        s.bias_rad_s,
        gyro_rad_s if first else s.gyro_lp,  # the filters start at the first sample
        accel_mps2 if first else s.accel_lp,
        first,
        s.started,
        s.err_rad,
        *p.kernel_args,
    )
    return quat, gyro, acc


@kernel()
def _estimate(
    quat_wxyz,
    gyro_rad_s,
    accel_mps2,
    dt,
    n,
    bias,
    gyro_lp,
    accel_lp,
    first,
    started,
    err_rad,
    p_rates,
    p_filter,
):
    """`imu_step` on arrays (compiled: the 50 Hz task's IMU read): returns the estimate and the
    state after it (bias, the two low-passes, err, started). p_rates: bias walk, the gyro's and
    the accelerometer's bandwidths, the rate's sigma; p_filter: the force's sigma, the gravity
    tolerance, tau, the gyro's noise density."""
    bias_walk, gyro_bw, accel_bw, gyro_sigma = p_rates
    accel_sigma, gravity_tolerance, tau_s, gyro_density = p_filter
    q = quat_wxyz / math.sqrt(np.sum(quat_wxyz * quat_wxyz))
    r_true = quat_matrix(q[0], q[1], q[2], q[3])
    bias = bias + (bias_walk * math.sqrt(dt)) * n[0:3]
    rate_in = gyro_rad_s + bias
    if first:
        gyro_lp, accel_lp = rate_in.copy(), accel_mps2.copy()
    else:
        gyro_lp = low_pass(gyro_lp, rate_in, gyro_bw, dt)
        accel_lp = low_pass(accel_lp, accel_mps2, accel_bw, dt)
    gyro = gyro_lp + gyro_sigma * n[3:6]
    acc = accel_lp + accel_sigma * n[6:9]
    ref = accel_tilt_error(r_true, acc)
    g = math.sqrt(np.sum(acc * acc))
    level = abs(g - GRAVITY_MPS2) < gravity_tolerance * GRAVITY_MPS2
    err = err_rad.copy()
    if not started:  # roll and pitch from the first reading of gravity, as the filter starts
        if level:  # (the simulator's first samples, before a step, read no specific force)
            err, started = ref, True
    elif dt > 0.0:
        b = np.array(
            [
                r_true[i, 0] * bias[0] + r_true[i, 1] * bias[1] + r_true[i, 2] * bias[2]
                for i in range(3)
            ]
        )
        walk = gyro_density * math.sqrt(dt)
        if level:
            a = math.exp(-dt / tau_s)
            noise = gyro_density * math.sqrt(tau_s / 2.0 * (1.0 - a * a))
            err[:2] = a * err[:2] + (1.0 - a) * (tau_s * b[:2] + ref[:2]) + noise * n[9:11]
        else:  # accelerating: the gyro alone
            err[:2] += b[:2] * dt + walk * n[9:11]
        err[2] += b[2] * dt + walk * n[11]
    quat = quat_mul(rotvec_quat(err), quat_wxyz)
    quat /= math.sqrt(np.sum(quat * quat))
    return quat, gyro, acc, bias, gyro_lp, accel_lp, err, started


def tilt_error_bound_rad(p: ImuErrorParams, dt_s: float, duration_s: float) -> float:
    """A 3-sigma bound on the standing tilt error (rad) after `duration_s` at samples `dt_s`
    apart: the constant bias through the filter (tau |b_xy|, b per axis N(0, sigma)), its
    random walk since, the gyro noise the filter keeps (density^2 tau / 2) and the
    accelerometer noise it averages (sigma^2 dt / (2 tau)). Walking adds the accelerometer's
    reading of the body's acceleration (`accel_tilt_error` of the exact sample), low-passed."""
    n_sigma, axes = 3.0, math.sqrt(2.0)
    bias = p.tau_s * math.hypot(p.bias_sigma_rad_s, p.bias_walk * math.sqrt(duration_s))
    gyro = p.gyro_density * math.sqrt(p.tau_s / 2.0)
    acc = p.accel_sigma_mps2 / GRAVITY_MPS2 * math.sqrt(dt_s / (2.0 * p.tau_s))
    return n_sigma * axes * (bias + gyro + acc)


def tilt_between(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """The angle (rad) between the up axes of two orientations (w, x, y, z)."""
    ups = [quat_to_matrix(q / math.sqrt(float(q @ q)))[:, 2] for q in (q_a, q_b)]
    return math.acos(min(max(float(np.dot(ups[0], ups[1])), -1.0), 1.0))
