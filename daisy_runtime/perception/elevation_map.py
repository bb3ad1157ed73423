"""A robot-centric elevation map with uncertainty, after Fankhauser et al. [37].

The paper (Section IV-A, V) builds a 3 m x 3 m local elevation map at 0.05 m from the D435i
depth camera and the T265 odometry; foothold prediction intersects the swing trajectories with
it and the potential field is built from its heights or gradients. This module is that map.

Frames and units
    All positions are metres in the odometry (world) frame, z up; heights are world z (m),
    variances m^2, stamps s. The grid is axis-aligned with the world frame.

Indexing
    ``height[iy, ix]``: row = y, column = x. Cell [iy, ix] covers
    ``origin + (ix, iy) * res .. origin + (ix + 1, iy + 1) * res`` (``origin`` = world xy of
    the lower-left corner of cell [0, 0]). The centre cell is [n // 2, n // 2] and contains the
    body origin's xy; for an even n (60 by default) the map reaches one cell further towards -x
    and -y than towards +x and +y.

Moving (robot-centric)
    The cells lie on a lattice fixed when the map is created (the first centre is a cell
    centre). ``move_to`` shifts the grid by whole cells so the body stays in the centre cell:
    the body must move more than half a cell from the centre to shift it, as in [37]'s grid
    map. Data moves with the shift (never re-binned or interpolated), cells that enter are
    unknown. Odometry uncertainty is folded into the map, not into the robot: every known cell's
    variance grows by the odometry's added position variance, as [37] does for the robot-centric
    map (a simplification: [37] propagates the full pose covariance through each cell).

Fusion (per frame)
    A point at range r from the sensor has sigma = noise_at_1m_m * r^2 + min_sigma_m (the
    quadratic depth noise of a stereo camera). Per cell the frame's measurement is its HIGHEST
    point (the top surface: a box's side faces and the ground beside it give lower points; of
    tied points the least noisy one). Each measurement (z, s2) meets the cell's estimate (h, var)
    in a one-dimensional Kalman update, h' = (h/var + z/s2) / (1/var + 1/s2),
    var' = 1/(1/var + 1/s2) [37]. An unknown cell takes the measurement as is. The Mahalanobis
    gate: if |z - h| > gate_sigmas * sqrt(var + s2) the measurement is an outlier and rejected,
    unless it is higher (z > h): then something new stands there and the cell is reset to the
    measurement ([37]'s rule for higher measurements: obstacles appear, they do not sink). Note
    that the highest of k noisy points in a cell is biased up by about sigma * E[max of k
    standard normals]; the Kalman update averages noise over frames but not that bias.

Unknown cells are height NaN and variance +inf, never 0 or a made-up height. Variances are
capped at ``max_variance_m2``: such cells stay known but barely constrain the next update.
Vectorised numpy, and one compiled pass per frame (`_fuse`, without the GIL); no I/O, no threads.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from daisy_runtime.core.kernels import kernel


@dataclass(frozen=True)
class MapSpec:
    """The map's geometry and the depth sensor's noise model (SI units)."""

    size_m: float = 3.0  # side of the square map, m
    resolution_m: float = 0.05  # side of a cell, m
    noise_at_1m_m: float = 0.0036  # sigma(range) = noise_at_1m_m * range**2 + min_sigma_m
    min_sigma_m: float = 0.005
    gate_sigmas: float = 3.0  # outlier gate, Mahalanobis distance
    max_variance_m2: float = 1.0  # variance cap, m^2

    def __post_init__(self):
        values = (self.size_m, self.resolution_m, self.noise_at_1m_m, self.min_sigma_m)
        if not all(np.isfinite(values)) or self.size_m <= 0 or self.resolution_m <= 0:
            raise ValueError(f"bad map geometry: {self}")
        if self.noise_at_1m_m < 0 or self.min_sigma_m <= 0 or not self.gate_sigmas > 0:
            raise ValueError(f"bad noise model or gate: {self}")
        if not (0 < self.max_variance_m2 < np.inf):
            raise ValueError(f"max_variance_m2 must be positive and finite: {self}")
        _ = self.cells

    @property
    def cells(self) -> int:
        """Cells along each side, size_m / resolution_m (ValueError unless a whole number)."""
        ratio = self.size_m / self.resolution_m
        n = int(round(ratio))
        if n < 1 or abs(ratio - n) > 1e-9 * max(ratio, 1.0):
            raise ValueError(f"size_m / resolution_m = {ratio} is not a whole number of cells")
        return n


@dataclass(frozen=True)
class FuseStats:
    """What one ``fuse`` call did (counts).

    points: input rows; invalid: rows with a non-finite coordinate (dropped); outside: finite
    points outside the map (dropped); fused_cells: cells whose estimate was set or updated by
    this frame (initialised, Kalman-updated or reset); rejected: cells whose measurement failed
    the gate (lower than the estimate) and was ignored; reset: cells reset to a higher
    measurement (a subset of fused_cells).
    """

    points: int
    fused_cells: int
    rejected: int
    reset: int
    outside: int
    invalid: int


@dataclass(frozen=True, eq=False)
class MapSnapshot:
    """Immutable copy of the map handed to other tasks (arrays are read-only copies).

    origin_xy_m: (2,) world xy (m) of the lower-left corner of cell [0, 0]; cells are indexed
    height_m[iy, ix] (row = y, column = x); height_m (n, n) world z in m, NaN = unknown;
    variance_m2 (n, n), inf = unknown; stamp_s: time of the last fused frame (-inf if none).
    """

    origin_xy_m: np.ndarray
    resolution_m: float
    height_m: np.ndarray
    variance_m2: np.ndarray
    stamp_s: float

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates (m) X, Y (n, n) of the cell centres, X[iy, ix], Y[iy, ix]."""
        ny, nx = self.height_m.shape
        xs = self.origin_xy_m[0] + (np.arange(nx) + 0.5) * self.resolution_m
        ys = self.origin_xy_m[1] + (np.arange(ny) + 0.5) * self.resolution_m
        x, y = np.meshgrid(xs, ys, indexing="xy")
        return x, y

    def height_at(self, x, y) -> np.ndarray:
        """Height (m) at world x, y (m; broadcast arrays), bilinear between cell centres.

        NaN where any of the four surrounding cells is unknown, outside the span of the cell
        centres (the outer half cell included) or at non-finite x, y.
        """
        x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
        out = _height_at(
            self.height_m,
            float(self.origin_xy_m[0]),
            float(self.origin_xy_m[1]),
            self.resolution_m,
            x.ravel(),
            y.ravel(),
        )
        return out.reshape(x.shape)

    def known(self) -> np.ndarray:
        """(n, n) bool, True where the cell has been observed (or given a prior)."""
        return np.isfinite(self.height_m)


@kernel(nogil=True)
def _fuse(
    pts,
    origin,
    height,
    var,
    anchor_x,
    anchor_y,
    res,
    low_x,
    low_y,
    noise_at_1m,
    min_sigma,
    max_var,
    gate,
):
    """One frame's fusion (module docstring), in place on height and var (n, n); compiled and
    without the GIL (the 50 Hz task runs meanwhile). Returns the FuseStats counts (points,
    fused_cells, rejected, reset, outside, invalid)."""
    n = height.shape[0]
    zmax = np.full(n * n, -np.inf)
    s2_cell = np.full(n * n, np.inf)
    invalid = outside = 0
    for k in range(pts.shape[0]):
        x, y, z = pts[k, 0], pts[k, 1], pts[k, 2]
        if not (np.isfinite(x) and np.isfinite(y) and np.isfinite(z)):
            invalid += 1
            continue
        u = np.floor((x - anchor_x) / res + 0.5) - low_x  # the lattice: same after any shift
        v = np.floor((y - anchor_y) / res + 0.5) - low_y
        if not (0 <= u < n and 0 <= v < n):
            outside += 1
            continue
        cell = int(v) * n + int(u)
        r2 = (x - origin[0]) ** 2 + (y - origin[1]) ** 2 + (z - origin[2]) ** 2
        s2 = min((noise_at_1m * r2 + min_sigma) ** 2, max_var)
        # per cell the highest point, of tied points the least noisy
        if z > zmax[cell]:
            zmax[cell], s2_cell[cell] = z, s2
        elif z == zmax[cell]:
            s2_cell[cell] = min(s2_cell[cell], s2)
    h, vv = height.reshape(-1), var.reshape(-1)
    fused = rejected = reset = 0
    for cell in range(n * n):
        s2 = s2_cell[cell]
        if not s2 < np.inf:
            continue
        z, hc, vc = zmax[cell], h[cell], vv[cell]
        if not np.isfinite(hc):  # unknown: take the measurement
            h[cell], vv[cell] = z, s2
            fused += 1
            continue
        d = z - hc
        if abs(d) > gate * np.sqrt(vc + s2):  # outside the Mahalanobis gate
            if d > 0:  # something new stands there: reset
                h[cell], vv[cell] = z, s2
                fused += 1
                reset += 1
            else:
                rejected += 1
            continue
        h[cell] = (hc * s2 + z * vc) / (vc + s2)  # Kalman
        vv[cell] = vc * s2 / (vc + s2)
        fused += 1
    return pts.shape[0], fused, rejected, reset, outside, invalid


@kernel()
def _height_at(h, ox, oy, res, x, y):
    """`MapSnapshot.height_at` compiled (the foothold prediction reads ~100 points a tick)."""
    ny, nx = h.shape
    eps = 1e-9  # cells: rounding must not make the outermost cell centres unknown
    out = np.full(x.shape[0], np.nan)
    for m in range(x.shape[0]):
        u = (x[m] - ox) / res - 0.5
        v = (y[m] - oy) / res - 0.5
        if not (u >= -eps and u <= nx - 1 + eps and v >= -eps and v <= ny - 1 + eps):
            continue  # outside the cell centres' span, or NaN
        out[m] = bilinear_at(h, u, v)  # NaN * 0 is NaN: an unknown neighbour makes it unknown
    return out


@kernel()
def bilinear_at(grid, u, v):
    """Bilinear read of grid (ny, nx) at fractional cell indices u (column), v (row), clamped
    to the cell centres' span [0, n - 1]."""
    ny, nx = grid.shape
    u = min(max(u, 0.0), nx - 1.0)
    v = min(max(v, 0.0), ny - 1.0)
    i = min(int(np.floor(u)), max(nx - 2, 0))
    j = min(int(np.floor(v)), max(ny - 2, 0))
    fu, fv = u - i, v - j
    i1, j1 = min(i + 1, nx - 1), min(j + 1, ny - 1)
    bottom = (1 - fu) * grid[j, i] + fu * grid[j, i1]
    top = (1 - fu) * grid[j1, i] + fu * grid[j1, i1]
    return (1 - fv) * bottom + fv * top


def _shifted(a: np.ndarray, sx: int, sy: int, fill: float) -> np.ndarray:
    """a moved so that new[iy, ix] = a[iy + sy, ix + sx]; cells that enter are ``fill``."""
    ny, nx = a.shape
    out = np.full_like(a, fill)
    if abs(sx) < nx and abs(sy) < ny:
        dst = np.s_[max(0, -sy) : ny - max(0, sy), max(0, -sx) : nx - max(0, sx)]
        src = np.s_[max(0, sy) : ny - max(0, -sy), max(0, sx) : nx - max(0, -sx)]
        out[dst] = a[src]
    return out


def _xy(value, name: str) -> np.ndarray:
    xy = np.asarray(value, float).reshape(-1)
    if xy.size not in (2, 3) or not np.all(np.isfinite(xy[:2])):
        raise ValueError(f"{name} must be a finite (2,) or (3,) position, got {value!r}")
    return xy[:2]


class ElevationMap:
    """The robot-centric elevation map (see the module docstring for the rules)."""

    def __init__(self, spec: MapSpec, centre_xy_m=(0.0, 0.0)):
        self.spec = spec
        self._n = spec.cells
        self._res = float(spec.resolution_m)
        self._anchor = _xy(centre_xy_m, "centre_xy_m").copy()  # centre of lattice cell (0, 0)
        self._centre_idx = np.zeros(2, np.int64)  # lattice index of the centre cell
        self._height = np.full((self._n, self._n), np.nan)
        self._var = np.full((self._n, self._n), np.inf)
        self._stamp = -np.inf

    @property
    def centre_xy_m(self) -> np.ndarray:
        """World xy (m) of the centre of the centre cell [n // 2, n // 2]."""
        return self._anchor + self._centre_idx * self._res

    @property
    def origin_xy_m(self) -> np.ndarray:
        """World xy (m) of the lower-left corner of cell [0, 0]."""
        return self.centre_xy_m - (self._n // 2 + 0.5) * self._res

    def move_to(self, body_xy_m, added_variance_m2: float = 0.0) -> None:
        """Recentre on the body's world xy (m) and grow known variances by added_variance_m2.

        The grid shifts by whole cells only (to the cell that contains the body); cells that
        enter are unknown. added_variance_m2 (m^2, >= 0) is the odometry's position variance
        accumulated since the last call; variances stay capped at spec.max_variance_m2.
        """
        added = float(added_variance_m2)
        if not (0.0 <= added < np.inf):
            raise ValueError(f"added_variance_m2 must be finite and >= 0, got {added_variance_m2}")
        target = np.floor((_xy(body_xy_m, "body_xy_m") - self._anchor) / self._res + 0.5)
        sx, sy = (target.astype(np.int64) - self._centre_idx).tolist()
        if sx or sy:
            self._height = _shifted(self._height, sx, sy, np.nan)
            self._var = _shifted(self._var, sx, sy, np.inf)
            self._centre_idx += (sx, sy)
        if added > 0.0:  # known cells only: unknown ones stay inf
            known = np.isfinite(self._var)
            self._var[known] = np.minimum(self._var[known] + added, self.spec.max_variance_m2)

    def fuse(
        self, points_world: np.ndarray, sensor_origin_world: np.ndarray, stamp_s: float
    ) -> FuseStats:
        """Fuse one depth frame: points (m, 3) and the sensor origin (3,), world frame, m.

        Non-finite points are dropped (counted as invalid), points outside the map dropped
        (counted as outside). The rules are in the module docstring.
        """
        pts = np.asarray(points_world, float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points_world must be (m, 3), got shape {pts.shape}")
        origin = np.asarray(sensor_origin_world, float)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"sensor_origin_world must be a finite (3,), got {origin!r}")
        if not np.isfinite(stamp_s):
            raise ValueError(f"stamp_s must be finite, got {stamp_s}")
        spec = self.spec
        low = self._centre_idx - self._n // 2
        counts = _fuse(
            np.ascontiguousarray(pts),
            origin,
            self._height,
            self._var,
            float(self._anchor[0]),
            float(self._anchor[1]),
            self._res,
            int(low[0]),
            int(low[1]),
            spec.noise_at_1m_m,
            spec.min_sigma_m,
            spec.max_variance_m2,
            spec.gate_sigmas,
        )
        self._stamp = float(stamp_s)
        return FuseStats(*(int(c) for c in counts))

    def set_known_ground(
        self, centre_xy_m, radius_m: float, height_m: float, variance_m2: float
    ) -> None:
        """Prior: cells whose centre lies within radius_m (m) of centre_xy_m (world xy, m)
        become known at height_m (world z, m) with variance_m2 (m^2, capped), overwriting what
        they held (e.g. the ground under the stance at start-up, which the camera cannot see).
        """
        if not (np.isfinite(radius_m) and radius_m >= 0 and np.isfinite(height_m)):
            raise ValueError(f"bad radius_m {radius_m} or height_m {height_m}")
        if not (0 < variance_m2 < np.inf):
            raise ValueError(f"variance_m2 must be positive and finite, got {variance_m2}")
        cx, cy = _xy(centre_xy_m, "centre_xy_m")
        x, y = self.snapshot().cell_centres()
        disc = (x - cx) ** 2 + (y - cy) ** 2 <= radius_m**2
        self._height[disc] = height_m
        self._var[disc] = min(float(variance_m2), self.spec.max_variance_m2)

    def snapshot(self, stamp_s=None) -> MapSnapshot:
        """Read-only copies of the map; stamp_s defaults to the last fused frame's (-inf)."""
        arrays = [self.origin_xy_m, self._height.copy(), self._var.copy()]
        for a in arrays:
            a.flags.writeable = False
        stamp = self._stamp if stamp_s is None else float(stamp_s)
        return MapSnapshot(arrays[0], self._res, arrays[1], arrays[2], stamp)
