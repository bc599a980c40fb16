"""Map ≠ truth (issue 13): map-only flight beside LIDAR + fused-map flight, against the truth terrain.

* **São Tomé**: truth = the DTED1 3″ tile ``../shared/data/dted1_saotome`` (real voids, filled),
  map = the same tile block-averaged to DTED0 spacing (``[terrain] map_reduce = 10``, 30″);
  2 km routes up the steepest relief (:data:`SAO_TOME_ROUTES`: the two 2 km windows of largest mean
  slope, found with a 21-post moving average of |∇z| on the tile, flown uphill along their mean
  gradient) at 10, 20, 30 kts, LIDAR on (world seeds :data:`SAO_TOME_SEEDS`: the LIDAR's dropouts and range
  noise) and off (one flight each: nothing in it is random).
* **Mt. Adams**: ``scenarios/mt_adams.toml`` (3.6 km down the south flank) with
  ``map_error = "dted0"``, seeds ``MT_ADAMS_SEEDS``, 10 and 20 kts, LIDAR on and off.

Every flight is ``noe fly``'s (``noe.mission.prepare_flight`` + ``fly``: calm world, supervisor,
speed adaptation, default MPC).  Flights run one after another in this process (``workers`` is
ignored: 2 shared cores).  Writes ``truth.csv`` and ``truth.md`` into the output folder.
"""

from __future__ import annotations

import csv
import math
import time
from pathlib import Path

from noe.errors import ConfigError

TITLE = "Map ≠ truth: map-only flight vs LIDAR + fused map (issue 13)"
SAO_TOME_DEM = "../shared/data/dted1_saotome/n00_e006_3arc_v2.dt1"
"""Relative to the repository root (the study's working folder)."""
SAO_TOME_ROUTES = (("sao-tome-A", 0.3008, 6.5317, 134.0), ("sao-tome-B", 0.3250, 6.5633, 152.0))
"""(name, centre lat, lon (deg), uphill azimuth (deg from north)): mean slope 0.67 and 0.65 over 2 km."""
ROUTE_M = 2000.0
SAO_TOME_SPEEDS = (10.0, 20.0, 30.0)
SAO_TOME_SEEDS = (0, 1, 2, 3)
MT_ADAMS_SEEDS = tuple(range(1, 21))
MT_ADAMS_SPEEDS = (10.0, 20.0)
TARGET_CLEARANCE_M = 3.0
COLUMNS = ("case", "route", "speed_kts", "seed", "lidar", "status", "reached", "collision", "min_truth_clearance_m",
           "agl_err_truth_mean_m", "agl_err_truth_max_m", "agl_err_map_mean_m", "map_err_rms_track_m",
           "fused_rms_seen_m", "fused_rms_track_seen_m", "lidar_points", "min_speed_mps", "sight_updates",
           "mpc_median_ms", "lidar_ms", "fusion_ms", "update_ms", "update_cast_ms", "wall_s")


def _endpoints(lat: float, lon: float, azimuth_deg: float, length_m: float = ROUTE_M):
    from noe.terrain import LocalFrame

    frame = LocalFrame(lat, lon)
    a = math.radians(azimuth_deg)
    half = 0.5 * length_m
    start = frame.to_geodetic(-half * math.cos(a), -half * math.sin(a))
    goal = frame.to_geodetic(half * math.cos(a), half * math.sin(a))
    return tuple(float(c) for c in start), tuple(float(c) for c in goal)


def cases(quick: bool = False, seeds=MT_ADAMS_SEEDS):
    """(case, route, speed kts, seed, lidar, scenario dict, source) of every flight."""
    out = []
    routes = SAO_TOME_ROUTES[:1] if quick else SAO_TOME_ROUTES
    dem = str(Path(SAO_TOME_DEM).resolve())
    for name, lat, lon, az in routes:
        start, goal = _endpoints(lat, lon, az)
        for v in (SAO_TOME_SPEEDS[:1] if quick else SAO_TOME_SPEEDS):
            for lidar, seed in [(False, 0)] + [(True, s) for s in (SAO_TOME_SEEDS[:1] if quick else SAO_TOME_SEEDS)]:
                doc = {"terrain": {"dem": [dem], "map_reduce": 10, "lidar": lidar},
                       "route": {"start": list(start), "goal": list(goal), "speed_kts": v}, "world": {"seed": seed}}
                out.append(("sao-tome", name, v, seed, lidar, doc, None))
    adams = Path(__file__).resolve().parents[3] / "scenarios" / "mt_adams.toml"
    for seed in (seeds[:1] if quick else seeds):
        for v in MT_ADAMS_SPEEDS[:1] if quick else MT_ADAMS_SPEEDS:
            for lidar in (False, True):
                doc = {"terrain": {"map_error": "dted0", "lidar": lidar}, "route": {"speed_kts": v},
                       "world": {"seed": seed}}
                out.append(("mt-adams", "mt_adams.toml", v, seed, lidar, doc, str(adams)))
    return out


def fly_case(doc: dict, source: str | None) -> dict:
    """Fly one case; the summary's figures as a row."""
    from noe.mission import fly, prepare_flight
    from noe.scenario import load_scenario, scenario_from_dict, with_overrides

    if source is None:
        sc = scenario_from_dict(doc, name="truth")
    else:
        sc = with_overrides(load_scenario(source), **doc)
    t0 = time.perf_counter()
    r = fly(prepare_flight(sc))
    s, tr = r.summary, r.summary["truth"]
    sp = s.get("speed_adaptation") or {}
    return {"status": r.status.value, "reached": bool(r.status.ok),
            "collision": r.status.value in ("ground_collision", "obstacle_collision"),
            "min_truth_clearance_m": tr["min_truth_clearance_m"],
            "agl_err_truth_mean_m": tr["agl_error_vs_truth_mean_abs_m"],
            "agl_err_truth_max_m": tr["agl_error_vs_truth_max_abs_m"],
            "agl_err_map_mean_m": tr["agl_error_vs_map_mean_abs_m"],
            "map_err_rms_track_m": tr["map_error_rms_under_track_m"],
            "fused_rms_seen_m": tr["fused_rms_vs_truth_seen_m"],
            "fused_rms_track_seen_m": tr["fused_rms_vs_truth_under_track_seen_m"],
            "lidar_points": tr["lidar_points_fused"], "min_speed_mps": sp.get("min_speed_mps"),
            "sight_updates": sp.get("updates_sight_limited"), "mpc_median_ms": s["mpc_iteration_ms"]["median"],
            "lidar_ms": tr["lidar_scan_ms_median"], "fusion_ms": tr["fusion_ms_median"],
            "update_ms": tr["update_ms_median"], "update_cast_ms": tr["update_with_cast_ms_median"],
            "wall_s": time.perf_counter() - t0}


def _fmt(v, nd=2):
    if v is None or v == "":
        return "–"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return str(v)


def report(rows: list[dict], wall_s: float, note: str) -> str:
    lines = [f"# {TITLE}", "", note, "",
             "Targets (issue 13): São Tomé, LIDAR on: 0 collisions and min truth clearance ≥ 3 m; LIDAR off: "
             "shows what map-only flight does. Mt. Adams `--map-error dted0`: 0 collisions with the LIDAR, AGL "
             "error against the truth beside the map-only figure.", ""]
    for case in ("sao-tome", "mt-adams"):
        part = [r for r in rows if r["case"] == case]
        if not part:
            continue
        lines += [f"## {case}", "", "| group | flights | reached | collisions | min truth clearance (m) | "
                  "flights < 3 m | AGL err vs truth mean (m) | AGL err vs map mean (m) | map err RMS (m) | "
                  "fused RMS seen (m) | MPC median (ms) | update on board (ms) | + casts (ms) |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        groups = sorted({(r["speed_kts"], r["lidar"]) for r in part})
        for v, lidar in groups:
            g = [r for r in part if r["speed_kts"] == v and r["lidar"] == lidar]

            def mean(key, g=g):
                vals = [r[key] for r in g if r[key] is not None]
                return sum(vals) / len(vals) if vals else None

            lines.append(f"| {v:g} kts, LIDAR {'on' if lidar else 'off'} | {len(g)} | {sum(r['reached'] for r in g)} "
                         f"| {sum(r['collision'] for r in g)} | {_fmt(min(r['min_truth_clearance_m'] for r in g))} | "
                         f"{sum(r['min_truth_clearance_m'] < TARGET_CLEARANCE_M for r in g)} | "
                         f"{_fmt(mean('agl_err_truth_mean_m'))} | {_fmt(mean('agl_err_map_mean_m'))} | "
                         f"{_fmt(mean('map_err_rms_track_m'))} | {_fmt(mean('fused_rms_track_seen_m'))} | "
                         f"{_fmt(mean('mpc_median_ms'))} | {_fmt(mean('update_ms'))} | "
                         f"{_fmt(mean('update_cast_ms'))} |")
        lines += ["", "Means over the group's flights, up to where each ended; 'fused RMS seen': fused map − truth "
                  "under the flown track where the LIDAR has seen it; 'update on board': the median "
                  "MPC update with the LIDAR — that update's fusion (its five scans and the spreading) + "
                  "the reference + the MPC iteration; '+ casts': with the period's five simulated ray casts "
                  "(the sensor's work, on the same core here).", ""]
    lines += ["## Every flight", "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r[c]) for c in COLUMNS) + " |")
    lines += ["", f"Wall time {wall_s:.0f} s, one flight at a time.", ""]
    return "\n".join(lines)


def run_study(out_dir: Path | str = "reports/truth", quick: bool = False, seeds=MT_ADAMS_SEEDS,
              note: str = "") -> Path:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if not Path(SAO_TOME_DEM).exists():
        raise ConfigError(f"the São Tomé DTED1 tile {SAO_TOME_DEM!r} is not there: run from the repository root")
    rows, t0 = [], time.perf_counter()
    stem = "truth-quick" if quick else "truth"
    for case, route, v, seed, lidar, doc, source in cases(quick, seeds):
        row = {"case": case, "route": route, "speed_kts": v, "seed": seed, "lidar": lidar}
        row.update(fly_case(doc, source))
        rows.append(row)
        print(" ".join(f"{k}={_fmt(row[k])}" for k in ("case", "route", "speed_kts", "seed", "lidar", "status",
                                                        "min_truth_clearance_m", "wall_s")), flush=True)
        with open(out_dir / f"{stem}.csv", "w", newline="") as fh:
            w = csv.DictWriter(fh, COLUMNS)
            w.writeheader()
            w.writerows(rows)
        path = out_dir / f"{stem}.md"
        path.write_text(report(rows, time.perf_counter() - t0, note))
    return path


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    """The study interface of :mod:`noe.studies` (``workers`` ignored: flights one at a time)."""
    return run_study(out_dir, quick)


if __name__ == "__main__":  # pragma: no cover
    import sys

    n = int(sys.argv[1]) if len(sys.argv) > 1 else len(MT_ADAMS_SEEDS)
    run_study(seeds=MT_ADAMS_SEEDS[:n], note=f"Mt. Adams seeds 1–{n}." if n < 20 else "")
