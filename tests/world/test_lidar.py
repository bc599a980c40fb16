"""The scanning LIDAR (issue 13): ranges against closed forms, obstacles, noise, dropouts, wire detection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from noe.errors import ConfigError
from noe.obstacles.model import Cylinder, Wire, place
from noe.terrain import Flat, Ramp, SineHills, Wave
from noe.terrain.truth import LocalGrid
from noe.world.lidar import (
    KIND_CYLINDER,
    KIND_TERRAIN,
    KIND_WIRE,
    ScanningLidar,
    ScanPattern,
    march_rays,
    terrain_hulls,
)

BOUNDS = (-1000.0, 1000.0, -1000.0, 1000.0)
GRID = LocalGrid.covering(BOUNDS, 25.0)
BASE, AGL = 100.0, 6.0
ONE_BEAM = ScanPattern(azimuth_fov_deg=0.01, elevation_min_deg=-0.005, elevation_max_deg=0.005, n_azimuth=1,
                       n_elevation=1, interlace=1)  # one beam along the nose


def _grid_of(surface):
    return GRID.surface(surface.elevation(*GRID.mesh()))


def _lidar(terrain, obstacles=(), seed=0, **kw):
    lid = ScanningLidar(terrain, obstacles, **kw)
    lid.reset(np.random.default_rng(seed))
    return lid


def _unit(v):
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("grid", [False, True], ids=["analytic", "grid"])
def test_flat_ranges_are_agl_over_sin_depression(grid):
    flat = Flat(BASE, bounds=BOUNDS)
    terrain = _grid_of(flat) if grid else flat
    lid = _lidar(terrain, sigma_range_m=0.0, dropout=0.0)
    pos = np.array([10.0, -20.0, -(BASE + AGL)])
    ranges, kind, dirs, _ = lid.cast(pos, np.zeros(3))
    depression = np.arcsin(dirs[:, 2])  # NED: +d is down
    expect = np.where(depression > 0, AGL / np.sin(np.where(depression > 0, depression, 1.0)), np.nan)
    expect = np.where(expect <= lid.range_max_m, expect, np.nan)
    assert np.array_equal(np.isnan(ranges), np.isnan(expect))
    ok = ~np.isnan(expect)
    assert ok.sum() > 500
    assert np.max(np.abs(ranges[ok] - expect[ok])) < 1e-3  # the refinement's bracket
    assert np.all(kind[ok] == KIND_TERRAIN)


@pytest.mark.parametrize("grid", [False, True], ids=["analytic", "grid"])
def test_ramp_ranges_against_the_plane_intersection(grid):
    slope, uphill = math.radians(12.0), math.radians(30.0)
    ramp = Ramp(slope, uphill, BASE, bounds=BOUNDS)
    terrain = _grid_of(ramp) if grid else ramp  # a bicubic spline reproduces a plane exactly
    lid = _lidar(terrain, sigma_range_m=0.0, dropout=0.0)
    pos = np.array([-50.0, 30.0, -(float(ramp.elevation(-50.0, 30.0)) + AGL)])
    euler = np.array([math.radians(3.0), math.radians(-4.0), math.radians(20.0)])
    ranges, _, dirs, _ = lid.cast(pos, euler)
    gn, ge = math.tan(slope) * math.cos(uphill), math.tan(slope) * math.sin(uphill)
    # −(p_d + r d_d) = BASE + gn (p_n + r d_n) + ge (p_e + r d_e)
    #   →  r = (−p_d − BASE − gn p_n − ge p_e) / (d_d + gn d_n + ge d_e)
    den = dirs[:, 2] + gn * dirs[:, 0] + ge * dirs[:, 1]
    with np.errstate(divide="ignore"):
        r = (-pos[2] - BASE - gn * pos[0] - ge * pos[1]) / den
    expect = np.where((den > 0) & (r <= lid.range_max_m), r, np.nan)
    assert np.array_equal(np.isnan(ranges), np.isnan(expect))
    ok = ~np.isnan(expect)
    assert ok.sum() > 500
    assert np.max(np.abs(ranges[ok] - expect[ok])) < 1e-3


def test_compiled_march_matches_the_numpy_reference():
    hills = SineHills([Wave(15.0, 400.0, 0.3), Wave(6.0, 130.0, 2.0, 1.0)], BASE, bounds=BOUNDS)
    grid = _grid_of(hills)
    rng = np.random.default_rng(5)
    origins = np.column_stack([rng.uniform(-500, 500, 400), rng.uniform(-500, 500, 400), np.zeros(400)])
    origins[:, 2] = -(grid.elevation(origins[:, 0], origins[:, 1]) + rng.uniform(2, 40, 400))
    dirs = _unit(np.column_stack([rng.normal(size=400), rng.normal(size=400), rng.uniform(0.02, 0.6, 400)]))
    fast = march_rays(grid, origins, dirs, 150.0, step_min_m=0.5)
    ref = march_rays(_AsGeneric(grid), origins, dirs, 150.0, step_min_m=0.1)
    both = ~np.isnan(ref)
    assert both.sum() > 200
    assert np.array_equal(np.isnan(fast), np.isnan(ref))
    assert np.max(np.abs(fast[both] - ref[both])) < 2e-3


def test_sub_cell_hulls_are_exact_on_a_plane():
    # A bicubic spline reproduces a plane; the Bézier points of a plane lie on it, so each sub-cell's top is the
    # plane's value at its highest corner and both bounds of each partial derivative are the plane's slope.
    slope, uphill = math.radians(12.0), math.radians(30.0)
    grid = _grid_of(Ramp(slope, uphill, BASE, bounds=BOUNDS))
    top, rates = terrain_hulls(grid, split=2)
    w = GRID.spacing_m / 2
    gn, ge = math.tan(slope) * math.cos(uphill), math.tan(slope) * math.sin(uphill)  # both > 0: the far corner
    p, q = np.meshgrid(np.arange(top.shape[0]), np.arange(top.shape[1]), indexing="ij")
    expect = BASE + gn * (GRID.n0_m + (p + 1) * w) + ge * (GRID.e0_m + (q + 1) * w)
    assert np.max(np.abs(top - expect)) < 1e-9
    assert np.max(np.abs(rates - [gn, gn, ge, ge])) < 1e-9


def test_sub_cell_hulls_bound_rough_terrain():
    rng = np.random.default_rng(3)
    rough = GRID.surface(BASE + 20.0 * rng.standard_normal(GRID.shape))  # white relief: the spline overshoots
    top, rates = terrain_hulls(rough, split=2)
    n = rng.uniform(BOUNDS[0], BOUNDS[1], 50_000)
    e = rng.uniform(BOUNDS[2], BOUNDS[3], 50_000)
    w = GRID.spacing_m / 2
    p = np.minimum(((n - GRID.n0_m) / w).astype(int), top.shape[0] - 1)
    q = np.minimum(((e - GRID.e0_m) / w).astype(int), top.shape[1] - 1)
    z = rough.elevation(n, e)
    assert np.all(z <= top[p, q] + 1e-9)
    # A bound, not a wall: median slack 10.0 m (whole cells' Bézier hulls 22.5 m, the B-spline coefficients' 118 m).
    assert np.median(top[p, q] - z) < 12.0
    d_n, d_e = rough.gradient(n, e)
    r = rates[p, q]
    assert np.all((d_n <= r[:, 0] + 1e-9) & (d_n >= r[:, 1] - 1e-9) & (d_e <= r[:, 2] + 1e-9) & (d_e >= r[:, 3] - 1e-9))


def _edge_rays(grid):
    """Rays the traversal could get wrong: along the axes from sub-cell boundaries, through sub-cell corners,
    vertical (down and up, also on the grid's edge), from the grid's edge, climbing; (origins, dirs)."""
    w = GRID.spacing_m / 2  # the hulls' sub-cell
    o, d = [], []
    for k in range(20):
        n0, e0 = -400.0 + k * 3 * w, -300.0 + k * w  # on sub-cell boundaries
        h = float(grid.elevation(n0, e0))
        for dn, de, dd in ((1, 0, 0.05), (-1, 0, 0.08), (0, 1, 0.1), (0, -1, 0.03), (1, 1, 0.1), (-1, 1, 0.12),
                           (0, 0, 1), (0, 0, -1), (1, 0, -0.05)):
            o.append((n0, e0, -(h + 2.0 + k)))
            d.append((dn, de, dd))
    for n0, e0 in ((BOUNDS[0], 0.0), (0.0, BOUNDS[3]), (BOUNDS[1], BOUNDS[2])):  # on the grid's edge
        h = float(grid.elevation(n0, e0))
        o += [(n0, e0, -(h + 5.0))] * 3
        d += [(0, 0, 1), (1 if n0 < 0 else -1, 0.3, 0.1), (0.2, -1 if e0 > 0 else 1, 0.05)]
    return np.array(o), _unit(np.array(d, dtype=float))


@pytest.mark.parametrize("r_min", [0.0, 20.0])
def test_compiled_march_on_the_traversal_s_edge_cases_matches_the_numpy_reference(r_min):
    rng = np.random.default_rng(6)
    grid = GRID.surface(BASE + 20.0 * rng.standard_normal(GRID.shape))  # rough: many sub-cells near the beam
    origins, dirs = _edge_rays(grid)
    fast = march_rays(grid, origins, dirs, 150.0, r_min=r_min)
    ref = march_rays(_AsGeneric(grid), origins, dirs, 150.0, r_min=r_min, step_min_m=0.02, tol_m=1e-4)
    both = ~np.isnan(ref)
    assert both.sum() > 60
    assert np.array_equal(np.isnan(fast), np.isnan(ref))
    assert np.max(np.abs(fast[both] - ref[both])) < 2e-3  # the two brackets (1 mm, 0.1 mm) and the 2 cm steps


@pytest.mark.parametrize("bad", [{"step_min_m": 0.0}, {"tol_m": -1e-3}, {"r_min": 200.0}, {"r_min": -1.0},
                                 {"step_min_m": float("nan")}])
def test_march_settings_out_of_range_are_a_config_error(bad):
    grid = _grid_of(Flat(BASE, bounds=BOUNDS))
    with pytest.raises(ConfigError, match="ray march"):
        march_rays(grid, [[0.0, 0.0, -(BASE + 6.0)]], [[0.0, 0.0, 1.0]], 150.0, **bad)
    with pytest.raises(ConfigError, match="ray march"):
        ScanningLidar(grid, **{k: v for k, v in bad.items() if k in ("step_min_m", "tol_m")} or {"step_min_m": 0.0})


def test_march_with_no_rays_returns_no_ranges():
    grid = _grid_of(Flat(BASE, bounds=BOUNDS))
    assert march_rays(grid, np.zeros((0, 3)), [[0.0, 0.0, 1.0]], 150.0).shape == (0,)
    assert march_rays(grid, [[0.0, 0.0, -(BASE + 6.0)]], np.zeros((0, 3)), 150.0).shape == (0,)


class _AsGeneric:
    """A grid surface seen through the generic interface only (forces the numpy march)."""

    def __init__(self, surface):
        self.s = surface

    def contains(self, n, e):
        return self.s.contains(n, e)

    def elevation(self, n, e):
        return self.s.elevation(n, e)


def test_no_range_below_ground_or_off_the_map():
    grid = _grid_of(Flat(BASE, bounds=BOUNDS))
    down = np.array([[0.0, 0.0, 1.0]])
    assert np.isnan(march_rays(grid, [[0.0, 0.0, -(BASE - 1.0)]], down, 150.0))[0]  # starts underground
    level = _unit(np.array([[1.0, 0.0, 0.001]]))
    assert np.isnan(march_rays(grid, [[900.0, 0.0, -(BASE + 6.0)]], level, 150.0))[0]  # leaves at n = 1000
    assert march_rays(grid, [[0.0, 0.0, -(BASE + 6.0)]], down, 150.0)[0] == pytest.approx(6.0, abs=1e-3)


def test_cylinder_ranges_against_the_circle():
    flat = Flat(BASE, bounds=BOUNDS)
    tree = place([Cylinder(60.0, 5.0, 3.0, 25.0)], flat)
    pattern = ScanPattern(azimuth_fov_deg=20.0, elevation_min_deg=-0.005, elevation_max_deg=0.005, n_azimuth=41,
                          n_elevation=1, interlace=1)
    lid = _lidar(flat, tree, pattern=pattern, sigma_range_m=0.0, dropout=0.0)
    pos = np.array([0.0, 0.0, -(BASE + AGL)])
    ranges, kind, dirs, _ = lid.cast(pos, np.zeros(3))
    # Horizontal beam at azimuth a, circle of centre D(cos b, sin b) and radius R:
    #   r = D cos(a−b) − √(R² − D² sin²(a−b)).
    az = np.arctan2(dirs[:, 1], dirs[:, 0])
    dist, bearing = math.hypot(60.0, 5.0), math.atan2(5.0, 60.0)
    inner = 9.0 - (dist * np.sin(az - bearing)) ** 2
    expect = np.where(inner >= 0, dist * np.cos(az - bearing) - np.sqrt(np.maximum(inner, 0)), np.nan)
    assert np.array_equal(np.isnan(ranges), np.isnan(expect)) and (~np.isnan(expect)).sum() >= 3
    ok = ~np.isnan(expect)
    assert np.max(np.abs(ranges[ok] - expect[ok])) < 1e-9
    assert np.all(kind[ok] == KIND_CYLINDER)
    # From above, a beam straight down meets the top disk at its height.
    r = lid.cast(np.array([60.0, 5.0, -(BASE + 40.0)]), np.array([0.0, -math.pi / 2, 0.0]))[0]
    assert r[20] == pytest.approx(40.0 - 25.0, abs=1e-9)


def test_range_noise_and_dropout_rate():
    flat = Flat(BASE, bounds=BOUNDS)
    lid = _lidar(flat, sigma_range_m=0.05, dropout=0.1, seed=3)
    pos = np.array([0.0, 0.0, -(BASE + AGL)])
    truth_r = lid.cast(pos, np.zeros(3))[0]
    n_valid = int(np.sum(~np.isnan(truth_r)))
    errors, dropped = [], 0
    for _ in range(8):
        cloud = lid.scan(pos, np.zeros(3))
        idx = lid.scan_index - 1
        exact = lid.cast(pos, np.zeros(3), idx)[0][cloud.beam]
        errors.append(cloud.range_m - exact)
        dropped += cloud.n_dropped
        assert np.allclose(cloud.points_ned, pos + cloud.range_m[:, None] * cloud.direction_ned)
    trials = 8 * n_valid
    assert dropped / trials == pytest.approx(0.1, abs=4 * math.sqrt(0.1 * 0.9 / trials))
    e = np.concatenate(errors)
    assert e.std() == pytest.approx(0.05, rel=4 / math.sqrt(2 * e.size))
    assert abs(e.mean()) < 4 * 0.05 / math.sqrt(e.size)


def test_scans_are_deterministic_per_seed():
    flat = Flat(BASE, bounds=BOUNDS)
    pos = np.array([0.0, 0.0, -(BASE + AGL)])
    a, b, c = (_lidar(flat, seed=s).scan(pos, np.zeros(3)) for s in (1, 1, 2))
    assert np.array_equal(a.points_ned, b.points_ned) and np.array_equal(a.beam, b.beam)
    assert not np.array_equal(a.range_m, c.range_m)


def _pd(r, d, lid):
    """The module docstring's detection model, written out again."""
    footprint = 0.01 + 3e-3 * r
    q = min(1.0, 4 * d / (math.pi * footprint)) * (150.0 / r) ** 2
    return norm.cdf(10 * math.log10(q) / 2.0)


@pytest.mark.parametrize("r", [30.0, 59.0, 75.0, 120.0])
def test_wire_detection_probability_against_range(r):
    flat = Flat(BASE, bounds=BOUNDS)
    wire = place([Wire(((r, -80.0), (r, 80.0)), (AGL, AGL), name="line")], flat)
    lid = _lidar(flat, wire, pattern=ONE_BEAM, dropout=0.0, sigma_range_m=0.0, seed=int(r))
    pos = np.array([0.0, 0.0, -(BASE + AGL)])
    scans = 600
    hits = [lid.scan(pos, np.zeros(3)) for _ in range(scans)]
    detected = [c for c in hits if len(c)]
    p = _pd(r, 0.02, lid)
    assert lid.wire_detection_probability(r, 0.02) == pytest.approx(p, rel=1e-12)
    assert len(detected) / scans == pytest.approx(p, abs=4 * math.sqrt(max(p * (1 - p), 1e-4) / scans))
    for c in detected:
        assert c.kind[0] == KIND_WIRE and c.range_m[0] == pytest.approx(r, abs=1e-9)


def test_wire_detection_range_grows_with_diameter():
    lid = _lidar(Flat(BASE, bounds=BOUNDS))
    r = np.linspace(5.0, 150.0, 2000)
    r50 = [r[np.argmin(np.abs(lid.wire_detection_probability(r, d) - 0.5))] for d in (0.005, 0.02, 0.05)]
    assert r50[0] < r50[1] < r50[2]
    assert r50[1] == pytest.approx(56.5, abs=0.2)  # the docstring's figure
    # Thin-wire regime: P_d = ½ where 4d/(πθr)·(R/r)² = 1 (aperture neglected) → r ∝ d^(1/3).
    assert r50[2] / r50[0] == pytest.approx(10 ** (1 / 3), rel=0.05)


def test_a_wire_not_detected_lets_the_beam_reach_the_ground_behind():
    slope = Ramp(math.radians(20.0), 0.0, BASE, bounds=BOUNDS)
    # A wire across the beam 10 m ahead, the ground behind it at AGL / tan 20° = 16.5 m.
    wire = [Wire(((10.0, -80.0), (10.0, 80.0)), (AGL, AGL), name="dark", support_base_m=(BASE, BASE))]
    seen = _lidar(slope, wire, pattern=ONE_BEAM, dropout=0.0, sigma_range_m=0.0)
    pos = np.array([0.0, 0.0, -(BASE + AGL)])
    c = seen.scan(pos, np.zeros(3))
    assert c.kind[0] == KIND_WIRE and c.range_m[0] == pytest.approx(10.0, abs=1e-9)
    lid = _lidar(slope, wire, pattern=ONE_BEAM, dropout=0.0, sigma_range_m=0.0, wire_reflectivity=1e-4)
    assert lid.wire_detection_probability(10.0, 0.02) < 1e-6
    c = lid.scan(pos, np.zeros(3))
    assert c.kind[0] == KIND_TERRAIN
    assert c.range_m[0] == pytest.approx(AGL / math.tan(math.radians(20.0)), abs=1e-3)
