"""Quasi-static load sharing and feed-forward efforts (statics.py), against first principles."""

from __future__ import annotations

import numpy as np
import pytest

from daisy_runtime.core.kinematics import (
    actuator_from_paper,
    forward_kinematics,
    paper_from_actuator,
)
from daisy_runtime.core.statics import GRAVITY_MPS2, feed_forward_efforts, support_forces


def test_support_forces_balance_weight_and_moments():
    rng = np.random.default_rng(0)
    feet = np.array([[0.3, 0.3], [0.3, -0.3], [0.0, 0.4], [0.0, -0.4], [-0.3, 0.3], [-0.3, -0.3]])
    for _ in range(20):
        share = rng.uniform(0.2, 1.0, 6)
        com = rng.uniform(-0.05, 0.05, 2)
        f = support_forces(feet, share, com, 200.0)
        assert f.sum() == pytest.approx(200.0)
        np.testing.assert_allclose(((feet - com) * f[:, None]).sum(axis=0), 0.0, atol=1e-9)
        assert np.all(f >= 0)


def test_swing_feet_carry_nothing_and_a_com_outside_is_clipped():
    feet = np.array([[0.3, 0.3], [0.3, -0.3], [0.0, 0.4], [0.0, -0.4], [-0.3, 0.3], [-0.3, -0.3]])
    tripod = np.array([1.0, 0.0, 0.0, 1.0, 1.0, 0.0])
    f = support_forces(feet, tripod, np.zeros(2), 100.0)
    assert np.all(f[tripod == 0] == 0) and f.sum() == pytest.approx(100.0)
    outside = support_forces(feet, tripod, np.array([0.6, 0.0]), 100.0)  # ahead of every foot
    assert np.all(outside >= 0) and outside.sum() == pytest.approx(100.0)
    assert np.all(support_forces(feet, np.zeros(6), np.zeros(2), 100.0) == 0)


def test_efforts_are_virtual_work_of_the_foot_forces(geom):
    """tau = dV/dq - J^T f: with massless links, tau . dq equals the work of the ground
    reaction over the foot displacement of a small joint motion dq (finite differences)."""
    rng = np.random.default_rng(1)
    theta = np.stack(
        [rng.uniform(-0.3, 0.3, 6), rng.uniform(-0.3, 0.1, 6), rng.uniform(1.6, 2.2, 6)], axis=1
    )
    forces = rng.uniform(10.0, 60.0, 6)
    down = np.array([0.1, -0.05, -1.0]) / np.linalg.norm([0.1, -0.05, -1.0])
    tau = feed_forward_efforts(geom, theta, forces, 0.0, 0.0, down_b=down)
    q = actuator_from_paper(geom, theta)
    eps = 1e-6
    for j in range(3):
        dq = np.zeros_like(q)
        dq[:, j] = eps
        moved = forward_kinematics(geom, paper_from_actuator(geom, q + dq))
        work = ((moved - forward_kinematics(geom, theta)) * down).sum(axis=1) * forces
        np.testing.assert_allclose(tau[:, j] * eps, work, rtol=1e-4, atol=1e-9)
    # the links' own weight: a horizontal upper link with the shin hanging needs L2 m g / 2
    flat = np.tile([0.0, 0.0, np.pi / 2], (6, 1))
    t = feed_forward_efforts(geom, flat, np.zeros(6), 1.0, 0.0)
    np.testing.assert_allclose(np.abs(t[:, 1]), 0.5 * geom.upper_link_m * GRAVITY_MPS2, rtol=1e-9)
