"""Daisy leg kinematics in the paper's joint space, vectorised over the six legs.

Frames and conventions (tested explicitly in tests/test_kinematics.py):

* Body frame: x forward, y left, z up, origin at the centre of the leg-mount plane.
  Legs in the paper's order: 1 left front, 2 right front, 3 left middle, 4 right middle,
  5 left back, 6 right back (array index i = leg - 1).
* Track frame of leg i (horizontal, origin on the leg's joint-1 axis): u points backward (-x),
  v points outward (away from the body's x axis, +y on the left, -y on the right). The paper's
  Fig. 4 is drawn in these coordinates for every leg at once.
* Paper joint space (what the CPG outputs, Eq. 1-5):
    - theta1: horizontal shoulder, measured from the lateral direction (the leg's v axis),
      positive moves the foot backward (+u). The stance sweeps theta1 upward, the swing downward.
    - theta2: vertical shoulder, angle of the upper link above horizontal, positive lifts the foot.
    - theta3: elbow, the interior angle between the two links (pi = straight leg), set by the
      closed-form IK of Eq. 5 / Eq. 12.
* Actuator space: the HEBI module angles (`actuator_from_paper`), whose zero is the leg
  pointing radially along its mount angle, stretched and horizontal. The signs follow HEBI's
  X5-HeavyBracket mounts: `left-inside` on left legs, `right-inside` on right legs.

The leg is the chain HEBI's kinematic library builds (X8-9, X5-HeavyBracket, X8-16, X5 link
0.325 m twist pi, X8-9, X5 link 0.325 m): the joint-2 axis sits `shoulder_height_m` above the
joint-1 base, on the joint-1 axis; the foot ends `foot_forward_offset_m` ahead of the leg's
vertical plane (the bracket and actuator offsets, the same forward for left and right legs).
The paper's Eq. 5 neglects that offset; the IK here keeps it, and reduces to Eq. 5 exactly when it
is zero (tested).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

N_LEGS = 6


@dataclass(frozen=True)
class LegGeometry:
    """Geometry of the six legs. Arrays are shape (6,), lengths in m, angles in rad."""

    mount_angle_rad: np.ndarray  # gamma_i: leg base about body z, from body x
    mount_radius_m: np.ndarray  # distance of the joint-1 axis from the body origin
    mount_height_m: float  # z of the leg base frames in the body frame
    shoulder_height_m: float  # joint-2 axis above the leg base frame
    foot_forward_offset_m: float  # foot ahead of the leg's vertical plane (track frame -u)
    upper_link_m: float  # L2, joint 2 to joint 3
    lower_link_m: float  # L3, joint 3 to the foot centre

    @cached_property
    def side(self) -> np.ndarray:
        """+1 for left legs (mount angle in (0, pi)), -1 for right legs."""
        return np.where(np.sin(self.mount_angle_rad) > 0.0, 1.0, -1.0)

    @cached_property
    def joint_signs(self) -> np.ndarray:
        """(6, 3) d theta / d q: the sign between paper and HEBI angles of each joint."""
        return np.stack([self.side, -self.side, self.side], axis=1)

    @cached_property
    def base_xy_m(self) -> np.ndarray:
        """(6, 2) joint-1 axis positions in the body frame."""
        g = self.mount_angle_rad
        return np.stack([self.mount_radius_m * np.cos(g), self.mount_radius_m * np.sin(g)], axis=1)

    def track_v(self, track_y_m: np.ndarray) -> np.ndarray:
        """Outward distance v of a foot track at body-frame y = track_y_m from each joint-1 axis."""
        return self.side * (np.asarray(track_y_m, dtype=float) - self.base_xy_m[:, 1])


# --- forward kinematics -------------------------------------------------------------------------


def horizontal_reach(geom: LegGeometry, theta2: np.ndarray, theta3: np.ndarray) -> np.ndarray:
    """rho: horizontal distance of the foot from the joint-1 axis in the leg plane (m)."""
    return geom.upper_link_m * np.cos(theta2) - geom.lower_link_m * np.cos(theta2 + theta3)


def foot_track_uv(geom: LegGeometry, theta1: np.ndarray, rho: np.ndarray) -> tuple[np.ndarray, ...]:
    """Foot (u, v) in the track frame for joint-1 angle theta1 and reach rho."""
    f = geom.foot_forward_offset_m
    s, c = np.sin(theta1), np.cos(theta1)
    return rho * s - f * c, rho * c + f * s


def forward_kinematics(geom: LegGeometry, theta: np.ndarray) -> np.ndarray:
    """Foot centres in the body frame, (6, 3) m, from paper joint angles theta (6, 3) rad."""
    theta = np.asarray(theta, dtype=float)
    t1, t2, t3 = theta[:, 0], theta[:, 1], theta[:, 2]
    u, v = foot_track_uv(geom, t1, horizontal_reach(geom, t2, t3))
    base = geom.base_xy_m
    feet = np.empty((theta.shape[0], 3))
    feet[:, 0] = base[:, 0] - u
    feet[:, 1] = base[:, 1] + geom.side * v
    feet[:, 2] = (
        geom.mount_height_m
        + geom.shoulder_height_m
        + geom.upper_link_m * np.sin(t2)
        - geom.lower_link_m * np.sin(t2 + t3)
    )
    return feet


def foot_jacobian(geom: LegGeometry, theta: np.ndarray) -> np.ndarray:
    """d(foot position, body frame) / d(paper joint angles): (6, 3, 3), row = x, y, z (m/rad)."""
    theta = np.asarray(theta, dtype=float)
    t1, t2, t3 = theta[:, 0], theta[:, 1], theta[:, 2]
    l2, l3 = geom.upper_link_m, geom.lower_link_m
    rho = horizontal_reach(geom, t2, t3)
    u, v = foot_track_uv(geom, t1, rho)
    drho2 = -l2 * np.sin(t2) + l3 * np.sin(t2 + t3)
    drho3 = l3 * np.sin(t2 + t3)
    s1, c1 = np.sin(t1), np.cos(t1)
    side = geom.side
    jac = np.empty((theta.shape[0], 3, 3))
    # x = bx - u, with du/dtheta1 = v and du/drho = sin(theta1)
    jac[:, 0, 0], jac[:, 0, 1], jac[:, 0, 2] = -v, -s1 * drho2, -s1 * drho3
    # y = by + side v, with dv/dtheta1 = -u and dv/drho = cos(theta1)
    jac[:, 1, 0], jac[:, 1, 1], jac[:, 1, 2] = -side * u, side * c1 * drho2, side * c1 * drho3
    # z = const + L2 sin(theta2) - L3 sin(theta2 + theta3)
    jac[:, 2, 0], jac[:, 2, 1], jac[:, 2, 2] = 0.0, rho, -l3 * np.cos(t2 + t3)
    return jac


def actuator_jacobian(geom: LegGeometry, theta: np.ndarray) -> np.ndarray:
    """d(foot position) / d(HEBI module angles) (6, 3, 3) at paper angles theta (6, 3)."""
    # theta = (side q1 + ..., -side q2, side q3 + pi): a per-joint sign flip
    return foot_jacobian(geom, theta) * geom.joint_signs[:, None, :]


# --- inverse kinematics --------------------------------------------------------------------------


@dataclass(frozen=True)
class ElbowSolution:
    """Result of the closed-form elbow IK: theta3 (6,) rad and where the target was reachable."""

    theta3: np.ndarray
    reachable: np.ndarray  # (6,) bool; where False, theta3 is the nearest reachable elbow angle


def elbow_ik(
    geom: LegGeometry, theta1: np.ndarray, theta2: np.ndarray, track_y_m: np.ndarray
) -> ElbowSolution:
    """Closed-form elbow angle that puts the foot on the track at body-frame y = track_y_m.

    Eq. 5, and Eq. 12 when the caller passes track_y_m = d_i + Delta Y_i. The paper writes
    d_i / cos(theta1) for the reach; with the foot's forward offset f the reach is
    (v - f sin theta1) / cos theta1, which is Eq. 5's term for f = 0.
    """
    v = geom.track_v(track_y_m)
    cos1 = np.cos(theta1)
    rho = (v - geom.foot_forward_offset_m * np.sin(theta1)) / cos1
    arg = (rho - geom.upper_link_m * np.cos(theta2)) / geom.lower_link_m
    reachable = (np.abs(arg) <= 1.0) & (cos1 > 1e-6)
    theta3 = np.pi / 2 + np.arcsin(np.clip(arg, -1.0, 1.0)) - theta2  # Eq. 5 / Eq. 12
    return ElbowSolution(theta3=theta3, reachable=reachable)


def leg_plane_ik(geom: LegGeometry, rho: np.ndarray, dz: np.ndarray) -> tuple[np.ndarray, ...]:
    """theta2, theta3 (6,) rad that put the foot at reach rho and height dz below/above the
    joint-2 axis (both m, in the leg's vertical plane), elbow bent downward (knee up).

    With phi = theta2 + theta3 - pi the lower link's angle above horizontal, the leg is the
    planar two-link arm rho = L2 cos theta2 + L3 cos phi, dz = L2 sin theta2 + L3 sin phi.
    """
    l2, l3 = geom.upper_link_m, geom.lower_link_m
    cos_bend = (rho**2 + dz**2 - l2**2 - l3**2) / (2.0 * l2 * l3)
    bend = np.arccos(np.clip(cos_bend, -1.0, 1.0))  # theta2 - phi
    theta2 = np.arctan2(dz, rho) + np.arctan2(l3 * np.sin(bend), l2 + l3 * np.cos(bend))
    return theta2, np.pi - bend


def level_stance_c_y(
    geom: LegGeometry,
    c_x: np.ndarray,
    track_y_m: np.ndarray,
    body_height_m: float,
    foot_radius_m: float,
) -> np.ndarray:
    """The ground level c_y (6,) rad that stands the body at body_height_m over flat ground.

    At the stroke's centre (theta1 = c_x, on the track) every foot then touches the same plane,
    so the body stands level; Eq. 15's c_y0 is an offset on top of this.
    """
    v = geom.track_v(track_y_m)
    rho = (v - geom.foot_forward_offset_m * np.sin(c_x)) / np.cos(c_x)
    dz = -body_height_m + foot_radius_m - geom.mount_height_m - geom.shoulder_height_m
    theta2, _ = leg_plane_ik(geom, rho, np.full_like(rho, dz))
    return theta2


def theta1_for_track_point(geom: LegGeometry, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Joint-1 angle (rad) that puts the foot above the track-frame point (u, v).

    The foot sits at polar angle theta1 - asin(f / R) from the v axis (R = |(u, v)|), so the
    inverse is closed-form; for f = 0 it is the paper's arctan(u / v) of Eq. 11.
    """
    radius = np.hypot(u, v)
    return np.arctan2(u, v) + np.arcsin(geom.foot_forward_offset_m / radius)


# --- stance geometry (Fig. 4, Eq. 10-11) ---------------------------------------------------------


@dataclass(frozen=True)
class StanceParameters:
    """CPG parameters that realise a stance stroke. Arrays (6,)."""

    c_x: np.ndarray  # rad, centre of the theta1 sweep
    a: np.ndarray  # rad, half the theta1 sweep


def stance_parameters(
    geom: LegGeometry, u_back_m: np.ndarray, stride_m: float, track_y_m: np.ndarray
) -> StanceParameters:
    """c_x and a for a stance stroke from u = u_back - s to u = u_back on the track y = track_y_m.

    Eq. 11 is c_x = 1/2 [arctan((m + dX) / (d + dY)) + arctan((m + dX - s) / (d + dY))]: pass
    u_back_m = m + Delta X and track_y_m = d + Delta Y. The matching a update (Eq. 10, phi) is half
    the difference of the same two angles, which keeps the stride s on the ground.
    """
    v = geom.track_v(track_y_m)
    back = theta1_for_track_point(geom, np.asarray(u_back_m, dtype=float), v)
    front = theta1_for_track_point(geom, np.asarray(u_back_m, dtype=float) - stride_m, v)
    return StanceParameters(c_x=0.5 * (back + front), a=0.5 * (back - front))


def stance_back_end(
    geom: LegGeometry, c_x: np.ndarray, stride_m: float, track_y_m: np.ndarray
) -> np.ndarray:
    """Inverse of Eq. 11: the stroke's back end m (track u, m) whose centre angle is c_x (rad).

    c_x grows monotonically with m, so a vectorised bisection over all legs finds it to well
    under a micrometre. Used once at start-up to turn Eq. 15's c_x0 into stance geometry.
    """
    c_x = np.asarray(c_x, dtype=float)
    lo = np.full(N_LEGS, -1.0)
    hi = np.full(N_LEGS, 1.0 + stride_m)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        above = stance_parameters(geom, mid, stride_m, track_y_m).c_x > c_x
        hi = np.where(above, mid, hi)
        lo = np.where(above, lo, mid)
    return 0.5 * (lo + hi)


# --- actuator (HEBI) joint space -----------------------------------------------------------------


def actuator_from_paper(geom: LegGeometry, theta: np.ndarray) -> np.ndarray:
    """HEBI module angles (6, 3) rad from paper joint angles (6, 3) rad.

    Joint 1: the leg's heading about body z is gamma + q1, and the paper's theta1 = 0 is the
    lateral heading (+pi/2 on the left, -pi/2 on the right), positive toward the back.
    Joints 2 and 3 turn about +y (left-inside bracket) or -y (right-inside) of the leg frame.
    """
    theta = np.asarray(theta, dtype=float)
    side = geom.side
    q1 = side * (np.pi / 2 + theta[:, 0]) - geom.mount_angle_rad
    q2 = -side * theta[:, 1]
    q3 = side * (theta[:, 2] - np.pi)
    return np.stack([q1, q2, q3], axis=1)


def paper_from_actuator(geom: LegGeometry, q: np.ndarray) -> np.ndarray:
    """Inverse of `actuator_from_paper`: paper joint angles (6, 3) from HEBI angles (6, 3)."""
    q = np.asarray(q, dtype=float)
    side = geom.side
    theta1 = side * (q[:, 0] + geom.mount_angle_rad) - np.pi / 2
    theta1 = (theta1 + np.pi) % (2 * np.pi) - np.pi
    return np.stack([theta1, -side * q[:, 1], side * q[:, 2] + np.pi], axis=1)
