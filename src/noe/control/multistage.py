"""The standard MPC's QP in sparse multistage form, solved by PIQP's sparse backend.

StandardMPC (thesis §4.2) condenses the horizon into a dense QP in the 804
controls: H = 2 SᵀQS + 2 GᵀRG changes every update, so a dense solver
refactorises an 804×804 matrix each time (DAQP ≈ 110–180 ms here) and the
condensing itself is an 804³ product.  The same QP keeps the state
perturbations as variables, w = [δu_0 … δu_{N−1}, δx_1 … δx_N]:

    min  Σ_k (Y₀_k + C δx_k − r_k)ᵀ Q (…) + Σ_k (U₀_k + δu_k − u_ref)ᵀ R (…)
    s.t. δx_{k+1} = A_k δx_k + B_k δu_k   (δx_0 = 0)
         u_min − U₀_k ≤ δu_k ≤ u_max − U₀_k
         floor and extra output rows on C δx_k                        (as in BasisMPC)

Eliminating δx gives back exactly the condensed QP (δx_k = M_k α), so the
solution is the StandardMPC's (``tests/perf/test_multistage.py`` compares them
on recorded updates).  Its KKT matrix is banded: an interior-point method
factorises it in O(N) per iteration, and nothing is condensed.  The sparsity
patterns are built once; each update only refills their values.

Hard constraints only (the soft form's single slack couples every stage).
"""

from __future__ import annotations

import time

import numpy as np

from noe.control.constraints import QP_INF, OutputConstraints
from noe.control.interface import UpdateInfo, UpdateStatus
from noe.control.mpc import MPCConfig, StandardMPC
from noe.control.prediction import C_OUTPUT
from noe.control.prediction_fast import FastPredictor
from noe.control.qp import QPStatus
from noe.errors import ConfigError
from noe.guidance.reference import Output, ReferenceHorizon
from noe.units import wrap_angle
from noe.vehicle import N_CONTROL, N_STATE
from noe.vehicle.kernels import X_D as _D
from noe.vehicle.kernels import X_E as _E
from noe.vehicle.kernels import X_N as _N
from noe.vehicle.kernels import X_PSI as _PSI


class MultistageMPC(StandardMPC):
    """StandardMPC's problem and interface, solved in sparse multistage form by PIQP."""

    def __init__(self, params, terrain, u_trim, config: MPCConfig | None = None, solver=None,
                 eps: float = 1e-7, max_iter: int = 250, **options):
        if solver is not None:
            raise ConfigError("MultistageMPC solves its sparse QP with PIQP itself; it takes no solver adapter")
        super().__init__(params, terrain, u_trim, config, **options)
        if self.config.inner_loop != "off":
            raise ConfigError("the multistage form is the open-loop (thesis) form: set inner_loop='off'")
        if self.soft:
            raise ConfigError("the multistage form supports hard state constraints only (state_constraints='hard')")
        if self.config.thrust_rate_limit > 0:
            raise ConfigError("the multistage form has no thrust-rate rows: set thrust_rate_limit = 0 "
                              "(or fly the basis-function MPC)")
        import piqp
        from scipy import sparse

        self._piqp, self._sparse = piqp, sparse
        self._eps, self._max_iter = eps, max_iter
        N, nx, nu = self.n_steps, N_STATE, N_CONTROL
        self.n_u_vars, self.n_x_vars = nu * N, nx * N
        self.n_vars = self.n_u_vars + self.n_x_vars
        # Jacobians only: a predictor without response columns.
        self._jac_predictor = FastPredictor(np.zeros((N, nu, 0)), self.config.dt, params)
        # Cost Hessian (constant): 2R per control step, 2CᵀQC per state block.
        CQC = 2.0 * C_OUTPUT.T @ np.diag(self.q) @ C_OUTPUT
        self._P = sparse.block_diag([sparse.diags(np.tile(2.0 * self.r, N))] + [sparse.csc_matrix(CQC)] * N,
                                    format="csc")
        self._P_upper = sparse.triu(self._P, format="csc")
        # Dynamics pattern: rows 12k … 12k+11:  δx_{k+1} − A_k δx_k − B_k δu_k = 0.
        I, Jx, Ju = np.arange(nx), np.arange(nx), np.arange(nu)
        k = np.arange(N)
        r_id = (nx * k[:, None] + I[None, :]).ravel()
        c_id = (self.n_u_vars + nx * k[:, None] + I[None, :]).ravel()
        kk = np.arange(1, N)
        r_a = (nx * kk[:, None, None] + I[None, :, None] + 0 * Jx[None, None, :]).ravel()
        c_a = (self.n_u_vars + nx * (kk[:, None, None] - 1) + 0 * I[None, :, None] + Jx[None, None, :]).ravel()
        r_b = (nx * k[:, None, None] + I[None, :, None] + 0 * Ju[None, None, :]).ravel()
        c_b = (nu * k[:, None, None] + 0 * I[None, :, None] + Ju[None, None, :]).ravel()
        rows, cols = np.concatenate([r_id, r_a, r_b]), np.concatenate([c_id, c_a, c_b])
        marker = sparse.coo_matrix((np.arange(1, len(rows) + 1, dtype=float), (rows, cols)),
                                   shape=(self.n_x_vars, self.n_vars)).tocsc()
        self._eq = marker
        self._eq_perm = marker.data.astype(np.int64) - 1  # CSC slot → position in [ones, −A, −B]
        self._eq_ones = np.ones(len(r_id))
        self._solver_ms = None
        self._pattern = None

    def reset(self) -> None:
        super().reset()
        self._solver_ms = None

    def _state_col(self, k: np.ndarray, state: int) -> np.ndarray:
        """Column of state ``state`` of x_{k+1} (δx block k)."""
        return self.n_u_vars + N_STATE * k + state

    def _output_rows(self, coeffs: np.ndarray, k: np.ndarray):
        """COO entries of rows coeffs · δy_{k+1} (y = [n, e, h, ψ], h = −d)."""
        m = len(k)
        row = np.repeat(np.arange(m), 4)
        col = np.stack([self._state_col(k, _N), self._state_col(k, _E), self._state_col(k, _D),
                        self._state_col(k, _PSI)], axis=1).ravel()
        val = (coeffs * np.array([1.0, 1.0, -1.0, 1.0])).ravel()
        return row, col, val

    def step(self, x: np.ndarray, ref: ReferenceHorizon, extra: OutputConstraints | None = None):
        t0 = time.perf_counter()
        cfg, N = self.config, self.n_steps
        U0 = self.plan
        if self.estimator is not None:  # the input-disturbance estimate, as BasisMPC.step
            self.estimator.update(x)
        pred, Ad, Bd = self._jac_predictor.predict_with_jacobians(x, U0, self.bias)
        t_pred = time.perf_counter()
        Y0 = pred.Y0
        err0 = Y0 - ref.outputs()[1 : N + 1]
        err0[:, Output.PSI] = wrap_angle(err0[:, Output.PSI])
        du0 = U0 - self.u_ref
        c = np.concatenate([(2.0 * self.r * du0).ravel(), (2.0 * (err0 * self.q) @ C_OUTPUT).ravel()])
        t_cost = time.perf_counter()

        eq = self._eq
        eq.data = np.concatenate([self._eq_ones, -Ad[1:].ravel(), -Bd.ravel()])[self._eq_perm]
        # Floor h_k ≥ T(n₀,e₀) + ∇T·(δn, δe) + margin, i.e. (−∇T, 1)·(δn, δe, δh) ≥ T + margin − h₀.
        k = np.arange(N)
        if cfg.floor_form.value == "predicted":
            ground, dn, de = self.terrain.elevation_and_gradient(Y0[:, Output.N], Y0[:, Output.E])
        else:
            ground, dn, de = ref.terrain[1 : N + 1], np.zeros(N), np.zeros(N)
        coeffs = np.column_stack([-dn, -de, np.ones(N), np.zeros(N)])
        lo = ground + cfg.floor_margin_m - Y0[:, Output.H]
        hi = np.full(N, np.inf)
        steps = k
        if extra is not None and len(extra):
            kx = extra.step - 1
            offset = np.einsum("mi,mi->m", extra.coeffs, Y0[kx])
            coeffs = np.vstack([coeffs, extra.coeffs])
            steps = np.concatenate([k, kx])
            lo = np.concatenate([lo, np.where(extra.lower > -QP_INF / 2, extra.lower - offset, -np.inf)])
            hi = np.concatenate([hi, np.where(extra.upper < QP_INF / 2, extra.upper - offset, np.inf)])
        row, col, val = self._output_rows(coeffs, steps)
        G = self._sparse.csc_matrix((val, (row, col)), shape=(len(steps), self.n_vars))
        x_l = np.concatenate([(self.u_min - U0).ravel(), np.full(self.n_x_vars, -np.inf)])
        x_u = np.concatenate([(self.u_max - U0).ravel(), np.full(self.n_x_vars, np.inf)])
        b = np.zeros(self.n_x_vars)
        t_rows = time.perf_counter()

        pattern = (G.shape, G.indptr.tobytes(), G.indices.tobytes())
        if self._solver_ms is None or pattern != self._pattern:
            s = self._piqp.SparseSolver()
            s.settings.verbose = False
            s.settings.eps_abs, s.settings.eps_rel, s.settings.max_iter = self._eps, 0.0, self._max_iter
            s.setup(self._P_upper, c, eq, b, G, lo, hi, x_l, x_u)
            self._solver_ms, self._pattern = s, pattern
        else:
            self._solver_ms.update(c=c, A=eq, G=G, h_l=lo, h_u=hi, x_l=x_l, x_u=x_u)
        out = self._solver_ms.solve()
        t_qp = time.perf_counter()
        st = self._piqp.Status
        res = self._solver_ms.result
        status = (QPStatus.OPTIMAL if out == st.PIQP_SOLVED else
                  QPStatus.INFEASIBLE if out in (st.PIQP_PRIMAL_INFEASIBLE, st.PIQP_DUAL_INFEASIBLE) else
                  QPStatus.MAX_ITER if out == st.PIQP_MAX_ITER_REACHED else QPStatus.FAILED)
        info = UpdateInfo(status=status, qp_iterations=int(res.info.iter), qp_time_s=t_qp - t_rows,
                          iteration_time_s=0.0, detail=str(out), disturbance=self._bias_record())
        info.profile = {"prediction": t_pred - t0, "cost": t_cost - t_pred, "rows": t_rows - t_cost,
                        "qp": t_qp - t_rows}
        w = np.array(res.x)
        if status is not QPStatus.OPTIMAL or not np.all(np.isfinite(w)):
            if status is QPStatus.OPTIMAL:
                info.status, info.detail = UpdateStatus.FAILED, "solver returned non-finite values"
            self._solver_ms = None
            info.iteration_time_s = time.perf_counter() - t0
            return None, info
        du = w[: self.n_u_vars].reshape(N, N_CONTROL)
        plan = U0 + du
        np.clip(plan, self.u_min, self.u_max, out=plan)
        n_u = cfg.update_steps
        self.plan = np.vstack([plan[n_u:], np.repeat(plan[-1:], n_u, axis=0)])
        cost0 = float(np.sum(err0**2 * self.q) + np.sum(du0**2 * self.r))
        info.cost = cost0 + float(0.5 * w @ (self._P @ w) + c @ w)
        rows = G @ w
        tol = 1e-6
        info.n_active = int(np.sum(np.abs(rows - lo) < tol) + np.sum(np.abs(rows - hi) < tol)
                            + np.sum(np.abs(w - x_l) < tol) + np.sum(np.abs(w - x_u) < tol))
        info.iteration_time_s = time.perf_counter() - t0
        info.profile["bookkeeping"] = info.iteration_time_s - (t_qp - t0)
        self.last_prediction, self.last_alpha = pred, du.T.ravel()  # α of the box basis: channel-major
        if self.estimator is not None:
            self.estimator.start()
        return plan[:n_u], info


__all__ = ["MultistageMPC"]
