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
runs them at a rate HEBI does not publish; a kHz loop's lag is under the 5 ms physics step),
and the series spring (the output is rigid). A gains file that sets an integral term is refused.

Motor line: tau_stall and w_nl per module type from the robot file (`hebi.stall_torque_nm`,
`hebi.no_load_speed_rad_s`, estimates cited there).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace

import hebi
import numpy as np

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

    def loops(self, q, v, q_target, v_target, tau_target) -> tuple:
        """The position and velocity loops and the effort loop's target for positions q (rad),
        speeds v (rad/s, after the spring on the real module) and the targets (NaN: that loop
        off): (tau_star N m, effort_on, effort feed-forward PWM, velocity loop PWM)."""
        g = self.gains
        has_q, has_v, has_e = ~np.isnan(q_target), ~np.isnan(v_target), ~np.isnan(tau_target)
        v_ref = np.where(has_v, v_target, 0.0)
        e_q = np.where(has_q, q_target - q, 0.0)
        # d on error: the error's rate is the commanded speed minus the measured one
        out_p = (
            np.clip(
                g.position_kp * e_q + g.position_kd * (v_ref - v) * has_q,
                g.position_min_output,
                g.position_max_output,
            )
            * has_q
        )
        tau_star = np.clip(
            np.where(has_e, tau_target, 0.0) + out_p, g.effort_min_target, g.effort_max_target
        )
        pwm_v = (
            np.clip(
                g.velocity_feed_forward * v_ref / self.w_nl + g.velocity_kp * (v_ref - v),
                g.velocity_min_output,
                g.velocity_max_output,
            )
            * has_v
        )
        ff = g.effort_feed_forward * tau_star / self.stall
        return tau_star, has_q | has_e, ff, pwm_v

    def motor_pwm(self, tau_star, effort_on, ff, pwm_v, tau_sensed) -> tuple:
        """The PWM the module applies with the effort loop closed on the sensed torque
        tau_sensed (N m): (pwm, unsaturated) where `unsaturated` marks modules whose effort
        loop and PWM are both inside their clips (the loop's gain acts)."""
        g = self.gains
        raw_e = (ff + g.effort_kp * (tau_star - tau_sensed)) * effort_on
        pwm_e = np.clip(raw_e, g.effort_min_output, g.effort_max_output)
        raw = pwm_e + pwm_v
        pwm = np.clip(raw, -1.0, 1.0)
        return pwm, (pwm_e == raw_e) & (pwm == raw)

    def torque(self, q, v, q_target, v_target, tau_target) -> np.ndarray:
        """(18,) N m at a rigid output for positions q (rad), speeds v (rad/s) and the targets
        (NaN: that loop off)."""
        g, stall = self.gains, self.stall
        tau_star, effort_on, ff, pwm_v = self.loops(q, v, q_target, v_target, tau_target)
        back_emf = v / self.w_nl
        # pwm_e depends on the torque it makes: solve tau = stall (pwm_e + pwm_v - back_emf)
        kp = g.effort_kp * effort_on
        tau = stall * (ff + kp * tau_star + pwm_v - back_emf) / (1.0 + stall * kp)
        pwm, _ = self.motor_pwm(tau_star, effort_on, ff, pwm_v, tau)
        return np.clip(stall * (pwm - back_emf), -self.peak, self.peak)
