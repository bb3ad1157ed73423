"""What a `daisy-run` run leaves behind: its summary, its telemetry log and live view, and
the line it prints at the end."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import yaml

from daisy_runtime.apps.exit_codes import EXIT_BAD_CONFIG, EXIT_CHECK_FAILED
from daisy_runtime.config import Robot, Scenario


def resolved_yaml(cfg: Scenario | Robot) -> str:
    """The whole configuration after validation and defaults, as YAML."""
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False, default_flow_style=None)


def robot_log_path(args: argparse.Namespace, scenario: Scenario, mode: str):
    """The robot's and the rehearsal's telemetry log: --log, else a new file per run in
    telemetry.directory (default: the user's state directory, never the checkout), the oldest
    runs removed beyond telemetry.quota_mb; or the exit status when --log exists."""
    from daisy_runtime.telemetry.run_logs import default_log_directory, enforce_quota, new_run_log

    if args.log is not None:
        if args.log.exists():
            print(
                f"daisy-run: --log {args.log}: the file exists (logs are never overwritten)",
                file=sys.stderr,
            )
            return EXIT_BAD_CONFIG
        return args.log
    directory = scenario.telemetry.directory
    directory = default_log_directory() if directory is None else Path(directory)
    path = new_run_log(directory, scenario.scenario.name, mode)
    enforce_quota(directory, int(scenario.telemetry.quota_mb * 1e6), keep=path)
    return path


def write_summary(
    args: argparse.Namespace, summary: dict, scenario: Scenario, log_file: Path | None
) -> None:
    """The summary to --summary, and beside the run's log with the resolved config's hash."""
    if args.summary is not None:
        args.summary.parent.mkdir(parents=True, exist_ok=True)
        args.summary.write_text(json.dumps(summary, indent=2) + "\n")
    if log_file is not None and log_file.exists():
        from daisy_runtime.telemetry.run_logs import write_sidecars

        write_sidecars(log_file, summary, resolved_yaml(scenario))


def log_path(args: argparse.Namespace, scenario: Scenario) -> Path | None:
    """--log, else telemetry.directory with a timestamped name, else None."""
    if args.log is not None:
        return args.log
    directory = scenario.telemetry.directory
    if directory is None:
        return None
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    return Path(directory) / f"daisy-{scenario.scenario.name}-{stamp}.mcap"


def make_telemetry(
    args: argparse.Namespace, scenario: Scenario, seed: int, path: Path | None = None
):
    """The run's Telemetry (None without --log, --live or telemetry.directory), or the exit
    status when it cannot be set up (a log that exists, a port in use): nothing has started.
    path: the log to write (default: `log_path`)."""
    path = log_path(args, scenario) if path is None else path
    if path is None and not args.live:
        return None
    if path is not None and path.exists():
        print(
            f"daisy-run: --log {path}: the file exists (logs are never overwritten)",
            file=sys.stderr,
        )
        return EXIT_BAD_CONFIG
    from daisy_runtime.telemetry.telemetry import Telemetry
    from daisy_runtime.telemetry.telemetry_mcap import LIVE_HOST, FoxgloveSink

    cfg = scenario.telemetry
    try:
        sink = FoxgloveSink(
            scenario,
            args.controller,
            seed,
            path=path,
            live=args.live,
            live_host=args.live_host or LIVE_HOST,
            live_port=cfg.live_port,
        )
    except (OSError, RuntimeError) as exc:
        print(f"daisy-run: telemetry could not start: {exc}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    if sink.live_port is not None:
        print(
            f"daisy-run: live view on ws://{args.live_host or LIVE_HOST}:{sink.live_port} "
            "(Foxglove: open connection, Foxglove WebSocket)",
            file=sys.stderr,
        )
    if path is not None:
        print(f"daisy-run: logging to {path}", file=sys.stderr)
    return Telemetry(sink, queue_size=cfg.queue_size)


def report(summary: dict, where: str) -> None:
    """The run's one line on stdout."""
    print(
        f"{summary['scenario']}: {summary['distance_m']:.3f} m in {summary['sim_time_s']:.1f} s "
        f"{where} ({summary['real_time_factor']}x real time), fell={summary['fell']}, "
        f"success={summary['success']}, failed footholds={summary['failed_footholds']}"
    )
