"""Gaits as data: per-leg phase lags and the desired phase matrix of Eq. 3-4.

A gait is the lag of each leg's oscillator behind a common reference, as a fraction of the
cycle: leg i runs at psi_i = psi_ref - 2 pi lag_i. The Kuramoto coupling of Eq. 3 locks
phi_j - phi_i to Delta phi_ij = -2 pi (lag_j - lag_i).

Legs in the paper's order: 1 left front, 2 right front, 3 left middle, 4 right middle,
5 left back, 6 right back.

Each gait also has a duty factor beta, the fraction of the cycle a leg stands: 1/2 for the
paper's tripod (its CPG is in stance on exactly half of every ellipse), 2/3 for the tetrapod (one
diagonal pair in the air at a time) and 5/6 for the wave (one leg at a time). cpg.py turns a duty
factor other than 1/2 into a phase-dependent speed along the same ellipse.
"""

from __future__ import annotations

import numpy as np

GAIT_LAGS: dict[str, tuple[float, ...]] = {
    # Eq. 4: tripod A = {1, 4, 5} and B = {2, 3, 6}, half a cycle apart.
    "tripod": (0.0, 0.5, 0.5, 0.0, 0.0, 0.5),
    # Three diagonal pairs in a back-to-front wave: {5, 2}, then {3, 6}, then {1, 4}.
    "tetrapod": (2 / 3, 0.0, 1 / 3, 2 / 3, 0.0, 1 / 3),
    # One leg after the other, back to front on the left, then on the right.
    "wave": (2 / 6, 5 / 6, 1 / 6, 4 / 6, 0.0, 3 / 6),
}


GAIT_DUTY: dict[str, float] = {"tripod": 1 / 2, "tetrapod": 2 / 3, "wave": 5 / 6}


def duty_factor(gait: str) -> float:
    """The fraction of the cycle each leg of `gait` is in stance."""
    phase_lags(gait)  # the same KeyError for an unknown name
    return GAIT_DUTY[gait]


def phase_lags(gait: str) -> np.ndarray:
    """Per-leg lags (6,) in cycles for a gait name; KeyError names the known gaits."""
    try:
        return np.asarray(GAIT_LAGS[gait], dtype=float)
    except KeyError:
        raise KeyError(f"unknown gait {gait!r}; known gaits: {sorted(GAIT_LAGS)}") from None


def phase_matrix(gait: str) -> np.ndarray:
    """Desired phase differences Delta phi_ij = phi_j - phi_i (6, 6) rad, wrapped to (-pi, pi]."""
    return phase_matrix_of(phase_lags(gait))


def phase_matrix_of(lags: np.ndarray) -> np.ndarray:
    """`phase_matrix` for per-leg lags (6,) in cycles (a gait on its way to another)."""
    lags = np.asarray(lags, dtype=float)
    return wrap_angle(-2.0 * np.pi * (lags[None, :] - lags[:, None]))


def lag_steps(lags_from: np.ndarray, lags_to: np.ndarray) -> np.ndarray:
    """Per-leg change of lag (cycles) from one gait to another, each the shorter way round."""
    d = np.asarray(lags_to, float) - np.asarray(lags_from, float)
    return d - np.round(d)


def transition(gait_from: str, gait_to: str) -> list[tuple[np.ndarray, float]]:
    """The (lags (6,) cycles, duty) waypoints of a gait change, the start first; between two
    waypoints only the lags (by `lag_steps`) or only the duty factor moves, linearly.

    Moving both at once, or tripod <-> wave directly, passes through phase patterns that hold
    fewer than three feet down or the centre of mass on the edge of the support polygon
    (tests/test_gaits.py). So the change goes through the tetrapod, and at each step the duty
    factor rises before the lags move and falls after them: every pattern on the way keeps the
    support margin of the gaits themselves.
    """
    names = [gait_from, gait_to]
    if {gait_from, gait_to} == {"tripod", "wave"}:
        names.insert(1, "tetrapod")
    points = [(phase_lags(gait_from), duty_factor(gait_from))]
    for name in names[1:]:
        lags, duty = points[-1]
        # the table's own lags, so each step is that of the two gaits alone (lag_steps breaks
        # a tie of half a cycle by the sign of rounding noise)
        to_lags, to_duty = phase_lags(name), duty_factor(name)
        if to_duty > duty:
            points.append((lags, to_duty))
        elif to_duty < duty:
            points.append((to_lags, duty))
        points.append((to_lags, to_duty))
    return [p for i, p in enumerate(points) if i == 0 or not _same(p, points[i - 1])]


def _same(p, q) -> bool:
    return bool(np.allclose(p[0], q[0]) and np.isclose(p[1], q[1]))


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)
