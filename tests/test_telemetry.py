"""Telemetry: MCAP logs of a sim run at the task rates, a log that survives kill -9, a full
queue that drops instead of stalling, replay, and the live view on localhost."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from daisy_runtime.apps.cli import main
from daisy_runtime.config import load_scenario
from daisy_runtime.telemetry import replay
from daisy_runtime.telemetry.telemetry import Telemetry

from .conftest import CONFIGS

# channel: (the rate it must have, Hz; its schema)
EXPECTED = {
    "/config": (None, "daisy.Config"),
    "/joints/command": (50.0, "daisy.Joints"),
    "/joints/feedback": (50.0, "daisy.Joints"),
    "/cpg": (50.0, "daisy.Cpg"),
    "/imu": (50.0, "daisy.Imu"),
    "/odometry": (10.0, "daisy.Odometry"),
    "/tf": (10.0, "foxglove.FrameTransforms"),
    "/footholds": (10.0, "foxglove.SceneUpdate"),
    "/map/elevation": (2.0, "foxglove.Grid"),
    "/map/potential": (2.0, "foxglove.Grid"),
    "/depth/points": (1.0, "foxglove.PointCloud"),
    "/scheduler": (1.0, "daisy.Scheduler"),
    "/gate": (None, "daisy.Gate"),
}


@pytest.fixture(scope="module")
def logged(tmp_path_factory):
    """A 20 s adaptive run on the box field, logged; its summary."""
    out = tmp_path_factory.mktemp("log")
    path, summary = out / "run.mcap", out / "summary.json"
    args = [
        "--sim",
        "--headless",
        "--config",
        str(CONFIGS / "obstacles.yaml"),
        "--duration",
        "20",
        "--controller",
        "adaptive",
        "--seed",
        "1",
        "--log",
        str(path),
        "--summary",
        str(summary),
    ]
    assert main(args) == 0
    return path, json.loads(summary.read_text())


def test_a_20s_log_has_every_channel_at_its_task_rate(logged):
    path, summary = logged
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        s = reader.get_summary()
        by_topic = {ch.topic: ch for ch in s.channels.values()}
        counts = {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()}
        assert set(EXPECTED) <= set(counts), set(EXPECTED) - set(counts)
        times: dict[str, list[int]] = {}
        for _, channel, message in reader.iter_messages():
            times.setdefault(channel.topic, []).append(message.log_time)
        grid = next(m for _, _, _, m in reader.iter_decoded_messages(topics=["/map/elevation"]))
    for topic, (rate, schema) in EXPECTED.items():
        assert s.schemas[by_topic[topic].schema_id].name == schema, topic
        if rate is None:
            continue
        t = np.array(times[topic]) / 1e9
        measured = (len(t) - 1) / (t[-1] - t[0])
        assert measured == pytest.approx(rate, rel=0.02), (topic, measured)
    assert counts["/config"] == 1
    # every 50 Hz tick of the run is in the log but the first (no feedback yet: it sent
    # nothing), each with its command; none dropped
    assert counts["/cpg"] == summary["loops"]["cpg"]["ticks"] - 1 == counts["/joints/command"]
    assert summary["telemetry"]["dropped"] == 0 and summary["telemetry"]["failed"] == 0
    # the elevation map as a Grid: the map's 3 m at 5 cm, float32 heights
    assert grid.column_count == 60 and grid.cell_size.x == pytest.approx(0.05)
    assert len(grid.data) == 60 * 60 * 4


def test_replay_summarises_the_run_and_plots_it(logged, tmp_path, capsys):
    path, summary = logged
    assert (
        replay.main([str(path), "--plot", str(tmp_path), "--json", str(tmp_path / "s.json")]) == 0
    )
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["truncated"] is None and s["controller"] == "adaptive" and s["seed"] == 1
    assert s["scenario"] == "obstacles"
    assert s["duration_s"] == pytest.approx(summary["sim_time_s"], abs=0.1)
    assert s["topics"]["/cpg"]["rate_hz"] == pytest.approx(50.0, rel=0.01)
    gate = {
        k: summary[k]
        for k in ("nan_commands", "limit_violations", "step_limited", "velocity_limited")
    }
    assert s["gate"] == gate  # the log's last gate record is the run's count
    printed = capsys.readouterr().out
    assert "/joints/command" in printed and "watchdog events: 0" in printed
    for name in ("joint_tracking", "phases", "attitude", "footholds"):
        assert (tmp_path / f"{name}.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.wallclock
def test_a_log_survives_kill_9_to_within_a_second(tmp_path):
    """The real-time sim logging, killed with SIGKILL: the file reads back (to its last
    complete chunk) up to within a second of the kill."""
    path = tmp_path / "killed.mcap"
    env = dict(os.environ, MUJOCO_GL="egl")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "daisy_runtime.apps.cli",
            "--sim",
            "--realtime",
            "--duration",
            "60",
            "--config",
            str(CONFIGS / "flat.yaml"),
            "--log",
            str(path),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:  # until the log holds 3 s of 50 Hz ticks
            time.sleep(0.5)
            if path.exists() and path.stat().st_size > 0:
                t = replay.read(path, {"/cpg"}).times("/cpg")
                if len(t) and t[-1] - t[0] > 3.0:
                    break
        else:
            pytest.fail("the logging run did not get going")
        time.sleep(1.3)  # off any flush boundary
        killed_at = time.time()
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        proc.kill()
    log = replay.read(path)
    assert log.truncated is not None  # never closed: read to its last complete chunk
    last = max(t for msgs in log.messages.values() for t, _ in msgs)
    assert killed_at - last < 1.0, killed_at - last
    assert log.json("/config") and len(log.messages["/cpg"]) > 150


class _Stalled:
    """A sink whose disk hangs until `release` is set."""

    def __init__(self):
        self.release = threading.Event()
        self.written = []

    def write(self, topic, t_s, payload):
        self.release.wait()
        self.written.append((topic, t_s))

    def flush(self):
        pass

    def close(self):
        pass


def test_a_full_queue_drops_and_counts_and_never_stalls_the_producer():
    sink = _Stalled()
    telemetry = Telemetry(sink, queue_size=100)
    telemetry.start()
    done = threading.Event()

    def produce():
        for k in range(1000):
            telemetry.put("/cpg", k * 0.02, k)
        done.set()

    threading.Thread(target=produce, daemon=True).start()
    assert done.wait(5.0), "put() blocked on a stalled sink"
    stats = telemetry.stats
    assert stats.dropped >= 1000 - 101 and stats.queued + stats.dropped == 1000
    sink.release.set()
    telemetry.stop()
    assert len(sink.written) == stats.queued == stats.written  # what was kept, all written
    kept = [t for _, t in sink.written]
    assert kept == sorted(kept)  # in order


def test_the_live_view_serves_on_localhost_only_by_default():
    from daisy_runtime.telemetry.telemetry_mcap import FoxgloveSink

    scenario = load_scenario(CONFIGS / "flat.yaml")
    sink = FoxgloveSink(scenario, "open-loop", 0, live=True, live_port=0)
    try:
        port = sink.live_port
        assert port
        with socket.create_connection(("127.0.0.1", port), timeout=2):
            pass
        assert _listening_on(port) == {"127.0.0.1"}  # not 0.0.0.0: nobody else's to watch
    finally:
        sink.close()


def _listening_on(port: int) -> set[str]:
    """The IPv4 addresses a TCP socket listens on at `port` (Linux /proc/net/tcp)."""
    out = set()
    for line in open("/proc/net/tcp").read().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        address, hex_port = local.split(":")
        if state == "0A" and int(hex_port, 16) == port:
            out.add(socket.inet_ntoa(bytes.fromhex(address)[::-1]))
    return out


def test_logs_are_never_overwritten(tmp_path, capsys):
    path = tmp_path / "exists.mcap"
    path.write_bytes(b"x")
    code = main(
        [
            "--sim",
            "--headless",
            "--config",
            str(CONFIGS / "flat.yaml"),
            "--duration",
            "1",
            "--log",
            str(path),
        ]
    )
    assert code == 2
    assert "the file exists" in capsys.readouterr().err and path.read_bytes() == b"x"


def test_the_config_directory_gives_timestamped_logs(tmp_path):
    import argparse

    from daisy_runtime.apps.cli_outputs import log_path

    scenario = load_scenario(CONFIGS / "flat.yaml")
    scenario = scenario.model_copy(
        update={
            "telemetry": scenario.telemetry.model_copy(update={"directory": str(tmp_path / "logs")})
        }
    )
    path = log_path(argparse.Namespace(log=None), scenario)
    assert path.parent == tmp_path / "logs"
    assert path.name.startswith("daisy-flat-") and path.suffix == ".mcap"
    assert log_path(argparse.Namespace(log=tmp_path / "x.mcap"), scenario) == tmp_path / "x.mcap"


def test_replay_refuses_what_is_not_mcap(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    assert replay.main([str(bad)]) == 2
    assert "not a readable MCAP file" in capsys.readouterr().err


def test_the_viewer_draws_predicted_and_corrected_footholds():
    """--viewer's overlay, on an MjvScene (no window needed): one sphere per finite foothold,
    predicted red and corrected green, on the mapped ground."""
    import mujoco

    from daisy_runtime.perception.elevation_map import ElevationMap, MapSpec
    from daisy_runtime.perception.mapping import Perception
    from daisy_runtime.sim.launch import FOOTHOLD_RADIUS_M, draw_footholds

    snap = ElevationMap(MapSpec()).snapshot(0.0)
    snap = type(snap)(
        snap.origin_xy_m,
        snap.resolution_m,
        np.full_like(snap.height_m, 0.1),
        np.full_like(snap.height_m, 1e-4),
        0.0,
    )
    nan = [np.nan, np.nan]
    predicted = np.array([[0.5, 0.2], nan, [0.4, -0.2], nan, nan, nan])
    perception = Perception(snapshot=snap, field=None, stamp_s=0.0)
    scn = mujoco.MjvScene(mujoco.MjModel.from_xml_string("<mujoco/>"), maxgeom=50)
    assert draw_footholds(scn, predicted, predicted + [0.03, 0.0], perception) == 4
    pos = np.array([scn.geoms[i].pos for i in range(4)])
    np.testing.assert_allclose(
        pos[:, :2], [[0.5, 0.2], [0.4, -0.2], [0.53, 0.2], [0.43, -0.2]], atol=1e-6
    )
    np.testing.assert_allclose(pos[:, 2], 0.1 + FOOTHOLD_RADIUS_M, atol=1e-6)
    assert scn.geoms[0].rgba[0] > 0.5 and scn.geoms[2].rgba[1] > 0.5  # red, then green
    assert draw_footholds(scn, None, None, perception) == 0  # nothing left from the last frame


def test_the_foxglove_layout_shows_only_channels_the_runtime_logs():
    from daisy_runtime.telemetry.telemetry import TOPICS

    from .conftest import REPO

    layout = json.loads((REPO / "tools" / "foxglove_layout.json").read_text())
    panels = layout["configById"]

    def leaves(node):
        return [node] if isinstance(node, str) else leaves(node["first"]) + leaves(node["second"])

    assert sorted(leaves(layout["layout"])) == sorted(panels)  # every panel placed, no stray id
    used = set()
    for config in panels.values():
        used |= set(config.get("topics", {}))
        used |= {p["value"].split(".")[0] for p in config.get("paths", [])}
        used |= {config["topicPath"]} if "topicPath" in config else set()
    assert used and used <= set(TOPICS), used - set(TOPICS)
