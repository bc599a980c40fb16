"""LQR tracking (thesis §4.1): steady-state Riccati solution plus a co-state over a known reference.

Continuous time, as the thesis derives it (eqs. 30–44), because that is the
spec and because the continuous Riccati solution does not depend on the
control period: the controller is re-evaluated every control step (N_U = 1),
and at 20 Hz the zero-order hold is far faster than the closed-loop poles
(the fastest LQR pole here is a few rad/s, the hold adds ≈ dt/2 = 25 ms of
delay).

For ẋ = A x + B u and the cost ∫ (x − x_ref)ᵀ Q (x − x_ref) + uᵀ R u dt:

    u(t) = −R⁻¹ Bᵀ (P x(t) + q(t))                                  (eq. 30)
    0 = Aᵀ P + P A + Q − P B R⁻¹ Bᵀ P                               (eq. 36)
    −q̇(t) = (A − B R⁻¹ Bᵀ P)ᵀ q(t) − Q x_ref(t)                     (eq. 34)

P comes from the stable eigenvectors of the Hamiltonian H = [[A, −BR⁻¹Bᵀ],
[−Q, −Aᵀ]]: with [X₁₁; Y₂₁] spanning them, P = Y₂₁ X₁₁⁻¹ (eqs. 38–44).
The co-state is integrated backwards from the horizon end, where the thesis'
condition q̇(T_F) = 0 (eq. 35) gives q(T_F) = (A_clᵀ)⁻¹ Q x_ref(T_F), exactly
over each control period with the reference held constant across it (the
mean of its two end samples).

Note: the thesis' printed eq. 34 has ``2 P B R⁻¹ Bᵀ``; collecting the terms of
its eq. 32 correctly (V = xᵀPx + 2qᵀx + r) gives one, as above — the factor
2 would make q inconsistent with the optimum (checked against the discrete
finite-horizon optimum in tests/control/test_lqr.py).

On the helicopter the model is the linearisation of ``noe.vehicle`` about
trimmed straight flight (one linearisation, as the thesis' LQR): the state
is the deviation δx = x − x̄(t) from the trim trajectory x̄(t) (positions
advancing at the trim velocity), and the cost Q = Cᵀ Q_y C weighs the
tracked outputs [n, e, h, ψ] as the MPC does.

Known limit (measured, not fixed): with the MPC's weights Q_y = (1, 1, 10, 10),
R = (0.1, 0.01, 0.01, 0.1) the closed loop about level trim keeps a lightly
damped pitch/surge pair (≈ −0.15 ± 3.1j rad/s, ζ ≈ 0.05).  On the nonlinear
helicopter it holds in descents (−5°, −20° ramps, the Mt. Adams descent) but
grows into divergence in sustained climbs (+2° within 35 s, +5° within 6 s)
that move the vehicle away from the single linearisation point.  Gain
scheduling on the climb angle, or weight on pitch rate, would be the fix; the
thesis' LQR is a single linearisation and so is this one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from noe.control.interface import OpenLoopCommands, UpdateInfo, UpdateStatus
from noe.control.mpc import MPCConfig
from noe.control.prediction import C_OUTPUT
from noe.errors import ConfigError
from noe.guidance.reference import Output, ReferenceHorizon
from noe.units import wrap_angle
from noe.vehicle import Control, HelicopterParams, State, jacobians, trim_forward


def _check_lq(A, B, Q, R):
    A, B, Q, R = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (A, B, Q, R))
    n, m = B.shape
    for name, M, shape in (("A", A, (n, n)), ("Q", Q, (n, n)), ("R", R, (m, m))):
        if M.shape != shape:
            raise ConfigError(f"{name} must be {shape[0]}×{shape[1]} for B of shape {B.shape}, got {M.shape}")
    return A, B, Q, R


def hamiltonian(A, B, Q, R) -> np.ndarray:
    """H = [[A, −B R⁻¹ Bᵀ], [−Q, −Aᵀ]] (thesis eq. 38)."""
    A, B, Q, R = _check_lq(A, B, Q, R)
    S = B @ np.linalg.solve(R, B.T)
    return np.block([[A, -S], [-Q, -A.T]])


def riccati_hamiltonian(A, B, Q, R) -> np.ndarray:
    """Steady-state P = Y₂₁ X₁₁⁻¹ from the stable eigenvectors of the Hamiltonian (eqs. 38–44).

    Raises ConfigError when H has eigenvalues on the imaginary axis (the
    system is not stabilisable/detectable with these weights) or X₁₁ is
    singular.
    """
    A, B, Q, R = _check_lq(A, B, Q, R)
    n = A.shape[0]
    w, V = np.linalg.eig(hamiltonian(A, B, Q, R))
    scale = max(1.0, float(np.max(np.abs(w))))
    if np.any(np.abs(w.real) < 1e-9 * scale):
        raise ConfigError("the Hamiltonian has eigenvalues on the imaginary axis: (A, B) is not stabilisable "
                          "or (Q, A) not detectable with these weights")
    stable = np.argsort(w.real)[:n]  # exactly n have negative real part (H is Hamiltonian)
    X11, Y21 = V[:n, stable], V[n:, stable]
    if np.linalg.cond(X11) > 1e12:
        raise ConfigError(f"X₁₁ is singular (condition {np.linalg.cond(X11):.2g}): no stabilising Riccati solution")
    P = np.linalg.solve(X11.T, Y21.T).T  # Y21 X11⁻¹
    P = P.real
    return 0.5 * (P + P.T)


@dataclass(frozen=True)
class LQRGain:
    """Steady-state LQR data for one linear model."""

    A: np.ndarray
    B: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    P: np.ndarray

    @property
    def K(self) -> np.ndarray:
        """State feedback gain R⁻¹ Bᵀ P (u = −K x − R⁻¹Bᵀ q)."""
        return np.linalg.solve(self.R, self.B.T @ self.P)

    @property
    def A_cl(self) -> np.ndarray:
        """Closed-loop matrix A − B K."""
        return self.A - self.B @ self.K

    def control(self, x: np.ndarray, q: np.ndarray) -> np.ndarray:
        """u = −R⁻¹ Bᵀ (P x + q) (eq. 30)."""
        return -np.linalg.solve(self.R, self.B.T @ (self.P @ x + q))


def lqr(A, B, Q, R) -> LQRGain:
    """Steady-state LQR for ẋ = Ax + Bu via the Hamiltonian (thesis eqs. 38–44)."""
    A, B, Q, R = _check_lq(A, B, Q, R)
    return LQRGain(A, B, Q, R, riccati_hamiltonian(A, B, Q, R))


class CostateIntegrator:
    """Backward co-state −q̇ = A_clᵀ q − Q x_ref(t) (eq. 34), exact per period for a held reference.

    With τ = T − t, dq/dτ = A_clᵀ q − w and w = Q x_ref constant over one
    period: q(t_k) = Φ q(t_{k+1}) − Γ w_k, Φ = e^{A_clᵀ dt}, Γ = ∫₀^dt e^{A_clᵀ s} ds.
    """

    def __init__(self, gain: LQRGain, dt: float):
        n = gain.A.shape[0]
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n] = gain.A_cl.T
        M[:n, n:] = np.eye(n)
        E = scipy.linalg.expm(M * dt)
        self.Phi, self.Gamma = E[:n, :n], E[:n, n:]
        self.Q = gain.Q
        self.terminal = np.linalg.inv(gain.A_cl.T)  # q(T) = (A_clᵀ)⁻¹ Q x_ref(T): q̇(T_F) = 0 (eq. 35)

    def __call__(self, x_ref: np.ndarray) -> np.ndarray:
        """q at the samples k = 0 … N of the reference x_ref (N + 1, n)."""
        w = x_ref @ self.Q.T
        q = np.empty_like(w)
        q[-1] = self.terminal @ w[-1]
        w_mid = 0.5 * (w[1:] + w[:-1])
        for k in range(len(w) - 2, -1, -1):
            q[k] = self.Phi @ q[k + 1] - self.Gamma @ w_mid[k]
        return q


def track(gain: LQRGain, x0: np.ndarray, x_ref: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Fly the linear model with the LQR tracker over a reference known in advance (thesis §4.1.2).

    Returns the states (N + 1, n) and controls (N, m); the plant is the
    exact zero-order-hold discretisation of (A, B), the control is eq. 30 at
    each sample.
    """
    n, m = gain.B.shape
    q = CostateIntegrator(gain, dt)(x_ref)
    Ad, Bd = zoh(gain.A, gain.B, dt)
    X = np.empty((len(x_ref), n))
    U = np.empty((len(x_ref) - 1, m))
    X[0] = x0
    for k in range(len(x_ref) - 1):
        U[k] = gain.control(X[k], q[k])
        X[k + 1] = Ad @ X[k] + Bd @ U[k]
    return X, U


def zoh(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Ad, Bd) of ẋ = Ax + Bu."""
    n, m = B.shape
    M = np.zeros((n + m, n + m))
    M[:n, :n], M[:n, n:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:n, :n], E[:n, n:]


# ---------------------------------------------------------------- helicopter models

LONGITUDINAL_STATES = (State.U, State.W, State.Q, State.THETA, State.D)
LONGITUDINAL_CONTROLS = (Control.T_MR, Control.THETA_P)


@dataclass(frozen=True)
class LinearModel:
    """ẋ ≈ f(x̄, ū) + A (x − x̄) + B (u − ū) about a trim (x̄, ū); ``C`` picks the tracked outputs."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    x_trim: np.ndarray
    u_trim: np.ndarray


def helicopter_model(speed_mps: float, heading_rad: float, params: HelicopterParams) -> LinearModel:
    """The full 12-state linearisation at trimmed straight level flight; C: [n, e, h, ψ]."""
    x_trim, u_trim = trim_forward(speed_mps, heading_rad, params)
    A, B = jacobians(x_trim, u_trim, params)
    return LinearModel(A, B, C_OUTPUT.copy(), np.asarray(x_trim, float), np.asarray(u_trim, float))


def longitudinal_model(speed_mps: float, params: HelicopterParams) -> LinearModel:
    """The simplified longitudinal model of §4.1.2, derived from ``noe.vehicle``'s Jacobians.

    The thesis names its states velocity, pitch angle and altitude,
    linearised about the nominal velocity and pitch.  Here the pitch angle
    is driven by the pitch rate and the vertical body velocity carries the
    altitude, so the smallest exact subsystem of the trimmed level-flight
    Jacobian that holds the thesis' three states is x = [u, w, q, θ, h]
    (forward and vertical body velocity, pitch rate, pitch, altitude h = −d)
    with controls [T_MR, θ_P]: at level, wings-level trim with v = p = r = 0
    these rows and columns decouple exactly from the lateral ones.
    C picks [u, θ, h], the thesis' states.
    """
    full = helicopter_model(speed_mps, 0.0, params)
    s, c = list(LONGITUDINAL_STATES), list(LONGITUDINAL_CONTROLS)
    A = full.A[np.ix_(s, s)].copy()
    B = full.B[np.ix_(s, c)].copy()
    # h = −d: flip the sign of the last state's row and column.
    A[-1, :] *= -1.0
    A[:, -1] *= -1.0
    B[-1, :] *= -1.0
    C = np.zeros((3, 5))
    C[0, 0] = C[1, 3] = C[2, 4] = 1.0
    x_trim = full.x_trim[s].copy()
    x_trim[-1] = -x_trim[-1]
    return LinearModel(A, B, C, x_trim, full.u_trim[c].copy())


# ---------------------------------------------------------------- closed-loop controller


class LQRTracker(OpenLoopCommands):
    """LQR tracking as a closed-loop controller (:class:`noe.control.interface.Controller`).

    ``step(x, ref) -> (controls (1, 4), UpdateInfo)``: the deviation from the
    trim trajectory through the current position, the co-state over the
    reference horizon (redrawn at every step, like the MPC's), and eq. 30.
    It has no constraints: the controls are clipped to the actuator limits,
    and the floor is only observed by the simulation (a ground collision
    ends the run).  Horizon, dt and the Q/R weights are taken from ``like``
    (an MPCConfig, so that LQR and MPC are compared on one cost); it is
    updated every control step (N_U = 1, full state feedback).
    """

    update_steps = 1

    def __init__(self, params: HelicopterParams, speed_mps: float, heading_rad: float,
                 like: MPCConfig | None = None):
        like = like or MPCConfig()
        self.dt, self.horizon_s = like.dt, like.horizon_s
        self.q_weights, self.r_weights = tuple(like.q_weights), tuple(like.r_weights)
        self.params = params
        self.n_steps = like.n_steps
        self.model = helicopter_model(speed_mps, heading_rad, params)
        Qy = np.diag(np.asarray(self.q_weights, float))
        self.gain = lqr(self.model.A, self.model.B, self.model.C.T @ Qy @ self.model.C,
                        np.diag(np.asarray(self.r_weights, float)))
        self.costate = CostateIntegrator(self.gain, self.dt)
        self.v_trim_ned = np.array([speed_mps * math.cos(heading_rad), speed_mps * math.sin(heading_rad), 0.0])
        self.u_min, self.u_max = params.u_min, params.u_max

    def reset(self) -> None:
        """Stateless between steps: nothing to forget."""

    def floor(self, ground_m: float, ref: ReferenceHorizon, j: int) -> float:
        """No floor is enforced: the one in force is the terrain itself (m MSL)."""
        return ground_m

    def step(self, x: np.ndarray, ref: ReferenceHorizon, extra=None) -> tuple[np.ndarray, UpdateInfo]:
        t0 = time.perf_counter()
        x = np.asarray(x, float)
        N, dt, m = self.n_steps, self.dt, self.model
        t = np.arange(N + 1) * dt
        x_bar0 = m.x_trim.copy()
        x_bar0[[State.N, State.E, State.D]] = x[[State.N, State.E, State.D]]
        # Reference outputs relative to the trim trajectory through the current position.
        y_bar = np.empty((N + 1, 4))
        y_bar[:, Output.N] = x_bar0[State.N] + self.v_trim_ned[0] * t
        y_bar[:, Output.E] = x_bar0[State.E] + self.v_trim_ned[1] * t
        y_bar[:, Output.H] = -x_bar0[State.D] - self.v_trim_ned[2] * t
        y_bar[:, Output.PSI] = m.x_trim[State.PSI]
        dy_ref = ref.outputs() - y_bar
        dy_ref[:, Output.PSI] = wrap_angle(dy_ref[:, Output.PSI])
        dx_ref = dy_ref @ m.C  # C has orthonormal rows: a state whose outputs are dy_ref (others 0)
        q = self.costate(dx_ref)
        dx = x - x_bar0
        dx[State.PSI] = wrap_angle(dx[State.PSI])
        u = m.u_trim + self.gain.control(dx, q[0])
        u = np.clip(u, self.u_min, self.u_max)
        info = UpdateInfo(status=UpdateStatus.FEEDBACK, iteration_time_s=time.perf_counter() - t0)
        info.cost = float(dx @ self.gain.P @ dx + 2.0 * q[0] @ dx)  # x-dependent part of J*
        return u[None, :], info


__all__ = [
    "CostateIntegrator",
    "LinearModel",
    "LQRGain",
    "LQRTracker",
    "hamiltonian",
    "helicopter_model",
    "longitudinal_model",
    "lqr",
    "riccati_hamiltonian",
    "track",
    "zoh",
]
