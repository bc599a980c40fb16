"""The figures of ``noe.bench.run`` as text (``report``) and as the README's markdown tables (``markdown``)."""

from __future__ import annotations

from noe.bench.sensing import sensing_lines, sensing_markdown
from noe.control.mpc import PROFILE_STAGES
from noe.studies.common import md_table
from noe.text import plural


def _st(st: dict, width: int = 10) -> str:
    return "".join(f"{v:{width}.3f}" if v is not None else f"{'-':>{width}s}" for v in
                   (st.get("median"), st.get("p95"), st.get("max")))


def report(fig: dict) -> str:
    """The figures as plain text tables."""
    la = fig["load_average_1min"]
    lines = [f"noe bench — {fig['scenario']}", f"machine: {fig['machine']}; load average {la['before']} → {la['after']}"
             + (" (quick smoke run: too few samples to quote)" if fig["quick"] else ""),
             "", f"{'per MPC update (ms)':44s}{'median':>10s}{'p95':>10s}{'max':>10s}"
                 f"{'thesis':>10s}{'thesis/ours':>13s}"]
    for label, key, thesis, ratio in (
        ("basis-function MPC iteration", "basis_mpc_iteration_ms", fig["thesis_basis_mpc_ms"], "basis_iteration"),
        ("basis-function MPC QP", "basis_mpc_qp_ms", fig["thesis_basis_mpc_ms"], "basis_qp"),
        (f"standard MPC iteration ({fig['standard_mpc_form']})", "standard_mpc_iteration_ms",
         fig["thesis_standard_mpc_ms"], "standard_iteration"),
        ("standard MPC QP", "standard_mpc_qp_ms", fig["thesis_standard_mpc_ms"], "standard_qp"),
        ("standard MPC iteration (condensed/daqp)", "standard_mpc_condensed_iteration_ms",
         fig["thesis_standard_mpc_ms"], "standard_condensed_iteration"),
        ("standard MPC QP (condensed/daqp)", "standard_mpc_condensed_qp_ms", fig["thesis_standard_mpc_ms"],
         "standard_condensed_qp"),
    ):
        r = fig["thesis_over_ours"][ratio]
        lines.append(f"{label:44s}{_st(fig[key])}{thesis:10.1f}{(f'{r:.0f}x' if r else '-'):>13s}")
    lines += ["", f"closed loop, basis-function MPC: {fig['sim_realtime_factor']:.0f}x real time; "
                  f"standard MPC: {fig['sim_realtime_factor_standard']:.1f}x", "",
              "profile of one update, median ms per stage:",
              f"{'flight':34s}" + "".join(f"{s:>12s}" for s in PROFILE_STAGES) + f"{'total':>10s}"]
    for label, f in fig["flights"].items():
        lines.append(f"{label:34s}" + "".join(f"{f['profile_ms'][s]['median'] or 0:12.3f}" for s in PROFILE_STAGES)
                     + f"{f['iteration_ms']['median'] or 0:10.3f}   {plural(f['updates'], 'update')}, "
                     f"{f['sim_time_s']:.1f} s, {f['status']}")
    c = fig["compiled_over_reference_prediction"]
    lines.append(f"compiled / reference prediction: {c['basis']:.0f}x faster (basis), {c['standard']:.0f}x (standard)")
    for form, rows in fig["solvers"].items():
        lines += ["", f"QP solvers on the recorded {form}-form QPs (warm-started sequence), ms:",
                  f"{'solver':14s}{'median':>10s}{'p95':>10s}{'max':>10s}{'solved':>10s}{'iters':>8s}"]
        for row in rows:
            if "error" in row:
                lines.append(f"{row['solver']:14s}  not run: {row['error']}")
            else:
                lines.append(f"{row['solver']:14s}{_st(row['qp_ms'])}{row['optimal']:>5d}/{row['solved']:<4d}"
                             f"{row['iterations']['median'] or 0:8.0f}")
    if fig.get("world"):
        lines += ["", *world_lines(fig["world"])]
    if fig.get("sensing"):
        lines += ["", *sensing_lines(fig["sensing"])]
    lines += ["", "peers (nonlinear MPC, same helicopter, cost, horizon, constraints):"]
    if not fig["peers"]:
        lines.append("  not run (--no-peers)")
    for name, p in fig["peers"].items():
        if "error" in p:
            lines.append(f"  {name}: not run — {p['error']}")
        else:
            r = p.get("peer_over_ours_iteration")
            lines.append(f"  {name}: iteration {_st(p['iteration_ms'])} ms (median, p95, max); mean |AGL error| "
                         f"{p['agl_error_mean_abs_m']:.4f} m over {plural(p['updates'], 'update')} ({p['status']})"
                         + (f"; ours is {r:.0f}x faster" if r else ""))
    ours = next((p for p in fig["peers"].values() if "ours_agl_error_mean_abs_m" in p), None)
    if ours:
        lines.append(f"  ours (basis-function MPC) over the same flight: "
                     f"iteration {_st(ours['ours_iteration_ms'])} ms; "
                     f"mean |AGL error| {ours['ours_agl_error_mean_abs_m']:.4f} m")
    return "\n".join(lines)


def _verdict(factor: float, target: float, times: str = "x") -> str:
    return "met" if factor >= target else f"not met, {target / factor:.1f}{times} short"


def world_lines(w: dict) -> list[str]:
    """The cost of the world (``noe.bench.world``) as text lines."""
    calm, world = w["flights"]["calm"], w["flights"][w["preset"]]
    out = [f"the cost of the world ({w['preset']}, mean wind {w['mean_wind_mps']:g} m/s, seed {w['seed']}), ms per "
           f"control step of {w['control_period_s'] * 1e3:g} ms along the calm flight's {plural(w['steps'], 'step')}:",
           f"{'':34s}{'median':>10s}{'p95':>10s}{'max':>10s}{'/ model':>10s}",
           f"{'model plant (HelicopterPlant)':34s}{_st(w['model_plant_ms'])}{'1':>10s}",
           f"{'truth plant (' + w['preset'] + ')':34s}{_st(w['truth_plant_ms'])}"
           f"{w['truth_over_model_plant']:9.1f}x",
           f"{'navigation (sensors + ESKF)':34s}{_st(w['navigation_ms'])}{w['navigation_over_model_plant']:9.0f}x",
           *([f"navigation's alignment before the flight (once): {w['navigation_align_ms']:.0f} ms"]
             if "navigation_align_ms" in w else []),
           f"closed loop, {w['seconds']:g} s of the flight: calm {calm['wall_ms_per_step']:.3f} ms per step, "
           f"{w['preset']} {world['wall_ms_per_step']:.3f} ms ({calm['status']}, {world['status']})",
           f"closed loop real time: calm {w['realtime_factor_calm']:.1f}x; {w['preset']} "
           f"{w['realtime_factor_world']:.1f}x — target >= {w['realtime_target']:g}x: "
           + _verdict(w["realtime_factor_world"], w["realtime_target"])]
    return out


def _ms(v) -> str:
    return "–" if v is None else (f"{v:.3f}" if v < 10 else f"{v:.1f}")


def markdown(fig: dict) -> str:
    """The README's Performance tables (``noe bench --markdown``); cells escaped by ``md_table``."""
    la = fig["load_average_1min"]
    load = " → ".join("?" if v is None else f"{v:.1f}" for v in (la["before"], la["after"]))
    rows = []
    for label, key, thesis, ratio in (
        ("basis-function MPC (5 Laguerre), whole iteration", "basis_mpc_iteration_ms", fig["thesis_basis_mpc_ms"],
         "basis_iteration"),
        ("basis-function MPC, QP only", "basis_mpc_qp_ms", fig["thesis_basis_mpc_ms"], "basis_qp"),
        (f"standard MPC (804 variables, {fig['standard_mpc_form']}), whole iteration", "standard_mpc_iteration_ms",
         fig["thesis_standard_mpc_ms"], "standard_iteration"),
        ("standard MPC, QP only", "standard_mpc_qp_ms", fig["thesis_standard_mpc_ms"], "standard_qp"),
        ("standard MPC (condensed/daqp), whole iteration", "standard_mpc_condensed_iteration_ms",
         fig["thesis_standard_mpc_ms"], "standard_condensed_iteration"),
        ("standard MPC (condensed/daqp), QP only", "standard_mpc_condensed_qp_ms", fig["thesis_standard_mpc_ms"],
         "standard_condensed_qp"),
    ):
        st, r = fig[key], fig["thesis_over_ours"][ratio]
        rows.append([label, _ms(st["median"]), _ms(st["p95"]), _ms(st["max"]), f"{thesis:.1f}",
                     f"{r:.0f}×" if r else "–"])
    out = [f"Measured by `noe bench` on {fig['machine']} (load average {load}; "
           "the machine was shared, so medians matter more than maxima).", "",
           md_table(["per MPC update", "median ms", "p95 ms", "max ms", "thesis ms", "thesis / ours"], rows,
                    align="lrrrrr")]
    ratio = fig.get("basis_over_open_loop_iteration")
    if ratio:
        out += ["", f"Basis-function MPC in noe's form (inner loop `{fig['basis_mpc_form']}`, disturbance estimate) "
                    "against the thesis' form (open-loop, basis as sampled, no estimate) on the same flight, this run: "
                    f"{fig['basis_mpc_iteration_ms']['median']:.3g} vs "
                    f"{fig['basis_open_loop_iteration_ms']['median']:.3g} ms per update median "
                    f"(**{ratio:.2f}×**)."]
    out += ["", f"Closed loop with the basis-function MPC: **{fig['sim_realtime_factor']:.0f}× real time** "
                f"(standard MPC: {fig['sim_realtime_factor_standard']:.1f}×).", "",
            "Profile of one update (median ms per stage):", ""]
    rows = [[label, *[_ms(f["profile_ms"][s]["median"]) for s in PROFILE_STAGES], _ms(f["iteration_ms"]["median"]),
             str(f["updates"]), f"{f['status']} at {f['sim_time_s']:.1f} s"] for label, f in fig["flights"].items()]
    out.append(md_table(["flight (form/solver/prediction)", *PROFILE_STAGES, "iteration", "updates", "flight ended"],
                        rows, align="l" + "r" * (len(PROFILE_STAGES) + 2) + "l"))
    for form, solver_rows in fig["solvers"].items():
        rows = []
        for r in solver_rows:
            if "error" in r:
                rows.append([r["solver"], "not run", "", "", r["error"][:60]])
            else:
                rows.append([r["solver"], _ms(r["qp_ms"]["median"]), _ms(r["qp_ms"]["p95"]), _ms(r["qp_ms"]["max"]),
                             f"{r['optimal']} / {r['solved']}"])
        out += ["", f"QP solvers on the recorded {form}-form QPs of the flight (warm-started sequence):", "",
                md_table(["solver", "median ms", "p95 ms", "max ms", "optimal / solved"], rows, align="lrrrr")]
    w = fig.get("world")
    if w:
        def cells(key):
            return [_ms(w[key][k]) for k in ("median", "p95", "max")]

        rows = [["model plant (`HelicopterPlant`)", *cells("model_plant_ms"), "1"],
                [f"truth plant (`{w['preset']}`: atmosphere, drawn vehicle, actuators)", *cells("truth_plant_ms"),
                 f"{w['truth_over_model_plant']:.1f}×"],
                ["navigation (sensors + error-state KF)", *cells("navigation_ms"),
                 f"{w['navigation_over_model_plant']:.0f}×"]]
        out += ["", f"The cost of the world (`{w['preset']}`, mean wind {w['mean_wind_mps']:g} m/s, seed {w['seed']}) "
                    f"per control step of {w['control_period_s'] * 1e3:g} ms, along the calm flight's "
                    f"{plural(w['steps'], 'step')}:", "",
                md_table(["per control step", "median ms", "p95 ms", "max ms", "/ model plant"], rows, align="lrrrr"),
                *(["", f"The navigation's alignment before the flight (once per flight, inside its wall time): "
                       f"{w['navigation_align_ms']:.0f} ms."] if "navigation_align_ms" in w else []),
                "", f"Closed loop over {w['seconds']:g} s of the flight: calm **{w['realtime_factor_calm']:.1f}×** "
                    f"real time, `{w['preset']}` **{w['realtime_factor_world']:.1f}×** (target ≥ "
                    f"{w['realtime_target']:g}×: {_verdict(w['realtime_factor_world'], w['realtime_target'], '×')})."]
    if fig.get("sensing"):
        out += ["", *sensing_markdown(fig["sensing"])]
    rows = []
    ours = next((p for p in fig["peers"].values() if "ours_agl_error_mean_abs_m" in p), None)
    if ours:
        st = ours["ours_iteration_ms"]
        rows.append(["noe basis-function MPC (same flight)", _ms(st["median"]), _ms(st["p95"]), _ms(st["max"]),
                     f"{ours['ours_agl_error_mean_abs_m']:.4f}", "1"])
    for name, p in fig["peers"].items():
        if "error" in p:
            rows.append([name, "not run", "", "", "", p["error"][:80]])
        else:
            r = p.get("peer_over_ours_iteration")
            rows.append([name, _ms(p["iteration_ms"]["median"]), _ms(p["iteration_ms"]["p95"]),
                         _ms(p["iteration_ms"]["max"]), f"{p['agl_error_mean_abs_m']:.4f}", f"{r:.0f}×" if r else "–"])
    out += ["", "Peers (nonlinear MPC of the same helicopter, cost, horizon and constraints):", "",
            md_table(["peer", "median ms", "p95 ms", "max ms", "mean abs AGL error m", "peer / ours"], rows,
                     align="lrrrrr")]
    return "\n".join(out)
