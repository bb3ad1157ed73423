"""Run log placement, the disk quota and the sidecars (daisy_runtime.telemetry.run_logs)."""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from pathlib import Path

import pytest

from daisy_runtime.telemetry.run_logs import (
    config_hash,
    default_log_directory,
    enforce_quota,
    new_run_log,
    sidecar_paths,
    write_sidecars,
)

NOW = 1709642096.0  # 2024-03-05T12:34:56Z


def make_run(directory: Path, name: str, size: int, mtime: float, sidecar_size: int = 0) -> Path:
    """A run log of `size` bytes with mtime `mtime`, and sidecars of `sidecar_size` bytes each."""
    path = directory / name
    path.write_bytes(b"x" * size)
    os.utime(path, (mtime, mtime))
    if sidecar_size:
        for sidecar in sidecar_paths(path):
            sidecar.write_bytes(b"s" * sidecar_size)
    return path


@pytest.fixture
def checkout(tmp_path, monkeypatch):
    """The working directory is a checkout; HOME is elsewhere."""
    cwd = tmp_path / "checkout"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    return cwd


def test_default_directory_honours_xdg_state_home(tmp_path, checkout, monkeypatch):
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    assert default_log_directory() == tmp_path / "state" / "daisy-runtime" / "logs"


@pytest.mark.parametrize("xdg", [None, "", "relative/state"])
def test_default_directory_falls_back_to_home_local_state(tmp_path, checkout, monkeypatch, xdg):
    if xdg is None:
        monkeypatch.delenv("XDG_STATE_HOME", raising=False)
    else:
        monkeypatch.setenv("XDG_STATE_HOME", xdg)
    directory = default_log_directory()
    assert directory == tmp_path / "home" / ".local" / "state" / "daisy-runtime" / "logs"
    assert directory.is_absolute()
    assert not directory.resolve().is_relative_to(checkout.resolve())


def test_default_directory_refuses_a_relative_home(checkout, monkeypatch):
    monkeypatch.delenv("XDG_STATE_HOME", raising=False)
    monkeypatch.setenv("HOME", "home")  # relative: would resolve inside the checkout
    with pytest.raises(RuntimeError):
        default_log_directory()


@pytest.fixture
def local_time_not_utc(monkeypatch):
    """Local time 5 h behind UTC (a POSIX TZ string: no tz database needed)."""
    monkeypatch.setenv("TZ", "XST+05")
    time.tzset()
    yield
    monkeypatch.undo()
    time.tzset()


@pytest.mark.usefixtures("local_time_not_utc")
def test_new_run_log_names_the_run_and_never_returns_an_existing_file(tmp_path):
    directory = tmp_path / "a" / "logs"
    first = new_run_log(directory, "stairs", "sim", now=NOW)
    assert directory.is_dir()
    assert first == directory / "daisy-sim-stairs-20240305T123456Z.mcap"
    assert not first.exists()
    first.touch()  # a run started in the same second
    second = new_run_log(directory, "stairs", "sim", now=NOW)
    assert second == directory / "daisy-sim-stairs-20240305T123456Z-2.mcap"
    second.touch()
    third = new_run_log(directory, "stairs", "sim", now=NOW)
    assert third.name == "daisy-sim-stairs-20240305T123456Z-3.mcap"
    assert not third.exists()


def test_quota_removes_oldest_runs_with_sidecars_never_keep_nor_foreign_files(tmp_path, caplog):
    keep = make_run(tmp_path, "daisy-robot-flat-1.mcap", 100, mtime=1000)  # oldest, but running
    old = make_run(tmp_path, "daisy-sim-flat-2.mcap", 111, mtime=2000, sidecar_size=50)
    mid = make_run(tmp_path, "daisy-sim-flat-3.mcap", 100, mtime=3000, sidecar_size=50)
    new = make_run(tmp_path, "daisy-sim-flat-4.mcap", 100, mtime=4000)
    foreign = [
        make_run(tmp_path, name, 5000, mtime=10)
        for name in ("notes.mcap", "daisy-notes.txt", "daisy-sim-flat-0.summary.json")
    ]
    # run logs: 100 + 211 + 200 + 100 = 611 bytes; without the sidecars only `old` would go
    with caplog.at_level(logging.WARNING, logger="daisy_runtime.telemetry.run_logs"):
        removed = enforce_quota(tmp_path, 350, keep=keep)
    assert removed == [old, *sidecar_paths(old), mid, *sidecar_paths(mid)]
    assert not any(p.exists() for p in removed)
    assert keep.exists() and new.exists() and all(p.exists() for p in foreign)
    assert any(
        old.name in r.getMessage() and "111" in r.getMessage() and "350" in r.getMessage()
        for r in caplog.records
    )
    assert not any("cannot" in r.getMessage() for r in caplog.records)


def test_quota_breaks_mtime_ties_by_name(tmp_path):
    b = make_run(tmp_path, "daisy-sim-flat-b.mcap", 100, mtime=1000)
    a = make_run(tmp_path, "daisy-sim-flat-a.mcap", 100, mtime=1000)
    assert enforce_quota(tmp_path, 150, keep=None) == [a]
    assert b.exists()


def test_quota_stops_when_only_keep_remains_and_says_so_once(tmp_path, caplog):
    keep = make_run(tmp_path, "daisy-robot-flat-2.mcap", 500, mtime=2000, sidecar_size=10)
    old = make_run(tmp_path, "daisy-robot-flat-1.mcap", 100, mtime=1000)
    with caplog.at_level(logging.WARNING, logger="daisy_runtime.telemetry.run_logs"):
        removed = enforce_quota(tmp_path, 100, keep=keep)
    assert removed == [old]
    assert keep.exists() and all(p.exists() for p in sidecar_paths(keep))
    assert sum("cannot" in r.getMessage() for r in caplog.records) == 1


def test_quota_already_met_removes_nothing(tmp_path, caplog):
    runs = [
        make_run(tmp_path, f"daisy-sim-flat-{i}.mcap", 100, mtime=1000 + i, sidecar_size=10)
        for i in range(3)
    ]
    with caplog.at_level(logging.WARNING, logger="daisy_runtime.telemetry.run_logs"):
        assert enforce_quota(tmp_path, 360, keep=None) == []  # exactly at the quota
    assert all(p.exists() for run in runs for p in (run, *sidecar_paths(run)))
    assert not caplog.records


def test_sidecars_carry_the_config_hash_and_round_trip_the_summary(tmp_path):
    log_path = tmp_path / "daisy-sim-stairs-20240305T123456Z.mcap"
    summary = {"distance_m": 1.25, "falls": 0, "gait": "tripod", "legs": [1, 2, 3]}
    config = 'scenario:\n  name: stairs\n  note: "höhe"\n'
    summary_path, config_path = write_sidecars(log_path, dict(summary), config)
    assert (summary_path.name, config_path.name) == (
        "daisy-sim-stairs-20240305T123456Z.summary.json",
        "daisy-sim-stairs-20240305T123456Z.config.yaml",
    )
    expected = hashlib.sha256(config.encode("utf-8")).hexdigest()
    assert config_hash(config) == expected
    written = json.loads(summary_path.read_text(encoding="utf-8"))
    assert written.pop("config_sha256") == expected
    assert written == summary
    first, rest = config_path.read_bytes().decode("utf-8").split("\n", 1)
    assert first == f"# sha256: {expected}"
    assert rest == config
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [summary_path.name, config_path.name]
    )  # no temporary files left behind
