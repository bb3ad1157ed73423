"""Plot the map, potential field and footholds of a simulated run, like the paper's Fig. 2 / 7.

    python tools/plot_footholds.py --config configs/obstacles.yaml --seed 1 --time 20 \
        --out footholds.png [--controller adaptive]

Runs the runtime as `daisy-run --sim` wires it, on the stepped clock, for --time simulated seconds
(stand-up included; still walking at the end), keeping per leg and swing the first prediction
(predicted foothold) and the latest (corrected); the legs drawn are those of the last foothold
tick (at most one foothold period before the end). Panels: (a) the elevation map, (b) the potential
field P and -grad P, (c) true danger, the swing legs' predicted (red) and corrected (green)
footholds and paths, touchdowns so far. Map and footholds are in the odometry frame, truth in the
world frame (equal at the start). Open loop predicts nothing. Needs the `plot` extra.
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from daisy_runtime.config import ConfigError, load_scenario  # noqa: E402
from daisy_runtime.runtime.runtime import CONTROLLERS, Runtime, StartupError  # noqa: E402
from daisy_runtime.runtime.summary import yaw_of  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
FAR_M = 1.5  # a predicted foothold this far from the body is beyond any leg's reach


def simulate(scenario, seed: int, controller: str, time_s: float) -> dict:
    """Run for time_s simulated seconds; the state at the end and every swing's footholds."""
    from daisy_runtime.sim.launch import make_sim

    backend = make_sim(scenario, seed)
    runtime = Runtime(scenario, backend.drivers, backend.observer, controller, seed, progress=False)
    rates, step = scenario.rates, backend.world.step_to
    chunk = max(int(round(rates.base_rate_hz / rates.foothold_rate_hz)), 1)
    n_ticks = int(round(time_s * rates.base_rate_hz))
    swings: dict[tuple[int, int], list] = {}  # (leg, swing id) -> [first, latest] predictions
    seen, far, current = None, 0, []  # current: the swings of the latest prediction
    runtime.start()
    try:
        ran = runtime.scheduler.run_stepped(1, advance=step)  # now chunks end on foothold ticks
        while ran < n_ticks:
            ran += runtime.scheduler.run_stepped(min(chunk, n_ticks - ran), advance=step)
            pred = runtime.planner.prediction
            if pred is None or pred is seen:
                continue
            seen = pred
            body_xy = backend.world.body_pose()[0][:2]
            far += int(np.sum(np.linalg.norm(pred.foothold_xy_m - body_xy, axis=1) > FAR_M))
            current = []
            for leg in np.flatnonzero(np.all(np.isfinite(pred.foothold_xy_m), axis=1)):
                rec = (pred.foothold_xy_m[leg].copy(), pred.path_m[leg].copy(), pred.on_map[leg])
                current.append((int(leg), int(runtime.gait.swing_id[leg])))
                swings.setdefault(current[-1], [rec, rec])[1] = rec
        return {
            "perception": runtime.mapper.perception,
            "terrain": backend.terrain,
            "pose": backend.world.body_pose(),
            "feet": backend.world.foot_positions(),
            "touchdowns": list(backend.world.touchdowns),
            "swings": swings,
            "current": current,
            "stats": runtime.planner.stats,
            "t_s": runtime.scheduler.now_s,
            "fell": runtime.summary.fell,
            "far": far,
        }
    finally:
        runtime.shutdown()


def draw(plt, res: dict, body_size_m, out: Path, title: str) -> None:
    from matplotlib.colors import PowerNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon

    snap, field = res["perception"].snapshot, res["perception"].field
    n, (x0, y0) = snap.height_m.shape[0], snap.origin_xy_m
    ext = (x0, x0 + n * snap.resolution_m, y0, y0 + n * snap.resolution_m)
    gx, gy = snap.cell_centres()
    truth = res["terrain"].dangerous(gx, gy).astype(float)
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.5), dpi=110, constrained_layout=True)
    cmap = plt.get_cmap("viridis").with_extremes(bad="0.6")
    im = axes[0].imshow(snap.height_m, origin="lower", extent=ext, cmap=cmap)
    fig.colorbar(im, ax=axes[0], shrink=0.8, label="height z (m)")
    axes[0].contour(gx, gy, truth, [0.5], colors="w", linewidths=0.6, linestyles="dashed")
    dashed = Line2D([], [], color="w", ls="--", label="true danger")
    handles = [Patch(color="0.6", label="unknown"), dashed]
    axes[0].legend(handles=handles, loc="upper left", fontsize=7, facecolor="0.8")
    norm = PowerNorm(0.5, 0.0, float(field.p.max()) or 1.0)
    im = axes[1].imshow(field.p, origin="lower", extent=ext, cmap="magma", norm=norm)
    fig.colorbar(im, ax=axes[1], shrink=0.8, label="P (1/m^2), sqrt scale")
    u, v, s = -field.dp_dx, -field.dp_dy, max(n // 20, 1)
    mag = np.hypot(u, v)
    mag = np.where(mag > 1e-9 * (mag.max() or 1.0), mag, np.inf)  # unit arrows, none where flat
    k = (slice(None, None, s),) * 2
    axes[1].quiver(gx[k], gy[k], (u / mag)[k], (v / mag)[k], color="cyan", scale=40, width=0.003)
    if np.any(field.danger > 0):
        axes[1].contour(gx, gy, (field.danger > 0) * 1.0, [0.5], colors="lime", linewidths=0.8)
    im = axes[2].imshow(truth, origin="lower", extent=ext, cmap="Greys", vmin=0, vmax=2.5)
    bar = fig.colorbar(im, ax=axes[2], shrink=0.8, ticks=[0, 1], label="terrain.dangerous(x, y)")
    bar.ax.set_yticklabels(["safe", "dangerous"])
    for first, last in res["swings"].values():  # every swing: predicted -> corrected, faint
        axes[2].plot(*np.c_[first[0], last[0]], "-", color="0.5", lw=0.6)
    for td in res["touchdowns"]:
        axes[2].plot(
            *td.position_m[:2], "x", color="m" if td.dangerous else "k", ms=5, mew=1.2, zorder=4
        )
    for leg, sid in res["current"]:
        (fp, pp, _), (fc, pc, _) = res["swings"][(leg, sid)]
        for ax in axes[1:]:
            ax.plot(pp[:, 0], pp[:, 1], "r-", pc[:, 0], pc[:, 1], "g-", lw=1.2)
            ax.plot(*fp, "o", color="red", ms=6, mec="w", mew=0.6)
            ax.plot(*fc, "o", color="limegreen", ms=6, mec="k", mew=0.6)
        axes[2].annotate(f"leg {leg + 1}", fc, xytext=(4, 4), textcoords="offset points")
    pos, quat = res["pose"]
    c, s = np.cos(yaw_of(quat)), np.sin(yaw_of(quat))
    hx, hy = body_size_m[0] / 2, body_size_m[1] / 2
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ [[c, s], [-s, c]]
    for ax in axes:
        ax.add_patch(Polygon(corners + pos[:2], fill=False, ec="orange", lw=1.5))
        ax.arrow(pos[0], pos[1], 0.15 * c, 0.15 * s, color="orange", width=0.008)
        ax.plot(*res["feet"][:, :2].T, "o", ms=7, mfc="none", mec="orange", mew=1.5)
        ax.set(xlim=ext[:2], ylim=ext[2:], xlabel="x (m, world)", ylabel="y (m, world)")
        ax.set_aspect("equal")
    handles = [
        Patch(color="0.6", label="dangerous (ground truth)"),
        Line2D([], [], color="r", marker="o", label="predicted foothold / path"),
        Line2D([], [], color="g", marker="o", mfc="limegreen", label="corrected foothold / path"),
        Line2D([], [], color="0.5", label="every swing: predicted to corrected"),
        Line2D([], [], ls="", marker="x", color="k", label="touchdown, safe"),
        Line2D([], [], ls="", marker="x", color="m", label="touchdown, dangerous"),
        Patch(fill=False, ec="orange", label="body and feet now (true)"),
    ]
    axes[2].legend(handles=handles, loc="lower left", fontsize=7, framealpha=0.8)
    axes[0].set_title("(a) elevation map")
    axes[1].set_title("(b) potential field P, -grad P, danger outlined")
    axes[2].set_title("(c) true danger, footholds, touchdowns")
    tds = res["touchdowns"]
    failed = sum(td.dangerous for td in tds)
    fig.suptitle(f"{title}, t = {res['t_s']:.1f} s: {len(tds)} touchdowns, {failed} failed")
    fig.savefig(out)
    plt.close(fig)


def report(res: dict) -> list[str]:
    snap, field, terrain = res["perception"].snapshot, res["perception"].field, res["terrain"]
    cur, tds = res["current"], res["touchdowns"]
    lines = [f"{res['t_s']:.1f} s simulated, fell={res['fell']}"]
    lines.append(f"drew {len(cur)} footholds (legs in swing: {[leg + 1 for leg, _ in cur]})")
    for leg, sid in cur:
        first, last = res["swings"][(leg, sid)]
        (p0, p1), d = field.sample(*np.c_[first[0], last[0]])[0], np.linalg.norm(last[0] - first[0])
        lines.append(
            f"  leg {leg + 1}: predicted ({first[0][0]:.3f}, {first[0][1]:.3f}) P={p0:.1f} -> "
            f"corrected ({last[0][0]:.3f}, {last[0][1]:.3f}) P={p1:.1f}, moved {d:.3f} m, "
            f"on map {bool(last[2])}, truly dangerous {bool(terrain.dangerous(*last[0]))}"
        )
    unknown = sum(bool(np.isnan(snap.height_at(*td.position_m[:2]))) for td in tds)
    st = res["stats"]
    return lines + [
        f"swings recorded {len(res['swings'])}; predicted footholds > {FAR_M} m from the body "
        f"(beyond reach) on {res['far']} foothold ticks",
        f"touchdowns {len(tds)}, failed (dangerous ground) {sum(td.dangerous for td in tds)}, "
        f"on cells unknown in the final map {unknown}",
        f"controller: predictions {st.predictions}, corrections {st.corrections}, clipped steps "
        f"{st.clipped_steps}, clamped offsets {st.clamped_offsets}, body shifts "
        f"{st.body_shifts}, unsupported {st.unsupported}",
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=REPO / "configs" / "obstacles.yaml")
    parser.add_argument("--seed", type=int, default=1, help="terrain and noise seed (default 1)")
    parser.add_argument("--time", type=float, default=20.0, help="simulated seconds (default 20)")
    parser.add_argument("--out", type=Path, required=True, help="PNG file to write")
    parser.add_argument("--controller", choices=CONTROLLERS, default="adaptive")
    args = parser.parse_args(argv)
    if not args.time > 0:
        parser.error(f"--time must be positive, got {args.time}")
    logging.basicConfig(level=logging.ERROR)
    try:
        scenario = load_scenario(args.config)
    except ConfigError as exc:
        print("plot_footholds: configuration rejected:", *exc.problems, sep="\n  ", file=sys.stderr)
        return 2
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_footholds: needs matplotlib: pip install -e '.[plot]'", file=sys.stderr)
        return 2
    try:
        res = simulate(scenario, args.seed, args.controller, args.time)
    except StartupError as exc:
        print(f"plot_footholds: start-up failed: {exc}", file=sys.stderr)
        return 1
    if res["perception"] is None:
        print("plot_footholds: no elevation map was published yet: run longer", file=sys.stderr)
        return 1
    title = f"{scenario.scenario.name}, seed {args.seed}, {args.controller} controller"
    draw(plt, res, scenario.robot.masses.body_size_m, args.out, title)
    print(*report(res), f"wrote {args.out}", sep="\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
