"""RK4 integration, its exact sensitivities, and rollouts."""

import math

import numpy as np
import pytest

from noe.vehicle import (
    N_CONTROL,
    N_STATE,
    Control,
    HelicopterParams,
    State,
    rk4_step,
    rk4_step_sensitivity,
    rollout,
    rollout_sensitivity,
    trim_forward,
    trim_hover,
)

P = HelicopterParams()
DT = 0.05  # 20 Hz


def random_point(rng):
    x = np.empty(N_STATE)
    x[State.U:State.W + 1] = rng.uniform(-25, 25, 3)
    x[State.P:State.R + 1] = rng.uniform(-1.0, 1.0, 3)
    x[State.PHI] = rng.uniform(-1.0, 1.0)
    x[State.THETA] = rng.uniform(-1.0, 1.0)
    x[State.PSI] = rng.uniform(-math.pi, math.pi)
    x[State.N:State.D + 1] = rng.uniform(-500, 500, 3)
    u = np.array([rng.uniform(0, 3.5 * P.g), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3),
                  rng.uniform(-0.5 * P.g, 0.5 * P.g)])
    return x, u


def fd_step(x, u, dt, wind, n_sub, eps=1e-6):
    Ad = np.empty((N_STATE, N_STATE))
    Bd = np.empty((N_STATE, N_CONTROL))
    for j in range(N_STATE):
        e = np.zeros(N_STATE)
        e[j] = eps
        Ad[:, j] = (rk4_step(x + e, u, dt, P, wind, n_sub) - rk4_step(x - e, u, dt, P, wind, n_sub)) / (2 * eps)
    for j in range(N_CONTROL):
        e = np.zeros(N_CONTROL)
        e[j] = eps
        Bd[:, j] = (rk4_step(x, u + e, dt, P, wind, n_sub) - rk4_step(x, u - e, dt, P, wind, n_sub)) / (2 * eps)
    return Ad, Bd


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))


def test_hover_trim_holds_position_for_60s():
    x0, u0 = trim_hover(P)
    n = int(round(60.0 / DT))
    X = rollout(x0, np.tile(u0, (n, 1)), DT, P)
    assert X.shape == (n + 1, N_STATE)
    drift = np.max(np.linalg.norm(X[:, State.N:State.D + 1] - x0[State.N:State.D + 1], axis=1))
    assert drift < 1e-6
    assert np.max(np.abs(X - x0)) < 1e-6


def test_forward_trim_flies_straight_open_loop():
    x0, u0 = trim_forward(15.0, 0.7, P)
    n = 200
    X = rollout(x0, np.tile(u0, (n, 1)), DT, P)
    t = n * DT
    np.testing.assert_allclose(X[-1, State.N], 15.0 * math.cos(0.7) * t, atol=1e-6)
    np.testing.assert_allclose(X[-1, State.E], 15.0 * math.sin(0.7) * t, atol=1e-6)
    np.testing.assert_allclose(X[-1, :State.N], x0[:State.N], atol=1e-9)


def test_rk4_step_matches_rollout_and_substeps():
    rng = np.random.default_rng(11)
    x, u = random_point(rng)
    x1 = rk4_step(x, u, DT, P)
    np.testing.assert_array_equal(rollout(x, u[None, :], DT, P)[1], x1)
    # n_sub=2 is exactly two half steps
    half = rk4_step(rk4_step(x, u, DT / 2, P), u, DT / 2, P)
    np.testing.assert_allclose(rk4_step(x, u, DT, P, n_sub=2), half, rtol=0, atol=1e-12)
    xs, _, _ = rk4_step_sensitivity(x, u, DT, P)
    np.testing.assert_array_equal(xs, x1)


@pytest.mark.parametrize("n_sub", [1, 3])
def test_rk4_sensitivity_matches_finite_differences(n_sub):
    rng = np.random.default_rng(20 + n_sub)
    for i in range(12):
        x, u = random_point(rng)
        wind = rng.uniform(-10, 10, 3) if i % 2 else None
        x1, Ad, Bd = rk4_step_sensitivity(x, u, DT, P, wind, n_sub=n_sub)
        np.testing.assert_allclose(x1, rk4_step(x, u, DT, P, wind, n_sub=n_sub), rtol=0, atol=1e-12)
        Adn, Bdn = fd_step(x, u, DT, wind, n_sub)
        assert rel_err(Ad, Adn) < 1e-6
        assert rel_err(Bd, Bdn) < 1e-6


def test_rk4_sensitivity_is_exact_not_just_approximate():
    """At a large step the RK4 map differs from the flow; the sensitivity must
    still match the map's finite differences (it is the derivative of the map)."""
    rng = np.random.default_rng(5)
    x, u = random_point(rng)
    _, Ad, Bd = rk4_step_sensitivity(x, u, 0.3, P)
    Adn, Bdn = fd_step(x, u, 0.3, None, 1)
    assert rel_err(Ad, Adn) < 1e-6 and rel_err(Bd, Bdn) < 1e-6


def _manoeuvre_controls(u0, n):
    """A smooth, sustained manoeuvre: cyclic and tail deflections from trim."""
    U = np.tile(u0, (n, 1))
    k = np.arange(n)
    U[:, Control.THETA_R] += 0.02 * np.sin(2 * np.pi * k / n)
    U[:, Control.THETA_P] += 0.03 * np.cos(2 * np.pi * k / n)
    U[:, Control.T_TR] += 0.3 * np.sin(4 * np.pi * k / n)
    U[:, Control.T_MR] += 0.5 * np.sin(2 * np.pi * k / n)
    return U


@pytest.mark.parametrize("n_sub", [1, 2])
def test_rollout_sensitivity_composition_is_second_order(n_sub):
    x0, u0 = trim_forward(12.0, 0.4, P)
    N = 60
    U = _manoeuvre_controls(u0, N)
    wind = np.array([2.0, -1.0, 0.0])
    X, Ad, Bd = rollout_sensitivity(x0, U, DT, P, wind, n_sub=n_sub)
    assert X.shape == (N + 1, N_STATE) and Ad.shape == (N, N_STATE, N_STATE)
    assert Bd.shape == (N, N_STATE, N_CONTROL)
    np.testing.assert_allclose(X, rollout(x0, U, DT, P, wind, n_sub=n_sub), rtol=0, atol=1e-12)

    rng = np.random.default_rng(9)
    dU = rng.normal(size=U.shape) * np.array([1.0, 0.02, 0.02, 0.3])
    dX = np.zeros_like(X)
    for k in range(N):
        dX[k + 1] = Ad[k] @ dX[k] + Bd[k] @ dU[k]
    errs = []
    for eps in (1e-2, 5e-3, 2.5e-3):
        Xp = rollout(x0, U + eps * dU, DT, P, wind, n_sub=n_sub)
        errs.append(np.max(np.abs(Xp - (X + eps * dX))))
    # linear term is captured: error is O(ε²), so halving ε divides it by ~4
    for a, b in zip(errs, errs[1:]):
        assert 3.5 < a / b < 4.5, errs
    assert errs[-1] < 1e-2 * np.max(np.abs(2.5e-3 * dX))


def test_rk4_convergence_order_four():
    x0, u0 = trim_forward(10.0, 0.0, P)
    u = u0.copy()
    u[Control.THETA_R] += 0.03
    u[Control.THETA_P] -= 0.04
    u[Control.T_TR] += 0.5
    u[Control.T_MR] *= 1.1
    T = 2.0

    def integrate(dt):
        n = int(round(T / dt))
        return rollout(x0, np.tile(u, (n, 1)), dt, P)[-1]

    ref = integrate(T / 6400)
    errs = [np.max(np.abs(integrate(dt) - ref)) for dt in (0.1, 0.05, 0.025)]
    ratios = [a / b for a, b in zip(errs, errs[1:])]
    for r in ratios:
        assert 13.0 < r < 19.0, (errs, ratios)


def test_bad_arguments():
    x0, u0 = trim_hover(P)
    with pytest.raises(ValueError):
        rk4_step(x0, u0, 0.0, P)
    with pytest.raises(ValueError):
        rk4_step(x0, u0, DT, P, n_sub=0)
    with pytest.raises(ValueError):
        rollout(x0, u0, DT, P)  # U must be 2-D
    with pytest.raises(ValueError):
        rk4_step(x0[:6], u0, DT, P)
