"""The robustness grid of the principal controller issue (issue 11), flown for controller variants side by side.

Classes (``CLASSES``), each a list of flight specs (:func:`grid`):

* ``turns``: started trimmed at speed but 30/60/90/135/180° off the
  start→goal line (heading turned to the *left*, ψ₀ = ψ_line − offset, body
  velocities kept, so the vehicle flies off the line), at 5/10/15/20 m/s, on
  flat terrain (800 m east, as ``tests/control/test_mpc.py``) and on the Mt.
  Adams scenario (``scenarios/mt_adams.toml``, 3.6 km south): 40 flights.
* ``corners``: three 1 km legs on Mt. Adams from the start of
  ``mt_adams.toml`` (first leg south), both corners turning right by
  45°/45°, 60°/90° and 90°/90°, at 10 and 20 kts; leg k+1 starts from leg k's
  final state (inside the 10 m capture radius of the corner) with a fresh
  controller; one terrain and frame for all three legs.
* ``steep``: level trimmed start at 30 kts onto the steepest DTED0 slopes of
  the embedded tiles: every post-to-post pair (N–S, E–W, both diagonals) of
  w122/n45+n46 steeper than 40° (:func:`steep_post_pairs`; all five are on
  Mt. Rainier's north face), flown up and down along the pair from 500 m
  before it to 500 m past it; a flight is flown only where a steady trimmed
  climb/descent at the pair's slope exists at that speed (else ``no_trim``).
* ``rainier``: the steepest straight 1.5 km lines on Mt. Rainier
  (:func:`steepest_lines`), up and down, at 10/20/30/45 kts.
* ``obstacles``: 40 random obstacles (200 m corridor, the scenario defaults)
  on Mt. Adams 46.23, −121.54 → 46.1976, −121.54 at 20 kts, seeds 1–50.
* ``mismatch``: ``mt_adams.toml`` at 10 and 20 kts with the truth plant
  :class:`noe.world.TruthPlant`: none, a 10 m/s crosswind (from the right of
  the route), mass +20 %, mass −20 %, a 0.2 s first-order lag on all four
  actuators, and all three together (±20 %).
* ``bases``: ``mt_adams.toml`` (10 kts) with 5, 8, 10 and 15 Laguerre functions.

A controller *variant* is a dict of :class:`noe.control.MPCConfig` field
overrides applied on top of the flight's own settings, plus an optional
``"reference"``: ``"route"`` (noe's default, the route line joined by a
feasible turn) or ``"redraw"`` (the thesis' line redrawn from the vehicle),
``"supervise"`` (default true, as ``noe fly``: noe.control.supervisor) and
``"speed_adaptation"`` (default true, as ``noe fly``: noe.guidance.speed).
``VARIANTS``: ``default`` = {} (what ``noe fly`` flies: pre-stabilised MPC,
route line, supervisor, speed adaptation); ``fixed-speed`` = the default without the speed
adaptation; ``thesis`` = the open-loop MPC, the
redrawn line, no supervisor, the nominal speed throughout (the form the grid was
first measured on); ``stabilised`` = the
thesis form with the stabilised nominal.  Every flight
of a Mt. Adams / Rainier class is set up as ``noe fly`` would set it up
(``noe.mission.prepare_flight``: embedded DTED0, local frame at the start,
25 m bicubic grid, default solver) and flown by ``noe.sim.run_closed_loop``;
flights go through :mod:`noe.studies.sweep` (parallel, resumable).  A job
carries a fingerprint of the flight code (``src/noe`` without the CLI,
benchmarks, plots and other studies), so cached flights are reused only for
unchanged code.

Run ``python -m noe.studies.robustness [--variants default,stabilised]
[--classes turns,corners,...] [--quick] [--workers N]``; writes
``reports/robustness/robustness.csv`` and ``robustness.md``.
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import subprocess
import sys
import time
from dataclasses import fields, replace
from pathlib import Path

import numpy as np

from noe.studies import common
from noe.studies.sweep import run_sweep
from noe.units import KNOT_MPS

TITLE = "Robustness grid (issue 11): turns, chained corners, steep entries, late obstacles, plant mismatch, bases"

CLASSES = ("turns", "corners", "steep", "rainier", "ahead", "obstacles", "mismatch", "bases")
CLASS_TITLES = {
    "turns": "Turn grid: started 30–180° off the line at 5–20 m/s, flat and Mt. Adams",
    "corners": "Chained legs: three 1 km legs on Mt. Adams, each from the previous leg's final state",
    "steep": "Steep entries at 30 kts: level trimmed start onto the steepest DTED0 slopes",
    "rainier": "The steepest 1.5 km lines on Mt. Rainier at 10/20/30/45 kts",
    "ahead": "Slopes seen ahead: 300 m of level ground, then a ±40–60° plane, at 30/45/55 kts (speed adaptation)",
    "obstacles": "Late obstacles: 40 random obstacles, Mt. Adams, 20 kts, seeds 1–50",
    "mismatch": "Plant mismatch on Mt. Adams: crosswind, mass ±20 %, actuator lag",
    "bases": "Basis counts: 5, 8, 10, 15 Laguerre functions on Mt. Adams",
}
VARIANTS = {"default": {},
            "fixed-speed": {"speed_adaptation": False},
            "thesis": {"inner_loop": "off", "basis_scaling": "none", "reference": "redraw", "supervise": False,
                       "speed_adaptation": False},
            "stabilised": {"inner_loop": "off", "basis_scaling": "none", "nominal": "stabilised", "reference": "redraw",
                           "supervise": False, "speed_adaptation": False}}
"""Registered controller variants: MPCConfig field overrides and the lateral reference."""

ADAMS_DEM = "embedded:mt_adams"
MT_ADAMS = {"start": [46.1934, -121.4974], "goal": [46.1610, -121.4974], "speed_kts": 10.0}
"""The route of ``scenarios/mt_adams.toml`` (a test checks they agree)."""
OBSTACLE_ROUTE = {"start": [46.23, -121.54], "goal": [46.1976, -121.54]}
FLAT_GOAL = [0.0, 800.0]

TURN_SPEEDS_MPS = (5.0, 10.0, 15.0, 20.0)
TURN_OFFSETS_DEG = (30, 60, 90, 135, 180)
CORNERS_DEG = ((45, 45), (60, 90), (90, 90))
CORNER_SPEEDS_KTS = (10, 20)
LEG_M = 1000.0
STEEP_MIN_DEG = 40.0
STEEP_SPEED_KTS = 30
STEEP_LEAD_M = 500.0
RAINIER_SPEEDS_KTS = (10, 20, 30, 45)
RAINIER_LINE_M = 1500.0
OBSTACLE_SEEDS = tuple(range(1, 51))
OBSTACLE_COUNT = 40
MISMATCH_SPEEDS_KTS = (10, 20)
CROSSWIND_MPS = 10.0
MASS_SCALES = (1.2, 0.8)
LAG_S = 0.2
BASIS_COUNTS = (5, 8, 10, 15)
XT_TARGET_M = 2.0
AGL_TARGET_M = 0.3

STEEP_POSTS = (
    # (slope °, lower post (lat, lon, m), upper post (lat, lon, m)) — steep_post_pairs(40) on w122/n45+n46
    (49.2, (46.875, -121.766667, 2956.0), (46.866667, -121.766667, 4029.0)),
    (48.3, (46.875, -121.775, 3040.0), (46.866667, -121.775, 4081.0)),
    (45.0, (46.875, -121.766667, 2956.0), (46.866667, -121.775, 4081.0)),
    (42.7, (46.875, -121.758333, 2994.0), (46.866667, -121.766667, 4029.0)),
    (41.4, (46.875, -121.775, 3040.0), (46.866667, -121.766667, 4029.0)),
)
"""The DTED0 post pairs steeper than 40° (all on Mt. Rainier's north face); regenerated by :func:`steep_post_pairs`."""

RAINIER_LINES = (
    # (mean slope °, lower end (lat, lon), upper end (lat, lon)) — steepest_lines() on the 25 m grid
    (43.8, (46.87901, -121.769484), (46.865549, -121.770854)),  # north face (Willis Wall), heading 184° up
    (36.5, (46.86799, -121.742922), (46.85845, -121.756834)),  # north-east flank, heading 225° up
    (35.0, (46.831334, -121.749814), (46.843462, -121.758432)),  # south flank, heading 334° up
)
"""The steepest straight 1.5 km lines on Mt. Rainier; regenerated by :func:`steepest_lines`."""

FLIGHT_VERSION = 1
"""Bumped when ``fly_spec`` changes what it measures (part of every job, so cached flights are re-flown)."""


# ------------------------------------------------------------------------ the grid as data


def _kts(v_kts: float) -> float:
    return float(v_kts) * KNOT_MPS


def _spec(name, cls, terrain, speed_mps, *, start=None, goal=None, legs=None, heading_offset_deg=0.0,
          mismatch=None, mpc=None, obstacles=None, climb_check_deg=None, note=""):
    spec = {"name": name, "class": cls, "terrain": terrain, "speed_mps": float(speed_mps),
            "heading_offset_deg": float(heading_offset_deg), "mismatch": dict(mismatch or {}),
            "mpc": dict(mpc or {}), "note": note}
    if legs is not None:
        spec["legs"] = [list(p) for p in legs]
    else:
        spec["start"], spec["goal"] = list(start), list(goal)
    if obstacles:
        spec["obstacles"] = dict(obstacles)
    if climb_check_deg is not None:
        spec["climb_check_deg"] = float(climb_check_deg)
    return spec


def _offset_ll(lat, lon, dn, de):
    from noe.terrain import LocalFrame

    la, lo = LocalFrame(lat, lon).to_geodetic(dn, de)
    return [round(float(la), 6), round(float(lo), 6)]


def _line_through(a_ll, b_ll, before_m, after_m):
    """(start, goal) lat/lon on the line a→b, from ``before_m`` before a to ``after_m`` past b."""
    from noe.terrain import LocalFrame

    fr = LocalFrame(*a_ll)
    bn, be = (float(c) for c in fr.to_local(*b_ll))
    length = math.hypot(bn, be)
    un, ue = bn / length, be / length
    s0, s1 = -before_m, length + after_m
    return ([round(float(c), 6) for c in fr.to_geodetic(s0 * un, s0 * ue)],
            [round(float(c), 6) for c in fr.to_geodetic(s1 * un, s1 * ue)])


def turn_specs() -> list[dict]:
    out = []
    for terrain in ("flat", ADAMS_DEM):
        tag = "flat" if terrain == "flat" else "adams"
        for v in TURN_SPEEDS_MPS:
            for a in TURN_OFFSETS_DEG:
                start, goal = ([0.0, 0.0], FLAT_GOAL) if terrain == "flat" else (MT_ADAMS["start"], MT_ADAMS["goal"])
                out.append(_spec(f"turn_{tag}_v{v:g}_a{a}", "turns", terrain, v, start=start, goal=goal,
                                 heading_offset_deg=a))
    return out


def corner_waypoints(turns_deg, start=MT_ADAMS["start"], first_heading_deg=180.0, leg_m=LEG_M) -> list[list[float]]:
    """Lat/lon of the four waypoints of three legs: first heading, then right turns by ``turns_deg``."""
    from noe.terrain import LocalFrame

    fr = LocalFrame(*start)
    pts, n, e, psi = [list(start)], 0.0, 0.0, math.radians(first_heading_deg)
    for k in range(3):
        if k:
            psi += math.radians(turns_deg[k - 1])
        n, e = n + leg_m * math.cos(psi), e + leg_m * math.sin(psi)
        pts.append([round(float(c), 6) for c in fr.to_geodetic(n, e)])
    return pts


def corner_specs() -> list[dict]:
    return [_spec(f"corners_{a}-{b}_{v}kts", "corners", ADAMS_DEM, _kts(v), legs=corner_waypoints((a, b)),
                  note=f"S, then right {a}°, right {b}°")
            for a, b in CORNERS_DEG for v in CORNER_SPEEDS_KTS]


def steep_specs() -> list[dict]:
    out = []
    for i, (slope, low, high) in enumerate(STEEP_POSTS, 1):
        up = _line_through(low[:2], high[:2], STEEP_LEAD_M, STEEP_LEAD_M)
        for direction, (start, goal), sign in (("up", up, 1.0), ("down", up[::-1], -1.0)):
            out.append(_spec(f"steep{i}_{slope:g}deg_{direction}", "steep", ADAMS_DEM, _kts(STEEP_SPEED_KTS),
                             start=start, goal=goal, climb_check_deg=sign * slope,
                             note=f"posts ({low[0]:.4f}, {low[1]:.4f}) {low[2]:.0f} m → ({high[0]:.4f}, "
                                  f"{high[1]:.4f}) {high[2]:.0f} m, {slope:g}°"))
    return out


def rainier_specs() -> list[dict]:
    out = []
    for i, (slope, low, high) in enumerate(RAINIER_LINES, 1):
        for direction, (start, goal) in (("up", (low, high)), ("down", (high, low))):
            for v in RAINIER_SPEEDS_KTS:
                out.append(_spec(f"rainier{i}_{direction}_{v}kts", "rainier", ADAMS_DEM, _kts(v), start=start,
                                 goal=goal, note=f"mean slope {slope:g}° over {RAINIER_LINE_M:g} m"))
    return out


def obstacle_specs(seeds=OBSTACLE_SEEDS) -> list[dict]:
    return [_spec(f"obstacles_seed{s}", "obstacles", ADAMS_DEM, _kts(20), start=OBSTACLE_ROUTE["start"],
                  goal=OBSTACLE_ROUTE["goal"], obstacles={"random_count": OBSTACLE_COUNT, "random_seed": s})
            for s in seeds]


MISMATCH_CASES = {
    "none": {},
    "wind": {"crosswind_mps": CROSSWIND_MPS},
    "mass+20": {"mass_scale": 1.2},
    "mass-20": {"mass_scale": 0.8},
    "lag": {"actuator_tau_s": LAG_S},
    "all+20": {"crosswind_mps": CROSSWIND_MPS, "mass_scale": 1.2, "actuator_tau_s": LAG_S},
    "all-20": {"crosswind_mps": CROSSWIND_MPS, "mass_scale": 0.8, "actuator_tau_s": LAG_S},
}


def mismatch_specs() -> list[dict]:
    return [_spec(f"mismatch_{case}_{v}kts", "mismatch", ADAMS_DEM, _kts(v), start=MT_ADAMS["start"],
                  goal=MT_ADAMS["goal"], mismatch=m)
            for v in MISMATCH_SPEEDS_KTS for case, m in MISMATCH_CASES.items()]


def basis_specs() -> list[dict]:
    return [_spec(f"bases_laguerre{n}", "bases", ADAMS_DEM, _kts(MT_ADAMS["speed_kts"]), start=MT_ADAMS["start"],
                  goal=MT_ADAMS["goal"], mpc={"basis": ["laguerre", n]}) for n in BASIS_COUNTS]


AHEAD_LEVEL_M = 300.0
AHEAD_SLOPES_DEG = (40, 50, 60, -40, -50, -60)
AHEAD_SPEEDS_KTS = (30, 45, 55)


def ahead_specs() -> list[dict]:
    """Synthetic: level ground for ``AHEAD_LEVEL_M``, then a plane (``noe.terrain.Ramp(level_m=…)``) flown for
    40 s (≥ 400 m) of its length; trimmed level start at speed.  The steep part is seen 300 m ahead, so a
    slowdown has room (and the entry from level flight is what limits, thesis Table 5-4)."""
    out = []
    for v in AHEAD_SPEEDS_KTS:
        for a in AHEAD_SLOPES_DEG:
            length = AHEAD_LEVEL_M + max(40.0 * _kts(v), 400.0)
            spec = _spec(f"ahead_{a:+d}deg_{v}kts", "ahead", "ramp_ahead", _kts(v), start=[0.0, 0.0],
                         goal=[length, 0.0])
            spec["slope_deg"] = float(a)
            out.append(spec)
    return out


BUILDERS = {"turns": turn_specs, "corners": corner_specs, "steep": steep_specs, "rainier": rainier_specs,
            "ahead": ahead_specs,
            "obstacles": obstacle_specs, "mismatch": mismatch_specs, "bases": basis_specs}


def _shorten(spec: dict, length_m: float) -> dict:
    """The spec with its goal moved to ``length_m`` from the start (quick mode)."""
    spec = json.loads(json.dumps(spec))
    if spec["terrain"] == "flat":
        (n0, e0), (n1, e1) = spec["start"], spec["goal"]
        d = math.hypot(n1 - n0, e1 - e0)
        spec["goal"] = [n0 + (n1 - n0) * length_m / d, e0 + (e1 - e0) * length_m / d]
    else:
        from noe.terrain import LocalFrame

        fr = LocalFrame(*spec["start"])
        gn, ge = (float(c) for c in fr.to_local(*spec["goal"]))
        d = math.hypot(gn, ge)
        spec["goal"] = [round(float(c), 6) for c in fr.to_geodetic(gn * length_m / d, ge * length_m / d)]
    spec["name"] += "_quick"
    return spec


def quick_specs() -> list[dict]:
    """A handful of short flights touching every code path (flat turn, chain, mismatch, obstacles, basis)."""
    turn = next(s for s in turn_specs() if s["name"] == "turn_flat_v10_a60")
    chain = _spec("corners_90-90_20kts_quick", "corners", ADAMS_DEM, _kts(20),
                  legs=corner_waypoints((90, 90), leg_m=250.0)[:3], note="two 250 m legs, right 90°")
    mis = _shorten(next(s for s in mismatch_specs() if s["name"] == "mismatch_all+20_20kts"), 500.0)
    obs = _shorten(obstacle_specs((1,))[0], 500.0)
    obs["obstacles"]["random_count"] = 5
    return [turn, chain, mis, obs]


def grid(classes=CLASSES, quick: bool = False) -> list[dict]:
    """The flight specs of ``classes`` (all by default), in class order; ``quick``: a handful of short ones."""
    unknown = [c for c in classes if c not in CLASSES]
    if unknown:
        from noe.errors import ConfigError

        raise ConfigError(f"unknown robustness class(es) {unknown}; choose from {', '.join(CLASSES)}")
    if quick:
        return [s for s in quick_specs() if s["class"] in classes]
    return [s for c in classes for s in BUILDERS[c]()]


# ------------------------------------------------------------------------ the search for steep terrain


def _dem(name: str = ADAMS_DEM):
    from noe.terrain import embedded_dem_paths, read_dem

    return read_dem([str(p) for p in embedded_dem_paths(name)])


def steep_post_pairs(min_deg: float = STEEP_MIN_DEG, dem_name: str = ADAMS_DEM) -> list[dict]:
    """Neighbouring DTED posts (N–S, E–W and both diagonals) whose slope atan(|Δz| / geodesic distance)
    is at least ``min_deg``, steepest first: {slope_deg, distance_m, low (lat, lon, z), high (lat, lon, z)}."""
    import pyproj

    dem = _dem(dem_name)
    z, lat, lon = dem.elevation, dem.post_y(), dem.post_x()
    geod = pyproj.Geod(ellps="WGS84")
    rows, cols = np.meshgrid(np.arange(z.shape[0]), np.arange(z.shape[1]), indexing="ij")
    out = []
    for di, dj in ((1, 0), (0, 1), (1, 1), (1, -1)):
        i0, j0 = rows.ravel(), cols.ravel()
        i1, j1 = i0 + di, j0 + dj
        ok = (i1 < z.shape[0]) & (j1 >= 0) & (j1 < z.shape[1])
        i0, j0, i1, j1 = i0[ok], j0[ok], i1[ok], j1[ok]
        _, _, dist = geod.inv(lon[j0], lat[i0], lon[j1], lat[i1])
        dz = z[i1, j1] - z[i0, j0]
        slope = np.degrees(np.arctan(np.abs(dz) / dist))
        for k in np.flatnonzero(np.nan_to_num(slope, nan=0.0) >= min_deg):
            a = (float(lat[i0[k]]), float(lon[j0[k]]), float(z[i0[k], j0[k]]))
            b = (float(lat[i1[k]]), float(lon[j1[k]]), float(z[i1[k], j1[k]]))
            low, high = (a, b) if dz[k] > 0 else (b, a)
            out.append({"slope_deg": float(slope[k]), "distance_m": float(dist[k]), "low": low, "high": high})
    return sorted(out, key=lambda p: -p["slope_deg"])


RAINIER_NEAR = (46.853, -121.760)


def steepest_lines(count: int = 3, length_m: float = RAINIER_LINE_M, radius_m: float = 5000.0,
                   lattice_m: float = 100.0, heading_step_deg: float = 5.0, separation_m: float = 1000.0,
                   near=RAINIER_NEAR) -> list[dict]:
    """The ``count`` steepest straight lines of ``length_m`` on Mt. Rainier, on the terrain the flights see.

    Frame at the highest DTED0 post within 0.1° of ``near``; the 25 m bicubic local grid of
    the embedded w122/n46 tile (as ``noe fly``); every line whose start lies on a ``lattice_m``
    lattice within ``radius_m`` of that post, in every heading on a ``heading_step_deg`` step, is
    scored by its mean slope atan(Δz / length) (end to end, uphill); the best lines whose
    midpoints are more than ``separation_m`` apart are kept, each refined by a local search
    (start ± lattice/2 on 25 m, heading ± step on 1°).  Returns {slope_deg, max_slope_deg (25 m
    steps along it), climb_m, heading_deg, low (lat, lon), high (lat, lon)} steepest first."""
    from noe.terrain import LocalFrame, LocalTerrain

    dem = _dem()
    lat, lon = dem.post_y(), dem.post_x()
    rows = np.flatnonzero(np.abs(lat - near[0]) < 0.1)
    cols = np.flatnonzero(np.abs(lon - near[1]) < 0.1)
    sub = dem.elevation[np.ix_(rows, cols)]
    i, j = np.unravel_index(np.nanargmax(sub), sub.shape)
    frame = LocalFrame(float(lat[rows[i]]), float(lon[cols[j]]))
    box = radius_m + length_m + 100.0
    terrain = LocalTerrain.from_dem(dem, frame, (-box, box), (-box, box), spacing_m=25.0)
    s = np.linspace(0.0, length_m, int(round(length_m / 25.0)) + 1)

    def score(n0, e0, hdg_deg):
        h = np.radians(np.asarray(hdg_deg, float))
        n = np.asarray(n0)[:, None] + s[None, :] * np.cos(h)[:, None]
        e = np.asarray(e0)[:, None] + s[None, :] * np.sin(h)[:, None]
        z = terrain.elevation(n, e)
        return np.degrees(np.arctan((z[:, -1] - z[:, 0]) / length_m)), z

    g = np.arange(-radius_m, radius_m + 1e-9, lattice_m)
    N, E = (a.ravel() for a in np.meshgrid(g, g, indexing="ij"))
    keep = np.hypot(N, E) <= radius_m
    N, E = N[keep], E[keep]
    cand = []
    for hdg in np.arange(0.0, 360.0, heading_step_deg):
        sl, _ = score(N, E, np.full(N.size, hdg))
        cand += [(float(sl[k]), float(N[k]), float(E[k]), float(hdg)) for k in np.flatnonzero(sl > 0)]
    cand.sort(reverse=True)

    def mid(c):
        return (c[1] + 0.5 * length_m * math.cos(math.radians(c[3])),
                c[2] + 0.5 * length_m * math.sin(math.radians(c[3])))

    chosen = []
    for c in cand:
        m = mid(c)
        if all(math.hypot(m[0] - q[0], m[1] - q[1]) > separation_m for q in map(mid, chosen)):
            chosen.append(c)
        if len(chosen) == count:
            break
    out = []
    for _, n0, e0, hdg in chosen:
        dn = np.arange(-lattice_m / 2, lattice_m / 2 + 1e-9, 25.0)
        dh = np.arange(-heading_step_deg, heading_step_deg + 1e-9, 1.0)
        A, B, C = (a.ravel() for a in np.meshgrid(n0 + dn, e0 + dn, hdg + dh, indexing="ij"))
        sl, z = score(A, B, C)
        k = int(np.argmax(sl))
        hd = math.radians(C[k])
        low = frame.to_geodetic(A[k], B[k])
        high = frame.to_geodetic(A[k] + length_m * math.cos(hd), B[k] + length_m * math.sin(hd))
        out.append({"slope_deg": float(sl[k]), "climb_m": float(z[k, -1] - z[k, 0]),
                    "max_slope_deg": float(np.degrees(np.arctan(np.max(np.abs(np.diff(z[k]))) / 25.0))),
                    "heading_deg": float(C[k] % 360.0),
                    "low": (round(float(low[0]), 6), round(float(low[1]), 6)),
                    "high": (round(float(high[0]), 6), round(float(high[1]), 6))})
    return sorted(out, key=lambda d: -d["slope_deg"])


# ------------------------------------------------------------------------ one flight


code_fingerprint = common.flight_code_fingerprint


def mpc_overrides(cfg, overrides: dict):
    """``cfg`` with MPCConfig fields replaced; ``basis`` as [family, n] (the pole kept)."""
    from noe.control import BasisSpec
    from noe.errors import ConfigError

    o = dict(overrides or {})
    known = {f.name for f in fields(cfg)}
    bad = set(o) - known
    if bad:
        raise ConfigError(f"unknown MPCConfig field(s) {sorted(bad)} in a variant or flight override")
    if "basis" in o and not isinstance(o["basis"], BasisSpec):
        family, n = o["basis"]
        o["basis"] = BasisSpec(family, int(n), cfg.basis.pole)
    for k in ("q_weights", "r_weights"):
        if k in o:
            o[k] = tuple(o[k])
    return replace(cfg, **o)


def make_plant(mismatch: dict, params, dt: float, u_trim, route_heading_rad: float):
    """None (the loop's own plant) without mismatch, else a TruthPlant; a crosswind blows from the right of the
    route."""
    if not mismatch:
        return None
    from noe.world import TruthPlant

    wind = None
    if mismatch.get("crosswind_mps"):
        w = float(mismatch["crosswind_mps"])
        left = route_heading_rad - math.pi / 2  # from the right = toward the left
        wind = (w * math.cos(left), w * math.sin(left), 0.0)
    return TruthPlant.mismatched(params, dt, mass_scale=float(mismatch.get("mass_scale", 1.0)), wind_ned=wind,
                                 actuator_tau_s=mismatch.get("actuator_tau_s"), u0=u_trim)


@functools.lru_cache(maxsize=4)
def _chain_terrain(legs: tuple, margin_m: float = 600.0):
    from noe.terrain import LocalFrame, LocalTerrain

    frame = LocalFrame(*legs[0])
    ne = np.array([[float(c) for c in frame.to_local(*p)] for p in legs])
    n_range = (float(ne[:, 0].min()) - margin_m, float(ne[:, 0].max()) + margin_m)
    e_range = (float(ne[:, 1].min()) - margin_m, float(ne[:, 1].max()) + margin_m)
    return frame, LocalTerrain.from_dem(_dem(), frame, n_range, e_range, spacing_m=25.0), [tuple(p) for p in ne]


def _scenario_doc(spec: dict, start, goal) -> dict:
    doc = {"terrain": {"dem": [spec["terrain"]]},
           "route": {"start": list(start), "goal": list(goal), "speed_kts": spec["speed_mps"] / KNOT_MPS}}
    if spec.get("obstacles"):
        doc["obstacles"] = dict(spec["obstacles"])
    return doc


def _fail_row(status: str, message: str) -> dict:
    return {"status": status, "reached": False, "message": message, "end_time_s": 0.0, "legs": ""}


def fly_spec(spec: dict, variant: dict) -> dict:
    """Fly one flight spec with the MPC ``variant`` (MPCConfig overrides); one result row (a dict).

    Row: status, reached, message, end_time_s, min_clearance_m, min_obstacle_clearance_m (NaN
    without obstacles), agl_error_mean_abs_m / _max_abs_m, cross_track_mean_abs_m / _max_abs_m
    (from each leg's start→goal line), end_to_goal_m, mpc_iteration_ms_median, qp_iterations_median,
    legs (leg statuses, chains only), nominal (the nominal form flown), wall_s.
    """
    from noe.errors import ConfigError, TerrainError
    from noe.guidance.reference import StraightLineReference
    from noe.mission import mpc_config_from, prepare_flight
    from noe.scenario import Scenario, scenario_from_dict
    from noe.sim import Route, default_time_limit, initial_state, run_closed_loop
    from noe.sim.metrics import cross_track
    from noe.terrain import Flat, Ramp
    from noe.vehicle import HelicopterParams, State, trim_forward

    wall = time.perf_counter()
    params = HelicopterParams()
    variant = dict(variant)
    lateral = variant.pop("reference", "route")
    supervise = bool(variant.pop("supervise", True))
    adapt_speed = bool(variant.pop("speed_adaptation", True))
    legs = []  # (terrain, route, frame, reference, obstacles, cfg, time_limit)
    try:
        if "legs" in spec:
            frame, terrain, ne = _chain_terrain(tuple(tuple(p) for p in spec["legs"]))
            cfg = mpc_overrides(mpc_config_from(Scenario()), {**spec["mpc"], **variant})
            for a, b in zip(ne[:-1], ne[1:]):
                route = Route(a, b, spec["speed_mps"])
                legs.append((terrain, route, frame, None, None, cfg, default_time_limit(route)))
        elif spec["terrain"] in ("flat", "ramp_ahead"):
            route = Route(tuple(spec["start"]), tuple(spec["goal"]), spec["speed_mps"])
            cfg = mpc_overrides(mpc_config_from(Scenario()), {**spec["mpc"], **variant})
            ground = (Flat(0.0) if spec["terrain"] == "flat" else
                      Ramp(math.radians(spec["slope_deg"]), 0.0, 0.0, level_m=AHEAD_LEVEL_M,
                           bounds=(-2000.0, route.goal_ne[0] + 2000.0, -2000.0, 2000.0)))
            legs.append((ground, route, None, None, None, cfg, default_time_limit(route)))
        else:
            doc = _scenario_doc(spec, spec["start"], spec["goal"])
            doc["guidance"] = {"lateral": lateral}
            p = prepare_flight(scenario_from_dict(doc, name=spec["name"]))
            cfg = mpc_overrides(p.mpc, {**spec["mpc"], **variant})
            legs.append((p.terrain, p.route, p.frame, p.reference, p.obstacles, cfg, p.time_limit_s))
        if "climb_check_deg" in spec:
            g = math.radians(spec["climb_check_deg"])
            trim_forward(spec["speed_mps"] / math.cos(g), legs[0][1].heading_rad, params, climb_angle_rad=g)
    except ConfigError as exc:
        status = "no_trim" if "trim" in str(exc) and "climb_check_deg" in spec else "setup_error"
        return {**_fail_row(status, str(exc)), "wall_s": time.perf_counter() - wall}
    except TerrainError as exc:
        return {**_fail_row("setup_error", str(exc)), "wall_s": time.perf_counter() - wall}

    from noe.guidance.speed import SpeedAdaptation

    results, x0, plant, t_offset = [], None, None, 0.0
    for _k, (terrain, route, frame, reference, obstacles, cfg, limit) in enumerate(legs):
        speed = SpeedAdaptation(terrain, route.speed_mps) if adapt_speed else None
        x_start, u_trim = initial_state(terrain, route, params)
        if x0 is None:
            x0 = x_start.copy()
            x0[State.PSI] = x0[State.PSI] - math.radians(spec["heading_offset_deg"])
            plant = make_plant(spec["mismatch"], params, cfg.dt, u_trim, route.heading_rad)
        if lateral == "redraw" and reference is None:
            reference = StraightLineReference(terrain, route.goal_ne, route.speed_mps, route.agl_m)
        r = run_closed_loop(terrain, route, cfg, params, plant=plant, x0=x0, frame=frame, time_limit_s=limit,
                            reference=reference, obstacles=obstacles, supervise=supervise, speed=speed)
        results.append((r, route, t_offset))
        t_offset += float(r.t[-1])
        if not r.status.ok:
            break
        x0 = r.x[-1].copy()

    last, route_last, _ = results[-1]
    agl = np.concatenate([r.agl - rt.agl_m for r, rt, _ in results])
    xt = np.concatenate([cross_track(r.x[:, State.N], r.x[:, State.E], rt.start_ne, rt.goal_ne)
                         for r, rt, _ in results])
    it_ms = np.concatenate([np.asarray(r.mpc["iteration_ms"], float) for r, _, _ in results])
    qp_it = np.concatenate([np.asarray(r.mpc["qp_iterations"], float) for r, _, _ in results])
    obst = [r.summary["min_obstacle_clearance_m"] for r, _, _ in results
            if r.summary.get("min_obstacle_clearance_m") is not None]
    end = last.x[-1]
    message = last.message if len(legs) == 1 else f"leg {len(results)} of {len(legs)}: {last.message}"
    return {
        "status": last.status.value,  # a chain stops at its first failed leg
        "reached": bool(last.status.ok and len(results) == len(legs)),
        "message": message,
        "end_time_s": t_offset,
        "min_clearance_m": min(float(r.summary["min_clearance_m"]) for r, _, _ in results),
        "min_obstacle_clearance_m": float(min(obst)) if obst else math.nan,
        "agl_error_mean_abs_m": float(np.mean(np.abs(agl))),
        "agl_error_max_abs_m": float(np.max(np.abs(agl))),
        "cross_track_mean_abs_m": float(np.mean(np.abs(xt))),
        "cross_track_max_abs_m": float(np.max(np.abs(xt))),
        "end_to_goal_m": float(math.hypot(route_last.goal_ne[0] - end[State.N], route_last.goal_ne[1] - end[State.E])),
        "mpc_iteration_ms_median": float(np.median(it_ms)) if it_ms.size else math.nan,
        "qp_iterations_median": float(np.median(qp_it)) if qp_it.size else math.nan,
        "legs": "/".join(r.status.value for r, _, _ in results) if len(legs) > 1 else "",
        "nominal": legs[0][5].nominal,
        "wall_s": time.perf_counter() - wall,
    }


def fly_job(job: dict) -> dict:
    """A sweep job (module-level for the sweep's workers): {key, spec, variant: [name, overrides], code}."""
    return fly_spec(job["spec"], job["variant"][1])


def jobs_for(specs: list[dict], variants: dict) -> list[dict]:
    code = f"{code_fingerprint()}-v{FLIGHT_VERSION}"
    return [{"key": f"{vname}--{s['name']}", "spec": s, "variant": [vname, dict(v)], "code": code}
            for vname, v in variants.items() for s in specs]


# ------------------------------------------------------------------------ tables and the report


CSV_COLUMNS = ["variant", "overrides", "class", "name", "terrain", "speed_mps", "speed_kts", "heading_offset_deg",
               "mismatch", "mpc", "status", "reached", "end_time_s", "min_clearance_m", "min_obstacle_clearance_m",
               "agl_error_mean_abs_m", "agl_error_max_abs_m", "cross_track_mean_abs_m", "cross_track_max_abs_m",
               "end_to_goal_m", "mpc_iteration_ms_median", "qp_iterations_median", "legs", "nominal", "wall_s",
               "message"]
STATUS_ORDER = ("reached_goal", "ground_collision", "obstacle_collision", "infeasible", "solver_failure", "diverged",
                "left_terrain", "missed_goal", "time_limit", "no_trim", "setup_error")
SHORT = {"reached_goal": "✓", "ground_collision": "ground", "obstacle_collision": "obstacle",
         "infeasible": "infeasible", "solver_failure": "solver", "diverged": "diverged", "left_terrain": "left map",
         "missed_goal": "missed", "time_limit": "time limit", "no_trim": "no trim", "setup_error": "setup"}


def csv_row(vname: str, overrides: dict, spec: dict, r: dict) -> dict:
    out = {c: r.get(c, math.nan) for c in CSV_COLUMNS}
    out.update(variant=vname, overrides=json.dumps(overrides, sort_keys=True), **{"class": spec["class"]},
               name=spec["name"], terrain=spec["terrain"], speed_mps=spec["speed_mps"],
               speed_kts=spec["speed_mps"] / KNOT_MPS, heading_offset_deg=spec["heading_offset_deg"],
               mismatch=json.dumps(spec["mismatch"], sort_keys=True) if spec["mismatch"] else "",
               mpc=json.dumps(spec["mpc"], sort_keys=True) if spec["mpc"] else "")
    for k in ("legs", "nominal", "message", "status"):
        out[k] = r.get(k, "")
    out["reached"] = bool(r.get("reached", False))
    return out


def write_rows_csv(path: Path, rows: list[dict]) -> Path:
    return common.write_csv(path, CSV_COLUMNS, [[r[c] for c in CSV_COLUMNS] for r in rows])


def read_rows_csv(path: Path) -> list[dict]:
    """Rows of an earlier robustness.csv (numbers as floats, ``reached`` as bool)."""
    import csv

    out = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            for c in CSV_COLUMNS:
                if c in ("variant", "overrides", "class", "name", "terrain", "mismatch", "mpc", "status", "legs",
                         "nominal", "message"):
                    continue
                r[c] = (r[c] == "True") if c == "reached" else (float(r[c]) if r.get(c) not in (None, "") else math.nan)
            out.append(r)
    return out


def outcome(r: dict) -> str:
    """'✓ 412 s' or 'diverged 12.3 s' (the end time of the flight)."""
    if r is None:
        return "–"
    s = r["status"]
    short = SHORT.get(s, s)
    if s in ("no_trim", "setup_error"):
        return short
    t = r["end_time_s"]
    return f"{short} {t:.0f} s" if s == "reached_goal" else f"{short} {t:.1f} s"


def _num(v, fmt="{:.2f}"):
    return "–" if v is None or (isinstance(v, float) and math.isnan(v)) else fmt.format(v)


def counts_table(rows: list[dict], variants: list[str]) -> str:
    by = {v: [r for r in rows if r["variant"] == v] for v in variants}
    statuses = [s for s in STATUS_ORDER if s in ("reached_goal", "ground_collision", "obstacle_collision")
                or any(r["status"] == s for r in rows)]
    statuses += sorted({r["status"] for r in rows} - set(statuses))
    table = [["flights", *[len(by[v]) for v in variants]]]
    for s in statuses:
        label = {"reached_goal": "reached the goal", "ground_collision": "ground collisions",
                 "obstacle_collision": "obstacle collisions"}.get(s, s.replace("_", " "))
        table.append([label, *[sum(r["status"] == s for r in by[v]) for v in variants]])
    return common.md_table(["", *variants], table)


def per_flight_table(rows: list[dict], variants: list[str], specs: list[dict], extra=()) -> str:
    """Rows = flights, per variant: outcome, and ``extra`` columns [(label, key, fmt)]."""
    idx = {(r["variant"], r["name"]): r for r in rows}
    header = ["flight"]
    for v in variants:
        header += [f"{v}: outcome"] + [f"{v}: {label}" for label, _, _ in extra]
    body = []
    for s in specs:
        line = [s["name"]]
        for v in variants:
            r = idx.get((v, s["name"]))
            line.append(outcome(r))
            line += [_num(r.get(key) if r else None, fmt) for _, key, fmt in extra]
        body.append(line)
    return common.md_table(header, body)


APPENDIX_COLS = (("end s", "end_time_s", "{:.1f}"), ("min clr m", "min_clearance_m", "{:.2f}"),
                 ("min obst m", "min_obstacle_clearance_m", "{:.2f}"),
                 ("mean|AGL| m", "agl_error_mean_abs_m", "{:.3f}"),
                 ("max|AGL| m", "agl_error_max_abs_m", "{:.2f}"), ("mean|xt| m", "cross_track_mean_abs_m", "{:.2f}"),
                 ("iter ms", "mpc_iteration_ms_median", "{:.1f}"), ("QP it", "qp_iterations_median", "{:.0f}"))


def appendix_table(rows: list[dict], specs: list[dict], variants: list[str]) -> str:
    idx = {(r["variant"], r["name"]): r for r in rows}
    header = ["flight", "variant", "status", *[c[0] for c in APPENDIX_COLS], "how it ended"]
    body = []
    for s in specs:
        for v in variants:
            r = idx.get((v, s["name"]))
            if r is None:
                continue
            msg = r["message"] if not r["reached"] else (f"legs {r['legs']}" if r.get("legs") else "")
            body.append([s["name"], v, r["status"], *[_num(r.get(k), f) for _, k, f in APPENDIX_COLS], msg])
    return common.md_table(header, body)


def turn_matrix(rows: list[dict], variants: list[str], terrain_tag: str) -> str:
    idx = {(r["variant"], r["name"]): r for r in rows}
    body = []
    for v in TURN_SPEEDS_MPS:
        line = [f"{v:g} m/s"]
        for a in TURN_OFFSETS_DEG:
            name = f"turn_{terrain_tag}_v{v:g}_a{a}"
            line.append(" / ".join(outcome(idx.get((var, name))) for var in variants))
        body.append(line)
    return common.md_table(["speed", *[f"{a}°" for a in TURN_OFFSETS_DEG]], body)


def class_section(cls: str, rows: list[dict], specs: list[dict], variants: list[str]) -> list[str]:
    rows = [r for r in rows if r["class"] == cls]
    specs = [s for s in specs if s["class"] == cls]
    if not specs:
        return []
    md = [f"## {CLASS_TITLES[cls]}", "", counts_table(rows, variants), ""]
    names = {s["name"] for s in specs}
    if cls == "turns":
        for tag, label in (("flat", "flat terrain, 800 m east"), ("adams", "Mt. Adams, mt_adams.toml (3.6 km south)")):
            if any(n.startswith(f"turn_{tag}_") for n in names):
                md += [f"Outcome and end time, {label} ({' / '.join(variants)}):", "",
                       turn_matrix(rows, variants, tag), ""]
    elif cls == "mismatch":
        md += [f"Targets: mean |cross-track| ≤ {XT_TARGET_M:g} m, mean |AGL error| ≤ {AGL_TARGET_M:g} m "
               "(over the whole flight, start transient included).", "",
               per_flight_table(rows, variants, specs, extra=(("mean|xt| m", "cross_track_mean_abs_m", "{:.2f}"),
                                                              ("mean|AGL| m", "agl_error_mean_abs_m", "{:.3f}"))), ""]
    elif cls == "bases":
        md += [per_flight_table(rows, variants, specs, extra=(("mean|AGL| m", "agl_error_mean_abs_m", "{:.3f}"),
                                                              ("iter ms", "mpc_iteration_ms_median", "{:.1f}"))), ""]
    elif cls == "ahead":
        md += [per_flight_table(rows, variants, specs, extra=(("min clr m", "min_clearance_m", "{:.2f}"),
                                                              ("max|AGL| m", "agl_error_max_abs_m", "{:.2f}"))), ""]
    elif cls in ("corners", "steep", "rainier"):
        md += [per_flight_table(rows, variants, specs, extra=(("min clr m", "min_clearance_m", "{:.2f}"),)), ""]
        if cls == "corners":
            md += ["Leg statuses per flight are in the appendix (column 'how it ended').", ""]
    elif cls == "obstacles":
        fails = [s for s in specs if any(not r["reached"] for r in rows if r["name"] == s["name"])]
        if fails:
            md += ["Flights that did not reach the goal with at least one variant:", "",
                   per_flight_table(rows, variants, fails,
                                    extra=(("min obst m", "min_obstacle_clearance_m", "{:.2f}"),)),
                   ""]
    return md


def git_state() -> str:
    root = Path(__file__).resolve().parents[3]
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "src/noe"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.split("\n")
    except (OSError, subprocess.CalledProcessError):
        return "(no git)"
    changed = [ln[3:] for ln in dirty if ln.strip()]
    return f"commit {head}" + (f", with uncommitted changes in {', '.join(changed)}" if changed else "")


def search_notes(quick: bool) -> list[str]:
    """How the steep terrain was found, and whether the search still gives the lines flown."""
    md = ["## How the steep terrain was found", "",
          f"**Steep entries**: `steep_post_pairs({STEEP_MIN_DEG:g})` — every pair of neighbouring DTED0 posts of "
          "the embedded w122/n45+n46 tiles (N–S, E–W and both diagonals), slope = atan(|Δz| / WGS84 geodesic "
          "distance).  The pairs at or above 40° are all on Mt. Rainier's north face (Willis Wall / Liberty Cap); "
          "the flight line runs through the pair from 500 m before the lower (up) or upper (down) post to 500 m "
          "past the other.  The 25 m bicubic terrain the vehicle sees is steeper locally than the post pair "
          "(~53° on the 49° pair's line).", "",
          "**Rainier lines**: `steepest_lines()` — on the 25 m bicubic grid of the embedded tile (frame at the "
          "highest DTED0 post within 0.1° of 46.853 N, 121.760 W), every straight 1.5 km line starting on a "
          "100 m lattice within 5 km of that post, in 72 headings (5° step), scored by its end-to-end mean slope "
          "atan(Δz / 1500 m); the best three with midpoints more than 1 km apart, each refined (start ± 50 m "
          "on 25 m, heading ± 5° on 1°).  Each is flown up and down.", ""]
    if quick:
        return md
    found_p = steep_post_pairs(STEEP_MIN_DEG)
    found_l = steepest_lines()
    rows = [[f"{p['slope_deg']:.1f}", f"{p['distance_m']:.0f}",
             f"({p['low'][0]:.4f}, {p['low'][1]:.4f}) {p['low'][2]:.0f} m",
             f"({p['high'][0]:.4f}, {p['high'][1]:.4f}) {p['high'][2]:.0f} m"] for p in found_p]
    md += ["Post pairs found now:", "", common.md_table(["slope °", "distance m", "lower post", "upper post"], rows),
           ""]
    rows = [[f"{d['slope_deg']:.1f}", f"{d['max_slope_deg']:.1f}", f"{d['climb_m']:.0f}", f"{d['heading_deg']:.0f}",
             f"({d['low'][0]:.5f}, {d['low'][1]:.5f})", f"({d['high'][0]:.5f}, {d['high'][1]:.5f})"] for d in found_l]
    md += ["Rainier lines found now:", "", common.md_table(["mean slope °", "steepest 25 m step °", "climb m",
                                                             "heading up °", "lower end", "upper end"], rows), ""]
    same_p = [(round(p["slope_deg"], 1), tuple(round(c, 4) for c in p["low"][:2]),
               tuple(round(c, 4) for c in p["high"][:2]))
              for p in found_p] == [(s, tuple(round(c, 4) for c in lo[:2]), tuple(round(c, 4) for c in hi[:2]))
                                    for s, lo, hi in STEEP_POSTS]
    same_l = [(round(d["slope_deg"], 1), tuple(d["low"]), tuple(d["high"])) for d in found_l] == \
             [(s, tuple(lo), tuple(hi)) for s, lo, hi in RAINIER_LINES]
    md += [("The flights use exactly these." if same_p and same_l else
            "**Warning: the search no longer returns the lines the grid flies (STEEP_POSTS / RAINIER_LINES); "
            "update the constants.**"), ""]
    return md


def _config_text() -> str:
    from noe.control import MPCConfig

    c = MPCConfig()
    return (f"{c.basis.label()}, {c.horizon_s:g} s horizon, N_U = {c.update_steps}, {c.state_constraints} constraints, "
            f"solver {c.solver}, nominal {c.nominal!r}")


def report(rows: list[dict], specs: list[dict], variants: dict, classes, quick: bool, wall_s: float | None,
           baseline: list[dict] | None = None) -> str:
    names = list(variants)
    if baseline:
        names = sorted({r["variant"] for r in baseline},
                       key=lambda v: [r["variant"] for r in baseline].index(v)) + names
        rows = baseline + rows
    classes = [c for c in classes if any(s["class"] == c for s in specs)]
    md = [f"# {TITLE}", "",
          f"Measured on {git_state()}; flight-code fingerprint {code_fingerprint()}.  Generated by "
          f"`python -m noe.studies.robustness{' --quick' if quick else ''}`.", "",
          "Variants (MPCConfig overrides on each flight's own settings; the landed `MPCConfig()` is "
          f"{_config_text()}):", ""]
    for v in names:
        ov = variants.get(v)
        md.append(f"- `{v}`: {json.dumps(ov) if ov is not None else '(from the baseline CSV)'}")
    md.append("")
    if wall_s is not None:
        per = {v: sum(r["wall_s"] for r in rows if r["variant"] == v and not math.isnan(r["wall_s"])) for v in variants}
        md += [f"Wall time of this run: {wall_s / 60:.1f} min (cached flights are not re-flown); flight time "
               "summed per variant (each flight's own measurement, on a shared 2-core machine): "
               + ", ".join(f"{v} {t / 60:.1f} min" for v, t in per.items()) + ".", ""]
    md += ["Outcomes are written `status end-time` (✓ = reached the goal); 'ground' = ground collision, "
           "'solver' = solver failure, 'left map' = left the terrain surface (the vehicle or the MPC's "
           "prediction).", ""]
    summary = []
    for c in classes:
        line = [c]
        for v in names:
            rs = [r for r in rows if r["class"] == c and r["variant"] == v]
            coll = sum(r["status"] in ("ground_collision", "obstacle_collision") for r in rs)
            line.append(f"{sum(r['reached'] for r in rs)}/{len(rs)} ({coll} coll.)" if rs else "–")
        summary.append(line)
    md += ["## Summary: reached / flights (collisions)", "", common.md_table(["class", *names], summary), ""]
    for c in classes:
        md += class_section(c, rows, specs, names)
    if any(c in classes for c in ("steep", "rainier")):
        md += search_notes(quick)
    md += ["## Appendix: every flight", "",
           "Columns: end time, least terrain clearance, least obstacle clearance, mean and max |AGL error| "
           "(h − terrain − 6 m at the vehicle), mean |cross-track| from the leg's start→goal line, median MPC "
           "update wall time (ms) and QP iterations; the status message says how and where a flight ended.", ""]
    for c in classes:
        cs = [s for s in specs if s["class"] == c]
        if cs:
            md += [f"### {c}", "", appendix_table(rows, cs, names), ""]
    return "\n".join(md) + "\n"


def run_grid(out_dir: Path | str = "reports/robustness", variants: dict | None = None, classes=CLASSES,
             quick: bool = False, workers: int = 1, baseline: Path | str | None = None, quiet: bool = False) -> Path:
    """Fly ``classes`` for every variant, write robustness.csv and robustness.md into ``out_dir``; the md path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    variants = dict(variants or VARIANTS)
    specs = grid(classes, quick)
    jobs = jobs_for(specs, variants)
    t0 = time.perf_counter()
    results = run_sweep(jobs, fly_job, common.cache_dir(out_dir, "robustness", quick), workers,
                        label="robustness", quiet=quiet)
    wall = time.perf_counter() - t0
    rows = [csv_row(j["variant"][0], j["variant"][1], j["spec"], r) for j, r in zip(jobs, results)]
    order = {s["name"]: i for i, s in enumerate(specs)}
    rows.sort(key=lambda r: (order[r["name"]], list(variants).index(r["variant"])))
    stem = "robustness-quick" if quick else "robustness"
    write_rows_csv(out_dir / f"{stem}.csv", rows)
    base_rows = None
    if baseline is not None:
        base_rows = [dict(r, variant=f"{r['variant']} (baseline)") for r in read_rows_csv(Path(baseline))
                     if r["name"] in order]
    path = out_dir / f"{stem}.md"
    path.write_text(report(rows, specs, variants, [c for c in CLASSES if c in classes], quick, wall, base_rows))
    return path


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    """The study interface of :mod:`noe.studies`: every class, the registered variants."""
    return run_grid(out_dir, VARIANTS, CLASSES, quick, workers)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m noe.studies.robustness", description=TITLE)
    ap.add_argument("--variants", default="default,thesis",
                    help=f"comma-separated registered variants ({', '.join(VARIANTS)})")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=JSON",
                    help='an extra variant as MPCConfig overrides, e.g. tr=\'{"trust_region": 0.03}\'')
    ap.add_argument("--classes", default=",".join(CLASSES), help=f"comma-separated ({', '.join(CLASSES)})")
    ap.add_argument("--quick", action="store_true", help="a handful of short flights (smoke test)")
    ap.add_argument("--workers", type=int, default=1, help="parallel flights (default 1)")
    ap.add_argument("--out", default="reports/robustness", help="output folder")
    ap.add_argument("--baseline", default=None, help="an earlier robustness.csv whose variants are shown beside")
    ap.add_argument("--find-steep", action="store_true", help="print the steep post pairs and Rainier lines and exit")
    a = ap.parse_args(argv)
    if a.find_steep:
        for p in steep_post_pairs():
            print("post pair", json.dumps(p))
        for d in steepest_lines():
            print("line", json.dumps(d))
        return 0
    if a.workers < 1:
        ap.error(f"--workers must be at least 1, got {a.workers}")
    variants = {}
    for name in filter(None, a.variants.split(",")):
        if name not in VARIANTS:
            ap.error(f"unknown variant {name!r}; registered: {', '.join(VARIANTS)} (or --variant NAME=JSON)")
        variants[name] = VARIANTS[name]
    for item in a.variant:
        name, _, text = item.partition("=")
        try:
            variants[name] = json.loads(text)
        except json.JSONDecodeError as exc:
            ap.error(f"--variant {item!r}: not JSON ({exc})")
    classes = [c for c in a.classes.split(",") if c]
    bad = [c for c in classes if c not in CLASSES]
    if bad:
        ap.error(f"unknown class(es) {bad}; choose from {', '.join(CLASSES)}")
    path = run_grid(a.out, variants, classes, a.quick, a.workers, a.baseline)
    print(f"report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
