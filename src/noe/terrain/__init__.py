"""Terrain: elevation files → local NED terrain surface (elevation and gradient).

Conventions (see docs/architecture.md): local frame x north (``n``), y east (``e``) in
metres about a geodetic origin (:class:`LocalFrame`); elevation in metres
above MSL, positive up; angles in rad.  The flight code depends only on
:class:`TerrainSurface` (``elevation``, ``gradient``, ``bounds``,
``contains``), which real (:class:`LocalTerrain`) and synthetic surfaces
satisfy.

Choices, in one place:

* frame: pyproj azimuthal-equidistant projection about the origin on WGS84
  (:class:`LocalFrame`, error bounds in its docstring); vertical = height
  above MSL (curvature neglected in the vertical, as in the thesis);
* files: rasterio/GDAL for every format, ``.npz`` wrapped into an in-memory
  GeoTIFF (schema: :func:`npz_dataset`); tiles mosaicked with
  ``rasterio.merge``; voids filled with GDAL's fillnodata or refused;
* bounds of files and mosaics are *post-centre* bounds (DTED: whole degrees);
* interpolant: bicubic spline through the posts in the raster's native
  coordinates, sampled onto the local grid (25 m default), then the
  not-a-knot bicubic spline through the grid (values and exact gradient in
  vectorised numpy, :mod:`noe.terrain.spline`); no extrapolation.

Typical use::

    frame = LocalFrame(46.2024, -121.4909)
    terrain = load_terrain(["n46.dt0", "n45.dt0"], frame, (-5000, 5000), (-5000, 5000))
    h = terrain.elevation(n, e); dh_dn, dh_de = terrain.gradient(n, e)
"""

from noe.terrain.dem import (
                             EMBEDDED_DEMS,
                             VOID_POLICIES,
                             DemMosaic,
                             demo_dem_path,
                             embedded_dem_paths,
                             npz_dataset,
                             read_dem,
)
from noe.terrain.geodesy import LocalFrame
from noe.terrain.local import LocalTerrain, load_terrain
from noe.terrain.profile import TerrainProfile, terrain_profile
from noe.terrain.surface import TerrainSurface
from noe.terrain.synthetic import DEFAULT_BOUNDS, Flat, GaussianMountain, Ramp, SineHills, Wave

__all__ = [
    "DEFAULT_BOUNDS",
    "DemMosaic",
    "Flat",
    "GaussianMountain",
    "LocalFrame",
    "LocalTerrain",
    "Ramp",
    "SineHills",
    "TerrainProfile",
    "TerrainSurface",
    "VOID_POLICIES",
    "Wave",
    "demo_dem_path",
    "EMBEDDED_DEMS",
    "embedded_dem_paths",
    "load_terrain",
    "npz_dataset",
    "read_dem",
    "terrain_profile",
]
