"""The HEBI driver against the simulated HEBI network of the rehearsal (sim/hebi_group.py):
real hebi.GroupCommand objects in, feedback with hebi's fields, dtypes and documented enum
values out (tests/test_hebi_conventions.py checks those values against the installed hebi)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from daisy_runtime.config import FaultSpec
from daisy_runtime.drivers.hebi_actuators import (
    GAINS_TRIES,
    HebiActuators,
    describe_lookup,
)
from daisy_runtime.drivers.hebi_conventions import BASE_JOINTS
from daisy_runtime.drivers.hebi_imu import HebiBaseImu
from daisy_runtime.drivers.interface import ActuatorCommand
from daisy_runtime.runtime.safety import tilt_deg
from daisy_runtime.sim.hebi_group import SimGroup, simulated_network
from daisy_runtime.sim.launch import make_world
from daisy_runtime.sim.servo import ServoGains


def network(scenario, faults=(), missing=(), clock=lambda: 0.0):
    """A simulated network holding the sitting robot; faults on `clock`'s time."""
    scenario = scenario.model_copy(update={"faults": [FaultSpec(**f) for f in faults]})
    world = make_world(scenario, 0, depth_camera=False, gains=ServoGains.off())
    world.fault_clock = clock
    world.step_to(0.01)  # the first feedback sample is on the network (no physics thread here)
    return world, simulated_network(world, 0, list(missing))


def peak(scenario) -> np.ndarray:
    return np.tile(scenario.robot.joint_limits.effort_max_nm, 6)


def driver(scenario, lookup, **kw) -> HebiActuators:
    return HebiActuators(
        scenario.robot.hebi,
        scenario.safety,
        scenario.robot.rest_q(),
        0.02,
        peak(scenario),
        lookup=lookup,
        **kw,
    )


def checks(act) -> dict[str, bool]:
    return {c.name: c.ok for c in act.startup_checks}


def wait_for(cond, timeout_s=2.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.005)
    return False


@pytest.fixture
def started(flat):
    world, lookup = network(flat)
    act = driver(flat, lookup)
    assert act.configure(), act.faults()
    assert act.activate()
    yield world, lookup.group, act
    act.shutdown()
    lookup.group.close()


def test_start_up_checks_all_pass_then_the_gains_are_acknowledged(started, flat):
    world, group, act = started
    assert list(checks(act)) == [
        "lookup",
        "feedback",
        "mstop",
        "lifetime_lock",
        "temperature",
        "voltage",
        "base_range",
        "zeroing",
        "gains_ack",
    ]
    assert all(checks(act).values())
    assert group.feedback_frequency == pytest.approx(200.0)
    assert group.command_lifetime == 100  # ms: the modules let go 0.1 s after the last command
    assert group.gains_messages == 1 and group.motion_messages == 0
    # the simulated servos now run the gains file's loops (one gains source)
    file = ServoGains.read(flat.robot.hebi.gains_file)
    np.testing.assert_array_equal(world.servo.gains.velocity_kp, file.velocity_kp)
    np.testing.assert_array_equal(world.servo.gains.effort_max_target, file.effort_max_target)
    assert wait_for(lambda: act.feedback_messages >= 40), "feedback keeps coming at 200 Hz"


@pytest.mark.wallclock
def test_commands_go_out_at_the_feedback_rate_between_the_50_hz_targets(started):
    world, group, act = started
    q0 = act.read().position_rad
    q1 = q0 + 0.04
    act.write(ActuatorCommand(q0, np.zeros(18), np.zeros(18)))
    time.sleep(0.02)
    act.write(ActuatorCommand(q1, np.zeros(18), np.zeros(18)))
    t_write = time.monotonic()
    time.sleep(0.06)
    sent = [(t, p) for t, p in group.recent if t >= t_write]
    assert 6 <= len(sent) <= 16, "about 200 Hz while a target is live"
    blend = [(p - q0)[0] / 0.04 for _, p in sent]
    assert any(0.05 < b < 0.95 for b in blend), "in between the two 50 Hz targets"
    assert all(-1e-4 <= b <= 1 + 1e-4 for b in blend)  # hebi keeps angles to ~1e-7 rad
    assert all(b2 >= b1 - 1e-4 for b1, b2 in zip(blend, blend[1:], strict=False))
    time.sleep(0.1)
    n = group.motion_messages
    time.sleep(0.05)
    assert group.motion_messages == n, "no new target: the stream stops (the lifetime acts)"


def test_nothing_is_commanded_before_activation(flat):
    world, lookup = network(flat)
    act = driver(flat, lookup)
    assert act.configure()
    assert not act.write(ActuatorCommand(np.zeros(18), np.zeros(18), np.zeros(18)))
    time.sleep(0.05)
    assert lookup.group.motion_messages == 0
    act.shutdown()
    lookup.group.close()


@pytest.mark.parametrize(
    ("fault", "check", "words"),
    [
        ("mstop", "mstop", ["M-stop pressed"]),
        ("lifetime_locked", "lifetime_lock", ["another program", "HEBI Scope", "L6_J3_elbow"]),
        ("low_voltage", "voltage", ["18.0 V", "safety.min_voltage_v"]),
        ("winding_hot", "temperature", ["L3_J2_shoulder", "safety.max_winding_temp_c"]),
    ],
)
def test_a_refused_start_up_sends_no_gains_and_no_motion(flat, fault, check, words):
    world, lookup = network(flat, [{"kind": fault, "start_s": 0.0, "duration_s": 60.0}])
    act = driver(flat, lookup)
    assert not act.configure()
    assert checks(act)[check] is False and "gains_ack" not in checks(act)
    detail = next(c.detail for c in act.startup_checks if c.name == check)
    assert all(w in detail for w in words), detail
    assert lookup.group.messages == 0, "no command of any kind reached the modules"
    act.shutdown()
    lookup.group.close()


def test_a_robot_not_in_its_rest_pose_is_refused_naming_the_joint(flat):
    world, lookup = network(flat)
    world.move_joint_by_hand(10, world.data.qpos[world._qadr[10]] + 0.6)  # L4_J2_shoulder
    world.step_to(0.03)
    act = driver(flat, lookup)
    assert not act.configure()
    detail = next(c.detail for c in act.startup_checks if c.name == "zeroing")
    assert "L4_J2_shoulder reads" in detail and "expected +0.76" in detail
    assert "L4_J1_base" not in detail and lookup.group.messages == 0
    act.shutdown()
    lookup.group.close()


def test_a_base_joint_outside_half_pi_is_refused(flat):
    world, lookup = network(flat)
    world.move_joint_by_hand(BASE_JOINTS[3], 1.9)  # L4_J1_base
    world.step_to(0.03)
    act = driver(flat, lookup)
    assert not act.configure()
    detail = next(c.detail for c in act.startup_checks if c.name == "base_range")
    assert "L4_J1_base +1.8" in detail  # set to 1.9, sagging as a limp joint does
    act.shutdown()
    lookup.group.close()


def test_a_lookup_missing_one_module_names_exactly_that_one(flat):
    world, lookup = network(flat, missing=["L3_J2_shoulder"])
    cfg = flat.robot.hebi.model_copy(update={"lookup_timeout_s": 0.3})
    act = HebiActuators(cfg, flat.safety, flat.robot.rest_q(), 0.02, peak(flat), lookup=lookup)
    assert not act.configure()
    detail = next(c.detail for c in act.startup_checks if c.name == "lookup")
    assert "missing from 'Daisy' (1): L3_J2_shoulder;" in detail
    assert "Daisy/L3_J1_base" in detail  # what the network has, read from the same one-shot list
    lookup.group.close()


def test_the_entry_list_is_read_once():
    class Entry:
        def __init__(self, name):
            self.family, self.name = "Daisy", name

    once = iter([Entry("A"), Entry("B")])  # hebi's entry list: one pass only
    found, missing = describe_lookup(once, "Daisy", ["A", "B", "C"])
    assert found == ["Daisy/A", "Daisy/B"] and missing == ["C"]


@pytest.mark.wallclock
def test_the_real_lookup_times_out_on_an_empty_network(flat):
    cfg = flat.robot.hebi.model_copy(update={"lookup_timeout_s": 0.3})
    act = HebiActuators(cfg, flat.safety, flat.robot.rest_q(), 0.02, peak(flat))
    t0 = time.monotonic()
    assert not act.configure()
    assert time.monotonic() - t0 < 3.0
    detail = next(c.detail for c in act.startup_checks if c.name == "lookup")
    assert "no modules at all" in detail and "(18)" in detail and "L6_J3_elbow" in detail


def test_a_silent_module_fails_the_feedback_check(flat):
    world, lookup = network(flat, [{"kind": "module_missing", "start_s": 0.5}], clock=lambda: 1.0)
    act = driver(flat, lookup)
    assert not act.configure()
    detail = next(c.detail for c in act.startup_checks if c.name == "feedback")
    assert "L3_J2_shoulder" in detail and "L3_J1_base" not in detail
    lookup.group.close()


def test_gains_not_acknowledged_are_sent_twice_then_refused(flat):
    class Deaf(SimGroup):
        def send_command_with_acknowledgement(self, cmd, timeout_ms=None):
            self.messages += 1
            return False  # hebi: a timeout or a lost answer

    world, lookup = network(flat)
    lookup.group = Deaf(world, 0)
    act = driver(flat, lookup)
    assert not act.configure()
    assert checks(act)["gains_ack"] is False and lookup.group.messages == GAINS_TRIES
    assert lookup.group.motion_messages == 0
    lookup.group.close()


def test_malformed_gains_xml_fails_configuration(flat, tmp_path):
    bad = tmp_path / "gains.xml"
    bad.write_text("<group_gains><position><kp>1 2</kp></position>")  # truncated XML
    world, lookup = network(flat)
    cfg = flat.robot.hebi.model_copy(update={"gains_file": str(bad)})
    act = HebiActuators(cfg, flat.safety, flat.robot.rest_q(), 0.02, peak(flat), lookup=lookup)
    assert not act.configure()
    detail = next(c.detail for c in act.startup_checks if c.name == "gains_ack")
    assert str(bad) in detail and lookup.group.messages == 0
    lookup.group.close()


def test_one_leg_gets_the_torque_cap_on_its_modules_and_no_other(flat):
    world, lookup = network(flat)
    act = driver(flat, lookup, legs=[4])
    assert act.configure() and act.activate()
    cap = np.tile(flat.robot.hebi.torque_cap_nm, 6)
    on = np.zeros(18, dtype=bool)
    on[9:12] = True  # leg 4
    np.testing.assert_array_equal(world.effort_limit[on], cap[on])
    np.testing.assert_array_equal(world.effort_limit[~on], peak(flat)[~on])  # not left capped
    np.testing.assert_array_equal(world.servo.gains.position_max_output[on], cap[on])
    act.shutdown()
    lookup.group.close()


def test_the_monitor_sends_nothing_at_all_and_only_reports_the_checks(flat):
    world, lookup = network(flat, [{"kind": "mstop", "start_s": 0.0, "duration_s": 60.0}])
    act = driver(flat, lookup, monitor=True)
    assert act.configure(), "a monitor watches a robot whatever state it is in"
    assert checks(act)["mstop"] is False and "gains_ack" not in checks(act)
    act.set_led("walking")
    assert not act.activate()
    assert wait_for(lambda: act.feedback_messages > 20)
    assert lookup.group.messages == 0 and act.commands_sent == 0
    act.shutdown()
    lookup.group.close()


def test_led_messages_are_counted_apart(started):
    world, group, act = started
    sent = act.commands_sent
    act.set_led("walking")
    act.set_led("walking")  # once per change
    assert group.led_messages == 1 and act.led_messages == 1 and act.commands_sent == sent
    assert group.led[0] == (0, 255, 0)
    act.set_led("off")
    assert group.led[0] == "module"


def test_faults_while_running_are_reported_once_per_module(flat):
    t = [0.0]
    world, lookup = network(flat, [{"kind": "module_missing", "start_s": 1.0}], clock=lambda: t[0])
    act = driver(flat, lookup)
    assert act.configure() and act.activate()
    act.faults()
    t[0] = 2.0
    assert wait_for(lambda: not act.read().healthy[7])
    time.sleep(0.05)  # more messages: still one fault
    got = [(f.code, f.message.split(":")[0]) for f in act.faults() if f.code == "module_silent"]
    assert got == [("module_silent", "L3_J2_shoulder")]
    act.shutdown()
    lookup.group.close()


def test_the_body_imu_from_base_modules_with_their_own_yaw_references(started, flat):
    world, group, act = started
    imu = HebiBaseImu(act.status, np.radians(flat.robot.geometry.mount_angle_deg), time.monotonic)
    assert wait_for(lambda: imu.read() is not None)
    yaws = np.degrees(group._world_turn[BASE_JOINTS, 3])
    assert np.ptp(yaws) > 10, "the modules' yaw references differ"
    sample = imu.read()
    assert tilt_deg(sample.orientation_wxyz) < 0.5  # the robot sits level
    w, x, y, z = sample.orientation_wxyz
    assert abs(np.degrees(2 * np.arctan2(z, w))) < 0.5, "yaw starts at 0, not a mean of theirs"
