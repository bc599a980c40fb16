"""Figures of one flight, drawn from a :class:`~noe.sim.result.RunResult`.

Every ``*_plot``/profile function takes matplotlib axes and a result and only
draws: the numbers come from the result, from :mod:`noe.sim.metrics`
(tracking and cross-track errors, timing statistics) and from the result's own
properties (``h``, ``agl``).  Nothing here integrates, linearises or re-runs
anything.  SI inside; degrees and g appear only on the axes.

The figures are built with the object-oriented :class:`matplotlib.figure.Figure`
API and rendered by the Agg canvas, so no pyplot state and no display is
involved.  Lines that tests (or anyone) may want to find again carry a
``gid`` (``"flown"``, ``"reference"``, ``"floor"``, ``"u_min"``, ...).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, Sequence

import matplotlib.patheffects as pe
import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LightSource, ListedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.patches import Circle
from matplotlib.ticker import LogFormatter

from noe.control.mpc import TRACKED_OUTPUTS
from noe.control.qp import QPStatus
from noe.errors import ConfigError
from noe.sim.metrics import cross_track, stats, tracking_errors
from noe.units import mps_to_kts
from noe.vehicle import Control, HelicopterParams, State

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from noe.sim.result import RunResult

__all__ = [
    "FIGURE_FILES",
    "altitude_profile",
    "ground_track",
    "tracking_errors_plot",
    "controls_plot",
    "control_display",
    "mpc_timing_plot",
    "summary_figure",
    "save_flight_figures",
]

FIGURE_FILES = ("altitude.png", "ground_track.png", "tracking_errors.png", "controls.png", "mpc_timing.png")
"""Files written by :func:`save_flight_figures` (plus ``summary.png`` when asked)."""

DPI = 120
LOG_SPREAD = 30.0
"""Timing axes switch to a log scale when max/min of the plotted times exceeds this."""
TERRAIN_GRID_MAX = 400
"""Terrain posts sampled along the longer side of the displayed region."""

OUT = {name: i for i, name in enumerate(TRACKED_OUTPUTS)}
"""Column of each tracked output in ``result.ref`` and in ``tracking_errors`` ([n, e, h, ψ])."""

COLOR = {
    "flown": "C0",
    "reference": "C1",
    "floor": "C3",
    "terrain": "#8c6d46",
    "limit": "0.35",
    "ok": "#1a7f37",
    "bad": "#cf222e",
}


class TerrainLike(Protocol):
    """What :func:`ground_track` needs from a terrain surface."""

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


def _status_box(ax: Axes, result: RunResult, loc: str = "upper left") -> None:
    """The end status and its message, in a box in a corner of ``ax``."""
    x, ha = (0.01, "left") if "left" in loc else (0.99, "right")
    y, va = (0.98, "top") if "upper" in loc else (0.02, "bottom")
    ax.text(x, y, f"{result.status.value}: {result.message}", transform=ax.transAxes, ha=ha, va=va,
            fontsize="small", color=_status_color(result), gid="status",
            bbox=dict(boxstyle="round,pad=0.3", fc="white", ec=_status_color(result), alpha=0.9))


def _distance_flown(result: RunResult) -> np.ndarray:
    """Cumulative horizontal path length (m) at each sample — geometry of the flown track."""
    n, e = result.x[:, State.N], result.x[:, State.E]
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(n), np.diff(e)))])


def _agl_reference(result: RunResult, agl_ref_m: float | None) -> float | None:
    """The AGL reference of the run: the argument, else ``route["agl_m"]`` if the result recorded it."""
    if agl_ref_m is not None:
        return float(agl_ref_m)
    if "agl_m" in result.route:
        return float(result.route["agl_m"])
    return None


# --------------------------------------------------------------------------- figures


def altitude_profile(ax: Axes, result: RunResult, along: str = "distance") -> None:
    """Altitude (m MSL) along the flight: terrain under the vehicle (filled), floor, reference, flown.

    ``along`` is ``"distance"`` (horizontal path length flown, m) or ``"time"`` (s).
    The end status is written in a box and marked on the last sample.
    """
    if along == "distance":
        s, xlabel = _distance_flown(result), "horizontal distance flown (m)"
    elif along == "time":
        s, xlabel = result.t, "time (s)"
    else:
        raise ConfigError(f"altitude_profile: along must be 'distance' or 'time', got {along!r}")
    h, terrain = result.h, result.terrain
    lowest = float(np.nanmin(np.concatenate([terrain, h])))
    highest = float(np.nanmax(np.concatenate([terrain, h, result.ref[:, OUT["h"]], result.floor])))
    pad = max(0.08 * (highest - lowest), 5.0)
    bottom = lowest - pad

    ax.fill_between(s, bottom, terrain, color=COLOR["terrain"], alpha=0.55, lw=0, label="terrain under vehicle",
                    gid="terrain")
    ax.plot(s, terrain, color=COLOR["terrain"], lw=0.8)
    ax.plot(s, result.floor, color=COLOR["floor"], ls=":", lw=1.4, label="altitude floor", gid="floor")
    ax.plot(s, result.ref[:, OUT["h"]], color=COLOR["reference"], ls="--", lw=1.4, label="reference altitude",
            gid="reference")
    ax.plot(s, h, color=COLOR["flown"], lw=1.8, label="flown altitude", gid="flown")
    ax.plot(s[-1], h[-1], marker="X" if not result.status.ok else "o", ms=9, color=_status_color(result),
            mec="k", ls="none", label=f"end: {result.status.value}", gid="end", clip_on=False, zorder=5)
    ax.set_xlim(s[0], s[-1] if s[-1] > s[0] else s[0] + 1.0)
    ax.set_ylim(bottom, highest + pad)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("altitude (m MSL)")
    ax.set_title("Altitude profile")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small", framealpha=0.9)
    _status_box(ax, result)


def _terrain_region(result: RunResult, terrain: TerrainLike) -> tuple[float, float, float, float]:
    """A rectangle (n0, n1, e0, e1) around track, start and goal, inside the terrain bounds."""
    route = result.route
    n = np.concatenate([result.x[:, State.N], [route["start_ne"][0], route["goal_ne"][0]]])
    e = np.concatenate([result.x[:, State.E], [route["start_ne"][1], route["goal_ne"][1]]])
    n = n[np.isfinite(n)]
    e = e[np.isfinite(e)]
    span = max(np.ptp(n), np.ptp(e), 1.0)
    margin = max(0.15 * span, 3.0 * float(route["capture_radius_m"]), 100.0)
    n_min, n_max, e_min, e_max = (float(b) for b in terrain.bounds)
    inset = 1e-6 * max(n_max - n_min, e_max - e_min)
    n0, n1 = max(n.min() - margin, n_min + inset), min(n.max() + margin, n_max - inset)
    e0, e1 = max(e.min() - margin, e_min + inset), min(e.max() + margin, e_max - inset)
    if not (n1 > n0 and e1 > e0):
        raise ConfigError(f"ground_track: the flight does not overlap the terrain bounds {terrain.bounds}")
    return n0, n1, e0, e1


def _draw_terrain(ax: Axes, result: RunResult, terrain: TerrainLike) -> ScalarMappable:
    n0, n1, e0, e1 = _terrain_region(result, terrain)
    step = max(n1 - n0, e1 - e0) / TERRAIN_GRID_MAX
    nn = max(int(round((n1 - n0) / step)) + 1, 2)
    ne = max(int(round((e1 - e0) / step)) + 1, 2)
    north = np.linspace(n1, n0, nn)  # row 0 is the northern edge, as LightSource and imshow(origin="upper") expect
    east = np.linspace(e0, e1, ne)
    N, E = np.meshgrid(north, east, indexing="ij")
    z = np.asarray(terrain.elevation(N.ravel(), E.ravel()), dtype=float).reshape(N.shape)
    norm = Normalize(vmin=float(np.nanmin(z)), vmax=float(np.nanmax(z)))
    if norm.vmax <= norm.vmin:
        norm = Normalize(vmin=norm.vmin - 1.0, vmax=norm.vmax + 1.0)
    # gist_earth without its black bottom and white top, so lows and peaks keep their relief.
    cmap = ListedColormap(colormaps["gist_earth"](np.linspace(0.12, 0.92, 256)), name="noe_terrain")
    light = LightSource(azdeg=315, altdeg=45)
    rgb = light.shade(z, cmap=cmap, norm=norm, blend_mode="soft", vert_exag=1.0,
                      dx=(e1 - e0) / (ne - 1), dy=(n1 - n0) / (nn - 1))
    ax.imshow(rgb, extent=(e0, e1, n0, n1), origin="upper", interpolation="bilinear", zorder=0, gid="terrain")
    ax.set_xlim(e0, e1)
    ax.set_ylim(n0, n1)
    mappable = ScalarMappable(norm=norm, cmap=cmap)
    mappable.set_array(z)
    return mappable


def ground_track(ax: Axes, result: RunResult, terrain: TerrainLike | None = None) -> None:
    """Ground track (east on x, north on y, equal aspect) with start, goal, capture circle and start–goal line.

    With ``terrain`` (``.bounds`` and vectorised ``.elevation(n, e)``) a
    hillshaded elevation map of the region around the flight is drawn beneath,
    with a colour bar (m MSL).  The largest cross-track error
    (:func:`noe.sim.metrics.cross_track`) is written in a corner.
    """
    route = result.route
    (sn, se), (gn, ge) = route["start_ne"], route["goal_ne"]
    n, e = result.x[:, State.N], result.x[:, State.E]
    halo = [pe.Stroke(linewidth=4, foreground="white"), pe.Normal()] if terrain is not None else None
    if terrain is not None:
        mappable = _draw_terrain(ax, result, terrain)
        ax.figure.colorbar(mappable, ax=ax, label="terrain elevation (m MSL)", shrink=0.85)
    ax.plot([se, ge], [sn, gn], color="k", ls="--", lw=1.2, label="start–goal line", gid="route_line",
            path_effects=halo)
    ax.add_patch(Circle((ge, gn), float(route["capture_radius_m"]), fill=False, ec="k", lw=1.2, ls="-",
                        label=f"capture radius {route['capture_radius_m']:g} m", gid="capture"))
    ax.plot(e, n, color="crimson" if terrain is not None else COLOR["flown"], lw=2.0, label="flown track",
            gid="flown", path_effects=halo)
    ax.plot(se, sn, marker="o", ms=9, color="white", mec="k", ls="none", label="start", gid="start")
    ax.plot(ge, gn, marker="*", ms=15, color="gold", mec="k", ls="none", label="goal", gid="goal")
    ax.plot(e[-1], n[-1], marker="X" if not result.status.ok else "o", ms=9, color=_status_color(result),
            mec="k", ls="none", label=f"end: {result.status.value}", gid="end")
    xt = cross_track(n, e, route["start_ne"], route["goal_ne"])
    if np.any(np.isfinite(xt)):
        i = int(np.nanargmax(np.abs(xt)))
        ax.text(0.01, 0.01, f"max |cross-track error| {abs(xt[i]):.1f} m at t = {result.t[i]:.1f} s",
                transform=ax.transAxes, fontsize="small", va="bottom",
                bbox=dict(boxstyle="round,pad=0.3", fc="white", alpha=0.85), gid="cross_track")
    if terrain is None:
        ax.margins(0.08)
    ax.set_aspect("equal", adjustable="box" if terrain is not None else "datalim")
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title("Ground track")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small", framealpha=0.9)


def tracking_errors_plot(axes: Sequence[Axes], result: RunResult, agl_ref_m: float | None = None) -> None:
    """Errors in n, e, h (m) and ψ (deg) against the reference in force, vs time (4 axes, top to bottom).

    The h panel also shows the AGL error (h − terrain) − AGL reference, with the
    reference ``agl_ref_m`` or, when not given, ``result.route["agl_m"]``; if
    neither exists the panel says so instead of guessing.
    """
    ax_n, ax_e, ax_h, ax_psi = _check_axes(axes, 4, "tracking_errors_plot")
    err = tracking_errors(result.x, result.ref)  # [n, e, h, ψ] m, m, m, rad
    t = result.t
    panels = (
        (ax_n, err[:, OUT["n"]], "north error (m)", "n − n_ref"),
        (ax_e, err[:, OUT["e"]], "east error (m)", "e − e_ref"),
        (ax_h, err[:, OUT["h"]], "altitude error (m)", "h − h_ref"),
        (ax_psi, np.degrees(err[:, OUT["psi"]]), "heading error (deg)", "ψ − ψ_ref"),
    )
    for ax, values, ylabel, label in panels:
        ax.axhline(0.0, color="k", lw=0.7)
        ax.plot(t, values, color=COLOR["flown"], lw=1.4, label=label, gid="error")
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    agl_ref = _agl_reference(result, agl_ref_m)
    if agl_ref is not None:
        ax_h.plot(t, result.agl - agl_ref, color=COLOR["floor"], lw=1.2, ls="--",
                  label=f"AGL error (h − terrain − {agl_ref:g} m)", gid="agl_error")
    else:
        ax_h.text(0.99, 0.02, "AGL reference not recorded in the result: pass agl_ref_m", transform=ax_h.transAxes,
                  ha="right", va="bottom", fontsize="small", color=COLOR["bad"], gid="agl_missing")
    for ax, *_ in panels:
        ax.legend(loc="upper right", fontsize="small", framealpha=0.9)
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
        ax.legend(loc="upper right", fontsize="small", framealpha=0.9)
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
    ax.legend(loc="best", fontsize="small", framealpha=0.9)


# --------------------------------------------------------------------------- pages


def _summary_lines(result: RunResult) -> list[str]:
    """Key numbers of ``result.summary`` (as written by noe.sim.metrics.flight_summary), those present."""
    s = result.summary
    lines = [f"status: {result.status.value}", result.message, ""]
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
                   params: HelicopterParams | None = None) -> Figure:
    """One page: altitude profile, ground track, altitude/AGL error, MPC timing and the summary numbers."""
    fig = Figure(figsize=(14, 10), layout="constrained")
    grid = fig.add_gridspec(3, 2, height_ratios=(1.1, 1.4, 1.0))
    altitude_profile(fig.add_subplot(grid[0, :]), result)
    ground_track(fig.add_subplot(grid[1, 0]), result, terrain)
    right = grid[1, 1].subgridspec(2, 1)
    ax_txt = fig.add_subplot(right[0])
    ax_txt.axis("off")
    ax_txt.text(0.0, 1.0, "\n".join(_summary_lines(result)), transform=ax_txt.transAxes, va="top", ha="left",
                family="monospace", fontsize="small", wrap=True)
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
    ax_u.legend(loc="upper right", fontsize="small")
    ax_err = fig.add_subplot(grid[2, 0])
    err = tracking_errors(result.x, result.ref)
    ax_err.axhline(0.0, color="k", lw=0.7)
    ax_err.plot(result.t, err[:, OUT["h"]], color=COLOR["flown"], label="h − h_ref")
    agl_ref = _agl_reference(result, agl_ref_m)
    if agl_ref is not None:
        ax_err.plot(result.t, result.agl - agl_ref, color=COLOR["floor"], ls="--",
                    label=f"AGL error (ref {agl_ref:g} m)")
    else:
        ax_err.text(0.99, 0.02, "AGL reference not recorded: no AGL error", transform=ax_err.transAxes,
                    ha="right", va="bottom", fontsize="small", color=COLOR["bad"])
    ax_err.set_title("Altitude error")
    ax_err.set_xlabel("time (s)")
    ax_err.set_ylabel("error (m)")
    ax_err.grid(True, alpha=0.3)
    ax_err.legend(loc="upper right", fontsize="small")
    mpc_timing_plot(fig.add_subplot(grid[2, 1]), result)
    fig.suptitle(f"Flight summary — {result.status.value}", color=_status_color(result), fontweight="bold")
    return fig


def save_flight_figures(result: RunResult, out_dir: str | os.PathLike, terrain: TerrainLike | None = None, *,
                        params: HelicopterParams | None = None, agl_ref_m: float | None = None,
                        summary: bool = False, dpi: int = DPI) -> list[Path]:
    """Write the figures of ``FIGURE_FILES`` (and ``summary.png`` if ``summary``) into ``out_dir``; return their
    paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    pages: list[tuple[str, Figure]] = []

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    altitude_profile(fig.add_subplot(), result)
    pages.append((FIGURE_FILES[0], fig))

    fig = Figure(figsize=(9, 8), layout="constrained")
    ground_track(fig.add_subplot(), result, terrain)
    pages.append((FIGURE_FILES[1], fig))

    fig = Figure(figsize=(11, 9), layout="constrained")
    tracking_errors_plot(fig.subplots(4, 1, sharex=True), result, agl_ref_m=agl_ref_m)
    pages.append((FIGURE_FILES[2], fig))

    fig = Figure(figsize=(11, 9), layout="constrained")
    controls_plot(fig.subplots(4, 1, sharex=True), result, params)
    pages.append((FIGURE_FILES[3], fig))

    fig = Figure(figsize=(11, 4.8), layout="constrained")
    mpc_timing_plot(fig.add_subplot(), result)
    pages.append((FIGURE_FILES[4], fig))

    if summary:
        pages.append(("summary.png", summary_figure(result, terrain, agl_ref_m=agl_ref_m, params=params)))

    paths = []
    for name, fig in pages:
        path = out / name
        fig.savefig(path, dpi=dpi, format="png")
        paths.append(path)
    return paths
