"""The simulated D435i's artefacts with `sim.sensors: realistic`, each checked for its size:
stereo shadows and the left band against the stereo geometry, 1 mm steps, MinZ, the z^2 noise,
holes and flying pixels at their rates, the per-seed mount error; `ideal` unchanged."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from daisy_runtime.config import Scenario, load_scenario
from daisy_runtime.config.schema import Simulation
from daisy_runtime.config.sim_depth import DepthRealism
from daisy_runtime.sim import depth_artefacts as art
from daisy_runtime.sim.depth_camera import DepthCameraSpec, RayCastDepth, camera_pose
from daisy_runtime.sim.launch import depth_spec, make_sim, make_world
from daisy_runtime.sim.model import BASE_BODY, CAMERA

from .conftest import CONFIGS, ideal

B = 0.0499  # the D435i's baseline (DepthRealism's default)
# only the deterministic artefacts (no rng is given to these renders anyway)
GEOMETRY_ONLY = DepthRealism(subpixel_px=0.0, flying_fraction=0.0, hole_fraction=0.0)


def scene(
    items: str, cam_z: float = 0.5, pitch: float = 0.0
) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """`items` (geoms) and a camera at (0, 0, cam_z) looking along +x pitched down by `pitch`
    (image right = world -y, as in test_depth_camera)."""
    xml = f"""
<mujoco>
  <worldbody>
    {items}
    <body name="cam_body" pos="0 0 {cam_z}" euler="0 {pitch} 0">
      <camera name="depth" xyaxes="0 -1 0 0 0 1" fovy="58"/>
    </body>
  </worldbody>
</mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def wall(x: float) -> str:
    """A wall facing the camera at distance x filling the whole view."""
    return f'<geom type="box" pos="{x + 0.05} 0 0.5" size="0.05 50 50"/>'


def realistic(scenario: Scenario) -> Scenario:
    return scenario.model_copy(
        update={"sim": scenario.sim.model_copy(update={"sensors": "realistic"})}
    )


@pytest.fixture(scope="module")
def obstacles() -> Scenario:
    return load_scenario(CONFIGS / "obstacles.yaml")


# --- stereo geometry: the occlusion shadow and the left band --------------------------------------


def test_shadow_and_left_band_widths_match_the_stereo_geometry():
    """A box face at 0.4 m covering the image's right half, a wall at 1.0 m behind: no depth
    in a band f*B/z_wall wide at the left edge and f*B*(1/z_near - 1/z_far) left of the box."""
    z_near, z_far = 0.4, 1.0
    box = f'<geom type="box" pos="{z_near + 0.05} -1 0.5" size="0.05 1 2"/>'  # y in [-2, 0]
    model, data = scene(wall(z_far) + box)
    spec = DepthCameraSpec.d435i(height=240, range_min_m=0.1)  # f = 217 px: bands of 10+ px
    ideal = RayCastDepth(model, "depth", spec).render(data)
    depth = RayCastDepth(model, "depth", spec, realism=GEOMETRY_ONLY).render(data)
    fb = spec.intrinsics().fx * B
    row = spec.height // 2
    truth, got = ideal[row], depth[row]
    edge = int(np.argmax(np.isclose(truth, z_near, atol=1e-3)))  # first box column
    assert np.allclose(truth[edge:], z_near, atol=1e-3) and np.allclose(
        truth[:edge], z_far, atol=0.05
    )
    lost = (got == 0) & (truth > 0)
    band = int(np.argmax(~lost))  # invalid run from the left edge
    shadow = int(lost[:edge].sum()) - band
    assert np.all(lost[edge - shadow : edge])  # the shadow touches the box
    assert band == pytest.approx(fb / z_far, rel=0.2)
    assert shadow == pytest.approx(fb * (1 / z_near - 1 / z_far), rel=0.2)
    assert not lost[edge:].any()  # the near surface itself is seen
    # the same in every row, and elsewhere the depth is the true one to the 1 mm step
    assert np.all((depth == 0) == ((depth == 0)[row]))
    ok = depth > 0
    assert np.all(np.abs(depth[ok] - ideal[ok]) <= 0.0005 + 1e-6)


def test_stereo_invalid_on_a_synthetic_step():
    """The pure function: a step from 2 m to 0.5 m at column 100 of a 400 px row."""
    fb = 20.0
    z = np.full((3, 400), 2.0)
    z[:, 100:] = 0.5
    lost = art.stereo_invalid(z, fb)
    assert lost[0, :10].all() and not lost[0, 10:70].any()  # f*B/2 m = 10 px
    assert lost[0, 70:100].sum() == 30  # f*B*(1/0.5 - 1/2) = 30 px
    assert not lost[0, 100:].any()
    z[:, :] = 0.0  # no return hides nothing and is not flagged
    assert not art.stereo_invalid(z, fb).any()


# --- quantisation and minimum range ---------------------------------------------------------------


def test_depth_comes_in_steps_of_exactly_1_mm():
    model, data = scene('<geom type="plane" size="20 20 0.1"/>', cam_z=0.6, pitch=0.3)
    spec = DepthCameraSpec.d435i()
    cam = RayCastDepth(model, "depth", spec, realism=DepthRealism())
    depth = cam.render(data, np.random.default_rng(5)).astype(np.float64)
    z = depth[depth > 0]
    assert z.size > 1000
    mm = z * 1000.0
    assert np.max(np.abs(mm - np.rint(mm))) < 1e-3  # whole millimetres (float32 round-off)
    steps = np.diff(np.unique(np.rint(mm)))
    assert steps.min() == 1.0  # the noisy floor fills neighbouring millimetres
    # the pure function: any value to the nearest whole unit
    q = art.quantise(np.array([0.0, 0.4994, 0.4996, 1.23456]), 0.001)
    np.testing.assert_allclose(q, [0.0, 0.499, 0.5, 1.235], atol=1e-12)


def test_nothing_below_the_minimum_range():
    """MinZ = f*B/126: at the 424 wide stream's f (224 px) 89 mm, above this camera's 20 mm
    range_min; rows of depth from 20 to 300 mm: no depth below MinZ, all of it above (but for
    the left band)."""
    spec = DepthCameraSpec.d435i(range_min_m=0.02)
    fx = spec.intrinsics().fx
    realism = DepthRealism(stereo_width_px=424)
    model = art.stereo_model(realism, spec.width, fx, spec.range_min_m, spec.range_max_m)
    f424 = fx * 424 / spec.width
    assert model.near_m == pytest.approx(f424 * B / 126)
    assert model.near_m == pytest.approx(0.0886, abs=0.001)
    z = np.repeat(np.linspace(0.02, 0.3, spec.height)[:, None], spec.width, axis=1)
    out = art.realistic_depth(z, model, np.random.default_rng(0)).astype(np.float64)
    assert out[out > 0].min() >= model.near_m
    assert np.all(out[z < model.near_m - 0.002] == 0)
    # without the random artefacts: all the depth at or above MinZ but for the left band
    out = art.realistic_depth(z, model, None).astype(np.float64)
    u = np.arange(spec.width)[None, :]
    seen = (np.rint(z * 1000) / 1000 >= model.near_m) & (u - model.fb_px_m / z >= -0.5)
    np.testing.assert_array_equal(out > 0, seen)
    assert seen.sum() > 0.5 * z.size
    # the simulated image's own f (89 px wide, default): MinZ 19 mm, below the 0.3 m range_min
    dflt = art.stereo_model(DepthRealism(), spec.width, fx, 0.3, 3.0)
    assert art.min_range_m(dflt.fb_px_m, 126) == pytest.approx(fx * B / 126)
    assert dflt.near_m == 0.3


# --- noise ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("z_wall", [0.5, 1.0, 2.0])
def test_noise_sigma_is_z2_s_over_f_b(z_wall):
    """A wall at z: the spread is z^2 * 0.08 px / (f * B), f of the simulated image (46.9 px)."""
    model, data = scene(wall(z_wall))
    spec = DepthCameraSpec.d435i()
    realism = DepthRealism(flying_fraction=0.0, hole_fraction=0.0)
    cam = RayCastDepth(model, "depth", spec, realism=realism)
    rng = np.random.default_rng(11)
    frames = np.stack([cam.render(data, rng) for _ in range(4)]).astype(np.float64)
    fb = spec.intrinsics().fx * B
    band = int(math.ceil(fb / z_wall)) + 1
    z = frames[:, :, band:]
    assert np.all(z > 0)
    sigma = z_wall**2 * 0.08 / fb
    assert z.std() == pytest.approx(sigma, rel=0.08)
    assert abs(z.mean() - z_wall) < 0.1 * sigma  # unbiased


# --- holes ---------------------------------------------------------------------------------------


def test_holes_cover_their_fraction_in_blobs():
    rng = np.random.default_rng(3)
    masks = np.stack([art.hole_mask((240, 424), 0.02, 2, rng) for _ in range(5)])
    assert masks.mean() == pytest.approx(0.02, rel=0.1)
    m = masks[0]
    # every hole pixel lies in a full 2 x 2 blob (away from the last row and column)
    square = m[:-1, :-1] & m[1:, :-1] & m[:-1, 1:] & m[1:, 1:]
    covered = np.zeros_like(m)
    for dv in (0, 1):
        for du in (0, 1):
            covered[dv : dv + 239, du : du + 423] |= square
    assert not (m & ~covered)[:-1, :-1].any()
    assert not art.hole_mask((10, 10), 0.0, 2, rng).any()


def test_holes_in_the_realistic_image():
    """A wall at 1 m without noise: apart from the left band, exactly the holes are lost."""
    model, data = scene(wall(1.0))
    spec = DepthCameraSpec.d435i(height=120)
    realism = DepthRealism(subpixel_px=0.0, flying_fraction=0.0, hole_fraction=0.05)
    cam = RayCastDepth(model, "depth", spec, realism=realism)
    band = int(math.ceil(spec.intrinsics().fx * B / 1.0)) + 1
    lost = np.stack([cam.render(data, np.random.default_rng(s)) == 0 for s in range(4)])
    assert lost[:, :, band:].mean() == pytest.approx(0.05, rel=0.15)


# --- flying pixels --------------------------------------------------------------------------------


def test_flying_pixels_at_their_rate_between_near_and_far():
    z = np.full((300, 80), 2.0)
    z[:, 40:] = 1.0
    edges = art.depth_edges(z, 0.1)
    assert edges[:, 39:41].all() and edges.sum() == 600  # both sides of the step, nothing else
    out, flown = art.flying_pixels(z, 0.1, 0.5, np.random.default_rng(9))
    assert not flown[~edges].any() and np.array_equal(out[~flown], z[~flown])
    assert flown.sum() / edges.sum() == pytest.approx(0.5, abs=0.07)
    assert np.all((out[flown] > 1.0) & (out[flown] < 2.0))  # mixed depths, strictly between
    # a step below the threshold is no discontinuity
    z[:, 40:] = 1.9
    assert not art.depth_edges(z, 0.1).any()


def test_a_slanted_floor_has_no_edges_but_a_box_on_it_has():
    """The floor's disparity is affine in the image, so however fast its depth grows toward the
    horizon it makes no discontinuity; a box standing on it does."""
    floor = '<geom type="plane" size="20 20 0.1"/>'
    spec = DepthCameraSpec.d435i()
    model, data = scene(floor, cam_z=0.3, pitch=0.2)
    plain = RayCastDepth(model, "depth", spec).render(data)
    assert not art.depth_edges(plain, 0.1).any()
    model, data = scene(floor + '<geom type="box" pos="1.0 0 0.1" size="0.1 0.2 0.1"/>', 0.3, 0.2)
    boxed = RayCastDepth(model, "depth", spec).render(data)
    edges = art.depth_edges(boxed, 0.1)
    assert edges.sum() > 10


# --- the mount's calibration error -----------------------------------------------------------------


def test_mount_offsets_per_seed_within_tolerance():
    realism = DepthRealism()
    tol_m, tol_rad = realism.mount_position_tol_m, math.radians(realism.mount_pitch_tol_deg)
    draws = [art.draw_mount_offset(realism, s) for s in range(200)]
    pos = np.array([p for p, _ in draws])
    pitch = np.array([a for _, a in draws])
    a, b = art.draw_mount_offset(realism, 7), art.draw_mount_offset(realism, 7)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]
    assert len({tuple(p) for p in pos}) == 200 and len(set(pitch)) == 200
    assert np.all(np.abs(pos) <= tol_m) and np.all(np.abs(pitch) <= tol_rad)
    assert np.all(np.abs(pos).max(axis=0) > 0.9 * tol_m) and np.abs(pitch).max() > 0.9 * tol_rad
    zero = DepthRealism(mount_position_tol_m=0.0, mount_pitch_tol_deg=0.0)
    assert not np.any(art.draw_mount_offset(zero, 3)[0]) and art.draw_mount_offset(zero, 3)[1] == 0


def test_rendered_from_the_offset_mount():
    """The floor's depth is that of the camera moved by the offset (3 mm up, pitched 0.5 deg
    further down): not the nominal camera's."""
    model, data = scene('<geom type="plane" size="20 20 0.1"/>', cam_z=0.6, pitch=0.2)
    spec = DepthCameraSpec.d435i()
    offset = (np.array([0.002, -0.003, 0.001]), math.radians(0.5))  # optical: y down = lower
    cam = RayCastDepth(model, "depth", spec, realism=GEOMETRY_ONLY, mount_offset=offset)
    depth = cam.render(data).astype(np.float64)

    def floor_depth(pose: np.ndarray) -> np.ndarray:
        k = spec.intrinsics()
        v, u = np.mgrid[0 : spec.height, 0 : spec.width]
        rays = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], axis=-1)
        down = (rays @ pose[:3, :3].T)[..., 2]
        with np.errstate(divide="ignore"):
            return np.where(down < 0, -pose[2, 3] / down, np.inf)

    nominal = camera_pose(model, data, "depth")
    rot, t = art.mount_transform(offset)
    moved = nominal.copy()
    moved[:3, :3] = nominal[:3, :3] @ rot
    moved[:3, 3] = nominal[:3, 3] + nominal[:3, :3] @ t
    assert moved[:3, 2][2] < nominal[:3, 2][2]  # looks further down
    ok = depth > 0
    assert ok.sum() > 1000
    np.testing.assert_allclose(depth[ok], floor_depth(moved)[ok], atol=0.0005 + 1e-5)
    assert np.abs(depth[ok] - floor_depth(nominal)[ok]).max() > 0.01


def test_controller_keeps_the_nominal_mount(obstacles):
    """Realistic: the world renders from the seed's offset mount; the depth frames the
    controller gets carry the robot file's mount, as in ideal."""
    cam = obstacles.robot.sensors.depth_camera
    for seed in (1, 2):
        backend = make_sim(realistic(obstacles), seed)
        world = backend.world
        offset = art.draw_mount_offset(obstacles.sim.depth_model, seed)
        np.testing.assert_array_equal(world.depth_mount_offset[0], offset[0])
        assert world.depth_mount_offset[1] == offset[1]
        assert world._depth.mount_offset is world.depth_mount_offset
        frame = backend.drivers.depth_camera.read()
        assert frame is not None
        t = frame.body_from_camera
        np.testing.assert_allclose(t[:3, 3], cam.position_m, atol=1e-12)
        p = cam.pitch_down_rad
        np.testing.assert_allclose(t[:3, 2], (math.cos(p), 0.0, -math.sin(p)), atol=1e-12)
        np.testing.assert_allclose(t[:3, 0], (0.0, -1.0, 0.0), atol=1e-12)
        np.testing.assert_array_equal(t, world.body_from_camera())
    assert make_world(ideal(obstacles), 1).depth_mount_offset is None


# --- ideal is today's camera ------------------------------------------------------------------------


def test_realistic_is_the_default_and_ideal_renders_exactly_as_before(obstacles):
    assert Simulation().sensors == "realistic"
    assert obstacles.sim.sensors == "realistic"
    world = make_world(ideal(obstacles), 4)
    assert world._depth.realism is None and world._depth.mount_offset is None
    plain = RayCastDepth(world.model, CAMERA, depth_spec(obstacles), exclude_body=BASE_BODY)
    for s in range(3):
        a = world._depth.render(world.data, np.random.default_rng(s))
        np.testing.assert_array_equal(a, plain.render(world.data, np.random.default_rng(s)))
        assert a.dtype == np.float32
    # realistic differs on the same world and state
    real = make_world(obstacles, 4)
    r = real._depth.render(real.data, np.random.default_rng(0))
    assert not np.array_equal(r, a)
    assert np.all((r == 0) | ((r >= 0.3) & (r <= 3.0)))
