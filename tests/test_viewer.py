"""`daisy-run --sim --viewer` under a virtual X display (Xvfb) with software OpenGL.

One 20 s run in a subprocess, on an Xvfb this test starts (a free display number, picked by
Xvfb itself: `-displayfd`), with MuJoCo's GLFW viewer, Mesa's software rasteriser on one thread
and a fixed 960x720 screen (the viewer's window is 2/3 of it: 640x480 at the top left, no window
manager). The run must end with exit 0, no MuJoCo error or warning in its output, no
MUJOCO_LOG.TXT in its working directory, and the physics on the wall clock (a generous bound:
this is not a timing test; the factor is printed and recorded).

The picture: the viewer's test hook (`DAISY_VIEWER_PROBE`, sim/viewer.py) freezes the viewer
on one frame at 10 s, says where the camera is and which robot geoms it draws, and waits for
this test's screenshot of the X display (Pillow's `ImageGrab` on the display, through XCB);
then it hides the robot's geom groups and waits for a second one. The robot's projection is
computed here from the camera and the geoms; robot-coloured pixels must fill part of it, lie
almost all inside it, and vanish once the robot's groups are hidden (the terrain still drawn).

No display, no skip: CI installs Xvfb (.ci/run), and a missing one fails the test.
"""

from __future__ import annotations

import json
import os
import re
import select
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import mujoco
import numpy as np
import pytest
from PIL import Image, ImageGrab

from daisy_runtime.sim.launch import make_world
from daisy_runtime.sim.viewer import (
    MAX_FRAME_GAP_S,
    ON_TIME_S,
    PROBE_AT_ENV,
    PROBE_ENV,
    SYNC_HZ,
    SimViewer,
)

SCREEN = (960, 720)  # the viewer's window: 2/3 of it (MuJoCo's GLFW adapter)
DURATION_S = 20
PROBE_AT_S = 10.0  # walking by then (the stand-up takes 8 s)
RUN_TIMEOUT_S = 300  # start-up (compiled kernels: ~35 s here), 20 s, the 8 s sit-down
STILL_S = 1.0  # a picture held this long is the frozen frame, fully drawn
SETTLE_TIMEOUT_S = 20


@pytest.fixture
def xdisplay():
    """A fresh Xvfb; its display name (":N")."""
    xvfb = shutil.which("Xvfb")
    if xvfb is None:
        pytest.fail("Xvfb is not installed (Debian package xvfb; .ci/run installs it)")
    read, write = os.pipe()
    screen = f"{SCREEN[0]}x{SCREEN[1]}x24"
    proc = subprocess.Popen(
        [xvfb, "-displayfd", str(write), "-screen", "0", screen, "-nolisten", "tcp"],
        pass_fds=(write,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    os.close(write)
    try:
        number = b""
        deadline = time.monotonic() + 30
        while not number.endswith(b"\n") and time.monotonic() < deadline:
            ready, _, _ = select.select([read], [], [], 0.5)
            if ready:
                chunk = os.read(read, 16)
                if not chunk:
                    break
                number += chunk
        if not number.strip().isdigit():
            proc.kill()
            err = proc.communicate(timeout=10)[1].decode(errors="replace")
            pytest.fail(f"Xvfb did not start a display: {err.strip()[-500:]}")
        yield f":{int(number)}"
    finally:
        os.close(read)
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()


def _grab(display: str) -> np.ndarray:
    """The X display's whole screen, (H, W, 3) uint8."""
    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB"))


def _settled_grab(display: str, unlike: np.ndarray | None = None) -> np.ndarray:
    """The first screenshot the display has held for STILL_S (the frozen frame fully drawn by
    a software renderer on a shared machine); with `unlike`, the first such one that is not
    that picture (the change asked for drawn)."""
    deadline = time.monotonic() + SETTLE_TIMEOUT_S
    last, since = _grab(display), time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.1)
        now = _grab(display)
        if not np.array_equal(now, last):
            last, since = now, time.monotonic()
        elif time.monotonic() - since >= STILL_S and (
            unlike is None or not np.array_equal(now, unlike)
        ):
            return now
    what = "did not change" if unlike is not None else "kept changing"
    pytest.fail(f"the frozen viewer's picture {what} within {SETTLE_TIMEOUT_S} s")


def _window(display: str) -> tuple[int, int, int, int]:
    """The MuJoCo window's absolute x, y, width, height on the screen (xwininfo)."""
    tree = subprocess.run(
        ["xwininfo", "-display", display, "-root", "-tree"],
        capture_output=True,
        text=True,
        timeout=10,
        check=True,
    ).stdout
    m = re.search(r'"MuJoCo[^"]*".*?(\d+)x(\d+)[+-]\d+[+-]\d+\s+\+(-?\d+)\+(-?\d+)', tree)
    assert m, f"no MuJoCo window on {display}:\n{tree}"
    w, h, x, y = map(int, m.groups())
    return x, y, w, h


def _projection(facts: dict, window_h: int) -> np.ndarray:
    """Where the robot's drawn geoms fall in the window, (window_h, viewport width) bool: each
    geom's bounding box's corners projected as the viewer's camera does (mjr_render: glFrustum
    from the scene camera, the viewport's aspect), the rectangle around them filled."""
    cam = facts["camera"]
    left, bottom, width, height = facts["viewport"]
    pos, fwd, up = (np.array(cam[k]) for k in ("pos", "forward", "up"))
    right = np.cross(fwd, up)
    near, top, bot = cam["frustum_near"], cam["frustum_top"], cam["frustum_bottom"]
    half_h = (top - bot) / 2
    half_w = cam["frustum_width"] or half_h * width / height
    assert not cam["orthographic"]
    mask = np.zeros((window_h, left + width), dtype=bool)
    for g in facts["robot_geoms"]:
        v = np.array(g["corners_m"]) - pos
        z = v @ fwd
        assert np.all(z > near), "a robot geom behind the camera"
        xn, yn = (v @ right) / z * near, (v @ up) / z * near
        px = left + ((xn - cam["frustum_center"]) / half_w + 1) / 2 * width
        py = window_h - (bottom + ((yn - (top + bot) / 2) / half_h + 1) / 2 * height)
        x0, x1 = int(np.floor(px.min())) - 1, int(np.ceil(px.max())) + 1
        y0, y1 = int(np.floor(py.min())) - 1, int(np.ceil(py.max())) + 1
        mask[max(y0, 0) : max(y1, 0), max(x0, 0) : max(x1, 0)] = True
    return mask


def _robot_coloured(img: np.ndarray, rgb: np.ndarray) -> np.ndarray:
    """Pixels of the robot's hue, lit or shaded (colour direction within ~14 deg), not dark."""
    p = img.astype(float)
    norm = np.linalg.norm(p, axis=-1)
    cos = (p @ (rgb / np.linalg.norm(rgb))) / np.maximum(norm, 1e-9)
    return (cos > 0.97) & (norm > 40)


def _wait_for(path: Path, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        if proc.poll() is not None:
            pytest.fail(f"the run ended (exit {proc.returncode}) before {path.name}")
        if time.monotonic() > deadline:
            pytest.fail(f"no {path.name} within {timeout_s:.0f} s")
        time.sleep(0.05)


@pytest.mark.wallclock
@pytest.mark.timeout(RUN_TIMEOUT_S + 60)
def test_viewer_run_under_xvfb_draws_the_robot_in_real_time(xdisplay, tmp_path, record_property):
    probe, summary_path = tmp_path / "probe", tmp_path / "summary.json"
    env = dict(os.environ)
    env.pop("WAYLAND_DISPLAY", None)
    env.update(
        DISPLAY=xdisplay,
        MUJOCO_GL="glfw",
        LIBGL_ALWAYS_SOFTWARE="1",
        LP_NUM_THREADS="1",  # Mesa's software rasteriser: one render thread
        **{PROBE_ENV: str(probe), PROBE_AT_ENV: str(PROBE_AT_S)},
    )
    argv = ["--sim", "--viewer", "--duration", str(DURATION_S), "-v"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "daisy_runtime.apps.cli", *argv, "--summary", str(summary_path)],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
    )
    output = ""
    try:
        _wait_for(probe / "shown.json", proc, RUN_TIMEOUT_S)
        shown = _settled_grab(xdisplay)
        window = _window(xdisplay)
        (probe / "shown.done").touch()
        _wait_for(probe / "hidden.json", proc, 30)
        hidden = _settled_grab(xdisplay, unlike=shown)
        assert proc.poll() is None, "the run ended before the hidden frame was taken"
        (probe / "hidden.done").touch()
        for name, img in (("shown", shown), ("hidden", hidden)):  # for a failure's post-mortem
            Image.fromarray(img).save(probe / f"{name}.png")
        output = proc.communicate(timeout=RUN_TIMEOUT_S)[0].decode(errors="replace")
    finally:
        if proc.poll() is None:
            proc.kill()
            output += proc.communicate()[0].decode(errors="replace")

    # the run: clean exit, no MuJoCo message, no MuJoCo log file, on the wall clock
    assert proc.returncode == 0, output[-3000:]
    mujoco_lines = [
        line
        for line in output.splitlines()
        if re.match(r"(ERROR|WARNING) mj", line) or "MuJoCo:" in line or "FatalError" in line
    ]
    assert not mujoco_lines, "\n".join(mujoco_lines)
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()
    physics = json.loads(summary_path.read_text())["physics"]
    rtf = physics["real_time_factor"]
    record_property("physics_real_time_factor", rtf)
    print(f"physics under Xvfb: {physics}")
    assert rtf > 0.2, physics
    assert "physics held" in output
    # bounded sync rate: frames were drawn, never more than 30 a second
    assert physics["viewer_frames"] > 50 and physics["viewer_rate_hz"] <= 30.5, physics

    # the picture: robot-coloured pixels where the robot's projection falls, gone when hidden
    facts = json.loads((probe / "shown.json").read_text())
    x, y, w, h = window
    assert facts["viewport"] == [0, 0, w, h], "the 3D view is the whole window (no UI panels)"
    assert facts["robot_groups"] and facts["robot_geoms"]
    shown_w, hidden_w = shown[y : y + h, x : x + w], hidden[y : y + h, x : x + w]
    colours, counts = np.unique(
        [g["rgba"][:3] for g in facts["robot_geoms"]], axis=0, return_counts=True
    )
    rgb = colours[np.argmax(counts)]  # the robot's body colour (most of its geoms)
    inside = _projection(facts, h)
    assert inside.shape == (h, w) and 0.01 < inside.mean() < 0.5, inside.mean()
    robot_shown = _robot_coloured(shown_w, rgb)
    robot_hidden = _robot_coloured(hidden_w, rgb)
    n_in, n_all = int((robot_shown & inside).sum()), int(robot_shown.sum())
    print(
        f"robot-coloured pixels: {n_in} of {n_all} inside the robot's projection "
        f"({int(inside.sum())} px), {int(robot_hidden.sum())} once hidden"
    )
    assert n_in >= max(500, 0.2 * inside.sum()), "the robot's projection is not robot-coloured"
    assert n_in >= 0.98 * n_all, "robot-coloured pixels outside the robot's projection"
    assert robot_hidden.sum() <= 0.01 * n_in, "the robot is still drawn with its groups hidden"
    # the hidden frame is a real picture of the same view: the terrain is still drawn, and
    # away from the robot only its shadows changed (4 % of those pixels here)
    assert hidden_w.mean() > 30 and hidden_w.std() > 10, (hidden_w.mean(), hidden_w.std())
    changed = np.abs(hidden_w.astype(int) - shown_w).max(axis=-1) > 30
    assert changed[~inside].mean() < 0.15, changed[~inside].mean()


class _Handle:
    """A passive viewer's handle without a window: it records each sync and whether the
    world's lock was held (by the syncing thread) at the time."""

    def __init__(self, world):
        self.world = world
        self.user_scn = mujoco.MjvScene(world.model, maxgeom=100)
        self.running = True
        self.syncs: list[bool] = []
        self._lock = threading.RLock()

    def is_running(self) -> bool:
        return self.running

    def lock(self):
        return self._lock

    def sync(self) -> None:
        taken: list[bool] = []
        probe = threading.Thread(target=lambda: taken.append(self.world.lock.acquire(timeout=0.05)))
        probe.start()
        probe.join()
        if taken[0]:
            self.world.lock.release()
        self.syncs.append(not taken[0])

    def close(self) -> None:
        self.running = False


@pytest.fixture(scope="module")
def world(flat):
    return make_world(flat, 0, depth_camera=False)


def test_frames_are_synced_at_most_30_a_second_under_the_worlds_lock(world):
    drawn = []
    handle = _Handle(world)
    view = SimViewer(world, draw=lambda scn: drawn.append(scn), handle=handle)
    for k in range(1000):  # 2 s of a 2 ms physics loop, on time
        assert view.frame(100.0 + 0.002 * k, lag_s=0.0)
    assert len(handle.syncs) == pytest.approx(2 * SYNC_HZ, abs=1)
    assert all(handle.syncs), "a sync without the world's lock"
    assert drawn == [handle.user_scn] * len(handle.syncs)
    assert view.frames == len(handle.syncs) and view.rate_hz() == pytest.approx(SYNC_HZ, rel=0.02)
    handle.running = False  # the window closed
    assert not view.frame(103.0, lag_s=0.0)


def test_a_late_physics_drops_frames_but_one_a_second_still_shows(world):
    handle = _Handle(world)
    view = SimViewer(world, handle=handle)
    for k in range(1500):  # 3 s, the physics always behind
        view.frame(0.002 * k, lag_s=2 * ON_TIME_S)
    assert 3 / MAX_FRAME_GAP_S <= len(handle.syncs) <= 3 / MAX_FRAME_GAP_S + 1
    assert view.dropped >= 3 * SYNC_HZ - 10


def test_a_bad_sync_rate_is_refused(world):
    for bad in (0.0, -30.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="sync_hz"):
            SimViewer(world, sync_hz=bad, handle=_Handle(world))
