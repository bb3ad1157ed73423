"""Kinematic dry run: the open-loop CPG and elbow IK on a scenario, with no robot and no physics.

A pre-flight check of a configuration: it integrates the CPG at the base rate in simulated time,
turns every tick into 18 joint targets, and reports what a robot would be asked to do (joint
ranges and speeds against the limits, IK reachability, gait locking). Nothing is sent anywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.core.cpg import CpgState, initial_state, phase, phase_error, step
from daisy_runtime.core.locomotion import (
    cpg_gains,
    initial_phases,
    joint_command,
    nominal_parameters,
)
from daisy_runtime.core.robot_model import leg_geometry


@dataclass(frozen=True)
class DryRunReport:
    """Results of `dry_run`. Joint arrays are (3,) per joint kind (base, shoulder, elbow)."""

    duration_s: float
    ticks: int
    q_min_rad: np.ndarray  # smallest HEBI angle commanded to each joint kind, over all legs
    q_max_rad: np.ndarray
    qd_max_rad_s: np.ndarray  # fastest commanded joint speed (finite difference per tick)
    position_limit_violations: int  # (tick, joint) pairs outside the robot's position limits
    velocity_limit_violations: int
    unreachable_ticks: int  # ticks where some leg's elbow IK took the nearest angle
    final_phase_error_rad: float  # largest |error| of the phase differences at the end
    max_substeps: int
    stance_fraction: float  # mean fraction of legs in stance


def dry_run(scenario: Scenario, duration_s: float, seed: int | None = None) -> DryRunReport:
    """Run the open-loop CPG for duration_s of simulated time at the base rate.

    With a seed, the oscillators start from random states near the cycle (a locking check);
    without one they start in step (the start-up the runtime uses).
    """
    geom = leg_geometry(scenario.robot)
    gains = cpg_gains(scenario.cpg)
    params = nominal_parameters(scenario.robot, scenario.cpg)
    state = initial_state(params, initial_phases(scenario.cpg.gait))
    if seed is not None:
        rng = np.random.default_rng(seed)
        theta = state.theta + rng.uniform(-0.3, 0.3, size=state.theta.shape)
        state = CpgState(theta=theta, params=params)
    track = np.asarray(scenario.cpg.track_y_m)
    lim = scenario.robot.joint_limits
    lo, hi = np.asarray(lim.position_min_rad), np.asarray(lim.position_max_rad)
    vmax = np.asarray(lim.velocity_max_rad_s)

    dt = 1.0 / scenario.rates.base_rate_hz
    ticks = int(round(duration_s / dt))
    q_min = np.full(3, np.inf)
    q_max = np.full(3, -np.inf)
    qd_max = np.zeros(3)
    pos_viol = vel_viol = unreachable = max_sub = 0
    stance_sum = 0.0
    q_prev = None
    out = None
    for _ in range(ticks):
        state, out = step(state, params, gains, dt)
        cmd = joint_command(geom, out, track)
        q_min = np.minimum(q_min, cmd.q.min(axis=0))
        q_max = np.maximum(q_max, cmd.q.max(axis=0))
        pos_viol += int(((cmd.q < lo) | (cmd.q > hi)).sum())
        if q_prev is not None:
            qd = np.abs(cmd.q - q_prev) / dt
            qd_max = np.maximum(qd_max, qd.max(axis=0))
            vel_viol += int((qd > vmax).sum())
        q_prev = cmd.q
        unreachable += int(not cmd.reachable.all())
        max_sub = max(max_sub, out.substeps)
        stance_sum += float(out.stance.mean())
    final_err = 0.0
    if out is not None:
        # the phase Eq. 3 locks: psi, or the raw angle with cpg.normalised_phase off
        psi = out.phase if gains.normalised_phase else phase(state.theta, state.params, False)
        final_err = float(np.abs(phase_error(psi, gains.phase_matrix, gains.duty)).max())
    return DryRunReport(
        duration_s=ticks * dt,
        ticks=ticks,
        q_min_rad=q_min,
        q_max_rad=q_max,
        qd_max_rad_s=qd_max,
        position_limit_violations=pos_viol,
        velocity_limit_violations=vel_viol,
        unreachable_ticks=unreachable,
        final_phase_error_rad=final_err,
        max_substeps=max_sub,
        stance_fraction=stance_sum / max(ticks, 1),
    )


def format_report(name: str, r: DryRunReport) -> str:
    """Human-readable lines of a dry-run report."""
    joints = ("base", "shoulder", "elbow")
    lines = [f"dry run of {name}: {r.ticks} ticks, {r.duration_s:.2f} s simulated"]
    for j, joint in enumerate(joints):
        lines.append(
            f"  {joint:8s} q in [{r.q_min_rad[j]:+.3f}, {r.q_max_rad[j]:+.3f}] rad, "
            f"|qdot| <= {r.qd_max_rad_s[j]:.3f} rad/s"
        )
    lines += [
        f"  position limit violations: {r.position_limit_violations}",
        f"  velocity limit violations: {r.velocity_limit_violations}",
        f"  ticks with an unreachable foot track: {r.unreachable_ticks}",
        f"  final gait phase error: {r.final_phase_error_rad:.4f} rad",
        f"  legs in stance on average: {100 * r.stance_fraction:.1f} %",
        f"  CPG integrator substeps per tick: at most {r.max_substeps}",
    ]
    return "\n".join(lines)


def report_ok(r: DryRunReport, phase_tolerance_rad: float = 0.05) -> bool:
    """True when nothing commanded would break a limit and the gait has locked."""
    return (
        r.position_limit_violations == 0
        and r.velocity_limit_violations == 0
        and r.unreachable_ticks == 0
        and r.final_phase_error_rad < phase_tolerance_rad
    )
