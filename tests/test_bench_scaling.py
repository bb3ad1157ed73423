"""`daisy-bench scaling`: the series it times, their fitted exponents and the 848 x 480 frame
(no timing is asserted: figures are machine-bound)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from daisy_runtime.apps import bench_scaling
from daisy_runtime.apps.bench import main
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.core.robot_model import RobotModel
from daisy_runtime.messages import CameraIntrinsics, DepthFrame
from daisy_runtime.perception.elevation_map import MapSnapshot
from daisy_runtime.perception.mapping import ElevationMapper
from daisy_runtime.planning.potential_field import build_field


def test_the_exponent_is_fitted_over_the_upper_half():
    n = np.array([10, 20, 40, 80, 160, 320], float)
    assert bench_scaling.fitted_exponent(n, 3e-3 * n) == pytest.approx(1.0)
    assert bench_scaling.fitted_exponent(n, n**2) == pytest.approx(2.0)
    # a constant call overhead at the small end does not count
    assert bench_scaling.fitted_exponent(n, 50 + np.where(n > 50, n, 0)) < 1.2


def test_a_resampled_frame_keeps_each_pixel_s_ray():
    """Nearest-pixel resampling with scaled intrinsics: a pixel of the new frame looks along
    the ray of the old pixel it took its depth from (within that pixel)."""
    k = CameraIntrinsics(width=411, height=240, fx=216.0, fy=216.0, cx=205.0, cy=119.5)
    depth = np.random.default_rng(0).uniform(0.5, 3.0, (240, 411)).astype(np.float32)
    frame = DepthFrame(depth, k, np.eye(4), 1.0)
    big = bench_scaling.resampled(frame, 848, 480)
    assert big.depth_m.shape == (480, 848) and big.intrinsics.width == 848
    q = big.intrinsics
    for u, v in ((0, 0), (423, 239), (847, 479), (100, 400)):
        ray = ((u - q.cx) / q.fx, (v - q.cy) / q.fy)
        ((v0, u0),) = np.argwhere(depth == big.depth_m[v, u])  # the source pixel (unique)
        assert abs(ray[0] - (u0 - k.cx) / k.fx) <= 0.5 / k.fx + 1e-9
        assert abs(ray[1] - (v0 - k.cy) / k.fy) <= 0.5 / k.fy + 1e-9


def test_the_dangerous_cells_near_the_feet_are_all_the_map_has_and_lie_in_the_square():
    """The foothold series' maps: counted from the field the obstacles' map task builds, as many
    dangerous cells as asked, every one within the square around the feet, the rest ground."""
    scenario = load_scenario(bench_scaling.OBSTACLES)
    spec = ElevationMapper(scenario, RobotModel.of(scenario.robot), adaptive=True).field_spec
    h = np.full((60, 60), 0.01)
    h[:, :20] = np.nan  # unseen behind the robot
    snap = MapSnapshot(np.array([-1.475, -1.525]), 0.05, h, np.zeros_like(h), 9.6)
    centre = np.array([0.2, 0.04])
    half = bench_scaling.NEAR_SIDE_M / 2 + 0.025  # half a side, and half a cell of rounding
    for dangerous in bench_scaling.NEAR_FEET:
        near = bench_scaling.near_feet_map(snap, centre, dangerous)
        field = build_field(near.height_m, near.origin_xy_m, near.resolution_m, spec)
        iy, ix = np.nonzero(field.danger)
        assert len(ix) == dangerous
        x, y = near.origin_xy_m[0] + (ix + 0.5) * 0.05, near.origin_xy_m[1] + (iy + 0.5) * 0.05
        assert np.abs(np.column_stack([x, y]) - centre).max() <= half
        safe = field.danger == 0
        assert np.all(near.height_m[safe] == 0.01) and np.isfinite(near.height_m).all()


def test_scaling_writes_every_series_its_exponent_and_the_plot(tmp_path, capsys):
    out, png = tmp_path / "scaling.json", tmp_path / "scaling.png"
    assert main(["scaling", "--quick", "--json", str(out), "--plot", str(png)]) == 0
    figures = json.loads(out.read_text())
    for key, (x, _) in bench_scaling.SERIES_X.items():
        series = figures[key]
        xs = [r[x] for r in series["rows"]]
        assert xs == sorted(xs) and len(xs) >= 5, key
        assert math.isfinite(series["exponent"]) and series["verdict"] in ("met", "not met")
    points = [r["points"] for r in figures["map_update_vs_points"]["rows"]]
    assert points[0] < 15_000 and points[-1] > 300_000  # 10k to 400k, within the resampling
    foothold = figures["foothold_step_vs_dangerous_near_feet"]["rows"]
    assert [r["dangerous"] for r in foothold] == list(bench_scaling.NEAR_FEET)
    assert all(0 < r["p50"] <= r["p99"] and r["n"] == 5 for r in foothold)
    # the square full of them: every swing foothold (three or more) is near one, and descends
    assert foothold[-1]["descent_legs"] >= 3
    frame = figures["map_update_848x480_ms"]
    assert frame["image"] == "848x480" and frame["p50"] > 0
    assert png.read_bytes()[:4] == b"\x89PNG"
    assert "848x480" in capsys.readouterr().out
