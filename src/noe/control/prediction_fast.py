"""Compiled prediction model: the same Prediction as ``noe.control.prediction.predict``, fast.

One numba kernel does, along the horizon k = 0 … N_P − 1, in one pass:

    x_{k+1}, A_k, B_k   = RK4 step of x_k under U₀_k and its exact sensitivities
    M_{k+1}             = A_k M_k + B_k G_k          (M_0 = 0)
    S_{k+1}             = C M_{k+1},  Y₀_{k+1} = C x_{k+1}

with the RK4 step of :mod:`noe.vehicle.kernels` (the one compiled copy of the
equations, also flown by the plant), under the input-disturbance acceleration
``bias`` (NED, m/s²; :mod:`noe.control.disturbance`) when one is given — zero
leaves every number as without it.  Two structural facts are used, neither
changes the arithmetic of a non-zero term:

* G_k is sparse for local bases (box: one non-zero per channel and step), so
  B_k G_k runs over the non-zeros of G_k only (stored once, CSR-like per step);
* column j of M is zero until the first step at which G[:, :, j] is non-zero
  (causality).  Columns are processed in the order of that first step, so at
  step k only the first ``n_live[k]`` columns are multiplied by A_k: for the
  804-column standard MPC this halves the work of the dense recursion.

The pure-Python ``predict`` stays the reference and test oracle
(``tests/equivalence/test_fast_prediction.py``: agreement to ~1e-12 relative).
The kernel is compiled on first use (``cache=True``: a few seconds once per
clean checkout, then loaded from ``__pycache__``).
"""

from __future__ import annotations

import numba
import numpy as np

from noe.control.prediction import OUTPUT_SIGN, OUTPUT_STATE, Prediction, output_rows
from noe.vehicle import HelicopterParams
from noe.vehicle.kernels import NU, NX, NXU, ZERO_BIAS, ZERO_WIND, rk4_jacobian_step, rk4_step, rk4_work

_N_OUT = len(OUTPUT_STATE)


@numba.njit(cache=True)
def _kernel(x0, U0, h, pars, wind, g_ptr, g_row, g_col, g_val, order, n_live, X, S, AB, M, Mn, bias):
    """Fill X (N+1, 12), S (N, 4, n_α) and AB (N, 12, 16) = [A_k | B_k] in place; see the module docstring.

    g_ptr/g_row/g_col/g_val: non-zeros of G_k (row = channel c, col = position of
    α_j in ``order``) for k in g_ptr[k]:g_ptr[k+1].  M (12, n_α) holds M_k in the
    permuted column order; Mn is a work buffer of the same shape.  ``bias``: the model's
    input-disturbance acceleration (NED, m/s²).
    """
    N = U0.shape[0]
    n_alpha = M.shape[1]
    work = rk4_work()
    for i in range(NX):
        X[0, i] = x0[i]
    for i in range(NX):
        for j in range(n_alpha):
            M[i, j] = 0.0
    for k in range(N):
        # --- x_{k+1} and [A_k | B_k] = ∂x_{k+1}/∂(x_k, u_k): RK4 with sensitivities from [I | 0]
        Sa = AB[k]
        rk4_jacobian_step(X[k], U0[k], h, pars, wind, X[k + 1], Sa, work, bias)
        # --- M_{k+1} = A_k M_k + B_k G_k on the live columns ----------------
        live = n_live[k]
        for i in range(NX):
            for j in range(live):
                Mn[i, j] = 0.0
            for m in range(NX):
                a = Sa[i, m]
                if a != 0.0:
                    for j in range(live):
                        Mn[i, j] += a * M[m, j]
        for i in range(NX):
            for j in range(live):
                M[i, j] = Mn[i, j]
        for p in range(g_ptr[k], g_ptr[k + 1]):
            c = g_row[p]
            j = g_col[p]
            v = g_val[p]
            for i in range(NX):
                M[i, j] += Sa[i, NX + c] * v
        # --- S_{k+1} = C M_{k+1}: output o is OUTPUT_SIGN[o] · state OUTPUT_STATE[o] --
        for jj in range(live):
            j = order[jj]
            for o in range(_N_OUT):
                S[k, o, j] = OUTPUT_SIGN[o] * M[OUTPUT_STATE[o], jj]
        for jj in range(live, n_alpha):
            j = order[jj]
            for o in range(_N_OUT):
                S[k, o, j] = 0.0


@numba.njit(cache=True)
def _kernel_inner(x0, V0, h, pars, wind, g_ptr, g_row, g_col, g_val, order, n_live, K, z_index, z_trim,
                  X, U, S, W, AB, M, Mn, Wk, bias):
    """The pre-stabilised prediction (noe.control.prediction, inner loop): fill X, U (applied nominal
    controls), S, W (applied-control response) and AB; Wk (4, n_α) is a work buffer.

    Per step: u_k = v_k − K (z(x_k) − z*); W_k = G_k − K E M_k; M_{k+1} = A_k M_k + B_k W_k."""
    N = V0.shape[0]
    n_alpha = M.shape[1]
    nz = z_index.shape[0]
    work = rk4_work()
    fed = np.zeros(NU, dtype=np.bool_)  # channels the inner loop feeds back into
    for c in range(NU):
        for z in range(nz):
            if K[c, z] != 0.0:
                fed[c] = True
    for i in range(NX):
        X[0, i] = x0[i]
    for i in range(NX):
        for j in range(n_alpha):
            M[i, j] = 0.0
    for k in range(N):
        for c in range(NU):
            acc = V0[k, c]
            for z in range(nz):
                acc -= K[c, z] * (X[k, z_index[z]] - z_trim[z])
            U[k, c] = acc
        Sa = AB[k]
        rk4_jacobian_step(X[k], U[k], h, pars, wind, X[k + 1], Sa, work, bias)
        live = n_live[k]
        # --- W_k = G_k − K E M_k on the live columns (permuted order); zero gains skipped -------
        for c in range(NU):
            for j in range(live):
                Wk[c, j] = 0.0
            for z in range(nz):
                kz = K[c, z]
                if kz != 0.0:
                    row = z_index[z]
                    for j in range(live):
                        Wk[c, j] -= kz * M[row, j]
        for p in range(g_ptr[k], g_ptr[k + 1]):
            Wk[g_row[p], g_col[p]] += g_val[p]
        # --- M_{k+1} = A_k M_k + B_k W_k: dense over the fed-back channels, sparse (G_k's
        # non-zeros) over the channels the inner loop does not touch (their W_k row is G_k's) ---
        for i in range(NX):
            for j in range(live):
                Mn[i, j] = 0.0
            for m in range(NX):
                a = Sa[i, m]
                if a != 0.0:
                    for j in range(live):
                        Mn[i, j] += a * M[m, j]
            for c in range(NU):
                b = Sa[i, NX + c]
                if b != 0.0 and fed[c]:
                    for j in range(live):
                        Mn[i, j] += b * Wk[c, j]
        for p in range(g_ptr[k], g_ptr[k + 1]):
            c = g_row[p]
            if not fed[c]:
                j = g_col[p]
                v = g_val[p]
                for i in range(NX):
                    Mn[i, j] += Sa[i, NX + c] * v
        for i in range(NX):
            for j in range(live):
                M[i, j] = Mn[i, j]
        for jj in range(n_alpha):
            j = order[jj]
            if jj < live:
                for o in range(_N_OUT):
                    S[k, o, j] = OUTPUT_SIGN[o] * M[OUTPUT_STATE[o], jj]
                for c in range(NU):
                    W[k, c, j] = Wk[c, jj]
            else:
                for o in range(_N_OUT):
                    S[k, o, j] = 0.0
                for c in range(NU):
                    W[k, c, j] = 0.0


@numba.njit(cache=True)
def max_tilt_inner(x0, V, h, pars, wind, K, z_index, z_trim, u_min, u_max, bias=ZERO_BIAS):
    """Largest |φ| or |θ| (rad) along the rollout of commands V (N, 4) from x0 flown under the inner
    loop u = clip(v − K (z − z*)) — the plant's law, saturation included; inf if the state blows up.
    ``bias``: the model's input-disturbance acceleration (NED, m/s²)."""
    x = x0.copy()
    u = np.empty(NU)
    worst = max(abs(x[6]), abs(x[7]))
    for k in range(V.shape[0]):
        for c in range(NU):
            acc = V[k, c]
            for z in range(z_index.shape[0]):
                acc -= K[c, z] * (x[z_index[z]] - z_trim[z])
            u[c] = min(max(acc, u_min[c]), u_max[c])
        rk4_step(x, u, h, pars, wind, x, bias)
        tilt = max(abs(x[6]), abs(x[7]))
        if not tilt < 1e6:
            return np.inf
        worst = max(worst, tilt)
    return worst


def _bias6(bias) -> tuple[float, ...]:
    """The bias as the kernels take it: a tuple of six Python floats (one numba specialisation);
    three numbers (the NED acceleration alone) get a zero angular part."""
    if bias is None:
        return ZERO_BIAS
    b = tuple(float(v) for v in bias)
    if len(b) == 3:
        b = b + (0.0, 0.0, 0.0)
    if len(b) != 6:
        raise ValueError(f"bias must be 6 numbers (NED m/s², body rad/s²) or 3 (NED m/s²), got {bias!r}")
    return b


class FastPredictor:
    """Built once for a basis G (N_P, 4, n_α); ``predict(x, U0)`` reuses its buffers.

    Work buffers are reused; each call returns freshly allocated X0, Y0, S
    (allocation is cheap next to filling them, and callers may keep them).
    """

    def __init__(self, G: np.ndarray, dt: float, params: HelicopterParams):
        G = np.asarray(G, dtype=float)
        if G.ndim != 3 or G.shape[1] != NU:
            raise ValueError(f"G must have shape (N_P, 4, n_α), got {G.shape}")
        self.n_steps, _, self.n_alpha = G.shape
        self.dt = float(dt)
        self.pars = params.packed
        nz = G != 0.0
        any_nz = nz.any(axis=1)  # (N, n_α)
        first = np.where(any_nz.any(axis=0), any_nz.argmax(axis=0), self.n_steps)
        self.order = np.argsort(first, kind="stable").astype(np.int64)
        position = np.empty(self.n_alpha, dtype=np.int64)
        position[self.order] = np.arange(self.n_alpha)
        # live columns when propagating step k → k+1: those non-zero at some step ≤ k
        first_sorted = first[self.order]
        self.n_live = np.searchsorted(first_sorted, np.arange(self.n_steps), side="right").astype(np.int64)
        ks, cs, js = np.nonzero(nz)
        self.g_ptr = np.searchsorted(ks, np.arange(self.n_steps + 1)).astype(np.int64)
        self.g_row = cs.astype(np.int64)
        self.g_col = position[js]
        self.g_val = G[ks, cs, js].copy()
        self._M = np.empty((NX, self.n_alpha))
        self._Mn = np.empty((NX, self.n_alpha))
        self._Wk = np.empty((NU, self.n_alpha))

    def predict(self, x: np.ndarray, U0: np.ndarray, inner=None, bias=ZERO_BIAS) -> Prediction:
        """Nominal rollout of U₀ from x and the output response S (same as the reference ``predict``);
        with ``inner`` (an InnerLoop) U₀ are commands flown under the inner feedback; ``bias`` the
        input-disturbance acceleration (3 floats, NED, m/s²) the model adds."""
        bias = _bias6(bias)
        if inner is None:
            return self.predict_with_jacobians(x, U0, bias)[0]
        x = np.ascontiguousarray(x, dtype=float)
        V0 = np.ascontiguousarray(U0, dtype=float)
        if x.shape != (NX,) or V0.shape != (self.n_steps, NU):
            raise ValueError(f"x must be ({NX},) and U0 ({self.n_steps}, {NU}), got {x.shape} and {V0.shape}")
        X0 = np.empty((self.n_steps + 1, NX))
        U = np.empty((self.n_steps, NU))
        S = np.empty((self.n_steps, _N_OUT, self.n_alpha))
        W = np.empty((self.n_steps, NU, self.n_alpha))
        AB = np.empty((self.n_steps, NX, NXU))
        _kernel_inner(x, V0, self.dt, self.pars, ZERO_WIND, self.g_ptr, self.g_row, self.g_col, self.g_val,
                      self.order, self.n_live, np.ascontiguousarray(inner.K), inner.z_index, inner.z_trim,
                      X0, U, S, W, AB, self._M, self._Mn, self._Wk, bias)
        return Prediction(X0=X0, Y0=output_rows(X0[1:]), S=S, U=U, W=W)

    def predict_with_jacobians(self, x: np.ndarray, U0: np.ndarray,
                               bias=ZERO_BIAS) -> tuple[Prediction, np.ndarray, np.ndarray]:
        """The Prediction and the step Jacobians Ad (N, 12, 12), Bd (N, 12, 4) along it
        (those of ``noe.vehicle.rollout_sensitivity``)."""
        bias = _bias6(bias)
        x = np.ascontiguousarray(x, dtype=float)
        U0 = np.ascontiguousarray(U0, dtype=float)
        if x.shape != (NX,) or U0.shape != (self.n_steps, NU):
            raise ValueError(f"x must be ({NX},) and U0 ({self.n_steps}, {NU}), got {x.shape} and {U0.shape}")
        X0 = np.empty((self.n_steps + 1, NX))
        S = np.empty((self.n_steps, _N_OUT, self.n_alpha))
        AB = np.empty((self.n_steps, NX, NXU))
        _kernel(x, U0, self.dt, self.pars, ZERO_WIND, self.g_ptr, self.g_row, self.g_col, self.g_val,
                self.order, self.n_live, X0, S, AB, self._M, self._Mn, bias)
        return Prediction(X0=X0, Y0=output_rows(X0[1:]), S=S), AB[:, :, :NX], AB[:, :, NX:]


__all__ = ["FastPredictor"]
