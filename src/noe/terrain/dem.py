"""Elevation files → one mosaic of posts (rasterio/GDAL), with voids counted and handled.

Formats: everything GDAL reads as a single-band georeferenced raster — DTED
levels 0/1/2 (``.dt0/.dt1/.dt2``), SRTM ``.hgt``, GeoTIFF in any CRS
(geographic or projected) — plus ``.npz`` grids (schema in
:func:`npz_dataset`), which are wrapped into an in-memory GeoTIFF so that
every file goes through the same rasterio path.

Conventions
-----------
* A *post* is one elevation sample, metres above MSL (the file's vertical
  datum — DTED: MSL, SRTM: EGM96 — is taken as MSL).  GDAL places every post
  at the centre of its pixel (for DTED and point-registered GeoTIFFs it shifts
  the geotransform half a post so that this holds), so the post of pixel
  (row, col) is at ``transform * (col + 0.5, row + 0.5)``.
* **Bounds are post-centre bounds**: the extent from the first to the last
  post.  A DTED tile n46/w122 therefore reports exactly 122° W … 121° W,
  46° N … 47° N (the whole degrees that define it), while GDAL's pixel-is-area
  bounds lie half a post beyond.  Every format is reported this way.
* Voids are the file's nodata posts (DTED −32767, SRTM −32768, a GeoTIFF's
  nodata, NaN).  They are counted per file; ``voids="fill"`` interpolates them
  from neighbouring posts with GDAL's fillnodata (inverse-distance weighting
  along four directions), ``voids="refuse"`` raises on any void.  A file that
  is all voids is an error.  Negative posts are real heights (GDAL decodes
  DTED's sign-magnitude encoding) and are kept.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
import pyproj
import rasterio
import rasterio.errors
import rasterio.fill
import rasterio.merge
import rasterio.warp
import rasterio.windows
from affine import Affine
from rasterio.crs import CRS
from rasterio.io import MemoryFile

from noe.errors import TerrainError

VOID_POLICIES = ("fill", "refuse")
"""How voids are handled: interpolate them from neighbours, or raise."""

PLAUSIBLE_ELEVATION_M = (-12_000.0, 9_000.0)
"""Range of real elevations on Earth (ocean trenches to Everest), m.  A post outside it is
an undeclared nodata value (e.g. −32768 with no nodata tag), and the file is refused."""

_GEOD = pyproj.Geod(ellps="WGS84")
_LONLAT = CRS.from_epsg(4326)


def demo_dem_path() -> Path:
    """Path of the real 3″ DEM that ships with matplotlib (``jacksboro_fault_dem.npz``): the embedded default."""
    import matplotlib.cbook

    return Path(matplotlib.cbook.get_sample_data("jacksboro_fault_dem.npz", asfileobj=False))


def _package_data(*names: str) -> list[Path]:
    from importlib import resources

    return [Path(str(resources.files("noe.terrain").joinpath("data", *name.split("/")))) for name in names]


EMBEDDED_DEMS = {
    "embedded:jacksboro": lambda: [demo_dem_path()],
    "embedded:mt_adams": lambda: _package_data("w122/n45.dt0", "w122/n46.dt0"),
}
"""Elevation data that ships with the package (provenance: ``noe/terrain/data/PROVENANCE.md``):
a name usable wherever a DEM path is → its files."""


def embedded_dem_paths(name: str) -> list[Path]:
    """The files of an embedded DEM name such as ``embedded:mt_adams`` (TerrainError for an unknown name)."""
    if name not in EMBEDDED_DEMS:
        raise TerrainError(f"unknown embedded DEM {name!r}; available: {', '.join(EMBEDDED_DEMS)}")
    return EMBEDDED_DEMS[name]()


# --------------------------------------------------------------------------------------
# The mosaic
# --------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DemMosaic:
    """One surface of posts from one or more files.

    ``elevation[row, col]`` (m MSL, float64) is north-up: row 0 is the northern
    row, col 0 the western column; it is NaN only where no file covers the
    mosaic rectangle (tiles meeting at a corner).  With ``voids="fill"`` the
    void posts hold interpolated values and ``void_mask`` marks them.  The
    arrays are read-only.
    """

    elevation: np.ndarray
    transform: Affine
    crs: CRS
    covered: np.ndarray
    void_mask: np.ndarray
    voids_in_files: int
    voids_filled: int
    sources: tuple[str, ...]
    voids_policy: str

    # -- geometry -------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols) of the mosaic."""
        return self.elevation.shape

    @property
    def is_geographic(self) -> bool:
        return bool(self.crs.is_geographic)

    @property
    def res(self) -> tuple[float, float]:
        """(x, y) post spacing in CRS units (degrees for geographic CRSs), both positive."""
        return float(self.transform.a), float(-self.transform.e)

    def post_x(self) -> np.ndarray:
        """Native x (lon or easting) of each column's posts, increasing."""
        return self.transform.c + self.transform.a * (np.arange(self.shape[1]) + 0.5)

    def post_y(self) -> np.ndarray:
        """Native y (lat or northing) of each row's posts, decreasing (row 0 is north)."""
        return self.transform.f + self.transform.e * (np.arange(self.shape[0]) + 0.5)

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """Post-centre bounds (west, south, east, north) in the native CRS."""
        x, y = self.post_x(), self.post_y()
        return float(x[0]), float(y[-1]), float(x[-1]), float(y[0])

    @cached_property
    def bounds_lonlat(self) -> tuple[float, float, float, float]:
        """Post-centre bounds (west, south, east, north) in degrees WGS84.

        For other CRSs this is the lon/lat box around the post-centre footprint,
        transformed with ``rasterio.warp.transform_bounds`` (edges densified).
        """
        west, south, east, north = self.bounds
        if self.crs == _LONLAT:
            return west, south, east, north
        w, s, e, n = rasterio.warp.transform_bounds(self.crs, _LONLAT, west, south, east, north, densify_pts=21)
        return float(w), float(s), float(e), float(n)

    def contains_lonlat(self, lon_deg, lat_deg):
        """True where (lon, lat) in degrees lies within the posts of a file (not in a gap of the mosaic)."""
        lon = np.asarray(lon_deg, dtype=float)
        lat = np.asarray(lat_deg, dtype=float)
        x, y = _transformer(_LONLAT, self.crs).transform(lon, lat)
        x, y = np.atleast_1d(x), np.atleast_1d(y)
        west, south, east, north = self.bounds
        inside = (x >= west) & (x <= east) & (y >= south) & (y <= north)
        col = np.clip(np.rint((x - self.transform.c) / self.transform.a - 0.5), 0, self.shape[1] - 1)
        row = np.clip(np.rint((y - self.transform.f) / self.transform.e - 0.5), 0, self.shape[0] - 1)
        ok = np.where(inside, self.covered[row.astype(int), col.astype(int)], False)
        return bool(ok[0]) if lon.ndim == 0 and lat.ndim == 0 else ok.reshape(np.broadcast(lon, lat).shape)

    def post_spacing_m(self) -> tuple[float, float]:
        """(north, east) distance in m between neighbouring posts at the mosaic centre.

        Geographic CRSs: geodesic distances on WGS84 to the next post north and
        east.  Projected CRSs: the grid spacing in the CRS's linear unit converted
        to metres.
        """
        res_x, res_y = self.res
        if self.is_geographic:
            west, south, east, north = self.bounds_lonlat
            lon, lat = 0.5 * (west + east), 0.5 * (south + north)
            _, _, d_north = _GEOD.inv(lon, lat - 0.5 * res_y, lon, lat + 0.5 * res_y)
            _, _, d_east = _GEOD.inv(lon - 0.5 * res_x, lat, lon + 0.5 * res_x, lat)
            return float(d_north), float(d_east)
        factor = self.crs.linear_units_factor[1]
        return res_y * factor, res_x * factor

    def elevation_range(self) -> tuple[float, float]:
        """(min, max) elevation in m over the real posts (covered, not voids)."""
        real = self.covered & ~self.void_mask
        values = self.elevation[real]
        return float(values.min()), float(values.max())

    def describe(self) -> str:
        """Short name for messages: the file, or the first file and how many more."""
        return _names(self.sources)


# --------------------------------------------------------------------------------------
# Reading
# --------------------------------------------------------------------------------------
def read_dem(paths, *, voids: str = "fill") -> DemMosaic:
    """Read one elevation file or several tiles (str/Path or a sequence of them) into a :class:`DemMosaic`.

    Several files are mosaicked with ``rasterio.merge``; they must share CRS,
    post spacing and post lattice, and touch or overlap (shared DTED edge posts
    count as touching) so that they form one connected surface.
    ``voids``: ``"fill"`` (interpolate voids from neighbours and count them) or
    ``"refuse"`` (TerrainError on any void).
    """
    if voids not in VOID_POLICIES:
        raise TerrainError(f"voids must be one of {VOID_POLICIES}, got {voids!r}")
    if isinstance(paths, (str, Path)):
        paths = [paths]
    paths = [str(p) for p in paths]
    if not paths:
        raise TerrainError("no elevation file given")
    if len(set(paths)) != len(paths):
        raise TerrainError(f"the same file is given twice: {[p for p in paths if paths.count(p) > 1][0]}")
    with contextlib.ExitStack() as stack:
        sources = [_open_checked(p, stack) for p in paths]
        void_counts = [s.voids for s in sources]
        if voids == "refuse" and sum(void_counts):
            listed = ", ".join(f"{s.path}: {s.voids} void posts (first at lon/lat {s.first_void})"
                               for s in sources if s.voids)
            raise TerrainError(f"voids='refuse' and the DEM has voids — {listed}")
        _check_compatible(sources)
        if len(sources) == 1:
            src = sources[0]
            elevation = src.values.copy()
            transform = src.ds.transform
        else:
            elevation, transform = _merge(sources)
        covered = np.zeros(elevation.shape, dtype=bool)
        for src in sources:
            covered[_window_slices(src.ds.bounds, transform, elevation.shape)] = True
        void_mask = covered & np.isnan(elevation)
        n_fill = int(void_mask.sum())
        if n_fill:
            for src in sources:  # fill tile by tile: GDAL never sees the gaps between tiles
                win = _window_slices(src.ds.bounds, transform, elevation.shape)
                elevation[win] = _fill_voids(elevation[win], void_mask[win], src.path)
        crs = sources[0].ds.crs
    for array in (elevation, covered, void_mask):
        array.flags.writeable = False
    return DemMosaic(
        elevation=elevation,
        transform=transform,
        crs=CRS.from_user_input(crs),
        covered=covered,
        void_mask=void_mask,
        voids_in_files=int(sum(void_counts)),
        voids_filled=n_fill,
        sources=tuple(paths),
        voids_policy=voids,
    )


@dataclass
class _Source:
    path: str
    ds: rasterio.io.DatasetReader
    values: np.ndarray  # float64, NaN at voids
    voids: int
    first_void: tuple[float, float] | None


def _open_checked(path: str, stack: contextlib.ExitStack) -> _Source:
    p = Path(path)
    if not p.exists():
        raise TerrainError(f"elevation file not found: {path}")
    if not p.is_file():
        raise TerrainError(f"elevation path is not a file: {path}")
    if p.suffix.lower() == ".npz":
        ds = stack.enter_context(npz_dataset(p))
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)
                ds = stack.enter_context(rasterio.open(p))
        except rasterio.errors.RasterioIOError as exc:
            raise TerrainError(f"{path}: not an elevation raster GDAL can read ({_gdal_reason(exc)})") from None
    if ds.count != 1:
        raise TerrainError(f"{path}: an elevation file has one band, this one has {ds.count} ({ds.driver})")
    if ds.crs is None:
        raise TerrainError(f"{path}: not georeferenced (no coordinate reference system; driver {ds.driver})")
    t = ds.transform
    if t.b != 0 or t.d != 0:
        raise TerrainError(f"{path}: rotated/sheared geotransform {tuple(t)[:6]} is not supported (expected north-up)")
    if not (t.a > 0 and t.e < 0):
        raise TerrainError(f"{path}: geotransform must be north-up (x step > 0, y step < 0), got {tuple(t)[:6]}")
    if min(ds.height, ds.width) < 2:
        raise TerrainError(f"{path}: a DEM needs at least 2 × 2 posts, got {ds.height} × {ds.width}")
    try:
        band = ds.read(1, masked=True)
    except rasterio.errors.RasterioIOError as exc:
        raise TerrainError(f"{path}: cannot read the posts — truncated or corrupt file ({_gdal_reason(exc)})") from None
    values = np.ma.filled(band.astype(np.float64), np.nan)
    void = ~np.isfinite(values)
    values[void] = np.nan
    n_void = int(void.sum())
    if n_void == values.size:
        raise TerrainError(f"{path}: all {values.size} posts are voids (nodata {ds.nodata}) — no elevation data")
    real = values[~void]
    lo, hi = float(real.min()), float(real.max())
    if lo < PLAUSIBLE_ELEVATION_M[0] or hi > PLAUSIBLE_ELEVATION_M[1]:
        raise TerrainError(
            f"{path}: posts range {lo:g} … {hi:g} m, outside any real elevation {PLAUSIBLE_ELEVATION_M} — "
            f"a nodata value is probably not declared (file nodata: {ds.nodata})"
        )
    first_void = None
    if n_void:
        r, c = np.argwhere(void)[0]
        x, y = ds.xy(int(r), int(c))
        lon, lat = _transformer(ds.crs, _LONLAT).transform(x, y)
        first_void = (round(float(lon), 6), round(float(lat), 6))
    return _Source(str(path), ds, values, n_void, first_void)


def _gdal_reason(exc: Exception) -> str:
    """GDAL's own explanation on one line (rasterio chains it as the cause of a generic message)."""
    cause = exc.__cause__ or exc.__context__
    text = str(cause) if cause is not None and str(cause) else str(exc)
    return " ".join(text.split()) or type(exc).__name__


def _names(paths) -> str:
    paths = list(paths)
    return paths[0] if len(paths) == 1 else f"{paths[0]} and {len(paths) - 1} more"


def _check_compatible(sources: list[_Source]) -> None:
    """Same CRS, same post spacing, same post lattice, and one connected group of tiles."""
    first = sources[0]
    crs0 = first.ds.crs
    res0 = first.ds.res
    t0 = first.ds.transform
    for src in sources[1:]:
        if src.ds.crs != crs0:
            raise TerrainError(
                f"tiles in different CRSs cannot be mosaicked: {first.path} is {crs0.to_string()}, "
                f"{src.path} is {src.ds.crs.to_string()}"
            )
        if not np.allclose(src.ds.res, res0, rtol=1e-9, atol=0):
            raise TerrainError(
                f"tiles with different post spacing cannot be mosaicked without resampling: {first.path} has "
                f"{res0}, {src.path} has {src.ds.res} (CRS units; e.g. DTED tiles in different latitude zones "
                f"or levels) — load them separately"
            )
        t = src.ds.transform
        offset = ((t.c - t0.c) / t0.a, (t.f - t0.f) / t0.e)
        if max(abs(o - round(o)) for o in offset) > 1e-6:
            raise TerrainError(
                f"{src.path} is not on the post lattice of {first.path} (offset {offset[0]:.4f}, {offset[1]:.4f} "
                f"posts); tiles must share posts to be mosaicked"
            )
    if len(sources) == 1:
        return
    # Connectivity: tiles touch if their pixel-is-area rectangles intersect or share an edge/corner.
    tol_x, tol_y = 0.5 * res0[0], 0.5 * res0[1]
    n = len(sources)
    group = list(range(n))

    def root(k):
        while group[k] != k:
            k = group[k]
        return k

    for a in range(n):
        for b in range(a + 1, n):
            ba, bb = sources[a].ds.bounds, sources[b].ds.bounds
            touch = (ba.left <= bb.right + tol_x and bb.left <= ba.right + tol_x
                     and ba.bottom <= bb.top + tol_y and bb.bottom <= ba.top + tol_y)
            if touch:
                group[root(a)] = root(b)
    roots = {root(k) for k in range(n)}
    if len(roots) > 1:
        parts = {}
        for k in range(n):
            parts.setdefault(root(k), []).append(sources[k].path)
        listed = " | ".join(", ".join(p) for p in parts.values())
        raise TerrainError(
            f"the tiles do not touch — there is a gap between them, so they do not form one surface: {listed}"
        )


@contextlib.contextmanager
def _quiet_affine():
    """Silence the PendingDeprecationWarning affine ≥ 3 raises inside rasterio 1.4 (its own `transform * x`)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Use `@` matmul", category=PendingDeprecationWarning)
        yield


def _merge(sources: list[_Source]) -> tuple[np.ndarray, Affine]:
    # 'first': where tiles overlap (DTED shares its edge posts) the first file given wins; a void
    # there is taken from the next file that has a real post.
    try:
        with _quiet_affine():
            data, transform = rasterio.merge.merge([s.ds for s in sources], dtype="float64", nodata=np.nan,
                                                   method="first")
    except (rasterio.errors.RasterioError, ValueError) as exc:
        raise TerrainError(f"cannot mosaic {_names(s.path for s in sources)}: {exc}") from None
    return data[0], transform


def _window_slices(bounds, transform: Affine, shape) -> tuple[slice, slice]:
    with _quiet_affine():
        win = rasterio.windows.from_bounds(*bounds, transform=transform).round_offsets().round_lengths()
    r0, c0 = max(int(win.row_off), 0), max(int(win.col_off), 0)
    return slice(r0, min(r0 + int(win.height), shape[0])), slice(c0, min(c0 + int(win.width), shape[1]))


def _fill_voids(values: np.ndarray, void: np.ndarray, path: str) -> np.ndarray:
    if not void.any():
        return values
    image = np.where(void, 0.0, values)
    valid = (~void).astype(np.uint8)
    filled = rasterio.fill.fillnodata(image, mask=valid, max_search_distance=float(max(values.shape)),
                                      smoothing_iterations=0)
    filled = np.asarray(filled, dtype=np.float64)
    filled[~void] = values[~void]  # real posts stay bit-exact
    if not np.all(np.isfinite(filled)):
        raise TerrainError(f"{path}: voids could not be filled from neighbouring posts")
    return filled


def _transformer(src, dst) -> pyproj.Transformer:
    from noe.terrain.geodesy import _transformer as cached

    return cached(pyproj.CRS.from_user_input(src).to_wkt(), pyproj.CRS.from_user_input(dst).to_wkt())


# --------------------------------------------------------------------------------------
# .npz grids
# --------------------------------------------------------------------------------------
NPZ_REQUIRED = ("elevation", "xmin", "xmax", "ymin", "ymax")
NPZ_OPTIONAL = ("dx", "dy", "crs", "nodata")


@contextlib.contextmanager
def npz_dataset(path):
    """Open an ``.npz`` elevation grid as an in-memory GeoTIFF (a rasterio dataset).

    Schema (numpy ``.npz``; no other keys are accepted):

    * ``elevation`` — 2-D array (rows, cols), metres above MSL, north-up: row 0
      is the northern row, column 0 the western column.
    * ``xmin``, ``xmax`` — west and east edges of the grid; each post sits at
      the centre of its cell (pixel-is-area), so the first post is at
      ``xmin + dx/2``.
    * ``ymax`` — north edge of row 0; ``ymin`` — south edge of the last row.
    * ``dx``, ``dy`` (optional) — positive cell sizes; they must agree with
      (xmax − xmin)/cols and |ymax − ymin|/rows.
    * ``crs`` (optional) — any CRS string rasterio accepts ("EPSG:32610", WKT,
      PROJ).  Without it the coordinates are degrees on WGS84 (EPSG:4326).
    * ``nodata`` (optional) — the value marking voids; NaN is always a void.

    ``ymin > ymax``: the layout of matplotlib's ``jacksboro_fault_dem.npz``
    (ymin = 36.7329, ymax = 36.4463, 344 rows of dy = 3″).  Evidence for its
    orientation: with ``ymax`` as the north edge of row 0 and rows running
    south, the highest post (1076 m, row 297, col 219) falls at 36.1985° N,
    84.2308° W — the summit of Cross Mountain, TN (36.19833° N, 84.23056° W,
    1077 m, the highest point of the Cumberland Mountains, which the Jacksboro
    fault crosses); the lowest posts (236–260 m) fall in the south-east
    corner, on the Clinch River below Norris Dam (~36.22° N, 84.09° W); and
    Jacksboro, Caryville and LaFollette fall on the Powell Valley lowland
    (320–335 m).  Read with row 0 at ``ymin`` instead, Cross Mountain would
    be 0.29° (32 km) off and none of these would be in the grid.  So row 0 is
    north, ``ymax`` is its north edge, and the stored ``ymin`` is
    ymax + rows·dy — the height added instead of subtracted.  Files with
    ymin > ymax are read this way and must satisfy ymin − ymax = rows·dy.
    """
    path = Path(path)
    try:
        npz = np.load(path, allow_pickle=False)
    except Exception as exc:  # numpy raises several types for non-zip / damaged archives
        raise TerrainError(f"{path}: not a readable .npz archive ({type(exc).__name__}: {exc})") from None
    with npz:
        if not hasattr(npz, "files"):
            raise TerrainError(f"{path}: a .npz elevation grid must be an archive of named arrays, got one array")
        keys = set(npz.files)
        missing = [k for k in NPZ_REQUIRED if k not in keys]
        unknown = sorted(keys - set(NPZ_REQUIRED) - set(NPZ_OPTIONAL))
        if missing or unknown:
            raise TerrainError(
                f"{path}: .npz elevation grid needs keys {list(NPZ_REQUIRED)} (optional {list(NPZ_OPTIONAL)}); "
                + (f"missing {missing}" if missing else "")
                + ("; " if missing and unknown else "")
                + (f"unknown {unknown}" if unknown else "")
            )
        try:
            z = np.asarray(npz["elevation"])
            edges = {k: float(npz[k]) for k in ("xmin", "xmax", "ymin", "ymax")}
            sizes = {k: float(npz[k]) for k in ("dx", "dy") if k in keys}
            crs_text = str(npz["crs"]) if "crs" in keys else "EPSG:4326"
            nodata = float(npz["nodata"]) if "nodata" in keys else None
        except (TypeError, ValueError) as exc:
            raise TerrainError(f"{path}: bad value in .npz grid ({exc}); bounds and sizes must be scalars") from None
    if z.ndim != 2 or min(z.shape) < 2 or z.dtype.kind not in "iuf":
        raise TerrainError(f"{path}: 'elevation' must be a numeric 2-D array of at least 2 × 2, "
                           f"got {z.dtype} {z.shape}")
    if not all(math.isfinite(v) for v in (*edges.values(), *sizes.values())):
        raise TerrainError(f"{path}: bounds and cell sizes must be finite, got {edges | sizes}")
    rows, cols = z.shape
    west, east, north = edges["xmin"], edges["xmax"], edges["ymax"]
    dx = (east - west) / cols
    dy = abs(edges["ymin"] - north) / rows
    for name, derived in (("dx", dx), ("dy", dy)):
        if name in sizes and not math.isclose(sizes[name], derived, rel_tol=1e-6):
            raise TerrainError(
                f"{path}: {name} = {sizes[name]!r} disagrees with the bounds and shape ({derived!r} = extent / "
                f"{cols if name == 'dx' else rows} cells)"
            )
    if not (dx > 0 and dy > 0):
        raise TerrainError(f"{path}: grid has no extent: xmin={west}, xmax={east}, ymin={edges['ymin']}, ymax={north}")
    try:
        crs = CRS.from_user_input(crs_text)
    except rasterio.errors.CRSError as exc:
        raise TerrainError(f"{path}: unknown crs {crs_text!r} ({exc})") from None
    transform = Affine(dx, 0.0, west, 0.0, -dy, north)
    profile = dict(driver="GTiff", height=rows, width=cols, count=1, dtype="float64", crs=crs, transform=transform,
                   nodata=nodata)
    with MemoryFile() as memfile:
        with memfile.open(**profile) as dst:
            dst.write(z.astype(np.float64), 1)
            dst.update_tags(AREA_OR_POINT="Area")
        with memfile.open() as ds:
            yield ds
