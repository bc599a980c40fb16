"""The pre-stabilised prediction (noe.control.inner_loop): exact linearisation, compiled = reference,
and the property it exists for: a plan's tail no longer tips the nominal over."""

from __future__ import annotations

import math

import numpy as np
import pytest

from noe.control import BasisMPC, BasisSpec, MPCConfig
from noe.control.basis import basis_matrix
from noe.control.inner_loop import InnerLoop, rate_loop_damping
from noe.control.prediction import predict
from noe.control.prediction_fast import FastPredictor, max_tilt_inner
from noe.vehicle import HelicopterParams, State, trim_forward

P = HelicopterParams()
DT, N = 0.05, 201


def _setup(seed=1, speed=10.0):
    x, u = trim_forward(speed, 0.3, P)
    x, u = np.array(x), np.array(u)
    inner = InnerLoop.design(x, u, DT, P)
    phi = basis_matrix(BasisSpec("laguerre", 5, 0.97), N, DT)
    G = np.zeros((N, 4, 20))
    for c in range(4):
        G[:, c, c * 5:(c + 1) * 5] = phi
    rng = np.random.default_rng(seed)
    x0 = x + rng.normal(0.0, 0.05, 12)
    V0 = np.tile(u, (N, 1)) + rng.normal(0.0, 0.01, (N, 4))
    return inner, G, x0, V0, rng


def test_the_gain_stabilises_the_rate_subsystem():
    x, u = (np.array(a) for a in trim_forward(10.0, 0.0, P))
    inner = InnerLoop.design(x, u, DT, P)
    from noe.vehicle import rk4_step_sensitivity

    _, Ad, Bd = rk4_step_sensitivity(x, u, DT, P)
    z = inner.z_index
    closed = Ad[np.ix_(z, z)] - Bd[z, :] @ inner.K
    open_radius = max(abs(np.linalg.eigvals(Ad[np.ix_(z, z)])))
    assert max(abs(np.linalg.eigvals(closed))) < 0.99 <= open_radius  # the bare rates do not decay


def test_rate_loop_damping_closed_forms():
    """No lag, one period of delay: the poles of z² − z + b k — complex of modulus √(b k) for b k > 1/4, two
    real positive ones (ζ = 1) below.  A lag adds phase, so the pole moves outward; a second period of
    delay more so."""
    r, zeta = rate_loop_damping(-0.3333, -1.908, 0.05, 0.0)
    assert r == pytest.approx(math.sqrt(0.3333 * 1.908), rel=1e-9)
    disc = complex(1 - 4 * 0.3333 * 1.908) ** 0.5
    s = np.log((1 + disc) / 2) / 0.05
    assert zeta == pytest.approx(-s.real / abs(s), rel=1e-9)
    r_small, zeta_small = rate_loop_damping(-0.3333, -0.3, 0.05, 0.0)  # b k = 0.1 < 1/4: real roots
    assert r_small == pytest.approx((1 + math.sqrt(1 - 4 * 0.3333 * 0.3)) / 2, rel=1e-9) and zeta_small == 1.0
    r_lag, _ = rate_loop_damping(-0.3333, -1.908, 0.05, 0.069)
    r_two, _ = rate_loop_damping(-0.3333, -1.908, 0.05, 0.069, delay_steps=2)
    assert r < r_lag < r_two


def test_the_yaw_loop_is_damped_behind_the_presets_actuators():
    """The yaw channel of the designed gain, behind the world presets' tail rotor (its inflow lag and one
    control period of delay): ζ ≥ 0.4 with the tail-rotor weight 10, where weight 1 (before) left 0.07 —
    nearly undamped, which the rate limit turned into a spin (noe.control.inner_loop.Z_R)."""
    from noe.control.inner_loop import Z_R
    from noe.world.truth import PRESET_DELAY_PERIODS, preset_actuators

    lag = preset_actuators(DT)["actuator_tau_s"][3]
    x, u = (np.array(a) for a in trim_forward(15.0, 0.0, P))
    from noe.vehicle import rk4_step_sensitivity

    _, _, Bd = rk4_step_sensitivity(x, u, DT, P)
    b = float(Bd[State.R, 3])
    for weight, lo, hi in ((Z_R[3, 3], 0.4, 1.0), (1.0, 0.0, 0.1)):
        R = Z_R.copy()
        R[3, 3] = weight
        k = float(InnerLoop.design(x, u, DT, P, R=R).K[3, 2])
        _, zeta = rate_loop_damping(b, k, DT, lag, PRESET_DELAY_PERIODS)
        assert lo <= zeta <= hi, (weight, zeta)


def test_compiled_closed_loop_prediction_equals_the_reference():
    inner, G, x0, V0, _ = _setup()
    ref = predict(x0, V0, G, DT, P, inner=inner)
    fast = FastPredictor(G, DT, P).predict(x0, V0, inner=inner)
    for name in ("X0", "Y0", "S", "U", "W"):
        a, b = getattr(ref, name), getattr(fast, name)
        assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(a))), name


def test_response_is_the_first_order_change_of_outputs_and_applied_controls():
    """Y(α) − Y₀ − Sα and U(α) − U₀ − Wα shrink as |α|² (second order), checked at two step sizes."""
    inner, G, x0, V0, rng = _setup(seed=2)
    base = predict(x0, V0, G, DT, P, inner=inner)
    direction = rng.normal(0.0, 1.0, 20)
    errors = []
    for size in (0.02, 0.01):
        a = size * direction
        moved = predict(x0, V0 + np.einsum("kcj,j->kc", G, a), G, DT, P, inner=inner)
        errors.append((np.max(np.abs(moved.Y0 - base.Y0 - base.S @ a)), np.max(np.abs(moved.U - base.U - base.W @ a))))
    for (y2, u2), (y1, u1) in zip(errors[:1], errors[1:]):
        assert 3.0 < y2 / y1 < 5.0 and 3.0 < u2 / u1 < 5.0  # halving α quarters the error


def test_a_perturbed_plan_tips_the_open_loop_nominal_over_but_not_the_damped_one():
    inner, G, x0, V0, _ = _setup(seed=1)
    open_loop = predict(x0, V0, G, DT, P)
    damped = predict(x0, V0, G, DT, P, inner=inner)
    tilt = lambda X: np.degrees(np.max(np.abs(X[:, [State.PHI, State.THETA]])))  # noqa: E731
    assert tilt(open_loop.X0) > 60.0 and tilt(damped.X0) < 10.0
    worst = max_tilt_inner(x0, V0, DT, P.packed, (0.0, 0.0, 0.0), inner.K, inner.z_index, inner.z_trim,
                           P.u_min, P.u_max)
    assert math.degrees(worst) == pytest.approx(tilt(damped.X0), abs=0.5)  # same rollout, saturation aside


def test_actuate_adds_the_feedback_on_the_measured_state():
    from noe.terrain import Flat

    x, u = (np.array(a) for a in trim_forward(10.0, 0.0, P))
    mpc = BasisMPC(P, Flat(0.0), u, MPCConfig(inner_loop="sas"), x_trim=x)
    commands = np.tile(u, (10, 1))
    assert np.array_equal(mpc.actuate(0, x, commands), u)  # at trim the feedback is zero
    rolling = x.copy()
    rolling[State.P] = 0.2
    expected = np.clip(u - mpc.inner.K @ (rolling[mpc.inner.z_index] - mpc.inner.z_trim), P.u_min, P.u_max)
    assert np.allclose(mpc.actuate(3, rolling, commands), expected) and not np.allclose(expected, u)
    assert MPCConfig(inner_loop="off").inner_loop == "off"
    with pytest.raises(Exception, match="stabilised"):
        MPCConfig(inner_loop="sas", nominal="stabilised")
