"""The vision-based controller closed loop in simulation: map, field, corrections."""

from __future__ import annotations

import numpy as np
import pytest

from daisy_runtime.config import load_scenario
from daisy_runtime.perception.depth import camera_points
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.sim.launch import make_sim

from .conftest import CONFIGS, ideal


def walk_obstacles(controller: str, seed: int, seconds: float):
    """The runtime started on the box field and stepped for `seconds` (still walking)."""
    scenario = load_scenario(CONFIGS / "obstacles.yaml")
    backend = make_sim(scenario, seed)
    runtime = Runtime(scenario, backend.drivers, backend.observer, controller, seed, progress=False)
    runtime.start()
    ticks = int(seconds * scenario.rates.base_rate_hz)
    runtime.scheduler.run_stepped(ticks, advance=backend.world.step_to)
    return scenario, backend, runtime


@pytest.fixture(scope="module")
def obstacle_run():
    scenario, backend, runtime = walk_obstacles("adaptive", 1, 25.0)  # walking from 8 s
    yield scenario, backend, runtime
    runtime.shutdown()


def test_the_map_matches_the_terrain_where_it_has_seen_it(obstacle_run):
    scenario, backend, runtime = obstacle_run
    snap = runtime.mapper.perception.snapshot
    known = snap.known()
    assert known.mean() > 0.3, "a good part of the 3 m x 3 m map has been seen"
    x, y = snap.cell_centres()
    truth = backend.terrain.height(x[known], y[known])
    err = snap.height_m[known] - truth
    # The map lives in the odometry frame, whose z drifts as a random walk (1 cm per metre
    # walked): an offset common to the map. Around it, cells are right to a centimetre (those on
    # box edges mix two heights).
    offset = np.median(err)
    assert abs(offset) < 0.03
    spread = np.abs(err - offset)
    assert np.median(spread) < 0.01 and np.mean(spread < 0.03) > 0.9
    assert np.all(snap.variance_m2[known] > 0) and np.all(np.isinf(snap.variance_m2[~known]))
    # robot-centric: the map's centre follows the body as odometry has it (the map's frame),
    # within half a cell and the half second since the last 2 Hz update
    centre = snap.origin_xy_m + 0.5 * scenario.map.size_m
    body = runtime.odometry.position_m[:2]  # the leg odometry's estimate
    assert np.all(np.abs(centre - body) <= 2 * scenario.map.resolution_m)


def test_boxes_are_dangerous_in_the_height_field(obstacle_run):
    _, backend, runtime = obstacle_run
    field = runtime.mapper.perception.field
    snap = runtime.mapper.perception.snapshot
    x, y = snap.cell_centres()
    on_box = backend.terrain.height(x, y) > 0.05
    seen_box = on_box & snap.known()
    assert seen_box.sum() >= 4
    assert np.mean(field.danger[seen_box] > 0) > 0.8
    assert (
        np.mean(field.danger[snap.known() & ~on_box & (backend.terrain.height(x, y) == 0)] > 0)
        < 0.2
    )


def test_the_adaptive_controller_corrects_swing_footholds(obstacle_run):
    _, _, runtime = obstacle_run
    stats = runtime.planner.stats
    maps = runtime.mapper.stats
    assert maps.map_updates >= 35 and maps.frames_fused >= 35  # 2 Hz for 20 s
    assert stats.predictions >= 150 and stats.corrections > 0
    targets = runtime.gait.targets
    assert np.any(targets.dx_m != 0) or np.any(targets.dy_m != 0)
    assert np.all(np.abs(targets.dx_m) <= runtime.scenario.controller.max_offset_m[0] + 1e-12)
    assert np.all(np.abs(targets.dy_m) <= runtime.scenario.controller.max_offset_m[1] + 1e-12)
    assert runtime.gait.gate.counts.nan_commands == 0
    assert not runtime.observer.fallen()
    # Eq. 9's steps: every correction was a descent step first, some cut to max_step_m
    assert stats.descent_steps >= stats.corrections
    assert stats.clipped_steps <= stats.descent_steps
    assert stats.clipped_fraction == stats.clipped_steps / stats.descent_steps


def test_open_loop_builds_the_map_but_never_corrects():
    _, _, runtime = walk_obstacles("open-loop", 2, 8.0)
    runtime.shutdown()
    assert runtime.mapper.stats.map_updates >= 15 and runtime.planner.stats.corrections == 0
    assert np.all(runtime.gait.targets.dx_m == 0) and runtime.gait.targets.body_shift_m == 0.0


def test_cloud_to_world_is_deprojection_self_filter_and_transform(obstacle_run):
    """The compiled point pipeline against numpy written out: DepthFrame.points, the body
    transform, points near the legs' segments dropped, the odometry transform."""
    from daisy_runtime.core.rotations import quat_to_matrix
    from daisy_runtime.perception.depth import (
        SELF_FILTER_M,
        cloud_to_world,
        leg_segments_body,
    )

    scenario, backend, runtime = obstacle_run
    frame = None
    while frame is None:
        backend.world.step_to(backend.world.time_s + 0.02)
        frame = backend.drivers.depth_camera.read()
    odo = runtime.odometry  # the leg odometry's estimate
    g = scenario.robot.geometry
    seg = leg_segments_body(
        runtime.model.geom,
        backend.drivers.actuators.read().position_rad,
        g.mount_height_m,
        g.shoulder_height_m,
    )
    a, b = seg[:, :2].reshape(-1, 3), seg[:, 1:].reshape(-1, 3)
    reach = SELF_FILTER_M + g.foot_radius_m
    body = camera_points(frame) @ frame.body_from_camera[:3, :3].T + frame.body_from_camera[:3, 3]
    # the legs reach into the image in this test: move a foot segment across what the camera
    # sees (through one of its points, 0.4 m long sideways)
    seen = body[len(body) // 2]
    a[-1], b[-1] = seen - [0.0, 0.2, 0.0], seen + [0.0, 0.2, 0.0]
    ab = b - a
    t = np.clip(((body[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0.0, 1.0)
    dist = np.linalg.norm(body[:, None] - (a + t[..., None] * ab), axis=-1).min(axis=1)
    rot = quat_to_matrix(odo.orientation_wxyz)
    expect = body[dist > reach] @ rot.T + odo.position_m
    k = frame.intrinsics
    got = cloud_to_world(
        frame.depth_m,
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        frame.body_from_camera,
        rot,
        odo.position_m,
        np.ascontiguousarray(a),
        np.ascontiguousarray(b),
        reach,
    )
    assert len(expect) < len(body), "the moved segment hides some points"
    np.testing.assert_allclose(got, expect, atol=1e-9)


def test_on_stairs_only_footholds_near_an_edge_descend():
    """configs/stairs.yaml's controller, in simulation: the gradient field (Eq. 6-7) marks the
    step edges, not the treads' noise, and Eq. 9 moves a swing foothold only while its
    prediction is within descent_clearance_m of a dangerous cell; clear footholds keep their
    offsets (the descent used to drag them across the treads to the bounds)."""
    scenario = ideal(load_scenario(CONFIGS / "stairs.yaml"))  # the edges alone: exact depth
    need = scenario.controller.descent_clearance_m
    assert need > 0
    backend = make_sim(scenario, 3)
    ticks: list[tuple] = []

    def wrap(name, fn):
        if name != "foothold":
            return fn

        def recorded(t_s):
            vision = runtime.planner
            # the controller's swing ids before the tick: a leg whose swing began since then
            # has its offsets reset to 0 (Section IV-C), not stepped
            before, swing = vision._dx.copy(), vision._swing_id.copy()
            before_y = vision._dy.copy()
            fn(t_s)
            if vision.prediction is None or runtime.mapper.perception is None:
                return
            xy = vision.prediction.foothold_xy_m
            clear = runtime.mapper.perception.field.clearance(xy[:, 0], xy[:, 1])
            same = (runtime.gait.swing_id == swing) & np.all(np.isfinite(xy), axis=1)
            moved = np.hypot(vision._dx - before, vision._dy - before_y)
            ticks.append((same, clear, moved))

        return recorded

    runtime = Runtime(
        scenario, backend.drivers, backend.observer, "adaptive", 3, progress=False, wrap_task=wrap
    )
    runtime.start()
    runtime.scheduler.run_stepped(
        int(30 * scenario.rates.base_rate_hz), advance=backend.world.step_to
    )
    runtime.shutdown()
    same, clear, moved = (np.array(a) for a in zip(*ticks, strict=True))
    clear_legs, near_legs = same & (clear >= need), same & (clear < need)
    assert clear_legs.sum() > 100 and near_legs.sum() > 20
    assert np.all(moved[clear_legs] == 0.0)
    assert np.any(moved[near_legs] > 0.0)
    # the field's dangerous cells are the edges: within two cells of a riser's x
    field, snap = runtime.mapper.perception.field, runtime.mapper.perception.snapshot
    x, _ = snap.cell_centres()
    edges = np.array(
        sorted({round(b.center_xy[0] - b.size_xyz[0] / 2, 6) for b in backend.terrain.boxes})
    )
    to_edge = np.abs(x[..., None] - edges).min(axis=-1)
    danger = (field.danger > 0) & snap.known()
    assert danger.sum() > 50
    assert np.mean(to_edge[danger] <= 2 * scenario.map.resolution_m) > 0.9
