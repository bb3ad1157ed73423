"""Potential fields over an elevation map (Section IV-A, Eq. 6-7).

A *danger field*, chosen by name from `DANGER_FIELDS`, marks the dangerous cells of a height
grid and gives each a magnitude g (a dimensionless slope):

* ``gradient`` (stairs): Eq. 6, g = |grad h| by central differences in metres (one-sided next
  to unknown cells and at the border, as `np.gradient`); dangerous where g > threshold. A sharp
  riser of height r gives g = r / (2 res) on the cells either side (14.5 cm, 5 cm: 1.45).
* ``height`` (obstacles): dangerous where h - ground > threshold (metres); g = (h - ground) / res.
  The ground is `ground_m` if given, else the 20th percentile of the known heights: right on
  flat ground with obstacles on less than ~80 % of it, wrong on stairs (pass `ground_m` there).
* unknown (NaN) cells, whatever the field: g = `unknown_g` (0 disables).

Eq. 7 puts a normalised Gaussian of variance sigma_i^2 = eta / g_i on every dangerous cell
centre mu_i: P(X) = sum_i exp(-|X - mu_i|^2 / (2 sigma_i^2)) / (2 pi sigma_i^2), in 1/m^2.

Fast construction (`build_field`): instead of one full-grid Gaussian per cell (O(cells^2)),
sigma is quantised onto K = `sigma_bins` log-spaced nodes s_0..s_K-1 spanning the smallest and
largest sigma present (node ratio rho = (s_max / s_min)^(1/(K-1))). Each cell's unit weight is
split between its two neighbouring nodes linearly in 1/sigma^2 (i.e. in g), which keeps both
its mass and its peak exact. Per node the weight grid is filtered separably with
`scipy.ndimage.gaussian_filter1d` (mode "constant", cval 0), order 0 for P and order 1 for the
gradient (the exact derivative of the smoothed field, not a finite difference). scipy
normalises its sampled kernel to unit sum; each pass is rescaled by sum(kernel) / (sqrt(2 pi)
sigma), so the result is the continuous Gaussian sampled at cell centres even for sigma below
half a cell. Dividing by res^2 (res^3 for the gradient) gives metres. Per node: 4 1-D passes.

Cost of the binning, for one Gaussian, relative to its own peak value / peak slope (measured):
P <= 0.23 ln(rho)^2, |grad P| <= 0.56 ln(rho)^2. With K = 8: s_max / s_min = 2 -> 0.2 % / 0.6 %;
= 10 (g from 0.03 to 3) -> 2.5 % / 6 %; K = 16 at 10 -> 0.5 % / 1.3 %. A single sigma is exact.
(Snapping each cell to its nearest node instead costs 10-15x more.) Noisy maps, with g from the
threshold up, are the wide case: use sigma_bins = 16 there if a few % matter.
The kernels are truncated at 4 sigma, at least 1 cell (error ~3e-4 of the peak).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt, gaussian_filter1d

DangerField = Callable[[np.ndarray, float, "FieldSpec", "float | None"], np.ndarray]
DANGER_FIELDS: dict[str, DangerField] = {}
GROUND_PERCENTILE = 20.0  # height field's ground level when `ground_m` is not given
_TRUNCATE = 4.0  # kernel half-width in sigmas


def register_danger_field(name: str) -> Callable[[DangerField], DangerField]:
    """Register `fn(height_m, resolution_m, spec, ground_m) -> g` under `name`.

    `fn` returns an array of the grid's shape: g >= 0 (finite) on dangerous cells, 0 elsewhere.
    Unknown cells are added by `danger_map` (spec.unknown_g). A name can be registered once.
    """

    def decorate(fn: DangerField) -> DangerField:
        if name in DANGER_FIELDS:
            raise ValueError(f"danger field {name!r} is already registered")
        DANGER_FIELDS[name] = fn
        return fn

    return decorate


@dataclass(frozen=True)
class FieldSpec:
    """Which danger field and how it becomes a potential.

    kind: registry name (`DANGER_FIELDS`). threshold: gradient field, slope (dimensionless);
    height field, metres above ground. eta_m2: Eq. 7's scale, sigma^2 = eta / g (m^2).
    unknown_g: g of unknown cells (0: unknown cells are safe). sigma_bins: sigma nodes K.
    """

    kind: str = "gradient"
    threshold: float = 0.03
    eta_m2: float = 0.05
    unknown_g: float = 0.0
    sigma_bins: int = 8

    def __post_init__(self) -> None:
        if not (self.threshold >= 0 and self.eta_m2 > 0 and self.unknown_g >= 0):
            raise ValueError("need threshold >= 0, eta_m2 > 0, unknown_g >= 0")
        if self.sigma_bins < 1:
            raise ValueError("sigma_bins must be >= 1")


@dataclass(frozen=True, eq=False)
class PotentialField:
    """Eq. 7 on a grid, at cell centres origin + (i + 0.5) * res; arrays indexed [iy, ix].

    p: P (1/m^2); dp_dx, dp_dy: its gradient (1/m^3); danger: g of dangerous cells, 0 elsewhere;
    clearance_m: from each cell centre to the border of the nearest dangerous cell (m; 0 on
    them, the grid's diagonal where nothing is dangerous).
    """

    origin_xy_m: np.ndarray
    resolution_m: float
    p: np.ndarray
    dp_dx: np.ndarray
    dp_dy: np.ndarray
    danger: np.ndarray
    clearance_m: np.ndarray

    def sample(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """P, dP/dX, dP/dY at world points (x, y) in metres (broadcast), bilinear between cell
        centres. In the half-cell border the edge values hold; outside the grid's extent
        [origin, origin + n * res) and at NaN points all three read 0."""
        return self._bilinear(x, y, (self.p, self.dp_dx, self.dp_dy))

    def clearance(self, x, y) -> np.ndarray:
        """Distance (m) from world points (x, y) to the nearest dangerous cell, bilinear between
        cell centres; 0 outside the grid and at NaN points (unknown is not clear)."""
        return self._bilinear(x, y, (self.clearance_m,))[0]

    def _bilinear(self, x, y, grids: tuple[np.ndarray, ...]) -> list[np.ndarray]:
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        ny, nx = self.p.shape
        fx = (x - self.origin_xy_m[0]) / self.resolution_m - 0.5
        fy = (y - self.origin_xy_m[1]) / self.resolution_m - 0.5
        inside = (fx >= -0.5) & (fx < nx - 0.5) & (fy >= -0.5) & (fy < ny - 0.5)
        fx = np.clip(np.where(inside, fx, 0.0), 0, nx - 1)
        fy = np.clip(np.where(inside, fy, 0.0), 0, ny - 1)
        ix = np.minimum(np.floor(fx).astype(int), max(nx - 2, 0))
        iy = np.minimum(np.floor(fy).astype(int), max(ny - 2, 0))
        jx, jy = np.minimum(ix + 1, nx - 1), np.minimum(iy + 1, ny - 1)
        wx, wy = fx - ix, fy - iy

        def read(a: np.ndarray) -> np.ndarray:
            lo = a[iy, ix] * (1 - wx) + a[iy, jx] * wx
            hi = a[jy, ix] * (1 - wx) + a[jy, jx] * wx
            return np.where(inside, lo * (1 - wy) + hi * wy, 0.0)

        return [read(a) for a in grids]


def _derivative(h: np.ndarray, axis: int, res: float) -> np.ndarray:
    """dh/d(axis) from known neighbours: central, else one-sided, else NaN."""
    d = np.diff(h, axis=axis) / res
    pad = np.full_like(np.take(d, [0], axis=axis), np.nan)
    fwd, bwd = np.concatenate([d, pad], axis=axis), np.concatenate([pad, d], axis=axis)
    central = 0.5 * (fwd + bwd)
    return np.where(np.isnan(central), np.where(np.isnan(fwd), bwd, fwd), central)


def slope(height_m: np.ndarray, resolution_m: float) -> np.ndarray:
    """Eq. 6: |grad h| (dimensionless); NaN where a component has no known neighbour."""
    h = np.asarray(height_m, float)
    return np.hypot(_derivative(h, 1, resolution_m), _derivative(h, 0, resolution_m))


@register_danger_field("gradient")
def _gradient_field(height_m, resolution_m, spec, ground_m=None) -> np.ndarray:
    g = slope(height_m, resolution_m)
    return np.where(g > spec.threshold, g, 0.0)  # NaN compares False: not dangerous


@register_danger_field("height")
def _height_field(height_m, resolution_m, spec, ground_m=None) -> np.ndarray:
    h = np.asarray(height_m, float)
    known = np.isfinite(h)
    if ground_m is None:
        if not known.any():
            return np.zeros(h.shape)
        ground_m = float(np.percentile(h[known], GROUND_PERCENTILE))
    above = np.where(known, h - ground_m, 0.0)
    return np.where(above > spec.threshold, above / resolution_m, 0.0)


def danger_map(height_m, resolution_m, spec: FieldSpec, ground_m=None) -> np.ndarray:
    """g (dimensionless) of every dangerous cell, 0 elsewhere: the named field's, and
    `spec.unknown_g` on unknown (NaN) cells. Raises KeyError for an unregistered kind."""
    if spec.kind not in DANGER_FIELDS:
        raise KeyError(f"unknown danger field {spec.kind!r}; known: {sorted(DANGER_FIELDS)}")
    h = np.asarray(height_m, float)
    if h.ndim != 2 or resolution_m <= 0:
        raise ValueError("height_m must be 2-D and resolution_m > 0")
    g = np.asarray(DANGER_FIELDS[spec.kind](h, float(resolution_m), spec, ground_m), float)
    if g.shape != h.shape or not np.all(np.isfinite(g)) or np.any(g < 0):
        raise ValueError(f"danger field {spec.kind!r} must return finite g >= 0 of shape {h.shape}")
    return np.where(np.isnan(h), np.maximum(g, spec.unknown_g), g)


def _sigma_nodes(sigma: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Log-spaced nodes over sigma's range, and per sigma: lower node index, upper node weight
    (linear in 1/sigma^2, so the split keeps mass and peak)."""
    lo, hi = float(sigma.min()), float(sigma.max())
    if bins == 1 or hi <= lo * (1 + 1e-9):
        nodes = np.array([np.sqrt(lo * hi)])
        return nodes, np.zeros(sigma.size, int), np.zeros(sigma.size)
    nodes = lo * (hi / lo) ** (np.arange(bins) / (bins - 1))
    k = np.clip(np.searchsorted(nodes, sigma, side="right") - 1, 0, bins - 2)
    p0, p1 = nodes[k] ** -2.0, nodes[k + 1] ** -2.0
    return nodes, k, np.clip((p0 - sigma**-2.0) / (p0 - p1), 0.0, 1.0)


def _pass(a: np.ndarray, sd: float, axis: int, order: int) -> np.ndarray:
    """1-D filter with the continuous, unit-mass Gaussian (sd in cells) sampled at the taps."""
    radius = min(max(int(_TRUNCATE * sd + 0.5), 1), a.shape[axis] - 1)
    taps = np.arange(-radius, radius + 1)
    scale = np.exp(-0.5 * (taps / sd) ** 2).sum() / (np.sqrt(2 * np.pi) * sd)
    out = gaussian_filter1d(a, sd, axis=axis, order=order, mode="constant", radius=radius)
    return out * scale


def build_field(height_m, origin_xy_m, resolution_m, spec: FieldSpec, ground_m=None):
    """Eq. 7's P and gradient at cell centres, built by sigma binning (module docstring)."""
    res = float(resolution_m)
    danger = danger_map(height_m, res, spec, ground_m)
    p, dx, dy = (np.zeros(danger.shape) for _ in range(3))
    cells = np.flatnonzero(danger > 0)
    if cells.size:
        nodes, k, t = _sigma_nodes(np.sqrt(spec.eta_m2 / danger.flat[cells]), spec.sigma_bins)
        weights = np.zeros((nodes.size, danger.size))
        weights[k, cells] = 1.0 - t
        if nodes.size > 1:
            weights[k + 1, cells] += t
        for s, w in zip(nodes, weights, strict=True):
            if not w.any():
                continue
            sd, w = s / res, w.reshape(danger.shape)
            along_x, d_along_x = _pass(w, sd, 1, 0), _pass(w, sd, 1, 1)
            p += _pass(along_x, sd, 0, 0)
            dy += _pass(along_x, sd, 0, 1)
            dx += _pass(d_along_x, sd, 0, 0)
    safe = danger <= 0
    if safe.all():
        clearance = np.full(danger.shape, np.hypot(*danger.shape) * res)
    else:  # Euclidean distance between cell centres, less the dangerous cell's half width
        clearance = np.maximum(distance_transform_edt(safe) * res - 0.5 * res, 0.0)
    arrays = [p / res**2, dx / res**3, dy / res**3, danger, clearance]
    for a in arrays:
        a.setflags(write=False)
    origin = np.array(origin_xy_m, float).reshape(2)
    origin.setflags(write=False)
    return PotentialField(origin, res, *arrays)


def brute_force_potential(
    height_m, origin_xy_m, resolution_m, spec: FieldSpec, ground_m=None, *, gradient=False
) -> np.ndarray:
    """Eq. 7 summed exactly, one full-grid Gaussian per dangerous cell (the paper's O(cells^2)
    method; for tests and benchmarks). P (1/m^2) at cell centres, or with `gradient` the stack
    (P, dP/dX, dP/dY) of shape (3, ny, nx)."""
    res = float(resolution_m)
    danger = danger_map(height_m, res, spec, ground_m)
    ny, nx = danger.shape
    ox, oy = np.asarray(origin_xy_m, float).reshape(2)
    xs, ys = ox + (np.arange(nx) + 0.5) * res, oy + (np.arange(ny) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    out = np.zeros((3, ny, nx))
    for iy, ix in zip(*np.nonzero(danger), strict=True):
        var = spec.eta_m2 / danger[iy, ix]
        ddx, ddy = gx - xs[ix], gy - ys[iy]
        g = np.exp(-(ddx**2 + ddy**2) / (2 * var)) / (2 * np.pi * var)
        out[0] += g
        out[1] -= ddx / var * g
        out[2] -= ddy / var * g
    return out if gradient else out[0]
