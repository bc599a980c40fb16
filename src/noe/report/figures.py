"""Plotly figures of one flight, drawn from a :class:`~noe.sim.result.RunResult`.

Each function takes a result (and a terrain, obstacles, vehicle parameters
where it needs them) and returns a :class:`plotly.graph_objects.Figure`; they
only draw — no physics is computed.  SI in the data, degrees and g only on
the axes (:func:`noe.plots.flight.control_display`).  Every trace carries a
``name`` a test (or a reader of the page) can find again.
"""

from __future__ import annotations

import math

import numpy as np
import plotly.graph_objects as go
from matplotlib import colormaps
from matplotlib.colors import LightSource, Normalize
from plotly.subplots import make_subplots

from noe.control.qp import QPStatus
from noe.obstacles import Cylinder, Wire
from noe.plots.flight import control_display
from noe.vehicle import HelicopterParams, State

TERRAIN_3D_MAX = 140
"""Terrain samples along the longer side of the 3D surface (≈ 140 × 140 vertices at most)."""
TERRAIN_MAP_MAX = 360
"""Terrain samples along the longer side of the hillshade map."""
TRACE_MAX = 5_000
"""Samples kept per line of a state (every k-th beyond it, the last always kept): bounds the file size
(a 700 s flight at 20 Hz keeps every third sample, 0.15 s apart)."""
CONTROL_TRACE_MAX = 20_000
"""The same for the controls, which step every sample: thinning would hide single-step spikes."""
CYLINDER_SIDES = 24
EARTH_RADIUS_M = 6_371_000.0  # hillshade pixel size only
FONT = dict(family="Arial, Helvetica, sans-serif", size=14)
COLOR = {
    "flown": "#1f77b4",
    "track3d": "crimson",
    "reference": "#ff7f0e",
    "floor": "#d62728",
    "terrain": "#8c6d46",
    "map": "#404040",
    "fused": "#2a9d8f",
    "limit": "#595959",
    "ok": "#1a7f37",
    "bad": "#cf222e",
    "qp": "#2ca02c",
    "cylinder": "#2e7d32",
    "wire": "#222222",
}
# gist_earth without its black bottom and white top, as the PNG ground track uses.
_EARTH = colormaps["gist_earth"]
EARTH_STOPS = np.linspace(0.12, 0.92, 11)
TERRAIN_COLORSCALE = [[float(i / 10), "rgb({:.0f},{:.0f},{:.0f})".format(*(255 * np.array(_EARTH(s)[:3])))]
                      for i, s in enumerate(EARTH_STOPS)]


def _thin(n: int, most: int = TRACE_MAX) -> np.ndarray:
    """Indices of at most ``most`` evenly strided samples of n, the last included."""
    if n <= most:
        return np.arange(n)
    idx = np.arange(0, n, int(math.ceil(n / most)))
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _layout(fig: go.Figure, title: str, height: int) -> go.Figure:
    fig.update_layout(title=dict(text=title, x=0.01, xanchor="left"), height=height, font=FONT,
                      template="plotly_white", margin=dict(l=70, r=30, t=70, b=60),
                      legend=dict(bgcolor="rgba(255,255,255,0.85)", bordercolor="#cccccc", borderwidth=1))
    return fig


def distance_flown(result) -> np.ndarray:
    """Cumulative horizontal path length (m) at each sample."""
    n, e = result.x[:, State.N], result.x[:, State.E]
    return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(n), np.diff(e)))])


def update_period_s(result) -> float | None:
    """The MPC update period (s): dt × update steps as recorded, else the median spacing of updates."""
    s = result.settings
    if s.get("dt_s") and s.get("update_steps"):
        return float(s["dt_s"]) * float(s["update_steps"])
    t = np.asarray(result.mpc["t"], dtype=float)
    return float(np.median(np.diff(t))) if t.size > 1 else None


def agl_target_m(result) -> float | None:
    """The AGL the route asked for (m), as recorded."""
    value = result.route.get("agl_m", result.settings.get("agl_m"))
    return None if value is None else float(value)


# --------------------------------------------------------------------------- geometry


def clip_region(region, terrain) -> tuple[float, float, float, float]:
    """(n0, n1, e0, e1), m: ``region`` kept inside the terrain's bounds."""
    n0, n1, e0, e1 = region
    b_n0, b_n1, b_e0, b_e1 = (float(b) for b in terrain.bounds)
    inset = 1e-6 * max(b_n1 - b_n0, b_e1 - b_e0)
    return (max(n0, b_n0 + inset), min(n1, b_n1 - inset), max(e0, b_e0 + inset), min(e1, b_e1 - inset))


def terrain_grid(terrain, region, samples: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """North (nn,), east (ne,) sample positions and elevations (nn, ne), m, at most ``samples`` a side."""
    n0, n1, e0, e1 = region
    step = max(n1 - n0, e1 - e0) / (samples - 1)
    north = np.linspace(n0, n1, max(int(round((n1 - n0) / step)) + 1, 2))
    east = np.linspace(e0, e1, max(int(round((e1 - e0) / step)) + 1, 2))
    N, E = np.meshgrid(north, east, indexing="ij")
    z = np.asarray(terrain.elevation(N.ravel(), E.ravel()), dtype=float).reshape(N.shape)
    return north, east, z


def auto_exaggeration(horizontal_m: float, relief_m: float) -> float:
    """Vertical exaggeration for the 3D view: 1 (true scale) unless the relief is under a tenth of the
    horizontal extent; then the smallest of 2, 3, 5, 10 that brings it to a tenth (10 at most)."""
    if relief_m <= 0 or horizontal_m <= 0 or relief_m >= 0.1 * horizontal_m:
        return 1.0
    for k in (2.0, 3.0, 5.0):
        if k * relief_m >= 0.1 * horizontal_m:
            return k
    return 10.0


def cylinder_mesh(cylinders, sides: int = CYLINDER_SIDES) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) [e, n, h MSL] and triangles (F, 3) of columns (walls and top cap) for placed cylinders."""
    verts, faces = [], []
    a = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    for c in cylinders:
        base = sum(len(v) for v in verts)  # index of this column's first vertex
        ring_e, ring_n = c.e + c.radius_m * np.sin(a), c.n + c.radius_m * np.cos(a)
        bottom = np.column_stack([ring_e, ring_n, np.full(sides, c.base_m)])
        top = np.column_stack([ring_e, ring_n, np.full(sides, c.top_m)])
        centre = np.array([[c.e, c.n, c.top_m]])
        verts.append(np.vstack([bottom, top, centre]))
        for k in range(sides):
            k1 = (k + 1) % sides
            faces += [(base + k, base + k1, base + sides + k), (base + k1, base + sides + k1, base + sides + k),
                      (base + sides + k, base + sides + k1, base + 2 * sides)]
    if not verts:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=int)
    return np.vstack(verts), np.asarray(faces, dtype=int)


def _split(obstacles) -> tuple[list[Cylinder], list[Wire]]:
    obstacles = list(obstacles or ())
    return [o for o in obstacles if isinstance(o, Cylinder)], [o for o in obstacles if isinstance(o, Wire)]


def _label(c: Cylinder) -> str:
    return f"{c.kind} {c.name}".strip() + f": radius {c.radius_m:g} m, {c.height_m:g} m tall"


def _joined(lines) -> tuple[list, list, list]:
    """Polylines of (k, 3) points joined into x, y, z lists with None breaks (one plotly trace)."""
    xs, ys, zs = [], [], []
    for pts in lines:
        xs += [*pts[:, 0].tolist(), None]
        ys += [*pts[:, 1].tolist(), None]
        zs += [*pts[:, 2].tolist(), None]
    return xs, ys, zs


# --------------------------------------------------------------------------- figures


def terrain_3d_figure(result, terrain, obstacles=(), *, region, exaggeration: float | None = None) -> go.Figure:
    """3D terrain surface (east, north, altitude m MSL) with the flown track, the reference and the obstacles.

    ``region`` (n0, n1, e0, e1), m, is what is drawn.  ``exaggeration`` stretches the vertical axis
    (None: :func:`auto_exaggeration`; 1: true scale); the figure has buttons to switch between the two
    and states the factor in its title.
    """
    north, east, z = terrain_grid(terrain, region, TERRAIN_3D_MAX)
    x = result.x
    idx = _thin(len(result.t))
    fig = go.Figure()
    fig.add_trace(go.Surface(x=east, y=north, z=z, colorscale=TERRAIN_COLORSCALE, name="terrain",
                             colorbar=dict(title=dict(text="terrain (m MSL)"), len=0.75, thickness=18),
                             hovertemplate="east %{x:.0f} m<br>north %{y:.0f} m<br>%{z:.0f} m MSL"
                                           "<extra>terrain</extra>",
                             lighting=dict(ambient=0.55, diffuse=0.8, roughness=0.9, specular=0.05),
                             contours=dict(z=dict(show=True, color="rgba(60,40,20,0.35)", width=1,
                                                  start=float(np.floor(np.nanmin(z) / 50) * 50),
                                                  end=float(np.nanmax(z)), size=50))))
    fig.add_trace(go.Scatter3d(x=result.ref[idx, 1], y=result.ref[idx, 0], z=result.ref[idx, 2], mode="lines",
                               name="reference path", line=dict(color=COLOR["reference"], width=4, dash="dash"),
                               hovertemplate="reference<br>%{z:.1f} m MSL<extra></extra>"))
    fig.add_trace(go.Scatter3d(x=x[idx, State.E], y=x[idx, State.N], z=-x[idx, State.D], mode="lines",
                               name="flown track", line=dict(color=COLOR["track3d"], width=6),
                               customdata=result.t[idx],
                               hovertemplate="t = %{customdata:.1f} s<br>%{z:.1f} m MSL<extra>flown</extra>"))
    (sn, se), (gn, ge) = result.route["start_ne"], result.route["goal_ne"]
    ends_h = [float(terrain.elevation(sn, se)), float(terrain.elevation(gn, ge))]
    agl = agl_target_m(result) or 0.0
    fig.add_trace(go.Scatter3d(x=[se, ge], y=[sn, gn], z=[h + agl for h in ends_h], mode="markers+text",
                               text=["start", "goal"], textposition="top center", name="start / goal",
                               marker=dict(size=6, color=["white", "gold"], line=dict(color="black", width=2),
                                           symbol=["circle", "diamond"])))
    cylinders, wires = _split(obstacles)
    if cylinders:
        v, f = cylinder_mesh(cylinders)
        fig.add_trace(go.Mesh3d(x=v[:, 0], y=v[:, 1], z=v[:, 2], i=f[:, 0], j=f[:, 1], k=f[:, 2],
                                color=COLOR["cylinder"], opacity=1.0, flatshading=True, showlegend=True,
                                name=f"trees / poles ({len(cylinders)})", hoverinfo="name",
                                legendgroup="cylinders"))
        fig.add_trace(go.Scatter3d(  # a marker on each top: a 4 m tree is a speck at the scale of a route
            x=[c.e for c in cylinders], y=[c.n for c in cylinders], z=[c.top_m for c in cylinders], mode="markers",
            marker=dict(size=5, color=COLOR["cylinder"], symbol="diamond", line=dict(color="white", width=1)),
            text=[_label(c) for c in cylinders],
            hovertemplate="%{text}<extra></extra>", legendgroup="cylinders", showlegend=False, name="cylinder tops"))
    if wires:
        curves = [np.column_stack([w.curve()[:, 1], w.curve()[:, 0], w.curve()[:, 2]]) for w in wires]
        wx, wy, wz = _joined(curves)
        fig.add_trace(go.Scatter3d(x=wx, y=wy, z=wz, mode="lines", name=f"wires ({len(wires)})",
                                   line=dict(color=COLOR["wire"], width=5), hoverinfo="name"))
        poles = [np.array([[p[1], p[0], b], [p[1], p[0], b + h]]) for w in wires
                 for p, b, h in zip(w.points, w.support_base_m, w.heights_m)]
        px, py, pz = _joined(poles)
        fig.add_trace(go.Scatter3d(x=px, y=py, z=pz, mode="lines", name="wire supports",
                                   line=dict(color="#6d4c41", width=4), hoverinfo="name"))
    n0, n1, e0, e1 = region
    relief = float(np.nanmax(z) - np.nanmin(z))
    heights = np.concatenate([z.ravel(), -x[:, State.D], [c.top_m for c in cylinders]])
    span_z = max(float(np.nanmax(heights) - np.nanmin(heights)), 1.0)
    side = max(n1 - n0, e1 - e0)
    k = auto_exaggeration(side, relief) if exaggeration is None else float(exaggeration)

    def ratio(factor):
        return dict(x=(e1 - e0) / side, y=(n1 - n0) / side, z=max(factor * span_z / side, 0.02))

    d = np.array([ge - se, gn - sn], dtype=float)  # route direction in (east, north)
    d = d / (np.hypot(*d) or 1.0)
    left = np.array([-d[1], d[0]])
    eye = 1.25 * (math.sin(math.radians(55)) * left - math.cos(math.radians(55)) * d)  # behind the start, to its left
    scale_text = "true vertical scale" if k == 1.0 else f"vertical exaggeration ×{k:g}"
    fig.update_layout(
        scene=dict(xaxis=dict(title=dict(text="east (m)")), yaxis=dict(title=dict(text="north (m)")),
                   zaxis=dict(title=dict(text="altitude (m MSL)"), nticks=5), aspectmode="manual",
                   aspectratio=ratio(k), camera=dict(eye=dict(x=float(eye[0]), y=float(eye[1]), z=0.9))),
        legend=dict(x=0.01, y=0.98),
    )
    if k != 1.0:
        fig.update_layout(updatemenus=[dict(
            type="buttons", direction="right", x=0.99, xanchor="right", y=1.08, yanchor="top", showactive=True,
            buttons=[dict(label=f"×{k:g} vertical", method="relayout", args=[{"scene.aspectratio": ratio(k)}]),
                     dict(label="true scale", method="relayout", args=[{"scene.aspectratio": ratio(1.0)}])])])
    return _layout(fig, f"3D view — terrain, flown track, reference and obstacles ({scale_text})", 660)


def profile_figure(result) -> go.Figure:
    """Altitude (m MSL) and height above the terrain (m) against the horizontal distance flown (m).

    Top: terrain under the vehicle, altitude floor, reference and flown altitude (a flight whose map is
    not the truth: the truth filled, the map and the fused map as flown under the vehicle as lines).
    Bottom: AGL flown, the AGL target (when recorded) and the floor's height above the terrain.
    """
    s = distance_flown(result)
    idx = _thin(len(s))
    s, h, ground = s[idx], result.h[idx], result.terrain[idx]
    floor, ref_h = result.floor[idx], result.ref[idx, 2]
    fig = make_subplots(rows=2, cols=1, shared_xaxes=True, vertical_spacing=0.08, row_heights=[0.55, 0.45],
                        subplot_titles=("Altitude", "Height above the terrain (AGL)"))
    others = [(a[idx], name, key) for a, name, key in (
        (result.map_terrain, "map under vehicle", "map"),
        (result.fused_terrain, "fused map under vehicle (as flown)", "fused")) if a is not None]
    lowest = float(np.nanmin(np.concatenate([ground, h, *(a for a, _, _ in others)])))
    highest = float(np.nanmax(np.concatenate([ground, h, ref_h, floor, *(a for a, _, _ in others)])))
    pad = max(0.06 * (highest - lowest), 5.0)
    hover = "%{x:.0f} m flown<br>%{y:.1f} m<extra>%{fullData.name}</extra>"
    fig.add_trace(go.Scatter(x=s, y=ground, name="truth terrain under vehicle" if others else "terrain under vehicle",
                             fill="tozeroy", mode="lines", line=dict(color=COLOR["terrain"], width=1),
                             fillcolor="rgba(140,109,70,0.45)", hovertemplate=hover, legendgroup="terrain"), 1, 1)
    for values, name, key in others:
        fig.add_trace(go.Scatter(x=s, y=values, name=name, mode="lines", hovertemplate=hover, legendgroup=key,
                                 line=dict(color=COLOR[key], width=1.3, dash="dashdot" if key == "map" else None)),
                      1, 1)
    fig.add_trace(go.Scatter(x=s, y=floor, name="altitude floor", mode="lines",
                             line=dict(color=COLOR["floor"], width=1.5, dash="dot"), hovertemplate=hover,
                             legendgroup="floor"), 1, 1)
    fig.add_trace(go.Scatter(x=s, y=ref_h, name="reference", mode="lines", legendgroup="reference",
                             line=dict(color=COLOR["reference"], width=1.5, dash="dash"), hovertemplate=hover), 1, 1)
    fig.add_trace(go.Scatter(x=s, y=h, name="flown altitude", mode="lines", line=dict(color=COLOR["flown"], width=2),
                             hovertemplate=hover, legendgroup="flown"), 1, 1)
    fig.update_yaxes(range=[lowest - pad, highest + pad], title_text="altitude (m MSL)", row=1, col=1)

    agl = h - ground
    floor_agl = floor - ground
    target = agl_target_m(result)
    fig.add_trace(go.Scatter(x=s, y=floor_agl, name="floor above terrain", mode="lines",
                             line=dict(color=COLOR["floor"], width=1.5, dash="dot"), hovertemplate=hover,
                             legendgroup="floor", showlegend=False), 2, 1)
    fig.add_trace(go.Scatter(x=s, y=ref_h - ground, name="reference above terrain", mode="lines",
                             legendgroup="reference", showlegend=False, hovertemplate=hover,
                             line=dict(color=COLOR["reference"], width=1.5, dash="dash")), 2, 1)
    if target is not None:
        fig.add_trace(go.Scatter(x=[s[0], s[-1]], y=[target, target], name=f"AGL target {target:g} m", mode="lines",
                                 line=dict(color="#8250df", width=1.2, dash="dot"),
                                 hovertemplate="AGL target %{y:g} m<extra></extra>"), 2, 1)
    fig.add_trace(go.Scatter(x=s, y=agl, name="flown AGL", mode="lines", line=dict(color=COLOR["flown"], width=2),
                             hovertemplate=hover, legendgroup="flown", showlegend=False), 2, 1)
    fig.add_hline(y=0.0, line=dict(color=COLOR["terrain"], width=2), row=2, col=1)
    top = float(np.nanmax(np.concatenate([agl, floor_agl, ref_h - ground, [target or 0.0]])))
    bottom = min(float(np.nanmin(agl)), 0.0)
    fig.update_yaxes(range=[bottom - 0.05 * (top - bottom) - 0.5, top + 0.08 * (top - bottom) + 0.5],
                     title_text="height above terrain (m)", row=2, col=1)
    fig.update_xaxes(title_text="horizontal distance flown (m)", row=2, col=1)
    fig.add_trace(go.Scatter(x=[s[-1]], y=[h[-1]], mode="markers", name=f"end: {result.status.value}",
                             marker=dict(size=11, color=COLOR["ok"] if result.status.ok else COLOR["bad"],
                                         symbol="circle" if result.status.ok else "x", line=dict(color="black",
                                                                                                 width=1))), 1, 1)
    fig.update_layout(legend=dict(orientation="h", x=0.0, y=-0.12, yanchor="top"))
    return _layout(fig, "Altitude and AGL against the distance flown", 720)


def controls_figure(result, params: HelicopterParams | None = None) -> go.Figure:
    """The four controls applied (held over each step) against time, with their limits dashed.

    Limits are ``params.u_min``/``u_max`` (default ``HelicopterParams()``); thrusts in g, cyclic in deg.
    """
    params = params or HelicopterParams()
    display = control_display(params)
    fig = make_subplots(rows=4, cols=1, shared_xaxes=True, vertical_spacing=0.045,
                        subplot_titles=[f"{name} — {label}" for label, name in
                                        ((lab, nm) for _, lab, nm in display.values())])
    idx = _thin(len(result.t), CONTROL_TRACE_MAX)
    t = result.t[idx]
    for row, (c, (scale, ylabel, _name)) in enumerate(display.items(), start=1):
        values = result.u[idx, c] * scale
        lo, hi = float(params.u_min[c] * scale), float(params.u_max[c] * scale)
        fig.add_trace(go.Scatter(x=t, y=values, mode="lines", line=dict(color=COLOR["flown"], width=1.6, shape="hv"),
                                 name="applied", legendgroup="applied", showlegend=row == 1,
                                 hovertemplate=f"t = %{{x:.2f}} s<br>{ylabel} = %{{y:.3g}}<extra></extra>"), row, 1)
        fig.add_trace(go.Scatter(x=[t[0], t[-1], None, t[0], t[-1]], y=[lo, lo, None, hi, hi], mode="lines",
                                 line=dict(color=COLOR["limit"], width=1.4, dash="dash"), name="limits",
                                 legendgroup="limits", showlegend=row == 1,
                                 hovertemplate=f"limit {ylabel} = %{{y:.3g}}<extra></extra>"), row, 1)
        finite = values[np.isfinite(values)]
        span_lo = min(lo, float(finite.min())) if finite.size else lo
        span_hi = max(hi, float(finite.max())) if finite.size else hi
        pad = 0.06 * (span_hi - span_lo)
        fig.update_yaxes(title_text=ylabel, range=[span_lo - pad, span_hi + pad], row=row, col=1)
    fig.update_xaxes(title_text="time (s)", row=4, col=1)
    fig.update_layout(legend=dict(orientation="h", x=1.0, xanchor="right", y=1.06, yanchor="bottom"))
    return _layout(fig, "Controls applied against their limits", 900)


def timing_figure(result) -> go.Figure:
    """QP and whole-iteration time (ms) per MPC update against time, with the update period (the real-time
    budget) and non-optimal updates and supervisor interventions marked.  Log y when times spread > 30×."""
    mpc = result.mpc
    fig = go.Figure()
    t = np.asarray(mpc["t"], dtype=float)
    if t.size == 0:
        fig.add_annotation(text="no MPC updates recorded", x=0.5, y=0.5, xref="paper", yref="paper",
                           showarrow=False)
        return _layout(fig, "MPC timing per update", 420)
    it_ms = np.asarray(mpc["iteration_ms"], dtype=float)
    qp_ms = np.asarray(mpc["qp_ms"], dtype=float)
    for values, name, color in ((it_ms, "whole MPC iteration", COLOR["flown"]), (qp_ms, "QP solve", COLOR["qp"])):
        finite = values[np.isfinite(values)]
        med = f" (median {np.median(finite):.3g} ms)" if finite.size else " (no data)"
        fig.add_trace(go.Scatter(x=t, y=values, mode="lines+markers" if t.size <= 300 else "lines", name=name + med,
                                 line=dict(color=color, width=1.2), marker=dict(size=4),
                                 hovertemplate="t = %{x:.1f} s<br>%{y:.3g} ms<extra>" + name + "</extra>"))
    period = update_period_s(result)
    if period is not None:
        fig.add_trace(go.Scatter(x=[t[0], t[-1]], y=[1e3 * period] * 2, mode="lines",
                                 name=f"update period {1e3 * period:g} ms (real-time budget)",
                                 line=dict(color=COLOR["bad"], width=1.5, dash="dash"),
                                 hovertemplate="update period %{y:g} ms<extra></extra>"))
    status = np.asarray(mpc["status"]).astype(str)
    bad = status != QPStatus.OPTIMAL.value
    for name in sorted(set(status[bad])):
        sel = status == name
        fig.add_trace(go.Scatter(x=t[sel], y=it_ms[sel], mode="markers", name=f"QP {name} ({int(sel.sum())})",
                                 marker=dict(symbol="x", size=10, color=COLOR["bad"], line=dict(width=2))))
    inter = np.asarray(mpc["intervention"]).astype(str)
    for name in sorted(set(inter[inter != ""])):
        sel = inter == name
        fig.add_trace(go.Scatter(x=t[sel], y=it_ms[sel], mode="markers", name=f"supervisor: {name} ({int(sel.sum())})",
                                 marker=dict(symbol="triangle-up", size=9, color="#8250df")))
    both = np.concatenate([it_ms, qp_ms, [1e3 * period] if period else []])
    positive = both[np.isfinite(both) & (both > 0)]
    if positive.size and positive.max() / positive.min() > 30.0:
        fig.update_yaxes(type="log", dtick=1, tickformat="~g")  # a label per decade: 0.1, 1, 10, 100 ms
    else:
        fig.update_yaxes(rangemode="tozero")
    fig.update_xaxes(title_text="time (s)")
    fig.update_yaxes(title_text="time per update (ms)")
    fig.update_layout(legend=dict(orientation="h", x=0.0, y=-0.2, yanchor="top"))
    optimal = "all updates optimal" if not bad.any() else f"{int(bad.sum())} of {t.size} updates not optimal"
    return _layout(fig, f"MPC timing per update ({t.size} updates; {optimal})", 460)


def _hillshade_rgba(z: np.ndarray, dx_m: float, dy_m: float) -> tuple[np.ndarray, float, float]:
    """Soft-light hillshade of ``z`` (rows south → north) as RGBA uint8, transparent where z is NaN."""
    valid = np.isfinite(z)
    lo, hi = float(np.nanmin(z)), float(np.nanmax(z))
    if hi <= lo:
        lo, hi = lo - 1.0, hi + 1.0
    filled = np.where(valid, z, np.nanmean(z))
    cmap = colormaps["gist_earth"].resampled(256)
    colors = cmap(np.linspace(0.12, 0.92, 256))
    from matplotlib.colors import ListedColormap

    light = LightSource(azdeg=315, altdeg=45)
    # LightSource wants row 0 at the north edge.
    rgb = light.shade(filled[::-1], cmap=ListedColormap(colors), norm=Normalize(lo, hi), blend_mode="soft",
                      vert_exag=1.0, dx=dx_m, dy=dy_m)[::-1]
    rgba = (255 * np.clip(rgb, 0, 1)).astype(np.uint8)
    rgba[..., 3] = np.where(valid, 255, 0)
    return rgba, lo, hi


hillshade_rgba = _hillshade_rgba
"""Shared with the campaign report's failure map."""
layout = _layout
"""The figures' common layout (title, font, template, margins): shared with the campaign report."""


def map_figure(result, terrain=None, frame=None, obstacles=(), *, region=None) -> go.Figure:
    """Map: the flown track, reference, start/goal, capture circle and obstacles over a hillshade.

    With a ``frame`` (:class:`noe.terrain.LocalFrame`) the axes are longitude/latitude (deg, equal
    ground scale); without one, east/north (m).  Without a ``terrain`` the hillshade is left out.
    """
    if frame is not None:
        def project(n, e):
            lat, lon = frame.to_geodetic(np.asarray(n, float), np.asarray(e, float))
            return np.asarray(lon), np.asarray(lat)
        xlabel, ylabel = "longitude (deg)", "latitude (deg)"
        hover = "lon %{x:.5f}°<br>lat %{y:.5f}°"
    else:
        def project(n, e):
            return np.asarray(e, float), np.asarray(n, float)
        xlabel, ylabel = "east (m)", "north (m)"
        hover = "east %{x:.0f} m<br>north %{y:.0f} m"
    fig = go.Figure()
    if terrain is not None and region is not None:
        n0, n1, e0, e1 = region
        cn = np.array([n0, n0, n1, n1])
        ce = np.array([e0, e1, e0, e1])
        cx, cy = project(cn, ce)
        x0, x1, y0, y1 = float(cx.min()), float(cx.max()), float(cy.min()), float(cy.max())
        if frame is not None:
            lat_mid = 0.5 * (y0 + y1)
            width_m = math.radians(x1 - x0) * EARTH_RADIUS_M * math.cos(math.radians(lat_mid))
            height_m = math.radians(y1 - y0) * EARTH_RADIUS_M
        else:
            width_m, height_m = x1 - x0, y1 - y0
        step = max(width_m, height_m) / (TERRAIN_MAP_MAX - 1)
        nx, ny = max(int(width_m / step) + 1, 2), max(int(height_m / step) + 1, 2)
        xs, ys = np.linspace(x0, x1, nx), np.linspace(y0, y1, ny)
        X, Y = np.meshgrid(xs, ys)
        if frame is not None:
            N, E = frame.to_local(Y.ravel(), X.ravel())
        else:
            N, E = Y.ravel(), X.ravel()
        inside = np.asarray(terrain.contains(N, E), dtype=bool) & (N >= n0) & (N <= n1) & (E >= e0) & (E <= e1)
        z = np.full(N.shape, np.nan)
        z[inside] = terrain.elevation(N[inside], E[inside])
        z = z.reshape(X.shape)
        rgba, lo, hi = _hillshade_rgba(z, width_m / (nx - 1), height_m / (ny - 1))
        fig.add_trace(go.Image(z=rgba, colormodel="rgba", x0=x0, dx=(x1 - x0) / (nx - 1), y0=y0,
                               dy=(y1 - y0) / (ny - 1), hoverinfo="skip", name="hillshade"))
        # Invisible, for the hover read-out and the colour bar: every other sample, in float32 (0.1 mm at 4 km).
        fig.add_trace(go.Heatmap(x=xs[::2], y=ys[::2], z=z[::2, ::2].astype(np.float32), colorscale=TERRAIN_COLORSCALE,
                                 zmin=lo, zmax=hi, opacity=0.0,
                                 name="terrain", colorbar=dict(title=dict(text="terrain (m MSL)"), thickness=18),
                                 hovertemplate=hover + "<br>%{z:.0f} m MSL<extra>terrain</extra>"))
    route = result.route
    idx = _thin(len(result.t))
    rx, ry = project(result.ref[idx, 0], result.ref[idx, 1])
    fig.add_trace(go.Scatter(x=rx, y=ry, mode="lines", name="reference path",
                             line=dict(color=COLOR["reference"], width=2.5, dash="dash"), hoverinfo="skip"))
    fx, fy = project(result.x[idx, State.N], result.x[idx, State.E])
    fig.add_trace(go.Scatter(x=fx, y=fy, mode="lines", name="flown track", line=dict(color=COLOR["track3d"], width=3),
                             customdata=result.t[idx],
                             hovertemplate=hover + "<br>t = %{customdata:.1f} s<extra>flown</extra>"))
    a = np.linspace(0, 2 * np.pi, 73)
    (gn, ge), r = route["goal_ne"], float(route["capture_radius_m"])
    qx, qy = project(gn + r * np.cos(a), ge + r * np.sin(a))
    fig.add_trace(go.Scatter(x=qx, y=qy, mode="lines", name=f"capture radius {r:g} m",
                             line=dict(color="black", width=1.2), hoverinfo="skip"))
    cylinders, wires = _split(obstacles)
    if cylinders:
        xs_, ys_ = [], []
        for c in cylinders:
            px, py = project(c.n + c.radius_m * np.cos(a), c.e + c.radius_m * np.sin(a))
            xs_ += [*px.tolist(), None]
            ys_ += [*py.tolist(), None]
        fig.add_trace(go.Scatter(x=xs_, y=ys_, mode="lines", fill="toself", fillcolor="rgba(46,125,50,0.8)",
                                 line=dict(color="#1b5e20", width=1), name=f"trees / poles ({len(cylinders)})",
                                 hoverinfo="skip", legendgroup="cylinders"))
        cx_, cy_ = project([c.n for c in cylinders], [c.e for c in cylinders])
        fig.add_trace(go.Scatter(x=cx_, y=cy_, mode="markers", legendgroup="cylinders", showlegend=False,
                                 marker=dict(size=9, color=COLOR["cylinder"], symbol="diamond",
                                             line=dict(color="white", width=1)), name="cylinder centres",
                                 text=[_label(c) for c in cylinders],
                                 hovertemplate="%{text}<extra></extra>"))
    if wires:
        xs_, ys_ = [], []
        for w in wires:
            px, py = project(w.points[:, 0], w.points[:, 1])
            xs_ += [*px.tolist(), None]
            ys_ += [*py.tolist(), None]
        fig.add_trace(go.Scatter(x=xs_, y=ys_, mode="lines+markers", name=f"wires ({len(wires)})",
                                 line=dict(color=COLOR["wire"], width=2.5), marker=dict(size=6, symbol="square"),
                                 hoverinfo="name"))
    (sn, se) = route["start_ne"]
    sx, sy = project([sn], [se])
    gx, gy = project([gn], [ge])
    fig.add_trace(go.Scatter(x=sx, y=sy, mode="markers", name="start",
                             marker=dict(size=12, color="white", line=dict(color="black", width=2))))
    fig.add_trace(go.Scatter(x=gx, y=gy, mode="markers", name="goal",
                             marker=dict(size=16, color="gold", symbol="star", line=dict(color="black", width=1))))
    fig.update_xaxes(title_text=xlabel, showgrid=True, zeroline=False, constrain="domain")
    fig.update_yaxes(title_text=ylabel, showgrid=True, zeroline=False, autorange=True,
                     scaleanchor="x", scaleratio=(1.0 / math.cos(math.radians(float(np.nanmean(fy))))
                                                  if frame is not None else 1.0))
    if frame is not None:
        fig.update_xaxes(tickformat=".3f")
        fig.update_yaxes(tickformat=".3f")
    fig.update_layout(legend=dict(orientation="h", x=0.0, y=-0.12, yanchor="top"))
    shade = "" if terrain is not None else " (no terrain: see the note above)"
    return _layout(fig, f"Map — flown track over the terrain{shade}", 700)
