"""An online elevation map: the prior map fused with LIDAR returns, per cell, with its variance.

In the spirit of robot-centric elevation mapping (Fankhauser et al., "Robot-
centric elevation mapping with uncertainty estimates", CLAWAR 2014;
"Probabilistic terrain mapping for mobile robots with uncertain
localization", IEEE RA-L 3(4), 2018): each node (i, j) of a regular local
grid holds a height estimate ĥ (m MSL) and its variance P (m²), fused by a
scalar Kalman update per cell.

* **Prior**: ĥ = the map at the node, P = σ_prior² (the map product's
  accuracy, :func:`prior_sigma_m`: the bias, correlated and detail parts of
  its error model in quadrature).  Unseen cells keep it exactly.
* **A return** k at p_k = o + r_k d_k (NED, measured range r_k, unit beam d_k)
  is assigned to its nearest node c, and its height moved to the node along
  the current map's slope ∇T: z_k = −p_k,d − ∇T·(p_k,h − x_c).  Its noise
  variance is R_k = a_k² σ_r² + σ_cell², a_k = d_k,d + ∇T·d_k,h (a range
  error moves the point along the beam: up/down by d_d, across the slope by
  d_h), σ_cell the sub-cell relief the slope does not capture.
* **One scan, one cell**: the returns of a scan in cell c are combined into
  z̄_c = Σ z_k/R_k / Σ 1/R_k with noise variance 1/Σ 1/R_k, plus the
  vehicle's position uncertainty once — it is common to the whole scan:
  R̄_c = 1/Σ(1/R_k) + σ_v² + |∇T|² σ_h² (σ_v, σ_h: 1σ vertical and horizontal
  position error of the navigation solution the cloud was georeferenced with).
* **Update**: K = P/(P + R̄_c), ĥ ← ĥ + K (z̄_c − ĥ), P ← P R̄_c/(P + R̄_c).
  N returns of equal R in one cell, no pose error: P = 1/(1/σ_prior² + N/R) → R/N.

Scans at different times are taken as independent (navigation errors that
drift slowly are, in truth, correlated between scans: the fused map then
shares the navigation error, as a robot-centric map does).  Returns are
filtered by the point cloud's ``kind`` (terrain only by default): a real
cloud needs ground / obstacle segmentation first.

The surface: bilinear in the node heights within each grid cell, with its exact
(piecewise constant per cell) gradient.  A cell's surface depends on its four
corners alone, so a cell whose corners have all fused returns (:meth:`~FusedElevationMap.seen_at`)
is the sensor's terrain, whatever the unseen nodes around it hold.  An
interpolating bicubic spline, which this map used before, mixes every node in with
weights falling as (2 − √3)^k = 0.268^k per node: on São Tomé route B (20 kts) an unseen
node 20 m ahead, 74 m below the truth (the prior + spread innovations), put the spline
5.9 m below the truth at the vehicle in a seen cell whose corners were within 2 m of it,
and the vehicle followed it into the slope.  The price is a gradient that jumps at cell
edges (10 m apart in a flight): the MPC's floor rows and the reference see a polyline
terrain, within a few decimetres of the smooth one where the relief is seen.
:meth:`FusedElevationMap.uncertainty` gives σ = √P (bilinear in P) for a
floor raised by k σ where the map is unseen.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from noe.errors import ConfigError, TerrainError
from noe.terrain.surface import TerrainSurface
from noe.terrain.truth import LocalGrid, map_error_model

SPREAD_BLOCK_PER_L = 4.0
"""The innovation spreading works on blocks of about L / this (m): the weights exp(−r²/L²) vary little across one."""


def prior_sigma_m(map_error) -> float:
    """1σ (m) of a map product's error at a point (preset name or MapErrorModel): bias, correlated, detail combined."""
    model = map_error_model(map_error)
    return math.hypot(model.total_sigma_m, model.detail_sigma_m)


@dataclass(frozen=True)
class FusionInfo:
    """What one :meth:`FusedElevationMap.update` did: returns used, off the grid, cells updated."""

    returns_used: int
    returns_off_grid: int
    cells_updated: int


def _union(box: list[int] | None, other: list[int]) -> list[int]:
    """The node box [i0, i1, j0, j1] (inclusive) covering ``box`` (None: nothing yet) and ``other``."""
    if box is None:
        return list(other)
    return [min(box[0], other[0]), max(box[1], other[1]), min(box[2], other[2]), max(box[3], other[3])]


@dataclass
class _SpreadLattice:
    """The innovation spreading's block lattice (:meth:`FusedElevationMap.spread`): b × b nodes per block.

    ``num`` / ``den``: per block, Σ δ and Σ 1 over its seen nodes; ``num_f`` / ``den_f``: them filtered by
    the Gaussian of σ = L/(√2 h b) blocks (the weights exp(−r²/L²)), truncated at ``radius`` = 3σ blocks;
    ``peak``: w₀, the weight of one node at distance 0 in the same units.
    """

    block: int
    sigma_blocks: float
    radius: int
    peak: float
    num: np.ndarray
    den: np.ndarray
    num_f: np.ndarray
    den_f: np.ndarray

    @classmethod
    def for_grid(cls, grid: LocalGrid, length_m: float) -> _SpreadLattice:
        h = grid.spacing_m
        b = max(1, int(length_m / (SPREAD_BLOCK_PER_L * h)))
        sigma = length_m / (math.sqrt(2.0) * h * b)
        shape = (-(-grid.shape[0] // b), -(-grid.shape[1] // b))
        peak = 1.0 / (2.0 * math.pi * (length_m / (math.sqrt(2.0) * h)) ** 2)  # w₀ per node
        # scipy.ndimage's kernel radius for truncate = 3: int(3σ + 0.5) samples each side.
        return cls(b, sigma, int(3.0 * sigma + 0.5), peak, *(np.zeros(shape) for _ in range(4)))

    def clear(self) -> None:
        for a in (self.num, self.den, self.num_f, self.den_f):
            a[...] = 0.0


class FusedElevationMap(TerrainSurface):
    """Prior map + LIDAR returns → per-node height (m MSL) and variance (m²) on ``grid``; a TerrainSurface.

    ``prior``: the map (any TerrainSurface covering the grid); ``prior_sigma``:
    its 1σ (m), a number or an array of the grid's shape (e.g.
    :func:`prior_sigma_m` of its product); ``cell_sigma_m``: 1σ (m) of the
    sub-cell relief a return adds (module docstring).
    """

    def __init__(self, prior: TerrainSurface, grid: LocalGrid, prior_sigma, *, cell_sigma_m: float = 0.3,
                 spread_length_m: float | None = None, slope_sigma: float = 0.0):
        n, e = grid.mesh()
        if not bool(np.all(prior.contains(n, e))):
            raise TerrainError(f"the fused map's grid {grid.bounds} leaves the prior map {prior.bounds}")
        sigma = np.broadcast_to(np.asarray(prior_sigma, dtype=np.float64), grid.shape)
        if not (np.all(np.isfinite(sigma)) and np.all(sigma > 0)):
            raise ConfigError("prior_sigma must be finite and > 0 (m) at every node")
        if not (math.isfinite(cell_sigma_m) and cell_sigma_m >= 0):
            raise ConfigError(f"cell_sigma_m must be >= 0 (m), got {cell_sigma_m!r}")
        if spread_length_m is not None and not (math.isfinite(spread_length_m) and spread_length_m > 0):
            raise ConfigError(f"spread_length_m must be > 0 (m) or None, got {spread_length_m!r}")
        self.grid = grid
        self.prior = prior
        self.cell_sigma_m = float(cell_sigma_m)
        self.spread_length_m = None if spread_length_m is None else float(spread_length_m)
        if not (math.isfinite(slope_sigma) and slope_sigma >= 0):
            raise ConfigError(f"slope_sigma must be >= 0, got {slope_sigma!r}")
        self.slope_sigma = float(slope_sigma)
        self._prior_height = np.array(prior.elevation(n, e), dtype=np.float64)
        self._prior_variance = np.array(sigma ** 2)
        self.height = self._prior_height.copy()  # ĥ per node, m MSL
        self.variance = self._prior_variance.copy()  # P per node, m²
        self.count = np.zeros(grid.shape, dtype=np.int64)  # returns fused per node
        self.frame = getattr(prior, "frame", None)
        self._bounds = grid.bounds
        self._lattice = None if spread_length_m is None else _SpreadLattice.for_grid(grid, self.spread_length_m)
        self._spread_box: list[int] | None = None  # [i0, i1, j0, j1] nodes fused since the last spread
        self.returns_fused = 0  # returns fused since the last reset
        self.scans_fused = 0

    def reset(self) -> None:
        """Back to the prior (every node unseen), for a new flight over the same map."""
        if self.count.any():
            self.height[...] = self._prior_height
            self.variance[...] = self._prior_variance
            self.count[...] = 0
        self._spread_box = None
        if self._lattice is not None:
            self._lattice.clear()
        self.returns_fused = 0
        self.scans_fused = 0

    # -- TerrainSurface ------------------------------------------------------------------
    @property
    def bounds(self):
        return self._bounds

    def _cell(self, n, e):
        """(i, j, t, u): the grid cell [i, i+1] × [j, j+1] holding each point and the point's fractions
        t, u ∈ [0, 1] across it (north, east); the grid's last row / column of nodes closes the last cell."""
        g = self.grid
        x = (n - g.n0_m) / g.spacing_m
        y = (e - g.e0_m) / g.spacing_m
        i = np.clip(np.floor(x).astype(np.intp), 0, g.shape[0] - 2)
        j = np.clip(np.floor(y).astype(np.intp), 0, g.shape[1] - 2)
        return i, j, x - i, y - j

    @staticmethod
    def _bilinear(v, i, j, t, u):
        return ((1 - t) * (1 - u) * v[i, j] + t * (1 - u) * v[i + 1, j] + (1 - t) * u * v[i, j + 1]
                + t * u * v[i + 1, j + 1])

    def _elevation(self, n, e):
        self.refresh()
        return self._bilinear(self.height, *self._cell(n, e))

    def _gradient(self, n, e):
        self.refresh()
        return self._slope(*self._cell(n, e))

    def _slope(self, i, j, t, u):
        """(dh/dn, dh/de) of the bilinear surface in the cells (i, j) at fractions (t, u): exact."""
        h, s = self.height, self.grid.spacing_m
        d_n = ((1 - u) * (h[i + 1, j] - h[i, j]) + u * (h[i + 1, j + 1] - h[i, j + 1])) / s
        d_e = ((1 - t) * (h[i, j + 1] - h[i, j]) + t * (h[i + 1, j + 1] - h[i + 1, j])) / s
        return d_n, d_e

    def _elevation_and_gradient(self, n, e):
        self.refresh()
        cell = self._cell(n, e)
        return (self._bilinear(self.height, *cell), *self._slope(*cell))

    def uncertainty(self, n, e):
        """1σ (m) of the fused elevation at local (n, e) (m): √ of the nodes' variance, bilinear."""
        n, e, shape = self._checked(n, e)
        s = np.sqrt(self._bilinear(self.variance, *self._cell(n, e)))
        return float(s[0]) if shape is None else s.reshape(shape)

    @property
    def seen(self) -> np.ndarray:
        """Nodes that have fused at least one return (bool, grid shape)."""
        return self.count > 0

    def seen_at(self, n, e) -> np.ndarray:
        """True at local (n, e) (m) when all four nodes of its grid cell have fused a return (bool array).

        Not the nearest node alone: the map in a cell is bilinear in its four corners, so with one of them
        unseen it is pulled toward that node's prior (on São Tomé route A, map 30–90 m off, points whose
        nearest node was seen lay 15–30 m below the truth at the seen edge).  Points outside the grid take
        its edge cell (the flight's fused grid covers the whole truth box, so none are)."""
        i, j, _, _ = self._cell(np.asarray(n, dtype=np.float64), np.asarray(e, dtype=np.float64))
        c = self.count
        return (c[i, j] > 0) & (c[i + 1, j] > 0) & (c[i, j + 1] > 0) & (c[i + 1, j + 1] > 0)

    # -- fusion ----------------------------------------------------------------------------
    def update(self, cloud, sigma_pos_h_m: float = 0.0, sigma_pos_v_m: float = 0.0, kinds=(1,)) -> FusionInfo:
        """Fuse one scan's :class:`~noe.world.lidar.PointCloud` (returns of ``kinds``; 1 = terrain).

        ``sigma_pos_h_m`` / ``sigma_pos_v_m``: 1σ horizontal / vertical error
        (m) of the position the cloud was georeferenced with.
        """
        keep = cloud.kind == kinds[0] if len(kinds) == 1 else np.isin(cloud.kind, kinds)
        p, d, sr = cloud.points_ned[keep], cloud.direction_ned[keep], cloud.sigma_range_m[keep]
        g = self.grid
        i = np.rint((p[:, 0] - g.n0_m) / g.spacing_m).astype(np.intp)
        j = np.rint((p[:, 1] - g.e0_m) / g.spacing_m).astype(np.intp)
        on = (i >= 0) & (i < g.shape[0]) & (j >= 0) & (j < g.shape[1])
        off = int((~on).sum())
        if not on.any():
            self.scans_fused += 1
            return FusionInfo(0, off, 0)
        p, d, sr, i, j = p[on], d[on], sr[on], i[on], j[on]
        # Slope of the map before this scan (the innovations spread since the last refresh not yet applied).
        gn, ge = self._slope(*self._cell(np.clip(p[:, 0], *self._bounds[:2]), np.clip(p[:, 1], *self._bounds[2:])))
        node_n, node_e = g.n0_m + i * g.spacing_m, g.e0_m + j * g.spacing_m
        z = -p[:, 2] - gn * (p[:, 0] - node_n) - ge * (p[:, 1] - node_e)
        a = d[:, 2] + gn * d[:, 0] + ge * d[:, 1]
        r_noise = (a * sr) ** 2 + self.cell_sigma_m ** 2
        if self.slope_sigma > 0:  # the slope the return was moved along is uncertain: more so the farther moved
            r_noise = r_noise + self.slope_sigma ** 2 * ((p[:, 0] - node_n) ** 2 + (p[:, 1] - node_e) ** 2)
        cells, slot = np.unique(i * g.shape[1] + j, return_inverse=True)  # the scan's cells, compact
        w = 1.0 / r_noise
        sw = np.bincount(slot, weights=w)
        z_bar = np.bincount(slot, weights=w * z) / sw
        n_in = np.bincount(slot)
        slope2 = np.bincount(slot, weights=gn * gn + ge * ge) / n_in
        r_bar = 1.0 / sw + sigma_pos_v_m ** 2 + slope2 * sigma_pos_h_m ** 2
        h_flat, p_flat, c_flat = self.height.reshape(-1), self.variance.reshape(-1), self.count.reshape(-1)
        prior_p = p_flat[cells]
        gain = prior_p / (prior_p + r_bar)
        h_flat[cells] += gain * (z_bar - h_flat[cells])
        p_flat[cells] = prior_p * r_bar / (prior_p + r_bar)
        c_flat[cells] += n_in
        self.returns_fused += int(on.sum())
        self.scans_fused += 1
        hit = cells
        ii, jj = hit // g.shape[1], hit % g.shape[1]
        box = [int(ii.min()), int(ii.max()), int(jj.min()), int(jj.max())]
        if self._lattice is not None:
            self._spread_box = _union(self._spread_box, box)
        return FusionInfo(int(on.sum()), off, int(hit.size))

    def spread(self) -> None:
        """Unseen nodes: the prior + the seen nodes' innovations carried over the map error's correlation length.

        ĥ(x) = prior(x) + Σ_s w(x − s) δ_s / (Σ_s w(x − s) + w₀) over seen nodes s (δ_s = ĥ_s − prior_s),
        w(r) = exp(−r²/L²) (the error model's covariance shape), w₀ = w(0): one seen node moves an
        unseen one at its side half way, many seen nodes about it all the way; far from every seen node
        the prior stands.  The variance of unseen nodes keeps the prior's (the floor's k·σ margin stays).
        A Nadaraya–Watson estimate of the error field (not the full kriging solution), by two Gaussian
        filters on a lattice of node blocks about L/4 wide, interpolated back.

        Incremental and exact: only the blocks holding nodes fused since the last spread are re-summed,
        the filter is re-run where their sums reach (its radius, 3σ), and only the nodes interpolated
        from those outputs are recomputed — the same numbers as spreading the whole map again
        (:meth:`_spread_blocks` over the whole lattice; tested).
        """
        box, self._spread_box = self._spread_box, None
        if box is None:
            return
        b = self._lattice.block
        self._spread_blocks(box[0] // b, box[1] // b, box[2] // b, box[3] // b)

    def _spread_blocks(self, bi0: int, bi1: int, bj0: int, bj1: int) -> None:
        """Re-spread after the nodes of blocks [bi0..bi1] × [bj0..bj1] changed (inclusive block indices)."""
        from scipy.ndimage import gaussian_filter, map_coordinates

        lat = self._lattice
        b, rad = lat.block, lat.radius
        rows, cols = self.grid.shape
        nbi, nbj = lat.num.shape
        # 1. The changed blocks' sums Σ δ and Σ 1 over their seen nodes.
        r0, r1, c0, c1 = bi0 * b, min((bi1 + 1) * b, rows), bj0 * b, min((bj1 + 1) * b, cols)
        seen = self.count[r0:r1, c0:c1] > 0
        delta = np.zeros(((bi1 - bi0 + 1) * b, (bj1 - bj0 + 1) * b))
        mask = np.zeros_like(delta)
        delta[: r1 - r0, : c1 - c0] = np.where(seen, self.height[r0:r1, c0:c1] - self._prior_height[r0:r1, c0:c1], 0.0)
        mask[: r1 - r0, : c1 - c0] = seen
        shape4 = (bi1 - bi0 + 1, b, bj1 - bj0 + 1, b)
        lat.num[bi0 : bi1 + 1, bj0 : bj1 + 1] = delta.reshape(shape4).sum(axis=(1, 3))
        lat.den[bi0 : bi1 + 1, bj0 : bj1 + 1] = mask.reshape(shape4).sum(axis=(1, 3))
        # 2. The filter where those sums reach: outputs within rad blocks, from inputs within 2·rad
        #    (zero beyond the lattice, as the whole-lattice filter's mode="constant").
        oi0, oi1, oj0, oj1 = max(bi0 - rad, 0), min(bi1 + rad, nbi - 1), max(bj0 - rad, 0), min(bj1 + rad, nbj - 1)
        ii0, ii1, ij0, ij1 = max(oi0 - rad, 0), min(oi1 + rad, nbi - 1), max(oj0 - rad, 0), min(oj1 + rad, nbj - 1)
        out = (slice(oi0 - ii0, oi1 - ii0 + 1), slice(oj0 - ij0, oj1 - ij0 + 1))
        for src, dst in ((lat.num, lat.num_f), (lat.den, lat.den_f)):
            f = gaussian_filter(src[ii0 : ii1 + 1, ij0 : ij1 + 1], lat.sigma_blocks, mode="constant", truncate=3.0)
            dst[oi0 : oi1 + 1, oj0 : oj1 + 1] = f[out]
        # 3. Nodes whose bilinear stencil (block coordinate (i − (b−1)/2)/b) touches those outputs.
        half = (b - 1) / 2.0
        ni0, ni1 = max(int(math.floor((oi0 - 1) * b + half)), 0), min(int(math.ceil((oi1 + 1) * b + half)), rows - 1)
        nj0, nj1 = max(int(math.floor((oj0 - 1) * b + half)), 0), min(int(math.ceil((oj1 + 1) * b + half)), cols - 1)
        win = (slice(ni0, ni1 + 1), slice(nj0, nj1 + 1))
        unseen = self.count[win] == 0
        ii, jj = np.meshgrid((np.arange(ni0, ni1 + 1) - half) / b, (np.arange(nj0, nj1 + 1) - half) / b, indexing="ij")
        at = np.vstack([ii[unseen], jj[unseen]])
        num_u = map_coordinates(lat.num_f, at, order=1, mode="nearest")
        den_u = map_coordinates(lat.den_f, at, order=1, mode="nearest")
        height = self.height[win]
        height[unseen] = self._prior_height[win][unseen] + num_u / (den_u + lat.peak)

    def refresh(self) -> None:
        """Apply the innovations spread pending since the last updates (:meth:`spread`); the surface reads the
        node heights directly, so nothing else is deferred."""
        if self._spread_box is not None:
            self.spread()


class RaisedFloor(TerrainSurface):
    """The fused map raised by k·σ (m) — the MPC's floor terrain where the map is uncertain (issue 13 item 3).

    In a flight it sits under a :class:`SeenFloor`, so the raise acts over seen cells only, where σ is a few
    decimetres: over unseen cells the floor is dropped altogether.

    Elevation: ĥ(n, e) + k·σ(n, e) (σ = :meth:`FusedElevationMap.uncertainty`:
    the prior's σ where unseen, a few decimetres where seen); gradient: the
    fused map's alone (σ's own slope is left out: it is bilinear in P and
    nonzero only at the seen/unseen edge, where the floor rises by k·σ over
    one cell).  Used only for the MPC's floor: the reference follows the
    fused map itself (a reference raised by k·σ over unseen terrain pumped
    the vehicle up and down as the seen edge moved ahead: Mt. Adams, DTED0).
    """

    def __init__(self, fused: FusedElevationMap, k_sigma: float):
        if not (math.isfinite(k_sigma) and k_sigma >= 0):
            raise ConfigError(f"the floor's k·σ factor must be >= 0, got {k_sigma!r}")
        self.fused = fused
        self.k_sigma = float(k_sigma)
        self.frame = getattr(fused.prior, "frame", None)

    @property
    def bounds(self):
        return self.fused.bounds

    def _elevation(self, n, e):
        return self.fused._elevation(n, e) + self.k_sigma * self.fused.uncertainty(n, e)

    def _gradient(self, n, e):
        return self.fused._gradient(n, e)

    def _elevation_and_gradient(self, n, e):
        h, gn, ge = self.fused._elevation_and_gradient(n, e)
        return h + self.k_sigma * self.fused.uncertainty(n, e), gn, ge


UNSEEN_FLOOR_DROP_M = 1000.0
"""How far below the map :class:`SeenFloor` puts the floor over unseen terrain (m): far enough that no
floor row there can bind (the MPC prunes rows its controls cannot reach), finite so nothing downstream
meets an infinity."""


class SeenFloor(TerrainSurface):
    """The MPC's floor over seen terrain only (:meth:`FusedElevationMap.seen_at`): ``base`` (the fused map
    or a :class:`RaisedFloor`) there, :data:`UNSEEN_FLOOR_DROP_M` below it elsewhere, the gradient ``base``'s.

    Over unseen terrain the floor would rest on the map, which may be wrong by more than the whole climb
    ahead (São Tomé: 65–128 m): where the map is too high it put phantom walls into the horizon (the
    floor rows infeasible, the vehicle climbing to 18 m AGL, stopping and backing away before them);
    where it is too low it constrained nothing.  The sight limit (:mod:`noe.guidance.speed`) is what
    keeps the vehicle able to climb what it has not yet seen.

    Only the MPC's predicted floor form (``floor_form = "predicted"``, the default) reads this surface; the
    reference form floors on the reference's own terrain.  At the start of a flight the cell under the
    vehicle may have corners no scan has reached yet: no floor is in force there until they are seen
    (the flight record writes NaN for it).
    """

    def __init__(self, base: TerrainSurface, fused: FusedElevationMap):
        self.base = base
        self.fused = fused
        self.frame = getattr(fused.prior, "frame", None)

    @property
    def bounds(self):
        return self.base.bounds

    def covers(self, n, e) -> np.ndarray:
        """True where the floor is in force (the cell is seen; bool array)."""
        return self.fused.seen_at(n, e)

    def _drop(self, n, e):
        return np.where(self.covers(n, e), 0.0, UNSEEN_FLOOR_DROP_M)

    def _elevation(self, n, e):
        return self.base._elevation(n, e) - self._drop(n, e)

    def _gradient(self, n, e):
        return self.base._gradient(n, e)

    def _elevation_and_gradient(self, n, e):
        h, gn, ge = self.base._elevation_and_gradient(n, e)
        return h - self._drop(n, e), gn, ge
