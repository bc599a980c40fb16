"""The online fused elevation map (issue 13): Kalman per cell, the prior where unseen, the acceptance pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from noe.terrain import Flat, SineHills, Wave
from noe.terrain.fused import FusedElevationMap, prior_sigma_m
from noe.terrain.truth import LocalGrid, MapErrorModel, map_with_error
from noe.world.lidar import PointCloud, ScanningLidar

BOUNDS = (-500.0, 3500.0, -600.0, 600.0)


def _cloud(points, directions, sigma_range):
    k = len(points)
    return PointCloud(0.0, np.zeros(3), np.asarray(points, float), np.ones(k), np.asarray(directions, float),
                      np.arange(k), np.ones(k, dtype=np.int8), np.full(k, sigma_range), k, 0)


def test_variance_shrinks_as_one_over_n_and_height_is_the_weighted_mean():
    grid = LocalGrid(0.0, 0.0, 10.0, (20, 20))
    prior_sigma, sr, cell = 18.0, 0.1, 0.3
    fused = FusedElevationMap(Flat(110.0, bounds=(0, 190, 0, 190)), grid, prior_sigma, cell_sigma_m=cell)
    rng = np.random.default_rng(0)
    z = 100.0 + rng.normal(0, 0.1, 30)
    pts = np.column_stack([np.full(30, 50.0), np.full(30, 70.0), -z])  # all in node (5, 7), straight down
    down = np.tile([0.0, 0.0, 1.0], (30, 1))
    r = sr ** 2 + cell ** 2  # a = d_d = 1 on flat ground
    for n_scans in (1, 2, 3):
        fused.update(_cloud(pts[:10 * n_scans][-10:], down[:10], sr))
        n = 10 * n_scans
        expect_p = 1.0 / (1.0 / prior_sigma ** 2 + n / r)
        assert fused.variance[5, 7] == pytest.approx(expect_p, rel=1e-12)
        expect_h = expect_p * (110.0 / prior_sigma ** 2 + z[:n].sum() / r)
        assert fused.height[5, 7] == pytest.approx(expect_h, rel=1e-12)
        assert fused.uncertainty(50.0, 70.0) == pytest.approx(math.sqrt(expect_p), rel=1e-12)
    assert expect_p * 30 / r == pytest.approx(1.0, rel=2e-3)  # → R/N
    # Position uncertainty enters once per scan and cell: σ_v² added to that scan's combined variance.
    fused2 = FusedElevationMap(Flat(110.0, bounds=(0, 190, 0, 190)), grid, prior_sigma, cell_sigma_m=cell)
    fused2.update(_cloud(pts[:10], down[:10], sr), sigma_pos_v_m=2.0)
    r_bar = r / 10 + 4.0
    assert fused2.variance[5, 7] == pytest.approx(prior_sigma ** 2 * r_bar / (prior_sigma ** 2 + r_bar), rel=1e-12)
    # Unseen nodes keep the prior exactly.
    assert fused.uncertainty(150.0, 150.0) == pytest.approx(prior_sigma, rel=1e-12)
    assert fused.elevation(150.0, 150.0) == pytest.approx(110.0, abs=1e-9)


def test_straight_pass_converges_to_the_truth_where_seen_and_keeps_the_prior_elsewhere():
    the_map = SineHills([Wave(25.0, 900.0, 0.2), Wave(8.0, 350.0, 1.3, 0.5)], 400.0, bounds=BOUNDS)
    grid = LocalGrid.covering(BOUNDS, 25.0)
    error = MapErrorModel("biased", 15.0, 8.0, 300.0, 1.0, 90.0)
    world = map_with_error(the_map, error, seed=4, grid=grid)
    assert abs(world.error.bias_m) > 5.0  # a real bias to remove
    prior = grid.surface(the_map.elevation(*grid.mesh()))
    fused = FusedElevationMap(prior, grid, prior_sigma_m(error))
    lidar = ScanningLidar(world.truth)
    lidar.reset(np.random.default_rng(1))
    speed, agl = 40.0, 6.0
    n_path = np.arange(0.0, 2000.0, speed * 0.1)
    for k, n in enumerate(n_path):
        pos = np.array([n, 0.0, -(float(world.truth.elevation(n, 0.0)) + agl)])
        fused.update(lidar.scan(pos, np.zeros(3), 0.1 * k), sigma_pos_h_m=0.5, sigma_pos_v_m=0.3)
    # Under the path, from where the first scans reach to the last position (all seen by then).
    s = np.arange(50.0, 2000.0, 5.0)
    err = fused.elevation(s, 0.0) - world.truth.elevation(s, 0.0)
    rms_prior = math.sqrt(np.mean((prior.elevation(s, 0.0) - world.truth.elevation(s, 0.0)) ** 2))
    rms = math.sqrt(np.mean(err ** 2))
    assert rms_prior > 5.0
    assert rms < 1.0, rms  # the acceptance
    assert np.all(fused.uncertainty(s, 0.0) < 1.0)
    unseen = ~fused.seen
    assert unseen.sum() > 1000
    n_nodes, e_nodes = grid.mesh()
    assert np.array_equal(fused.height[unseen], prior.elevation(n_nodes, e_nodes)[unseen])
    far = unseen & (np.abs(e_nodes) > 400.0)
    assert np.max(np.abs(fused.elevation(n_nodes[far], e_nodes[far]) - prior.node_elevation[far])) < 1e-9
    assert np.allclose(fused.uncertainty(n_nodes[far], e_nodes[far]), prior_sigma_m(error), rtol=1e-12)


def test_a_cell_is_bilinear_in_its_four_corners_and_no_other_node_moves_it():
    """The surface in a seen cell is its corners' alone: an unseen node two nodes away, 74 m low (São Tomé route B's
    prior + spread innovations 20 m ahead of the vehicle), leaves it exactly bilinear.  The interpolating bicubic
    spline the map used before (``LocalGrid.surface``) moves the same cell's centre by metres."""
    grid = LocalGrid(0.0, 0.0, 10.0, (20, 20))
    fused = FusedElevationMap(Flat(100.0, bounds=(0, 190, 0, 190)), grid, 18.0)
    corners = {(5, 5): 101.0, (6, 5): 108.0, (5, 6): 103.0, (6, 6): 111.0}  # a cell on a slope, seen
    for (i, j), h in corners.items():
        fused.height[i, j] = h
        fused.count[i, j] = 1
    fused.height[8, 5] = 100.0 - 74.0  # unseen, two nodes north
    t, u = 0.3, 0.8
    n, e = 50.0 + 10.0 * t, 50.0 + 10.0 * u
    h00, h10, h01, h11 = corners[(5, 5)], corners[(6, 5)], corners[(5, 6)], corners[(6, 6)]
    expect = (1 - t) * (1 - u) * h00 + t * (1 - u) * h10 + (1 - t) * u * h01 + t * u * h11
    assert fused.seen_at(n, e)
    assert fused.elevation(n, e) == pytest.approx(expect, abs=1e-12)
    gn, ge = fused.gradient(n, e)
    assert gn == pytest.approx(((1 - u) * (h10 - h00) + u * (h11 - h01)) / 10.0, abs=1e-12)
    assert ge == pytest.approx(((1 - t) * (h01 - h00) + t * (h11 - h10)) / 10.0, abs=1e-12)
    d = 1e-4  # and the gradient is the derivative of the elevation (central differences, inside the cell)
    assert gn == pytest.approx((fused.elevation(n + d, e) - fused.elevation(n - d, e)) / (2 * d), abs=1e-7)
    assert ge == pytest.approx((fused.elevation(n, e + d) - fused.elevation(n, e - d)) / (2 * d), abs=1e-7)
    h, gn2, ge2 = fused.elevation_and_gradient(n, e)
    assert (h, gn2, ge2) == (fused.elevation(n, e), gn, ge)
    assert fused.elevation(55.0, 55.0) == pytest.approx(np.mean(list(corners.values())), abs=1e-12)
    # What the spline makes of the same nodes: the unseen node alone moves the cell's centre by 1.5 m.
    without = fused.height.copy()
    without[8, 5] = 100.0
    shift = grid.surface(fused.height).elevation(55.0, 55.0) - grid.surface(without).elevation(55.0, 55.0)
    assert shift < -1.0


def test_the_seen_floor_is_the_base_over_seen_cells_and_drops_away_elsewhere():
    from noe.terrain.fused import UNSEEN_FLOOR_DROP_M, RaisedFloor, SeenFloor

    grid = LocalGrid(0.0, 0.0, 10.0, (20, 20))
    fused = FusedElevationMap(SineHills([(5.0, 200.0)], bounds=(0, 190, 0, 190)), grid, 18.0)
    fused.count[:6, :6] = 1  # nodes 0 … 50 m seen in both axes: cells [0, 50)² have all four corners seen
    base = RaisedFloor(fused, 1.0)
    floor = SeenFloor(fused, 1.0)
    n = np.array([5.0, 49.9, 50.1, 120.0, 25.0])
    e = np.array([5.0, 49.9, 25.0, 25.0, 55.0])
    seen = np.array([True, True, False, False, False])
    np.testing.assert_array_equal(fused.seen_at(n, e), seen)
    h, gn, ge = floor.elevation_and_gradient(n, e)
    hb, gbn, gbe = base.elevation_and_gradient(n, e)
    np.testing.assert_allclose(h, np.where(seen, hb, hb - UNSEEN_FLOOR_DROP_M), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(gn, gbn)
    np.testing.assert_array_equal(ge, gbe)
    np.testing.assert_allclose(floor.elevation(n, e), h, rtol=0, atol=1e-9)
    assert floor.bounds == fused.bounds
