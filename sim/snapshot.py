"""Offscreen pictures of the simulated world: Daisy on its terrain, rendered by MuJoCo.

`render(model, qpos, view)` draws the world at a simulation state (the generalized positions a
`SimWorld` had at some instant, `capture(world)`) seen from a free camera (`View`), as an RGB
array; `three_quarter_view` aims one at the robot from behind on its left, above, so the body,
the legs and the terrain it walks onto are in the picture. Nothing here steps the physics: a
picture is taken from a copy of the state, on its own MjData.

Headless machines need MUJOCO_GL=egl in the environment before mujoco is first imported (the
entry points set it).

World frame as in sim/terrain.py: x forward (the walking direction), y left, z up, metres.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import mujoco
import numpy as np

from daisy_runtime.sim.model import BASE_BODY

WIDTH_PX = 800
HEIGHT_PX = 450


@dataclass(frozen=True)
class View:
    """A free camera: it looks at `lookat_m` (3,) (world frame, m) from `distance_m` away.

    azimuth_deg: MuJoCo's, the direction the camera looks in, about +z from +x (0: looking
    along +x, from behind the robot; -90: along -y, from its left). elevation_deg: below the
    horizon when negative (deg)."""

    lookat_m: tuple[float, float, float]
    distance_m: float = 2.4
    azimuth_deg: float = -50.0
    elevation_deg: float = -28.0


def three_quarter_view(body_xyz_m, ahead_m: float = 0.2) -> View:
    """The default `View` of a robot whose body origin is at body_xyz_m (3,) (world frame, m):
    from behind on its left (the robot walking along +x), 28 deg above, aimed `ahead_m` (m) in
    front of the body and 0.1 m below it, so the terrain it walks onto shares the picture."""
    x, y, z = (float(v) for v in body_xyz_m)
    return View((x + ahead_m, y, z - 0.1))


def capture(world) -> np.ndarray:
    """The state a picture needs of a `SimWorld` now: its qpos (nq,), copied (the free joint's
    [x, y, z, qw, qx, qy, qz] in the world frame, then the 18 joints in rad)."""
    with world.lock:
        return world.data.qpos.copy()


def foot_contacts(world) -> np.ndarray:
    """(6,) bool, legs 1..6: whether each foot touches anything now (its touch sensor, the
    ground truth the world scores touchdowns with; the controller never reads it)."""
    m, d = world.model, world.data
    names = [f"L{leg + 1}_touch" for leg in range(6)]
    adr = [m.sensor_adr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, n)] for n in names]
    with world.lock:
        return d.sensordata[adr] > 0.0


def robot_geom_groups(model: mujoco.MjModel) -> tuple[int, ...]:
    """The geom groups the robot's geoms are in (sim/model.py's classes): hiding them in
    `render` leaves the terrain alone in the picture."""
    return tuple(sorted({int(model.geom_group[g]) for g in np.flatnonzero(_robot_geoms(model))}))


def render(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    view: View,
    width: int = WIDTH_PX,
    height: int = HEIGHT_PX,
    hidden_groups: tuple[int, ...] = (),
) -> np.ndarray:
    """(height, width, 3) uint8 RGB picture of the world at `qpos` (`capture`) from `view`.

    Geoms are drawn as MuJoCo's viewer draws them by default (groups 0 to 2: the terrain and
    the robot's visual geoms), but for those in `hidden_groups`."""
    model, data = _posed(model, qpos, width, height)
    option = mujoco.MjvOption()
    for group in hidden_groups:
        option.geomgroup[group] = 0
    renderer = mujoco.Renderer(model, height, width)
    try:
        renderer.update_scene(data, camera=_camera(view), scene_option=option)
        return renderer.render().copy()
    finally:
        renderer.close()


def robot_mask(
    model: mujoco.MjModel,
    qpos: np.ndarray,
    view: View,
    width: int = WIDTH_PX,
    height: int = HEIGHT_PX,
) -> np.ndarray:
    """(height, width) bool: the pixels of `render(model, qpos, view, width, height)` that show
    one of the robot's geoms (a segmentation render of the same scene)."""
    model, data = _posed(model, qpos, width, height)
    renderer = mujoco.Renderer(model, height, width)
    try:
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=_camera(view))
        seg = renderer.render()
    finally:
        renderer.close()
    ids, types = seg[..., 0], seg[..., 1]
    robot = np.flatnonzero(_robot_geoms(model))
    return (types == mujoco.mjtObj.mjOBJ_GEOM) & np.isin(ids, robot)


def _robot_geoms(model: mujoco.MjModel) -> np.ndarray:
    """(ngeom,) bool: the geoms of the robot's kinematic tree (rooted at its base body)."""
    base = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BASE_BODY)
    return model.body_rootid[model.geom_bodyid] == base


def _posed(model: mujoco.MjModel, qpos: np.ndarray, width: int, height: int):
    """A copy of `model` whose offscreen buffer holds width x height pixels (the scene file
    asks for 640 x 480) and a fresh MjData at qpos, its positions computed."""
    model = copy.deepcopy(model)  # the caller's model keeps its own buffer size
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    return model, data


def _camera(view: View) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = view.lookat_m
    cam.distance = view.distance_m
    cam.azimuth = view.azimuth_deg
    cam.elevation = view.elevation_deg
    return cam
