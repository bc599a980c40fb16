"""The MPC's prediction model: nominal rollout and the output response to α.

Perturbational linearisation (thesis §4.3.1, §4.3.2.1).  With the nominal
controls U₀ (N_P × 4) and the control basis stacked as G_k = blockdiag_c(Φ[k]),
the nominal trajectory X₀ is the nonlinear RK4 rollout of U₀ from x, and the
state response to α is propagated along it with the exact RK4 sensitivities:

    M_0 = 0,   M_{k+1} = A_k M_k + B_k G_k,       A_k = ∂x_{k+1}/∂x_k, B_k = ∂x_{k+1}/∂u_k

so that the tracked outputs y = [n, e, h, ψ] obey, to first order in α,

    Y_k = Y₀_k + S_k α,   S_k = C M_k,   k = 1 … N_P           (thesis eq. 71)

(second-order error; ``tests/control/test_mpc.py`` checks it against rollouts).

Pre-stabilised form (``inner`` an :class:`~noe.control.inner_loop.InnerLoop`):
U₀ are the *commands* v; the rollout applies u_k = v_k − K(z(x_k) − z*) at every
step, and the response carries the feedback,

    W_k = G_k − K E M_k,   M_{k+1} = A_k M_k + B_k W_k,   U_k = U_k^applied + W_k α,

so the cost and the control bounds act on the applied controls.  Without an
inner loop W = G and the applied controls are U₀.

This module is the reference implementation; a faster one must reproduce it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from noe.guidance.reference import Output
from noe.vehicle import HelicopterParams, State, rk4_step_sensitivity, rollout_sensitivity


@dataclass
class Prediction:
    """Nominal trajectory and its linear output response over the horizon."""

    X0: np.ndarray  # (N_P + 1, 12) nominal states, k = 0 … N_P
    Y0: np.ndarray  # (N_P, 4) nominal outputs [n, e, h, ψ], k = 1 … N_P
    S: np.ndarray  # (N_P, 4, n_α) output response, k = 1 … N_P
    U: np.ndarray | None = None  # (N_P, 4) controls the nominal applied (inner loop only; else the commands)
    W: np.ndarray | None = None  # (N_P, 4, n_α) response of the applied controls (inner loop only; else G)


# The output map's one home: y = [n, e, h, ψ] with h = −d, each output ± one state.
_OUTPUT_MAP = {Output.N: (State.N, 1.0), Output.E: (State.E, 1.0), Output.H: (State.D, -1.0),
               Output.PSI: (State.PSI, 1.0)}
OUTPUT_STATE = np.array([_OUTPUT_MAP[o][0] for o in Output], dtype=np.int64)
"""State index of each output, in :class:`Output` order: y[o] = OUTPUT_SIGN[o] · x[OUTPUT_STATE[o]]."""
OUTPUT_SIGN = np.array([_OUTPUT_MAP[o][1] for o in Output])
"""±1 per output (h = −d).  Multiplying by ±1 is exact: every use gives the same bits as ±x."""


def output_rows(X: np.ndarray) -> np.ndarray:
    """Tracked outputs [n, e, h, ψ] (m, m, m, rad) of states X (..., 12); h = −d."""
    return X[..., OUTPUT_STATE] * OUTPUT_SIGN


def output_matrix() -> np.ndarray:
    """C (4 × 12) with y = C x for y = [n, e, h, ψ] (h = −d)."""
    C = np.zeros((len(Output), len(State)))
    C[np.arange(len(Output)), OUTPUT_STATE] = OUTPUT_SIGN
    return C


C_OUTPUT = output_matrix()


def response(Ad: np.ndarray, Bd: np.ndarray, G: np.ndarray) -> np.ndarray:
    """S (N_P, 4, n_α) from the step sensitivities Ad (N_P, 12, 12), Bd (N_P, 12, 4) and G (N_P, 4, n_α)."""
    n_steps, n_alpha = G.shape[0], G.shape[2]
    M = np.zeros((Ad.shape[1], n_alpha))
    S = np.empty((n_steps, len(Output), n_alpha))
    for k in range(n_steps):
        M = Ad[k] @ M + Bd[k] @ G[k]
        S[k] = C_OUTPUT @ M
    return S


def predict(x: np.ndarray, U0: np.ndarray, G: np.ndarray, dt: float, params: HelicopterParams,
            inner=None, bias=None) -> Prediction:
    """Nominal rollout of U₀ from x and the response of its outputs to α (reference implementation);
    with ``inner`` (an InnerLoop) U₀ are commands flown under the inner feedback (module docstring);
    ``bias`` the model's input-disturbance acceleration (NED, m/s², ``noe.control.disturbance``),
    None or zeros for none."""
    if inner is None:
        X0, Ad, Bd = rollout_sensitivity(x, U0, dt, params, bias_ned=bias)
        return Prediction(X0=X0, Y0=output_rows(X0[1:]), S=response(Ad, Bd, G))
    n_steps, n_alpha = G.shape[0], G.shape[2]
    KE = inner.K @ inner.selector()
    X0 = np.empty((n_steps + 1, len(State)))
    X0[0] = x
    U = np.empty((n_steps, G.shape[1]))
    W = np.empty_like(G)
    S = np.empty((n_steps, len(Output), n_alpha))
    M = np.zeros((len(State), n_alpha))
    for k in range(n_steps):
        U[k] = inner.control(U0[k], X0[k])
        X0[k + 1], Ad, Bd = rk4_step_sensitivity(X0[k], U[k], dt, params, bias_ned=bias)
        W[k] = G[k] - KE @ M
        M = Ad @ M + Bd @ W[k]
        S[k] = C_OUTPUT @ M
    return Prediction(X0=X0, Y0=output_rows(X0[1:]), S=S, U=U, W=W)
