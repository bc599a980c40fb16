"""An error-state Kalman filter (ESKF) for the helicopter's 12-state, hand-written (docs/navigation.md).

Nominal state (21): position p (m, NED), velocity v (m/s, NED), attitude
quaternion q (body → NED, Hamilton, scalar first), gyro bias b_g (rad/s),
accelerometer bias b_a (m/s²), horizontal wind w = (w_n, w_e) (m/s), barometer
bias b_b (m), aerodynamic model offset o = (o_x, o_y) (m/s², body).  Error state
(20): δx = [δp, δv, δθ, δb_g, δb_a, δw, δb_b, δo] with the attitude error local
(body axes): q_true = q ⊗ Exp(δθ).

Propagation is strapdown, driven by the IMU (Solà, *Quaternion kinematics for the
error-state Kalman filter*, 2017, §5.4, §7.2): with ω = ω_m − b_g, a = f_m − b_a,

    q⁺ = q ⊗ Exp(ω Δt),  a_n = ½ (R(q) + R(q⁺)) a + g_n,
    p⁺ = p + v Δt + ½ a_n Δt²,  v⁺ = v + a_n Δt,

    δp' = δv,  δv' = −R [a]× δθ − R δb_a − R n_a,  δθ' = −[ω]× δθ − δb_g − n_g,
    δb_g' = n_bg,  δb_a' = n_ba,  δw' = n_w,  δb_b' = n_bb,  δo' = n_o,

P⁺ = Φ P Φᵀ + Q_d with Φ = I + F Δt (+ the ½ F² Δt² terms of δp) and the attitude
block Exp(ω Δt)ᵀ.  Why the IMU and not the vehicle model: the truth the filter
flies in differs from the model on purpose (mass, wind, lags, gusts); the IMU
measures the motion whatever caused it, so propagation needs no force model.
The model enters only through the *aerodynamic* pseudo-measurement (below),
which is what makes the wind observable.

Measurements (``update_*``), each gated on its normalised innovation squared
NIS = rᵀ S⁻¹ r against the χ²(m) quantile ``gate_probability`` (rejected ones are
counted; after ``max_rejects`` consecutive rejections of a sensor the next is
accepted anyway, so a filter that drifted during an outage is not locked out),
with the Joseph-form update P = (I − KH) P (I − KH)ᵀ + K R Kᵀ, symmetrised, then
the error injected into the nominal and the reset Jacobian G = blockdiag(I, I −
[½ δθ]×, I) applied to P:

* GNSS position p and velocity v (two updates);
* barometric altitude −p_d + b_b;
* magnetic heading ψ(q): ∂ψ/∂δθ = [0, sin φ / cos θ, cos φ / cos θ];
* radar range r along the beam b to the map: the ray p + r b meets the terrain,
  G(r, p, b) = −(p_d + r b_d) − T(p_n + r b_n, p_e + r b_e) = 0, so
  ∂r/∂x = −(∂G/∂x) / (∂G/∂r) with ∂G/∂r = −b_d − ∇T·b_ne, ∂G/∂p = [−T_n, −T_e, −1],
  ∂G/∂b = r ∂G/∂p and ∂b/∂δθ = −R [e₃]× (body beam) or 0 (vertical beam);
* aerodynamic: the mean horizontal specific force over a control period,
  f_xy = F_xy(u) − k_D ‖V_a‖ V_a,xy + b_a,xy with V_a = Rᵀ (v − [w_n, w_e, 0]) and
  F the rotor forces of :mod:`noe.vehicle.dynamics` (what the accelerometer sees
  of drag; the vertical axis carries the thrust, whose mass scaling is unknown),
  plus the offset o: a vehicle that is not the model (blow-back of the disc with
  the airspeed, CG offset, thrust gains, lagged and delayed actuators) makes the
  model's force wrong by a slowly changing amount, which white noise cannot
  describe — without o, thousands of updates would "measure" b_a,xy (and through
  the strapdown the tilt) to a precision they do not have.  o is a random walk
  (``p0_aero_offset_mps2``, ``aero_offset_walk``; both 0 by default: o ≡ 0, the
  model vehicle).

Delayed measurements: a delayed fusion horizon (as PX4's EKF2).  The filter
state lives at t − τ, τ ≥ every sensor's latency; each measurement is fused when
the horizon reaches its time of validity (at the nearest IMU tick), in time
order, so a GNSS fix 0.1 s old is fused against the state of its own time and
nothing is approximated.  The estimate at t is that state propagated through
the buffered IMU samples of (t − τ, t]: the nominal sample by sample, the
covariance (logged, never fed back) in one step.

Hand-written rather than a library: filterpy is not installed and is barely
maintained, the error-state/quaternion reset and the delayed horizon are not in
its generic KF anyway.  The per-IMU-sample and per-update arithmetic runs in numba kernels (below), the
orchestration (queue, horizon, gating policy, statistics) in Python.
"""

from __future__ import annotations

import bisect
import math
from collections import deque
from dataclasses import dataclass, fields

import numba
import numpy as np
import scipy.stats

from noe.errors import ConfigError
from noe.units import wrap_angle
from noe.validate import finite_number
from noe.vehicle import HelicopterParams, State
from noe.world.sensors import G_MPS2, TIME_EPS_S, Measurement, ray_hit

# Error-state slices (20) and nominal-state slices (21).
EP, EV, ETH, EBG, EBA, EW = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15),
                             slice(15, 17))
EBB = 17
EO = slice(18, 20)
N_ERR = 20
NP, NV, NQ, NBG, NBA, NW = (slice(0, 3), slice(3, 6), slice(6, 10), slice(10, 13), slice(13, 16),
                            slice(16, 18))
NBB = 18
NO = slice(19, 21)
N_NOM = 21
_I3 = np.eye(3)
_NO_SAMPLES = np.zeros((0, 6))
_NO_TIMES = np.zeros(0)


# ---------------------------------------------------------------- quaternions (Hamilton, [w, x, y, z])

def skew(v) -> np.ndarray:
    """[v]× such that [v]× a = v × a."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def quat_mul(a, b) -> np.ndarray:
    """Hamilton product a ⊗ b."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def quat_exp(theta) -> np.ndarray:
    """Exp(θ): the unit quaternion of the rotation vector θ (rad)."""
    a = math.sqrt(theta[0] ** 2 + theta[1] ** 2 + theta[2] ** 2)
    if a < 1e-12:
        return np.array([1.0, 0.5 * theta[0], 0.5 * theta[1], 0.5 * theta[2]])
    s = math.sin(0.5 * a) / a
    return np.array([math.cos(0.5 * a), s * theta[0], s * theta[1], s * theta[2]])


def quat_to_rot(q) -> np.ndarray:
    """R(q) (3 × 3), body → NED."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def euler_to_quat(phi, theta, psi) -> np.ndarray:
    """Quaternion of the 3-2-1 Euler angles (rad): R = Rz(ψ) Ry(θ) Rx(φ)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def quat_to_euler(q) -> np.ndarray:
    """3-2-1 Euler angles (φ, θ, ψ) (rad) of q, ψ in (−π, π]."""
    R = quat_to_rot(q)
    return np.array([math.atan2(R[2, 1], R[2, 2]), -math.asin(max(-1.0, min(1.0, R[2, 0]))),
                     math.atan2(R[1, 0], R[0, 0])])


def attitude_error(q_hat, q_true) -> np.ndarray:
    """δθ (rad, body) with q_true = q_hat ⊗ Exp(δθ)."""
    d = quat_mul(q_hat * np.array([1.0, -1.0, -1.0, -1.0]), q_true)
    if d[0] < 0.0:
        d = -d
    v = d[1:]
    s = np.linalg.norm(v)
    if s < 1e-12:
        return 2.0 * v
    return 2.0 * math.atan2(s, d[0]) * v / s


# ---------------------------------------------------------------- compiled kernels (the filter's hot path)
#
# numba, cache=True, no fastmath (as noe.vehicle.kernels): the propagation and the update in explicit loops,
# the same formulas as the numpy they replace (tests/world/test_navigation_compiled.py keeps that numpy as the
# reference and checks the kernels against it to ~1e-12).  Sums run in another order than numpy's matmul, so
# results differ from it at round-off only.  Indices: nominal p 0:3, v 3:6, q 6:10, b_g 10:13, b_a 13:16,
# w 16:18, b_b 18, o 19:21; error δp 0:3, δv 3:6, δθ 6:9, δb_g 9:12, δb_a 12:15, δw 15:17, δb_b 17, δo 18:20.

@numba.njit(cache=True)
def _rot_into(q0, q1, q2, q3, R):
    """R ← R(q) (quat_to_rot)."""
    R[0, 0] = 1 - 2 * (q2 * q2 + q3 * q3)
    R[0, 1] = 2 * (q1 * q2 - q0 * q3)
    R[0, 2] = 2 * (q1 * q3 + q0 * q2)
    R[1, 0] = 2 * (q1 * q2 + q0 * q3)
    R[1, 1] = 1 - 2 * (q1 * q1 + q3 * q3)
    R[1, 2] = 2 * (q2 * q3 - q0 * q1)
    R[2, 0] = 2 * (q1 * q3 - q0 * q2)
    R[2, 1] = 2 * (q2 * q3 + q0 * q1)
    R[2, 2] = 1 - 2 * (q1 * q1 + q2 * q2)


@numba.njit(cache=True)
def _exp_quat(t0, t1, t2):
    """Exp(θ) as 4 floats (quat_exp)."""
    a = math.sqrt(t0 ** 2 + t1 ** 2 + t2 ** 2)
    if a < 1e-12:
        return 1.0, 0.5 * t0, 0.5 * t1, 0.5 * t2
    s = math.sin(0.5 * a) / a
    return math.cos(0.5 * a), s * t0, s * t1, s * t2


@numba.njit(cache=True)
def _mul_quat(aw, ax, ay, az, bw, bx, by, bz):
    """a ⊗ b as 4 floats (quat_mul)."""
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@numba.njit(cache=True)
def _strapdown(x, imu, dt, g, xn, R0):
    """One strapdown step (ErrorStateKF.propagate's nominal): xn ← x propagated over dt with imu = [ω_m, f_m];
    R0 ← R(q) at the start.  Returns the bias-corrected rate w and force a (3-tuples)."""
    w0, w1, w2 = imu[0] - x[10], imu[1] - x[11], imu[2] - x[12]
    a0, a1, a2 = imu[3] - x[13], imu[4] - x[14], imu[5] - x[15]
    _rot_into(x[6], x[7], x[8], x[9], R0)
    d0, d1, d2, d3 = _exp_quat(w0 * dt, w1 * dt, w2 * dt)
    q0, q1, q2, q3 = _mul_quat(x[6], x[7], x[8], x[9], d0, d1, d2, d3)
    nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0, q1, q2, q3 = q0 / nq, q1 / nq, q2 / nq, q3 / nq
    R1 = np.empty((3, 3))
    _rot_into(q0, q1, q2, q3, R1)
    for i in range(xn.shape[0]):
        xn[i] = x[i]
    for i in range(3):
        an = ((0.5 * (R0[i, 0] + R1[i, 0])) * a0 + (0.5 * (R0[i, 1] + R1[i, 1])) * a1
              + (0.5 * (R0[i, 2] + R1[i, 2])) * a2)
        if i == 2:
            an += g
        xn[i] = x[i] + x[3 + i] * dt + 0.5 * an * dt * dt
        xn[3 + i] = x[3 + i] + an * dt
    xn[6], xn[7], xn[8], xn[9] = q0, q1, q2, q3
    return (w0, w1, w2), (a0, a1, a2)


@numba.njit(cache=True)
def _propagate_cov_into(P, R0, w, a, dt, qd, Pn):
    """Pn ← Φ P Φᵀ + diag(qd) dt (ErrorStateKF.propagate_cov).  Φ is the identity but in its first 9 rows
    (δp, δv, δθ), so Φ P changes only those rows and (Φ P) Φᵀ only those columns."""
    n = P.shape[0]
    # Ra = R0 [a]×
    Ra = np.empty((3, 3))
    for i in range(3):
        Ra[i, 0] = R0[i, 1] * a[2] - R0[i, 2] * a[1]
        Ra[i, 1] = -R0[i, 0] * a[2] + R0[i, 2] * a[0]
        Ra[i, 2] = R0[i, 0] * a[1] - R0[i, 1] * a[0]
    d0, d1, d2, d3 = _exp_quat(w[0] * dt, w[1] * dt, w[2] * dt)
    E = np.empty((3, 3))
    _rot_into(d0, d1, d2, d3, E)
    Phi = np.zeros((9, n))  # the first 9 rows of Φ
    for i in range(3):
        Phi[i, i] = 1.0
        Phi[i, 3 + i] = dt
        Phi[3 + i, 3 + i] = 1.0
        Phi[6 + i, 9 + i] = -dt
        for j in range(3):
            Phi[i, 6 + j] = -0.5 * Ra[i, j] * dt * dt
            Phi[i, 12 + j] = -0.5 * R0[i, j] * dt * dt
            Phi[3 + i, 6 + j] = -Ra[i, j] * dt
            Phi[3 + i, 12 + j] = -R0[i, j] * dt
            Phi[6 + i, 6 + j] = E[j, i]
    # Row i of Φ's first 9 is zero outside these columns (ascending: the sums are the dense loop's, less its
    # exact-zero terms): δp: δp_i, δv_i, δθ, δb_a; δv: δv_i, δθ, δb_a; δθ: δθ, δb_g,i.
    cols = np.empty((9, 8), dtype=np.int64)
    ncol = np.empty(9, dtype=np.int64)
    for i in range(3):
        cols[i, 0], cols[i, 1] = i, 3 + i
        cols[3 + i, 0] = 3 + i
        for j in range(3):
            cols[i, 2 + j], cols[i, 5 + j] = 6 + j, 12 + j
            cols[3 + i, 1 + j], cols[3 + i, 4 + j] = 6 + j, 12 + j
            cols[6 + i, j] = 6 + j
        cols[6 + i, 3] = 9 + i
        ncol[i], ncol[3 + i], ncol[6 + i] = 8, 7, 4
    M = np.empty((n, n))  # Φ P
    for i in range(9):
        for j in range(n):
            acc = 0.0
            for c in range(ncol[i]):
                k = cols[i, c]
                acc += Phi[i, k] * P[k, j]
            M[i, j] = acc
    for i in range(9, n):
        for j in range(n):
            M[i, j] = P[i, j]
    for i in range(n):  # (Φ P) Φᵀ
        for j in range(9):
            acc = 0.0
            for c in range(ncol[j]):
                k = cols[j, c]
                acc += M[i, k] * Phi[j, k]
            Pn[i, j] = acc
        for j in range(9, n):
            Pn[i, j] = M[i, j]
    for i in range(n):
        Pn[i, i] += qd[i] * dt


@numba.njit(cache=True)
def _propagate_step(x, P, imu, dt, g, qd):
    """ErrorStateKF.propagate in place: x and P over dt with the IMU reading imu."""
    xn = np.empty_like(x)
    R0 = np.empty((3, 3))
    w, a = _strapdown(x, imu, dt, g, xn, R0)
    Pn = np.empty_like(P)
    _propagate_cov_into(P, R0, np.array(w), np.array(a), dt, qd, Pn)
    x[:] = xn
    P[:, :] = Pn


@numba.njit(cache=True)
def _predict(x, P, samples, times, t_h, g, qd):
    """The estimate at the last sample's time: the nominal x through every row of samples (at times), the
    covariance in one step from t_h over the span with the samples' mean (ErrorStateKF.advance's output)."""
    xo = x.copy()
    xn = np.empty_like(x)
    R = np.empty((3, 3))
    t_out = t_h
    for k in range(samples.shape[0]):
        _strapdown(xo, samples[k], times[k] - t_out, g, xn, R)
        xo[:] = xn
        t_out = times[k]
    Pn = np.empty_like(P)
    if samples.shape[0] == 0:
        Pn[:, :] = P
        return xo, Pn
    mean = np.zeros(6)
    for k in range(samples.shape[0]):
        for j in range(6):
            mean[j] += samples[k, j]
    mean /= samples.shape[0]
    _rot_into(x[6], x[7], x[8], x[9], R)
    w = np.array([mean[0] - x[10], mean[1] - x[11], mean[2] - x[12]])
    a = np.array([mean[3] - x[13], mean[4] - x[14], mean[5] - x[15]])
    _propagate_cov_into(P, R, w, a, t_out - t_h, qd, Pn)
    return xo, Pn


@numba.njit(cache=True)
def _small_inv(S):
    """S⁻¹ of a 1 × 1, 2 × 2 or 3 × 3 matrix by its adjugate (the updates' innovation covariances), else LAPACK."""
    m = S.shape[0]
    Si = np.empty((m, m))
    if m == 1:
        Si[0, 0] = 1.0 / S[0, 0]
    elif m == 2:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        Si[0, 0], Si[0, 1] = S[1, 1] / det, -S[0, 1] / det
        Si[1, 0], Si[1, 1] = -S[1, 0] / det, S[0, 0] / det
    elif m == 3:
        c00 = S[1, 1] * S[2, 2] - S[1, 2] * S[2, 1]
        c01 = S[1, 2] * S[2, 0] - S[1, 0] * S[2, 2]
        c02 = S[1, 0] * S[2, 1] - S[1, 1] * S[2, 0]
        det = S[0, 0] * c00 + S[0, 1] * c01 + S[0, 2] * c02
        Si[0, 0] = c00 / det
        Si[1, 0] = c01 / det
        Si[2, 0] = c02 / det
        Si[0, 1] = (S[0, 2] * S[2, 1] - S[0, 1] * S[2, 2]) / det
        Si[1, 1] = (S[0, 0] * S[2, 2] - S[0, 2] * S[2, 0]) / det
        Si[2, 1] = (S[0, 1] * S[2, 0] - S[0, 0] * S[2, 1]) / det
        Si[0, 2] = (S[0, 1] * S[1, 2] - S[0, 2] * S[1, 1]) / det
        Si[1, 2] = (S[0, 2] * S[1, 0] - S[0, 0] * S[1, 2]) / det
        Si[2, 2] = (S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]) / det
    else:
        Si[:, :] = np.linalg.inv(S)
    return Si


@numba.njit(cache=True)
def _innovation(P, H, Rm, r):
    """(P Hᵀ, S⁻¹, NIS = rᵀ S⁻¹ r) with S = H P Hᵀ + Rm."""
    n, m = P.shape[0], H.shape[0]
    PHt = np.empty((n, m))
    for i in range(n):
        for c in range(m):
            acc = 0.0
            for k in range(n):
                acc += P[i, k] * H[c, k]
            PHt[i, c] = acc
    S = np.empty((m, m))
    for c in range(m):
        for d in range(m):
            acc = 0.0
            for k in range(n):
                acc += H[c, k] * PHt[k, d]
            S[c, d] = acc + Rm[c, d]
    S_inv = _small_inv(S)
    nis = 0.0
    for d in range(m):
        acc = 0.0
        for c in range(m):
            acc += r[c] * S_inv[c, d]
        nis += acc * r[d]
    return PHt, S_inv, nis


@numba.njit(cache=True)
def _inject_into(x, dx):
    """The error dx (20) into the nominal x (21): additive but for q ⊗ Exp(δθ), renormalised."""
    for i in range(6):
        x[i] += dx[i]
    e0, e1, e2, e3 = _exp_quat(dx[6], dx[7], dx[8])
    q0, q1, q2, q3 = _mul_quat(x[6], x[7], x[8], x[9], e0, e1, e2, e3)
    nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    x[6], x[7], x[8], x[9] = q0 / nq, q1 / nq, q2 / nq, q3 / nq
    for i in range(9, 20):
        x[i + 1] += dx[i]


@numba.njit(cache=True)
def _joseph_update(P, x, H, Rm, r, PHt, S_inv):
    """K = P Hᵀ S⁻¹; P ← (I − K H) P (I − K H)ᵀ + K Rm Kᵀ, factored as A = P − K (H P),
    A − (A Hᵀ) Kᵀ + (K Rm) Kᵀ (H's zero columns skipped); x ← x ⊞ K r; P ← G P Gᵀ with G = I but
    I − [½ δθ]× on the attitude block; P symmetrised.  In place; returns δx."""
    n, m = P.shape[0], H.shape[0]
    nz = np.empty(n, dtype=np.int64)  # H's non-zero columns, ascending
    nnz = 0
    for k in range(n):
        for c in range(m):
            if H[c, k] != 0.0:
                nz[nnz] = k
                nnz += 1
                break
    K = np.empty((n, m))
    for i in range(n):
        for d in range(m):
            acc = 0.0
            for c in range(m):
                acc += PHt[i, c] * S_inv[c, d]
            K[i, d] = acc
    HP = np.empty((m, n))
    for c in range(m):
        for j in range(n):
            acc = 0.0
            for kk in range(nnz):
                k = nz[kk]
                acc += H[c, k] * P[k, j]
            HP[c, j] = acc
    W = np.empty((n, m))  # K Rm − A Hᵀ, A = P − K (H P) needed on H's columns only
    for i in range(n):
        for c in range(m):
            acc = 0.0
            for kk in range(nnz):
                k = nz[kk]
                a = P[i, k]
                for d in range(m):
                    a -= K[i, d] * HP[d, k]
                acc += a * H[c, k]
            kr = 0.0
            for d in range(m):
                kr += K[i, d] * Rm[d, c]
            W[i, c] = kr - acc
    B = np.empty((n, n))  # A + W Kᵀ
    for i in range(n):
        for j in range(n):
            acc = P[i, j]
            for c in range(m):
                acc -= K[i, c] * HP[c, j]
            for c in range(m):
                acc += W[i, c] * K[j, c]
            B[i, j] = acc
    dx = np.empty(n)
    for i in range(n):
        acc = 0.0
        for c in range(m):
            acc += K[i, c] * r[c]
        dx[i] = acc
    _inject_into(x, dx)
    # G = I − [½ δθ]× on rows/columns 6:9, in place on B
    h0, h1, h2 = 0.5 * dx[6], 0.5 * dx[7], 0.5 * dx[8]
    Gb = np.array([[1.0, h2, -h1], [-h2, 1.0, h0], [h1, -h0, 1.0]])
    for j in range(n):
        b6, b7, b8 = B[6, j], B[7, j], B[8, j]
        for i in range(3):
            B[6 + i, j] = Gb[i, 0] * b6 + Gb[i, 1] * b7 + Gb[i, 2] * b8
    for i in range(n):
        b6, b7, b8 = B[i, 6], B[i, 7], B[i, 8]
        for j in range(3):
            B[i, 6 + j] = b6 * Gb[j, 0] + b7 * Gb[j, 1] + b8 * Gb[j, 2]
    for i in range(n):
        for j in range(i, n):
            v = 0.5 * (B[i, j] + B[j, i])
            P[i, j] = v
            P[j, i] = v
    return dx


@numba.njit(cache=True)
def _rotor_force_xy(T, thr, thp, ttr):
    """The model's horizontal rotor force per unit mass F_xy(u) (m/s², body x, y) of the commands
    [T_MR, θ_R, θ_P, T_TR] (noe.vehicle.dynamics): the main rotor's thrust tilted by the cyclics, plus the
    tail rotor's."""
    return T * math.cos(thr) * math.sin(thp), T * math.sin(thr) + ttr


@numba.njit(cache=True)
def _aero_model(x, value, kd):
    """The aerodynamic update's prediction h (2) and Jacobian H (2 × 20) (ErrorStateKF._update_aero):
    V_a = Rᵀ (v − [w_n, w_e, 0]), h = F_xy(u) − k_D ‖V_a‖ V_a,xy + b_a,xy + o, with
    D = k_D (‖V_a‖ I + V_a V_aᵀ / ‖V_a‖) (0 at rest): ∂h/∂δv = −D_xy Rᵀ, ∂h/∂δw = D_xy Rᵀ[:, :2],
    ∂h/∂δθ = −D_xy [V_a]×, ∂h/∂δb_a,xy = ∂h/∂δo = I."""
    T, thr, thp, ttr = value[3], value[4], value[5], value[6]
    R = np.empty((3, 3))
    _rot_into(x[6], x[7], x[8], x[9], R)
    dv = np.array([x[3] - x[16], x[4] - x[17], x[5] - 0.0])
    va = np.empty(3)
    for i in range(3):
        va[i] = R[0, i] * dv[0] + R[1, i] * dv[1] + R[2, i] * dv[2]
    s = math.sqrt(va[0] * va[0] + va[1] * va[1] + va[2] * va[2])
    fx, fy = _rotor_force_xy(T, thr, thp, ttr)
    h = np.empty(2)
    h[0] = fx - kd * s * va[0] + x[13] + x[19]
    h[1] = fy - kd * s * va[1] + x[14] + x[20]
    D = np.zeros((2, 3))
    if s > 0.0:
        for i in range(2):
            for j in range(3):
                D[i, j] = kd * ((s if i == j else 0.0) + va[i] * va[j] / s)
    H = np.zeros((2, 20))
    for i in range(2):
        for j in range(3):
            DRt = D[i, 0] * R[j, 0] + D[i, 1] * R[j, 1] + D[i, 2] * R[j, 2]  # (D_xy Rᵀ)[i, j]
            H[i, 3 + j] = -DRt
            if j < 2:
                H[i, 15 + j] = DRt
        # −D_xy [V_a]×, [V_a]× = [[0, −v2, v1], [v2, 0, −v0], [−v1, v0, 0]]
        H[i, 6] = -(D[i, 1] * va[2] - D[i, 2] * va[1])
        H[i, 7] = -(-D[i, 0] * va[2] + D[i, 2] * va[0])
        H[i, 8] = -(D[i, 0] * va[1] - D[i, 1] * va[0])
        H[i, 12 + i] = 1.0
        H[i, 18 + i] = 1.0
    return h, H


@numba.njit(cache=True)
def _radar_jacobian(x, r, tn, te, body):
    """The radar update's H (1 × 20) at range r where the beam meets the map with gradient (tn, te)
    (ErrorStateKF._update_radar): ∂r/∂p = −G_p / G_r, and for the body beam ∂r/∂δθ = (−r G_p / G_r)(−R [e₃]×)."""
    R = np.empty((3, 3))
    _rot_into(x[6], x[7], x[8], x[9], R)
    if body:
        b0, b1, b2 = R[0, 2], R[1, 2], R[2, 2]
    else:
        b0, b1, b2 = 0.0, 0.0, 1.0
    gp = np.array([-tn, -te, -1.0])
    g_r = -b2 - (tn * b0 + te * b1)
    H = np.zeros((1, 20))
    for i in range(3):
        H[0, i] = -gp[i] / g_r
    if body:  # (−R [e₃]×)[i] = [−R[i, 1], R[i, 0], 0]
        s0 = 0.0
        s1 = 0.0
        for i in range(3):
            v = -r * gp[i] / g_r
            s0 += v * -R[i, 1]
            s1 += v * R[i, 0]
        H[0, 6], H[0, 7], H[0, 8] = s0, s1, 0.0
    return H


@numba.njit(cache=True)
def _mag_model(x):
    """(ψ, H (1 × 20)) of the heading update: ψ of q and ∂ψ/∂δθ = [0, sin φ / cos θ, cos φ / cos θ]."""
    R = np.empty((3, 3))
    _rot_into(x[6], x[7], x[8], x[9], R)
    phi = math.atan2(R[2, 1], R[2, 2])
    theta = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    psi = math.atan2(R[1, 0], R[0, 0])
    H = np.zeros((1, 20))
    H[0, 7] = math.sin(phi) / math.cos(theta)
    H[0, 8] = math.cos(phi) / math.cos(theta)
    return psi, H


@numba.njit(cache=True)
def _estimation_errors(x_true, x_hat, xn, P):
    """(err (9): estimate − truth in position (from x_hat), NED velocity and attitude (−δθ with
    truth = estimate ⊗ Exp(δθ)), NEES errᵀ P₉⁻¹ err, 1σ (9)) for the navigation log (Navigation._row)."""
    # euler_to_quat of the truth's (φ, θ, ψ)
    cr, sr = math.cos(0.5 * x_true[6]), math.sin(0.5 * x_true[6])
    cp, sp = math.cos(0.5 * x_true[7]), math.sin(0.5 * x_true[7])
    cy, sy = math.cos(0.5 * x_true[8]), math.sin(0.5 * x_true[8])
    t0, t1 = cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy
    t2, t3 = cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy
    R = np.empty((3, 3))
    _rot_into(t0, t1, t2, t3, R)
    err = np.empty(9)
    for i in range(3):
        err[i] = x_hat[9 + i] - x_true[9 + i]
        err[3 + i] = xn[3 + i] - (R[i, 0] * x_true[0] + R[i, 1] * x_true[1] + R[i, 2] * x_true[2])
    # attitude_error(q̂, q): d = q̂* ⊗ q, shortest, δθ = 2 atan2(‖d_v‖, d_w) d_v / ‖d_v‖
    d0, d1, d2, d3 = _mul_quat(xn[6], -xn[7], -xn[8], -xn[9], t0, t1, t2, t3)
    if d0 < 0.0:
        d0, d1, d2, d3 = -d0, -d1, -d2, -d3
    sv = math.sqrt(d1 * d1 + d2 * d2 + d3 * d3)
    if sv < 1e-12:
        k = 2.0
    else:
        k = 2.0 * math.atan2(sv, d0) / sv
    err[6], err[7], err[8] = -(k * d1), -(k * d2), -(k * d3)
    P9 = np.ascontiguousarray(P[:9, :9])
    sol = np.linalg.solve(P9, err)
    nees = 0.0
    sd = np.empty(9)
    for i in range(9):
        nees += err[i] * sol[i]
        sd[i] = math.sqrt(P9[i, i])
    return err, nees, sd


# ---------------------------------------------------------------- configuration

@dataclass(frozen=True)
class FilterConfig:
    """The filter's noise figures (SI) and its policies; :meth:`from_sensors` copies the sensors' figures.

    Process noise densities: ``gyro_noise`` (rad/s/√Hz), ``accel_noise``
    (m/s²/√Hz), ``gyro_bias_walk`` (rad/s/√s), ``accel_bias_walk`` (m/s²/√s),
    ``wind_walk`` (m/s/√s: how fast the wind the filter tracks may change —
    the preset's turbulence), ``baro_bias_walk`` (m/√s), ``aero_offset_walk``
    (m/s²/√s).  Initial 1σ:
    ``p0_pos_m`` (n, e, d), ``p0_vel_mps``, ``p0_att_rad`` (roll, pitch, yaw),
    ``p0_gyro_bias``, ``p0_accel_bias``, ``p0_wind_mps``, ``p0_baro_bias_m``,
    ``p0_aero_offset_mps2`` (the aerodynamic model's offset, body x and y; 0 with
    ``aero_offset_walk`` 0: no offset, the filter's vehicle is the model).
    Measurement 1σ: ``gnss_pos_m`` (n, e, d), ``gnss_vel_mps``, ``baro_m``,
    ``mag_rad``, ``radar_floor_m`` + ``radar_fraction`` · range; ``aero_model_mps2``
    the aerodynamic model's error (m/s², 0 disables the aerodynamic update);
    ``aero_command_window_s``: the actuators' response the model does not have (s, 0: instant
    actuators) — the update adds, per axis, the largest change of the model's rotor force F_xy(u)
    between the period's command and those of this window before it (a command step that the
    lagged, delayed rotor has not yet followed makes the model's force that wrong).
    ``gate_probability``: χ² gate; ``max_rejects``: consecutive rejections
    after which a sensor's next reading is accepted; ``radar_beam``, ``radar_max_m``
    as the altimeter's.
    """

    gyro_noise: float = math.radians(0.014)
    accel_noise: float = 175e-6 * G_MPS2
    gyro_bias_walk: float = 1e-4
    accel_bias_walk: float = 1e-3
    wind_walk: float = 0.1
    baro_bias_walk: float = 0.01
    aero_offset_walk: float = 0.0
    p0_pos_m: tuple = (1.0, 1.0, 1.0)
    p0_vel_mps: float = 0.2
    p0_att_rad: tuple = (math.radians(1.0), math.radians(1.0), math.radians(3.0))
    p0_gyro_bias: float = math.radians(0.1)
    p0_accel_bias: float = 0.05
    p0_wind_mps: float = 3.0
    p0_baro_bias_m: float = 2.0
    p0_aero_offset_mps2: float = 0.0
    gnss_pos_m: tuple = (1.5, 1.5, 3.0)
    gnss_vel_mps: float = 0.1
    baro_m: float = 0.3
    mag_rad: float = math.radians(1.0)
    radar_floor_m: float = 0.02
    radar_fraction: float = 0.01
    radar_beam: str = "body"
    radar_max_m: float = 100.0
    aero_model_mps2: float = 0.05
    aero_command_window_s: float = 0.0
    gate_probability: float = 0.9999
    max_rejects: int = 20

    def __post_init__(self):
        for f in fields(self):
            val = getattr(self, f.name)
            if f.name == "radar_beam":
                if val not in ("body", "vertical"):
                    raise ConfigError(f"FilterConfig.radar_beam must be 'body' or 'vertical', got {val!r}")
                continue
            vals = val if isinstance(val, tuple) else (val,)
            for v in vals:
                if finite_number(v, f"FilterConfig.{f.name}") < 0.0:
                    raise ConfigError(f"FilterConfig.{f.name} must be >= 0, got {val!r}")
        if not 0.0 < self.gate_probability < 1.0:
            raise ConfigError(f"FilterConfig.gate_probability must be in (0, 1), got {self.gate_probability!r}")
        if len(self.p0_pos_m) != 3 or len(self.p0_att_rad) != 3 or len(self.gnss_pos_m) != 3:
            raise ConfigError("FilterConfig: p0_pos_m, p0_att_rad and gnss_pos_m take 3 numbers each")

    @classmethod
    def from_sensors(cls, suite, **overrides) -> FilterConfig:
        """The figures of ``suite``'s IMU, GNSS, baro, magnetometer and radar (those it has), then ``overrides``."""
        kw = {}
        s = suite.by_name
        if "imu" in s:
            imu = s["imu"]
            kw.update(gyro_noise=imu.gyro_noise_density, accel_noise=imu.accel_noise_density,
                      gyro_bias_walk=imu.gyro_bias_walk, accel_bias_walk=imu.accel_bias_walk,
                      p0_gyro_bias=imu.gyro_bias_sigma, p0_accel_bias=imu.accel_bias_sigma)
        if "gnss" in s:
            g = s["gnss"]
            kw.update(gnss_pos_m=(g.sigma_horizontal_m, g.sigma_horizontal_m, g.sigma_vertical_m),
                      gnss_vel_mps=g.sigma_velocity_mps)
        if "baro" in s:
            b = s["baro"]
            kw.update(baro_m=b.sigma_m, baro_bias_walk=b.bias_walk, p0_baro_bias_m=b.bias_sigma_m)
        if "mag" in s:
            kw.update(mag_rad=s["mag"].sigma_rad)
        if "radar" in s:
            r = s["radar"]
            kw.update(radar_floor_m=r.sigma_floor_m, radar_fraction=r.sigma_fraction, radar_beam=r.beam,
                      radar_max_m=r.range_max_m)
        unknown = set(overrides) - {f.name for f in fields(cls)}
        if unknown:
            raise ConfigError(f"FilterConfig: unknown settings {sorted(unknown)}")
        kw.update(overrides)
        return cls(**kw)

    @property
    def p0_sigma(self) -> np.ndarray:
        """Initial 1σ of the 20 error states."""
        return np.concatenate([self.p0_pos_m, np.full(3, self.p0_vel_mps), self.p0_att_rad,
                               np.full(3, self.p0_gyro_bias), np.full(3, self.p0_accel_bias),
                               np.full(2, self.p0_wind_mps), [self.p0_baro_bias_m],
                               np.full(2, self.p0_aero_offset_mps2)])


# ---------------------------------------------------------------- the filter

def _t_valid(m: Measurement) -> float:
    return m.t_valid


SENSORS = ("gnss_pos", "gnss_vel", "baro", "mag", "radar", "aero")
"""The updates the filter counts, one entry each in :attr:`ErrorStateKF.stats`."""


class ErrorStateKF:
    """The error-state filter on a delayed fusion horizon (module docstring).

    ``config``: :class:`FilterConfig`; ``terrain``: the map the radar update
    ray-casts (the same surface the radar sees unless a map error is studied);
    ``params``: the vehicle's (g, k_D for the aerodynamic update);
    ``imu_rate_hz``: the IMU's rate; ``horizon_s``: τ, at least every latency.
    """

    def __init__(self, config: FilterConfig, terrain, params: HelicopterParams, imu_rate_hz: float,
                 horizon_s: float):
        self.config = config
        self.terrain = terrain
        self.params = params
        self.imu_dt = 1.0 / float(imu_rate_hz)
        self.horizon_s = float(horizon_s)
        self.g_n = np.array([0.0, 0.0, params.g])
        c = config
        self._gate = {m: float(scipy.stats.chi2.ppf(c.gate_probability, m)) for m in (1, 2, 3)}
        self._qd_density = np.concatenate([np.zeros(3), np.full(3, c.accel_noise ** 2), np.full(3, c.gyro_noise ** 2),
                                           np.full(3, c.gyro_bias_walk ** 2), np.full(3, c.accel_bias_walk ** 2),
                                           np.full(2, c.wind_walk ** 2), [c.baro_bias_walk ** 2],
                                           np.full(2, c.aero_offset_walk ** 2)])
        self._g = float(params.g)
        # The updates' constant Jacobians and noise (the config is frozen).
        self._H_pos = np.zeros((3, N_ERR))
        self._H_pos[:, EP] = _I3
        self._R_pos = np.diag(np.square(c.gnss_pos_m))
        self._H_vel = np.zeros((3, N_ERR))
        self._H_vel[:, EV] = _I3
        self._R_vel = np.eye(3) * c.gnss_vel_mps ** 2
        self._H_baro = np.zeros((1, N_ERR))
        self._H_baro[0, EP.start + 2] = -1.0
        self._H_baro[0, EBB] = 1.0
        self._R_baro = np.array([[c.baro_m ** 2]])

    # -- state ---------------------------------------------------------------------
    def reset(self, t0: float, x_nominal: np.ndarray, P0: np.ndarray | None = None) -> None:
        """Start at t0 (s) from the 21-vector ``x_nominal`` (see :func:`nominal_from_state`), P0 = diag(p0_sigma²)."""
        self.t_h = float(t0)  # the fusion horizon's time
        self.x = np.array(x_nominal, dtype=float)
        self.P = np.diag(self.config.p0_sigma ** 2) if P0 is None else np.array(P0, dtype=float, order="C")
        self._imu: deque = deque()  # (t, sample) not yet fused
        self._queue: list[Measurement] = []  # measurements not yet fused, sorted by t_valid
        self._rejects = dict.fromkeys(SENSORS, 0)
        self.stats = {s: {"accepted": 0, "rejected": 0, "forced": 0, "nis_sum": 0.0} for s in SENSORS}
        self.step_nis: dict[str, float] = {}  # NIS of each update fused in the last advance (last one per sensor)
        self.late = 0  # measurements fused after their time (a latency beyond the horizon)
        self.unpredicted = 0  # radar readings the map could not predict (beam off the map or out of range)
        self._aero_forces: deque = deque()  # (t_valid, F_xy of the command) of the recent aerodynamic updates

    def push_imu(self, t: float, sample: np.ndarray) -> None:
        """An IMU reading [ω (3), f (3)] valid over the IMU period ending at t (s)."""
        self._imu.append((float(t), np.asarray(sample, dtype=float)))

    def push(self, m: Measurement) -> None:
        """A measurement (any sensor but the IMU) to fuse when the horizon reaches its ``t_valid``."""
        bisect.insort(self._queue, m, key=_t_valid)  # after readings of the same time: as a stable sort

    def advance(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Move the horizon to t − τ fusing what is due, and return (nominal 21, P 20 × 20) predicted to t."""
        self.step_nis = {}
        target = t - self.horizon_s
        half = 0.5 * self.imu_dt
        while True:
            while self._queue and self._queue[0].t_valid <= self.t_h + half + TIME_EPS_S:
                m = self._queue.pop(0)
                if m.t_valid < self.t_h - half - TIME_EPS_S:
                    self.late += 1
                self._fuse(m)
            if self._imu and self._imu[0][0] <= target + TIME_EPS_S:
                ti, s = self._imu.popleft()
                _propagate_step(self.x, self.P, s, ti - self.t_h, self._g, self._qd_density)
                self.t_h = ti
            else:
                break
        # The output: the nominal through every buffered sample, the covariance in one step over (t − τ, t]
        # with the samples' mean (it is logged, not fed back: the fused covariance is propagated sample by sample).
        if self._imu:
            samples = np.array([s for _, s in self._imu])
            times = np.array([ti for ti, _ in self._imu])
        else:
            samples, times = _NO_SAMPLES, _NO_TIMES
        return _predict(self.x, self.P, samples, times, self.t_h, self._g, self._qd_density)

    # -- propagation -------------------------------------------------------------------
    def propagate(self, x: np.ndarray, P: np.ndarray | None, imu: np.ndarray, dt: float):
        """One strapdown step of ``dt`` (s) with the IMU reading ``imu``; new (x, P) (P None: the nominal only).

        The compiled kernels the filter runs (``_propagate_step``, ``_predict``) on copies: for tests and callers
        outside the loop."""
        x = np.array(x, dtype=float)
        imu = np.asarray(imu, dtype=float)
        if P is None:
            xn = np.empty_like(x)
            _strapdown(x, imu, float(dt), self._g, xn, np.empty((3, 3)))
            return xn, None
        P = np.array(P, dtype=float)
        _propagate_step(x, P, imu, float(dt), self._g, self._qd_density)
        return x, P

    def propagate_cov(self, P: np.ndarray, R0: np.ndarray, w: np.ndarray, a: np.ndarray, dt: float) -> np.ndarray:
        """Φ P Φᵀ + Q_d over ``dt`` (s) at attitude R0 with the bias-corrected rate w (rad/s) and force a (m/s²)."""
        Pn = np.empty((N_ERR, N_ERR))
        _propagate_cov_into(np.ascontiguousarray(P, dtype=float), np.ascontiguousarray(R0, dtype=float),
                            np.asarray(w, dtype=float), np.asarray(a, dtype=float), float(dt), self._qd_density, Pn)
        return Pn

    # -- updates -------------------------------------------------------------------
    def _fuse(self, m: Measurement) -> None:
        c = self.config
        if m.sensor == "gnss":
            self._update("gnss_pos", m.value[:3] - self.x[NP], self._H_pos, self._R_pos)
            self._update("gnss_vel", m.value[3:6] - self.x[NV], self._H_vel, self._R_vel)
        elif m.sensor == "baro":
            self._update("baro", m.value - (-self.x[NP][2] + self.x[NBB]), self._H_baro, self._R_baro)
        elif m.sensor == "mag":
            psi, H = _mag_model(self.x)
            self._update("mag", np.array([wrap_angle(float(m.value[0]) - psi)]), H, np.array([[c.mag_rad ** 2]]))
        elif m.sensor == "radar":
            self._update_radar(float(m.value[0]))
        elif m.sensor == "aero":
            if c.aero_model_mps2 > 0.0:
                self._update_aero(m.value)
        else:
            raise ConfigError(f"ErrorStateKF: no update for sensor {m.sensor!r}")

    def _update_radar(self, z: float) -> None:
        c = self.config
        x = self.x
        body = c.radar_beam == "body"
        if body:  # R(q)'s third column: the belly's +z in NED
            w, qx, qy, qz = x[6], x[7], x[8], x[9]
            b = np.array([2 * (qx * qz + w * qy), 2 * (qy * qz - w * qx), 1 - 2 * (qx * qx + qy * qy)])
        else:
            b = np.array([0.0, 0.0, 1.0])
        r, tn, te = ray_hit(self.terrain, x[NP], b, c.radar_max_m + 20.0)
        if not math.isfinite(r):
            self.unpredicted += 1
            return
        H = _radar_jacobian(x, r, tn, te, body)
        sigma = c.radar_floor_m + c.radar_fraction * r
        self._update("radar", np.array([z - r]), H, np.array([[sigma ** 2]]))

    def _update_aero(self, value: np.ndarray) -> None:
        """value = [f_x, f_y (mean, m/s²), n_samples, T_MR, θ_R, θ_P, T_TR]."""
        c = self.config
        n = value[2]
        h, H = _aero_model(self.x, np.ascontiguousarray(value, dtype=float), float(self.params.k_D))
        var = np.full(2, c.accel_noise ** 2 / self.imu_dt / max(n, 1.0) + c.aero_model_mps2 ** 2)
        if c.aero_command_window_s > 0.0:
            force = np.array(_rotor_force_xy(float(value[3]), float(value[4]), float(value[5]), float(value[6])))
            hist = self._aero_forces
            while hist and hist[0][0] < self.t_h - c.aero_command_window_s - 1e-9:
                hist.popleft()
            if hist:
                var += np.max(np.abs(np.array([f for _, f in hist]) - force), axis=0) ** 2
            hist.append((self.t_h, force))
        self._update("aero", value[:2] - h, H, np.diag(var))

    def _update(self, name: str, r: np.ndarray, H: np.ndarray, Rm: np.ndarray) -> bool:
        """Gate, then the Joseph-form update and the error injection; True if the reading was fused."""
        r = np.ascontiguousarray(r, dtype=float)
        H = np.ascontiguousarray(H, dtype=float)
        Rm = np.ascontiguousarray(Rm, dtype=float)
        PHt, S_inv, nis = _innovation(self.P, H, Rm, r)
        st = self.stats[name]
        self.step_nis[name] = nis
        if nis > self._gate[len(r)]:
            self._rejects[name] += 1
            if self._rejects[name] <= self.config.max_rejects:
                st["rejected"] += 1
                return False
            st["forced"] += 1
        else:
            st["accepted"] += 1
            st["nis_sum"] += nis
        self._rejects[name] = 0
        _joseph_update(self.P, self.x, H, Rm, r, PHt, S_inv)
        return True

    def _inject(self, dx: np.ndarray) -> None:
        _inject_into(self.x, np.ascontiguousarray(dx, dtype=float))


def nominal_from_state(x12: np.ndarray) -> np.ndarray:
    """The filter's 21-vector from a 12-state (biases, wind, baro bias, aerodynamic offset zero)."""
    xn = np.zeros(N_NOM)
    q = euler_to_quat(x12[State.PHI], x12[State.THETA], x12[State.PSI])
    xn[NP] = x12[State.N:State.D + 1]
    xn[NV] = quat_to_rot(q) @ x12[State.U:State.W + 1]
    xn[NQ] = q
    return xn


def state_from_nominal(xn: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """The 12-state the MPC reads from the filter's 21-vector and bias-corrected body rates (rad/s)."""
    return _state_from_nominal(np.ascontiguousarray(xn, dtype=float), np.ascontiguousarray(rates, dtype=float))


@numba.njit(cache=True)
def _state_from_nominal(xn, rates):
    """state_from_nominal: body velocity R(q)ᵀ v, the rates, quat_to_euler(q), the NED position."""
    R = np.empty((3, 3))
    _rot_into(xn[6], xn[7], xn[8], xn[9], R)
    x = np.empty(12)
    for i in range(3):
        x[i] = R[0, i] * xn[3] + R[1, i] * xn[4] + R[2, i] * xn[5]
        x[3 + i] = rates[i]
        x[9 + i] = xn[i]
    x[6] = math.atan2(R[2, 1], R[2, 2])
    x[7] = -math.asin(max(-1.0, min(1.0, R[2, 0])))
    x[8] = math.atan2(R[1, 0], R[0, 0])
    return x


__all__ = ["ErrorStateKF", "FilterConfig", "SENSORS", "nominal_from_state", "state_from_nominal",
           "attitude_error", "euler_to_quat", "quat_to_euler", "quat_to_rot"]
