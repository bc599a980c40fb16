"""Geodetic ↔ local NED horizontal coordinates (pyproj)."""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
import pyproj

from noe.errors import TerrainError

WGS84_LONLAT = pyproj.CRS.from_epsg(4326)


class LocalFrame:
    """The scenario's local horizontal frame: x north (n, m), y east (e, m) about a geodetic origin.

    Horizontal: the azimuthal-equidistant projection about the origin on the
    WGS84 ellipsoid (``+proj=aeqd``).  Distances and azimuths *from the origin*
    are exact geodesic ones; between two other points the scale error in the
    transverse direction is ≈ ρ²/(6R²) at distance ρ from the origin — 4·10⁻⁷
    at 10 km, 4·10⁻⁵ at 100 km (R ≈ 6371 km) — so straight-line distances in
    the frame match geodesics to far better than 0.1 % over a flight area.

    Vertical: *not* the tangent plane.  Altitude h = −d is height above MSL
    and terrain elevation is the DEM's height above MSL, so the earth's
    curvature is neglected in the vertical, as the thesis does: the local
    vertical tilts by ρ/R (0.09° at 10 km) and the tangent plane would drop
    ρ²/(2R) (7.8 m at 10 km) below the surface — neither enters the
    above-ground height, which is exact.  Horizontal distances are measured
    on the ellipsoid; at altitude h they are really longer by h/R (6·10⁻⁴ at
    3.7 km MSL).
    """

    def __init__(self, lat0_deg: float, lon0_deg: float):
        lat0, lon0 = float(lat0_deg), float(lon0_deg)
        if not (math.isfinite(lat0) and -90.0 < lat0 < 90.0):
            raise TerrainError(f"frame origin latitude must be in (-90, 90) degrees, got {lat0_deg!r}")
        if not (math.isfinite(lon0) and -180.0 <= lon0 <= 360.0):
            raise TerrainError(f"frame origin longitude must be in [-180, 360] degrees, got {lon0_deg!r}")
        self.lat0_deg = lat0
        self.lon0_deg = lon0
        self.crs = pyproj.CRS.from_proj4(
            f"+proj=aeqd +lat_0={lat0!r} +lon_0={lon0!r} +x_0=0 +y_0=0 +datum=WGS84 +units=m +no_defs"
        )
        self._fwd = pyproj.Transformer.from_crs(WGS84_LONLAT, self.crs, always_xy=True)

    def __repr__(self) -> str:
        return f"LocalFrame(lat0_deg={self.lat0_deg!r}, lon0_deg={self.lon0_deg!r})"

    def __eq__(self, other) -> bool:
        return isinstance(other, LocalFrame) and (self.lat0_deg, self.lon0_deg) == (other.lat0_deg, other.lon0_deg)

    def __hash__(self) -> int:
        return hash((self.lat0_deg, self.lon0_deg))

    def to_local(self, lat_deg, lon_deg):
        """Geodetic (lat, lon) in degrees (WGS84) → local (n, e) in m; scalars or arrays."""
        lat = np.asarray(lat_deg, dtype=float)
        lon = np.asarray(lon_deg, dtype=float)
        if not np.all(np.abs(lat) <= 90.0):
            raise TerrainError(f"latitudes must be finite and within ±90°, "
                               f"got {lat[~(np.abs(lat) <= 90.0)].ravel()[:3]}")
        if not np.all(np.isfinite(lon)):
            raise TerrainError("longitudes must be finite")
        e, n = self._fwd.transform(lon, lat)
        return _out(n, lat.ndim), _out(e, lat.ndim)

    def to_geodetic(self, n, e):
        """Local (n, e) in m → geodetic (lat, lon) in degrees (WGS84); scalars or arrays."""
        n = np.asarray(n, dtype=float)
        e = np.asarray(e, dtype=float)
        if not (np.all(np.isfinite(n)) and np.all(np.isfinite(e))):
            raise TerrainError("local coordinates (n, e) must be finite")
        lon, lat = self._fwd.transform(e, n, direction=pyproj.enums.TransformDirection.INVERSE)
        return _out(lat, n.ndim), _out(lon, n.ndim)

    def transformer_from(self, crs) -> pyproj.Transformer:
        """A pyproj Transformer from ``crs`` (GIS x/y order) to this frame's (e, n)."""
        return _transformer(pyproj.CRS.from_user_input(crs).to_wkt(), self.crs.to_wkt())

    def transformer_to(self, crs) -> pyproj.Transformer:
        """A pyproj Transformer from this frame's (e, n) to ``crs`` (x, y in that CRS's axis order as GIS x/y)."""
        return _transformer(self.crs.to_wkt(), pyproj.CRS.from_user_input(crs).to_wkt())


@lru_cache(maxsize=32)
def _transformer(src_wkt: str, dst_wkt: str) -> pyproj.Transformer:
    return pyproj.Transformer.from_crs(pyproj.CRS.from_wkt(src_wkt), pyproj.CRS.from_wkt(dst_wkt), always_xy=True)


def _out(values, ndim: int):
    values = np.asarray(values, dtype=float)
    return float(values) if ndim == 0 else values
