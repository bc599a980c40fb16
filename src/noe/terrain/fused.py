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

Cost: the per-return fusion, the block sums and the node interpolation of the
spreading, and every surface query (the map, the raised floor, the seen floor,
σ, the seen mask) are compiled loops over points (numba, one pass each); the
spreading's Gaussian filter is scipy.ndimage's.  A 1 024-beam scan fuses in
about 0.04 ms (0.31 ms in numpy before, same numbers to 1e-12 m).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from scipy.ndimage import gaussian_filter

from noe.errors import ConfigError, TerrainError
from noe.terrain.surface import TerrainSurface, _points
from noe.terrain.truth import LocalGrid, map_error_model

SPREAD_BLOCK_PER_L = 4.0
"""The innovation spreading works on blocks of about L / this (m): the weights exp(−r²/L²) vary little across one."""


def prior_sigma_m(map_error) -> float:
    """1σ (m) of a map product's error at a point (preset name or MapErrorModel): bias, correlated, detail combined."""
    model = map_error_model(map_error)
    return math.hypot(model.total_sigma_m, model.detail_sigma_m)


# ---------------------------------------------------------------- compiled kernels (one point or return at a time)

@numba.njit(cache=True)
def _cell_at(n0, e0, spacing, last_i, last_j, n, e):
    """(i, j, t, u): the grid cell holding local (n, e) (m) and the point's fractions across it (north, east);
    the last row / column of nodes closes the last cell.  Divides by the spacing, as the numpy map did, so a
    point on a node line is in the cell the node heads (the spline's ``noe.world.sensors._cell`` multiplies by
    1/h, and every flight's terrain is pinned to that arithmetic: not merged)."""
    x = (n - n0) / spacing
    y = (e - e0) / spacing
    i = min(max(int(math.floor(x)), 0), last_i)
    j = min(max(int(math.floor(y)), 0), last_j)
    return i, j, x - i, y - j


@numba.njit(cache=True)
def _bilinear_at(v, i, j, t, u):
    return (1 - t) * (1 - u) * v[i, j] + t * (1 - u) * v[i + 1, j] + (1 - t) * u * v[i, j + 1] + t * u * v[i + 1, j + 1]


@numba.njit(cache=True)
def _slope_at(height, spacing, i, j, t, u):
    """(dh/dn, dh/de) of the bilinear surface in cell (i, j) at fractions (t, u): exact."""
    d_n = ((1 - u) * (height[i + 1, j] - height[i, j]) + u * (height[i + 1, j + 1] - height[i, j + 1])) / spacing
    d_e = ((1 - t) * (height[i, j + 1] - height[i, j]) + t * (height[i + 1, j + 1] - height[i + 1, j])) / spacing
    return d_n, d_e


@numba.njit(cache=True)
def _all_seen(count, i, j):
    return count[i, j] > 0 and count[i + 1, j] > 0 and count[i, j + 1] > 0 and count[i + 1, j + 1] > 0


@numba.njit(cache=True)
def _surface_kernel(height, variance, count, n0, e0, spacing, k_sigma, drop_unseen, n, e, z, gn, ge):
    """The fused surface and the floors over it at every (n[k], e[k]) into z, gn, ge: ĥ + k_sigma·σ, minus
    ``drop_unseen`` (m) where the point's cell is not seen at all four corners (0: no drop); gradient ∇ĥ."""
    last_i, last_j = height.shape[0] - 2, height.shape[1] - 2
    for k in range(n.shape[0]):
        i, j, t, u = _cell_at(n0, e0, spacing, last_i, last_j, n[k], e[k])
        value = _bilinear_at(height, i, j, t, u)
        if k_sigma > 0.0:
            value = value + k_sigma * math.sqrt(_bilinear_at(variance, i, j, t, u))
        if drop_unseen > 0.0 and not _all_seen(count, i, j):
            value = value - drop_unseen
        z[k] = value
        gn[k], ge[k] = _slope_at(height, spacing, i, j, t, u)


@numba.njit(cache=True)
def _sigma_kernel(variance, n0, e0, spacing, n, e, out):
    """σ = √(bilinear P) at every (n[k], e[k]) into out (m)."""
    last_i, last_j = variance.shape[0] - 2, variance.shape[1] - 2
    for k in range(n.shape[0]):
        i, j, t, u = _cell_at(n0, e0, spacing, last_i, last_j, n[k], e[k])
        out[k] = math.sqrt(_bilinear_at(variance, i, j, t, u))


@numba.njit(cache=True)
def _seen_kernel(count, n0, e0, spacing, n, e, out):
    last_i, last_j = count.shape[0] - 2, count.shape[1] - 2
    for k in range(n.shape[0]):
        i, j, _, _ = _cell_at(n0, e0, spacing, last_i, last_j, n[k], e[k])
        out[k] = _all_seen(count, i, j)


@numba.njit(cache=True)
def _fuse_kernel(height, variance, count, n0, e0, spacing, bounds, points, dirs, sigma_r, kind, kinds, cell_var,
                 slope_var, pos_var_v, pos_var_h, sw, swz, n_in, s2, touched):
    """One scan's returns fused (:meth:`FusedElevationMap.update`, the module docstring's equations).

    ``sw``, ``swz``, ``n_in``, ``s2``: per-node scratch (zero on entry, left zero), ``touched``: room for
    one node index per return.  Returns (returns used, returns off the grid, cells updated, i0, i1, j0, j1:
    the node box of the updated cells)."""
    rows, cols = height.shape
    last_i, last_j = rows - 2, cols - 2
    used, off, cells = 0, 0, 0
    # 1. Per return, against the map before this scan: its node, height moved there, weight 1/R_k.
    for k in range(points.shape[0]):
        wanted = False
        for q in range(kinds.shape[0]):
            if kind[k] == kinds[q]:
                wanted = True
        if not wanted:
            continue
        pn, pe, pd = points[k, 0], points[k, 1], points[k, 2]
        if not (math.isfinite(pn) and math.isfinite(pe) and math.isfinite(pd)):
            off += 1  # a point no grid holds: counted with the returns off the grid, never fused
            continue
        i = int(np.rint((pn - n0) / spacing))
        j = int(np.rint((pe - e0) / spacing))
        if not (0 <= i < rows and 0 <= j < cols):
            off += 1
            continue
        ci, cj, t, u = _cell_at(n0, e0, spacing, last_i, last_j, min(max(pn, bounds[0]), bounds[1]),
                                min(max(pe, bounds[2]), bounds[3]))
        gn, ge = _slope_at(height, spacing, ci, cj, t, u)
        dn, de = pn - (n0 + i * spacing), pe - (e0 + j * spacing)
        z = -pd - gn * dn - ge * de
        a = dirs[k, 2] + gn * dirs[k, 0] + ge * dirs[k, 1]
        r_noise = (a * sigma_r[k]) ** 2 + cell_var
        if slope_var > 0.0:
            r_noise = r_noise + slope_var * (dn * dn + de * de)
        node = i * cols + j
        if n_in[node] == 0:
            touched[cells] = node
            cells += 1
        w = 1.0 / r_noise
        sw[node] += w
        swz[node] += w * z
        n_in[node] += 1
        s2[node] += gn * gn + ge * ge
        used += 1
    # 2. Per cell: the scan's mean return (+ the pose error, common to the scan) as one Kalman update.
    h_flat, p_flat, c_flat = height.reshape(-1), variance.reshape(-1), count.reshape(-1)
    i0, i1, j0, j1 = rows, -1, cols, -1
    for q in range(cells):
        node = touched[q]
        z_bar = swz[node] / sw[node]
        r_bar = 1.0 / sw[node] + pos_var_v + s2[node] / n_in[node] * pos_var_h
        prior = p_flat[node]
        gain = prior / (prior + r_bar)
        h_flat[node] += gain * (z_bar - h_flat[node])
        p_flat[node] = prior * r_bar / (prior + r_bar)
        c_flat[node] += n_in[node]
        sw[node], swz[node], n_in[node], s2[node] = 0.0, 0.0, 0, 0.0
        i, j = node // cols, node % cols
        i0, i1, j0, j1 = min(i0, i), max(i1, i), min(j0, j), max(j1, j)
    return used, off, cells, i0, i1, j0, j1


@numba.njit(cache=True)
def _block_sums_kernel(height, prior_height, count, b, bi0, bi1, bj0, bj1, num, den):
    """Σ δ (m) and Σ 1 over the seen nodes of each block [bi0..bi1] × [bj0..bj1] (b × b nodes) into num, den."""
    rows, cols = height.shape
    for bi in range(bi0, bi1 + 1):
        for bj in range(bj0, bj1 + 1):
            s, c = 0.0, 0.0
            for i in range(bi * b, min((bi + 1) * b, rows)):
                for j in range(bj * b, min((bj + 1) * b, cols)):
                    if count[i, j] > 0:
                        s += height[i, j] - prior_height[i, j]
                        c += 1.0
            num[bi, bj], den[bi, bj] = s, c


@numba.njit(cache=True)
def _edge_linear(a, x):
    """Index fraction and lower index of x on an axis of a nodes, clamped to it (the edge value beyond)."""
    x = min(max(x, 0.0), a - 1.0)
    k = min(int(x), max(a - 2, 0))
    return k, x - k


@numba.njit(cache=True)
def _spread_nodes_kernel(height, prior_height, count, num_f, den_f, peak, b, ni0, ni1, nj0, nj1):
    """Unseen nodes in [ni0..ni1] × [nj0..nj1]: prior + the filtered sums, bilinear from the block lattice (node i
    at block coordinate (i − (b−1)/2)/b, clamped to the lattice's edge)."""
    half = (b - 1) / 2.0
    nbi, nbj = num_f.shape
    for i in range(ni0, ni1 + 1):
        ki, ti = _edge_linear(nbi, (i - half) / b)
        ki1 = min(ki + 1, nbi - 1)
        for j in range(nj0, nj1 + 1):
            if count[i, j] > 0:
                continue
            kj, tj = _edge_linear(nbj, (j - half) / b)
            kj1 = min(kj + 1, nbj - 1)
            num = ((1 - ti) * ((1 - tj) * num_f[ki, kj] + tj * num_f[ki, kj1])
                   + ti * ((1 - tj) * num_f[ki1, kj] + tj * num_f[ki1, kj1]))
            den = ((1 - ti) * ((1 - tj) * den_f[ki, kj] + tj * den_f[ki, kj1])
                   + ti * ((1 - tj) * den_f[ki1, kj] + tj * den_f[ki1, kj1]))
            height[i, j] = prior_height[i, j] + num / (den + peak)


@dataclass(frozen=True)
class FusionInfo:
    """What one :meth:`FusedElevationMap.update` did: returns used, off the grid (or with a non-finite
    coordinate: not fused), cells updated."""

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
        nodes = grid.shape[0] * grid.shape[1]  # the fusion kernel's per-node sums (zero between scans)
        self._scratch = (np.zeros(nodes), np.zeros(nodes), np.zeros(nodes, dtype=np.int64), np.zeros(nodes))
        self._touched = np.empty(0, dtype=np.int64)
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

    def surface(self, n, e, k_sigma: float = 0.0, drop_unseen_m: float = 0.0):
        """(ĥ + k_sigma·σ − drop, dĥ/dn, dĥ/de) at flat float64 points inside the bounds (m, m/m): the map and
        the floors over it in one compiled pass; ``drop_unseen_m`` is taken off where the point's cell is not
        seen at all four corners."""
        self.refresh()
        z, gn, ge = np.empty(n.shape), np.empty(n.shape), np.empty(n.shape)
        g = self.grid
        _surface_kernel(self.height, self.variance, self.count, g.n0_m, g.e0_m, g.spacing_m, float(k_sigma),
                        float(drop_unseen_m), n, e, z, gn, ge)
        return z, gn, ge

    def _elevation(self, n, e):
        return self.surface(n, e)[0]

    def _gradient(self, n, e):
        return self.surface(n, e)[1:]

    def _elevation_and_gradient(self, n, e):
        return self.surface(n, e)

    def uncertainty(self, n, e):
        """1σ (m) of the fused elevation at local (n, e) (m): √ of the nodes' variance, bilinear."""
        n, e, shape = self._checked(n, e)
        s = np.empty(n.shape)
        g = self.grid
        _sigma_kernel(self.variance, g.n0_m, g.e0_m, g.spacing_m, n, e, s)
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
        n, e, shape = _points(n, e)
        out = np.empty(n.size, dtype=bool)
        g = self.grid
        _seen_kernel(self.count, g.n0_m, g.e0_m, g.spacing_m, n, e, out)
        return out.reshape(() if shape is None else shape)

    # -- fusion ----------------------------------------------------------------------------
    def update(self, cloud, sigma_pos_h_m: float = 0.0, sigma_pos_v_m: float = 0.0, kinds=(1,)) -> FusionInfo:
        """Fuse one scan's :class:`~noe.world.lidar.PointCloud` (returns of ``kinds``; 1 = terrain).

        ``sigma_pos_h_m`` / ``sigma_pos_v_m``: 1σ horizontal / vertical error
        (m) of the position the cloud was georeferenced with.
        """
        g = self.grid
        m = len(cloud.kind)
        if m > self._touched.size:
            self._touched = np.empty(m, dtype=np.int64)
        used, off, cells, i0, i1, j0, j1 = _fuse_kernel(
            self.height, self.variance, self.count, g.n0_m, g.e0_m, g.spacing_m, np.asarray(self._bounds),
            np.ascontiguousarray(cloud.points_ned, dtype=np.float64),
            np.ascontiguousarray(cloud.direction_ned, dtype=np.float64),
            np.ascontiguousarray(cloud.sigma_range_m, dtype=np.float64), np.asarray(cloud.kind),
            np.asarray(kinds, dtype=np.asarray(cloud.kind).dtype), self.cell_sigma_m ** 2, self.slope_sigma ** 2,
            sigma_pos_v_m ** 2, sigma_pos_h_m ** 2, *self._scratch, self._touched)
        self.returns_fused += used
        self.scans_fused += 1
        if cells and self._lattice is not None:
            self._spread_box = _union(self._spread_box, [i0, i1, j0, j1])
        return FusionInfo(used, off, cells)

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

        lat = self._lattice
        b, rad = lat.block, lat.radius
        rows, cols = self.grid.shape
        nbi, nbj = lat.num.shape
        # 1. The changed blocks' sums Σ δ and Σ 1 over their seen nodes.
        _block_sums_kernel(self.height, self._prior_height, self.count, b, bi0, bi1, bj0, bj1, lat.num, lat.den)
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
        _spread_nodes_kernel(self.height, self._prior_height, self.count, lat.num_f, lat.den_f, lat.peak, b,
                             ni0, ni1, nj0, nj1)

    def refresh(self) -> None:
        """Apply the innovations spread pending since the last updates (:meth:`spread`); the surface reads the
        node heights directly, so nothing else is deferred."""
        if self._spread_box is not None:
            self.spread()


def _check_k_sigma(k_sigma: float) -> None:
    if not (math.isfinite(k_sigma) and k_sigma >= 0):
        raise ConfigError(f"the floor's k·σ factor must be >= 0, got {k_sigma!r}")


class RaisedFloor(TerrainSurface):
    """The fused map raised by k·σ (m) — the MPC's floor terrain where the map is uncertain (issue 13 item 3).

    A flight's floor is :class:`SeenFloor`, which raises the same way over seen cells only, where σ is a few
    decimetres: over unseen cells it drops the floor altogether.

    Elevation: ĥ(n, e) + k·σ(n, e) (σ = :meth:`FusedElevationMap.uncertainty`:
    the prior's σ where unseen, a few decimetres where seen); gradient: the
    fused map's alone (σ's own slope is left out: it is bilinear in P and
    nonzero only at the seen/unseen edge, where the floor rises by k·σ over
    one cell).  Used only for the MPC's floor: the reference follows the
    fused map itself (a reference raised by k·σ over unseen terrain pumped
    the vehicle up and down as the seen edge moved ahead: Mt. Adams, DTED0).
    """

    def __init__(self, fused: FusedElevationMap, k_sigma: float):
        _check_k_sigma(k_sigma)
        self.fused = fused
        self.k_sigma = float(k_sigma)
        self.frame = getattr(fused.prior, "frame", None)

    @property
    def bounds(self):
        return self.fused.bounds

    def _elevation(self, n, e):
        return self.fused.surface(n, e, self.k_sigma)[0]

    def _gradient(self, n, e):
        return self.fused.surface(n, e, self.k_sigma)[1:]

    def _elevation_and_gradient(self, n, e):
        return self.fused.surface(n, e, self.k_sigma)


UNSEEN_FLOOR_DROP_M = 1000.0
"""How far below the map :class:`SeenFloor` puts the floor over unseen terrain (m): far enough that no
floor row there can bind (the MPC prunes rows its controls cannot reach), finite so nothing downstream
meets an infinity."""


class SeenFloor(TerrainSurface):
    """The MPC's floor over seen terrain only (:meth:`FusedElevationMap.seen_at`): the fused map + ``k_sigma``·σ
    (:class:`RaisedFloor`'s surface; 0: the map itself) there, :data:`UNSEEN_FLOOR_DROP_M` below it elsewhere,
    the gradient the fused map's — all in one pass of :meth:`FusedElevationMap.surface`.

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

    def __init__(self, fused: FusedElevationMap, k_sigma: float = 0.0):
        _check_k_sigma(k_sigma)
        self.fused = fused
        self.k_sigma = float(k_sigma)
        self.frame = getattr(fused.prior, "frame", None)

    @property
    def bounds(self):
        return self.fused.bounds

    def covers(self, n, e) -> np.ndarray:
        """True where the floor is in force (the cell is seen; bool array)."""
        return self.fused.seen_at(n, e)

    def _elevation(self, n, e):
        return self.fused.surface(n, e, self.k_sigma, UNSEEN_FLOOR_DROP_M)[0]

    def _gradient(self, n, e):
        return self.fused.surface(n, e, self.k_sigma, UNSEEN_FLOOR_DROP_M)[1:]

    def _elevation_and_gradient(self, n, e):
        return self.fused.surface(n, e, self.k_sigma, UNSEEN_FLOOR_DROP_M)
