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
from typing import NamedTuple

import numpy as np

from daisy_runtime.core.kernels import kernel

N_LEGS = 6


class GeometryArgs(NamedTuple):
    """The leg geometry as the compiled kernels take it (m; per-leg arrays (6,))."""

    base_x: np.ndarray  # joint-1 axes, body frame
    base_y: np.ndarray
    side: np.ndarray  # +1 left, -1 right
    f: float  # the foot's forward offset from the leg plane
    l2: float  # upper link
    l3: float  # lower link
    z0: float  # z of the joint-2 axes, body frame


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

    @cached_property
    def kernel_args(self) -> GeometryArgs:
        """The compiled kernels' view of the geometry."""
        base = self.base_xy_m
        return GeometryArgs(
            np.ascontiguousarray(base[:, 0]),
            np.ascontiguousarray(base[:, 1]),
            self.side,
            float(self.foot_forward_offset_m),
            float(self.upper_link_m),
            float(self.lower_link_m),
            float(self.mount_height_m + self.shoulder_height_m),
        )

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
    """Foot centres in the body frame, (n, 3) m, from paper joint angles theta (n, 3) rad."""
    return foot_points_kernel(np.ascontiguousarray(theta, dtype=float), *geom.kernel_args)


def foot_jacobian(geom: LegGeometry, theta: np.ndarray) -> np.ndarray:
    """d(foot position, body frame) / d(paper joint angles): (n, 3, 3), row = x, y, z (m/rad)."""
    return fk_jacobian_kernel(np.ascontiguousarray(theta, dtype=float), *geom.kernel_args)[1]


@kernel()
def leg_reach(t2, t3, l2, l3):
    """`horizontal_reach` for one leg (compiled, scalars): rho = L2 cos t2 - L3 cos(t2 + t3)."""
    return l2 * np.cos(t2) - l3 * np.cos(t2 + t3)


@kernel()
def foot_point(t1, t2, t3, base_x, base_y, side, f, l2, l3, z0):
    """One foot centre (x, y, z) in the body frame (compiled, scalars): the track point
    (u, v) = (rho sin t1 - f cos t1, rho cos t1 + f sin t1) of the reach rho (`leg_reach`);
    x = bx - u, y = by + side v, z = z0 + L2 sin t2 - L3 sin(t2 + t3)."""
    rho = leg_reach(t2, t3, l2, l3)
    s1, c1 = np.sin(t1), np.cos(t1)
    u = rho * s1 - f * c1
    v = rho * c1 + f * s1
    return base_x - u, base_y + side * v, z0 + l2 * np.sin(t2) - l3 * np.sin(t2 + t3)


@kernel()
def foot_points_kernel(theta, base_x, base_y, side, f, l2, l3, z0):
    """Feet (n, 3) (`foot_point`) of paper joint angles theta (n, 3)."""
    n = theta.shape[0]
    feet = np.empty((n, 3))
    for i in range(n):
        feet[i, 0], feet[i, 1], feet[i, 2] = foot_point(
            theta[i, 0], theta[i, 1], theta[i, 2], base_x[i], base_y[i], side[i], f, l2, l3, z0
        )
    return feet


@kernel()
def fk_jacobian_kernel(theta, base_x, base_y, side, f, l2, l3, z0):
    """Feet (n, 3) (`foot_point`) and their Jacobians (n, 3, 3) (compiled: the 50 Hz task's
    feed-forward reads both every tick)."""
    n = theta.shape[0]
    feet = foot_points_kernel(theta, base_x, base_y, side, f, l2, l3, z0)
    jac = np.empty((n, 3, 3))
    for i in range(n):
        t1, t2, t3 = theta[i, 0], theta[i, 1], theta[i, 2]
        s1, c1 = np.sin(t1), np.cos(t1)
        s23, c23 = np.sin(t2 + t3), np.cos(t2 + t3)
        rho = leg_reach(t2, t3, l2, l3)
        u = base_x[i] - feet[i, 0]  # the track point, from the foot just computed
        v = side[i] * (feet[i, 1] - base_y[i])
        drho2 = -l2 * np.sin(t2) + l3 * s23
        drho3 = l3 * s23
        # x = bx - u, with du/dtheta1 = v and du/drho = sin(theta1)
        jac[i, 0, 0], jac[i, 0, 1], jac[i, 0, 2] = -v, -s1 * drho2, -s1 * drho3
        # y = by + side v, with dv/dtheta1 = -u and dv/drho = cos(theta1)
        jac[i, 1, 0] = -side[i] * u
        jac[i, 1, 1], jac[i, 1, 2] = side[i] * c1 * drho2, side[i] * c1 * drho3
        # z = const + L2 sin(theta2) - L3 sin(theta2 + theta3)
        jac[i, 2, 0], jac[i, 2, 1], jac[i, 2, 2] = 0.0, rho, -l3 * c23
    return feet, jac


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
    t1, t2, v = np.broadcast_arrays(
        np.asarray(theta1, float), np.asarray(theta2, float), geom.track_v(track_y_m)
    )
    theta3, reachable = _elbow_many(
        t1.ravel(),
        t2.ravel(),
        v.ravel(),
        geom.foot_forward_offset_m,
        geom.upper_link_m,
        geom.lower_link_m,
    )
    return ElbowSolution(theta3=theta3.reshape(t1.shape), reachable=reachable.reshape(t1.shape))


@kernel()
def elbow_theta3(theta1, theta2, v, f, l2, l3):
    """Eq. 5 / Eq. 12 for one leg (compiled, scalars): (theta3, reachable) for the foot on the
    track at outward distance v (m) from the joint-1 axis."""
    cos1 = np.cos(theta1)
    rho = (v - f * np.sin(theta1)) / cos1
    arg = (rho - l2 * np.cos(theta2)) / l3
    reachable = abs(arg) <= 1.0 and cos1 > 1e-6
    return np.pi / 2 + np.arcsin(min(max(arg, -1.0), 1.0)) - theta2, reachable


@kernel()
def _elbow_many(theta1, theta2, v, f, l2, l3):
    n = theta1.shape[0]
    theta3, reachable = np.empty(n), np.empty(n, dtype=np.bool_)
    for i in range(n):
        theta3[i], reachable[i] = elbow_theta3(theta1[i], theta2[i], v[i], f, l2, l3)
    return theta3, reachable


def leg_plane_ik(geom: LegGeometry, rho: np.ndarray, dz: np.ndarray) -> tuple[np.ndarray, ...]:
    """theta2, theta3 (6,) rad that put the foot at reach rho and height dz below/above the
    joint-2 axis (both m, in the leg's vertical plane), elbow bent downward (knee up).

    With phi = theta2 + theta3 - pi the lower link's angle above horizontal, the leg is the
    planar two-link arm rho = L2 cos theta2 + L3 cos phi, dz = L2 sin theta2 + L3 sin phi.
    """
    rho, dz = np.broadcast_arrays(np.asarray(rho, float), np.asarray(dz, float))
    theta2, theta3 = _plane_many(rho.ravel(), dz.ravel(), geom.upper_link_m, geom.lower_link_m)
    return theta2.reshape(rho.shape), theta3.reshape(rho.shape)


# The level stance's IK keeps the knee bent by at least this much: toward a straight leg the
# joint speeds for a foot speed grow as 1 / sin(bend) (the nominal stance is bent about
# 40 deg), so a stroke end near full reach made the shoulder and elbow jump past their speed
# limits at touchdown (box field: 20 velocity cuts per run and the run's peak acceleration).
MIN_KNEE_BEND_RAD = float(np.radians(20.0))
COS_MIN_KNEE_BEND = float(np.cos(MIN_KNEE_BEND_RAD))


@kernel()
def knee_cos(rho, dz, l2, l3):
    """cos of the knee's bend (1: a straight leg) for the foot at reach rho, height dz from the
    joint-2 axis (m); above 1: out of reach."""
    return (rho * rho + dz * dz - l2 * l2 - l3 * l3) / (2.0 * l2 * l3)


@kernel()
def plane_ik(rho, dz, l2, l3):
    """`leg_plane_ik` for one leg (compiled, scalars): (theta2, theta3)."""
    cos_bend = knee_cos(rho, dz, l2, l3)
    bend = np.arccos(min(max(cos_bend, -1.0), 1.0))  # theta2 - phi
    theta2 = np.arctan2(dz, rho) + np.arctan2(l3 * np.sin(bend), l2 + l3 * np.cos(bend))
    return theta2, np.pi - bend


@kernel()
def _plane_many(rho, dz, l2, l3):
    n = rho.shape[0]
    theta2, theta3 = np.empty(n), np.empty(n)
    for i in range(n):
        theta2[i], theta3[i] = plane_ik(rho[i], dz[i], l2, l3)
    return theta2, theta3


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


@kernel()
def track_point_theta1(u, v, f):
    """`theta1_for_track_point` for one leg (compiled, scalars)."""
    return np.arctan2(u, v) + np.arcsin(f / np.sqrt(u * u + v * v))


@kernel()
def stroke_parameters(u_back, stride, v, f):
    """`stance_parameters` for one leg (compiled, scalars): (c_x, a) of the stroke from
    u = u_back - stride to u = u_back on the track at outward distance v (Eq. 10-11)."""
    back = track_point_theta1(u_back, v, f)
    front = track_point_theta1(u_back - stride, v, f)
    return 0.5 * (back + front), 0.5 * (back - front)


@kernel()
def stroke_stack(u_back, stride, v, b, c_y, f):
    """(4, n) CPG parameters a, b, c_x, c_y (rad) of the strokes from u_back - stride to u_back
    (stride (n,) m: legs may stride differently, to turn) on the tracks at outward distances v
    (m): a and c_x by Eq. 10-11 (`stroke_parameters`), b and c_y (n,) as given (compiled)."""
    n = u_back.shape[0]
    out = np.empty((4, n))
    for i in range(n):
        c_x, a = stroke_parameters(u_back[i], stride[i], v[i], f)
        out[0, i], out[1, i], out[2, i], out[3, i] = a, b[i], c_x, c_y[i]
    return out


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
    # Through the compiled `stroke_stack`, as the walking tick computes its strokes: the
    # nominal gait and a zero correction then agree to the last bit.
    u, v = np.broadcast_arrays(np.asarray(u_back_m, dtype=float), geom.track_v(track_y_m))
    u, v = np.ascontiguousarray(u), np.ascontiguousarray(v)
    zeros = np.zeros(u.shape[0])
    stride = np.full(u.shape[0], float(stride_m))
    stack = stroke_stack(u, stride, v, zeros, zeros, float(geom.foot_forward_offset_m))
    return StanceParameters(c_x=stack[2], a=stack[0])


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
    theta = np.ascontiguousarray(theta, dtype=float)
    return actuator_from_paper_kernel(theta, geom.mount_angle_rad, geom.side)


def paper_from_actuator(geom: LegGeometry, q: np.ndarray) -> np.ndarray:
    """Inverse of `actuator_from_paper`: paper joint angles (6, 3) from HEBI angles (6, 3)."""
    q = np.ascontiguousarray(q, dtype=float)
    return paper_from_actuator_kernel(q, geom.mount_angle_rad, geom.side)


@kernel()
def actuator_from_paper_kernel(theta, gamma, side):
    """`actuator_from_paper` compiled: theta (n, 3), mount angles gamma (n,), side (n,)."""
    q = np.empty_like(theta)
    for i in range(theta.shape[0]):
        q[i, 0] = side[i] * (np.pi / 2 + theta[i, 0]) - gamma[i]
        q[i, 1] = -side[i] * theta[i, 1]
        q[i, 2] = side[i] * (theta[i, 2] - np.pi)
    return q


@kernel()
def paper_from_actuator_kernel(q, gamma, side):
    """`paper_from_actuator` compiled; theta1 wrapped to [-pi, pi)."""
    theta = np.empty_like(q)
    for i in range(q.shape[0]):
        theta[i, 0] = (side[i] * (q[i, 0] + gamma[i]) - np.pi / 2 + np.pi) % (2 * np.pi) - np.pi
        theta[i, 1] = -side[i] * q[i, 1]
        theta[i, 2] = side[i] * q[i, 2] + np.pi
    return theta
