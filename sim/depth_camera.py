"""A simulated Intel RealSense D435i depth camera for a MuJoCo model.

Two back ends with one output contract:

- `RayCastDepth`: one vectorised `mujoco.mj_multiRay` per frame (split over two threads on a
  machine with two cores), no OpenGL needed.
- `RendererDepth`: MuJoCo's offscreen renderer (`mujoco.Renderer` with depth rendering). Needs
  an OpenGL context; headless, set ``MUJOCO_GL=egl`` (or ``osmesa``) before `mujoco` is first
  imported in the process.

Output: a (height, width) float32 image of depth in metres along the optical axis (the z of
the point in the optical frame, not the ray length); 0 where there is no return (no surface,
or the measured depth is outside [range_min_m, range_max_m]). Row 0 is the top of the image.
It is meant for `drivers.interface.DepthFrame` with `DepthCameraSpec.intrinsics()`.

Frames:

- MuJoCo camera frame (``data.cam_xmat`` columns): x right, y up, looks along -z.
- Optical frame (RealSense): x right, y down, z forward. ``v_opt = R @ v_cam`` with
  ``R = optical_from_mujoco_camera() = diag(1, -1, -1)``.
- `camera_pose` gives the (4, 4) world-from-optical transform from ``data.cam_xpos`` and
  ``data.cam_xmat``, so it needs ``mj_forward`` (or ``mj_kinematics`` + ``mj_camlight``) to have
  run for the current state.

Intrinsics are a pinhole with pixel centres at integer coordinates: fx = (w/2)/tan(hfov/2),
fy = (h/2)/tan(vfov/2), cx = (w-1)/2, cy = (h-1)/2. MuJoCo renders with square pixels from the
camera's ``fovy``, so the model camera must have ``fovy`` equal to the spec's vertical fov
(both back ends check it) and, for the renderer, fx must equal fy. `DepthCameraSpec.d435i`
keeps the D435i's vertical 58 deg exactly, rounds the width to the nearest pixel giving a
horizontal fov of 87 deg with square pixels, and stores the horizontal fov that this rounded
width really has (89 x 52 px -> 86.985 deg), so fx == fy.

Visibility: both back ends see geom groups 0-2 (MuJoCo's default visible groups); groups 3-5
are invisible to the camera. The ray caster can also ignore one body (`exclude_body`, e.g. the
robot body carrying the camera); as with `mj_ray`, only the geoms of that body itself are
excluded, not those of its children. The renderer draws no sites, tendons or rangefinder rays.

Noise: Gaussian, sigma(z) = noise_sigma_at_1m_m * z**2 (stereo error grows with z^2), drawn
from the `rng` given to `render` (none without one), only on pixels with a valid return. The
range gate is applied after the noise, so every output pixel is 0 or inside the range.

Realistic (`sim.sensors: realistic`, `RayCastDepth(realism=...)`): the ray cast is the true
depth, rendered from the nominal mount moved by `mount_offset` (the seed's calibration error,
`depth_artefacts.draw_mount_offset`), and `depth_artefacts.realistic_depth` turns it into the
D435i's image (stereo shadows, flying pixels, z^2 noise from the stereo geometry instead of
`noise_sigma_at_1m_m`, holes, 1 mm steps, MinZ). `camera_pose` and the world's
`body_from_camera` stay the nominal mount's: the controller never sees the offsets.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from daisy_runtime.drivers.interface import CameraIntrinsics
from daisy_runtime.sim.depth_artefacts import (
    StereoModel,
    mount_transform,
    realistic_depth,
    stereo_model,
)
from daisy_runtime.sim.ray_cast import SplitRayCast

if TYPE_CHECKING:
    from daisy_runtime.config.sim_depth import DepthRealism

GEOM_GROUPS = np.array([1, 1, 1, 0, 0, 0], dtype=np.uint8)  # geom groups the camera sees


@dataclass(frozen=True)
class DepthCameraSpec:
    width: int  # pixels
    height: int
    fov_deg: tuple[float, float]  # (horizontal, vertical) full field of view
    range_min_m: float
    range_max_m: float
    noise_sigma_at_1m_m: float  # depth noise std at 1 m; sigma(z) = this * z**2

    @classmethod
    def d435i(
        cls,
        height: int = 52,
        noise_sigma_at_1m_m: float = 0.0036,
        range_min_m: float = 0.3,
        range_max_m: float = 3.0,
    ) -> DepthCameraSpec:
        """The D435i's 87 x 58 deg depth fov with square pixels (see the module docstring).

        The default noise is the stereo RMS error d^2 * subpixel / (f * baseline) at 1 m for
        subpixel 0.08, baseline 50 mm and f = 447 px (848 px wide, 87 deg).
        """
        t = math.tan(math.radians(58.0) / 2)
        width = round(height * math.tan(math.radians(87.0) / 2) / t)
        hfov = math.degrees(2 * math.atan(width / height * t))
        return cls(width, height, (hfov, 58.0), range_min_m, range_max_m, noise_sigma_at_1m_m)

    def intrinsics(self) -> CameraIntrinsics:
        w, h = self.width, self.height
        fx = (w / 2) / math.tan(math.radians(self.fov_deg[0]) / 2)
        fy = (h / 2) / math.tan(math.radians(self.fov_deg[1]) / 2)
        return CameraIntrinsics(w, h, fx, fy, (w - 1) / 2, (h - 1) / 2)


def optical_from_mujoco_camera() -> np.ndarray:
    """(3, 3) rotation taking MuJoCo camera-frame vectors to the optical frame (its own inverse)."""
    return np.diag([1.0, -1.0, -1.0])


def _camera_id(model: mujoco.MjModel, camera: str | int) -> int:
    if isinstance(camera, str):
        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cid < 0:
            raise ValueError(f"no camera named {camera!r} in the model")
        return cid
    if not 0 <= camera < model.ncam:
        raise ValueError(f"camera id {camera} out of range [0, {model.ncam})")
    return int(camera)


def camera_pose(model: mujoco.MjModel, data: mujoco.MjData, camera_name: str | int) -> np.ndarray:
    """(4, 4) world-from-optical transform of the camera for the state in `data`."""
    cid = _camera_id(model, camera_name)
    pose = np.eye(4)
    pose[:3, :3] = data.cam_xmat[cid].reshape(3, 3) @ optical_from_mujoco_camera()
    pose[:3, 3] = data.cam_xpos[cid]
    return pose


def _check_camera(model: mujoco.MjModel, cid: int, spec: DepthCameraSpec) -> None:
    if model.cam_projection[cid] != 0 or np.any(model.cam_sensorsize[cid] > 0):
        raise ValueError("the camera must be a perspective camera defined by fovy (no sensorsize)")
    if abs(model.cam_fovy[cid] - spec.fov_deg[1]) > 1e-6:
        raise ValueError(
            f"camera fovy {model.cam_fovy[cid]} deg != spec vertical fov {spec.fov_deg[1]} deg"
        )


def _finish(
    depth: np.ndarray, spec: DepthCameraSpec, rng: np.random.Generator | None
) -> np.ndarray:
    """Range gate, add noise on valid pixels, gate again; float64 in, float32 out."""
    valid = (depth >= spec.range_min_m) & (depth <= spec.range_max_m)
    out = np.where(valid, depth, 0.0)
    if rng is not None and spec.noise_sigma_at_1m_m > 0:
        z = out[valid]
        out[valid] = z + rng.standard_normal(z.shape) * (spec.noise_sigma_at_1m_m * z**2)
        out[(out < spec.range_min_m) | (out > spec.range_max_m)] = 0.0
    return out.astype(np.float32)


class RayCastDepth:
    """Depth by `mujoco.mj_multiRay` from the camera position (no OpenGL needed).

    Unit rays through the pixel centres are precomputed in the optical frame; each `render`
    rotates them to the world (one matrix product) and casts them all with one mj_multiRay.
    After `render`, `geomid` (height, width) holds the geom each ray hit (-1: none; before the
    range gate).

    `realism` (None: the ideal camera above): the D435i's artefacts (module docstring), with
    the rays cast from the mount moved by `mount_offset` ((3,) m optical frame, pitch rad nose
    down; None: none).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera_name: str,
        spec: DepthCameraSpec,
        exclude_body: str | None = None,
        realism: DepthRealism | None = None,
        mount_offset: tuple[np.ndarray, float] | None = None,
        split: bool | None = None,
    ):
        """split: cast each frame's rays on two threads (`sim/ray_cast.py`; default: when the
        machine has two cores or more); the image is the same either way."""
        self.model, self.spec = model, spec
        if split is None:
            split = (os.cpu_count() or 1) >= 2
        self._split = SplitRayCast(model) if split else None
        self.realism = realism
        self.mount_offset = mount_offset
        self._cid = _camera_id(model, camera_name)
        _check_camera(model, self._cid, spec)
        self._exclude = -1
        if exclude_body is not None:
            self._exclude = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, exclude_body)
            if self._exclude < 0:
                raise ValueError(f"no body named {exclude_body!r} in the model")
        k = spec.intrinsics()
        v, u = np.mgrid[0 : spec.height, 0 : spec.width]
        rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
        rays = rays.reshape(-1, 3)
        self._dirs = rays / np.linalg.norm(rays, axis=1, keepdims=True)  # unit, optical frame
        self._zcomp = self._dirs[:, 2].copy()  # ray length -> depth along the optical axis
        self._cutoff = spec.range_max_m / self._zcomp.min() * 1.01
        n = self._dirs.shape[0]
        self._geomid = np.empty(n, dtype=np.int32)
        self._dist = np.empty(n, dtype=np.float64)
        self.geomid = np.full((spec.height, spec.width), -1, dtype=np.int32)  # last hit geoms
        self._stereo: StereoModel | None = None
        self._mount: tuple[np.ndarray, np.ndarray] | None = None
        if realism is not None:
            self._stereo = stereo_model(
                realism, spec.width, k.fx, spec.range_min_m, spec.range_max_m
            )
            if mount_offset is not None:
                self._mount = mount_transform(mount_offset)

    def render(self, data: mujoco.MjData, rng: np.random.Generator | None = None) -> np.ndarray:
        cid = self._cid
        rot = data.cam_xmat[cid].reshape(3, 3) @ optical_from_mujoco_camera()
        pnt = np.array(data.cam_xpos[cid], dtype=np.float64)
        if self._mount is not None:
            pnt = pnt + rot @ self._mount[1]
            rot = rot @ self._mount[0]
        vec = (self._dirs @ rot.T).ravel()
        hits, n = (self._geomid, self._dist), self._zcomp.size
        if self._split is not None:
            self._split.cast(data, pnt, vec, GEOM_GROUPS, 1, self._exclude, *hits, n, self._cutoff)
        else:
            mujoco.mj_multiRay(
                self.model,
                data,
                pnt,
                vec,
                GEOM_GROUPS,
                1,
                self._exclude,
                *hits,
                None,
                n,
                self._cutoff,
            )
        depth = np.where(self._geomid >= 0, self._dist * self._zcomp, 0.0)
        self.geomid = self._geomid.reshape(self.spec.height, self.spec.width).copy()
        depth = depth.reshape(self.spec.height, self.spec.width)
        if self._stereo is not None:
            return realistic_depth(depth, self._stereo, rng)
        return _finish(depth, self.spec, rng)


def _check_gl_backend() -> None:
    """Raise instead of letting GLFW abort the process when there is no display."""
    from mujoco.rendering.classic import gl_context

    backend = getattr(gl_context.GLContext, "__module__", "") or ""
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if sys.platform.startswith("linux") and backend.startswith("mujoco.glfw") and headless:
        raise RuntimeError(
            "MuJoCo chose the GLFW backend but there is no display: set MUJOCO_GL=egl "
            "(or osmesa) before mujoco is first imported"
        )


class RendererDepth:
    """Depth by MuJoCo's offscreen renderer; needs MUJOCO_GL=egl (or osmesa) headless.

    `mujoco.Renderer` in depth mode already returns linear depth along the optical axis in
    metres (it undoes the OpenGL perspective mapping, MuJoCo 3 and 4); pixels with no geom get
    the far clipping distance, which the range gate turns into 0. The clipping planes
    (``visual/map znear, zfar`` times ``statistic extent``) must lie outside the range.
    """

    def __init__(self, model: mujoco.MjModel, camera_name: str, spec: DepthCameraSpec):
        self.model, self.spec = model, spec
        self._cid = _camera_id(model, camera_name)
        _check_camera(model, self._cid, spec)
        k = spec.intrinsics()
        if abs(k.fx - k.fy) > 1e-6 * k.fy:
            raise ValueError(
                f"the renderer needs square pixels: fx {k.fx:.4f} != fy {k.fy:.4f} "
                "(use DepthCameraSpec.d435i or a width/height matching the fov)"
            )
        near = model.vis.map.znear * model.stat.extent
        far = model.vis.map.zfar * model.stat.extent
        if not near < spec.range_min_m or not far > spec.range_max_m:
            raise ValueError(
                f"clipping planes [{near:.3f}, {far:.3f}] m must enclose the range "
                f"[{spec.range_min_m}, {spec.range_max_m}] m (visual/map znear, zfar)"
            )
        self._option = mujoco.MjvOption()
        self._option.geomgroup[:] = GEOM_GROUPS
        self._option.sitegroup[:] = 0
        self._option.flags[mujoco.mjtVisFlag.mjVIS_TENDON] = 0
        self._option.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = 0
        _check_gl_backend()
        self._renderer = mujoco.Renderer(model, spec.height, spec.width)
        self._renderer.enable_depth_rendering()

    def render(self, data: mujoco.MjData, rng: np.random.Generator | None = None) -> np.ndarray:
        self._renderer.update_scene(data, camera=self._cid, scene_option=self._option)
        depth = self._renderer.render().astype(np.float64)
        return _finish(depth, self.spec, rng)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> RendererDepth:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
