"""Terrains: the MJCF geometry agrees with height(), and each terrain is the paper's (Section V)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from daisy_runtime.config import BoxField, FlatTerrain, Slope, Stairs, load_scenario
from daisy_runtime.sim import terrain as terrain_module
from daisy_runtime.sim.terrain import START_RADIUS_M, Terrain, build_terrain

from .conftest import CONFIGS

FOOT_R = 0.025
PROBES = ((0.0, 0.0), (0.3, 0.9), (-0.4, -0.5))  # spheres dropped on flat ground, clear of all


def scene(terrain: Terrain, spheres: tuple[tuple[float, float], ...] = ()) -> str:
    bodies = "".join(
        f'<body name="probe_{i}" pos="{x} {y} {terrain.height(x, y) + 0.03}"><freejoint/>'
        f'<geom type="sphere" size="0.02" mass="0.1"/></body>'
        for i, (x, y) in enumerate(spheres)
    )
    return (
        '<mujoco><default><default class="terrain"><geom condim="3" friction="1 0.005 0.0001"/>'
        f"</default></default><worldbody>{terrain.mjcf}{bodies}</worldbody></mujoco>"
    )


def boxes(**kw) -> BoxField:
    args = dict(kind="boxes", course_length_m=2.0, area_m=(2.0, 1.6), boxes_per_m2=3.0)
    return BoxField(**(args | kw))


@pytest.fixture(scope="module")
def stairs_cfg() -> Stairs:
    return load_scenario(CONFIGS / "stairs.yaml").scenario.terrain


@pytest.fixture(scope="module")
def terrains(stairs_cfg) -> dict[str, Terrain]:
    cfgs = {
        "flat": FlatTerrain(kind="flat", course_length_m=2.0),
        "boxes": load_scenario(CONFIGS / "obstacles.yaml").scenario.terrain,
        "dense boxes": boxes(boxes_per_m2=12.0, area_m=(1.5, 1.2)),
        "stairs": stairs_cfg,
        "uphill": Slope(kind="slope", course_length_m=2.5, angle_deg=15.0),
        "downhill": Slope(kind="slope", course_length_m=2.5, angle_deg=-20.0),
    }
    return {name: build_terrain(cfg, seed=7, foot_radius_m=FOOT_R) for name, cfg in cfgs.items()}


def max_slope(terrain: Terrain) -> float:
    return abs(math.tan(math.radians(terrain.average_slope_deg))) if terrain.ramp else 0.0


@pytest.mark.parametrize("name", ["flat", "boxes", "dense boxes", "stairs", "uphill", "downhill"])
def test_height_matches_mujoco_rays(terrains, name):
    terrain = terrains[name]
    model = mujoco.MjModel.from_xml_string(scene(terrain))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(1)
    x = rng.uniform(-1.0, terrain.goal_x_m + 1.5, 4000)
    y = rng.uniform(-2.0, 2.0, 4000)
    # Skip points within 1 mm of an edge: a neighbour 1.5 mm away has another height than the
    # slope of the surface explains.
    off = 1.5e-3
    near_edge = np.zeros(x.shape, dtype=bool)
    for ang in np.arange(8) * math.pi / 4:
        step = terrain.height(x + off * math.cos(ang), y + off * math.sin(ang))
        near_edge |= np.abs(step - terrain.height(x, y)) > off * max_slope(terrain) * 1.01 + 1e-9
    assert near_edge.mean() < 0.05, "the edge test must skip only a thin band"
    top = 2.0
    hits = np.array(
        [
            top
            - mujoco.mj_ray(
                model,
                data,
                np.array([px, py, top]),
                np.array([0.0, 0.0, -1.0]),
                None,
                1,
                -1,
                np.zeros(1, np.int32),
            )
            for px, py in zip(x, y, strict=True)
        ]
    )
    expected = terrain.height(x, y)
    bad = ~near_edge & (np.abs(hits - expected) > 1e-6)
    assert not bad.any(), np.stack([x, y, hits, expected])[:, bad][:, :5]
    assert np.ptp(expected) > 0.05 or name == "flat", "the probes must also hit raised geometry"


@pytest.mark.parametrize("name", ["flat", "boxes", "dense boxes", "stairs", "uphill", "downhill"])
def test_loads_and_steps_without_warnings(terrains, name):
    terrain = terrains[name]
    model = mujoco.MjModel.from_xml_string(scene(terrain, PROBES))
    names = {model.geom(i).name for i in range(model.ngeom)}
    assert "ground" in names
    data = mujoco.MjData(model)
    for _ in range(100):
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), [w.number for w in data.warning]
    # the dropped spheres came to rest on the ground truth surface
    for i, (x, y) in enumerate(PROBES):
        z = data.body(f"probe_{i}").xpos[2]
        assert abs(z - (terrain.height(x, y) + 0.02)) < 2e-3, (name, i, z)


def test_flat_is_a_safe_plane(terrains):
    flat = terrains["flat"]
    assert flat.goal_x_m == 2.0 and flat.stages == () and flat.average_slope_deg == 0.0
    x, y = np.meshgrid(np.linspace(-3, 5, 50), np.linspace(-3, 3, 40))
    assert np.all(flat.height(x, y) == 0.0) and not flat.dangerous(x, y).any()
    assert 'type="plane"' in flat.mjcf and 'class="terrain"' in flat.mjcf


def box_params(terrain: Terrain) -> np.ndarray:
    return np.array([(*b.center_xy, b.yaw_rad) for b in terrain.boxes])


def test_box_field_is_seeded():
    cfg = boxes()
    a, b, c = (build_terrain(cfg, seed=s) for s in (3, 3, 4))
    assert a == b and a.mjcf == b.mjcf
    assert not np.allclose(box_params(a), box_params(c))
    assert a.goal_x_m == 2.0 and a.stages == () and a.average_slope_deg == 0.0


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("density,area", [(3.0, (2.0, 1.6)), (15.0, (1.5, 1.0))])
def test_box_field_layout(seed, density, area):
    cfg = boxes(boxes_per_m2=density, area_m=area)
    terrain = build_terrain(cfg, seed=seed)
    assert len(terrain.boxes) == round(density * area[0] * area[1])
    assert terrain.mjcf.count('type="box"') == len(terrain.boxes)
    assert all(b.size_xyz == (0.16, 0.095, 0.08) for b in terrain.boxes)
    # centres in the area (near edge at the start disc, centred on y = 0), yaw in [0, pi)
    p = box_params(terrain)
    assert np.all((p[:, 0] >= START_RADIUS_M) & (p[:, 0] <= START_RADIUS_M + area[0]))
    assert np.all(np.abs(p[:, 1]) <= area[1] / 2) and np.all((p[:, 2] >= 0) & (p[:, 2] < np.pi))
    # dense sampling: no point inside two footprints, none inside the start disc
    x, y = np.meshgrid(np.linspace(0, 3, 601), np.linspace(-1, 1, 401))
    inside = np.array([b.signed_distance(x, y) < 0 for b in terrain.boxes])
    assert inside.sum(axis=0).max() == 1
    assert not inside[:, np.hypot(x, y) < START_RADIUS_M].any()
    # every corner of a box lies outside every other box
    for i, b in enumerate(terrain.boxes):
        c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
        for sx, sy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            u, v = sx * 0.08, sy * 0.0475
            cx, cy = b.center_xy[0] + c * u - s * v, b.center_xy[1] + s * u + c * v
            others = [o.signed_distance(np.array(cx), np.array(cy)) for o in terrain.boxes]
            assert all(d > 0 for j, d in enumerate(others) if j != i)
            assert math.hypot(cx, cy) >= START_RADIUS_M


def test_box_field_danger(terrains):
    terrain = terrains["boxes"]
    rng = np.random.default_rng(0)
    for b in terrain.boxes:  # points inside a footprint: at box height, dangerous
        u, v = rng.uniform(-0.5, 0.5, (2, 200)) * np.array([[0.16], [0.095]]) * 0.999
        c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
        x, y = b.center_xy[0] + c * u - s * v, b.center_xy[1] + s * u + c * v
        assert np.all(terrain.dangerous(x, y)) and np.allclose(terrain.height(x, y), 0.08)
    x, y = rng.uniform(-1, 3.5, 20000), rng.uniform(-1.5, 1.5, 20000)
    dist = np.min([b.signed_distance(x, y) for b in terrain.boxes], axis=0)
    danger = terrain.dangerous(x, y)
    assert np.all(danger[dist <= FOOT_R - 1e-9]), "a foot within its radius touches a box"
    assert not danger[dist > FOOT_R + 1e-9].any(), "ground clear of the boxes is safe"
    assert np.all(terrain.height(x, y)[dist > 0] == 0.0)


def test_box_field_too_dense_names_the_keys(monkeypatch):
    with pytest.raises(ValueError, match=r"scenario\.terrain\.boxes_per_m2 = 40.*area_m") as err:
        build_terrain(boxes(boxes_per_m2=40.0), seed=0)  # 61 % of the area: cannot be random
    assert "128 boxes" in str(err.value) and "[2, 1.6]" in str(err.value)
    assert len(build_terrain(boxes(boxes_per_m2=30.0), seed=0).boxes) == 96
    monkeypatch.setattr(terrain_module, "PLACEMENT_TRIES_PER_BOX", 1)  # the bound on tries
    with pytest.raises(ValueError, match=r"boxes_per_m2 = 30 on area_m.*96 boxes.*after 96 random"):
        build_terrain(boxes(boxes_per_m2=30.0), seed=0)


def test_stairs_profile(terrains, stairs_cfg):
    terrain = terrains["stairs"]
    assert stairs_cfg.step_heights_m == (0.145, 0.145, 0.145, 0.16, 0.16)
    risers = 0.8 + np.cumsum([0.0, 0.52, 0.45, 0.45, 0.35])
    platform = risers[-1] + 0.35
    mid = (np.append(risers[1:], platform) + risers) / 2
    for y in (-1.0, 0.0, 1.0):
        tops = terrain.height(mid, y)
        assert np.allclose(np.diff(np.concatenate([[0.0], tops])), stairs_cfg.step_heights_m)
        assert np.allclose(terrain.height([0.0, 0.5, 0.79], y), 0.0)
        assert np.allclose(terrain.height(platform + [0.1, 0.6, 1.19], y), 0.755)
    assert terrain.height(platform + 1.21, 0.0) == 0.0  # the far end of the platform
    assert terrain.height(2.0, 1.6) == 0.0  # the flight is 3 m wide
    assert np.all(np.diff(terrain.height(np.linspace(0, platform + 1.19, 5000), 0.3)) >= 0)


def test_stairs_danger_at_nosings_only(terrains):
    terrain = terrains["stairs"]
    risers = 0.8 + np.cumsum([0.0, 0.52, 0.45, 0.45, 0.35])
    band = 0.05 + FOOT_R
    y = np.linspace(-1.2, 1.2, 25)
    for r in risers:  # in front of the riser and on the upper tread, just at the nosing
        for dx in (-band + 1e-4, -0.03, 0.0, 0.03, band - 1e-4):
            assert terrain.dangerous(r + dx, y).all(), (r, dx)
        for dx in (-band - 1e-3, band + 1e-3):
            assert not terrain.dangerous(r + dx, y).any(), (r, dx)
    mid = (np.append(risers[1:], risers[-1] + 0.35) + risers) / 2
    assert not terrain.dangerous(mid[:, None], y[None, :]).any(), "mid-tread is safe"
    assert not terrain.dangerous(np.linspace(-1, 0.7, 30), 0.0).any(), "run-up is safe"
    assert not terrain.dangerous(risers[-1] + np.linspace(0.5, 1.4, 10), 0.0).any()


def test_stairs_stages_goal_and_slopes(terrains):
    terrain = terrains["stairs"]
    assert terrain.kind == "stairs"
    assert [s.name for s in terrain.stages] == ["17deg", "26deg"]
    assert terrain.stages[0].end_x_m == pytest.approx(0.8 + 0.52 + 0.45 + 0.45)  # 4th riser
    assert terrain.goal_x_m == pytest.approx(0.8 + 2.12 + 0.35)  # 0.35 m onto the platform
    assert terrain.stages[1].end_x_m == terrain.goal_x_m
    assert terrain.height(terrain.goal_x_m, 0.0) == pytest.approx(0.755)
    parts = dict(terrain.part_slopes_deg)
    assert parts["17deg"] == pytest.approx(math.degrees(math.atan(0.435 / 1.42)))
    assert parts["17deg"] == pytest.approx(17.0, abs=0.1)
    assert parts["26deg"] == pytest.approx(math.degrees(math.atan(0.32 / 0.70)))  # 24.6 deg
    assert terrain.average_slope_deg == pytest.approx(math.degrees(math.atan(0.755 / 2.12)))


def test_stairs_keep_the_start_clear(stairs_cfg):
    with pytest.raises(ValueError, match=r"scenario\.terrain\.run_up_m"):
        build_terrain(stairs_cfg.model_copy(update={"run_up_m": 0.5}), seed=0)


@pytest.mark.parametrize("name,angle", [("uphill", 15.0), ("downhill", -20.0)])
def test_slope_profile(terrains, name, angle):
    terrain = terrains[name]
    assert terrain.kind == "slope" and terrain.goal_x_m == 2.5 and terrain.stages == ()
    assert terrain.average_slope_deg == angle
    x = np.linspace(0.7, 2.5, 50)
    assert np.allclose(terrain.height(x, 0.2), (x - 0.7) * math.tan(math.radians(angle)))
    assert np.all(terrain.height(np.linspace(-1, 0.7, 20), -0.4) == 0.0)
    assert not terrain.dangerous(*np.meshgrid(np.linspace(-1, 4, 40), np.linspace(-2, 2, 30))).any()


def test_slope_course_must_pass_the_run_up():
    with pytest.raises(ValueError, match=r"scenario\.terrain\.course_length_m"):
        build_terrain(Slope(kind="slope", course_length_m=0.5, angle_deg=10.0), seed=0)
