"""Dynamics, parameters and sign conventions of the generic helicopter."""

import dataclasses
import math

import numpy as np
import pytest

from noe.errors import ConfigError
from noe.vehicle import (
    N_CONTROL,
    N_STATE,
    Control,
    HelicopterParams,
    KernelParams,
    State,
    dynamics,
    jacobians,
    trim_hover,
)

P = HelicopterParams()


def random_point(rng):
    """A random but flyable state/control (|θ| well away from 90°)."""
    x = np.empty(N_STATE)
    x[State.U:State.W + 1] = rng.uniform(-30, 30, 3)
    x[State.P:State.R + 1] = rng.uniform(-1.5, 1.5, 3)
    x[State.PHI] = rng.uniform(-1.2, 1.2)
    x[State.THETA] = rng.uniform(-1.2, 1.2)
    x[State.PSI] = rng.uniform(-math.pi, math.pi)
    x[State.N:State.D + 1] = rng.uniform(-1000, 1000, 3)
    u = np.empty(N_CONTROL)
    u[Control.T_MR] = rng.uniform(0, 3.5 * P.g)
    u[Control.THETA_R] = rng.uniform(-0.35, 0.35)
    u[Control.THETA_P] = rng.uniform(-0.35, 0.35)
    u[Control.T_TR] = rng.uniform(-0.5 * P.g, 0.5 * P.g)
    return x, u


def fd_jacobians(x, u, wind, eps=1e-6):
    A = np.empty((N_STATE, N_STATE))
    B = np.empty((N_STATE, N_CONTROL))
    for j in range(N_STATE):
        e = np.zeros(N_STATE)
        e[j] = eps
        A[:, j] = (dynamics(x + e, u, P, wind) - dynamics(x - e, u, P, wind)) / (2 * eps)
    for j in range(N_CONTROL):
        e = np.zeros(N_CONTROL)
        e[j] = eps
        B[:, j] = (dynamics(x, u + e, P, wind) - dynamics(x, u - e, P, wind)) / (2 * eps)
    return A, B


def rel_err(a, b):
    return np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b)))


def test_indices_and_shapes():
    assert N_STATE == 12 and N_CONTROL == 4
    assert [s.name for s in State] == ["U", "V", "W", "P", "Q", "R", "PHI", "THETA", "PSI",
                                       "N", "E", "D"]
    assert [c.name for c in Control] == ["T_MR", "THETA_R", "THETA_P", "T_TR"]
    x, u = trim_hover(P)
    assert dynamics(x, u, P).shape == (N_STATE,)
    A, B = jacobians(x, u, P)
    assert A.shape == (N_STATE, N_STATE) and B.shape == (N_STATE, N_CONTROL)


@pytest.mark.parametrize("use_wind", [False, True])
def test_jacobians_match_finite_differences(use_wind):
    rng = np.random.default_rng(1 + use_wind)
    for _ in range(40):
        x, u = random_point(rng)
        wind = rng.uniform(-15, 15, 3) if use_wind else None
        A, B = jacobians(x, u, P, wind)
        An, Bn = fd_jacobians(x, u, wind)
        assert rel_err(A, An) < 1e-6, np.unravel_index(np.argmax(np.abs(A - An)), A.shape)
        assert rel_err(B, Bn) < 1e-6


def test_jacobian_at_zero_airspeed_is_finite():
    x, u = trim_hover(P)
    A, _ = jacobians(x, u, P)
    assert np.all(np.isfinite(A))
    # Drag is quadratic: no linear damping at zero airspeed.
    assert np.all(A[State.U:State.W + 1, State.U:State.W + 1] == 0.0)


def test_dynamics_matches_vector_form():
    """The scalar kernel equals the textbook vector expression (rotation matrices, cross products)."""
    rng = np.random.default_rng(7)
    J = np.diag([P.Jxx, P.Jyy, P.Jzz])
    r_mr = np.array([0.0, 0.0, -P.h_R])
    r_tr = np.array([-P.l_T, 0.0, 0.0])
    for _ in range(20):
        x, u = random_point(rng)
        wind = rng.uniform(-10, 10, 3)
        V, w = x[State.U:State.W + 1], x[State.P:State.R + 1]
        phi, th, psi = x[State.PHI], x[State.THETA], x[State.PSI]
        Rx = np.array([[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]])
        Ry = np.array([[math.cos(th), 0, math.sin(th)], [0, 1, 0], [-math.sin(th), 0, math.cos(th)]])
        Rz = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
        R = Rz @ Ry @ Rx
        T, tR, tP, Ttr = u
        Fm = T * np.array([math.cos(tR) * math.sin(tP), math.sin(tR), -math.cos(tR) * math.cos(tP)])
        Ft = np.array([0.0, Ttr, 0.0])
        Va = V - R.T @ wind
        Vdot = -np.cross(w, V) + R.T @ [0, 0, P.g] + Fm + Ft - P.k_D * np.linalg.norm(Va) * Va
        M = np.cross(r_mr, Fm) + np.cross(r_tr, Ft)
        wdot = np.linalg.solve(J, M - np.cross(w, J @ w))
        p, q, r = w
        eul = [p + (q * math.sin(phi) + r * math.cos(phi)) * math.tan(th),
               q * math.cos(phi) - r * math.sin(phi),
               (q * math.sin(phi) + r * math.cos(phi)) / math.cos(th)]
        expect = np.concatenate([Vdot, wdot, eul, R @ V])
        np.testing.assert_allclose(dynamics(x, u, P, wind), expect, rtol=1e-12, atol=1e-12)


def test_free_fall_level():
    x = np.zeros(N_STATE)
    xdot = dynamics(x, np.zeros(N_CONTROL), P)
    expect = np.zeros(N_STATE)
    expect[State.W] = P.g
    np.testing.assert_array_equal(xdot, expect)


def test_drag_opposes_airspeed_and_wind_is_relative():
    x = np.zeros(N_STATE)
    x[State.U] = 20.0
    u = np.array([P.g, 0, 0, 0])
    assert dynamics(x, u, P)[State.U] == pytest.approx(-P.k_D * 400.0)
    # Moving with the wind: no drag.
    assert dynamics(x, u, P, wind_ned=[20.0, 0, 0])[State.U] == pytest.approx(0.0, abs=1e-14)


# --- sign conventions, from hover -------------------------------------------
def _from_hover(**ctrl):
    x, u = trim_hover(P)
    for name, val in ctrl.items():
        u[Control[name]] = val
    return x, u, dynamics(x, u, P)


def test_positive_pitch_cyclic_accelerates_forward_and_pitches_nose_down():
    x, u, xd = _from_hover(THETA_P=math.radians(5))
    assert xd[State.U] > 0
    assert xd[State.Q] < 0  # nose down
    assert xd[State.P] == 0 and xd[State.R] == 0
    # Integrated: pitch attitude goes negative, northward speed builds (ψ = 0).
    from noe.vehicle import rollout
    X = rollout(x, np.tile(u, (10, 1)), 0.05, P)
    assert X[-1, State.THETA] < 0 and X[-1, State.U] > 0


def test_positive_roll_cyclic_rolls_right_and_accelerates_right():
    x, u, xd = _from_hover(THETA_R=math.radians(5))
    assert xd[State.V] > 0
    assert xd[State.P] > 0  # right wing down
    assert xd[State.Q] == 0 and xd[State.R] == 0
    from noe.vehicle import rollout
    X = rollout(x, np.tile(u, (10, 1)), 0.05, P)
    assert X[-1, State.PHI] > 0 and X[-1, State.E] > 0


def test_positive_tail_thrust_yaws_nose_left():
    x, u, xd = _from_hover(T_TR=1.0)
    assert xd[State.R] < 0  # nose left
    assert xd[State.V] > 0  # the tail rotor also pushes right
    assert xd[State.P] == 0 and xd[State.Q] == 0
    from noe.vehicle import rollout
    X = rollout(x, np.tile(u, (10, 1)), 0.05, P)
    assert X[-1, State.PSI] < 0


def test_more_thrust_climbs():
    _, _, xd = _from_hover(T_MR=1.2 * P.g)
    assert xd[State.W] < 0  # accelerating up (z down)


# --- parameters --------------------------------------------------------------
def test_default_params_and_limits():
    assert P.g == 9.80665
    assert (P.Jxx, P.Jyy, P.Jzz, P.h_R, P.l_T, P.k_D) == (0.15, 0.50, 0.45, 0.5, 3.0, 0.0025)
    np.testing.assert_allclose(P.u_min, [0.0, -math.radians(20), -math.radians(20), -0.5 * P.g])
    np.testing.assert_allclose(P.u_max, [3.5 * P.g, math.radians(20), math.radians(20), 0.5 * P.g])
    P.u_min[0] = 99.0  # a fresh array each time: cannot corrupt the parameters
    assert P.u_min[0] == 0.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        P.g = 1.0  # frozen


@pytest.mark.parametrize("kw", [
    {"Jxx": 0.0}, {"Jyy": -1.0}, {"Jzz": float("nan")}, {"g": -9.8}, {"h_R": 0.0},
    {"l_T": -3.0}, {"k_D": -0.1}, {"thrust_max_g": 0.0}, {"cyclic_max": 20.0},
    {"tail_thrust_max_g": -0.5}, {"Jxx": 2.0}, {"g": "9.8"}, {"Jxx": True}, {"k_D": float("inf")},
])
def test_params_reject_bad_values(kw):
    with pytest.raises(ConfigError) as e:
        HelicopterParams(**kw)
    assert next(iter(kw)) in str(e.value) or "inertias" in str(e.value)


def test_params_accept_valid_variant():
    p = HelicopterParams(k_D=0.0, Jxx=0.2)
    assert p.packed == (9.80665, 0.2, 0.5, 0.45, 0.5, 3.0, 0.0, 0.0)


def test_params_pack_as_named_kernel_params():
    p = HelicopterParams(h_R=0.7)
    assert isinstance(p.packed, KernelParams)
    assert p.packed.h_R == 0.7 and p.packed.g == p.g and p.packed.k_D == p.k_D
    assert KernelParams._fields == ("g", "Jxx", "Jyy", "Jzz", "h_R", "l_T", "k_D", "k_w")


def test_heave_damping_scales_the_thrust_and_its_jacobian_matches_central_differences():
    """k_w > 0: the rotor force is that of T·(1 + k_w·w_air) — a 5 m/s climb at k_w = 0.0456 s/m acts as
    0.772 T (closed form: f with k_w equals f without it at the scaled thrust) — and the analytic Jacobian,
    wind and attitude terms included, matches central differences (h = 1e-6) to 1e-7 relative on 100 random
    states (measured 1.7e-10); k_w = 0 is the thesis' vehicle to the bit."""
    from noe.vehicle.dynamics import ZERO_WIND
    from noe.vehicle.kernels import f, jac

    heave, plain = HelicopterParams(k_w=0.0456), HelicopterParams()
    x = np.zeros(12)
    x[0], x[2] = 10.0, -5.0  # 10 m/s forward, 5 m/s climb (body w < 0), level
    u = np.array([12.0, 0.05, -0.1, 0.3])
    scaled = u.copy()
    scaled[0] *= 1.0 - 0.0456 * 5.0
    np.testing.assert_allclose(f(x, u, heave.packed, ZERO_WIND), f(x, scaled, plain.packed, ZERO_WIND), rtol=1e-13)
    assert np.array_equal(f(x, u, plain.packed, ZERO_WIND), f(x, u, HelicopterParams(k_w=0.0).packed, ZERO_WIND))
    rng = np.random.default_rng(7)
    worst = 0.0
    for trial in range(100):
        x = rng.normal(size=12) * [8, 3, 4, 0.5, 0.5, 0.5, 0.4, 0.4, 2, 100, 100, 50]
        u = np.array([rng.uniform(2, 30), rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-3, 3)])
        wind = tuple(rng.normal(size=3) * 5) if trial % 2 else ZERO_WIND
        J = np.zeros((12, 16))
        jac(x, u, heave.packed, wind, J)
        num = np.zeros((12, 16))
        for k in range(16):
            d = np.zeros(16)
            d[k] = 1e-6
            num[:, k] = (np.array(f(x + d[:12], u + d[12:], heave.packed, wind))
                         - np.array(f(x - d[:12], u - d[12:], heave.packed, wind))) / 2e-6
        worst = max(worst, float(np.max(np.abs(J - num)) / max(1.0, np.max(np.abs(num)))))
    assert worst < 1e-7, worst


def test_a_truth_rotor_replaces_the_models_heave_term():
    """A TruthPlant with RotorAero (which has its own k_w) does not count the model's heave damping again."""
    from noe.world.truth import RotorAero, TruthPlant

    plant = TruthPlant(HelicopterParams(k_w=0.0456), 0.05, rotor=RotorAero())
    assert plant.params.k_w == 0.0
    assert TruthPlant(HelicopterParams(k_w=0.0456), 0.05).params.k_w == 0.0456  # no rotor: the model's vehicle


def test_compiled_f_and_jac_equal_the_interpreted_equations():
    """noe.vehicle.kernels compiles the equations of noe.vehicle.dynamics unchanged."""
    from noe.vehicle import kernels
    from noe.vehicle.dynamics import _f_core, _jac_core
    assert kernels.f.py_func is _f_core and kernels.jac.py_func is _jac_core
    rng = np.random.default_rng(3)
    for wind in (kernels.ZERO_WIND, (1.0, -2.0, 0.5)):
        x, u = random_point(rng)
        np.testing.assert_allclose(np.array(kernels.f(x, u, P.packed, wind)), dynamics(x, u, P, wind),
                                   rtol=1e-14, atol=1e-12)
        Jn = np.zeros((12, 16))
        kernels.jac(x, u, P.packed, wind, Jn)
        A, B = jacobians(x, u, P, wind)
        np.testing.assert_allclose(Jn, np.hstack([A, B]), rtol=1e-14, atol=1e-12)
