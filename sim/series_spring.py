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
explicit, k_full / J alone would be near its stability limit); the output receives tau_s.
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.sim.servo import Strategy4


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
        self.k_low = np.asarray(k_low, float)
        self.k_full = np.asarray(k_full, float)
        self.d_full = 2.0 * np.asarray(peak_nm, float) / (self.k_low + self.k_full)
        self.inertia = np.asarray(motor_inertia_kgm2, float)
        self.theta_m = np.zeros_like(self.k_low)  # rad, the motor side's angle at the output
        self.omega_m = np.zeros_like(self.k_low)  # rad/s

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """The spring relaxed: the motor side where the output is, at its speed."""
        self.theta_m = np.array(q, dtype=float)
        self.omega_m = np.array(v, dtype=float)

    def torque(self, deflection: np.ndarray) -> np.ndarray:
        """tau_s (18,) N m at deflections (rad): the stiffening curve of the module docstring."""
        d = np.asarray(deflection, float)
        inside = np.abs(d) <= self.d_full
        curved = self.k_low * d + (self.k_full - self.k_low) * d * np.abs(d) / (2 * self.d_full)
        edge = np.sign(d) * 0.5 * (self.k_low + self.k_full) * self.d_full
        return np.where(inside, curved, edge + self.k_full * (d - np.sign(d) * self.d_full))

    def stiffness(self, deflection: np.ndarray) -> np.ndarray:
        """Tangent stiffness d tau_s / d d (18,) N m/rad."""
        frac = np.minimum(np.abs(deflection) / self.d_full, 1.0)
        return self.k_low + (self.k_full - self.k_low) * frac

    def step(self, servo: Strategy4, q, v, targets, dt: float, limit_nm) -> np.ndarray:
        """One physics step of dt (s): the motor side driven by strategy 4 (targets: position,
        velocity, effort, NaN = off) against the spring, whose torque on the output (18,) N m
        is returned. limit_nm (18,): the motor's torque bound (peak and the effort limit)."""
        tau_star, effort_on, ff, pwm_v = servo.loops(q, v, *targets)
        d0 = self.theta_m - q
        tau0 = self.torque(d0)
        pwm, linear = servo.motor_pwm(tau_star, effort_on, ff, pwm_v, tau0)
        stall, w_nl = servo.stall, servo.w_nl
        motor0 = stall * (pwm - self.omega_m / w_nl)
        free = linear & (np.abs(motor0) < limit_nm)  # the loop's gain and the back-EMF act
        gain = np.where(free, servo.gains.effort_kp * effort_on, 0.0)
        damping = np.where(np.abs(motor0) < limit_nm, stall / w_nl, 0.0)
        # the drive's part that does not move with the state this step
        drive = np.where(
            np.abs(motor0) < limit_nm,
            stall * pwm + stall * gain * tau0,
            np.clip(motor0, -limit_nm, limit_nm),
        )
        k_t = self.stiffness(d0)
        jdt = self.inertia / dt
        # backward Euler: J (w1 - w0) / dt = drive - (1 + stall g) tau_s(d0 + dt w1) - D w1
        omega = (jdt * self.omega_m + drive - (1.0 + stall * gain) * tau0) / (
            jdt + damping + (1.0 + stall * gain) * k_t * dt
        )
        self.omega_m = omega
        self.theta_m = self.theta_m + dt * omega
        return self.torque(self.theta_m - q)
