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

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from noe.vehicle import HelicopterParams, State, rk4_step_sensitivity

Z_STATES = np.array([State.P, State.Q, State.R], dtype=np.int64)
"""States the inner loop feeds back: the body rates."""
Z_Q = np.diag([10.0, 10.0, 10.0])
"""LQR state weights on [p, q, r] (rad/s)⁻²."""
Z_R = np.diag([1.0, 100.0, 100.0, 10.0])
"""LQR control weights on [T_MR, θ_R, θ_P, T_TR]: cyclic expensive, so the loop levels the body
rather than flying it (as the stabilised nominal's, noe.control.nominal.BODY_R), and the tail rotor
10 (the nominal's 1) so the yaw-rate loop survives the actuators it flies through.  The yaw channel
is r⁺ = r + b T_TR (b = −0.333 rad/s per m/s² over 50 ms): weight 1 gave K_r = −1.91, a loop gain of
0.64 per step, whose closed loop behind the world presets' actuators (one period of delay, a 0.069 s
lag) has damping ζ = 0.07 — nearly undamped, and with the tail rotor's rate limit (9.8 m/s² per s) a
growing yaw oscillation into saturation and a spin.  Weight 10: K_r = −0.85, ζ = 0.43 there
(:func:`rate_loop_damping`; 4: ζ = 0.26, 20: 0.59); the reliability campaign's divergences 16 → 4
(docs/campaigns.md)."""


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


def rate_loop_damping(b: float, k: float, dt: float, lag_s: float, delay_steps: int = 1) -> tuple[float, float]:
    """(largest closed-loop pole modulus, its damping ratio ζ) of one rate channel of the inner loop behind
    an actuator the model does not have: z⁺ = z + b ū, the command −k z reaching the actuator after
    ``delay_steps`` control periods of ``dt`` s and a first-order lag of ``lag_s`` s (0: none) whose output
    ū is averaged over the period (zero-order hold into the lag; exact for the linear lag).

    State [z, the delayed commands (delay_steps), the lag's output]: with a = e^(−dt/τ) the lag's output
    over a period starting at y with input c is c + (y − c) e^(−t/τ), so y⁺ = a y + (1 − a) c and its mean is
    f c + (1 − f) y with f = 1 − (τ/dt)(1 − a).  ζ = −Re s / |s| of s = ln(z)/dt (1 for a real positive pole).
    With no lag and one period of delay the characteristic polynomial is z² − z + b k (|z| = √(b k) when
    complex)."""
    d = int(delay_steps)
    if d < 1:
        raise ValueError(f"delay_steps must be >= 1, got {delay_steps}")
    a = math.exp(-dt / lag_s) if lag_s > 0.0 else 0.0
    f = 1.0 - (lag_s / dt) * (1.0 - a) if lag_s > 0.0 else 1.0
    n = 1 + d + 1
    M = np.zeros((n, n))  # [z, c_1 … c_d (c_d the oldest), y]
    M[0, 0] = 1.0
    M[0, d] += b * f  # the oldest command acts this period through the lag's mean
    M[0, n - 1] += b * (1.0 - f)
    M[1, 0] = -k  # the command of this step enters the delay line
    for i in range(2, d + 1):
        M[i, i - 1] = 1.0
    M[n - 1, d] = 1.0 - a
    M[n - 1, n - 1] = a
    ev = np.linalg.eigvals(M)
    z = complex(ev[np.argmax(np.abs(ev))])
    if abs(z) == 0.0:
        return 0.0, 1.0
    s = complex(np.log(z)) / dt
    return abs(z), (-s.real / abs(s) if abs(s) > 0.0 else 1.0)
