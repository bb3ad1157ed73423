"""What a run recorded that shows its reactions to faults (judged in apps/faults.py)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RunRecord:
    """What the run recorded that shows reactions."""

    safety_events: list  # SafetyEvent (time_s, watchdog, tripped)
    driver_faults: list  # (time_s, device, code) of error faults
    started: bool  # False: start-up was refused
    commanded: bool  # any command reached the actuators
    fell_at_s: float | None  # when the body fell (None: it did not)
    end_s: float  # when the run ended
    camera_present: bool = True
    tracking_camera: bool = True  # odometry from a T265 (its faults); False: leg odometry
    teleop_expiry_s: float | None = None  # None: no teleop source in this run
    teleop_first_s: float | None = None  # when the first teleop command was seen
