"""`daisy-run`'s arguments."""

from __future__ import annotations

import argparse
from pathlib import Path

from daisy_runtime.config import DEFAULT_CONFIG


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="daisy-run",
        description="Run the joint-space CPG controller of Sun and Sartoretti on HEBI Daisy.",
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        type=Path,
        default=None,
        help=f"scenario file (default: {DEFAULT_CONFIG.relative_to(DEFAULT_CONFIG.parents[1])})",
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--check-config",
        metavar="FILE",
        type=Path,
        help="validate a scenario or robot file, print the resolved configuration and exit",
    )
    mode.add_argument(
        "--dry-run",
        action="store_true",
        help="integrate the open-loop CPG and elbow IK on the scenario (no robot, no physics) "
        "and report joint ranges, speeds and limit violations",
    )
    mode.add_argument(
        "--sim",
        action="store_true",
        help="run on the MuJoCo simulation of Daisy (fake drivers, same controller code)",
    )
    mode.add_argument(
        "--rehearse",
        action="store_true",
        help="run the robot path (HEBI driver, start-up checks, wall clock, watchdogs) against "
        "a simulated HEBI network whose feedback comes from MuJoCo; no robot is looked for",
    )
    parser.add_argument(
        "--monitor",
        action="store_true",
        help="robot (or with --rehearse): connect and send nothing at all; print the joints, "
        "feet, tilt, M-stop, temperatures, voltage and lifetime lock at 10 Hz",
    )
    view = parser.add_mutually_exclusive_group()
    view.add_argument(
        "--headless",
        action="store_true",
        help="no window; stepped clock, as fast as the machine allows (the default without a "
        "display)",
    )
    view.add_argument(
        "--viewer",
        action="store_true",
        help="open MuJoCo's viewer and run in real time (needs a display)",
    )
    parser.add_argument(
        "--duration",
        metavar="S",
        type=float,
        default=None,
        help="seconds to run: stand up and walk for S seconds, then sit down (--sim default "
        "120; the run also ends at the goal or a fall); simulated seconds for --dry-run "
        "(default 20)",
    )
    parser.add_argument(
        "--seed",
        metavar="N",
        type=int,
        default=None,
        help="--sim: seed of the terrain (box field) and sensor noise (default 0); --dry-run: "
        "start the oscillators from random states drawn with this seed",
    )
    parser.add_argument(
        "--controller",
        choices=("open-loop", "adaptive"),
        default="open-loop",
        help="open-loop: the paper's baseline CPG; adaptive: foothold and body pose correction",
    )
    parser.add_argument(
        "--summary",
        metavar="PATH",
        type=Path,
        default=None,
        help="write the run summary as JSON to PATH",
    )
    parser.add_argument(
        "--depth-recording",
        metavar="PATH",
        default=None,
        help="robot: play this D435i recording (.bag / .db3) instead of the live camera",
    )
    parser.add_argument(
        "--realtime",
        action="store_true",
        help="--sim without a window: run on the wall clock, as the robot does (default "
        "headless: stepped)",
    )
    parser.add_argument(
        "--log",
        metavar="PATH",
        type=Path,
        default=None,
        help="write telemetry to this MCAP file (default: telemetry.directory of the config, "
        "if set, with a timestamped name)",
    )
    parser.add_argument(
        "--live",
        action="store_true",
        help="serve the telemetry on a Foxglove WebSocket server (port telemetry.live_port)",
    )
    parser.add_argument(
        "--live-host",
        metavar="HOST",
        default=None,
        help="address the live view binds to (default 127.0.0.1: this machine only)",
    )
    parser.add_argument(
        "--fault",
        metavar="KIND@T[:DURATION]",
        action="append",
        default=[],
        help="--sim and --rehearse: inject a fault at T s for DURATION s (repeatable; kinds in "
        "docs/faults.md); refused on the robot",
    )
    parser.add_argument(
        "--teleop",
        choices=("none", "scripted", "keyboard", "mobile-io"),
        default=None,
        help="where walking commands come from (default: teleop.source of the config): the "
        "config's route, this terminal's keys, or HEBI's Mobile IO app",
    )
    parser.add_argument(
        "--go",
        action="store_true",
        help="robot and --rehearse: walk as soon as the robot stands (otherwise it stands and "
        "waits for the teleop walk command)",
    )
    parser.add_argument(
        "--legs",
        metavar="N,N",
        default=None,
        help="command only these legs (1-6, paper order), at hebi.torque_cap_nm, each sweeping "
        "its stroke in the air; the others limp (no stand-up, no walk; --sim and --rehearse "
        "hold the body on a stand)",
    )
    parser.add_argument(
        "--hebilog",
        metavar="PATH",
        type=Path,
        default=None,
        help="robot: HEBI's own log of the modules to PATH (.hebilog), beside the telemetry",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    return parser
