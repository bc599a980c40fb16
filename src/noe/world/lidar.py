"""A forward-looking scanning LIDAR against the *truth* terrain and obstacles: a point cloud per scan.

The ray cast (one implementation, :func:`march_rays`, for this LIDAR and any
other ray sensor — the radar altimeter can call it with one beam):

* on a grid surface (:class:`~noe.terrain.local.LocalTerrain`, the flight's
  terrain) a compiled kernel walks each beam through the spline's cells,
  each split in ``HULL_SPLIT`` × ``HULL_SPLIT`` sub-cells (Amanatides–Woo
  traversal).  On a sub-cell the surface is one bicubic polynomial; its
  Bézier control points (the cell's B-spline coefficients through the
  B-spline → Bézier matrix, then restricted to the sub-cell by blossoming)
  bound it: T ≤ max b (convex hull), and ∂T/∂n lies between the least and the
  greatest of its derivative's control points 3 Δ_n b / w (east alike; w the
  sub-cell's width).  So along a beam of direction d the clearance
  g(r) = altitude − T falls at most at f = d_d + max(d_n ∂T/∂n) + max(d_e ∂T/∂e)
  (each partial at the bound its sign of d picks): a beam running down a slope
  that falls away ahead has a small f, one running up it a large f.  Where the
  beam stays above the hull to the sub-cell's exit, or f ≤ 0 (it climbs
  faster than the terrain can), the sub-cell is crossed without evaluating T.
  Otherwise the beam marches by *safe steps* max(g/f, ``step_min_m``): no
  crossing lies within g/f of a point of clearance g, so one is missed only by
  terrain thinner than ``step_min_m`` (1 m).  The first step to g ≤ 0 is refined
  by the Illinois method to a bracket of ``tol_m``.  On the Mt. Adams DTED0 +
  error truth, a flight's scans (rows −25° … +45°) take 0.18 ms each and 4.0
  spline evaluations a beam, against 0.35 ms and about 9 with the slope's
  magnitude |∇T| in f and 0.64 ms and 15.5 with a |∇T| bound over 8 × 8-cell
  tiles (the kernel before these hulls), the ranges the same to 5e-4 m;
* on any other :class:`~noe.terrain.surface.TerrainSurface` (analytic
  surfaces) the same march in numpy with fixed steps of ``step_min_m`` (the
  reference the kernel is tested against);
* a ray that starts below the ground, leaves the surface's rectangle or
  stays above the ground up to ``r_max`` has no range (NaN).

Obstacles (placed on the truth, :func:`noe.obstacles.place`): cylinders are
intersected in closed form (side and top disk).  Wires are thin: a beam of
full divergence θ and exit diameter D₀ has a footprint D(r) = D₀ + θ r; the
wire (diameter d) is *in* the beam if the beam axis passes within D/2 + d/2
of it, and it then returns the fraction f = min(1, 4 d / (π D)) of the
footprint's power (a strip of width d across a disk of diameter D).  The
return's strength relative to the detection threshold is
q = ρ · f · (R_ref / r)², with R_ref = ``range_max_m`` the range at which an
extended target fills the beam at threshold and ρ the wire's reflectivity
relative to that target; with log-normal fluctuation (speckle, aspect) of
``fluctuation_db``, the detection probability is
P_d(r) = Φ(10 log₁₀ q / fluctuation_db).  For d = 20 mm, θ = 3 mrad,
D₀ = 10 mm, ρ = 1: P_d = 0.5 at 56.5 m (5 mm: 35 m; 50 mm: 77 m).  An undetected wire lets the beam pass.

Terrain and cylinder returns within [``range_min_m``, ``range_max_m``] are
detected; each return is dropped independently with probability
``dropout`` (absorbing or specular surfaces, water); the range has white
Gaussian noise of 1σ ``sigma_range_m``.  A scan is taken at one instant (the
vehicle's motion during the scan is neglected: 50 m/s × 0.1 s would smear a
scan by 5 m; the integrator can time-stamp rows if that matters).

Figures (defaults): 150 m range, 3 cm range noise, 3 mrad divergence are
those of the Velodyne VLP-16 / Ouster OS1 class (VLP-16 data sheet: 100 m,
±3 cm, 3 mrad × 1.5 mrad divergence; 300 000 points/s); the raster, 64 × 16
beams over 60° × 30° at 10 Hz with 4-fold row interlace, is a deliberately
sparse 10 240 points/s to stay within the MPC update's time budget.
"""

from __future__ import annotations

import functools
import math
import time as _time
import weakref
from dataclasses import dataclass

import numba
import numpy as np
from scipy.special import ndtr

from noe.errors import ConfigError
from noe.obstacles.model import Cylinder, Wire
from noe.terrain.local import LocalTerrain
from noe.vehicle import body_to_ned
from noe.world.sensors import Sensor, TruthSample, spline_value

KIND_TERRAIN = 1
"""Point-cloud flag: a return from the terrain surface (canopy included)."""
KIND_CYLINDER = 2
"""Point-cloud flag: a return from a cylinder obstacle (tree, pole, tower)."""
KIND_WIRE = 3
"""Point-cloud flag: a return from a wire."""


# ---------------------------------------------------------------- the ray marcher

@numba.njit(cache=True)
def _refine_crossing(coef, x0, y0, inv_h, imax, jmax, on, oe, od, dn, de, dd, lo, hi, glo, ghi, tol):
    """Illinois (modified regula falsi) on [lo, hi] with clearance glo > 0 >= ghi, to a bracket of tol (m)."""
    side = 0
    while hi - lo > tol:
        mid = (lo * ghi - hi * glo) / (ghi - glo) if ghi != glo else 0.5 * (lo + hi)
        if not (lo < mid < hi):
            mid = 0.5 * (lo + hi)
        gm = -(od + mid * dd) - spline_value(coef, x0, y0, inv_h, imax, jmax, on + mid * dn, oe + mid * de)
        if gm > 0.0:
            lo, glo = mid, gm
            if side == 1:
                ghi *= 0.5
            side = 1
        else:
            hi, ghi = mid, gm
            if side == -1:
                glo *= 0.5
            side = -1
        if gm == 0.0 or abs(gm) < 1e-9:
            lo = hi = mid
    return 0.5 * (lo + hi)


@numba.njit(cache=True)
def _axis_walk(o, d, lo, hi, index, width):
    """One axis of a beam's traversal (origin o, direction component d; the grid [lo, hi] in sub-cells of
    ``width``, the beam in sub-cell ``index``): (range where it leaves [lo, hi], range of its next sub-cell
    boundary, range between boundaries, index step); infinities and 0 for a beam across the axis."""
    if d > 0.0:
        return (hi - o) / d, (lo + (index + 1) * width - o) / d, width / d, 1
    if d < 0.0:
        return (lo - o) / d, (lo + index * width - o) / d, -width / d, -1
    return math.inf, math.inf, 0.0, 0


@numba.njit(cache=True)
def _march_grid(coef, x0, y0, h, nx, ny, split, top, rates, origins, dirs, r_min, r_max, step_min, tol, out):
    inv_h = 1.0 / h
    imax, jmax = nx - 2, ny - 2
    x1, y1 = x0 + (nx - 1) * h, y0 + (ny - 1) * h
    hs = h / split  # the sub-cells' side
    last_i, last_j = top.shape[0] - 1, top.shape[1] - 1
    shared = origins.shape[0] == 1  # one origin row for every ray
    for k in range(dirs.shape[0]):
        row = 0 if shared else k
        on, oe, od = origins[row, 0], origins[row, 1], origins[row, 2]
        dn, de, dd = dirs[k, 0], dirs[k, 1], dirs[k, 2]
        out[k] = math.nan
        r = r_min
        n, e = on + r * dn, oe + r * de
        if not (x0 <= n <= x1 and y0 <= e <= y1):
            continue
        g = -(od + r * dd) - spline_value(coef, x0, y0, inv_h, imax, jmax, n, e)
        if g <= 0.0:
            continue
        known = True  # g is the clearance at r (False after a sub-cell skipped without evaluating it)
        # Amanatides–Woo traversal of the sub-cells: rx, ry the ranges of the next north / east boundary.
        i = min(max(int((n - x0) / hs), 0), last_i)
        j = min(max(int((e - y0) / hs), 0), last_j)
        end_n, rx, drx, si = _axis_walk(on, dn, x0, x1, i, hs)
        end_e, ry, dry, sj = _axis_walk(oe, de, y0, y1, j, hs)
        r_end = min(r_max, end_n, end_e)
        while r < r_end:
            r_exit = max(min(rx, ry, r_end), r)
            # The fastest the clearance can fall along the beam here (m/m): d_d + the terrain's steepest rise
            # along the beam's horizontal direction, d_n ∂T/∂n + d_e ∂T/∂e with each partial at its bound.
            fall = (dd + (rates[i, j, 0] * dn if dn > 0.0 else rates[i, j, 1] * dn)
                    + (rates[i, j, 2] * de if de > 0.0 else rates[i, j, 3] * de))
            # The beam's lowest altitude up to the exit against the sub-cell's highest terrain.
            if fall > 0.0 and -(od + (r_exit * dd if dd > 0.0 else r * dd)) <= top[i, j]:
                if not known:
                    g = -(od + r * dd) - spline_value(coef, x0, y0, inv_h, imax, jmax, on + r * dn, oe + r * de)
                    known = True
                    if g <= 0.0:  # round-off at a boundary the skipped sub-cell's hull cleared
                        out[k] = r
                        break
                inv_fall = 1.0 / fall
                while r < r_exit:
                    r_prev, g_prev = r, g
                    r = min(r + max(g * inv_fall, step_min), r_exit)
                    g = -(od + r * dd) - spline_value(coef, x0, y0, inv_h, imax, jmax, on + r * dn, oe + r * de)
                    if g <= 0.0:
                        out[k] = _refine_crossing(coef, x0, y0, inv_h, imax, jmax, on, oe, od, dn, de, dd,
                                                  r_prev, r, g_prev, g, tol)
                        break
                    if -(od + (r_exit * dd if dd > 0.0 else r * dd)) > top[i, j]:
                        break  # above the hull for the rest of the sub-cell
                if out[k] == out[k]:
                    break
                if r < r_exit:
                    known = False
            else:
                known = False
            r = r_exit
            if rx <= ry:
                i += si
                rx += drx
                if i < 0 or i > last_i:
                    break
            else:
                j += sj
                ry += dry
                if j < 0 or j > last_j:
                    break


HULL_SPLIT = 2
"""Sub-cells per spline cell and axis whose Bézier hulls bound the terrain for the march (module docstring)."""

_TO_BEZIER = np.array([[1.0, 4.0, 1.0, 0.0], [0.0, 4.0, 2.0, 0.0], [0.0, 2.0, 4.0, 0.0], [0.0, 1.0, 4.0, 1.0]]) / 6.0
"""A uniform cubic B-spline piece's four coefficients → its Bézier control points on the cell [0, 1]."""


def _bezier_restriction(a: float, b: float) -> np.ndarray:
    """(4, 4): a cubic's Bézier control points on [0, 1] → those of its piece on [a, b] ⊂ [0, 1] (blossoming:
    row m is the polar form at (a, …, a, b, …, b) with m b's, in Bernstein weights of the points)."""
    out = np.zeros((4, 4))
    for m in range(4):
        # f[a^(3-m), b^m] = Σ_q P_q · (coefficient of Bernstein q in the product of m (b) and 3-m (a) linear blossoms)
        poly = np.array([1.0])
        for v in [a] * (3 - m) + [b] * m:
            poly = np.convolve(poly, [1.0 - v, v])  # one argument's (1 − v, v) weights on the points' indices
        out[m] = poly
    return out


@numba.njit(cache=True)
def _hulls_kernel(coef, pieces, width, top, rates):
    """:func:`terrain_hulls` per sub-cell: the 4 × 4 Bézier points of each sub-cell's piece (``pieces`` (split,
    4, 4): B-spline coefficients → sub-interval Bézier points per axis), their max and the derivative bounds."""
    split = pieces.shape[0]
    cells_i, cells_j = coef.shape[0] - 3, coef.shape[1] - 3
    half = np.empty((4, 4))
    b = np.empty((4, 4))
    for ci in range(cells_i):
        for cj in range(cells_j):
            for p in range(split):
                for a in range(4):  # the north restriction of the cell's 4 × 4 coefficients
                    for col in range(4):
                        acc = 0.0
                        for k in range(4):
                            acc += pieces[p, a, k] * coef[ci + k, cj + col]
                        half[a, col] = acc
                for q in range(split):
                    for a in range(4):
                        for c in range(4):
                            acc = 0.0
                            for col in range(4):
                                acc += half[a, col] * pieces[q, c, col]
                            b[a, c] = acc
                    hi, dn_hi, dn_lo, de_hi, de_lo = -np.inf, -np.inf, np.inf, -np.inf, np.inf
                    for a in range(4):
                        for c in range(4):
                            hi = max(hi, b[a, c])
                            if a < 3:  # a cubic Bézier's derivative: control points 3 Δb / width
                                v = 3.0 * (b[a + 1, c] - b[a, c]) / width
                                dn_hi, dn_lo = max(dn_hi, v), min(dn_lo, v)
                            if c < 3:
                                v = 3.0 * (b[a, c + 1] - b[a, c]) / width
                                de_hi, de_lo = max(de_hi, v), min(de_lo, v)
                    i, j = ci * split + p, cj * split + q
                    top[i, j] = hi
                    rates[i, j, 0], rates[i, j, 1], rates[i, j, 2], rates[i, j, 3] = dn_hi, dn_lo, de_hi, de_lo


def terrain_hulls(terrain: LocalTerrain, split: int = HULL_SPLIT) -> tuple[np.ndarray, np.ndarray]:
    """(top, rates), per sub-cell (``split`` × ``split`` per spline cell), from the Bézier control points of the
    sub-cell's bicubic piece: ``top`` an upper bound of the terrain (m); ``rates[..., :]`` = (max ∂T/∂n,
    min ∂T/∂n, max ∂T/∂e, min ∂T/∂e) (m/m), bounds of the partial derivatives over the sub-cell.

    Shapes ((nx − 1)·split, (ny − 1)·split) and that + (4,); sub-cell (p, q) covers
    [x0 + p·h/split, x0 + (p+1)·h/split] × [y0 + q·h/split, …].  One compiled pass, 40 B per sub-cell.
    """
    grid = terrain._grid
    nx, ny = grid.shape
    pieces = np.stack([_bezier_restriction(k / split, (k + 1) / split) @ _TO_BEZIER for k in range(split)])
    top = np.empty(((nx - 1) * split, (ny - 1) * split))
    rates = np.empty(top.shape + (4,))
    _hulls_kernel(np.ascontiguousarray(grid.coef), np.ascontiguousarray(pieces), grid.spacing / split, top, rates)
    return top, rates


_HULLS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
"""The hulls of each spline grid the LIDAR has cast on, kept as long as the grid lives."""


def _cached_hulls(terrain: LocalTerrain) -> tuple[np.ndarray, np.ndarray]:
    hit = _HULLS.get(terrain._grid)
    if hit is None:
        hit = _HULLS[terrain._grid] = terrain_hulls(terrain)
    return hit


def _check_march(step_min_m: float, tol_m: float, r_min: float, r_max: float) -> None:
    """The march's settings: a positive minimum step and bracket (m; a zero step could stall on a grazing beam)
    and 0 ≤ r_min ≤ r_max (m)."""
    for name, v in (("step_min_m", step_min_m), ("tol_m", tol_m)):
        if not (math.isfinite(v) and v > 0.0):
            raise ConfigError(f"ray march: {name} must be a number > 0 (m), got {v!r}")
    if not (0.0 <= r_min <= r_max):
        raise ConfigError(f"ray march: need 0 <= r_min <= r_max (m), got r_min={r_min!r}, r_max={r_max!r}")


def march_rays(terrain, origins_ned, directions_ned, r_max: float, *, r_min: float = 0.0, step_min_m: float = 1.0,
               tol_m: float = 1e-3) -> np.ndarray:
    """Range (m) along each ray origin + r·dir (NED, unit dirs; (M, 3) each) to its first terrain crossing, NaN if none.

    Grid surfaces (LocalTerrain) use the compiled safe-step march (crossings refined by the Illinois method),
    other surfaces the numpy fixed-step march (crossings bisected; module docstring), both to a bracket of
    ``tol_m`` (m).  Rays start at ``r_min`` (m).  One origin row serves every direction and one direction
    row every origin; no rows, no ranges.
    """
    _check_march(step_min_m, tol_m, r_min, r_max)
    o = np.atleast_2d(np.asarray(origins_ned, dtype=np.float64))
    d = np.atleast_2d(np.asarray(directions_ned, dtype=np.float64))
    if o.shape[-1] != 3 or d.shape[-1] != 3 or o.ndim != 2 or d.ndim != 2:
        raise ConfigError(f"ray origins and directions must be (M, 3) NED, got {o.shape} and {d.shape}")
    if o.shape[0] != d.shape[0] and 1 not in (o.shape[0], d.shape[0]):
        raise ConfigError(f"ray origins {o.shape} and directions {d.shape} must have one row or the same rows")
    if 0 in (o.shape[0], d.shape[0]):
        return np.empty(0)
    m = max(o.shape[0], d.shape[0])
    if o.shape[0] == m and m > 1 and o.strides[0] == 0:
        o = o[:1]  # a broadcast of one origin: every ray from it
    d = np.ascontiguousarray(np.broadcast_to(d, (m, 3)) if d.shape[0] != m else d)
    out = np.empty(m)
    if isinstance(terrain, LocalTerrain):
        grid = terrain._grid
        top, rates = _cached_hulls(terrain)
        split = top.shape[0] // (grid.shape[0] - 1)  # the hulls' own, whatever HULL_SPLIT says now
        origin_rows = np.array(o, order="C")  # one row (every ray from it) or one per ray; a writable copy
        _march_grid(grid.coef, grid.x0, grid.y0, grid.spacing, grid.shape[0], grid.shape[1], split, top, rates,
                    origin_rows, d, float(r_min), float(r_max), float(step_min_m), float(tol_m), out)
        return out
    o = np.ascontiguousarray(np.broadcast_to(o, (m, 3)))
    return _march_generic(terrain, o, d, float(r_min), float(r_max), float(step_min_m), float(tol_m))


def _march_generic(terrain, o, d, r_min, r_max, step, tol):
    count = int(math.ceil((r_max - r_min) / step)) + 1
    r = np.minimum(r_min + step * np.arange(count), r_max)
    p = o[:, None, :] + r[None, :, None] * d[:, None, :]
    inside = terrain.contains(p[..., 0], p[..., 1])
    g = np.full(inside.shape, np.nan)
    if inside.any():
        g[inside] = -p[..., 2][inside] - terrain.elevation(p[..., 0][inside], p[..., 1][inside])
    # A ray is alive up to its first point outside; its crossing is the first g <= 0 while alive.
    alive = np.cumprod(inside, axis=1).astype(bool)
    crossed = alive & (g <= 0.0)
    first = np.where(crossed.any(axis=1), np.argmax(crossed, axis=1), -1)
    out = np.full(o.shape[0], np.nan)
    hit = first > 0  # first == 0: starts below ground (or on it)
    if not hit.any():
        return out
    k = np.flatnonzero(hit)
    lo, hi = r[first[k] - 1].copy(), r[first[k]].copy()
    ok, dk = o[k], d[k]
    while np.max(hi - lo) > tol:
        mid = 0.5 * (lo + hi)
        q = ok + mid[:, None] * dk
        gm = -q[:, 2] - terrain.elevation(q[:, 0], q[:, 1])
        above = gm > 0.0
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    out[k] = 0.5 * (lo + hi)
    return out


# ---------------------------------------------------------------- obstacles in closed form

def ray_cylinders(origins, dirs, cylinders, r_min: float, r_max: float) -> np.ndarray:
    """Range (m) of each ray's first hit of any placed cylinder (side or top disk) in [r_min, r_max], NaN if none."""
    m = origins.shape[0]
    best = np.full(m, np.inf)
    if cylinders:
        c = np.array([[cy.n, cy.e, cy.radius_m, cy.base_m, cy.top_m] for cy in cylinders])  # (C, 5)
        on, oe, od = origins[:, 0:1], origins[:, 1:2], origins[:, 2:3]
        dn, de, dd = dirs[:, 0:1], dirs[:, 1:2], dirs[:, 2:3]
        pn, pe = on - c[None, :, 0], oe - c[None, :, 1]
        a = dn * dn + de * de
        b = 2.0 * (pn * dn + pe * de)
        cc = pn * pn + pe * pe - c[None, :, 2] ** 2
        disc = b * b - 4.0 * a * cc
        with np.errstate(invalid="ignore", divide="ignore"):
            r_side = (-b - np.sqrt(disc)) / (2.0 * a)
            alt = -(od + r_side * dd)
            side = (disc >= 0.0) & (a > 0.0) & (cc > 0.0) & (alt >= c[None, :, 3]) & (alt <= c[None, :, 4])
            r_cap = (-od - c[None, :, 4]) / dd  # altitude = top
            qn, qe = pn + r_cap * dn, pe + r_cap * de
            cap = (dd > 0.0) & (qn * qn + qe * qe <= c[None, :, 2] ** 2)
        r_all = np.fmin(np.where(side, r_side, np.nan), np.where(cap, r_cap, np.nan))
        r_all = np.where((r_all >= r_min) & (r_all <= r_max), r_all, np.inf)
        best = r_all.min(axis=1)
    return np.where(np.isfinite(best), best, np.nan)


def ray_segments(origins, dirs, a, b, r_min: float, r_max: float) -> tuple[np.ndarray, np.ndarray]:
    """For each ray (M) and segment a→b (S, NED): (range along the ray (M, S) m, miss distance (M, S) m).

    The closest approach of ray [r_min, r_max] and segment: the line solution
    clamped to the segment, then to the ray, then the segment point again.
    """
    u = b - a  # (S, 3)
    w0 = origins[:, None, :] - a[None, :, :]  # (M, S, 3)
    uu = np.sum(u * u, axis=1)[None, :]
    du = dirs @ u.T  # (M, S)
    dw = np.einsum("mk,msk->ms", dirs, w0)
    uw = np.einsum("sk,msk->ms", u, w0)
    den = uu - du * du  # |d| = 1
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(den > 1e-12 * uu, (uw - du * dw) / den, 0.0)  # segment parameter of the lines' closest points
    s = np.clip(s, 0.0, 1.0)
    r = np.clip(s * du - dw, r_min, r_max)
    s = np.clip((uw + r * du) / np.maximum(uu, 1e-12), 0.0, 1.0)
    gap = w0 + r[..., None] * dirs[:, None, :] - s[..., None] * u[None, :, :]
    return r, np.linalg.norm(gap, axis=2)


# ---------------------------------------------------------------- the sensor

@dataclass(frozen=True)
class ScanPattern:
    """A raster of ``n_azimuth × n_elevation`` beams over the body-frame field of view; degrees at the edge.

    Azimuth (right of the nose, positive) covers ±``azimuth_fov_deg``/2 at the
    centres of ``n_azimuth`` equal sectors; elevation (up positive) covers
    [``elevation_min_deg``, ``elevation_max_deg``] in ``n_elevation`` rows,
    each scan's rows shifted by (k mod ``interlace`` + ½)/``interlace`` of the
    row spacing (scan k), so ``interlace`` scans fill the gaps between rows.
    """

    azimuth_fov_deg: float = 60.0
    elevation_min_deg: float = -25.0
    elevation_max_deg: float = 5.0
    n_azimuth: int = 64
    n_elevation: int = 16
    interlace: int = 4

    def __post_init__(self):
        if not 0.0 < self.azimuth_fov_deg <= 360.0:
            raise ConfigError(f"lidar: azimuth_fov_deg must be in (0, 360], got {self.azimuth_fov_deg!r}")
        if not -90.0 <= self.elevation_min_deg < self.elevation_max_deg <= 90.0:
            raise ConfigError(f"lidar: need -90 <= elevation_min_deg < elevation_max_deg <= 90, got "
                              f"{self.elevation_min_deg!r}, {self.elevation_max_deg!r}")
        for name in ("n_azimuth", "n_elevation", "interlace"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 1):
                raise ConfigError(f"lidar: {name} must be a positive integer, got {v!r}")

    @property
    def n_beams(self) -> int:
        return self.n_azimuth * self.n_elevation

    def angles_rad(self, scan_index: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """(azimuth, elevation) of every beam of scan ``scan_index`` (rad, (n_beams,) each; row-major by elevation)."""
        fov = math.radians(self.azimuth_fov_deg)
        az = -0.5 * fov + (np.arange(self.n_azimuth) + 0.5) * fov / self.n_azimuth
        el0, el1 = math.radians(self.elevation_min_deg), math.radians(self.elevation_max_deg)
        row = (el1 - el0) / self.n_elevation
        shift = ((scan_index % self.interlace) + 0.5) / self.interlace
        el = el0 + (np.arange(self.n_elevation) + shift) * row
        big_el, big_az = np.meshgrid(el, az, indexing="ij")
        return big_az.ravel(), big_el.ravel()

    def directions_body(self, scan_index: int = 0) -> np.ndarray:
        """Unit beam directions (n_beams, 3) in the body frame FRD (read-only; the pattern repeats every
        ``interlace`` scans, so each of its phases is computed once)."""
        return _directions_body(self, scan_index % self.interlace)


@functools.lru_cache(maxsize=64)
def _directions_body(pattern: ScanPattern, phase: int) -> np.ndarray:
    az, el = pattern.angles_rad(phase)
    d = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
    d.flags.writeable = False
    return d


@dataclass(frozen=True)
class PointCloud:
    """One scan's returns in the local NED frame: what a real sensor's (georeferenced) cloud would give.

    Per return k: ``points_ned[k]`` (m), ``range_m[k]`` (m, measured),
    ``direction_ned[k]`` (unit beam direction), ``beam[k]`` (index in the
    pattern), ``kind[k]`` (KIND_* flag, truth-side label a real cloud would
    not carry), ``sigma_range_m[k]`` (1σ range noise, m).  ``origin_ned``:
    the sensor position the points were georeferenced from (m).
    """

    t_s: float
    origin_ned: np.ndarray
    points_ned: np.ndarray
    range_m: np.ndarray
    direction_ned: np.ndarray
    beam: np.ndarray
    kind: np.ndarray
    sigma_range_m: np.ndarray
    n_beams: int
    n_dropped: int

    def __len__(self) -> int:
        return int(self.range_m.size)

    def only(self, *kinds: int) -> PointCloud:
        """The returns of the given KIND_* flags."""
        keep = np.isin(self.kind, kinds)
        return PointCloud(self.t_s, self.origin_ned, self.points_ned[keep], self.range_m[keep],
                          self.direction_ned[keep], self.beam[keep], self.kind[keep], self.sigma_range_m[keep],
                          self.n_beams, self.n_dropped)


class ScanningLidar(Sensor):
    """Forward-looking scanning LIDAR (module docstring): ``scan`` → :class:`PointCloud`, ray-cast on the truth.

    ``terrain``: the truth TerrainSurface; ``obstacles``: placed Cylinder and
    Wire objects; ``wire_diameter_m``: one diameter (m) for every wire, or a
    dict wire name → diameter.  Randomness from the stream given to ``reset``.
    """

    name = "lidar"

    def __init__(self, terrain, obstacles=(), *, pattern: ScanPattern = ScanPattern(), rate_hz: float = 10.0,
                 latency_s: float = 0.0, range_min_m: float = 1.0, range_max_m: float = 150.0,
                 sigma_range_m: float = 0.03, dropout: float = 0.02, divergence_rad: float = 3e-3,
                 aperture_m: float = 0.01, wire_diameter_m=0.02, wire_reflectivity: float = 1.0,
                 fluctuation_db: float = 2.0, step_min_m: float = 1.0, tol_m: float = 1e-3):
        super().__init__(rate_hz, latency_s)
        self.terrain = terrain
        self.cylinders = [ob for ob in obstacles if isinstance(ob, Cylinder)]
        self.wires = [ob for ob in obstacles if isinstance(ob, Wire)]
        unknown = [ob for ob in obstacles if not isinstance(ob, (Cylinder, Wire))]
        if unknown:
            raise ConfigError(f"lidar: obstacles must be Cylinder or Wire, got {type(unknown[0]).__name__}")
        if any(c.base_m is None for c in self.cylinders) or any(w.support_base_m is None for w in self.wires):
            raise ConfigError("lidar: obstacles must be placed on the truth terrain first (noe.obstacles.place)")
        self.pattern = pattern
        self.range_min_m = float(range_min_m)
        self.range_max_m = float(range_max_m)
        if not 0.0 <= self.range_min_m < self.range_max_m:
            raise ConfigError(f"lidar: need 0 <= range_min_m < range_max_m, got {range_min_m!r}, {range_max_m!r}")
        self.sigma_range_m = float(sigma_range_m)
        if not (self.sigma_range_m >= 0.0 and 0.0 <= float(dropout) < 1.0):
            raise ConfigError(f"lidar: sigma_range_m must be >= 0 and dropout in [0, 1), got {sigma_range_m!r}, "
                              f"{dropout!r}")
        self.dropout = float(dropout)
        self.divergence_rad = float(divergence_rad)
        self.aperture_m = float(aperture_m)
        self.wire_diameter_m = wire_diameter_m
        self.wire_reflectivity = float(wire_reflectivity)
        self.fluctuation_db = float(fluctuation_db)
        if min(self.divergence_rad, self.aperture_m, self.wire_reflectivity, self.fluctuation_db) <= 0.0:
            raise ConfigError("lidar: divergence_rad, aperture_m, wire_reflectivity and fluctuation_db must be > 0")
        self.step_min_m, self.tol_m = float(step_min_m), float(tol_m)
        _check_march(self.step_min_m, self.tol_m, 0.0, self.range_max_m)
        self._wire_segments = self._segments()
        self.scan_index = 0

    @property
    def sigma(self) -> np.ndarray:
        return np.array([self.sigma_range_m])

    def reset(self, rng: np.random.Generator) -> None:
        super().reset(rng)
        self.scan_index = 0

    # -- the wire model ----------------------------------------------------------------
    def footprint_m(self, range_m):
        """Beam footprint diameter D(r) = D₀ + θ r (m) at range r (m)."""
        return self.aperture_m + self.divergence_rad * np.asarray(range_m, dtype=float)

    def wire_detection_probability(self, range_m, diameter_m):
        """P_d of a wire of ``diameter_m`` (m) in the beam at ``range_m`` (m) (module docstring)."""
        r = np.asarray(range_m, dtype=float)
        fraction = np.minimum(1.0, 4.0 * diameter_m / (math.pi * self.footprint_m(r)))
        q = self.wire_reflectivity * fraction * (self.range_max_m / r) ** 2
        return ndtr(10.0 * np.log10(q) / self.fluctuation_db)

    def _diameter(self, wire: Wire) -> float:
        if isinstance(self.wire_diameter_m, dict):
            if wire.name not in self.wire_diameter_m:
                raise ConfigError(f"lidar: no diameter for wire {wire.name!r}; have {sorted(self.wire_diameter_m)}")
            return float(self.wire_diameter_m[wire.name])
        return float(self.wire_diameter_m)

    def _segments(self):
        if not self.wires:
            return None
        a, b, dia = [], [], []
        for w in self.wires:
            c = w.curve()
            p = np.column_stack([c[:, 0], c[:, 1], -c[:, 2]])  # NED
            a.append(p[:-1])
            b.append(p[1:])
            dia.append(np.full(len(c) - 1, self._diameter(w)))
        return np.vstack(a), np.vstack(b), np.concatenate(dia)

    # -- one scan ------------------------------------------------------------------------
    def cast(self, pos_ned, euler, scan_index: int = 0):
        """Noise-free cast of scan ``scan_index`` from the pose (position NED m, Euler rad).

        Returns (solid range (m), its KIND_* (0: none), beam directions NED
        (M, 3), (nearest wire in the beam in front of the solid return: range
        (m), P_d)); NaN ranges: no return.
        """
        pos = np.asarray(pos_ned, dtype=float)
        dirs = self.pattern.directions_body(scan_index) @ body_to_ned(*euler).T
        origins = np.broadcast_to(pos, dirs.shape)
        r_t = march_rays(self.terrain, origins, dirs, self.range_max_m, r_min=0.0, step_min_m=self.step_min_m,
                         tol_m=self.tol_m)
        r_c = ray_cylinders(origins, dirs, self._near_cylinders(pos), 0.0, self.range_max_m)
        solid = np.fmin(r_t, r_c)
        kind = np.where(np.isnan(solid), 0, np.where(r_c == solid, KIND_CYLINDER, KIND_TERRAIN)).astype(np.int8)
        wire_r = np.full(solid.shape, np.nan)
        wire_pd = np.zeros(solid.shape)
        if self._wire_segments is not None:
            a, b, dia = self._wire_segments
            r, miss = ray_segments(origins, dirs, a, b, self.range_min_m, self.range_max_m)
            inside = miss <= 0.5 * (self.footprint_m(r) + dia[None, :])
            inside &= ~(r >= np.where(np.isnan(solid), np.inf, solid)[:, None])  # in front of the solid return
            r_in = np.where(inside, r, np.inf)
            s = np.argmin(r_in, axis=1)
            rows = np.arange(len(s))
            hit = np.isfinite(r_in[rows, s])
            wire_r[hit] = r_in[rows, s][hit]
            wire_pd[hit] = self.wire_detection_probability(wire_r[hit], dia[s[hit]])
        return solid, kind, dirs, (wire_r, wire_pd)

    def _near_cylinders(self, pos):
        reach = self.range_max_m
        return [c for c in self.cylinders if math.hypot(c.n - pos[0], c.e - pos[1]) <= reach + c.radius_m]

    def scan(self, pos_ned, euler, t_s: float = 0.0, nav_pos_ned=None, nav_euler=None) -> PointCloud:
        """One scan from the true pose (position NED m, Euler rad) at time ``t_s`` (s): the :class:`PointCloud`.

        The beams are cast from the true pose; the points are georeferenced
        with the navigation pose (``nav_pos_ned``, ``nav_euler``; default the
        true one), as a real sensor's cloud is.  Draws 3 numbers per beam from
        the stream (noise, dropout, wire detection) whatever comes back.
        """
        if self.rng is None:
            raise ConfigError("lidar: call reset(rng) before scanning")
        k = self.scan_index
        self.scan_index += 1
        solid, kind, dirs, (wire_r, wire_pd) = self.cast(pos_ned, euler, k)
        m = solid.size
        noise = self.rng.standard_normal(m)
        drop_u = self.rng.random(m)
        wire_u = self.rng.random(m)
        seen_wire = wire_u < wire_pd
        r = np.where(seen_wire, wire_r, solid)
        kind = np.where(seen_wire, KIND_WIRE, kind).astype(np.int8)
        valid = np.isfinite(r) & (r >= self.range_min_m) & (r <= self.range_max_m)
        dropped = valid & (drop_u < self.dropout)
        keep = valid & ~dropped
        beams = np.flatnonzero(keep)
        measured = r[beams] + self.sigma_range_m * noise[beams]
        origin = np.asarray(pos_ned if nav_pos_ned is None else nav_pos_ned, dtype=float).copy()
        if nav_euler is None:
            d_out = dirs[beams]
        else:
            d_out = self.pattern.directions_body(k)[beams] @ body_to_ned(*nav_euler).T
        points = origin[None, :] + measured[:, None] * d_out
        return PointCloud(float(t_s), origin, points, measured, d_out, beams, kind[beams],
                          np.full(beams.size, self.sigma_range_m), m, int(dropped.sum()))

    def sample(self, truth: TruthSample) -> PointCloud:
        """A scan at the truth's sample time and pose (the SensorSuite interface)."""
        return self.scan(truth.pos_ned, truth.euler, truth.t)


def benchmark_scan(lidar: ScanningLidar, pos_ned, euler, repeats: int = 50) -> dict:
    """Median and 90th percentile time (ms) of ``lidar.scan`` from one pose, after one warm-up scan."""
    lidar.scan(pos_ned, euler)
    times = []
    for _ in range(repeats):
        t0 = _time.perf_counter()
        lidar.scan(pos_ned, euler)
        times.append(_time.perf_counter() - t0)
    ms = 1e3 * np.asarray(times)
    return {"scan_median_ms": float(np.median(ms)), "scan_p90_ms": float(np.percentile(ms, 90)),
            "beams": lidar.pattern.n_beams}


# ---------------------------------------------------------------- micro-benchmark

def benchmark_scan_fusion(scans: int = 60, spacing_m: float = 25.0, map_error: str = "dted0", seed: int = 0,
                          speed_mps: float = 40.0, agl_m: float = 6.0) -> dict:
    """Per-scan time (ms) of the LIDAR cast, the fusion and the spline refresh + one MPC-sized query.

    Mt. Adams (embedded DTED0) at ``spacing_m`` as the map, truth = map + the
    ``map_error`` field; the LIDAR (default pattern) scans at 10 Hz along a
    straight line north at ``speed_mps``, ``agl_m`` above the truth; after each
    scan 201 points ahead are queried (elevation + gradient + uncertainty),
    as one MPC update's floor does.  Medians over ``scans`` (first scan
    excluded: compilation).
    """
    from noe.terrain.dem import embedded_dem_paths
    from noe.terrain.fused import FusedElevationMap, prior_sigma_m
    from noe.terrain.geodesy import LocalFrame
    from noe.terrain.local import load_terrain
    from noe.terrain.truth import map_with_error

    frame = LocalFrame(46.2, -121.49166666666667)
    the_map = load_terrain(embedded_dem_paths("embedded:mt_adams"), frame, (-9000, -1000), (-4000, 4000), spacing_m)
    world = map_with_error(the_map, map_error, seed)
    lidar = ScanningLidar(world.truth)
    lidar.reset(np.random.default_rng(seed))
    fused = FusedElevationMap(the_map, world.grid, prior_sigma_m(map_error))
    fused.elevation(0.5 * (fused.bounds[0] + fused.bounds[1]), 0.0)
    times = {"cast": [], "fuse": [], "refresh_query": []}
    returns = []
    for k in range(scans + 1):
        n = -8000.0 + speed_mps * 0.1 * k
        pos = np.array([n, 0.0, -(float(world.truth.elevation(n, 0.0)) + agl_m)])
        t0 = _time.perf_counter()
        cloud = lidar.scan(pos, np.zeros(3), 0.1 * k)
        t1 = _time.perf_counter()
        fused.update(cloud, sigma_pos_h_m=1.5, sigma_pos_v_m=3.0)
        t2 = _time.perf_counter()
        ahead = n + np.linspace(0.0, 400.0, 201)
        fused.elevation_and_gradient(ahead, np.zeros_like(ahead))
        fused.uncertainty(ahead, np.zeros_like(ahead))
        t3 = _time.perf_counter()
        if k:
            times["cast"].append(t1 - t0)
            times["fuse"].append(t2 - t1)
            times["refresh_query"].append(t3 - t2)
            returns.append(len(cloud))
    out = {f"{key}_median_ms": float(1e3 * np.median(v)) for key, v in times.items()}
    total = np.sum([times[k] for k in times], axis=0)
    out["per_scan_median_ms"] = float(1e3 * np.median(total))
    out["per_scan_p90_ms"] = float(1e3 * np.percentile(total, 90))
    out["returns_per_scan"] = float(np.mean(returns))
    out["beams"] = lidar.pattern.n_beams
    return out
