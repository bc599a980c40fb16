"""The compiled kernels (noe.vehicle.kernels) equal the pure-Python reference (noe.vehicle.integrate)."""

import importlib
import math
import sys

import numpy as np
import pytest

from noe.vehicle import HelicopterParams, State, kernels, rk4_step, rk4_step_sensitivity

P = HelicopterParams()
WINDS = [None, (3.0, -2.0, 0.5)]


def random_point(rng):
    """A random flyable state/control (|θ| well away from 90°)."""
    x = np.empty(12)
    x[State.U:State.W + 1] = rng.uniform(-30, 30, 3)
    x[State.P:State.R + 1] = rng.uniform(-1.5, 1.5, 3)
    x[State.PHI] = rng.uniform(-1.2, 1.2)
    x[State.THETA] = rng.uniform(-1.2, 1.2)
    x[State.PSI] = rng.uniform(-math.pi, math.pi)
    x[State.N:State.D + 1] = rng.uniform(-1000, 1000, 3)
    u = np.array([rng.uniform(0, 3.5 * P.g), rng.uniform(-0.35, 0.35), rng.uniform(-0.35, 0.35),
                  rng.uniform(-0.5 * P.g, 0.5 * P.g)])
    return x, u


def _wind(w):
    return kernels.ZERO_WIND if w is None else tuple(w)


def _identity_s():
    S = np.zeros((kernels.NX, kernels.NXU))
    S[:, :kernels.NX] = np.eye(kernels.NX)
    return S


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


@pytest.mark.parametrize("wind", WINDS)
@pytest.mark.parametrize("dt", [0.05, 0.5])
def test_compiled_rk4_step_equals_reference(wind, dt):
    rng = np.random.default_rng(11)
    for _ in range(50):
        x, u = random_point(rng)
        out = np.empty(12)
        kernels.rk4_step(x, u, dt, P.packed, _wind(wind), out)
        ref = rk4_step(x, u, dt, P, wind)
        assert _rel(out, ref) < 1e-12
        # Same operations in the same order (no fastmath): in practice the same bits.
        np.testing.assert_array_equal(out, ref)


@pytest.mark.parametrize("wind", WINDS)
@pytest.mark.parametrize("dt", [0.05, 0.5])
def test_compiled_rk4_sens_step_equals_reference(wind, dt):
    rng = np.random.default_rng(12)
    for _ in range(50):
        x, u = random_point(rng)
        out, S = np.empty(12), _identity_s()
        kernels.rk4_sens_step(x, u, dt, P.packed, _wind(wind), out, S)
        x_ref, Ad, Bd = rk4_step_sensitivity(x, u, dt, P, wind)
        np.testing.assert_array_equal(out, x_ref)
        # The Jacobian products are summed in another order than numpy's matmul: round-off only.
        assert _rel(S[:, :12], Ad) < 1e-12
        assert _rel(S[:, 12:], Bd) < 1e-12


@pytest.mark.parametrize("wind", WINDS)
def test_jacobian_step_is_the_sensitivity_step_from_identity_bit_for_bit(wind):
    """The prediction's step (first stage's product skipped, buffers reused) against rk4_sens_step from [I | 0]."""
    rng = np.random.default_rng(15)
    work = kernels.rk4_work()
    for _ in range(50):
        x, u = random_point(rng)
        out, S = np.empty(12), _identity_s()
        kernels.rk4_sens_step(x, u, 0.05, P.packed, _wind(wind), out, S)
        out2, AB = np.empty(12), np.full((12, 16), np.nan)  # AB's entry values are not read
        kernels.rk4_jacobian_step(x, u, 0.05, P.packed, _wind(wind), out2, AB, work)
        np.testing.assert_array_equal(out2, out)
        np.testing.assert_array_equal(AB, S)


def test_compiled_sensitivity_chains_over_sub_steps():
    """Two half steps from [I | 0] give the reference's n_sub = 2 derivatives (S is advanced, not reset)."""
    rng = np.random.default_rng(13)
    x, u = random_point(rng)
    xk, S = x.copy(), _identity_s()
    for _ in range(2):
        kernels.rk4_sens_step(xk, u, 0.025, P.packed, kernels.ZERO_WIND, xk, S)  # out aliases x
    x_ref, Ad, Bd = rk4_step_sensitivity(x, u, 0.05, P, n_sub=2)
    np.testing.assert_array_equal(xk, x_ref)
    assert _rel(S[:, :12], Ad) < 1e-12 and _rel(S[:, 12:], Bd) < 1e-12


def test_rk4_step_in_place():
    rng = np.random.default_rng(14)
    x, u = random_point(rng)
    ref = rk4_step(x, u, 0.05, P)
    kernels.rk4_step(x, u, 0.05, P.packed, kernels.ZERO_WIND, x)
    np.testing.assert_array_equal(x, ref)


def test_index_constants_are_the_state_order():
    assert (kernels.X_N, kernels.X_E, kernels.X_D, kernels.X_PSI) == (State.N, State.E, State.D, State.PSI)
    assert (kernels.NX, kernels.NU, kernels.NXU) == (12, 4, 16)


def test_missing_numba_names_the_fix(monkeypatch):
    """numba is required: without it the kernels refuse to import and say how to install it."""
    monkeypatch.setitem(sys.modules, "numba", None)  # makes `import numba` raise ImportError
    monkeypatch.delitem(sys.modules, "noe.vehicle.kernels")
    with pytest.raises(ImportError, match="pip install numba"):
        importlib.import_module("noe.vehicle.kernels")
