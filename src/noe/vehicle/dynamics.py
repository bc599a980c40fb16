"""Equations of motion of the generic helicopter and their analytic Jacobians.

Per-unit-mass rigid body (docs/architecture.md "Conventions", thesis §2.2 eq. 5–12, in the
right-handed NED/FRD convention of this project):

    F_main = T_MR [cos θR sin θP, sin θR, −cos θR cos θP]     (body, m/s²)
    F_tail = [0, T_TR, 0]
    V̇ = −ω × V + R_bnᵀ [0, 0, g] + F_main + F_tail − k_D ‖V_air‖ V_air
    ω̇ = J⁻¹ (M − ω × J ω),   J = diag(Jxx, Jyy, Jzz)
    φ̇ = p + (q sinφ + r cosφ) tanθ
    θ̇ = q cosφ − r sinφ
    ψ̇ = (q sinφ + r cosφ) / cosθ
    [ṅ, ė, ḋ] = R_bn V

with R_bn = Rz(ψ) Ry(θ) Rx(φ) (body → NED) and V_air = V − R_bnᵀ w_ned
(constant wind in NED, m/s).

Input disturbance (the MPC's offset-free model, :mod:`noe.control.disturbance`):
an optional constant ``bias`` (b_n, b_e, b_d, m_p, m_q, m_r).  The first three, an
acceleration b in NED (m/s²), add to the translational dynamics, ẍ_ned = f(x, u) + b,
i.e. the body-axis acceleration gets R_bnᵀ b; the last three, an angular
acceleration m in body axes (rad/s², an unmodelled moment per inertia: a CG offset,
the rotor disc's tilt with airspeed), add to ω̇:

    V̇ = … + R_bnᵀ b,     ω̇ = … + m

and the Jacobian gets the attitude derivatives of the first term (the same rotation
derivatives as gravity's and the wind's, below); m is constant and adds nothing to
it.  Each term is evaluated only when its part is non-zero, so a zero bias (the
default, ``ZERO_BIAS``) leaves every result bit for bit as without it.  A 3-tuple
(the acceleration alone) is accepted by the public wrappers and padded with zeros.

Moment arms (body FRD, z down): hub r_MR = [0, 0, −h_R] (above the CG),
tail rotor r_TR = [−l_T, 0, 0] (behind it).  Hence

    M = r_MR × F_main + r_TR × F_tail = [h_R F_y, −h_R F_x, −l_T T_TR]

Sign conventions that follow (and are tested):
  * θ_P > 0 tilts thrust forward → u̇ > 0 and M_y < 0 (nose down, q̇ < 0);
  * θ_R > 0 tilts thrust right   → v̇ > 0 and M_x > 0 (roll right, ṗ > 0);
  * T_TR > 0 pushes the tail right → M_z < 0 (nose left, ṙ < 0).
There is no main-rotor torque reaction in this model, so the tail trims at 0.

``_f_core`` / ``_jac_core`` are the one source of these equations.  They are
written in scalar ``math`` on indexable inputs (Python lists here, numpy arrays
when compiled) with the parameters as a :class:`KernelParams`, so that
:mod:`noe.vehicle.kernels` compiles them unchanged with ``numba.njit``; run by
the interpreter (``dynamics``, ``jacobians`` and :mod:`noe.vehicle.integrate`)
they are the reference the compiled code is tested against.  The public
wrappers convert once at the boundary.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable

from noe.vehicle.params import (
    N_CONTROL,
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
    HelicopterParams,
)

ZERO_WIND = (0.0, 0.0, 0.0)
"""Calm air as the equations' ``wind`` argument: (w_n, w_e, w_d) in NED (m/s)."""
ZERO_BIAS = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
"""No input disturbance as the equations' ``bias`` argument: (b_n, b_e, b_d) in NED (m/s²) and
(m_p, m_q, m_r) in body axes (rad/s²)."""
N_BIAS = 6
"""Length of the ``bias`` argument."""


@register_jitable
def heave_thrust(thrust, k_w, w_air):
    """The main-rotor thrust (m/s²) acting at air-relative body-down velocity ``w_air`` (m/s) with heave damping
    ``k_w`` (s/m): T·(1 + k_w·w_air), not below 0 — a climb (w_air < 0) loses thrust through the inflow.  The one
    formula of the model (``HelicopterParams.k_w``) and of the truth's rotor (``noe.world.truth.RotorAero``)."""
    return max(0.0, thrust * (1.0 + k_w * w_air))


def _f_core(x, uc, pars, wind, bias=ZERO_BIAS):
    """ẋ as a 12-tuple of floats (units of x per second).  x: 12 floats, uc: 4 floats,
    pars: :class:`KernelParams`, wind: (w_n, w_e, w_d) in NED (m/s), bias: the input disturbance
    (b_n, b_e, b_d) in NED (m/s²), added as R_bnᵀ b to V̇, and (m_p, m_q, m_r) in body axes (rad/s²),
    added to ω̇ — each only when non-zero."""
    g = pars.g
    Jxx = pars.Jxx
    Jyy = pars.Jyy
    Jzz = pars.Jzz
    hR = pars.h_R
    lT = pars.l_T
    kD = pars.k_D
    u = x[X_U]
    v = x[X_V]
    w = x[X_W]
    p = x[X_P]
    q = x[X_Q]
    r = x[X_R]
    sphi = math.sin(x[X_PHI])
    cphi = math.cos(x[X_PHI])
    sth = math.sin(x[X_THETA])
    cth = math.cos(x[X_THETA])
    spsi = math.sin(x[X_PSI])
    cpsi = math.cos(x[X_PSI])
    T = uc[U_TMR]
    sR = math.sin(uc[U_THR])
    cR = math.cos(uc[U_THR])
    sP = math.sin(uc[U_THP])
    cP = math.cos(uc[U_THP])
    Ttr = uc[U_TTR]

    # R_bn = Rz(ψ) Ry(θ) Rx(φ), body → NED.
    r11 = cth * cpsi
    r12 = sphi * sth * cpsi - cphi * spsi
    r13 = cphi * sth * cpsi + sphi * spsi
    r21 = cth * spsi
    r22 = sphi * sth * spsi + cphi * cpsi
    r23 = cphi * sth * spsi - sphi * cpsi
    r31 = -sth
    r32 = sphi * cth
    r33 = cphi * cth

    # Air-relative velocity V_air = V − R_bnᵀ w_ned.
    wn = wind[0]
    we = wind[1]
    wd = wind[2]
    ua = u - (r11 * wn + r21 * we + r31 * wd)
    va = v - (r12 * wn + r22 * we + r32 * wd)
    wa = w - (r13 * wn + r23 * we + r33 * wd)
    kds = kD * math.sqrt(ua * ua + va * va + wa * wa)
    kw = pars.k_w
    if kw != 0.0:
        # Heave damping of the rotor (heave_thrust); skipped at k_w = 0 (bit-identical results).
        T = heave_thrust(T, kw, wa)

    # Rotor forces (body, per unit mass).
    Fx = T * cR * sP
    Fy = T * sR
    Fz = -T * cR * cP

    du = r * v - q * w + g * r31 + Fx - kds * ua
    dv = p * w - r * u + g * r32 + Fy + Ttr - kds * va
    dw = q * u - p * v + g * r33 + Fz - kds * wa
    bn = bias[0]
    be = bias[1]
    bd = bias[2]
    if bn != 0.0 or be != 0.0 or bd != 0.0:
        # Input disturbance b (NED) in body axes, R_bnᵀ b; skipped at b = 0 (bit-identical results).
        du = du + (r11 * bn + r21 * be + r31 * bd)
        dv = dv + (r12 * bn + r22 * be + r32 * bd)
        dw = dw + (r13 * bn + r23 * be + r33 * bd)

    # M = [h_R F_y, −h_R F_x, −l_T T_TR];  ω̇ = J⁻¹(M − ω × Jω).
    dp = (hR * Fy + (Jyy - Jzz) * q * r) / Jxx
    dq = (-hR * Fx + (Jzz - Jxx) * p * r) / Jyy
    dr = (-lT * Ttr + (Jxx - Jyy) * p * q) / Jzz
    mp = bias[3]
    mq = bias[4]
    mr = bias[5]
    if mp != 0.0 or mq != 0.0 or mr != 0.0:
        # Unmodelled moment per inertia (body, rad/s²); skipped at m = 0 (bit-identical results).
        dp = dp + mp
        dq = dq + mq
        dr = dr + mr

    qs_rc = q * sphi + r * cphi
    dphi = p + qs_rc * sth / cth
    dth = q * cphi - r * sphi
    dpsi = qs_rc / cth

    dn = r11 * u + r12 * v + r13 * w
    de = r21 * u + r22 * v + r23 * w
    dd = r31 * u + r32 * v + r33 * w
    return (du, dv, dw, dp, dq, dr, dphi, dth, dpsi, dn, de, dd)


def _jac_core(x, uc, pars, wind, J, bias=ZERO_BIAS):
    """Write [∂f/∂x | ∂f/∂u] into ``J`` (12×16, must be zero on entry); ``bias`` as in :func:`_f_core`
    (its term R_bnᵀ b depends on the attitude only; the angular part m is constant)."""
    g = pars.g
    Jxx = pars.Jxx
    Jyy = pars.Jyy
    Jzz = pars.Jzz
    hR = pars.h_R
    lT = pars.l_T
    kD = pars.k_D
    u = x[X_U]
    v = x[X_V]
    w = x[X_W]
    p = x[X_P]
    q = x[X_Q]
    r = x[X_R]
    sphi = math.sin(x[X_PHI])
    cphi = math.cos(x[X_PHI])
    sth = math.sin(x[X_THETA])
    cth = math.cos(x[X_THETA])
    spsi = math.sin(x[X_PSI])
    cpsi = math.cos(x[X_PSI])
    T = uc[U_TMR]
    sR = math.sin(uc[U_THR])
    cR = math.cos(uc[U_THR])
    sP = math.sin(uc[U_THP])
    cP = math.cos(uc[U_THP])

    r11 = cth * cpsi
    r12 = sphi * sth * cpsi - cphi * spsi
    r13 = cphi * sth * cpsi + sphi * spsi
    r21 = cth * spsi
    r22 = sphi * sth * spsi + cphi * cpsi
    r23 = cphi * sth * spsi - sphi * cpsi
    r31 = -sth
    r32 = sphi * cth
    r33 = cphi * cth

    wn = wind[0]
    we = wind[1]
    wd = wind[2]
    # Wind in body axes, w_b = R_bnᵀ w_ned.
    wbx = r11 * wn + r21 * we + r31 * wd
    wby = r12 * wn + r22 * we + r32 * wd
    wbz = r13 * wn + r23 * we + r33 * wd
    ua = u - wbx
    va = v - wby
    wa = w - wbz
    s = math.sqrt(ua * ua + va * va + wa * wa)

    # Drag Jacobian ∂(k_D s V_a)/∂V_a = k_D (s I + V_a V_aᵀ / s)  (→ 0 as s → 0).
    if s > 0.0:
        kdi = kD / s
        d11 = kD * s + kdi * ua * ua
        d22 = kD * s + kdi * va * va
        d33 = kD * s + kdi * wa * wa
        d12 = kdi * ua * va
        d13 = kdi * ua * wa
        d23 = kdi * va * wa
    else:
        d11 = 0.0
        d22 = 0.0
        d33 = 0.0
        d12 = 0.0
        d13 = 0.0
        d23 = 0.0

    # --- velocity rows -------------------------------------------------
    # ∂/∂V: from −ω×V and the drag.
    J[X_U, X_U] = -d11
    J[X_U, X_V] = r - d12
    J[X_U, X_W] = -q - d13
    J[X_V, X_U] = -r - d12
    J[X_V, X_V] = -d22
    J[X_V, X_W] = p - d23
    J[X_W, X_U] = q - d13
    J[X_W, X_V] = -p - d23
    J[X_W, X_W] = -d33
    # ∂/∂ω from −ω×V = [v r − w q, w p − u r, u q − v p].
    J[X_U, X_Q] = -w
    J[X_U, X_R] = v
    J[X_V, X_P] = w
    J[X_V, X_R] = -u
    J[X_W, X_P] = -v
    J[X_W, X_Q] = u
    # ∂/∂(φ, θ, ψ): for any NED vector c, c_b = R_bnᵀ c has
    #   ∂c_b/∂φ = c_b × e1,  ∂c_b/∂θ = c_b × a (a = [0, cosφ, −sinφ]),
    #   ∂c_b/∂ψ = c_b × (R_bnᵀ e3).
    # Gravity g_b = g [r31, r32, r33]; wind enters via −D_m (−∂w_b) = +D_m ∂w_b.
    gbx = g * r31
    gby = g * r32
    gbz = g * r33
    # gravity part
    # φ: g_b × e1 = [0, gbz, −gby]
    # θ: g_b × a  = [gby(−sφ) − gbz cφ, gbz·0 − gbx(−sφ), gbx cφ − gby·0]
    # ψ: g_b × (g_b/g) = 0
    gth_x = -gby * sphi - gbz * cphi
    gth_y = gbx * sphi
    gth_z = gbx * cphi
    # wind part: ∂w_b for φ, θ, ψ
    wph_x = 0.0
    wph_y = wbz
    wph_z = -wby
    wth_x = -wby * sphi - wbz * cphi
    wth_y = wbx * sphi
    wth_z = wbx * cphi
    # ψ: w_b × [r31, r32, r33]
    wps_x = wby * r33 - wbz * r32
    wps_y = wbz * r31 - wbx * r33
    wps_z = wbx * r32 - wby * r31
    J[X_U, X_PHI] = d11 * wph_x + d12 * wph_y + d13 * wph_z
    J[X_V, X_PHI] = gbz + d12 * wph_x + d22 * wph_y + d23 * wph_z
    J[X_W, X_PHI] = -gby + d13 * wph_x + d23 * wph_y + d33 * wph_z
    J[X_U, X_THETA] = gth_x + d11 * wth_x + d12 * wth_y + d13 * wth_z
    J[X_V, X_THETA] = gth_y + d12 * wth_x + d22 * wth_y + d23 * wth_z
    J[X_W, X_THETA] = gth_z + d13 * wth_x + d23 * wth_y + d33 * wth_z
    J[X_U, X_PSI] = d11 * wps_x + d12 * wps_y + d13 * wps_z
    J[X_V, X_PSI] = d12 * wps_x + d22 * wps_y + d23 * wps_z
    J[X_W, X_PSI] = d13 * wps_x + d23 * wps_y + d33 * wps_z
    bn = bias[0]
    be = bias[1]
    bd = bias[2]
    if bn != 0.0 or be != 0.0 or bd != 0.0:
        # Input disturbance b_b = R_bnᵀ b: ∂b_b/∂φ = b_b × e1, ∂b_b/∂θ = b_b × a,
        # ∂b_b/∂ψ = b_b × (R_bnᵀ e3), as for gravity and the wind above.
        bbx = r11 * bn + r21 * be + r31 * bd
        bby = r12 * bn + r22 * be + r32 * bd
        bbz = r13 * bn + r23 * be + r33 * bd
        J[X_V, X_PHI] += bbz
        J[X_W, X_PHI] += -bby
        J[X_U, X_THETA] += -bby * sphi - bbz * cphi
        J[X_V, X_THETA] += bbx * sphi
        J[X_W, X_THETA] += bbx * cphi
        J[X_U, X_PSI] += bby * r33 - bbz * r32
        J[X_V, X_PSI] += bbz * r31 - bbx * r33
        J[X_W, X_PSI] += bbx * r32 - bby * r31

    # --- rate rows -----------------------------------------------------
    J[X_P, X_Q] = (Jyy - Jzz) * r / Jxx
    J[X_P, X_R] = (Jyy - Jzz) * q / Jxx
    J[X_Q, X_P] = (Jzz - Jxx) * r / Jyy
    J[X_Q, X_R] = (Jzz - Jxx) * p / Jyy
    J[X_R, X_P] = (Jxx - Jyy) * q / Jzz
    J[X_R, X_Q] = (Jxx - Jyy) * p / Jzz

    # --- Euler-angle rows ----------------------------------------------
    tth = sth / cth
    sec = 1.0 / cth
    qs_rc = q * sphi + r * cphi
    qc_rs = q * cphi - r * sphi
    J[X_PHI, X_P] = 1.0
    J[X_PHI, X_Q] = sphi * tth
    J[X_PHI, X_R] = cphi * tth
    J[X_PHI, X_PHI] = qc_rs * tth
    J[X_PHI, X_THETA] = qs_rc * sec * sec
    J[X_THETA, X_Q] = cphi
    J[X_THETA, X_R] = -sphi
    J[X_THETA, X_PHI] = -qs_rc
    J[X_PSI, X_Q] = sphi * sec
    J[X_PSI, X_R] = cphi * sec
    J[X_PSI, X_PHI] = qc_rs * sec
    J[X_PSI, X_THETA] = qs_rc * tth * sec

    # --- position rows: ṗ_ned = R_bn V ---------------------------------
    J[X_N, X_U] = r11
    J[X_N, X_V] = r12
    J[X_N, X_W] = r13
    J[X_E, X_U] = r21
    J[X_E, X_V] = r22
    J[X_E, X_W] = r23
    J[X_D, X_U] = r31
    J[X_D, X_V] = r32
    J[X_D, X_W] = r33
    # φ: R_bn (e1 × V) = R_bn [0, −w, v]
    J[X_N, X_PHI] = -r12 * w + r13 * v
    J[X_E, X_PHI] = -r22 * w + r23 * v
    J[X_D, X_PHI] = -r32 * w + r33 * v
    # θ: R_bn (a × V), a × V = [cφ w + sφ v, −sφ u, −cφ u]
    ax = cphi * w + sphi * v
    ay = -sphi * u
    az = -cphi * u
    J[X_N, X_THETA] = r11 * ax + r12 * ay + r13 * az
    J[X_E, X_THETA] = r21 * ax + r22 * ay + r23 * az
    J[X_D, X_THETA] = r31 * ax + r32 * ay + r33 * az
    # ψ: e3 × (R_bn V) = [−ė, ṅ, 0]
    dn = r11 * u + r12 * v + r13 * w
    de = r21 * u + r22 * v + r23 * w
    J[X_N, X_PSI] = -de
    J[X_E, X_PSI] = dn

    # --- control columns -----------------------------------------------
    # F_x = T cR sP, F_y = T sR, F_z = −T cR cP  (T the effective thrust T·c, c = max(0, 1 + k_w w_a))
    cu = NX
    kw = pars.k_w
    c_heave = 1.0
    if kw != 0.0:
        c_heave = max(0.0, 1.0 + kw * wa)
        if c_heave > 0.0:
            # ∂(T c)/∂w_a = T k_w along the thrust direction [cR sP, sR, −cR cP]; w_a = w − w_bz, so
            # ∂w_a/∂w = 1 and ∂w_a/∂(φ, θ, ψ) = −∂w_bz/∂(φ, θ, ψ) = −(wph_z, wth_z, wps_z).
            tk = T * kw
            fx, fy, fz = tk * cR * sP, tk * sR, -tk * cR * cP
            for col, dwa in ((X_W, 1.0), (X_PHI, -wph_z), (X_THETA, -wth_z), (X_PSI, -wps_z)):
                if dwa != 0.0:
                    J[X_U, col] += fx * dwa
                    J[X_V, col] += fy * dwa
                    J[X_W, col] += fz * dwa
                    J[X_P, col] += hR * fy * dwa / Jxx
                    J[X_Q, col] += -hR * fx * dwa / Jyy
        T = heave_thrust(T, kw, wa)
    dFx_T = c_heave * cR * sP
    dFx_R = -T * sR * sP
    dFx_P = T * cR * cP
    dFy_T = c_heave * sR
    dFy_R = T * cR
    dFz_T = -c_heave * cR * cP
    dFz_R = T * sR * cP
    dFz_P = T * cR * sP
    J[X_U, cu + U_TMR] = dFx_T
    J[X_U, cu + U_THR] = dFx_R
    J[X_U, cu + U_THP] = dFx_P
    J[X_V, cu + U_TMR] = dFy_T
    J[X_V, cu + U_THR] = dFy_R
    J[X_V, cu + U_TTR] = 1.0
    J[X_W, cu + U_TMR] = dFz_T
    J[X_W, cu + U_THR] = dFz_R
    J[X_W, cu + U_THP] = dFz_P
    J[X_P, cu + U_TMR] = hR * dFy_T / Jxx
    J[X_P, cu + U_THR] = hR * dFy_R / Jxx
    J[X_Q, cu + U_TMR] = -hR * dFx_T / Jyy
    J[X_Q, cu + U_THR] = -hR * dFx_R / Jyy
    J[X_Q, cu + U_THP] = -hR * dFx_P / Jyy
    J[X_R, cu + U_TTR] = -lT / Jzz


def _as_list(a, n, what):
    """Convert a length-n vector to a list of Python floats (fast path for ndarrays)."""
    if type(a) is np.ndarray and a.shape == (n,):
        return a.tolist()
    arr = np.asarray(a, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{what} must have shape ({n},), got {arr.shape}")
    return arr.tolist()


def _wind_tuple(wind_ned):
    if wind_ned is None:
        return ZERO_WIND
    return tuple(_as_list(wind_ned, 3, "wind_ned"))


def _bias_tuple(bias_ned):
    """``bias_ned`` as the kernels take it: six floats (a 3-vector, the NED acceleration alone, is
    padded with a zero angular part)."""
    if bias_ned is None:
        return ZERO_BIAS
    if np.size(bias_ned) == 3:
        return tuple(_as_list(bias_ned, 3, "bias_ned")) + (0.0, 0.0, 0.0)
    return tuple(_as_list(bias_ned, N_BIAS, "bias_ned"))


equations = _f_core
"""The equations of motion as one scalar-``math`` function, ``equations(x, u, pars, wind, bias)`` → ẋ
(a 12-tuple): the function the compiled kernel compiles, public for code that must evaluate the very
same arithmetic in another system (the CasADi peer of ``noe bench`` re-executes it symbolically)."""


def dynamics(x, u, params: HelicopterParams, wind_ned=None, bias_ned=None) -> np.ndarray:
    """State derivative ẋ = f(x, u) (units of x per second), shape (12,).

    x: state (12,), see :class:`State`; u: control (4,), see :class:`Control`;
    wind_ned: constant wind velocity in NED (m/s), default calm; bias_ned: input-disturbance
    acceleration in NED (m/s²) added to the translational dynamics, default none.
    """
    return np.array(_f_core(_as_list(x, NX, "x"), _as_list(u, N_CONTROL, "u"),
                            params.packed, _wind_tuple(wind_ned), _bias_tuple(bias_ned)))


def jacobians(x, u, params: HelicopterParams, wind_ned=None, bias_ned=None) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobians ``(A, B) = (∂f/∂x (12×12), ∂f/∂u (12×4))`` at (x, u).

    Wind and bias are held constant (not differentiated).  Singular where f is, at
    cos θ = 0 (Euler 3-2-1 gimbal lock).
    """
    J = np.zeros((NX, NXU))
    _jac_core(_as_list(x, NX, "x"), _as_list(u, N_CONTROL, "u"), params.packed,
              _wind_tuple(wind_ned), J, _bias_tuple(bias_ned))
    return J[:, :NX], J[:, NX:]
