"""LQR tracking (thesis §4.1): Hamiltonian Riccati vs SciPy, co-state vs the discrete optimum, a flight."""

import math

import numpy as np
import pytest
import scipy.linalg

from noe.control import MPCConfig
from noe.control.lqr import (
    CostateIntegrator,
    LQRTracker,
    helicopter_model,
    longitudinal_model,
    lqr,
    riccati_hamiltonian,
    track,
    zoh,
)
from noe.errors import ConfigError
from noe.guidance import StraightLineReference
from noe.sim import Route, run_closed_loop
from noe.sim.status import RunStatus
from noe.terrain import SineHills
from noe.vehicle import HelicopterParams

PARAMS = HelicopterParams()
QY = np.diag([1.0, 1.0, 10.0, 10.0])
R = np.diag([0.1, 0.01, 0.01, 0.1])


@pytest.mark.parametrize("speed", [0.0, 5.14, 10.0, 20.0])
def test_hamiltonian_riccati_matches_scipy_on_the_full_helicopter(speed):
    m = helicopter_model(speed, 0.4, PARAMS)
    Q = m.C.T @ QY @ m.C
    P = riccati_hamiltonian(m.A, m.B, Q, R)
    P_ref = scipy.linalg.solve_continuous_are(m.A, m.B, Q, R)
    np.testing.assert_allclose(P, P_ref, rtol=1e-8, atol=1e-8 * np.abs(P_ref).max())
    # and it is the stabilising solution
    assert np.linalg.eigvals(lqr(m.A, m.B, Q, R).A_cl).real.max() < 0


def test_hamiltonian_riccati_matches_scipy_on_the_longitudinal_model():
    m = longitudinal_model(10.0, PARAMS)
    Q = m.C.T @ np.diag([1.0, 0.0, 10.0]) @ m.C
    Rl = np.diag([0.1, 0.01])
    P = riccati_hamiltonian(m.A, m.B, Q, Rl)
    np.testing.assert_allclose(P, scipy.linalg.solve_continuous_are(m.A, m.B, Q, Rl), rtol=1e-8, atol=1e-9)


def test_longitudinal_model_is_the_exact_submatrix_of_the_full_linearisation():
    full, lon = helicopter_model(10.0, 0.0, PARAMS), longitudinal_model(10.0, PARAMS)
    # ḣ = −ḋ: the altitude row is minus the down row
    assert lon.A[-1, 3] == pytest.approx(-full.A[11, 7])
    assert lon.B[0, 0] == pytest.approx(full.B[0, 0])


def test_undetectable_weights_are_refused_with_a_reason():
    m = helicopter_model(10.0, 0.0, PARAMS)
    with pytest.raises(ConfigError, match="imaginary axis|singular"):
        riccati_hamiltonian(m.A, m.B, np.zeros((12, 12)), R)


def finite_horizon_first_control(Ad, Bd, Qd, Rd, x_ref, x0):
    """u₀ of the unconstrained finite-horizon MPC  min Σ_{k=0}^{N−1} (x_{k+1} − r_{k+1})ᵀQd(…) + u_kᵀRd u_k.

    Solved exactly by the backward (discrete) Riccati recursion with its
    affine term, V_k(x) = xᵀP_k x + 2 s_kᵀ x — the condensed QP's optimum
    without forming the N·n-sized Θ.
    """
    N = len(x_ref) - 1
    W = x_ref @ Qd.T
    P, s = Qd.copy(), -W[N]
    for k in range(N - 1, -1, -1):
        G = np.linalg.solve(Rd + Bd.T @ P @ Bd, Bd.T)
        if k == 0:
            return -G @ (P @ Ad @ x0 + s)
        AP = Ad.T @ P
        P, s = AP @ Ad - AP @ Bd @ G @ P @ Ad + Qd, Ad.T @ s - AP @ Bd @ G @ s - W[k]


@pytest.mark.parametrize("model", ["full", "longitudinal"])
def test_long_horizon_mpc_approaches_lqr_tracking_first_order_in_dt(model):
    """u(0) = −R⁻¹Bᵀ(P x₀ + q(0)) vs the unconstrained 40 s finite-horizon MPC with ZOH controls.

    The MPC minimises Σ dt·[(x − x_ref)ᵀQ(x − x_ref) + uᵀRu], the Riemann sum
    of the LQR cost, so the two agree up to O(dt) (ZOH and quadrature) plus
    the horizon truncation (slowest relevant pole decays as e^{−40 λ},
    negligible for this reference).  Tolerance at dt = 0.01 s: 2 % (full model, measured 1.6 %),
    3 % (longitudinal, measured 2.6 %); and the gap must halve with dt — a wrong co-state
    (e.g. eq. 34 as printed, with 2PBR⁻¹Bᵀ) fails both by far.
    """
    if model == "full":
        m, Qy, Rm, h = helicopter_model(10.0, 0.0, PARAMS), QY, R, 2
    else:
        m, Qy, Rm, h = longitudinal_model(10.0, PARAMS), np.diag([0.0, 0.0, 10.0]), np.diag([0.1, 0.01]), 2
    Q = m.C.T @ Qy @ m.C
    gain = lqr(m.A, m.B, Q, Rm)
    gaps = []
    for dt in (0.01, 0.005):
        t = np.arange(int(round(40.0 / dt)) + 1) * dt
        y_ref = np.zeros((len(t), m.C.shape[0]))
        y_ref[:, h] = 3.0 * np.sin(0.4 * t) + 2.0 * (t > 5)  # altitude: hills and a 2 m step
        x_ref = y_ref @ m.C
        x0 = np.zeros(m.A.shape[0])
        x0[0] = 0.5
        u_lqr = gain.control(x0, CostateIntegrator(gain, dt)(x_ref)[0])
        Ad, Bd = zoh(m.A, m.B, dt)
        u_mpc = finite_horizon_first_control(Ad, Bd, Q * dt, Rm * dt, x_ref, x0)
        gaps.append(np.linalg.norm(u_lqr - u_mpc) / np.linalg.norm(u_mpc))
    tol = 0.02 if model == "full" else 0.03
    assert gaps[0] < tol, gaps
    assert 1.7 < gaps[0] / gaps[1] < 2.3, gaps


def test_linear_tracking_follows_an_altitude_profile():
    """The §4.1.2 example on the linear model: an altitude profile known in advance is tracked."""
    m = longitudinal_model(10.0, PARAMS)
    gain = lqr(m.A, m.B, m.C.T @ np.diag([0.0, 0.0, 10.0]) @ m.C, np.diag([0.1, 0.01]))  # altitude only, as Fig. 4-1
    dt = 0.05
    t = np.arange(0, 60, dt)
    h_ref = 20.0 * np.sin(2 * math.pi * t / 30.0)
    x_ref = np.column_stack([np.zeros((len(t), 2)), np.zeros(len(t)), np.zeros(len(t)), h_ref])
    X, _ = track(gain, np.zeros(5), x_ref, dt)
    assert np.max(np.abs(X[200:, 4] - h_ref[200:])) < 0.5


def test_tracker_flies_the_nonlinear_helicopter_over_gentle_hills():
    terrain = SineHills([(3.0, 400.0)])  # ±3 m hills, at most 2.7° of flight-path angle
    route = Route((0.0, 0.0), (600.0, 0.0), 10.0)
    ctrl = LQRTracker(PARAMS, 10.0, 0.0, MPCConfig())
    line = StraightLineReference(terrain, route.goal_ne, route.speed_mps, route.agl_m)  # the thesis' reference
    result = run_closed_loop(terrain, route, controller=ctrl, reference=line)
    assert result.status is RunStatus.REACHED_GOAL, result.message
    assert result.summary["agl_error_max_abs_m"] < 3.0
