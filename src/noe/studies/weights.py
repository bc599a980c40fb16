"""Control weights (thesis §5.2.3, Table 5-3, eqs. 102–104, Figs. 5-6..5-8).

For each R combination of Table 5-3 (Q = (1, 1, 10, 10)):

- MPC gain K*: the MPC holds a constant reference for 15 s from hover
  (initialisation, as the thesis), then is asked for the 1 m step and 90°
  turn; from that update's optimum, δU_k = G_k α* and δY_k = S_k α*
  (k = 1 … N_P) and eq. 103, B α* = K* S α*, is solved in the least-squares
  sense over the horizon samples: K* = (δU)(δY)⁺ (4 controls × 4 outputs,
  eq. 104).  The thesis' (Sα*)⁻¹ of a single vector is read as this
  pseudo-inverse over the samples.
- Closed-loop eigenvalues: the linearised helicopter at hover (noe's
  Jacobians, the thesis used Matlab's linmod) with one loop closed by K*,
  δT_MR ← K*[T_MR, h]·δh (Fig. 5-6) and δT_TR ← K*[T_TR, ψ]·δψ (Fig. 5-7;
  ψ is our tracked output where the thesis names yaw rate r).
- Tracking: a 1 m altitude step with a 90° turn from hover, 20 s (Fig. 5-8).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from noe.studies import common
from noe.studies.sweep import run_sweep

TITLE = "Control weights: MPC gain eigenvalues and step/turn response (thesis §5.2.3)"
COMBOS = ((0.1, 1.0), (0.1, 0.01), (0.1, 0.001), (1.0, 0.1), (0.01, 0.1), (0.001, 0.1))  # (R_TMR/TTR, R_CYC)
THESIS_VERDICT = {1: "–", 2: "best (chosen)", 3: "large longitudinal oscillation, slow damping",
                  4: "lateral instability (pole into the RHP)", 5: "–", 6: "–"}


def r_weights(r_t, r_c):
    return (r_t, r_c, r_c, r_t)


def mpc_gain(r_t: float, r_c: float, init_s: float = 15.0):
    """K* (4 × 4) for one weight combination, and the hover linearisation (A, B)."""
    from noe.control import BasisMPC, MPCConfig
    from noe.control.prediction import C_OUTPUT
    from noe.terrain import Flat
    from noe.vehicle import HelicopterParams, jacobians, rk4_step, trim_hover

    params = HelicopterParams()
    terrain = Flat(0.0, bounds=(-2e4, 2e4, -2e4, 2e4))
    cfg = MPCConfig(r_weights=r_weights(r_t, r_c), **common.THESIS_FORM)
    x, u = trim_hover(params)
    x = np.array(x, float)
    x[11] = -6.0
    mpc = BasisMPC(params, terrain, np.asarray(u), cfg, solver=common.FallbackSolver())
    hold = common.HoldReference(0.0, 0.0, 6.0, 0.0, terrain)
    steps = int(round(init_s / cfg.dt))
    plan = None
    for k in range(steps):
        if k % cfg.update_steps == 0:
            plan, _ = mpc.step(x, hold.sample((x[9], x[10]), mpc.n_steps, cfg.dt))
            if plan is None:
                return None
        x = rk4_step(x, plan[k % cfg.update_steps], cfg.dt, params)
    step = common.HoldReference(0.0, 0.0, 7.0, math.pi / 2, terrain)
    plan, info = mpc.step(x, step.sample((x[9], x[10]), mpc.n_steps, cfg.dt))
    if plan is None:
        return None
    alpha = mpc.last_alpha
    dU = mpc.G @ alpha  # (N, 4)
    dY = mpc.last_prediction.S @ alpha  # (N, 4)
    K = np.linalg.lstsq(dY, dU, rcond=None)[0].T  # dU_k ≈ K dY_k (eq. 103 as written)
    ref = step.sample((x[9], x[10]), mpc.n_steps, cfg.dt).outputs()[1:]
    e0 = mpc.last_prediction.Y0 - ref  # the predicted error the optimum answers
    e0[:, 3] = (e0[:, 3] + math.pi) % (2 * math.pi) - math.pi
    K_fb = np.linalg.lstsq(e0, dU, rcond=None)[0].T  # dU_k ≈ K_fb (y − r)_k: a feedback gain
    A, B = jacobians(*trim_hover(params), params)
    return K, K_fb, A, B, C_OUTPUT


def loop_eigs(K, A, B, C, control: int, output: int) -> np.ndarray:
    """The eigenvalues of A + B[:, c] K[c, o] C[o, :] (one loop closed) that the loop moved
    (the others — the integrators and modes it does not touch — stay at their open-loop values)."""
    closed = np.linalg.eigvals(A + np.outer(B[:, control], C[output, :]) * K[control, output])
    open_ = np.linalg.eigvals(A)
    moved = np.array([abs(open_ - z).min() > 1e-6 * max(1.0, abs(z)) for z in closed])
    return closed[moved] if moved.any() else closed[:0]


def _max_re(e) -> float:
    return float(np.max(e.real)) if len(e) else math.nan


def run(out_dir: Path, workers: int, quick: bool = False) -> Path:
    from noe.guidance.reference import Output
    from noe.vehicle import Control

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    combos = COMBOS[:2] if quick else COMBOS
    eig_rows, eigs = [], {}
    for i, (rt, rc) in enumerate(combos, 1):
        g = mpc_gain(rt, rc, init_s=2.0 if quick else 15.0)
        if g is None:
            eig_rows.append([i, rt, rc, *([math.nan] * 8)])
            continue
        K, K_fb, A, B, C = g
        ez = loop_eigs(K_fb, A, B, C, Control.T_MR, Output.H)
        ep = loop_eigs(K_fb, A, B, C, Control.T_TR, Output.PSI)
        eigs[i] = (ez, ep)
        eig_rows.append([i, rt, rc, K[Control.T_MR, Output.H], K[Control.T_TR, Output.PSI],
                         _max_re(loop_eigs(K, A, B, C, Control.T_MR, Output.H)),
                         _max_re(loop_eigs(K, A, B, C, Control.T_TR, Output.PSI)),
                         K_fb[Control.T_MR, Output.H], K_fb[Control.T_TR, Output.PSI], _max_re(ez), _max_re(ep)])
    common.write_csv(out_dir / "weights_gain.csv", ["run", "R_TMR_TTR", "R_CYC", "Kstar_TMR_h", "Kstar_TTR_psi",
                     "max_re_eig_Kstar_TMR_h", "max_re_eig_Kstar_TTR_psi", "Kfb_TMR_h", "Kfb_TTR_psi",
                     "max_re_eig_Kfb_TMR_h", "max_re_eig_Kfb_TTR_psi"], eig_rows)
    fig, ax = common.figure(11, 4.5, nrows=1, ncols=2)
    for i, (ez, ep) in eigs.items():
        rt, rc = combos[i - 1]
        for a, e in zip(ax[0], (ez, ep)):
            a.plot(e.real, e.imag, "o", ms=5, mfc="none", label=f"run {i}: R_T={rt:g}, R_cyc={rc:g}")
    for a, t in zip(ax[0], ("Fig. 5-6: δT_MR ← K_fb·δh loop", "Fig. 5-7: δT_TR ← K_fb·δψ loop")):
        a.axvline(0, color="k", lw=0.6)
        a.set_title(t)
        a.set_xlabel("real")
        a.set_ylabel("imaginary")
        a.set_xscale("symlog", linthresh=1e-3)
        a.grid(alpha=0.3)
    ax[0, 0].legend(fontsize=7)
    name_e = common.save(fig, out_dir / "weights_eigs.png")

    dur = 5.0 if quick else 20.0
    jobs = [{"key": f"w{i}", "terrain": {"kind": "flat"}, "start": [0.0, 0.0], "goal": [1000.0, 0.0],
             "speed_mps": 5.0, "time_limit_s": dur, "mpc": {"r_weights": list(r_weights(rt, rc))},
             "reference": {"kind": "hold", "dh_m": 1.0, "psi_deg": 90.0}} for i, (rt, rc) in enumerate(combos, 1)]
    res = run_sweep(jobs, common.fly, common.cache_dir(out_dir, "weights", quick), workers, label="weights")
    fig, ax = common.figure(9, 8, nrows=4, ncols=1, sharex=True)
    rows = []
    for (i, (rt, rc)), r in zip(enumerate(combos, 1), res):
        s = r["series"]
        t = np.asarray(s["t"])
        for k, key in enumerate(("n", "e", "h", "psi")):
            y = np.asarray(s[key]) - (s["h"][0] if key == "h" else 0.0)
            ax[k, 0].plot(t, np.degrees(y) if key == "psi" else y, label=f"run {i}")
        h = np.asarray(s["h"]) - s["h"][0]
        psi = np.degrees(np.asarray(s["psi"]))
        late = t >= dur - 5.0
        rows.append([i, rt, rc, THESIS_VERDICT[i], r["status"], float(h.max() - 1.0), float(np.max(psi) - 90.0),
                     float(np.mean(np.abs(h[late] - 1.0))), float(np.mean(np.abs(psi[late] - 90.0)))])
    for k, lab in enumerate(("x north (m)", "y east (m)", "Δz (m)", "Ψ (°)")):
        ax[k, 0].set_ylabel(lab)
        ax[k, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[0, 0].set_title("Fig. 5-8: 1 m altitude step with a 90° turn, from hover")
    ax[-1, 0].set_xlabel("time (s)")
    name_s = common.save(fig, out_dir / "weights_step.png")
    common.write_csv(out_dir / "weights_step.csv", ["run", "R_TMR_TTR", "R_CYC", "thesis", "status", "h_overshoot_m",
                     "psi_overshoot_deg", "h_err_last5s_m", "psi_err_last5s_deg"], rows)
    md = [f"## {TITLE}", "",
          "Q = (1, 1, 10, 10), 5 Laguerre, 10 s horizon.  K* from eq. 104 as the least-squares map δU_k = K* δY_k "
          "over the horizon samples of one MPC optimum (after 15 s of holding a constant reference from hover, "
          "the update that first sees the 1 m step and 90° turn); one loop at a time closed on noe's hover "
          "linearisation.", "",
          "K* of eq. 104 maps the optimum's own output response to its control response (Sα* → Bα*): it is "
          "the plant's input–output relation along the optimum, and closing a loop with it is positive "
          "feedback (thrust up ↔ altitude up), hence its right-half-plane eigenvalues below.  We therefore also "
          "fit the feedback form δU_k = K_fb (y − r)_k, from the predicted error the optimum answers; the "
          "figure shows the K_fb loops.  Listed: the largest real part among the eigenvalues the loop moves "
          "(at hover altitude and heading are double integrators of T_MR and T_TR, so a proportional loop "
          "alone puts them at ±√(gain): real and unstable for one sign, on the imaginary axis for the other).", "",
          common.md_table(["run", "R_TMR/TTR", "R_CYC", "K*[T_MR,h]", "K*[T_TR,ψ]", "max Re λ K* (T_MR–h)",
                           "max Re λ K* (T_TR–ψ)", "K_fb[T_MR,h]", "K_fb[T_TR,ψ]", "max Re λ K_fb (T_MR–h)",
                           "max Re λ K_fb (T_TR–ψ)"], eig_rows, fmt="{:.3g}"), "",
          f"![eigenvalues]({name_e})", "",
          common.md_table(["run", "R_TMR/TTR", "R_CYC", "thesis", "outcome", "z overshoot m", "Ψ overshoot °",
                           "mean |z err| last 5 s m", "mean |Ψ err| last 5 s °"], rows), "",
          f"![step and turn]({name_s})", "",
          "Thesis: run 4 (R_T = 1) moved the lateral pole at the origin into the right half plane and oscillated "
          "with growing amplitude; run 3 (R_CYC = 0.001) had a large slow longitudinal oscillation; runs 1–2 were "
          "best and run 2 was chosen.  Ours: see the tables — the hover linearisation has poles at the origin "
          "(position and heading integrators) that a single closed loop moves; our vehicle's inertias and lever "
          "arms are noe's, not the thesis' (it gives none), so the sensitivity to R differs in magnitude.  A "
          "one-vector pseudo-inverse K* is a rank-limited description of the MPC; the eigenvalues are an "
          "indication, the flights are the test.", ""]
    path = out_dir / "weights.md"
    path.write_text("\n".join(md) + "\n")
    return path
