"""How the T265's pose is reported: the SDK's tracker confidence (librealsense rs_types.h:
0 failed, 1 low, 2 medium, 3 high) as 0..1, and the pose covariance the driver attaches (the
T265 reports none). The T265 driver and the simulated T265 both report through these."""

from __future__ import annotations

import numpy as np

PATH_STEP_M = 0.01  # the path length grows in steps at least this long (jitter is not travel)


def tracker_confidence(level: int) -> float:
    """The T265's tracker confidence (0 failed, 1 low, 2 medium, 3 high) as 0..1."""
    return min(max(int(level), 0), 3) / 3.0


# A heuristic: the T265 reports no covariance. The standard deviation at each confidence level
# (0 failed .. 3 high) plus a drift of about 1 % of the path length (the T265's spec).
_POSITION_SIGMA_M = (1.0, 0.2, 0.05, 0.01)
_ANGLE_SIGMA_RAD = (1.0, 0.1, 0.03, 0.01)
_DRIFT_PER_M = 0.01


def t265_covariance(level: int, path_m: float) -> np.ndarray:
    """(6, 6) diagonal pose covariance (x, y, z m^2; roll, pitch, yaw rad^2) for tracker
    confidence `level` after `path_m` metres travelled."""
    i = min(max(int(level), 0), 3)
    sigma_p = _POSITION_SIGMA_M[i] + _DRIFT_PER_M * path_m
    sigma_a = _ANGLE_SIGMA_RAD[i] + _DRIFT_PER_M * path_m
    return np.diag([sigma_p**2] * 3 + [sigma_a**2] * 3)
