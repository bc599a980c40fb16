"""Figures of one flight, drawn from a :class:`~noe.sim.result.RunResult`.

Every ``*_plot``/profile function takes matplotlib axes and a result and only
draws: the numbers come from the result, from :mod:`noe.sim.metrics`
(tracking and cross-track errors, timing statistics) and from the result's own
properties (``h``, ``agl``).  Nothing here integrates, linearises or re-runs
anything; the only geometry is where the flown track passes the obstacles
(for the profiles) and the map projection of the ground track.  SI inside;
degrees and g appear only on the axes.

The figures are built with the object-oriented :class:`matplotlib.figure.Figure`
API and rendered by the Agg canvas, so no pyplot state and no display is
involved.  Artists that tests (or anyone) may want to find again carry a
``gid`` (``"flown"``, ``"reference"``, ``"floor"``, ``"u_min"``, ``"cylinder"``,
``"wire"``, ...).

Obstacles: the functions that draw them take them as an argument, the placed
:class:`noe.obstacles.Cylinder`/:class:`noe.obstacles.Wire` items of the
flight's world; :func:`flight_figures` and :func:`save_flight_figures` default
to the run's own (``RunResult.obstacles``, saved as ``obstacles.json``).

Layout: legends sit outside the axes (right of them, or below the map), and the
end status is written above the altitude profile, wrapped to the axes' width,
so neither covers the data nor shrinks the axes.
"""

from __future__ import annotations

import math
import os
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, Sequence

import matplotlib.patheffects as pe
import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LightSource, ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Polygon, Rectangle
from matplotlib.ticker import Formatter, LogFormatter, MaxNLocator

from noe.control.mpc import TRACKED_OUTPUTS
from noe.control.qp import QPStatus
from noe.errors import ConfigError
from noe.obstacles import Cylinder, Wire
from noe.sim.metrics import cross_track, stats, tracking_errors
from noe.terrain.geodesy import LocalFrame
from noe.units import mps_to_kts
from noe.vehicle import Control, HelicopterParams, State

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from noe.sim.result import RunResult

__all__ = [
    "FIGURE_FILES",
    "agl_profile",
    "altitude_profile",
    "ground_track",
    "tracking_errors_plot",
    "controls_plot",
    "control_display",
    "mpc_timing_plot",
    "summary_figure",
    "flight_figures",
    "save_flight_figures",
]

FIGURE_FILES = ("altitude.png", "ground_track.png", "tracking_errors.png", "controls.png", "mpc_timing.png")
"""Files written by :func:`save_flight_figures` (plus ``summary.png`` when asked); ``altitude.png``
holds the altitude profile above the AGL profile."""

DPI = 120
LOG_SPREAD = 30.0
"""Timing axes switch to a log scale when max/min of the plotted times exceeds this."""
TERRAIN_GRID_MAX = 400
"""Terrain posts sampled along the longer side of the displayed region."""
MAP_MIN_RATIO = 0.6
"""The ground-track view's narrow side is padded to at least this fraction of its long side (m/m), so that
a north–south or east–west flight is not drawn as a strip."""
NEAR_TRACK_M = 50.0
"""Cylinders whose surface passes within this horizontal distance (m) of the flown track are drawn on the
profiles; wires are drawn where the track crosses them."""
ZOOM_BELOW = 0.02
"""The ground track adds a zoomed inset on the cylinders near the track when their diameter is below this
fraction of the map's long side (they would be dots)."""
CIRCLE_VERTICES = 72
"""Vertices of a circle (capture radius, cylinder) drawn as a polygon through the map projection."""
MIN_ERROR_SPAN = {"n": 0.5, "e": 0.5, "h": 0.5, "psi": 0.5}
"""Smallest half-span of each tracking-error axis (m, m, m, deg): errors below it are drawn flat on this
scale, with a note of their largest value, instead of autoscaling rounding noise (1e-12°) to full height."""

OUT = {name: i for i, name in enumerate(TRACKED_OUTPUTS)}
"""Column of each tracked output in ``result.ref`` and in ``tracking_errors`` ([n, e, h, ψ])."""

COLOR = {
    "flown": "C0",
    "reference": "C1",
    "floor": "C3",
    "terrain": "#8c6d46",
    "map": "0.25",
    "fused": "#2a9d8f",
    "limit": "0.35",
    "ok": "#1a7f37",
    "bad": "#cf222e",
    "cylinder": "#0b5d1e",
    "wire": "#6a1b9a",
    "outside": "0.88",
}


class TerrainLike(Protocol):
    """What :func:`ground_track` needs from a terrain surface (a ``.frame`` LocalFrame is used when present)."""

    @property
    def bounds(self) -> tuple[float, float, float, float]: ...  # (n_min, n_max, e_min, e_max), m

    def elevation(self, n, e): ...  # m MSL, vectorised


# --------------------------------------------------------------------------- helpers


def _check_axes(axes, count: int, name: str) -> list:
    flat = list(np.ravel(np.asarray(axes, dtype=object)))
    if len(flat) != count:
        raise ConfigError(f"{name} needs {count} axes, got {len(flat)}")
    return flat


def _status_color(result: RunResult) -> str:
    return COLOR["ok"] if result.status.ok else COLOR["bad"]


def _wrap(text: str, ax: Axes, fraction: float, fontsize: str = "small") -> str:
    """``text`` wrapped to about ``fraction`` of the width of ``ax``.

    The width is the axes' position before any layout, in inches, and a glyph is taken as 0.55 em wide
    (DejaVu Sans averages ≈ 0.52 em on prose), so the wrapped text fits inside that fraction.
    """
    from matplotlib.font_manager import FontProperties

    width_in = ax.get_position().width * ax.figure.get_figwidth() * fraction
    size_pt = FontProperties(size=fontsize).get_size_in_points()
    chars = max(int(width_in * 72.0 / (0.55 * size_pt)), 20)
    return "\n".join(textwrap.wrap(text, chars, break_long_words=True)) or text


def _status_title(ax: Axes, result: RunResult) -> None:
    """The end status and its message as the axes' right-hand title, wrapped to half the axes' width."""
    text = ax.set_title(_wrap(f"{result.status.value}: {result.message}", ax, 0.5), loc="right",
                        fontsize="small", color=_status_color(result))
    text.set_gid("status")


def _legend_outside(ax: Axes, **kwargs) -> None:
    """A legend to the right of the axes (constrained layout makes room for it), never over the data."""
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize="small",
              framealpha=0.9, **kwargs)


def _distance_flown(result: RunResult) -> np.ndarray:
    """Cumulative horizontal path length (m) at each sample — geometry of the flown track."""
    n, e = result.x[:, State.N], result.x[:, State.E]
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(n), np.diff(e)))])


def _along(result: RunResult, along: str, who: str) -> tuple[np.ndarray, str]:
    if along == "distance":
        return _distance_flown(result), "horizontal distance flown (m)"
    if along == "time":
        return result.t, "time (s)"
    raise ConfigError(f"{who}: along must be 'distance' or 'time', got {along!r}")


def _set_xlim(ax: Axes, s: np.ndarray) -> None:
    ax.set_xlim(s[0], s[-1] if s[-1] > s[0] else s[0] + 1.0)


def _agl_reference(result: RunResult, agl_ref_m: float | None) -> float | None:
    """The AGL reference of the run: the argument, else ``route["agl_m"]`` if the result recorded it."""
    if agl_ref_m is not None:
        return float(agl_ref_m)
    if "agl_m" in result.route:
        return float(result.route["agl_m"])
    return None


# --------------------------------------------------------------------------- obstacles


def _obstacle_list(obstacles) -> list:
    """The obstacles as a list of placed Cylinder/Wire items; ConfigError for anything else."""
    if obstacles is None:
        return []
    try:
        items = list(obstacles)
    except TypeError:
        raise ConfigError(f"obstacles must be an iterable of noe.obstacles Cylinder/Wire items "
                          f"(e.g. PreparedFlight.obstacles.world), got {type(obstacles).__name__}") from None
    for ob in items:
        if not isinstance(ob, (Cylinder, Wire)):
            raise ConfigError(f"obstacles must be noe.obstacles Cylinder or Wire items, got {type(ob).__name__}")
        placed = ob.base_m if isinstance(ob, Cylinder) else ob.support_base_m
        if placed is None:
            raise ConfigError(f"{ob.kind} {ob.name}".strip() + " is not placed on a terrain: draw the placed "
                              "obstacles (noe.obstacles.place, or PreparedFlight.obstacles.world)")
    return items


def _label(ob) -> str:
    return ob.name or ob.kind


@dataclass(frozen=True)
class _Passed:
    """An obstacle where the flown track passes it."""

    ob: Cylinder | Wire
    index: float  # fractional sample index of the track where it is passed
    top_m: float  # m MSL: the cylinder's top, or the wire's height where the track crosses it
    base_m: float  # m MSL: the ground at the cylinder, or under the vehicle at the crossing
    offset_m: float  # horizontal distance (m) from the track to the cylinder's surface; 0 for a crossing


def _crossings(n: np.ndarray, e: np.ndarray, points: np.ndarray) -> list[tuple[float, float, float]]:
    """Where the track (n, e) crosses the polyline ``points`` in plan: (fractional sample index, n, e)."""
    p0 = np.column_stack([n[:-1], e[:-1]])
    d = np.diff(np.column_stack([n, e]), axis=0)
    a, b = points[:-1], np.diff(points, axis=0)
    # p0 + s d = a + u b;  s = ((a − p0) × b) / (d × b),  u = ((a − p0) × d) / (d × b)
    den = d[:, None, 0] * b[None, :, 1] - d[:, None, 1] * b[None, :, 0]
    w = a[None, :, :] - p0[:, None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (w[..., 0] * b[None, :, 1] - w[..., 1] * b[None, :, 0]) / den
        u = (w[..., 0] * d[:, None, 1] - w[..., 1] * d[:, None, 0]) / den
    hit = (den != 0.0) & (s >= 0.0) & (s < 1.0) & (u >= 0.0) & (u <= 1.0)
    k, j = np.nonzero(hit)
    sk = s[k, j]
    return [(float(kk + ss), float(n[kk] + ss * d[kk, 0]), float(e[kk] + ss * d[kk, 1]))
            for kk, ss in zip(k, sk)]


def _passed_obstacles(result: RunResult, obstacles: list, near_m: float) -> list[_Passed]:
    """Cylinders within ``near_m`` of the track (at their nearest sample) and every crossing of a wire."""
    n, e = result.x[:, State.N], result.x[:, State.E]
    ok = np.isfinite(n) & np.isfinite(e)
    n, e = n[ok], e[ok]
    samples = np.nonzero(ok)[0].astype(float)
    if n.size < 2:
        return []
    out = []
    for ob in obstacles:
        if isinstance(ob, Cylinder):
            dist = ob.plan_distance(n, e)
            i = int(np.argmin(dist))
            if dist[i] <= near_m:
                out.append(_Passed(ob, samples[i], ob.top_m, float(ob.base_m), float(dist[i])))
        else:
            for idx, cn, ce in _crossings(n, e, ob.points):
                index = float(np.interp(idx, np.arange(n.size), samples))
                ground = float(np.interp(index, np.arange(len(result.terrain)), result.terrain))
                out.append(_Passed(ob, index, float(ob.plan_nearest(cn, ce)[1]), ground, 0.0))
    return out


def _draw_passed(ax: Axes, result: RunResult, s: np.ndarray, passed: list[_Passed], agl: bool) -> list[float]:
    """Cylinders as bars from the ground to their top (to scale along the track), wires as a wall from the
    ground up to their height where the track crosses them; heights in m MSL, or above the terrain under
    the vehicle when ``agl``.  Returns the tops drawn (for the axis limits)."""
    samples = np.arange(len(s), dtype=float)
    dist = _distance_flown(result)
    tops = []
    first = {"cylinder": True, "wire": True}
    for p in passed:
        x = float(np.interp(p.index, samples, s))
        ground_here = float(np.interp(p.index, samples, result.terrain))
        lift = ground_here if agl else 0.0
        top, base = p.top_m - lift, (0.0 if agl else p.base_m)
        if isinstance(p.ob, Cylinder):
            d = float(np.interp(p.index, samples, dist))
            x0, x1 = (float(np.interp(v, dist, s)) for v in (d - p.ob.radius_m, d + p.ob.radius_m))
            label = f"{p.ob.kind} ≤ {NEAR_TRACK_M:g} m off track (ground to top)" if first["cylinder"] else None
            ax.add_patch(Rectangle((x0, base), max(x1 - x0, 0.0), top - base, fc=COLOR["cylinder"], alpha=0.55,
                                   ec=COLOR["cylinder"], lw=1.0, hatch="//", label=label, gid="cylinder", zorder=3))
            text = f"{_label(p.ob)}\n{p.offset_m:.0f} m off track"
            first["cylinder"] = False
        else:
            label = "wire where crossed (ground to wire)" if first["wire"] else None
            ax.plot([x, x], [base, top], color=COLOR["wire"], lw=1.6, ls="--", label=label, gid="wire", zorder=3)
            ax.plot([x], [top], marker="v", ms=8, color=COLOR["wire"], mec="k", ls="none", gid="wire_top", zorder=4)
            text = f"{_label(p.ob)} {top - base:.0f} m" if not agl else f"{top:.0f} m"
            first["wire"] = False
        ax.annotate(text, (x, top), xytext=(0, 4), textcoords="offset points", ha="center", va="bottom",
                    fontsize="x-small", color="k", gid="obstacle_label", zorder=5,
                    path_effects=[pe.withStroke(linewidth=2.5, foreground="white")])
        tops.append(top)
    return tops


# --------------------------------------------------------------------------- profiles


def altitude_profile(ax: Axes, result: RunResult, along: str = "distance", *, obstacles=None,
                     near_m: float = NEAR_TRACK_M) -> None:
    """Altitude (m MSL) along the flight: terrain under the vehicle (filled), floor, reference, flown.

    A flight whose map is not the truth fills the truth and adds the map under the vehicle (dash-dot)
    and, with the LIDAR, the fused map under it as it stood when the vehicle was there (``gid``
    ``"map_terrain"``, ``"fused_terrain"``).

    ``along`` is ``"distance"`` (horizontal path length flown, m) or ``"time"`` (s).  ``obstacles`` (placed
    Cylinder/Wire items) adds the cylinders within ``near_m`` of the track as bars from the ground to their
    top, at the point of the track nearest to them, and each wire where the track crosses it.
    The end status is written above the axes (right) and marked on the last sample.
    """
    s, xlabel = _along(result, along, "altitude_profile")
    passed = _passed_obstacles(result, _obstacle_list(obstacles), near_m)
    h, terrain = result.h, result.terrain
    tops = [p.top_m for p in passed]
    others = [a for a in (result.map_terrain, result.fused_terrain) if a is not None]
    lowest = float(np.nanmin(np.concatenate([terrain, h, *others])))
    highest = float(np.nanmax(np.concatenate([terrain, h, result.ref[:, OUT["h"]], result.floor, tops, *others])))
    pad = max(0.08 * (highest - lowest), 5.0)
    top_pad = max(0.15 * (highest - lowest), 5.0) if passed else pad  # room for the obstacles' labels
    bottom = lowest - pad

    truth_label = "terrain under vehicle" if result.map_terrain is None else "truth terrain under vehicle"
    ax.fill_between(s, bottom, terrain, color=COLOR["terrain"], alpha=0.55, lw=0, label=truth_label, gid="terrain")
    ax.plot(s, terrain, color=COLOR["terrain"], lw=0.8)
    if result.map_terrain is not None:
        ax.plot(s, result.map_terrain, color=COLOR["map"], ls="-.", lw=1.1, label="map under vehicle",
                gid="map_terrain")
    if result.fused_terrain is not None:
        ax.plot(s, result.fused_terrain, color=COLOR["fused"], lw=1.4, zorder=2.5,  # over the truth's outline
                label="fused map under vehicle (as flown)", gid="fused_terrain")
    ax.plot(s, result.floor, color=COLOR["floor"], ls=":", lw=1.4, label="altitude floor", gid="floor")
    ax.plot(s, result.ref[:, OUT["h"]], color=COLOR["reference"], ls="--", lw=1.4, label="reference altitude",
            gid="reference")
    ax.plot(s, h, color=COLOR["flown"], lw=1.8, label="flown altitude", gid="flown")
    _draw_passed(ax, result, s, passed, agl=False)
    ax.plot(s[-1], h[-1], marker="X" if not result.status.ok else "o", ms=9, color=_status_color(result),
            mec="k", ls="none", label=f"end: {result.status.value}", gid="end", clip_on=False, zorder=5)
    _set_xlim(ax, s)
    ax.set_ylim(bottom, highest + top_pad)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("altitude (m MSL)")
    ax.set_title("Altitude profile", loc="left")
    ax.grid(True, alpha=0.3)
    _legend_outside(ax)
    _status_title(ax, result)


def agl_profile(ax: Axes, result: RunResult, along: str = "distance", *, agl_ref_m: float | None = None,
                obstacles=None, near_m: float = NEAR_TRACK_M) -> None:
    """Height above the terrain under the vehicle (m) along the flight, with the AGL target and the floor.

    The flown AGL is ``result.agl``; the floor and the reference in force are drawn as their height above
    the same terrain.  The AGL target is ``agl_ref_m`` or ``result.route["agl_m"]`` (a note says when
    neither exists).  Obstacles as in :func:`altitude_profile`, their tops above the terrain under the
    vehicle where they are passed.
    """
    s, xlabel = _along(result, along, "agl_profile")
    passed = _passed_obstacles(result, _obstacle_list(obstacles), near_m)
    agl = result.agl
    floor = result.floor - result.terrain
    ref = result.ref[:, OUT["h"]] - result.terrain
    target = _agl_reference(result, agl_ref_m)
    # The target and the reference are drawn over the flown AGL: a flight that tracks them would hide them.
    ax.axhline(0.0, color=COLOR["terrain"], lw=1.2, gid="ground")
    ax.plot(s, ref, color=COLOR["reference"], ls="--", lw=1.2, label="reference in force", gid="reference", zorder=3)
    ax.plot(s, floor, color=COLOR["floor"], ls=":", lw=1.4, label="altitude floor", gid="floor", zorder=3)
    if target is not None:
        ax.axhline(target, color="k", ls="-.", lw=0.9, label=f"AGL target {target:g} m", gid="agl_target",
                   zorder=3)
    else:
        ax.text(0.99, 0.98, "AGL target not recorded in the result: pass agl_ref_m", transform=ax.transAxes,
                ha="right", va="top", fontsize="small", color=COLOR["bad"], gid="agl_missing")
    ax.plot(s, agl, color=COLOR["flown"], lw=2.2, alpha=0.85, label="flown AGL", gid="agl", zorder=2)
    tops = _draw_passed(ax, result, s, passed, agl=True)
    ax.plot(s[-1], agl[-1], marker="X" if not result.status.ok else "o", ms=9, color=_status_color(result),
            mec="k", ls="none", gid="end", clip_on=False, zorder=5)
    values = np.concatenate([agl, floor, ref, tops, [0.0] + ([target] if target is not None else [])])
    values = values[np.isfinite(values)]
    lo, hi = float(values.min()), float(values.max())
    pad = max(0.08 * (hi - lo), 1.0)
    top_pad = max((0.2 if passed else 0.08) * (hi - lo), 1.0)  # room for the obstacles' labels
    ax.fill_between(s, lo - pad, 0.0, color=COLOR["terrain"], alpha=0.55, lw=0, label="terrain", gid="terrain")
    ax.set_ylim(lo - pad, hi + top_pad)
    _set_xlim(ax, s)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("height above terrain (m)")
    ax.set_title("Height above the terrain under the vehicle (AGL)", loc="left")
    ax.grid(True, alpha=0.3)
    _legend_outside(ax)


# --------------------------------------------------------------------------- ground track


@dataclass(frozen=True)
class _MapProjection:
    """Local (n, e) m → plot (x, y): (longitude, latitude) in degrees with a frame, else (e, n) in m."""

    frame: LocalFrame | None

    @property
    def geodetic(self) -> bool:
        return self.frame is not None

    def xy(self, n, e) -> tuple[np.ndarray, np.ndarray]:
        if self.frame is None:
            return np.asarray(e, dtype=float), np.asarray(n, dtype=float)
        lat, lon = self.frame.to_geodetic(n, e)
        return np.asarray(lon, dtype=float), np.asarray(lat, dtype=float)

    def ne(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        if self.frame is None:
            return np.asarray(y, dtype=float), np.asarray(x, dtype=float)
        n, e = self.frame.to_local(y, x)
        return np.asarray(n, dtype=float), np.asarray(e, dtype=float)

    def metres_per_unit(self, x: float, y: float) -> tuple[float, float]:
        """Metres per unit of x and of y about (x, y) (per degree of longitude and of latitude: on the
        ellipsoid, ≈ 111.3 km·cos(lat) and ≈ 111.1 km)."""
        if self.frame is None:
            return 1.0, 1.0
        d = 1e-3
        n, e = self.ne(np.array([x - d, x + d, x, x]), np.array([y, y, y - d, y + d]))
        return float(np.hypot(n[1] - n[0], e[1] - e[0]) / (2 * d)), float(np.hypot(n[3] - n[2], e[3] - e[2]) / (2 * d))

    def aspect(self, x: float, y: float) -> float:
        """Axes aspect (y unit / x unit on screen) that draws a metre equally long both ways: 1/cos(lat)
        for degrees (the ellipsoid's meridian/normal radii ratio included)."""
        mx, my = self.metres_per_unit(x, y)
        return my / mx


def _map_projection(result: RunResult, terrain) -> _MapProjection:
    """Geodetic axes from the terrain's ``frame``, else from the route start's ``settings["start_latlon"]``
    (noe's local frame is centred on the start); local metres when neither is there."""
    frame = getattr(terrain, "frame", None)
    if isinstance(frame, LocalFrame):
        return _MapProjection(frame)
    start = result.settings.get("start_latlon") if isinstance(result.settings, dict) else None
    if start is not None and [float(c) for c in result.route["start_ne"]] == [0.0, 0.0]:
        return _MapProjection(LocalFrame(*start))
    return _MapProjection(None)


def _map_views(result: RunResult, terrain) -> tuple[tuple, tuple | None]:
    """The view (n0, n1, e0, e1) m around track, start and goal, its narrow side padded to ``MAP_MIN_RATIO``
    of its long side, and the part of it on the terrain (None without terrain)."""
    route = result.route
    n = np.concatenate([result.x[:, State.N], [route["start_ne"][0], route["goal_ne"][0]]])
    e = np.concatenate([result.x[:, State.E], [route["start_ne"][1], route["goal_ne"][1]]])
    n, e = n[np.isfinite(n)], e[np.isfinite(e)]
    span = max(np.ptp(n), np.ptp(e), 1.0)
    margin = max(0.15 * span, 3.0 * float(route["capture_radius_m"]), 100.0)
    n0, n1, e0, e1 = n.min() - margin, n.max() + margin, e.min() - margin, e.max() + margin
    if terrain is not None:
        tn0, tn1, te0, te1 = (float(b) for b in terrain.bounds)
        inset = 1e-6 * max(tn1 - tn0, te1 - te0)
        tn0, tn1, te0, te1 = tn0 + inset, tn1 - inset, te0 + inset, te1 - inset
        n0, n1, e0, e1 = max(n0, tn0), min(n1, tn1), max(e0, te0), min(e1, te1)
        if not (n1 > n0 and e1 > e0):
            raise ConfigError(f"ground_track: the flight does not overlap the terrain bounds {terrain.bounds}")
    view = _pad_box((n0, n1, e0, e1), MAP_MIN_RATIO)
    if terrain is None:
        return view, None
    area = (max(view[0], tn0), min(view[1], tn1), max(view[2], te0), min(view[3], te1))
    return view, area


def _pad_box(box: tuple, ratio: float) -> tuple[float, float, float, float]:
    """The local box (n0, n1, e0, e1) with its narrow side grown about its centre to ``ratio`` of the long one."""
    n0, n1, e0, e1 = box
    long_side = max(n1 - n0, e1 - e0)
    grow_n = max(ratio * long_side - (n1 - n0), 0.0) / 2
    grow_e = max(ratio * long_side - (e1 - e0), 0.0) / 2
    return n0 - grow_n, n1 + grow_n, e0 - grow_e, e1 + grow_e


def _box_xy(proj: _MapProjection, box: tuple, inner: bool) -> tuple[float, float, float, float]:
    """(x0, x1, y0, y1) of the local box (n0, n1, e0, e1) in plot coordinates: the box that holds it, or
    (``inner``) the one inside it (they differ by the meridians' convergence, < 1 m over a flight's map)."""
    n0, n1, e0, e1 = box
    nm, em = (n0 + n1) / 2, (e0 + e1) / 2
    xs, _ = proj.xy(np.array([nm, n0, n1, nm, n0, n1]), np.array([e0, e0, e0, e1, e1, e1]))
    _, ys = proj.xy(np.array([n0, n0, n0, n1, n1, n1]), np.array([em, e0, e1, em, e0, e1]))
    west, east, south, north = xs[:3], xs[3:], ys[:3], ys[3:]
    if inner:
        return float(west.max()), float(east.min()), float(south.max()), float(north.min())
    return float(west.min()), float(east.max()), float(south.min()), float(north.max())


def _draw_terrain(ax: Axes, proj: _MapProjection, area: tuple, terrain: TerrainLike) -> ScalarMappable:
    """Hillshaded elevation over ``area`` (local box), sampled on a grid regular in the plot coordinates."""
    x0, x1, y0, y1 = _box_xy(proj, area, inner=True)
    mx, my = proj.metres_per_unit((x0 + x1) / 2, (y0 + y1) / 2)
    width_m, height_m = (x1 - x0) * mx, (y1 - y0) * my
    step = max(width_m, height_m) / TERRAIN_GRID_MAX
    nx = max(int(round(width_m / step)) + 1, 2)
    ny = max(int(round(height_m / step)) + 1, 2)
    ys = np.linspace(y1, y0, ny)  # row 0 is the northern edge, as LightSource and imshow(origin="upper") expect
    xs = np.linspace(x0, x1, nx)
    Y, X = np.meshgrid(ys, xs, indexing="ij")
    N, E = proj.ne(X.ravel(), Y.ravel())
    n0, n1, e0, e1 = area  # the inner box's corners may poke out by the meridians' convergence: clamp
    z = np.asarray(terrain.elevation(np.clip(N, n0, n1), np.clip(E, e0, e1)), dtype=float).reshape(Y.shape)
    norm = Normalize(vmin=float(np.nanmin(z)), vmax=float(np.nanmax(z)))
    if norm.vmax <= norm.vmin:
        norm = Normalize(vmin=norm.vmin - 1.0, vmax=norm.vmax + 1.0)
    # gist_earth without its black bottom and white top, so lows and peaks keep their relief.
    cmap = ListedColormap(colormaps["gist_earth"](np.linspace(0.12, 0.92, 256)), name="noe_terrain")
    light = LightSource(azdeg=315, altdeg=45)
    rgb = light.shade(z, cmap=cmap, norm=norm, blend_mode="soft", vert_exag=1.0,
                      dx=width_m / (nx - 1), dy=height_m / (ny - 1))
    ax.imshow(rgb, extent=(x0, x1, y0, y1), origin="upper", interpolation="bilinear", zorder=0, gid="terrain",
              aspect="auto")
    mappable = ScalarMappable(norm=norm, cmap=cmap)
    mappable.set_array(z)
    return mappable


class _DegreeFormatter(Formatter):
    """Tick labels in degrees with a hemisphere letter and as many decimals as the tick step needs."""

    def __init__(self, positive: str, negative: str):
        self.positive, self.negative = positive, negative
        self._ticks = np.array([])

    def set_locs(self, locs):
        self._ticks = np.sort(np.asarray(locs, dtype=float))

    def __call__(self, x, pos=None):
        locs = self._ticks
        step = float(np.min(np.diff(locs))) if locs.size > 1 else 1.0
        decimals = max(0, int(math.ceil(-math.log10(step) - 1e-9))) if step > 0 else 4
        return f"{abs(x):.{decimals}f}°{self.positive if x >= 0 else self.negative}"


def _circle(proj: _MapProjection, n: float, e: float, radius_m: float) -> np.ndarray:
    """A circle of ``radius_m`` about (n, e), through the projection: (CIRCLE_VERTICES, 2) plot points."""
    a = np.linspace(0.0, 2 * math.pi, CIRCLE_VERTICES, endpoint=False)
    x, y = proj.xy(n + radius_m * np.cos(a), e + radius_m * np.sin(a))
    return np.column_stack([x, y])


def _draw_obstacles_map(ax: Axes, proj: _MapProjection, obstacles: list, halo) -> None:
    first = {"cylinder": True, "wire": True}
    for ob in obstacles:
        if isinstance(ob, Cylinder):
            label = "tree/pole/tower (to scale)" if first["cylinder"] else None
            ax.add_patch(Polygon(_circle(proj, ob.n, ob.e, ob.radius_m), closed=True, fc=COLOR["cylinder"],
                                 ec="k", lw=0.8, alpha=0.9, label=label, gid="cylinder", zorder=4))
            x, y = proj.xy(ob.n, ob.e)
            first["cylinder"] = False
        else:
            pts = ob.points
            x, y = proj.xy(pts[:, 0], pts[:, 1])
            label = "wire (▪ supports)" if first["wire"] else None
            ax.plot(x, y, color=COLOR["wire"], lw=1.8, marker="s", ms=4, label=label, gid="wire", zorder=3,
                    path_effects=halo)
            mid = len(pts) // 2
            x, y = proj.xy(*((pts[mid - 1] + pts[mid]) / 2))
            first["wire"] = False
        ax.annotate(_label(ob), (float(x), float(y)), xytext=(6, 4), textcoords="offset points",
                    fontsize="x-small", gid="obstacle_label", zorder=5,
                    path_effects=[pe.withStroke(linewidth=2.5, foreground="white")])


def _zoom_inset(ax: Axes, proj: _MapProjection, result: RunResult, near: list, obstacles: list, halo) -> Axes:
    """An inset right of the map, under the legend, zoomed on the cylinders near the track, to scale: on a
    map of kilometres a 4 m tree is a dot, and the go-around is the point of the flight."""
    inset = ax.inset_axes([1.03, 0.0, 0.55, 0.42])
    inset.set_gid("zoom")
    image = [a for a in ax.get_images() if a.get_gid() == "terrain"]
    if image:
        inset.imshow(image[0].get_array(), extent=image[0].get_extent(), origin="upper", interpolation="bilinear",
                     zorder=0, aspect="auto")
    pad = max(8.0 * max(ob.radius_m for ob in near), 30.0)
    nc, ec = np.array([ob.n for ob in near]), np.array([ob.e for ob in near])
    box = _pad_box((nc.min() - pad, nc.max() + pad, ec.min() - pad, ec.max() + pad), MAP_MIN_RATIO)
    x0, x1, y0, y1 = _box_xy(proj, box, inner=False)
    (sn, se), (gn, ge) = result.route["start_ne"], result.route["goal_ne"]
    inset.plot(*proj.xy([sn, gn], [se, ge]), color="k", ls="--", lw=1.0, path_effects=halo)
    for ob in obstacles:
        if isinstance(ob, Cylinder):
            inset.add_patch(Polygon(_circle(proj, ob.n, ob.e, ob.radius_m), closed=True, fc=COLOR["cylinder"],
                                    ec="k", lw=0.8, alpha=0.9, gid="cylinder", zorder=4))
            inset.annotate(_label(ob), tuple(float(v) for v in proj.xy(ob.n, ob.e)), xytext=(0, -10),
                           textcoords="offset points", ha="center", va="top", fontsize="x-small", zorder=5,
                           annotation_clip=True, path_effects=[pe.withStroke(linewidth=2.5, foreground="white")])
        else:
            inset.plot(*proj.xy(ob.points[:, 0], ob.points[:, 1]), color=COLOR["wire"], lw=1.8, zorder=3)
    inset.plot(*proj.xy(result.x[:, State.N], result.x[:, State.E]), color="crimson", lw=1.8, zorder=4,
               path_effects=halo)
    inset.set_xlim(x0, x1)
    inset.set_ylim(y0, y1)
    inset.set_aspect(proj.aspect((x0 + x1) / 2, (y0 + y1) / 2), adjustable="box", anchor="NW")
    inset.set_xticks([])
    inset.set_yticks([])
    inset.set_title(f"zoom, to scale: {box[3] - box[2]:.0f} m × {box[1] - box[0]:.0f} m", fontsize="x-small")
    indicator = ax.indicate_inset_zoom(inset, edgecolor="k", alpha=0.9)
    for line in getattr(indicator, "connectors", None) or []:
        line.set_visible(False)
    return inset


def ground_track(ax: Axes, result: RunResult, terrain: TerrainLike | None = None, *, obstacles=None) -> None:
    """Ground track with start, goal, capture circle, start–goal line and (``obstacles``) the obstacles.

    Axes are longitude/latitude in degrees when the flight's local frame is known (``terrain.frame``, or
    ``result.settings["start_latlon"]``), with the aspect 1/cos(lat) that keeps distances true; east/north
    in m otherwise.  Circles (capture radius, cylinders) are drawn to scale through the projection, wires
    through their supports.  The view's narrow side is padded to ``MAP_MIN_RATIO`` of its long side; with
    ``terrain`` (``.bounds``, vectorised ``.elevation(n, e)``) a hillshaded elevation map is drawn beneath,
    grey beyond the terrain, with a colour bar (m MSL).  The legend (with the largest cross-track error,
    :func:`noe.sim.metrics.cross_track`) sits to the right of the map.
    """
    route = result.route
    proj = _map_projection(result, terrain)
    items = _obstacle_list(obstacles)
    (sn, se), (gn, ge) = route["start_ne"], route["goal_ne"]
    n, e = result.x[:, State.N], result.x[:, State.E]
    halo = [pe.Stroke(linewidth=4, foreground="white"), pe.Normal()] if terrain is not None else None
    view, area = _map_views(result, terrain)
    outside = None
    if terrain is not None:
        mappable = _draw_terrain(ax, proj, area, terrain)
        ax.figure.colorbar(mappable, ax=ax, label="terrain elevation (m MSL)", location="bottom", shrink=0.8,
                           aspect=30)
        if area != view:
            ax.set_facecolor(COLOR["outside"])
            outside = Rectangle((0, 0), 1, 1, fc=COLOR["outside"], ec="0.5", label="beyond the flight's terrain")
    wps = route.get("waypoints") or []  # a mission: the polyline through its waypoints
    if wps:
        x, y = proj.xy([float(w["n"]) for w in wps], [float(w["e"]) for w in wps])
        ax.plot(x, y, color="k", ls="--", lw=1.2, marker="D", ms=5, mfc="white", label="route through the waypoints",
                gid="route_line", path_effects=halo)
        for w, xi, yi in zip(wps, x, y):
            ax.annotate(str(w.get("index", "")), (xi, yi), textcoords="offset points", xytext=(6, 6), fontsize=8,
                        gid="waypoint_label")
    else:
        x, y = proj.xy([sn, gn], [se, ge])
        ax.plot(x, y, color="k", ls="--", lw=1.2, label="start–goal line", gid="route_line", path_effects=halo)
    ax.add_patch(Polygon(_circle(proj, gn, ge, float(route["capture_radius_m"])), closed=True, fill=False, ec="k",
                         lw=1.2, label=f"capture radius {route['capture_radius_m']:g} m", gid="capture"))
    _draw_obstacles_map(ax, proj, items, halo)
    x, y = proj.xy(n, e)
    ax.plot(x, y, color="crimson" if terrain is not None else COLOR["flown"], lw=2.0, label="flown track",
            gid="flown", path_effects=halo, zorder=4)
    x, y = proj.xy(sn, se)
    ax.plot(x, y, marker="o", ms=9, color="white", mec="k", ls="none", label="start", gid="start", zorder=6)
    x, y = proj.xy(gn, ge)
    ax.plot(x, y, marker="*", ms=15, color="gold", mec="k", ls="none", label="goal", gid="goal", zorder=6)
    x, y = proj.xy(n[-1], e[-1])
    ax.plot(x, y, marker="X" if not result.status.ok else "o", ms=9, color=_status_color(result), mec="k",
            ls="none", label=f"end: {result.status.value}", gid="end", zorder=6)
    xt = cross_track(n, e, route["start_ne"], route["goal_ne"])
    if wps and result.summary.get("cross_track_error_max_abs_m") is not None:  # each leg from its own line
        ax.plot([], [], ls="none", gid="cross_track",
                label=f"max |cross-track error|\n{result.summary['cross_track_error_max_abs_m']:.1f} m (per leg line)")
    elif np.any(np.isfinite(xt)):
        i = int(np.nanargmax(np.abs(xt)))
        ax.plot([], [], ls="none", label=f"max |cross-track error|\n{abs(xt[i]):.1f} m at t = {result.t[i]:.1f} s",
                gid="cross_track")
    x0, x1, y0, y1 = _box_xy(proj, view, inner=False)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect(proj.aspect((x0 + x1) / 2, (y0 + y1) / 2), adjustable="box")
    if proj.geodetic:
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4, steps=[1, 2, 5, 10]))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=8, steps=[1, 2, 5, 10]))
        ax.xaxis.set_major_formatter(_DegreeFormatter("E", "W"))
        ax.yaxis.set_major_formatter(_DegreeFormatter("N", "S"))
        ax.set_xlabel("longitude")
        ax.set_ylabel("latitude")
    else:
        ax.set_xlabel("east (m)")
        ax.set_ylabel("north (m)")
    ax.set_title("Ground track")
    ax.grid(True, alpha=0.3)
    near = [ob for ob in items if isinstance(ob, Cylinder) and float(np.nanmin(ob.plan_distance(n, e))) <= NEAR_TRACK_M]
    long_side = max(view[1] - view[0], view[3] - view[2])
    if near and 2 * max(ob.radius_m for ob in near) < ZOOM_BELOW * long_side:
        _zoom_inset(ax, proj, result, near, items, halo)
    handles, labels = ax.get_legend_handles_labels()
    if outside is not None:
        handles, labels = [*handles, outside], [*labels, outside.get_label()]
    ax.legend(handles, labels, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize="small",
              framealpha=0.9)


def tracking_errors_plot(axes: Sequence[Axes], result: RunResult, agl_ref_m: float | None = None) -> None:
    """Errors in n, e, h (m) and ψ (deg) against the reference in force, vs time (4 axes, top to bottom).

    The h panel also shows the AGL error (h − terrain) − AGL reference, with the
    reference ``agl_ref_m`` or, when not given, ``result.route["agl_m"]``; if
    neither exists the panel says so instead of guessing.  Each axis spans at
    least ± ``MIN_ERROR_SPAN`` (m, deg): smaller errors are drawn flat at that
    scale with a note of their largest value, rather than autoscaled rounding
    noise (a straight flight's heading error is ~1e-12°).
    """
    ax_n, ax_e, ax_h, ax_psi = _check_axes(axes, 4, "tracking_errors_plot")
    err = tracking_errors(result.x, result.ref)  # [n, e, h, ψ] m, m, m, rad
    t = result.t
    agl_ref = _agl_reference(result, agl_ref_m)
    agl_err = result.agl - agl_ref if agl_ref is not None else None
    panels = (
        (ax_n, "n", err[:, OUT["n"]], "north error (m)", "n − n_ref", "m"),
        (ax_e, "e", err[:, OUT["e"]], "east error (m)", "e − e_ref", "m"),
        (ax_h, "h", err[:, OUT["h"]], "altitude error (m)", "h − h_ref", "m"),
        (ax_psi, "psi", np.degrees(err[:, OUT["psi"]]), "heading error (deg)", "ψ − ψ_ref", "°"),
    )
    for ax, key, values, ylabel, label, unit in panels:
        ax.axhline(0.0, color="k", lw=0.7)
        ax.plot(t, values, color=COLOR["flown"], lw=1.4, label=label, gid="error")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        _set_xlim(ax, t)
        shown = np.concatenate([values, agl_err]) if key == "h" and agl_err is not None else values
        shown = np.abs(shown[np.isfinite(shown)])
        largest = float(shown.max()) if shown.size else 0.0
        half = MIN_ERROR_SPAN[key]
        if largest < half:
            ax.set_ylim(-half, half)
            ax.text(0.01, 0.04, f"|error| ≤ {largest:.2g} {unit} throughout: flat at this scale "
                    f"(axis spans at least ±{half:g} {unit})", transform=ax.transAxes, ha="left", va="bottom",
                    fontsize="small", color="0.3", gid="flat_note")
    if agl_err is not None:
        ax_h.plot(t, agl_err, color=COLOR["floor"], lw=1.2, ls="--",
                  label=f"AGL error\n(h − terrain − {agl_ref:g} m)", gid="agl_error")
    else:
        ax_h.text(0.99, 0.02, "AGL reference not recorded in the result: pass agl_ref_m", transform=ax_h.transAxes,
                  ha="right", va="bottom", fontsize="small", color=COLOR["bad"], gid="agl_missing")
    for ax, *_ in panels:
        _legend_outside(ax)
    ax_n.set_title("Tracking errors against the reference in force")
    ax_psi.set_xlabel("time (s)")


def control_display(params: HelicopterParams) -> dict[Control, tuple[float, str, str]]:
    """Per control: (factor from SI to display units, y label, name); thrusts in g, cyclic in deg."""
    g, per_deg = params.g, math.degrees(1.0)
    return {
        Control.T_MR: (1.0 / g, "T_MR (g)", "main-rotor specific thrust"),
        Control.THETA_R: (per_deg, "θ_R (deg)", "roll cyclic"),
        Control.THETA_P: (per_deg, "θ_P (deg)", "pitch cyclic"),
        Control.T_TR: (1.0 / g, "T_TR (g)", "tail-rotor specific thrust"),
    }


def controls_plot(axes: Sequence[Axes], result: RunResult, params: HelicopterParams | None = None) -> None:
    """The four controls vs time (held over each step) with their limits dashed; thrusts in g, cyclic in deg.

    Limits come from ``params.u_min``/``u_max`` (default ``HelicopterParams()``).
    """
    flat = _check_axes(axes, 4, "controls_plot")
    params = params or HelicopterParams()
    u_min, u_max = params.u_min, params.u_max
    t = result.t
    for ax, (c, (scale, ylabel, title)) in zip(flat, control_display(params).items()):
        values = result.u[:, c] * scale
        lo, hi = u_min[c] * scale, u_max[c] * scale
        ax.plot(t, values, color=COLOR["flown"], lw=1.4, drawstyle="steps-post", label=title, gid="control")
        ax.axhline(lo, color=COLOR["limit"], ls="--", lw=1.1, label=f"limits {lo:.3g} … {hi:.3g}", gid="u_min")
        ax.axhline(hi, color=COLOR["limit"], ls="--", lw=1.1, gid="u_max")
        finite = values[np.isfinite(values)]
        span_lo = min(lo, finite.min()) if finite.size else lo
        span_hi = max(hi, finite.max()) if finite.size else hi
        pad = 0.06 * (span_hi - span_lo)
        ax.set_ylim(span_lo - pad, span_hi + pad)
        ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        _legend_outside(ax)
    flat[0].set_title("Controls applied (dashed: limits)")
    flat[-1].set_xlabel("time (s)")


class _PlainLogFormatter(LogFormatter):
    """Log-axis labels as plain numbers ("0.2", "5", "300"), on the ticks LogFormatter would label."""

    def __call__(self, x, pos=None):
        return f"{x:g}" if super().__call__(x, pos) else ""


def mpc_timing_plot(ax: Axes, result: RunResult) -> None:
    """MPC iteration time and QP time (ms) per update vs time; medians noted; non-optimal updates marked.

    The y axis is logarithmic when the times spread over more than ``LOG_SPREAD``×.
    """
    mpc = result.mpc
    t = np.asarray(mpc["t"], dtype=float)
    ax.set_title("MPC timing per update")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("time per update (ms)")
    ax.grid(True, alpha=0.3, which="both")
    if t.size == 0:
        ax.text(0.5, 0.5, "no MPC updates recorded", transform=ax.transAxes, ha="center", va="center")
        return
    it_ms = np.asarray(mpc["iteration_ms"], dtype=float)
    qp_ms = np.asarray(mpc["qp_ms"], dtype=float)
    for values, name, color, gid in ((it_ms, "MPC iteration", "C0", "iteration_ms"), (qp_ms, "QP", "C2", "qp_ms")):
        med = stats(values)["median"]
        label = f"{name} (median {med:.3g} ms)" if med is not None else f"{name} (no data)"
        ax.plot(t, values, color=color, lw=1.0, marker=".", ms=4, label=label, gid=gid)
        if med is not None:
            ax.axhline(med, color=color, ls=":", lw=1.2, gid=f"{gid}_median")
    status = np.asarray(mpc["status"]).astype(str)
    bad = status != QPStatus.OPTIMAL.value
    for name in sorted(set(status[bad])):
        sel = status == name
        ax.plot(t[sel], it_ms[sel], ls="none", marker="x", ms=9, mew=2, color=COLOR["bad"],
                label=f"{name} ({int(sel.sum())})", gid="non_optimal")
    if not bad.any():
        ax.text(0.01, 0.98, f"all {t.size} updates optimal", transform=ax.transAxes, ha="left", va="top",
                fontsize="small", color=COLOR["ok"], gid="all_optimal")
    both = np.concatenate([it_ms, qp_ms])
    positive = both[np.isfinite(both) & (both > 0)]
    if positive.size and positive.max() / positive.min() > LOG_SPREAD:
        ax.set_yscale("log")
        ax.yaxis.set_major_formatter(_PlainLogFormatter())
        ax.yaxis.set_minor_formatter(_PlainLogFormatter(labelOnlyBase=False, minor_thresholds=(2, 0.5)))
    else:
        ax.set_ylim(bottom=0.0)
    ax.set_xlim(min(t[0], result.t[0]), max(t[-1], result.t[-1]))
    _legend_outside(ax)


# --------------------------------------------------------------------------- pages


def _summary_lines(result: RunResult, ax: Axes) -> list[str]:
    """Key numbers of ``result.summary`` (as written by noe.sim.metrics.flight_summary), those present; the
    message wrapped to the width of ``ax``."""
    s = result.summary
    lines = [f"status: {result.status.value}", *_wrap(result.message, ax, 0.85).split("\n"), ""]
    fmt = (
        ("sim_time_s", "flight time", lambda v: f"{v:.1f} s"),
        ("distance_flown_m", "distance flown", lambda v: f"{v:.0f} m"),
        ("mean_ground_speed_mps", "mean ground speed", lambda v: f"{mps_to_kts(v):.1f} kt"),
        ("agl_error_mean_abs_m", "mean |AGL error|", lambda v: f"{v:.2f} m"),
        ("agl_error_max_abs_m", "max |AGL error|", lambda v: f"{v:.2f} m"),
        ("min_clearance_m", "min clearance", lambda v: f"{v:.2f} m"),
        ("cross_track_error_max_abs_m", "max |cross-track|", lambda v: f"{v:.1f} m"),
        ("mpc_iterations", "MPC updates", lambda v: f"{v:d}"),
    )
    for key, label, f in fmt:
        if key in s and s[key] is not None:
            lines.append(f"{label}: {f(s[key])}")
    for key, label in (("mpc_iteration_ms", "MPC iteration"), ("qp_ms", "QP")):
        block = s.get(key) if isinstance(s.get(key), dict) else None
        if block and block.get("median") is not None:
            lines.append(f"{label}: median {block['median']:.3g}, p95 {block['p95']:.3g}, max {block['max']:.3g} ms")
    return lines


def summary_figure(result: RunResult, terrain: TerrainLike | None = None, agl_ref_m: float | None = None,
                   params: HelicopterParams | None = None, *, obstacles=None) -> Figure:
    """One page: altitude and AGL profiles, ground track, altitude/AGL error, MPC timing and the summary
    numbers."""
    fig = Figure(figsize=(15, 13), layout="constrained")
    grid = fig.add_gridspec(3, 2, height_ratios=(1.6, 1.4, 1.0))
    top = grid[0, :].subgridspec(2, 1, height_ratios=(1.3, 1.0))
    ax_alt = fig.add_subplot(top[0])
    altitude_profile(ax_alt, result, obstacles=obstacles)
    ax_alt.set_xlabel("")
    agl_profile(fig.add_subplot(top[1], sharex=ax_alt), result, agl_ref_m=agl_ref_m, obstacles=obstacles)
    ground_track(fig.add_subplot(grid[1, 0]), result, terrain, obstacles=obstacles)
    right = grid[1, 1].subgridspec(2, 1)
    ax_txt = fig.add_subplot(right[0])
    ax_txt.axis("off")
    ax_txt.text(0.0, 1.0, "\n".join(_summary_lines(result, ax_txt)), transform=ax_txt.transAxes, va="top",
                ha="left", family="monospace", fontsize="small")
    ax_u = fig.add_subplot(right[1])
    params = params or HelicopterParams()
    c = Control.T_MR
    scale, ylabel, title = control_display(params)[c]
    ax_u.plot(result.t, result.u[:, c] * scale, drawstyle="steps-post", color=COLOR["flown"], label=title)
    for gid, lim in (("u_min", params.u_min[c]), ("u_max", params.u_max[c])):
        ax_u.axhline(lim * scale, color=COLOR["limit"], ls="--", lw=1.0, gid=gid)
    ax_u.set_ylabel(ylabel)
    ax_u.set_xlabel("time (s)")
    ax_u.grid(True, alpha=0.3)
    _legend_outside(ax_u)
    ax_err = fig.add_subplot(grid[2, 0])
    err = tracking_errors(result.x, result.ref)
    ax_err.axhline(0.0, color="k", lw=0.7)
    ax_err.plot(result.t, err[:, OUT["h"]], color=COLOR["flown"], label="h − h_ref")
    agl_ref = _agl_reference(result, agl_ref_m)
    if agl_ref is not None:
        ax_err.plot(result.t, result.agl - agl_ref, color=COLOR["floor"], ls="--",
                    label=f"AGL error\n(ref {agl_ref:g} m)")
    else:
        ax_err.text(0.99, 0.02, "AGL reference not recorded: no AGL error", transform=ax_err.transAxes,
                    ha="right", va="bottom", fontsize="small", color=COLOR["bad"])
    ax_err.set_title("Altitude error")
    ax_err.set_xlabel("time (s)")
    ax_err.set_ylabel("error (m)")
    ax_err.grid(True, alpha=0.3)
    _legend_outside(ax_err)
    mpc_timing_plot(fig.add_subplot(grid[2, 1]), result)
    fig.suptitle(f"Flight summary — {result.status.value}", color=_status_color(result), fontweight="bold")
    return fig


def flight_figures(result: RunResult, terrain: TerrainLike | None = None, *, obstacles=None,
                   params: HelicopterParams | None = None, agl_ref_m: float | None = None,
                   summary: bool = False) -> list[tuple[str, Figure]]:
    """The pages :func:`save_flight_figures` writes, as (file name, Figure) pairs in ``FIGURE_FILES`` order
    (then ``summary.png`` if ``summary``).  ``obstacles``: the placed Cylinder/Wire items of the flight's
    world, drawn on the profiles and the ground track (None: the run's own, ``result.obstacles``)."""
    items = _obstacle_list(result.obstacles if obstacles is None else obstacles)
    pages: list[tuple[str, Figure]] = []

    fig = Figure(figsize=(12, 8), layout="constrained")
    ax_alt, ax_agl = fig.subplots(2, 1, sharex=True, height_ratios=(1.3, 1.0))
    altitude_profile(ax_alt, result, obstacles=items)
    ax_alt.set_xlabel("")
    agl_profile(ax_agl, result, agl_ref_m=agl_ref_m, obstacles=items)
    pages.append((FIGURE_FILES[0], fig))

    fig = Figure(figsize=(10, 9), layout="constrained")
    ground_track(fig.add_subplot(), result, terrain, obstacles=items)
    pages.append((FIGURE_FILES[1], fig))

    fig = Figure(figsize=(12, 9), layout="constrained")
    tracking_errors_plot(fig.subplots(4, 1, sharex=True), result, agl_ref_m=agl_ref_m)
    pages.append((FIGURE_FILES[2], fig))

    fig = Figure(figsize=(12, 9), layout="constrained")
    controls_plot(fig.subplots(4, 1, sharex=True), result, params)
    pages.append((FIGURE_FILES[3], fig))

    fig = Figure(figsize=(12, 4.8), layout="constrained")
    mpc_timing_plot(fig.add_subplot(), result)
    pages.append((FIGURE_FILES[4], fig))

    if summary:
        pages.append(("summary.png", summary_figure(result, terrain, agl_ref_m=agl_ref_m, params=params,
                                                    obstacles=items)))
    return pages


def save_flight_figures(result: RunResult, out_dir: str | os.PathLike, terrain: TerrainLike | None = None, *,
                        obstacles=None, params: HelicopterParams | None = None, agl_ref_m: float | None = None,
                        summary: bool = False, dpi: int = DPI) -> list[Path]:
    """Write the figures of :func:`flight_figures` into ``out_dir``; return their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in flight_figures(result, terrain, obstacles=obstacles, params=params, agl_ref_m=agl_ref_m,
                                    summary=summary):
        path = out / name
        fig.savefig(path, dpi=dpi, format="png")
        paths.append(path)
    return paths
