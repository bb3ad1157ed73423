"""`sim.sensors: realistic`: the simulated IMU and odometry carry the robot's sources' errors,
each of the size its parameter states; `ideal` stays as it was, draw for draw."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from daisy_runtime.config import Scenario, load_scenario
from daisy_runtime.config.schema import Safety
from daisy_runtime.config.sim_motion import ImuRealism, OdometryRealism
from daisy_runtime.drivers.realsense_conventions import t265_covariance, tracker_confidence
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.runtime.safety import _odometry_bad
from daisy_runtime.sim.fake_drivers import SimImu, SimOdometry
from daisy_runtime.sim.imu_model import (
    HEBI_BASE_MODULES,
    accel_tilt_error,
    imu_error_params,
    imu_step,
    low_pass,
    new_imu_state,
    tilt_between,
    tilt_error_bound_rad,
)
from daisy_runtime.sim.launch import make_sim, make_world
from daisy_runtime.sim.odometry_model import HIGH, LOW, new_t265_state, t265_step

from .conftest import CONFIGS

LEVEL = np.array([1.0, 0.0, 0.0, 0.0])
GRAVITY = np.array([0.0, 0.0, 9.81])


def with_sim(scenario: Scenario, odometry: str | None = None, **sim) -> Scenario:
    out = scenario.model_copy(update={"sim": scenario.sim.model_copy(update=sim)})
    if odometry is not None:
        sensors = out.robot.sensors.model_copy(update={"odometry": odometry})
        out = out.model_copy(update={"robot": out.robot.model_copy(update={"sensors": sensors})})
    return out


def quiet_imu(**update) -> ImuRealism:
    zero = {"gyro_noise_density": 0.0, "accel_noise_density": 0.0, "gyro_bias_walk": 0.0}
    return ImuRealism().model_copy(update={**zero, **update})


def test_realistic_is_the_default_and_its_keys_have_defaults():
    scenario = load_scenario(CONFIGS / "flat.yaml")
    assert scenario.sim.sensors == "realistic"
    assert scenario.robot.sensors.depth_camera.use_imu is False  # the HEBI base modules
    odo = OdometryRealism.model_validate({"drop_s": [2, 4]})
    assert odo.drop_s == (2.0, 4.0)
    with pytest.raises(ValueError):
        OdometryRealism.model_validate({"drop_s": [5, 4]})


# --- ideal: exactly as before ---------------------------------------------------------------------


def test_ideal_samples_are_the_old_formula_draw_for_draw():
    """`ideal`: the exact sample plus the old white noise from the old stream; the world's
    generator is left where the old drivers left it, with either setting."""
    scenario = load_scenario(CONFIGS / "flat.yaml")
    states = []
    for sensors in ("ideal", "realistic"):
        world = make_world(with_sim(scenario, sensors=sensors), 5, depth_camera=False)
        twin = make_world(scenario, 5, depth_camera=False)
        imu, odo = SimImu(world), SimOdometry(world)
        states.append(world.rng.bit_generator.state)
        if sensors == "realistic":
            continue
        imu_rng = np.random.default_rng(twin.rng.integers(2**63))
        odo_rng = np.random.default_rng(twin.rng.integers(2**63))
        yaw_bias = odo_rng.normal(0.0, 1.0) * scenario.sim.odometry_yaw_drift_rad_per_m
        for t in (0.05, 0.1, 0.2):
            world.step_to(t)
            quat, gyro, acc, stamp = world.imu.latest(world.time_s)
            s = imu.read()
            assert np.array_equal(s.orientation_wxyz, quat)
            sg, sa = scenario.sim.imu_gyro_noise_rad_s, scenario.sim.imu_accel_noise_mps2
            assert np.array_equal(s.angular_velocity_rad_s, gyro + imu_rng.normal(0.0, sg, 3))
            assert np.array_equal(s.linear_acceleration_mps2, acc + imu_rng.normal(0.0, sa, 3))
            assert odo.read().confidence == 1.0
        assert odo._yaw_bias == yaw_bias
    assert states[0] == states[1]


# --- IMU ------------------------------------------------------------------------------------------


def test_low_pass_step_and_sine_response_give_the_stated_bandwidth():
    f = ImuRealism().gyro_bandwidth_hz
    # step: 1 - 1/e after one time constant 1 / (2 pi f), however the time is cut into steps
    for dt in (1e-4, 2.5e-3, 0.02):
        y, t = np.zeros(1), 0.0
        while t < 1.0 / (2 * math.pi * f) - 1e-12:
            step = min(dt, 1.0 / (2 * math.pi * f) - t)
            y, t = low_pass(y, np.ones(1), f, step), t + step
        assert y[0] == pytest.approx(1.0 - math.exp(-1.0), rel=1e-9)
    # a sine at the bandwidth comes out at 1/sqrt(2) (-3 dB), through the IMU model itself
    p = imu_error_params(quiet_imu(gyro_bias_rad_s=0.0))
    s, rng, dt = new_imu_state(p, np.random.default_rng(0)), np.random.default_rng(1), 2e-5
    out = []
    for k in range(int(0.2 / dt)):
        t = k * dt
        rate = np.array([math.sin(2 * math.pi * f * t), 0.0, 0.0])
        out.append(imu_step(s, p, LEVEL, rate, GRAVITY, t, rng)[1][0])
    tail = np.array(out[len(out) // 2 :])
    assert tail.max() == pytest.approx(1.0 / math.sqrt(2.0), rel=0.01)


def test_rate_noise_is_the_density_times_sqrt_bandwidth_averaged_over_the_units():
    cfg = ImuRealism()
    for units in (1, HEBI_BASE_MODULES):
        p = imu_error_params(cfg.model_copy(update={"gyro_bias_walk": 0.0}), units)
        s, rng = new_imu_state(p, np.random.default_rng(2)), np.random.default_rng(3)
        gyro, acc = [], []
        for k in range(4000):
            _, g, a = imu_step(s, p, LEVEL, np.zeros(3), GRAVITY, k * 0.005, rng)
            gyro.append(g - s.bias_rad_s)
            acc.append(a - GRAVITY)
        k = 1.0 / math.sqrt(units)
        expect_g = k * cfg.gyro_noise_density * math.sqrt(cfg.gyro_bandwidth_hz)
        expect_a = k * cfg.accel_noise_density * math.sqrt(cfg.accel_bandwidth_hz)
        assert np.std(gyro, axis=0) == pytest.approx([expect_g] * 3, rel=0.05)
        assert np.std(acc, axis=0) == pytest.approx([expect_a] * 3, rel=0.05)
        assert np.abs(np.mean(gyro, axis=0)).max() < 4 * expect_g / math.sqrt(4000)


def test_gyro_bias_is_constant_per_seed_and_of_the_stated_size():
    scenario = with_sim(load_scenario(CONFIGS / "flat.yaml"), sensors="realistic")
    biases = {}
    for seed in (1, 1, 2):
        world = make_world(scenario, seed, depth_camera=False)
        biases.setdefault(seed, []).append(SimImu(world)._real.bias_rad_s.copy())
    assert np.array_equal(biases[1][0], biases[1][1])
    assert not np.array_equal(biases[1][0], biases[2][0])
    # its spread over sensors: gyro_bias_rad_s a axis (one BMI055), / sqrt(6) for the HEBI base
    cfg = ImuRealism()
    for units in (1, HEBI_BASE_MODULES):
        p = imu_error_params(cfg, units)
        draws = [new_imu_state(p, np.random.default_rng(i)).bias_rad_s for i in range(3000)]
        expect = cfg.gyro_bias_rad_s / math.sqrt(units)
        assert np.std(draws, axis=0) == pytest.approx([expect] * 3, rel=0.06)
    # the bias is what the rates read on average, and it walks at the stated density
    p = imu_error_params(cfg.model_copy(update={"gyro_bias_walk": 1e-3}))
    walks = []
    for i in range(300):
        s, rng = new_imu_state(p, np.random.default_rng(i)), np.random.default_rng(10_000 + i)
        b0 = s.bias_rad_s.copy()
        for k in range(41):
            imu_step(s, p, LEVEL, np.zeros(3), GRAVITY, k * 0.25, rng)
        walks.append(s.bias_rad_s - b0)
    assert np.std(walks) == pytest.approx(1e-3 * math.sqrt(10.0), rel=0.1)


def test_standing_tilt_error_is_the_bias_through_the_filter_and_yaw_drifts_with_it():
    """A steady bias b tilts the estimate by tau b (the complementary filter's steady state);
    yaw integrates b_z, unobserved."""
    b = np.array([2e-3, -1e-3, 3e-3])
    p = imu_error_params(quiet_imu(gyro_bias_rad_s=0.0))
    s, rng = new_imu_state(p, np.random.default_rng(0)), np.random.default_rng(0)
    s.bias_rad_s = b.copy()
    for k in range(2001):
        q, _, _ = imu_step(s, p, LEVEL, np.zeros(3), GRAVITY, k * 0.01, rng)
    err = Rotation.from_quat(np.roll(q, -1)).as_rotvec()
    assert err[:2] == pytest.approx(p.tau_s * b[:2], rel=1e-3)
    assert err[2] == pytest.approx(b[2] * 20.0, rel=1e-3)


def _run_flat_realistic(duration_s: float, seed: int):
    scenario = with_sim(load_scenario(CONFIGS / "flat.yaml"), sensors="realistic")
    backend = make_sim(scenario, seed, depth_camera=False)
    world, imu = backend.world, backend.drivers.imu
    runtime = Runtime(
        scenario, backend.drivers, backend.observer, "open-loop", seed, progress=False
    )
    rows = []

    def advance(t_s):
        world.step_to(t_s)
        sample = imu.read()
        exact = world.imu.latest(world.time_s)
        if sample is None or exact is None:
            return
        quat, _, acc, stamp = exact
        r = Rotation.from_quat(np.roll(quat, -1)).as_matrix()
        acc_tilt = float(np.linalg.norm(accel_tilt_error(r, acc)))
        rows.append((stamp, tilt_between(sample.orientation_wxyz, quat), acc_tilt))

    summary = runtime.run_stepped(duration_s, advance)
    return summary, imu, np.array(rows)


def test_imu_tilt_error_standing_and_walking_is_within_its_bound_and_not_zero():
    summary, imu, rows = _run_flat_realistic(22.0, seed=4)
    assert not summary["fell"] and summary["distance_m"] > 0.1
    p = imu._real_params
    dt = float(np.median(np.diff(rows[:, 0])))
    for start, end in ((1.0, 8.0), (10.0, 22.0)):  # the stand-up, then walking
        stretch = rows[(rows[:, 0] >= start) & (rows[:, 0] < end)]
        # the bound: bias, noise, and the accelerometer's reading of the body's acceleration
        # low-passed by the filter (first order, tau)
        lp, acc_term = 0.0, 0.0
        for a_tilt in stretch[:, 2]:
            lp = low_pass(np.array([lp]), np.array([a_tilt]), 1 / (2 * math.pi * p.tau_s), dt)[0]
            acc_term = max(acc_term, lp)
        bound = tilt_error_bound_rad(p, dt, end) + acc_term
        error = stretch[:, 1]
        assert error.max() < bound, (start, math.degrees(error.max()), math.degrees(bound))
        assert error.mean() > 0.05 * tilt_error_bound_rad(p, dt, end)
        assert math.degrees(error.max()) < 2.0


# --- odometry -------------------------------------------------------------------------------------


def _walk(p: OdometryRealism, seconds: float, speed_mps: float, seed: int = 0, dt: float = 0.005):
    """t265_step along a straight line at `speed_mps`: rows (t, fresh, level, err x y z, roll
    and pitch error, jumps so far)."""
    rng = np.random.default_rng(seed)
    s = new_t265_state(p, rng)
    rows = []
    for k in range(int(seconds / dt)):
        t = k * dt
        fresh, level, err, tilt = t265_step(s, p, np.array([speed_mps * t, 0.0, 0.0]), t, rng)
        rows.append((t, fresh, level, *err, *tilt, s.jumps))
    return s, np.array(rows)


NO_EVENTS = {"jump_rate_per_s": 0.0, "drop_rate_per_s": 0.0}


def test_odometry_drift_is_its_fraction_of_the_distance():
    p = OdometryRealism().model_copy(update=NO_EVENTS)
    _, rows = _walk(p, 100.0, 0.2)
    distance = 0.2 * rows[-1, 0]
    assert np.linalg.norm(rows[-1, 3:6]) / distance == pytest.approx(p.drift_per_m, rel=1e-6)
    assert rows[-1, 3] < 0  # the path comes out short (#3970)
    assert rows[:, 1].all() and (rows[:, 2] == HIGH).all()


def test_relocalisation_jumps_are_of_the_stated_size_at_the_stated_rate_at_high_confidence():
    p = OdometryRealism().model_copy(update={"jump_rate_per_s": 0.1, "drop_rate_per_s": 0.0})
    s, rows = _walk(p, 2000.0, 0.0, dt=0.05)
    expect = 0.1 * 2000.0
    assert abs(s.jumps - expect) < 3 * math.sqrt(expect)
    steps = np.diff(rows[:, 3:6], axis=0)
    sizes = np.linalg.norm(steps, axis=1)
    count = np.diff(rows[:, 8])
    assert (sizes[count == 0] == 0.0).all()
    jumps = count == 1  # (two in one sample add up to anything between 0 and 2 jump_m)
    assert jumps.sum() >= 0.95 * s.jumps
    assert sizes[jumps] == pytest.approx(p.jump_m, rel=1e-9)
    assert np.abs(steps[jumps, 2]).max() == 0.0  # translation only, horizontal
    assert (rows[1:][jumps, 2] == HIGH).all()


def test_confidence_drops_last_the_stated_time_after_a_low_pose():
    p = OdometryRealism().model_copy(update={"jump_rate_per_s": 0.0, "drop_rate_per_s": 0.05})
    s, rows = _walk(p, 3000.0, 0.1, dt=0.05)
    fresh = rows[:, 1].astype(bool)
    t = rows[fresh, 0]
    gaps = np.diff(t)
    long = gaps > 0.5
    lo, hi = p.drop_s
    assert long.sum() == s.drops
    assert gaps[long].min() >= lo - 0.05 and gaps[long].max() <= hi + 0.05
    assert gaps[long].mean() == pytest.approx((lo + hi) / 2, abs=0.3)
    # the pose before each gap reads Low, the one after it High again
    levels = rows[fresh, 2]
    assert (levels[:-1][long] == LOW).all() and (levels[1:][long] == HIGH).all()
    # at about the stated rate (drops start drop_rate_per_s after the last ended, on average)
    expect = 3000.0 / (1 / p.drop_rate_per_s + (lo + hi) / 2)
    assert abs(s.drops - expect) < 3 * math.sqrt(expect)


def test_odometry_roll_and_pitch_error_has_the_stated_size():
    p = OdometryRealism().model_copy(update=NO_EVENTS)
    tilts = np.concatenate([_walk(p, 50.0, 0.0, seed=i, dt=0.5)[1][:, 6:8] for i in range(200)])
    assert np.std(tilts, axis=0) == pytest.approx([p.tilt_error_rad] * 2, rel=0.05)


def test_sim_odometry_reports_a_drop_as_the_t265_driver_does_and_the_watchdog_trips():
    """During a drop the driver's newest sample stays the Low pose, stamp and all; the
    runtime's watchdog then finds it older than odometry_timeout_s."""
    odo_model = OdometryRealism(jump_rate_per_s=0.0, drop_rate_per_s=1.0, drop_s=(3.0, 3.0))
    scenario = with_sim(
        load_scenario(CONFIGS / "flat.yaml"),
        odometry="t265",
        sensors="realistic",
        odometry_model=odo_model,
    )
    backend = make_sim(scenario, 2, depth_camera=False)
    world, odo = backend.world, backend.drivers.odometry
    safety = Safety()
    samples = []
    for k in range(1, 301):
        world.step_to(k * 0.02)
        sample = odo.read()
        samples.append((world.time_s, sample))
    stamps = np.array([s.stamp_s for _, s in samples])
    held = np.diff(stamps) == 0.0
    assert held.any()
    first = int(np.argmax(held))
    low = samples[first][1]
    assert low.confidence == tracker_confidence(LOW) == pytest.approx(1 / 3)
    assert np.array_equal(low.covariance, t265_covariance(LOW, odo._path_m))
    resumed = next(i for i in range(first + 1, len(samples)) if not held[i - 1])
    assert samples[resumed][1].stamp_s - low.stamp_s == pytest.approx(3.0, abs=0.03)
    assert samples[resumed][1].confidence == 1.0
    # the watchdog: fine right after the Low pose (1/3 is above 0.3), lost once it is stale
    t0, _ = samples[first]
    assert not _odometry_bad(t0, low, safety, 0.0)[0]
    bad, why = _odometry_bad(low.stamp_s + 1.0, low, safety, 0.0)
    assert bad and "old" in why


def test_realistic_odometry_is_the_ideal_pose_plus_its_errors():
    """Same seed: realistic = ideal + the model's errors (the ideal draws are shared)."""
    base = with_sim(load_scenario(CONFIGS / "flat.yaml"), odometry="t265")
    quiet = OdometryRealism(tilt_error_rad=0.0, **NO_EVENTS)
    pair = [
        make_sim(with_sim(base, sensors=kind, odometry_model=quiet), 6, depth_camera=False)
        for kind in ("ideal", "realistic")
    ]
    for k in range(1, 60):
        for b in pair:
            b.world.step_to(k * 0.02)
        ideal, real = (b.drivers.odometry.read() for b in pair)
        assert np.array_equal(ideal.orientation_wxyz, real.orientation_wxyz)
        err = pair[1].drivers.odometry._real.drift_m
        assert np.allclose(real.position_m, ideal.position_m + err, atol=1e-12)
