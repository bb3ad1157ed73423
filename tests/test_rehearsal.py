"""`daisy-run --rehearse`: the robot path (HEBI driver, start-up checks, command stream and
lifetime, the robot's watchdogs, the wall clock) against the simulated HEBI network, run as a
user runs it: the command line in a subprocess. Each run takes its simulated seconds of wall
time; together about two and a half minutes of the suite."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from daisy_runtime.telemetry.replay import read

from .conftest import CONFIGS, REPO

# every run here is the robot path on the wall clock
pytestmark = pytest.mark.wallclock

STAIRS = str(CONFIGS / "stairs.yaml")


def rehearse(tmp_path: Path, *args: str, timeout: float = 150.0, config: str = STAIRS):
    """Run `daisy-run --config CONFIG --rehearse ARGS`; (exit status, summary, stdout, stderr,
    log path). Logs go to a temporary state directory, never the user's."""
    summary, log = tmp_path / "s.json", tmp_path / "run.mcap"
    env = {**os.environ, "XDG_STATE_HOME": str(tmp_path / "state"), "MUJOCO_GL": "egl"}
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "daisy_runtime.apps.cli",
            "--config",
            config,
            "--rehearse",
            "--summary",
            str(summary),
            "--log",
            str(log),
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=REPO,
        env=env,
    )
    data = json.loads(summary.read_text()) if summary.exists() else None
    return proc.returncode, data, proc.stdout, proc.stderr, log


def check_names(summary) -> dict[str, bool]:
    return {c["name"]: c["ok"] for c in summary["startup_checks"]}


REQUIRED_CHECKS = {
    "lookup",
    "feedback",
    "mstop",
    "lifetime_lock",
    "temperature",
    "voltage",
    "base_range",
    "zeroing",
    "gains_ack",
    "sensors",
}


def joints(log: Path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(t_s (n,), position (n, 18)) of a logged joint topic."""
    msgs = read(log, {topic}).json(topic)
    return np.array([m["t_s"] for m in msgs]), np.array([m["position_rad"] for m in msgs])


def test_the_stairs_rehearsal_stands_up_cleanly_and_walks(tmp_path, stairs):
    code, s, _, err, log = rehearse(tmp_path, "--go", "--duration", "40")
    assert code == 0, err[-3000:]
    assert s["mode"] == "rehearsal" and s["started"] is True and "REHEARSAL" in err
    assert REQUIRED_CHECKS <= set(check_names(s)) and all(check_names(s).values())
    assert abs(s["standing_height_m"] - stairs.cpg.body_height_m) < 0.02
    assert s["distance_m"] > 0.3 and s["fell"] is False
    assert not [e for e in s["safety_events"] if e["watchdog"] == "tracking"]
    assert s["tracking_max_rad"]["stand_up"] < 0.15, "every joint near its command standing up"
    v_max = stairs.robot.joint_limits.velocity_max_rad_s[0]
    assert s["handover_peak_speed_rad_s"] < v_max, "no snap from standing to walking"
    assert s["commands_sent"] > 150 * 40 and s["led_messages"] >= 2
    assert s["feedback_messages"] >= 0.9 * 40 * stairs.robot.hebi.feedback_rate_hz
    # the 200 Hz stream: a command per feedback message, each 50 Hz command reaching the
    # modules within two base periods of the message it was computed from
    cs, period_ms = s["command_stream"], 1e3 / stairs.robot.hebi.feedback_rate_hz
    assert 0.99 * s["commands_sent"] < cs["interval_ms"]["n"] < s["commands_sent"]  # still sending
    assert abs(cs["interval_ms"]["p50"] - period_ms) < 0.2 * period_ms
    assert cs["latency_ms"]["n"] > 0.8 * 30 * stairs.rates.base_rate_hz
    assert 0.0 < cs["latency_ms"]["p50"] < 2e3 / stairs.rates.base_rate_hz
    sidecar = json.loads(log.with_suffix(".summary.json").read_text())
    assert sidecar["config_sha256"] and log.with_suffix(".config.yaml").exists()


def test_an_mstop_pressed_before_start_up_refuses_and_commands_nothing(tmp_path):
    code, s, _, err, _ = rehearse(tmp_path, "--go", "--fault", "mstop@0:60")
    assert code == 1 and s["started"] is False
    assert "M-stop" in err and check_names(s)["mstop"] is False
    assert "gains_ack" not in check_names(s) and s["commands_sent"] == 0
    net = s["network"]  # what reached the simulated modules
    assert net["motion_messages"] == 0 and net["gains_messages"] == 0


def test_the_lifetime_lock_of_another_program_refuses_naming_modules_and_cause(tmp_path):
    code, s, _, err, _ = rehearse(tmp_path, "--go", "--fault", "lifetime_locked@0:60")
    assert code == 1 and s["started"] is False and s["commands_sent"] == 0
    assert s["network"]["motion_messages"] == s["network"]["gains_messages"] == 0
    assert "L1_J1_base" in err and "HEBI Scope" in err and "demo service" in err


def test_an_mstop_mid_walk_stops_and_resyncs_slowly_and_waits_for_go(tmp_path):
    code, s, _, err, log = rehearse(tmp_path, "--go", "--duration", "23", "--fault", "mstop@15:3")
    assert code == 0, err[-3000:]
    trips = [e for e in s["safety_events"] if e["watchdog"] == "mstop"]
    assert trips[0]["tripped"] and 15.0 <= trips[0]["time_s"] <= 15.15
    release = next(e["time_s"] for e in trips if not e["tripped"])
    walked = [p for p in s["phases"] if p["phase"] == "walk"]
    assert walked and walked[0]["time_s"] < 15.0, "it was walking when pressed"
    assert all(p["time_s"] < 15.0 for p in walked), "nothing walks after the release: no go"
    t_cmd, q_cmd = joints(log, "/joints/command")
    t_fb, q_fb = joints(log, "/joints/feedback")
    after = (t_cmd > release) & (t_cmd < release + 2.0)
    assert after.any()
    first = int(np.flatnonzero(after)[0])
    measured = q_fb[np.searchsorted(t_fb, t_cmd[first], side="right") - 1]  # the same tick's
    assert np.abs(q_cmd[first] - measured).max() < 0.05, "the first command is where it lies"
    steps = np.abs(np.diff(q_cmd[after], axis=0)).max(axis=1) / np.diff(t_cmd[after])
    assert steps.max() < 0.5, "then a ramp from there"
    fb_after = (t_fb > release) & (t_fb < release + 2.0)
    speeds = np.abs(np.diff(q_fb[fb_after], axis=0)) / np.diff(t_fb[fb_after])[:, None]
    assert speeds.max() < 0.5, "no simulated joint faster than 0.5 rad/s"


def test_a_cpu_stall_lets_the_modules_go_and_the_runtime_resyncs(tmp_path, stairs):
    faults = tmp_path / "stall.yaml"
    text = (
        (CONFIGS / "stairs.yaml")
        .read_text()
        .replace("robot: daisy.yaml", f"robot: {CONFIGS / 'daisy.yaml'}")
    )
    faults.write_text(
        text + "\nfaults:\n  - {kind: cpu_stall, start_s: 12.0, params: {stall_s: 0.3}}\n"
    )
    code, s, _, err, log = rehearse(tmp_path, "--go", "--duration", "18", config=str(faults))
    assert code == 0, err[-3000:]
    assert "the modules let go" in err and "fell" in s
    resync = [p for p in s["phases"] if p["phase"] == "resync" and p["time_s"] > 12.0]
    assert resync, "re-synced: commands from where the modules lie, then a stand-up"
    t_cmd, q_cmd = joints(log, "/joints/command")
    t_fb, q_fb = joints(log, "/joints/feedback")
    first = int(np.flatnonzero(t_cmd >= resync[0]["time_s"])[0])
    measured = q_fb[np.searchsorted(t_fb, t_cmd[first], side="right") - 1]  # the same tick's
    assert np.abs(q_cmd[first] - measured).max() < 0.05


def test_the_monitor_sends_nothing_and_shows_the_legs_moving(tmp_path, stairs):
    code, s, out, err, _ = rehearse(tmp_path, "--monitor", "--duration", "5")
    assert code == 0, err[-3000:]
    assert s["commands_sent"] == 0 and s["led_messages"] == 0
    assert s["network"]["messages"] == 0, "the simulated network received nothing at all"
    assert s["feedback_messages"] >= 0.9 * 5 * stairs.robot.hebi.feedback_rate_hz
    rows = [line.split() for line in out.splitlines() if line.strip().startswith("L1 ")]
    base = [float(r[1]) for r in rows]
    assert len(base) >= 40 and max(base) - min(base) > 0.02, "the table follows the legs"


def test_a_lookup_short_of_one_module_is_refused_naming_it(tmp_path):
    t0 = time.monotonic()
    code, s, _, err, _ = rehearse(tmp_path, "--go", "--fault", "module_missing@0")
    assert code == 1 and time.monotonic() - t0 < 15.0 + 10.0  # + the interpreter's start
    assert "missing from 'Daisy' (1): L3_J2_shoulder;" in err


def test_one_leg_moves_and_the_others_get_no_position(tmp_path):
    """Only leg 1's modules receive a position; the others are limp: their shoulders and
    elbows fall under gravity, braked by their motors, and their base joints (vertical axes,
    which gravity does not turn) stay where they are."""
    code, s, _, err, log = rehearse(tmp_path, "--legs", "1", "--duration", "10")
    assert code == 0, err[-3000:]
    names = [f"L1_J{j}" for j in (1, 2, 3)]
    assert [n[:5] for n in s["network"]["position_commanded"]] == names, "leg 1's modules only"
    t_cmd, q_cmd = joints(log, "/joints/command")
    assert np.isfinite(q_cmd[:, :3]).all() and np.isnan(q_cmd[:, 3:]).all()
    t_fb, q_fb = joints(log, "/joints/feedback")
    moved = np.ptp(q_fb, axis=0)
    assert moved[0] > 0.2, "leg 1's base joint sweeps its stroke"
    assert moved[3::3].max() < 0.05, "the other legs' base joints are not driven"


@pytest.mark.parametrize(
    "args", [["--sim", "--hebilog", "x.hebilog"], ["--rehearse", "--hebilog", "x.hebilog"]]
)
def test_hebilog_needs_the_robot(args):
    proc = subprocess.run(
        [sys.executable, "-m", "daisy_runtime.apps.cli", *args],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert proc.returncode == 2 and "--hebilog" in proc.stderr


def test_hebilog_paths_are_checked(tmp_path):
    from daisy_runtime.apps.cli import hebilog_problem

    assert hebilog_problem(tmp_path / "new" / "run.hebilog") is None
    assert hebilog_problem(tmp_path / "run") is None  # HEBI adds .hebilog
    assert "expected a .hebilog" in hebilog_problem(tmp_path / "run.txt")
    (tmp_path / "old.hebilog").write_text("")
    assert "exists" in hebilog_problem(tmp_path / "old")


def test_faults_are_refused_on_the_robot():
    proc = subprocess.run(
        [sys.executable, "-m", "daisy_runtime.apps.cli", "--config", STAIRS, "--fault", "mstop@1"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=REPO,
    )
    assert proc.returncode == 2 and "--rehearse" in proc.stderr
