"""The X-series module's series spring: a motor side (the gearbox's reflected rotor inertia) that
strategy 4 drives, coupled to the joint's output through a stiffening torsion spring.

HEBI senses effort from the spring's deflection and measures position and velocity after it
(sensor-actuator-facts.md, section 1), so the effort loop closes on the spring's torque and the
position loop on the output. Per module, with deflection d = theta_m - q:

    spring   tau_s(d) = k_low d + (k_full - k_low) d |d| / (2 d_full),  |d| <= d_full
             (tangent stiffness rising linearly from k_low at rest to k_full at d_full, where
             tau_s reaches the module's peak torque: d_full = 2 tau_peak / (k_low + k_full);
             linear with k_full beyond)
    motor    J w_m' = stall (pwm - w_m / w_nl) - tau_s,   theta_m' = w_m

The motor side is stepped with backward Euler, the spring and the effort loop linearised at the
step's start (the loop's gain, the back-EMF and the spring are stiff at the 5 ms physics step:
explicit, k_full / J alone would be near its stability limit); the output receives tau_s. The
step is compiled with strategy 4's loops (sim/servo.py `_servo_step`).
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.kernels import kernel
from daisy_runtime.sim.servo import Strategy4, spring_stiffness, spring_torque


# one kernel per curve, not one taking the curve as an argument: a function is no argument
# type a kernel built ahead of time can take
@kernel()
def _torques(d, spring):
    out = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        out[i] = spring_torque(d[i], spring[0, i], spring[1, i], spring[2, i])
    return out


@kernel()
def _stiffnesses(d, spring):
    out = np.empty(d.shape[0])
    for i in range(d.shape[0]):
        out[i] = spring_stiffness(d[i], spring[0, i], spring[1, i], spring[2, i])
    return out


class SeriesSpring:
    """18 series-elastic outputs: their springs (per-module stiffness) and motor-side states."""

    def __init__(
        self,
        k_low: np.ndarray,
        k_full: np.ndarray,
        peak_nm: np.ndarray,
        motor_inertia_kgm2: np.ndarray,
    ):
        """k_low, k_full (18,) N m/rad at rest and at the peak torque peak_nm (18,) N m;
        motor_inertia_kgm2 (18,): the reflected rotor inertia before the spring."""
        k_low, k_full = np.asarray(k_low, float), np.asarray(k_full, float)
        d_full = 2.0 * np.asarray(peak_nm, float) / (k_low + k_full)
        inertia = np.broadcast_to(np.asarray(motor_inertia_kgm2, float), k_low.shape)
        self.spring = np.stack([k_low, k_full, d_full, inertia])  # the kernel's layout
        self.state = np.zeros((2, k_low.shape[0]))  # motor side: angle (rad), speed (rad/s)

    @property
    def d_full(self) -> np.ndarray:
        return self.spring[2]

    @property
    def theta_m(self) -> np.ndarray:
        """(18,) rad, the motor side's angle at the output (a view: writable)."""
        return self.state[0]

    @property
    def omega_m(self) -> np.ndarray:
        return self.state[1]

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """The spring relaxed: the motor side where the output is, at its speed."""
        self.state[0] = q
        self.state[1] = v

    def torque(self, deflection: np.ndarray) -> np.ndarray:
        """tau_s (18,) N m at deflections (rad): the stiffening curve of the module docstring."""
        return _torques(np.asarray(deflection, float), self.spring)

    def stiffness(self, deflection: np.ndarray) -> np.ndarray:
        """Tangent stiffness d tau_s / d d (18,) N m/rad."""
        return _stiffnesses(np.asarray(deflection, float), self.spring)

    def step(self, servo: Strategy4, q, v, targets, dt: float, limit_nm, out=None) -> np.ndarray:
        """One physics step of dt (s): the motor side driven by strategy 4 (targets: position,
        velocity, effort, NaN = off) against the spring, whose torque on the output (18,) N m
        is written into out (default: a new array) and returned. limit_nm (18,): the motor's
        torque bound (peak and the effort limit). Every argument an (18,) float array."""
        out = np.empty(q.shape[0]) if out is None else out
        return servo.run(q, v, targets, limit_nm, out, self.spring, self.state, dt)
