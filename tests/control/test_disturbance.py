"""Offset-free tracking (noe.control.disturbance): the input-disturbance term of the vehicle equations,
its Jacobian, bit-for-bit zero bias, the estimator, and closed-form closed-loop cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from noe.control import BasisMPC, BasisSpec, MPCConfig
from noe.control.basis import basis_matrix
from noe.control.disturbance import GAIN, LIMIT_MPS2, DisturbanceEstimator
from noe.control.inner_loop import InnerLoop
from noe.control.mpc import THESIS_FORM
from noe.control.prediction import predict
from noe.control.prediction_fast import FastPredictor, max_tilt_inner
from noe.errors import ConfigError
from noe.sim import Route, initial_state, run_closed_loop
from noe.sim.metrics import cross_track
from noe.terrain import Flat
from noe.vehicle import (
    HelicopterParams,
    State,
    dynamics,
    jacobians,
    kernels,
    rk4_step_sensitivity,
    trim_forward,
    velocity_ned,
)
from noe.vehicle.trim import body_to_ned
from noe.world import TruthPlant

P = HelicopterParams()
DT = 0.05
G0 = 9.80665
BIAS = (0.4, -0.7, 1.3)  # NED, m/s²
BIAS6 = BIAS + (0.0, 0.0, 0.0)  # as the compiled kernels take it (the angular part zero)
MOMENT = (0.8, -0.5, 0.3)  # body, rad/s²


def _state(seed=0):
    """A generic state: banked, pitched, turning, with sideslip."""
    x, u = trim_forward(12.0, 0.4, P)
    rng = np.random.default_rng(seed)
    x = np.array(x) + rng.normal(0.0, 0.1, 12)
    x[State.PHI], x[State.THETA] = 0.35, -0.2
    return x, np.array(u) + rng.normal(0.0, 0.02, 4)


# ------------------------------------------------------------------ the bias term and its Jacobian

def test_bias_adds_the_ned_acceleration_and_nothing_else():
    x, u = _state()
    for wind in (None, (3.0, -2.0, 0.5)):
        f0 = dynamics(x, u, P, wind_ned=wind)
        f1 = dynamics(x, u, P, wind_ned=wind, bias_ned=BIAS)
        R = body_to_ned(x[State.PHI], x[State.THETA], x[State.PSI])
        np.testing.assert_allclose(R @ (f1[:3] - f0[:3]), BIAS, rtol=0, atol=1e-13)  # ẍ_ned gains d exactly
        np.testing.assert_array_equal(f1[3:], f0[3:])  # rates, attitude, position rates untouched


def test_moment_bias_adds_the_angular_acceleration_and_nothing_else():
    """The last three bias entries are an angular acceleration in body axes: ω̇ gains m (to round-off
    of one addition), every other derivative and the whole Jacobian are untouched (m is constant)."""
    x, u = _state(2)
    wind = (3.0, -2.0, 0.5)
    f0 = dynamics(x, u, P, wind_ned=wind)
    f1 = dynamics(x, u, P, wind_ned=wind, bias_ned=(0.0, 0.0, 0.0) + MOMENT)
    np.testing.assert_allclose(f1[3:6] - f0[3:6], MOMENT, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(np.delete(f1, [3, 4, 5]), np.delete(f0, [3, 4, 5]))
    A0, B0 = jacobians(x, u, P, wind_ned=wind)
    A1, B1 = jacobians(x, u, P, wind_ned=wind, bias_ned=(0.0, 0.0, 0.0) + MOMENT)
    np.testing.assert_array_equal(A1, A0)
    np.testing.assert_array_equal(B1, B0)
    # a 3-vector is the NED acceleration alone: the same as the 6-vector with a zero moment
    np.testing.assert_array_equal(dynamics(x, u, P, bias_ned=BIAS), dynamics(x, u, P, bias_ned=BIAS6))


def test_bias_jacobian_matches_finite_differences():
    x, u = _state(1)
    wind = (3.0, -2.0, 0.5)
    A, B = jacobians(x, u, P, wind_ned=wind, bias_ned=BIAS)
    A0, B0 = jacobians(x, u, P, wind_ned=wind)
    eps = 1e-6
    A_fd = np.empty((12, 12))
    for j in range(12):
        e = np.zeros(12)
        e[j] = eps
        A_fd[:, j] = (dynamics(x + e, u, P, wind, BIAS) - dynamics(x - e, u, P, wind, BIAS)) / (2 * eps)
    np.testing.assert_allclose(A, A_fd, rtol=0, atol=1e-7)
    # the bias term's own derivatives: attitude columns of the velocity rows only, and not zero
    dA = A - A0
    assert np.all(dA[:, [k for k in range(12) if k not in (State.PHI, State.THETA, State.PSI)]] == 0.0)
    assert np.all(dA[3:] == 0.0) and np.max(np.abs(dA[:3])) > 0.1
    np.testing.assert_array_equal(B, B0)  # the bias does not depend on the controls
    # and the compiled copy agrees with the reference
    J = np.zeros((12, 16))
    kernels.jac(x, u, P.packed, wind, J, BIAS)
    np.testing.assert_allclose(J[:, :12], A, rtol=0, atol=1e-13)


def test_discrete_sensitivities_with_bias_match_finite_differences():
    x, u = _state(2)
    _, Ad, _ = rk4_step_sensitivity(x, u, DT, P, bias_ned=BIAS)
    from noe.vehicle import rk4_step

    eps = 1e-6
    for j in (State.PHI, State.THETA, State.PSI):
        e = np.zeros(12)
        e[j] = eps
        col = (rk4_step(x + e, u, DT, P, bias_ned=BIAS) - rk4_step(x - e, u, DT, P, bias_ned=BIAS)) / (2 * eps)
        np.testing.assert_allclose(Ad[:, j], col, rtol=0, atol=1e-8)


def test_compiled_kernels_with_bias_equal_the_reference():
    x, u = _state(3)
    from noe.vehicle import rk4_step

    out = np.empty(12)
    kernels.rk4_step(x, u, DT, P.packed, kernels.ZERO_WIND, out, BIAS6)
    np.testing.assert_array_equal(out, rk4_step(x, u, DT, P, bias_ned=BIAS))  # the state step: bit for bit


# ------------------------------------------------------------------ zero bias: bit for bit

def test_zero_bias_changes_no_bit_of_the_equations_or_the_steps():
    x, u = _state(4)
    wind = (3.0, -2.0, 0.5)
    for zero in ((0.0,) * 6, (-0.0, 0.0, -0.0, 0.0, -0.0, 0.0)):
        assert np.array_equal(kernels.f(x, u, P.packed, wind, zero), kernels.f(x, u, P.packed, wind))
        J0, J1 = np.zeros((12, 16)), np.zeros((12, 16))
        kernels.jac(x, u, P.packed, wind, J0)
        kernels.jac(x, u, P.packed, wind, J1, zero)
        assert np.array_equal(J0, J1)
        a, b = np.empty(12), np.empty(12)
        kernels.rk4_step(x, u, DT, P.packed, wind, a)
        kernels.rk4_step(x, u, DT, P.packed, wind, b, zero)
        assert np.array_equal(a, b)
        Sa, Sb = np.eye(12, 16), np.eye(12, 16)
        kernels.rk4_sens_step(x, u, DT, P.packed, wind, a, Sa)
        kernels.rk4_sens_step(x, u, DT, P.packed, wind, b, Sb, zero)
        assert np.array_equal(a, b) and np.array_equal(Sa, Sb)


def _prediction_setup(n_steps=81):
    x, u = (np.array(a) for a in trim_forward(10.0, 0.3, P))
    inner = InnerLoop.design(x, u, DT, P)
    phi = basis_matrix(BasisSpec("laguerre", 5, 0.97), n_steps, DT)
    G = np.zeros((n_steps, 4, 20))
    for c in range(4):
        G[:, c, c * 5:(c + 1) * 5] = phi
    rng = np.random.default_rng(5)
    return x + rng.normal(0.0, 0.05, 12), np.tile(u, (n_steps, 1)) + rng.normal(0.0, 0.01, (n_steps, 4)), G, inner


def test_prediction_with_zero_bias_is_the_prediction_without_it_bit_for_bit():
    x0, U0, G, inner = _prediction_setup()
    fast = FastPredictor(G, DT, P)
    for form in (None, inner):
        a = fast.predict(x0, U0, form)
        b = fast.predict(x0, U0, form, (0.0, 0.0, 0.0))
        for name in ("X0", "Y0", "S", "U", "W"):
            va, vb = getattr(a, name), getattr(b, name)
            assert (va is None and vb is None) or np.array_equal(va, vb), name
        ra, rb = predict(x0, U0, G, DT, P, inner=form), predict(x0, U0, G, DT, P, inner=form, bias=(0.0, 0.0, 0.0))
        assert np.array_equal(ra.X0, rb.X0) and np.array_equal(ra.S, rb.S)
    t0 = max_tilt_inner(x0, U0, DT, P.packed, kernels.ZERO_WIND, inner.K, inner.z_index, inner.z_trim, P.u_min, P.u_max)
    t1 = max_tilt_inner(x0, U0, DT, P.packed, kernels.ZERO_WIND, inner.K, inner.z_index, inner.z_trim, P.u_min,
                        P.u_max, (0.0,) * 6)
    assert t0 == t1


def test_compiled_prediction_with_bias_equals_the_reference():
    x0, U0, G, inner = _prediction_setup()
    fast = FastPredictor(G, DT, P)
    for form in (None, inner):
        ref = predict(x0, U0, G, DT, P, inner=form, bias=BIAS)
        got = fast.predict(x0, U0, form, BIAS)
        for name in ("X0", "Y0", "S"):
            a, b = getattr(ref, name), getattr(got, name)
            assert np.max(np.abs(a - b)) <= 1e-12 * max(1.0, np.max(np.abs(a))), name
        # and the bias moves the prediction: after 4 s a 1.3 m/s² downward bias costs metres of height
        plain = fast.predict(x0, U0, form)
        assert plain.Y0[-1, 2] - got.Y0[-1, 2] > 3.0


def test_a_nominal_flight_with_the_estimate_is_the_flight_without_it_to_the_bit():
    """With no mismatch every one-step prediction of the estimator is the plant's own arithmetic: the
    residual is exactly zero, d̂ stays exactly zero, and nothing of the flight changes."""
    terrain = Flat(0.0)
    route = Route((0.0, 0.0), (150.0, 0.0), 10.0)
    on = run_closed_loop(terrain, route, MPCConfig(disturbance="estimate"))
    off = run_closed_loop(terrain, route, MPCConfig(disturbance="off"))
    assert np.array_equal(on.x, off.x) and np.array_equal(on.u, off.u)
    d = np.column_stack([on.mpc["dist_n"], on.mpc["dist_e"], on.mpc["dist_d"]])
    assert np.all(d == 0.0) and len(d) == len(on.mpc["t"])
    assert np.all(np.isnan(off.mpc["dist_n"])) and off.summary["disturbance_mps2"] is None
    assert on.summary["disturbance_mps2"] == {"final": [0.0, 0.0, 0.0], "mean": [0.0, 0.0, 0.0], "max_norm": 0.0}


# ------------------------------------------------------------------ the estimator alone

def _six(bias):
    """A 3-vector (NED acceleration) or 6-vector bias as the kernels' 6-tuple."""
    b = tuple(float(v) for v in bias)
    return b + (0.0, 0.0, 0.0) if len(b) == 3 else b


def _biased_windows(est, d_true, n_updates, x0, u):
    """Feed ``est`` n_updates windows of a plant that is the model plus the constant bias d_true."""
    x = np.array(x0, dtype=float)
    for _ in range(n_updates):
        est.update(x)
        est.start()
        for _ in range(est.update_steps):
            est.record(x, u)
            kernels.rk4_step(x, u, DT, P.packed, kernels.ZERO_WIND, x, _six(d_true))
    est.update(x)
    return x


def test_the_estimate_converges_at_the_filter_rate():
    """A plant that is the model plus a constant d: after n updates d̂ = (1 − (1 − L)^n) d, to the
    first-order accuracy of the one-step velocity residual: within a 0.05 s step the velocities of
    model and plant part by ~|d − d̂|·dt/2, which changes the drag by 2 k_D |V| that much (k_D = 0.0025 /m,
    |V| = 10 m/s): 1.25e-3 of |d|; tolerance 2e-3·|d|."""
    x0, u = (np.array(a) for a in trim_forward(10.0, 0.0, P))
    d = np.array([0.2, -0.3, 1.5])
    for n in (1, 5, 20):
        est = DisturbanceEstimator(P, DT, 10)
        _biased_windows(est, d, n, x0, u)
        np.testing.assert_allclose(est.estimate, (1.0 - (1.0 - GAIN) ** n) * d, rtol=0,
                                   atol=2e-3 * np.linalg.norm(d))


def test_the_moment_estimate_converges_at_the_filter_rate():
    """A plant that is the model plus a constant angular acceleration m (and a force d): after n updates
    m̂ = (1 − (1 − L_m)^n) m.  The rate equations depend on the state only through ω × Jω, so the
    one-step rate residual is (m − m̂)·dt plus the gyroscopic term of the rates' own difference
    (~|m − m̂|·dt·|ω|·ΔJ/J ≈ 1e-3 of it at |ω| ≤ 0.1 rad/s over a window): tolerance 2e-3·|m|.
    The force estimate converges as without a moment (same tolerance as its own test)."""
    from noe.control.disturbance import MOMENT_GAIN
    x0, u = (np.array(a) for a in trim_forward(10.0, 0.0, P))
    d, m = np.array([0.2, -0.3, 1.5]), np.array(MOMENT) * 0.1
    for n in (1, 5, 20):
        est = DisturbanceEstimator(P, DT, 10)
        _biased_windows(est, np.concatenate([d, m]), n, x0, u)
        np.testing.assert_allclose(est.moment, (1.0 - (1.0 - MOMENT_GAIN) ** n) * m, rtol=0,
                                   atol=2e-3 * np.linalg.norm(m))
        np.testing.assert_allclose(est.estimate, (1.0 - (1.0 - GAIN) ** n) * d, rtol=0,
                                   atol=2e-3 * np.linalg.norm(d))
        assert est.bias[3:] == tuple(est.moment)
    # moment_gain 0 ("estimate", the default): the translational estimate alone, m̂ stays zero
    est = DisturbanceEstimator(P, DT, 10, moment_gain=0.0)
    _biased_windows(est, np.concatenate([d, m]), 5, x0, u)
    assert np.all(est.moment == 0.0) and np.linalg.norm(est.estimate) > 0.3 * np.linalg.norm(d)


def test_the_estimate_is_limited_and_incomplete_windows_are_ignored():
    x0, u = (np.array(a) for a in trim_forward(10.0, 0.0, P))
    est = DisturbanceEstimator(P, DT, 10, gain=1.0)
    _biased_windows(est, [0.0, 0.0, 30.0], 3, x0, u)
    assert np.linalg.norm(est.estimate) == pytest.approx(LIMIT_MPS2)
    est = DisturbanceEstimator(P, DT, 10)
    assert est.update(x0) is None  # nothing recorded
    est.start()
    est.record(x0, u)
    assert est.update(x0) is None and np.all(est.estimate == 0.0)  # 1 of 10 steps: not a window
    est.record(x0, u)  # no window open: ignored
    assert est.update(x0) is None


def test_reset_keeps_the_estimate_and_reset_disturbance_forgets_it():
    x0, u = initial_state(Flat(0.0), Route((0.0, 0.0), (400.0, 0.0), 10.0), P)
    mpc = BasisMPC(P, Flat(0.0), u, MPCConfig(), x_trim=x0)
    mpc.estimator.estimate = np.array([0.0, 0.0, 1.0])
    mpc.estimator.moment = np.array([0.0, 0.2, 0.0])
    mpc.reset()  # the supervisor's re-linearisation: the vehicle is still heavy
    assert mpc.bias == (0.0, 0.0, 1.0, 0.0, 0.2, 0.0)
    mpc.reset_disturbance()
    assert mpc.bias == (0.0,) * 6
    assert BasisMPC(P, Flat(0.0), u, MPCConfig(**THESIS_FORM), x_trim=x0).estimator is None


def test_config_names_the_forms():
    assert MPCConfig().disturbance == "estimate" and THESIS_FORM["disturbance"] == "off"
    x0, u = initial_state(Flat(0.0), Route((0.0, 0.0), (400.0, 0.0), 10.0), P)
    assert BasisMPC(P, Flat(0.0), u, MPCConfig(), x_trim=x0).estimator.moment_gain == 0.0
    assert BasisMPC(P, Flat(0.0), u, MPCConfig(disturbance="estimate+moment"), x_trim=x0).estimator.moment_gain > 0.0
    with pytest.raises(ConfigError, match="disturbance must be one of"):
        MPCConfig(disturbance="integral")


# ------------------------------------------------------------------ closed-form closed-loop cases

ROUTE = Route((0.0, 0.0), (0.0, 600.0), 10.0)  # 600 m east at 10 m/s on flat terrain, ~59 s
LATE_S = 20.0  # the last 20 s of the flight: the standing values


def _fly(plant_kw, disturbance="estimate"):
    x0, u_trim = initial_state(Flat(0.0), ROUTE, P)
    plant = TruthPlant.mismatched(P, DT, u0=u_trim, **plant_kw)
    r = run_closed_loop(Flat(0.0), ROUTE, MPCConfig(disturbance=disturbance), P, plant=plant)
    assert r.status.ok, r.message
    late = r.t > r.t[-1] - LATE_S
    return r, late, plant


def test_heavier_vehicle_the_estimate_is_the_thrust_deficit_and_the_offset_goes():
    """Mass × s = 1.2.  In steady level flight the truth is in equilibrium, T/s·e_T + g e3 + D/s = 0
    (rotor forces and drag per unit mass both scale with 1/s, mass_scaled); the model at the same state
    and control accelerates by T e_T + g e3 + D = −(s − 1) g e3: the disturbance is d = (s − 1) g
    downward (1.961 m/s²), whatever the speed and drag.  Tolerance 0.2 %: after the ~10 s transient the
    filter's remaining error (1 − L)^n, n ≈ 80 updates, is 2e-4 of it, and the one-step residual is exact
    to first order (its second-order terms are ~dt·|d|·|ω| ≈ 1e-5 m/s² in this flight).

    Standing AGL offset: −0.73 m without the estimate (measured); with it, the one left is the control
    weight pulling the thrust toward the design trim (u_ref = trim; the disturbance-consistent target of
    Pannocchia & Rawlings is not solved): measured 0.016 m; threshold 0.05 m."""
    s = 1.2
    r, late, _ = _fly({"mass_scale": s})
    d = np.column_stack([r.mpc["dist_n"], r.mpc["dist_e"], r.mpc["dist_d"]])[-1]
    assert d[2] == pytest.approx((s - 1.0) * G0, rel=2e-3)
    assert abs(d[0]) < 1e-3 and abs(d[1]) < 1e-3
    offset = float(np.mean(np.abs(r.agl[late] - ROUTE.agl_m)))
    assert offset < 0.05
    # ~10 s after the start the offset is mostly gone (measured −0.11 m at 10 s, from −0.64 m at 2 s)
    assert abs(r.agl[int(round(10.0 / DT))] - ROUTE.agl_m) < 0.2
    off, late_off, _ = _fly({"mass_scale": s}, disturbance="off")
    assert float(np.mean(np.abs(off.agl[late_off] - ROUTE.agl_m))) > 0.5  # the offset the estimate removes


def test_crosswind_the_estimate_is_the_drag_change_and_the_drift_goes():
    """A 10 m/s wind from the right (toward north, across the eastward route).  In steady flight at the
    ground velocity V the truth is in equilibrium with its drag −k_D|V − w|(V − w); the model at the same
    state and control has −k_D|V|V: d = −k_D (|V − w|(V − w) − |V|V) = (0.354, −0.104, 0) m/s² at
    V = 10 m/s east.  Tolerance 1e-3 m/s² (the filter's remaining error, ~1e-5, plus V's departure from
    the final sample's ground velocity).  Standing cross-track: 2.9 m without the estimate (measured),
    4e-4 m with it (threshold 0.05 m)."""
    wind = np.array([10.0, 0.0, 0.0])
    r, late, _ = _fly({"wind_ned": tuple(wind)})
    v = velocity_ned(r.x[-1])
    expected = -P.k_D * (np.linalg.norm(v - wind) * (v - wind) - np.linalg.norm(v) * v)
    d = np.column_stack([r.mpc["dist_n"], r.mpc["dist_e"], r.mpc["dist_d"]])[-1]
    np.testing.assert_allclose(d, expected, rtol=0, atol=1e-3)
    assert expected[0] == pytest.approx(0.3536, abs=1e-3)
    xt = cross_track(r.x[:, State.N], r.x[:, State.E], ROUTE.start_ne, ROUTE.goal_ne)
    assert float(np.mean(np.abs(xt[late]))) < 0.05
    off, late_off, _ = _fly({"wind_ned": tuple(wind)}, disturbance="off")
    xt_off = cross_track(off.x[:, State.N], off.x[:, State.E], ROUTE.start_ne, ROUTE.goal_ne)
    assert float(np.mean(np.abs(xt_off[late_off]))) > 2.0
    assert not math.isnan(r.summary["disturbance_mps2"]["mean"][0])


def test_cg_offset_the_moment_estimate_is_the_cg_moment_and_the_sawtooth_goes():
    """A CG 2 cm forward and 2 cm right of the hub line (noe.world.truth: the main-rotor force F then adds
    the moment (−c_y F_z, c_x F_z, c_y F_x − c_x F_y) per unit mass, ÷ J).  In steady flight the truth is
    in equilibrium, so the model at the same state and control lacks exactly that moment: m̂ → it.
    Tolerance 3 % of |m| (the filter's remaining (1 − L_m)^n ≈ 2e-4 after ~110 updates, and F taken from
    the last applied control, which the cyclic's small update-to-update motion moves by ~1 %).
    Without the moment part ("estimate", the default) the MPC plans every update with the model's moments
    and the vehicle leaves the plan at the moment's rate: the cyclic saws at the update rate.  Measured: cyclic rate RMS
    over the last 20 s 4.4e-5 rad/s with the moment estimate against 0.47 rad/s (27 °/s) with the force
    alone (0.47 without any estimate); the test asks for a factor 100."""
    x0, u_trim = initial_state(Flat(0.0), ROUTE, P)
    cg = (0.02, 0.02)

    def fly(form):
        plant = TruthPlant(P, DT, cg_offset_m=cg, u0=u_trim)
        r = run_closed_loop(Flat(0.0), ROUTE, MPCConfig(disturbance=form), P, plant=plant)
        assert r.status.ok, r.message
        late = r.t > r.t[-1] - LATE_S
        cyclic_rate = np.diff(r.u[late][:, 1:3], axis=0) / DT
        return r, float(np.sqrt(np.mean(cyclic_rate ** 2)))

    r, saw = fly("estimate+moment")
    u = r.u[-1]
    T, sR, cR, sP, cP = u[0], math.sin(u[1]), math.cos(u[1]), math.sin(u[2]), math.cos(u[2])
    Fx, Fy, Fz = T * cR * sP, T * sR, -T * cR * cP
    expected = np.array([-cg[1] * Fz / P.Jxx, cg[0] * Fz / P.Jyy, (cg[1] * Fx - cg[0] * Fy) / P.Jzz])
    m = np.array([r.mpc["dist_p"][-1], r.mpc["dist_q"][-1], r.mpc["dist_r"][-1]])
    np.testing.assert_allclose(m, expected, rtol=0, atol=0.03 * np.linalg.norm(expected))
    assert r.summary["moment_disturbance_radps2"]["max_norm"] > 0.5 * np.linalg.norm(expected)
    r_force, saw_force = fly("estimate")
    assert r_force.summary["moment_disturbance_radps2"]["max_norm"] == 0.0
    assert saw_force > 100.0 * saw


def test_settle_finds_the_steady_window_fixed_point():
    """``settle`` at a state x and control u the model does not hold (here 10 % more thrust than the trim
    and a 2° pitch cyclic): afterwards the model's one-step prediction with the estimate keeps x's NED
    velocity to 1e-12 m/s — an :meth:`update` over a window of that steady flight would take nothing more.
    The moment part (when on) keeps the rates likewise."""
    x, u = (np.array(a) for a in trim_forward(10.0, 0.3, P))
    u = u * np.array([1.1, 1.0, 1.0, 1.0]) + np.array([0.0, 0.0, math.radians(2.0), 0.0])
    for moment_gain in (0.0, 0.1):
        est = DisturbanceEstimator(P, DT, 10, moment_gain=moment_gain)
        est.settle(x, u)
        x_hat = est.step_prediction(x, u)
        np.testing.assert_allclose(velocity_ned(x_hat), velocity_ned(x), rtol=0, atol=1e-12)
        assert np.linalg.norm(est.estimate) > 0.5  # the thrust excess: ~1 m/s² up
        if moment_gain:
            np.testing.assert_allclose(x_hat[State.P:State.R + 1], 0.0, rtol=0, atol=1e-12)
        else:
            assert np.all(est.moment == 0.0)


def test_own_trim_start_begins_with_the_estimate_settled_and_no_transient():
    """Mass × 1.2 started in its own trim (``plant_start="own_trim"``): the first update already predicts with
    d̂ = (s − 1) g downward (the closed form of the heavier-vehicle test above, to 1e-6 m/s²) and the flight
    has no start transient: max |AGL error| < 0.1 m (measured 0.061 m: the thrust's re-planning sawtooth at
    the update rate, the control weight pulling each plan toward the design trim) where the model-trim
    start's is the step's −0.66 m (> 0.5 m asked)."""
    s = 1.2

    def fly(start):
        plant = TruthPlant.mismatched(P, DT, mass_scale=s)
        r = run_closed_loop(Flat(0.0), ROUTE, MPCConfig(disturbance="estimate"), P, plant=plant, plant_start=start)
        assert r.status.ok, r.message
        return r

    r = fly("own_trim")
    assert r.summary["plant_start"]["form"] == "own_trim"
    assert r.mpc["dist_d"][0] == pytest.approx((s - 1.0) * G0, abs=1e-6)
    assert abs(r.mpc["dist_n"][0]) < 1e-6 and abs(r.mpc["dist_e"][0]) < 1e-6
    _, u_own = trim_forward(ROUTE.speed_mps, ROUTE.heading_rad, TruthPlant.mismatched(P, DT, mass_scale=s).params)
    assert r.summary["plant_start"]["commands"][0] == pytest.approx(s * u_own[0], rel=1e-9)  # its own trim
    assert float(np.max(np.abs(r.agl - ROUTE.agl_m))) < 0.1
    step = fly("model_trim")
    assert step.summary["plant_start"]["form"] == "model_trim"
    assert float(np.max(np.abs(step.agl - ROUTE.agl_m))) > 0.5


def test_the_compiled_window_residual_is_the_loop_written_out():
    """The window's residual (compiled) against the same sums in Python: the model's step from each
    measured state by ``model_step`` (controls saturated as the plant does), the velocity rotated by
    body_to_ned (numpy), and the rates.  Agreement to 1e-12 m/s (round-off of 10 summed terms: the
    compiled rotation sums each row's products left to right, numpy's matmul in its own order)."""
    from noe.control.disturbance import RATES, _window_residual, model_step

    params = HelicopterParams()
    x0, u0 = trim_forward(12.0, 0.4, params)
    rng = np.random.default_rng(7)
    states = np.array(x0) + rng.normal(0.0, 0.05, (11, 12))
    applied = np.array(u0) + rng.normal(0.0, 0.3, (10, 4))  # some beyond the limits: saturated
    assert np.any(applied < params.u_min) or np.any(applied > params.u_max)
    bias = (0.3, -0.2, 0.5, 0.01, -0.02, 0.03)
    dv, dw = _window_residual(states, applied, params.packed, params.u_min, params.u_max, 0.05, bias)
    dv_ref, dw_ref = np.zeros(3), np.zeros(3)
    for k in range(10):
        x_hat = model_step(states[k], applied[k], params.packed, params.u_min, params.u_max, 0.05, bias)
        x_next = states[k + 1]
        R = body_to_ned(x_next[State.PHI], x_next[State.THETA], x_next[State.PSI])
        R_hat = body_to_ned(x_hat[State.PHI], x_hat[State.THETA], x_hat[State.PSI])
        dv_ref += R @ x_next[[State.U, State.V, State.W]] - R_hat @ x_hat[[State.U, State.V, State.W]]
        dw_ref += x_next[RATES] - x_hat[RATES]
    assert np.max(np.abs(dv - dv_ref)) < 1e-12
    assert np.max(np.abs(dw - dw_ref)) < 1e-12
    assert np.max(np.abs(dv_ref)) > 0.1  # a window with a real misfit, not zeros against zeros
    for x in states:  # the compiled velocity the kernel sums is numpy's velocity_ned to round-off
        np.testing.assert_allclose(kernels.ground_velocity(x), velocity_ned(x), rtol=0, atol=1e-12)
