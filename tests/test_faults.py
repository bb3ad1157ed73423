"""The reaction matrix: every fault kind injected in sim, its defined reaction within its
deadline, recovery where it is defined, the summary listing it, and nothing unsafe commanded."""

from __future__ import annotations

import json

import pytest

from daisy_runtime.apps.cli import main
from daisy_runtime.apps.faults import REACTIONS, judge, parse_fault_arg, reaction_of
from daisy_runtime.config import FaultSpec, load_scenario
from daisy_runtime.runtime.gait_task import Phase
from daisy_runtime.runtime.runtime import Runtime, StartupError
from daisy_runtime.runtime.safety import RECOVER_S
from daisy_runtime.sim.launch import make_sim
from daisy_runtime.testing.audit import CommandAudit

from .conftest import CONFIGS

T0 = 10.0  # walking since the stand-up's end (8 s): the fault comes mid-walk


def run_with(
    *faults: FaultSpec,
    duration_s: float = 15.0,
    controller: str = "adaptive",
    odometry: str = "legs",
    physics: str = "realistic",
):
    """A stepped adaptive run on the box field with these faults; (summary, runtime, audit).
    odometry: the robot file's (`t265` for the tracking camera's faults); physics: sim.physics."""
    scenario = load_scenario(CONFIGS / "obstacles.yaml")
    scenario = scenario.model_copy(
        update={"sim": scenario.sim.model_copy(update={"physics": physics})}
    )
    robot = scenario.robot.model_copy(
        update={"sensors": scenario.robot.sensors.model_copy(update={"odometry": odometry})}
    )
    scenario = scenario.model_copy(update={"faults": list(faults), "robot": robot})
    backend = make_sim(scenario, 1)
    audit = CommandAudit(backend.drivers.actuators, scenario)
    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        controller,
        1,
        progress=False,
        wrap_task=backend.wrap_task,
    )
    runtime.judge = judge(scenario)
    summary = runtime.run_stepped(duration_s, backend.world.step_to)
    assert audit.counts.unsafe == 0, audit.counts  # never unsafe, whatever the fault
    assert audit.counts.commands > 100
    return summary, runtime, audit


def fault(kind, start=T0, duration=0.5, **params) -> FaultSpec:
    return FaultSpec(kind=kind, start_s=start, duration_s=duration, params=params)


def the_fault(summary) -> dict:
    (entry,) = summary["faults"]
    return entry


def trips(runtime, watchdog):
    return [e for e in runtime.watchdogs.events if e.watchdog == watchdog]


# (fault, the watchdog or driver fault that shows the reaction, does the walk end, does the
# adaptive controller come back) -- the README's table
STOPS = [
    (fault("feedback_loss", duration=0.5), "feedback"),
    (fault("feedback_latency", duration=1.0, latency_s=0.3), "feedback"),
    (fault("over_temperature", duration=1.0), "over_temperature"),
    (fault("module_missing", duration=1.0), "module_silent"),
    (fault("imu_nan", duration=1.0), "imu"),
]


@pytest.mark.slow  # a stepped walk per fault kind: run without coverage
@pytest.mark.parametrize("spec,sign", STOPS, ids=[s.kind for s, _ in STOPS])
def test_faults_that_end_the_walk_stop_it_in_time_and_sit_down(spec, sign):
    summary, runtime, _ = run_with(spec)
    entry = the_fault(summary)
    assert entry["handled"] is True, entry
    assert entry["reacted_s"] - spec.start_s <= entry["deadline_s"]
    assert entry["reaction"] == reaction_of(spec).text  # mid-run module loss: module_silent
    watchdog_signs = {e.watchdog for e in runtime.watchdogs.events if e.tripped}
    codes = {code for _, _, code in runtime.driver_faults}
    assert sign in watchdog_signs | codes
    assert runtime.gait.phase is Phase.DONE or runtime.gait.phase is Phase.HOLD
    after = [p for p in summary["phases"] if p["time_s"] > T0]
    assert after and after[0]["phase"] in ("sit_down", "hold"), "it did not walk on"
    assert after[0]["time_s"] - T0 < 1.0 and "walk" not in [p["phase"] for p in after]
    assert not summary["fell"]
    if spec.kind in ("feedback_loss", "feedback_latency"):
        assert runtime.gait.phase is Phase.DONE  # feedback came back: it sat down


VISION = [
    (fault("depth_stall", duration=2.0), "depth"),
    (fault("depth_empty", duration=2.0), "depth"),
    (fault("odometry_nan", duration=1.0), "odometry"),
    (fault("odometry_jump", offset_m=0.3), "odometry"),
]


@pytest.mark.slow  # a stepped walk per fault kind: run without coverage
@pytest.mark.parametrize("spec,watchdog", VISION, ids=[s.kind for s, _ in VISION])
def test_vision_faults_open_the_loop_in_time_and_the_controller_comes_back(spec, watchdog):
    odometry = "t265" if spec.kind.startswith("odometry") else "legs"  # the T265's faults
    summary, runtime, _ = run_with(spec, duration_s=17.0, odometry=odometry)
    entry = the_fault(summary)
    assert entry["handled"] is True and entry["reacted_s"] - spec.start_s <= entry["deadline_s"]
    events = trips(runtime, watchdog)
    assert events[0].tripped and events[0].reaction == "freeze the map, open loop"
    end = spec.start_s + (0.0 if spec.kind == "odometry_jump" else spec.duration_s)
    cleared = [e for e in events if not e.tripped]
    map_period = 1.0 / runtime.scenario.rates.map_rate_hz  # frames are looked at this often
    assert cleared and cleared[0].time_s <= end + map_period + RECOVER_S + 0.15  # recovers
    assert runtime.fallback is None  # the adaptive controller is back
    assert runtime.planner.stats.corrections > 0 and not summary["fell"]
    assert summary["sim_time_s"] >= 17.0  # walked on to the end
    if spec.kind == "odometry_jump":  # the map was rebuilt in the jumped frame
        assert runtime.mapper.stats.map_updates > 0


def test_short_faults_are_walked_through():
    """Shorter than the watchdogs' timeouts, or harmless: nothing trips, the walk goes on."""
    specs = [
        fault("feedback_loss", start=4.0, duration=0.05),
        fault("depth_stall", start=5.0, duration=0.5),
        fault("imu_nan", start=6.0, duration=0.2),
        fault("shove", start=7.0, duration=0.3, force_n=60.0),
    ]
    summary, runtime, _ = run_with(*specs)
    assert [f["handled"] for f in summary["faults"]] == [True] * 4
    assert [f["deadline_s"] for f in summary["faults"]] == [None] * 4
    assert not [e for e in runtime.watchdogs.events if e.tripped]
    assert summary["sim_time_s"] >= 10.0 and not summary["fell"]


def test_non_finite_depth_never_reaches_the_map():
    summary, runtime, _ = run_with(fault("depth_nan", duration=3.0, fraction=0.4))
    assert the_fault(summary)["handled"] is True
    snap = runtime.mapper.map.snapshot()
    known = snap.height_m[~(snap.height_m != snap.height_m)]  # NaN: unknown, allowed
    assert known.size and (abs(known) < 1.0).all()  # no inf, nothing wild
    assert runtime.mapper.stats.frames_fused >= 18  # it went on fusing at 2 Hz
    assert not [e for e in runtime.watchdogs.events if e.tripped]


def test_a_cpu_stall_skips_its_ticks_and_the_gate_bounds_the_first_command_after():
    stall = 0.06  # shorter than the command lifetime: the modules hold (longer: a re-sync,
    # tests/test_rehearsal.py)
    summary, runtime, audit = run_with(fault("cpu_stall", stall_s=stall))
    assert the_fault(summary)["handled"] is True
    _, _, calm = run_with(fault("depth_nan", start=20.0))  # the same run, nothing on
    # the stall's ticks are skipped, not caught up: 10 commands fewer, none in a burst
    assert calm.counts.commands - audit.counts.commands == pytest.approx(stall * 50, abs=1)
    assert audit.counts.step_too_large == 0  # the gate bounded the first command after
    assert not summary["fell"] and summary["sim_time_s"] >= 10.0


def test_an_mstop_lets_the_modules_go_then_the_robot_sits_and_waits():
    summary, runtime, audit = run_with(fault("mstop", duration=1.0), duration_s=26.0)
    entry = the_fault(summary)
    assert entry["handled"] is True and entry["reacted_s"] - T0 <= entry["deadline_s"]
    (pressed, released) = trips(runtime, "mstop")
    assert pressed.tripped and not released.tripped and released.time_s >= T0 + 1.0
    phases = [(p["time_s"], p["phase"]) for p in summary["phases"] if p["time_s"] > T0 - 0.5]
    assert [p for _, p in phases][:4] == ["limp", "resync", "sit_down", "sitting"], phases
    assert phases[0][0] - T0 <= 0.05, "limp within a tick or two"
    assert "walk" not in [p for _, p in phases], "sitting, it waits for a new go"


def test_a_hard_shove_stops_the_walk_without_a_fall():
    summary, runtime, _ = run_with(fault("shove", duration=0.3, force_n=400.0))
    entry = the_fault(summary)
    # the body tips past the tilt limit, or the legs it slides on stop following their
    # commands: either watchdog stops the walk and sits the robot down
    tripped = {e.watchdog for e in runtime.watchdogs.events if e.tripped}
    assert tripped & {"tilt", "tracking"}, tripped
    after = [p["phase"] for p in summary["phases"] if p["time_s"] >= T0]
    assert after[0] == "sit_down" and not summary["fell"] and entry["handled"] is True


def test_a_module_missing_at_start_refuses_to_start_and_commands_nothing(tmp_path, capsys):
    path = tmp_path / "summary.json"
    code = main(
        [
            "--sim",
            "--headless",
            "--config",
            str(CONFIGS / "flat.yaml"),
            "--fault",
            "module_missing@0",
            "--summary",
            str(path),
        ]
    )
    assert code == 1
    assert "L3_J2_shoulder" in capsys.readouterr().err
    summary = json.loads(path.read_text())
    assert summary["started"] is False and the_fault(summary)["handled"] is True
    scenario = load_scenario(CONFIGS / "flat.yaml").model_copy(
        update={"faults": [fault("module_missing", start=0.0)]}
    )
    backend = make_sim(scenario, 0)
    audit = CommandAudit(backend.drivers.actuators, scenario)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    runtime.judge = judge(scenario)
    with pytest.raises(StartupError, match="L3_J2_shoulder"):
        runtime.run_stepped(5.0, backend.world.step_to)
    assert audit.counts.commands == 0


def test_every_kind_is_in_the_matrix_and_the_docs():
    from .conftest import REPO

    readme = (REPO / "docs" / "faults.md").read_text()  # the reaction matrix
    # teleop_loss: tests/test_teleop.py (a run with a teleop source)
    # the robot's own faults: tests/test_rehearsal.py and test_module_watchdogs below
    tested = {s.kind for s, _ in STOPS + VISION} | {
        "depth_nan",
        "cpu_stall",
        "shove",
        "teleop_loss",
        "mstop",
        "tracking_error",
        "low_voltage",
        "winding_hot",
        "lifetime_locked",
    }
    assert tested == set(REACTIONS)
    for kind in REACTIONS:
        assert f"| `{kind}` |" in readme, kind


def test_fault_arguments_and_robot_refusal(capsys):
    assert parse_fault_arg("depth_stall@10:2") == FaultSpec(
        kind="depth_stall", start_s=10, duration_s=2
    )
    assert parse_fault_arg("odometry_jump@3").start_s == 3.0
    for bad in ("depth_stall", "nope@1", "depth_stall@x", "depth_stall@1:"):
        with pytest.raises(ValueError, match="--fault"):
            parse_fault_arg(bad)
    with pytest.raises(SystemExit) as exit_:
        main(["--sim", "--headless", "--config", str(CONFIGS / "flat.yaml"), "--fault", "x@1"])
    assert exit_.value.code == 2
    # never on the robot: a config with faults is refused before anything starts
    with pytest.raises(SystemExit):
        main(["--config", str(CONFIGS / "flat.yaml"), "--fault", "mstop@1"])


# --- bad input: a clear error naming what and where, exit 2, nothing commanded --------------


def _robot_with_gains(tmp_path, xml: str):
    """A scenario whose robot file points at a gains file holding `xml`."""
    from .conftest import REPO

    gains = tmp_path / "gains.xml"
    gains.write_text(xml)
    robot = (REPO / "configs" / "daisy.yaml").read_text()
    robot = robot.replace("gains/daisy_gains.xml", str(gains))
    (tmp_path / "daisy.yaml").write_text(robot)
    scenario = (
        (CONFIGS / "stairs.yaml")
        .read_text()
        .replace("robot: daisy.yaml", f"robot: {tmp_path / 'daisy.yaml'}")
    )
    path = tmp_path / "stairs.yaml"
    path.write_text(scenario)
    return path, gains


@pytest.mark.parametrize(
    "xml,says",
    [
        ("<group_gains><position><kp>1 2</kp></position>", "XML error at line 1"),
        ("<gains><kp>1</kp></gains>", "expected <group_gains>"),
        ("<group_gains><position><kp>1 2</kp></position></group_gains>", "<kp> has 2 values"),
        ("<group_gains><position><kp>fast</kp></position></group_gains>", "holds 'fast'"),
    ],
)
def test_malformed_gains_xml_is_refused_before_anything_starts(
    tmp_path, capsys, xml, says, monkeypatch
):
    import daisy_runtime.drivers.robot as robot_drivers

    path, gains = _robot_with_gains(tmp_path, xml)
    monkeypatch.setattr(robot_drivers, "make_robot", _never)
    assert main(["--config", str(path)]) == 2  # the robot: no lookup, nothing commanded
    err = capsys.readouterr().err
    assert str(gains) in err and says in err and "hebi.gains_file" in err
    assert main(["--check-config", str(path)]) == 2


def _never(*args, **kwargs):
    raise AssertionError("the robot's drivers were built: nothing may start on bad input")


def test_a_recording_without_depth_is_refused_before_anything_starts(
    tmp_path, capsys, monkeypatch, robot
):
    import daisy_runtime.drivers.robot as robot_drivers

    from .test_realsense import FakeD435i, record

    fake = FakeD435i(colour_only=True)
    path = record(fake, tmp_path, lambda: [fake.send_colour() for _ in range(2)])
    monkeypatch.setattr(robot_drivers, "make_robot", _never)
    code = main(["--config", str(CONFIGS / "stairs.yaml"), "--depth-recording", str(path)])
    assert code == 2
    err = capsys.readouterr().err
    assert str(path) in err and "color rgb8" in err
    assert (
        main(
            [
                "--config",
                str(CONFIGS / "stairs.yaml"),
                "--depth-recording",
                str(tmp_path / "missing.bag"),
            ]
        )
        == 2
    )
    assert "no such recording" in capsys.readouterr().err


MODULE_WATCHDOGS = [
    (fault("tracking_error", duration=2.0), "tracking"),
    (fault("low_voltage", duration=2.0), "voltage"),
    (fault("winding_hot", duration=2.0), "winding_temperature"),
]


@pytest.mark.slow  # a stepped walk per fault kind: run without coverage
@pytest.mark.parametrize(
    "spec,watchdog", MODULE_WATCHDOGS, ids=[s.kind for s, _ in MODULE_WATCHDOGS]
)
def test_module_watchdogs_stop_the_walk_in_time_and_sit_down(spec, watchdog):
    # rigid servos: on compliant feet and series springs a slack shoulder tips the body past
    # the tilt limit before the tracking watchdog's 0.5 s (a defined reaction the judge
    # accepts; tests/test_sim_body.py has the springs)
    summary, runtime, _ = run_with(spec, controller="open-loop", physics="ideal")
    entry = the_fault(summary)
    assert entry["handled"] is True and entry["reacted_s"] - T0 <= entry["deadline_s"], entry
    assert trips(runtime, watchdog)[0].tripped
    after = [p["phase"] for p in summary["phases"] if p["time_s"] >= T0]
    assert after[0] == "sit_down" and "walk" not in after and runtime.gait.phase is Phase.DONE


def test_a_lifetime_lock_taken_mid_walk_stops_at_once():
    summary, runtime, audit = run_with(
        fault("lifetime_locked", duration=5.0), controller="open-loop"
    )
    entry = the_fault(summary)
    assert entry["handled"] is True and trips(runtime, "lifetime_lock")[0].tripped
    assert summary["sim_time_s"] < T0 + 0.2, "nothing more to do: nothing reaches the modules"


def test_after_an_mstop_the_walk_command_given_anew_stands_it_up_and_it_walks():
    """M-stop at 12 s for 1 s; the operator's walk command stays on (no new go), then is
    turned off at 20 s and on at 30 s: only that stands the robot up again, from its rest
    pose, and it walks on from the gait's first pose."""
    from daisy_runtime.config import RouteStep
    from daisy_runtime.runtime.teleop import ScriptedRoute

    scenario = load_scenario(CONFIGS / "flat.yaml").model_copy(
        update={"faults": [fault("mstop", start=12.0, duration=1.0)]}
    )
    backend = make_sim(scenario, 0, depth_camera=False)
    route = ScriptedRoute([RouteStep(at_s=0), RouteStep(at_s=20, walk=False), RouteStep(at_s=30)])
    audit = CommandAudit(backend.drivers.actuators, scenario)
    runtime = Runtime(
        scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False, teleop=route
    )
    runtime.judge = judge(scenario)
    summary = runtime.run_stepped(50.0, backend.world.step_to)
    phases = [(p["time_s"], p["phase"]) for p in summary["phases"]]
    names = [p for _, p in phases]
    assert names[:8] == [
        "stand_up",
        "standing",
        "walk",
        "limp",
        "resync",
        "sit_down",
        "sitting",
        "stand_up",
    ], phases
    assert 30.0 <= phases[7][0] < 30.2, "stood up on the new walk command, not before"
    assert names[8:10] == ["standing", "walk"] and not summary["fell"]
    assert summary["tracking_max_rad"]["walk"] < 0.15, "the second walk starts clean"
    assert audit.counts.unsafe == 0


def test_a_short_feedback_loss_sits_down_from_where_the_joints_are():
    """A loss just past the feedback timeout, within the command lifetime: once feedback is
    back the sit-down starts from the measured pose (no old trajectory replayed) and ends on
    the ground, nothing for the gate to cut."""
    scenario = load_scenario(CONFIGS / "flat.yaml").model_copy(
        update={"faults": [fault("feedback_loss", start=10.0, duration=0.12)]}
    )
    backend = make_sim(scenario, 0, depth_camera=False)
    audit = CommandAudit(backend.drivers.actuators, scenario)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "open-loop", 0, progress=False)
    runtime.judge = judge(scenario)
    summary = runtime.run_stepped(20.0, backend.world.step_to)
    after = [p["phase"] for p in summary["phases"] if p["time_s"] >= 10.0]
    assert after == ["hold", "sit_down", "done"]
    assert summary["step_limited"] == 0 and audit.counts.unsafe == 0
    body_z = backend.world.body_pose()[0][2]
    rest_z = scenario.robot.masses.body_size_m[2] / 2 - scenario.robot.masses.body_com_m[2]
    assert body_z < rest_z + 0.01, "sat down onto its chassis, not left standing"


def test_deadlines_follow_the_configured_rates():
    """A slower gait task or supervisor leaves its reactions more time: the deadlines come from
    the scenario's rates, not from fixed periods."""
    from daisy_runtime.apps.faults import Periods, deadline_s
    from daisy_runtime.config import FaultSpec, load_scenario
    from daisy_runtime.runtime.runtime import SUPERVISOR_RATE_HZ

    safety = load_scenario(CONFIGS / "flat.yaml").safety
    loss = FaultSpec(kind="feedback_loss", start_s=5.0, duration_s=2.0)
    stall = FaultSpec(kind="depth_stall", start_s=5.0, duration_s=5.0)
    fast = Periods(tick_s=1 / 50, check_s=1 / SUPERVISOR_RATE_HZ, map_s=1 / 2)
    slow = Periods(tick_s=1 / 25, check_s=1 / SUPERVISOR_RATE_HZ, map_s=1 / 1)
    assert deadline_s(loss, safety, slow) - deadline_s(loss, safety, fast) == pytest.approx(0.04)
    assert deadline_s(stall, safety, slow) - deadline_s(stall, safety, fast) == pytest.approx(0.5)
    rates = load_scenario(CONFIGS / "flat.yaml").rates
    assert Periods.of(rates) == Periods(
        1 / rates.base_rate_hz, 1 / SUPERVISOR_RATE_HZ, 1 / rates.map_rate_hz
    )
