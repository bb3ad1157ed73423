"""Potential fields over an elevation map (Eq. 6-7): danger maps, the separable Gaussian sum
against the paper's brute-force sum, the descent direction at edges, the registry, sampling."""

from __future__ import annotations

import numpy as np
import pytest

from daisy_runtime.planning.potential_field import (
    DANGER_FIELDS,
    FieldSpec,
    PotentialField,
    brute_force_potential,
    build_field,
    danger_map,
    register_danger_field,
    slope,
)

RES = 0.05
N = 60
ORIGIN = np.array([-1.5, -1.5])  # lower-left corner of cell [0, 0]
RISER = 0.145  # the paper's first three steps


def centre(i: int) -> float:
    """World coordinate of the centre of cell index i (either axis, ORIGIN is symmetric)."""
    return ORIGIN[0] + (i + 0.5) * RES


def box_and_step() -> np.ndarray:
    """Flat ground, an 8 cm box (15 x 10 cm) on it, a riser between columns 39 and 40."""
    h = np.zeros((N, N))
    h[:, 40:] = RISER
    h[20:22, 12:15] = 0.08
    return h


def relative_errors(height, spec, ground_m=None) -> tuple[float, float]:
    fast = build_field(height, ORIGIN, RES, spec, ground_m)
    p, gx, gy = brute_force_potential(height, ORIGIN, RES, spec, ground_m, gradient=True)
    err_p = np.abs(fast.p - p).max() / p.max()
    err_g = np.hypot(fast.dp_dx - gx, fast.dp_dy - gy).max() / np.hypot(gx, gy).max()
    return err_p, err_g


@pytest.mark.parametrize(
    "spec",
    [
        FieldSpec(kind="gradient"),
        FieldSpec(kind="height"),
        FieldSpec(kind="gradient", unknown_g=0.5),  # unknown cells dangerous too
        FieldSpec(kind="gradient", eta_m2=5e-4),  # sigma ~ 0.4 cell
        FieldSpec(kind="height", eta_m2=3e-4),  # sigma ~ 0.25 cell
        FieldSpec(kind="height", eta_m2=5e-5),  # sigma ~ 0.1 cell
    ],
)
def test_matches_brute_force_on_box_and_step(spec):
    h = box_and_step()
    h[45:52, 5:12] = np.nan  # an unseen patch
    err_p, err_g = relative_errors(h, spec)
    # Exact to rounding and to the tails cut below e^-60 of each peak; those show only where
    # sigma is a tenth of a cell and the gradient at cell centres is itself ~1e-11 of its scale.
    assert err_p < 1e-12 and err_g < 1e-8


def test_noisy_map_with_every_sigma_is_exact():
    """A noisy map puts g anywhere from the threshold to the risers' (sigma over a range of 10)."""
    rng = np.random.default_rng(3)
    h = box_and_step() + rng.normal(0.0, 0.003, (N, N))
    spec = FieldSpec()
    g = danger_map(h, RES, spec)
    sigma = np.sqrt(spec.eta_m2 / g[g > 0])
    assert sigma.max() / sigma.min() > 5 and (g > 0).sum() > 500
    err_p, err_g = relative_errors(h, spec)
    assert err_p < 1e-12 and err_g < 1e-12


@pytest.fixture
def field_named():
    """Registers test fields and removes them afterwards (the registry is module state)."""
    added = []

    def register(name, fn):
        register_danger_field(name)(fn)
        added.append(name)

    yield register
    for name in added:
        DANGER_FIELDS.pop(name, None)


def test_one_gaussian_has_eq7s_peak_and_slope(field_named):
    """An isolated cell, g encoded as the height: Eq. 7's normalised Gaussian, its peak
    1 / (2 pi sigma^2) at the cell and its steepest slope at one sigma."""
    field_named("g_is_height", lambda h, res, spec, ground: np.nan_to_num(h))
    spec = FieldSpec(kind="g_is_height", eta_m2=0.05)
    g = np.zeros((N, N))
    g[30, 30] = 0.2  # sigma = 0.5 m = 10 cells
    field = build_field(g, ORIGIN, RES, spec)
    var = spec.eta_m2 / 0.2
    assert field.p[30, 30] == pytest.approx(1 / (2 * np.pi * var), rel=1e-12)
    # one sigma (10 cells) to the right: dP/dX = -x / var * P
    x = 10 * RES
    expect = -x / var * np.exp(-0.5 * x * x / var) / (2 * np.pi * var)
    assert field.dp_dx[30, 40] == pytest.approx(expect, rel=1e-12)
    assert field.dp_dy[30, 40] == pytest.approx(0.0, abs=1e-12)


def test_descent_points_away_from_box_and_step():
    h = box_and_step()
    step = build_field(h, ORIGIN, RES, FieldSpec(kind="gradient"))
    ys = centre(np.array([20, 30, 40]))[:, None]
    lower, upper = centre(np.array([34, 35, 36])), centre(np.array([42, 43, 44]))
    for xs, away in ((lower, -1.0), (upper, 1.0)):  # riser cells: columns 39 and 40
        _, dx, _ = step.sample(xs[None, :] + 0.01, ys)
        assert np.all(-dx * away > 0)
    # the box, from every side, in both fields: descent points away from its centre
    cy, cx = centre(20.5), centre(13.0)
    for kind in ("height", "gradient"):
        box = build_field(h, ORIGIN, RES, FieldSpec(kind=kind))
        for dist in (0.15, 0.2, 0.25):
            for nx, ny in ((1, 0), (-1, 0), (0, 1), (0, -1), (0.7, 0.7), (-0.7, 0.6)):
                for offset in (-0.03, 0.0, 0.03):
                    x, y = cx + nx * dist - ny * offset, cy + ny * dist + nx * offset
                    _, dx, dy = box.sample(x, y)
                    assert -(dx * nx + dy * ny) > 0, (kind, dist, nx, ny)


def test_height_field_marks_the_box_not_the_ground():
    rng = np.random.default_rng(0)
    h = rng.normal(0.0, 0.002, (N, N))
    h[20:22, 12:15] = 0.08
    h[40:42, 40:43] = 0.02  # below the 3 cm threshold
    g = danger_map(h, RES, FieldSpec(kind="height", threshold=0.03))
    box = np.zeros((N, N), bool)
    box[20:22, 12:15] = True
    np.testing.assert_array_equal(g > 0, box)
    assert np.allclose(g[box], (0.08 - np.percentile(h, 20)) / RES, rtol=0.02)  # ~1.6
    given = danger_map(h + 0.5, RES, FieldSpec(kind="height"), ground_m=0.5)
    np.testing.assert_array_equal(given > 0, box)


def test_gradient_field_marks_step_edges_not_treads():
    h = np.zeros((N, N))
    for k, start in enumerate((10, 20, 30, 40, 50)):  # five 10-cell treads
        h[:, start:] = RISER * (k + 1)
    g = danger_map(h, RES, FieldSpec(kind="gradient"))
    edges = np.zeros(N, bool)
    edges[[9, 10, 19, 20, 29, 30, 39, 40, 49, 50]] = True
    np.testing.assert_array_equal(g > 0, np.broadcast_to(edges, (N, N)))
    assert np.allclose(g[:, edges], RISER / (2 * RES))  # central differences: 1.45


def test_stairs_threshold_marks_noisy_risers_not_noisy_treads():
    """Eq. 6's threshold in configs/stairs.yaml is the paper's 0.03 m per cell as a slope: on a
    stairs map with the simulated map's noise (sigma 8-15 mm a cell) it marks every riser and
    next to none of the treads; the same 0.03 read as a slope marks a good part of the treads
    (the plateau of P that gave the descent nothing to follow)."""
    from daisy_runtime.config import load_scenario

    from .conftest import CONFIGS

    ctrl = load_scenario(CONFIGS / "stairs.yaml").controller
    assert ctrl.field == "gradient"
    assert ctrl.danger_threshold_m == 0.03  # the paper's, per cell
    spec = FieldSpec.per_cell("gradient", ctrl.danger_threshold_m, ctrl.eta, RES)
    assert spec.threshold == pytest.approx(0.03 / RES)  # as a slope
    rng = np.random.default_rng(7)
    h = np.zeros((N, N))
    risers = (10, 20, 30, 40, 50)  # five 10-cell (0.5 m) treads
    for k, start in enumerate(risers):
        h[:, start:] = RISER * (k + 1)
    h += rng.normal(0.0, 1.0, h.shape) * rng.uniform(0.008, 0.015, h.shape)
    near = np.zeros(N, bool)
    for start in risers:
        near[start - 1 : start + 1] = True  # the two cells either side of each riser
    tread = np.broadcast_to(~near, (N, N))
    g = danger_map(h, RES, spec)
    assert np.all(g[:, near] > 0)
    assert np.mean(g[tread] > 0) < 0.01
    literal = danger_map(h, RES, FieldSpec(kind="gradient", threshold=0.03))
    assert np.mean(literal[tread] > 0) > 0.5


def test_slope_is_np_gradient_and_uses_known_neighbours_only():
    rng = np.random.default_rng(1)
    h = rng.normal(0.0, 0.05, (12, 9))
    np.testing.assert_allclose(slope(h, RES), np.hypot(*np.gradient(h, RES)))
    h = np.zeros((7, 7))
    h[:, 4:] = 0.1
    h[:, 4] = np.nan  # the riser unseen: the cells beside it see only their own side
    g = slope(h, RES)
    assert np.isnan(g[:, 4]).all()
    np.testing.assert_allclose(g[:, [3, 5]], 0.0)
    lonely = np.full((5, 5), np.nan)
    lonely[2, 2] = 1.0  # no known neighbour: no gradient, not dangerous
    assert danger_map(lonely, RES, FieldSpec()).max() == 0.0


@pytest.mark.parametrize("kind", ["gradient", "height"])
def test_unknown_cells_are_dangerous_only_with_unknown_g(kind):
    h = box_and_step()
    h[45:52, 5:12] = np.nan
    unknown = np.isnan(h)
    assert np.all(danger_map(h, RES, FieldSpec(kind=kind))[unknown] == 0)
    g = danger_map(h, RES, FieldSpec(kind=kind, unknown_g=2.0))
    assert np.all(g[unknown] == 2.0)
    np.testing.assert_array_equal(g[~unknown], danger_map(h, RES, FieldSpec(kind=kind))[~unknown])


def test_a_registered_field_is_usable_by_name(field_named):
    field_named("everything_above_1m", lambda h, res, spec, ground: np.where(h > 1.0, 1.0, 0.0))
    h = np.zeros((N, N))
    h[30, 30] = 1.2
    field = build_field(h, ORIGIN, RES, FieldSpec(kind="everything_above_1m"))
    assert field.danger[30, 30] == 1.0 and np.count_nonzero(field.danger) == 1
    assert field.p.argmax() == 30 * N + 30
    assert abs(field.p[30, 30] * 2 * np.pi * 0.05 - 1) < 1e-3
    with pytest.raises(ValueError, match="already registered"):
        register_danger_field("everything_above_1m")(lambda *a: None)


def test_an_unknown_field_name_raises_key_error_naming_the_known_ones():
    with pytest.raises(KeyError, match="gradient.*height"):
        build_field(np.zeros((4, 4)), ORIGIN, RES, FieldSpec(kind="lava"))


def test_sample_is_bilinear_and_zero_outside():
    rng = np.random.default_rng(2)
    iy, ix = np.mgrid[0:8, 0:10]
    linear = 1.0 + 2.0 * ix - 3.0 * iy
    values = rng.normal(size=(8, 10))
    field = PotentialField(ORIGIN, RES, values, linear, -linear, np.zeros((8, 10)))
    p, dx, dy = field.sample(centre(ix), centre(iy))
    np.testing.assert_allclose(p, values, rtol=0, atol=1e-12)  # float rounding of the centres
    fx, fy = rng.uniform(0, 9, 50), rng.uniform(0, 7, 50)  # anywhere between centres
    _, dx, dy = field.sample(centre(fx), centre(fy))
    np.testing.assert_allclose(dx, 1.0 + 2.0 * fx - 3.0 * fy)
    np.testing.assert_allclose(dy, -dx)
    edge = field.sample(ORIGIN[0] + 0.2 * RES, centre(3))  # half-cell border: edge value
    assert edge[0] == pytest.approx(values[3, 0])
    outside = field.sample(
        [ORIGIN[0] - 1e-6, ORIGIN[0] + 10 * RES, 0.0, np.nan], [0.0, -1.4, ORIGIN[1] + 8 * RES, 0]
    )
    for a in outside:
        np.testing.assert_array_equal(a, 0.0)
    assert field.sample(np.zeros((2, 3)), 0.0)[0].shape == (2, 3)


def test_flat_ground_gives_zero_field_and_arrays_are_read_only():
    field = build_field(np.zeros((N, N)), ORIGIN, RES, FieldSpec())
    assert not field.p.any() and not field.dp_dx.any() and not field.danger.any()
    with pytest.raises(ValueError):
        field.p[0, 0] = 1.0
    with pytest.raises(ValueError):
        FieldSpec(eta_m2=0.0)
