"""The error-state filter: its Jacobians against finite differences, its update's algebra, and the filter on a flown
truth trajectory (an MPC flight with a 45° turn at 10 m/s over hills, and a hover): error bounds, NEES consistency
over seeds, a 10 s GNSS outage."""

import math

import numpy as np
import pytest
import scipy.stats

from noe.sim.closed_loop import Route, run_closed_loop
from noe.sim.plant import HelicopterPlant
from noe.terrain.synthetic import SineHills
from noe.vehicle import HelicopterParams, State, trim_forward, trim_hover
from noe.world.estimator import (
    EBA,
    EO,
    ETH,
    EV,
    EW,
    N_ERR,
    NO,
    NQ,
    NV,
    NW,
    ErrorStateKF,
    FilterConfig,
    attitude_error,
    euler_to_quat,
    nominal_from_state,
    quat_exp,
    quat_mul,
    quat_to_euler,
    state_from_nominal,
)
from noe.world.navigation import Navigation, estimation_rms
from noe.world.sensors import Measurement

PARAMS = HelicopterParams()
DT = 0.05
HILLS = SineHills([(4.0, 400.0, 0.3), (2.0, 230.0, 1.9)])
OUTAGE = (15.0, 25.0)
SEEDS = (0, 1, 2, 3)


def _filter(**kw):
    kf = ErrorStateKF(FilterConfig(**kw), HILLS, PARAMS, 100.0, 0.1)
    x, _ = trim_forward(10.0, 0.5, PARAMS)
    x[State.PHI], x[State.THETA] = 0.15, -0.1
    x[State.N], x[State.E] = 30.0, 12.0
    x[State.D] = -(HILLS.elevation(30.0, 12.0) + 6.0)
    xn = nominal_from_state(x)
    xn[NW] = [2.0, -1.0]
    kf.reset(0.0, xn)
    return kf


def _perturbed(kf, dx):
    """The nominal ⊕ δx (the filter's own injection)."""
    saved = kf.x.copy()
    kf._inject(dx)
    out = kf.x.copy()
    kf.x = saved
    return out


def _capture_H(kf, update, *args):
    """Run one update with the gate closed at zero and return (residual, H) it would have used."""
    seen = {}

    def spy(name, r, H, R):
        seen["r"], seen["H"] = r, H
        return False

    kf._update = spy
    update(*args)
    del kf._update
    return seen["r"], seen["H"]


@pytest.mark.parametrize("beam", ["body", "vertical"])
def test_radar_jacobian_matches_finite_differences(beam):
    kf = _filter(radar_beam=beam)
    z = 0.0
    r0, H = _capture_H(kf, kf._update_radar, z)
    eps = 1e-6
    for i in list(range(0, 3)) + list(range(ETH.start, ETH.stop)):
        dx = np.zeros(N_ERR)
        dx[i] = eps
        saved = kf.x.copy()
        kf.x = _perturbed(kf, dx)
        r1, _ = _capture_H(kf, kf._update_radar, z)
        kf.x = saved
        # residual = z − h(x): its derivative is −H
        assert -(r1[0] - r0[0]) / eps == pytest.approx(H[0, i], abs=2e-5)


def test_aero_jacobian_matches_finite_differences():
    kf = _filter()
    value = np.array([-0.3, 0.1, 5.0, 10.0, 0.02, -0.03, 0.1])
    r0, H = _capture_H(kf, kf._update_aero, value)
    eps = 1e-6
    for i in list(range(EV.start, EV.stop)) + list(range(ETH.start, ETH.stop)) + list(range(EW.start, EW.stop)) \
            + [EBA.start, EBA.start + 1, EO.start, EO.start + 1]:
        dx = np.zeros(N_ERR)
        dx[i] = eps
        saved = kf.x.copy()
        kf.x = _perturbed(kf, dx)
        r1, _ = _capture_H(kf, kf._update_aero, value)
        kf.x = saved
        np.testing.assert_allclose(-(r1 - r0) / eps, H[:, i], atol=1e-6)


def test_aero_variance_carries_the_command_change_of_its_window():
    """aero_command_window_s = 0.2: the variance adds, per axis, the largest |F_xy(u) − F_xy(u_j)| over the
    commands of the last 0.2 s (F_x = T cos θ_R sin θ_P, F_y = T sin θ_R + T_TR, closed form), and nothing
    once the window has passed the step; 0 (the default) adds nothing."""
    def base(kf, n):  # the accelerometer's noise over n samples and the model's fast error
        return kf.config.accel_noise ** 2 / kf.imu_dt / n + kf.config.aero_model_mps2 ** 2

    def variance(kf, value):
        seen = {}

        def spy(name, r, H, R):
            seen["R"] = R
            return False

        kf._update = spy
        kf._update_aero(value)
        del kf._update
        return np.diag(seen["R"])

    before = np.array([0.0, 0.0, 5.0, 10.0, 0.02, -0.03, 0.1])
    after = np.array([0.0, 0.0, 5.0, 12.0, -0.05, 0.08, -0.2])  # a command step: thrust, both cyclics, tail rotor

    def fx(v):
        return v[3] * math.cos(v[4]) * math.sin(v[5])

    def fy(v):
        return v[3] * math.sin(v[4]) + v[6]

    kf = _filter(aero_command_window_s=0.2)
    np.testing.assert_allclose(variance(kf, before), base(kf, 5.0))  # the first reading: no history
    kf.t_h = 0.05
    np.testing.assert_allclose(variance(kf, after),
                               base(kf, 5.0) + np.array([fx(after) - fx(before), fy(after) - fy(before)]) ** 2)
    kf.t_h = 0.2  # the step's reading at 0.0 is still in the window
    assert np.all(variance(kf, after) > base(kf, 5.0) + 1e-4)
    kf.t_h = 0.3  # only readings of the new command (0.05, 0.2) are left in the window
    np.testing.assert_allclose(variance(kf, after), base(kf, 5.0))
    kf = _filter()
    variance(kf, before)
    kf.t_h = 0.05
    np.testing.assert_allclose(variance(kf, after), base(kf, 5.0))


def test_quaternion_helpers_round_trip():
    e = np.array([0.3, -0.4, 2.9])
    np.testing.assert_allclose(quat_to_euler(euler_to_quat(*e)), e, atol=1e-12)
    q = euler_to_quat(*e)
    d = np.array([0.01, -0.02, 0.015])
    np.testing.assert_allclose(attitude_error(q, quat_mul(q, quat_exp(d))), d, atol=1e-12)
    x, _ = trim_forward(12.0, 1.0, PARAMS)
    np.testing.assert_allclose(state_from_nominal(nominal_from_state(x), x[State.P:State.R + 1]), x, atol=1e-12)


def test_update_is_joseph_symmetric_gated_and_counted():
    kf = _filter(max_rejects=2)
    P0 = kf.P.copy()
    gnss = np.concatenate([kf.x[0:3] + [0.5, -0.3, 0.2], kf.x[NV] + 0.05])
    kf._fuse(Measurement("gnss", 0.0, 0.1, gnss))
    assert kf.stats["gnss_pos"]["accepted"] == 1 and kf.stats["gnss_vel"]["accepted"] == 1
    assert np.array_equal(kf.P, kf.P.T)
    # Positive definite on the states in play; the aerodynamic offset (1σ 0 by default: the model vehicle) stays
    # exactly zero, its covariance rows too.
    assert np.all(np.linalg.eigvalsh(kf.P[:EO.start, :EO.start]) > 0.0)
    assert not np.any(kf.P[EO]) and not np.any(kf.x[NO])
    # Position variance: the scalar Kalman answer σ² R / (σ² + R) on each axis (P0 diagonal, position uncoupled).
    s2, r2 = P0[0, 0], 1.5 ** 2
    assert kf.P[0, 0] == pytest.approx(s2 * r2 / (s2 + r2), rel=1e-9)
    # A 1 km jump is rejected twice (counted), then accepted (forced) rather than locked out.
    bad = gnss + np.array([1000.0, 0, 0, 0, 0, 0])
    for _ in range(3):
        kf._fuse(Measurement("gnss", 0.0, 0.1, bad))
    st = kf.stats["gnss_pos"]
    assert (st["rejected"], st["forced"]) == (2, 1)


def test_strapdown_with_a_perfect_imu_follows_the_truth():
    """No measurements, noise-free unbiased IMU: 10 s of dead reckoning on a trimmed flight stays on it (mm)."""
    from noe.world.sensors import Imu, SensorSuite

    x, u = trim_forward(10.0, 0.3, PARAMS)
    imu = Imu(gyro_noise_density=0.0, accel_noise_density=0.0, gyro_bias_sigma=0.0, accel_bias_sigma=0.0,
              gyro_bias_walk=0.0, accel_bias_walk=0.0)
    suite = SensorSuite([imu])
    nav = Navigation(HILLS, DT, sensors=suite, config=FilterConfig(aero_model_mps2=0.0), initial_error=False)
    plant = HelicopterPlant(PARAMS, DT)
    nav.reset(0.0, x)
    for k in range(1, 201):
        x = plant.step(x, u)
        x_hat = nav.step(k * DT, x, u)
    np.testing.assert_allclose(x_hat[State.N:State.D + 1], x[State.N:State.D + 1], atol=1e-3)
    np.testing.assert_allclose(x_hat[:6], x[:6], atol=1e-6)


# ---------------------------------------------------------------- on a flown trajectory

@pytest.fixture(scope="module")
def turn_flight():
    """An MPC flight over hills: trimmed at 10 m/s heading north, the route line 45° to the right (a gentle turn
    in the first 5 s, bank ≤ 20°), 40 s; then the navigation replayed on it with four sensor seeds and a GNSS
    outage from 15 to 25 s.  A cold start (``align_s = 0``): the filter from the truth plus an error drawn from
    its initial covariance at t = 0, so these tests see the filter converge from P0 (the alignment is tested in
    tests/world/test_navigation.py)."""
    route = Route((0.0, 0.0), (300.0, 300.0), 10.0)
    x0, _ = trim_forward(10.0, 0.0, PARAMS)
    x0[State.D] = -(HILLS.elevation(0.0, 0.0) + 6.0)
    res = run_closed_loop(HILLS, route, x0=x0, time_limit_s=40.0)
    assert len(res.t) == 801 and abs(math.degrees(res.x[-1, State.PSI]) - 45.0) < 1.0
    logs = []
    for seed in SEEDS:
        nav = Navigation.from_preset("light", seed, HILLS, DT, gnss_outages=[OUTAGE], align_s=0.0)
        nav.reset(0.0, res.x[0])
        for k in range(1, len(res.t)):
            nav.step(res.t[k], res.x[k], res.u[k - 1])
        logs.append((nav.log(), nav.summary()))
    return res, logs


def test_errors_within_bounds_with_gnss(turn_flight):
    """Bounds (RMS from 5 s, outside the outage and the 5 s after it): horizontal 1 m (GNSS 1.5 m white, averaged),
    vertical 0.1 m and AGL 0.05 m (radar 0.08 m at 6 m, 50 Hz), velocity 0.2 m/s (GNSS 0.1 m/s),
    roll/pitch 0.015 rad (a 0.05 m/s² accelerometer bias is only separable from tilt in turns: 3 × 0.05/g),
    yaw 0.01 rad (magnetometer 1°, 25 Hz)."""
    _, logs = turn_flight
    for log, summary in logs:
        t = log["t"]
        keep = (t >= 5.0) & ~((t >= OUTAGE[0]) & (t < OUTAGE[1] + 5.0))
        rms = estimation_rms({k: v[keep] for k, v in log.items()})
        assert rms["horizontal_m"] < 1.0 and rms["vertical_m"] < 0.1 and rms["agl_m"] < 0.05
        assert rms["velocity_mps"] < 0.2 and rms["roll_pitch_rad"] < 0.015 and rms["yaw_rad"] < 0.01
        assert all(u["forced"] == 0 for u in summary["updates"].values())
        assert summary["late_measurements"] == 0


def test_nees_is_consistent_over_seeds(turn_flight):
    """Average NEES (9 dof: position, velocity, attitude) at instants 5 s apart (the errors' slowest modes, the
    tilt/accelerometer-bias pair, decorrelate in about that) over four seeds: inside the two-sided 99 % interval
    of χ²(9 N)/N for the N samples."""
    _, logs = turn_flight
    samples = []
    for log, _ in logs:
        idx = np.searchsorted(log["t"], np.arange(5.0, 40.0 + 1e-9, 5.0) - 1e-9)
        samples += list(log["nees"][idx])
    n = len(samples)
    lo, hi = (scipy.stats.chi2.ppf(p, 9 * n) / n for p in (0.005, 0.995))
    assert lo < np.mean(samples) < hi, (lo, np.mean(samples), hi)


def test_gnss_outage_of_10_s_is_survived(turn_flight):
    """Dead reckoning on the IMU with the radar altimeter, magnetometer and baro, 10 s without GNSS.

    Horizontal error growth bound: velocity known to σ_v ≈ 0.1 m/s and horizontal acceleration (tilt and
    accelerometer bias together, which GNSS velocity observes) to σ_a ≈ 0.02 m/s² when the outage starts give
    σ_v T + ½ σ_a T² = 2 m after T = 10 s; the filter's own 1σ at the outage's end is ≈ 1.15 m.  The test: the
    error stays below 3.5 m and below 3 of the filter's σ throughout (a consistent filter exceeds 3σ in 2-D with
    odds e^{-4.5} ≈ 1 %), AGL error below 0.15 m (the radar keeps measuring it), and within 5 s of GNSS's
    return the horizontal error is back under 1 m."""
    _, logs = turn_flight
    for log, _ in logs:
        t = log["t"]
        out = (t >= OUTAGE[0]) & (t <= OUTAGE[1] + 0.1)
        assert not np.any(log["gnss_avail"][(t >= OUTAGE[0] + 0.15) & (t <= OUTAGE[1] + 0.05)])
        eh = np.hypot(log["err_n"], log["err_e"])
        sd = np.hypot(log["sd_n"], log["sd_e"])
        assert np.max(eh[out]) < 3.5 and np.all(eh[out] < 3.0 * sd[out])
        assert np.max(np.abs(log["agl_est"] - log["agl_true"])[out]) < 0.15
        assert np.max(sd[out]) > 0.8  # the filter knows it is dead reckoning
        after = (t >= OUTAGE[1] + 5.0) & (t <= OUTAGE[1] + 10.0)
        assert np.max(eh[after]) < 1.0


def test_hover_errors_within_bounds():
    """30 s of hover at trim (no turn, so heading rests on the magnetometer; bounds as in forward flight)."""
    x, u = trim_hover(PARAMS, heading_rad=1.0)
    x[State.D] = -(HILLS.elevation(0.0, 0.0) + 6.0)
    plant = HelicopterPlant(PARAMS, DT)
    nav = Navigation.from_preset("light", 5, HILLS, DT)
    nav.reset(0.0, x)
    for k in range(1, 601):
        x = plant.step(x, u)
        nav.step(k * DT, x, u)
    log = nav.log()
    rms = estimation_rms(log, t_from=5.0)
    assert rms["horizontal_m"] < 1.0 and rms["vertical_m"] < 0.1 and rms["agl_m"] < 0.05
    assert rms["velocity_mps"] < 0.2 and rms["roll_pitch_rad"] < 0.015 and rms["yaw_rad"] < 0.01
    assert 3.0 < rms["mean_nees"] < 20.0
    assert np.all(np.abs(log["wind_n"][-20:]) < 3.0)
    assert nav.filter.x[NQ].shape == (4,)


# ---------------------------------------------------------------- on a vehicle that is not the model

@pytest.fixture(scope="module")
def truth_flight():
    """The turn flight flown by the moderate world's truth plant (drawn vehicle ±10 %, blow-back, CG offset, lags,
    delay; 5 m/s mean wind and moderate turbulence) with the MPC reading the truth, 60 s."""
    from noe.sim import initial_state
    from noe.world import TruthPlant, world_preset

    route = Route((0.0, 0.0), (600.0, 600.0), 10.0)
    x0, _ = trim_forward(10.0, 0.0, PARAMS)
    x0[State.D] = -(HILLS.elevation(0.0, 0.0) + 6.0)
    _, u_trim = initial_state(HILLS, route, PARAMS)
    atm, kw = world_preset("moderate", 3, PARAMS, dt=DT, terrain=HILLS, mean_wind_mps=5.0, spread=0.1)
    res = run_closed_loop(HILLS, route, x0=x0, time_limit_s=60.0, supervise=True,
                          plant=TruthPlant(dt=DT, atmosphere=atm, u0=u_trim, **kw))
    assert len(res.t) == 1201, res.message
    return res


def _replay(res, seed, **overrides):
    from noe.world.navigation import PRESETS
    from noe.world.sensors import SensorSuite

    suite = SensorSuite.default(HILLS, seed)
    nav = Navigation(HILLS, DT, sensors=suite, config=FilterConfig.from_sensors(suite, **{**PRESETS["moderate"],
                                                                                          **overrides}), seed=seed,
                     align_s=0.0)  # a cold start, as the turn flight's: the filter from P0
    nav.reset(0.0, res.x[0])
    for k in range(1, len(res.t)):
        nav.step(res.t[k], res.x[k], res.u[k - 1])
    return nav.log(), nav.summary()


def test_nees_is_consistent_on_a_vehicle_that_is_not_the_model(truth_flight):
    """On the drawn truth vehicle the model's rotor force is off by a slow offset (blow-back ∝ airspeed, CG, gains).
    With the offset state (the moderate preset) the NEES at instants 5 s apart from 10 s over three seeds lies
    inside the two-sided 99 % interval of χ²(9 N)/N.  Without it and without the actuators' window
    (aero_command_window_s 0: the model's force then leads the lagged rotor after every command step, and the
    aerodynamic update "measures" the accelerometer bias and, through the strapdown, the tilt) it lies far above:
    beyond the 1 − 1e-9 quantile of the same χ²(9 N)/N, a rejection no consistent filter makes but once in 10⁹
    (measured 20.0 against 14.2; 27.4 before the inner loop's yaw damping changed the flight — the test's
    earlier bound, twice the 99.5 % quantile, was a ratio with no probability behind it).  The window alone
    brings it back inside on this flight."""
    def mean_nees(**overrides):
        samples = []
        for seed in (0, 1, 2):
            log, _ = _replay(truth_flight, seed, **overrides)
            idx = np.searchsorted(log["t"], np.arange(10.0, 60.0 + 1e-9, 5.0) - 1e-9)
            samples += list(log["nees"][idx])
        n = len(samples)
        return np.mean(samples), [scipy.stats.chi2.ppf(p, 9 * n) / n for p in (0.005, 0.995, 1.0 - 1e-9)]

    nees, (lo, hi, _) = mean_nees()
    assert lo < nees < hi, (lo, nees, hi)
    without, (_, _, far) = mean_nees(p0_aero_offset_mps2=0.0, aero_offset_walk=0.0, aero_command_window_s=0.0)
    assert without > far, (without, far)
    window_only, _ = mean_nees(p0_aero_offset_mps2=0.0, aero_offset_walk=0.0)
    assert lo < window_only < hi, (lo, window_only, hi)
