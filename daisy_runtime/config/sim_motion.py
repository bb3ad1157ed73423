"""The simulated IMU's and odometry's errors with `sim.sensors: realistic` (the schema of
`sim.imu_model` and `sim.odometry_model`); every value cites its source.

Sources (the shared facts files, docs/ and /work/shared/robot/sensor-actuator-facts.md):
LRS = IntelRealSense/librealsense issues and docs; BMI055 = Bosch's BMI055 data sheet
(BST-BMI055-DS000). E = an estimate, its working given beside it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, model_validator

from daisy_runtime.config.robot import Model, _n_tuple

if TYPE_CHECKING:  # what the validated field holds; pydantic sees the constrained form
    DurationRange = tuple[float, float]
else:
    DurationRange = _n_tuple(float, 2, gt=0, le=600)  # s, shortest and longest


class ImuRealism(Model):
    """The orientation estimate's and the rates' errors of the robot file's IMU source.

    Both sources (`sensors.depth_camera.use_imu`: the D435i's BMI055 through the runtime's
    complementary filter; else the six HEBI base modules, whose IMU part and noise are not
    published) get the BMI055's figures: for the HEBI modules they stand in for an unknown
    MEMS part of the same class (E), and the six modules' independent errors average down by
    sqrt(6) in the body IMU (drivers/hebi_imu.py averages the modules' rates and tilts).
    """

    # White noise densities from one D435i's Kalibr run (LRS #7103): gyro 1.7634e-3
    # rad/s/sqrt(Hz), accelerometer 1.9698e-2 m/s^2/sqrt(Hz); the per-sample standard
    # deviation is density * sqrt(bandwidth) at the bandwidths below.
    gyro_noise_density: float = Field(default=1.76e-3, ge=0, le=1)
    accel_noise_density: float = Field(default=1.97e-2, ge=0, le=10)
    # The sensor's own low-pass filter, first order at this -3 dB bandwidth (Hz). The BMI055
    # offers 12-230 Hz (gyro) and 8 Hz-1 kHz (accelerometer); which the D435i selects is not
    # published (facts file, section 3). E: the D435i streams the gyro at 400 Hz and the
    # accelerometer at 250 Hz (LRS PR #2777); the BMI055 data sheet's bandwidth tables pair a
    # 400 Hz gyro data rate with a 47 Hz filter and a 250 Hz accelerometer data rate with a
    # 125 Hz bandwidth (data rate = 2 x bandwidth).
    gyro_bandwidth_hz: float = Field(default=47.0, gt=0, le=1000)
    accel_bandwidth_hz: float = Field(default=125.0, gt=0, le=2000)
    # Gyro bias: constant per seed, drawn per axis with this standard deviation (rad/s). The
    # D435i's IMU has no factory calibration (LRS doc/d435i.md); E: one D435i's
    # rs-imu-calibration result (UZ-SLAMLab/ORB_SLAM3 #125) gave a gyro bias of -2.5e-3,
    # 0.3e-3, -2.8e-3 rad/s, so 3e-3 rad/s (0.17 deg/s) a axis.
    gyro_bias_rad_s: float = Field(default=3.0e-3, ge=0, le=1)
    # ... plus a random walk of this density (rad/s^2/sqrt(Hz)): the Kalibr run's
    # gyroscope_random_walk, 1.7151e-5 (LRS #7103)
    gyro_bias_walk: float = Field(default=1.7e-5, ge=0, le=1)
    # The attitude filter's time constant (s) pulling roll and pitch toward the accelerometer's
    # tilt (yaw is the integrated gyro's alone): the runtime's own ComplementaryFilter as
    # D435iImu builds it (tau_s = 1.0). The HEBI modules' onboard filter is not published
    # (facts file, section 1); E: the same filter and time constant stand in for it.
    filter_tau_s: float = Field(default=1.0, gt=0, le=100)
    # The filter trusts the accelerometer only while |specific force| is within this fraction
    # of g: ComplementaryFilter's default (drivers/realsense.py)
    gravity_tolerance: float = Field(default=0.15, gt=0, le=1)


class OdometryRealism(Model):
    """The T265-like pose's errors (drift, relocalisation jumps, confidence drops) and the
    roll and pitch error of any pose source.

    Applied on top of the ideal pose (`sim.odometry_noise_m` and the drift keys), so `ideal`
    and `realistic` share the same noise draws; only with `sensors.odometry: t265` (leg
    odometry's errors come from the physics: slip, the IMU above).
    """

    # Distance error as a fraction of the distance travelled: the T265 reports the path this
    # much short. Intel publishes no figure; a user measured about 0.5 m short over 7 m at High
    # confidence (LRS #3970), 7 % (facts file, section 4, E); #7616's 5.9 m over a ~30 m
    # outdoor loop (20 %) includes the loop's heading error and is not used.
    drift_per_m: float = Field(default=0.07, ge=0, le=1)
    # Relocalisation jumps: translation only (LRS doc/t265.md), of this size (m) in a random
    # horizontal direction, while the confidence still reads High (LRS #3441: ~1 m). They keep
    # the pose offset afterwards (the map was matched to the wrong place).
    jump_m: float = Field(default=1.0, ge=0, le=10)
    # How often (1/s, a Poisson process in time). No rate is published: #3441 reports them as
    # occasional. E: one per 10 minutes of tracking.
    jump_rate_per_s: float = Field(default=1.0 / 600.0, ge=0, le=10)
    # Confidence drops: the tracker reports Low (1 of 0..3) and then delivers no pose for a
    # time drawn uniformly in this range (s): LRS #6821, no pose for 3-7 s at low confidence
    drop_s: DurationRange = (3.0, 7.0)
    # How often (1/s, Poisson). No rate is published. E: one per 5 minutes of tracking (#6821
    # and the paper's notes on dropouts beside a D435 give no rate).
    drop_rate_per_s: float = Field(default=1.0 / 300.0, ge=0, le=10)
    # Roll and pitch error (rad): a first-order Gauss-Markov process per axis with this
    # standard deviation and correlation time. No published figure; E: 0.01 rad, the angle
    # standard deviation at High confidence that the runtime's own T265 covariance assumes
    # (drivers/realsense.py `_ANGLE_SIGMA_RAD`), varying over 10 s (an estimate: the T265's
    # gravity reference is its own BMI055 through its VIO filter).
    tilt_error_rad: float = Field(default=0.01, ge=0, le=0.5)
    tilt_error_tau_s: float = Field(default=10.0, gt=0, le=1000)

    @model_validator(mode="after")
    def _drop_range(self) -> OdometryRealism:
        if self.drop_s[0] > self.drop_s[1]:
            raise ValueError("drop_s: the shortest drop must not exceed the longest")
        return self
