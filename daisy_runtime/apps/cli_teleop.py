"""The operator's side of `daisy-run`: teleop sources, the e-stop key, signals."""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading

from daisy_runtime.apps.exit_codes import EXIT_BAD_CONFIG, EXIT_CHECK_FAILED
from daisy_runtime.config import Scenario
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.runtime.teleop import KEYS, KeyboardTeleop, ScriptedRoute


@contextlib.contextmanager
def _stop_on_signal(stop: threading.Event):
    """Ctrl-C or SIGTERM sets `stop` (the monitor sends nothing, so nothing needs a stop)."""
    signals = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.getsignal(sig) for sig in signals}
    for sig in signals:
        signal.signal(sig, lambda signum, frame: stop.set())
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def make_teleop(args: argparse.Namespace, scenario: Scenario, clock, on_estop):
    """The run's teleop source (None: none), or the exit status when it cannot be had: the
    keyboard without a terminal (2), no Mobile IO found (1). `clock`: the runtime's clock;
    `on_estop(reason)`: the keyboard's reader saw `safety.estop_key`."""
    source = args.teleop or scenario.teleop.source
    if source == "none":
        return None
    if source == "scripted":
        return ScriptedRoute(scenario.teleop.route)
    if source == "keyboard":
        if sys.stdin is None or not sys.stdin.isatty():
            print(
                "daisy-run: --teleop keyboard needs a terminal (stdin is not one)", file=sys.stderr
            )
            return EXIT_BAD_CONFIG
        keys = KeyboardTeleop()
        estop = scenario.safety.estop_key
        threading.Thread(
            target=_read_teleop_keys,
            args=(keys, clock, estop, on_estop),
            daemon=True,
            name="teleop-keys",
        ).start()
        print(
            "daisy-run: keys: " + ", ".join(f"{k!r} {what}" for k, what in KEYS.items()),
            file=sys.stderr,
        )
        return keys
    from daisy_runtime.drivers.mobile_io import MobileIoTeleop
    from daisy_runtime.runtime.gait_reference import Steering

    steering = Steering.of(scenario)
    mobile = MobileIoTeleop(scenario.teleop.mobile_io, clock, limits=steering.limits)
    problem = mobile.connect()
    if problem is not None:
        print(f"daisy-run: --teleop mobile-io: {problem}; nothing was commanded", file=sys.stderr)
        return EXIT_CHECK_FAILED
    mobile.start()
    return mobile


def _read_teleop_keys(keys: KeyboardTeleop, clock, estop_key, on_estop) -> None:
    """This terminal's keys into `keys` (the e-stop key stops walking and sits down), and a
    heartbeat every 0.1 s while it reads."""
    import select
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        while True:
            ready, _, _ = select.select([fd], [], [], 0.1)
            if ready:
                key = os.read(fd, 1).decode(errors="ignore")
                if key == estop_key:
                    on_estop(f"e-stop key {key!r}")
                keys.on_key(key, clock())
            keys.heartbeat(clock())
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)


@contextlib.contextmanager
def stop_controls(runtime: Runtime, estop_key: str | None):
    """Ctrl-C, SIGTERM and (in a terminal) the e-stop key: the first stops walking and sits the
    robot down; a second Ctrl-C or SIGTERM stops at once (the drivers are deactivated and the
    modules stop by themselves when their command lifetime runs out)."""
    signals = (signal.SIGINT, signal.SIGTERM)
    previous = {sig: signal.getsignal(sig) for sig in signals}
    count = [0]

    def on_signal(signum, frame):
        count[0] += 1
        name = signal.Signals(signum).name
        if count[0] == 1:
            runtime.request_stop(name)
        else:
            runtime.abort(f"second {name}")

    for sig in signals:
        signal.signal(sig, on_signal)
    done = threading.Event()
    keys = None
    if estop_key is not None and sys.stdin is not None and sys.stdin.isatty():
        keys = threading.Thread(
            target=_watch_key, args=(estop_key, runtime, done), daemon=True, name="estop-key"
        )
        keys.start()
    try:
        yield
    finally:
        done.set()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if keys is not None:
            keys.join(timeout=0.5)


def _watch_key(key: str, runtime: Runtime, done: threading.Event) -> None:
    """Read single keys from the terminal (no Enter needed) until `done`; `key` stops walking."""
    import select
    import termios
    import tty

    fd = sys.stdin.fileno()
    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        while not done.is_set():
            ready, _, _ = select.select([fd], [], [], 0.1)
            if ready and os.read(fd, 1).decode(errors="ignore") == key:
                runtime.request_stop(f"e-stop key {key!r}")
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
