"""Gaits as data: per-leg phase lags and the desired phase matrix of Eq. 3-4.

A gait is the lag of each leg's oscillator behind a common reference, as a fraction of the
cycle: leg i runs at psi_i = psi_ref - 2 pi lag_i. The Kuramoto coupling of Eq. 3 locks
phi_j - phi_i to Delta phi_ij = -2 pi (lag_j - lag_i).

Legs in the paper's order: 1 left front, 2 right front, 3 left middle, 4 right middle,
5 left back, 6 right back. All three gaits keep the CPG's fixed duty factor of 1/2 (a leg is in
stance while its oscillator is below c_y); they differ in which legs swing together.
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


def wrap_angle(x: np.ndarray) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    return np.pi - np.mod(np.pi - np.asarray(x, dtype=float), 2.0 * np.pi)
