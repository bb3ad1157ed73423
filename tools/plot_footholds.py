"""Plot the elevation map, potential field and footholds of a simulated run (paper Fig. 2 / 7).

    python tools/plot_footholds.py --config configs/obstacles.yaml --seed 1 --time 20 \
        --out footholds.png [--controller adaptive]

Runs the runtime exactly as `daisy-run --sim` wires it, on the stepped clock for --time simulated
seconds (stand-up included), records each swing leg's first prediction of its swing (the
predicted foothold) and its latest one (the corrected foothold), then writes a PNG of three panels
in the world frame: (a) the robot's elevation map, (b) the potential field P with -grad P,
(c) the ground-truth danger with the swing legs' footholds and foot paths and the touchdowns so
far. Needs the `plot` extra (matplotlib). The open-loop controller predicts nothing (no dots).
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
from daisy_runtime.runtime import CONTROLLERS, Runtime  # noqa: E402
from daisy_runtime.summary import yaw_of  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def simulate(scenario, seed: int, controller: str, time_s: float) -> dict:
    """Run the runtime for time_s simulated seconds; the state at the end and the footholds."""
    from daisy_runtime.sim.launch import make_sim

    backend = make_sim(scenario, seed)
    runtime = Runtime(scenario, backend.drivers, backend.observer, controller, seed, progress=False)
    rates = scenario.rates
    chunk = max(int(round(rates.base_rate_hz / rates.foothold_rate_hz)), 1)
    n_ticks = int(round(time_s * rates.base_rate_hz))
    first: dict[int, tuple] = {}  # leg -> (swing id, foothold (2,), path (K, 3)) first seen
    latest: dict[int, tuple] = {}
    swings: dict[tuple[int, int], list] = {}  # (leg, swing id) -> [first xy, latest xy]
    seen = None
    runtime.start()
    try:
        # tick 0 first: then every chunk ends on a foothold tick, so swing_id is the one it used
        ran = runtime.scheduler.run_stepped(1, advance=backend.world.step_to)
        while ran < n_ticks:
            ran += runtime.scheduler.run_stepped(
                min(chunk, n_ticks - ran), advance=backend.world.step_to
            )
            pred = runtime.vision.prediction
            if pred is None or pred is seen:
                continue
            seen = pred
            for leg in np.flatnonzero(np.all(np.isfinite(pred.foothold_xy_m), axis=1)):
                sid = int(runtime.gait.swing_id[leg])
                rec = (sid, pred.foothold_xy_m[leg].copy(), pred.path_m[leg].copy())
                if leg not in first or first[leg][0] != sid:
                    first[leg] = rec
                latest[leg] = rec
                swings.setdefault((int(leg), sid), [rec[1], rec[1]])[1] = rec[1]
        out = runtime.gait.last_output
        in_swing = set() if out is None else set(np.flatnonzero(~out.stance).tolist())
        cur = runtime.gait.swing_id
        legs = sorted(k for k in latest if k in in_swing and latest[k][0] == cur[k] == first[k][0])
        return {
            "perception": runtime.vision.perception,
            "terrain": backend.terrain,
            "pose": backend.world.body_pose(),
            "touchdowns": list(backend.world.touchdowns),
            "legs": legs,
            "first": first,
            "latest": latest,
            "swings": swings,
            "stats": runtime.vision.stats,
            "sim_time_s": runtime.scheduler.now_s,
            "fell": runtime.summary.fell,
        }
    finally:
        runtime.shutdown()


def draw(plt, res: dict, body_size_m, out: Path, title: str) -> None:
    from matplotlib.colors import PowerNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon

    snap, field = res["perception"].snapshot, res["perception"].field
    n = snap.height_m.shape[0]
    x0, y0 = snap.origin_xy_m
    ext = (x0, x0 + n * snap.resolution_m, y0, y0 + n * snap.resolution_m)
    gx, gy = snap.cell_centres()
    fig, axes = plt.subplots(1, 3, figsize=(16, 5.5), dpi=110, constrained_layout=True)
    cmap = plt.get_cmap("viridis").copy()
    cmap.set_bad("0.6")
    im = axes[0].imshow(snap.height_m, origin="lower", extent=ext, cmap=cmap)
    fig.colorbar(im, ax=axes[0], shrink=0.8, label="height z (m)")
    axes[0].legend(handles=[Patch(color="0.6", label="unknown")], loc="upper left", fontsize=8)
    p = field.p
    im = axes[1].imshow(
        p, origin="lower", extent=ext, cmap="magma", norm=PowerNorm(0.5, 0, p.max() or 1)
    )
    fig.colorbar(im, ax=axes[1], shrink=0.8, label="P (1/m^2), sqrt scale")
    s = max(n // 20, 1)
    u, v = -field.dp_dx, -field.dp_dy
    mag = np.hypot(u, v)
    norm = np.where(mag > 1e-9 * (mag.max() or 1), mag, np.inf)
    axes[1].quiver(
        gx[::s, ::s],
        gy[::s, ::s],
        (u / norm)[::s, ::s],
        (v / norm)[::s, ::s],
        color="cyan",
        scale=40,
        width=0.003,
    )
    if np.any(field.danger > 0):
        axes[1].contour(
            gx, gy, (field.danger > 0).astype(float), [0.5], colors="lime", linewidths=0.8
        )
    truth = res["terrain"].dangerous(gx, gy).astype(float)
    im = axes[2].imshow(truth, origin="lower", extent=ext, cmap="Greys", vmin=0, vmax=2.5)
    bar = fig.colorbar(im, ax=axes[2], shrink=0.8, ticks=[0, 1], label="terrain.dangerous(x, y)")
    bar.ax.set_yticklabels(["safe", "dangerous"])
    for (_leg, _sid), (a, b) in res["swings"].items():  # earlier swings: faint
        axes[2].plot([a[0], b[0]], [a[1], b[1]], "-", color="0.5", lw=0.6, alpha=0.6)
    for td in res["touchdowns"]:
        axes[2].plot(*td.position_m[:2], "x", color="m" if td.dangerous else "k", ms=5, mew=1.2)
    for leg in res["legs"]:
        (_, fp, pp), (_, fc, pc) = res["first"][leg], res["latest"][leg]
        for ax in axes[1:]:
            ax.plot(pp[:, 0], pp[:, 1], "r-", lw=1.2)
            ax.plot(pc[:, 0], pc[:, 1], "g-", lw=1.2)
            ax.plot(*fp, "o", color="red", ms=6, mec="w", mew=0.6)
            ax.plot(*fc, "o", color="limegreen", ms=6, mec="k", mew=0.6)
        axes[2].annotate(
            f"leg {leg + 1}", fc, xytext=(4, 4), textcoords="offset points", fontsize=7
        )
    pos, quat = res["pose"]
    yaw = yaw_of(quat)
    c, sn = np.cos(yaw), np.sin(yaw)
    hx, hy = body_size_m[0] / 2, body_size_m[1] / 2
    corners = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]]) @ np.array([[c, sn], [-sn, c]])
    for ax in axes:
        ax.add_patch(Polygon(corners + pos[:2], fill=False, ec="orange", lw=1.5))
        ax.arrow(pos[0], pos[1], 0.15 * c, 0.15 * sn, color="orange", width=0.008)
        ax.set(xlim=ext[:2], ylim=ext[2:], xlabel="x (m, world)", ylabel="y (m, world)")
        ax.set_aspect("equal")
    axes[2].legend(
        handles=[
            Patch(color="0.45", label="dangerous (ground truth)"),
            Line2D([], [], color="r", marker="o", label="predicted foothold / path"),
            Line2D(
                [], [], color="g", marker="o", mfc="limegreen", label="corrected foothold / path"
            ),
            Line2D([], [], color="0.5", label="earlier swings: predicted-corrected"),
            Line2D([], [], ls="", marker="x", color="k", label="touchdown, safe"),
            Line2D([], [], ls="", marker="x", color="m", label="touchdown, dangerous"),
            Patch(fill=False, ec="orange", label="body"),
        ],
        loc="upper left",
        fontsize=7,
        framealpha=0.8,
    )
    axes[0].set_title("(a) elevation map")
    axes[1].set_title("(b) potential field P, -grad P, danger outlined")
    axes[2].set_title("(c) true danger, footholds, touchdowns")
    fig.suptitle(title)
    fig.savefig(out)
    plt.close(fig)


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
        print(
            f"plot_footholds: configuration rejected ({len(exc.problems)} problems):",
            file=sys.stderr,
        )
        for line in exc.problems:
            print(f"  {line}", file=sys.stderr)
        return 2
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_footholds: needs matplotlib: pip install -e '.[plot]'", file=sys.stderr)
        return 2
    res = simulate(scenario, args.seed, args.controller, args.time)
    if res["perception"] is None:
        print("plot_footholds: no elevation map was published; run longer", file=sys.stderr)
        return 1
    tds = res["touchdowns"]
    failed = sum(td.dangerous for td in tds)
    title = (
        f"{scenario.scenario.name}, seed {args.seed}, {args.controller}, "
        f"t = {res['sim_time_s']:.1f} s: {len(tds)} touchdowns, {failed} failed"
    )
    draw(plt, res, scenario.robot.masses.body_size_m, args.out, title)
    st, legs = res["stats"], res["legs"]
    moved = [float(np.linalg.norm(b - a)) for a, b in res["swings"].values()]
    print(f"{res['sim_time_s']:.1f} s simulated, fell={res['fell']}")
    print(
        f"drew {len(legs)} footholds (predicted and corrected) of legs in swing: "
        f"{[leg + 1 for leg in legs]}"
    )
    for leg in legs:
        fp, fc = res["first"][leg][1], res["latest"][leg][1]
        print(
            f"  leg {leg + 1}: predicted ({fp[0]:.3f}, {fp[1]:.3f}) m -> corrected "
            f"({fc[0]:.3f}, {fc[1]:.3f}) m, moved {np.linalg.norm(fc - fp):.3f} m"
        )
    if moved:
        print(
            f"swings recorded {len(moved)}: foothold moved by prediction-to-last median "
            f"{np.median(moved):.3f} m, max {max(moved):.3f} m"
        )
    print(f"touchdowns {len(tds)}, failed (dangerous ground) {failed}")
    print(
        f"controller: predictions {st.predictions}, corrections {st.corrections}, clipped "
        f"steps {st.clipped_steps}, clamped offsets {st.clamped_offsets}, body shifts "
        f"{st.body_shifts}, unsupported {st.unsupported}"
    )
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
