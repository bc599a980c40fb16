"""The inner stabilising loop (SAS) the pre-stabilised MPC predicts with and flies with.

Why: this airframe's attitude is a double integrator (the thrust line passes
through the hub above the CG: tilting the body makes no restoring moment).  An
MPC that predicts open-loop and applies its plan open-loop for 0.5 s loses the
vehicle when a large manoeuvre's plan tail tips it over inside the horizon:
the linearisation about that tail is garbage (docs/architecture.md).  The
closed-loop ("pre-stabilised") paradigm of Rossiter and Kouvaritakis
(Rossiter, *Model-Based Predictive Control*, 2003, ch. 6: u = −Kx + c with the
MPC optimising c) and Wang's Laguerre MPC with prescribed stability (Wang,
*Model Predictive Control System Design and Implementation Using MATLAB*, 2009,
ch. 4) put a stabilising feedback under the optimiser; the thesis lists an
inner loop as future work.  Here:

    u_k = v_k − K (z(x_k) − z*),      z = x[Z_STATES] (the body rates),

applied at every control step to the *measured* state (in the plant loop) and
to the predicted state (in the prediction), where v is the MPC's command
(the decision variable is δv = Φ α) and z* the trim values of z.  K is the
discrete LQR gain of the body subsystem about trim at the route's speed.

Linearised, with A_k, B_k the RK4 sensitivities of the open-loop step:

    δu_k = G_k α − K E M_k α = W_k α,     M_{k+1} = A_k M_k + B_k W_k,

(E selects z from x), so the closed loop's response is propagated exactly as
the open-loop one with A_k − B_k K E, and the *applied* controls' response W_k
is what the cost and the control bounds act on.

Which states (Z_STATES) and weights: the body rates [p, q, r] — rate damping,
the classic helicopter SAS.  The rotational dynamics are a closed subsystem
(ω̇ depends on ω and the controls only), and damping them turns the attitude's
double integrator into a single one: a command offset now sets an attitude
*rate* that dies out, not an acceleration, so a plan's tail no longer tips the
vehicle over.  Attitude feedback as well ([p, q, r, φ, θ], weights 1e2–1e4)
was measured worse on the turn grid (15/20 flat-terrain turns reached against
20/20 with rates only, both with the route reference and the flyable-step
check of BasisMPC): it fights the bank every turn needs, so the commands carry
large standing offsets whose shifted tails mislead the next linearisation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from noe.vehicle import HelicopterParams, State, rk4_step_sensitivity

Z_STATES = np.array([State.P, State.Q, State.R], dtype=np.int64)
"""States the inner loop feeds back: the body rates."""
Z_Q = np.diag([10.0, 10.0, 10.0])
"""LQR state weights on [p, q, r] (rad/s)⁻²."""
Z_R = np.diag([1.0, 100.0, 100.0, 1.0])
"""LQR control weights on [T_MR, θ_R, θ_P, T_TR]: cyclic expensive, so the loop levels the body
rather than flying it (the same weights as the stabilised nominal, noe.control.nominal)."""


@dataclass(frozen=True)
class InnerLoop:
    """u = v − K (x[z_index] − z_trim): gain K (4 × n_z), fed-back state indices, their trim values."""

    K: np.ndarray
    z_index: np.ndarray
    z_trim: np.ndarray

    @classmethod
    def design(cls, x_trim: np.ndarray, u_trim: np.ndarray, dt: float, params: HelicopterParams,
               z_index: np.ndarray | None = None, Q: np.ndarray | None = None,
               R: np.ndarray | None = None) -> "InnerLoop":
        """Discrete LQR on the body subsystem linearised (exact RK4 sensitivities) about trim
        (default states and weights: Z_STATES, Z_Q, Z_R)."""
        z_index = Z_STATES if z_index is None else z_index
        Q = Z_Q if Q is None else Q
        R = Z_R if R is None else R
        _, Ad, Bd = rk4_step_sensitivity(x_trim, u_trim, dt, params)
        A = Ad[np.ix_(z_index, z_index)]
        B = Bd[z_index, :]
        P = scipy.linalg.solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        return cls(K=K, z_index=np.asarray(z_index, dtype=np.int64),
                   z_trim=np.asarray(x_trim, dtype=float)[z_index].copy())

    def control(self, v: np.ndarray, x: np.ndarray) -> np.ndarray:
        """The unclipped control for command v (4,) at state x (12,)."""
        return v - self.K @ (x[self.z_index] - self.z_trim)

    def selector(self) -> np.ndarray:
        """E (n_z × 12): z = E x."""
        E = np.zeros((len(self.z_index), len(State)))
        E[np.arange(len(self.z_index)), self.z_index] = 1.0
        return E
