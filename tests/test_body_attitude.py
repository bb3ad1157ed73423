"""Body attitude from the HEBI base modules: tilt from gravity, yaw from the integrated gyro.

The fake modules follow the hardware's model: module k reports Rz(ref_k) R_body Rz(mount_k),
module frame to its own world frame, where ref_k is that module's own, arbitrary yaw reference.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from daisy_runtime.core.body_attitude import (
    YawIntegrator,
    accel_to_body,
    base_module_to_body,
    body_quaternion,
    gyro_to_body,
    tilt_from_modules,
)
from daisy_runtime.drivers.hebi_conventions import BASE_JOINTS
from daisy_runtime.drivers.hebi_imu import HebiBaseImu
from daisy_runtime.drivers.interface import FaultSeverity

MOUNT = np.radians([30.0, -30.0, 90.0, -90.0, 150.0, -150.0])
BODY_FROM_MODULE = base_module_to_body(MOUNT)
G = 9.81


def wxyz(rot: Rotation) -> np.ndarray:
    return np.roll(rot.as_quat(), 1, axis=-1)  # scipy is (x, y, z, w)


def from_wxyz(q) -> Rotation:
    return Rotation.from_quat(np.roll(np.asarray(q, float), -1, axis=-1))


def body_rot(roll, pitch, yaw=0.0) -> Rotation:
    return Rotation.from_euler("ZYX", [yaw, pitch, roll])  # Rz(yaw) Ry(pitch) Rx(roll)


def module_orientations(body: Rotation, refs) -> np.ndarray:
    """(6, 4) what the base modules report: Rz(ref_k) R_body Rz(mount_k)."""
    return np.array(
        [
            wxyz(Rotation.from_euler("z", ref) * body * Rotation.from_euler("z", m))
            for ref, m in zip(refs, MOUNT, strict=True)
        ]
    )


def random_refs(seed=1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-np.pi, np.pi, len(MOUNT))


def test_mount_rotations_are_rz_of_the_mount_angle():
    for k, m in enumerate(MOUNT):
        np.testing.assert_allclose(
            BODY_FROM_MODULE[k], Rotation.from_euler("z", m).as_matrix(), atol=1e-15
        )


@pytest.mark.parametrize(
    "roll_deg, pitch_deg, yaw_deg",
    [
        (0.0, 0.0, 0.0),
        (12.0, -8.0, 40.0),
        (-25.0, 17.0, -130.0),
        (3.0, 35.0, 170.0),
    ],
)
def test_tilt_recovered_whatever_each_modules_yaw_reference(roll_deg, pitch_deg, yaw_deg):
    roll, pitch = np.radians(roll_deg), np.radians(pitch_deg)
    body = body_rot(roll, pitch, np.radians(yaw_deg))
    for seed in range(3):
        r, p, up = tilt_from_modules(module_orientations(body, random_refs(seed)), BODY_FROM_MODULE)
        assert r == pytest.approx(roll, abs=1e-9)
        assert p == pytest.approx(pitch, abs=1e-9)
        np.testing.assert_allclose(up, body.inv().apply([0.0, 0.0, 1.0]), atol=1e-9)


def test_tilt_uses_only_valid_modules():
    roll, pitch = np.radians(10.0), np.radians(-6.0)
    q = module_orientations(body_rot(roll, pitch), random_refs())
    q[1] = np.nan
    q[4] = 0.0  # a module that reports nothing: zeros
    r, p, _ = tilt_from_modules(q, BODY_FROM_MODULE)
    assert (r, p) == pytest.approx((roll, pitch), abs=1e-9)
    q[:] = np.nan
    r, p, up = tilt_from_modules(q, BODY_FROM_MODULE)
    assert np.isnan(r) and np.isnan(p) and np.isnan(up).all()


def test_rotation_mean_over_the_modules_takes_its_yaw_from_their_references():
    """The old estimate, scipy's mean of the module-to-world rotations turned into the body
    frame, is the body's rotation behind a mean of the six yaw references: an arbitrary yaw,
    which jumps when a module drops out. (Its tilt happens to survive: the mean of
    Rz(ref_k) R_body is Rz(mean) R_body when every module's world has exactly z up.)"""
    roll, pitch, yaw = np.radians(12.0), np.radians(-8.0), np.radians(20.0)
    body = body_rot(roll, pitch, yaw)
    refs = random_refs(seed=1)
    q = module_orientations(body, refs)

    def old_estimate(keep):
        per_module = [from_wxyz(q[k]) * Rotation.from_matrix(BODY_FROM_MODULE[k].T) for k in keep]
        return Rotation.concatenate(per_module).mean()

    old_all = old_estimate(range(6))
    old_five = old_estimate(range(1, 6))
    yaw_err = abs(np.angle(np.exp(1j * (old_all.as_euler("ZYX")[0] - yaw))))
    assert yaw_err > np.radians(10), np.degrees(yaw_err)
    jump = abs(np.angle(np.exp(1j * (old_five.as_euler("ZYX")[0] - old_all.as_euler("ZYX")[0]))))
    assert jump > np.radians(5), np.degrees(jump)

    # The new estimate's tilt is the same with five modules, and it takes no yaw from them:
    # the yaw comes from the integrated gyro (relative to the start), see the tests below.
    full = tilt_from_modules(q, BODY_FROM_MODULE)
    five = tilt_from_modules(q[1:], BODY_FROM_MODULE[1:])
    assert full[:2] == pytest.approx((roll, pitch), abs=1e-9)
    assert five[:2] == pytest.approx((roll, pitch), abs=1e-9)
    other_refs = module_orientations(body, random_refs(seed=7))
    np.testing.assert_allclose(
        tilt_from_modules(other_refs, BODY_FROM_MODULE)[2], full[2], atol=1e-12
    )


@pytest.mark.parametrize(
    "roll, pitch, yaw",
    [
        (0.0, 0.0, 0.0),
        (0.3, -0.2, 1.1),
        (-1.0, 0.7, -2.9),
        (0.1, 0.05, 7.0),
    ],
)
def test_body_quaternion_is_zyx(roll, pitch, yaw):
    q = body_quaternion(roll, pitch, yaw)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(
        from_wxyz(q).as_matrix(), body_rot(roll, pitch, yaw).as_matrix(), atol=1e-12
    )


def test_rates_and_specific_force_turned_into_the_body_frame():
    body = body_rot(0.2, -0.1, 0.5)
    omega = np.array([0.3, -0.7, 1.2])
    f_body = body.inv().apply([0.0, 0.0, G])  # at rest: +g along world up
    gyro = np.array([Rotation.from_matrix(b.T).apply(omega) for b in BODY_FROM_MODULE])
    acc = np.array([Rotation.from_matrix(b.T).apply(f_body) for b in BODY_FROM_MODULE])
    assert not np.allclose(gyro, omega)  # the module frames really are turned
    np.testing.assert_allclose(gyro_to_body(gyro, BODY_FROM_MODULE), omega, atol=1e-12)
    np.testing.assert_allclose(accel_to_body(acc, BODY_FROM_MODULE), f_body, atol=1e-12)
    gyro[3] = np.nan
    np.testing.assert_allclose(gyro_to_body(gyro, BODY_FROM_MODULE), omega, atol=1e-12)
    assert np.isnan(gyro_to_body(np.full((6, 3), np.nan), BODY_FROM_MODULE)).all()


def test_constant_yaw_rate_of_a_tilted_body_integrates_to_rate_times_time():
    """Body Rz(rate t) R0 with R0 rolled and pitched: its body-frame rate R0^T (0, 0, rate) has
    components on all three axes, and the integrated Euler yaw rate is rate * t."""
    roll, pitch, rate = np.radians(15.0), np.radians(-10.0), 0.6
    tilted = body_rot(roll, pitch)
    gyro_body = tilted.inv().apply([0.0, 0.0, rate])
    assert abs(gyro_body[0]) > 0.05 and abs(gyro_body[1]) > 0.05
    integ = YawIntegrator()
    dts = np.random.default_rng(3).uniform(0.005, 0.03, 400)  # irregular, all under max_gap_s
    t0 = 12.0
    stamps = t0 + np.concatenate([[0.0], np.cumsum(dts)])
    for t in stamps:
        body = Rotation.from_euler("z", rate * (t - t0)) * tilted
        r, p, _ = tilt_from_modules(module_orientations(body, random_refs()), BODY_FROM_MODULE)
        yaw = integ.update(gyro_body, r, p, t)
    assert yaw == pytest.approx(rate * (stamps[-1] - t0), rel=1e-6)
    assert yaw > np.pi  # not wrapped
    assert integ.gaps == 0


def test_yaw_integrator_first_sample_repeats_and_gaps():
    integ = YawIntegrator(max_gap_s=0.1)
    w = np.array([0.0, 0.0, 1.0])
    assert integ.update(w, 0.0, 0.0, 100.0) == 0.0  # the first sample only sets the stamp
    assert integ.update(w, 0.0, 0.0, 100.05) == pytest.approx(0.05)
    assert integ.update(w, 0.0, 0.0, 100.05) == pytest.approx(0.05)  # same stamp: nothing
    assert integ.update(w, 0.0, 0.0, 100.5) == pytest.approx(0.05)  # 0.45 s gap: skipped
    assert integ.gaps == 1
    assert integ.update(w, 0.0, 0.0, 100.52) == pytest.approx(0.07)  # resumes from the gap
    assert integ.update(w, 0.0, 0.0, 100.3) == pytest.approx(0.07)  # backwards: nothing
    assert integ.update(w, 0.0, 0.0, 100.32) == pytest.approx(0.09)
    assert integ.update(np.full(3, np.nan), 0.0, 0.0, 100.34) == pytest.approx(0.09)
    assert integ.invalid == 1 and integ.gaps == 1


def test_yaw_rate_uses_roll_and_pitch():
    """yaw_dot = (sin r w_y + cos r w_z) / cos p: a rolled body's yaw rate shows on its y axis."""
    integ = YawIntegrator()
    roll, pitch = np.radians(30.0), np.radians(20.0)
    integ.update([0.0, 1.0, 0.0], roll, pitch, 0.0)
    yaw = integ.update([0.0, 1.0, 0.0], roll, pitch, 0.05)
    assert yaw == pytest.approx(0.05 * np.sin(roll) / np.cos(pitch), rel=1e-12)


# --- the driver ----------------------------------------------------------------------------------


class FakeModules:
    """The actuators driver's newest feedback, for a body Rz(rate (t - t0)) R0 turning at a
    constant rate about world z; the non-base modules report garbage the IMU must not use."""

    def __init__(self, roll, pitch, rate, seed=5):
        self.tilted = body_rot(roll, pitch)
        self.rate = rate
        self.refs = random_refs(seed)
        self.t0 = 3.0
        self.stamp = None
        self.rng = np.random.default_rng(seed)

    def body(self, t) -> Rotation:
        return Rotation.from_euler("z", self.rate * (t - self.t0)) * self.tilted

    def __call__(self):
        if self.stamp is None:
            return None
        body = self.body(self.stamp)
        q = wxyz(Rotation.random(18, random_state=self.rng))
        gyro = self.rng.normal(0.0, 5.0, (18, 3))
        acc = self.rng.normal(0.0, 50.0, (18, 3))
        omega = body.inv().apply([0.0, 0.0, self.rate])
        f_body = body.inv().apply([0.0, 0.0, G])
        q[BASE_JOINTS] = module_orientations(body, self.refs)
        gyro[BASE_JOINTS] = [Rotation.from_matrix(b.T).apply(omega) for b in BODY_FROM_MODULE]
        acc[BASE_JOINTS] = [Rotation.from_matrix(b.T).apply(f_body) for b in BODY_FROM_MODULE]
        return SimpleNamespace(
            orientation_wxyz=q, gyro_rad_s=gyro, accel_mps2=acc, stamp_s=self.stamp
        )


def test_hebi_base_imu_tilt_and_integrated_yaw():
    roll, pitch, rate = np.radians(-9.0), np.radians(14.0), 0.25
    modules = FakeModules(roll, pitch, rate)
    imu = HebiBaseImu(modules, MOUNT, clock=lambda: 0.0)
    stamps = modules.t0 + 0.02 * np.arange(51)
    for t in stamps:
        modules.stamp = t
        sample = imu.read()
        again = imu.read()  # the same feedback: must not integrate twice
        np.testing.assert_allclose(again.orientation_wxyz, sample.orientation_wxyz, atol=0)
    assert sample.stamp_s == stamps[-1]
    expected = modules.body(stamps[-1])  # yaw relative to the start, which had yaw 0
    got = from_wxyz(sample.orientation_wxyz)
    assert (got.inv() * expected).magnitude() < 1e-9
    assert imu.yaw.yaw_rad == pytest.approx(rate * 1.0, rel=1e-9)
    np.testing.assert_allclose(
        sample.angular_velocity_rad_s, expected.inv().apply([0.0, 0.0, rate]), atol=1e-12
    )
    np.testing.assert_allclose(
        sample.linear_acceleration_mps2, expected.inv().apply([0.0, 0.0, G]), atol=1e-12
    )
    assert imu.faults() == []


def test_hebi_base_imu_faults():
    modules = FakeModules(0.1, 0.2, 0.0)
    clock = SimpleNamespace(t=42.0)
    imu = HebiBaseImu(modules, MOUNT, clock=lambda: clock.t)
    assert imu.read() is None
    (f,) = imu.faults()
    assert (f.code, f.severity, f.stamp_s) == ("no_sample", FaultSeverity.WARNING, 42.0)

    modules.stamp = 5.0
    st = modules()
    st.orientation_wxyz[BASE_JOINTS] = np.nan  # the other twelve still report
    imu.status = lambda: st
    clock.t = 43.0
    assert imu.read() is None
    (f,) = imu.faults()
    assert (f.code, f.severity, f.stamp_s) == ("nan", FaultSeverity.ERROR, 43.0)

    st.orientation_wxyz[BASE_JOINTS[2]] = module_orientations(body_rot(0.1, 0.2), modules.refs)[2]
    sample = imu.read()  # one base module is enough
    assert sample is not None and imu.faults() == []
    w, x, y, z = sample.orientation_wxyz
    r, p, _ = from_wxyz([w, x, y, z]).as_euler("ZYX")[::-1]
    assert (r, p) == pytest.approx((0.1, 0.2), abs=1e-9)
