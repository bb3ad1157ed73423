"""Leg kinematic odometry: the body pose from the joints, the feet on the ground and the IMU.

For a robot without a tracking camera (`sensors.odometry: legs`; librealsense >= 2.54.1 has no
T265). Each base tick: the feet's positions in the body frame come from the measured joints
(forward kinematics), the body's orientation from the IMU. A foot that stays on the ground
stays put in the world, so each such foot says where the body is: p = f_world - R f_body. The
body position is the mean of what the grounded feet say; a foot that lands is anchored where
the current estimate puts it. The odometry frame: at the first update its origin is on the
ground (the grounded feet's mean height) under the body, z up, the IMU's yaw (a drifting
module IMU drifts it too).

The estimate drifts with slip and with kinematic error; its covariance grows with the distance
walked (`drift_per_m`, 2 % by default) so the map's variance grows with it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daisy_runtime.core.finite import all_finite
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.kinematics import LegGeometry, forward_kinematics, paper_from_actuator
from daisy_runtime.core.rotations import quat_to_matrix
from daisy_runtime.messages import Fault, OdometrySample
from daisy_runtime.ports import Inputs

DRIFT_PER_M = 0.02  # position uncertainty (1 sigma) per metre walked
SETTLE_TICKS = 10  # base ticks in stance before a foot is trusted to stand still
_POSITION_AXES = np.diag([1.0] * 3 + [0.0] * 3)  # the covariance's position block
_ROTATION_VAR = np.diag([0.0] * 3 + [1e-4] * 3)  # rad^2: roll, pitch, yaw from the IMU
_POSITION_AXES.setflags(write=False)
_ROTATION_VAR.setflags(write=False)


@dataclass(frozen=True)
class LegOdometryState:
    position_m: np.ndarray  # (3,) body origin, odometry frame
    anchors_m: np.ndarray  # (6, 3) world positions of the settled feet (NaN otherwise)
    down_ticks: np.ndarray  # (6,) consecutive updates each foot has been in stance
    travelled_m: float = 0.0


def leg_odometry_step(
    state: LegOdometryState | None,
    feet_body_m: np.ndarray,
    rotation: np.ndarray,
    stance: np.ndarray,
    foot_radius_m: float = 0.0,
    settle: int = SETTLE_TICKS,
) -> LegOdometryState:
    """One update. feet_body_m (6, 3): foot centres in the body frame; rotation (3, 3): body to
    world; stance (6,) bool: feet the gait has on the ground. A foot counts once it has been in
    stance for `settle` updates (the CPG's stance begins before the foot is down). Pure."""
    feet_w = feet_body_m @ rotation.T  # (6, 3) foot relative to the body origin, world axes
    if state is None:  # the origin on the ground under the body
        grounded = feet_w[stance] if stance.any() else feet_w
        position = np.array([0.0, 0.0, foot_radius_m - float(np.mean(grounded[:, 2]))])
        down = np.where(stance, settle, 0)
        anchors = np.where(stance[:, None], position + feet_w, np.nan)
        return LegOdometryState(position, anchors, down)
    position, anchors, down, step = _settled_step(
        state.position_m, state.anchors_m, state.down_ticks, feet_w, stance, settle
    )
    return LegOdometryState(position, anchors, down, state.travelled_m + step)


@kernel()
def _settled_step(last_m, anchors_m, down_ticks, feet_w, stance, settle):
    """`leg_odometry_step` after the first (compiled: every base tick): the feet in stance
    longer than `settle` ticks with an anchor say where the body is (their mean; none: it
    stays at last_m (3,)); a foot settling now is anchored there, one in the air has none
    (NaN). Returns (position (3,) m, anchors (6, 3) m, down ticks (6,), xy step (m))."""
    down = np.zeros(6, dtype=down_ticks.dtype)
    held = np.zeros(6, dtype=np.bool_)
    position = np.zeros(3)
    n = 0
    for i in range(6):
        down[i] = down_ticks[i] + 1 if stance[i] else 0
        held[i] = down[i] > settle and np.isfinite(anchors_m[i]).all()
        if held[i]:
            position += anchors_m[i] - feet_w[i]
            n += 1
    position = position / n if n else last_m.copy()  # none settled: no new information
    anchors = np.full((6, 3), np.nan)
    for i in range(6):
        if down[i] >= settle:
            anchors[i] = anchors_m[i] if held[i] else position + feet_w[i]
    step = np.sqrt((position[0] - last_m[0]) ** 2 + (position[1] - last_m[1]) ** 2)
    return position, anchors, down, step


class LegOdometryEstimator:
    """The leg odometry as a task at the base rate: `update(t_s, period_s, inputs)` takes the
    joint feedback and the IMU the runtime read and the feet the gait task has carrying the
    body (its snapshot), and returns the body pose (None: not updated). Its faults (inputs not
    finite) reach the supervisor as a driver's do, under the name `odometry`."""

    reads = ("feedback", "imu")

    def __init__(
        self,
        geom: LegGeometry,
        foot_radius_m: float,
        name: str = "odometry",
        drift_per_m: float = DRIFT_PER_M,
    ):
        self.name = name
        self.geom = geom
        self.foot_radius_m = foot_radius_m
        self.drift_per_m = drift_per_m
        self._est: LegOdometryState | None = None
        self._unread: list[Fault] = []

    def faults(self) -> list[Fault]:
        """Faults since the last call (newest last)."""
        out, self._unread = self._unread, []
        return out

    def warm_up(self) -> None:
        """Call the estimator's compiled kernels once on throw-away data (nothing changes)."""
        quat_to_matrix(np.array([1.0, 0.0, 0.0, 0.0]))
        feet, stance = np.zeros((6, 3)), np.ones(6, dtype=bool)
        all_finite((feet, np.eye(3)))
        leg_odometry_step(leg_odometry_step(None, feet, np.eye(3), stance), feet, np.eye(3), stance)

    def update(self, t_s: float, period_s: float, inputs: Inputs) -> OdometrySample | None:
        fb, imu = inputs.feedback, inputs.imu
        if fb is None or imu is None or inputs.gait is None:
            return None
        theta = paper_from_actuator(self.geom, fb.position_rad.reshape(6, 3))
        feet_b = forward_kinematics(self.geom, theta)
        rot = quat_to_matrix(imu.orientation_wxyz)
        if not all_finite((feet_b, rot)):
            self._unread.append(
                Fault(
                    t_s, self.name, "nan", "joint feedback or IMU not finite; odometry not updated"
                )
            )
            return None
        self._est = leg_odometry_step(
            self._est, feet_b, rot, np.asarray(inputs.gait.carrying, bool), self.foot_radius_m
        )
        sigma = 0.002 + self.drift_per_m * self._est.travelled_m
        cov = _ROTATION_VAR + sigma**2 * _POSITION_AXES  # diag(sigma^2 x 3, 1e-4 x 3)
        return OdometrySample(
            self._est.position_m.copy(), imu.orientation_wxyz.copy(), cov, 1.0, fb.stamp_s
        )
