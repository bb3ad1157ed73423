"""`python -m daisy_runtime.apps.figures`: the README's picture and plot, from one stairs run.

The command runs once (about 10 s warm), into a temporary folder; the run it drew from is kept
(through a spy on `write_figures`) so the picture can be checked against renders of the same
state: the robot's pixels must be the robot's, not the terrain's or the background's.
"""

from __future__ import annotations

import contextlib
import io
import sys

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from PIL import Image  # noqa: E402 - matplotlib's own dependency, after its skip

from daisy_runtime.apps import figures  # noqa: E402
from daisy_runtime.apps.exit_codes import EXIT_BAD_CONFIG, EXIT_OK  # noqa: E402
from daisy_runtime.sim.snapshot import (  # noqa: E402
    HEIGHT_PX,
    WIDTH_PX,
    render,
    robot_geom_groups,
    robot_mask,
)

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
MAX_BYTES = 300_000  # the README's figures stay small


@pytest.fixture(scope="module")
def made(tmp_path_factory):
    """(exit status, printed lines, out folder, the run drawn) of one `main(["--out", DIR])`."""
    out = tmp_path_factory.mktemp("docs")
    runs = []
    real = figures.write_figures

    def spy(*args, **kwargs):
        paths, run = real(*args, **kwargs)
        runs.append(run)
        return paths, run

    printed = io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(printed):
        mp.setattr(figures, "write_figures", spy)
        status = figures.main(["--out", str(out)])
    return status, printed.getvalue().splitlines(), out, runs[0] if runs else None


@pytest.mark.timeout(120)  # a cold numba cache compiles the kernels first
def test_writes_both_pngs_and_prints_their_paths(made):
    status, lines, out, _ = made
    assert status == EXIT_OK
    for name in (figures.RENDER_FILE, figures.PLOT_FILE):
        path = out / name
        assert f"wrote {path}" in lines, lines
        data = path.read_bytes()
        assert data[:8] == PNG_SIGNATURE
        assert 10_000 < len(data) < MAX_BYTES, f"{name}: {len(data)} bytes"
        assert Image.open(path).size == (WIDTH_PX, HEIGHT_PX), name


def test_the_picture_is_taken_mid_climb(made):
    *_, run = made
    assert not run.summary["fell"]
    x, y, z = run.qpos[:3]
    first_riser = run.scenario.scenario.terrain.run_up_m
    assert first_riser < x < run.terrain.goal_x_m, "the body is over the stairs"
    last = {td.leg: td.position_m for td in run.touchdowns}  # each foot's latest foothold
    levels = [round(float(run.terrain.height(p[0], p[1])), 3) for p in last.values()]
    assert len(last) == 6 and len(set(levels)) >= 3, f"the feet span the steps: {levels}"
    assert 0.2 < z - np.mean(levels) < 0.5, "standing on the stairs, not lying on them"


def test_the_robots_pixels_show_the_robot(made):
    """Where the robot is in the picture (a segmentation render of the same state), the PNG
    differs from the same view with the robot's geoms hidden; elsewhere (but its shadow) it is
    the same terrain."""
    *_, out, run = made
    picture = np.asarray(Image.open(out / figures.RENDER_FILE).convert("RGB"), dtype=int)
    mask = robot_mask(run.model, run.qpos, run.view)
    assert 0.02 < mask.mean() < 0.5, f"robot covers {mask.mean():.1%} of the picture"
    hidden = render(run.model, run.qpos, run.view, hidden_groups=robot_geom_groups(run.model))
    assert hidden.std() > 10, "the terrain without the robot is not blank"
    diff = np.abs(picture - hidden.astype(int)).sum(axis=2)
    assert np.mean(diff[mask] > 60) > 0.9, "the robot's pixels are the robot"
    assert np.mean(diff[~mask] < 30) > 0.85, "the rest is the terrain (and the robot's shadow)"
    red = picture[..., 0] - picture[..., 1:].max(axis=2)
    assert np.mean(red[mask] > 80) > 0.6, "in the robot's red (sim/model.py's visual class)"


def test_the_plot_covers_the_climb_it_draws(made):
    *_, run = made
    trace = run.trace
    base_hz = run.scenario.rates.base_rate_hz
    assert trace.t_s[-1] == pytest.approx(run.snapshot_s, abs=1.5 / base_hz)
    assert len(trace.t_s) == pytest.approx(run.snapshot_s * base_hz, abs=2)
    standing = trace.body_m[trace.t_s > run.scenario.startup.stand_up_s + 1.0, 2]
    assert standing[-1] - standing[0] > 0.2, "the body climbed a step or more"
    for leg in range(6):
        lifts = np.count_nonzero(np.diff(trace.contact[:, leg].astype(int)) == -1)
        assert lifts >= 4, f"leg {leg + 1} swung {lifts} times"
    assert {td.leg for td in run.touchdowns} == set(range(6))
    assert all(td.time_s <= run.snapshot_s for td in run.touchdowns)


def test_without_matplotlib_it_says_so_before_running(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)  # import fails as if missing
    assert figures.main(["--out", str(tmp_path / "docs")]) == EXIT_BAD_CONFIG
    assert "pip install -e '.[plot]'" in capsys.readouterr().err
    assert not (tmp_path / "docs").exists()
