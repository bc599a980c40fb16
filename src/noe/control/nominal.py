"""The nominal control sequence the MPC linearises about.

Thesis §4.3.1: the nominal controls U₀ are the previous plan shifted by N_U
steps ("shifted").  The nominal trajectory is then the open-loop rollout of
that plan from the current state — and this airframe's attitude is a double
integrator (the thrust line passes through the hub above the CG, so tilting
the body makes no restoring moment).  When the last update had to move far
(a heading change, a reference jump), the tail of that plan rolled out
open-loop tips the vehicle over within the 10 s horizon, the linearisation
about it is meaningless, and the next QP makes it worse: the loop diverges.

"stabilised": the same shifted plan is rolled out under a body-state
feedback toward trimmed level flight,

    U₀'_k = clip(U₀_k − K (z_k − z_trim)),   z = [p, q, r, φ],

and U₀' (the controls that rollout actually used) becomes the nominal.  The
MPC still optimises free perturbations δU = G α about it and the plant still
receives U₀' + G α open-loop, so nothing else changes; only the point of
linearisation is a trajectory that stays flyable over the whole horizon.
Where the vehicle already flies trimmed and level the feedback is zero and
U₀' = U₀.  K is the discrete LQR gain of the body subsystem linearised at
level trim at the nominal speed (position and heading do not enter the body
dynamics, so one gain serves every heading).
"""

from __future__ import annotations

import numba
import numpy as np
import scipy.linalg

from noe.vehicle import HelicopterParams, State, rk4_step_sensitivity
from noe.vehicle.kernels import ZERO_BIAS, ZERO_WIND, rk4_step

NOMINAL_FORMS = ("shifted", "stabilised", "trim")
"""shifted: thesis §4.3.1; stabilised: this module; trim: trim commands (the pre-stabilised MPC's c = 0)."""
BODY = np.array([State.P, State.Q, State.R, State.PHI])
"""Body states the nominal feedback acts on: rates and bank.  Pitch, speed, sideslip and
heading are left to the plan, so climbs, turns and target pointing are not fought."""

# LQR weights of the nominal feedback: attitude and rates held firmly, velocities
# loosely, cyclic expensive so the feedback levels the body rather than flying it.
BODY_Q = np.diag([10.0, 10.0, 10.0, 1e4])
BODY_R = np.diag([1.0, 100.0, 100.0, 1.0])


def body_feedback_gain(x_trim: np.ndarray, u_trim: np.ndarray, dt: float, params: HelicopterParams) -> np.ndarray:
    """K (4 × 4): discrete LQR gain of the body subsystem (BODY) about the trim (x_trim, u_trim)."""
    _, Ad, Bd = rk4_step_sensitivity(x_trim, u_trim, dt, params)
    A = Ad[np.ix_(BODY, BODY)]
    B = Bd[BODY, :]
    P = scipy.linalg.solve_discrete_are(A, B, BODY_Q, BODY_R)
    return np.linalg.solve(BODY_R + B.T @ P @ B, B.T @ P @ A)


@numba.njit(cache=True)
def _stabilised_rollout(x0, U0, K, z_trim, body, u_min, u_max, h, pars, wind, U_out, bias=ZERO_BIAS):
    """Fill U_out with the controls of the RK4 rollout of U0 under u = clip(U0_k − K(z − z_trim))
    (``bias``: the model's input-disturbance acceleration, NED m/s²)."""
    x = x0.copy()
    for k in range(U0.shape[0]):
        for c in range(U0.shape[1]):
            acc = U0[k, c]
            for j in range(body.shape[0]):
                acc -= K[c, j] * (x[body[j]] - z_trim[j])
            U_out[k, c] = min(max(acc, u_min[c]), u_max[c])
        rk4_step(x, U_out[k], h, pars, wind, x, bias)


class StabilisedNominal:
    """Turns the shifted plan into a nominal that stays flyable (see the module docstring)."""

    def __init__(self, x_trim: np.ndarray, u_trim: np.ndarray, dt: float, params: HelicopterParams):
        self.K = body_feedback_gain(x_trim, u_trim, dt, params)
        self.z_trim = np.asarray(x_trim, dtype=float)[BODY].copy()
        self.dt = float(dt)
        self.pars = params.packed
        self.u_min, self.u_max = params.u_min, params.u_max

    def __call__(self, x: np.ndarray, U0: np.ndarray, bias=ZERO_BIAS) -> np.ndarray:
        """U₀' for the current state ``x`` (a new array); ``bias`` the model's input-disturbance
        acceleration (3 floats, NED, m/s²)."""
        out = np.empty_like(U0, dtype=float)
        _stabilised_rollout(np.asarray(x, dtype=float), np.ascontiguousarray(U0, dtype=float), self.K,
                            self.z_trim, BODY.astype(np.int64), self.u_min, self.u_max, self.dt, self.pars,
                            ZERO_WIND, out, tuple(float(b) for b in bias))
        return out
