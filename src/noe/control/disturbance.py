"""Offset-free tracking: an input-disturbance model in the MPC's prediction and its estimator.

Why.  The MPC predicts with the design vehicle in calm air; the vehicle it flies
may be heavier or lighter, fly in wind, or have other thrust than the model
says (``noe.world.TruthPlant``).  Each of these is a force the model does not
know, and a receding-horizon controller with a wrong model settles where the
model's prediction is right, not where the vehicle is: a standing altitude
offset (−0.7 m at +20 % mass) or a standing cross-track drift.  The textbook
remedy (Pannocchia & Rawlings, "Disturbance models for offset-free
model-predictive control", AIChE J. 49(2), 2003; Maeder, Borrelli & Morari,
"Linear offset-free model predictive control", Automatica 45(10), 2009) is to
augment the model with a constant disturbance, estimate it from the measured
state, and predict with the estimate.

The disturbance model.  A constant acceleration d̂ (3, NED, m/s²) added to the
translational dynamics, ẍ_ned = f(x, u) + d̂ (``bias`` in
:mod:`noe.vehicle.dynamics`, threaded through every RK4 kernel and the
prediction).  An acceleration in NED is the "input disturbance" of this
airframe: every one of the mismatches above is, to first order, an unmodelled
force — a mass error scales the rotor forces (an error along the thrust, i.e.
mostly vertical), wind changes the drag (mostly along the wind).  Three
components for three translational degrees of freedom: with full-state
measurement the augmented system is detectable (the condition of Pannocchia &
Rawlings, n_d ≤ n_y) and each component is seen directly in the velocity.

The estimator (:class:`DisturbanceEstimator`).  The textbook observer of the
augmented model with full-state measurement, run at the control rate and
applied once per update: at every control step k of an update the MPC sees the
measured state x_k and applies u_k (``BasisMPC.actuate``: under the inner loop
u_k includes the feedback on the *measured* state, so this is the control the
plan really delivered); both are recorded.  At the next update the model, with
the estimate in force, predicts each step from its measured state,
x̂_{k+1} = F(x_k, u_k, d̂) (the compiled RK4 step the plant flies, the control
saturated as the plant does), and the velocity residuals
Δv_k = v_ned(x_{k+1}) − v_ned(x̂_{k+1}) summed over the N_U steps of the
update period T = N_U·dt are, to first order, (d − d̂)·T.  The estimate is
filtered toward them:

    d̂ ← d̂ + L · Σ_k Δv_k / T,     then |d̂| ≤ D_MAX (the vector scaled back),

a first-order filter d̂_{i+1} − d = (1 − L)(d̂_i − d) for a constant d: time
constant −T / ln(1 − L).  With no mismatch each one-step prediction is the
plant's own arithmetic (the same compiled step, the same state and control),
so Δv = 0 exactly and d̂ stays exactly zero: a nominal flight is the same to
the bit.

Why one-step predictions and not one N_U-step replay of the update from its
first state: over 0.5 s an attitude difference between model and vehicle
(what an actuator lag makes) grows through the attitude's double integrator
and shows in the velocity as a large transient force, which the estimate then
chases.  Measured on Mt. Adams with the 0.2 s lag on all four actuators: the
N_U-step replay crashed 3 of 4 lag flights at L = 0.15 and left a spurious
|d̂| ≈ 0.13 m/s² at L = 0.1; the one-step form flies all of them at 0.15 and
ends with d̂ = 0 (to 1e-3) for the lag alone.

The moment part (``disturbance = "estimate+moment"``; opt-in, ``DISTURBANCE_FORMS`` says why).
The same residual in the body rates, Δω_k = ω(x_{k+1}) − ω(x̂_{k+1}), summed over the
window and divided by T, is an unmodelled angular acceleration m (body, rad/s²): a moment
per inertia the model does not have — a CG offset, the rotor disc's tilt with airspeed (flapping:
``noe.world.truth``), a trim moment of another airframe. Without it the MPC plans each update with
the model's moments, the vehicle leaves the plan at the moment's rate and the next update corrects
it with a step: a re-planning sawtooth at the update rate (measured in the world study: 99 % of the
cyclic's variance at 2 Hz and its harmonics in steady wind with the rotor aerodynamics). The
estimate m̂ ← m̂ + L_m · Σ_k Δω_k / T, |m̂_i| ≤ M_MAX,i, is filtered exactly as d̂ (its own gain,
``MOMENT_GAIN``, and a limit per axis, ``MOMENT_LIMIT_SHARE`` of the control authority) and
predicted with as ω̇ = … + m̂ (the ``bias`` argument's last three entries). With the inner loop the
prediction's rate feedback answers the predicted moment, so the plan carries the attitude and rates
the vehicle really settles at.
Six components for six degrees of freedom; each is seen
directly in its velocity or rate (n_d ≤ n_y).

Gain and limit (``GAIN``, ``LIMIT_MPS2``): see their docstrings.

Where it lives: a class of its own, used by :class:`noe.control.mpc.BasisMPC`
(``MPCConfig.disturbance = "estimate" | "estimate+moment" | "off"``), because the estimator is not
part of the QP — it needs only the model, the controls applied and the measured
states — so it is tested alone (closed-form cases in
``tests/control/test_disturbance.py``) and any controller predicting with
:mod:`noe.vehicle` (StandardMPC inherits it) can carry one.
"""

from __future__ import annotations

import numba
import numpy as np

from noe.vehicle import HelicopterParams, State, velocity_ned
from noe.vehicle.kernels import NU, X_P, ZERO_BIAS, ZERO_WIND, ground_velocity, rk4_step

DISTURBANCE_FORMS = ("estimate", "estimate+moment", "off")
"""``MPCConfig.disturbance``: "estimate" (offset-free: predict with the estimated NED acceleration,
noe's default), "estimate+moment" (the same and the body angular acceleration, the moment part below)
or "off" (the thesis: the model as designed).

Why the moment part is not the default: it removes the re-planning sawtooth of a steady moment (a
2 cm CG offset: cyclic rate 0.47 → 4e-5 rad/s RMS) and changes nothing on the robustness grid
(reports/robustness/moment: 2 × 166 flights, the same outcomes), but in severe turbulence the
one-step rate residuals are mostly gust response, and on Mt. Adams at 20 kts in the ``severe``
world (45 kt, seed 6) the flight with it hit the ground 9.25 s after the start, where the force
estimate alone flies on (least clearance 1.42 m); gains 0.03 and 0.05 hit too.  Until the moment
residual is filtered against turbulence (or gated on the rate loop's activity) it is opt-in."""

RATES = slice(State.P, State.R + 1)
"""The body rates [p, q, r] in the state vector."""

GAIN = 0.1
"""L, the share of the measured acceleration residual taken per update (—).  At N_U·dt = 0.5 s the
filter's time constant is −0.5 s / ln(0.9) = 4.7 s.  Measured (flat terrain, 10 m/s, +20 % mass from
the design trim; tests/control/test_disturbance.py): the AGL error, −0.64 m at 2 s, is −0.11 m at
10 s, −0.05 m at 15 s and −0.016 m standing (without the estimate −0.73 m standing); the estimate is
88 % of the deficit at 10 s.  Why not faster: the 0.2 s first-order lag on all four actuators (not in
the model) leaves a residual at every change of command — a transient ∝ the command's rate, not a
disturbance — and the estimate integrating it closes a loop through the pitch dynamics that
oscillates with growing amplitude at L = 0.2 (ground collision at 484 s on Mt. Adams at 10 kts) and
L = 0.3 (at 112 s); L = 0.15 flies every lag flight, L = 0.1 keeps a factor 2 to the measured
instability.  A residual's white noise σ reaches the estimate attenuated to σ·sqrt(L / (2 − L)) = 0.23 σ."""

LIMIT_MPS2 = 0.5 * 9.80665
"""D_MAX (m/s²): the largest estimate magnitude, 0.5 g — 2.5 times the +20 % mass deficit
((s − 1) g = 1.96 m/s²) and ~13 times the drag change of a 10 m/s crosswind (0.37 m/s² at 10 m/s
ground speed); beyond it the model is not "nearly right" and a bias would hide a fault rather than
remove an offset."""


MOMENT_GAIN = GAIN
"""L_m, the share of the measured angular-acceleration residual taken per update (—): GAIN's time
constant (4.7 s at N_U·dt = 0.5 s).  A rate residual settles faster than a velocity residual (the
rate loop's bandwidth), and the same 0.2 s actuator lag leaves its transient in the rates too: the
lag flights of the robustness grid (reports/robustness) are the measurement that bounds it."""

MOMENT_LIMIT_SHARE = 0.3
"""M_MAX per axis as a share of the design vehicle's control authority at hover thrust (—): roll
h_R g sin θ_R,max / J_xx, pitch h_R g sin θ_P,max / J_yy, yaw l_T T_TR,max / J_zz (11.2, 3.4 and
32.7 rad/s² for the default vehicle, so 3.4, 1.0 and 9.8 rad/s²).  A CG 2 cm off the hub line is
~1.3 rad/s² of roll (the default vehicle's J_xx per unit mass is 0.15 m²), the drawn truth vehicle's
±1 cm (noe.world.truth) half that; an estimate beyond 30 % of the authority is not a small mismatch
but a fault, as for D_MAX."""


SETTLE_ITERATIONS = 5
"""Filter steps at gain 1 that :meth:`DisturbanceEstimator.settle` takes to the steady-flight fixed point."""


def moment_limits(params: HelicopterParams, share: float = MOMENT_LIMIT_SHARE) -> np.ndarray:
    """M_MAX (3, body rad/s²): ``share`` of the control moment per inertia at hover thrust, per axis."""
    g = params.g
    return share * np.array([params.h_R * g * np.sin(params.u_max[1]) / params.Jxx,
                             params.h_R * g * np.sin(params.u_max[2]) / params.Jyy,
                             params.l_T * params.u_max[3] / params.Jzz])


class DisturbanceEstimator:
    """d̂ (NED, m/s²) and m̂ (body, rad/s²) from the velocity and rate residuals of the model over
    each update period (module docstring).

    Use, per controller update at measured state x: :meth:`update` (x) with the window of the previous
    update, then predict with :attr:`bias`; after a successful update :meth:`start` (x); at every control
    step of that update :meth:`record` (u) the control applied.  ``dt`` (s) the control period,
    ``update_steps`` N_U, ``gain`` L (—), ``limit_mps2`` D_MAX, ``moment_gain`` L_m (—; 0: no moment
    estimate, the translational model alone), ``moment_limit_radps2`` M_MAX.
    """

    def __init__(self, params: HelicopterParams, dt: float, update_steps: int, gain: float = GAIN,
                 limit_mps2: float = LIMIT_MPS2, moment_gain: float = MOMENT_GAIN,
                 moment_limit_share: float = MOMENT_LIMIT_SHARE):
        if not 0.0 < gain <= 1.0:
            raise ValueError(f"the estimator gain must be in (0, 1], got {gain}")
        if not 0.0 <= moment_gain <= 1.0:
            raise ValueError(f"the moment estimator gain must be in [0, 1], got {moment_gain}")
        if not moment_limit_share > 0.0:
            raise ValueError(f"the moment estimate limit must be positive, got {moment_limit_share}")
        if not limit_mps2 > 0.0:
            raise ValueError(f"the estimate limit must be positive, got {limit_mps2} m/s²")
        self.pars = params.packed
        self.u_min, self.u_max = params.u_min, params.u_max
        self.dt = float(dt)
        self.update_steps = int(update_steps)
        self.gain = float(gain)
        self.limit = float(limit_mps2)
        self.moment_gain = float(moment_gain)
        self.moment_limit = moment_limits(params, moment_limit_share)
        self.estimate = np.zeros(3)
        self.moment = np.zeros(3)
        self.residual = np.full(3, np.nan)  # the last acceleration residual Δv / T (m/s²), NaN before one
        self.moment_residual = np.full(3, np.nan)  # the last angular residual Δω / T (rad/s²)
        self._open = False
        self._states: list[np.ndarray] = []  # measured states at the control steps of the open window
        self._applied: list[np.ndarray] = []  # the controls applied from them

    @property
    def bias(self) -> tuple[float, ...]:
        """The estimate as the kernels take it: 6 floats, d̂ (NED, m/s²) then m̂ (body, rad/s²)."""
        d, m = self.estimate, self.moment
        return (float(d[0]), float(d[1]), float(d[2]), float(m[0]), float(m[1]), float(m[2]))

    def reset(self) -> None:
        """Forget the estimate and the open window."""
        self.estimate = np.zeros(3)
        self.moment = np.zeros(3)
        self.residual = np.full(3, np.nan)
        self.moment_residual = np.full(3, np.nan)
        self.forget()

    def forget(self) -> None:
        """Close the open window without using it."""
        self._open, self._states, self._applied = False, [], []

    def window(self) -> tuple:
        """The open window (for :meth:`reopen`): whether open, its states and controls so far."""
        return self._open, list(self._states), list(self._applied)

    def reopen(self, window: tuple) -> None:
        """Back to a :meth:`window` taken earlier."""
        self._open, self._states, self._applied = window[0], list(window[1]), list(window[2])

    def start(self) -> None:
        """Open a window: the (state, control) pairs of the control steps from now on are recorded."""
        self._open, self._states, self._applied = True, [], []

    def record(self, x: np.ndarray, u: np.ndarray) -> None:
        """The measured state x (12,) at a control step of the open window and the control u (4,)
        applied from it for one control period."""
        if self._open:
            self._states.append(np.array(x, dtype=float))
            self._applied.append(np.array(u, dtype=float))

    def step_prediction(self, x: np.ndarray, u: np.ndarray, bias=None) -> np.ndarray:
        """The model's state one control period after the measured state x under the control u and the
        bias (default: the current estimate): :func:`model_step`."""
        return model_step(x, u, self.pars, self.u_min, self.u_max, self.dt, self.bias if bias is None else bias)

    def update(self, x: np.ndarray) -> np.ndarray | None:
        """Take the open window's residual, ending at the measured state x, into the estimate; the
        residual acceleration (3, m/s²), or None when no complete window was open (first update, a
        failed or supervised one).  The window is closed either way."""
        states, applied = self._states, self._applied
        complete = self._open and len(applied) == self.update_steps
        self.forget()
        if not complete:
            return None
        dv, dw = _window_residual(np.array(states + [np.asarray(x, dtype=float)]), np.array(applied), self.pars,
                                  self.u_min, self.u_max, self.dt, self.bias)
        if not (np.all(np.isfinite(dv)) and np.all(np.isfinite(dw))):
            return None
        period = len(applied) * self.dt
        residual, moment_residual = dv / period, dw / period
        self.estimate = _limited(self.estimate + self.gain * residual, self.limit)
        if self.moment_gain > 0.0:
            self.moment = np.clip(self.moment + self.moment_gain * moment_residual, -self.moment_limit,
                                  self.moment_limit)
        self.residual, self.moment_residual = residual, moment_residual
        return residual

    def settle(self, x: np.ndarray, u: np.ndarray, iterations: int = SETTLE_ITERATIONS) -> None:
        """Set the estimate to where :meth:`update` converges over steady flight at the measured state x
        under the control u (a vehicle in its own trim: every step of every window starts at x's velocity
        and rates and ends at them again).  Each window's residual is then (v(x) − v(F(x, u, d̂))) / dt, the
        filter's fixed point d̂* zeroes it; ``iterations`` steps of the filter at gain 1 reach it (the
        residual is linear in d̂ but for the one-step rotation of the attitude; measured at 10 % excess
        thrust and 2° of pitch cyclic, the one-step velocity misfit after 1, 2, 3, 4 steps: 3e-5, 3e-8,
        4e-11, 4e-14 m/s).  The limits apply as in :meth:`update`; the open window is forgotten."""
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        v, w = velocity_ned(x), x[RATES]
        for _ in range(iterations):
            x_hat = self.step_prediction(x, u)
            self.estimate = _limited(self.estimate + (v - velocity_ned(x_hat)) / self.dt, self.limit)
            if self.moment_gain > 0.0:
                self.moment = np.clip(self.moment + (w - x_hat[RATES]) / self.dt, -self.moment_limit,
                                      self.moment_limit)
        self.forget()

    def warm_up(self, x: np.ndarray) -> None:
        """Compile (or load) the kernel specialisation :meth:`predicted` calls; no state changes."""
        self.step_prediction(x, np.zeros(NU), ZERO_BIAS)


def model_step(x: np.ndarray, u: np.ndarray, pars, u_min: np.ndarray, u_max: np.ndarray, dt: float,
               bias=ZERO_BIAS) -> np.ndarray:
    """The model's state (12,) one control period ``dt`` (s) after x under the control u, held and
    saturated to [u_min, u_max] as the plant does, with the input disturbance ``bias`` (6 floats: NED
    m/s², body rad/s²) — the compiled RK4 step :class:`noe.sim.HelicopterPlant` flies; a new array."""
    out = np.array(x, dtype=float)
    rk4_step(out, np.clip(u, u_min, u_max), dt, pars, ZERO_WIND, out, tuple(float(v) for v in bias))
    return out


@numba.njit(cache=True)
def _window_residual(states, applied, pars, u_min, u_max, dt, bias):
    """Σ_k over a window of the velocity and rate misfits of :func:`model_step`: states (n + 1, 12) the
    measured states at the window's control steps and its end, applied (n, 4) the controls flown from
    them; returns (dv (3, NED m/s), dw (3, body rad/s)) with dv = Σ R_bn V(x_k+1) − R_bn V(x̂_k+1),
    dw = Σ ω(x_k+1) − ω(x̂_k+1), x̂_k+1 the model's step from x_k (the window's loop, compiled)."""
    dv, dw = np.zeros(3), np.zeros(3)
    x_hat, u = np.empty(states.shape[1]), np.empty(applied.shape[1])
    for k in range(applied.shape[0]):
        for i in range(u.shape[0]):  # np.clip's saturation (a NaN passes through, as there)
            u[i] = applied[k, i]
            if u[i] < u_min[i]:
                u[i] = u_min[i]
            elif u[i] > u_max[i]:
                u[i] = u_max[i]
        rk4_step(states[k], u, dt, pars, ZERO_WIND, x_hat, bias)
        v_next, v_hat = ground_velocity(states[k + 1]), ground_velocity(x_hat)
        for i in range(3):
            dv[i] += v_next[i] - v_hat[i]
            dw[i] += states[k + 1, X_P + i] - x_hat[X_P + i]
    return dv, dw


def _limited(v: np.ndarray, limit: float) -> np.ndarray:
    """v scaled back to norm ``limit`` when longer (the direction kept)."""
    norm = float(np.linalg.norm(v))
    return v * (limit / norm) if norm > limit else v


__all__ = ["DISTURBANCE_FORMS", "GAIN", "LIMIT_MPS2", "MOMENT_GAIN", "MOMENT_LIMIT_SHARE", "moment_limits",
           "DisturbanceEstimator"]
