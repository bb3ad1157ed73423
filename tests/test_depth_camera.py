"""The simulated depth camera: frames, intrinsics, range gate, noise and the two back ends."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: headless rendering

import dataclasses  # noqa: E402
import importlib  # noqa: E402
import math  # noqa: E402

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from daisy_runtime.drivers.interface import DepthFrame  # noqa: E402
from daisy_runtime.perception.depth import camera_points  # noqa: E402
from daisy_runtime.sim.depth_camera import (  # noqa: E402
    DepthCameraSpec,
    RayCastDepth,
    RendererDepth,
    camera_pose,
    optical_from_mujoco_camera,
)


def _use_egl_if_glfw_headless() -> None:
    """Another test module may have imported mujoco before MUJOCO_GL was set, so MuJoCo picked
    GLFW, which cannot work without a display. No GL context exists yet (GLFW never gets one
    here), so re-selecting the backend is safe. The clean fix is MUJOCO_GL in conftest.py."""
    from mujoco.rendering.classic import gl_context

    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    glfw = (getattr(gl_context.GLContext, "__module__", "") or "").startswith("mujoco.glfw")
    if headless and glfw and os.environ["MUJOCO_GL"] == "egl":
        importlib.reload(gl_context)


_use_egl_if_glfw_headless()

CAM_HEIGHT = 0.6
PITCH = 0.2  # rad, nose down
# (centre x, y, half sizes x, y, z) of the two boxes standing on the ground
BOXES = [((1.2, 0.25), (0.15, 0.15, 0.10)), ((1.8, -0.45), (0.25, 0.25, 0.15))]
SPEC = DepthCameraSpec.d435i()  # 89 x 52 px


def scene_xml(
    boxes: bool = True, visor_m: float | None = None, fovy: float = 58.0, group3: bool = False
) -> str:
    """Ground plane, the boxes, and a camera on a free body at CAM_HEIGHT pitched down by PITCH.

    The MuJoCo camera looks along the body's +x (xyaxes: image right = body -y, up = body +z).
    `visor_m` puts a thin box on the camera body that far in front of the lens; `group3` adds a
    box in geom group 3 (invisible to the camera) in the middle of the view.
    """
    geoms = ""
    if boxes:
        for (x, y), (hx, hy, hz) in BOXES:
            geoms += f'<geom type="box" pos="{x} {y} {hz}" size="{hx} {hy} {hz}"/>\n'
    if group3:
        geoms += '<geom type="box" group="3" pos="1.0 0 0.2" size="0.2 0.3 0.2"/>\n'
    visor = ""
    if visor_m is not None:
        hy, hz = 0.25 * visor_m, 0.2 * visor_m  # covers about +-14 x 11 deg
        visor = f'<geom type="box" pos="{visor_m + 0.01} 0 0" size="0.01 {hy} {hz}"/>'
    return f"""
<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <geom name="ground" type="plane" size="10 10 0.1"/>
    {geoms}
    <body name="cam_body" pos="0 0 {CAM_HEIGHT}" euler="0 {PITCH} 0">
      <freejoint/>
      <inertial pos="0 0 0" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
      <camera name="depth" xyaxes="0 -1 0 0 0 1" fovy="{fovy}"/>
      {visor}
    </body>
  </worldbody>
</mujoco>"""


def make(**kwargs) -> tuple[mujoco.MjModel, mujoco.MjData]:
    model = mujoco.MjModel.from_xml_string(scene_xml(**kwargs))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def expected_pose() -> np.ndarray:
    """World from optical for the known camera: z forward pitched down, x right = world -y."""
    c, s = math.cos(PITCH), math.sin(PITCH)
    pose = np.eye(4)
    pose[:3, 0] = (0.0, -1.0, 0.0)  # x right
    pose[:3, 1] = (-s, 0.0, -c)  # y down (z cross x)
    pose[:3, 2] = (c, 0.0, -s)  # z forward
    pose[:3, 3] = (0.0, 0.0, CAM_HEIGHT)
    return pose


def plane_depth(spec: DepthCameraSpec) -> np.ndarray:
    """Analytic z-depth of the ground z = 0 for the known pose (inf above the horizon)."""
    k = spec.intrinsics()
    v, u = np.mgrid[0 : spec.height, 0 : spec.width]
    rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
    pose = expected_pose()
    down = (rays @ pose[:3, :3].T)[..., 2]  # world z per metre of depth
    with np.errstate(divide="ignore"):
        return np.where(down < 0, -CAM_HEIGHT / down, np.inf)


def gate(depth: np.ndarray, spec: DepthCameraSpec) -> np.ndarray:
    return np.where((depth >= spec.range_min_m) & (depth <= spec.range_max_m), depth, 0.0)


def world_points(depth: np.ndarray, spec: DepthCameraSpec, pose: np.ndarray) -> np.ndarray:
    frame = DepthFrame(depth, spec.intrinsics(), np.eye(4), 0.0)
    return camera_points(frame) @ pose[:3, :3].T + pose[:3, 3]


@pytest.fixture(scope="module")
def renderer_factory():
    made = []

    def factory(model, spec=SPEC):
        try:
            r = RendererDepth(model, "depth", spec)
        except (ImportError, RuntimeError, mujoco.FatalError) as exc:  # no OpenGL here
            pytest.skip(f"no offscreen OpenGL context: {exc}")
        made.append(r)
        return r

    yield factory
    for r in made:
        r.close()


# --- spec and frames ------------------------------------------------------------------------------


def test_d435i_spec_square_pixels_and_fov():
    k = SPEC.intrinsics()
    assert (SPEC.width, SPEC.height) == (89, 52)
    assert k.fx == pytest.approx(k.fy, rel=1e-12)
    assert SPEC.fov_deg[1] == 58.0 and abs(SPEC.fov_deg[0] - 87.0) < 0.1
    assert (k.cx, k.cy) == (44.0, 25.5)
    # the outermost pixel edges subtend exactly the field of view
    assert math.degrees(2 * math.atan((k.width / 2) / k.fx)) == pytest.approx(SPEC.fov_deg[0])
    assert math.degrees(2 * math.atan((k.height / 2) / k.fy)) == pytest.approx(58.0)
    big = DepthCameraSpec.d435i(height=104)
    assert (big.width, big.height) == (178, 104)


def test_optical_frame_and_camera_pose():
    r = optical_from_mujoco_camera()
    # MuJoCo camera: looks along -z, +y up; optical: z forward, y down, x right
    np.testing.assert_array_equal(r @ [0, 0, -1], [0, 0, 1])
    np.testing.assert_array_equal(r @ [0, 1, 0], [0, -1, 0])
    np.testing.assert_array_equal(r @ [1, 0, 0], [1, 0, 0])
    assert np.linalg.det(r) == pytest.approx(1.0)
    model, data = make()
    np.testing.assert_allclose(camera_pose(model, data, "depth"), expected_pose(), atol=1e-12)


def test_camera_fovy_must_match_spec():
    model, _ = make(fovy=45.0)
    with pytest.raises(ValueError, match="fovy"):
        RayCastDepth(model, "depth", SPEC)
    with pytest.raises(ValueError, match="no camera"):
        RayCastDepth(model, "nope", SPEC)


# --- 1. ray-cast ground --------------------------------------------------------------------------


def test_raycast_ground_matches_analytic_plane():
    model, data = make(boxes=False)
    depth = RayCastDepth(model, "depth", SPEC).render(data)
    assert depth.shape == (SPEC.height, SPEC.width) and depth.dtype == np.float32
    expected = gate(plane_depth(SPEC), SPEC)
    valid = expected > 0
    assert 0.3 < valid.mean() < 0.7  # the far ground and the sky are gated out
    np.testing.assert_array_equal(depth > 0, valid)
    # float32 output: compare against float32 rounding of the analytic depth
    np.testing.assert_allclose(depth[valid], expected[valid].astype(np.float32), rtol=0, atol=1e-6)
    # the bottom row is nearer than the centre (looking down at the ground)
    assert depth[-1, SPEC.width // 2] < depth[SPEC.height * 3 // 4, SPEC.width // 2]


# --- 2. ray caster vs renderer -------------------------------------------------------------------


def test_raycast_and_renderer_agree(renderer_factory):
    model, data = make()
    ray = RayCastDepth(model, "depth", SPEC).render(data)
    ren = renderer_factory(model).render(data)
    assert ren.shape == ray.shape and ren.dtype == np.float32
    both = (ray > 0) & (ren > 0)
    assert both.sum() > 0.3 * ray.size
    assert np.mean((ray > 0) == (ren > 0)) > 0.99  # same valid pixels (edges may differ)
    diff = np.abs(ray - ren)[both]
    assert np.median(diff) < 0.005
    assert np.percentile(diff, 95) < 0.02
    # the renderer also sees the boxes: on box pixels the depth is nearer than the ground
    assert np.sum(ren[both] < gate(plane_depth(SPEC), SPEC)[both] - 0.05) > 50


# --- 3. deprojection into the world --------------------------------------------------------------


def _footprint(points: np.ndarray, margin: float) -> list[np.ndarray]:
    """Per box: points whose xy is inside its footprint shrunk by `margin`."""
    return [
        (np.abs(points[:, 0] - x) < hx - margin) & (np.abs(points[:, 1] - y) < hy - margin)
        for (x, y), (hx, hy, _) in BOXES
    ]


@pytest.mark.parametrize("backend", ["raycast", "renderer"])
def test_deprojected_points_lie_on_ground_and_box_tops(backend, renderer_factory):
    model, data = make()
    if backend == "raycast":
        depth, tol = RayCastDepth(model, "depth", SPEC).render(data), 1e-3
    else:
        depth, tol = renderer_factory(model).render(data), 1e-3
    pts = world_points(depth, SPEC, camera_pose(model, data, "depth"))
    inside = _footprint(pts, margin=0.01)
    outside = ~_footprint(pts, margin=-0.01)[0] & ~_footprint(pts, margin=-0.01)[1]
    assert outside.sum() > 500
    np.testing.assert_allclose(pts[outside, 2], 0.0, atol=tol)
    for box, (_, (_, _, hz)) in zip(inside, BOXES, strict=True):
        assert box.sum() > 10
        np.testing.assert_allclose(pts[box, 2], 2 * hz, atol=tol)


# --- 4. range gate and noise ---------------------------------------------------------------------


def test_range_gating_near_and_far():
    model, data = make(visor_m=0.15)  # a visor 0.15 m in front of the lens: closer than 0.3
    wide = dataclasses.replace(SPEC, range_min_m=0.05, range_max_m=50.0)
    full = RayCastDepth(model, "depth", wide).render(data)
    gated = RayCastDepth(model, "depth", SPEC).render(data)
    near = (full > 0) & (full < SPEC.range_min_m)
    far = full > SPEC.range_max_m
    assert near.sum() > 100 and far.sum() > 100
    np.testing.assert_allclose(full[near], 0.15, atol=1e-6)  # the visor's face is square on
    assert np.all(gated[near | far] == 0)
    keep = ~(near | far) & (full > 0)
    np.testing.assert_array_equal(gated[keep], full[keep])
    valid = gated[gated > 0]
    assert valid.min() >= SPEC.range_min_m and valid.max() <= SPEC.range_max_m
    noisy = RayCastDepth(model, "depth", dataclasses.replace(SPEC, noise_sigma_at_1m_m=0.05))
    for seed in range(5):  # the gate also holds after the noise
        out = noisy.render(data, np.random.default_rng(seed))
        v = out[out > 0]
        assert v.min() >= SPEC.range_min_m and v.max() <= SPEC.range_max_m


def test_noise_grows_with_depth_squared():
    model, data = make(boxes=False)
    sigma1 = 0.01
    spec = dataclasses.replace(SPEC, noise_sigma_at_1m_m=sigma1)
    cam = RayCastDepth(model, "depth", spec)
    truth = cam.render(data).astype(np.float64)
    rng = np.random.default_rng(1234)
    frames = np.stack([cam.render(data, rng) for _ in range(40)]).astype(np.float64)
    # noise only on valid pixels: the invalid ones stay 0
    assert np.all(frames[:, truth == 0] == 0)
    err = frames - truth
    near = (np.abs(truth - 1.0) < 0.1) & np.all(frames > 0, axis=0)
    far = (np.abs(truth - 2.0) < 0.1) & np.all(frames > 0, axis=0)
    assert near.sum() > 20 and far.sum() > 20
    std1, std2 = err[:, near].std(), err[:, far].std()
    assert std1 == pytest.approx(sigma1, rel=0.15)
    assert std2 / std1 == pytest.approx(4.0, rel=0.2)
    assert abs(err[:, near].mean()) < 0.2 * std1  # zero mean
    # deterministic per seed, different across seeds
    a = cam.render(data, np.random.default_rng(7))
    np.testing.assert_array_equal(a, cam.render(data, np.random.default_rng(7)))
    assert not np.array_equal(a, cam.render(data, np.random.default_rng(8)))


# --- 5. exclude_body -----------------------------------------------------------------------------


def test_exclude_body_hides_the_cameras_own_body():
    model, data = make(visor_m=0.5)  # the visor is in range: seen unless excluded
    plain_model, plain_data = make()
    seen = RayCastDepth(model, "depth", SPEC).render(data)
    hidden = RayCastDepth(model, "depth", SPEC, exclude_body="cam_body").render(data)
    plain = RayCastDepth(plain_model, "depth", SPEC).render(plain_data)
    visor = np.isclose(seen, 0.5, atol=1e-5)
    assert visor.sum() > 100
    np.testing.assert_array_equal(hidden, plain)  # as if the visor were not there
    assert np.all(np.abs(hidden[visor] - 0.5) > 0.1)
    with pytest.raises(ValueError, match="no body"):
        RayCastDepth(model, "depth", SPEC, exclude_body="nope")


def test_only_geom_groups_0_to_2_are_seen(renderer_factory):
    model, data = make(group3=True)
    plain_model, plain_data = make()
    plain = RayCastDepth(plain_model, "depth", SPEC).render(plain_data)
    np.testing.assert_array_equal(RayCastDepth(model, "depth", SPEC).render(data), plain)
    ren = renderer_factory(model).render(data)
    np.testing.assert_allclose(ren, plain, atol=1e-4)
    model.geom_group[model.geom_group == 3] = 2  # the same box in a visible group is seen
    assert np.sum(RayCastDepth(model, "depth", SPEC).render(data) != plain) > 100


def test_a_split_cast_gives_the_single_casts_image_and_raises_the_workers_error():
    model, data = make(visor_m=0.5)  # ground, boxes and the camera's own visor: several geoms
    split = RayCastDepth(model, "depth", SPEC, exclude_body="cam_body", split=True)
    single = RayCastDepth(model, "depth", SPEC, exclude_body="cam_body", split=False)
    images = []
    for k in range(3):  # the worker thread serves frame after frame, each scene another
        model.geom_pos[1:, 0] += 0.05 * k  # every geom but the ground moves
        mujoco.mj_forward(model, data)
        images.append(split.render(data))
        np.testing.assert_array_equal(images[-1], single.render(data))
        np.testing.assert_array_equal(split.geomid, single.geomid)
    assert not np.array_equal(images[0], images[2])  # the frames compared are not one frame
    assert (single.geomid >= 0).mean() > 0.3
    # four rays, directions for three: the first half (two) is whole, the worker's is short,
    # so only the worker's cast fails, and its error is raised in the caller's thread
    short = np.tile([0.0, 0.0, -1.0], 3)
    with pytest.raises(Exception, match="vec"):
        split._split.cast(data, np.zeros(3), short, np.ones(6, np.uint8), 1, -1, *split_buffers(4))
    np.testing.assert_array_equal(split.render(data), single.render(data))  # still serving


def split_buffers(n: int) -> tuple:
    return np.empty(n, np.int32), np.empty(n), n, 10.0
