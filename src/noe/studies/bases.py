"""Basis-function comparison (thesis §4.1.2, §4.3.2.3, Figs. 4-1, 4-10..4-17, Table 4-2).

1. One unconstrained iteration, cost simplified to altitude tracking with a
   commanded step (Q = (0, 0, 10, 0), R as default): the optimal cost for
   1–50 members of every family against the standard-MPC optimum (the
   identity basis).  Because the prediction is linear in the control
   perturbation, one response of the identity basis (S = Θ) serves every
   basis: S_Φ = Θ · blockdiag(Φ, Φ, Φ, Φ).  A count at which
   ``basis_matrix`` finds the family rank-deficient is recorded, not hidden.
2. Optimizer (QP) time per update vs the number of members (constrained QP,
   as flown).
3. The single-iteration altitude trajectories (Fig. 4-13).
4. 15 s of MPC with constant X, Y, Ψ references and the altitude step, from
   hover (Fig. 4-14).
5. Mt. Adams: the three candidates and standard MPC along the first part of
   the ``mt_adams`` scenario route (Figs. 4-15..4-17, Table 4-2).
6. LQR tracking (§4.1.2, Fig. 4-1) on the same profile.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from noe.studies import common
from noe.studies.sweep import run_sweep

TITLE = "Basis functions: cost, run time and tracking vs standard MPC (thesis §4.1.2, §4.3.2.3)"
FAMILIES = ("box", "overlap-box", "tent", "chebyshev", "legendre", "laguerre-poly", "laguerre")
CANDIDATES = (("box", 10), ("tent", 10), ("laguerre", 5))
STEP_M = 5.0
SPEED_KTS = 10
ADAMS_START = (46.1934, -121.4974)  # the mt_adams scenario's start and goal
ADAMS_GOAL = (46.1610, -121.4974)
THESIS_T42 = {  # Table 4-2: (min, max, mean |.|) per axis, then mean optimizer time (s)
    "standard": {"x": (-0.2892, 2.1005, 0.0420), "y": (-0.2471, 2.4047, 0.0778), "z": (-0.3426, 0.6331, 0.0817),
                 "t": 3.438},
    "laguerre": {"x": (-0.4758, 2.1298, 0.0848), "y": (-0.5061, 2.4201, 0.1354), "z": (-0.7841, 1.2244, 0.2481),
                 "t": 0.0812},
}


def single_iteration_setup(cfg=None):
    """Trimmed 10 kts level flight over flat ground, reference = the straight line with a STEP_M m altitude step."""
    from noe.control import MPCConfig
    from noe.guidance import StraightLineReference
    from noe.guidance.reference import ReferenceHorizon
    from noe.terrain import Flat
    from noe.vehicle import HelicopterParams, State, trim_forward

    params = HelicopterParams()
    cfg = cfg or MPCConfig(q_weights=(0.0, 0.0, 10.0, 0.0), **common.THESIS_FORM)
    terrain = Flat(0.0, bounds=(-2e4, 2e4, -2e4, 2e4))
    x, u = trim_forward(SPEED_KTS * common.KTS, 0.0, params)
    x = np.array(x)
    x[State.D] = -6.0
    line = StraightLineReference(terrain, (1e4, 0.0), SPEED_KTS * common.KTS, 6.0)
    r = line.sample((0.0, 0.0), cfg.n_steps, cfg.dt)
    ref = ReferenceHorizon(n=r.n, e=r.e, h=r.h + STEP_M, psi=r.psi, terrain=r.terrain)
    return params, cfg, terrain, x, np.asarray(u), ref


def single_iteration_costs(counts, families=FAMILIES):
    """{family: [J*(n) or NaN]}, J* of the standard MPC, the rank failures and the trajectories.

    One unconstrained iteration: min_α ‖√Q(e₀ + S_Φ α)‖² + ‖√R (δu₀ + G_Φ α)‖².
    """
    from noe.control import BasisSpec, basis_matrix
    from noe.control.prediction import predict
    from noe.errors import ConfigError
    from noe.guidance.reference import Output

    params, cfg, terrain, x, u, ref = single_iteration_setup()
    N = cfg.n_steps
    G_id = np.zeros((N, 4, 4 * N))
    for c in range(4):
        G_id[:, c, c * N:(c + 1) * N] = np.eye(N)
    U0 = np.tile(u, (N, 1))
    pred = predict(x, U0, G_id, cfg.dt, params)
    Theta = pred.S.reshape(N * 4, 4 * N)
    e0 = (pred.Y0 - ref.outputs()[1:]).ravel()
    sq = np.tile(np.sqrt(cfg.q_weights), N)
    sr = np.tile(np.sqrt(cfg.r_weights), N)

    def solve(phi):
        nb = phi.shape[1]
        Gm = np.kron(np.eye(4), phi)  # channel-major identity columns → basis columns
        S = Theta @ Gm
        Gu = G_id.reshape(N * 4, 4 * N) @ Gm
        A = np.vstack([sq[:, None] * S, sr[:, None] * Gu])
        b = -np.concatenate([sq * e0, np.zeros(N * 4)])
        AtA = A.T @ A
        if np.linalg.cond(AtA) < 1e10:
            alpha = np.linalg.solve(AtA, A.T @ b)
        else:  # ill-conditioned polynomial bases: the minimum-norm least-squares answer
            alpha = np.linalg.lstsq(A, b, rcond=None)[0]
        J = float(np.sum((A @ alpha - b) ** 2))
        h = pred.Y0[:, Output.H] + (S @ alpha).reshape(N, 4)[:, Output.H]
        return J, h, nb

    J_std, h_std, _ = solve(np.eye(N))
    costs, rank_limit, traj = {}, {}, {"standard": h_std}
    for fam in families:
        costs[fam] = []
        for n in counts:
            try:
                phi = basis_matrix(BasisSpec(fam, n), N, cfg.dt)
            except ConfigError:
                costs[fam].append(math.nan)
                rank_limit.setdefault(fam, n)
                continue
            J, h, _ = solve(phi)
            costs[fam].append(J)
            if (fam, n) in (("box", 10), ("tent", 10), ("laguerre", 5), ("laguerre-poly", 5)):
                traj[f"{fam}:{n}"] = h
    t = np.arange(1, N + 1) * cfg.dt
    return dict(costs=costs, J_std=J_std, rank_limit=rank_limit, traj=traj, t=t, ref_h=ref.h[1:])


def qp_times(counts, families=("box", "tent", "laguerre"), repeats=3):
    """Median QP time (ms) of one constrained update for each family and count, and the standard MPC's."""
    from dataclasses import replace

    from noe.control import BasisMPC, BasisSpec, StandardMPC

    params, cfg, terrain, x, u, ref = single_iteration_setup()
    cfg = replace(cfg, q_weights=(1.0, 1.0, 10.0, 10.0))

    from noe.errors import ConfigError

    def timed(make):
        try:
            make()
        except ConfigError:  # rank-deficient at this count: listed in the cost table
            return math.nan
        ts = []
        for _ in range(repeats):
            mpc = make()
            _, info = mpc.step(x, ref)
            ts.append(info.qp_time_s * 1e3)
        return float(np.median(ts))

    out = {fam: [timed(lambda fam=fam, n=n: BasisMPC(params, terrain, u, replace(cfg, basis=BasisSpec(fam, n))))
                 for n in counts] for fam in families}
    out["standard"] = timed(lambda: StandardMPC(params, terrain, u, cfg))
    return out


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    md = [f"## {TITLE}", ""]
    md += _cost_part(out_dir, quick)
    md += _step_part(out_dir, workers, quick)
    md += _adams_part(out_dir, workers, quick)
    path = out_dir / "bases.md"
    path.write_text("\n".join(md) + "\n")
    return path


def _cost_part(out_dir, quick) -> list[str]:
    counts = list(range(1, 7)) if quick else list(range(1, 51))
    r = single_iteration_costs(counts)
    J_std = r["J_std"]
    common.write_csv(out_dir / "cost_vs_bases.csv", ["n_basis", *FAMILIES, "standard"],
                     [[n, *[r["costs"][f][i] for f in FAMILIES], J_std] for i, n in enumerate(counts)])
    fig, ax = common.figure(10, 4.5, nrows=1, ncols=2)
    styles = {"box": "o-", "overlap-box": "x--", "tent": "s-", "chebyshev": "^-", "legendre": "v--",
              "laguerre-poly": "d:", "laguerre": "*-"}
    for f in FAMILIES:
        for a in ax[0]:
            a.plot(counts, r["costs"][f], styles[f], ms=4, mfc="none", label=f)
    for a, (lo, hi) in zip(ax[0], ((1, counts[-1]), (5, min(15, counts[-1])))):
        a.axhline(J_std, color="k", ls="--", label="standard MPC")
        a.set_xlim(lo, hi)
        a.set_xlabel("members per control channel")
        a.set_yscale("log")
        a.grid(alpha=0.3, which="both")
    ax[0, 0].set_ylabel("optimal cost J* (one unconstrained iteration)")
    ax[0, 0].set_title("Fig. 4-10: J* vs number of bases")
    ax[0, 1].set_title("Fig. 4-11: close-up 5–15")
    ax[0, 0].legend(fontsize=7)
    name = common.save(fig, out_dir / "cost_vs_bases.png")

    fig, ax = common.figure(8, 4)
    a = ax[0, 0]
    a.plot(r["t"], r["ref_h"], "k:", label="reference (step)")
    for k, h in r["traj"].items():
        a.plot(r["t"], h, "--" if k != "standard" else "-", label=k)
    a.set_xlabel("horizon time (s)")
    a.set_ylabel("predicted altitude (m)")
    a.set_title("Fig. 4-13: single-iteration trajectories")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    name13 = common.save(fig, out_dir / "single_iteration.png")

    times_counts = [1, 5] if quick else [1, 2, 3, 5, 7, 10, 15, 20, 30, 40, 50]
    qt = qp_times(times_counts, repeats=1 if quick else 3)
    common.write_csv(out_dir / "qp_time_vs_bases.csv", ["n_basis", "box_ms", "tent_ms", "laguerre_ms", "standard_ms"],
                     [[n, qt["box"][i], qt["tent"][i], qt["laguerre"][i], qt["standard"]]
                      for i, n in enumerate(times_counts)])
    fig, ax = common.figure(7, 4)
    a = ax[0, 0]
    for f in ("box", "tent", "laguerre"):
        a.plot(times_counts, qt[f], "o-", label=f)
    a.axhline(qt["standard"], color="k", ls="--", label=f"standard MPC ({qt['standard']:.0f} ms)")
    a.set_yscale("log")
    a.set_xlabel("members per control channel")
    a.set_ylabel("QP time per update (ms)")
    a.set_title("Fig. 4-12: optimizer time vs number of bases (DAQP)")
    a.legend(fontsize=8)
    a.grid(alpha=0.3, which="both")
    name12 = common.save(fig, out_dir / "qp_time_vs_bases.png")

    rows = []
    for f in FAMILIES:
        c = np.asarray(r["costs"][f])
        at = {n: c[counts.index(n)] / J_std for n in (5, 10) if n in counts}  # NaN where rank-deficient
        rows.append([f, at.get(5, math.nan), at.get(10, math.nan), float(np.nanmin(c)) / J_std,
                     r["rank_limit"].get(f, f"> {counts[-1]}")])
    return [
        "### Optimal cost vs number of bases (Figs. 4-10, 4-11)", "",
        f"One unconstrained iteration from trimmed {SPEED_KTS} kts flight, {STEP_M:.0f} m altitude step, "
        "Q = (0, 0, 10, 0), R = (0.1, 0.01, 0.01, 0.1).  J*/J*_standard (1 = the standard-MPC optimum):", "",
        common.md_table(["family", "5 members", "10 members", f"best of 1–{counts[-1]}",
                         "first rank-deficient count"], rows, fmt="{:.4g}"), "",
        f"![cost vs bases]({name})", "",
        "Thesis: the repeating families (box, tent, overlapping box) approach the standard optimum as the count "
        "grows; the polynomials approach a higher limit, faster at first.  Ours: the repeating families "
        "approach it (they reach it exactly at N_P = 201 — tests/control/test_standard_mpc.py).  Two pairs of "
        "curves coincide, and must: overlapping boxes span the same space as boxes (each is the sum of two), "
        "and Chebyshev, Legendre and the sampled Laguerre polynomials all span the polynomials of degree < n "
        "over the horizon, so one unconstrained optimum serves all three (the families differ only in "
        "conditioning).  Unlike the thesis, our polynomial optimum does not stall above the standard one; the "
        "thesis' polynomial limit was probably numerical (SQOPT on ill-conditioned columns), not a property of "
        "the span.  Where a "
        "polynomial family's numerical rank runs out (`basis_matrix` refuses rank-deficient Φ) the count is "
        "listed instead of being silently used.  The sampled Laguerre polynomials of the thesis grow like tⁿ over "
        "10 s, so their columns become numerically dependent early; Wang's discrete Laguerre functions "
        "(noe's default) stay well conditioned longer but, with pole 0.97 over 201 steps, also lose rank in "
        "the twenties (see the table): their decay a^k confines them to the first ~100 steps.", "",
        "### Optimizer time vs number of bases (Fig. 4-12)", "",
        f"![qp time]({name12})", "",
        f"QP time of one constrained update (DAQP, median of {1 if quick else 3}); standard MPC (804 variables): "
        f"{qt['standard']:.1f} ms; 5 Laguerre: {qt['laguerre'][times_counts.index(5)]:.2f} ms.  Thesis "
        "(SQOPT/Matlab on a Pentium 4): 3.438 s and 0.0812 s.  The ratio, not the absolute time, is what carries "
        "over between machines and solvers.", "",
        "### Single-iteration trajectories (Fig. 4-13)", "", f"![single iteration]({name13})", "",
    ]


def _step_part(out_dir, workers, quick) -> list[str]:
    dur = 4.0 if quick else 15.0
    jobs = [{"key": f"step_{f}{n}", "terrain": {"kind": "flat"}, "start": [0.0, 0.0], "goal": [1000.0, 0.0],
             "speed_mps": 5.0, "mpc": {"basis": [f, n]}, "time_limit_s": dur,
             "reference": {"kind": "hold", "dh_m": STEP_M, "psi_deg": 0.0}} for f, n in CANDIDATES]
    res = run_sweep(jobs, common.fly, common.cache_dir(out_dir, "bases-step", quick), workers, label="step")
    fig, ax = common.figure(8, 4)
    a = ax[0, 0]
    rows = []
    for (f, n), r in zip(CANDIDATES, res):
        s = r["series"]
        h0 = s["h"][0]
        a.plot(s["t"], np.asarray(s["h"]) - h0, label=f"{n} {f}")
        err = np.abs(np.asarray(s["h"]) - h0 - STEP_M)
        late = np.asarray(s["t"]) >= dur - 5.0
        rows.append([f"{n} {f}", float(np.max(np.asarray(s["h"]) - h0) - STEP_M), float(np.mean(err[late]))])
    a.axhline(STEP_M, color="k", ls=":", label="reference")
    a.set_xlabel("time (s)")
    a.set_ylabel("altitude change (m)")
    a.set_title(f"Fig. 4-14: {STEP_M:.0f} m altitude step, constant X, Y, Ψ, from hover")
    a.legend(fontsize=8)
    a.grid(alpha=0.3)
    name = common.save(fig, out_dir / "step_response.png")
    common.write_csv(out_dir / "step_response.csv", ["basis", "overshoot_m", "mean_abs_err_last5s_m"], rows)
    return ["### Step in altitude, repeated MPC (Fig. 4-14)", "", f"![step]({name})", "",
            common.md_table(["basis", "overshoot m", "mean |error| over the last 5 s m"], rows), "",
            "Thesis: tents and boxes converge with larger transients, Laguerre with smaller transients but a "
            "slightly higher error; compare the shapes above (our Laguerre are Wang's functions, not the "
            "thesis' polynomials).", ""]


def _adams_route(quick):
    frame = common.adams_frame()
    n0, e0 = (float(v) for v in frame.to_local(*ADAMS_START))
    n1, e1 = (float(v) for v in frame.to_local(*ADAMS_GOAL))
    length = 30.0 if quick else 1000.0
    L = math.hypot(n1 - n0, e1 - e0)
    goal = (n0 + (n1 - n0) * length / L, e0 + (e1 - e0) * length / L)
    terrain = {"kind": "adams", "n": [min(n0, goal[0]) - 800.0, max(n0, goal[0]) + 800.0],
               "e": [e0 - 600.0, e0 + 600.0]}
    return (n0, e0), goal, terrain


def _adams_part(out_dir, workers, quick) -> list[str]:
    start, goal, terrain = _adams_route(quick)
    base = {"terrain": terrain, "start": list(start), "goal": list(goal), "speed_mps": SPEED_KTS * common.KTS}
    jobs = [{**base, "key": f"adams_{f}{n}", "mpc": {"basis": [f, n]}} for f, n in CANDIDATES]
    jobs.append({**base, "key": "adams_standard", "controller": "standard"})
    jobs.append({**base, "key": "adams_lqr", "controller": "lqr"})
    res = run_sweep(jobs, common.fly, common.cache_dir(out_dir, "bases-adams", quick), workers, label="mt adams")
    by = {j["key"]: r for j, r in zip(jobs, res)}
    labels = [f"{n} {f}" for f, n in CANDIDATES] + ["standard MPC", "LQR (nonlinear plant)"]
    fig, ax = common.figure(9, 7, nrows=4, ncols=1, sharex=True)
    for lab, j in zip(labels, jobs):
        r = by[j["key"]]
        s = r["series"]
        d = np.abs(np.asarray(s["n"]) - start[0])
        if j["key"] == "adams_standard":
            ax[0, 0].plot(d, s["terrain"], "k-", lw=0.8, label="terrain")
        ax[0, 0].plot(d, s["h"], label=lab)
        for i, key in enumerate(("err_e", "err_h")):
            ax[i + 1, 0].plot(d, s[key], label=lab)
        if j["key"] != "adams_lqr":
            ax[3, 0].plot(d[: len(r["qp_ms"])], r["qp_ms"][: len(d)], label=lab)
    for i, lab in enumerate(("altitude (m)", "y (east) err (m)", "z (alt) err (m)", "QP time (ms)")):
        ax[i, 0].set_ylabel(lab)
        ax[i, 0].grid(alpha=0.3)
    ax[3, 0].set_yscale("log")
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[0, 0].set_title("Figs. 4-15..4-17: Mt. Adams (mt_adams route), 10 kts")
    ax[-1, 0].set_xlabel("distance along the route (m)")
    name = common.save(fig, out_dir / "adams_candidates.png")

    rows = []
    for key, lab in (("adams_standard", "standard"), ("adams_laguerre5", "laguerre")):
        r = by[key]
        lo, hi, mean = r["summary"]["tracking_error_min"], r["summary"]["tracking_error_signed_max"], \
            r["summary"]["tracking_error_mean_abs"]
        th = THESIS_T42[lab]
        for ax_, k in (("x", "n_m"), ("y", "e_m"), ("z", "h_m")):
            rows.append([lab, ax_, *th[ax_], lo[k], hi[k], mean[k]])
        rows.append([lab, "optimizer s", math.nan, math.nan, th["t"], math.nan, math.nan, r["qp_ms_mean"] / 1e3])
    # The same statistics of the 5-Laguerre flight over the time the standard MPC flew (if it stopped early).
    std, lag = by["adams_standard"], by["adams_laguerre5"]
    t_std = std["series"]["t"][-1]
    if not std["ok"]:
        ts = np.asarray(lag["series"]["t"])
        sel = ts <= t_std
        for ax_, key in (("x", "err_n"), ("y", "err_e"), ("z", "err_h")):
            e = np.asarray(lag["series"][key])[sel]
            rows.append([f"laguerre, first {t_std:.1f} s", ax_, *THESIS_T42["laguerre"][ax_], float(e.min()),
                         float(e.max()), float(np.mean(np.abs(e)))])
    common.write_csv(out_dir / "table_4_2.csv", ["controller", "axis", "thesis_min", "thesis_max", "thesis_mean_abs",
                     "ours_min", "ours_max", "ours_mean_abs"], rows)
    cand_rows = [[lab, by[j["key"]]["status"], by[j["key"]]["summary"]["tracking_error_mean_abs"]["h_m"],
                  by[j["key"]]["summary"]["tracking_error_max_abs"]["h_m"], by[j["key"]]["qp_ms_mean"]]
                 for lab, j in zip(labels, jobs)]
    ratio = by["adams_standard"]["qp_ms_mean"] / by["adams_laguerre5"]["qp_ms_mean"]
    lqr_part = _lqr_part(out_dir, start, goal, terrain)
    return [
        "### Mt. Adams: the candidates and standard MPC (Figs. 4-15..4-17, Table 4-2)", "",
        f"The first {math.hypot(goal[0] - start[0], goal[1] - start[1]):.0f} m of the `mt_adams` scenario route "
        "(south flank, descending), 10 kts, hard constraints.", "",
        f"![mt adams]({name})", "",
        common.md_table(["controller", "outcome", "mean |z err| m", "max |z err| m", "mean QP ms"], cand_rows), "",
        "Table 4-2 (thesis beside ours; errors in m against the reference in force):", "",
        common.md_table(["controller", "axis", "thesis min", "thesis max", "thesis mean |.|", "ours min", "ours max",
                         "ours mean |.|"], rows, fmt="{:.4g}"), "",
        ("" if std["ok"] else f"The standard MPC stopped at t = {t_std:.1f} s ({std['message']}); the rows "
         f"'laguerre, first {t_std:.1f} s' compare the 5-Laguerre flight over the same stretch (sampled at the "
         "0.5 s updates).  The full-horizon MPC is the fragile one here, not the basis MPC: our reading "
         "(a hypothesis, not tested) is that in the perturbational form the far tail of an 804-variable plan, "
         "which the cost barely pins down, becomes the next update's nominal trajectory, so the linearisation "
         "point degrades; the bases constrain that tail to smooth shapes.  The thesis linearised once (eq. 46) "
         "and did not meet this.  "),
        f"Optimizer time ratio standard / 5 Laguerre: ours {ratio:.0f}×, thesis {3.438 / 0.0812:.0f}×.  Our x/y "
        "errors are near zero because the reference is redrawn from the vehicle's position every update and our "
        "dynamics have no lateral coupling on a north–south line; the thesis' model drifted laterally.", "",
        *lqr_part,
    ]


def _lqr_part(out_dir, start, goal, terrain_spec) -> list[str]:
    """Fig. 4-1: LQR tracking of the altitude profile on the simplified longitudinal model (linear)."""
    from noe.control.lqr import longitudinal_model, lqr, track
    from noe.terrain import terrain_profile
    from noe.vehicle import HelicopterParams

    terrain = common.make_terrain(terrain_spec)
    v = SPEED_KTS * common.KTS
    dt = 0.05
    prof = terrain_profile(terrain, np.array([start, goal]), v * dt)
    h_ref = prof.elevation_m + 6.0
    m = longitudinal_model(v, HelicopterParams())
    gain = lqr(m.A, m.B, m.C.T @ np.diag([0.0, 0.0, 10.0]) @ m.C, np.diag([0.1, 0.01]))
    x_ref = np.zeros((len(h_ref), 5))
    x_ref[:, 4] = h_ref - h_ref[0]
    X, _ = track(gain, np.zeros(5), x_ref, dt)
    err = X[:, 4] - x_ref[:, 4]
    fig, ax = common.figure(8, 4.5, nrows=2, ncols=1, sharex=True)
    ax[0, 0].plot(prof.s_m, prof.elevation_m, "k-", lw=0.8, label="terrain")
    ax[0, 0].plot(prof.s_m, h_ref, ":", label="reference (6 m AGL)")
    ax[0, 0].plot(prof.s_m, X[:, 4] + h_ref[0], label="LQR (linear longitudinal model)")
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].set_ylabel("altitude (m)")
    ax[1, 0].plot(prof.s_m, err)
    ax[1, 0].set_ylabel("altitude error (m)")
    ax[1, 0].set_xlabel("distance (m)")
    ax[0, 0].set_title("Fig. 4-1: LQR tracking, reference known in advance (§4.1.2)")
    for a in ax[:, 0]:
        a.grid(alpha=0.3)
    name = common.save(fig, out_dir / "lqr_tracking.png")
    return ["### LQR tracking (§4.1.2, Fig. 4-1)", "",
            "Continuous-time LQR (Riccati from the Hamiltonian's stable eigenvectors, checked against SciPy; "
            "co-state integrated backwards over the whole profile) on the longitudinal subsystem "
            "[u, w, q, θ, h] of noe's linearised helicopter at 10 kts, altitude weight 10, R = (0.1, 0.01) on "
            "(T_MR, θ_P); the plant here is the same linear model, as in the thesis' example.", "",
            f"![lqr]({name})", "",
            f"Max |altitude error| {np.max(np.abs(err)):.2f} m, mean {np.mean(np.abs(err)):.3f} m (the thesis "
            "shows its Fig. 4-1 without a table).  The full 12-state LQR tracker flown on the nonlinear helicopter "
            "is the 'LQR' row of the table above: one linearisation about level trim, no constraints.  It flies "
            "this descent, but it diverges in sustained climbs (+2° and +5° ramps): the loop keeps a lightly "
            "damped pitch/surge mode (ζ ≈ 0.05) that the nonlinear plant destabilises away from level trim — "
            "the reason to re-linearise, as the MPC does (see `noe.control.lqr`).", ""]
