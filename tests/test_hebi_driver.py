"""The HEBI driver against HEBI's own imitation group and real GroupCommand / GroupFeedback
objects (`tests/hebi_double.py` adds only what the imitation cannot do)."""

from __future__ import annotations

import time

import hebi
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from daisy_runtime.drivers.hebi_actuators import BASE_JOINTS, HebiActuators, HebiBaseImu
from daisy_runtime.drivers.interface import ActuatorCommand
from tests.hebi_double import DaisyDouble, FakeLookup


@pytest.fixture
def cfg(stairs):
    return stairs.robot.hebi


def started(cfg, double: DaisyDouble) -> HebiActuators:
    act = HebiActuators(cfg, group=double)
    assert act.configure(), act.faults()
    assert act.activate(), act.faults()
    return act


def codes(driver) -> list[str]:
    return [f.code for f in driver.faults()]


def wait_for(cond, timeout_s=1.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return False


def test_gains_file_matches_the_robot_file(cfg):
    gains = hebi.GroupCommand(18)
    gains.read_gains(cfg.gains_file)
    np.testing.assert_array_equal(gains.control_strategy, np.full(18, cfg.control_strategy))
    np.testing.assert_allclose(gains.position_kp, np.tile(cfg.position_kp, 6))
    np.testing.assert_allclose(gains.position_kd, np.tile(cfg.position_kd, 6))
    np.testing.assert_allclose(gains.position_max_output, np.tile(cfg.max_output_nm, 6))


def test_start_sets_rates_lifetime_and_acknowledged_gains(cfg):
    double = DaisyDouble()
    act = started(cfg, double)
    try:
        assert double.feedback_frequency == pytest.approx(200.0)
        assert double.command_lifetime == 100  # ms: the modules stop 0.1 s after the last command
        (gains,) = double.acknowledged
        np.testing.assert_allclose(gains.position_kp, np.tile(cfg.position_kp, 6))
        assert wait_for(lambda: act.messages >= 20), "feedback keeps arriving from the SDK"
    finally:
        act.shutdown()


def test_commands_reach_the_modules_as_group_commands(cfg):
    double = DaisyDouble()
    act = started(cfg, double)
    try:
        target = np.linspace(-0.5, 0.5, 18)
        cmd = ActuatorCommand(target, np.zeros(18), np.full(18, np.nan))
        assert act.write(cmd)
        assert wait_for(lambda: np.allclose(act.read().position_rad, target))
        fb = act.read()
        assert fb.healthy.all() and fb.position_rad.shape == (18,)
        # the feedback is a copy: the driver's buffers are not the caller's
        fb.position_rad[:] = 99.0
        assert not np.any(act.read().position_rad == 99.0)
    finally:
        act.shutdown()


def test_no_command_before_activation(cfg):
    double = DaisyDouble()
    act = HebiActuators(cfg, group=double)
    assert act.configure()
    sent = double.sent
    assert not act.write(ActuatorCommand(np.zeros(18), np.zeros(18), np.zeros(18)))
    assert "not_active" in codes(act) and double.sent == sent
    act.shutdown()


def test_mstop_refuses_to_start_and_names_the_module(cfg):
    double = DaisyDouble()
    double.mstop[4] = True
    act = HebiActuators(cfg, group=double)
    assert act.configure()
    assert not act.activate()
    msgs = [f.message for f in act.faults() if f.code == "mstop"]
    assert any("L2_J2_shoulder" in m for m in msgs)
    act.shutdown()


def test_a_base_joint_outside_half_pi_refuses_to_start(cfg):
    position = np.zeros(18)
    position[BASE_JOINTS[3]] = 1.9  # L4_J1_base
    act = HebiActuators(cfg, group=DaisyDouble(position=position))
    assert act.configure()
    assert not act.activate()
    (fault,) = [f for f in act.faults() if f.code == "base_out_of_range"]
    assert "L4_J1_base +1.90 rad" in fault.message
    act.shutdown()


def test_a_silent_module_fails_configuration(cfg):
    double = DaisyDouble()
    double.dropped[17] = True
    act = HebiActuators(cfg, group=double)
    assert not act.configure()
    (fault,) = [f for f in act.faults() if f.code == "no_feedback"]
    assert "L6_J3_elbow" in fault.message and "L6_J2_shoulder" not in fault.message
    act.shutdown()


def test_gains_not_acknowledged_fail_configuration(cfg):
    double = DaisyDouble()
    double.acknowledge = False
    act = HebiActuators(cfg, group=double)
    assert not act.configure()
    assert "gains_not_acknowledged" in codes(act)
    assert double.sent == 0, "nothing commanded"


def test_malformed_gains_xml_fails_configuration(cfg, tmp_path):
    bad = tmp_path / "gains.xml"
    bad.write_text("<group_gains><position><kp>1 2</kp></position>")  # truncated XML
    act = HebiActuators(cfg.model_copy(update={"gains_file": str(bad)}), group=DaisyDouble())
    assert not act.configure()
    (fault,) = [f for f in act.faults() if f.code == "bad_gains"]
    assert str(bad) in fault.message


def test_lookup_failure_lists_found_and_missing_and_asks_only_for_the_config(cfg):
    lookup = FakeLookup(entries=[("Daisy", "L1_J1_base"), ("Daisy", "L1_J2_shoulder"), ("Arm", "J1")])
    act = HebiActuators(cfg, lookup=lookup)
    assert not act.configure()
    assert lookup.asked == [(["Daisy"], list(cfg.module_names))]
    (fault,) = [f for f in act.faults() if f.code == "lookup_failed"]
    assert "Arm/J1, Daisy/L1_J1_base, Daisy/L1_J2_shoulder" in fault.message
    missing = fault.message.split("missing from 'Daisy': ")[1].split(", ")
    assert missing == list(cfg.module_names)[2:]


def test_the_real_lookup_times_out_on_an_empty_network(cfg):
    act = HebiActuators(cfg.model_copy(update={"lookup_timeout_s": 0.3}))
    t0 = time.monotonic()
    assert not act.configure()
    assert time.monotonic() - t0 < 3.0
    (fault,) = [f for f in act.faults() if f.code == "lookup_failed"]
    assert "no modules at all" in fault.message and "L6_J3_elbow" in fault.message


def test_faults_while_running_are_reported_once_per_module(cfg):
    double = DaisyDouble()
    act = started(cfg, double)
    try:
        act.faults()
        double.mstop[0] = True
        double.thermal[7] = True
        double.dropped[12] = True
        assert wait_for(lambda: act.messages > 0 and act.read().healthy.sum() == 15)
        time.sleep(0.05)  # several more messages: still one fault each
        got = [(f.code, f.message.split(":")[0]) for f in act.faults()]
        assert sorted(got) == [
            ("module_silent", "L5_J1_base"),
            ("mstop", "L1_J1_base"),
            ("over_temperature", "L3_J2_shoulder"),
        ]
        st = act.status()
        assert st.mstop_triggered[0] and st.thermal_limited[7]
    finally:
        act.shutdown()


def test_the_body_imu_from_the_base_modules(cfg, stairs):
    mount = np.radians(stairs.robot.geometry.mount_angle_deg)
    body = Rotation.from_euler("xyz", [0.1, -0.2, 0.3])
    orientation = np.full((18, 4), np.nan)
    for leg, angle in enumerate(mount):  # each base module: the body turned by its mount
        q = (body * Rotation.from_euler("z", angle)).as_quat()
        orientation[BASE_JOINTS[leg]] = [q[3], q[0], q[1], q[2]]
    double = DaisyDouble()
    double.orientation = orientation
    act = started(cfg, double)
    try:
        imu = HebiBaseImu(act, mount)
        assert wait_for(lambda: imu.read() is not None)
        w, x, y, z = imu.read().orientation_wxyz
        err = (Rotation.from_quat([x, y, z, w]) * body.inv()).magnitude()
        assert err < 1e-6
    finally:
        act.shutdown()
