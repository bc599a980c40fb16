"""A mission flown leg by leg → one RunResult (docs/missions.md).

Each leg is a ``run_closed_loop`` flight that starts from the previous leg's final state, with its
own clock from 0.  :func:`join_legs` puts them end to end:

- time: leg k's clock is offset by the end times of the legs before it, so the mission's time runs on;
- samples: consecutive legs share one sample (leg k's last state is leg k+1's first); it is kept once,
  as leg k+1's first row, whose control and reference are the ones applied from then on — so the
  joined result has Σ len(leg) − (legs − 1) samples;
- MPC rows: every leg's rows, in order, time-offset (none is shared: each leg's controller updates);
- metrics (``noe.sim.metrics.flight_summary``): the AGL error against each sample's leg AGL, the
  cross-track error from each sample's leg line, the least clearance of all legs (samples and the
  chords between them); obstacle figures: the least over the legs;
- ``summary["legs"]``: one entry per leg flown, with the leg's own figures (from its own run);
- status: the last leg flown's (a mission stops at its first failed leg); the message is that leg's,
  with ``leg k of n`` in front and its times moved onto the mission's clock.
"""

from __future__ import annotations

import re

import numpy as np

from noe.sim.metrics import cross_track, flight_summary
from noe.sim.result import MPC_COLUMNS, TERRAIN_COLUMNS, RunResult
from noe.vehicle import State

_TIME = re.compile(r"t = (-?\d+(?:\.\d+)?) s")
"""How the closed loop writes a time into its messages (``t = 12.35 s``)."""

OBSTACLE_MIN_KEYS = ("min_obstacle_clearance_m", "min_cylinder_clearance_m", "min_wire_clearance_m")


def shift_message_times(message: str, offset_s: float) -> str:
    """``message`` with every ``t = X s`` moved by ``offset_s`` (a leg's clock → the mission's)."""
    if offset_s == 0.0:
        return message
    return _TIME.sub(lambda m: f"t = {float(m.group(1)) + offset_s:.2f} s", message)


def _least(values):
    finite = [float(v) for v in values if v is not None]
    return min(finite) if finite else None


def join_legs(results: list[RunResult], *, n_legs: int | None = None, waypoints_latlon=None,
              route: dict | None = None, settings: dict | None = None,
              obstacles_sensed: int | None = None) -> RunResult:
    """One RunResult from the legs of a mission, flown in order, each from the previous leg's final state.

    ``n_legs``: the mission's legs (≥ the legs flown; default: those flown); ``waypoints_latlon``: the
    mission's waypoints [(lat, lon) deg, …] (legs + 1 of them), for the per-leg entries; ``route``: the
    route document of the mission (default: the single leg's); ``settings``: the flight's settings
    (default: the first leg's); ``obstacles_sensed``: obstacles seen over the whole mission (default:
    the most any leg saw).  Given one leg, the result's metrics are that leg's (plus ``legs``).
    """
    if not results:
        raise ValueError("join_legs needs at least one leg")
    n_legs = n_legs or len(results)
    if n_legs < len(results):
        raise ValueError(f"join_legs: {len(results)} legs flown, more than the mission's {n_legs}")
    offsets = np.concatenate([[0.0], np.cumsum([float(r.t[-1]) for r in results])])[:-1]
    keep = [slice(None, -1)] * (len(results) - 1) + [slice(None)]  # the shared sample: once, as the next leg's

    def cat(get):
        return np.concatenate([get(r)[k] for r, k in zip(results, keep)])

    t = np.concatenate([r.t[k] + off for r, k, off in zip(results, keep, offsets)])
    mpc = {}
    for c in MPC_COLUMNS:
        values = [v + off if c == "t" else v for r, off in zip(results, offsets) for v in r.mpc[c]]
        mpc[c] = np.array(values) if values else np.asarray(results[0].mpc[c])
    last = results[-1]
    if len(results) == 1 and n_legs == 1:
        message = last.message
    else:
        message = f"leg {len(results)} of {n_legs}: {shift_message_times(last.message, float(offsets[-1]))}"
    route_doc = dict(route if route is not None else last.route)
    end = last.x[-1]
    route_doc.update({"end_ne": [float(end[State.N]), float(end[State.E])], "end_time_s": float(t[-1])})
    if "end_latlon" in last.route:
        route_doc["end_latlon"] = list(last.route["end_latlon"])
    joined = RunResult(t=t, x=cat(lambda r: r.x), u=cat(lambda r: r.u), ref=cat(lambda r: r.ref),
                       terrain=cat(lambda r: r.terrain), floor=cat(lambda r: r.floor),
                       latlon=cat(lambda r: r.latlon), mpc=mpc, status=last.status, message=message,
                       settings=settings if settings is not None else results[0].settings, route=route_doc)
    joined.obstacles = list(results[0].obstacles)  # every leg flies through the same obstacle world
    for name in TERRAIN_COLUMNS:  # with a truth terrain: the map (and fused map) under the vehicle
        if all(getattr(r, name) is not None for r in results):
            setattr(joined, name, cat(lambda r, name=name: getattr(r, name)))
    if all(r.sensing_ms is not None for r in results):
        joined.sensing_ms = {k: [v for r in results for v in r.sensing_ms[k]] for k in results[0].sensing_ms}
    agl_ref = cat(lambda r: np.full(len(r.t), float(r.route["agl_m"])))
    xt = cat(lambda r: cross_track(r.x[:, State.N], r.x[:, State.E], r.route["start_ne"], r.route["goal_ne"]))
    summary = flight_summary(joined, agl_ref, min(float(r.summary["min_clearance_m"]) for r in results),
                             cross_track_m=xt)
    for key in OBSTACLE_MIN_KEYS:  # each leg's includes the chords between samples
        summary[key] = _least(r.summary.get(key) for r in results)
    summary["obstacle_count"] = max(int(r.summary.get("obstacle_count", 0)) for r in results)
    summary["obstacles_sensed"] = (int(obstacles_sensed) if obstacles_sensed is not None
                                   else max(int(r.summary.get("obstacles_sensed", 0)) for r in results))
    adapted = [r.summary["speed_adaptation"] for r in results if "speed_adaptation" in r.summary]
    if adapted:
        summary["speed_adaptation"] = {"updates_slowed": sum(int(a["updates_slowed"]) for a in adapted),
                                       "min_speed_mps": _least(a["min_speed_mps"] for a in adapted)}
        if all("updates_sight_limited" in a for a in adapted):
            summary["speed_adaptation"]["updates_sight_limited"] = sum(int(a["updates_sight_limited"])
                                                                        for a in adapted)
    summary["legs"] = [leg_entry(i + 1, r, float(off), waypoints_latlon) for i, (r, off) in
                       enumerate(zip(results, offsets))]
    joined.summary = summary
    return joined


def leg_entry(index: int, result: RunResult, offset_s: float, waypoints_latlon=None) -> dict:
    """``summary["legs"]`` entry of leg ``index`` (1-based) flown as ``result`` from mission time ``offset_s``."""
    s, r = result.summary, result.route
    entry = {"index": index, "from_ne": [float(v) for v in r["start_ne"]], "to_ne": [float(v) for v in r["goal_ne"]]}
    if waypoints_latlon is not None:
        entry["from_latlon"] = [float(v) for v in waypoints_latlon[index - 1]]
        entry["to_latlon"] = [float(v) for v in waypoints_latlon[index]]
    entry.update({
        "speed_mps": float(r["speed_mps"]), "agl_m": float(r["agl_m"]), "capture_m": float(r["capture_radius_m"]),
        "status": result.status.value, "start_time_s": offset_s, "end_time_s": offset_s + float(result.t[-1]),
        "length_m": float(r["length_m"]),
        "agl_error_mean_abs_m": s["agl_error_mean_abs_m"], "agl_error_max_abs_m": s["agl_error_max_abs_m"],
        "cross_track_mean_abs_m": s["cross_track_error_mean_abs_m"],
        "cross_track_max_abs_m": s["cross_track_error_max_abs_m"],
        "min_clearance_m": s["min_clearance_m"],
    })
    return entry
