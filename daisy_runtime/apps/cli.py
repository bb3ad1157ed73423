"""`daisy-run`: the command line of daisy-runtime.

Without `--sim`, `--rehearse`, `--dry-run` or `--check-config` it runs the real robot
(`drivers/robot.py`); `--rehearse` runs the same robot path against a simulated HEBI network
(`sim/rehearsal.py`) and never looks for a real one; a real run never falls back to it.

Exit status: 0 success, 1 a dry run found a problem or the robot (or sim) failed to start,
2 a bad configuration or bad arguments.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
import threading
import time
from pathlib import Path

from daisy_runtime.apps.cli_outputs import (
    make_telemetry,
    report,
    resolved_yaml,
    robot_log_path,
    write_summary,
)
from daisy_runtime.apps.cli_parser import build_parser
from daisy_runtime.apps.cli_teleop import _stop_on_signal, make_teleop, stop_controls
from daisy_runtime.apps.dry_run import dry_run, format_report, report_ok
from daisy_runtime.apps.exit_codes import EXIT_BAD_CONFIG, EXIT_CHECK_FAILED, EXIT_OK
from daisy_runtime.apps.faults import judge, parse_fault_arg
from daisy_runtime.apps.scenarios import load_config, load_scenario
from daisy_runtime.config import DEFAULT_CONFIG, ConfigError, Scenario
from daisy_runtime.runtime.runtime import Runtime, StartupError
from daisy_runtime.runtime.teleop import KeyboardTeleop


def _print_problems(exc: ConfigError) -> None:
    n = len(exc.problems)
    print(
        f"daisy-run: configuration rejected ({n} problem{'s' if n != 1 else ''}):", file=sys.stderr
    )
    for line in exc.problems:
        print(f"  {line}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.duration is not None and args.duration <= 0:
        parser.error(f"--duration must be positive, got {args.duration}")
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    # the start-up's waiting and arrival lines, one per sensor, and the kernels' compiling
    # (a first run after an install) are shown without -v too
    for name in ("daisy_runtime.runtime.start_wait", "daisy_runtime.runtime.warm_up"):
        logging.getLogger(name).setLevel(logging.INFO)

    if args.check_config is not None:
        try:
            cfg = load_config(args.check_config)
        except ConfigError as exc:
            _print_problems(exc)
            return EXIT_BAD_CONFIG
        from daisy_runtime.drivers.robot import sdk_problems

        problems = sdk_problems(cfg.robot if isinstance(cfg, Scenario) else cfg)
        if problems:
            print(
                f"daisy-run: {args.check_config}: the installed SDKs cannot run it:",
                file=sys.stderr,
            )
            for line in problems:
                print(f"  {line}", file=sys.stderr)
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

    simulated = args.sim or args.rehearse
    if args.fault:
        if not simulated:
            parser.error("--fault injects faults in simulation only (--sim or --rehearse)")
        try:
            added = [parse_fault_arg(text) for text in args.fault]
        except ValueError as exc:
            parser.error(str(exc))
        scenario = scenario.model_copy(update={"faults": [*scenario.faults, *added]})
    if scenario.faults and not simulated:
        print(
            f"daisy-run: {config_path}: faults: injected faults are for --sim and --rehearse "
            "only; remove them to run the robot",
            file=sys.stderr,
        )
        return EXIT_BAD_CONFIG
    problem = _mode_problem(args)
    if problem is not None:
        parser.error(problem)
    args.legs = _parse_legs(parser, args.legs)

    if args.sim:
        return run_sim(parser, args, scenario)

    if args.dry_run:
        report = dry_run(scenario, args.duration or 20.0, seed=args.seed)
        print(format_report(str(config_path), report))
        if not report_ok(report):
            print("daisy-run: dry run found problems (see above)", file=sys.stderr)
            return EXIT_CHECK_FAILED
        return EXIT_OK

    if args.monitor:
        return run_monitor(args, scenario)
    return run_robot(args, scenario)


def _mode_problem(args: argparse.Namespace) -> str | None:
    """What makes this combination of flags meaningless (None: nothing)."""
    if args.monitor and (args.sim or args.dry_run or args.check_config):
        return "--monitor watches the robot (or --rehearse), not --sim or --dry-run"
    if args.monitor and (args.legs is not None or args.go or args.hebilog is not None):
        return "--monitor sends nothing: no --legs, --go or --hebilog with it"
    if args.hebilog is not None and (args.sim or args.rehearse):
        return (
            "--hebilog: HEBI's log is written by the SDK from the real modules; it "
            "cannot run in --sim or --rehearse"
        )
    if args.rehearse and args.teleop == "mobile-io":
        return (
            "--teleop mobile-io looks up a real Mobile IO, which --rehearse never does; "
            "use keyboard or scripted"
        )
    if args.legs is not None and (args.go or args.teleop not in (None, "none")):
        return "--legs tests legs in the air: no walking, so no --go or --teleop"
    if args.hebilog is not None:
        return hebilog_problem(args.hebilog)
    return None


def hebilog_problem(path: Path) -> str | None:
    """What is wrong with a --hebilog PATH (None: usable): HEBI appends .hebilog to a name
    without a suffix, and a log is never overwritten."""
    if path.suffix not in ("", ".hebilog"):
        return f"--hebilog {path}: expected a .hebilog file (or a name without a suffix)"
    target = path if path.suffix else path.with_suffix(".hebilog")
    if target.exists():
        return f"--hebilog {path}: {target} exists (logs are never overwritten)"
    parent = target.parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        return f"--hebilog {path}: cannot create files under {parent}"
    return None


def _parse_legs(parser: argparse.ArgumentParser, text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        legs = [int(x) for x in text.split(",")]
    except ValueError:
        parser.error(f"--legs {text!r}: expected leg numbers 1-6 separated by commas, e.g. 1,4")
    if not legs or any(not 1 <= leg <= 6 for leg in legs) or len(set(legs)) != len(legs):
        parser.error(f"--legs {text!r}: expected distinct leg numbers 1-6, e.g. 1,4")
    return sorted(legs)


def run_sim(parser: argparse.ArgumentParser, args: argparse.Namespace, scenario: Scenario) -> int:
    """daisy-run --sim: the runtime on the MuJoCo fakes (the entry point wires the simulator)."""
    viewer = args.viewer
    if viewer and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        parser.error("--viewer needs a display (DISPLAY is not set); use --headless")
    os.environ.setdefault("MUJOCO_GL", "glfw" if viewer else "egl")
    from daisy_runtime.sim.launch import make_sim, run_realtime

    seed = 0 if args.seed is None else args.seed
    telemetry = make_telemetry(args, scenario, seed)
    if isinstance(telemetry, int):
        return telemetry
    backend = make_sim(scenario, seed, on_stand=args.legs is not None)
    holder: list[Runtime] = []
    teleop = make_teleop(
        args,
        scenario,
        lambda: holder[0].scheduler.now_s if holder else 0.0,
        lambda why: holder[0].request_stop(why) if holder else None,
    )
    if isinstance(teleop, int):
        return teleop
    keys_taken = isinstance(teleop, KeyboardTeleop)  # its reader watches the e-stop key too
    if teleop is not None:
        teleop = backend.world.faults.wrap_teleop(teleop, lambda: backend.world.time_s)
    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        args.controller,
        seed,
        wrap_task=backend.wrap_task,
        telemetry=telemetry,
        teleop=teleop,
        mode="sim",
        legs=args.legs,
    )
    runtime.judge = judge(scenario)
    holder.append(runtime)
    print(_banner("sim", scenario, args), file=sys.stderr)
    duration = 120.0 if args.duration is None else args.duration
    try:
        estop = None if keys_taken or not viewer else scenario.safety.estop_key
        with stop_controls(runtime, estop):
            if viewer or args.realtime:
                summary = run_realtime(runtime, backend, duration, viewer=viewer)
            else:
                summary = runtime.run_stepped(duration, backend.world.step_to)
    except StartupError as exc:
        print(f"daisy-run: start-up failed: {exc}", file=sys.stderr)
        write_summary(args, runtime.failed_start_summary(str(exc)), scenario, None)
        return EXIT_CHECK_FAILED
    write_summary(args, summary, scenario, None)
    report(summary, "simulated")
    return EXIT_OK


def _banner(mode: str, scenario: Scenario, args: argparse.Namespace) -> str:
    where = {
        "sim": "SIMULATION (MuJoCo, no robot)",
        "rehearsal": "REHEARSAL (the robot path against a simulated HEBI network, no robot)",
        "robot": "ROBOT (the real Daisy: M-stop in hand)",
    }[mode]
    what = f"legs {','.join(map(str, args.legs))} in the air" if args.legs else args.controller
    return f"daisy-run: {where}: {scenario.scenario.name}, {what}"


def run_robot(args: argparse.Namespace, scenario: Scenario) -> int:
    """daisy-run --config FILE: the runtime on the real Daisy, on the wall clock; with
    --rehearse the same path against the simulated network (sim/rehearsal.py)."""
    from daisy_runtime.drivers.robot import make_robot, recording_problem, sdk_problems

    mode = "rehearsal" if args.rehearse else "robot"
    problems = sdk_problems(scenario.robot, args.controller)
    if problems:
        for line in problems:
            print(f"daisy-run: {scenario.robot_file}: {line}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    if args.depth_recording is not None:
        problem = recording_problem(scenario, args.depth_recording)
        if problem is not None:
            print(
                f"daisy-run: --depth-recording {args.depth_recording}: {problem}", file=sys.stderr
            )
            return EXIT_BAD_CONFIG
    seed = 0 if args.seed is None else args.seed
    log_file = robot_log_path(args, scenario, mode)
    if isinstance(log_file, int):
        return log_file
    telemetry = make_telemetry(args, scenario, seed, path=log_file)
    if isinstance(telemetry, int):
        return telemetry
    holder: list[Runtime] = []
    clock = lambda: holder[0].scheduler.now_s if holder else 0.0  # noqa: E731
    rehearsal = _rehearsal(args, scenario, seed, clock) if args.rehearse else None
    backend = make_robot(
        scenario,
        clock=clock,
        controller=args.controller,
        depth_recording=args.depth_recording,
        lookup=rehearsal.lookup if rehearsal else None,
        camera_device=rehearsal.camera_device.device
        if rehearsal and rehearsal.camera_device
        else None,
        legs=args.legs,
        hebilog=args.hebilog,
    )
    observer = rehearsal.observer if rehearsal else None  # the robot: the odometry's pose
    teleop = make_teleop(
        args, scenario, clock, lambda why: holder[0].request_stop(why) if holder else None
    )
    if isinstance(teleop, int):
        return teleop
    if rehearsal is not None and teleop is not None:
        teleop = rehearsal.world.faults.wrap_teleop(teleop, clock)
    runtime = Runtime(
        scenario,
        backend.drivers,
        observer,
        args.controller,
        seed,
        telemetry=telemetry,
        teleop=teleop,
        mode=mode,
        go=args.go,
        legs=args.legs,
        wrap_task=rehearsal.wrap_task if rehearsal else None,
    )
    runtime.judge = judge(scenario)
    holder.append(runtime)
    duration = float("inf") if args.duration is None else args.duration
    print(_banner(mode, scenario, args), file=sys.stderr)
    if args.legs:
        stop = "Ctrl-C releases the legs at once (they go limp)"
    else:
        wait = "" if args.go else "; once standing it waits for the walk command"
        stop = (
            f"Ctrl-C or '{scenario.safety.estop_key}' stops walking and sits down, a second "
            f"Ctrl-C stops at once{wait}"
        )
    print(f"daisy-run: {stop}", file=sys.stderr)
    try:
        keys_taken = isinstance(teleop, KeyboardTeleop)  # its reader watches the e-stop key
        with stop_controls(runtime, None if keys_taken else scenario.safety.estop_key):
            summary = runtime.run_realtime(duration)
    except StartupError as exc:
        print(f"daisy-run: the robot did not start, nothing was commanded: {exc}", file=sys.stderr)
        summary = runtime.failed_start_summary(str(exc))
        if rehearsal is not None:
            summary["network"] = rehearsal.received()
        write_summary(args, summary, scenario, log_file)
        return EXIT_CHECK_FAILED
    finally:
        if rehearsal is not None:
            rehearsal.close()
    if rehearsal is not None and rehearsal.failure is not None:
        raise RuntimeError(f"the rehearsal's physics failed: {rehearsal.failure!r}")
    if rehearsal is not None:
        summary["network"] = rehearsal.received()
    write_summary(args, summary, scenario, log_file)
    report(summary, "in the rehearsal" if args.rehearse else "on the robot")
    return EXIT_OK


def run_monitor(args: argparse.Namespace, scenario: Scenario) -> int:
    """daisy-run --monitor: the robot (or the rehearsal's) watched at 10 Hz, nothing sent."""
    from dataclasses import asdict

    from daisy_runtime.drivers.robot import make_robot
    from daisy_runtime.runtime.monitor import monitor

    mode = "rehearsal" if args.rehearse else "robot"
    log_file = robot_log_path(args, scenario, mode)
    if isinstance(log_file, int):
        return log_file
    telemetry = make_telemetry(args, scenario, 0, path=log_file)
    if isinstance(telemetry, int):
        return telemetry
    t0 = time.monotonic()
    clock = lambda: time.monotonic() - t0  # noqa: E731
    rehearsal = _rehearsal(args, scenario, 0, clock) if args.rehearse else None
    backend = make_robot(
        scenario, clock=clock, monitor=True, lookup=rehearsal.lookup if rehearsal else None
    )
    actuators, imu = backend.drivers.actuators, backend.drivers.imu
    print(_banner(mode, scenario, args) + ": MONITOR, nothing is sent", file=sys.stderr)
    stop = threading.Event()
    started = False
    try:
        if telemetry is not None:
            telemetry.start()
            telemetry.put("/config", 0.0, scenario)
        started = actuators.configure() and imu.configure()
        if not started:
            faults = "; ".join(f"{f.code}: {f.message}" for f in actuators.faults())
            print(f"daisy-run: the monitor could not connect: {faults}", file=sys.stderr)
        else:
            with _stop_on_signal(stop):
                monitor(
                    scenario,
                    actuators,
                    imu,
                    args.duration or float("inf"),
                    sys.stdout,
                    stop,
                    telemetry,
                    clock,
                )
    finally:
        for driver in (imu, actuators):
            driver.shutdown()
        if telemetry is not None:
            telemetry.stop()
        if rehearsal is not None:
            rehearsal.close()
    summary = {
        "mode": mode,
        "monitor": True,
        "scenario": scenario.scenario.name,
        "started": bool(started),
        "duration_s": clock(),
        "startup_checks": [asdict(c) for c in actuators.startup_checks],
        "commands_sent": actuators.commands_sent,
        "led_messages": actuators.led_messages,
        "feedback_messages": actuators.feedback_messages,
    }
    if rehearsal is not None:
        summary["network"] = rehearsal.received()
    write_summary(args, summary, scenario, log_file)
    return EXIT_OK if started else EXIT_CHECK_FAILED


def _rehearsal(args: argparse.Namespace, scenario: Scenario, seed: int, clock):
    """The simulated robot of --rehearse, its physics already running (the lookup needs it)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from daisy_runtime.drivers.robot import needs_camera
    from daisy_runtime.sim.rehearsal import make_rehearsal

    camera = needs_camera(scenario.robot, args.controller) and not args.monitor
    rehearsal = make_rehearsal(scenario, seed, clock, camera=camera, on_stand=args.legs is not None)
    rehearsal.start(hand=args.monitor)
    return rehearsal


if __name__ == "__main__":
    sys.exit(main())
