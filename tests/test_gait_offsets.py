"""How the gait task applies the controller's foothold corrections (Section IV-C): per swing,
reset at lift-off, latched while grounded, and through Eq. 10-11 into c_x and a."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from daisy_runtime.core.kinematics import elbow_ik, forward_kinematics
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.core.stroke import landing_params, landing_stack
from daisy_runtime.core.walk_tick import foothold_offsets
from daisy_runtime.perception.elevation_map import ElevationMap, MapSpec
from daisy_runtime.perception.mapping import ground_pitch
from daisy_runtime.ports import GaitTargets
from daisy_runtime.runtime.gait_task import GaitTask


@pytest.fixture
def gait(stairs):
    return GaitTask(stairs, RobotModel.of(stairs.robot), adaptive=True)


class Offsets:
    """The per-swing offsets' state, stepped by `walk_tick.foothold_offsets` as the walking
    tick steps it: each call is one tick with the stance it observed."""

    def __init__(self, stance: np.ndarray):
        self.stance = stance.copy()
        self.swing_id = np.zeros(6, dtype=np.int64)
        self.landed_dx, self.landed_dy, self.lift_dy = np.zeros(6), np.zeros(6), np.zeros(6)
        self.active_dx, self.active_dy = np.zeros(6), np.zeros(6)

    def tick(self, stance: np.ndarray, targets: GaitTargets) -> None:
        (
            self.swing_id,
            self.landed_dx,
            self.landed_dy,
            self.lift_dy,
            self.active_dx,
            self.active_dy,
        ) = foothold_offsets(
            stance,
            self.stance,
            self.swing_id,
            targets.swing_id,
            targets.dx_m,
            targets.dy_m,
            self.landed_dx,
            self.landed_dy,
            self.lift_dy,
        )
        self.stance = stance.copy()


def test_corrections_apply_to_their_swing_latch_in_stance_and_reset_at_lift_off():
    stance = np.array([False, True, True, False, False, True])  # tripod A in the air
    state = Offsets(stance)
    dx = np.array([0.05, 0.0, 0.0, -0.03, 0.02, 0.0])
    targets = GaitTargets(dx_m=dx, dy_m=np.zeros(6), swing_id=state.swing_id.copy())
    state.tick(stance, targets)
    np.testing.assert_allclose(state.active_dx, dx)  # in force for the swing legs
    landed = np.ones(6, dtype=bool)
    state.tick(landed, targets)  # tripod A lands with its corrections
    np.testing.assert_allclose(state.active_dx, dx)
    state.tick(landed, replace(targets, dx_m=np.full(6, 0.09)))  # a late update
    np.testing.assert_allclose(state.active_dx, dx)  # grounded legs keep what they landed with
    state.tick(stance, targets)  # tripod A lifts off again: a new swing, its old corrections void
    swing = ~stance
    assert np.all(state.swing_id[swing] == 1) and np.all(state.swing_id[stance] == 0)
    np.testing.assert_allclose(state.active_dx[swing], 0.0)
    # the controller's next corrections, tagged with the new swing, apply again
    state.tick(stance, replace(targets, dx_m=dx, swing_id=state.swing_id.copy()))
    np.testing.assert_allclose(state.active_dx, dx)


def test_a_correction_moves_the_stroke_and_keeps_the_stride(gait, stairs):
    base = gait.cpg_targets()
    gait.active_dx = np.array([0.04, 0, 0, 0, 0, 0.0])
    gait.active_dy = np.array([0, 0, 0.03, 0, 0, 0.0])
    moved = gait.cpg_targets()
    geom, track0 = gait.geom, gait.nominal.track_y_m

    def stroke(p, track):
        ends = []
        for theta1 in (p.c_x - p.a, p.c_x + p.a):
            t3 = elbow_ik(geom, theta1, p.c_y, track).theta3
            ends.append(forward_kinematics(geom, np.stack([theta1, p.c_y, t3], axis=1)))
        return ends

    (f0, _), (f1, b1) = stroke(base, track0), stroke(moved, track0 + gait.active_dy)
    np.testing.assert_allclose(f1[0, 0] - f0[0, 0], 0.04, atol=1e-9)  # foothold 4 cm ahead
    np.testing.assert_allclose(f1[:, 0] - b1[:, 0], stairs.cpg.stride_m, atol=1e-9)  # stride s
    np.testing.assert_allclose(f1[2, 1] - f0[2, 1], 0.03, atol=1e-9)  # leg 3's track moved out
    untouched = [1, 3, 4, 5]
    np.testing.assert_allclose(moved.c_x[untouched], base.c_x[untouched])


def test_a_swing_moves_its_foot_sideways_gradually_from_the_track_it_lifted_off(gait):
    """A reset of dY at lift-off (or a correction) never moves the lifting foot sideways: the
    track goes from lift-off's to the corrected one with the theta1 sweep's profile."""
    gait._stance = np.ones(6, dtype=bool)
    gait._landed_dy = np.array([0, 0, 0.04, 0, 0, 0.0])
    gait._offsets(np.ones(6, dtype=bool))
    lifting = np.array([True, False, True, False, True, False])
    gait._offsets(~lifting)  # tripod A lifts off: leg 3's dY resets to 0
    d = gait.nominal.track_y_m
    np.testing.assert_allclose(gait.track_at(np.zeros(6)), d + [0, 0, 0.04, 0, 0, 0])
    np.testing.assert_allclose(gait.track_at(np.full(6, np.pi)), d)
    mid = gait.track_at(np.full(6, np.pi / 2))
    assert mid[2] == pytest.approx(d[2] + 0.02)
    # grounded legs stay on their own track whatever the phase
    np.testing.assert_allclose(gait.track_at(np.full(6, 4.0))[~lifting], d[~lifting])


def test_a_swing_goes_from_the_stroke_it_lifted_off_to_the_corrected_one(gait):
    """A leg that stood on a corrected stroke (dX = -0.1) lifts off, its correction reset
    (IV-C) and a new one (+0.05) arriving: the CPG's stroke target is the old stroke at lift-off
    (the lifting foot is not moved), Eq. 11's corrected stroke at touchdown, and in between
    moves with the theta1 sweep's (1 - cos psi) / 2. Grounded legs keep what they landed with;
    foothold prediction plays the landing stroke."""
    from daisy_runtime.core.cpg import CpgOutput

    gait._landed_dx = np.array([-0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    gait.active_dx = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])  # leg 1 in the air
    snap = gait.snapshot(0.0)
    stood = landing_stack(snap, gait.geom, gait._landed_dx, np.zeros(6))
    corrected = landing_stack(snap, gait.geom, gait.active_dx, np.zeros(6))
    stance = np.array([False, True, True, True, True, True])

    def target_at(psi):
        phase = np.where(stance, 4.0, psi)
        gait.last_output = CpgOutput(
            *(np.zeros(6),) * 2, phase, np.ones(6), stance, np.zeros(6), np.ones(6), substeps=1
        )
        return gait._stroke_now(0.0)[:4].copy()

    np.testing.assert_allclose(target_at(0.0)[:, 0], stood[:, 0])  # a, b, c_x, c_y at lift-off
    np.testing.assert_allclose(target_at(np.pi)[:, 0], corrected[:, 0])  # at touchdown
    halfway = target_at(np.pi / 2)
    mid = landing_stack(
        gait.snapshot(0.0), gait.geom, np.array([-0.025, 0, 0, 0, 0, 0.0]), np.zeros(6)
    )
    np.testing.assert_allclose(halfway, mid)
    np.testing.assert_allclose(halfway[:, 1:], stood[:, 1:])  # grounded legs untouched
    landing = landing_params(gait.snapshot(0.0), gait.geom)
    np.testing.assert_allclose(landing.c_x, corrected[2])
    np.testing.assert_allclose(landing.a, corrected[0])


def test_stroke_reachability_refuses_folded_legs(gait):
    assert gait.stroke_reachable(np.zeros(6), np.zeros(6)).all()
    inward = -0.15 * gait.geom.side  # tracks pulled 15 cm toward the body
    assert not gait.stroke_reachable(np.zeros(6), inward).all()


def test_the_level_stance_never_straightens_the_leg(gait):
    """A foot swept toward full reach at the stance height: the level stance's shoulder offset
    follows the planar IK until the knee is bent MIN_KNEE_BEND_RAD, then holds there (the joints'
    speeds stay bounded: toward a straight leg they grow as 1 / sin(bend)), and the commands
    beyond say the foot is out of reach instead of clamping silently."""
    from daisy_runtime.core.cpg import observe
    from daisy_runtime.core.kinematics import MIN_KNEE_BEND_RAD, knee_cos
    from daisy_runtime.core.locomotion import joint_command

    g, p = gait.geom, gait.state.params
    out = observe(gait.state, gait.gains)
    v = g.track_v(gait.nominal.track_y_m)[0]
    f, l2, l3 = g.foot_forward_offset_m, g.upper_link_m, g.lower_link_m
    sweep = np.linspace(p.c_x[0], -1.35, 400)  # leg 1 reaching forward (theta1 < 0)
    shoulder, reach, bend = [], [], []
    for t1 in sweep:
        theta1 = out.theta1.copy()
        theta1[0] = t1
        cmd = joint_command(
            g,
            replace(out, theta1=theta1, theta2=p.c_y.copy()),
            gait.nominal.track_y_m,
            p.c_x,
            gait.foot_dz,
        )
        shoulder.append(cmd.theta[0, 1])
        reach.append(cmd.reachable[0])
        rho = (v - f * np.sin(t1)) / np.cos(t1)
        bend.append(np.arccos(min(knee_cos(rho, gait.foot_dz, l2, l3), 1.0)))
        assert cmd.reachable[1:].all()
    shoulder, reach, bend = np.array(shoulder), np.array(reach), np.array(bend)
    assert bend[0] > np.radians(30) and bend[-1] == 0.0  # from the stance to past full reach
    np.testing.assert_array_equal(reach, bend >= MIN_KNEE_BEND_RAD - 1e-9)
    slope = np.abs(np.diff(shoulder) / np.diff(sweep))
    before = slope[bend[1:] > np.radians(30)].max()
    assert slope.max() < 3.0 * before  # bounded; the straight-leg IK's slope diverges
    assert np.ptp(shoulder[~reach]) < 1e-9  # held at the least bend


@pytest.mark.parametrize("slope_deg", [0.0, 17.0, -10.0])
def test_ground_pitch_follows_the_mapped_slope(slope_deg):
    m = ElevationMap(MapSpec())
    snap = m.snapshot(0.0)
    x, y = snap.cell_centres()
    height = np.tan(np.radians(slope_deg)) * x
    snap = replace(snap, height_m=height, variance_m2=np.full_like(height, 1e-4))
    pitch = ground_pitch(snap, np.zeros(3), 0.0)
    assert pitch == pytest.approx(-np.radians(slope_deg), abs=1e-6)  # > 0 is nose down


def test_without_blended_resets_a_swing_takes_its_corrected_stroke_at_lift_off(stairs):
    """controller.blended_resets off (the paper's form): Eq. 11's stroke for the corrected
    offsets from lift-off on, whatever the swing's phase; grounded legs are as with the blend."""
    from daisy_runtime.core.cpg import CpgOutput

    paper = stairs.model_copy(
        update={"controller": stairs.controller.model_copy(update={"blended_resets": False})}
    )
    gait = GaitTask(paper, RobotModel.of(paper.robot), adaptive=True)
    gait._landed_dx = np.array([-0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    gait.active_dx = np.array([0.05, 0.0, 0.0, 0.0, 0.0, 0.0])  # leg 1 in the air
    corrected = landing_stack(gait.snapshot(0.0), gait.geom, gait.active_dx, np.zeros(6))
    stance = np.array([False, True, True, True, True, True])
    for psi in (0.0, np.pi / 2, np.pi):
        phase = np.where(stance, 4.0, psi)
        gait.last_output = CpgOutput(
            *(np.zeros(6),) * 2, phase, np.ones(6), stance, np.zeros(6), np.ones(6), substeps=1
        )
        np.testing.assert_allclose(gait.cpg_targets().as_array()[:3, 0], corrected[:3, 0])
    assert paper.controller.support_veto and not paper.controller.blended_resets
