"""Trim: steady, straight, unaccelerated flight solved numerically.

Unknowns ``z = [φ, θ, T_MR, θ_R, θ_P, T_TR]``.  The body rates are zero, the
heading is given, and the body velocity follows from the prescribed NED
ground velocity and the attitude, ``V = R_bnᵀ v_ned``.  The six equations are
``V̇ = 0`` and ``ω̇ = 0``; the Euler rates vanish with ω = 0 and the position
rate equals ``v_ned`` by construction.  Solved by ``scipy.optimize.root``
(Powell hybrid) with the analytic Jacobian, then polished by Newton steps;
the result is checked against the full state derivative (‖residual‖ < 1e-9).

Physics to expect (no main-rotor torque reaction in this model): the moments
vanish only with zero cyclic and zero tail thrust, so the body tilts to point
the thrust against gravity plus drag; level flight at speed V gives
θ = −atan(k_D V²/g), T_MR = √(g² + (k_D V²)²).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.optimize

from noe.errors import ConfigError
from noe.units import wrap_angle
from noe.validate import finite_number
from noe.vehicle.dynamics import dynamics, jacobians
from noe.vehicle.params import N_CONTROL, N_STATE, Control, HelicopterParams, State

TRIM_TOL = 1e-9
"""Bound on ‖ẋ − [0…0, v_ned]‖₂ that a returned trim satisfies (SI units)."""

TRIM_MAX_ATTITUDE = math.radians(85.0)
"""Largest |φ|, |θ| (rad) accepted for a trim; beyond it the Euler 3-2-1
parametrisation nears gimbal lock (θ = ±90°) and the flight is not meaningful."""

_ACC = slice(State.U, State.R + 1)  # rows of ẋ that are accelerations (V̇, ω̇)
_VEL = slice(State.U, State.W + 1)


def body_to_ned(phi, theta, psi) -> np.ndarray:
    """R (3 × 3) taking body (FRD) vectors to NED for Euler angles 3-2-1 (rad)."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    ss, cs = math.sin(psi), math.cos(psi)
    return np.array([
        [ct * cs, sf * st * cs - cf * ss, cf * st * cs + sf * ss],
        [ct * ss, sf * st * ss + cf * cs, cf * st * ss - sf * cs],
        [-st, sf * ct, cf * ct],
    ])


def velocity_ned(x) -> np.ndarray:
    """Ground velocity R_bn V (3, NED, m/s) of state x (12,).  Its compiled twin for numba code is
    :func:`noe.vehicle.kernels.ground_velocity` (the same products; the sums may round differently)."""
    return body_to_ned(x[State.PHI], x[State.THETA], x[State.PSI]) @ x[_VEL]


def course_over_ground(x, min_speed_mps: float = 1.0) -> float:
    """Course (rad from north) of the ground velocity of state x; its heading ψ below ``min_speed_mps``."""
    v = velocity_ned(x)
    if math.hypot(v[0], v[1]) < min_speed_mps:
        return float(x[State.PSI])
    return math.atan2(v[1], v[0])


def _state(z, psi, v_ned):
    x = np.zeros(N_STATE)
    x[State.PHI] = z[0]
    x[State.THETA] = z[1]
    x[State.PSI] = psi
    x[_VEL] = body_to_ned(z[0], z[1], psi).T @ v_ned
    return x


def _residual(z, psi, v_ned, params, wind):
    return dynamics(_state(z, psi, v_ned), z[2:], params, wind)[_ACC]


def _residual_jac(z, psi, v_ned, params, wind):
    x = _state(z, psi, v_ned)
    A, B = jacobians(x, z[2:], params, wind)
    Vb = x[_VEL]
    sf, cf = math.sin(z[0]), math.cos(z[0])
    dV_dphi = np.cross(Vb, [1.0, 0.0, 0.0])        # ∂(R_bnᵀ v)/∂φ = V_b × e1
    dV_dth = np.cross(Vb, [0.0, cf, -sf])           # ∂(R_bnᵀ v)/∂θ = V_b × [0, cφ, −sφ]
    Jz = np.empty((6, 6))
    Jz[:, 0] = A[_ACC, State.PHI] + A[_ACC, _VEL] @ dV_dphi
    Jz[:, 1] = A[_ACC, State.THETA] + A[_ACC, _VEL] @ dV_dth
    Jz[:, 2:] = B[_ACC, :]
    return Jz


def _solve(z0, psi, v_ned, params, wind):
    """Return (z, residual norm) or (None, inf) if the solver did not converge."""
    args = (psi, v_ned, params, wind)
    sol = scipy.optimize.root(_residual, z0, args=args, jac=_residual_jac, method="hybr",
                              options={"xtol": 1e-13})
    z = np.asarray(sol.x, dtype=float)
    if not np.all(np.isfinite(z)):
        return None, math.inf
    for _ in range(5):  # Newton polish to machine precision
        res = _residual(z, *args)
        if np.linalg.norm(res) < 1e-14:
            break
        try:
            z = z - np.linalg.solve(_residual_jac(z, *args), res)
        except np.linalg.LinAlgError:
            break
    nrm = float(np.linalg.norm(_residual(z, *args)))
    return (z, nrm) if np.isfinite(nrm) else (None, math.inf)


def _finite(name, val):
    return finite_number(val, f"trim: {name}")


_CONTROL_NAMES = {Control.T_MR: "main-rotor thrust T_MR", Control.THETA_R: "roll cyclic θ_R",
                  Control.THETA_P: "pitch cyclic θ_P", Control.T_TR: "tail thrust T_TR"}


def _check_envelope(x, u, umin, umax, what: str) -> None:
    """Raise ConfigError, with the reason, when the trim (x, u) of ``what`` needs a control outside
    [umin, umax] (to 1e-9) or |φ|, |θ| > :data:`TRIM_MAX_ATTITUDE`."""
    tol = 1e-9
    for c in Control:
        if not (umin[c] - tol <= u[c] <= umax[c] + tol):
            raise ConfigError(
                f"trim: {what} needs {_CONTROL_NAMES[c]} = {u[c]:.6g}, outside "
                f"[{umin[c]:.6g}, {umax[c]:.6g}] (m/s² or rad): beyond the control limits"
            )
    for idx, nm in ((State.PHI, "roll φ"), (State.THETA, "pitch θ")):
        if abs(x[idx]) > TRIM_MAX_ATTITUDE:
            raise ConfigError(
                f"trim: {what} needs {nm} = {math.degrees(x[idx]):.3g}°, "
                f"beyond the attitude limit ±{math.degrees(TRIM_MAX_ATTITUDE):.0f}°"
            )


def trim_forward(speed_mps, heading_rad, params: HelicopterParams, climb_angle_rad=0.0,
                 wind_ned=None) -> tuple[np.ndarray, np.ndarray]:
    """Trim ``(x (12,), u (4,))`` for steady straight flight.

    speed_mps: ground speed (m/s, ≥ 0); heading_rad: ψ and direction of the
    ground track (rad, from north, clockwise); climb_angle_rad: flight-path
    angle γ (rad, positive up, |γ| ≤ π/2); wind_ned: constant wind (m/s, NED).
    NED ground velocity = speed·[cosγ cosψ, cosγ sinψ, −sinγ]; position is the
    origin; body rates zero.  Raises ConfigError if the condition cannot be
    trimmed within the control limits and |φ|, |θ| ≤ 85°, with the reason.
    """
    speed = _finite("speed_mps", speed_mps)
    psi = _finite("heading_rad", heading_rad)
    gamma = _finite("climb_angle_rad", climb_angle_rad)
    if speed < 0.0:
        raise ConfigError(f"trim: speed_mps must be >= 0 (use the heading for direction), got {speed}")
    if abs(gamma) > math.pi / 2:
        raise ConfigError(f"trim: |climb_angle_rad| must be <= π/2, got {gamma}")
    if wind_ned is not None:
        wind = np.asarray(wind_ned, dtype=float)
        if wind.shape != (3,) or not np.all(np.isfinite(wind)):
            raise ConfigError(f"trim: wind_ned must be 3 finite numbers (m/s, NED), got {wind_ned!r}")
    else:
        wind = None
    psi = wrap_angle(psi)
    v_dir = np.array([math.cos(gamma) * math.cos(psi), math.cos(gamma) * math.sin(psi),
                      -math.sin(gamma)])
    v_ned = speed * v_dir

    z0 = np.zeros(6)
    z0[2 + Control.T_MR] = params.g
    z, nrm = _solve(z0, psi, v_ned, params, wind)
    if z is None or nrm >= TRIM_TOL:
        # Continuation in speed from hover (and calm air when there is wind).
        z = z0
        steps = 20
        for i in range(1, steps + 1):
            s = i / steps
            w = None if wind is None else s * wind
            z, nrm = _solve(z, psi, s * v_ned, params, w)
            if z is None:
                break
    if z is None or nrm >= TRIM_TOL:
        raise ConfigError(
            f"trim: no steady flight found at {speed} m/s, heading {psi} rad, climb {gamma} rad "
            f"(solver residual {nrm:.3g}); the condition is likely beyond the vehicle's envelope"
        )
    z[0] = wrap_angle(z[0])
    z[1] = wrap_angle(z[1])
    x = _state(z, psi, v_ned)
    u = z[2:].copy()

    _check_envelope(x, u, params.u_min, params.u_max, f"{speed} m/s (climb {gamma} rad)")

    # Residual check on the full derivative.
    xdot = dynamics(x, u, params, wind)
    target = np.zeros(N_STATE)
    target[State.N:State.D + 1] = v_ned
    res = float(np.linalg.norm(xdot - target))
    if not res < TRIM_TOL:
        raise ConfigError(f"trim: residual {res:.3g} exceeds {TRIM_TOL:g}; trim not achieved")
    assert u.shape == (N_CONTROL,)
    return x, u


def trim_hover(params: HelicopterParams, heading_rad: float = 0.0,
               wind_ned=None) -> tuple[np.ndarray, np.ndarray]:
    """Hover trim ``(x, u)`` at the origin: zero ground velocity, heading ψ (rad).

    In calm air the solution is T_MR = g, zero cyclic and tail, level attitude
    (solved, then checked)."""
    x, u = trim_forward(0.0, heading_rad, params, 0.0, wind_ned)
    if wind_ned is None:
        expect = np.zeros(N_CONTROL)
        expect[Control.T_MR] = params.g
        if not (np.allclose(u, expect, rtol=0.0, atol=1e-9)
                and abs(x[State.PHI]) < 1e-9 and abs(x[State.THETA]) < 1e-9):
            raise ConfigError(f"trim_hover: solver found an unexpected hover {x}, {u}")
    return x, u


def trim_rates(rates, x_like: np.ndarray, u_like: np.ndarray, u_min: np.ndarray,
               u_max: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Trim ``(x (12,), u (4,))`` of *another* vehicle's equations ``rates(x, u) -> ẋ (12,)`` at the ground
    velocity, heading and position of ``x_like``: the same unknowns and equations as :func:`trim_forward`
    (z = [φ, θ, u], V̇ = 0 and ω̇ = 0 with ω = 0, V = R_bnᵀ v_ned), solved from ``x_like``'s attitude and
    ``u_like`` (a nearby trim, e.g. the model's) by ``scipy.optimize.root`` with a finite-difference
    Jacobian — ``rates`` is a black box (a truth plant's wind, rotor and CG terms).  Raises ConfigError
    when no steady flight is found (‖V̇, ω̇‖ ≥ :data:`TRIM_TOL`) or it needs a control outside
    [u_min, u_max] or |φ|, |θ| > :data:`TRIM_MAX_ATTITUDE`."""
    x_like = np.asarray(x_like, dtype=float)
    psi = float(x_like[State.PSI])
    v_ned = body_to_ned(x_like[State.PHI], x_like[State.THETA], psi) @ x_like[_VEL]

    def residual(z):
        return np.asarray(rates(_state(z, psi, v_ned), z[2:]), dtype=float)[_ACC]

    z0 = np.concatenate([[x_like[State.PHI], x_like[State.THETA]], np.asarray(u_like, dtype=float)])
    sol = scipy.optimize.root(residual, z0, method="hybr", options={"xtol": 1e-13})
    z = np.asarray(sol.x, dtype=float)
    nrm = float(np.linalg.norm(residual(z))) if np.all(np.isfinite(z)) else math.inf
    if not nrm < TRIM_TOL:
        raise ConfigError(f"trim: no steady flight of this vehicle at {float(np.linalg.norm(v_ned)):.3g} m/s "
                          f"(solver residual {nrm:.3g}): beyond its envelope")
    x, u = _state(z, psi, v_ned), z[2:].copy()
    _check_envelope(x, u, np.asarray(u_min), np.asarray(u_max),
                    f"this vehicle's steady flight at {float(np.linalg.norm(v_ned)):.3g} m/s")
    x[State.N:State.D + 1] = x_like[State.N:State.D + 1]
    return x, u
