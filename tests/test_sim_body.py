"""The realistic body (`sim.physics: realistic`): the X-series series springs, compliant feet,
per-seed mass, centre of mass, friction and latency jitter, each checked for its size against
its source (daisy_runtime/config/sim_body.py), and the speed limit under the no-load speed."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from daisy_runtime.config import SHIPPED_CONFIGS, load_scenario
from daisy_runtime.config.sim_body import BodyRealism
from daisy_runtime.drivers.interface import ActuatorCommand
from daisy_runtime.sim.body_draws import draw_body
from daisy_runtime.sim.launch import make_world
from daisy_runtime.sim.measurements import Latency
from daisy_runtime.sim.series_spring import SeriesSpring
from daisy_runtime.sim.servo import ServoGains, Strategy4

FLAT = SHIPPED_CONFIGS / "flat.yaml"


def _physics(scenario, value):
    return scenario.model_copy(update={"sim": scenario.sim.model_copy(update={"physics": value})})


@pytest.fixture(scope="module")
def flat():
    return load_scenario(FLAT)


def _spring(k_low=50.0, k_full=600.0, peak=20.0, inertia=0.04):
    full = lambda v: np.full(18, v)  # noqa: E731
    return SeriesSpring(full(k_low), full(k_full), full(peak), full(inertia))


def test_spring_curve_stiffens_from_its_rest_to_its_full_load_stiffness():
    s = _spring()
    d_full = s.d_full[0]
    assert s.stiffness(np.zeros(18))[0] == pytest.approx(50.0)
    assert s.stiffness(np.full(18, d_full))[0] == pytest.approx(600.0)
    # the module's peak torque is reached exactly at d_full, and the curve is continuous there
    assert s.torque(np.full(18, d_full))[0] == pytest.approx(20.0)
    eps = 1e-7
    below, above = s.torque(np.full(18, d_full - eps))[0], s.torque(np.full(18, d_full + eps))[0]
    assert above - below == pytest.approx(600.0 * 2 * eps, rel=1e-3)
    # odd: a spring twisted the other way pushes back the other way
    assert s.torque(np.full(18, -0.01))[0] == pytest.approx(-s.torque(np.full(18, 0.01))[0])
    # the secant stiffness of every deflection up to full load lies in the published bounds
    d = np.linspace(1e-4, d_full, 18)
    secant = s.torque(d) / d
    assert np.all((secant >= 30.0) & (secant <= 1000.0))


def _hold(servo, spring, q_target, dt, steps):
    """The spring's output held still at 0 while the position loop aims for q_target: the
    spring torques (steps, 18) N m."""
    q, v = np.zeros(18), np.zeros(18)
    nan = np.full(18, np.nan)
    out = []
    for _ in range(steps):
        tau = spring.step(servo, q, v, (np.full(18, q_target), nan, nan), dt, servo.peak)
        out.append(tau.copy())
    return np.array(out)


def test_backward_euler_spring_step_at_5_ms_matches_a_fine_explicit_reference():
    """At the 5 ms physics step the motor side's implicit step settles where a 0.05 ms explicit
    integration does (within 3 %), without the oscillation an explicit 5 ms step would have."""
    robot = load_scenario(FLAT).robot
    gains = ServoGains.read(robot.hebi.gains_file)
    tile = lambda v: np.tile(np.asarray(v, float), 6)  # noqa: E731
    servo = Strategy4(
        gains,
        tile(robot.hebi.stall_torque_nm),
        tile(robot.hebi.no_load_speed_rad_s),
        tile(robot.joint_limits.effort_max_nm),
    )
    inertia = 0.8 * tile(robot.joint_dynamics.armature_kgm2)
    coarse = SeriesSpring(np.full(18, 50.0), np.full(18, 600.0), servo.peak, inertia)
    fine = SeriesSpring(np.full(18, 50.0), np.full(18, 600.0), servo.peak, inertia)
    a = _hold(servo, coarse, 0.2, 0.005, 400)  # 2 s
    b = _hold(servo, fine, 0.2, 0.00005, 40000)[99::100]
    # the position loop's torque on a 0.2 rad error, through the spring against a fixed output
    assert np.abs(a[-1]).max() > 1.0
    np.testing.assert_allclose(a[-1], b[-1], rtol=0.03)
    assert np.abs(np.diff(a[-50:], axis=0)).max() < 1e-3, "settled, not ringing"


def test_realistic_world_senses_effort_from_the_spring_and_the_output_is_compliant(flat):
    """Standing in the rest pose with the chassis on the ground, then commanded to lift: the
    effort the modules report is the spring's torque, and the springs deflect by that torque
    over a stiffness in the published bounds (never rigidly zero)."""
    world = make_world(flat, seed=3, depth_camera=False)
    assert world.spring is not None
    q0 = world.data.qpos[world._qadr].copy()
    target = q0.copy()
    target[1::3] -= 0.3  # shoulders down: push the feet into the ground, lift the chassis
    nan = np.full(18, np.nan)
    for _ in range(200):
        world.submit(ActuatorCommand(target, nan, nan), world.time_s)
        world.step_to(world.time_s + 0.01)
    q = world.data.qpos[world._qadr]
    tau = world.data.actuator_force.copy()
    deflection = world.spring.theta_m - q
    # the force was applied over the last step, from its start's deflection: to within a step
    np.testing.assert_allclose(tau, world.spring.torque(deflection), rtol=0.02, atol=0.02)
    loaded = np.abs(tau) > 2.0
    assert loaded[1::3].all(), "every shoulder carries the body"
    secant = tau[loaded] / deflection[loaded]
    assert np.all((secant >= 30.0) & (secant <= 1000.0)), secant
    assert world.tilt_deg() < 5.0, "stable: the springs do not ring the body over"


def test_draws_differ_per_seed_within_their_bounds_and_reach_the_model(flat):
    realism = BodyRealism()
    half = np.asarray(flat.robot.masses.body_size_m[:2]) / 2
    draws = [draw_body(realism, seed, half) for seed in range(40)]
    friction = np.array([d.friction for d in draws])
    mass = np.array([d.mass_scale for d in draws])
    com = np.array([d.com_offset_m for d in draws])
    assert friction.min() >= 0.6 and friction.max() <= 1.0 and friction.std() > 0.05
    assert mass.min() >= 0.9 and mass.max() <= 1.1 and mass.std() > 0.02
    assert np.all(np.abs(com) <= 0.1 * half) and com.std() > 0.0
    again = draw_body(realism, 7, half)
    assert np.array_equal(again.k_full_nm_rad, draws[7].k_full_nm_rad), "a seed is one robot"
    k = np.array([d.k_low_nm_rad for d in draws])
    assert k.min() >= 30.0 and k.max() <= 70.0 and np.ptp(k) > 20.0
    real = make_world(flat, seed=7, depth_camera=False)
    ideal = make_world(_physics(flat, "ideal"), seed=7, depth_camera=False)
    base = mujoco.mj_name2id(real.model, mujoco.mjtObj.mjOBJ_BODY, "base")
    draw = real.body_draw
    assert real.model.body_mass[base] == pytest.approx(
        ideal.model.body_mass[base] * draw.mass_scale
    )
    np.testing.assert_allclose(
        real.model.body_ipos[base, :2] - ideal.model.body_ipos[base, :2], draw.com_offset_m
    )
    assert np.all(real.model.geom_friction[:, 0] == draw.friction)
    foot = mujoco.mj_name2id(real.model, mujoco.mjtObj.mjOBJ_GEOM, "L1_foot")
    np.testing.assert_allclose(real.model.geom_solimp[foot, :3], realism.foot_solimp)
    assert ideal.body_draw is None and ideal.spring is None
    assert ideal.model.geom_solimp[foot, 0] != realism.foot_solimp[0]


def test_latency_jitter_stays_in_its_bound_and_never_reorders():
    link = Latency(0.004, 0.002, np.random.default_rng(1))
    stamps = np.arange(0.0, 1.0, 0.0005)  # faster than the jitter: reordering would happen
    arrivals = np.array([link.arrival(t) for t in stamps])
    delay = arrivals - stamps
    assert np.all(np.diff(arrivals) >= 0.0)
    assert delay.min() >= 0.004 - 1e-12 and delay.max() <= 0.006 + 1e-12
    assert delay.std() > 2e-4, "jittered, not a constant delay"
    exact = Latency(0.004)
    assert exact.arrival(1.0) == 1.004


def test_speed_limit_above_the_no_load_speed_is_refused(tmp_path):
    from daisy_runtime.config import ConfigError
    from daisy_runtime.config.loading import load_robot

    text = (SHIPPED_CONFIGS / "daisy.yaml").read_text()
    bad = text.replace(
        "velocity_max_rad_s: [2.209, 1.571, 2.209]", "velocity_max_rad_s: [2.209, 2.0, 2.209]"
    )
    assert bad != text
    (tmp_path / "gains").symlink_to(SHIPPED_CONFIGS / "gains")
    path = tmp_path / "daisy.yaml"
    path.write_text(bad)
    with pytest.raises(ConfigError, match=r"velocity_max_rad_s.*no_load_speed_rad_s"):
        load_robot(path)
