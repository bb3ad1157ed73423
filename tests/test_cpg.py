"""The joint-space CPG (Eq. 1-4, 8, 13): locking, Fig. 3, ground clamp, stance tracks."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from daisy_runtime.config import load_scenario
from daisy_runtime.core.cpg import (
    CpgGains,
    CpgParameters,
    CpgState,
    ellipse_phase,
    initial_state,
    locking_phase,
    observe,
    phase_error,
    step,
    with_params,
)
from daisy_runtime.core.gaits import GAIT_LAGS, duty_factor, phase_matrix
from daisy_runtime.core.kinematics import forward_kinematics
from daisy_runtime.core.limit_cycle import fig3_gains
from daisy_runtime.core.locomotion import (
    cpg_gains,
    initial_phases,
    joint_command,
    nominal_parameters,
)

from .conftest import CONFIGS

DT = 0.02  # the 50 Hz base tick


def table1_gains(gait: str = "tripod") -> CpgGains:
    """Table I's gains for a gait (its phase matrix and duty factor)."""
    return CpgGains(
        omega0_rad_s=1.0,
        alpha=np.full(6, 0.3),
        beta=np.full(6, 150.0),
        mu=1.0,
        coupling=3.0,
        phase_matrix=phase_matrix(gait),
        parameter_tau_s=0.1,
        duty=duty_factor(gait),
    )


def daisy_params() -> CpgParameters:
    return CpgParameters(
        a=np.full(6, 0.2),
        b=np.full(6, 0.8),
        c_x=np.radians([-30, -30, 0, 0, 15, 15]),
        c_y=np.zeros(6),
    )


def run(state, targets, gains, seconds):
    out = None
    for _ in range(int(round(seconds / DT))):
        state, out = step(state, targets, gains, DT)
    return state, out


def test_tripod_phase_matrix_is_eq4():
    dphi = np.abs(phase_matrix("tripod"))
    a, b = [0, 3, 4], [1, 2, 5]  # A = {1, 4, 5}, B = {2, 3, 6}
    assert np.allclose(dphi[np.ix_(a, a)], 0) and np.allclose(dphi[np.ix_(b, b)], 0)
    assert np.allclose(dphi[np.ix_(a, b)], np.pi) and np.allclose(dphi[np.ix_(b, a)], np.pi)


@settings(max_examples=8, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_tripod_locks_from_random_states_within_10s(seed):
    rng = np.random.default_rng(seed)
    params = daisy_params()
    theta = np.stack(
        [params.c_x + rng.uniform(-0.6, 0.6, 6), params.c_y + rng.uniform(-1.2, 1.2, 6)], axis=1
    )
    gains = table1_gains()
    _, out = run(CpgState(theta=theta, params=params), params, gains, 10.0)
    psi = out.phase
    inside = [(0, 3), (0, 4), (3, 4), (1, 2), (1, 5), (2, 5)]
    for i, j in inside:
        assert abs(np.angle(np.exp(1j * (psi[j] - psi[i])))) < 0.05
    for i in (0, 3, 4):
        for j in (1, 2, 5):
            assert abs(abs(np.angle(np.exp(1j * (psi[j] - psi[i])))) - np.pi) < 0.05
    np.testing.assert_allclose(out.hamiltonian, 1.0, atol=0.05)


@pytest.mark.parametrize("gait", sorted(GAIT_LAGS))
def test_every_gait_locks_to_its_phase_matrix(gait):
    rng = np.random.default_rng(1)
    params = daisy_params()
    state = initial_state(params, rng.uniform(0, 2 * np.pi, 6))
    gains = table1_gains(gait)
    _, out = run(state, params, gains, 10.0)
    assert np.abs(phase_error(out.phase, gains.phase_matrix, gains.duty)).max() < 0.05


@pytest.mark.parametrize("gait, down", [("tripod", 3), ("tetrapod", 4), ("wave", 5)])
def test_each_gait_stands_on_its_duty_factor(gait, down):
    """Locked, a tripod has 3 feet down, a tetrapod 4 and a wave 5 at (nearly) every tick, and
    each leg stands for its duty factor of the period; swings last pi / omega_0 in every gait."""
    gains = table1_gains(gait)
    params = daisy_params()
    state = initial_state(params, np.random.default_rng(4).uniform(0, 2 * np.pi, 6))
    state, _ = run(state, params, gains, 20.0)
    stance = []
    for _ in range(int(round(2 * 2 * np.pi / (2 * (1 - gains.duty)) / DT))):  # two periods
        state, out = step(state, params, gains, DT)
        stance.append(out.stance.copy())
    stance = np.array(stance)
    counts = stance.sum(axis=1)
    assert np.mean(counts == down) > 0.95, np.bincount(counts)
    assert np.all((counts >= down - 1) & (counts <= down + 1))  # a tick's overlap at most
    np.testing.assert_allclose(stance.mean(axis=0), gains.duty, atol=0.03)
    # a swing: the run of False between two stances, in ticks
    lift = np.flatnonzero(stance[:-1, 0] & ~stance[1:, 0])[0]
    land = lift + 1 + np.flatnonzero(stance[lift + 1 :, 0])[0]
    assert abs((land - lift) * DT - np.pi / gains.omega0_rad_s) < 2 * DT


def test_locking_phase_is_psi_at_half_duty_and_inverts():
    psi = np.linspace(0.0, 2 * np.pi, 50, endpoint=False)
    np.testing.assert_allclose(locking_phase(psi, 0.5), psi)
    for duty in (2 / 3, 5 / 6):
        phi = locking_phase(psi, duty)
        assert np.all(np.diff(phi) > 0)  # monotone over the cycle
        np.testing.assert_allclose(phi[psi < np.pi].max() / (2 * np.pi), 1 - duty, atol=0.03)
        np.testing.assert_allclose(ellipse_phase(phi, duty), psi, atol=1e-12)


def test_without_coupling_the_legs_do_not_lock():
    # The locking above comes from the Kuramoto term, not from the initial conditions.
    rng = np.random.default_rng(2)
    params = daisy_params()
    gains = table1_gains()
    gains = CpgGains(**{**gains.__dict__, "coupling": 0.0})
    state = initial_state(params, rng.uniform(0, 2 * np.pi, 6))
    _, out = run(state, params, gains, 10.0)
    assert np.abs(phase_error(out.phase, gains.phase_matrix)).max() > 0.3


def fig3_oscillator():
    """One oscillator in the authors' units (scale 1: a = 2, b = 6 are Fig. 3's numbers)."""
    gains = fig3_gains()
    first = CpgParameters(
        a=np.array([2.0]), b=np.array([6.0]), c_x=np.array([0.0]), c_y=np.zeros(1)
    )
    second = CpgParameters(
        a=np.array([1.5]), b=np.array([6.0]), c_x=np.array([2.0]), c_y=np.zeros(1)
    )
    return gains, first, second


@pytest.mark.parametrize("switch_after_s", np.linspace(12.0, 12.0 + 2 * np.pi, 8, endpoint=False))
def test_fig3_reaches_the_new_cycle_within_one_period(switch_after_s):
    gains, first, second = fig3_oscillator()
    state = CpgState(theta=np.array([[1.9, 0.0]]), params=first)
    state, out = run(state, first, gains, switch_after_s)
    assert abs(out.hamiltonian[0] - 1.0) < 0.01, "settled on the first cycle"
    state = with_params(state, second)  # the sudden switch at t1
    assert abs(observe(state, gains).hamiltonian[0] - 1.0) > 0.05, "the switch leaves the cycle"
    period = 2 * np.pi / gains.omega0_rad_s
    errors = []
    for _ in range(int(period / DT)):
        state, out = step(state, second, gains, DT)
        errors.append(abs(out.hamiltonian[0] - 1.0))
    # Reached within one period and stays there: the last quarter-period is on the new cycle.
    tail = errors[-int(period / 4 / DT) :]
    assert max(tail) < 0.05
    assert abs(out.theta1[0] - 2.0) <= 1.5 + 0.05  # oscillates about the new c_x = 2


def test_parameters_follow_targets_smoothly():
    gains = table1_gains()
    params = daisy_params()
    state = initial_state(params, initial_phases("tripod"))
    target = CpgParameters(a=params.a * 1.2, b=params.b, c_x=params.c_x + 0.1, c_y=params.c_y)
    state, _ = step(state, target, gains, DT)
    moved = state.params.c_x - params.c_x
    expected = 0.1 * (1 - np.exp(-DT / gains.parameter_tau_s))
    np.testing.assert_allclose(moved, expected, rtol=1e-9)  # exact first-order lag (Eq. 13 form)
    state, _ = run(state, target, gains, 1.0)
    np.testing.assert_allclose(state.params.c_x, target.c_x, atol=1e-4)


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    c_y_jump=st.floats(-0.4, 0.4),
    c_x_jump=st.floats(-0.3, 0.3),
)
def test_commanded_theta2_never_below_c_y(seed, c_y_jump, c_x_jump):
    rng = np.random.default_rng(seed)
    params = daisy_params()
    gains = table1_gains()
    state = CpgState(
        theta=np.stack([params.c_x, params.c_y], 1) + rng.normal(0, 0.5, (6, 2)), params=params
    )
    target = CpgParameters(
        a=params.a, b=params.b, c_x=params.c_x + c_x_jump, c_y=params.c_y + c_y_jump
    )
    for _ in range(100):
        state, out = step(state, target, gains, DT)
        assert np.all(out.theta2 >= state.params.c_y)
        assert np.all(np.isfinite(out.theta1)) and np.all(np.isfinite(out.theta2))
        # stance exactly where the raw oscillator is below the ground level
        np.testing.assert_array_equal(out.stance, state.theta[:, 1] <= state.params.c_y)


def test_stance_and_remaining_swing_follow_the_phase():
    gains = table1_gains()
    params = daisy_params()
    psi = np.array([0.1, 1.0, 2.0, 3.0, 3.5, 6.0])
    out = observe(initial_state(params, psi), gains)
    np.testing.assert_array_equal(out.stance, [False, False, False, False, True, True])
    np.testing.assert_allclose(
        out.swing_phase_remaining, [np.pi - 0.1, np.pi - 1, np.pi - 2, np.pi - 3, 0, 0]
    )


def test_stance_feet_track_d_i_and_move_parallel_to_x(stairs, geom):
    """During stance the FK foot track stays within 2 mm of d_i and moves straight back along x."""
    gains = cpg_gains(stairs.cpg)
    params = nominal_parameters(stairs.robot, stairs.cpg)
    track = np.asarray(stairs.cpg.track_y_m)
    state = initial_state(params, initial_phases("tripod"))
    prev_feet, prev_stance = None, None
    strokes = [[] for _ in range(6)]
    for _ in range(int(2 * 2 * np.pi / DT)):  # two gait periods
        state, out = step(state, params, gains, DT)
        cmd = joint_command(geom, out, track)
        assert cmd.reachable.all()
        feet = forward_kinematics(geom, cmd.theta)
        st_ = out.stance
        assert np.all(np.abs(feet[st_, 1] - track[st_]) < 0.002)
        if prev_feet is not None:
            both = st_ & prev_stance
            dx = feet[both, 0] - prev_feet[both, 0]
            dy = feet[both, 1] - prev_feet[both, 1]
            assert np.all(dx <= 1e-9), "stance feet move backward"
            assert np.all(np.abs(dy) <= 0.05 * np.abs(dx) + 1e-9), "and parallel to x"
        for i in np.flatnonzero(st_):
            strokes[i].append(feet[i, 0])
        prev_feet, prev_stance = feet, st_
    for i in range(6):
        assert max(strokes[i]) - min(strokes[i]) == pytest.approx(stairs.cpg.stride_m, abs=0.002)


@pytest.mark.parametrize("gait", sorted(GAIT_LAGS))
def test_trig_free_coupling_equals_eq3(gait):
    from daisy_runtime.core.cpg import _coupling_sum

    gains = table1_gains(gait)
    psi = np.random.default_rng(3).uniform(0, 2 * np.pi, 6)
    direct = np.sin(psi[None, :] - psi[:, None] - gains.phase_matrix).sum(axis=1)
    c, s = np.cos(psi), np.sin(psi)
    got = _coupling_sum(c, s, np.cos(gains.phase_matrix), np.sin(gains.phase_matrix))
    np.testing.assert_allclose(got, direct, atol=1e-12)


def eq1_rate(x, p, gains):
    """Eq. 1-3 written out plainly (numpy, the sine form of the coupling): the oracle for the
    compiled integrator. x (n, 2), p (4, n), oscillator units."""
    a, b, cx, cy = p
    nx, ny = (x[:, 0] - cx) / a, (x[:, 1] - cy) / b
    h = nx**2 + ny**2
    psi = np.mod(np.arctan2(ny, nx), 2 * np.pi)
    duty = gains.duty  # the locking phase of cpg.py's docstring, written out
    phi = np.where(
        psi < np.pi, 2 * (1 - duty) * psi, 2 * np.pi * (1 - duty) + 2 * duty * (psi - np.pi)
    )
    slope = np.where(psi < np.pi, 2 * (1 - duty), 2 * duty)
    omega = 2 * (1 - duty) * gains.omega0_rad_s / slope + gains.coupling * np.sin(
        phi[None, :] - phi[:, None] - gains.phase_matrix
    ).sum(axis=1)
    excess = 2.0 * (gains.mu**2 - h)
    return np.stack(
        [
            -a * b * omega * ny / b + gains.alpha * excess * nx / a,
            a * b * omega * nx / a + gains.beta * excess * ny / b,
        ],
        axis=1,
    )


@pytest.mark.parametrize("comoving, gait", [(False, "tripod"), (True, "tripod"), (False, "wave")])
def test_compiled_rk4_equals_eq1_integrated_plainly(comoving, gait):
    """One tick toward moved targets from a random state, against RK4 of the plain Eq. 1 with
    the same substeps and the parameters following their targets exactly."""
    from dataclasses import replace

    gains = replace(table1_gains(gait), comoving=comoving)
    rng = np.random.default_rng(5)
    params = daisy_params()
    state = CpgState(theta=rng.normal(0.0, 0.3, (6, 2)), params=params)
    targets = replace(params, c_x=params.c_x + 0.1, a=params.a * 1.2)
    new, out = step(state, targets, gains, DT)
    k, n = gains.scale, out.substeps
    x, p, pt = state.theta * k, params.as_array() * k, targets.as_array() * k
    h = DT / n
    blend = 1.0 - np.exp(-h / gains.parameter_tau_s)
    for _ in range(n):
        p_next = p + blend * (pt - p)
        p_mid = 0.5 * (p + p_next)
        if comoving:
            x = np.stack(
                [
                    p_next[2] + p_next[0] * (x[:, 0] - p[2]) / p[0],
                    p_next[3] + p_next[1] * (x[:, 1] - p[3]) / p[1],
                ],
                axis=1,
            )
            p = p_mid = p_next
        k1 = eq1_rate(x, p, gains)
        k2 = eq1_rate(x + 0.5 * h * k1, p_mid, gains)
        k3 = eq1_rate(x + 0.5 * h * k2, p_mid, gains)
        k4 = eq1_rate(x + h * k3, p_next, gains)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        p = p_next
    assert n > 1  # off the cycle: the stiffness asked for substeps
    np.testing.assert_allclose(new.theta, x / k, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(new.params.as_array(), p / k, rtol=1e-12)


@pytest.mark.parametrize("level", [False, True])
def test_compiled_joint_command_is_the_ik_and_mapping_it_names(stairs, geom, level):
    """joint_command (compiled) against its parts: level_ground_offset, elbow_ik (Eq. 5 / 12)
    and actuator_from_paper, at random phases and tracks."""
    from daisy_runtime.core.kinematics import actuator_from_paper, elbow_ik
    from daisy_runtime.core.locomotion import level_ground_offset, stance_foot_dz

    gains = cpg_gains(stairs.cpg)
    params = nominal_parameters(stairs.robot, stairs.cpg)
    rng = np.random.default_rng(2)
    state = initial_state(params, rng.uniform(0, 2 * np.pi, 6))
    out = observe(state, gains)
    track = geom.base_xy_m[:, 1] + geom.side * rng.uniform(0.15, 0.3, 6)
    dz = stance_foot_dz(stairs.robot, stairs.cpg) if level else None
    cmd = joint_command(geom, out, track, params.c_x if level else None, dz)
    theta2 = out.theta2 + (
        level_ground_offset(geom, out.theta1, params.c_x, track, dz) if level else 0.0
    )
    ik = elbow_ik(geom, out.theta1, theta2, track)
    np.testing.assert_allclose(cmd.theta[:, 1], theta2, atol=1e-12)
    np.testing.assert_allclose(cmd.theta[:, 2], ik.theta3, atol=1e-12)
    np.testing.assert_array_equal(cmd.reachable, ik.reachable)
    np.testing.assert_allclose(cmd.q, actuator_from_paper(geom, cmd.theta), atol=1e-12)


def test_walk_command_is_the_functions_it_composes(stairs, geom):
    """walk_tick.walk_command against track_at, joint_command, attitude_step, load_share and
    statics.feed_forward called one by one."""
    from daisy_runtime.core.attitude import AttitudeGains, attitude_step, roll_pitch
    from daisy_runtime.core.kinematics import (
        actuator_from_paper,
        forward_kinematics,
        horizontal_reach,
    )
    from daisy_runtime.core.locomotion import stance_foot_dz
    from daisy_runtime.core.statics import feed_forward
    from daisy_runtime.core.walk_tick import walk_command

    rng = np.random.default_rng(9)
    gains = cpg_gains(stairs.cpg)
    params = nominal_parameters(stairs.robot, stairs.cpg)
    state = initial_state(params, rng.uniform(0, 2 * np.pi, 6))
    out = observe(state, gains)
    lift = geom.base_xy_m[:, 1] + geom.side * rng.uniform(0.2, 0.3, 6)
    land = lift + rng.uniform(-0.03, 0.03, 6)
    dz = stance_foot_dz(stairs.robot, stairs.cpg)
    quat = rng.normal(size=4)
    quat = quat / np.linalg.norm(quat) * np.sign(quat[0])
    att = AttitudeGains(0.5, 0.1, 0.1)
    offset = rng.uniform(-0.05, 0.05, 6)
    q_meas = actuator_from_paper(geom, np.stack([out.theta1, out.theta2, np.full(6, 2.0)], 1))
    theta2_raw = np.ascontiguousarray(state.theta[:, 1])
    got = walk_command(
        out.theta1,
        out.theta2,
        out.phase,
        theta2_raw,
        params.c_x,
        params.c_y,
        lift,
        land,
        True,
        dz,
        True,
        quat,
        True,
        0.05,
        offset,
        att.rate_per_s,
        att.restore_per_s,
        att.limit_rad,
        0.02,
        0.1,
        q_meas,
        0.01,
        -0.02,
        200.0,
        0.5,
        0.3,
        geom.mount_angle_rad,
        geom.joint_signs,
        *geom.kernel_args,
    )
    psi = np.minimum(np.mod(out.phase, 2 * np.pi), np.pi)  # swings move, grounded feet stay
    track = lift + (land - lift) * 0.5 * (1.0 - np.cos(psi))
    cmd = joint_command(geom, out, track, params.c_x, dz)
    roll, pitch = roll_pitch(quat)
    feet = forward_kinematics(geom, cmd.theta)
    reach = horizontal_reach(geom, cmd.theta[:, 1], cmd.theta[:, 2])
    new, held = attitude_step(offset, -roll, 0.05 - pitch, feet[:, :2], reach, att, 0.02)
    share = np.clip((0.1 - (theta2_raw - params.c_y)) / 0.2, 0.0, 1.0)  # the +-band hand-over
    effort = feed_forward(geom, q_meas, share, quat, np.array([0.01, -0.02]), 200.0, 0.5, 0.3)
    np.testing.assert_allclose(got[0], cmd.theta, atol=1e-12)
    np.testing.assert_allclose(got[1], cmd.q, atol=1e-12)
    np.testing.assert_array_equal(got[2], cmd.reachable)
    np.testing.assert_allclose(got[3], new, atol=1e-12)
    np.testing.assert_array_equal(got[4], held)
    np.testing.assert_allclose(got[5], share, atol=1e-12)
    np.testing.assert_allclose(got[6].reshape(-1), effort, atol=1e-9)


def _locked_errors(normalised: bool) -> tuple[float, float]:
    """Largest gait phase error over two periods after 20 s of locking, measured on Eq. 3's
    raw angle and on the ellipse's psi, for a tripod whose legs have different a (rad)."""
    from dataclasses import replace

    from daisy_runtime.core.cpg import phase

    gains = replace(table1_gains(), normalised_phase=normalised)
    params = replace(daisy_params(), a=np.array([0.12, 0.3, 0.2, 0.35, 0.25, 0.16]))
    state = initial_state(params, np.random.default_rng(1).uniform(0, 2 * np.pi, 6))
    state, _ = run(state, params, gains, 20.0)
    raw = psi = 0.0
    for _ in range(int(round(2 * 2 * np.pi / DT))):
        state, out = step(state, params, gains, DT)
        raw_err = phase_error(phase(state.theta, params, normalised=False), gains.phase_matrix)
        raw = max(raw, float(np.abs(raw_err).max()))
        psi = max(psi, float(np.abs(phase_error(out.phase, gains.phase_matrix)).max()))
    return raw, psi


def test_the_raw_eq3_phase_locks_the_raw_angle_not_the_ellipses():
    """cpg.normalised_phase False couples the paper's raw arctan: the raw angles' differences
    are the gait's (up to the small error of legs whose raw angles turn at different speeds),
    the ellipse phases' are not; the normalised form is the other way round."""
    raw_off, psi_off = _locked_errors(normalised=False)
    raw_on, psi_on = _locked_errors(normalised=True)
    assert raw_off < 0.1 and psi_on < 0.01  # each locks the phase it couples
    assert psi_off > 0.3 and raw_on > 0.3  # and they are different states


def test_the_paper_profile_couples_the_raw_phase(tmp_path):
    text = (CONFIGS / "stairs.yaml").read_text()
    paper = tmp_path / "paper.yaml"
    paper.write_text(
        text.replace("robot: daisy.yaml", f"robot: {CONFIGS / 'daisy.yaml'}")
        .replace("controller:\n", "controller:\n  profile: paper\n", 1)
        .replace("  descent_clearance_m: 0.06\n", "")
        .replace("  safe_clearance_m: 0.0\n", "")
    )
    default, off = load_scenario(CONFIGS / "stairs.yaml"), load_scenario(paper)
    assert default.cpg.normalised_phase is True and cpg_gains(default.cpg).normalised_phase
    assert off.cpg.normalised_phase is False and not cpg_gains(off.cpg).normalised_phase


def test_both_phase_forms_share_one_compiled_step():
    """The flag is a bool in the kernels' arguments: the warm-up's specialisation of the step
    serves both values, so switching it compiles nothing inside a tick."""
    from dataclasses import replace

    from daisy_runtime.core.cpg import _step

    params = daisy_params()
    state = initial_state(params, initial_phases("tripod"))
    step(state, params, table1_gains(), DT)
    before = list(_step.signatures)
    step(state, params, replace(table1_gains(), normalised_phase=False), DT)
    assert list(_step.signatures) == before
