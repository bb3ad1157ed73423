"""From a scenario's CPG settings to oscillator gains, parameters and 18 joint commands.

The stance geometry of Fig. 4: the config gives Eq. 15's c_x0, the stride s and the tracks d_i;
Eq. 11 inverted gives each stroke's back end m_i, and Eq. 10-11 give the a_i that keep the stride
s on the ground. Joint 3 comes from the elbow IK of Eq. 5 / Eq. 12.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import Cpg
from daisy_runtime.config import Robot as RobotConfig
from daisy_runtime.core.cpg import CpgGains, CpgOutput, CpgParameters, ellipse_phase
from daisy_runtime.core.gaits import duty_factor, phase_lags, phase_matrix
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import (
    COS_MIN_KNEE_BEND,
    LegGeometry,
    actuator_from_paper_kernel,
    elbow_theta3,
    level_stance_c_y,
    plane_ik,
    stance_back_end,
    stance_parameters,
    track_point_theta1,
)
from daisy_runtime.core.robot_model import leg_geometry


@dataclass(frozen=True)
class StanceGeometry:
    """Where each grounded foot walks, in the track frame (kinematics module). Arrays (6,)."""

    u_back_m: np.ndarray  # m_i: back end of the stance stroke (track u, m, positive backward)
    stride_m: float  # s
    track_y_m: np.ndarray  # d_i: body-frame y of the foot track


@dataclass(frozen=True)
class JointCommand:
    """Joint targets for one tick."""

    theta: np.ndarray  # (6, 3) paper joint angles, rad
    q: np.ndarray  # (6, 3) HEBI module angles, rad (row = leg, column = joint)
    # (6,) False where the elbow IK had to take the nearest angle, or the level stance's IK the
    # least knee bend (`level_offset_within`)
    reachable: np.ndarray


def cpg_gains(cfg: Cpg, n_legs: int = 6) -> CpgGains:
    """Oscillator gains from the scenario's `cpg` section (Table I defaults)."""
    return CpgGains(
        omega0_rad_s=cfg.omega0_rad_s,
        alpha=np.full(n_legs, cfg.alpha),
        beta=np.full(n_legs, cfg.beta),
        mu=cfg.mu,
        coupling=cfg.coupling,
        phase_matrix=phase_matrix(cfg.gait),
        parameter_tau_s=cfg.parameter_tau_s,
        scale=cfg.oscillator_scale,
        comoving=cfg.comoving_parameters,
        duty=duty_factor(cfg.gait),
        normalised_phase=cfg.normalised_phase,
    )


def walking_speed(stride_m: float, omega0_rad_s: float, duty: float) -> float:
    """Body speed (m/s) of a gait: each foot strokes the stride s on the ground while its
    oscillator turns pi in stance at (1 - duty) / duty omega_0 (cpg.py): at the tripod's 1/2,
    v = 2 s omega_0 / 2 pi."""
    return stride_m * omega0_rad_s * (1.0 - duty) / (duty * np.pi)


def nominal_stance(geom: LegGeometry, cfg: Cpg) -> StanceGeometry:
    """The stance of Eq. 15: the stroke whose centre angle is c_x0 on each track d_i."""
    track = np.asarray(cfg.track_y_m, dtype=float)
    u_back = stance_back_end(geom, np.radians(cfg.c_x0_deg), cfg.stride_m, track)
    return StanceGeometry(u_back_m=u_back, stride_m=cfg.stride_m, track_y_m=track)


def stance_cpg_parameters(
    geom: LegGeometry, stance: StanceGeometry, b_rad: np.ndarray, c_y_rad: np.ndarray
) -> CpgParameters:
    """a and c_x of Eq. 10-11 for a stance geometry, with the given b and c_y."""
    sp = stance_parameters(geom, stance.u_back_m, stance.stride_m, stance.track_y_m)
    b, c_y = np.asarray(b_rad, dtype=float), np.asarray(c_y_rad, dtype=float)
    return CpgParameters(a=sp.a, b=b, c_x=sp.c_x, c_y=c_y)


@kernel()
def swing_track(track_lift_m, track_land_m, psi):
    """Body-frame y (m) of a swinging foot's track at phase psi in [0, pi] (compiled, scalars):
    from the track it lifted off to the corrected one, with the (1 - cos psi) / 2 profile of the
    theta1 sweep."""
    return track_lift_m + (track_land_m - track_lift_m) * 0.5 * (1.0 - np.cos(psi))


@kernel()
def tracks_in_use(track_lift_m, track_land_m, phase):
    """(n,) the tracks the feet are on at CPG phases `phase` (n,) rad: a swing (psi < pi) moves
    from track_lift_m to track_land_m (`swing_track`), a grounded foot stays on its own."""
    out = np.empty(phase.shape[0])
    for i in range(phase.shape[0]):
        psi = min(phase[i] % (2.0 * np.pi), np.pi)
        out[i] = swing_track(track_lift_m[i], track_land_m[i], psi)
    return out


@kernel()
def lateral_shift(phase, lateral_landed_m, lateral_target_m):
    """(n,) body-frame y (m) that the lateral strides (core/steering.py, positive rightward)
    add to the feet's tracks at CPG phases `phase` (n,) rad: -l/2 cos psi, from +l/2 at
    touchdown to -l/2 at lift-off over the stance (the cos profile of theta1's sweep, so the
    foot moves straight) and back over the swing, l blending from the stride the leg stood on
    to its next one as the track does (`swing_track`)."""
    out = np.empty(phase.shape[0])
    for i in range(phase.shape[0]):
        psi = phase[i] % (2.0 * np.pi)
        stride = lateral_landed_m[i]
        if psi < np.pi:
            stride += (lateral_target_m[i] - stride) * 0.5 * (1.0 - np.cos(psi))
        out[i] = -0.5 * stride * np.cos(psi)
    return out


@kernel()
def shifted_track_theta1(theta1, track_m, lateral_m, base_y, side, f):
    """(n,) theta1 (rad) that keeps each foot's place u along its track (track_m, body y, m)
    when the track moves by lateral_m (`lateral_shift`): at a fixed theta1 a moved track would
    also move the foot along it (u = v tan theta1 - f / cos theta1). Legs not shifted keep
    theta1 exactly."""
    out = theta1.copy()
    for i in range(theta1.shape[0]):
        if lateral_m[i] != 0.0:
            v = side[i] * (track_m[i] - base_y[i])
            u = v * np.tan(theta1[i]) - f / np.cos(theta1[i])
            moved = side[i] * (track_m[i] + lateral_m[i] - base_y[i])
            out[i] = track_point_theta1(u, moved, f)
    return out


def nominal_parameters(robot: RobotConfig, cfg: Cpg) -> CpgParameters:
    """CPG parameters of the scenario's nominal gait (Eq. 15 and Eq. 10-11), with the ground
    level c_y that stands the body level at cfg.body_height_m plus Eq. 15's c_y0."""
    geom = leg_geometry(robot)
    track = np.asarray(cfg.track_y_m, dtype=float)
    c_x = np.radians(cfg.c_x0_deg)
    level = level_stance_c_y(geom, c_x, track, cfg.body_height_m, robot.geometry.foot_radius_m)
    return stance_cpg_parameters(
        geom,
        nominal_stance(geom, cfg),
        b_rad=np.full(6, cfg.step_height_rad),
        c_y_rad=level + np.radians(cfg.c_y0_deg),
    )


def initial_phases(gait: str, first_swing_leg: int = 0) -> np.ndarray:
    """Phases (6,) rad that put the gait in step, with `first_swing_leg`'s group about to lift.

    psi = 0 is the start of swing; the leg groups follow the gait's lags behind it, in the
    locking phase of the gait's duty factor (cpg.py).
    """
    lags = phase_lags(gait)
    phi = np.mod(-2.0 * np.pi * (lags - lags[first_swing_leg]), 2.0 * np.pi)
    return ellipse_phase(phi, duty_factor(gait))


def level_ground_offset(
    geom: LegGeometry,
    theta1: np.ndarray,
    c_x: np.ndarray,
    track_y_m: np.ndarray,
    foot_dz_m: float,
) -> np.ndarray:
    """theta2 offset (6,) rad that keeps a grounded foot at one height along the whole stroke.

    With theta2 held at c_y (the ground clamp) the foot's height changes with theta1, because
    the reach rho = (v - f sin theta1) / cos theta1 does (2 to 4 cm over Daisy's strokes): the
    body bobs and the stroke's ends leave the ground, shortening the step. The offset is the
    shoulder angle that reaches foot_dz_m (the foot's height below the joint-2 axis at the
    stance's body height) at the present reach minus the one at the stroke's centre c_x, so it
    is zero at the centre and c_y keeps its meaning (ground level, attitude correction).
    """
    t1, cx, v = np.broadcast_arrays(
        np.asarray(theta1, float), np.asarray(c_x, float), geom.track_v(track_y_m)
    )
    out = _level_many(
        t1.ravel(),
        cx.ravel(),
        v.ravel(),
        geom.foot_forward_offset_m,
        float(foot_dz_m),
        geom.upper_link_m,
        geom.lower_link_m,
    )
    return out.reshape(t1.shape)


@kernel()
def _level_many(theta1, c_x, v, f, foot_dz, l2, l3):
    out = np.empty(theta1.shape[0])
    for i in range(theta1.shape[0]):
        out[i] = level_offset(theta1[i], c_x[i], v[i], f, foot_dz, l2, l3)
    return out


@kernel()
def level_offset(theta1, c_x, v, f, foot_dz, l2, l3):
    """`level_ground_offset` for one leg (compiled, scalars; v the track's outward distance)."""
    return level_offset_within(theta1, c_x, v, f, foot_dz, l2, l3)[0]


@kernel()
def level_offset_within(theta1, c_x, v, f, foot_dz, l2, l3):
    """(`level_offset`, whether the level foot at theta1 is within the reach of a knee bent by
    MIN_KNEE_BEND_RAD). Beyond it the offset is the one at that reach: the foot stays a little
    above level there instead of the shoulder and elbow racing toward a straight leg."""
    rho = (v - f * np.sin(theta1)) / np.cos(theta1)
    # the reach at the least bend, at this height: rho^2 + dz^2 = l2^2 + l3^2 + 2 l2 l3 cos
    far = np.sqrt(
        max(l2 * l2 + l3 * l3 + 2.0 * l2 * l3 * COS_MIN_KNEE_BEND - foot_dz * foot_dz, 0.0)
    )
    now = plane_ik(min(rho, far), foot_dz, l2, l3)[0]
    centre = plane_ik(min((v - f * np.sin(c_x)) / np.cos(c_x), far), foot_dz, l2, l3)[0]
    return now - centre, rho <= far


def stance_foot_dz(robot: RobotConfig, cfg: Cpg) -> float:
    """Height (m) of a grounded foot centre relative to the joint-2 axis at cfg.body_height_m."""
    g = robot.geometry
    return -cfg.body_height_m + g.foot_radius_m - g.mount_height_m - g.shoulder_height_m


def joint_command(
    geom: LegGeometry,
    out: CpgOutput,
    track_y_m: np.ndarray,
    c_x: np.ndarray | None = None,
    foot_dz_m: float | None = None,
) -> JointCommand:
    """Joint targets from one CPG output: theta1 as it is, the clamped theta2, theta3 by the
    elbow IK (Eq. 5; Eq. 12 when track_y_m already holds d_i + Delta Y_i).

    With c_x and foot_dz_m given, theta2 also gets `level_ground_offset` (the level-stance
    option, on by default in config); without, theta2 is the CPG's output untouched, as in the
    paper.
    """
    level = foot_dz_m is not None and c_x is not None
    theta, q, reachable = joint_command_kernel(
        out.theta1,
        out.theta2,
        out.theta1 if c_x is None else np.asarray(c_x, float),
        np.broadcast_to(np.asarray(track_y_m, float), out.theta1.shape),
        level,
        0.0 if foot_dz_m is None else float(foot_dz_m),
        geom.mount_angle_rad,
        *geom.kernel_args,
    )
    return JointCommand(theta=theta, q=q, reachable=reachable)


@kernel()
def joint_command_kernel(
    theta1, theta2, c_x, track_y, level, foot_dz, gamma, base_x, base_y, side, f, l2, l3, z0
):
    """`joint_command` compiled (it runs every 50 Hz tick): the level-ground offset
    (`level_ground_offset`), the elbow IK (Eq. 5 / 12) and the HEBI mapping
    (`actuator_from_paper`), per leg, from the same compiled formulas."""
    n = theta1.shape[0]
    theta = np.empty((n, 3))
    reachable = np.empty(n, dtype=np.bool_)
    for i in range(n):
        v = side[i] * (track_y[i] - base_y[i])
        t2 = theta2[i]
        within = True
        if level:
            offset, within = level_offset_within(theta1[i], c_x[i], v, f, foot_dz, l2, l3)
            t2 += offset
        t3, reachable[i] = elbow_theta3(theta1[i], t2, v, f, l2, l3)
        reachable[i] &= within
        theta[i, 0], theta[i, 1], theta[i, 2] = theta1[i], t2, t3
    return theta, actuator_from_paper_kernel(theta, gamma, side), reachable
