"""The fused map's flight options (issue 13 wiring): reset, innovation spreading, slope weighting, raised floor."""

from __future__ import annotations

import numpy as np
import pytest

from noe.terrain import Flat
from noe.terrain.fused import FusedElevationMap, RaisedFloor
from noe.terrain.truth import LocalGrid
from noe.world.lidar import PointCloud

GRID = LocalGrid(0.0, 0.0, 10.0, (41, 41))
PRIOR = Flat(100.0, bounds=(0, 400, 0, 400))


def cloud_at(points):
    k = len(points)
    return PointCloud(0.0, np.zeros(3), np.asarray(points, float), np.ones(k), np.tile([0.0, 0.0, 1.0], (k, 1)),
                      np.arange(k), np.ones(k, dtype=np.int8), np.full(k, 0.03), k, 0)


def block(n0, n1, e0, e1, height):
    n, e = np.meshgrid(np.arange(n0, n1 + 1, 10.0), np.arange(e0, e1 + 1, 10.0), indexing="ij")
    return np.column_stack([n.ravel(), e.ravel(), np.full(n.size, -height)])


def test_spreading_carries_the_innovation_to_unseen_nodes_and_fades_far_away():
    plain = FusedElevationMap(PRIOR, GRID, 19.0)
    spread = FusedElevationMap(PRIOR, GRID, 19.0, spread_length_m=100.0)
    pts = block(0, 100, 0, 100, 110.0)  # the truth is 10 m above the map here
    for m in (plain, spread):
        m.update(cloud_at(pts))
    assert plain.elevation(120.0, 50.0) == pytest.approx(100.0, abs=1e-12)  # a cell of unseen corners: the prior
    assert plain.height[12, 5] == 100.0
    spread.refresh()  # lazy: spread at the first query after updates
    near, far = spread.height[12, 5], spread.height[40, 40]
    assert 105.0 < near < 110.0 and far == pytest.approx(100.0, abs=1e-3)
    assert spread.variance[12, 5] == pytest.approx(19.0 ** 2)  # σ of unseen nodes stays the prior's
    assert spread.height[5, 5] == pytest.approx(plain.height[5, 5])  # seen nodes are not moved
    spread.reset()
    assert not spread.seen.any() and np.all(spread.height == 100.0) and spread.returns_fused == 0
    assert spread.elevation(50.0, 50.0) == pytest.approx(100.0, abs=1e-9)


def test_slope_sigma_weights_the_returns_nearest_the_node():
    m = FusedElevationMap(PRIOR, GRID, 19.0, slope_sigma=0.5)
    # Two returns in node (5, 5): 0.5 m from it at 104 m, 4.5 m from it at 110 m.
    m.update(cloud_at([[50.5, 50.0, -104.0], [54.5, 50.0, -110.0]]))
    r_near, r_far = 0.03 ** 2 + 0.3 ** 2 + 0.25 * 0.25, 0.03 ** 2 + 0.3 ** 2 + 0.25 * 4.5 ** 2
    z_bar = (104.0 / r_near + 110.0 / r_far) / (1 / r_near + 1 / r_far)
    r_bar = 1.0 / (1 / r_near + 1 / r_far)
    k = 19.0 ** 2 / (19.0 ** 2 + r_bar)
    assert m.height[5, 5] == pytest.approx(100.0 + k * (z_bar - 100.0), rel=1e-12)


def test_raised_floor_is_the_fused_map_plus_k_sigma():
    m = FusedElevationMap(PRIOR, GRID, 19.0)
    m.update(cloud_at(block(0, 100, 0, 100, 100.0)))
    floor = RaisedFloor(m, 1.5)
    for n, e in ((50.0, 50.0), (300.0, 300.0)):
        assert floor.elevation(n, e) == pytest.approx(m.elevation(n, e) + 1.5 * m.uncertainty(n, e), rel=1e-12)
    h, gn, ge = floor.elevation_and_gradient(np.array([50.0, 300.0]), np.array([50.0, 300.0]))
    np.testing.assert_allclose((gn, ge), m.gradient(np.array([50.0, 300.0]), np.array([50.0, 300.0])))
    assert floor.elevation(300.0, 300.0) == pytest.approx(100.0 + 1.5 * 19.0, rel=1e-9)


def test_incremental_spreading_equals_spreading_the_whole_map_again():
    """The spread after each scan touches only the blocks it changed; re-spreading everything must move nothing."""
    rng = np.random.default_rng(4)
    grid = LocalGrid(0.0, 0.0, 10.0, (97, 61))
    prior = Flat(100.0, bounds=(0, 960, 0, 600))
    m = FusedElevationMap(prior, grid, 19.0, spread_length_m=120.0)
    lat = m._lattice
    assert lat.block == 3 and lat.radius >= 3  # several blocks per L and a radius the window must honour
    for k in range(12):  # patches along a path, each with its own offset from the map
        n0, e0 = 60.0 * k + 20.0, rng.uniform(0.0, 500.0)
        pts = block(n0, n0 + 40.0, e0, e0 + 60.0, 100.0 + rng.normal(0.0, 8.0))
        m.update(cloud_at(pts))
        m.refresh()
        incremental = m.height.copy()
        nbi, nbj = lat.num.shape
        m._spread_blocks(0, nbi - 1, 0, nbj - 1)
        np.testing.assert_allclose(m.height, incremental, rtol=0.0, atol=1e-11)
    unseen = ~m.seen
    moved = np.abs(m.height - 100.0)[unseen]
    assert moved.max() > 1.0 and np.min(moved) < 1e-6  # it spread, and far nodes kept the prior


def test_a_non_finite_return_is_not_fused_and_is_counted_off_the_grid():
    m = FusedElevationMap(PRIOR, GRID, 19.0, spread_length_m=100.0)
    pts = block(0, 40, 0, 40, 110.0)
    pts[3] = (np.nan, 20.0, -110.0)
    pts[7, 2] = np.inf
    info = m.update(cloud_at(pts))
    assert (info.returns_used, info.returns_off_grid) == (len(pts) - 2, 2)
    m.refresh()
    assert np.all(np.isfinite(m.height)) and np.all(np.isfinite(m.variance))
