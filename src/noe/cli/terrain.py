"""``noe terrain``: look at elevation files — a summary, and a profile between two points.

Degrees appear only here, at the edge; the library works in m and rad.
Output files are written to a temporary name and renamed when complete, so an
error never leaves a half-written file behind.
"""

from __future__ import annotations

import contextlib
import csv
import json
import math
import os
import tempfile
from pathlib import Path

import click
import numpy as np

from noe.errors import ConfigError, TerrainError
from noe.terrain import VOID_POLICIES, LocalFrame, LocalTerrain, read_dem, terrain_profile

PROFILE_MAX_NODES = 4_000_000
"""Largest local grid `profile` builds (≈ 32 MB of spline coefficients); long paths get a coarser grid."""

_voids_option = click.option(
    "--voids", type=click.Choice(VOID_POLICIES), default="fill", show_default=True,
    help="fill void posts by interpolation from neighbours, or refuse files that have any",
)


@click.group()
def terrain() -> None:
    """Inspect elevation files (DTED, SRTM .hgt, GeoTIFF, .npz)."""


# --------------------------------------------------------------------------------------
# info
# --------------------------------------------------------------------------------------
def dem_summary(dem) -> dict:
    """The facts `info` reports, as plain JSON-ready values (bounds: post centres)."""
    lo, hi = dem.elevation_range()
    return {
        "files": list(dem.sources),
        "crs": dem.crs.to_string(),
        "geographic": dem.is_geographic,
        "bounds_lonlat": [round(v, 9) for v in dem.bounds_lonlat],
        "bounds_native": [round(v, 9) for v in dem.bounds],
        "bounds_convention": "post centres (first to last post; GDAL's pixel-is-area bounds are half a post beyond)",
        "shape": list(dem.shape),
        "post_spacing_m": [round(v, 4) for v in dem.post_spacing_m()],
        "min_m": lo,
        "max_m": hi,
        "voids": dem.voids_in_files,
        "voids_filled": dem.voids_filled,
        "voids_policy": dem.voids_policy,
        "covered_fraction": round(float(dem.covered.mean()), 6),
    }


@terrain.command(short_help="CRS, bounds, post spacing, elevations and voids of FILE(s).")
@click.argument("files", nargs=-1, required=True)
@click.option("--json", "as_json", is_flag=True, help="print one JSON object instead of text")
@_voids_option
def info(files, as_json, voids) -> None:
    """CRS, bounds, shape, post spacing, elevation range and voids of FILE(s), mosaicked together.

    Bounds are lon/lat (WGS84) of the post centres — for DTED the tile's whole
    degrees; GDAL's pixel-is-area bounds lie half a post beyond.  Post spacing
    is in metres at the mosaic centre; min/max are over real posts (after void
    handling; voids never appear as -32767).
    """
    s = dem_summary(read_dem(list(files), voids=voids))
    if as_json:
        click.echo(json.dumps(s))
        return
    w, so, e, n = s["bounds_lonlat"]
    sn, se = s["post_spacing_m"]
    lines = [
        ("files", "\n             ".join(s["files"])),
        ("CRS", f"{s['crs']} ({'geographic' if s['geographic'] else 'projected'})"),
        ("bounds", f"lon {w:.6f} … {e:.6f}°, lat {so:.6f} … {n:.6f}° (post centres)"),
        ("shape", f"{s['shape'][0]} rows × {s['shape'][1]} cols"
                  + ("" if s["covered_fraction"] == 1 else f" ({100 * s['covered_fraction']:.1f} % covered by tiles)")),
        ("post spacing", f"{sn:.1f} m north × {se:.1f} m east (at the centre)"),
        ("elevation", f"{s['min_m']:g} … {s['max_m']:g} m MSL (real posts)"),
        ("voids", f"{s['voids']} in the files" + (f", {s['voids_filled']} filled by interpolation"
                                                 if s["voids_filled"] else "")),
    ]
    for key, value in lines:
        click.echo(f"{key:<12} {value}")


# --------------------------------------------------------------------------------------
# profile
# --------------------------------------------------------------------------------------
def _latlon(text: str, flag: str) -> tuple[float, float]:
    try:
        lat, lon = (float(v) for v in text.split(","))
    except ValueError:
        raise ConfigError(f"{flag} must be LAT,LON in degrees (e.g. 46.2024,-121.4909), got {text!r}") from None
    if not (math.isfinite(lat) and math.isfinite(lon) and -90 < lat < 90 and -180 <= lon <= 360):
        raise ConfigError(f"{flag} {text!r}: latitude must be in (-90, 90) and longitude in [-180, 360] degrees")
    return lat, lon


@contextlib.contextmanager
def _atomic(path: str, what: str):
    """Yield a temporary path beside ``path``; rename it to ``path`` only if the block succeeds."""
    target = Path(path)
    if not target.parent.is_dir():
        raise ConfigError(f"{what} {path}: directory {str(target.parent)!r} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    try:
        yield tmp
        os.replace(tmp, target)
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


@terrain.command(short_help="Elevation and terrain flight-path angle from --from to --to.")
@click.argument("files", nargs=-1, required=True)
@click.option("--from", "start", required=True, metavar="LAT,LON", help="start point, degrees")
@click.option("--to", "end", required=True, metavar="LAT,LON", help="end point, degrees")
@click.option("--ds", type=float, default=25.0, show_default=True, help="sample spacing along the path, m")
@click.option("--spacing", type=float, default=None,
              help="local grid spacing, m [default: 25, coarser for paths whose box needs more than 4 M nodes]")
@click.option("--out", type=click.Path(dir_okay=False),
              help="write the figure; its suffix picks the format (.png, .pdf, .svg, .jpg, ...)")
@click.option("--csv", "csv_path", type=click.Path(dir_okay=False), help="write the samples (CSV)")
@_voids_option
def profile(files, start, end, ds, spacing, out, csv_path, voids) -> None:
    """Elevation and terrain flight-path angle along the geodesic from --from to --to over FILE(s)."""
    p0, p1 = _latlon(start, "--from"), _latlon(end, "--to")
    out_format = _figure_format(out) if out else None
    if not (math.isfinite(ds) and ds > 0):
        raise ConfigError(f"--ds must be a positive distance in m, got {ds}")
    dem = read_dem(list(files), voids=voids)
    for flag, (lat, lon) in (("--from", p0), ("--to", p1)):
        if not dem.contains_lonlat(lon, lat):
            w, s, e, n = dem.bounds_lonlat
            raise TerrainError(f"{flag} point ({lat:.5f}, {lon:.5f}) is not on {dem.describe()}, which covers "
                               f"lat {s:.5f}…{n:.5f}°, lon {w:.5f}…{e:.5f}°")
    # Frame at the start: straight lines through the origin of an azimuthal-equidistant
    # projection are geodesics, so the local straight line is the geodesic to the end.
    frame = LocalFrame(*p0)
    n1, e1 = frame.to_local(*p1)
    length = math.hypot(n1, e1)
    if length == 0:
        raise ConfigError(f"--from and --to are the same point {start}")
    h = _grid_spacing(spacing, abs(n1), abs(e1))
    pad = 2 * h
    n_range = (min(0.0, n1) - pad, max(0.0, n1) + pad)
    e_range = (min(0.0, e1) - pad, max(0.0, e1) + pad)
    surface = LocalTerrain.from_dem(dem, frame, n_range, e_range, spacing_m=h)
    prof = terrain_profile(surface, [[0.0, 0.0], [n1, e1]], ds)
    lat, lon = frame.to_geodetic(prof.n_m, prof.e_m)
    if csv_path:
        with _atomic(csv_path, "--csv") as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.writer(fh)
            writer.writerow(["s_m", "lat_deg", "lon_deg", "n_m", "e_m", "elevation_m", "slope", "fpa_deg"])
            for row in zip(prof.s_m, lat, lon, prof.n_m, prof.e_m, prof.elevation_m, prof.slope,
                           np.degrees(prof.fpa_rad)):
                writer.writerow([f"{row[0]:.3f}", f"{row[1]:.7f}", f"{row[2]:.7f}", f"{row[3]:.3f}", f"{row[4]:.3f}",
                                 f"{row[5]:.3f}", f"{row[6]:.6f}", f"{row[7]:.4f}"])
    if out:
        fig = profile_figure(prof, p0, p1, dem.describe())
        with _atomic(out, "--out") as tmp:
            fig.savefig(tmp, format=out_format, dpi=120)
    k = prof.argmax_abs_fpa
    click.echo(f"length {prof.length_m / 1000:.3f} km ({prof.s_m.size} samples every {ds:g} m, grid {h:g} m)")
    click.echo(f"max |terrain flight-path angle| {math.degrees(prof.max_abs_fpa_rad):.2f}° at s = "
               f"{prof.s_m[k] / 1000:.3f} km ({lat[k]:.5f}, {lon[k]:.5f})")
    click.echo(f"elevation {prof.elevation_m.min():.1f} … {prof.elevation_m.max():.1f} m MSL")
    for label, path in (("figure", out), ("samples", csv_path)):
        if path:
            click.echo(f"{label} written to {path}")


def _figure_format(path: str) -> str:
    """The image format matplotlib writes for ``path``'s suffix (ConfigError for one it cannot write;
    .pgf is left out: it needs a LaTeX installation)."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = set(FigureCanvasBase.get_supported_filetypes()) - {"pgf"}
    suffix = Path(path).suffix.lower().lstrip(".")
    if suffix not in formats:
        raise ConfigError(f"--out {path}: the suffix names the figure format; use one of "
                          f"{', '.join('.' + f for f in sorted(formats))}")
    return suffix


def _grid_spacing(spacing, dn: float, de: float) -> float:
    if spacing is not None:
        if not (math.isfinite(spacing) and spacing > 0):
            raise ConfigError(f"--spacing must be a positive distance in m, got {spacing}")
        return float(spacing)
    h = 25.0
    nodes = lambda h: (dn / h + 5) * (de / h + 5)  # noqa: E731 — nodes of the padded box at spacing h
    while nodes(h) > PROFILE_MAX_NODES:
        h *= 1.25
    return float(math.ceil(h))


def profile_figure(prof, p0, p1, source: str):
    """Two panels over distance (km): elevation (m MSL) and terrain flight-path angle (deg)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9, 6), layout="constrained")
    FigureCanvasAgg(fig)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=[3, 2])
    s_km = prof.s_m / 1000.0
    h = prof.elevation_m
    base = h.min() - 0.05 * max(h.max() - h.min(), 1.0)
    top.fill_between(s_km, base, h, color="#b39b72", alpha=0.6, lw=0)
    top.plot(s_km, h, color="#5c4a2e", lw=1.2)
    top.set_ylim(bottom=base)
    top.set_ylabel("elevation (m MSL)")
    top.grid(alpha=0.3)
    fpa = np.degrees(prof.fpa_rad)
    k = prof.argmax_abs_fpa
    bottom.axhline(0, color="0.5", lw=0.8)
    bottom.fill_between(s_km, 0, fpa, where=fpa >= 0, color="#c0504d", alpha=0.35, lw=0, label="climb")
    bottom.fill_between(s_km, 0, fpa, where=fpa < 0, color="#4f81bd", alpha=0.35, lw=0, label="descent")
    bottom.plot(s_km, fpa, color="0.2", lw=0.9)
    bottom.plot(s_km[k], fpa[k], "o", color="black", ms=4)
    bottom.annotate(f"max |γ| = {abs(fpa[k]):.1f}°", (s_km[k], fpa[k]), textcoords="offset points",
                    xytext=(6, 6 if fpa[k] >= 0 else -14), fontsize=9)
    bottom.margins(y=0.25)
    bottom.set_ylabel("terrain flight-path angle (deg)")
    bottom.set_xlabel("distance along the path (km)")
    bottom.grid(alpha=0.3)
    bottom.legend(loc="upper right", fontsize=8, frameon=False)
    bottom.set_xlim(0, s_km[-1])
    fig.suptitle(f"({p0[0]:.4f}°, {p0[1]:.4f}°) → ({p1[0]:.4f}°, {p1[1]:.4f}°): {prof.length_m / 1000:.2f} km, "
                 f"max |γ| {abs(fpa[k]):.1f}°\n{Path(source).name}", fontsize=10)
    return fig
