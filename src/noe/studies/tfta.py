"""TF/TA ratio τ = 1, 10, 100 (thesis §5.2.2, Tables 5-1 and 5-2).

Weights of Table 5-1: Q_X = Q_Y = 1, Q_Z = τ, Q_Ψ = 10, all R = 0.1
(the table's values; its text says Q_Ψ = 10τ, the table does not).  Flown
on section 2 of ``noe.studies.sections`` at 10 kts with hard constraints.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from noe.studies import common
from noe.studies.sweep import run_sweep

TITLE = "TF/TA ratio (thesis §5.2.2, Table 5-2)"
RATIOS = (1, 10, 100)
THESIS = {  # Table 5-2: mean |error| (x, y, z in m; Ψ in rad)
    1: (0.0391, 0.1031, 0.7104, 0.1358),
    10: (0.0790, 0.1494, 0.1611, 0.1558),
    100: (0.0857, 0.1644, 0.1584, 0.1962),
}
SPEED_KTS = 10
SECTION = 2


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    from noe.studies.sections import scan_sections, section_terrain_spec

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "tfta.md"
    md = [f"## {TITLE}", ""]
    sec = scan_sections(quick)[SECTION]
    start, goal = sec["start"], sec["goal"]
    if quick:
        goal = (start[0] + np.sign(goal[0] - start[0]) * 150.0, start[1])
    jobs = [{"key": f"tfta{t}" + ("" if form == "deviation" else "_abs"), "terrain": section_terrain_spec(sec),
             "start": list(start), "goal": list(goal), "speed_mps": SPEED_KTS * common.KTS,
             "mpc": {"q_weights": [1.0, 1.0, float(t), 10.0], "r_weights": [0.1, 0.1, 0.1, 0.1], "cost_form": form}}
            for form in ("deviation", "absolute") for t in RATIOS]
    res_all = run_sweep(jobs, common.fly, common.cache_dir(out_dir, "tfta", quick), workers, label="tfta")
    res, res_abs = res_all[: len(RATIOS)], res_all[len(RATIOS):]
    rows, csv_rows = [], []
    for t, r in zip(RATIOS, res):
        m = r["summary"]["tracking_error_mean_abs"]
        ours = (m["n_m"], m["e_m"], m["h_m"], m["psi_rad"])
        mx = r["summary"]["tracking_error_max_abs"]["h_m"]
        csv_rows.append([t, r["status"], *ours, mx, *THESIS[t]])
        for i, lab in enumerate(("x (north) m", "y (east) m", "z (altitude) m", "Ψ rad")):
            rows.append([f"τ = {t}", lab, THESIS[t][i], ours[i]])
        rows.append([f"τ = {t}", "max |z| m", "≈2 (τ=1), ≈1 (τ=10, 100)" if t else "", mx])
        rows.append([f"τ = {t}", "outcome", "flown", r["status"]])
    abs_rows = []
    for t, r in zip(RATIOS, res_abs):
        m = r["summary"]["tracking_error_mean_abs"]
        abs_rows.append([f"τ = {t}", THESIS[t][2], m["h_m"], r["summary"]["tracking_error_max_abs"]["h_m"],
                         r["summary"]["agl_error_mean_abs_m"], r["status"]])
    common.write_csv(out_dir / "tfta.csv", ["tfta", "status", "mean_abs_err_n_m", "mean_abs_err_e_m",
                     "mean_abs_err_h_m", "mean_abs_err_psi_rad", "max_abs_err_h_m", "thesis_n", "thesis_e", "thesis_h",
                     "thesis_psi"], csv_rows)
    fig, ax = common.figure(9, 6, nrows=4, ncols=1, sharex=True)
    for t, r in zip(RATIOS, res):
        s = r["series"]
        dist = np.abs(np.asarray(s["n"]) - start[0])
        for i, key in enumerate(("err_n", "err_e", "err_h", "err_psi")):
            ax[i, 0].plot(dist, s[key], label=f"TF/TA = {t}")
    for i, lab in enumerate(("x err (m)", "y err (m)", "z err (m)", "Ψ err (rad)")):
        ax[i, 0].set_ylabel(lab)
        ax[i, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8, ncol=3)
    ax[0, 0].set_title(f"Tracking errors on section {SECTION} at {SPEED_KTS} kts (cf. Fig. 5-4)")
    ax[-1, 0].set_xlabel("distance along the section (m)")
    name = common.save(fig, out_dir / "tfta.png")
    z = {t: r["summary"]["tracking_error_mean_abs"]["h_m"] for t, r in zip(RATIOS, res)}
    trend = ("τ = 1 is clearly worst in z, as in the thesis" if z[1] > 1.5 * max(z[10], z[100])
             else "the τ = 1 penalty in z is smaller than the thesis' (see below)")
    md += [f"Section {SECTION} ({abs(goal[0] - start[0]):.0f} m), {SPEED_KTS} kts, hard constraints, 5 Laguerre; "
           "Q = (1, 1, τ, 10), R = 0.1 on every control (Table 5-1).  Mean |error| (thesis Table 5-2 beside ours):", "",
           common.md_table(["ratio", "error", "thesis", "ours"], rows, fmt="{:.4g}"), "",
           f"![tfta]({name})", "",
           "The same three flights with the thesis' absolute control cost uᵀRu (eq. 97, `cost_form = absolute`), "
           "which pulls the thrust below its hover value and so trades a standing altitude error against the "
           "control penalty:", "",
           common.md_table(["ratio", "thesis mean |z| m", "ours (absolute form) mean |z| m", "max |z| m",
                            "mean |AGL err| m", "outcome"], abs_rows, fmt="{:.4g}"), "",
           "With the thesis' absolute control cost our mean altitude errors come to the thesis' order of "
           "magnitude: most of the thesis' z error is the standing offset that cost form produces (the thrust "
           "penalty pulls T_MR below hover; a larger τ shrinks the offset), not a tracking transient.", "",
           f"Result: {trend} (ours: mean |z error| {z[1]:.3g} / {z[10]:.3g} / {z[100]:.3g} m for τ = 1 / 10 / 100).  "
           "Absolute numbers differ because the terrain differs (DTED0 at its real 926 × 643 m post spacing, "
           "smoother than the thesis' map), our vehicle parameters and trim-deviation control cost are noe's, "
           "and our x/y errors are measured against a reference redrawn from the vehicle's own position, so the "
           "along-track error stays near zero by construction.", ""]
    path.write_text("\n".join(md) + "\n")
    return path
