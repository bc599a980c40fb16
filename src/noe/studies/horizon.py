"""Prediction horizon 3–18 s on the hardest Mt. Adams section (thesis §5.2.1, Figs. 5-1..5-3).

Thesis: 3 s unstable, 4 s marginally stable, tracking improving up to ~6 s and
level beyond; 10 s chosen.  Here: the section with the steepest terrain
flight-path angle among the five of ``noe.studies.sections`` (the whole 3.6 km), 10 kts, hard constraints, 5 Laguerre
functions (pole 0.97 at every horizon — its time constant is ~1.6 s, so it
is the same family of shapes for every horizon).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from noe.studies import common
from noe.studies.sweep import run_sweep

TITLE = "Prediction horizon length: stability and maximum errors (thesis §5.2.1)"
HORIZONS = (3, 4, 5, 6, 7, 8, 10, 12, 14, 16, 18)
THESIS = {3: "unstable", 4: "marginal", 5: "improving", 6: "good", 7: "good", 8: "good"}
SPEED_KTS = 10
LENGTH_M = None  # the whole section


def hardest(quick: bool):
    from noe.studies.sections import scan_sections

    secs = scan_sections(quick)
    k = max(secs, key=lambda i: max(abs(f) for f in secs[i]["fpa_deg"]))
    return k, secs[k]


def verdict(r: dict) -> str:
    """Outcome class: 'unstable' (did not reach the goal), 'marginal' (max |h err| > 3 m), 'good'."""
    if not r["ok"]:
        return "unstable"
    return "marginal" if r["summary"]["tracking_error_max_abs"]["h_m"] > 3.0 else "good"


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    from noe.studies.sections import section_terrain_spec

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    md = [f"## {TITLE}", ""]
    path = out_dir / "horizon.md"
    k, sec = hardest(quick)
    horizons = (3, 6) if quick else HORIZONS
    length = 150.0 if quick else (LENGTH_M or sec["length"])
    start = sec["start"]
    d = math.copysign(1.0, sec["goal"][0] - start[0])
    goal = (start[0] + d * length, start[1])
    jobs = [{"key": f"h{h}", "terrain": section_terrain_spec(sec), "start": list(start), "goal": list(goal),
             "speed_mps": SPEED_KTS * common.KTS, "mpc": {"horizon_s": float(h)}} for h in horizons]
    res = run_sweep(jobs, common.fly, common.cache_dir(out_dir, "horizon", quick), workers, label="horizon")
    rows, csv_rows = [], []
    for h, r in zip(horizons, res):
        s = r["summary"]
        mx = s["tracking_error_max_abs"]
        t_s = np.asarray(r["series"]["t"])
        late = np.abs(np.asarray(r["series"]["err_h"]))[t_s >= 10.0]
        after = float(late.max()) if late.size else math.nan
        rows.append([f"{h} s", THESIS.get(h, "good (≥ 6 s)"), verdict(r), r["status"], mx["n_m"], mx["e_m"], mx["h_m"],
                     after, s["agl_error_mean_abs_m"], r["iteration_ms_mean"]])
        csv_rows.append([h, verdict(r), r["status"], mx["n_m"], mx["e_m"], mx["h_m"], s["agl_error_mean_abs_m"],
                         r["iteration_ms_mean"], r["message"]])
    common.write_csv(out_dir / "horizon.csv", ["horizon_s", "verdict", "status", "max_abs_err_n_m", "max_abs_err_e_m",
                     "max_abs_err_h_m", "agl_error_mean_abs_m", "mpc_iteration_ms_mean", "message"], csv_rows)
    fig, ax = common.figure(9, 5.5, nrows=2, ncols=1)
    for h, r in zip(horizons, res):
        if h <= 8:
            s = r["series"]
            dist = np.abs(np.asarray(s["n"]) - start[0])
            ax[0, 0].plot(dist, s["err_h"], label=f"{h} s ({r['status']})")
    ax[0, 0].set_xlabel("distance along the section (m)")
    ax[0, 0].set_ylabel("altitude error (m)")
    ax[0, 0].set_yscale("symlog", linthresh=1e-3)
    ax[0, 0].set_title(f"Section {k}, {SPEED_KTS} kts: altitude tracking error for horizons ≤ 8 s (cf. Figs. 5-1, 5-2)")
    ax[0, 0].legend(fontsize=8, ncol=3)
    ax[0, 0].grid(alpha=0.3)
    a = ax[1, 0]
    for comp, lab in (("n_m", "max |x (north) err|"), ("e_m", "max |y (east) err|"), ("h_m", "max |z (alt) err|")):
        a.plot(horizons, [r["summary"]["tracking_error_max_abs"][comp] for r in res], "o-", label=lab)
    bad = [h for h, r in zip(horizons, res) if not r["ok"]]
    for h in bad:
        a.axvspan(h - 0.5, h + 0.5, color="red", alpha=0.15)
    a.set_xlabel("prediction horizon (s)  — red: run did not reach the goal")
    a.set_ylabel("max |error| (m)")
    a.set_yscale("log")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    name = common.save(fig, out_dir / "horizon.png")
    md += [f"Section {k} ({sec['direction']}, starting {sec['start'][0]:.0f} m N, {sec['start'][1]:.0f} m E of the "
           f"summit; steepest terrain FPA {max(abs(f) for f in sec['fpa_deg']):.0f}°), first {length:.0f} m at "
           f"{SPEED_KTS} kts, hard constraints, 5 Laguerre.  Verdict: 'unstable' = did not reach the goal, "
           "'marginal' = reached it with a max altitude error above 3 m, 'good' otherwise.", "",
           common.md_table(["horizon", "thesis", "ours", "outcome", "max |n err| m", "max |e err| m", "max |h err| m",
                            "max |h err| after 10 s m", "mean |AGL err| m", "MPC update ms"], rows), "",
           "The largest altitude error of every run is the entry transient (level trim released onto the "
           "section's steep first slope); 'after 10 s' excludes that initialisation, as the thesis does when it "
           "discusses its errors.", "",
           f"![horizon]({name})", "",
           "Why they may differ: our vehicle parameters are noe's (the thesis gives none), our slopes come from "
           "DTED0 at its real post spacing (gentler than the thesis' 1 km-cell map), and our cost penalises the "
           "deviation from trim rather than the absolute control — so the horizon at which the loop stops "
           "coping need not be the thesis' 3–4 s; the trend (too short a look-ahead fails, longer ones level "
           "off) is what is compared.", ""]
    path.write_text("\n".join(md) + "\n")
    return path
