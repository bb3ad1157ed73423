"""MuJoCo's passive viewer on the simulated world (`daisy-run --sim --viewer`).

Who touches what. `mujoco.viewer.launch_passive` runs its own render thread, which draws from
the viewer's private copy of the model and data; the passive viewer reads or writes the world's
MjData only inside `sync()` (MuJoCo's Python docs), which copies it (`mjv_copyData`, refused
while the data's stack is in use: "mj_copyDataVisual: attempting to copy mjData while stack is
in use") and writes the mouse perturbation back into it. So `sync()` runs under `world.lock`,
which every physics step and every depth frame (`mj_multiRay` on the same MjData, in the
camera's task thread) hold too: without it the copy met a ray cast in flight and MuJoCo killed
the process. The viewer's `user_scn`, `cam` and `opt` are written under the viewer's own
`lock()`, which its render thread holds while it reads them.

Real time first: the physics thread offers a frame after its steps, and `frame` syncs at most
`sync_hz` (30 Hz) and only when the physics is on time (lag under `ON_TIME_S`, or no frame for
`MAX_FRAME_GAP_S`). A slow renderer drops frames, never physics steps: the render thread draws
whenever it can from the last copy, and nothing here waits for it.

Both UI panels start hidden: in passive mode their reset, keyframe and joint and actuator sliders
write straight into the world's MjData (Tab and Shift+Tab still show them).

A test hook, `DAISY_VIEWER_PROBE=DIR` (tests/test_viewer.py): see `ViewerProbe`.
"""

from __future__ import annotations

import copy
import json
import logging
import math
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

import mujoco
import numpy as np

from daisy_runtime.sim.model import BASE_BODY

log = logging.getLogger(__name__)

SYNC_HZ = 30.0
ON_TIME_S = 0.02  # physics lag (wall clock ahead of sim time) under which a frame may be synced
MAX_FRAME_GAP_S = 1.0  # a frame at least this often, even when the physics runs late
CLOSE_WAIT_S = 3.0

PROBE_ENV = "DAISY_VIEWER_PROBE"
PROBE_AT_ENV = "DAISY_VIEWER_PROBE_AT_S"
PROBE_AT_S = 10.0  # default sim time of the probe: standing, walking, well inside a 20 s run


class SimViewer:
    """MuJoCo's passive viewer on `world` (a SimWorld); `draw(user_scn)` adds geoms to each
    frame (called under the viewer's lock); `sync_hz`: the most frames synced per second;
    `handle`: a viewer handle already open (tests), else one is launched."""

    def __init__(
        self,
        world,
        draw: Callable[[mujoco.MjvScene], None] | None = None,
        sync_hz: float = SYNC_HZ,
        handle=None,
    ):
        if not (math.isfinite(sync_hz) and sync_hz > 0):
            raise ValueError(f"viewer sync_hz must be a positive number, got {sync_hz!r}")
        self.world = world
        self.draw = draw
        self.period_s = 1.0 / sync_hz
        self.frames = 0  # syncs done
        self.dropped = 0  # syncs due but skipped: the physics was late
        self._next_s = -math.inf
        self._last_s = -math.inf
        self._first_s: float | None = None
        self.frozen = False  # the probe holds the picture still: no syncs
        self._thread: threading.Thread | None = None
        self.handle = handle if handle is not None else self._launch()
        self.probe = ViewerProbe.from_env(self)

    def _launch(self):
        import glfw  # mujoco.viewer's window library (a mujoco dependency)

        if not glfw.init():  # else launch_passive's thread dies and its caller waits forever
            display = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
            raise RuntimeError(f"the viewer could not open a window (GLFW, display {display!r})")
        import mujoco.viewer

        before = set(threading.enumerate())
        handle = mujoco.viewer.launch_passive(
            self.world.model, self.world.data, show_left_ui=False, show_right_ui=False
        )
        # the viewer's own thread (named after its target): close() waits for it, as a render
        # loop still running when the interpreter's atexit terminates GLFW crashes the process
        self._thread = next(
            (
                t
                for t in threading.enumerate()
                if t not in before and t.name.endswith("(_launch_internal)")
            ),
            None,
        )
        return handle

    def is_running(self) -> bool:
        return self.handle.is_running()

    def frame(self, wall_s: float, lag_s: float) -> bool:
        """Sync a frame if one is due (`wall_s`: a monotonic clock, s) and the physics is on time
        (`lag_s`: how far the sim time is behind the wall clock, s); False when the window was
        closed. Called by the thread that steps the physics, after its steps."""
        if not self.handle.is_running():
            return False
        if wall_s < self._next_s or self.frozen:
            return True
        if lag_s > ON_TIME_S and wall_s - self._last_s < MAX_FRAME_GAP_S:
            self.dropped += 1
            self._next_s = wall_s + self.period_s
            return True
        if self.draw is not None:
            with self.handle.lock():
                self.draw(self.handle.user_scn)
        with self.world.lock:  # no step, no ray cast while the viewer copies the data
            self.handle.sync()
            if self.probe is not None:
                self.probe.after_sync()
        self.frames += 1
        if self._first_s is None:
            self._first_s = wall_s
        self._last_s = wall_s
        self._next_s += self.period_s
        if self._next_s <= wall_s:  # late: the missed frames are dropped, not bunched up
            self._next_s = wall_s + self.period_s
        return True

    def rate_hz(self) -> float:
        """Frames synced per second since the first one (0 before two)."""
        if self._first_s is None or self._last_s <= self._first_s:
            return 0.0
        return (self.frames - 1) / (self._last_s - self._first_s)

    def close(self) -> None:
        """Close the window and wait (up to CLOSE_WAIT_S) for the viewer's thread to end."""
        if self.probe is not None:
            self.probe.cancel()
        self.handle.close()
        if self._thread is not None:
            self._thread.join(timeout=CLOSE_WAIT_S)
            if self._thread.is_alive():
                log.warning("the viewer's thread did not end within %.0f s", CLOSE_WAIT_S)


class ViewerProbe:
    """Test hook (tests/test_viewer.py): the picture of the robot, shown and hidden, for a
    screenshot by the test. Enabled by `DAISY_VIEWER_PROBE=DIR` (created if missing); at the
    first frame at or after `DAISY_VIEWER_PROBE_AT_S` of sim time (default 10 s) it:

    1. freezes the viewer on that frame (no more syncs: the render thread keeps drawing the
       same copy while the physics runs on) and writes `DIR/shown.json`: the scene camera
       (`mjv_updateScene` on the frozen state, the viewer's own `cam` and `opt`), the 3D
       viewport (pixels, origin bottom left) and the robot's visible geoms (the world corners
       of their bounding boxes, m);
    2. waits for `DIR/shown.done` (the test's screenshot), hides the robot's geom groups in the
       viewer (`opt.geomgroup`), waits `SETTLE_S`, writes `DIR/hidden.json`;
    3. waits for `DIR/hidden.done`, shows the groups again, unfreezes.

    Each wait gives up after `WAIT_S`; the probe's own thread does the waiting, never the
    physics."""

    SETTLE_S = 0.5  # for the render thread to draw the frame after a change (software GL)
    WAIT_S = 60.0

    def __init__(self, viewer: SimViewer, out: Path, at_s: float):
        if not (math.isfinite(at_s) and at_s >= 0):
            raise ValueError(f"{PROBE_AT_ENV} must be a time >= 0 s, got {at_s!r}")
        self.viewer = viewer
        self.out = out
        self.at_s = at_s
        self.started = False
        self._cancel = threading.Event()
        self._thread: threading.Thread | None = None
        out.mkdir(parents=True, exist_ok=True)

    @classmethod
    def from_env(cls, viewer: SimViewer) -> ViewerProbe | None:
        out = os.environ.get(PROBE_ENV)
        if not out:
            return None
        text = os.environ.get(PROBE_AT_ENV, str(PROBE_AT_S))
        try:
            at_s = float(text)
        except ValueError:
            raise ValueError(f"{PROBE_AT_ENV} must be a time in seconds, got {text!r}") from None
        return cls(viewer, Path(out), at_s)

    def after_sync(self) -> None:
        """In the physics thread, under world.lock, right after a sync: start at the first
        frame at or after `at_s` (sim time), on a copy of the state just synced."""
        world = self.viewer.world
        if self.started or world.time_s < self.at_s:
            return
        self.started = True
        self.viewer.frozen = True
        state = mujoco.MjData(world.model)
        mujoco.mj_copyData(state, world.model, world.data)
        self._thread = threading.Thread(
            target=self._run, args=(state,), name="viewer-probe", daemon=True
        )
        self._thread.start()

    def cancel(self) -> None:
        self._cancel.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def _run(self, state: mujoco.MjData) -> None:
        handle, model = self.viewer.handle, self.viewer.world.model
        groups = _robot_groups(model)
        shown: dict[int, int] = {}  # the robot's groups' visibility before the probe hid them
        try:
            with handle.lock():
                cam, opt = copy.copy(handle.cam), copy.copy(handle.opt)
                vp = handle.viewport
                rect = [int(vp.left), int(vp.bottom), int(vp.width), int(vp.height)]
            facts = {
                "sim_time_s": float(state.time),
                "viewport": rect,  # left, bottom, width, height (pixels, origin bottom left)
                "camera": _scene_camera(model, state, cam, opt),
                "robot_geoms": _robot_geoms(model, state, opt),
                "robot_groups": groups,
            }
            if not self._settle():
                return
            self._write("shown.json", facts)
            if not self._wait_for("shown.done"):
                return
            with handle.lock():
                for g in groups:
                    shown[g] = int(handle.opt.geomgroup[g])
                    handle.opt.geomgroup[g] = 0
            if not self._settle():
                return
            self._write("hidden.json", {**facts, "hidden_groups": groups})
            self._wait_for("hidden.done")
        except Exception:
            log.exception("viewer probe failed")
        finally:
            if shown:
                with handle.lock():
                    for g, on in shown.items():
                        handle.opt.geomgroup[g] = on
            self.viewer.frozen = False

    def _settle(self) -> bool:
        return not self._cancel.wait(self.SETTLE_S)

    def _write(self, name: str, facts: dict) -> None:
        tmp = self.out / f".{name}.tmp"
        tmp.write_text(json.dumps(facts, indent=1) + "\n")
        tmp.replace(self.out / name)  # whole or absent: the test polls for it

    def _wait_for(self, name: str) -> bool:
        deadline = time.monotonic() + self.WAIT_S
        while time.monotonic() < deadline:
            if (self.out / name).exists():
                return True
            if self._cancel.wait(0.02):
                return False
        log.warning("viewer probe: no %s within %.0f s", name, self.WAIT_S)
        return False


def _robot_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """The geoms of the robot's body tree (everything under the base body)."""
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
    root = model.body_rootid[base]
    return np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)


def _robot_groups(model: mujoco.MjModel) -> list[int]:
    """The geom groups the robot's geoms are in (the terrain's are not among them)."""
    return sorted({int(g) for g in model.geom_group[_robot_geom_ids(model)]})


def _robot_geoms(model: mujoco.MjModel, state: mujoco.MjData, opt: mujoco.MjvOption) -> list:
    """The robot's geoms the viewer draws (their group shown): the world corners of each one's
    bounding box (8 x 3, m), rgba."""
    out = []
    for g in _robot_geom_ids(model):
        if not opt.geomgroup[model.geom_group[g]] or model.geom_rgba[g][3] == 0:
            continue
        centre, half = model.geom_aabb[g][:3], model.geom_aabb[g][3:]  # in the geom's frame
        signs = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)]) * 2 - 1
        corners = state.geom_xpos[g] + (centre + signs * half) @ state.geom_xmat[g].reshape(3, 3).T
        out.append(
            {
                "id": int(g),
                "corners_m": corners.round(6).tolist(),
                "rgba": [float(x) for x in model.geom_rgba[g]],
            }
        )
    return out


def _scene_camera(
    model: mujoco.MjModel, state: mujoco.MjData, cam: mujoco.MjvCamera, opt: mujoco.MjvOption
) -> dict:
    """The OpenGL camera the viewer renders `state` with (mono: both eyes averaged), as
    `mjv_updateScene` makes it from the viewer's `cam`: position (m), forward and up (unit),
    frustum (m at the near plane; width 0: from the viewport's aspect)."""
    scn = mujoco.MjvScene(model, maxgeom=1000)
    mujoco.mjv_updateScene(model, state, opt, None, cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
    c = mujoco.mjv_averageCamera(scn.camera[0], scn.camera[1])
    return {
        "pos": [float(x) for x in c.pos],
        "forward": [float(x) for x in c.forward],
        "up": [float(x) for x in c.up],
        "frustum_center": float(c.frustum_center),
        "frustum_width": float(c.frustum_width),
        "frustum_bottom": float(c.frustum_bottom),
        "frustum_top": float(c.frustum_top),
        "frustum_near": float(c.frustum_near),
        "orthographic": int(c.orthographic),
    }
