"""Potential fields over an elevation map (Section IV-A, Eq. 6-7).

A *danger field*, chosen by name from `DANGER_FIELDS`, marks the dangerous cells of a height
grid and gives each a magnitude g (a dimensionless slope):

* ``gradient`` (stairs): Eq. 6, g = |grad h| by central differences in metres (one-sided next
  to unknown cells and at the border, as `np.gradient`); dangerous where g > threshold. A sharp
  riser of height r gives g = r / (2 res) on the cells either side (14.5 cm, 5 cm: 1.45).
  The threshold is a slope too: the paper's 0.03 is metres per cell (its gradient map is taken
  over grid indices), 0.6 at 5 cm cells (configs/stairs.yaml).
* ``height`` (obstacles): dangerous where h - ground > threshold (metres); g = (h - ground) / res.
  The ground is `ground_m` if given, else the 20th percentile of the known heights: right on
  flat ground with obstacles on less than ~80 % of it, wrong on stairs (pass `ground_m` there).
* unknown (NaN) cells, whatever the field: g = `unknown_g` (0 disables).

Eq. 7 puts a normalised Gaussian of variance sigma_i^2 = eta / g_i on every dangerous cell
centre mu_i: P(X) = sum_i exp(-|X - mu_i|^2 / (2 sigma_i^2)) / (2 pi sigma_i^2), in 1/m^2.

Fast construction (`build_field`), exact: each Gaussian is separable,
exp(-|X - mu|^2 / 2 s^2) = exp(-(x - mu_x)^2 / 2 s^2) exp(-(y - mu_y)^2 / 2 s^2), so the sum over
the K dangerous cells is a product of two (n x K) matrices of 1-D Gaussians, P = Ey A Ex^T with
A = diag(1 / 2 pi s_k^2), and the gradient is the same product with one factor differentiated
(dP/dX = Ey A Ex'^T, dP/dY = Ey' A Ex^T). Two matrix products (BLAS) of n x K x n instead of the
paper's n^2 x K exponentials: no truncation, no binning, equal to the brute-force sum to
rounding (1e-15 relative, tested). Cost is linear in K (200 cells on a 60 x 60 grid: ~0.2 ms).
The distance transform behind `PotentialField.clearance` is built on its first use.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import distance_transform_edt

from daisy_runtime.config.names import DANGER_FIELDS
from daisy_runtime.core.kernels import kernel
from daisy_runtime.perception.elevation_map import bilinear_at

DangerField = Callable[[np.ndarray, float, "FieldSpec", "float | None"], np.ndarray]
_EXP_FLOOR = 60.0
_TAIL = float(np.exp(-_EXP_FLOOR))
GROUND_PERCENTILE = 20.0  # height field's ground level when `ground_m` is not given


def register_danger_field(name: str) -> Callable[[DangerField], DangerField]:
    """Register `fn(height_m, resolution_m, spec, ground_m) -> g` under `name`.

    `fn` returns an array of the grid's shape: g >= 0 (finite) on dangerous cells, 0 elsewhere.
    Unknown cells are added by `danger_map` (spec.unknown_g). A name can be registered once.
    """

    def decorate(fn: DangerField) -> DangerField:
        if name in DANGER_FIELDS:
            raise ValueError(f"danger field {name!r} is already registered")
        DANGER_FIELDS[name] = fn  # the config's registry: the schema accepts it from now on
        return fn

    return decorate


@dataclass(frozen=True)
class FieldSpec:
    """Which danger field and how it becomes a potential.

    kind: registry name (`DANGER_FIELDS`). threshold: gradient field, slope (dimensionless);
    height field, metres above ground. eta_m2: Eq. 7's scale, sigma^2 = eta / g (m^2).
    unknown_g: g of unknown cells (0: unknown cells are safe).
    """

    kind: str = "gradient"
    threshold: float = 0.03
    eta_m2: float = 0.05
    unknown_g: float = 0.0

    def __post_init__(self) -> None:
        if not (self.threshold >= 0 and self.eta_m2 > 0 and self.unknown_g >= 0):
            raise ValueError("need threshold >= 0, eta_m2 > 0, unknown_g >= 0")

    @classmethod
    def per_cell(
        cls, kind: str, threshold_m: float, eta: float, resolution_m: float, unknown_g=0.0
    ) -> FieldSpec:
        """The paper's reading (its released code works on grid indices): Eq. 6's threshold in
        metres (of height change per cell for the gradient field, above the ground for the
        height field) and Eq. 7's sigma^2 = eta / g in cells^2 with g in metres per cell. In
        this module's units (g a slope, sigma in m): threshold / res and eta_m2 = eta * res."""
        threshold = threshold_m / resolution_m if kind == "gradient" else threshold_m
        return cls(kind, threshold, eta * resolution_m, unknown_g)


@dataclass(frozen=True, eq=False)
class PotentialField:
    """Eq. 7 on a grid, at cell centres origin + (i + 0.5) * res; arrays indexed [iy, ix].

    p: P (1/m^2); dp_dx, dp_dy: its gradient (1/m^3); danger: g of dangerous cells, 0 elsewhere.
    All read-only, so a field can be handed between threads as it is.
    """

    origin_xy_m: np.ndarray
    resolution_m: float
    p: np.ndarray
    dp_dx: np.ndarray
    dp_dy: np.ndarray
    danger: np.ndarray

    @functools.cached_property
    def clearance_m(self) -> np.ndarray:
        """From each cell centre to the border of the nearest dangerous cell (m; 0 on them, the
        grid's diagonal where nothing is dangerous). Built on first use: only the local-optimum
        fallback needs it, and it costs as much as the field itself."""
        res, safe = self.resolution_m, self.danger <= 0
        if safe.all():
            out = np.full(safe.shape, np.hypot(safe.shape[0], safe.shape[1]) * res)
        else:  # Euclidean distance between cell centres, less the dangerous cell's half width
            out = np.maximum(distance_transform_edt(safe) * res - 0.5 * res, 0.0)
        out.setflags(write=False)
        return out

    def sample(self, x, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """P, dP/dX, dP/dY at world points (x, y) in metres (broadcast), bilinear between cell
        centres. In the half-cell border the edge values hold; outside the grid's extent
        [origin, origin + n * res) and at NaN points all three read 0."""
        p, dp_dx, dp_dy = self._bilinear(x, y, None)
        return p, dp_dx, dp_dy

    def clearance(self, x, y) -> np.ndarray:
        """Distance (m) from world points (x, y) to the nearest dangerous cell, bilinear between
        cell centres; 0 outside the grid and at NaN points (unknown is not clear)."""
        return self._bilinear(x, y, self.clearance_m)[0]

    def _bilinear(self, x, y, grid: np.ndarray | None) -> tuple[np.ndarray, ...]:
        """Reads of `grid` (ny, nx), or of P and its gradient when None."""
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        stack = self._stack if grid is None else grid[None]
        out = _bilinear(
            stack,
            float(self.origin_xy_m[0]),
            float(self.origin_xy_m[1]),
            self.resolution_m,
            x.ravel(),
            y.ravel(),
        )
        return tuple(row.reshape(x.shape) for row in out)

    @functools.cached_property
    def _stack(self) -> np.ndarray:
        return np.stack([self.p, self.dp_dx, self.dp_dy])


@kernel(nogil=True)
def _bilinear(grids, ox, oy, res, x, y):
    """Bilinear reads (G, m) of G grids (G, ny, nx) at world points x, y (m,) between cell
    centres ox + (i + 0.5) res; edge values in the outer half cell; 0 outside and at NaN."""
    g, ny, nx = grids.shape
    out = np.zeros((g, x.shape[0]))
    for m in range(x.shape[0]):
        fx = (x[m] - ox) / res - 0.5
        fy = (y[m] - oy) / res - 0.5
        if not (fx >= -0.5 and fx < nx - 0.5 and fy >= -0.5 and fy < ny - 0.5):
            continue  # outside, or NaN
        for k in range(g):
            out[k, m] = bilinear_at(grids[k], fx, fy)
    return out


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
    return _height_danger(h, float(ground_m), float(spec.threshold), float(resolution_m))


@kernel(nogil=True)
def _height_danger(h, ground, threshold, res):
    """The height field compiled: (h - ground) / res where h - ground > threshold (m), else 0
    (NaN compares False: 0)."""
    out = np.zeros(h.shape)
    for j in range(h.shape[0]):
        for i in range(h.shape[1]):
            above = h[j, i] - ground
            if above > threshold:
                out[j, i] = above / res
    return out


@kernel(nogil=True)
def _with_unknown(g, h, unknown_g):
    """(g with unknown (NaN) cells of h raised to at least unknown_g, whether every g is finite
    and >= 0)."""
    out = np.empty(g.shape)
    for j in range(g.shape[0]):
        for i in range(g.shape[1]):
            v = g[j, i]
            if not (np.isfinite(v) and v >= 0.0):
                return out, False
            out[j, i] = max(v, unknown_g) if np.isnan(h[j, i]) else v
    return out, True


def danger_map(height_m, resolution_m, spec: FieldSpec, ground_m=None) -> np.ndarray:
    """g (dimensionless) of every dangerous cell, 0 elsewhere: the named field's, and
    `spec.unknown_g` on unknown (NaN) cells. Raises KeyError for an unregistered kind."""
    if spec.kind not in DANGER_FIELDS:
        raise KeyError(f"unknown danger field {spec.kind!r}; known: {sorted(DANGER_FIELDS)}")
    h = np.asarray(height_m, float)
    if h.ndim != 2 or resolution_m <= 0:
        raise ValueError("height_m must be 2-D and resolution_m > 0")
    g = np.asarray(DANGER_FIELDS[spec.kind](h, float(resolution_m), spec, ground_m), float)
    if g.shape == h.shape:
        out, ok = _with_unknown(
            np.ascontiguousarray(g), np.ascontiguousarray(h), float(spec.unknown_g)
        )
        if ok:
            return out
    raise ValueError(f"danger field {spec.kind!r} must return finite g >= 0 of shape {h.shape}")


def build_field(height_m, origin_xy_m, resolution_m, spec: FieldSpec, ground_m=None):
    """Eq. 7's P and gradient at cell centres, exactly, as separable products (module
    docstring). height_m (ny, nx) m, world frame, indexed [iy, ix]; origin_xy_m: the grid's
    corner (m); resolution_m: cell size (m)."""
    res = float(resolution_m)
    danger = danger_map(height_m, res, spec, ground_m)
    ny, nx = danger.shape
    p, dp_dx, dp_dy = _separable_sum(danger, res, spec.eta_m2)
    arrays = [p, dp_dx, dp_dy, danger]
    for a in arrays:
        a.setflags(write=False)
    origin = np.array(origin_xy_m, float).reshape(2)
    origin.setflags(write=False)
    return PotentialField(origin, res, *arrays)


@kernel(nogil=True)
def _gaussian_row(out, centre, a):
    """out[m] = exp(-a (m - centre)^2 / 2) for every index m, by the recurrence of a sampled
    Gaussian (each step's ratio falls by exp(-a)): two exponentials per row instead of one per
    sample. Values below e^-60 (1e-26 of the peak) are 0: no subnormal numbers, which would
    slow the matrix products several times over."""
    q = np.exp(-a)
    first = np.exp(-0.5 * a)  # ratio of the step from the centre to its neighbour
    out[:] = 0.0
    out[centre] = 1.0
    for direction in (1, -1):
        value, ratio, m = 1.0, first, centre + direction
        while 0 <= m < out.shape[0]:
            value *= ratio
            if value < _TAIL:
                break
            out[m] = value
            ratio *= q
            m += direction


@kernel(nogil=True)
def _separable_sum(danger, res, eta):
    """Eq. 7 and its gradient (module docstring): the (n x K) factors of 1-D Gaussians filled
    in one pass (`_gaussian_row`), then two matrix products."""
    ny, nx = danger.shape
    k = 0
    for j in range(ny):
        for i in range(nx):
            k += danger[j, i] > 0.0
    # Filled a cell (row) at a time: the left factors are built transposed, (K, ny), and
    # enter the products as their (F-ordered) transposes.
    ey_t = np.zeros((k, ny))  # normalised: 1 / (2 pi sigma^2) exp(-dy^2 / 2 sigma^2)
    dey_t = np.zeros((k, ny))  # its d/dY
    right = np.zeros((k, 2 * nx))  # exp(-dx^2 / 2 sigma^2) | its d/dX
    ex = np.zeros(nx)
    ey1 = np.zeros(ny)
    c = 0
    for j in range(ny):
        for i in range(nx):
            g = danger[j, i]
            if not g > 0.0:
                continue
            inv = g / eta  # 1 / sigma^2 (1/m^2), sigma^2 = eta / g
            _gaussian_row(ex, i, inv * res * res)
            _gaussian_row(ey1, j, inv * res * res)
            norm = inv / (2.0 * np.pi)
            for y in range(ny):
                ey_t[c, y] = ey1[y] * norm
                dey_t[c, y] = -(y - j) * res * inv * ey_t[c, y]
            for x in range(nx):
                right[c, x] = ex[x]
                right[c, nx + x] = -(x - i) * res * inv * ex[x]
            c += 1
    if k == 0:
        z = np.zeros((ny, nx))
        return z, z.copy(), z.copy()
    both = ey_t.T @ right  # (ny, 2 nx): P | dP/dX
    p = np.ascontiguousarray(both[:, :nx])
    dp_dx = np.ascontiguousarray(both[:, nx:])
    dp_dy = dey_t.T @ np.ascontiguousarray(right[:, :nx])
    return p, dp_dx, dp_dy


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
