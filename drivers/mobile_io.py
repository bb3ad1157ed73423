"""HEBI Mobile IO as a teleop source (`daisy-run --teleop mobile-io`).

The app is found by family and name (`teleop.mobile_io`), its layout set from code at connect:

    B1 walk (toggle)    B3 tripod    B4 tetrapod    B5 wave    B8 stop (momentary: walk off)
    A1 turn (joystick x, snaps to 0; right is a right turn)    A3 speed (slider, 0 .. 1.5 x)
    A4 body height (slider, -0.05 .. +0.05 m around the configured height)

A reader thread takes each feedback message the app sends (`update`) and stamps the command
built from it with the runtime's clock: when the app goes quiet (phone locked, out of Wi-Fi)
nothing new is stamped and the runtime's expiry holds the robot.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from daisy_runtime.config import MobileIoConfig
from daisy_runtime.messages import (
    BODY_HEIGHT_RANGE_M,
    HEADING_RATE_MAX,
    SPEED_MAX,
    TeleopCommand,
)

B_WALK, B_STOP = 1, 8
GAIT_BUTTONS = {3: "tripod", 4: "tetrapod", 5: "wave"}
A_TURN, A_SPEED, A_HEIGHT = 1, 3, 4
BUTTON_TOGGLE = 1


class MobileIoTeleop:
    name = "mobile-io"

    def __init__(self, cfg: MobileIoConfig, clock: Callable[[], float], device=None):
        """`device`: an opened hebi MobileIO (tests give a double); None: looked up by
        `connect()`."""
        self.cfg = cfg
        self.clock = clock
        self.device = device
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
        d.set_axis_label(A_TURN, "turn")
        d.set_axis_label(A_SPEED, "speed")
        d.set_axis_label(A_HEIGHT, "height")
        d.set_axis_value(A_HEIGHT, 0.0)
        d.set_snap(A_TURN, 0.0)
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
        turn = -d.get_axis_state(A_TURN) * HEADING_RATE_MAX  # stick right: turn right
        height = d.get_axis_state(A_HEIGHT) * BODY_HEIGHT_RANGE_M
        cmd = TeleopCommand(
            stamp_s=self.clock(),
            walk=bool(walk),
            speed=speed,
            heading_rate_rad_s=turn,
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
