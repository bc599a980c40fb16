"""Obstacle avoidance (thesis ch. 6, Figs. 6-4, 6-6, 6-8) and a seeded obstacle campaign on Mt. Adams.

Flights are short legs (1.2 km) of the gentle Mt. Adams section south of
the summit (``mt_adams_gentle.toml``), DTED0, default MPC (5 Laguerre,
hard constraints, daqp) and the default obstacle guidance of
:mod:`noe.obstacles.avoidance` (150 m sensor, 5 m margins, derived lead).

1. Fig. 6-4 analogue: a 15 m power line across leg A, flown at 10 … 50 kts
   (altitude profile near the wire).
2. Fig. 6-6 / 6-8 analogues: a 20 m tree (radius 4 m) 2 m right of the
   line, straight-line bounds (§6.2) and intermediate waypoints (§6.3),
   10 … 50 kts (plan view).
3. Lead distance: the wire with the thesis' fixed-lead step reference at
   leads 10 … 150 m per speed; the shortest lead that gets over the wire
   with the margin kept, beside the derived lead.
4. Campaign: ``SEEDS`` seeded random fields (8 obstacles, 200 m corridor,
   ``noe.obstacles.random``) on three legs, at 10, 20 and 30 kts, for each
   lateral method; every run's status, obstacle collisions, margin
   violations, min clearances, extra distance and time against the same
   leg flown without obstacles.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from noe.studies import common
from noe.studies.sweep import run_sweep

TITLE = "Obstacle avoidance: go-over, go-around and a seeded campaign (thesis ch. 6)"
LON = -121.4909
LEGS = {"A": (46.1529, 46.1421), "B": (46.1421, 46.1313), "C": (46.1313, 46.1205)}
SPEEDS_FIG = (10, 15, 20, 25, 30, 35, 40, 45, 50)
SPEEDS_CAMPAIGN = (10, 20, 30)
METHODS = ("bounds", "waypoint")
LEADS = (10, 25, 40, 60, 80, 110, 150)
STEP_LEADS = (25, 80, 150)
SEEDS = 20
N_RANDOM = 8
WIRE_N_M = 500.0  # along leg A
TREE_N_M = 700.0
MARGIN_TOL_M = 0.05  # a clearance this far under the 5 m margin still counts as kept (QP tolerance)


def _ll(leg: str, along: float, right: float) -> list[float]:
    """(lat, lon) of a point ``along`` m down the leg (which flies south) and ``right`` m to its right."""
    from noe.terrain import LocalFrame

    lat0 = LEGS[leg][0]
    lat, lon = LocalFrame(lat0, LON).to_geodetic(-along, -right)
    return [float(lat), float(lon)]


def scenario_doc(job: dict) -> dict:
    leg = job["leg"]
    lat0, lat1 = LEGS[leg]
    obs: dict = {"avoid": job.get("method", "bounds")}
    if "lead_m" in job:
        obs["lead_m"] = float(job["lead_m"])
    if "shape" in job:
        obs["wire_reference"] = job["shape"]
    if job.get("wire"):
        obs["wire"] = [{"points": [_ll(leg, WIRE_N_M, -150.0), _ll(leg, WIRE_N_M, 150.0)], "height_m": 15.0,
                        "sag_m": 1.0, "name": "line"}]
    if job.get("tree"):
        obs["cylinder"] = [{"lat": _ll(leg, TREE_N_M, 2.0)[0], "lon": _ll(leg, TREE_N_M, 2.0)[1], "radius_m": 4.0,
                            "height_m": 20.0, "name": "tree"}]
    if job.get("seed") is not None:
        obs.update(random_count=N_RANDOM, random_seed=int(job["seed"]), corridor_m=200.0)
    doc = {
        "terrain": {"dem": [str(common.adams_tile())], "margin_m": 400.0},
        "route": {"start": [lat0, LON], "goal": [lat1, LON], "speed_kts": float(job["speed_kts"]), "agl_m": 6.0},
        "sim": {"supervisor": False},  # the thesis' loop: a failed MPC update ends the flight
        "mpc": dict(common.THESIS_FORM), "guidance": {"lateral": "redraw"},  # the thesis' form (common)
    }
    if len(obs) > 1 or job.get("seed") is not None:
        doc["obstacles"] = obs
    return doc


def fly_job(job: dict) -> dict:
    """One flight of this study (module-level for the sweep's workers)."""
    from noe.mission import fly, prepare_flight
    from noe.scenario import scenario_from_dict
    from noe.vehicle import State

    prepared = prepare_flight(scenario_from_dict(scenario_doc(job), name=job["key"]))
    result = fly(prepared)
    s = result.summary
    x = result.x
    step = np.diff(x[:, [State.N, State.E]], axis=0)
    every = 5
    from noe.sim.metrics import cross_track

    start, goal = np.asarray(prepared.route.start_ne), np.asarray(prepared.route.goal_ne)
    unit = (goal - start) / np.hypot(*(goal - start))
    along = (x[:, State.N] - start[0]) * unit[0] + (x[:, State.E] - start[1]) * unit[1]
    right = cross_track(x[:, State.N], x[:, State.E], start, goal)
    out = {
        "status": result.status.value,
        "message": result.message,
        "ok": bool(result.status.ok),
        "sim_time_s": s["sim_time_s"],
        "horizontal_m": float(np.sum(np.hypot(step[:, 0], step[:, 1]))),
        "min_clearance_m": s["min_clearance_m"],
        "min_obstacle_clearance_m": s["min_obstacle_clearance_m"],
        "min_cylinder_clearance_m": s["min_cylinder_clearance_m"],
        "min_wire_clearance_m": s["min_wire_clearance_m"],
        "obstacles_sensed": s["obstacles_sensed"],
        "obstacle_count": s["obstacle_count"],
        "agl_error_max_abs_m": s["agl_error_max_abs_m"],
        "n": along[::every].tolist(),  # along the leg (m)
        "e": right[::every].tolist(),  # right of the leg (m)
        "h": (-x[::every, State.D]).tolist(),
        "terrain": result.terrain[::every].tolist(),
        "ref_h": result.ref[::every, 2].tolist(),
    }
    if prepared.obstacles is not None:
        out["obstacles"] = [
            {"kind": o.kind, "n": o.n, "e": o.e, "radius_m": o.radius_m} if hasattr(o, "radius_m")
            else {"kind": o.kind, "points": [list(p) for p in o.points_ne]} for o in prepared.obstacles.world
        ]
    return out


def jobs(quick: bool) -> dict[str, list[dict]]:
    speeds = (10, 30) if quick else SPEEDS_FIG
    seeds = range(2) if quick else range(SEEDS)
    leads = (25, 80) if quick else LEADS
    camp_speeds = (10, 30) if quick else SPEEDS_CAMPAIGN
    out = {
        "wire": [{"key": f"wire-{v}", "leg": "A", "speed_kts": v, "wire": True} for v in speeds],
        "tree": [{"key": f"tree-{m}-{v}", "leg": "A", "speed_kts": v, "tree": True, "method": m}
                 for m in METHODS for v in speeds],
        "lead": [{"key": f"lead-{v}-{L}", "leg": "A", "speed_kts": v, "wire": True, "lead_m": L}
                 for v in speeds for L in leads],
        "step": [{"key": f"step-{v}-{L}", "leg": "A", "speed_kts": v, "wire": True, "lead_m": L, "shape": "step"}
                 for v in speeds for L in STEP_LEADS],
        "base": [{"key": f"base-{leg}-{v}", "leg": leg, "speed_kts": v} for leg in LEGS for v in camp_speeds],
        "campaign": [{"key": f"camp-{m}-{v}-{s}", "leg": "ABC"[s % 3], "speed_kts": v, "seed": s, "method": m}
                     for m in METHODS for v in camp_speeds for s in seeds],
    }
    return out


def _margin_kept(r: dict, margin: float = 5.0) -> bool:
    c = [r[k] for k in ("min_cylinder_clearance_m", "min_wire_clearance_m") if r.get(k) is not None]
    return all(v >= margin - MARGIN_TOL_M for v in c)


def _fmt(v, nd=1):
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.{nd}f}"


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    from noe.obstacles import AvoidanceConfig, derived_lead_m

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    common.adams_tile()  # a clear error when the data is absent
    groups = jobs(quick)
    flat = [j for g in groups.values() for j in g]
    results = run_sweep(flat, fly_job, common.cache_dir(out_dir, "obstacles", quick), workers, label="obstacles")
    by_key = {j["key"]: r for j, r in zip(flat, results)}
    md = [f"# {TITLE}", "", __doc__.split("\n\n", 1)[1].strip(), ""]

    # -- Fig. 6-4: go-over -------------------------------------------------------------------
    fig, ax = common.figure(9, 4.5)
    a = ax[0, 0]
    rows = []
    for j in groups["wire"]:
        r = by_key[j["key"]]
        n = np.asarray(r["n"])
        sel = (n > WIRE_N_M - 200) & (n < WIRE_N_M + 150)
        a.plot(n[sel] - WIRE_N_M, np.asarray(r["h"])[sel] - np.asarray(r["terrain"])[sel],
               label=f"{j['speed_kts']} kts")
        rows.append([j["speed_kts"], r["status"], _fmt(r["min_wire_clearance_m"], 2), _fmt(r["min_clearance_m"], 2)])
    a.axvline(0.0, color="k", lw=0.8)
    a.set_xlabel("distance past the wire (m)")
    a.set_ylabel("height above ground (m)")
    a.set_title("Go-over of a 15 m wire (floor = wire + 5 m), derived lead")
    a.legend(fontsize=7, ncol=3)
    md += ["## Go-over (Fig. 6-4)", "", f"![go-over]({common.save(fig, out_dir / 'obstacles_wire.png')})", "",
           common.md_table(["speed (kts)", "status", "min wire clearance (m)", "min ground clearance (m)"], rows), "",
           "Thesis: go-over worked at all tested speeds (to 30 kts) with a fixed 25 m lead; more lead needed "
           "above 30 kts.  Here the lead is derived (see the lead table).", ""]
    common.write_csv(out_dir / "obstacles_wire.csv", ["speed_kts", "status", "min_wire_clearance_m", "min_clearance_m"],
                     [[j["speed_kts"], by_key[j["key"]]["status"], by_key[j["key"]]["min_wire_clearance_m"],
                       by_key[j["key"]]["min_clearance_m"]] for j in groups["wire"]])

    # -- Figs. 6-6 / 6-8: go-around --------------------------------------------------------
    fig, ax = common.figure(10, 5, 1, 2, sharey=True)
    rows = []
    for col, m in enumerate(METHODS):
        a = ax[0, col]
        for j in (j for j in groups["tree"] if j["method"] == m):
            r = by_key[j["key"]]
            n, e = np.asarray(r["n"]), np.asarray(r["e"])
            sel = (n > TREE_N_M - 200) & (n < TREE_N_M + 200)
            a.plot(e[sel], n[sel] - TREE_N_M, label=f"{j['speed_kts']} kts")
            rows.append([m, j["speed_kts"], r["status"], _fmt(r["min_cylinder_clearance_m"], 2),
                         _fmt(r["horizontal_m"]
                              - by_key.get(f"base-A-{j['speed_kts']}", {}).get("horizontal_m", math.nan), 1)
                         if f"base-A-{j['speed_kts']}" in by_key else "–"])
        t = np.linspace(0, 2 * np.pi, 60)
        a.plot(2.0 + 4.0 * np.cos(t), 4.0 * np.sin(t), "k")
        a.plot(2.0 + 9.0 * np.cos(t), 9.0 * np.sin(t), "k:", lw=0.8)
        a.set_title({"bounds": "straight-line bounds (Fig. 6-6)", "waypoint": "intermediate waypoints (Fig. 6-8)"}[m])
        a.set_xlabel("right of the leg (m)")
        a.set_xlim(-30.0, 30.0)
    ax[0, 0].set_ylabel("along the leg, past the tree (m)")
    ax[0, 0].legend(fontsize=7)
    md += ["## Go-around (Figs. 6-6, 6-8)", "", f"![go-around]({common.save(fig, out_dir / 'obstacles_tree.png')})", "",
           common.md_table(["method", "speed (kts)", "status", "min tree clearance (m)", "extra distance (m)"],
                           rows), "",
           "Tree radius 4 m, margin 5 m (dotted circle).  Thesis: both methods avoided all trees at the tested "
           "speeds without violating the margins.", ""]
    common.write_csv(out_dir / "obstacles_tree.csv", ["method", "speed_kts", "status", "min_cylinder_clearance_m"],
                     [[j["method"], j["speed_kts"], by_key[j["key"]]["status"],
                       by_key[j["key"]]["min_cylinder_clearance_m"]]
                      for j in groups["tree"]])

    # -- lead distance ---------------------------------------------------------------------
    cfg = AvoidanceConfig()
    speeds = sorted({j["speed_kts"] for j in groups["lead"]})
    leads = sorted({j["lead_m"] for j in groups["lead"]})
    rows, csv_rows = [], []
    for v in speeds:
        ok_leads = []
        cells = []
        for L in leads:
            r = by_key[f"lead-{v}-{L}"]
            good = r["ok"] and _margin_kept(r)
            cells.append("ok" if good else r["status"].replace("_", " "))
            if good:
                ok_leads.append(L)
            csv_rows.append([v, L, r["status"], r["min_wire_clearance_m"]])
        derived = derived_lead_m(v * common.KTS, 15.0 + cfg.wire_margin_m + cfg.ref_above_floor_m - 6.0 - 1.0,
                                 0.5, cfg)
        d = by_key.get(f"wire-{v}")
        steps = []
        for L in STEP_LEADS:
            r = by_key.get(f"step-{v}-{L}")
            if r is not None:
                steps.append("ok" if r["ok"] and _margin_kept(r) else r["status"].replace("_", " "))
                csv_rows.append([v, L, "step: " + r["status"], r["min_wire_clearance_m"]])
        rows.append([v, f"{min(ok_leads)} m" if ok_leads else "none", f"{derived:.0f} m",
                     ("ok" if d and d["ok"] and _margin_kept(d) else (d["status"] if d else "–"))] + cells
                    + [", ".join(steps) or "–"])
    md += ["## Lead distance per speed", "",
           "Fixed lead: the raised reference is a raised-cosine ramp spanning the lead; last column: the "
           f"thesis' step of the reference at a fixed lead of {', '.join(map(str, STEP_LEADS))} m.  Derived lead "
           "lead = V·t_r + Δh / tan γ_max(V), γ_max = min(30°, atan(2.0 m/s ÷ V)), t_r = 1.5 s, Δh = 15 m "
           "(14 m wire at mid-span + 5 m margin + 2 m reference offset − 6 m AGL) — see "
           "`noe.obstacles.avoidance` for the derivation.", "",
           common.md_table(["speed (kts)", "shortest fixed lead that works", "derived lead", "derived-lead flight"]
                           + [f"{L} m" for L in leads] + ["step at " + "/".join(map(str, STEP_LEADS)) + " m"], rows),
           "", f"Derived lead: {sum(r[3] == 'ok' for r in rows)} of {len(rows)} speeds got over the wire with "
           "the margin kept.  Where the derived lead exceeds the 150 m sensor range (above ~33 kts) its ramp "
           "starts at first sighting, i.e. part of it is cut off.", ""]
    common.write_csv(out_dir / "obstacles_lead.csv", ["speed_kts", "lead_m", "status", "min_wire_clearance_m"],
                     csv_rows)

    # -- campaign --------------------------------------------------------------------------
    rows, csv_rows = [], []
    for m in METHODS:
        for v in sorted({j["speed_kts"] for j in groups["campaign"]}):
            rs = [(j, by_key[j["key"]]) for j in groups["campaign"] if j["method"] == m and j["speed_kts"] == v]
            statuses: dict[str, int] = {}
            extra, dt_, clear_c, clear_w, viol = [], [], [], [], 0
            for j, r in rs:
                statuses[r["status"]] = statuses.get(r["status"], 0) + 1
                base = by_key[f"base-{j['leg']}-{v}"]
                if r["ok"]:
                    extra.append(r["horizontal_m"] - base["horizontal_m"])
                    dt_.append(r["sim_time_s"] - base["sim_time_s"])
                if r["min_cylinder_clearance_m"] is not None:
                    clear_c.append(r["min_cylinder_clearance_m"])
                if r["min_wire_clearance_m"] is not None:
                    clear_w.append(r["min_wire_clearance_m"])
                viol += 0 if _margin_kept(r) else 1
                csv_rows.append([m, v, j["seed"], j["leg"], r["status"], r["min_obstacle_clearance_m"],
                                 r["min_cylinder_clearance_m"], r["min_wire_clearance_m"], r["obstacles_sensed"],
                                 r["obstacle_count"], r["horizontal_m"] - base["horizontal_m"],
                                 r["sim_time_s"] - base["sim_time_s"], r["message"]])
            coll = statuses.get("obstacle_collision", 0)
            rows.append([m, v, len(rs), ", ".join(f"{k} {n}" for k, n in sorted(statuses.items())), coll, viol,
                         _fmt(min(clear_c) if clear_c else None, 2), _fmt(min(clear_w) if clear_w else None, 2),
                         _fmt(float(np.median(extra)) if extra else None), _fmt(max(extra) if extra else None),
                         _fmt(float(np.median(dt_)) if dt_ else None)])
    common.write_csv(out_dir / "obstacles_campaign.csv",
                     ["method", "speed_kts", "seed", "leg", "status", "min_obstacle_clearance_m",
                      "min_cylinder_clearance_m", "min_wire_clearance_m", "obstacles_sensed", "obstacle_count",
                      "extra_distance_m", "extra_time_s", "message"], csv_rows)
    md += ["## Campaign", "",
           f"{len(groups['campaign']) // (len(METHODS) * len(set(j['speed_kts'] for j in groups['campaign'])))} "
           f"seeded fields of {N_RANDOM} obstacles (≈30 % wires) in a 200 m corridor per speed and method, "
           "legs A/B/C by seed; extra distance and time against the same leg without obstacles (successful runs). "
           "Margin violation: a clearance under the 5 m margin by more than "
           f"{MARGIN_TOL_M} m (cylinders horizontal, wires 3-D).  Every run is in `obstacles_campaign.csv`.", "",
           common.md_table(["method", "speed (kts)", "runs", "statuses", "obstacle collisions", "margin violations",
                            "min tree clearance (m)", "min wire clearance (m)", "median extra distance (m)",
                            "max extra distance (m)", "median extra time (s)"], rows), ""]
    fails = [r for r in csv_rows if r[4] != "reached_goal"]
    if fails:
        md += (["Runs that did not reach the goal:", ""]
               + [f"- {r[0]} {r[1]} kts seed {r[2]}: {r[4]} — {r[12]}" for r in fails] + [""])
    path = out_dir / "obstacles.md"
    path.write_text("\n".join(md))
    return path
