"""`daisy-bench scaling`: how the map update and the field build grow with their input.

    daisy-bench scaling [--json PATH] [--plot PATH.png] [--quick]

- the map update (`Mapper.fuse_frame`: deprojection, self filter, transform, fusion) against
  the number of points, 10k to 400k: one depth frame ray cast onto the stairs at 480 rows, then
  resampled (nearest pixel, intrinsics scaled) to the sizes of the D435i's 848 x 480 stream that
  hold those points; and one 848 x 480 frame's update time;
- Eq. 7's field build (`build_field`) against the map's side (3 to 6 m at 5 cm) and its cell
  (5 to 2.5 cm on 3 m), both at 200 dangerous cells, and against the dangerous cells (50 to
  1600) on a 3 m map at 5 cm;
- the 10 Hz foothold step (`FootholdPlanner.update`, as the runtime's foothold task calls it:
  Eq. 8's prediction on the map, the field's clearance and gradient at each swing foothold,
  Eq. 9's step, the escape search, reach, support and Eq. 14's body shift) against the dangerous
  cells near the feet (25 to 1600, ms): one walking step of the obstacles course (its gait
  snapshot and pose held), its 3 m map flat at the mapped ground but for that many cells raised
  4-30 cm in the 2 m square centred on the swing feet's predicted footholds. A fresh planner
  each step (the first of a swing: the escape search runs for every stalled foothold); a fresh
  field every fifth step, as the 2 Hz map task hands the 10 Hz task one (the step that reads it
  first builds its clearance transform). The field's build is the map task's, timed above.

Each series gets its fitted exponent k (cost ~ n^k, least squares in log-log over the upper
half of its range: the lower half is call overhead) and a log-log plot (the `plot` extra).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from daisy_runtime.apps.bench import STAIRS
from daisy_runtime.apps.benchmarks import (
    _sim,
    _timed,
    _with_depth_rows,
    field_test_map,
    fused_ms,
    load_scenario,
    standing_frame,
)
from daisy_runtime.config import SHIPPED_CONFIGS
from daisy_runtime.core.sample_stats import stats
from daisy_runtime.messages import DepthFrame
from daisy_runtime.perception.elevation_map import MapSnapshot
from daisy_runtime.planning.planner import FootholdPlanner
from daisy_runtime.planning.potential_field import GROUND_PERCENTILE, FieldSpec, build_field
from daisy_runtime.ports import Inputs
from daisy_runtime.runtime.runtime import Runtime, blas_threads_limited

D435I_PX = (848, 480)  # the depth stream's width and height
POINTS = (10_000, 25_000, 50_000, 100_000, 200_000, 400_000)
FRAME_BUDGET_MS = 25.0
OBSTACLES = SHIPPED_CONFIGS / "obstacles.yaml"  # the height field, Eq. 9 near boxes, the escape
NEAR_FEET = (25, 50, 100, 200, 400, 800, 1600)  # dangerous cells near the feet
NEAR_SIDE_M = 2.0  # the square around the swing feet that holds them (1600 cells at 5 cm)
WALK_S = 10.0  # the run that gives the walking step: ~8 s of standing up, then walking


def fitted_exponent(n, cost) -> float:
    """k of cost ~ n^k over the upper half of the range (least squares in log-log)."""
    n, cost = np.asarray(n, float), np.asarray(cost, float)
    upper = n >= np.sqrt(n.min() * n.max())
    return float(np.polyfit(np.log(n[upper]), np.log(cost[upper]), 1)[0])


def resampled(frame: DepthFrame, width: int, height: int) -> DepthFrame:
    """The frame at width x height: nearest pixel, the intrinsics scaled with the image."""
    h0, w0 = frame.depth_m.shape
    rows = np.minimum((np.arange(height) + 0.5) * h0 / height, h0 - 1).astype(int)
    cols = np.minimum((np.arange(width) + 0.5) * w0 / width, w0 - 1).astype(int)
    k = frame.intrinsics
    sx, sy = width / w0, height / h0
    scaled = replace(
        k,
        width=width,
        height=height,
        fx=k.fx * sx,
        fy=k.fy * sy,
        cx=(k.cx + 0.5) * sx - 0.5,
        cy=(k.cy + 0.5) * sy - 0.5,
    )
    depth = np.ascontiguousarray(frame.depth_m[np.ix_(rows, cols)])
    return DepthFrame(depth, scaled, frame.body_from_camera, frame.stamp_s)


def map_series(reps: int, seed: int = 1) -> dict:
    """The map update against the points (`POINTS`), and one 848 x 480 frame's."""
    scenario = _with_depth_rows(load_scenario(STAIRS), D435I_PX[1])
    with standing_frame(scenario, seed) as (frame, odo, fuse):
        valid = np.count_nonzero(frame.depth_m > 0) / frame.depth_m.size
        rows = []
        for n in POINTS:
            scale = math.sqrt(n / valid / (D435I_PX[0] * D435I_PX[1]))
            w, h = (max(8, round(p * scale)) for p in D435I_PX)
            rows.append(fused_ms(resampled(frame, w, h), odo, fuse, reps))
        d435i = fused_ms(resampled(frame, *D435I_PX), odo, fuse, reps)
    n = [r["points"] for r in rows]
    return {
        "map_update_vs_points": {
            "rows": rows,
            "exponent": fitted_exponent(n, [r["p50"] for r in rows]),
        },
        "map_update_848x480_ms": {**d435i, "goal_ms": FRAME_BUDGET_MS},
    }


def _field_ms(n: int, dangerous: int, res: float, reps: int) -> dict:
    h = field_test_map(n=n, dangerous=dangerous)
    spec = FieldSpec(kind="height", threshold=0.03, eta_m2=0.02)
    for _ in range(2):
        build_field(h, (0.0, 0.0), res, spec, 0.0)
    samples: list[float] = []
    timed = _timed(samples, build_field)
    for _ in range(reps):
        timed(h, (0.0, 0.0), res, spec, 0.0)
    return {**stats(samples, 1e3), "cells": n * n, "dangerous": dangerous, "cell_m": res}


def field_series(reps: int) -> dict:
    """The field build against the map's side, its cell and the dangerous cells."""
    sides = [(s, _field_ms(round(s / 0.05), 200, 0.05, reps)) for s in (3.0, 3.75, 4.5, 5.25, 6.0)]
    cells = [
        (c, _field_ms(round(3.0 / c), 200, c, reps)) for c in (0.05, 0.0425, 0.035, 0.03, 0.025)
    ]
    danger = [_field_ms(60, d, 0.05, reps) for d in (50, 100, 200, 400, 800, 1600)]
    out = {}
    for key, rows in (("field_build_vs_map_side", sides), ("field_build_vs_cell", cells)):
        figures = [r for _, r in rows]
        out[key] = {
            "rows": [{**r, "parameter": p} for p, r in rows],
            "exponent": fitted_exponent([r["cells"] for r in figures], [r["p50"] for r in figures]),
        }
    out["field_build_vs_dangerous"] = {
        "rows": danger,
        "exponent": fitted_exponent([r["dangerous"] for r in danger], [r["p50"] for r in danger]),
    }
    return out


def walking_step(config: Path, seed: int = 1) -> tuple[Runtime, Inputs]:
    """A stepped adaptive run of `config` (WALK_S) and its last foothold step with three or more
    legs swinging, all in the first half of their swing (each still corrected, Eq. 9): the
    runtime (shut down) and that step's inputs."""
    scenario = load_scenario(config)
    backend = _sim().make_sim(scenario, seed)
    runtime = Runtime(scenario, backend.drivers, backend.observer, "adaptive", seed, progress=False)
    update, found = runtime.planner.update, []
    until = scenario.controller.correct_until_swing * np.pi

    def watch(t_s: float, period_s: float, inputs: Inputs):
        out = inputs.gait.output if inputs.gait is not None and inputs.gait.walking else None
        swing = None if out is None else ~out.stance
        if swing is not None and swing.sum() >= 3 and np.all(out.phase[swing] < until):
            found.append(inputs)
        return update(t_s, period_s, inputs)

    runtime.planner.update = watch
    runtime.run_stepped(WALK_S, backend.world.step_to)
    if not found:
        raise RuntimeError(f"{config.name}: no foothold step with three early swings")
    return runtime, found[-1]


def near_feet_map(snap: MapSnapshot, centre_xy_m, dangerous: int) -> MapSnapshot:
    """`snap`'s grid flat at its ground (the height field's: the GROUND_PERCENTILE of its known
    heights, m) but for `dangerous` random cells raised 4-30 cm (`field_test_map`) in the
    NEAR_SIDE_M square centred on centre_xy_m (world xy, m; moved inside the grid if need be)."""
    res, shape = snap.resolution_m, snap.height_m.shape
    side = round(NEAR_SIDE_M / res)
    ix, iy = (
        int(np.clip(round((c - o) / res - side / 2), 0, n - side))
        for c, o, n in zip(centre_xy_m, snap.origin_xy_m, shape[::-1], strict=True)
    )
    h = np.full(shape, np.nanpercentile(snap.height_m, GROUND_PERCENTILE))
    h[iy : iy + side, ix : ix + side] += field_test_map(side, dangerous)
    var = np.zeros(shape)
    for a in (h, var):
        a.setflags(write=False)  # as a map snapshot's
    return MapSnapshot(snap.origin_xy_m, res, h, var, snap.stamp_s)


def _on_map(runtime: Runtime, step: Inputs, snap: MapSnapshot) -> Inputs:
    """`step` on another map: that snapshot and the field the map task builds from it."""
    spec = runtime.mapper.field_spec
    field = build_field(snap.height_m, snap.origin_xy_m, snap.resolution_m, spec)
    return replace(step, perception=replace(step.perception, snapshot=snap, field=field))


def _foothold_ms(runtime: Runtime, step: Inputs, reps: int) -> dict:
    """`step` through a fresh planner `reps` times after a warm-up (ms), with the dangerous
    cells of its map and, of the last step, the footholds that descended and escaped."""
    rates = runtime.scenario.rates
    period = 1.0 / rates.foothold_rate_hz
    per_map = round(rates.foothold_rate_hz / rates.map_rate_hz)
    field = step.perception.field
    samples: list[float] = []
    timed = _timed(samples, FootholdPlanner.update)
    warm = 2 * per_map
    for k in range(warm + reps):
        if k % per_map == 0:  # the map task's next field: its first read builds the clearance
            inputs = replace(step, perception=replace(step.perception, field=replace(field)))
        planner = FootholdPlanner(runtime.scenario, runtime.model, adaptive=True)
        (timed if k >= warm else FootholdPlanner.update)(planner, step.t_s, period, inputs)
    return {
        **stats(samples, 1e3),
        "dangerous": int(np.count_nonzero(field.danger)),
        "descent_legs": planner.stats.descent_steps,  # swing footholds near a dangerous cell
        "escapes": planner.stats.escapes,
    }


def foothold_series(reps: int, seed: int = 1) -> dict:
    """The foothold step against the dangerous cells near the feet (`NEAR_FEET`), the square
    centred on the swing feet's footholds as predicted on the flat map."""
    runtime, step = walking_step(OBSTACLES, seed)
    snap = step.perception.snapshot
    planner = FootholdPlanner(runtime.scenario, runtime.model, adaptive=True)
    flat = _on_map(runtime, step, near_feet_map(snap, (0.0, 0.0), 0))  # no cells: no square
    planner.update(step.t_s, 1.0 / runtime.scenario.rates.foothold_rate_hz, flat)
    assert planner.prediction is not None  # a walking step on a usable pose
    centre = np.nanmean(planner.prediction.foothold_xy_m, axis=0)
    rows = [
        _foothold_ms(runtime, _on_map(runtime, step, near_feet_map(snap, centre, d)), reps)
        for d in NEAR_FEET
    ]
    return {
        "foothold_step_vs_dangerous_near_feet": {
            "rows": rows,
            "exponent": fitted_exponent([r["dangerous"] for r in rows], [r["p50"] for r in rows]),
            "centre_xy_m": centre.tolist(),
            "side_m": NEAR_SIDE_M,
        }
    }


SERIES_X = {
    "map_update_vs_points": ("points", "points of a frame"),
    "field_build_vs_map_side": ("cells", "map cells (3-6 m at 5 cm)"),
    "field_build_vs_cell": ("cells", "map cells (3 m at 5-2.5 cm)"),
    "field_build_vs_dangerous": ("dangerous", "dangerous cells (3 m at 5 cm)"),
    "foothold_step_vs_dangerous_near_feet": ("dangerous", "dangerous cells near the feet (2 m)"),
}
EXPONENT_MAX = 1.1


def plot(figures: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SERIES_X), figsize=(4 * len(SERIES_X), 3.6))
    for ax, (key, (x, label)) in zip(axes, SERIES_X.items(), strict=True):
        rows = figures[key]["rows"]
        ax.loglog([r[x] for r in rows], [r["p50"] for r in rows], "o-")
        ax.set_xlabel(label)
        ax.set_ylabel("ms (p50)")
        ax.set_title(f"{key}\nk = {figures[key]['exponent']:.2f}", fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(
        prog="daisy-bench scaling", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--json", type=Path, default=None, metavar="PATH")
    parser.add_argument("--plot", type=Path, default=None, metavar="PATH.png")
    parser.add_argument("--quick", action="store_true", help="fewer repetitions (tests)")
    args = parser.parse_args(argv)
    reps = 5 if args.quick else 30
    with blas_threads_limited():  # as the runtime runs them: one BLAS thread
        figures = {**map_series(reps), **field_series(reps), **foothold_series(reps)}
    for key in SERIES_X:
        k = figures[key]["exponent"]
        figures[key]["verdict"] = "met" if k <= EXPONENT_MAX else "not met"
        print(f"{key:36s} exponent {k:5.2f} (goal <= {EXPONENT_MAX}): {figures[key]['verdict']}")
    frame = figures["map_update_848x480_ms"]
    frame["verdict"] = "met" if frame["p50"] <= FRAME_BUDGET_MS else "not met"
    print(
        f"map update of one 848x480 frame ({frame['points']} points): p50 {frame['p50']:.1f} ms, "
        f"p99 {frame['p99']:.1f} ms (goal p50 <= {FRAME_BUDGET_MS:g}): {frame['verdict']}"
    )
    if args.json is not None:
        args.json.write_text(json.dumps(figures, indent=2) + "\n")
    if args.plot is not None:
        plot(figures, args.plot)
        print(f"wrote {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
