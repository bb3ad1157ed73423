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
oscillator is above the ground level c_y); psi in [pi, 2 pi) is stance. `normalised_phase`
False couples the raw angle instead, the paper's literal Eq. 3 (radians: atan2(b e1, a e0) of
the normalised position e): only what Eq. 3 and the locking phase see changes; the rotation
rate is still that of psi, and the outputs (phase, stance, Eq. 8's remaining swing) are psi's.
The raw angles of legs with different a turn at different speeds, so they lock only up to an
error the coupling keeps small, never exactly.

Duty factor. The paper's oscillator turns at one speed, so each leg stands for exactly half its
cycle: right for the tripod, not for a tetrapod (4 legs down) or a wave (5 down). For a duty
factor beta the oscillators couple through a *locking phase* phi instead of psi, the time through
the cycle: phi = 2 (1 - beta) psi in swing, 2 pi (1 - beta) + 2 beta (psi - pi) in stance, so
swing is the fraction 1 - beta of phi's turn. Eq. 3 becomes

    dpsi_i/dt = w(psi_i) + lambda sum_j sin(phi_j - phi_i - Delta phi_ij),

with the natural frequency w = omega_0 in swing (a swing lasts pi / omega_0 in every gait) and
(1 - beta) / beta omega_0 in stance: uncoupled, phi then advances uniformly, and the coupling
locks the phi differences to the gait's, pulling with the paper's lambda on the ellipse's phase
(so the joints never move faster than the tripod's would for the same phase error). The speed
changes only at psi = 0 and pi, where theta1 turns round (d theta1 / d psi = 0), so the joint
velocities stay continuous. beta = 1/2 is the paper's CPG exactly (phi = psi, w = omega_0).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import cached_property
from typing import NamedTuple

import numpy as np

from daisy_runtime.core.gaits import wrap_angle
from daisy_runtime.core.kernels import kernel

# RK4's stability limit on the negative real axis is |h lambda| < 2.79; a step of half the
# fastest time scale keeps it stable with a wide margin and the phase error per tick far below
# 0.01 rad.
_STEP_RATE_FRACTION = 1.0


class GainArgs(NamedTuple):
    """CpgGains as the compiled integrator takes them (per-leg arrays (n,), (n, n) matrices)."""

    omega0: float  # rad/s
    alpha: np.ndarray
    beta: np.ndarray
    mu: float
    lam: float  # the coupling lambda_ij
    cos_m: np.ndarray  # cos and sin of the phase matrix
    sin_m: np.ndarray
    duty: float
    normalised: bool  # Eq. 3 couples psi (True) or the raw angle (module docstring)


class StepArgs(NamedTuple):
    """The compiled step's arguments after the state and targets (`CpgGains.step_args`)."""

    k: float  # oscillator units per radian
    dt: float  # s
    tau: float  # the parameter dynamics' time constant, s
    max_substeps: int
    comoving: bool
    gains: GainArgs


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
    duty: float = 0.5  # beta, the fraction of the cycle in stance (module docstring)
    # True: Eq. 3 couples the ellipse's phase psi; False: the paper's raw arctan (docstring)
    normalised_phase: bool = True

    def __post_init__(self):
        if not 0.0 < self.duty < 1.0:
            raise ValueError(f"CPG duty factor {self.duty}: expected 0 < duty < 1")

    @cached_property
    def kernel_args(self) -> GainArgs:
        """The gains as the compiled integrator takes them."""
        n = self.phase_matrix.shape[0]
        return GainArgs(
            float(self.omega0_rad_s),
            np.broadcast_to(np.asarray(self.alpha, float), (n,)).copy(),
            np.broadcast_to(np.asarray(self.beta, float), (n,)).copy(),
            float(self.mu),
            float(self.coupling),
            np.cos(self.phase_matrix),  # the coupling's cos and sin of the phase matrix
            np.sin(self.phase_matrix),
            float(self.duty),
            bool(self.normalised_phase),  # always a bool: one compiled specialisation
        )

    def step_args(self, dt_s: float) -> StepArgs:
        """The compiled step's arguments after the state and targets, for a tick of dt_s."""
        return StepArgs(
            float(self.scale),
            float(dt_s),
            float(self.parameter_tau_s),
            int(self.max_substeps),
            bool(self.comoving),
            self.kernel_args,
        )


@dataclass(frozen=True)
class CpgParameters:
    """Shape parameters of the limit cycles, (n,) arrays in radians."""

    a: np.ndarray
    b: np.ndarray
    c_x: np.ndarray
    c_y: np.ndarray

    def as_array(self) -> np.ndarray:
        """(4, n) stack a, b, c_x, c_y (made once per parameter set; do not modify it)."""
        return self._stacked

    @cached_property
    def _stacked(self) -> np.ndarray:
        return np.stack([self.a, self.b, self.c_x, self.c_y])

    @classmethod
    def from_array(cls, p: np.ndarray, copy: bool = True) -> CpgParameters:
        """From a (4, n) stack (copied unless `copy` is False: a fresh array no one else
        holds), whose rows it keeps as views. (Writeable, as every parameter array: a
        read-only one would be another type to the compiled kernels.)"""
        if copy:
            p = np.array(p, dtype=float)
        params = cls(a=p[0], b=p[1], c_x=p[2], c_y=p[3])
        params.__dict__["_stacked"] = p  # frozen dataclass: cached_property's own slot
        return params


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
    omega: np.ndarray  # Eq. 3's rate along the ellipse, dpsi/dt, rad/s
    stance: np.ndarray  # bool
    swing_phase_remaining: np.ndarray  # pi - psi for swing legs, 0 in stance (Eq. 8's T_psi)
    hamiltonian: np.ndarray  # H_i, mu^2 on the limit cycle
    substeps: int  # integrator substeps used for this tick

    @classmethod
    def of(cls, observed: tuple, substeps: int) -> CpgOutput:
        """From the compiled `_observe`'s tuple (the fields above but substeps, in order)."""
        theta1, theta2, phase, omega, stance, remaining, hamiltonian = observed
        return cls(theta1, theta2, phase, omega, stance, remaining, hamiltonian, substeps)


def initial_state(params: CpgParameters, psi0: np.ndarray) -> CpgState:
    """A state on the limit cycle (mu = 1) at phases psi0 (n,) rad."""
    theta = np.stack(
        [params.a * np.cos(psi0) + params.c_x, params.b * np.sin(psi0) + params.c_y], axis=1
    )
    return CpgState(theta=theta, params=params)


def phase(theta: np.ndarray, params: CpgParameters, normalised: bool = True) -> np.ndarray:
    """Normalised oscillator phase psi (n,) in [0, 2 pi); normalised False: Eq. 3's raw angle
    atan2(theta2 - c_y, theta1 - c_x) (theta in radians)."""
    if not normalised:
        raw = np.arctan2(theta[:, 1] - params.c_y, theta[:, 0] - params.c_x)
        return np.mod(raw, 2.0 * np.pi)
    x = (theta[:, 0] - params.c_x) / params.a
    y = (theta[:, 1] - params.c_y) / params.b
    return np.mod(np.arctan2(y, x), 2.0 * np.pi)


def locking_phase(psi: np.ndarray, duty: float = 0.5) -> np.ndarray:
    """The phase phi in [0, 2 pi) that Eq. 3 couples, for ellipse phases psi (rad) at a duty
    factor (module docstring): the time through the cycle, swing its first 1 - duty."""
    psi = np.mod(np.asarray(psi, dtype=float), 2.0 * np.pi)
    swing = 2.0 * (1.0 - duty)
    return np.where(psi < np.pi, swing * psi, swing * np.pi + 2.0 * duty * (psi - np.pi))


def ellipse_phase(phi: np.ndarray, duty: float = 0.5) -> np.ndarray:
    """The inverse of `locking_phase`: psi in [0, 2 pi) for locking phases phi (rad)."""
    phi = np.mod(np.asarray(phi, dtype=float), 2.0 * np.pi)
    swing = 2.0 * (1.0 - duty)
    return np.where(phi < swing * np.pi, phi / swing, np.pi + (phi - swing * np.pi) / (2 * duty))


def hamiltonian(theta: np.ndarray, params: CpgParameters) -> np.ndarray:
    """Eq. 2, H_i (n,)."""
    x = (theta[:, 0] - params.c_x) / params.a
    y = (theta[:, 1] - params.c_y) / params.b
    return x * x + y * y


@kernel()
def _coupling_sum(c, s, cos_m, sin_m):
    """Eq. 3's sum_j sin(psi_j - psi_i - dphi_ij) (n,), from c = cos psi, s = sin psi without
    trigonometry: with C = cos dphi, S = sin dphi it is c_i (C s - S c)_i - s_i (S s + C c)_i.
    omega_i = omega_0 + lambda times this."""
    n = c.shape[0]
    out = np.empty(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += c[i] * (cos_m[i, j] * s[j] - sin_m[i, j] * c[j])
            acc -= s[i] * (sin_m[i, j] * s[j] + cos_m[i, j] * c[j])
        out[i] = acc
    return out


@kernel()
def _locking_direction(x, y, duty):
    """(cos phi, sin phi, dphi/dpsi) at the normalised oscillator position (x, y) (module
    docstring's duty factor); at duty 1/2, phi = psi and no trigonometry is needed."""
    r = np.sqrt(max(x * x + y * y, 1e-24))
    if duty == 0.5:
        return x / r, y / r, 1.0
    psi = np.arctan2(y, x) % (2.0 * np.pi)
    if psi < np.pi:  # swing
        slope = 2.0 * (1.0 - duty)
        phi = slope * psi
    else:
        slope = 2.0 * duty
        phi = 2.0 * np.pi * (1.0 - duty) + slope * (psi - np.pi)
    return np.cos(phi), np.sin(phi), slope


@kernel()
def _phase_rates(e0, e1, a, b, omega0, lam, cos_m, sin_m, duty, normalised):
    """dpsi/dt (n,) at normalised positions e0, e1 (n,): Eq. 3 with the natural frequency of
    the duty factor and the Kuramoto coupling of the locking phases (through cos_m, sin_m of
    the phase matrix, see `_coupling_sum`), taken from psi or, normalised False, from the raw
    angle atan2(b e1, a e0) (a, b (n,) in any one unit for both)."""
    n = e0.shape[0]
    u0, u1, natural = np.empty(n), np.empty(n), np.empty(n)
    for i in range(n):
        if normalised:
            u0[i], u1[i], slope = _locking_direction(e0[i], e1[i], duty)
        else:  # Eq. 3's raw arctan((theta2 - c_y) / (theta1 - c_x)), the paper's literal form
            u0[i], u1[i], slope = _locking_direction(a[i] * e0[i], b[i] * e1[i], duty)
        # w = Omega / (dphi/dpsi), Omega = 2 (1 - duty) omega_0: omega_0 in swing
        natural[i] = 2.0 * (1.0 - duty) * omega0 / slope
    return natural + lam * _coupling_sum(u0, u1, cos_m, sin_m)


@kernel()
def _derivative(x, p, gains, out):
    """Eq. 1 in oscillator units into out (n, 2): x (n, 2) state, p (4, n) scaled a, b, c_x,
    c_y, gains a GainArgs; the rotation at Eq. 3's rate (`_phase_rates`), the forcing toward
    H = mu^2 (alpha along theta1, beta along theta2)."""
    omega0, alpha, beta, mu, lam, cos_m, sin_m, duty, normalised = gains
    n = x.shape[0]
    e0, e1 = np.empty(n), np.empty(n)
    for i in range(n):
        e0[i] = (x[i, 0] - p[2, i]) / p[0, i]  # on the unit circle at the limit cycle
        e1[i] = (x[i, 1] - p[3, i]) / p[1, i]
    # Eq. 3
    rate = _phase_rates(e0, e1, p[0], p[1], omega0, lam, cos_m, sin_m, duty, normalised)
    for i in range(n):
        a, b = p[0, i], p[1, i]
        rot = a * b * rate[i]  # (ab/2) omega * 2
        g0, g1 = e0[i] / a, e1[i] / b  # dH/dtheta / 2
        excess = 2.0 * (mu * mu - (e0[i] * e0[i] + e1[i] * e1[i]))
        out[i, 0] = -rot * g1 + alpha[i] * excess * g0
        out[i, 1] = rot * g0 + beta[i] * excess * g1


@kernel()
def _integrate(theta, p_rad, target_rad, k, n_sub, h, blend, comoving, gains):
    """n_sub classical RK4 substeps of h (s) of Eq. 1, in oscillator units (radians times k),
    with the parameters following their targets exactly (dp/dt = (p_target - p) / tau,
    `blend` = 1 - exp(-h / tau)); returns the new (theta (n, 2), p (4, n)) in radians.
    gains a GainArgs."""
    n = theta.shape[0]
    x = theta * k
    p = p_rad * k
    p_target = target_rad * k
    settled = np.array_equal(p, p_target)  # the common case: nothing to blend
    k1, k2, k3, k4 = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
    xs = np.empty((n, 2))
    p_next = p.copy()
    p_mid = p.copy()
    for _ in range(n_sub):
        if not settled:
            p_next = p + blend * (p_target - p)
            p_mid = 0.5 * (p + p_next)
            if comoving:
                # Carry the state with its cycle: same normalised position (same phase, same
                # H) on the changed ellipse, so a parameter change moves the joint trajectory
                # rather than the oscillator's phase (IV-B's "already converged", made exact).
                for i in range(n):
                    x[i, 0] = p_next[2, i] + p_next[0, i] * (x[i, 0] - p[2, i]) / p[0, i]
                    x[i, 1] = p_next[3, i] + p_next[1, i] * (x[i, 1] - p[3, i]) / p[1, i]
                p = p_next
                p_mid = p_next
        else:
            p_next = p
            p_mid = p
        _derivative(x, p, gains, k1)
        xs[:] = x + 0.5 * h * k1
        _derivative(xs, p_mid, gains, k2)
        xs[:] = x + 0.5 * h * k2
        _derivative(xs, p_mid, gains, k3)
        xs[:] = x + h * k3
        _derivative(xs, p_next, gains, k4)
        x += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        p = p_next
    return x / k, p / k


@kernel()
def _fastest_rate(theta, p_rad, k, omega0, alpha, beta, mu, lam, duty, normalised):
    """Upper estimate (1/s) of the largest eigenvalue of Eq. 1's Jacobian at theta (rad; the
    oscillators run at k times that).

    The forcing is cubic in the distance from the cycle: far from it (a random start, or a
    sudden jump of c_x) it is many times stiffer than on it, so the step must follow.
    """
    x, p = theta * k, p_rad * k
    n = x.shape[0]
    forcing, stretch = 0.0, 1.0
    for i in range(n):
        a, b = p[0, i], p[1, i]
        h = ((x[i, 0] - p[2, i]) / a) ** 2 + ((x[i, 1] - p[3, i]) / b) ** 2
        f = max(alpha[i] * 2.0 / a**2, beta[i] * 2.0 / b**2) * (abs(mu * mu - h) + 2.0 * h)
        forcing = max(forcing, f)
        if not normalised:  # the raw angle turns up to max(a/b, b/a) times as fast as psi
            stretch = max(stretch, a / b, b / a)
    # Rotation along the cycle is at |omega| <= w + lambda n (w: omega_0, in stance times
    # (1 - duty) / duty); the Kuramoto term relaxes phase errors at up to lambda n (times the
    # raw angle's stretch when it couples).
    natural = abs(omega0) * max(1.0, (1.0 - duty) / duty)
    return forcing + natural + 2.0 * lam * n * stretch


def step(
    state: CpgState, targets: CpgParameters, gains: CpgGains, dt_s: float
) -> tuple[CpgState, CpgOutput]:
    """Advance the CPG by one controller tick dt_s toward the parameter targets.

    Classical RK4 with as many equal substeps as the stiffness needs (at least one). On the
    limit cycle with Table I gains one substep of 20 ms suffices; after a random start or a
    parameter jump the cubic forcing is much stiffer and the step count rises for a few ticks.
    The integration is compiled (numba): it is ~40 small array operations per substep, whose
    per-call overhead in numpy would take much of the 50 Hz tick.
    """
    theta, p, n_sub, observed = _step(
        state.theta, state.params.as_array(), targets.as_array(), *gains.step_args(dt_s)
    )
    return stepped_state(state, theta, p, dt_s), CpgOutput.of(observed, n_sub)


def stepped_state(state: CpgState, theta: np.ndarray, p: np.ndarray, dt_s: float) -> CpgState:
    """The state after a compiled step returned theta (n, 2) and p (4, n), both fresh arrays."""
    return CpgState(
        theta=theta, params=CpgParameters.from_array(p, copy=False), time_s=state.time_s + dt_s
    )


@kernel()
def _step(theta, p_rad, target_rad, k, dt, tau, max_substeps, comoving, gains):
    """`step`'s numerics in one compiled call: the substep count from the stiffness, RK4 with
    exact parameter blending (`_integrate`), and the outputs of the new state (`_observe`,
    CpgOutput's fields in order)."""
    omega0, alpha, beta, mu, lam, cos_m, sin_m, duty, normalised = gains
    rate = _fastest_rate(theta, p_rad, k, omega0, alpha, beta, mu, lam, duty, normalised)
    n_sub = min(max(int(np.ceil(dt * rate / _STEP_RATE_FRACTION)), 1), max_substeps)
    h = dt / n_sub
    blend = 1.0 - np.exp(-h / tau)  # exact over one substep
    x, p = _integrate(theta, p_rad, target_rad, k, n_sub, h, blend, comoving, gains)
    observed = _observe(x, p[0], p[1], p[2], p[3], omega0, lam, cos_m, sin_m, duty, normalised)
    return x, p, n_sub, observed


def observe(state: CpgState, gains: CpgGains, substeps: int = 0) -> CpgOutput:
    """Outputs of a CPG state: clamped joint commands, phase, stance and remaining swing."""
    p = state.params
    omega0, _, _, _, lam, cos_m, sin_m, duty, normalised = gains.kernel_args
    args = (omega0, lam, cos_m, sin_m, duty, normalised)
    observed = _observe(state.theta, p.a, p.b, p.c_x, p.c_y, *args)
    return CpgOutput.of(observed, substeps)


@kernel()
def _observe(theta, a, b, c_x, c_y, omega0, lam, cos_m, sin_m, duty, normalised):
    """The outputs of a state, CpgOutput's fields but the substeps, each (n,): theta1,
    theta2 clamped at c_y, psi in [0, 2 pi), Eq. 3's rate dpsi/dt, stance (psi >= pi), the
    swing phase remaining (pi - psi in swing, 0 in stance) and H."""
    n = theta.shape[0]
    theta1, theta2, psi, h = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    stance, remaining = np.empty(n, dtype=np.bool_), np.empty(n)
    e0, e1 = np.empty(n), np.empty(n)
    for i in range(n):
        x = (theta[i, 0] - c_x[i]) / a[i]
        y = (theta[i, 1] - c_y[i]) / b[i]
        e0[i], e1[i] = x, y
        h[i] = x * x + y * y
        psi[i] = np.arctan2(y, x) % (2.0 * np.pi)
        theta1[i] = theta[i, 0]
        theta2[i] = max(theta[i, 1], c_y[i])  # ground contact clamp (Section V)
        stance[i] = psi[i] >= np.pi
        remaining[i] = 0.0 if stance[i] else np.pi - psi[i]
    omega = _phase_rates(e0, e1, a, b, omega0, lam, cos_m, sin_m, duty, normalised)
    return theta1, theta2, psi, omega, stance, remaining, h


def phase_error(psi: np.ndarray, phase_matrix: np.ndarray, duty: float = 0.5) -> np.ndarray:
    """(n, n) wrapped error of the observed locking-phase differences phi_j - phi_i (from the
    ellipse phases psi at the duty factor) against the gait's phase matrix."""
    phi = locking_phase(psi, duty)
    return wrap_angle(phi[None, :] - phi[:, None] - phase_matrix)


def with_params(state: CpgState, params: CpgParameters) -> CpgState:
    """The same oscillator state with parameters replaced at once (a sudden switch, Fig. 3)."""
    return replace(state, params=params)
