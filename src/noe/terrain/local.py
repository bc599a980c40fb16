"""The DEM resampled onto a regular local grid: the terrain the flight code queries.

Two interpolation stages, both smooth:

1. posts → grid nodes: a bicubic spline through the posts (scipy
   ``RectBivariateSpline``, s = 0, i.e. interpolating) in the raster's *native*
   coordinates — lon/lat for geographic rasters, x/y for projected ones — is
   evaluated at the native coordinates of every node of the local grid
   (nodes placed in the LocalFrame, converted with pyproj);
2. grid nodes → any point: the not-a-knot bicubic spline through the node
   values (:class:`~noe.terrain.spline.BicubicGrid`), whose gradient is its
   exact derivative.

Interpolation error for smooth terrain f (both stages are cubic splines,
error ≈ (5/384) h⁴ max|∂⁴f| per axis): stage 1 dominates with the post
spacing H (≈ 926 m × 643 m for DTED0 at 46° N); stage 2 at h = 25 m adds
about (25/H)³ of that.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import RectBivariateSpline

from noe.errors import TerrainError
from noe.terrain.dem import DemMosaic, read_dem
from noe.terrain.geodesy import LocalFrame
from noe.terrain.spline import BicubicGrid
from noe.terrain.surface import TerrainSurface, check_bounds

WINDOW_MARGIN_POSTS = 3
"""Posts beyond the region on each side fed to the post spline (keeps its end conditions away from the region)."""


class LocalTerrain(TerrainSurface):
    """Elevation on a regular local grid (spacing ``spacing_m``) and the bicubic spline through it.

    Nodes are at (n0 + i·h, e0 + j·h), i < shape[0], j < shape[1]; ``bounds``
    is the node rectangle.  Build one from a DEM with :meth:`from_dem` or
    :func:`load_terrain`; the constructor takes node values directly.
    """

    def __init__(self, frame: LocalFrame, n0_m: float, e0_m: float, spacing_m: float, node_elevation_m,
                 *, description: str = "grid", voids_in_region: int = 0, posts_in_region: int = 0,
                 post_spacing_m: float | None = None):
        self.frame = frame
        self._grid = BicubicGrid(n0_m, e0_m, spacing_m, node_elevation_m)
        nn, ne = self._grid.shape
        self.spacing_m = self._grid.spacing
        self.n_nodes = self._grid.x0 + self.spacing_m * np.arange(nn)
        self.e_nodes = self._grid.y0 + self.spacing_m * np.arange(ne)
        self.node_elevation = np.array(node_elevation_m, dtype=np.float64)
        self.node_elevation.flags.writeable = False
        self.description = description
        self.voids_in_region = int(voids_in_region)  # DEM void posts (filled) under the grid
        self.posts_in_region = int(posts_in_region)  # DEM posts under the grid, voids included
        self.post_spacing_m = post_spacing_m  # finest DEM post spacing (m), None for node values given directly
        self._bounds = (float(self.n_nodes[0]), float(self.n_nodes[-1]),
                        float(self.e_nodes[0]), float(self.e_nodes[-1]))

    def __repr__(self) -> str:
        n0, n1, e0, e1 = self._bounds
        return (f"LocalTerrain({self.description}, {self.frame!r}, n {n0:.0f}…{n1:.0f} m, e {e0:.0f}…{e1:.0f} m, "
                f"h = {self.spacing_m:g} m, {self._grid.shape[0]}×{self._grid.shape[1]} nodes)")

    @property
    def bounds(self):
        """(n_min, n_max, e_min, e_max) of the node grid, m."""
        return self._bounds

    @property
    def shape(self) -> tuple[int, int]:
        """(north, east) node counts."""
        return self._grid.shape

    def _elevation(self, n, e):
        return self._grid.evaluate(n, e, value=True, grad=False)[0]

    def _gradient(self, n, e):
        gn, ge = self._grid.evaluate(n, e, value=False, grad=True)
        return gn, ge

    def _elevation_and_gradient(self, n, e):
        return tuple(self._grid.evaluate(n, e, value=True, grad=True))

    # ----------------------------------------------------------------------------------
    @classmethod
    def from_dem(cls, dem: DemMosaic, frame: LocalFrame, n_range, e_range, spacing_m: float = 25.0) -> "LocalTerrain":
        """Resample ``dem`` onto the local grid covering n_range × e_range (m) at ``spacing_m`` (m).

        The grid starts at (n_range[0], e_range[0]) and extends by whole
        spacings to cover the requested ranges (so it may reach up to one
        spacing beyond their upper ends).  The region must lie on posts of the
        DEM, with the voids not covering it entirely.
        """
        n_min, n_max, e_min, e_max = check_bounds((*_pair(n_range, "n_range"), *_pair(e_range, "e_range")),
                                                  "region (n_range, e_range)")
        h = float(spacing_m)
        if not (math.isfinite(h) and h > 0):
            raise TerrainError(f"spacing_m must be a positive number of metres, got {spacing_m!r}")
        counts = [int(math.ceil((hi - lo) / h - 1e-9)) + 1 for lo, hi in ((n_min, n_max), (e_min, e_max))]
        if min(counts) < 4:
            raise TerrainError(
                f"the region must span at least 3 spacings ({3 * h:g} m) each way, got "
                f"{n_max - n_min:g} m × {e_max - e_min:g} m at spacing {h:g} m"
            )
        n_nodes = n_min + h * np.arange(counts[0])
        e_nodes = e_min + h * np.arange(counts[1])
        big_n, big_e = np.meshgrid(n_nodes, e_nodes, indexing="ij")
        x, y = frame.transformer_to(dem.crs).transform(big_e, big_n)  # native coordinates of every node
        _check_on_posts(dem, frame, x, y, (n_nodes[0], n_nodes[-1], e_nodes[0], e_nodes[-1]))
        rows, cols = _window(dem, x, y)
        z = dem.elevation[rows, cols]
        if min(z.shape) < 4:
            raise TerrainError(
                f"{dem.describe()} has too few posts around the region for a bicubic spline "
                f"({z.shape[0]} × {z.shape[1]}, need at least 4 × 4)"
            )
        if not np.all(dem.covered[rows, cols]):
            raise TerrainError(
                f"the requested region leaves the coverage of {dem.describe()}: the posts around it include a gap "
                f"between tiles (tiles meeting only at a corner?)"
            )
        core_rows, core_cols = _window(dem, x, y, margin=0)
        core_voids = dem.void_mask[core_rows, core_cols]
        if core_voids.all():
            raise TerrainError(
                f"the requested region lies entirely in voids of {dem.describe()} ({core_voids.size} void posts "
                f"under it): there is no elevation data to fly over"
            )
        post_x = dem.post_x()[cols]
        post_y = dem.post_y()[rows]
        # RectBivariateSpline needs increasing coordinates: rows run north → south, so flip them.
        spline = RectBivariateSpline(post_y[::-1], post_x, z[::-1, :], kx=3, ky=3, s=0)
        values = spline.ev(y, x)
        return cls(frame, n_nodes[0], e_nodes[0], h, values, description=dem.describe(),
                   voids_in_region=int(core_voids.sum()), posts_in_region=int(core_voids.size),
                   post_spacing_m=float(min(dem.post_spacing_m())))


def load_terrain(paths, frame: LocalFrame, n_range, e_range, spacing_m: float = 25.0,
                 voids: str = "fill") -> LocalTerrain:
    """Read elevation file(s) and resample them onto the local grid: ``read_dem`` + ``LocalTerrain.from_dem``."""
    return LocalTerrain.from_dem(read_dem(paths, voids=voids), frame, n_range, e_range, spacing_m=spacing_m)


def _pair(values, name: str) -> tuple[float, float]:
    try:
        lo, hi = values
    except (TypeError, ValueError):
        raise TerrainError(f"{name} must be a pair (min, max) in m, got {values!r}") from None
    return lo, hi


def _check_on_posts(dem: DemMosaic, frame: LocalFrame, x: np.ndarray, y: np.ndarray, region) -> None:
    west, south, east, north = dem.bounds
    tol_x, tol_y = 1e-9 * dem.res[0], 1e-9 * dem.res[1]
    outside = ~((x >= west - tol_x) & (x <= east + tol_x) & (y >= south - tol_y) & (y <= north + tol_y))
    if outside.any():
        i, j = np.argwhere(outside)[0]
        n = region[0] + (region[1] - region[0]) * i / max(x.shape[0] - 1, 1)
        e = region[2] + (region[3] - region[2]) * j / max(x.shape[1] - 1, 1)
        lat, lon = frame.to_geodetic(n, e)
        w, s, ea, no = dem.bounds_lonlat
        raise TerrainError(
            f"the requested region n ∈ [{region[0]:g}, {region[1]:g}] m, e ∈ [{region[2]:g}, {region[3]:g}] m "
            f"about ({frame.lat0_deg:.5f}°, {frame.lon0_deg:.5f}°) leaves the DEM {dem.describe()}: the point "
            f"(n={n:g}, e={e:g}) m = ({lat:.5f}°, {lon:.5f}°) is outside its posts, which cover lat "
            f"{s:.5f}…{no:.5f}°, lon {w:.5f}…{ea:.5f}° — add the neighbouring tile or shrink the region"
        )


def _window(dem: DemMosaic, x: np.ndarray, y: np.ndarray, margin: int = WINDOW_MARGIN_POSTS):
    """Row and column slices of the posts around native points x, y, with ``margin`` extra posts each side."""
    t = dem.transform
    col = (np.array([x.min(), x.max()]) - t.c) / t.a - 0.5
    row = (np.array([y.max(), y.min()]) - t.f) / t.e - 0.5
    c0 = max(int(math.floor(col[0] + 1e-9)) - margin, 0)
    c1 = min(int(math.ceil(col[1] - 1e-9)) + margin, dem.shape[1] - 1)
    r0 = max(int(math.floor(row[0] + 1e-9)) - margin, 0)
    r1 = min(int(math.ceil(row[1] - 1e-9)) + margin, dem.shape[0] - 1)
    return slice(r0, r1 + 1), slice(c0, c1 + 1)
