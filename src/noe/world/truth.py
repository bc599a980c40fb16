"""A truth plant that is not the MPC's model: other parameters, wind and turbulence, rotor aerodynamics, actuators.

The MPC predicts with :mod:`noe.vehicle` in calm air with ideal actuators
(the thesis' setting, README "Known limits"), plus — by default — a constant
acceleration it estimates from how the vehicle really moved
(:mod:`noe.control.disturbance`), which absorbs the steady part of a mass,
thrust or wind error; a lag is not in its model.  :class:`TruthPlant` keeps the
interface of :class:`noe.sim.plant.HelicopterPlant` (``step(x, u) -> x_next``,
one control period ``dt`` with ``u`` held) and the same compiled RK4 kernel
(:func:`noe.vehicle.kernels.rk4_step`), and differs in these ways, each
optional (docs/world.md has the formulas and sources):

* **Parameters** — its own :class:`~noe.vehicle.HelicopterParams` and a gain
  per control (``control_gain``) between the command and the force the model
  equations receive.  :func:`mass_scaled` builds both for a vehicle of mass
  ``m = s·m₀``: the model is per unit mass and its controls T_MR, T_TR are
  the specific forces the rotors give the *design* mass m₀ (m/s²), so on the
  real vehicle they are worth ``T·m₀/m``; the drag coefficient per unit mass
  ``½ C_D ρ S / m`` becomes ``k_D/s``; the extra mass is taken as payload at
  the centre of gravity (absolute inertias unchanged, per unit mass ``J/s``),
  which leaves the angular accelerations of the rotor moments unchanged
  (``h_R T/s ÷ J/s``).  At any trim of the design vehicle the heavier one
  then accelerates straight down with exactly ``g (1 − m₀/m)`` (every force
  but gravity scaled by ``m₀/m``).  :func:`draw_truth_params` draws a whole
  vehicle (mass, inertias, drag, thrust per rotor, CG offset) around the model.
* **CG offset** ``cg_offset_m = (c_x, c_y)`` (m, body FRD, the CG relative to the
  point under the hub): the main-rotor force F then acts at ``r = (−c_x, −c_y,
  −h_R)`` and adds the moment ``(−c_y F_z, c_x F_z, c_y F_x − c_x F_y)`` (per
  unit mass, ÷ J) to the model's ``[h_R F_y, −h_R F_x, −l_T T_TR]``.
* **Wind** — a steady wind ``wind_ned`` (m/s, NED, the direction the air
  moves *to*) and/or an :class:`~noe.world.atmosphere.Atmosphere` sampled once
  per control period at the period's start state (mean wind with shear,
  Dryden turbulence, gusts; its wind is held over the period).  In the model
  wind enters only the drag, through ``V_air = V − R_bnᵀ w`` (a vehicle at
  rest in a 10 m/s wind feels ``k_D · 10² = 0.25 m/s²`` downwind); the truth's
  drag takes the total (turbulent) wind.
* **Rotor aerodynamics** (``rotor``, a :class:`RotorAero`): the main rotor's
  quasi-steady response to the air-relative velocity and rates, as changes of
  the thrust vector the model equations receive, per RK4 stage:
  the disc blows back from the relative wind (``θ_P −= k_μ u_air``, ``θ_R −=
  k_μ v_air``: a nose-up moment ∝ u_air and a roll-left one ∝ v_air, the speed
  stability M_u > 0 and dihedral L_v < 0, with the matching X_u, Y_v
  forces), lags the shaft's air-relative rates (``θ_P += k_q (q − q_g)``,
  ``θ_R −= k_q (p − p_g)``: rotor damping M_q, L_p < 0, through which the
  angular turbulence enters), and its thrust grows with the air coming up
  through it (``T_MR ·= 1 + k_w w_air``: Z_w < 0, the vertical-gust response).
* **Actuators** — first-order lags, ``τ u̇_act = u_cmd − u_act`` with a time
  constant per control (s; 0 = no lag on that channel), rate limits per control
  (``rate_limit``, command units per s; |u̇_act| ≤ r), and a transport delay
  (``delay_s``).  The actuator state ``u_act`` (command units, the same as
  ``u``) is carried inside the plant.  Per RK4 sub-step of ``h = dt / n_sub``
  the state advances exactly under the held command; without rate limits

      u_act ← u_act + (1 − e^{−h/τ}) (u_cmd − u_act),

  and the vehicle equations receive the *mean* of that exact response over the
  sub-step, ``u_cmd + (u_act − u_cmd)·(τ/h)(1 − e^{−h/τ})`` (the start value of
  u_act), so each sub-step delivers the exact control impulse and no half-step
  delay is added.  With a rate limit the exact response of ``u̇ = clip((u_cmd −
  u)/τ, ±r)`` (a ramp at ±r while ``|u_cmd − u| > rτ``, then the exponential;
  a pure ramp for τ = 0) and its mean.  The delay is a FIFO of commands: a
  command given at the start of period k acts from ``k·dt + delay_s``; the
  delay must be a whole number of sub-steps ``h`` (N periods and m sub-steps:
  the first m sub-steps of a period fly command k−N−1, the rest command k−N).
  ``u_act`` and the FIFO start at ``u0`` (constructor or
  :meth:`TruthPlant.reset`), else at the first command received.

The command is saturated at the truth parameters' control limits before the
delay and lag (so the actuator never leaves them), the gain applies after it.
With no mismatch (default parameters, unit gains, no wind, no atmosphere or a
calm one, no rotor aerodynamics, CG offset, lag, rate limit or delay) a step is
the arithmetic of ``HelicopterPlant`` bit for bit; the same with a steady wind.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, replace

import numba
import numpy as np

from noe.errors import ConfigError
from noe.sim.plant import step_inputs
from noe.vehicle import Control, HelicopterParams
from noe.vehicle.dynamics import heave_thrust
from noe.vehicle.kernels import NU, NX, ZERO_WIND, f, rk4_step
from noe.vehicle.params import U_THP, U_THR, U_TMR, X_P, X_Q, X_R, X_U, X_V, X_W
from noe.world.atmosphere import Atmosphere

NO_ROTOR = (0.0, 0.0, 0.0)
"""``RotorAero.packed`` of no rotor aerodynamics: (k_μ, k_q, k_w)."""
NO_CG = (0.0, 0.0)
"""No CG offset (c_x, c_y) (m)."""


@dataclass(frozen=True)
class RotorAero:
    """Quasi-steady main-rotor airspeed effects of a light helicopter (hover derivatives, used at any speed).

    Rotor data: the MBB Bo105 of Padfield, *Helicopter Flight Dynamics* (2nd ed., 2007, Appendix 4A:
    R = 4.91 m, ΩR = 218 m/s, σ = 0.07, a₀ = 6.113 /rad, γ = 5.087, C_T ≈ 0.0049 at 2200 kg),
    Froude-scaled to this vehicle's rotor (``radius_m``; a tail rotor at l_T = 3 m behind the CG
    is l_T/R = 1.2, as on light helicopters): the non-dimensional σ, a₀, γ, C_T are kept and
    ``ΩR ∝ √R``.  Derived, for uniform inflow λ₀ = √(C_T/2) and linear twist (Padfield §2.3, §3.2;
    Prouty, *Helicopter Performance, Stability and Control*, 1990, ch. 9–10):

    * collective at ¾ radius ``θ₇₅ = 6 C_T/(σa₀) + 3λ₀/2`` (blade element: C_T = (σa₀/2)(θ₇₅/3 − λ₀/2));
    * blow-back ``∂a₁/∂μ = 8θ₇₅/3 + 2λ₀`` (a₁ = 2μ(4θ₇₅/3 + λ₀)/(1 − μ²/2) at small μ), so
      ``k_μ = (∂a₁/∂μ)/ΩR`` (rad per m/s);
    * flapping lag of a centrally hinged rotor behind the shaft's rate ``k_q = 16/(γΩ)`` (s);
    * thrust change with the air-relative vertical velocity (momentum + blade element,
      Padfield's hover Z_w) ``∂C_T/∂(w/ΩR) = 2a₀σλ₀/(16λ₀ + a₀σ)``, so ``k_w = that/(C_T ΩR)`` (1/(m/s)).

    At the defaults (R = 2.5 m): ΩR = 155.6 m/s, θ₇₅ = 8.2°, k_μ = 3.09e-3 rad/(m/s), k_q = 0.0505 s,
    k_w = 0.0456 s/m; with this model's h_R = 0.5 m and J/m: M_u = +0.030 rad/(m s), L_v = −0.101,
    M_q = −0.50 /s, L_p = −1.65 /s, Z_w = −0.45 /s, X_u = Y_v = −0.030 /s in hover (a teetering/
    articulated rotor: no hub stiffness; the Bo105's hingeless rotor has larger M_u, L_p).
    Not modelled: the lateral flapping from coning (b₁ = 4μβ₀/3) and the gyroscopic cross-coupling.
    """

    radius_m: float = 2.5
    """Main-rotor radius R (m)."""
    tip_speed_mps: float = 218.0 * math.sqrt(2.5 / 4.91)
    """Tip speed ΩR (m/s): the Bo105's 218 m/s Froude-scaled to R."""
    solidity: float = 0.07
    """Blade area / disc area σ (—)."""
    lift_slope: float = 6.113
    """Blade lift-curve slope a₀ (1/rad)."""
    lock_number: float = 5.087
    """Lock number γ (—)."""
    thrust_coefficient: float = 0.0049
    """Hover thrust coefficient C_T = T/(ρπR²(ΩR)²) (—)."""

    def __post_init__(self):
        for name in ("radius_m", "tip_speed_mps", "solidity", "lift_slope", "lock_number", "thrust_coefficient"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0.0):
                raise ConfigError(f"RotorAero.{name} must be a positive number, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)

    @property
    def inflow(self) -> float:
        """Hover uniform inflow λ₀ = √(C_T/2) (—)."""
        return math.sqrt(0.5 * self.thrust_coefficient)

    @property
    def collective_rad(self) -> float:
        """Hover collective at ¾ radius θ₇₅ (rad)."""
        return 6.0 * self.thrust_coefficient / (self.solidity * self.lift_slope) + 1.5 * self.inflow

    @property
    def blowback_rad_per_mps(self) -> float:
        """k_μ: disc tilt away from the air-relative horizontal velocity (rad per m/s)."""
        return (8.0 / 3.0 * self.collective_rad + 2.0 * self.inflow) / self.tip_speed_mps

    @property
    def flap_lag_s(self) -> float:
        """k_q = 16/(γΩ): disc tilt behind the air-relative body rate (rad per rad/s)."""
        return 16.0 / (self.lock_number * self.tip_speed_mps / self.radius_m)

    @property
    def thrust_per_mps(self) -> float:
        """k_w: relative thrust change per m/s of air-relative body-down velocity (s/m)."""
        ast = self.lift_slope * self.solidity
        lam = self.inflow
        return 2.0 * ast * lam / (16.0 * lam + ast) / (self.thrust_coefficient * self.tip_speed_mps)

    @property
    def packed(self) -> tuple[float, float, float]:
        """(k_μ, k_q, k_w) as the truth kernel takes them."""
        return (self.blowback_rad_per_mps, self.flap_lag_s, self.thrust_per_mps)


@numba.njit(cache=True)
def truth_f(x, u, pars, wind, gust_rate, rotor, cg):
    """ẋ (12-tuple) of the truth: the model equations ``f`` at the rotor-modified controls, plus the CG moment.

    ``u``: model controls (4,) after the gain; ``wind``: (3-tuple, m/s NED); ``gust_rate``: (p_g, q_g,
    r_g) (rad/s body); ``rotor``: (k_μ, k_q, k_w); ``cg``: (c_x, c_y) (m).  All zero = ``f`` bit for bit.
    """
    k_mu = rotor[0]
    k_q = rotor[1]
    k_w = rotor[2]
    uc = np.empty(4)
    for i in range(4):
        uc[i] = u[i]
    if k_mu != 0.0 or k_q != 0.0 or k_w != 0.0:
        sphi = np.sin(x[6])
        cphi = np.cos(x[6])
        sth = np.sin(x[7])
        cth = np.cos(x[7])
        spsi = np.sin(x[8])
        cpsi = np.cos(x[8])
        # body components of the wind, R_bnᵀ w (as in the model's drag)
        wn = wind[0]
        we = wind[1]
        wd = wind[2]
        ua = x[X_U] - (cth * cpsi * wn + cth * spsi * we - sth * wd)
        va = x[X_V] - ((sphi * sth * cpsi - cphi * spsi) * wn + (sphi * sth * spsi + cphi * cpsi) * we
                       + sphi * cth * wd)
        wa = x[X_W] - ((cphi * sth * cpsi + sphi * spsi) * wn + (cphi * sth * spsi - sphi * cpsi) * we
                       + cphi * cth * wd)
        uc[U_THP] = u[U_THP] - k_mu * ua + k_q * (x[X_Q] - gust_rate[1])
        uc[U_THR] = u[U_THR] - k_mu * va - k_q * (x[X_P] - gust_rate[0])
        uc[U_TMR] = heave_thrust(u[U_TMR], k_w, wa)
    fk = f(x, uc, pars, wind)
    cx = cg[0]
    cy = cg[1]
    if cx == 0.0 and cy == 0.0:
        return fk
    T = uc[U_TMR]
    Fx = T * np.cos(uc[U_THR]) * np.sin(uc[U_THP])
    Fy = T * np.sin(uc[U_THR])
    Fz = -T * np.cos(uc[U_THR]) * np.cos(uc[U_THP])
    out = np.empty(NX)
    for i in range(NX):
        out[i] = fk[i]
    out[X_P] += -cy * Fz / pars.Jxx
    out[X_Q] += cx * Fz / pars.Jyy
    out[X_R] += (cy * Fx - cx * Fy) / pars.Jzz
    return (out[0], out[1], out[2], out[3], out[4], out[5], out[6], out[7], out[8], out[9], out[10], out[11])


@numba.njit(cache=True)
def truth_rk4_step(x, u, h, pars, wind, gust_rate, rotor, cg, out):
    """One RK4 step of ``h`` s of :func:`truth_f` into ``out`` (may be ``x``); ``rk4_step``'s arithmetic."""
    h2 = 0.5 * h
    h6 = h / 6.0
    k = np.empty((4, NX))
    xk = np.empty(NX)
    for stage in range(4):
        if stage == 0:
            for i in range(NX):
                xk[i] = x[i]
        else:
            c = h if stage == 3 else h2
            for i in range(NX):
                xk[i] = x[i] + c * k[stage - 1, i]
        fk = truth_f(xk, u, pars, wind, gust_rate, rotor, cg)
        for i in range(NX):
            k[stage, i] = fk[i]
    for i in range(NX):
        out[i] = x[i] + h6 * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


def mass_scaled(params: HelicopterParams, scale: float) -> tuple[HelicopterParams, np.ndarray]:
    """The vehicle of ``params`` with its mass multiplied by ``scale`` (—, > 0), as (truth params, control gain).

    Payload at the centre of gravity: ``k_D`` and the inertias per unit mass
    divided by ``scale`` (``dataclasses.replace``), geometry and control limits
    unchanged; the gain (4,) is ``1/scale`` on the two specific thrusts
    (T_MR, T_TR) and 1 on the cyclic angles (rad).
    """
    s = float(scale)
    if not (math.isfinite(s) and s > 0.0):
        raise ConfigError(f"mass scale must be a positive number, got {scale!r}")
    truth = replace(params, k_D=params.k_D / s, Jxx=params.Jxx / s, Jyy=params.Jyy / s, Jzz=params.Jzz / s)
    gain = np.ones(NU)
    gain[Control.T_MR] = gain[Control.T_TR] = 1.0 / s
    return truth, gain


CG_SCALE_M = 0.1
"""CG offset per unit ``spread`` in :func:`draw_truth_params` (m): ±0.02 m at spread 0.2, a 2.3° cyclic trim."""


def draw_truth_params(params: HelicopterParams, seed: int, spread: float = 0.2, *,
                      cg_scale_m: float = CG_SCALE_M) -> dict:
    """A truth vehicle drawn around the model ``params``: TruthPlant keywords ``{params, control_gain, cg_offset_m}``.

    Independent uniform factors in [1 − spread, 1 + spread] (seeded ``numpy`` Generator, in this
    order): mass m/m₀, the three absolute inertias, the drag area, the main- and tail-rotor thrust
    effectiveness; CG offset (c_x, c_y) uniform in ±spread·``cg_scale_m`` (m).  Per unit mass
    (the model's form): ``J = J₀·f_J/f_m``, ``k_D = k_D₀·f_D/f_m``, gains ``f_T/f_m`` on T_MR and
    T_TR, 1 on the cyclics.  A draw whose inertias are not realisable (triangle inequality) is
    redrawn from the same Generator.  ``TruthPlant(dt=…, **draw)``.
    """
    s = float(spread)
    if not (math.isfinite(s) and 0.0 <= s < 1.0):
        raise ConfigError(f"spread must be in [0, 1), got {spread!r}")
    rng = np.random.default_rng(int(seed))
    while True:
        fac = rng.uniform(1.0 - s, 1.0 + s, 7)
        cg = rng.uniform(-s, s, 2) * float(cg_scale_m)
        fm, fxx, fyy, fzz, fd, ft_mr, ft_tr = fac
        J = (params.Jxx * fxx / fm, params.Jyy * fyy / fm, params.Jzz * fzz / fm)
        if all(J[i] <= J[(i + 1) % 3] + J[(i + 2) % 3] for i in range(3)):
            break
    truth = replace(params, Jxx=J[0], Jyy=J[1], Jzz=J[2], k_D=params.k_D * fd / fm)
    gain = np.ones(NU)
    gain[Control.T_MR] = ft_mr / fm
    gain[Control.T_TR] = ft_tr / fm
    return {"params": truth, "control_gain": gain, "cg_offset_m": cg}


def _taus(actuator_tau_s) -> np.ndarray | None:
    if actuator_tau_s is None:
        return None
    tau = np.broadcast_to(np.asarray(actuator_tau_s, dtype=float), (NU,)).copy()
    if not np.all(np.isfinite(tau)) or np.any(tau < 0.0):
        raise ConfigError(f"actuator time constants must be finite and >= 0 s, got {actuator_tau_s!r}")
    return None if not np.any(tau > 0.0) else tau


def _rates(rate_limit) -> np.ndarray | None:
    if rate_limit is None:
        return None
    r = np.broadcast_to(np.asarray(rate_limit, dtype=float), (NU,)).copy()
    if np.any(np.isnan(r)) or np.any(r <= 0.0):
        raise ConfigError(f"rate limits must be > 0 (command units per s; inf = none), got {rate_limit!r}")
    return None if np.all(np.isinf(r)) else r


def actuator_substep(u_act: np.ndarray, u_cmd: np.ndarray, h: float, tau: np.ndarray,
                     rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(actuator after ``h`` s, its mean over them) of ``u̇ = clip((u_cmd − u)/τ, ±r)`` from ``u_act``, exactly.

    Per channel: τ (s; 0 = a pure rate limit), r (command units per s; inf = none).
    """
    new = np.empty(NU)
    mean = np.empty(NU)
    for i in range(NU):
        u, c, T, r = float(u_act[i]), float(u_cmd[i]), float(tau[i]), float(rate[i])
        d = c - u
        sgn = 1.0 if d >= 0.0 else -1.0
        ramp = abs(d) - r * T if T > 0.0 else abs(d)  # distance covered at the full rate
        t1 = ramp / r if ramp > 0.0 else 0.0  # time at the rate limit (s)
        if t1 >= h:  # at the limit all along
            new[i] = u + sgn * r * h
            mean[i] = u + 0.5 * sgn * r * h
            continue
        integral, u1 = 0.0, u
        if t1 > 0.0:  # ∫ over the ramp
            integral = t1 * u + 0.5 * sgn * r * t1 * t1
            u1 = u + sgn * r * t1
        rest = h - t1
        if T > 0.0:
            d1 = c - u1
            e = math.exp(-rest / T)
            new[i] = c - d1 * e
            integral += rest * c - d1 * T * (1.0 - e)
        else:
            new[i] = c
            integral += rest * c
        mean[i] = integral / h
    return new, mean


class TruthPlant:
    """The helicopter the controller really flies (see the module docstring).

    ``params``: the truth vehicle (SI, per unit mass); ``dt``: control period (s);
    ``n_sub``: RK4 sub-steps per period; ``wind_ned``: steady wind (m/s, NED) or
    None; ``control_gain``: (4,) multipliers from command to model control (—),
    None = ones; ``actuator_tau_s``: None, one time constant or four (s, per
    control [T_MR, θ_R, θ_P, T_TR], 0 = none); ``u0``: initial actuator
    positions (command units) or None = the first command; ``atmosphere``: an
    :class:`~noe.world.atmosphere.Atmosphere` (wind added to ``wind_ned``) or None;
    ``rotor``: :class:`RotorAero` or None; ``cg_offset_m``: (c_x, c_y) (m) or None;
    ``rate_limit``: None, one or four (command units per s, inf = none);
    ``delay_s``: transport delay (s, a whole number of sub-steps dt/n_sub).
    """

    def __init__(self, params: HelicopterParams, dt: float, n_sub: int = 1, *, wind_ned=None, control_gain=None,
                 actuator_tau_s=None, u0=None, atmosphere: Atmosphere | None = None, rotor: RotorAero | None = None,
                 cg_offset_m=None, rate_limit=None, delay_s: float = 0.0):
        self.params = params
        self.dt = float(dt)
        self.n_sub = int(n_sub)
        if not (self.dt > 0 and math.isfinite(self.dt)) or self.n_sub < 1:
            raise ConfigError(f"dt must be positive and n_sub at least 1, got dt = {dt!r} s, n_sub = {n_sub!r}")
        self.wind_ned = None if wind_ned is None else np.asarray(wind_ned, dtype=float)
        if self.wind_ned is not None and (self.wind_ned.shape != (3,) or not np.all(np.isfinite(self.wind_ned))):
            raise ConfigError(f"wind_ned must be 3 finite numbers (m/s, NED), got {wind_ned!r}")
        self._wind = ZERO_WIND if self.wind_ned is None else tuple(float(w) for w in self.wind_ned)
        gain = np.ones(NU) if control_gain is None else np.asarray(control_gain, dtype=float)
        if gain.shape != (NU,) or not np.all(np.isfinite(gain)):
            raise ConfigError(f"control_gain must be {NU} finite numbers, got {control_gain!r}")
        self.control_gain = gain
        self._unit_gain = bool(np.all(gain == 1.0))
        if atmosphere is not None and not isinstance(atmosphere, Atmosphere):
            raise ConfigError(f"atmosphere must be a noe.world.Atmosphere or None, got {type(atmosphere).__name__}")
        self.atmosphere = atmosphere
        if rotor is not None and not isinstance(rotor, RotorAero):
            raise ConfigError(f"rotor must be a RotorAero or None, got {type(rotor).__name__}")
        self.rotor = rotor
        self._rotor = NO_ROTOR if rotor is None else rotor.packed
        if rotor is not None and params.k_w != 0.0:
            # The rotor's own heave term (k_w of RotorAero) replaces the model vehicle's: not counted twice.
            self.params = params = replace(params, k_w=0.0)
        cg = NO_CG if cg_offset_m is None else tuple(float(c) for c in np.asarray(cg_offset_m, dtype=float).ravel())
        if len(cg) != 2 or not all(math.isfinite(c) for c in cg):
            raise ConfigError(f"cg_offset_m must be 2 finite numbers (c_x, c_y) in m, got {cg_offset_m!r}")
        self.cg_offset_m = cg
        self.tau_s = _taus(actuator_tau_s)
        self.rate_limit = _rates(rate_limit)
        h = self.dt / self.n_sub
        if self.tau_s is not None:
            lag = self.tau_s > 0.0
            self._alpha = np.where(lag, -np.expm1(-h / np.where(lag, self.tau_s, 1.0)), 1.0)  # 1 − e^{−h/τ}
            self._mean_w = np.where(lag, self.tau_s / h * self._alpha, 0.0)  # (τ/h)(1 − e^{−h/τ})
        d = float(delay_s)
        subs = round(d / h) if math.isfinite(d) else -1
        if subs < 0 or abs(subs * h - d) > 1e-9 * max(1.0, d):
            raise ConfigError(f"delay_s must be >= 0 and a whole number of sub-steps of {h:g} s, got {delay_s!r}")
        self.delay_s = d
        self._delay = divmod(subs, self.n_sub)  # (whole periods N, extra sub-steps m)
        self._plain = self.rotor is None and cg == NO_CG
        self.reset(u0)

    @classmethod
    def mismatched(cls, model_params: HelicopterParams, dt: float, n_sub: int = 1, *, mass_scale: float = 1.0,
                   wind_ned=None, actuator_tau_s=None, u0=None) -> TruthPlant:
        """The MPC's vehicle ``model_params`` with mass × ``mass_scale`` (:func:`mass_scaled`), wind, lags."""
        truth, gain = mass_scaled(model_params, mass_scale) if mass_scale != 1.0 else (model_params, None)
        return cls(truth, dt, n_sub, wind_ned=wind_ned, control_gain=gain, actuator_tau_s=actuator_tau_s, u0=u0)

    def reset(self, u0=None) -> None:
        """Start again: actuator positions and delay FIFO at ``u0`` (command units, saturated; None: the next
        command), time 0, the atmosphere reset to its seed."""
        self.t = 0.0
        self._fifo = None
        if self.atmosphere is not None:
            self.atmosphere.reset()
        if u0 is None:
            self._u_act = None
            return
        u0 = np.asarray(u0, dtype=float)
        if u0.shape != (NU,):
            raise ValueError(f"u0 must have shape ({NU},), got {u0.shape}")
        self._u_act = np.clip(u0, self.params.u_min, self.params.u_max)

    @property
    def actuator(self) -> np.ndarray | None:
        """Current actuator positions (command units; a copy), None before the first command without ``u0``."""
        return None if self._u_act is None else self._u_act.copy()

    def rates(self, x: np.ndarray, u_actuator: np.ndarray, wind_ned=None, gust_rate=None) -> np.ndarray:
        """ẋ (12,) the truth integrates at state ``x`` with the actuators at ``u_actuator`` (gain applied here).

        ``wind_ned`` (m/s NED) / ``gust_rate`` (rad/s body): the wind and angular gust to use (None: the steady
        wind, no gust rates).
        """
        u = np.asarray(u_actuator, dtype=float) * self.control_gain
        wind = self._wind if wind_ned is None else tuple(float(w) for w in wind_ned)
        x = np.asarray(x, dtype=float)
        if self._plain and gust_rate is None:
            return np.array(f(x, u, self.params.packed, wind))
        gr = np.zeros(3) if gust_rate is None else np.asarray(gust_rate, dtype=float)
        return np.array(truth_f(x, u, self.params.packed, wind, gr, self._rotor, self.cg_offset_m))

    def steady_wind(self, x: np.ndarray) -> np.ndarray:
        """The wind's steady part at state ``x`` (3, m/s NED): ``wind_ned`` plus the atmosphere's sheared mean
        wind at x's height above ground (no turbulence, no gusts)."""
        wind = np.array(self._wind, dtype=float)
        if self.atmosphere is not None and not self.atmosphere.is_calm:
            wind = wind + self.atmosphere.mean_wind_ned(self.atmosphere.height_agl(x))
        return wind

    def trim_at(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """This vehicle's own steady straight flight ``(x_T, u_T)`` (command units) at the ground velocity,
        heading and position of ``x`` in the steady wind there (:meth:`steady_wind`), solved from the nearby
        trim ``(x, u)`` (e.g. the model's) with :func:`noe.vehicle.trim.trim_rates`: body velocity, φ, θ and
        the commands change, rates zero.  With the actuators settled at u_T (:meth:`reset`) a step from x_T
        changes no velocity or rate but by the turbulence.  Raises ConfigError when the vehicle has no such
        steady flight within its limits."""
        from noe.vehicle.trim import trim_rates  # here: noe.vehicle imports nothing of the world

        wind = self.steady_wind(x)
        return trim_rates(lambda xs, us: self.rates(xs, us, wind_ned=wind), x, u, self.params.u_min,
                          self.params.u_max)

    def _delayed(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(command of the first m sub-steps, command of the rest) after the FIFO."""
        n_periods, m = self._delay
        if self._fifo is None:
            fill = u if self._u_act is None else self._u_act
            self._fifo = collections.deque([fill.copy()] * (n_periods + 2), maxlen=n_periods + 2)
        self._fifo.append(u.copy())
        return self._fifo[0], self._fifo[1]  # commands k−N−1, k−N

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State after one control period with the command ``u`` held (zero-order hold); a new array."""
        x, u = step_inputs(x, u, self.params)  # the kernel steps x in place
        h = self.dt / self.n_sub
        pars = self.params.packed
        wind, gust = self._wind, None
        if self.atmosphere is not None and not self.atmosphere.is_calm:
            w_atm, gust = self.atmosphere.sample(self.t, x)
            wind = tuple(float(a + b) for a, b in zip(self._wind, w_atm, strict=True))
        self.t += self.dt
        plain = self._plain and (gust is None or not np.any(gust))
        if plain and self.tau_s is None and self.rate_limit is None and self.delay_s == 0.0:
            applied = u if self._unit_gain else u * self.control_gain
            for _ in range(self.n_sub):
                rk4_step(x, applied, h, pars, wind, x)
            return x
        gust = np.zeros(3) if gust is None else gust
        if self.delay_s > 0.0:
            u_first, u_then = self._delayed(u)
        else:
            u_first = u_then = u
        if self._u_act is None:
            self._u_act = u_first.copy()
        m = self._delay[1]
        tau = self.tau_s if self.tau_s is not None else np.zeros(NU)
        for i in range(self.n_sub):
            cmd = u_first if i < m else u_then
            if self.rate_limit is not None:
                self._u_act, mean = actuator_substep(self._u_act, cmd, h, tau, self.rate_limit)
            elif self.tau_s is not None:
                mean = cmd + (self._u_act - cmd) * self._mean_w
                self._u_act = self._u_act + self._alpha * (cmd - self._u_act)
            else:
                mean = cmd
                self._u_act = cmd.copy()
            applied = mean if self._unit_gain else mean * self.control_gain
            if plain:
                rk4_step(x, applied, h, pars, wind, x)
            else:
                truth_rk4_step(x, applied, h, pars, wind, gust, self._rotor, self.cg_offset_m, x)
        return x


def entry_bound_m(terrain, start_ne, heading_rad: float, speed_mps: float, thrust0: float, *, tau_s: float = 0.0,
                  rate: float = math.inf, delay_s: float = 0.0, g: float | None = None, seconds: float = 3.0,
                  h: float = 0.001, climb_to: float | None = None) -> tuple[float, float]:
    """(least max AGL error (m), its time (s)) any controller can have from a trimmed *level* entry.

    The vehicle starts at its AGL target over ``terrain`` at ``start_ne`` (m), flying level along
    ``heading_rad`` at ``speed_mps`` with main-rotor thrust ``thrust0`` (m/s², ≈ g at trim).  The fastest it
    can follow a falling terrain is to cut the thrust to zero at t = 0: the cut reaches the rotor after
    ``delay_s`` through the truth actuator (``u̇ = clip((0 − u)/τ, ±rate)``: noe.world.truth.actuator_substep,
    τ = ``tau_s``), attitude level, horizontal speed held.  The AGL error is then at least
    e(t) = (T(start) − T(path at v·t)) − drop(t), drop'' = g − thrust; its maximum over ``seconds`` is a floor
    under the flight's max |AGL error| (tilting the thrust adds a little downward acceleration only once the
    body has rotated, which this leaves out).  Ideal actuators (τ = 0, no rate limit, no delay) on a plane
    descending at γ: e = v tanγ t − g t²/2, max (v tanγ)²/(2g).

    ``climb_to`` (m/s²): the mirror for a rising terrain — the thrust commanded to this (the vehicle's most) at
    t = 0, e(t) = (T(path) − T(start)) − rise(t), rise'' = thrust − g, the error *below* the target; where
    its maximum reaches the AGL target, no controller keeps this entry off the ground (a lighter bound than the
    flight's: the body's rotation, the speed it loses and a truth vehicle's lower thrust are left out)."""
    from noe.world.sensors import G_MPS2

    g = G_MPS2 if g is None else float(g)
    tau, r = np.full(NU, float(tau_s)), np.full(NU, float(rate))
    u = np.full(NU, float(thrust0))
    command = np.zeros(NU) if climb_to is None else np.full(NU, float(climb_to))
    steps = int(round(seconds / h))
    t = np.arange(1, steps + 1) * h
    thrust = np.empty(steps)
    for k in range(steps):
        if (k + 1) * h <= delay_s + 1e-12:  # the old command still acts
            thrust[k] = thrust0
            continue
        u, mean = actuator_substep(u, command, h, tau, r)
        thrust[k] = mean[0]
    a = g - thrust  # down (m/s²), each step's mean
    vz = np.cumsum(a) * h  # down (m/s) at each step's end
    drop = np.cumsum(vz) * h - 0.5 * h * h * np.cumsum(a)  # exact for a constant acceleration per step
    s = speed_mps * t
    n = start_ne[0] + s * math.cos(heading_rad)
    e = start_ne[1] + s * math.sin(heading_rad)
    fall = float(terrain.elevation(start_ne[0], start_ne[1])) - np.asarray(terrain.elevation(n, e), dtype=float)
    err = fall - drop if climb_to is None else drop - fall  # above the target falling, below it climbing
    k = int(np.argmax(err))
    return float(err[k]), float(t[k])


WORLD_PRESETS = ("calm", "light", "moderate", "severe")
"""The ``[world]`` presets :func:`world_preset` knows."""
PRESET_SPREAD = 0.1
"""Parameter spread of the presets' truth vehicle (±10 %)."""
PRESET_RATE_LIMIT = (2.0 * 9.80665, 1.0, 1.0, 1.0 * 9.80665)
"""Presets' actuator rate limits [T_MR m/s³, θ_R rad/s, θ_P rad/s, T_TR m/s³]: full cyclic travel in 0.35 s."""

PRESET_DELAY_PERIODS = 1
"""Presets' transport delay in control periods: a command computed in one frame reaches the servos in the
next.  The MPC can be told it and compensate it (``[mpc] command_delay_s``, noe.control.delay; off by default)."""


def world_preset(name: str, seed: int, params: HelicopterParams | None = None, *, dt: float = 0.05,
                 terrain=None, mean_wind_mps: float | None = None, wind_from_deg: float | None = None,
                 spread: float | None = None) -> tuple[Atmosphere, dict]:
    """(atmosphere, TruthPlant keywords) of a ``[world]`` preset: ``TruthPlant(dt=dt, atmosphere=atm, **kw)``.

    ``calm``: still air and the model's own vehicle (``kw = {"params": params}``: the plant is
    HelicopterPlant bit for bit).  ``light`` / ``moderate`` / ``severe``: W20 = 15 / 30 / 45 kt mean
    wind (sheared, z0 = 0.15 ft, from a direction drawn from ``seed``) and Dryden turbulence of that
    W20 (:meth:`Atmosphere.preset`, span = the rotor diameter), over ``terrain`` (``elevation(n, e)``;
    None: h = −d); and the same truth vehicle in all three: :func:`draw_truth_params` (±10 %,
    ``seed``), :class:`RotorAero` (defaults), first-order lags τ = 16/(γΩ) = 0.05 s on the cyclics
    (the rotor's flapping time constant), the Pitt–Peters hover inflow time constant
    0.849/(4λ₀Ω) = 0.07 s on the thrusts, ``PRESET_RATE_LIMIT``, a transport delay of ``PRESET_DELAY_PERIODS``
    control periods ``dt`` (s).  ``params``: the MPC's vehicle (None: the defaults).  Overrides:
    ``mean_wind_mps`` (W20 of the mean wind, m/s; the turbulence keeps the preset's intensity),
    ``wind_from_deg`` (°), ``spread`` (the truth vehicle's ±share; 0 = the model's parameters).
    ``calm`` with no override is exactly today's plant; with one it is the model's vehicle in that wind
    (and with ``spread``, a drawn vehicle).
    """
    if name not in WORLD_PRESETS:
        raise ConfigError(f"world preset must be one of {', '.join(WORLD_PRESETS)}, got {name!r}")
    params = params or HelicopterParams()
    rotor = RotorAero()
    atm = Atmosphere.preset(name, seed, terrain=terrain, span_m=2.0 * rotor.radius_m, mean_wind_mps=mean_wind_mps,
                            direction_from_deg=wind_from_deg)
    if name == "calm":
        kw = {"params": params} if not spread else draw_truth_params(params, seed, spread)
        return atm, kw
    kw = draw_truth_params(params, seed, PRESET_SPREAD if spread is None else spread)
    kw.update(rotor=rotor, **preset_actuators(dt, rotor))
    return atm, kw


def preset_actuators(dt: float = 0.05, rotor: RotorAero | None = None) -> dict:
    """The presets' actuators as TruthPlant keywords (see :func:`world_preset`): ``actuator_tau_s`` (the
    Pitt–Peters inflow time constant on the thrusts, the flapping lag on the cyclics), ``rate_limit``
    (:data:`PRESET_RATE_LIMIT`), ``delay_s`` (:data:`PRESET_DELAY_PERIODS` control periods of ``dt`` s)."""
    rotor = rotor or RotorAero()
    omega = rotor.tip_speed_mps / rotor.radius_m
    tau_thrust = 0.849 / (4.0 * rotor.inflow * omega)
    return {"actuator_tau_s": (tau_thrust, rotor.flap_lag_s, rotor.flap_lag_s, tau_thrust),
            "rate_limit": PRESET_RATE_LIMIT, "delay_s": PRESET_DELAY_PERIODS * float(dt)}
