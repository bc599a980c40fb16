"""LocalTerrain: exact at posts, within a derived bound on analytic surfaces, exact gradients, no extrapolation."""

from __future__ import annotations

import numpy as np
import pyproj
import pytest
from affine import Affine
from scipy.interpolate import RectBivariateSpline
from terrain_files import write_geotiff

from noe.errors import TerrainError
from noe.terrain import (
    GaussianMountain,
    LocalFrame,
    LocalTerrain,
    SineHills,
    TerrainSurface,
    demo_dem_path,
    load_terrain,
    read_dem,
)

SUMMIT_POST = (46.2, -121.49166666666667)  # the DTED0 post nearest Mt. Adams' summit: 3643 m
LEBESGUE = 1.6  # ≥ the ∞-norm of cubic-spline interpolation on a uniform mesh (≈ 1.55), see the bound below


# -- exactness where nodes coincide with posts -----------------------------------------------------
def test_exact_at_posts_of_a_projected_grid_aligned_with_the_local_grid(tmp_path):
    """A GeoTIFF in the frame's own aeqd CRS with 25 m posts on the local grid: nodes are the posts."""
    frame = LocalFrame(46.2, -121.5)
    rng = np.random.default_rng(7)
    posts = rng.uniform(500.0, 1500.0, (161, 161))  # rough data: exactness must not depend on smoothness
    transform = Affine(25.0, 0, -2000.0 - 12.5, 0, -25.0, 2000.0 + 12.5)  # post (0, 0) at e=-2000, n=+2000
    path = write_geotiff(tmp_path / "aeqd.tif", posts, frame.crs.to_wkt(), transform)
    t = load_terrain(path, frame, (-1500.0, 1500.0), (-1500.0, 1500.0), spacing_m=25.0)
    expected = posts[20:141, 20:141][::-1]  # rows of the file run north → south, nodes south → north
    assert np.abs(t.node_elevation - expected).max() < 1e-6
    n, e = np.meshgrid(t.n_nodes, t.e_nodes, indexing="ij")
    assert np.abs(t.elevation(n, e) - expected).max() < 1e-6


def test_exact_at_the_summit_post_with_origin_on_it(adams):
    assert adams.elevation(0.0, 0.0) == pytest.approx(3643.0, abs=1e-6)


# -- error on analytic surfaces --------------------------------------------------------------------
def test_gaussian_on_dted0_like_geographic_posts_within_spline_bound(tmp_path):
    """Bound: for cubic-spline interpolation with spacing H of f ∈ C⁴, |f − s| ≤ (5/384) H⁴ max|f⁗|
    (Hall 1968, clamped ends; our not-a-knot ends sit ≥ 3 posts outside the region).  For the
    tensor product, |f − PₙPₑf| ≤ |f − Pₙf| + ‖Pₙ‖·|f − Pₑf| with ‖Pₙ‖ ≤ 1.6, so
        |error| ≤ (5/384)(Hₙ⁴ + 1.6 Hₑ⁴) max|∂⁴f| + (stage 2 at 25 m: ≈ (25/H)³ smaller, neglected),
    with max|∂⁴f| over all directions = 3A/σ⁴ for a Gaussian of height A and width σ.
    Gradient: |f′ − s′| ≤ (1/24) H³ max|f⁗| (Hall & Meyer 1976), same tensor argument.
    """
    frame = LocalFrame(46.5, -121.5)
    mountain = GaussianMountain(peak_m=1500.0, sigma_m=3000.0, base_m=500.0)
    d = 30.0 / 3600.0  # DTED0: 30″ posts
    lats = 46.75 - d * np.arange(61)
    lons = -121.8 + d * np.arange(73)
    lon, lat = np.meshgrid(lons, lats)
    posts = mountain.elevation(*frame.to_local(lat, lon))
    path = write_geotiff(tmp_path / "g.tif", posts, "EPSG:4326", Affine(d, 0, lons[0] - d / 2, 0, -d, lats[0] + d / 2))
    dem = read_dem(path)
    h_n, h_e = dem.post_spacing_m()
    t = LocalTerrain.from_dem(dem, frame, (-10_000, 10_000), (-10_000, 10_000))
    m4 = 3 * mountain.peak_m / mountain.sigma_m**4
    bound = 5 / 384 * (h_n**4 + LEBESGUE * h_e**4) * m4  # ≈ 0.73 m for 926 m × 640 m posts
    grad_bound = 1 / 24 * (h_n**3 + LEBESGUE * h_e**3) * m4  # ≈ 2.8e-3
    rng = np.random.default_rng(0)
    n, e = rng.uniform(-10_000, 10_000, (2, 100_000))
    err = np.abs(t.elevation(n, e) - mountain.elevation(n, e)).max()
    assert err <= bound  # observed ≈ 0.14 m
    assert err > bound / 100  # the bound is not vacuous: the posts really are coarse
    gn, ge = t.gradient(n, e)
    an, ae = mountain.gradient(n, e)
    assert max(np.abs(gn - an).max(), np.abs(ge - ae).max()) <= grad_bound  # observed ≈ 3.7e-4


def test_sine_hills_on_utm_posts_within_spline_bound(tmp_path):
    """The same bound on a projected (UTM 10N) raster; max|∂⁴f| ≤ Σ A k⁴ for plane waves."""
    frame = LocalFrame(46.2, -121.5)
    hills = SineHills([(60.0, 2500.0, 0.4), (30.0, 1500.0, 2.0, 1.0)], base_m=800.0)
    to_utm = frame.transformer_to("EPSG:32610")
    x0, y0 = to_utm.transform(-4000.0, 4000.0)
    x0, y0 = 90.0 * np.floor(x0 / 90.0), 90.0 * np.ceil(y0 / 90.0)
    xs = x0 + 90.0 * np.arange(100)
    ys = y0 - 90.0 * np.arange(100)
    x, y = np.meshgrid(xs, ys)
    e, n = to_utm.transform(x, y, direction=pyproj.enums.TransformDirection.INVERSE)
    path = write_geotiff(tmp_path / "utm.tif", hills.elevation(n, e), "EPSG:32610",
                         Affine(90.0, 0, x0 - 45.0, 0, -90.0, y0 + 45.0))
    t = load_terrain(path, frame, (-2000, 2000), (-2000, 2000))
    h = 90.0 / 0.9996  # ground spacing ≤ grid spacing / (UTM scale factor), m
    m4 = sum(w.amplitude_m * (2 * np.pi / w.wavelength_m) ** 4 for w in hills.waves)
    bound = 5 / 384 * (1 + LEBESGUE) * h**4 * m4
    rng = np.random.default_rng(3)
    qn, qe = rng.uniform(-2000, 2000, (2, 50_000))
    err = np.abs(t.elevation(qn, qe) - hills.elevation(qn, qe)).max()
    assert err <= bound


# -- the 25 m interpolant and its gradient ---------------------------------------------------------
def test_grid_interpolant_is_scipys_not_a_knot_spline(adams):
    rbs = RectBivariateSpline(adams.n_nodes, adams.e_nodes, adams.node_elevation, s=0)
    rng = np.random.default_rng(5)
    n, e = rng.uniform(-5000, 5000, (2, 20_000))
    assert np.abs(adams.elevation(n, e) - rbs.ev(n, e)).max() < 1e-8
    gn, ge = adams.gradient(n, e)
    assert np.abs(gn - rbs.ev(n, e, dx=1)).max() < 1e-10
    assert np.abs(ge - rbs.ev(n, e, dy=1)).max() < 1e-10


@pytest.mark.parametrize("shape", [(4, 4), (5, 7), (7, 8), (8, 9), (13, 6)])
def test_small_grids_are_scipys_not_a_knot_spline_too(shape):
    """Both coefficient paths (the direct rows under 8 nodes, the Toeplitz solve from 8) on the smallest grids."""
    from noe.terrain.spline import BicubicGrid

    rng = np.random.default_rng(sum(shape))
    values = rng.normal(0.0, 30.0, shape) + 500.0
    h = 25.0
    x, y = h * np.arange(shape[0]), h * np.arange(shape[1])
    rbs = RectBivariateSpline(x, y, values, s=0)
    grid = BicubicGrid(0.0, 0.0, h, values)
    qn, qe = rng.uniform(0.0, x[-1], 500), rng.uniform(0.0, y[-1], 500)
    h_grid, gn, ge = grid.evaluate(qn, qe, grad=True)
    assert np.abs(h_grid - rbs.ev(qn, qe)).max() < 1e-9
    assert np.abs(gn - rbs.ev(qn, qe, dx=1)).max() < 1e-10 and np.abs(ge - rbs.ev(qn, qe, dy=1)).max() < 1e-10


def test_gradient_is_the_derivative_finite_differences(adams):
    rng = np.random.default_rng(11)
    n, e = rng.uniform(-4990, 4990, (2, 2000))
    d = 0.01
    fd_n = (adams.elevation(n + d, e) - adams.elevation(n - d, e)) / (2 * d)
    fd_e = (adams.elevation(n, e + d) - adams.elevation(n, e - d)) / (2 * d)
    gn, ge = adams.gradient(n, e)
    assert np.abs(gn - fd_n).max() < 1e-6 and np.abs(ge - fd_e).max() < 1e-6
    h, gn2, ge2 = adams.elevation_and_gradient(n, e)
    assert np.array_equal(h, adams.elevation(n, e)) and np.array_equal(gn2, gn) and np.array_equal(ge2, ge)


def test_shapes_scalars_and_protocol(adams):
    assert isinstance(adams, TerrainSurface)
    assert isinstance(adams.elevation(10.0, 20.0), float)
    gn, ge = adams.gradient(10.0, 20.0)
    assert isinstance(gn, float) and isinstance(ge, float)
    grid = np.zeros((3, 4))
    assert adams.elevation(grid, 0.0).shape == (3, 4)
    assert adams.gradient(grid, grid)[1].shape == (3, 4)
    assert adams.bounds == (-5000.0, 5000.0, -5000.0, 5000.0)
    assert adams.spacing_m == 25.0 and adams.shape == (401, 401)
    assert adams.contains(np.array([0.0, 5000.0, 5000.1, np.nan]), 0.0).tolist() == [True, True, False, False]


@pytest.mark.parametrize("n, e", [(5000.5, 0.0), (0.0, -5001.0), (np.nan, 0.0)])
def test_queries_outside_raise_naming_point_and_bounds(adams, n, e):
    with pytest.raises(TerrainError, match=r"outside the surface n ∈ \[-5000\.000, 5000\.000\] m"):
        adams.elevation(n, e)
    with pytest.raises(TerrainError, match="outside the surface"):
        adams.gradient(np.array([0.0, n]), np.array([0.0, e]))


def test_outside_message_names_the_first_bad_point(adams):
    with pytest.raises(TerrainError, match=r"\(n=6000\.000 m, e=1\.000 m\).*\(2 of 3 points outside\)"):
        adams.elevation([0.0, 6000.0, 7000.0], [0.0, 1.0, 2.0])


# -- the region against the DEM --------------------------------------------------------------------
def test_region_leaving_the_tile_needs_the_next_tile(dted0):
    """Mt. Adams is 22 km north of the tile's southern edge; a 30 km route south needs n45 too."""
    frame = LocalFrame(*SUMMIT_POST)
    with pytest.raises(TerrainError, match=r"leaves the DEM .*n46\.dt0.*lat 46\.00000…47\.00000"):
        load_terrain(dted0("w122/n46"), frame, (-30_000, 1000), (-1000, 1000))
    t = load_terrain([dted0("w122/n46"), dted0("w122/n45")], frame, (-30_000, 1000), (-1000, 1000))
    # Across the seam (46° N ≈ 22.2 km south) the surface is one smooth spline: gradient steps are tiny.
    n = np.linspace(-23_000, -21_500, 61)
    gn, _ = t.gradient(n, np.zeros_like(n))
    assert np.abs(np.diff(gn)).max() < 0.05


def test_region_in_the_gap_of_a_corner_mosaic(dted0):
    dem = read_dem([dted0("w122/n46"), dted0("w121/n45")])
    frame = LocalFrame(45.7, -121.0)  # on the shared corner's meridian, in n45/w121 ... and the gap west of it
    with pytest.raises(TerrainError, match="gap between tiles"):
        LocalTerrain.from_dem(dem, frame, (-2000, 2000), (-2000, 2000))


def test_region_entirely_in_voids_is_an_error(tmp_path):
    frame = LocalFrame(10.0, 20.0)
    posts = np.full((60, 60), 300.0)
    posts[10:51, 10:51] = np.nan  # a 4 km void around the origin
    path = write_geotiff(tmp_path / "v.tif", posts, frame.crs.to_wkt(), Affine(100, 0, -3000, 0, -100, 3000))
    dem = read_dem(path)
    assert dem.voids_in_files == 41 * 41
    with pytest.raises(TerrainError, match="lies entirely in voids"):
        LocalTerrain.from_dem(dem, frame, (-1000, 1000), (-1000, 1000))
    partial = LocalTerrain.from_dem(dem, frame, (-2400, -1800), (-1000, 1000))
    assert partial.voids_in_region > 0
    assert np.allclose(partial.node_elevation, 300.0)  # filled from a flat neighbourhood


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(n_range=(0, 50), e_range=(0, 1000)), "at least 3 spacings"),
        (dict(n_range=(100, -100), e_range=(0, 1000)), "min < max"),
        (dict(n_range=(0, 1000), e_range=(0, 1000), spacing_m=0.0), "spacing_m must be a positive"),
        (dict(n_range=5, e_range=(0, 1000)), "n_range must be a pair"),
    ],
)
def test_bad_region_arguments(kwargs, message):
    dem = read_dem(demo_dem_path())
    with pytest.raises(TerrainError, match=message):
        LocalTerrain.from_dem(dem, LocalFrame(36.3, -84.25), **kwargs)


def test_demo_dem_terrain():
    t = load_terrain(demo_dem_path(), LocalFrame(36.3, -84.25), (-3000, 3000), (-3000, 3000))
    h = t.node_elevation
    assert 236 - 30 < h.min() and h.max() < 1076 + 30
    assert t.bounds == (-3000.0, 3000.0, -3000.0, 3000.0)


def test_grid_covers_the_requested_range_by_whole_spacings(adams_tile):
    t = load_terrain(adams_tile, LocalFrame(*SUMMIT_POST), (0, 1010), (0, 990), spacing_m=100.0)
    assert t.bounds == (0.0, 1100.0, 0.0, 1000.0)


def test_constructor_from_node_values():
    values = np.add.outer(np.arange(5.0), 10 * np.arange(6.0))
    t = LocalTerrain(LocalFrame(0.5, 0.5), -100.0, 50.0, 10.0, values)
    assert t.bounds == (-100.0, -60.0, 50.0, 100.0)
    assert t.elevation(-80.0, 70.0) == pytest.approx(values[2, 2])
    assert t.gradient(-75.0, 65.0) == pytest.approx((0.1, 1.0))  # a plane is reproduced exactly
    with pytest.raises(TerrainError, match="at least 4 × 4 nodes"):
        LocalTerrain(LocalFrame(0.5, 0.5), 0.0, 0.0, 10.0, values[:3])
