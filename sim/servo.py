"""HEBI's control strategy 4, as the simulated X-series modules run it, from a gains XML.

Strategy 4 ("P feeding to T and V feeding to PWM", hebi-py's `control_strategy` docstring), in
the loop structure of HEBI's own Gazebo model of its firmware (HEBI-ROS, `case 4`):

    tau*   = clip(tau_cmd + clip(kp_p e_q + kd_p e_v, out_p), target_e)     N m
    pwm_e  = clip(ff_e tau* / tau_stall + kp_e (tau* - tau), out_e)         PWM
    pwm_v  = clip(ff_v v* / w_nl + kp_v (v* - v), out_v)                    PWM
    tau    = tau_stall (clip(pwm_e + pwm_v, +-1) - v / w_nl)                the motor line

The effort loop closes on the torque it produces, so `tau` is solved in closed form each step
(at the physics step the firmware's kHz loop is one instant). A NaN target turns its loop off;
with no position, velocity or effort target the motor sits at PWM 0 and only its back-EMF
brakes it. Not simulated: integral terms and the loops' output low-pass filters (the firmware
runs them at a rate HEBI does not publish; a kHz loop's lag is under the 5 ms physics step).
A gains file that sets an integral term is refused. With `sim.physics: ideal` the output is
rigid; with `realistic` it is the series spring's (sim/series_spring.py has the model): the
effort loop closes on the spring's torque, and the motor side is a state.

Motor line: tau_stall and w_nl per module type from the robot file (`hebi.stall_torque_nm`,
`hebi.no_load_speed_rad_s`, estimates cited there).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import hebi
import numpy as np

from daisy_runtime.core.kernels import kernel

N = 18


@dataclass(frozen=True)
class ServoGains:
    """The strategy-4 gains of 18 modules, (18,) arrays in the gains file's units."""

    position_kp: np.ndarray  # N m / rad
    position_kd: np.ndarray  # N m s / rad
    position_min_output: np.ndarray  # N m
    position_max_output: np.ndarray
    velocity_kp: np.ndarray  # PWM / (rad/s)
    velocity_feed_forward: np.ndarray  # 1: the commanded speed fed forward through the motor line
    velocity_min_output: np.ndarray  # PWM
    velocity_max_output: np.ndarray
    effort_kp: np.ndarray  # PWM / (N m)
    effort_feed_forward: np.ndarray
    effort_min_target: np.ndarray  # N m
    effort_max_target: np.ndarray
    effort_min_output: np.ndarray  # PWM
    effort_max_output: np.ndarray

    @classmethod
    def read(cls, path: str) -> ServoGains:
        """From a HEBI gains XML (read by hebi itself, as the driver sends it)."""
        cmd = hebi.GroupCommand(N)
        cmd.read_gains(path)
        return cls.off().updated(cmd, path)

    @classmethod
    def off(cls) -> ServoGains:
        """No gains yet: every loop's gains zero (a module that has received none of ours
        is never commanded before it has)."""
        return cls(**{f.name: np.zeros(N) for f in fields(cls)})

    def updated(self, cmd, where: str = "a gains command") -> ServoGains:
        """These gains with every field `cmd` (a hebi.GroupCommand) sets replaced; fields it
        leaves unset (NaN) keep their value. Integral terms are not simulated: refused."""
        for loop in ("position", "velocity", "effort"):
            ki = np.asarray(getattr(cmd, f"{loop}_ki"), float)
            if np.any(np.nan_to_num(ki) != 0.0):
                raise ValueError(
                    f"{where}: {loop} ki is set; the simulated servo has no integral term"
                )
        new = {}
        for f in fields(self):
            value = np.asarray(getattr(cmd, f.name), float)
            new[f.name] = np.where(np.isnan(value), getattr(self, f.name), value)
        return replace(self, **new)


# ServoGains' fields in this order are the rows of the kernel's gains matrix
_ROWS = tuple(f.name for f in fields(ServoGains))
(_KP, _KD, _P_MIN, _P_MAX, _V_KP, _V_FF, _V_MIN, _V_MAX) = range(8)
(_E_KP, _E_FF, _E_MIN_T, _E_MAX_T, _E_MIN, _E_MAX) = range(8, 14)


@kernel()
def spring_torque(d, k_low, k_full, d_full):
    """A series spring's torque (N m) at deflection d (rad): tangent stiffness rising linearly
    from k_low at rest to k_full at d_full (the peak torque), linear with k_full beyond."""
    if abs(d) <= d_full:
        return k_low * d + (k_full - k_low) * d * abs(d) / (2.0 * d_full)
    sign = 1.0 if d > 0 else -1.0
    return sign * 0.5 * (k_low + k_full) * d_full + k_full * (d - sign * d_full)


@kernel()
def spring_stiffness(d, k_low, k_full, d_full):
    """The spring's tangent stiffness (N m/rad) at deflection d (rad)."""
    return k_low + (k_full - k_low) * min(abs(d) / d_full, 1.0)


@kernel()
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@kernel()
def _servo_step(q, v, q_t, v_t, e_t, g, stall, w_nl, limit, spring, state, dt, out):
    """Strategy 4 (module docstring) for each module into out (N m at the output). q, v: the
    output's position (rad) and speed (rad/s); q_t, v_t, e_t: targets (NaN: that loop off); g:
    the gains matrix (_ROWS); limit: the motor's torque bound. spring (4, n): k_low, k_full,
    d_full, motor inertia, or an empty array for a rigid output; state (2, n): the motor
    side's angle and speed, stepped in place over dt (s) with backward Euler."""
    elastic = spring.shape[0] > 0
    for i in range(q.shape[0]):
        has_q, has_v, has_e = not np.isnan(q_t[i]), not np.isnan(v_t[i]), not np.isnan(e_t[i])
        v_ref = v_t[i] if has_v else 0.0
        out_p = 0.0
        if has_q:  # d on error: the error's rate is the commanded speed minus the measured one
            raw = g[_KP, i] * (q_t[i] - q[i]) + g[_KD, i] * (v_ref - v[i])
            out_p = _clip(raw, g[_P_MIN, i], g[_P_MAX, i])
        tau_star = _clip((e_t[i] if has_e else 0.0) + out_p, g[_E_MIN_T, i], g[_E_MAX_T, i])
        pwm_v = 0.0
        if has_v:
            raw = g[_V_FF, i] * v_ref / w_nl[i] + g[_V_KP, i] * (v_ref - v[i])
            pwm_v = _clip(raw, g[_V_MIN, i], g[_V_MAX, i])
        ff = g[_E_FF, i] * tau_star / stall[i]
        kp = g[_E_KP, i] if (has_q or has_e) else 0.0
        if not elastic:
            # pwm_e depends on the torque it makes: solve tau = stall (pwm_e + pwm_v - back_emf)
            back_emf = v[i] / w_nl[i]
            tau = stall[i] * (ff + kp * tau_star + pwm_v - back_emf) / (1.0 + stall[i] * kp)
            raw_e = (ff + kp * (tau_star - tau)) if (has_q or has_e) else 0.0
            pwm_e = _clip(raw_e, g[_E_MIN, i], g[_E_MAX, i])
            pwm = _clip(pwm_e + pwm_v, -1.0, 1.0)
            out[i] = _clip(stall[i] * (pwm - back_emf), -limit[i], limit[i])
            continue
        k_low, k_full, d_full, inertia = spring[0, i], spring[1, i], spring[2, i], spring[3, i]
        d0 = state[0, i] - q[i]
        tau0 = spring_torque(d0, k_low, k_full, d_full)  # what the module senses
        raw_e = (ff + kp * (tau_star - tau0)) if (has_q or has_e) else 0.0
        pwm_e = _clip(raw_e, g[_E_MIN, i], g[_E_MAX, i])
        pwm = _clip(pwm_e + pwm_v, -1.0, 1.0)
        motor0 = stall[i] * (pwm - state[1, i] / w_nl[i])
        saturated = abs(motor0) >= limit[i]
        gain = kp if (pwm_e == raw_e and pwm == pwm_e + pwm_v and not saturated) else 0.0
        damping = 0.0 if saturated else stall[i] / w_nl[i]
        drive = _clip(motor0, -limit[i], limit[i]) if saturated else stall[i] * (pwm + gain * tau0)
        k_t = spring_stiffness(d0, k_low, k_full, d_full)
        jdt = inertia / dt
        # J (w1 - w0) / dt = drive - (1 + stall g) tau_s(d0 + dt w1) - D w1, tau_s linearised
        load = 1.0 + stall[i] * gain
        omega = (jdt * state[1, i] + drive - load * tau0) / (jdt + damping + load * k_t * dt)
        state[1, i] = omega
        state[0, i] += dt * omega
        out[i] = spring_torque(state[0, i] - q[i], k_low, k_full, d_full)


class Strategy4:
    """The 18 simulated servos: torque from targets and the measured state."""

    def __init__(
        self,
        gains: ServoGains,
        stall_torque_nm: np.ndarray,
        no_load_speed_rad_s: np.ndarray,
        peak_nm: np.ndarray,
    ):
        self.gains = gains
        self.stall = np.asarray(stall_torque_nm, float)
        self.w_nl = np.asarray(no_load_speed_rad_s, float)
        self.peak = np.asarray(peak_nm, float)
        self._rigid = np.empty((0, self.stall.shape[0]))
        self._no_state = np.empty((2, 0))

    @property
    def gains(self) -> ServoGains:
        return self._gains

    @gains.setter
    def gains(self, gains: ServoGains) -> None:
        self._gains = gains
        self._matrix = np.stack([np.asarray(getattr(gains, name), float) for name in _ROWS])

    def torque(self, q, v, q_target, v_target, tau_target, limit=None) -> np.ndarray:
        """(18,) N m at a rigid output for positions q (rad), speeds v (rad/s) and the targets
        (NaN: that loop off), within +-limit (18,) N m (default: the peak torques)."""
        q, v, *targets = (np.asarray(x, float) for x in (q, v, q_target, v_target, tau_target))
        bound = self.peak if limit is None else limit
        return self.run(q, v, targets, bound, np.empty(self.stall.shape[0]))

    def run(self, q, v, targets, limit, out, spring=None, state=None, dt=0.0) -> np.ndarray:
        """Strategy 4 into out (18,) N m, every argument already an (18,) float array (the
        physics step's path: nothing converted, nothing allocated): q (rad), v (rad/s), targets
        (position, velocity, effort; NaN: off), limit (N m); spring (4, 18): k_low, k_full, d_full,
        motor inertia, and state (2, 18): the motor sides' angle (rad) and speed (rad/s), stepped
        over dt (s) in place (None: a rigid output)."""
        if spring is None:
            spring, state = self._rigid, self._no_state
        g, stall, w_nl = self._matrix, self.stall, self.w_nl
        _servo_step(q, v, *targets, g, stall, w_nl, limit, spring, state, dt, out)
        return out

    def warm_up(self) -> None:
        """Loads both compiled paths before the first physics step (no compilation inside a
        real-time step)."""
        n = self.stall.shape[0]
        zero, nan = np.zeros(n), np.full(n, np.nan)
        self.torque(zero, zero, zero, nan, nan)
        spring = np.stack([np.full(n, 50.0), np.full(n, 500.0), np.full(n, 0.1), np.ones(n)])
        state = np.zeros((2, n))
        self.run(zero, zero, (zero, nan, nan), self.peak, np.empty(n), spring, state, 0.005)
