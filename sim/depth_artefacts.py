"""The D435i's depth artefacts on a ray-cast depth image (`sim.sensors: realistic`).

Pure, vectorised numpy: an image (h, w) of depth along the optical axis in metres, 0 where there
is no return, in; the same out. Invalid pixels are 0, as in the real pipeline (z16 0 = no depth:
`sim/d435i_device.to_z16`, the SDK's filters, `perception.depth.cloud_to_world`). Random
artefacts draw from the `rng` given; without one they are left out.

Stereo geometry: depth is referenced to the left imager; the right imager sits `B` (the
baseline) to its right, so a point at depth z seen at column u of the left image is at
u - f*B/z in the right one (disparity d = f*B/z px, f the image's focal length in px).

- `stereo_invalid`: no depth where the right imager cannot see the point: the band at the left
  edge (u - d < -1/2, f*B/z px wide) and the occlusion shadow left of near edges (a nearer point
  further right lands at or left of it in the right image: f*B*(1/z_near - 1/z_far) px wide).
- `depth_edges` and `flying_pixels`: at depth discontinuities, pixels get a depth between the
  near and the far surface.
- `stereo_noise`: Gaussian, sigma_z = z^2 * s / (f*B) (s the subpixel RMS).
- `hole_mask`: random invalid square blobs.
- `quantise` to the z16 unit, then `range_gate` (below MinZ = f*B/search and outside the
  camera's range: 0).
- `realistic_depth` composes them in that order; `draw_mount_offset` draws the camera mount's
  calibration error for a seed and `mount_transform` turns it into a rotation and translation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from daisy_runtime.config.sim_depth import DepthRealism

MOUNT_SEED_TAG = 0xD435  # the mount offsets' stream: independent of the world's rng


def disparity_px(depth: np.ndarray, fb_px_m: float) -> np.ndarray:
    """f*B/z (px), 0 where there is no return (z <= 0 or not finite)."""
    z = np.asarray(depth, dtype=np.float64)
    ok = np.isfinite(z) & (z > 0)
    return np.where(ok, fb_px_m / np.where(ok, z, 1.0), 0.0)


def stereo_invalid(depth: np.ndarray, fb_px_m: float) -> np.ndarray:
    """(h, w) bool: pixels with a return that the right imager does not see (module docstring).

    Per row, the right-image column of pixel u is x(u) = u - d(u); it is hidden when some pixel
    u' > u with a return has x(u') <= x(u) (a reverse running minimum), or out of the right image
    when x(u) < -1/2. Pixels without a return hide nothing.
    """
    d = disparity_px(depth, fb_px_m)
    valid = d > 0
    u = np.arange(d.shape[1], dtype=np.float64)
    x = np.where(valid, u - d, np.inf)
    # m[:, u] = min over u' > u of x[:, u']
    rev_min = np.minimum.accumulate(x[:, ::-1], axis=1)[:, ::-1]
    m = np.concatenate([rev_min[:, 1:], np.full((d.shape[0], 1), np.inf)], axis=1)
    return valid & ((x >= m) | (x < -0.5))


def _jumps(w: np.ndarray, valid: np.ndarray, axis: int, jump: float) -> np.ndarray:
    """Bool per neighbour pair along `axis` (size n - 1): a discontinuity in disparity w."""
    if axis == 1:  # the same test on the transposed views: rows become columns
        return _jumps(w.T, valid.T, 0, jump).T
    both = valid[:-1] & valid[1:]
    dw = np.where(both, np.abs(w[1:] - w[:-1]), 0.0)
    # the steps before and after each (0 past the ends)
    beside = np.zeros((dw.shape[0] + 2,) + dw.shape[1:])
    beside[1:-1] = dw
    far = np.minimum(w[:-1], w[1:])
    # 1/z_near - 1/z_far > jump / z_far  <=>  z_far / z_near > 1 + jump
    return both & (dw - np.maximum(beside[:-2], beside[2:]) > jump * far)


def depth_edges(depth: np.ndarray, jump: float) -> np.ndarray:
    """(h, w) bool: the pixels on either side of a depth discontinuity: a step between
    4-neighbours whose depth ratio exceeds 1 + jump more than the steps next to it along the
    same line do (in disparity 1/z, which is affine in the image on a plane: a slanted floor
    has none)."""
    z = np.asarray(depth, dtype=np.float64)
    valid = np.isfinite(z) & (z > 0)
    w = np.where(valid, 1.0 / np.where(valid, z, 1.0), 0.0)
    edges = np.zeros(z.shape, dtype=bool)
    for axis in (0, 1):
        j = _jumps(w, valid, axis, jump)
        lo = [slice(None), slice(None)]
        hi = [slice(None), slice(None)]
        lo[axis], hi[axis] = slice(0, -1), slice(1, None)
        edges[tuple(lo)] |= j
        edges[tuple(hi)] |= j
    return edges


def _neighbour_extremes(depth: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per pixel, the nearest and farthest valid depth of itself and its 4-neighbours."""
    p_lo = np.pad(np.where(valid, depth, np.inf), 1, constant_values=np.inf)
    p_hi = np.pad(np.where(valid, depth, -np.inf), 1, constant_values=-np.inf)

    def five(p: np.ndarray, pick) -> np.ndarray:
        out = pick(p[1:-1, 1:-1], p[:-2, 1:-1])
        for side in (p[2:, 1:-1], p[1:-1, :-2], p[1:-1, 2:]):
            pick(out, side, out=out)
        return out

    return five(p_lo, np.minimum), five(p_hi, np.maximum)


def flying_pixels(
    depth: np.ndarray, jump: float, fraction: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """(image, flown) : each pixel of `depth_edges(depth, jump)` with probability `fraction`
    takes a depth between the nearest and farthest of itself and its 4-neighbours, uniform in
    disparity (the matcher's window straddles both surfaces); `flown` marks them."""
    z = np.asarray(depth, dtype=np.float64)
    edges = depth_edges(z, jump)
    flown = edges & (rng.random(z.shape) < fraction)
    out = z.copy()
    if flown.any():
        near, far = _neighbour_extremes(z, np.isfinite(z) & (z > 0))
        t = rng.random(int(flown.sum()))
        w_near, w_far = 1.0 / near[flown], 1.0 / far[flown]
        out[flown] = 1.0 / (w_far + t * (w_near - w_far))
    return out, flown


def stereo_noise(depth: np.ndarray, sigma_at_1m_m: float, rng: np.random.Generator) -> np.ndarray:
    """Depth plus Gaussian noise of sigma sigma_at_1m_m * z^2 on the pixels with a return."""
    z = np.asarray(depth, dtype=np.float64)
    valid = z > 0
    out = z.copy()
    zv = z[valid]
    out[valid] = zv + rng.standard_normal(zv.shape) * (sigma_at_1m_m * zv**2)
    return out


def hole_mask(
    shape: tuple[int, int], fraction: float, blob_px: int, rng: np.random.Generator
) -> np.ndarray:
    """(h, w) bool: square blobs of blob_px x blob_px; a blob starts at each pixel with the
    probability q = 1 - (1 - fraction)^(1/blob_px^2) that leaves a pixel uncovered by any of
    the blob_px^2 blobs that could cover it with probability 1 - fraction (a slightly smaller
    fraction in the last blob_px - 1 rows and columns)."""
    if fraction <= 0:
        return np.zeros(shape, dtype=bool)
    q = 1.0 - (1.0 - fraction) ** (1.0 / blob_px**2)
    seeds = rng.random(shape) < q
    mask = np.zeros(shape, dtype=bool)
    h, w = shape
    for dv in range(blob_px):
        for du in range(blob_px):
            mask[dv:, du:] |= seeds[: h - dv, : w - du]
    return mask


def quantise(depth: np.ndarray, unit_m: float) -> np.ndarray:
    """Depth rounded to whole multiples of the z16 unit (0 stays 0)."""
    return np.rint(np.asarray(depth, dtype=np.float64) / unit_m) * unit_m


def min_range_m(fb_px_m: float, search_px: int) -> float:
    """MinZ = f*B / (disparity search range): nearer, the disparity is beyond the search."""
    return fb_px_m / search_px


def range_gate(depth: np.ndarray, near_m: float, far_m: float) -> np.ndarray:
    """0 outside [near_m, far_m] and where not finite."""
    z = np.asarray(depth, dtype=np.float64)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z >= near_m) & (z <= far_m)
    return np.where(ok, z, 0.0)


@dataclass(frozen=True)
class StereoModel:
    """The numbers `realistic_depth` needs for one image: from `stereo_model`."""

    fb_px_m: float  # f * B of the simulated image (px m): shadow and edge-band widths
    noise_at_1m_m: float  # sigma_z at 1 m: s / (f_stereo * B)
    near_m: float  # max(camera range_min_m, MinZ at f_stereo)
    far_m: float  # camera range_max_m
    unit_m: float
    flying_edge_jump: float
    flying_fraction: float
    hole_fraction: float
    hole_blob_px: int


def stereo_model(
    realism: DepthRealism, width_px: int, fx_px: float, range_min_m: float, range_max_m: float
) -> StereoModel:
    """The stereo model of a `width_px` wide image of focal length fx_px (see DepthRealism)."""
    b = realism.baseline_m
    f_stereo = (
        fx_px if realism.stereo_width_px is None else fx_px * realism.stereo_width_px / width_px
    )
    fb_stereo = f_stereo * b
    return StereoModel(
        fb_px_m=fx_px * b,
        noise_at_1m_m=realism.subpixel_px / fb_stereo,
        near_m=max(range_min_m, min_range_m(fb_stereo, realism.disparity_search_px)),
        far_m=range_max_m,
        unit_m=realism.depth_unit_m,
        flying_edge_jump=realism.flying_edge_jump,
        flying_fraction=realism.flying_fraction,
        hole_fraction=realism.hole_fraction,
        hole_blob_px=realism.hole_blob_px,
    )


def realistic_depth(
    depth: np.ndarray, model: StereoModel, rng: np.random.Generator | None
) -> np.ndarray:
    """The D435i's image of the true depth `depth` (h, w) m (0: no return), float32: stereo
    shadows and the left band (from the true depth), then with `rng` flying pixels, noise and
    holes, then 1 unit quantisation and the range gate (MinZ and the camera's range)."""
    z = np.asarray(depth, dtype=np.float64)
    invalid = stereo_invalid(z, model.fb_px_m)
    out = z
    if rng is not None:
        if model.flying_fraction > 0:
            out, _ = flying_pixels(out, model.flying_edge_jump, model.flying_fraction, rng)
        if model.noise_at_1m_m > 0:
            out = stereo_noise(out, model.noise_at_1m_m, rng)
        invalid = invalid | hole_mask(
            (z.shape[0], z.shape[1]), model.hole_fraction, model.hole_blob_px, rng
        )
    out = np.where(invalid, 0.0, out)
    out = range_gate(quantise(out, model.unit_m), model.near_m, model.far_m)
    return out.astype(np.float32)


def draw_mount_offset(realism: DepthRealism, seed: int) -> tuple[np.ndarray, float]:
    """The seed's camera mount error: a position offset (3,) m in the optical frame (x right,
    y down, z forward), each axis uniform in +-mount_position_tol_m, and a pitch offset (rad,
    > 0: more nose down) uniform in +-mount_pitch_tol_deg; from its own stream of the seed."""
    rng = np.random.default_rng([seed, MOUNT_SEED_TAG])
    pos = rng.uniform(-1.0, 1.0, 3) * realism.mount_position_tol_m
    pitch = float(rng.uniform(-1.0, 1.0)) * math.radians(realism.mount_pitch_tol_deg)
    return pos, pitch


def mount_transform(offset: tuple[np.ndarray, float]) -> tuple[np.ndarray, np.ndarray]:
    """(rotation (3, 3), translation (3,)): the mounted optical frame in the nominal one, for
    world_from_mounted = world_from_nominal @ [R t]. A nose-down pitch turns the optical z
    toward +y (down): a rotation by -pitch about the optical x."""
    pos, pitch = offset
    c, s = math.cos(-pitch), math.sin(-pitch)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return rot, np.asarray(pos, dtype=np.float64)
