"""`daisy-run --config FILE` on a machine with no robot, the robot's driver wiring, and the
stop controls (Ctrl-C, SIGTERM) shared by the robot and the simulator."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from daisy_runtime.apps.cli_teleop import stop_controls
from daisy_runtime.drivers.hebi_actuators import HebiActuators
from daisy_runtime.drivers.hebi_imu import HebiBaseImu
from daisy_runtime.drivers.realsense import D435iDepthCamera, D435iImu, T265Odometry
from daisy_runtime.drivers.robot import make_robot
from daisy_runtime.runtime.gait_task import Phase
from daisy_runtime.runtime.runtime import Runtime

from .conftest import CONFIGS, REPO


@pytest.mark.wallclock
def test_no_robot_exits_non_zero_within_15_s_naming_the_family_and_missing_modules():
    t0 = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "daisy_runtime.apps.cli", "--config", str(CONFIGS / "stairs.yaml")],
        capture_output=True,
        text=True,
        timeout=30,
        cwd=REPO,
    )
    elapsed = time.monotonic() - t0
    assert proc.returncode != 0 and elapsed < 15.0, (proc.returncode, elapsed)
    err = proc.stderr
    assert "family 'Daisy'" in err and "nothing was commanded" in err
    assert all(name in err for name in ("L1_J1_base", "L4_J2_shoulder", "L6_J3_elbow"))


def test_the_robot_drivers_follow_the_robot_file(stairs):
    backend = make_robot(stairs, clock=time.monotonic)
    d = backend.drivers
    assert isinstance(d.actuators, HebiActuators) and isinstance(d.imu, HebiBaseImu)
    assert d.odometry is None, "the shipped robot file: leg odometry (the runtime's)"
    assert d.depth_camera is None, "the open loop runs without the D435i"
    d = make_robot(stairs, clock=time.monotonic, controller="adaptive").drivers
    assert isinstance(d.depth_camera, D435iDepthCamera), "the adaptive controller maps"
    sensors = stairs.robot.sensors.model_copy(
        update={
            "odometry": "t265",
            "depth_camera": stairs.robot.sensors.depth_camera.model_copy(update={"use_imu": True}),
        }
    )
    robot = stairs.robot.model_copy(update={"sensors": sensors})
    d = make_robot(stairs.model_copy(update={"robot": robot}), clock=time.monotonic).drivers
    assert isinstance(d.odometry, T265Odometry) and isinstance(d.imu, D435iImu)
    assert isinstance(d.depth_camera, D435iDepthCamera), "its IMU is the D435i's"
    assert [x.name for x in d.all()][0] == "actuators", "the modules are looked up first"


@pytest.mark.wallclock
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_first_signal_sits_down_the_second_stops_at_once(flat, sig):
    from daisy_runtime.sim.launch import make_sim

    backend = make_sim(flat, seed=0, depth_camera=False)
    rt = Runtime(flat, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    phases = []

    def advance(t):
        backend.world.step_to(t)
        phases.append((t, rt.gait.phase))
        if abs(t - 5.0) < 1e-9 or abs(t - 6.0) < 1e-9:
            os.kill(os.getpid(), sig)

    # restored to what they were (a shell's background job inherits SIGINT ignored)
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    with stop_controls(rt, estop_key=None):
        summary = rt.run_stepped(60.0, advance)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before
    after_first = [p for t, p in phases if 5.1 < t < 6.0]
    assert after_first and all(p is Phase.SIT_DOWN for p in after_first)
    assert phases[-1][0] < 6.1, "the second signal ended the run at once"
    assert summary["sim_time_s"] < 6.1


def test_check_config_names_a_sensor_the_installed_sdk_cannot_drive(monkeypatch, capsys, tmp_path):
    import daisy_runtime.drivers.realsense as realsense
    from daisy_runtime.apps.cli import main

    robot = (CONFIGS / "daisy.yaml").read_text()
    monkeypatch.setattr(realsense, "installed_sdk_version", lambda: "2.55.1")
    assert main(["--check-config", str(CONFIGS / "daisy.yaml")]) == 0, "legs: nothing to drive"
    capsys.readouterr()
    path = tmp_path / "t265-robot.yaml"
    path.write_text(
        robot.replace("odometry: legs", "odometry: t265").replace(
            "gains_file: gains/", f"gains_file: {CONFIGS}/gains/"
        )
    )
    assert main(["--check-config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "sensors.odometry" in err and "2.53.1" in err and "odometry: legs" in err
    monkeypatch.setattr(realsense, "installed_sdk_version", lambda: None)  # no pyrealsense2
    assert main(["--check-config", str(CONFIGS / "daisy.yaml")]) == 0, "the open loop's needs"
    path.write_text(
        robot.replace("    model: D435i", "    model: D435i\n    use_imu: true").replace(
            "gains_file: gains/", f"gains_file: {CONFIGS}/gains/"
        )
    )  # the D435i as the IMU
    capsys.readouterr()
    assert main(["--check-config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "sensors.depth_camera" in err and "'.[robot]'" in err
