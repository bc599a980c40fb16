"""The truth vehicle that is not the model: rotor airspeed effects, CG, drawn parameters, rate limit, delay, presets."""

import math

import numpy as np
import pytest

from noe.errors import ConfigError
from noe.sim.plant import HelicopterPlant
from noe.vehicle import Control, HelicopterParams, State, trim_forward, trim_hover
from noe.vehicle.kernels import rk4_step
from noe.world import Atmosphere, RotorAero, TruthPlant, draw_truth_params, world_preset
from noe.world.truth import actuator_substep, truth_rk4_step

PARAMS = HelicopterParams()
DT = 0.05
G = PARAMS.g


def test_rotor_derivatives_are_the_hand_computed_bo105_scaled_ones():
    """R = 2.5 m: ΩR = 218 √(2.5/4.91) = 155.56 m/s, λ₀ = √(0.0049/2) = 0.049497,
    θ₇₅ = 6·0.0049/(0.07·6.113) + 1.5 λ₀ = 0.142952 rad, ∂a₁/∂μ = 8θ₇₅/3 + 2λ₀ = 0.480201,
    k_μ = 0.480201/155.56, k_q = 16/(5.087 · 155.56/2.5), k_w = 2·0.42791·λ₀/((16λ₀ + 0.42791)·0.0049·155.56)."""
    r = RotorAero()
    assert r.tip_speed_mps == pytest.approx(155.556, rel=1e-5)
    assert r.collective_rad == pytest.approx(0.142952, rel=1e-5)
    assert r.blowback_rad_per_mps == pytest.approx(0.480201 / 155.556, rel=1e-5)
    assert r.flap_lag_s == pytest.approx(0.0505490, rel=1e-5)
    assert r.thrust_per_mps == pytest.approx(0.0455586, rel=1e-5)


def test_blow_back_pitches_up_into_a_headwind_and_rolls_away_from_a_sidewind():
    """Hover, heading north, 10 m/s of air from ahead: the disc tilts back by a₁ = 10 k_μ, the thrust g
    then has the lever h_R: q̇ = h_R g sin(a₁)/J_yy = +0.3027 rad/s² (nose up, M_u > 0), u̇ = −g sin a₁
    on top of the drag.  Air from the right (v_air > 0): ṗ = −h_R g sin(a₁)/J_xx (roll left, L_v < 0)."""
    xh, uh = trim_hover(PARAMS)
    rotor = RotorAero()
    a1 = 10.0 * rotor.blowback_rad_per_mps
    plain, truth = TruthPlant(PARAMS, DT), TruthPlant(PARAMS, DT, rotor=rotor)
    head = (-10.0, 0.0, 0.0)  # air moving south: from ahead
    d = truth.rates(xh, uh, wind_ned=head)
    d0 = plain.rates(xh, uh, wind_ned=head)
    assert d[State.Q] == pytest.approx(PARAMS.h_R * G * math.sin(a1) / PARAMS.Jyy, rel=1e-12)
    assert d[State.Q] == pytest.approx(0.30268, rel=1e-4)
    assert d[State.U] - d0[State.U] == pytest.approx(-G * math.sin(a1), rel=1e-12)
    assert d[State.P] == 0.0 and d0[State.Q] == 0.0
    side = (0.0, -10.0, 0.0)  # air moving west: from the right of a northbound vehicle
    d = truth.rates(xh, uh, wind_ned=side)
    assert d[State.P] == pytest.approx(-PARAMS.h_R * G * math.sin(a1) / PARAMS.Jxx, rel=1e-12)
    assert d[State.Q] == pytest.approx(0.0, abs=1e-15)


def test_thrust_grows_with_the_air_coming_up_through_the_disc():
    """A hovering vehicle sinking at w = 1 m/s: ΔT = g k_w, ẇ changes by −g k_w = −0.4468 m/s² (Z_w);
    the same from a 1 m/s updraft on a vehicle at rest."""
    xh, uh = trim_hover(PARAMS)
    rotor = RotorAero()
    plain, truth = TruthPlant(PARAMS, DT), TruthPlant(PARAMS, DT, rotor=rotor)
    x = xh.copy()
    x[State.W] = 1.0
    dz = truth.rates(x, uh)[State.W] - plain.rates(x, uh)[State.W]
    assert dz == pytest.approx(-G * rotor.thrust_per_mps, rel=1e-12)
    assert dz == pytest.approx(-0.44678, rel=1e-4)
    gust = (0.0, 0.0, -1.0)  # air moving up at 1 m/s past a vehicle at rest: w_air = +1
    dz = truth.rates(xh, uh, wind_ned=gust)[State.W] - plain.rates(xh, uh, wind_ned=gust)[State.W]
    assert dz == pytest.approx(-G * rotor.thrust_per_mps, rel=1e-12)


def test_angular_turbulence_and_body_rates_enter_as_flapping_moments():
    """The disc lags the air-relative rate: q − q_g = −0.1 rad/s tilts it back by 0.1 k_q and pitches the
    vehicle up (it follows the air's rotation); a body rate q = +0.1 rad/s the other way (damping M_q)."""
    xh, uh = trim_hover(PARAMS)
    rotor = RotorAero()
    truth = TruthPlant(PARAMS, DT, rotor=rotor)
    expected = PARAMS.h_R * G * math.sin(0.1 * rotor.flap_lag_s) / PARAMS.Jyy
    assert truth.rates(xh, uh, gust_rate=(0.0, 0.1, 0.0))[State.Q] == pytest.approx(expected, rel=1e-12)
    x = xh.copy()
    x[State.Q] = 0.1
    assert truth.rates(x, uh)[State.Q] - TruthPlant(PARAMS, DT).rates(x, uh)[State.Q] == pytest.approx(
        -expected, rel=1e-9)
    # roll: p_g = 0.1 → ṗ = +h_R g sin(0.1 k_q)/J_xx
    assert truth.rates(xh, uh, gust_rate=(0.1, 0.0, 0.0))[State.P] == pytest.approx(
        PARAMS.h_R * G * math.sin(0.1 * rotor.flap_lag_s) / PARAMS.Jxx, rel=1e-12)


def test_cg_offset_adds_the_thrust_moment():
    """CG 5 cm ahead of the hub: q̇ = c_x F_z/J_yy = −0.05 g/0.5 in hover (nose heavy); 3 cm right: ṗ = +0.03 g/J_xx."""
    xh, uh = trim_hover(PARAMS)
    d = TruthPlant(PARAMS, DT, cg_offset_m=(0.05, 0.03)).rates(xh, uh)
    assert d[State.Q] == pytest.approx(-0.05 * G / PARAMS.Jyy, rel=1e-12)
    assert d[State.P] == pytest.approx(0.03 * G / PARAMS.Jxx, rel=1e-12)
    assert d[State.R] == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(d[:3], 0.0, atol=1e-12)


@pytest.mark.parametrize("n_sub", [1, 3])
def test_zero_wind_zero_derivatives_is_still_the_helicopter_plant_bit_for_bit(n_sub):
    x0, u_trim = trim_forward(12.0, 0.4, PARAMS)
    rng = np.random.default_rng(0)
    controls = u_trim + 0.02 * (PARAMS.u_max - PARAMS.u_min) * rng.standard_normal((100, 4))
    a = HelicopterPlant(PARAMS, DT, n_sub)
    b = TruthPlant(PARAMS, DT, n_sub, atmosphere=Atmosphere.calm(), rotor=None, cg_offset_m=(0.0, 0.0),
                   rate_limit=np.inf, delay_s=0.0)
    xa = xb = x0
    for u in controls:
        xa, xb = a.step(xa, u), b.step(xb, u)
        assert np.array_equal(xa, xb)
    # the truth kernel with zero rotor derivatives and CG offset is rk4_step's arithmetic
    xa, xb = x0.copy(), x0.copy()
    rk4_step(xa, u_trim, 0.05, PARAMS.packed, (1.0, 2.0, 0.3), xa)
    truth_rk4_step(xb, u_trim, 0.05, PARAMS.packed, (1.0, 2.0, 0.3), np.zeros(3), (0.0, 0.0, 0.0), (0.0, 0.0), xb)
    assert np.array_equal(xa, xb)


def test_drawn_parameters_are_within_the_spread_and_reproducible():
    s = 0.2
    for seed in range(200):
        draw = draw_truth_params(PARAMS, seed, s)
        # the recipe: factors in this order from the seed's Generator (the first draw is realisable here)
        fm, fxx, fyy, fzz, fd, ft, ftt = np.random.default_rng(seed).uniform(1 - s, 1 + s, 7)
        p = draw["params"]
        if p.Jxx == pytest.approx(PARAMS.Jxx * fxx / fm, rel=1e-14):
            assert p.Jyy == pytest.approx(PARAMS.Jyy * fyy / fm, rel=1e-14)
            assert p.k_D == pytest.approx(PARAMS.k_D * fd / fm, rel=1e-14)
            np.testing.assert_allclose(draw["control_gain"], [ft / fm, 1.0, 1.0, ftt / fm], rtol=1e-14)
        lo, hi = (1 - s) / (1 + s), (1 + s) / (1 - s)
        for ratio in (p.Jxx / PARAMS.Jxx, p.Jyy / PARAMS.Jyy, p.Jzz / PARAMS.Jzz, p.k_D / PARAMS.k_D,
                      draw["control_gain"][0], draw["control_gain"][3]):
            assert lo <= ratio <= hi
        assert np.all(np.abs(draw["cg_offset_m"]) <= s * 0.1)
        assert p.h_R == PARAMS.h_R and p.u_max.tolist() == PARAMS.u_max.tolist()
    a, b = draw_truth_params(PARAMS, 7), draw_truth_params(PARAMS, 7)
    assert a["params"] == b["params"] and np.array_equal(a["cg_offset_m"], b["cg_offset_m"])
    assert draw_truth_params(PARAMS, 8)["params"] != a["params"]
    TruthPlant(dt=DT, **a)  # what TruthPlant takes
    with pytest.raises(ConfigError):
        draw_truth_params(PARAMS, 1, 1.5)


@pytest.mark.parametrize("n_periods", [1, 3])
def test_delay_delays_by_exactly_n_periods(n_periods):
    """With delay N·dt the plant flies c_{k−N} (c_0 before the start): the undelayed plant fed the shifted
    sequence gives the same states bit for bit."""
    x0, u_trim = trim_forward(10.0, 0.0, PARAMS)
    rng = np.random.default_rng(2)
    cmds = u_trim + 0.02 * (PARAMS.u_max - PARAMS.u_min) * rng.standard_normal((40, 4))
    shifted = np.vstack([np.repeat(cmds[:1], n_periods, axis=0), cmds[:-n_periods]])
    delayed, plain = TruthPlant(PARAMS, DT, delay_s=n_periods * DT), TruthPlant(PARAMS, DT)
    xa = xb = x0
    for c, s in zip(cmds, shifted, strict=True):
        xa, xb = delayed.step(xa, c), plain.step(xb, s)
        assert np.array_equal(xa, xb)


def test_fractional_delay_acts_at_the_sub_step():
    """delay = dt/2 with n_sub = 2: the first half of period k flies c_{k−1}, the second c_k — the plant of
    half the period fed the interleaved sequence."""
    x0, u_trim = trim_forward(10.0, 0.0, PARAMS)
    cmds = u_trim + np.outer(np.sin(np.arange(20)), [0.5, 0.01, 0.01, 0.1])
    delayed = TruthPlant(PARAMS, DT, 2, delay_s=DT / 2, u0=u_trim)
    half = TruthPlant(PARAMS, DT / 2)
    prev = u_trim
    xa = xb = x0
    for c in cmds:
        xa = delayed.step(xa, c)
        xb = half.step(half.step(xb, prev), c)
        prev = c
        assert np.array_equal(xa, xb)
    with pytest.raises(ConfigError):
        TruthPlant(PARAMS, DT, 2, delay_s=DT / 3)


def test_rate_limit_is_respected_and_exact():
    """Pure rate limit r: from hover a step of Δ moves the actuator by r·dt per period until it arrives;
    with a lag τ as well: a ramp at r until |u_cmd − u| = rτ, then the exponential (closed form)."""
    xh, uh = trim_hover(PARAMS)
    rate = np.array([2.0 * G, 1.0, 1.0, G])
    step = np.array([5.0, 0.3, -0.3, 2.0])
    plant = TruthPlant(PARAMS, DT, 2, rate_limit=rate, u0=uh)
    x, prev = xh, uh
    for k in range(1, 30):
        x = plant.step(x, uh + step)
        expected = uh + np.sign(step) * np.minimum(rate * k * DT, np.abs(step))
        np.testing.assert_allclose(plant.actuator, expected, rtol=0, atol=1e-12)
        assert np.all(np.abs(plant.actuator - prev) <= rate * DT * (1 + 1e-12))
        prev = plant.actuator
    tau, r, d = 0.1, 1.0, 0.3  # ramp for t1 = (d − rτ)/r = 0.2 s, then u = d − rτ e^{−(t − t1)/τ}
    plant = TruthPlant(PARAMS, DT, actuator_tau_s=(0.0, tau, 0.0, 0.0), rate_limit=(np.inf, r, np.inf, np.inf), u0=uh)
    x = xh
    for k in range(1, 21):
        x = plant.step(x, uh + np.array([0.0, d, 0.0, 0.0]))
        t = k * DT
        rel = r * t if t <= 0.2 else d - r * tau * math.exp(-(t - 0.2) / tau)
        assert plant.actuator[Control.THETA_R] - uh[Control.THETA_R] == pytest.approx(rel, abs=1e-12)


def test_actuator_sub_step_mean_is_the_integral_of_its_response():
    """The actuator after h and the mean the equations receive, (1/h)∫u dt, against a fine Heun integration
    of u̇ = clip((c − u)/τ, ±r) (τ = 0: u̇ = ±r until u = c) on 4000 steps: agreement to 1e-6."""
    rng = np.random.default_rng(4)
    h, n = 0.05, 4000
    for _ in range(12):
        u0, c = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4)
        tau, rate = rng.choice([0.0, 0.02, 0.2], 4), rng.choice([0.5, 5.0, np.inf], 4)
        rate = np.where((tau == 0) & np.isinf(rate), 5.0, rate)  # τ = 0 and no limit is a jump: not an ODE
        new, mean = actuator_substep(u0, c, h, tau, rate)

        def udot(u, tau=tau, rate=rate, c=c):
            lag = (c - u) / np.where(tau > 0, tau, 1.0)
            return np.where(tau > 0, np.clip(lag, -rate, rate), np.sign(c - u) * rate)

        dt, u, integral = h / n, u0.copy(), np.zeros(4)
        for _ in range(n):
            k1 = udot(u)
            k2 = udot(u + dt * k1)
            nxt = np.where(tau > 0, u + 0.5 * dt * (k1 + k2), u + dt * k1)  # a ramp: Euler is exact
            arrive = (tau == 0) & (np.sign(c - nxt) != np.sign(c - u))  # a ramp reaching c within this step
            ta = np.where(arrive, np.abs(c - u) / rate, dt)
            nxt = np.where(arrive, c, nxt)
            integral += 0.5 * ta * (u + nxt) + (dt - ta) * c
            u = nxt
        np.testing.assert_allclose(new, u, rtol=0, atol=1e-6)
        np.testing.assert_allclose(mean, integral / h, rtol=0, atol=1e-6)


def test_world_presets():
    atm, kw = world_preset("calm", 1)
    assert atm.is_calm and set(kw) == {"params"}
    x0, u = trim_forward(10.0, 0.0, PARAMS)
    assert np.array_equal(TruthPlant(dt=DT, atmosphere=atm, **kw).step(x0, u), HelicopterPlant(PARAMS, DT).step(x0, u))
    for name, kt in (("light", 15.0), ("moderate", 30.0), ("severe", 45.0)):
        atm, kw = world_preset(name, 3)
        assert atm.wind_20ft_mps == pytest.approx(kt * 1852.0 / 3600.0) and atm.turbulence_w20_mps == atm.wind_20ft_mps
        assert atm.span_m == 2.0 * kw["rotor"].radius_m
        assert kw["delay_s"] == DT and kw["actuator_tau_s"][1] == pytest.approx(0.0505, rel=1e-3)
        plant = TruthPlant(dt=DT, atmosphere=atm, u0=u, **kw)
        xs = [x0]
        for _ in range(5):
            xs.append(plant.step(xs[-1], u))
        plant.reset(u)  # the same flight again: the atmosphere restarts from its seed
        x = x0
        for k in range(5):
            x = plant.step(x, u)
            assert np.array_equal(x, xs[k + 1])
    with pytest.raises(ConfigError):
        world_preset("stormy", 1)


def test_own_trim_of_the_model_vehicle_in_wind_is_trim_forward():
    """Two methods: :meth:`TruthPlant.trim_at` solves the truth's equations as a black box with a
    finite-difference Jacobian; :func:`trim_forward` the model's with the analytic one.  For the model's own
    vehicle in a steady 7 m/s wind (no rotor aerodynamics, CG or lags) they are the same equations: the
    trims agree to 1e-8 (both residuals < 1e-9)."""
    wind = (3.0, -6.3, 0.0)
    x_model, u_model = trim_forward(15.0, 0.7, PARAMS)  # the calm trim: the starting guess
    x_model[State.N:State.D + 1] = (120.0, -40.0, -30.0)
    x, u = TruthPlant(PARAMS, DT, wind_ned=wind).trim_at(x_model, u_model)
    x_ref, u_ref = trim_forward(15.0, 0.7, PARAMS, wind_ned=wind)
    np.testing.assert_allclose(u, u_ref, rtol=0, atol=1e-8)
    np.testing.assert_allclose(x[:State.PSI + 1], x_ref[:State.PSI + 1], rtol=0, atol=1e-8)
    np.testing.assert_array_equal(x[State.N:], x_model[State.N:])  # the position is kept
    assert abs(u[Control.THETA_R]) > 1e-3 or abs(x[State.PHI]) > 1e-3  # the crosswind did change the trim


def test_own_trim_of_a_heavier_vehicle_is_its_parameters_trim_with_thrusts_times_the_mass_ratio():
    """``mass_scaled``: rotor forces and drag per unit mass × m0/m, gravity not — so the heavier vehicle's
    steady flight is the trim of its own per-unit-mass parameters (:func:`trim_forward` with the analytic
    Jacobian, less drag per unit mass: another attitude) with T_MR, T_TR commanded × s; found from the design
    trim as the guess."""
    s = 1.15
    plant = TruthPlant.mismatched(PARAMS, DT, mass_scale=s)
    x_model, u_model = trim_forward(12.0, -0.4, PARAMS)
    x, u = plant.trim_at(x_model, u_model)
    x_ref, u_ref = trim_forward(12.0, -0.4, plant.params)
    np.testing.assert_allclose(u, u_ref * np.array([s, 1.0, 1.0, s]), rtol=0, atol=1e-9)
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-9)
    assert abs(x[State.THETA] - x_model[State.THETA]) > 1e-4  # not the design trim's attitude


def test_own_trim_of_a_drawn_vehicle_with_everything_flies_steadily():
    """The moderate preset's vehicle (drawn ±10 %, rotor blow-back and flap lag, CG offset, lags, rate
    limits, one period of delay) in the preset's sheared mean wind without turbulence, over flat ground: from
    its own trim with the actuators settled there (``reset(u_T)``), 2 s with u_T held change the body
    velocity and rates by < 1e-7 and fly the position along the ground velocity.  From the model's trim
    instead it accelerates at once (> 0.1 m/s² here: the point of the own-trim start)."""
    atm0, kw = world_preset("moderate", 11, PARAMS, dt=DT)
    atm = Atmosphere(atm0.wind_20ft_mps, atm0.direction_from_deg, turbulence_w20_mps=0.0, span_m=atm0.span_m)
    plant = TruthPlant(dt=DT, atmosphere=atm, **kw)
    x_model, u_model = trim_forward(10.0, math.pi, PARAMS)
    x_model[State.D] = -6.0
    x_t, u_t = plant.trim_at(x_model, u_model)
    assert not np.allclose(u_t, u_model, atol=1e-3)  # another vehicle: other commands
    plant.reset(u_t)
    x = x_t.copy()
    for _ in range(40):
        x = plant.step(x, u_t)
    np.testing.assert_allclose(x[:State.R + 1], x_t[:State.R + 1], rtol=0, atol=1e-7)
    v_ned = np.array([-10.0, 0.0, 0.0])
    np.testing.assert_allclose(x[State.N:], x_t[State.N:] + 2.0 * v_ned, rtol=0, atol=1e-6)
    plant.reset(u_model)
    x = plant.step(x_model, u_model)
    assert np.linalg.norm(x[:State.W + 1] - x_model[:State.W + 1]) / DT > 0.1


def test_own_trim_beyond_the_envelope_is_a_config_error():
    """A main rotor giving 25 % of the thrust commanded needs T_MR ≈ g / 0.25 = 4 g at 10 m/s: beyond the
    3.5 g limit — refused with the reason."""
    x_model, u_model = trim_forward(10.0, 0.0, PARAMS)
    with pytest.raises(ConfigError, match="beyond the control limits"):
        TruthPlant(PARAMS, DT, control_gain=(0.25, 1.0, 1.0, 1.0)).trim_at(x_model, u_model)
