"""The navigation's compiled kernels against the numpy they replaced (the reference forms below).

The filter's propagation, update and aerodynamic model (noe.world.estimator), the truth interpolation,
the radar's ray cast and the terrain lookup (noe.world.sensors) run compiled (numba).  They are the same
formulas with the sums in another order, so they must equal the numpy forms to round-off: ~1e-12 relative
(1e-12 of the largest entry for matrices, whose small entries are sums of cancelling terms).
"""

import math

import numpy as np
import pytest

from noe.terrain import LocalFrame, LocalTerrain
from noe.terrain.synthetic import Ramp
from noe.units import wrap_angle
from noe.vehicle import HelicopterParams, State, body_to_ned, velocity_ned
from noe.world.estimator import (
    EBA,
    EBG,
    EO,
    EP,
    ETH,
    EV,
    EW,
    N_ERR,
    NBA,
    NBG,
    NO,
    NP,
    NQ,
    NV,
    NW,
    ErrorStateKF,
    FilterConfig,
    _aero_model,
    _estimation_errors,
    _innovation,
    _joseph_update,
    _mag_model,
    _predict,
    _propagate_step,
    _radar_jacobian,
    attitude_error,
    euler_to_quat,
    quat_exp,
    quat_mul,
    quat_to_euler,
    quat_to_rot,
    skew,
)
from noe.world.sensors import (
    TruthInterpolator,
    _ray_hit_generic,
    _wrap,
    elevation_or_nan,
    ray_hit,
)

PARAMS = HelicopterParams()
G = PARAMS.g
RTOL = 1e-12


def _close(a, b, rtol=RTOL):
    """|a − b| ≤ rtol · max|b| (entry-wise against the largest entry: relative for the matrix as a whole)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    scale = max(float(np.max(np.abs(b))), 1e-300)
    assert np.max(np.abs(a - b)) <= rtol * scale, float(np.max(np.abs(a - b)) / scale)


# ---------------------------------------------------------------- the numpy reference forms (the filter before
# it was compiled, ErrorStateKF.propagate / propagate_cov / _update / _update_aero, and TruthInterpolator)

def ref_propagate_cov(P, R0, w, a, dt, qd):
    Phi = np.eye(N_ERR)
    Ra = R0 @ skew(a)
    Phi[EP, EV] = np.eye(3) * dt
    Phi[EP, ETH] = -0.5 * Ra * dt * dt
    Phi[EP, EBA] = -0.5 * R0 * dt * dt
    Phi[EV, ETH] = -Ra * dt
    Phi[EV, EBA] = -R0 * dt
    Phi[ETH, ETH] = quat_to_rot(quat_exp(w * dt)).T
    Phi[ETH, EBG] = -np.eye(3) * dt
    Pn = Phi @ P @ Phi.T
    Pn[np.diag_indices(N_ERR)] += qd * dt
    return Pn


def ref_propagate(x, P, imu, dt, qd, g=G):
    w = imu[:3] - x[NBG]
    a = imu[3:] - x[NBA]
    q = x[NQ]
    R0 = quat_to_rot(q)
    q1 = quat_mul(q, quat_exp(w * dt))
    q1 /= math.sqrt(q1 @ q1)
    R1 = quat_to_rot(q1)
    a_n = 0.5 * (R0 + R1) @ a + np.array([0.0, 0.0, g])
    xn = x.copy()
    xn[NP] = x[NP] + x[NV] * dt + 0.5 * a_n * dt * dt
    xn[NV] = x[NV] + a_n * dt
    xn[NQ] = q1
    return xn, (None if P is None else ref_propagate_cov(P, R0, w, a, dt, qd))


def ref_inject(x, dx):
    x = x.copy()
    x[NP] += dx[EP]
    x[NV] += dx[EV]
    q = quat_mul(x[NQ], quat_exp(dx[ETH]))
    x[NQ] = q / np.linalg.norm(q)
    x[NBG] += dx[EBG]
    x[NBA] += dx[EBA]
    x[NW] += dx[EW]
    x[18] += dx[17]
    x[NO] += dx[EO]
    return x


def ref_update(x, P, r, H, Rm):
    PHt = P @ H.T
    S = H @ PHt + Rm
    S_inv = np.linalg.inv(S)
    nis = float(r @ S_inv @ r)
    K = PHt @ S_inv
    IKH = np.eye(N_ERR) - K @ H
    P = IKH @ P @ IKH.T + K @ Rm @ K.T
    dx = K @ r
    x = ref_inject(x, dx)
    Gm = np.eye(N_ERR)
    Gm[ETH, ETH] = np.eye(3) - skew(0.5 * dx[ETH])
    P = Gm @ P @ Gm.T
    return nis, x, 0.5 * (P + P.T)


def ref_aero(x, value, kd):
    T, thr, thp, ttr = value[3:7]
    R = quat_to_rot(x[NQ])
    va = R.T @ (x[NV] - np.array([x[NW][0], x[NW][1], 0.0]))
    s = float(np.linalg.norm(va))
    F = np.array([T * math.cos(thr) * math.sin(thp), T * math.sin(thr) + ttr])
    h = F - kd * s * va[:2] + x[NBA][:2] + x[NO]
    dD = kd * (s * np.eye(3) + np.outer(va, va) / s) if s > 0.0 else np.zeros((3, 3))
    H = np.zeros((2, N_ERR))
    H[:, EV] = -dD[:2] @ R.T
    H[:, EW] = dD[:2] @ R.T[:, :2]
    H[:, ETH] = -dD[:2] @ skew(va)
    H[:, EBA.start:EBA.start + 2] = np.eye(2)
    H[:, EO] = np.eye(2)
    return h, H


def ref_interpolate(t, t0, x0, t1, x1, g=G):
    h = t1 - t0
    v0, v1 = velocity_ned(x0), velocity_ned(x1)
    a_ned = (v1 - v0) / h - np.array([0.0, 0.0, g])
    p0, p1 = x0[State.N:State.D + 1], x1[State.N:State.D + 1]
    e0 = x0[State.PHI:State.PSI + 1]
    de = np.array([wrap_angle(float(d)) for d in x1[State.PHI:State.PSI + 1] - e0])
    w0, w1 = x0[State.P:State.R + 1], x1[State.P:State.R + 1]
    s = min(1.0, max(0.0, (t - t0) / h))
    s2, s3 = s * s, s * s * s
    pos = (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * h * v1
    euler = e0 + s * de
    euler[2] = wrap_angle(float(euler[2]))
    return pos, (1 - s) * v0 + s * v1, euler, (1 - s) * w0 + s * w1, body_to_ned(*euler).T @ a_ned


# ---------------------------------------------------------------- random but plausible filter states

def _state(rng):
    x = np.zeros(21)
    x[NP] = rng.normal(0.0, 100.0, 3)
    x[NV] = rng.normal(0.0, 8.0, 3)
    q = rng.normal(size=4)
    x[NQ] = q / np.linalg.norm(q)
    x[NBG] = rng.normal(0.0, 2e-3, 3)
    x[NBA] = rng.normal(0.0, 0.05, 3)
    x[NW] = rng.normal(0.0, 3.0, 2)
    x[18] = rng.normal(0.0, 2.0)
    x[NO] = rng.normal(0.0, 0.3, 2)
    return x


def _cov(rng):
    sd = np.exp(rng.uniform(np.log(1e-4), np.log(3.0), N_ERR))
    C = np.corrcoef(rng.normal(size=(N_ERR, 3 * N_ERR)))  # a random correlation matrix, well conditioned
    return C * np.outer(sd, sd)


def _imu(rng):
    return np.concatenate([rng.normal(0.0, 0.3, 3), rng.normal(0.0, 1.0, 3) + [0.0, 0.0, -G]])


QD = np.concatenate([np.zeros(3), np.full(3, 1e-6), np.full(3, 6e-8), np.full(3, 1e-8), np.full(3, 1e-6),
                     np.full(2, 0.04), [1e-4], np.full(2, 4e-4)])


@pytest.mark.parametrize("seed", range(5))
def test_compiled_propagation_equals_the_numpy_form(seed):
    rng = np.random.default_rng(seed)
    x, P = _state(rng), _cov(rng)
    for dt in (0.01, 0.005, 0.0):
        imu = _imu(rng)
        x_ref, P_ref = ref_propagate(x, P, imu, dt, QD)
        xc, Pc = x.copy(), P.copy()
        _propagate_step(xc, Pc, imu, dt, G, QD)
        _close(xc, x_ref)
        _close(Pc, P_ref)


def test_compiled_propagation_chained_over_a_second_stays_at_round_off():
    """100 steps of 10 ms from one state: the numpy and compiled chains do not drift apart."""
    rng = np.random.default_rng(7)
    x, P = _state(rng), _cov(rng)
    xr, Pr = x.copy(), P.copy()
    for _ in range(100):
        imu = _imu(rng)
        xr, Pr = ref_propagate(xr, Pr, imu, 0.01, QD)
        _propagate_step(x, P, imu, 0.01, G, QD)
    _close(x, xr, 1e-11)
    _close(P, Pr, 1e-11)


def test_compiled_prediction_equals_the_numpy_form():
    """ErrorStateKF.advance's output: the nominal through the buffered samples, P in one step with their mean."""
    rng = np.random.default_rng(3)
    x, P = _state(rng), _cov(rng)
    samples = np.array([_imu(rng) for _ in range(10)])
    times = 2.0 + 0.01 * np.arange(1, 11)
    xo, Po = _predict(x, P, samples, times, 2.0, G, QD)
    xr, t = x.copy(), 2.0
    for ti, s in zip(times, samples):
        xr, _ = ref_propagate(xr, None, s, ti - t, QD)
        t = ti
    mean = samples.mean(axis=0)
    Pr = ref_propagate_cov(P, quat_to_rot(x[NQ]), mean[:3] - x[NBG], mean[3:] - x[NBA], t - 2.0, QD)
    _close(xo, xr)
    _close(Po, Pr)
    xo, Po = _predict(x, P, np.zeros((0, 6)), np.zeros(0), 2.0, G, QD)  # nothing buffered: the horizon's own
    np.testing.assert_array_equal(xo, x)
    np.testing.assert_array_equal(Po, P)


def test_filter_propagate_is_the_compiled_step():
    kf = ErrorStateKF(FilterConfig(), Ramp(0.1), PARAMS, 100.0, 0.1)
    rng = np.random.default_rng(11)
    x, P, imu = _state(rng), _cov(rng), _imu(rng)
    xr, Pr = ref_propagate(x, P, imu, 0.01, kf._qd_density)
    xc, Pc = kf.propagate(x, P, imu, 0.01)
    _close(xc, xr)
    _close(Pc, Pr)
    _close(kf.propagate(x, None, imu, 0.01)[0], xr)
    w, a = imu[:3] - x[NBG], imu[3:] - x[NBA]
    _close(kf.propagate_cov(P, quat_to_rot(x[NQ]), w, a, 0.01), ref_propagate_cov(P, quat_to_rot(x[NQ]), w, a, 0.01,
                                                                                  kf._qd_density))


@pytest.mark.parametrize("m", [1, 2, 3])
def test_compiled_update_equals_the_numpy_joseph_form(m):
    rng = np.random.default_rng(20 + m)
    for _ in range(5):
        x, P = _state(rng), _cov(rng)
        H = np.zeros((m, N_ERR))
        cols = rng.choice(N_ERR, size=4, replace=False)
        H[:, cols] = rng.normal(size=(m, 4))
        H[:, ETH] += rng.normal(size=(m, 3))  # the attitude reset Jacobian has work to do
        Rm = np.diag(rng.uniform(0.01, 1.0, m))
        r = rng.normal(size=m)
        nis_ref, x_ref, P_ref = ref_update(x, P, r, H, Rm)
        PHt, S_inv, nis = _innovation(P, H, Rm, r)
        assert nis == pytest.approx(nis_ref, rel=1e-11)
        xc, Pc = x.copy(), P.copy()
        _joseph_update(Pc, xc, H, Rm, r, PHt, S_inv)
        _close(xc, x_ref)
        _close(Pc, P_ref, 1e-11)  # the factored Joseph form cancels P's largest entries against K H P
        np.testing.assert_array_equal(Pc, Pc.T)


def test_compiled_aero_model_equals_the_numpy_form():
    rng = np.random.default_rng(5)
    value = np.array([-0.3, 0.1, 5.0, 10.0, 0.02, -0.03, 0.1])
    for _ in range(10):
        x = _state(rng)
        h, H = _aero_model(x, value, PARAMS.k_D)
        h_ref, H_ref = ref_aero(x, value, PARAMS.k_D)
        _close(h, h_ref)
        _close(H, H_ref)
    x[NV] = [x[NW][0], x[NW][1], 0.0]  # at rest in the air: no drag, no drag derivative
    h, H = _aero_model(x, value, PARAMS.k_D)
    h_ref, H_ref = ref_aero(x, value, PARAMS.k_D)
    _close(h, h_ref)
    np.testing.assert_array_equal(H, H_ref)


def test_compiled_truth_interpolation_equals_the_numpy_form():
    rng = np.random.default_rng(9)
    for _ in range(5):
        x0 = np.concatenate([rng.normal(0, 10, 3), rng.normal(0, 0.3, 3), rng.normal(0, 0.2, 2),
                             [rng.choice([3.1, -3.1, 0.5])], rng.normal(0, 100, 3)])
        x1 = x0 + np.concatenate([rng.normal(0, 0.3, 6), rng.normal(0, 0.02, 2), [0.08], rng.normal(0, 0.5, 3)])
        interp = TruthInterpolator(1.0, x0, 1.05, x1)
        for t in (1.0, 1.01, 1.0337, 1.05, 1.06):
            got = interp(t)
            for a, b in zip((got.pos_ned, got.vel_ned, got.euler, got.rates, got.specific_force),
                            ref_interpolate(t, 1.0, x0, 1.05, x1)):
                _close(a, b)


def test_compiled_wrap_is_wrap_angle():
    for a in (0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 1e-17, -1e-17, 7.5, -7.5, 2 * math.pi, 1e6):
        assert _wrap(a) == wrap_angle(a)


@pytest.fixture(scope="module")
def grid_terrain():
    """A LocalTerrain (the flights' kind of map, compiled ray cast) of steep random hills, 40 m posts."""
    rng = np.random.default_rng(2)
    n, e = np.meshgrid(np.arange(30) * 40.0, np.arange(25) * 40.0, indexing="ij")
    values = 300.0 + 40.0 * np.sin(n / 150.0) * np.cos(e / 110.0) + rng.normal(0.0, 4.0, n.shape)
    return LocalTerrain(LocalFrame(46.2, -121.5), -200.0, 100.0, 40.0, values)


def test_compiled_ray_cast_equals_the_generic_one(grid_terrain):
    rng = np.random.default_rng(4)
    n_min, n_max, e_min, e_max = grid_terrain.bounds
    hits = nones = 0
    for _ in range(400):
        pn, pe = rng.uniform(n_min - 20.0, n_max + 20.0), rng.uniform(e_min - 20.0, e_max + 20.0)
        ground = elevation_or_nan(grid_terrain, pn, pe)
        agl = rng.choice([rng.uniform(0.5, 12.0), rng.uniform(-2.0, 150.0)])
        pos = np.array([pn, pe, -((ground if math.isfinite(ground) else 300.0) + agl)])
        phi, theta, psi = rng.normal(0.0, 0.4), rng.normal(0.0, 0.4), rng.uniform(-math.pi, math.pi)
        b = body_to_ned(phi, theta, psi)[:, 2].copy()
        got = ray_hit(grid_terrain, pos, b, 100.0)
        ref = _ray_hit_generic(grid_terrain, pos, b, 100.0)
        if math.isnan(ref[0]):
            assert all(math.isnan(v) for v in got)
            nones += 1
        else:
            # The root to Newton's 1e-6 m from the same start: the same iterations, round-off apart.
            assert got[0] == pytest.approx(ref[0], rel=1e-12, abs=1e-11)
            assert got[1:] == pytest.approx(ref[1:], rel=1e-10, abs=1e-12)
            hits += 1
    assert hits > 150 and nones > 50  # both kinds of ray were tried (off the map, too high, below ground)


def test_compiled_terrain_lookup_equals_the_surface(grid_terrain):
    rng = np.random.default_rng(6)
    n_min, n_max, e_min, e_max = grid_terrain.bounds
    for n, e in zip(rng.uniform(n_min, n_max, 200), rng.uniform(e_min, e_max, 200)):
        assert elevation_or_nan(grid_terrain, n, e) == pytest.approx(grid_terrain.elevation(n, e), rel=1e-13)
    assert elevation_or_nan(grid_terrain, n_max, e_max) == pytest.approx(grid_terrain.elevation(n_max, e_max),
                                                                         rel=1e-13)
    assert math.isnan(elevation_or_nan(grid_terrain, n_max + 1.0, e_min))
    assert math.isnan(elevation_or_nan(grid_terrain, math.nan, e_min))
    hills = Ramp(0.1, height_m=30.0)  # any other surface: its own method
    assert elevation_or_nan(hills, 10.0, 20.0) == hills.elevation(10.0, 20.0)


def ref_radar_H(x, r, tn, te, body):
    R = quat_to_rot(x[NQ])
    b = R[:, 2] if body else np.array([0.0, 0.0, 1.0])
    G_p = np.array([-tn, -te, -1.0])
    G_r = -b[2] - (tn * b[0] + te * b[1])
    H = np.zeros((1, N_ERR))
    H[0, EP] = -G_p / G_r
    if body:
        e3x = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        H[0, ETH] = (-r * G_p / G_r) @ (-R @ e3x)
    return H


def ref_errors(x, x_hat, xn, P):
    q_true = euler_to_quat(x[State.PHI], x[State.THETA], x[State.PSI])
    v_true = quat_to_rot(q_true) @ x[State.U:State.W + 1]
    err = np.concatenate([x_hat[State.N:State.D + 1] - x[State.N:State.D + 1], xn[NV] - v_true,
                          -attitude_error(xn[NQ], q_true)])
    P9 = P[:9, :9]
    return err, float(err @ np.linalg.solve(P9, err)), np.sqrt(np.diag(P9))


def test_compiled_radar_mag_and_log_kernels_equal_the_numpy_forms():
    rng = np.random.default_rng(8)
    for _ in range(10):
        x, P = _state(rng), _cov(rng)
        r, tn, te = rng.uniform(1.0, 60.0), rng.normal(0.0, 0.3), rng.normal(0.0, 0.3)
        for body in (True, False):
            _close(_radar_jacobian(x, r, tn, te, body), ref_radar_H(x, r, tn, te, body))
        phi, theta, psi = quat_to_euler(x[NQ])
        psi_c, H = _mag_model(x)
        assert psi_c == pytest.approx(psi, rel=1e-14, abs=1e-15)
        _close(H[0, ETH], [0.0, math.sin(phi) / math.cos(theta), math.cos(phi) / math.cos(theta)])
        assert not H[0, :6].any() and not H[0, 9:].any()
        x12 = np.concatenate([rng.normal(0, 5, 3), rng.normal(0, 0.3, 3), rng.normal(0, 0.3, 3), rng.normal(0, 50, 3)])
        x_hat = x12 + rng.normal(0.0, 0.5, 12)
        for got, ref in zip(_estimation_errors(x12, x_hat, x, P), ref_errors(x12, x_hat, x, P)):
            _close(got, ref, 1e-11)  # NEES: a 9 × 9 solve
