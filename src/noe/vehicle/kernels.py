"""The compiled dynamics: ẋ = f(x, u), its Jacobian, one RK4 step, one RK4 step with sensitivities.

The one compiled copy of the vehicle model.  The plant (:mod:`noe.sim.plant`),
the MPC's prediction (:mod:`noe.control.prediction_fast`) and the stabilised
nominal (:mod:`noe.control.nominal`) all step the helicopter through these.

* ``f`` and ``jac`` are the equations of :mod:`noe.vehicle.dynamics`
  (``_f_core``, ``_jac_core``) compiled unchanged; ``f.py_func is _f_core``.
* ``rk4_step`` / ``rk4_sens_step`` are the RK4 of :mod:`noe.vehicle.integrate`
  (the pure-Python reference, the tests' oracle) as explicit loops:

      k1 = f(x),  k2 = f(x + h/2 k1),  k3 = f(x + h/2 k2),  k4 = f(x + h k3)
      x⁺ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)

  and for the stacked sensitivity S = ∂x/∂(x₀, u) (12 × 16) the chain rule
  through the same stages, with [A_i | B_i] = jac at stage i:

      K_i = A_i S_i + [0 | B_i],  S_2 = S + h/2 K_1,  S_3 = S + h/2 K_2,  S_4 = S + h K_3
      S⁺ = S + h/6 (K_1 + 2 K_2 + 2 K_3 + K_4)

  Starting from S = [I | 0] a step gives S⁺ = [A_d | B_d], the exact
  derivatives of the discrete map; chained over sub-steps it stays exact.
  ``rk4_jacobian_step`` is that start for the MPC's prediction: K_1 = A_1 [I | 0] + [0 | B_1] is taken
  as J_1 (no product; the same bits) and the stage buffers are the caller's.

Compiled with ``numba.njit(cache=True)`` and without ``fastmath``: every
floating-point operation is done in the order written, as the interpreter does
it, so the state step equals the reference bit for bit (the sensitivity sums
A_i S_i in a different order than numpy's matmul: equal to round-off).

Calling convention (arrays float64): ``x`` (12,) and ``u`` (4,) as in
:class:`~noe.vehicle.State` / :class:`~noe.vehicle.Control`; ``h`` step (s);
``pars`` a :class:`KernelParams` (``HelicopterParams.packed``); ``wind`` a
3-tuple of floats, constant wind in NED (m/s) — ``ZERO_WIND`` for calm air;
``bias`` (last, optional) a 6-tuple of floats, the input disturbance: an acceleration in
NED (m/s²) and an angular acceleration in body axes (rad/s², :mod:`noe.vehicle.dynamics`)
— ``ZERO_BIAS`` (the default) for none, which
leaves every result bit for bit as before the argument existed.  numba compiles
a call without ``bias`` and one with it as two specialisations; the MPC always
passes it (and compiles that one in its constructor).

numba caches compiled code in ``__pycache__`` but does not notice edits to a
*callee*: after changing ``dynamics.py`` or this file, delete the ``*.nbi`` /
``*.nbc`` files of the callers (``noe/control/__pycache__``) too.
"""

from __future__ import annotations

try:
    import numba
except ImportError as exc:  # numba is a declared dependency: say how to get it
    raise ImportError(
        "noe's compiled dynamics kernels need numba, a required dependency that is not installed: "
        "pip install numba"
    ) from exc
import numpy as np

from noe.vehicle.dynamics import ZERO_BIAS, ZERO_WIND, _f_core, _jac_core
from noe.vehicle.params import (
    NU,
    NX,
    NXU,
    U_THP,
    U_THR,
    U_TMR,
    U_TTR,
    X_D,
    X_E,
    X_N,
    X_P,
    X_PHI,
    X_PSI,
    X_Q,
    X_R,
    X_THETA,
    X_U,
    X_V,
    X_W,
    KernelParams,
)

f = numba.njit(cache=True)(_f_core)
"""``f(x, u, pars, wind[, bias])`` → ẋ as a 12-tuple of floats (units of x per second)."""

jac = numba.njit(cache=True)(_jac_core)
"""``jac(x, u, pars, wind, J[, bias])``: writes [∂f/∂x | ∂f/∂u] into J (12 × 16), which must be zero on entry."""


@numba.njit(cache=True)
def rk4_step(x, u, h, pars, wind, out, bias=ZERO_BIAS):
    """Write into ``out`` (12,) the state one RK4 step of ``h`` s after ``x`` under constant ``u``.

    ``out`` may be ``x`` (updated in place)."""
    h2 = 0.5 * h
    h6 = h / 6.0
    k = np.empty((4, NX))  # stage derivatives k1 … k4
    xk = np.empty(NX)  # stage point
    for stage in range(4):
        if stage == 0:
            for i in range(NX):
                xk[i] = x[i]
        else:
            c = h if stage == 3 else h2
            for i in range(NX):
                xk[i] = x[i] + c * k[stage - 1, i]
        fk = f(xk, u, pars, wind, bias)
        for i in range(NX):
            k[stage, i] = fk[i]
    for i in range(NX):
        out[i] = x[i] + h6 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


@numba.njit(cache=True)
def ground_velocity(x):
    """R_bn V (NED, m/s) of state x (Euler 3-2-1) as a 3-tuple: each row's three products summed left
    to right (the rotation of :func:`noe.vehicle.trim.body_to_ned`)."""
    cf, sf = np.cos(x[X_PHI]), np.sin(x[X_PHI])
    ct, st = np.cos(x[X_THETA]), np.sin(x[X_THETA])
    cs, ss = np.cos(x[X_PSI]), np.sin(x[X_PSI])
    u, v, w = x[X_U], x[X_V], x[X_W]
    return (ct * cs * u + (sf * st * cs - cf * ss) * v + (cf * st * cs + sf * ss) * w,
            ct * ss * u + (sf * st * ss + cf * cs) * v + (cf * st * ss - sf * cs) * w,
            -st * u + sf * ct * v + cf * ct * w)


@numba.njit(cache=True)
def _rk4_sens(x, u, h, pars, wind, out, S, bias, from_identity, k, K, xk, Sk, J):
    """The RK4 step with sensitivities (module docstring) on the work buffers k (4, 12), K (4, 12, 16),
    xk (12,), Sk (12, 16), J (12, 16).  ``from_identity``: S = [I | 0] on entry (its values are not read),
    so the first stage's K_1 = A_1 [I | 0] + [0 | B_1] is J_1 itself — the same numbers as the product, bit
    for bit (a sum of J_1's entry and exact zeros) — and S⁺ is written, not added to."""
    h2 = 0.5 * h
    h6 = h / 6.0
    for stage in range(4):
        if stage == 0:
            for i in range(NX):
                xk[i] = x[i]
                if not from_identity:
                    for j in range(NXU):
                        Sk[i, j] = S[i, j]
        else:
            c = h if stage == 3 else h2
            for i in range(NX):
                xk[i] = x[i] + c * k[stage - 1, i]
                if from_identity:
                    for j in range(NXU):
                        Sk[i, j] = c * K[stage - 1, i, j]
                    Sk[i, i] += 1.0
                else:
                    for j in range(NXU):
                        Sk[i, j] = S[i, j] + c * K[stage - 1, i, j]
        fk = f(xk, u, pars, wind, bias)
        for i in range(NX):
            k[stage, i] = fk[i]
        J[:, :] = 0.0
        jac(xk, u, pars, wind, J, bias)
        if stage == 0 and from_identity:
            for i in range(NX):
                for j in range(NXU):
                    K[0, i, j] = J[i, j]
            continue
        # K_i = A_i Sk + [0 | B_i], row by row over the non-zeros of A_i (about half are zero).
        for i in range(NX):
            for j in range(NX):
                K[stage, i, j] = 0.0
            for j in range(NX, NXU):
                K[stage, i, j] = J[i, j]
            for m in range(NX):
                a = J[i, m]
                if a != 0.0:
                    for j in range(NXU):
                        K[stage, i, j] += a * Sk[m, j]
    for i in range(NX):
        out[i] = x[i] + h6 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])
        for j in range(NXU):
            step = h6 * (K[0, i, j] + 2.0 * K[1, i, j] + 2.0 * K[2, i, j] + K[3, i, j])
            if from_identity:
                S[i, j] = (1.0 if i == j else 0.0) + step
            else:
                S[i, j] += step


@numba.njit(cache=True)
def rk4_work():
    """The stage buffers of :func:`rk4_jacobian_step`, allocated once by a caller that steps many times."""
    return np.empty((4, NX)), np.empty((4, NX, NXU)), np.empty(NX), np.empty((NX, NXU)), np.empty((NX, NXU))


@numba.njit(cache=True)
def rk4_sens_step(x, u, h, pars, wind, out, S, bias=ZERO_BIAS):
    """Write into ``out`` (12,) the RK4 step of ``h`` s from ``x`` and advance ``S`` (12 × 16) in place.

    On entry S = ∂x/∂(x₀, u), on return S = ∂out/∂(x₀, u) (see the module
    docstring); pass S = [I | 0] to get [A_d | B_d] of this step.  ``out`` may be ``x``.
    """
    k, K, xk, Sk, J = rk4_work()
    _rk4_sens(x, u, h, pars, wind, out, S, bias, False, k, K, xk, Sk, J)


@numba.njit(cache=True)
def rk4_jacobian_step(x, u, h, pars, wind, out, AB, work, bias=ZERO_BIAS):
    """Write into ``out`` (12,) the RK4 step of ``h`` s from ``x`` and into ``AB`` (12 × 16) its
    [A_d | B_d]: :func:`rk4_sens_step` from S = [I | 0], bit for bit, without the first stage's product
    and on the caller's ``work`` (:func:`rk4_work`).  ``out`` may be ``x``."""
    k, K, xk, Sk, J = work
    _rk4_sens(x, u, h, pars, wind, out, AB, bias, True, k, K, xk, Sk, J)


__all__ = [
    "f", "jac", "rk4_step", "rk4_sens_step", "rk4_jacobian_step", "rk4_work", "KernelParams", "ZERO_BIAS", "ZERO_WIND",
    "NX", "NU", "NXU", "X_U", "X_V", "X_W", "X_P", "X_Q", "X_R", "X_PHI", "X_THETA", "X_PSI",
    "X_N", "X_E", "X_D", "U_TMR", "U_THR", "U_THP", "U_TTR",
]
