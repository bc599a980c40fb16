"""A truth plant that is not the MPC's model: other parameters, steady wind, actuator lags.

The MPC predicts with :mod:`noe.vehicle` in calm air with ideal actuators
(the thesis' setting, README "Known limits"), plus — by default — a constant
acceleration it estimates from how the vehicle really moved
(:mod:`noe.control.disturbance`), which absorbs the steady part of a mass,
thrust or wind error; a lag is not in its model.  :class:`TruthPlant` keeps the
interface of :class:`noe.sim.plant.HelicopterPlant` (``step(x, u) -> x_next``,
one control period ``dt`` with ``u`` held) and the same compiled RK4 kernel
(:func:`noe.vehicle.kernels.rk4_step`), and differs in three ways, each
optional:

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
  but gravity scaled by ``m₀/m``).
* **Wind** — a steady wind ``wind_ned`` (m/s, NED, the direction the air
  moves *to*).  In this model wind enters only the drag, through the
  air-relative velocity ``V_air = V − R_bnᵀ w`` (:mod:`noe.vehicle.dynamics`):
  a vehicle at rest in a 10 m/s wind feels ``k_D · 10² = 0.25 m/s²``
  downwind at the default ``k_D = 0.0025 /m``.
* **Actuator lags** — first order, ``τ u̇_act = u_cmd − u_act`` with a time
  constant per control (s; 0 = no lag on that channel).  The actuator state
  ``u_act`` (command units, the same as ``u``) is carried inside the plant.
  Discretisation, per RK4 sub-step of ``h = dt / n_sub`` (per control period
  when ``n_sub = 1``): the state advances exactly under the held command,

      u_act ← u_act + (1 − e^{−h/τ}) (u_cmd − u_act),

  and over the sub-step the vehicle equations receive the *mean* of that
  exact response, ``u_cmd + (u_act − u_cmd)·(τ/h)(1 − e^{−h/τ})`` (the start
  value of u_act), so each sub-step delivers the exact control impulse and no
  half-step delay is added.  ``u_act`` starts at ``u0`` (constructor or
  :meth:`TruthPlant.reset`), else at the first command received.

The command is saturated at the truth parameters' control limits before the
lag (so the actuator never leaves them), the gain applies after it.  With no
mismatch (default parameters, unit gains, no wind, no lag) a step is the
arithmetic of ``HelicopterPlant`` bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from noe.errors import ConfigError
from noe.sim.plant import step_inputs
from noe.vehicle import Control, HelicopterParams
from noe.vehicle.kernels import NU, ZERO_WIND, f, rk4_step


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


def _taus(actuator_tau_s) -> np.ndarray | None:
    if actuator_tau_s is None:
        return None
    tau = np.broadcast_to(np.asarray(actuator_tau_s, dtype=float), (NU,)).copy()
    if not np.all(np.isfinite(tau)) or np.any(tau < 0.0):
        raise ConfigError(f"actuator time constants must be finite and >= 0 s, got {actuator_tau_s!r}")
    return None if not np.any(tau > 0.0) else tau


class TruthPlant:
    """The helicopter the controller really flies (see the module docstring).

    ``params``: the truth vehicle (SI, per unit mass); ``dt``: control period (s);
    ``n_sub``: RK4 sub-steps per period; ``wind_ned``: steady wind (m/s, NED) or
    None; ``control_gain``: (4,) multipliers from command to model control (—),
    None = ones; ``actuator_tau_s``: None, one time constant or four (s, per
    control [T_MR, θ_R, θ_P, T_TR], 0 = none); ``u0``: initial actuator
    positions (command units) or None = the first command.
    """

    def __init__(self, params: HelicopterParams, dt: float, n_sub: int = 1, *, wind_ned=None, control_gain=None,
                 actuator_tau_s=None, u0=None):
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
        self.tau_s = _taus(actuator_tau_s)
        h = self.dt / self.n_sub
        if self.tau_s is not None:
            lag = self.tau_s > 0.0
            self._alpha = np.where(lag, -np.expm1(-h / np.where(lag, self.tau_s, 1.0)), 1.0)  # 1 − e^{−h/τ}
            self._mean_w = np.where(lag, self.tau_s / h * self._alpha, 0.0)  # (τ/h)(1 − e^{−h/τ})
        self.reset(u0)

    @classmethod
    def mismatched(cls, model_params: HelicopterParams, dt: float, n_sub: int = 1, *, mass_scale: float = 1.0,
                   wind_ned=None, actuator_tau_s=None, u0=None) -> TruthPlant:
        """The MPC's vehicle ``model_params`` with mass × ``mass_scale`` (:func:`mass_scaled`), wind, lags."""
        truth, gain = mass_scaled(model_params, mass_scale) if mass_scale != 1.0 else (model_params, None)
        return cls(truth, dt, n_sub, wind_ned=wind_ned, control_gain=gain, actuator_tau_s=actuator_tau_s, u0=u0)

    def reset(self, u0=None) -> None:
        """Set the actuator positions (command units, saturated), or forget them (None: the next command)."""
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

    def rates(self, x: np.ndarray, u_actuator: np.ndarray) -> np.ndarray:
        """ẋ (12,) the truth integrates at state ``x`` with the actuators at ``u_actuator`` (gain applied here)."""
        u = np.asarray(u_actuator, dtype=float) * self.control_gain
        return np.array(f(np.asarray(x, dtype=float), u, self.params.packed, self._wind))

    def step(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State after one control period with the command ``u`` held (zero-order hold); a new array."""
        x, u = step_inputs(x, u, self.params)  # the kernel steps x in place
        h = self.dt / self.n_sub
        pars = self.params.packed
        if self.tau_s is None:
            applied = u if self._unit_gain else u * self.control_gain
            for _ in range(self.n_sub):
                rk4_step(x, applied, h, pars, self._wind, x)
            return x
        if self._u_act is None:
            self._u_act = u.copy()
        for _ in range(self.n_sub):
            mean = u + (self._u_act - u) * self._mean_w
            rk4_step(x, mean if self._unit_gain else mean * self.control_gain, h, pars, self._wind, x)
            self._u_act = self._u_act + self._alpha * (u - self._u_act)
        return x
