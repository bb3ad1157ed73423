"""The robot-centric elevation map (daisy_runtime.perception.elevation_map): fusion, gate, moves, queries."""

from __future__ import annotations

import numpy as np
import pytest

from daisy_runtime.perception.elevation_map import ElevationMap, MapSnapshot, MapSpec

SPEC = MapSpec()
RES = SPEC.resolution_m
N = SPEC.cells
CAMERA = np.array([0.0, 0.0, 0.5])  # world position of the depth camera, m


def sigma(spec: MapSpec, points: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """The map's own noise model, sigma = k * range^2 + min."""
    return spec.noise_at_1m_m * np.sum((points - origin) ** 2, axis=1) + spec.min_sigma_m


def jittered(centres_x, centres_y, rng, half_width=0.45):
    """One point per given cell centre, uniform within the cell (away from its edges)."""
    jx = rng.uniform(-half_width, half_width, centres_x.shape) * RES
    jy = rng.uniform(-half_width, half_width, centres_y.shape) * RES
    return centres_x + jx, centres_y + jy


def plane(x, y):
    return 0.02 + 0.05 * x - 0.03 * y


# The paper's boxes: 16 cm x 9.5 cm x 8 cm, here placed off the cell lattice.
BOX_X, BOX_Y = (0.51, 0.67), (-0.043, 0.052)
BOX_TOP = plane(0.59, 0.0045) + 0.08


def box_scene_frame(region_x, region_y, rng, clip=1.5):
    """A frame of the plane-and-box scene: points (k, 3), noise clipped at 2 sigma.

    Every region cell gets one ground point (the plane, anywhere in the cell). Cells that
    overlap the box footprint also get one top-surface point (inside the overlap) and one
    side-face point (lower: up to 2 cm above the ground). Noise is along z, clipped at
    ``clip`` sigma: at 1.5 the (separately tested) 3-sigma gate cannot fire, so every update is
    a Kalman update. Unclipped, the gate fires at its nominal two-sided rate (~0.3 %).
    """
    gx, gy = jittered(region_x, region_y, rng)
    pts = [np.column_stack([gx, gy, plane(gx, gy)])]
    lo_x = np.maximum(region_x - RES / 2, BOX_X[0])
    hi_x = np.minimum(region_x + RES / 2, BOX_X[1])
    lo_y = np.maximum(region_y - RES / 2, BOX_Y[0])
    hi_y = np.minimum(region_y + RES / 2, BOX_Y[1])
    over = (hi_x > lo_x) & (hi_y > lo_y)
    for extra_z in (lambda x, y: np.full_like(x, BOX_TOP), None):
        tx = rng.uniform(lo_x[over], hi_x[over])
        ty = rng.uniform(lo_y[over], hi_y[over])
        tz = extra_z(tx, ty) if extra_z else plane(tx, ty) + rng.uniform(0, 0.02, tx.shape)
        pts.append(np.column_stack([tx, ty, tz]))
    pts = np.vstack(pts)
    noise = np.clip(rng.standard_normal(len(pts)), -clip, clip) * sigma(SPEC, pts, CAMERA)
    pts[:, 2] += noise
    return pts, over


def test_fusion_converges_to_the_box_scene_with_shrinking_variance():
    rng = np.random.default_rng(1)
    emap = ElevationMap(SPEC)
    xc, yc = emap.snapshot().cell_centres()
    region = (xc > 0.2) & (xc < 1.0) & (yc > -0.4) & (yc < 0.4)
    previous_var = None
    for frame in range(10):
        pts, over = box_scene_frame(xc[region], yc[region], rng)
        stats = emap.fuse(pts, CAMERA, stamp_s=0.5 * frame)
        assert (stats.points, stats.outside, stats.invalid) == (len(pts), 0, 0)
        assert (stats.fused_cells, stats.rejected, stats.reset) == (region.sum(), 0, 0)
        snap = emap.snapshot()
        assert snap.stamp_s == 0.5 * frame
        assert np.array_equal(snap.known(), region)  # nothing outside the region is made up
        if previous_var is not None:
            assert np.all(snap.variance_m2[region] < previous_var)
        previous_var = snap.variance_m2[region]

    expected = np.where(over, BOX_TOP, plane(xc[region], yc[region]))
    error = np.abs(snap.height_m[region] - expected)
    assert error.mean() < 0.01
    assert error[~over].mean() < 0.01 and error[over].mean() < 0.01
    # Every cell touching the box, however little, takes its top, not the ground or the sides.
    edge = over & (
        (np.abs(xc[region] - BOX_X[0]) < RES / 2)
        | (np.abs(xc[region] - BOX_X[1]) < RES / 2)
        | (np.abs(yc[region] - BOX_Y[0]) < RES / 2)
        | (np.abs(yc[region] - BOX_Y[1]) < RES / 2)
    )
    assert edge.sum() >= 10
    assert np.all(np.abs(snap.height_m[region][over] - BOX_TOP) < 0.025)
    assert np.all(snap.variance_m2[region] < sigma(SPEC, np.array([[1.0, 0.4, 0.0]]), CAMERA) ** 2)


def test_with_unclipped_gaussian_noise_the_gate_fires_rarely_and_the_map_stays_right():
    rng = np.random.default_rng(7)
    emap = ElevationMap(SPEC)
    xc, yc = emap.snapshot().cell_centres()
    region = (xc > 0.2) & (xc < 1.0) & (yc > -0.4) & (yc < 0.4)
    gated = updates = 0
    for frame in range(10):
        pts, over = box_scene_frame(xc[region], yc[region], rng, clip=np.inf)
        stats = emap.fuse(pts, CAMERA, float(frame))
        gated += stats.rejected + stats.reset
        updates += stats.fused_cells + stats.rejected
    assert gated / updates < 0.01
    expected = np.where(over, BOX_TOP, plane(xc[region], yc[region]))
    assert np.abs(emap.snapshot().height_m[region] - expected).mean() < 0.01


def random_cloud(rng, centre, half_size, count):
    xy = centre + rng.uniform(-half_size, half_size, (count, 2))
    z = 0.1 * np.sin(3 * xy[:, 0]) + 0.05 * xy[:, 1] + rng.normal(0, 0.01, count)
    return np.column_stack([xy, z])


def test_a_shifted_map_equals_one_rebuilt_from_the_same_data():
    rng = np.random.default_rng(2)
    start = np.array([0.3, -0.2])
    body = start + np.array([3.5, -2.2]) * RES
    cloud1 = random_cloud(rng, start, 2.2, 20000)  # more than covers both windows
    cloud2 = random_cloud(rng, body, 1.0, 8000)

    moved = ElevationMap(SPEC, start)
    moved.fuse(cloud1, CAMERA, 0.0)
    before = moved.snapshot()
    moved.move_to(start + np.array([0.49, -0.49]) * RES)  # less than half a cell: no shift
    assert np.array_equal(moved.centre_xy_m, start)
    assert np.array_equal(moved.snapshot().height_m, before.height_m, equal_nan=True)
    moved.move_to(body)
    shift = np.round((moved.centre_xy_m - start) / RES).astype(int)
    assert np.all(np.abs(body - moved.centre_xy_m) <= RES / 2 + 1e-12)  # body in the centre cell
    assert np.allclose(moved.centre_xy_m, start + shift * RES, atol=1e-12)
    assert abs(shift[0]) in (3, 4) and shift[1] == -2
    moved.fuse(cloud2, CAMERA, 0.5)

    rebuilt = ElevationMap(SPEC, moved.centre_xy_m)
    rebuilt.fuse(cloud1, CAMERA, 0.0)
    rebuilt.fuse(cloud2, CAMERA, 0.5)
    only2 = ElevationMap(SPEC, moved.centre_xy_m)
    only2.fuse(cloud2, CAMERA, 0.5)

    a, r, b = moved.snapshot(), rebuilt.snapshot(), only2.snapshot()
    assert np.allclose(a.origin_xy_m, r.origin_xy_m, atol=1e-12, rtol=0)
    iy, ix = np.mgrid[0:N, 0:N]
    fresh = (ix + shift[0] < 0) | (ix + shift[0] >= N) | (iy + shift[1] < 0) | (iy + shift[1] >= N)
    assert fresh.sum() == N * N - (N - abs(shift[0])) * (N - abs(shift[1]))
    # Cells the map kept: exactly what a map built at the final centre holds.
    assert np.array_equal(a.height_m[~fresh], r.height_m[~fresh], equal_nan=True)
    assert np.array_equal(a.variance_m2[~fresh], r.variance_m2[~fresh])
    # Cells that entered with the shift know only the data fused after it.
    assert np.array_equal(a.height_m[fresh], b.height_m[fresh], equal_nan=True)
    assert np.array_equal(a.variance_m2[fresh], b.variance_m2[fresh])
    assert (fresh & r.known() & ~a.known()).sum() > 50  # unknown there, not made up
    assert np.all(np.isinf(a.variance_m2[~a.known()]))


def test_moves_far_away_or_back_lose_the_data_that_left():
    emap = ElevationMap(SPEC)
    emap.set_known_ground((0.0, 0.0), 3.0, 0.0, 1e-4)  # every cell known
    emap.move_to((10 * RES, 0.0))
    emap.move_to((0.0, 0.0))
    known = emap.snapshot().known()
    assert not known[:, :10].any() and known[:, 10:].all()  # the strip that left
    emap.move_to((5.0, -7.0))  # farther than the map is wide
    snap = emap.snapshot()
    assert not snap.known().any() and np.all(snap.variance_m2 == np.inf)


def test_move_to_grows_the_variance_of_known_cells_only():
    emap = ElevationMap(SPEC)
    fresh = emap.snapshot()
    assert np.all(np.isnan(fresh.height_m)) and np.all(fresh.variance_m2 == np.inf)
    emap.set_known_ground((0.2, 0.1), 0.5, 0.01, 2e-4)
    emap.fuse(random_cloud(np.random.default_rng(3), np.zeros(2), 1.0, 3000), CAMERA, 0.0)
    before = emap.snapshot()
    known = before.known()
    emap.move_to((0.01, -0.01), added_variance_m2=1e-4)  # inside the centre cell: no shift
    after = emap.snapshot()
    assert np.array_equal(after.height_m, before.height_m, equal_nan=True)
    assert np.array_equal(after.variance_m2[known], before.variance_m2[known] + 1e-4)
    assert np.all(np.isnan(after.height_m[~known])) and np.all(after.variance_m2[~known] == np.inf)
    assert np.all(after.variance_m2 > 0)

    emap.move_to((2 * RES, -RES), added_variance_m2=3e-4)  # a shift of (2, -1) cells
    moved = emap.snapshot()
    expected = before.variance_m2[0 : N - 1, 2:N] + 4e-4
    assert np.allclose(moved.variance_m2[1:N, 0 : N - 2], expected, rtol=1e-12, atol=0)
    assert np.all(moved.variance_m2[~moved.known()] == np.inf)

    emap.move_to((2 * RES, -RES), added_variance_m2=50.0)  # capped, still known
    capped = emap.snapshot()
    assert np.array_equal(capped.known(), moved.known())
    assert np.all(capped.variance_m2[capped.known()] == SPEC.max_variance_m2)
    for bad in (-1e-6, np.nan, np.inf):
        with pytest.raises(ValueError):
            emap.move_to((0.0, 0.0), added_variance_m2=bad)


def flat_ground_map(rng, frames=10):
    emap = ElevationMap(SPEC)
    xc, yc = emap.snapshot().cell_centres()
    region = (np.abs(xc - 0.6) < 0.4) & (np.abs(yc) < 0.4)
    for frame in range(frames):
        x, y = jittered(xc[region], yc[region], rng)
        pts = np.column_stack([x, y, rng.normal(0.0, 0.005, x.shape)])
        emap.fuse(pts, CAMERA, float(frame))
    return emap, xc, yc


def test_outlier_gate_rejects_wild_low_points_and_resets_on_new_objects():
    emap, xc, yc = flat_ground_map(np.random.default_rng(4))
    before = emap.snapshot()
    cell = (30, 42)  # (iy, ix): x = 0.6 m, y = 0 m
    wild = np.array([[xc[cell], yc[cell], -0.3]])
    stats = emap.fuse(wild, CAMERA, 10.0)
    assert (stats.points, stats.fused_cells, stats.rejected, stats.reset) == (1, 0, 1, 0)
    after = emap.snapshot()
    assert np.array_equal(after.height_m, before.height_m, equal_nan=True)
    assert np.array_equal(after.variance_m2, before.variance_m2)

    # In one frame, the highest point of a cell is its measurement: the wild one loses.
    pair = np.array([[xc[cell], yc[cell], -0.3], [xc[cell] + 0.01, yc[cell], 0.002]])
    stats = emap.fuse(pair, CAMERA, 10.5)
    assert (stats.fused_cells, stats.rejected, stats.reset) == (1, 0, 0)

    # A box appears on four cells: higher than the gate allows, so the cells are reset.
    block = (slice(28, 30), slice(36, 38))
    box = np.column_stack([xc[block].ravel(), yc[block].ravel(), np.full(4, 0.12)])
    stats = emap.fuse(box, CAMERA, 11.0)
    assert (stats.fused_cells, stats.rejected, stats.reset) == (4, 0, 4)
    snap = emap.snapshot()
    assert np.all(snap.height_m[block] == 0.12)
    assert np.allclose(snap.variance_m2[block].ravel(), sigma(SPEC, box, CAMERA) ** 2)

    # A low point within the gate is fused, not rejected.
    near = np.array([[xc[cell], yc[cell], -np.sqrt(snap.variance_m2[cell])]])
    stats = emap.fuse(near, CAMERA, 12.0)
    assert (stats.fused_cells, stats.rejected, stats.reset) == (1, 0, 0)
    assert emap.snapshot().height_m[cell] < snap.height_m[cell]


def exact_plane_map(hole=(30, 34)):
    emap = ElevationMap(SPEC, (0.1, -0.05))
    xc, yc = emap.snapshot().cell_centres()
    keep = np.ones((N, N), bool)
    keep[hole] = False
    pts = np.column_stack([xc[keep], yc[keep], plane(xc[keep], yc[keep])])
    emap.fuse(pts, CAMERA, 0.0)
    return emap.snapshot(), xc, yc


def test_height_at_is_bilinear_and_unknown_next_to_unknown_cells():
    snap, xc, yc = exact_plane_map()
    rng = np.random.default_rng(5)
    lo = snap.origin_xy_m + RES / 2  # the span of cell centres
    hi = snap.origin_xy_m + (N - 0.5) * RES
    x = rng.uniform(lo[0], hi[0], 4000)
    y = rng.uniform(lo[1], hi[1], 4000)
    h = snap.height_at(x, y)
    near_hole = (np.abs(x - xc[30, 34]) < RES) & (np.abs(y - yc[30, 34]) < RES)
    assert np.all(np.isnan(h[near_hole])) and near_hole.sum() > 0
    assert np.allclose(h[~near_hole], plane(x[~near_hole], y[~near_hole]), atol=1e-9, rtol=0)
    assert np.isclose(snap.height_at(xc[10, 10], yc[10, 10]), snap.height_m[10, 10], atol=1e-15)
    assert np.isclose(snap.height_at(hi[0], hi[1]), plane(hi[0], hi[1]), atol=1e-9)
    assert np.isclose(snap.height_at(lo[0], lo[1]), plane(lo[0], lo[1]), atol=1e-9)
    # Outside the cell centres' span (the outer half cell too), or not a number: unknown.
    outside = snap.height_at(
        [lo[0] - 1e-6, hi[0] + 1e-6, 0.0, 50.0, np.nan], [0.0, 0.0, hi[1] + 0.01, 0.0, 0.0]
    )
    assert np.all(np.isnan(outside))
    grid = snap.height_at(np.linspace(-0.5, 0.5, 5)[:, None], np.linspace(-0.3, 0.3, 4)[None, :])
    assert grid.shape == (5, 4)


def test_set_known_ground_marks_a_disc():
    emap = ElevationMap(SPEC)
    emap.set_known_ground((0.1, -0.05), 0.3, 0.02, 1e-4)
    snap = emap.snapshot()
    xc, yc = snap.cell_centres()
    disc = (xc - 0.1) ** 2 + (yc + 0.05) ** 2 <= 0.3**2
    assert np.array_equal(snap.known(), disc)
    assert abs(disc.sum() - np.pi * 0.3**2 / RES**2) < 0.1 * disc.sum()
    assert np.all(snap.height_m[disc] == 0.02) and np.all(snap.variance_m2[disc] == 1e-4)
    assert np.all(np.isnan(snap.height_m[~disc])) and np.all(snap.variance_m2[~disc] == np.inf)
    emap.set_known_ground((0.1, -0.05), 0.1, 0.0, 5.0)  # overwrites, variance capped
    inner = emap.snapshot()
    small = (xc - 0.1) ** 2 + (yc + 0.05) ** 2 <= 0.1**2
    assert np.all(inner.height_m[small] == 0.0) and np.all(inner.height_m[disc & ~small] == 0.02)
    assert np.all(inner.variance_m2[small] == SPEC.max_variance_m2)
    for bad in ((0.3, 0.0, 0.0), (-0.1, 0.0, 1e-4), (0.3, np.nan, 1e-4), (0.3, 0.0, np.inf)):
        with pytest.raises(ValueError):
            emap.set_known_ground((0.0, 0.0), *bad)


def test_a_typical_frame_and_bad_points():
    rng = np.random.default_rng(6)
    emap = ElevationMap(SPEC)
    pts = random_cloud(rng, np.array([0.6, 0.0]), 0.7, 4600)
    pts[:100, 0] += 5.0  # outside the map
    pts[100:110, 2] = np.nan
    pts[110:115, 1] = np.inf
    stats = emap.fuse(pts, CAMERA, 1.0)
    assert (stats.points, stats.outside, stats.invalid) == (4600, 100, 15)
    assert stats.fused_cells == emap.snapshot().known().sum() > 500
    with pytest.raises(ValueError):
        emap.fuse(pts[:, :2], CAMERA, 1.0)
    with pytest.raises(ValueError):
        emap.fuse(pts, CAMERA[:2], 1.0)
    with pytest.raises(ValueError):
        emap.fuse(pts, np.array([0.0, np.nan, 0.5]), 1.0)
    empty = emap.fuse(np.empty((0, 3)), CAMERA, 2.0)
    assert (empty.points, empty.fused_cells, empty.outside, empty.invalid) == (0, 0, 0, 0)


def test_snapshots_are_read_only_copies():
    emap = ElevationMap(SPEC)
    snap = emap.snapshot()
    assert isinstance(snap, MapSnapshot) and snap.stamp_s == -np.inf  # never fused: stale
    emap.set_known_ground((0.0, 0.0), 0.5, 0.0, 1e-4)
    assert not snap.known().any()
    for array in (snap.height_m, snap.variance_m2, snap.origin_xy_m):
        with pytest.raises(ValueError):
            array[0] = 1.0
    assert emap.snapshot(stamp_s=3.0).stamp_s == 3.0
    assert np.allclose(snap.origin_xy_m, [-(N // 2 + 0.5) * RES] * 2)
    x, y = snap.cell_centres()
    assert x[0, 1] - x[0, 0] == pytest.approx(RES) and y[1, 0] - y[0, 0] == pytest.approx(RES)
    assert x[N // 2, N // 2] == pytest.approx(0.0) and y[N // 2, N // 2] == pytest.approx(0.0)


def test_map_spec_needs_a_whole_number_of_cells():
    assert MapSpec().cells == 60
    assert MapSpec(size_m=2.0, resolution_m=0.1).cells == 20
    with pytest.raises(ValueError):
        MapSpec(size_m=1.0, resolution_m=0.3)
    with pytest.raises(ValueError):
        MapSpec(resolution_m=0.0)
    with pytest.raises(ValueError):
        MapSpec(max_variance_m2=np.inf)
