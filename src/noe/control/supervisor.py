"""The supervisor of issue 11 (item 2): a flight ends only in a physical outcome, never because a solver said no.

Three layers, each usable on its own:

* :func:`qp_health` — a pure check of one MPC update's QP before it is solved: finite
  data, H numerically positive definite, sensitivities within a physical bound, and a
  nominal trajectory that does not tip over early in the horizon.  ``BasisMPC.step``
  calls it after assembling the QP and reports a failed update (``unhealthy QP: …``)
  instead of handing the solver a problem whose solution means nothing.
* :class:`ClimbAwayLaw` — the backup mode: a state-feedback law run at the control rate
  that holds the wings level, the heading and the forward speed it was engaged with, and
  climbs at a fixed rate until the vehicle is :data:`BACKUP_AGL_M` above the terrain under
  and ahead of it, then holds that height.
* :class:`Supervisor` — wraps any :class:`noe.control.interface.Controller`.  On a failed
  update it re-linearises (``inner.reset()``: the nominal becomes trim from the current
  state) and retries once; if that fails too it engages the backup law for at least
  :data:`BACKUP_MIN_S`, then tries the inner controller at every update and resumes it
  the first time it succeeds.  Every intervention is marked in the update's
  :class:`~noe.control.interface.UpdateInfo` (``intervention``: "relinearised",
  "backup", "resumed"), which the closed loop writes to ``mpc.csv`` and counts in
  ``summary.json``.

Thresholds were chosen on recorded updates of real flights (issue 11's robustness grid:
obstacle seeds 1–8, the turn grid on flat terrain and Mt. Adams, the mismatch, basis and
corner classes; 14 366 updates of the 15 flights that reached the goal, and the last
update of the 31 that ended in a solver failure or infeasibility); each constant says
what it separated.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from noe.control.interface import UpdateInfo, UpdateStatus
from noe.errors import TerrainError
from noe.units import wrap_angle
from noe.vehicle import (
    Control,
    HelicopterParams,
    State,
    body_to_ned,
    rk4_step_sensitivity,
    trim_forward,
    velocity_ned,
)
from noe.vehicle.kernels import ZERO_BIAS

# ------------------------------------------------------------------------------ QP health

PD_RELATIVE_TOL = 1e-14
"""H counts as positive definite when its smallest eigenvalue exceeds this share of its largest.
An eigenvalue below ≈ n·ε·λ_max (n = 20 variables, ε = 2.2e-16: 4e-15) carries no correct digit, so
below 1e-14 H is indefinite or singular as far as double precision can tell.  Healthy updates
measured ≥ 8e-11 (default horizon and basis; 5e-12 at a 30 s horizon); the seed-7 obstacle failure
−2e-19 (an indefinite H), and 17 of the 31 failing updates were below 1e-14."""

SENSITIVITY_PER_S4 = 40.0
"""Bound on |S| (m or rad per unit α) as a multiple of horizon⁴ (s⁴).  A basis function is a control
perturbation of peak 1; through the attitude double integrator (cyclic → rate → attitude → tilt of
the thrust → position) a constant unit roll cyclic at hover thrust moves the position by
g·(h_R g / J_xx)·T⁴/24 = 13.4·T⁴ m, the largest response at trim of any basis family (measured
13.7·T⁴ for the polynomial bases, 5.8·T⁴ for the default Laguerre functions).  Healthy updates
measured ≤ 6.7e4 at 10 s (6.7·T⁴); failing ones 5.8e5 … 1e41 (the seed-7 failure 1.2e8).  40·T⁴
(4e5 at the default 10 s) is three times the trim bound of the widest basis.

The MPC passes S per unit of *command* (each α column divided by its largest command, so the bound
holds whatever the basis' scaling).  Measured that way on the Mt. Adams and gentle scenarios at 10,
30 and 45 kts: the thesis' open-loop form ≤ 5.7e4 (3.1e5 in one 45 kts update), the pre-stabilised
default ≤ 2.3e3 — its rate damping removes the double integrator the T⁴ growth comes from."""

NOMINAL_ATTITUDE_LIMIT_RAD = math.radians(80.0)
"""|φ| or |θ| of the nominal trajectory beyond this (the closed loop's divergence limit) makes the
linearisation meaningless: the nominal is a flight the loop would call diverged."""

NOMINAL_ATTITUDE_SHARE = 0.8
"""Share of the horizon over which the nominal attitude is checked (and never the last N_U steps, which
no plan planned: the shifted plan is padded there with its last control).  The tail of a shifted plan
rolled out open-loop often tips over near the horizon's end and the QP corrects it: in healthy updates
the nominal crossed 80° at the earliest at step 192 of 201 (9.6 s); the seed-7 failure crossed it at
step 120 (6 s), seed 3 at 122.  The first 80 % (8 s) keeps a 1.6 s margin to the earliest healthy
crossing."""

CHOLESKY_ABOVE_N = 64
"""H larger than this (the 804-variable standard MPC) is checked by a Cholesky attempt instead of its
eigenvalues (n³/3 instead of ≈ 9 n³ flops); the 20×20 H of the basis MPC takes ≈ 30 µs by eigenvalues."""


@dataclass(frozen=True)
class HealthLimits:
    """Thresholds of :func:`qp_health` (see the module constants for how they were chosen)."""

    max_sensitivity: float = SENSITIVITY_PER_S4 * 10.0**4
    max_nominal_attitude_rad: float = NOMINAL_ATTITUDE_LIMIT_RAD
    attitude_share: float = NOMINAL_ATTITUDE_SHARE
    padded_steps: int = 0  # the nominal's last controls that no plan planned (N_U for a shifted plan)
    pd_relative_tol: float = PD_RELATIVE_TOL
    cholesky_above_n: int = CHOLESKY_ABOVE_N


@functools.lru_cache(maxsize=16)
def health_limits(horizon_s: float, update_steps: int = 0) -> HealthLimits:
    """The limits for an MPC with this prediction horizon (the sensitivity bound grows as horizon⁴)
    whose nominal is padded over its last ``update_steps`` controls."""
    return HealthLimits(max_sensitivity=SENSITIVITY_PER_S4 * float(horizon_s) ** 4, padded_steps=int(update_steps))


HEALTH_LIMITS = health_limits(10.0, 10)
"""The limits at the default 10 s horizon and N_U = 10."""


def qp_health(H, g, A, lower, upper, S, X0, limits: HealthLimits = HEALTH_LIMITS) -> str | None:
    """The first problem of one update's QP ``min ½zᵀHz + gᵀz, lower ≤ [bounds; A z] ≤ upper``, or None.

    ``S`` (N_P, 4, n_α) is the output response and ``X0`` (N_P + 1, 12) the nominal trajectory it
    was linearised about.  Checked in order: finite data (bounds may be ±inf, not NaN); H
    positive definite (relative to its largest eigenvalue, or a Cholesky attempt for a large H);
    max |S| within ``limits.max_sensitivity``; the nominal |φ|, |θ| within
    ``limits.max_nominal_attitude_rad`` over the first ``limits.attitude_share`` of the horizon
    and before its last ``limits.padded_steps`` controls.
    """
    for name, value in (("H", H), ("g", g), ("A", A), ("S", S), ("X0", X0)):
        if not np.all(np.isfinite(value)):
            return f"non-finite {name}"
    for name, value in (("lower", lower), ("upper", upper)):
        if np.any(np.isnan(value)):
            return f"NaN in the {name} bounds"
    n = H.shape[0]
    if n > limits.cholesky_above_n:
        try:
            np.linalg.cholesky(H)
        except np.linalg.LinAlgError:
            return "H not positive definite (Cholesky failed)"
    else:
        eig = np.linalg.eigvalsh(H)
        if not eig[0] > limits.pd_relative_tol * abs(eig[-1]):
            return (f"H not positive definite (min eigenvalue {eig[0]:.3g}, max {eig[-1]:.3g}, "
                    f"ratio below {limits.pd_relative_tol:g})")
    s_max = float(np.max(np.abs(S))) if np.size(S) else 0.0
    if s_max > limits.max_sensitivity:
        return f"sensitivity |S| = {s_max:.3g} beyond {limits.max_sensitivity:.3g}"
    n_p = len(X0) - 1
    k_end = min(int(limits.attitude_share * n_p), n_p - limits.padded_steps) + 1  # states X0[0 … k_end − 1]
    att = np.maximum(np.abs(X0[:k_end, State.PHI]), np.abs(X0[:k_end, State.THETA]))
    over = np.flatnonzero(att > limits.max_nominal_attitude_rad)
    if over.size:
        k = int(over[0])
        return (f"nominal attitude {math.degrees(att[k]):.0f}° beyond "
                f"{math.degrees(limits.max_nominal_attitude_rad):.0f}° at step {k}")
    return None


# ------------------------------------------------------------------------------ the backup law

BACKUP_MIN_S = 3.0
"""Least time in backup before the inner controller is tried again (s): long enough to level the
vehicle from the states of the tests (≤ 2.5 s measured) and to start the climb."""
BACKUP_AGL_M = 20.0
"""Height (m) above the highest terrain under and ahead of the vehicle that the backup climbs to."""
BACKUP_CLIMB_MPS = 3.0
"""Climb rate (m/s) of the backup over terrain that does not rise faster (:data:`BACKUP_CLEAR_M`)."""
BACKUP_CLEAR_M = 6.0
"""Clearance (m) above the terrain along the track ahead that the backup's climb rate keeps: the rate is raised
above :data:`BACKUP_CLIMB_MPS` to max over the look-ahead of (T(s) + this − h) / (s / V), the climb that is
this high over each point of the track when the vehicle gets there at its ground speed V.  At 3 m/s the law
climbed slower than a slope rose under it: on-path campaign flight 181 (38 kts, moderate world) engaged it
5 m above a slope rising 4 m/s under the track and flew into it 3.2 s later."""
BACKUP_CLIMB_MAX_MPS = 10.0
"""…but at most this (m/s): the climb rate the speed adaptation asks of the loop (SpeedLimits.climb_mps)."""
BACKUP_LOOKAHEAD_S = 10.0
"""Terrain "ahead" is the track the vehicle covers in this time (s) at its ground speed."""
BACKUP_LOOKAHEAD_MIN_M = 50.0
"""…but at least this far (m), so a slow or hovering vehicle still looks around it."""
BACKUP_MAX_SPEED_MPS = 25.0
"""The forward speed held is the one at engagement, clipped to [0, this] (m/s)."""

# Vertical channel: ḣ_cmd = clip(K_H (h_hold − h), ±climb); a_cmd = clip(K_VS (ḣ_cmd − ḣ), ±A_MAX).
K_HEIGHT = 0.5  # 1/s: height error → climb-rate command (2 s time constant)
K_VSPEED = 1.5  # 1/s: climb-rate error → vertical acceleration (0.7 s time constant)
A_VERTICAL_MAX = 0.5 * 9.80665  # m/s²: vertical acceleration commanded at most
THRUST_TILT_MIN = 0.5  # the thrust's vertical share assumed at least this (|φ|, |θ| ≲ 60°)

# LQR of the attitude/heading/speed subsystem z = [u, v, p, q, r, φ, θ, ψ] with inputs [θ_R, θ_P, T_TR]
# (the main-rotor thrust is the vertical channel's): attitude held firmly, heading firmly, speed and
# sideslip loosely, cyclic moderately expensive so it is not driven into its limits by small errors.
BACKUP_Z = np.array([State.U, State.V, State.P, State.Q, State.R, State.PHI, State.THETA, State.PSI])
BACKUP_U = np.array([Control.THETA_R, Control.THETA_P, Control.T_TR])
BACKUP_Q = np.diag([0.05, 0.05, 1.0, 1.0, 1.0, 100.0, 100.0, 20.0])
BACKUP_R = np.diag([50.0, 50.0, 5.0])
"""Control weights on [θ_R, θ_P, T_TR].  The tail rotor's 5 (0.5 before) for the reason of the inner loop's
(noe.control.inner_loop.Z_R): the yaw channel behind the tail rotor's inflow lag and rate limit, which the
design does not model, swung the heading ±100° and more in the campaign's last divergences (flight 626: 40
kts, light world, a spin in the backup's 3 s).  Screened on the 50 reliability-campaign flights that engage
the backup (the only ones the law touches): diverged 4 → 0, collisions 14 → 13, reached 12 → 15."""


BACKUP_DELAY_STEPS = 1
"""Control periods between a backup command and the rotor it moves, in the backup's design model: a command
computed in one frame reaches the servos in the next (noe.world.truth.PRESET_DELAY_PERIODS).  The LQR is
designed on the body subsystem with that many periods of command delay (the commands in flight are states
of the design, and fed back).  Designed without it, the law diverged in the moderate world's truth plant
(one period of delay, 0.05–0.07 s actuator lags, rate limits) in 48 of 60 flights of 20 s (seeds 1–4,
5 / 15 / 25 m/s, level or knocked 30° in bank, 20° in pitch, 0.5 rad/s in yaw, or all at once) — none without the
delay, none without the rate limit — and 29 of the reliability campaign's 30 divergences had engaged it; with
the delay in the design, 0 of 60, and on the model plant (no delay) it levels as before."""


@functools.lru_cache(maxsize=64)
def _backup_gain(speed_mps: float, dt: float, params: HelicopterParams, delay_steps: int = BACKUP_DELAY_STEPS):
    """(K, z_trim offsets without ψ, u_trim) of the backup LQR about level trim at ``speed_mps``.

    K (3, 8 + 3·delay_steps) acts on [z − z_trim; the last ``delay_steps`` commands' offsets from trim, oldest
    first]: the design model is z⁺ = A z + B u_{k−d}, the delayed commands a shift register."""
    x_t, u_t = trim_forward(speed_mps, 0.0, params)
    _, Ad, Bd = rk4_step_sensitivity(np.asarray(x_t, float), np.asarray(u_t, float), dt, params)
    A = Ad[np.ix_(BACKUP_Z, BACKUP_Z)]
    B = Bd[np.ix_(BACKUP_Z, BACKUP_U)]
    n, m, d = A.shape[0], B.shape[1], int(delay_steps)
    Q = BACKUP_Q
    if d > 0:  # state [z, u_{k−d}, …, u_{k−1}]: z⁺ = A z + B u_{k−d}, the register shifts, u_k enters last
        A_aug = np.zeros((n + d * m, n + d * m))
        A_aug[:n, :n], A_aug[:n, n:n + m] = A, B
        A_aug[n:n + (d - 1) * m, n + m:] = np.eye((d - 1) * m)
        B_aug = np.zeros((n + d * m, m))
        B_aug[n + (d - 1) * m:, :] = np.eye(m)
        Q = scipy.linalg.block_diag(BACKUP_Q, np.zeros((d * m, d * m)))
        A, B = A_aug, B_aug
    P = scipy.linalg.solve_discrete_are(A, B, Q, BACKUP_R)
    K = np.linalg.solve(BACKUP_R + B.T @ P @ B, B.T @ P @ A)
    return K, np.asarray(x_t, float)[BACKUP_Z], np.asarray(u_t, float)


_UNSET = object()
"""ClimbAwayLaw's "not computed yet" for a terrain look-ahead (None is "no terrain ahead")."""


class ClimbAwayLaw:
    """The backup mode: wings level, heading and speed held, climb to a safe height at a rate that keeps above
    the terrain ahead.

    ``engage(x)`` captures the heading ψ_hold and the forward ground speed V (clipped to
    [0, BACKUP_MAX_SPEED_MPS]) and designs the discrete LQR of the body subsystem
    z = [u, v, p, q, r, φ, θ, ψ] (inputs θ_R, θ_P, T_TR) from ``rk4_step_sensitivity`` about level
    trim at V, with :data:`BACKUP_DELAY_STEPS` periods of command delay (δu in flight: the offsets from
    trim of the last commands, which the law remembers); ``control(x)`` — called once per control
    period — is then

        [θ_R, θ_P, T_TR] = u_trim − K [z − z_trim; δu in flight]   (ψ error wrapped)
        T_MR = (g + a_cmd + k_D‖V‖ḣ) / c,   a_cmd = clip(K_VS (ḣ_cmd − ḣ), ±A_MAX)
        ḣ_cmd = clip(K_H (h_hold − h), −climb, climb_now)

    with c the vertical share of the thrust direction at the present attitude and cyclic
    (≥ THRUST_TILT_MIN), all clipped to the control limits.  ``retarget(x, ref)`` (every
    update) raises h_hold — never lowers it — to ``agl_m`` above the highest terrain under
    the vehicle and along its track and heading over the look-ahead, to the highest
    altitude of the reference over the same time, and to the highest obstacle floor over it
    (``floors``: the update's output constraints, :meth:`OutputConstraints.altitude_floors` — a wire's
    h_wire + margin; the reference alone does not carry it: near the vehicle it is capped at the
    vehicle's own height + a reachable climb, so level flight 599 of the reliability campaign levelled
    off 3 m under its wire in the backup and flew into it).
    h_hold starts at the altitude of engagement.  ``retarget`` also sets climb_now (:meth:`climb_rate_for`):
    ``climb`` (:data:`BACKUP_CLIMB_MPS`), raised to stay :data:`BACKUP_CLEAR_M` over the track ahead at the
    ground speed and to reach each obstacle floor by its step, at most :data:`BACKUP_CLIMB_MAX_MPS`.
    Without terrain the law levels off and holds that altitude (plus the reference's)."""

    def __init__(self, params: HelicopterParams, dt: float, terrain=None, *, climb_mps: float = BACKUP_CLIMB_MPS,
                 agl_m: float = BACKUP_AGL_M, lookahead_s: float = BACKUP_LOOKAHEAD_S):
        self.params, self.dt, self.terrain = params, float(dt), terrain
        self.climb_mps, self.agl_m, self.lookahead_s = float(climb_mps), float(agl_m), float(lookahead_s)
        self.u_min, self.u_max = params.u_min, params.u_max
        self.engaged = False
        self.h_hold = math.nan
        self.climb_now = self.climb_mps  # the climb rate set by retarget (m/s)
        self.psi_hold = math.nan
        self.speed_mps = math.nan

    def engage(self, x: np.ndarray, ref=None, floors=None) -> None:
        """Start the backup at state x (captures heading, speed and altitude; designs the gain)."""
        x = np.asarray(x, dtype=float)
        v_ned = velocity_ned(x)
        psi = float(x[State.PSI])
        along = float(v_ned[0] * math.cos(psi) + v_ned[1] * math.sin(psi))
        self.speed_mps = round(min(max(along, 0.0), BACKUP_MAX_SPEED_MPS) * 2.0) / 2.0  # 0.5 m/s steps (cached gains)
        self.K, self.z_trim, self.u_trim = _backup_gain(self.speed_mps, self.dt, self.params)
        self._in_flight = np.zeros(BACKUP_DELAY_STEPS * len(BACKUP_U))  # commands not yet at the rotor (offsets)
        self.psi_hold = psi
        self.h_hold = float(-x[State.D])
        self.engaged = True
        self.retarget(x, ref, floors)

    def _terrain_ahead(self, x: np.ndarray):
        """(s, T, V): distances (m) along the track and heading over the look-ahead, the terrain there (m MSL;
        on the map only) and the ground speed (m/s); None without terrain or with none of it on the map."""
        if self.terrain is None:
            return None
        n, e = float(x[State.N]), float(x[State.E])
        v_ned = velocity_ned(x)
        ground_speed = float(math.hypot(v_ned[0], v_ned[1]))
        reach = max(BACKUP_LOOKAHEAD_MIN_M, ground_speed * self.lookahead_s)
        s = np.linspace(0.0, reach, math.ceil(reach / 10.0) + 1)
        dirs = [(math.cos(x[State.PSI]), math.sin(x[State.PSI]))]
        if ground_speed > 0.5:
            dirs.append((v_ned[0] / ground_speed, v_ned[1] / ground_speed))
        pn = np.concatenate([n + s * c for c, _ in dirs])
        pe = np.concatenate([e + s * d for _, d in dirs])
        inside = np.asarray(self.terrain.contains(pn, pe), dtype=bool)
        if not np.any(inside):
            return None
        return np.tile(s, len(dirs))[inside], np.asarray(self.terrain.elevation(pn[inside], pe[inside])), ground_speed

    def _floors_ahead(self, floors):
        """(step, lower) of the obstacle floors within the look-ahead (``floors``: OutputConstraints or None)."""
        if floors is None or not len(floors):
            return np.zeros(0, dtype=int), np.zeros(0)
        step, lower = floors.altitude_floors()
        keep = step <= round(self.lookahead_s / self.dt)
        return step[keep], lower[keep]

    def safe_altitude(self, x: np.ndarray, ref=None, ahead=_UNSET, floors=None) -> float:
        """Altitude (m MSL) the law climbs to from x: agl_m above the terrain under and ahead, and
        at least the reference's highest altitude and the highest obstacle floor (``floors``) over the
        look-ahead (NaN without any); ``ahead``: :meth:`_terrain_ahead` of x if already computed."""
        out = -math.inf
        ahead = self._terrain_ahead(x) if ahead is _UNSET else ahead
        if ahead is not None:
            out = float(np.max(ahead[1])) + self.agl_m
        if ref is not None:
            k = min(len(ref.terrain), round(self.lookahead_s / self.dt) + 1)
            h_ref = ref.outputs()[:k, 2]  # Output.H
            if h_ref.size:
                out = max(out, float(np.max(h_ref)))
        _, lower = self._floors_ahead(floors)
        if lower.size:
            out = max(out, float(np.max(lower)))
        return out if math.isfinite(out) else math.nan

    def climb_rate_for(self, x: np.ndarray, ahead=_UNSET, floors=None) -> float:
        """Climb rate (m/s) from x: :data:`BACKUP_CLIMB_MPS`, raised to keep :data:`BACKUP_CLEAR_M` over the
        track ahead at the ground speed (max over s > 0 of (T(s) + clear − h) / (s / V)) and to reach each
        obstacle floor by its step k (max of (floor − h) / (k·dt)), at most :data:`BACKUP_CLIMB_MAX_MPS`."""
        ahead = self._terrain_ahead(x) if ahead is _UNSET else ahead
        needed = self.climb_mps
        if ahead is not None:
            s, ground, speed = ahead
            far = s > 0.0
            if speed > 0.5 and np.any(far):
                needed = max(needed, float(np.max((ground[far] + BACKUP_CLEAR_M + float(x[State.D])) * speed / s[far])))
        step, lower = self._floors_ahead(floors)
        if step.size:
            needed = max(needed, float(np.max((lower + float(x[State.D])) / (step * self.dt))))
        return min(needed, max(BACKUP_CLIMB_MAX_MPS, self.climb_mps))

    def retarget(self, x: np.ndarray, ref=None, floors=None) -> None:
        """Raise the held altitude to the safe altitude from x (never lower it); set the climb rate for x."""
        ahead = self._terrain_ahead(x)
        target = self.safe_altitude(x, ref, ahead, floors)
        if math.isfinite(target):
            self.h_hold = max(self.h_hold, target)
        self.climb_now = self.climb_rate_for(x, ahead, floors)

    def control(self, x: np.ndarray, advance: bool = True) -> np.ndarray:
        """The backup's control (4,) at measured state x; ``advance``: it is the one flown this period (the
        commands in flight move on; False: only a look at what it would be)."""
        x = np.asarray(x, dtype=float)
        p = self.params
        dz = x[BACKUP_Z] - self.z_trim
        dz[-1] = wrap_angle(float(x[State.PSI]) - self.psi_hold)
        u = self.u_trim.copy()
        u[BACKUP_U] -= self.K @ np.concatenate([dz, self._in_flight])
        u = np.clip(u, self.u_min, self.u_max)
        if advance and self._in_flight.size:  # this command joins the register
            m = len(BACKUP_U)
            self._in_flight = np.concatenate([self._in_flight[m:], u[BACKUP_U] - self.u_trim[BACKUP_U]])
        # vertical channel
        v_ned = velocity_ned(x)
        h_dot = -float(v_ned[2])
        h_dot_cmd = min(max(K_HEIGHT * (self.h_hold + x[State.D]), -self.climb_mps), self.climb_now)
        a_cmd = min(max(K_VSPEED * (h_dot_cmd - h_dot), -A_VERTICAL_MAX), A_VERTICAL_MAX)
        up = _thrust_up_share(x, u)
        drag_up = -p.k_D * float(np.linalg.norm(v_ned)) * h_dot
        u[Control.T_MR] = (p.g + a_cmd - drag_up) / max(up, THRUST_TILT_MIN)
        return np.clip(u, self.u_min, self.u_max)


def _thrust_up_share(x: np.ndarray, u: np.ndarray) -> float:
    """Vertical (up) component of the unit main-rotor thrust direction at attitude x and cyclic u."""
    cr, sr = math.cos(u[Control.THETA_R]), math.sin(u[Control.THETA_R])
    cp, sp = math.cos(u[Control.THETA_P]), math.sin(u[Control.THETA_P])
    body = np.array([cr * sp, sr, -cr * cp])
    return float(-(body_to_ned(x[State.PHI], x[State.THETA], x[State.PSI])[2] @ body))


# ------------------------------------------------------------------------------ the supervisor

RETRY_STEP_SCALE = 1.0 / 8.0
"""A successful update whose tilt backtracking kept this share of the QP's step or less
(``UpdateInfo.step_scale``) is retried from trim, and the retry is kept when it keeps more of its step.
Kept steps this small mean the nominal the QP was linearised about has stopped describing the vehicle:
the robustness grid's ``ahead_-50deg_55kts`` (a speed-profile onset at 55 kts) kept 1/16 of every step
from 2 s to 9 s, its shifted nominal's cost growing 2.5e5 → 1.2e6, while the same update from trim cost
53 (docs/architecture.md, "The supervisor")."""

INTERVENTIONS = ("relinearised", "backup", "resumed")
"""Values of ``UpdateInfo.intervention`` besides "" (none)."""


class Supervisor:
    """A Controller around ``inner`` that never lets a failed update end the flight (module docstring).

    Per update: the inner controller's result when it succeeds (unchanged: a healthy flight
    flies exactly as without the supervisor); on a failure ``inner.reset()`` and one retry
    ("relinearised"); on a second failure the backup law (``backup``, default
    :class:`ClimbAwayLaw` on ``inner.terrain``) for at least ``min_backup_s``, the inner
    controller tried (after a reset) at every later update and resumed the first time it
    succeeds ("resumed").  A successful update that kept ≤ :data:`RETRY_STEP_SCALE` of its step is
    retried from trim (:meth:`_retry_from_trim`).  While in backup, ``actuate`` returns the backup law's control at the
    measured state and every update is marked "backup".  A prediction that leaves the terrain
    (``TerrainError`` from the inner controller) counts as a failed update."""

    def __init__(self, inner, backup=None, *, min_backup_s: float = BACKUP_MIN_S):
        self.inner = inner
        if hasattr(inner, "health_check"):
            inner.health_check = True  # the MPC checks each QP before solving it, and says why it refused
        self.params = getattr(inner, "params", None) or HelicopterParams()
        self.backup = backup if backup is not None else ClimbAwayLaw(self.params, inner.dt,
                                                                     getattr(inner, "terrain", None))
        self.min_backup_s = float(min_backup_s)
        self.reset()

    # the Controller's figures are the inner controller's
    n_steps = property(lambda self: self.inner.n_steps)
    update_steps = property(lambda self: self.inner.update_steps)
    dt = property(lambda self: self.inner.dt)
    config = property(lambda self: getattr(self.inner, "config", None))
    terrain = property(lambda self: getattr(self.inner, "terrain", None))
    bias = property(lambda self: getattr(self.inner, "bias", ZERO_BIAS))  # the input disturbance predicted with

    def reset(self) -> None:
        self.inner.reset()
        self.in_backup = False
        self._backup_updates = 0
        self.counts = dict.fromkeys(INTERVENTIONS, 0)

    def floor(self, ground_m, ref, j):
        return self.inner.floor(ground_m, ref, j)

    def settle_disturbance(self, x, u) -> None:
        settle = getattr(self.inner, "settle_disturbance", None)
        if settle is not None:
            settle(x, u)

    def actuate(self, j: int, x: np.ndarray, commands: np.ndarray) -> np.ndarray:
        if self.in_backup:
            u = self.backup.control(x)
            self.note_applied(u)  # the inner controller's thrust-rate rows resume from what the law flew
            return u
        return self.inner.actuate(j, x, commands)

    def note_applied(self, u) -> None:
        note = getattr(self.inner, "note_applied", None)
        if note is not None:
            note(u)

    def _try(self, x, ref, extra):
        try:
            return self.inner.step(x, ref, extra) if extra is not None else self.inner.step(x, ref)
        except (TerrainError, np.linalg.LinAlgError) as exc:
            return None, UpdateInfo(status=UpdateStatus.FAILED, detail=f"{type(exc).__name__}: {exc}")

    def _mark(self, info: UpdateInfo, what: str, detail: str = "") -> UpdateInfo:
        info.intervention = what
        if detail:
            info.detail = f"{detail}; {info.detail}" if info.detail else detail
        self.counts[what] += 1
        return info

    def _backup_plan(self, x, info: UpdateInfo, detail: str, t0: float):
        self.backup.retarget(x, self._ref, self._extra)
        u = self.backup.control(x, advance=False)  # the record's plan; actuate() flies the law at each step
        out = UpdateInfo(status=UpdateStatus.FEEDBACK, qp_iterations=info.qp_iterations, qp_time_s=info.qp_time_s,
                         detail=detail)
        out.iteration_time_s = time.perf_counter() - t0
        self._backup_updates += 1
        self.counts["backup"] += 1
        out.intervention = "backup"
        return np.tile(u, (self.update_steps, 1)), out

    def _retry_from_trim(self, x, ref, extra, plan, info):
        """The update (plan, info) kept little of its step: the same update linearised about trim, kept
        when it keeps more of its step (else the first, restored as it was)."""
        first_state = self.inner.snapshot()
        self.inner.reset()
        plan2, info2 = self._try(x, ref, extra)
        if plan2 is not None and info2.step_scale > info.step_scale:
            info2.qp_iterations += info.qp_iterations
            info2.qp_time_s += info.qp_time_s
            info2.iteration_time_s += info.iteration_time_s
            return plan2, self._mark(info2, "relinearised",
                                     f"relinearised after step={info.step_scale:g}")
        self.inner.restore(first_state)
        return plan, info

    def step(self, x, ref, extra=None):
        t0 = time.perf_counter()
        self._ref, self._extra = ref, extra
        if self.in_backup:
            if self._backup_updates * self.update_steps * self.dt < self.min_backup_s - 1e-9:
                return self._backup_plan(x, UpdateInfo(status=UpdateStatus.FEEDBACK), "backup", t0)
            self.inner.reset()
            plan, info = self._try(x, ref, extra)
            if plan is not None:
                self.in_backup = False
                return plan, self._mark(info, "resumed", f"resumed after {self._backup_updates} backup updates")
            return self._backup_plan(x, info, f"backup (inner {info.status.value}: {info.detail})", t0)
        plan, info = self._try(x, ref, extra)
        if plan is not None:
            if info.step_scale <= RETRY_STEP_SCALE and hasattr(self.inner, "snapshot"):
                return self._retry_from_trim(x, ref, extra, plan, info)
            return plan, info
        first = info
        self.inner.reset()
        plan, info = self._try(x, ref, extra)
        if plan is not None:
            info.qp_iterations += first.qp_iterations
            info.qp_time_s += first.qp_time_s
            return plan, self._mark(info, "relinearised", f"relinearised after {first.status.value}: {first.detail}")
        self.in_backup = True
        self._backup_updates = 0
        self.backup.engage(x, ref, extra)
        both = UpdateInfo(status=info.status, qp_iterations=first.qp_iterations + info.qp_iterations,
                          qp_time_s=first.qp_time_s + info.qp_time_s)
        return self._backup_plan(x, both, f"backup after {first.status.value}: {first.detail}; relinearised: "
                                          f"{info.status.value}: {info.detail}", t0)


__all__ = [
    "BACKUP_AGL_M",
    "BACKUP_CLIMB_MPS",
    "BACKUP_MIN_S",
    "HEALTH_LIMITS",
    "INTERVENTIONS",
    "ClimbAwayLaw",
    "HealthLimits",
    "Supervisor",
    "health_limits",
    "qp_health",
]
