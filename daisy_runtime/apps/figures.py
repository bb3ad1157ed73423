"""The README's picture and plot: Daisy climbing the paper's stairs in simulation.

    python -m daisy_runtime.apps.figures [--out DIR]

One stepped run of the stairs scenario (configs/stairs.yaml) with the adaptive controller and
seed 1, the run `daisy-run --sim --config configs/stairs.yaml --controller adaptive --seed 1
--duration 38` makes, writes into DIR (default: docs/ under the current directory, so run it
from the repository's root):

    stairs.png  the simulated robot SNAPSHOT_S simulated seconds in, mid-climb (its feet from
                the run-up to the third tread), from behind on its left, 800 x 450
    climb.png   the body's height over the stairs' profile, every touchdown, and each foot's
                contacts, against the distance walked up to the picture

The figures are ground truth from the simulator (the controller never sees it). About 10 s on
two cores; a minute more when the code changed since the last `daisy-build-kernels` (numba
compiles the kernels).
Needs the `plot` extra (matplotlib) and, headless, EGL (MUJOCO_GL=egl, the default set here).
"""

from __future__ import annotations

import argparse
import logging
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from daisy_runtime.apps.exit_codes import EXIT_BAD_CONFIG, EXIT_CHECK_FAILED, EXIT_OK
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.config import SHIPPED_CONFIGS, Scenario

# MuJoCo picks its OpenGL backend when first imported: headless machines need EGL
os.environ.setdefault("MUJOCO_GL", "egl")

CONFIG = SHIPPED_CONFIGS / "stairs.yaml"
CONTROLLER = "adaptive"
SEED = 1
# seed 1 is mid-climb then: body origin at x 1.26 m, short of the second riser (at 1.32 m),
# the last footholds from the run-up (a back foot) to the third tread (the left front one)
SNAPSHOT_S = 38.0
RENDER_FILE = "stairs.png"
PLOT_FILE = "climb.png"
PLOT_SIZE_IN = (8.0, 4.5)  # at PLOT_DPI: the render's 800 x 450 pixels
PLOT_DPI = 100
LEG_NAMES = (
    "1 left front",
    "2 right front",
    "3 left middle",
    "4 right middle",
    "5 left back",
    "6 right back",
)


@dataclass(frozen=True)
class Trace:
    """The run sampled after every gait tick up to the picture: times t_s (n,) s, body origin
    body_m (n, 3) m and foot contacts (n, 6) bool (legs 1..6), world frame, ground truth."""

    t_s: np.ndarray
    body_m: np.ndarray
    contact: np.ndarray


@dataclass(frozen=True)
class ClimbRun:
    """What the figures are drawn from: the run's scenario, seed and summary, the world's model
    and terrain, its qpos at `snapshot_s` (sim/snapshot.py's `capture`), the trace up to then
    and the touchdowns (sim/world.py's, world frame) up to then."""

    scenario: Scenario
    seed: int
    summary: dict
    model: object  # mujoco.MjModel: apps wire the simulator but never import it
    terrain: object  # sim/terrain.py's Terrain
    qpos: np.ndarray
    snapshot_s: float
    trace: Trace
    touchdowns: list

    @property
    def view(self):
        """The picture's camera: sim/snapshot.py's three-quarter view of the body then."""
        from daisy_runtime.sim.snapshot import three_quarter_view

        return three_quarter_view(self.qpos[:3])


class _Recorder:
    """after_task's hook on the gait task: samples the world, and captures it once at the
    picture's time (the physics has just been stepped to t_s)."""

    def __init__(self, world, snapshot_s: float):
        self.world = world
        self.snapshot_s = snapshot_s
        self.rows: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.qpos: np.ndarray | None = None

    def __call__(self, t_s: float) -> None:
        from daisy_runtime.sim.snapshot import capture, foot_contacts

        if self.qpos is not None:
            return  # the sit-down after the picture is not drawn
        pos, _ = self.world.body_pose()
        self.rows.append((t_s, pos, foot_contacts(self.world)))
        if t_s >= self.snapshot_s - 1e-9:
            self.qpos = capture(self.world)

    def trace(self) -> Trace:
        t, body, contact = zip(*self.rows, strict=True)
        return Trace(np.array(t), np.array(body), np.array(contact))


def run_climb(seed: int = SEED, snapshot_s: float = SNAPSHOT_S) -> ClimbRun:
    """The stairs run on the stepped clock until snapshot_s (s; then the robot sits down, as
    at the end of any run). Raises RuntimeError if the run ended before snapshot_s (a fall)."""
    from daisy_runtime.runtime.runtime import Runtime, after_task
    from daisy_runtime.sim.launch import make_sim

    scenario = load_scenario(CONFIG)
    backend = make_sim(scenario, seed)
    world = backend.world
    recorder = _Recorder(world, snapshot_s)
    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        CONTROLLER,
        seed,
        progress=False,
        wrap_task=after_task("cpg", recorder),
    )
    summary = runtime.run_stepped(snapshot_s, world.step_to)
    if recorder.qpos is None:
        raise RuntimeError(
            f"the run ended at {summary['sim_time_s']:.1f} s (fell: {summary['fell']}), "
            f"before the picture's {snapshot_s:g} s"
        )
    touchdowns = [td for td in world.touchdowns if td.time_s <= snapshot_s]
    return ClimbRun(
        scenario,
        seed,
        summary,
        world.model,
        backend.terrain,
        recorder.qpos,
        snapshot_s,
        recorder.trace(),
        touchdowns,
    )


def _matplotlib():
    """matplotlib, imported only here: the package runs without it."""
    try:
        import matplotlib.figure
    except ImportError as exc:
        raise ImportError(
            "the figures need matplotlib: pip install -e '.[plot]' (or '.[test]')"
        ) from exc
    return matplotlib


def write_render(run: ClimbRun, path: Path) -> np.ndarray:
    """Render the robot at the picture's time (sim/snapshot.py's three-quarter view) into the
    PNG at path; returns the (450, 800, 3) uint8 image."""
    from daisy_runtime.sim.snapshot import render

    _matplotlib()
    from PIL import Image  # matplotlib's own PNG writer

    image = render(run.model, run.qpos, run.view)
    # a 256-colour palette: a third of the bytes, no visible difference on this flat shading
    Image.fromarray(image).quantize(256, method=Image.Quantize.MEDIANCUT).save(path, optimize=True)
    return image


def plot_climb(run: ClimbRun, path: Path) -> None:
    """The PNG at path: (top) the body origin's height and every touchdown over the stairs'
    profile, (bottom) each foot's contacts, against x (m, world frame): the feet's own x
    above, the body's below."""
    mpl = _matplotlib()
    fig = mpl.figure.Figure(figsize=PLOT_SIZE_IN, dpi=PLOT_DPI, layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=[2, 1])
    _draw_profile(top, run)
    _draw_contacts(bottom, run)
    name = run.scenario.scenario.name
    fig.suptitle(
        f"{name}, {CONTROLLER} controller, seed {run.seed}: the first {run.snapshot_s:g} s",
        fontsize=10,
    )
    fig.savefig(path)


def _draw_profile(ax, run: ClimbRun) -> None:
    """Heights (m, world z) against x: the terrain's true profile along the body's mean y,
    the body origin's path (stand-up included: the vertical rise at the start), touchdowns."""
    body = run.trace.body_m
    xs = np.linspace(body[:, 0].min() - 0.3, body[:, 0].max() + 0.6, 800)
    ground = run.terrain.height(xs, float(np.mean(body[:, 1])))
    ax.fill_between(xs, ground, -0.05, color="0.82", lw=0, label="stairs (true profile)")
    ax.plot(body[:, 0], body[:, 2], color="k", lw=1.4, label="body origin")
    for td in run.touchdowns:
        x, _, z = td.position_m
        ax.plot(x, z, "v", color=f"C{td.leg}", ms=5, mec="none")
        if td.dangerous:  # on a step edge: the scenario's failed foothold
            ax.plot(x, z, "x", color="r", ms=8, mew=1.5)
    ax.plot([], [], "v", color="0.4", mec="none", label="touchdown at the foot (leg colour)")
    if any(td.dangerous for td in run.touchdowns):
        ax.plot([], [], "x", color="r", mew=1.5, label="touchdown on a step edge")
    ax.axvline(run.qpos[0], color="k", ls=":", lw=1)
    ax.annotate(
        RENDER_FILE, (run.qpos[0], 0.02), xytext=(3, 0), textcoords="offset points", fontsize=8
    )
    ax.set(ylabel="height z (m)", ylim=(-0.05, body[:, 2].max() + 0.15), xlim=xs[[0, -1]])
    ax.legend(loc="upper left", fontsize=8, frameon=False)


def _draw_contacts(ax, run: ClimbRun) -> None:
    """A gait diagram against x: a bar wherever a foot touches the ground (its touch sensor),
    leg 1 on top."""
    x = run.trace.body_m[:, 0]
    for leg in range(6):
        spans = [(x[i], max(x[j] - x[i], 1e-3)) for i, j in _runs(run.trace.contact[:, leg])]
        ax.broken_barh(spans, (5 - leg - 0.35, 0.7), color=f"C{leg}")
    ax.set_yticks(range(6), LEG_NAMES[::-1], fontsize=7)
    for label, leg in zip(ax.get_yticklabels(), range(5, -1, -1), strict=True):
        label.set_color(f"C{leg}")
    ax.set(xlabel="x along the course (m, world frame)", ylabel="foot contact\nat body x")
    ax.yaxis.label.set_fontsize(8)


def _runs(flags: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) sample indices of every run of True in a (n,) bool array."""
    edges = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist(), strict=True))


def write_figures(out_dir: Path, seed: int = SEED, snapshot_s: float = SNAPSHOT_S):
    """Run the climb and write RENDER_FILE and PLOT_FILE into out_dir (made if missing);
    returns (the paths written, the run)."""
    _matplotlib()  # before a 30 s run, not after it
    run = run_climb(seed, snapshot_s)
    out_dir.mkdir(parents=True, exist_ok=True)
    render_path, plot_path = out_dir / RENDER_FILE, out_dir / PLOT_FILE
    write_render(run, render_path)
    plot_climb(run, plot_path)
    return [render_path, plot_path], run


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m daisy_runtime.apps.figures", description=__doc__.splitlines()[0]
    )
    parser.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        default=Path("docs"),
        help=f"folder to write {RENDER_FILE} and {PLOT_FILE} into (default: docs)",
    )
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.ERROR)  # the run's watchdog warnings are not the point
    try:
        paths, run = write_figures(args.out)
    except ImportError as exc:
        print(f"figures: {exc}", file=sys.stderr)
        return EXIT_BAD_CONFIG
    except RuntimeError as exc:
        print(f"figures: {exc}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    x, _, z = run.qpos[:3]
    print(f"{RENDER_FILE}: the robot at {run.snapshot_s:g} s, body origin x {x:.2f} m, z {z:.2f} m")
    for path in paths:
        print(f"wrote {path}")
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
