"""The truth plant: no mismatch = HelicopterPlant bit for bit; lag, mass and wind against hand-computed values."""

import math

import numpy as np
import pytest

from noe.errors import ConfigError
from noe.sim.plant import HelicopterPlant
from noe.vehicle import Control, HelicopterParams, State, trim_forward, trim_hover
from noe.world import TruthPlant, mass_scaled

PARAMS = HelicopterParams()
DT = 0.05


def _rot_bn(phi, theta, psi):
    """Body → NED rotation Rz(ψ) Ry(θ) Rx(φ)."""
    c, s = np.cos, np.sin
    rz = np.array([[c(psi), -s(psi), 0.0], [s(psi), c(psi), 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[c(theta), 0.0, s(theta)], [0.0, 1.0, 0.0], [-s(theta), 0.0, c(theta)]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, c(phi), -s(phi)], [0.0, s(phi), c(phi)]])
    return rz @ ry @ rx


def wiggly_controls(u_trim, n, seed=0):
    rng = np.random.default_rng(seed)
    span = PARAMS.u_max - PARAMS.u_min
    return u_trim + 0.02 * span * rng.standard_normal((n, 4))


@pytest.mark.parametrize("n_sub", [1, 3])
def test_without_mismatch_it_is_the_helicopter_plant_bit_for_bit(n_sub):
    x0, u_trim = trim_forward(12.0, 0.4, PARAMS)
    a, b = HelicopterPlant(PARAMS, DT, n_sub), TruthPlant(PARAMS, DT, n_sub)
    also = TruthPlant.mismatched(PARAMS, DT, n_sub, mass_scale=1.0, actuator_tau_s=0.0)
    xa = xb = xc = x0
    for u in wiggly_controls(u_trim, 200):
        xa, xb, xc = a.step(xa, u), b.step(xb, u), also.step(xc, u)
        assert np.array_equal(xa, xb) and np.array_equal(xa, xc)
    # with the same wind, too (and a saturated command)
    wind = (3.0, -4.0, 0.5)
    a, b = HelicopterPlant(PARAMS, DT, n_sub, wind_ned=wind), TruthPlant(PARAMS, DT, n_sub, wind_ned=wind)
    u = PARAMS.u_max * 2.0
    assert np.array_equal(a.step(x0, u), b.step(x0, u))


@pytest.mark.parametrize("n_sub", [1, 4])
def test_lag_step_response_is_one_minus_exp(n_sub):
    """From u0 the actuator follows a step exactly: u0 + Δ (1 − e^{−t/τ}) at every period end."""
    tau = 0.2
    xh, u_hover = trim_hover(PARAMS)
    plant = TruthPlant(PARAMS, DT, n_sub, actuator_tau_s=tau, u0=u_hover)
    step = np.array([2.0, math.radians(1.0), -math.radians(2.0), 0.5])
    x = xh
    for k in range(1, 41):
        x = plant.step(x, u_hover + step)
        expected = u_hover + step * (1.0 - math.exp(-k * DT / tau))
        np.testing.assert_allclose(plant.actuator, expected, rtol=0, atol=1e-12)
    # one channel without lag: it follows the command at once
    plant = TruthPlant(PARAMS, DT, n_sub, actuator_tau_s=(0.2, 0.0, 0.2, 0.2), u0=u_hover)
    plant.step(xh, u_hover + step)
    assert plant.actuator[Control.THETA_R] == u_hover[Control.THETA_R] + step[Control.THETA_R]


def test_lagged_thrust_gives_the_closed_form_climb():
    """Hover, thrust stepped by ΔT through a lag τ: ẇ = −ΔT(1 − e^{−t/τ}) (no drag term at first order),
    so the climb rate after t is ΔT (t − τ(1 − e^{−t/τ})) — matched to the drag the speed adds."""
    tau, dT = 0.2, 0.5
    xh, u_hover = trim_hover(PARAMS)
    plant = TruthPlant(PARAMS, 0.01, 1, actuator_tau_s=tau, u0=u_hover)
    x = xh
    u = u_hover.copy()
    u[Control.T_MR] += dT
    for _ in range(50):
        x = plant.step(x, u)
    t = 0.5
    climb = dT * (t - tau * (1.0 - math.exp(-t / tau)))
    assert -x[State.W] == pytest.approx(climb, rel=2e-3)  # drag k_D w² ≈ 1e-4 m/s² is the rest


@pytest.mark.parametrize("scale", [1.2, 0.8])
def test_heavier_or_lighter_vehicle_sinks_or_rises_at_the_trim_controls_with_g_times_one_minus_m0_over_m(scale):
    """At any trim of the design vehicle every force but gravity is scaled by m0/m: the truth
    accelerates straight down with g (1 − m0/m) exactly — in hover and in forward flight."""
    plant = TruthPlant.mismatched(PARAMS, DT, mass_scale=scale)
    a = PARAMS.g * (1.0 - 1.0 / scale)
    for x, u in (trim_hover(PARAMS), trim_forward(15.0, 1.0, PARAMS)):
        xdot = plant.rates(x, u)
        # NED acceleration = R_bn (V̇ + ω × V) with ω = 0 at trim
        phi, theta, psi = x[State.PHI], x[State.THETA], x[State.PSI]
        acc_ned = _rot_bn(phi, theta, psi) @ xdot[State.U:State.W + 1]
        np.testing.assert_allclose(acc_ned, [0.0, 0.0, a], atol=1e-12)
        np.testing.assert_allclose(xdot[State.P:State.R + 1], 0.0, atol=1e-12)  # no moment from the payload
    # one period from hover: sinks a dt²/2 (RK4 is exact for constant acceleration; drag is O(w³))
    xh, u_hover = trim_hover(PARAMS)
    x1 = plant.step(xh, u_hover)
    assert x1[State.D] == pytest.approx(0.5 * a * DT**2, rel=1e-5)
    assert x1[State.W] == pytest.approx(a * DT, rel=1e-5)


def test_the_truth_trims_at_its_own_trim_commanded_in_design_units():
    """Hover: the heavier vehicle holds at T_MR = (m/m0) g.  Forward flight: at the trim of its own
    parameters (less drag per unit mass), with the specific thrusts commanded × m/m0."""
    scale = 1.2
    plant = TruthPlant.mismatched(PARAMS, DT, mass_scale=scale)
    xh, u_hover = trim_hover(PARAMS)
    assert u_hover[Control.T_MR] == pytest.approx(PARAMS.g)
    np.testing.assert_allclose(plant.rates(xh, u_hover * scale)[:State.PSI + 1], 0.0, atol=1e-12)
    x, u = trim_forward(10.0, 0.3, plant.params)
    xdot = plant.rates(x, u * np.array([scale, 1.0, 1.0, scale]))
    np.testing.assert_allclose(xdot[:State.PSI + 1], 0.0, atol=1e-9)


def test_mass_scaled_params_are_dataclass_replacements():
    truth, gain = mass_scaled(PARAMS, 1.25)
    assert truth.k_D == PARAMS.k_D / 1.25 and truth.Jyy == PARAMS.Jyy / 1.25
    assert truth.h_R == PARAMS.h_R and truth.thrust_max_g == PARAMS.thrust_max_g
    np.testing.assert_array_equal(gain, [0.8, 1.0, 1.0, 0.8])
    with pytest.raises(ConfigError):
        mass_scaled(PARAMS, 0.0)


def test_steady_wind_pushes_a_hovering_vehicle_downwind_with_kD_w_squared():
    wind = np.array([0.0, 10.0, 0.0])
    xh, u_hover = trim_hover(PARAMS)
    xdot = TruthPlant(PARAMS, DT, wind_ned=wind).rates(xh, u_hover)
    np.testing.assert_allclose(xdot[State.U:State.W + 1], PARAMS.k_D * 10.0 * wind, atol=1e-12)


def test_bad_inputs_are_config_errors():
    with pytest.raises(ConfigError):
        TruthPlant(PARAMS, DT, actuator_tau_s=-0.1)
    with pytest.raises(ConfigError):
        TruthPlant(PARAMS, DT, wind_ned=(1.0, 2.0))
    with pytest.raises(ConfigError):
        TruthPlant(PARAMS, 0.0)


def test_lagged_plant_converges_to_the_continuous_lag_with_sub_steps():
    """Against the continuous system [ẋ = f(x, u_act), τ u̇_act = u_cmd − u_act] integrated tightly:
    second order in the sub-step (n_sub = 1 already within ~1e-3 m/s over 2 s of wiggling controls)."""
    from scipy.integrate import solve_ivp

    from noe.vehicle import dynamics

    tau = 0.2
    x0, u0 = trim_forward(10.0, 0.0, PARAMS)
    U = wiggly_controls(u0, 40, seed=1) * 0.5 + 0.5 * u0

    def truth(n_sub):
        plant, x, out = TruthPlant(PARAMS, DT, n_sub, actuator_tau_s=tau, u0=u0), x0.copy(), []
        for u in U:
            x = plant.step(x, u)
            out.append(x)
        return np.array(out)

    z, ref = np.r_[x0, u0], []
    for u in U:
        z = solve_ivp(lambda t, z, u=u: np.r_[dynamics(z[:12], z[12:], PARAMS), (u - z[12:]) / tau], (0.0, DT), z,
                      rtol=1e-11, atol=1e-11).y[:, -1]
        ref.append(z[:12])
    ref = np.array(ref)
    err1, err4 = np.abs(truth(1) - ref).max(), np.abs(truth(4) - ref).max()
    assert err1 < 2e-3
    assert err4 < err1 / 10.0
