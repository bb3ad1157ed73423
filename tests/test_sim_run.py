"""Daisy walking in simulation through the runtime, and fakes that behave like the hardware."""

from __future__ import annotations

import json
import logging
import math

import numpy as np
import pytest

from daisy_runtime.apps.cli import main
from daisy_runtime.config import load_scenario
from daisy_runtime.drivers.interface import ActuatorCommand, LifecycleState
from daisy_runtime.perception.depth import camera_points
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.sim.launch import make_sim, run_realtime

from .conftest import CONFIGS

VOLATILE = {"wall_time_s", "real_time_factor", "loops"}


def run_flat(duration_s: float, seed: int = 0, scenario=None):
    scenario = scenario or load_scenario(CONFIGS / "flat.yaml")
    backend = make_sim(scenario, seed)
    runtime = Runtime(
        scenario, backend.drivers, backend.observer, "open-loop", seed, progress=False
    )
    return runtime.run_stepped(duration_s, backend.world.step_to), backend, runtime


@pytest.fixture(scope="module")
def flat60():
    return run_flat(60.0)


def test_flat_60s_walks_straight_at_the_predicted_speed(flat60):
    summary, _, runtime = flat60
    cfg = runtime.scenario
    assert not summary["fell"]
    # Tripod, duty factor 1/2: each half period one tripod strokes s on the ground, so the body
    # moves 2 s per period 2 pi / omega_0.
    walked_s = 60.0 - cfg.startup.stand_up_s
    predicted = 2 * cfg.cpg.stride_m * cfg.cpg.omega0_rad_s / (2 * math.pi) * walked_s
    assert summary["distance_m"] == pytest.approx(predicted, rel=0.25)
    assert abs(summary["heading_drift_deg"]) < 5.0
    assert summary["nan_commands"] == 0 and summary["limit_violations"] == 0
    assert summary["failed_footholds"] == 0  # nothing dangerous on flat ground
    # every foot lands once per period
    periods = walked_s * cfg.cpg.omega0_rad_s / (2 * math.pi)
    assert summary["touchdowns"] == pytest.approx(6 * periods, abs=8)


def test_touchdowns_past_those_kept_are_counted_and_the_first_drop_logged(monkeypatch, caplog):
    from daisy_runtime.sim import touchdowns

    monkeypatch.setattr(touchdowns, "KEPT", 5)
    with caplog.at_level(logging.WARNING, logger="daisy_runtime.sim.touchdowns"):
        summary, backend, _ = run_flat(30.0)
    world = backend.world
    assert len(world.touchdowns) == 5 and world.touchdowns.count == 5 + world.touchdowns.dropped
    assert world.touchdowns.dropped > 0
    times = [td.time_s for td in world.touchdowns]  # the newest, in order
    assert times == sorted(times) and times[-1] <= world.time_s
    assert summary["touchdowns"] > 5  # from the counts, not from what is kept
    dropped = [r for r in caplog.records if "the oldest are dropped" in r.getMessage()]
    assert len(dropped) == 1


def test_summary_has_every_documented_key(flat60):
    summary, _, _ = flat60
    keys = {
        "scenario",
        "controller",
        "seed",
        "sim_time_s",
        "wall_time_s",
        "real_time_factor",
        "distance_m",
        "heading_drift_deg",
        "fell",
        "success",
        "time_to_goal_s",
        "stage_times_s",
        "touchdowns",
        "failed_footholds",
        "body_acc_mean_mps2",
        "body_acc_std_mps2",
        "body_acc_peak_mps2",
        "body_acc_true_mean_mps2",
        "body_acc_true_std_mps2",
        "body_acc_true_peak_mps2",
        "nan_commands",
        "limit_violations",
        "loops",
    }
    assert keys <= summary.keys()
    for loop in ("cpg", "supervisor", "progress"):
        assert {"rate_hz", "ticks", "overruns", "lateness_p99_ms", "exec_p99_ms"} <= summary[
            "loops"
        ][loop].keys()
    assert summary["loops"]["cpg"]["ticks"] == pytest.approx(50 * summary["sim_time_s"], abs=2)
    assert summary["loops"]["supervisor"]["ticks"] == pytest.approx(
        10 * summary["sim_time_s"], abs=2
    )
    json.dumps(summary)


def test_the_true_acceleration_is_the_imu_figure_without_the_sensor_noise(flat60):
    """The ground-truth figure (the exact IMU site sample, gravity removed exactly) is what the
    IMU-based one is with the ideal accelerometer's noise off; with noise, the IMU's mean is above it
    (noise adds to a magnitude) and its peak near it."""
    summary, _, _ = flat60
    scenario = load_scenario(CONFIGS / "flat.yaml")
    sim = scenario.sim.model_copy(
        update={"imu_accel_noise_mps2": 0.0, "imu_gyro_noise_rad_s": 0.0, "sensors": "ideal"}
    )
    quiet, *_ = run_flat(20.0, scenario=scenario.model_copy(update={"sim": sim}))
    for stat in ("mean", "std", "peak"):
        true, imu = quiet[f"body_acc_true_{stat}_mps2"], quiet[f"body_acc_{stat}_mps2"]
        assert true == pytest.approx(imu, rel=1e-9), stat
    assert summary["body_acc_mean_mps2"] > summary["body_acc_true_mean_mps2"] > 0.0
    assert summary["body_acc_true_peak_mps2"] == pytest.approx(
        summary["body_acc_peak_mps2"], rel=0.2
    )


def test_stepped_runs_are_deterministic():
    a, *_ = run_flat(8.0, seed=5)
    b, *_ = run_flat(8.0, seed=5)
    c, *_ = run_flat(8.0, seed=6)
    strip = lambda s: {k: v for k, v in s.items() if k not in VOLATILE}  # noqa: E731
    assert strip(a) == strip(b)
    assert strip(a) != strip(c)  # the seed drives sensor noise


def test_run_sits_down_and_releases_the_drivers(flat60):
    _, backend, runtime = flat60
    assert runtime.gait.phase.value == "done"
    assert all(d.state is LifecycleState.FINALIZED for d in backend.drivers.all())
    z = backend.world.body_pose()[0][2]
    assert z < 0.2, "sat down: the body was lowered before the drivers let go"


def test_actuators_accept_commands_only_when_active():
    scenario = load_scenario(CONFIGS / "flat.yaml")
    backend = make_sim(scenario, 0)
    act = backend.drivers.actuators
    cmd = ActuatorCommand(np.zeros(18), np.zeros(18), np.zeros(18))
    assert not act.write(cmd)
    assert act.faults()[-1].code == "not_active"
    assert act.configure() and act.activate()
    assert act.write(cmd)
    assert not act.activate()  # already active: a refused transition, reported
    assert act.faults()[-1].code == "bad_transition"


def test_command_latency_lifetime_and_feedback_rate():
    scenario = load_scenario(CONFIGS / "flat.yaml")
    # exact latencies and rigid servos: the torque at an instant is the servo law's alone
    sim = scenario.sim.model_copy(update={"physics": "ideal"})
    scenario = scenario.model_copy(update={"sim": sim})
    backend = make_sim(scenario, 0, depth_camera=False)
    world, act = backend.world, backend.drivers.actuators
    act.configure(), act.activate()
    world.step_to(0.1)
    q = world.data.qpos[7:].copy()
    target = q.copy()
    target[1] += 0.3  # leg 1 shoulder
    act.write(ActuatorCommand(target, np.full(18, np.nan), np.full(18, np.nan)))
    sent = world.time_s
    latency = scenario.sim.command_latency_s
    nan = np.full(18, np.nan)

    def untargeted():  # no live target: PWM 0, only the motors' back-EMF brakes
        return world.servo.torque(world.data.qpos[7:], world.data.qvel[6:], nan, nan, nan)

    world.step_to(sent + latency - 0.0015)
    assert np.array_equal(world.servo_torque(world.time_s), untargeted()), "not arrived yet"
    period = 1.0 / scenario.robot.hebi.feedback_rate_hz
    world.step_to(sent + period + latency + 2 * world.model.opt.timestep)  # the stream's first
    assert world.servo_torque(world.time_s)[1] > 0, "arrived: the shoulder drives to its target"
    last = sent + 1.0 / scenario.rates.base_rate_hz  # the stream's last command for this tick
    world.step_to(last + latency + scenario.robot.hebi.command_lifetime_s + 0.01)
    assert np.array_equal(world.servo_torque(world.time_s), untargeted()), "lifetime expired"
    stamps = set()
    for _ in range(40):
        world.step_to(world.time_s + world.model.opt.timestep)
        stamps.add(act.read().stamp_s)
    rate = (len(stamps) - 1) / (max(stamps) - min(stamps))
    assert rate == pytest.approx(scenario.robot.hebi.feedback_rate_hz, rel=0.25)
    assert world.time_s - act.read().stamp_s >= scenario.sim.feedback_latency_s - 1e-9


def test_imu_at_rest_reads_gravity_and_odometry_drifts_with_distance(flat60):
    scenario = load_scenario(CONFIGS / "flat.yaml")
    _, walked, runtime = flat60  # sat down: the body rests on the ground
    walked.world.step_to(walked.world.time_s + 0.5)
    imu = walked.drivers.imu.read()
    assert np.linalg.norm(imu.linear_acceleration_mps2) == pytest.approx(9.81, abs=0.3)
    from daisy_runtime.runtime.summary import body_acceleration

    assert body_acceleration(imu) < 0.3  # gravity removed through the orientation
    odo = runtime.odometry  # the robot file's leg odometry: the runtime's estimate
    true_pos, _ = walked.world.body_pose()
    err = np.linalg.norm(odo.position_m[:2] - true_pos[:2])
    assert 0 < err < 0.1 * np.linalg.norm(true_pos[:2]) + 0.02
    assert odo.covariance[0, 0] > scenario.sim.odometry_noise_m**2  # grew with distance


def test_sensor_noise_is_per_sample_not_per_read():
    """A real IMU or tracker measures once per sample: reading twice returns that sample, and
    reading more often (a watchdog also looking) changes nothing the controller sees."""

    def imu_and_odometry(extra_reads: int):
        scenario = load_scenario(CONFIGS / "flat.yaml")
        robot = scenario.robot.model_copy(
            update={"sensors": scenario.robot.sensors.model_copy(update={"odometry": "t265"})}
        )  # the simulated tracker
        scenario = scenario.model_copy(update={"robot": robot})
        backend = make_sim(scenario, 3, depth_camera=False)
        d = backend.drivers
        for drv in (d.imu, d.odometry):
            drv.configure(), drv.activate()
        seen = []
        for k in range(1, 51):
            backend.world.step_to(k * 0.02)
            for _ in range(extra_reads):
                d.imu.read(), d.odometry.read()
            imu, odo = d.imu.read(), d.odometry.read()
            if imu is not None and odo is not None:
                seen.append(np.concatenate([imu.angular_velocity_rad_s, odo.position_m]))
        return np.array(seen)

    once, thrice = imu_and_odometry(0), imu_and_odometry(2)
    assert len(once) > 40
    np.testing.assert_array_equal(once, thrice)
    assert np.std(once[:, 0]) > 0  # the noise is there


def test_depth_frames_see_the_ground_at_the_camera_rate():
    scenario = load_scenario(CONFIGS / "flat.yaml")
    backend = make_sim(scenario, 0)
    cam = backend.drivers.depth_camera
    cam.configure(), cam.activate()
    frames = []
    for k in range(1, 101):  # 2 s at 50 Hz
        backend.world.step_to(k * 0.02)
        frame = cam.read()
        if frame is not None:
            frames.append(frame)
    assert len(frames) == pytest.approx(2.0 * scenario.sim.depth_rate_hz, abs=1)
    frame = frames[-1]
    pts = camera_points(frame)
    # Pitched down 0.2 rad with a 58 deg vertical fov, the upper part of the image looks past
    # 3 m (no return); the lower part sees the ground (and, at its corners, the front legs
    # closer than the 0.3 m minimum range).
    valid_rows = (frame.depth_m > 0).mean(axis=1)
    assert valid_rows[:5].max() == 0.0 and valid_rows[-20:].mean() > 0.5
    pos, quat = backend.world.body_pose()
    from daisy_runtime.core.rotations import quat_to_matrix

    body = pts @ frame.body_from_camera[:3, :3].T + frame.body_from_camera[:3, 3]
    world = body @ quat_to_matrix(quat).T + pos
    # ground at z = 0 (feet excepted: a few rays may hit the front legs)
    assert np.median(np.abs(world[:, 2])) < 0.01
    assert np.all(pts[:, 2] >= scenario.robot.sensors.depth_camera.range_min_m)


@pytest.mark.wallclock
def test_realtime_clock_runs_the_same_tasks():
    scenario = load_scenario(CONFIGS / "flat.yaml")
    # a 0.5 s stand-up on rigid servos: series springs lift the chassis only after about 1 s
    scenario = scenario.model_copy(
        update={
            "startup": scenario.startup.model_copy(update={"stand_up_s": 0.5, "sit_down_s": 0.5}),
            "sim": scenario.sim.model_copy(update={"physics": "ideal"}),
        }
    )
    backend = make_sim(scenario, 0, depth_camera=False)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    summary = run_realtime(runtime, backend, duration_s=1.5)
    assert not summary["fell"]
    cpg = summary["loops"]["cpg"]
    # real time: about 50 ticks per simulated second, and the physics kept up with the wall
    assert cpg["ticks"] == pytest.approx(50 * summary["wall_time_s"], rel=0.2)
    assert summary["sim_time_s"] == pytest.approx(summary["wall_time_s"], rel=0.2)
    assert runtime.gait.phase.value == "done"


def test_cli_sim_writes_the_summary(tmp_path, capsys):
    path = tmp_path / "s.json"
    assert (
        main(["--sim", "--headless", "--duration", "5", "--seed", "2", "--summary", str(path)]) == 0
    )
    summary = json.loads(path.read_text())
    assert summary["scenario"] == "flat" and summary["seed"] == 2 and not summary["fell"]
    assert "flat:" in capsys.readouterr().out


def test_cli_runs_the_adaptive_controller(tmp_path):
    path = tmp_path / "a.json"
    argv = ["--sim", "--config", str(CONFIGS / "obstacles.yaml"), "--controller", "adaptive"]
    assert main([*argv, "--duration", "6", "--seed", "1", "--summary", str(path)]) == 0
    summary = json.loads(path.read_text())
    assert summary["controller"] == "adaptive" and {"foothold", "map"} <= summary["loops"].keys()
    assert summary["loops"]["map"]["ticks"] == pytest.approx(2 * summary["sim_time_s"], abs=2)


def test_body_acceleration_rotates_the_specific_force_to_the_world():
    from scipy.spatial.transform import Rotation

    from daisy_runtime.drivers.interface import ImuSample
    from daisy_runtime.runtime.summary import GRAVITY, body_acceleration

    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        f = rng.normal(0.0, 5.0, 3)
        imu = ImuSample(q, np.zeros(3), f, 0.0)
        expect = np.linalg.norm(Rotation.from_quat(q[[1, 2, 3, 0]]).apply(f) + GRAVITY)
        assert body_acceleration(imu) == pytest.approx(expect, rel=1e-12, abs=1e-12)


def test_start_jitter_places_the_robot_from_the_seed_within_its_bounds():
    """The scenario's start jitter moves the body as an operator's placement would: bounded,
    the same for a seed, different across seeds, on the ground as the unmoved robot is."""
    base = load_scenario(CONFIGS / "flat.yaml")
    assert base.sim.start_jitter_m == 0.0
    jittered = base.model_copy(
        update={
            "sim": base.sim.model_copy(update={"start_jitter_m": 0.05, "start_jitter_yaw_deg": 3.0})
        }
    )
    still = make_sim(base, 1, depth_camera=False).world
    pos0, quat0 = still.body_pose()
    assert still.start_offset == (0.0, 0.0, 0.0)
    still.step_to(1.0)
    settled_z = still.body_pose()[0][2]
    poses = {}
    for seed in (1, 1, 2, 3):
        world = make_sim(jittered, seed, depth_camera=False).world
        dx, dy, yaw = world.start_offset
        assert abs(dx) <= 0.05 and abs(dy) <= 0.05 and abs(yaw) <= math.radians(3.0)
        pos, quat = world.body_pose()
        np.testing.assert_allclose(pos[:2], pos0[:2] + (dx, dy), atol=1e-9)
        assert math.atan2(2 * quat[0] * quat[3], 1 - 2 * quat[3] ** 2) == pytest.approx(yaw)
        world.step_to(1.0)  # uncommanded, it settles on the ground as the unmoved one does
        assert world.body_pose()[0][2] == pytest.approx(settled_z, abs=1e-3)
        poses.setdefault(seed, []).append(world.start_offset)
    assert poses[1][0] == poses[1][1]
    assert len({poses[s][0] for s in (1, 2, 3)}) == 3


def test_module_imus_are_mujocos_bodies_turned_into_the_housings():
    """Each module's gyro is its housing body's angular velocity (mj_objectVelocity) in the
    housing's frame, its orientation the body's turned by the mount (base modules)."""
    import mujoco

    scenario = load_scenario(CONFIGS / "flat.yaml")
    w = make_sim(scenario, 0, depth_camera=False).world
    w.step_to(5.0)  # the stand-up: the legs move
    quat, gyro, acc = w.module_imu()
    vel = np.empty(6)
    for i, (body, turn) in enumerate(w._module_body):
        q = np.empty(4)
        mujoco.mju_mulQuat(q, w.data.xquat[body], turn)
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, q)
        mujoco.mj_objectVelocity(w.model, w.data, mujoco.mjtObj.mjOBJ_BODY, body, vel, 0)
        np.testing.assert_allclose(quat[i], q, atol=1e-12)
        np.testing.assert_allclose(gyro[i], rot.reshape(3, 3).T @ vel[:3], atol=1e-12)
        np.testing.assert_allclose(acc[i], rot.reshape(3, 3).T @ -w.model.opt.gravity, atol=1e-9)
    assert np.abs(gyro).max() > 1e-3, "something was turning"
