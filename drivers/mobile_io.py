"""HEBI Mobile IO as a teleop source (`daisy-run --teleop mobile-io`).

The app is found by family and name (`teleop.mobile_io`), its layout set from code at connect,
with the axes of HEBI's Python Daisy kit (kits/daisy/components/configuration.py: rotate a1,
translate x a8, translate y a7 negated, body height a3):

    B1 walk (toggle)    B3 tripod    B4 tetrapod    B5 wave    B8 stop (momentary: walk off)
    A1 turn (left stick x, snaps to 0; right is a right turn: the kit's sign is not checked
    on a phone)    A8 forward (right stick y: up walks forward, down backward)
    A7 sideways (right stick x: right walks right)    A3 body height (slider, -0.05 ..
    +0.05 m around the configured height)    A4 speed (slider: the CPG's frequency, 0 .. 1.5 x)

A full stick is the steering limit at the slider's speed (`limits`, core/steering.py); the
three stick axes are smoothed (first order, SMOOTHING_S) so a flicked stick does not jerk the
strides.

A reader thread takes each feedback message the app sends (`update`) and stamps the command
built from it with the runtime's clock: when the app goes quiet (phone locked, out of Wi-Fi)
nothing new is stamped and the runtime's expiry holds the robot.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

from daisy_runtime.config import MobileIoConfig
from daisy_runtime.core.steering import SteeringLimits
from daisy_runtime.messages import (
    BODY_HEIGHT_RANGE_M,
    SPEED_MAX,
    TeleopCommand,
)

B_WALK, B_STOP = 1, 8
GAIT_BUTTONS = {3: "tripod", 4: "tetrapod", 5: "wave"}
A_TURN, A_SIDEWAYS, A_FORWARD, A_HEIGHT, A_SPEED = 1, 7, 8, 3, 4
BUTTON_TOGGLE = 1
SMOOTHING_S = 0.3  # time constant of the sticks' low-pass (s); no vendor figure
DEAD_ZONE = 0.05  # |stick| below this is 0 (a resting thumb); no vendor figure


class MobileIoTeleop:
    name = "mobile-io"

    def __init__(
        self,
        cfg: MobileIoConfig,
        clock: Callable[[], float],
        limits: Callable[[float], SteeringLimits],
        device=None,
    ):
        """`limits(speed)`: the steering limits at that speed (a full stick); `device`: an
        opened hebi MobileIO (tests give a double); None: looked up by `connect()`."""
        self.cfg = cfg
        self.clock = clock
        self.limits = limits
        self.device = device
        self._sticks = [0.0, 0.0, 0.0]  # forward, sideways, turn, smoothed, in [-1, 1]
        self._last_poll_s: float | None = None
        self._gait: str | None = None
        self._latest: TeleopCommand | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def connect(self) -> str | None:
        """Find the app and set its layout; the problem (one line) or None."""
        if self.device is None:
            import hebi

            lookup = hebi.Lookup()
            deadline = time.monotonic() + self.cfg.lookup_timeout_s
            while self.device is None and time.monotonic() < deadline:
                self.device = hebi.util.create_mobile_io(lookup, self.cfg.family, self.cfg.name)
                if self.device is None:
                    time.sleep(0.2)
            if self.device is None:
                return (
                    f"no Mobile IO '{self.cfg.family}/{self.cfg.name}' found within "
                    f"{self.cfg.lookup_timeout_s:g} s (teleop.mobile_io)"
                )
        d = self.device
        d.resetUI()
        d.set_button_mode(B_WALK, BUTTON_TOGGLE)
        for button, label in {B_WALK: "walk", **GAIT_BUTTONS, B_STOP: "stop"}.items():
            d.set_button_label(button, label)
        for axis, label in {
            A_TURN: "turn",
            A_FORWARD: "forward",
            A_SIDEWAYS: "sideways",
            A_SPEED: "speed",
            A_HEIGHT: "height",
        }.items():
            d.set_axis_label(axis, label)
        d.set_axis_value(A_HEIGHT, 0.0)
        for stick in (A_TURN, A_FORWARD, A_SIDEWAYS):
            d.set_snap(stick, 0.0)
        d.set_axis_value(A_SPEED, -1.0 + 2.0 / SPEED_MAX)  # starts at the nominal speed
        return None

    def start(self) -> None:
        self._thread = threading.Thread(target=self._read, name="mobile-io", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)

    def poll(self, timeout_ms: float = 100.0) -> bool:
        """One feedback message into a stamped command; False when none came."""
        d = self.device
        if not d.update(timeout_ms=timeout_ms):
            return False
        for button, gait in GAIT_BUTTONS.items():
            if d.get_button_state(button):
                self._gait = gait
                break
        walk = d.get_button_state(B_WALK) and not d.get_button_state(B_STOP)
        speed = (d.get_axis_state(A_SPEED) + 1.0) / 2.0 * SPEED_MAX
        height = d.get_axis_state(A_HEIGHT) * BODY_HEIGHT_RANGE_M
        now = self.clock()
        # stick up: forward; stick right: sideways right, turn right (left is positive)
        raw = [
            d.get_axis_state(A_FORWARD),
            -d.get_axis_state(A_SIDEWAYS),
            -d.get_axis_state(A_TURN),
        ]
        dt = 0.0 if self._last_poll_s is None else max(now - self._last_poll_s, 0.0)
        self._last_poll_s = now
        k = 1.0 - math.exp(-dt / SMOOTHING_S)
        raw = [0.0 if abs(r) < DEAD_ZONE else r for r in raw]
        self._sticks = [s + k * (r - s) for s, r in zip(self._sticks, raw, strict=True)]
        fwd, side, turn = self._sticks
        lim = self.limits(speed)
        cmd = TeleopCommand(
            stamp_s=now,
            walk=bool(walk),
            speed=speed,
            forward_mps=fwd * lim.forward_mps,
            sideways_mps=side * lim.sideways_mps,
            turn_rad_s=turn * lim.turn_max(),
            gait=self._gait,
            body_height_m=height,
        )
        with self._lock:
            self._latest = cmd
        return True

    def _read(self) -> None:
        while not self._stop.is_set():
            self.poll()

    def latest(self, now_s: float) -> TeleopCommand | None:
        with self._lock:
            return self._latest
