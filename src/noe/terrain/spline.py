"""A fast bicubic spline on a regular grid: values and its exact gradient.

The interpolant is the tensor-product cubic spline through the grid values
with not-a-knot ends (the same function as ``scipy.interpolate.
RectBivariateSpline(..., s=0)`` on that grid), so it is C² and reproduces the
node values exactly.  Not-a-knot splines on a uniform grid are themselves
uniform-knot splines (the two knots next to each end just carry a continuous
third derivative), so the whole surface is stored as one array ``coef`` of
uniform cubic B-spline coefficients, shape (nx + 2, ny + 2), 8 bytes per node:

    f(x0 + (i + t) h, y0 + (j + u) h) = Σ_{a,b=0..3} coef[i+a, j+b] · B_a(t) · B_b(u)

for the cell (i, j) holding the point, 0 ≤ t, u ≤ 1, with the uniform cubic
B-spline pieces B_0 = (1−t)³/6, B_1 = (3t³ − 6t² + 4)/6,
B_2 = (−3t³ + 3t² + 3t + 1)/6, B_3 = t³/6 (``_B`` below).  The gradient uses B_a′ / h in one
factor — the exact derivative of the same piecewise polynomial.

Coefficients, along each axis in turn (unit spacing: they do not depend on h),
from the n interpolation rows c_i + 4 c_{i+1} + c_{i+2} = 6 f_i (i = 0 … n−1)
and the two not-a-knot rows (no jump of the third derivative at the second
and the second-last node: c_0 − 4c_1 + 6c_2 − 4c_3 + c_4 = 0 and its mirror).
Eliminating c_0, c_1, c_3, c_4 between the first three rows and the
not-a-knot row leaves c_2 = (8 f_1 − f_0 − f_2)/6 (c_{n−1} alike); the
coefficients between are the symmetric positive-definite Toeplitz (1, 4, 1)
system of rows 2 … n−3 (LAPACK ``ptsv`` through ``scipy.linalg.
solveh_banded``), and c_1, c_0, c_n, c_{n+1} follow from the end rows.
Grids under 8 nodes along an axis solve the (n+2) rows directly.  The same
function as scipy's not-a-knot ``make_interp_spline`` re-expressed on
uniform knots (tested against it to rounding, ~10⁻¹⁵ relative; about 3.5× faster).

Evaluation is vectorised numpy over chunks of points small enough to stay in
cache: one gather of the 16 coefficients per point, then the separable sums.
"""

from __future__ import annotations

import functools

import numpy as np
from scipy.linalg import solveh_banded

from noe.errors import TerrainError

_CHUNK = 8192  # points per pass: keeps the (16, chunk) gather and temporaries in L2/L3 cache


def uniform_spline_coefficients(values: np.ndarray) -> np.ndarray:
    """Uniform cubic B-spline coefficients (nx+2, ny+2) of the not-a-knot spline through ``values`` (nx, ny)."""
    c = np.asarray(values, dtype=np.float64)
    for axis in (0, 1):
        c = _uniform_along(c, axis)
    return np.ascontiguousarray(c)


def _uniform_along(values: np.ndarray, axis: int) -> np.ndarray:
    f = np.moveaxis(values, axis, 0)
    n = f.shape[0]
    if n < _DIRECT_BELOW:
        c = np.linalg.solve(_collocation(n), np.concatenate([np.zeros((1,) + f.shape[1:]), 6.0 * f,
                                                             np.zeros((1,) + f.shape[1:])]))
        return np.moveaxis(c, 0, axis)
    c = np.empty((n + 2,) + f.shape[1:])
    c[2] = (8.0 * f[1] - f[0] - f[2]) / 6.0
    c[n - 1] = (8.0 * f[n - 2] - f[n - 1] - f[n - 3]) / 6.0
    rhs = 6.0 * f[2 : n - 2]  # rows 2 … n−3: c_i + 4c_{i+1} + c_{i+2} = 6 f_i, unknowns c_3 … c_{n−2}
    rhs[0] -= c[2]
    rhs[-1] -= c[n - 1]
    c[3 : n - 1] = solveh_banded(_toeplitz_141(n - 4), rhs, overwrite_b=True, check_finite=False)
    c[1] = 6.0 * f[1] - 4.0 * c[2] - c[3]
    c[0] = 6.0 * f[0] - 4.0 * c[1] - c[2]
    c[n] = 6.0 * f[n - 2] - 4.0 * c[n - 1] - c[n - 2]
    c[n + 1] = 6.0 * f[n - 1] - 4.0 * c[n] - c[n - 1]
    return np.moveaxis(c, 0, axis)


_DIRECT_BELOW = 8  # nodes along an axis under which the (n+2) rows are solved directly


@functools.cache
def _toeplitz_141(m: int) -> np.ndarray:
    """The (1, 4, 1) matrix of order m in solveh_banded's upper form (read-only, shared)."""
    ab = np.empty((2, m))
    ab[0], ab[1] = 1.0, 4.0
    ab.flags.writeable = False
    return ab


@functools.cache
def _collocation(n: int) -> np.ndarray:
    """The (n+2) × (n+2) rows of the module docstring: not-a-knot, n interpolation rows (× 6), not-a-knot."""
    a = np.zeros((n + 2, n + 2))
    a[0, :5] = a[-1, -5:] = (1.0, -4.0, 6.0, -4.0, 1.0)
    for i in range(n):
        a[i + 1, i : i + 3] = (1.0, 4.0, 1.0)
    a.flags.writeable = False
    return a


class BicubicGrid:
    """Not-a-knot bicubic spline through ``values[i, j]`` at (x0 + i·h, y0 + j·h); h in m.

    ``evaluate`` assumes the points are inside the grid (the caller checks
    bounds); points on the last row/column belong to the last cell.
    """

    def __init__(self, x0: float, y0: float, spacing: float, values: np.ndarray):
        values = np.asarray(values, dtype=np.float64)
        if values.ndim != 2 or min(values.shape) < 4:
            raise TerrainError(f"a bicubic grid needs at least 4 × 4 nodes, got shape {values.shape}")
        if not np.all(np.isfinite(values)):
            raise TerrainError("grid values must be finite (found NaN or inf)")
        if not (np.isfinite(spacing) and spacing > 0):
            raise TerrainError(f"grid spacing must be positive, got {spacing!r} m")
        self.x0, self.y0, self.spacing = float(x0), float(y0), float(spacing)
        self.shape = values.shape
        self.coef = uniform_spline_coefficients(values)
        self._flat = self.coef.ravel()
        row = self.coef.shape[1]
        self._offsets = (np.arange(4)[:, None] * row + np.arange(4)[None, :]).reshape(16, 1)
        self._row = row
        self._inv_h = 1.0 / self.spacing
        self._origin = np.array([[self.x0], [self.y0]])
        self._last_cell = np.array([[self.shape[0] - 2], [self.shape[1] - 2]], dtype=np.intp)

    def evaluate(self, x: np.ndarray, y: np.ndarray, value: bool = True, grad: bool = False):
        """Flat float64 points → list of [f] and/or [df/dx, df/dy] arrays (in that order)."""
        m = x.size
        outs = []
        if value:
            f = np.empty(m)
            outs.append(f)
        if grad:
            fx = np.empty(m)
            fy = np.empty(m)
            outs += [fx, fy]
        for s in range(0, m, _CHUNK):
            sl = slice(s, min(s + _CHUNK, m))
            self._chunk(x[sl], y[sl], f[sl] if value else None, fx[sl] if grad else None, fy[sl] if grad else None)
        return outs

    def _chunk(self, x, y, f, fx, fy):
        m = x.size
        pts = np.empty((2, m))
        pts[0] = x
        pts[1] = y
        pts -= self._origin
        pts *= self._inv_h  # grid units
        cell = pts.astype(np.intp)  # points are inside, so truncation is floor
        np.minimum(cell, self._last_cell, out=cell)
        frac = (pts - cell).ravel()  # [t (m), u (m)]
        powers = np.empty((4, 2 * m))
        powers[0] = 1.0
        powers[1] = frac
        np.multiply(frac, frac, out=powers[2])
        np.multiply(powers[2], frac, out=powers[3])
        basis = _B @ powers  # B_a(t) for the first m columns, B_b(u) for the rest
        bt, bu = basis[:, :m], basis[:, m:]
        base = cell[0] * self._row
        base += cell[1]
        g = self._flat.take(self._offsets + base).reshape(4, 4, m)  # g[a, b, point]
        q = np.einsum("abm,bm->am", g, bu)  # Σ_b coef[i+a, j+b] B_b(u)
        if f is not None:
            np.einsum("am,am->m", q, bt, out=f)
        if fx is not None:
            dbasis = _DB @ powers[:3]
            dbt, dbu = dbasis[:, :m], dbasis[:, m:]
            np.einsum("am,am->m", q, dbt, out=fx)
            fx *= self._inv_h
            r = np.einsum("abm,bm->am", g, dbu)
            np.einsum("am,am->m", r, bt, out=fy)
            fy *= self._inv_h


# Uniform cubic B-spline pieces as polynomials in t: [B_0..B_3] = _B @ [1, t, t², t³],
# and their derivatives [B_0′..B_3′] = _DB @ [1, t, t²] (per unit t).
_B = np.array([[1.0, -3.0, 3.0, -1.0], [4.0, 0.0, -6.0, 3.0], [1.0, 3.0, 3.0, -3.0], [0.0, 0.0, 0.0, 1.0]]) / 6.0
_DB = np.array([[-3.0, 6.0, -3.0], [0.0, -12.0, 9.0], [3.0, 6.0, -9.0], [0.0, 0.0, 3.0]]) / 6.0
