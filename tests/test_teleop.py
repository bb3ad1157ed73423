"""Teleop: a scripted route with turns, command expiry (hold, never a stale command), a lost link
as a fault, and what a command does to the gait."""

from __future__ import annotations

import math

import numpy as np
import pytest

from daisy_runtime.apps.faults import judge
from daisy_runtime.config import FaultSpec, RouteStep, load_scenario
from daisy_runtime.runtime.runtime import Runtime, after_task
from daisy_runtime.runtime.summary import yaw_of
from daisy_runtime.runtime.teleop import (
    HOLD,
    ScriptedRoute,
    TeleopCommand,
    clamped,
    effective,
)
from daisy_runtime.sim.launch import make_sim
from daisy_runtime.testing.audit import CommandAudit

from .conftest import CONFIGS

S = 5.0  # the stand-up (8 s) ends 5 s later than the routes below were first written for


def drive(
    route, duration_s, faults=(), gait=None, physics=None, sensors=None, controller="open-loop"
):
    """A stepped run on flat ground driven by `route` (open loop unless `controller`); the
    body's true (t, x, y, yaw, z), the number of feet touching the ground and the gate's cuts
    so far (steps and velocities) at 10 Hz, the runtime and the summary (every command
    audited: none unsafe)."""
    scenario = load_scenario(CONFIGS / "flat.yaml")
    scenario = scenario.model_copy(update={"faults": list(faults)})
    if gait is not None:
        scenario = scenario.model_copy(
            update={"cpg": scenario.cpg.model_copy(update={"gait": gait})}
        )
    for key, value in (("physics", physics), ("sensors", sensors)):
        if value is not None:
            scenario = scenario.model_copy(
                update={"sim": scenario.sim.model_copy(update={key: value})}
            )
    backend = make_sim(scenario, 0)
    audit = CommandAudit(backend.drivers.actuators, scenario)
    trace = []
    held = []  # the runtime, once made

    def sample(t_s):
        pos, quat = backend.observer.body_pose()
        feet = int(backend.world._in_contact.sum())
        counts = held[0].gait.gate.counts
        cuts = counts.step_limited + counts.velocity_limited
        trace.append((t_s, pos[0], pos[1], yaw_of(quat), pos[2], feet, cuts))

    source = backend.world.faults.wrap_teleop(ScriptedRoute(route), lambda: backend.world.time_s)
    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        controller,
        0,
        progress=False,
        wrap_task=after_task("supervisor", sample),
        teleop=source,
    )
    held.append(runtime)
    runtime.judge = judge(runtime.scenario)
    summary = runtime.run_stepped(duration_s, backend.world.step_to)
    assert audit.counts.unsafe == 0
    t = np.array(trace)
    t[:, 3] = np.unwrap(t[:, 3])
    return t, runtime, summary


def at(trace, t_s, col):
    return float(np.interp(t_s, trace[:, 0], trace[:, col]))


def test_a_scripted_route_with_turns_is_followed():
    """Straight, left, straight, right, straight. Each leg takes a new stride at its next
    lift-off, so a turn goes on for up to a cycle (6.3 s) after its command ends: it is judged
    7 s later. Stated tolerance: each turn within 30 % of the commanded angle, straight
    segments (from 7 s after a turn) within 3 deg of their heading, no fall, no command-gate
    intervention."""
    rate = 0.015
    route = [
        RouteStep(at_s=0),
        RouteStep(at_s=6 + S, turn_rad_s=rate),
        RouteStep(at_s=21 + S),
        RouteStep(at_s=33 + S, turn_rad_s=-rate),
        RouteStep(at_s=48 + S),
    ]
    trace, runtime, summary = drive(route, 60.0 + S)
    left = at(trace, 28 + S, 3) - at(trace, 6 + S, 3)
    right = at(trace, 55 + S, 3) - at(trace, 33 + S, 3)
    print(f"turned {math.degrees(left):.1f} and {math.degrees(right):.1f} deg of 12.9")
    assert left == pytest.approx(rate * 15, rel=0.3) and right == pytest.approx(-rate * 15, rel=0.3)
    for a, b in ((3.5, 6), (28, 33), (55, 60)):
        a, b = a + S, b + S
        assert abs(at(trace, b, 3) - at(trace, a, 3)) < math.radians(3), (a, b)
    assert not summary["fell"] and summary["distance_m"] > 0.8
    assert summary["step_limited"] == 0 and summary["velocity_limited"] == 0


def test_an_expired_command_holds_and_a_fresh_one_walks_on():
    """The link goes quiet 13-16 s (teleop_loss): within expiry + one check the teleop watchdog
    trips and the robot holds where it is; with the next fresh command it walks on."""
    route = [RouteStep(at_s=0)]
    fault = FaultSpec(kind="teleop_loss", start_s=8.0 + S, duration_s=3.0)
    trace, runtime, summary = drive(route, 16.0 + S, faults=[fault])
    events = [e for e in runtime.watchdogs.events if e.watchdog == "teleop"]
    assert events[0].tripped and 8.5 + S <= events[0].time_s <= 8.5 + S + 0.15
    assert not events[1].tripped and 11.0 + S <= events[1].time_s <= 11.15 + S
    held = at(trace, 10.9 + S, 1) - at(trace, 8.7 + S, 1)
    assert abs(held) < 0.01  # stood still (walking: 9 cm): no stale command replayed
    assert at(trace, 16 + S, 1) - at(trace, 11.2 + S, 1) > 0.1  # walked on
    (entry,) = summary["faults"]
    assert entry["handled"] is True and entry["reacted_s"] - 8.0 - S <= entry["deadline_s"]


def test_only_the_newest_fresh_command_counts():
    cmd = TeleopCommand(stamp_s=10.0, speed=0.5)
    assert effective(cmd, 10.4, 0.5) == (cmd, False)
    assert effective(cmd, 10.6, 0.5) == (HOLD, True)  # stale: hold, never replay it
    assert effective(None, 1.0, 0.5) == (HOLD, False)  # nothing yet: stand
    fast, said = clamped(TeleopCommand(stamp_s=0.0, speed=3.0, body_height_m=-0.2))
    assert fast.speed == 1.5 and fast.body_height_m == -0.05 and len(said) == 2
    for bad in ("gallop", "Wave"):
        with pytest.raises(ValueError, match=f"teleop gait '{bad}'"):
            TeleopCommand(stamp_s=0.0, gait=bad)
    route = ScriptedRoute([RouteStep(at_s=0, speed=0.5), RouteStep(at_s=5, silent=True)])
    assert route.latest(4.0).stamp_s == 4.0  # a script is fresh while it speaks
    assert route.latest(9.0).stamp_s == 4.0  # then its newest stays the newest: it expires


def test_speed_scales_the_cpg_frequency():
    route = [RouteStep(at_s=0, speed=1.5)]
    trace, runtime, summary = drive(route, 12.0 + S)
    assert runtime.gait.gains.omega0_rad_s == pytest.approx(1.5 * runtime.scenario.cpg.omega0_rad_s)
    slow, _, _ = drive([RouteStep(at_s=0, speed=0.75)], 12.0 + S)
    fast_d = at(trace, 12 + S, 1) - at(trace, 4 + S, 1)
    slow_d = at(slow, 12 + S, 1) - at(slow, 4 + S, 1)
    assert fast_d > 1.5 * slow_d  # 1.5 against 0.75 of the nominal speed


@pytest.mark.parametrize(
    "start, gait", [("tripod", "tetrapod"), ("tripod", "wave"), ("wave", "tripod")]
)
def test_a_gait_switch_mid_walk_locks_to_the_new_gait_smoothly(start, gait):
    """`start` -> `gait` at 13 s: the lags and the duty factor ramp from the next touchdown; by
    the end the oscillators hold the new gait's phase differences and the robot stands on the
    new gait's number of feet (3 tripod, 4 tetrapod, 5 wave), with no fall and nothing for the
    command gate to cut."""
    from daisy_runtime.core.cpg import phase_error
    from daisy_runtime.core.gaits import duty_factor, phase_matrix

    trace, runtime, summary = drive(
        [RouteStep(at_s=0), RouteStep(at_s=8 + S, gait=gait)], 30.0 + S, gait=start
    )
    gait_task = runtime.gait
    assert gait_task.gait_name == gait and gait_task._gait_ramp is None
    assert gait_task.gains.duty == duty_factor(gait)
    err = phase_error(gait_task.last_output.phase, phase_matrix(gait), duty_factor(gait))
    assert np.max(np.abs(err)) < 0.2, np.round(err, 2)
    walking = (trace[:, 0] > 22.0 + S) & (trace[:, 0] < 30.0 + S)  # not the sit-down after
    feet = trace[walking, 5]
    down = {"tripod": 3, "tetrapod": 4, "wave": 5}[gait]
    assert np.mean(feet >= down) > 0.9 and feet.min() >= down - 1, np.bincount(feet.astype(int))
    assert not summary["fell"]
    assert summary["step_limited"] == 0 and summary["velocity_limited"] == 0


class MobileIoDouble:
    """hebi's MobileIO as the app would drive it: buttons 1-8, axes 1-8, layout calls kept."""

    def __init__(self):
        self.buttons = dict.fromkeys(range(1, 9), 0)
        self.axes = dict.fromkeys(range(1, 9), 0.0)
        self.calls = []
        self.online = True

    def update(self, timeout_ms=None):
        return self.online

    def get_button_state(self, i):
        return bool(self.buttons[i])

    def get_axis_state(self, i):
        return self.axes[i]

    def __getattr__(self, name):  # resetUI, set_button_mode, set_*_label, set_snap, ...
        if name.startswith(("set_", "reset")):
            return lambda *a, **k: self.calls.append((name, *a))
        raise AttributeError(name)


def test_mobile_io_sets_its_layout_and_maps_buttons_and_sliders():
    from daisy_runtime.config import MobileIoConfig
    from daisy_runtime.core.steering import SteeringLimits
    from daisy_runtime.drivers.mobile_io import MobileIoTeleop

    now = [1.0]
    app = MobileIoDouble()
    limits = lambda speed: SteeringLimits(  # noqa: E731
        0.04 * speed, 0.02 * speed, (0.04 * speed,) * 6, (0.5,) * 6
    )
    mobile = MobileIoTeleop(MobileIoConfig(), clock=lambda: now[0], limits=limits, device=app)
    assert mobile.connect() is None
    assert ("set_button_mode", 1, 1) in app.calls  # walk is a toggle
    for stick in (1, 7, 8):  # turn, sideways, forward: the sticks spring back
        assert ("set_snap", stick, 0.0) in app.calls
    labels = {c[1]: c[2] for c in app.calls if c[0] == "set_button_label"}
    assert labels == {1: "walk", 3: "tripod", 4: "tetrapod", 5: "wave", 8: "stop"}
    axes = {c[1]: c[2] for c in app.calls if c[0] == "set_axis_label"}
    assert axes == {1: "turn", 8: "forward", 7: "sideways", 4: "speed", 3: "height"}
    assert mobile.latest(1.0) is None  # nothing from the app yet
    # full speed slider, right stick fully up and right, left stick fully right
    app.buttons[1], app.axes[4], app.axes[8], app.axes[7], app.axes[1] = 1, 1.0, 1.0, 1.0, 1.0
    app.axes[3], app.buttons[4] = 0.5, 1
    assert mobile.poll()
    first = mobile.latest(1.0)
    assert first.forward_mps == 0.0 and first.turn_rad_s == 0.0  # smoothed: no jump at once
    for _ in range(10):  # the sticks held for 3 s: at the full limits (within 1e-4)
        now[0] += 0.3
        mobile.poll()
    cmd = mobile.latest(now[0])
    assert cmd.walk and cmd.speed == 1.5 and cmd.body_height_m == pytest.approx(0.025)
    assert cmd.forward_mps == pytest.approx(0.06, rel=1e-3)  # up: forward, full = the limit
    assert cmd.sideways_mps == pytest.approx(-0.03, rel=1e-3)  # right: to the right
    assert cmd.turn_rad_s == pytest.approx(-0.06 / 0.5, rel=1e-3)  # right: a right turn
    assert cmd.gait == "tetrapod" and cmd.stamp_s == now[0]
    app.buttons[4], app.buttons[5] = 0, 1  # a gait button is momentary: the choice stays
    mobile.poll()
    assert mobile.latest(1.0).gait == "wave"
    app.buttons[5] = 0
    mobile.poll()
    assert mobile.latest(1.0).gait == "wave"
    app.buttons[8] = 1  # stop
    now[0] = 2.0
    mobile.poll()
    assert not mobile.latest(2.0).walk
    app.online, now[0] = False, 3.0  # the phone went quiet: nothing new is stamped
    assert not mobile.poll()
    assert effective(mobile.latest(3.0), 3.0, 0.5)[1]  # expired: the runtime holds


def test_mobile_io_not_found_is_a_clear_start_up_failure(monkeypatch):
    import hebi

    from daisy_runtime.config import MobileIoConfig
    from daisy_runtime.drivers.mobile_io import MobileIoTeleop

    monkeypatch.setattr(hebi.util, "create_mobile_io", lambda lookup, family, name: None)
    mobile = MobileIoTeleop(
        MobileIoConfig(family="Daisy", name="phone", lookup_timeout_s=0.3),
        clock=lambda: 0.0,
        limits=lambda speed: None,
    )
    assert "no Mobile IO 'Daisy/phone' found within 0.3 s" in mobile.connect()


def test_keyboard_keys_and_heartbeat():
    from daisy_runtime.runtime.teleop import KeyboardTeleop

    keys = KeyboardTeleop()
    assert keys.latest(0.0) is None
    keys.heartbeat(1.0)
    assert not keys.latest(1.0).walk  # it starts standing: space walks
    for k in " wwa":
        keys.on_key(k, 2.0)
    cmd = keys.latest(2.0)
    assert cmd.walk and cmd.speed == 1.5 and cmd.turn_rad_s == pytest.approx(0.02)
    for k in "kkjq":  # backward, sideways left, then straight again
        keys.on_key(k, 2.01)
    assert keys.latest(2.01).forward_mps == pytest.approx(-0.02)
    assert keys.latest(2.01).sideways_mps == 0.0 and keys.latest(2.01).turn_rad_s == 0.0
    keys.on_key("o", 2.02)
    assert keys.latest(2.02).forward_mps is None  # as fast as the turn leaves
    keys.on_key("3", 2.05)
    assert keys.latest(2.05).gait == "wave"
    keys.on_key("2", 2.1)
    keys.on_key("q", 2.2)
    assert keys.latest(2.2).gait == "tetrapod" and keys.latest(2.2).turn_rad_s == 0.0
    keys.on_key("z", 5.0)  # not a key: nothing changes, not even the stamp
    assert effective(keys.latest(5.0), 5.0, 0.5)[1]  # no heartbeat since 2.2: hold


def test_the_command_line_takes_a_teleop_source(tmp_path, capsys):
    import json

    from daisy_runtime.apps.cli import main

    code = main(
        [
            "--sim",
            "--headless",
            "--config",
            str(CONFIGS / "flat.yaml"),
            "--teleop",
            "keyboard",
            "--duration",
            "1",
        ]
    )
    assert code == 2 and "needs a terminal" in capsys.readouterr().err  # pytest's stdin
    text = (
        (CONFIGS / "flat.yaml")
        .read_text()
        .replace("robot: daisy.yaml", f"robot: {CONFIGS / 'daisy.yaml'}")
    )
    text += "\nteleop:\n  source: scripted\n  route:\n    - {at_s: 0, speed: 1.5}\n"
    config = tmp_path / "route.yaml"
    config.write_text(text)
    summary = tmp_path / "s.json"
    assert (
        main(
            [
                "--sim",
                "--headless",
                "--config",
                str(config),
                "--duration",
                "10",
                "--summary",
                str(summary),
            ]
        )
        == 0
    )
    fast = json.loads(summary.read_text())["distance_m"]
    assert (
        main(
            [
                "--sim",
                "--headless",
                "--config",
                str(config),
                "--duration",
                "10",
                "--teleop",
                "none",
                "--summary",
                str(summary),
            ]
        )
        == 0
    )
    assert fast > 1.3 * json.loads(summary.read_text())["distance_m"]  # 1.5 x the speed


def test_body_height_follows_the_command_at_its_rate():
    """-4 cm from 11 s (ramped at 2 cm/s), back at 17 s: the body's height above the ground
    follows within 1 cm once it got there, and nothing falls or is cut by the gate."""
    route = [
        RouteStep(at_s=0),
        RouteStep(at_s=6 + S, body_height_m=-0.04),
        RouteStep(at_s=12 + S, body_height_m=0.0),
    ]
    h, _, summary = drive(route, 17.0 + S)
    z = lambda t0, t1: h[(h[:, 0] >= t0 + S) & (h[:, 0] <= t1 + S), 4].mean()  # noqa: E731
    before, low, back = z(4, 6), z(9, 12), z(15, 17)
    assert low - before == pytest.approx(-0.04, abs=0.01)
    assert back - before == pytest.approx(0.0, abs=0.01)
    assert not summary["fell"] and summary["step_limited"] == 0
    assert summary["velocity_limited"] == 0


@pytest.mark.wallclock
def test_keyboard_teleop_in_a_terminal(tmp_path):
    """daisy-run --sim --realtime --teleop keyboard on a pseudo-terminal: it stands until
    space, walks (faster after w), and the e-stop key sits it down before the duration ends."""
    import json
    import os
    import pty
    import select
    import sys
    import time

    summary = tmp_path / "kb.json"
    pid, fd = pty.fork()
    if pid == 0:  # the child: daisy-run in the terminal
        os.environ["MUJOCO_GL"] = "egl"
        os.execv(
            sys.executable,
            [
                sys.executable,
                "-m",
                "daisy_runtime.apps.cli",
                "--sim",
                "--realtime",
                "--duration",
                "60",
                "--teleop",
                "keyboard",
                "--config",
                str(CONFIGS / "flat.yaml"),
                "--summary",
                str(summary),
            ],
        )
    out = b""

    def pump(seconds):
        nonlocal out
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            ready, _, _ = select.select([fd], [], [], 0.1)
            if ready:
                try:
                    out += os.read(fd, 4096)
                except OSError:
                    return

    try:
        pump(8.0)
        os.write(fd, b" w")  # walk, a little faster
        pump(8.0)
        os.write(fd, b"x")  # the e-stop key
        pump(10.0)
    finally:
        _, status = os.waitpid(pid, 0)
    assert os.WEXITSTATUS(status) == 0, out.decode(errors="ignore")[-2000:]
    s = json.loads(summary.read_text())
    assert s["distance_m"] > 0.1 and s["sim_time_s"] < 40.0  # walked, then stopped by the key
    assert not s["fell"]
