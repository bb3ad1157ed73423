"""`daisy-run`: the command line of daisy-runtime.

Exit status: 0 success, 1 a dry run found a problem, 2 a bad configuration or bad arguments.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from daisy_runtime.config import ConfigError, Robot, Scenario, load_config, load_scenario
from daisy_runtime.dry_run import dry_run, format_report, report_ok

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_CONFIG = 2

DEFAULT_CONFIG = Path(__file__).resolve().parent.parent / "configs" / "flat.yaml"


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
    parser.add_argument(
        "--duration",
        metavar="S",
        type=float,
        default=20.0,
        help="simulated seconds for --dry-run (default 20)",
    )
    parser.add_argument(
        "--seed",
        metavar="N",
        type=int,
        default=None,
        help="for --dry-run: start the oscillators from random states drawn with this seed",
    )
    return parser


def _print_problems(exc: ConfigError) -> None:
    print(f"daisy-run: configuration rejected ({len(exc.problems)} problems):", file=sys.stderr)
    for line in exc.problems:
        print(f"  {line}", file=sys.stderr)


def resolved_yaml(cfg: Scenario | Robot) -> str:
    """The whole configuration after validation and defaults, as YAML."""
    return yaml.safe_dump(cfg.model_dump(mode="json"), sort_keys=False, default_flow_style=None)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.duration <= 0:
        parser.error(f"--duration must be positive, got {args.duration}")

    if args.check_config is not None:
        try:
            cfg = load_config(args.check_config)
        except ConfigError as exc:
            _print_problems(exc)
            return EXIT_BAD_CONFIG
        print(f"# {args.check_config}: valid")
        print(resolved_yaml(cfg), end="")
        return EXIT_OK

    config_path = args.config or DEFAULT_CONFIG
    try:
        scenario = load_scenario(config_path)
    except ConfigError as exc:
        _print_problems(exc)
        return EXIT_BAD_CONFIG

    if args.dry_run:
        report = dry_run(scenario, args.duration, seed=args.seed)
        print(format_report(str(config_path), report))
        if not report_ok(report):
            print("daisy-run: dry run found problems (see above)", file=sys.stderr)
            return EXIT_CHECK_FAILED
        return EXIT_OK

    parser.error(
        "nothing to run yet: the simulator (--sim) and the robot drivers are not built; "
        "use --check-config FILE or --dry-run"
    )
    return EXIT_BAD_CONFIG  # parser.error exits; kept for type checkers


if __name__ == "__main__":
    sys.exit(main())
