"""The gait task's phases and the constants that time them."""

from __future__ import annotations

import enum

LOAD_BAND_RAD = 0.1  # half-width of the load hand-over around the ground level (theta2 - c_y)


class Phase(enum.Enum):
    STAND_UP = "stand_up"
    STANDING = "standing"  # stood up: waits for go
    WALK = "walk"
    HOLD = "hold"  # feedback went stale: the last command held until it is back
    SIT_DOWN = "sit_down"
    LIMP = "limp"  # the M-stop is pressed: the modules have let go, nothing is sent
    RESYNC = "resync"  # they are back: held where they were found, then a sit-down
    SITTING = "sitting"  # sat down after a re-sync: a new go stands it up and walks
    LEGS = "legs"  # `--legs`: the chosen legs sweep in the air, the others get nothing
    DONE = "done"


HANDOVER_S = 1.0  # after go: the hand-over from standing to walking


LEGS_MOVE_S = 3.0  # `--legs`: from where the leg hangs to the stroke's centre


LEGS_PERIOD_S = 4.0  # one sweep across the stroke and back
