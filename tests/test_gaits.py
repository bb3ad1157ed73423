"""Gaits as data: duty factors, and gait changes that keep the robot on its feet."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from daisy_runtime.core.gaits import (
    GAIT_LAGS,
    duty_factor,
    lag_steps,
    phase_lags,
    transition,
)


def feet_xy(geom, reach_m: float = 0.25) -> np.ndarray:
    """Where the feet stand (6, 2), roughly: reach_m out from each leg's base along its mount
    angle (the support polygon's shape is what matters here, not centimetres)."""
    g = geom.mount_angle_rad
    return geom.base_xy_m + reach_m * np.stack([np.cos(g), np.sin(g)], axis=1)


def support_margin(feet: np.ndarray, lags: np.ndarray, duty: float, samples: int = 600) -> float:
    """The smallest distance (m) over one cycle from the body origin to the edge of the
    polygon of the feet in stance (-inf with fewer than three down): a leg with lag l is in
    stance when (t - l) mod 1 >= 1 - duty, t the time through the cycle."""
    t = np.linspace(0.0, 1.0, samples, endpoint=False)
    patterns = np.unique(np.mod(t[:, None] - lags[None, :], 1.0) >= 1.0 - duty, axis=0)
    return min(_margin(feet, tuple(p)) for p in patterns)


def _margin(feet, down: tuple) -> float:
    if sum(down) < 3:
        return -np.inf
    hull = ConvexHull(feet[np.array(down)])
    return float(np.min(-hull.equations[:, 2]))


def path_margin(feet, points, steps: int = 40) -> float:
    worst = np.inf
    for (l0, d0), (l1, d1) in itertools.pairwise(points):
        for k in np.linspace(0.0, 1.0, steps + 1):
            worst = min(worst, support_margin(feet, l0 + k * lag_steps(l0, l1), d0 + k * (d1 - d0)))
    return worst


@pytest.mark.parametrize("gait, down", [("tripod", 3), ("tetrapod", 4), ("wave", 5)])
def test_each_gait_keeps_its_feet_down_and_the_body_inside_them(geom, gait, down):
    lags, duty = phase_lags(gait), duty_factor(gait)
    t = np.linspace(0.0, 1.0, 600, endpoint=False)
    counts = (np.mod(t[:, None] - lags[None, :], 1.0) >= 1.0 - duty).sum(axis=1)
    assert np.mean(counts == down) > 0.99 and counts.min() >= down
    assert support_margin(feet_xy(geom), lags, duty) > 0.1


@pytest.mark.parametrize("start, end", list(itertools.permutations(sorted(GAIT_LAGS), 2)))
def test_a_gait_change_passes_only_through_supported_patterns(geom, start, end):
    """Every pattern on `transition`'s path keeps the gaits' own support margin; the direct
    path (lags and duty factor together) does not: it is why the waypoints exist."""
    feet = feet_xy(geom)
    points = transition(start, end)
    np.testing.assert_allclose(points[0][0], phase_lags(start))
    assert points[-1][1] == duty_factor(end)
    assert np.allclose(np.mod(points[-1][0] - phase_lags(end) + 0.5, 1.0), 0.5)
    for p, q in itertools.pairwise(points):  # one thing moves at a time
        assert np.allclose(p[0], q[0]) != np.isclose(p[1], q[1])
    own = min(support_margin(feet, phase_lags(g), duty_factor(g)) for g in (start, end))
    assert path_margin(feet, points) >= own - 1e-9
    direct = [points[0], points[-1]]
    assert path_margin(feet, direct) < own - 0.05
