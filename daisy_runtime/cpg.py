"""The joint-space CPG of Sun and Sartoretti, Eq. 1-4 and 13, vectorised over the legs.

Each leg i has one oscillator (theta1_i, theta2_i) with the elliptic Hamiltonian of Eq. 2,

    H_i = ((theta1_i - c_x,i) / a_i)^2 + ((theta2_i - c_y,i) / b_i)^2,

a rotation along the level sets of H at the angular frequency omega_i of Eq. 3 (Kuramoto
coupling toward the gait's phase matrix) and forcing toward the limit cycle H = mu^2, weaker along
theta1 (alpha) than along theta2 (beta), as the paper's Section IV-C asks (Eq. 1).

Units. The oscillators run in "oscillator units", joint radians times `scale`. The authors'
code scales by 10 and the paper's Table I gains (alpha = 0.3, beta = 150) and Fig. 3 (a = 2,
b = 6) are in those units: scaling the state by k leaves H unchanged but weakens the forcing
relative to the rotation by k^2, so the same gains behave differently in plain radians. All
inputs and outputs of this module are in radians; the scale lives only inside.

Parameters a, b, c_x, c_y follow their targets smoothly, dp/dt = (p_target - p) / tau: the form
of Eq. 13 with the paper's Delta t as time constant. The foothold controller sets the targets.

Phase. psi_i = atan2((theta2 - c_y) / b, (theta1 - c_x) / a), the ellipse's own angle (Eq. 8's
psi). Eq. 3 writes the raw arctan((theta2 - c_y) / (theta1 - c_x)); the normalised angle is the
same on a circle and, on an ellipse, is the quantity that decides stance and swing, so legs with
different a lock in step rather than at an a-dependent offset. psi in (0, pi) is swing (the
oscillator is above the ground level c_y); psi in [pi, 2 pi) is stance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from daisy_runtime.gaits import wrap_angle

# RK4's stability limit on the negative real axis is |h lambda| < 2.79; a step of half the
# fastest time scale keeps it stable with a wide margin and the phase error per tick far below
# 0.01 rad.
_STEP_RATE_FRACTION = 1.0


@dataclass(frozen=True)
class CpgGains:
    """Constant CPG gains (Table I). Per-leg arrays are shape (n,)."""

    omega0_rad_s: float  # nominal angular frequency omega_0
    alpha: np.ndarray  # forcing along theta1 (oscillator units)
    beta: np.ndarray  # forcing along theta2 (oscillator units)
    mu: float  # limit-cycle "radius", H = mu^2 on the cycle
    coupling: float  # lambda_ij, the same for every pair (Eq. 3)
    phase_matrix: np.ndarray  # Delta phi_ij = desired phi_j - phi_i, (n, n) rad (Eq. 4)
    parameter_tau_s: float  # time constant of the parameter dynamics (Eq. 13 form)
    scale: float = 10.0  # oscillator units per radian
    max_substeps: int = 256
    # True: the state moves with its limit cycle when a, b, c_x, c_y change (phase and H kept);
    # False: the paper's literal Eq. 1 + 13, the forcing pulls the state onto the new cycle.
    comoving: bool = False

    @cached_property
    def _phase_cos(self) -> np.ndarray:
        return np.cos(self.phase_matrix)

    @cached_property
    def _phase_sin(self) -> np.ndarray:
        return np.sin(self.phase_matrix)


@dataclass(frozen=True)
class CpgParameters:
    """Shape parameters of the limit cycles, (n,) arrays in radians."""

    a: np.ndarray
    b: np.ndarray
    c_x: np.ndarray
    c_y: np.ndarray

    def as_array(self) -> np.ndarray:
        """(4, n) stack a, b, c_x, c_y."""
        return np.stack([self.a, self.b, self.c_x, self.c_y])

    @classmethod
    def from_array(cls, p: np.ndarray) -> CpgParameters:
        return cls(a=p[0].copy(), b=p[1].copy(), c_x=p[2].copy(), c_y=p[3].copy())


@dataclass(frozen=True)
class CpgState:
    """Oscillator state in radians: theta (n, 2) = (theta1, theta2 before the ground clamp)."""

    theta: np.ndarray
    params: CpgParameters
    time_s: float = 0.0


@dataclass(frozen=True)
class CpgOutput:
    """What one CPG tick hands to the rest of the controller. Arrays (n,), radians."""

    theta1: np.ndarray
    theta2: np.ndarray  # commanded: max(theta2, c_y), the ground clamp of Section V
    phase: np.ndarray  # psi in [0, 2 pi)
    omega: np.ndarray  # Eq. 3 angular frequency, rad/s
    stance: np.ndarray  # bool
    swing_phase_remaining: np.ndarray  # pi - psi for swing legs, 0 in stance (Eq. 8's T_psi)
    hamiltonian: np.ndarray  # H_i, mu^2 on the limit cycle
    substeps: int  # integrator substeps used for this tick


def initial_state(params: CpgParameters, psi0: np.ndarray) -> CpgState:
    """A state on the limit cycle (mu = 1) at phases psi0 (n,) rad."""
    theta = np.stack(
        [params.a * np.cos(psi0) + params.c_x, params.b * np.sin(psi0) + params.c_y], axis=1
    )
    return CpgState(theta=theta, params=params)


def phase(theta: np.ndarray, params: CpgParameters) -> np.ndarray:
    """Normalised oscillator phase psi (n,) in [0, 2 pi)."""
    x = (theta[:, 0] - params.c_x) / params.a
    y = (theta[:, 1] - params.c_y) / params.b
    return np.mod(np.arctan2(y, x), 2.0 * np.pi)


def hamiltonian(theta: np.ndarray, params: CpgParameters) -> np.ndarray:
    """Eq. 2, H_i (n,)."""
    x = (theta[:, 0] - params.c_x) / params.a
    y = (theta[:, 1] - params.c_y) / params.b
    return x * x + y * y


def _coupling_sum(c: np.ndarray, s: np.ndarray, gains: CpgGains) -> np.ndarray:
    """Eq. 3's sum_j sin(psi_j - psi_i - dphi_ij), from c = cos psi, s = sin psi without
    trigonometry: with C = cos dphi, S = sin dphi it is c_i (C s - S c)_i - s_i (S s + C c)_i.
    omega_i = omega_0 + lambda times this."""
    cm, sm = gains._phase_cos, gains._phase_sin
    return c * (cm @ s - sm @ c) - s * (sm @ s + cm @ c)


def _derivative(x: np.ndarray, p: np.ndarray, gains: CpgGains) -> np.ndarray:
    """Eq. 1 in oscillator units: x (n, 2) state, p (4, n) scaled a, b, c_x, c_y."""
    # Rows are (theta1, theta2) and (a, b), (c_x, c_y): one array operation for both axes.
    e = x.T - p[2:]  # (2, n) offsets from the centre
    norm = e / p[:2]  # (2, n) on the unit circle at the limit cycle
    h = (norm * norm).sum(axis=0)
    unit = norm / np.sqrt(np.maximum(h, 1e-24))
    coupling = _coupling_sum(unit[0], unit[1], gains)  # Eq. 3
    rot = p[0] * p[1] * (gains.omega0_rad_s + gains.coupling * coupling)  # (ab/2) omega * 2
    grad = norm / p[:2]  # dH/dtheta / 2
    excess = 2.0 * (gains.mu**2 - h)
    out = np.empty_like(x)
    out[:, 0] = -rot * grad[1] + gains.alpha * excess * grad[0]
    out[:, 1] = rot * grad[0] + gains.beta * excess * grad[1]
    return out


def _fastest_rate(x: np.ndarray, p: np.ndarray, gains: CpgGains) -> float:
    """Upper estimate (1/s) of the largest eigenvalue of Eq. 1's Jacobian at x.

    The forcing is cubic in the distance from the cycle: far from it (a random start, or a
    sudden jump of c_x) it is many times stiffer than on it, so the step must follow.
    """
    a, b, cx, cy = p
    h = ((x[:, 0] - cx) / a) ** 2 + ((x[:, 1] - cy) / b) ** 2
    forcing = np.maximum(gains.alpha * 2.0 / a**2, gains.beta * 2.0 / b**2) * (
        np.abs(gains.mu**2 - h) + 2.0 * h
    )
    # Rotation along the cycle is at |omega| <= omega_0 + lambda n; the Kuramoto term relaxes
    # phase errors at up to lambda n.
    coupling = gains.coupling * x.shape[0]
    return float(np.max(forcing)) + abs(gains.omega0_rad_s) + 2.0 * coupling


def step(
    state: CpgState, targets: CpgParameters, gains: CpgGains, dt_s: float
) -> tuple[CpgState, CpgOutput]:
    """Advance the CPG by one controller tick dt_s toward the parameter targets.

    Classical RK4 with as many equal substeps as the stiffness needs (at least one). On the
    limit cycle with Table I gains one substep of 20 ms suffices; after a random start or a
    parameter jump the cubic forcing is much stiffer and the step count rises for a few ticks.
    """
    k = gains.scale
    x = state.theta * k
    p = state.params.as_array() * k
    p_target = targets.as_array() * k
    rate = _fastest_rate(x, p, gains)
    n_sub = int(np.clip(np.ceil(dt_s * rate / _STEP_RATE_FRACTION), 1, gains.max_substeps))
    h = dt_s / n_sub
    # Exact solution of dp/dt = (p_target - p) / tau over one substep.
    blend = 1.0 - np.exp(-h / gains.parameter_tau_s)
    settled = np.array_equal(p, p_target)  # the common case: nothing to blend
    for _ in range(n_sub):
        p_next = p if settled else p + blend * (p_target - p)
        p_mid = p if settled else 0.5 * (p + p_next)
        if gains.comoving and not settled:
            # Carry the state with its cycle: same normalised position (same phase, same H) on
            # the changed ellipse, so a parameter change moves the joint trajectory rather than
            # the oscillator's phase (the "already converged" assumption of IV-B, made exact).
            x = np.column_stack(
                [
                    p_next[2] + p_next[0] * (x[:, 0] - p[2]) / p[0],
                    p_next[3] + p_next[1] * (x[:, 1] - p[3]) / p[1],
                ]
            )
            p_mid = p = p_next
        k1 = _derivative(x, p, gains)
        k2 = _derivative(x + 0.5 * h * k1, p_mid, gains)
        k3 = _derivative(x + 0.5 * h * k2, p_mid, gains)
        k4 = _derivative(x + h * k3, p_next, gains)
        x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        p = p_next
    new = CpgState(theta=x / k, params=CpgParameters.from_array(p / k), time_s=state.time_s + dt_s)
    return new, observe(new, gains, substeps=n_sub)


def observe(state: CpgState, gains: CpgGains, substeps: int = 0) -> CpgOutput:
    """Outputs of a CPG state: clamped joint commands, phase, stance and remaining swing."""
    params = state.params
    x = (state.theta[:, 0] - params.c_x) / params.a
    y = (state.theta[:, 1] - params.c_y) / params.b
    h = x * x + y * y
    r = np.sqrt(np.maximum(h, 1e-24))
    psi = np.mod(np.arctan2(y, x), 2.0 * np.pi)
    stance = psi >= np.pi
    theta2 = np.maximum(state.theta[:, 1], params.c_y)  # ground contact clamp (Section V)
    return CpgOutput(
        theta1=state.theta[:, 0].copy(),
        theta2=theta2,
        phase=psi,
        omega=gains.omega0_rad_s + gains.coupling * _coupling_sum(x / r, y / r, gains),
        stance=stance,
        swing_phase_remaining=np.where(stance, 0.0, np.pi - psi),
        hamiltonian=h,
        substeps=substeps,
    )


def phase_error(psi: np.ndarray, phase_matrix: np.ndarray) -> np.ndarray:
    """(n, n) wrapped error of the observed phase differences psi_j - psi_i against the gait."""
    return wrap_angle(psi[None, :] - psi[:, None] - phase_matrix)


def with_params(state: CpgState, params: CpgParameters) -> CpgState:
    """The same oscillator state with parameters replaced at once (a sudden switch, Fig. 3)."""
    return replace(state, params=params)
