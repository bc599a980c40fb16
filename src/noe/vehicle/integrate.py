"""Fixed-step RK4 integration of the helicopter and its exact sensitivities.

The control is held constant over a step (zero-order hold).  A step of
length ``dt`` may be split into ``n_sub`` equal RK4 sub-steps; the
sensitivities are then chained through all sub-steps, so they are always the
exact derivatives of the discrete map that :func:`rk4_step` computes.

RK4 (one sub-step of length h, control u fixed):
    k1 = f(x),  k2 = f(x + h/2 k1),  k3 = f(x + h/2 k2),  k4 = f(x + h k3)
    x⁺ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)
Sensitivities: with S = ∂x/∂(x0, u) (12×16, stacked) and the stage
Jacobian [A_i | B_i] = ∂f/∂(x, u) at stage i,
    K_i = A_i S_i + [0 | B_i],  S_2 = S + h/2 K_1, ...,  S⁺ = S + h/6 (K_1 + 2K_2 + 2K_3 + K_4)
This is done as one 12×16 @ 16×16 product per stage with the augmented
sensitivity [[S], [0 I]].

This module is the pure-Python reference (the tests' oracle): one RK4 loop,
:func:`_rk4_ref`, with or without the sensitivity.  The compiled twins that
the plant, the prediction and the nominal fly are in :mod:`noe.vehicle.kernels`
(the state step is bit-identical; the sensitivity agrees to round-off).
"""

from __future__ import annotations

import numpy as np

from noe.vehicle.dynamics import ZERO_BIAS, _as_list, _bias_tuple, _f_core, _jac_core, _wind_tuple
from noe.vehicle.params import N_CONTROL, N_STATE, NX, NXU, HelicopterParams


def _check_step(dt, n_sub):
    dt = float(dt)
    if not (dt > 0.0 and np.isfinite(dt)):
        raise ValueError(f"dt must be a positive finite time step (s), got {dt!r}")
    if isinstance(n_sub, bool) or int(n_sub) != n_sub or n_sub < 1:
        raise ValueError(f"n_sub must be a positive integer, got {n_sub!r}")
    return dt, int(n_sub)


def _rk4_ref(xs, us, h, pars, wind, Saug=None, Jbuf=None, bias=ZERO_BIAS):
    """One RK4 sub-step of ``h`` s on the state list ``xs`` (returns the new list).

    With ``Saug`` (16×16; rows 12: are [0 I] and stay so) also advance the
    augmented sensitivity in place (``Jbuf`` 12×16 is work space): stage i
    evaluates f and its Jacobian at x + c_i·h·k_{i−1} with the sensitivity
    S + c_i·h·K_{i−1} (c = 0, ½, ½, 1), the chain rule through the same
    stages, so (Ad, Bd) is the exact derivative of the discrete step.  ``bias``: the
    input-disturbance acceleration (NED, m/s², :func:`noe.vehicle.dynamics._f_core`)."""
    ks, Ks = [], []
    x_stage, S_stage = xs, Saug
    for c in (0.5, 0.5, 1.0, None):
        k = _f_core(x_stage, us, pars, wind, bias)
        ks.append(k)
        if Saug is not None:
            Jbuf.fill(0.0)
            _jac_core(x_stage, us, pars, wind, Jbuf, bias)
            K = Jbuf @ S_stage
            Ks.append(K)
        if c is not None:
            x_stage = [a + c * h * b for a, b in zip(xs, k)]
            if Saug is not None:
                S_stage = Saug.copy()
                S_stage[:NX] += c * h * K
    h6 = h / 6.0
    if Saug is not None:
        Saug[:NX] += h6 * (Ks[0] + 2.0 * Ks[1] + 2.0 * Ks[2] + Ks[3])
    return [a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(xs, *ks)]


def rk4_step(x, u, dt, params: HelicopterParams, wind_ned=None, n_sub: int = 1, bias_ned=None) -> np.ndarray:
    """State after ``dt`` seconds of constant control ``u``, by ``n_sub`` RK4 sub-steps. Shape (12,).
    ``bias_ned``: input-disturbance acceleration (NED, m/s²), default none (as every function here)."""
    dt, n_sub = _check_step(dt, n_sub)
    xs = _as_list(x, NX, "x")
    us = _as_list(u, N_CONTROL, "u")
    pars = params.packed
    wind = _wind_tuple(wind_ned)
    bias = _bias_tuple(bias_ned)
    h = dt / n_sub
    for _ in range(n_sub):
        xs = _rk4_ref(xs, us, h, pars, wind, bias=bias)
    return np.array(xs)


def _fresh_saug():
    S = np.zeros((NXU, NXU))
    np.fill_diagonal(S, 1.0)
    return S


def rk4_step_sensitivity(x, u, dt, params: HelicopterParams, wind_ned=None,
                         n_sub: int = 1, bias_ned=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(x_next (12,), Ad (12×12), Bd (12×4))``: the RK4 step and its exact
    derivatives ``Ad = ∂x_next/∂x``, ``Bd = ∂x_next/∂u`` (u held over the step)."""
    dt, n_sub = _check_step(dt, n_sub)
    xs = _as_list(x, NX, "x")
    us = _as_list(u, N_CONTROL, "u")
    pars = params.packed
    wind = _wind_tuple(wind_ned)
    bias = _bias_tuple(bias_ned)
    h = dt / n_sub
    Saug = _fresh_saug()
    Jbuf = np.zeros((NX, NXU))
    for _ in range(n_sub):
        xs = _rk4_ref(xs, us, h, pars, wind, Saug, Jbuf, bias)
    return np.array(xs), Saug[:NX, :NX].copy(), Saug[:NX, NX:].copy()


def _check_rollout(x0, U):
    x0 = np.asarray(x0, dtype=float)
    U = np.asarray(U, dtype=float)
    if x0.shape != (N_STATE,):
        raise ValueError(f"x0 must have shape ({N_STATE},), got {x0.shape}")
    if U.ndim != 2 or U.shape[1] != N_CONTROL:
        raise ValueError(f"U must have shape (N, {N_CONTROL}), got {U.shape}")
    return x0, U


def rollout(x0, U, dt, params: HelicopterParams, wind_ned=None, n_sub: int = 1, bias_ned=None) -> np.ndarray:
    """Trajectory ``X`` ((N+1)×12) from ``x0`` under controls ``U`` (N×4), each held for ``dt`` s.
    ``X[0] = x0``, ``X[k+1] = rk4_step(X[k], U[k], dt)``."""
    dt, n_sub = _check_step(dt, n_sub)
    x0, U = _check_rollout(x0, U)
    pars = params.packed
    wind = _wind_tuple(wind_ned)
    bias = _bias_tuple(bias_ned)
    h = dt / n_sub
    xs = x0.tolist()
    rows = [xs]
    for us in U.tolist():
        for _ in range(n_sub):
            xs = _rk4_ref(xs, us, h, pars, wind, bias=bias)
        rows.append(xs)
    return np.array(rows)


def rollout_sensitivity(x0, U, dt, params: HelicopterParams, wind_ned=None, n_sub: int = 1, bias_ned=None
                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(X ((N+1)×12), Ad (N×12×12), Bd (N×12×4))``: the rollout and the exact
    per-step derivatives ``Ad[k] = ∂X[k+1]/∂X[k]``, ``Bd[k] = ∂X[k+1]/∂U[k]``.

    Perturbations propagate as ``δX[k+1] = Ad[k] δX[k] + Bd[k] δU[k]``.
    """
    dt, n_sub = _check_step(dt, n_sub)
    x0, U = _check_rollout(x0, U)
    N = U.shape[0]
    pars = params.packed
    wind = _wind_tuple(wind_ned)
    bias = _bias_tuple(bias_ned)
    h = dt / n_sub
    X = np.empty((N + 1, N_STATE))
    Ad = np.empty((N, N_STATE, N_STATE))
    Bd = np.empty((N, N_STATE, N_CONTROL))
    Jbuf = np.zeros((NX, NXU))
    xs = x0.tolist()
    X[0] = x0
    for k, us in enumerate(U.tolist()):
        Saug = _fresh_saug()
        for _ in range(n_sub):
            xs = _rk4_ref(xs, us, h, pars, wind, Saug, Jbuf, bias)
        X[k + 1] = xs
        Ad[k] = Saug[:NX, :NX]
        Bd[k] = Saug[:NX, NX:]
    return X, Ad, Bd
