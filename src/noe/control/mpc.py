"""Basis-function MPC with perturbational linearisation (thesis §4.3, §5.1).

One update, at state x with the reference r over the horizon:

1. Nominal controls U₀ (N_P × 4): the previous plan shifted by N_U steps,
   padded with its last control (trim at the first update).
2. Nominal trajectory X₀ = nonlinear RK4 rollout of U₀ from x, with the exact
   sensitivities A_k = ∂x_{k+1}/∂x_k, B_k = ∂x_{k+1}/∂u_k along it.
3. Control perturbation δU = Φ α per channel (``noe.control.basis``).  The
   state response matrix is propagated column by column:

       M_0 = 0,   M_{k+1} = A_k M_k + B_k G_k,   G_k = blockdiag_c(Φ[k, :])

   so that the predicted outputs y = [n, e, h, ψ] obey

       Y_k = S_k α + Y₀_k,   S_k = C M_k,   k = 1 … N_P       (thesis eq. 71)
       U_k = G_k α + U₀_k,   k = 0 … N_P − 1                   (thesis eq. 72)

   to first order in α (second-order error, tested against rollouts).
   The model may carry an estimated input disturbance d̂ (a constant NED acceleration,
   ``noe.control.disturbance``; MPCConfig.disturbance = "estimate"): the rollout, its
   sensitivities and the flyable-step check all predict with ẍ = f(x, u) + d̂ (offset-free MPC,
   Pannocchia & Rawlings 2003; Maeder, Borrelli & Morari 2009).
4. QP in α:  min Σ_k (Y_k − r_k)ᵀ Q (Y_k − r_k) + Σ_k (U_k − u_ref)ᵀ R (U_k − u_ref)
   subject to control bounds and the altitude floor at every k = 1 … N_P.
   u_ref is the trim control (default, "deviation") or zero (the thesis'
   absolute form, eq. 97).  The floor is h_k ≥ T(n_k, e_k) + margin with T
   linearised about the nominal positions using the terrain gradient
   ("predicted", default), or h_k ≥ T(reference_k) + margin (thesis eq. 98).
"""

from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from noe.control.basis import BasisSpec, basis_matrix
from noe.control.constraints import QP_INF, OutputConstraints
from noe.control.disturbance import DISTURBANCE_FORMS, MOMENT_GAIN, DisturbanceEstimator
from noe.control.inner_loop import InnerLoop
from noe.control.interface import OpenLoopCommands, UpdateInfo, UpdateStatus
from noe.control.nominal import NOMINAL_FORMS, StabilisedNominal
from noe.control.prediction import Prediction, predict
from noe.control.prediction_fast import FastPredictor, max_tilt_inner
from noe.control.qp import DEFAULT_SOLVER, QPStatus, make_solver
from noe.control.supervisor import health_limits, qp_health
from noe.errors import ConfigError
from noe.guidance.reference import Output, ReferenceHorizon
from noe.units import wrap_angle
from noe.vehicle import N_CONTROL, Control, HelicopterParams, State, trim_forward
from noe.vehicle.kernels import ZERO_BIAS, ZERO_WIND

TRACKED_OUTPUTS = tuple(o.name.lower() for o in Output)

if TYPE_CHECKING:
    from noe.terrain import TerrainSurface


class CostForm(str, enum.Enum):
    """Which control the R-weighted term penalises."""

    DEVIATION = "deviation"  # (u − u_trim)ᵀ R (u − u_trim), noe default
    ABSOLUTE = "absolute"  # uᵀ R u, the thesis' eq. 97 (biases thrust low)


class FloorForm(str, enum.Enum):
    """Where the terrain under the altitude floor is evaluated."""

    PREDICTED = "predicted"  # under the predicted positions, linearised with ∇T (default)
    REFERENCE = "reference"  # under the reference points (thesis eq. 98)


PREDICTIONS = ("compiled", "reference")
INNER_LOOPS = ("off", "sas")
BASIS_SCALINGS = ("orthonormal", "none")
THESIS_FORM = {"inner_loop": "off", "basis_scaling": "none", "disturbance": "off"}
"""MPCConfig fields that make noe's MPC the thesis' (§4.3): the plan predicted and flown open-loop,
the basis as sampled, the model as designed (no disturbance estimate).  The thesis studies fly this
form; ``noe fly`` flies the defaults."""
FLYABLE_TILT_RAD = math.radians(60.0)
"""A plan whose rollout under the inner loop banks or pitches beyond this is scaled back (_flyable_step);
the loop calls the flight diverged at 80°."""
MIN_STEP_SCALE = 1.0 / 16.0
THRUST_RATE_ROWS_S = 1.0
"""Span (s) from the start of the horizon over which ``thrust_rate_limit`` rows hold (:meth:`BasisMPC.rate_rows`):
two update periods at the defaults; later steps are re-planned before they are flown."""


@dataclass(frozen=True)
class MPCConfig:
    """Settings of the basis-function MPC (SI units), in four groups (as acados separates a
    problem's description from its solver): every field is a ``[mpc]`` key of a scenario (noe.scenario,
    where ``dt`` and ``update_steps`` come from ``[sim] control_rate_hz`` and ``update_period_s``) and is
    written to ``summary.json`` under ``settings.mpc`` (:meth:`to_dict`).

    Problem — what is optimised:
      ``horizon_s`` prediction horizon (s); ``dt`` control period (s); ``update_steps`` N_U, controls
      applied per update; ``basis`` control basis (family, count, pole); ``q_weights`` output weights
      [n, e, h, ψ] (h/n is the thesis' TF/TA τ); ``r_weights`` control weights [T_MR, θ_R, θ_P, T_TR];
      ``cost_form`` "deviation" (u − u_trim) or "absolute" (u, thesis eq. 97).
    Constraints — what must hold:
      ``floor_form`` terrain under the floor "predicted" (at the predicted positions, linearised
      with ∇T) or "reference" (thesis eq. 98); ``floor_margin_m`` extra clearance (m);
      ``state_constraints`` "hard" or "soft" (one slack relaxes floor and output rows, and the thrust-rate
      rows, in m/s² per step, with them);
      ``slack_weight`` cost per m and per m² of slack (soft only); ``thrust_rate_limit`` the main rotor's
      thrust rate limit (m/s³; 0: none): the applied T_MR may change by at most that × dt per step over the
      first :data:`THRUST_RATE_ROWS_S` of the horizon, from the control applied last (:meth:`BasisMPC.rate_rows`).
    Algorithm — how the nonlinear problem is approximated:
      ``basis_scaling`` "orthonormal" (the basis orthonormalised over the horizon and each channel
      scaled by half its control range: the same plans in better-conditioned coordinates, so that
      5–15 functions solve) or "none" (the thesis' basis as sampled);
      ``inner_loop`` "off" (the thesis: the plan is predicted and flown open-loop) or "sas" (the
      plan is a command flown under an inner stabilising feedback, in the prediction and in the
      plant loop: noe.control.inner_loop); ``nominal`` "shifted" (the previous plan, thesis §4.3.1)
      or "stabilised" (rolled out under rate/bank feedback, noe.control.nominal; "off" only);
      ``trust_region`` > 0: one update moves each control at most this share of its range;
      ``prediction`` "compiled" (numba) or "reference" (pure Python, same results);
      ``command_delay_steps`` d: the actuators' transport delay in control periods, compensated by the
      closed loop (noe.control.delay: plan from the state at which the command will act; 0: none).
    Solver — how the QP is solved (none of these changes the solution):
      ``solver`` QP adapter name (noe.control.qp.SOLVERS); ``prune`` drop rows that cannot be active;
      ``shift_warm_start`` the previous working set shifted by N_U as the solver's guess;
      ``simple_bounds`` the box basis' control rows as variable bounds.
    """

    # problem
    horizon_s: float = 10.0
    dt: float = 0.05
    update_steps: int = 10
    basis: BasisSpec = field(default_factory=BasisSpec)
    q_weights: tuple[float, float, float, float] = (1.0, 1.0, 10.0, 10.0)
    r_weights: tuple[float, float, float, float] = (0.1, 0.01, 0.01, 0.1)
    cost_form: CostForm = CostForm.DEVIATION
    # constraints
    floor_form: FloorForm = FloorForm.PREDICTED
    floor_margin_m: float = 0.0
    state_constraints: str = "hard"
    slack_weight: float = 1e6
    thrust_rate_limit: float = 0.0
    # algorithm
    basis_scaling: str = "orthonormal"
    inner_loop: str = "sas"
    nominal: str = "shifted"
    disturbance: str = "estimate"
    trust_region: float = 0.0
    prediction: str = "compiled"
    command_delay_steps: int = 0
    # solver
    solver: str = DEFAULT_SOLVER
    prune: bool = True
    shift_warm_start: bool = True
    simple_bounds: bool = True

    GROUPS = {
        "problem": ("horizon_s", "dt", "update_steps", "basis", "q_weights", "r_weights", "cost_form"),
        "constraints": ("floor_form", "floor_margin_m", "state_constraints", "slack_weight", "thrust_rate_limit"),
        "algorithm": ("basis_scaling", "inner_loop", "nominal", "disturbance", "trust_region", "prediction",
                      "command_delay_steps"),
        "solver": ("solver", "prune", "shift_warm_start", "simple_bounds"),
    }

    def __post_init__(self):
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ConfigError(f"control period dt must be positive, got {self.dt} s")
        if not (self.horizon_s >= self.dt and math.isfinite(self.horizon_s)):
            raise ConfigError(f"horizon must be at least one control period ({self.dt} s), got {self.horizon_s} s")
        if not 1 <= self.update_steps <= self.n_steps:
            raise ConfigError(
                f"controls applied per update (N_U) must be between 1 and N_P = {self.n_steps}, got {self.update_steps}"
            )
        if len(self.q_weights) != 4 or min(self.q_weights) < 0:
            raise ConfigError(f"Q needs 4 non-negative weights for [n, e, h, ψ], got {self.q_weights}")
        if len(self.r_weights) != 4 or min(self.r_weights) <= 0:
            raise ConfigError(f"R needs 4 positive weights for the controls, got {self.r_weights}")
        if self.state_constraints not in ("hard", "soft"):
            raise ConfigError(f"state_constraints must be 'hard' or 'soft', got {self.state_constraints!r}")
        if not self.slack_weight > 0:
            raise ConfigError(f"slack_weight must be positive, got {self.slack_weight}")
        if not (isinstance(self.thrust_rate_limit, (int, float)) and not isinstance(self.thrust_rate_limit, bool)
                and math.isfinite(self.thrust_rate_limit) and self.thrust_rate_limit >= 0):
            raise ConfigError(f"thrust_rate_limit is the main rotor's thrust rate limit in m/s³ (0: none), a number "
                              f">= 0; got {self.thrust_rate_limit!r}")
        if self.nominal not in NOMINAL_FORMS:
            raise ConfigError(f"nominal must be one of {NOMINAL_FORMS}, got {self.nominal!r}")
        if not 0.0 <= self.trust_region <= 1.0:
            raise ConfigError(f"trust_region is a share of each control's range in [0, 1], got {self.trust_region}")
        if self.basis_scaling not in BASIS_SCALINGS:
            raise ConfigError(f"basis_scaling must be one of {BASIS_SCALINGS}, got {self.basis_scaling!r}")
        if self.inner_loop not in INNER_LOOPS:
            raise ConfigError(f"inner_loop must be one of {INNER_LOOPS}, got {self.inner_loop!r}")
        if self.inner_loop != "off" and self.nominal == "stabilised":
            raise ConfigError(f"nominal = {self.nominal!r} is a remedy of the open-loop form: with inner_loop = "
                              f"{self.inner_loop!r} the nominal is already flown under feedback; use 'shifted'")
        if self.disturbance not in DISTURBANCE_FORMS:
            raise ConfigError(f"disturbance must be one of {DISTURBANCE_FORMS}, got {self.disturbance!r}")
        if not (isinstance(self.command_delay_steps, int) and 0 <= self.command_delay_steps <= self.update_steps):
            raise ConfigError(f"command_delay_steps is the actuators' transport delay in control periods, a whole "
                              f"number from 0 to N_U = {self.update_steps}; got {self.command_delay_steps!r}")
        if self.prediction not in PREDICTIONS:
            raise ConfigError(f"prediction must be one of {PREDICTIONS}, got {self.prediction!r}")
        for name, enum_type in (("cost_form", CostForm), ("floor_form", FloorForm)):
            try:
                object.__setattr__(self, name, enum_type(getattr(self, name)))
            except ValueError:
                allowed = ", ".join(repr(m.value) for m in enum_type)
                raise ConfigError(f"{name} must be one of {allowed}, got {getattr(self, name)!r}") from None

    @property
    def n_steps(self) -> int:
        """N_P: controls (and predicted outputs) along the horizon, 201 at the defaults."""
        return int(round(self.horizon_s / self.dt)) + 1

    def to_dict(self) -> dict:
        """Every field by group, as plain JSON values (the ``settings.mpc`` block of summary.json)."""
        def plain(v):
            if isinstance(v, enum.Enum):
                return v.value
            if isinstance(v, BasisSpec):
                return {"family": v.family, "n_basis": v.n_basis, "pole": v.pole, "label": v.label()}
            return list(v) if isinstance(v, tuple) else v
        return {group: {name: plain(getattr(self, name)) for name in names} for group, names in self.GROUPS.items()}


PROFILE_STAGES = ("prediction", "cost", "rows", "qp", "bookkeeping")
"""Stages of one update as timed in ``MPCInfo.profile``: prediction = nominal rollout +
linearisation + response S; cost = condensing into H, g; rows = constraint assembly
(terrain under the nominal, floor, extra, control bounds); qp = the adapter's solve
call (its own setup/update included); bookkeeping = the rest (plan shift, cost, info)."""

class BasisMPC(OpenLoopCommands):
    """Real-time MPC of thesis §4.3: QP in the basis weights α, re-linearised each update."""

    def __init__(
        self,
        params: HelicopterParams,
        terrain: TerrainSurface,
        u_trim: np.ndarray,
        config: MPCConfig | None = None,
        solver=None,
        x_trim: np.ndarray | None = None,
        **overrides,
    ):
        """``config``: every setting (see MPCConfig); ``overrides``: MPCConfig fields replaced for
        this controller (e.g. ``prediction="reference"``), recorded in ``self.config``;
        ``solver``: a QP adapter instance instead of the one ``config.solver`` names (e.g. a
        recording or fallback wrapper).  ``x_trim``: the trimmed state ``u_trim`` belongs to, for
        ``nominal="stabilised"``; without it the feedback is designed at the first update, about
        level trim at that state's speed."""
        self.params = params
        self.terrain = terrain
        try:
            self.config = replace(config or MPCConfig(), **overrides)
        except TypeError as exc:  # an unknown keyword
            raise ConfigError(f"BasisMPC: {exc}; the settings are MPCConfig's fields") from None
        cfg = self.config
        self.n_steps = cfg.n_steps
        self.update_steps = cfg.update_steps
        self.dt = cfg.dt
        self.phi = basis_matrix(cfg.basis, self.n_steps, cfg.dt)  # (N_P, n_b)
        self.n_basis = self.phi.shape[1]
        self.n_alpha = N_CONTROL * self.n_basis
        # Per-channel scale of the basis: 1, or (scaling "orthonormal") half the control's range, so
        # that α is dimensionless and of order one whatever the channel's units.
        channel_scale = np.ones(N_CONTROL)
        if cfg.basis_scaling == "orthonormal":
            # Same span, better conditioned coordinates: Φ = QR, Q's columns orthonormal over the
            # horizon, scaled to RMS 1 per sample.  The optimum plan is the same; α is not.
            self.phi = np.linalg.qr(self.phi)[0] * math.sqrt(self.n_steps)
            channel_scale = 0.5 * (params.u_max - params.u_min)
        self.u_trim = np.asarray(u_trim, dtype=float)
        self.u_ref = self.u_trim if cfg.cost_form is CostForm.DEVIATION else np.zeros(N_CONTROL)
        self.q = np.asarray(cfg.q_weights, dtype=float)
        self.r = np.asarray(cfg.r_weights, dtype=float)
        self._sqrt_q = np.sqrt(self.q)
        # G_k = blockdiag_c(Φ[k]) stacked over k: row (k, c) holds Φ[k] in channel c's columns.
        self.G = np.zeros((self.n_steps, N_CONTROL, self.n_alpha))
        for c in range(N_CONTROL):
            self.G[:, c, c * self.n_basis : (c + 1) * self.n_basis] = self.phi * channel_scale[c]
        self.A_control = self.G.reshape(self.n_steps * N_CONTROL, self.n_alpha)
        # The control part of the Hessian never changes: 2 Σ_k G_kᵀ R G_k.
        Gw = (self.G * np.sqrt(self.r)[None, :, None]).reshape(-1, self.n_alpha)
        self.H_control = 2.0 * Gw.T @ Gw
        self.soft = cfg.state_constraints == "soft"
        self.solver = solver if solver is not None else make_solver(cfg.solver)
        self.u_min = params.u_min
        self.u_max = params.u_max
        self.prediction = cfg.prediction
        self._fast = FastPredictor(self.G, cfg.dt, params) if self.prediction == "compiled" else None
        self.prune, self.shift_warm_start = cfg.prune, cfg.shift_warm_start
        self.inner: InnerLoop | None = None
        if cfg.inner_loop == "sas" and x_trim is not None:
            self.inner = InnerLoop.design(x_trim, self.u_trim, cfg.dt, params)
        # The closed loop's rows are W α, not G α: the reach argument of pruning and the simple
        # bounds of the box basis hold for the open-loop form only.
        self.prune = self.prune and cfg.inner_loop == "off"
        self._stabilise = None
        if cfg.nominal == "stabilised" and x_trim is not None:
            self._stabilise = StabilisedNominal(x_trim, self.u_trim, cfg.dt, params)
        self._init_structure(cfg.simple_bounds and cfg.inner_loop == "off")
        self._g_peak = np.max(np.abs(self.G), axis=(0, 1))  # each α column's largest command (units of u)
        self.health_check = False  # a Supervisor turns it on (noe.control.supervisor)
        self.last_applied: np.ndarray | None = None  # the control actuate() gave last (the rate rows start there)
        self.estimator = (DisturbanceEstimator(params, cfg.dt, cfg.update_steps,
                                               moment_gain=MOMENT_GAIN if cfg.disturbance == "estimate+moment" else 0.0)
                          if cfg.disturbance in ("estimate", "estimate+moment") else None)
        self.reset()
        if x_trim is not None:
            self._warm_up(np.asarray(x_trim, dtype=float))

    def _warm_up(self, x: np.ndarray) -> None:
        """Compile (or load from numba's cache) every kernel an update calls, before the flight: the
        first update must not spend its 0.5 s on compilation.  Only pure functions run; no state of
        the controller or the QP solver changes."""
        if self._fast is not None:
            self._fast.predict(x, self.plan, self.inner, ZERO_BIAS)
        if self.inner is not None:
            inner = self.inner
            max_tilt_inner(x, self.plan, self.config.dt, self.params.packed, ZERO_WIND,
                           np.ascontiguousarray(inner.K), inner.z_index, inner.z_trim, self.u_min, self.u_max,
                           ZERO_BIAS)
        if self.estimator is not None:
            self.estimator.warm_up(x)

    def _init_structure(self, simple_bounds: bool) -> None:
        """What never changes between updates: reach bounds for pruning, simple bounds, shift map.

        Reach (pruning).  Every feasible α meets the control bounds, so δU = Gα lies in the
        box 0 ≤ δu − (u_min − U₀) ≤ u_max − u_min per channel; G has full column rank,
        hence α = G⁺ δU and |α_j| ≤ ᾱ_j = Σ_i |G⁺_ji| (u_max − u_min)_{c(i)}.  A row a·α
        then stays within ±|a|·ᾱ over the whole feasible set: a floor row whose nominal
        margin exceeds that reach, or a control row whose bounds both lie beyond it, can
        never be active and is dropped (bounds set to ±QP_INF; the shapes stay fixed).

        Simple bounds.  When every column of G_k is a unit vector at a distinct (k, c)
        (the box basis with N_P members, i.e. StandardMPC), the control rows are bounds
        on the variables themselves and go to the solver as such.

        Shift map.  Rows come in per-step blocks (4 control rows, then one floor row per
        step); the working set of the previous update shifted by N_U steps is the natural
        guess for this one: entry i takes the sign of entry ``_shift_src[i]`` (−1: none).
        """
        A_c, N, n_u = self.A_control, self.n_steps, self.config.update_steps
        span = (self.u_max - self.u_min)
        span_rows = np.tile(span, N)  # row (k, c) → channel c
        # A permutation matrix: each variable is one control at one step.
        permutation = bool(A_c.shape[0] == A_c.shape[1] and np.all(np.count_nonzero(A_c, axis=0) == 1)
                           and np.all(np.count_nonzero(A_c, axis=1) == 1) and np.all(A_c.max(axis=0) == 1.0))
        self._simple = simple_bounds and permutation
        self._alpha_reach = self._control_reach = None
        if self.prune:  # the reaches serve pruning alone (an 804 × n_α pseudo-inverse: ms per controller built)
            G_pinv = A_c.T if permutation else np.linalg.pinv(A_c)
            self._alpha_reach = np.abs(G_pinv) @ span_rows
            self._control_reach = np.abs(A_c) @ self._alpha_reach
        n_c = A_c.shape[0]
        row_src = np.arange(n_c) + N_CONTROL * n_u
        row_src[row_src >= n_c] = -1
        if self._simple:
            self._row_of_var = np.argmax(A_c, axis=0)  # variable j is bounded by control row _row_of_var[j]
            var_of_row = np.empty(n_c, dtype=int)
            var_of_row[self._row_of_var] = np.arange(n_c)
            src = row_src[self._row_of_var]
            control_src = np.where(src >= 0, var_of_row[np.maximum(src, 0)], -1)
        else:
            control_src = row_src
        floor_src = np.arange(N) + n_u
        floor_src = np.where(floor_src < N, n_c + floor_src, -1)
        self._shift_src = np.concatenate([control_src, floor_src])
        self._last_sign: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the previous plan: the next nominal is trim.  The disturbance estimate is kept (it
        is the vehicle's, not the plan's: a re-linearisation by the supervisor must not bring the
        offset back); :meth:`reset_disturbance` forgets it too."""
        self.plan = np.tile(self.u_trim, (self.n_steps, 1))
        self.last_prediction: Prediction | None = None
        self.last_alpha: np.ndarray | None = None
        self._last_sign = None
        if self.estimator is not None:
            self.estimator.forget()

    def snapshot(self) -> tuple:
        """What an update changes (the plan and what was kept of the last solution, the disturbance window):
        :meth:`restore` puts it back, so a supervisor can try a second linearisation and keep the first."""
        window = None if self.estimator is None else self.estimator.window()
        return self.plan, self.last_prediction, self.last_alpha, self._last_sign, window

    def restore(self, snap: tuple) -> None:
        """Back to a :meth:`snapshot`."""
        self.plan, self.last_prediction, self.last_alpha, self._last_sign, window = snap
        if window is not None:
            self.estimator.reopen(window)

    def reset_disturbance(self) -> None:
        """Forget the disturbance estimate (d̂ = 0) as well as the previous plan."""
        self.reset()
        if self.estimator is not None:
            self.estimator.reset()

    def settle_disturbance(self, x: np.ndarray, u: np.ndarray) -> None:
        """Start with the disturbance estimate converged on steady flight at the measured state x under the
        control u (:meth:`noe.control.disturbance.DisturbanceEstimator.settle`; nothing without an estimate):
        a flight that begins mid-air in the vehicle's own trim."""
        if self.estimator is not None:
            self.estimator.settle(x, u)

    @property
    def bias(self) -> tuple[float, ...]:
        """The input disturbance the model predicts with (NED m/s², then body rad/s²: 6 floats; the
        estimate, or zeros)."""
        return self.estimator.bias if self.estimator is not None else ZERO_BIAS

    def predict(self, x: np.ndarray, U0: np.ndarray) -> Prediction:
        """Nominal rollout and output response (``noe.control.prediction``, or its compiled twin);
        with the inner loop, U0 are commands flown under it; with the model's disturbance estimate."""
        if self._fast is not None:
            return self._fast.predict(x, U0, self.inner, self.bias)
        return predict(x, U0, self.G, self.config.dt, self.params, inner=self.inner, bias=self.bias)

    def actuate(self, j: int, x: np.ndarray, commands: np.ndarray) -> np.ndarray:
        """The control at step j: the command, plus the inner feedback on the measured state x
        (recorded for the disturbance estimator)."""
        u = commands[j] if self.inner is None else np.clip(self.inner.control(commands[j], x), self.u_min, self.u_max)
        if self.estimator is not None:
            self.estimator.record(x, u)
        self.note_applied(u)
        return u

    def note_applied(self, u: np.ndarray) -> None:
        """The control the vehicle flies now (4,): where the next update's thrust-rate rows start.  ``actuate``
        calls it; the closed loop gives the start's controls before the first update, and a supervisor the
        backup law's while that law flies.  Kept only when there are such rows (a copy per control step)."""
        if self.config.thrust_rate_limit > 0.0:
            self.last_applied = np.array(u, dtype=float)

    def rate_rows(self, U_app: np.ndarray, W: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows (A, lower, upper) in α of the thrust rate limit: |T_k − T_{k−1}| ≤ ρ = ``thrust_rate_limit`` · dt
        for the applied main-rotor thrust T_k = U_app[k] + W_k α over the first :data:`THRUST_RATE_ROWS_S`, with
        T_{−1} the control applied last (no row for k = 0 before any).  Linear in α because T is: the rows are
        differences of consecutive W_k rows.  With hard rows the QP is infeasible when no α meets them (e.g. a
        nominal thrust already more than ρ from the last applied, or a floor that needs a faster climb), which the
        supervisor handles as any failed update; the tilt backtracking's scaled α keeps them only when α = 0 does."""
        rho = self.config.thrust_rate_limit * self.dt
        m = min(self.n_steps, max(1, int(round(THRUST_RATE_ROWS_S / self.dt))))
        t_nom, w_t = U_app[:m, Control.T_MR], W[:m, Control.T_MR, :]
        A = np.empty_like(w_t)
        A[0], A[1:] = w_t[0], w_t[1:] - w_t[:-1]
        base = np.empty(m)
        base[1:] = t_nom[1:] - t_nom[:-1]
        if self.last_applied is None:
            A, base = A[1:], base[1:]
        else:
            base[0] = t_nom[0] - self.last_applied[Control.T_MR]
        return A, -rho - base, rho - base

    def floor(self, ground_m: float, ref: ReferenceHorizon, j: int) -> float:
        """The altitude floor (m MSL) in force ``j`` control steps after an update, for the record:
        the terrain under the vehicle (``ground_m``, predicted form) or under reference point j, plus
        the margin."""
        under = ground_m if self.config.floor_form is FloorForm.PREDICTED else ref.terrain[j]
        return under + self.config.floor_margin_m

    def floor_rows(self, pred: Prediction, ref: ReferenceHorizon):
        """The altitude floor h_k ≥ T + margin at k = 1 … N_P as rows (A, lower) in α."""
        cfg, N = self.config, self.n_steps
        Y0, S = pred.Y0, pred.S
        if cfg.floor_form is FloorForm.PREDICTED:
            # T(n, e) ≈ T(n₀, e₀) + ∇T·(δn, δe) about the nominal positions.
            ground, dT_dn, dT_de = self.terrain.elevation_and_gradient(Y0[:, Output.N], Y0[:, Output.E])
            A = S[:, Output.H] - dT_dn[:, None] * S[:, Output.N] - dT_de[:, None] * S[:, Output.E]
        else:
            ground = ref.terrain[1 : N + 1]
            A = S[:, Output.H]
        return A, ground + cfg.floor_margin_m - Y0[:, Output.H]

    def step(
        self, x: np.ndarray, ref: ReferenceHorizon, extra: OutputConstraints | None = None
    ) -> tuple[np.ndarray | None, UpdateInfo]:
        """Solve one update at state ``x``; returns the N_U controls to apply and the info.

        ``extra`` adds linear output constraints (obstacles).  On a QP failure
        the returned controls are None and ``info.status`` says why.
        """
        t0 = time.perf_counter()
        cfg, N = self.config, self.n_steps
        if self.estimator is not None:
            # One-step predictions of the steps flown since the previous update: their residual updates d̂.
            self.estimator.update(x)
        if cfg.inner_loop == "sas" and self.inner is None:
            speed = float(np.hypot(x[State.U], x[State.W]))
            x_trim, u_trim = trim_forward(speed, 0.0, self.params)
            self.inner = InnerLoop.design(np.asarray(x_trim), np.asarray(u_trim), cfg.dt, self.params)
        if cfg.nominal == "stabilised":
            if self._stabilise is None:
                speed = float(np.hypot(x[State.U], x[State.W]))
                x_trim, u_trim = trim_forward(speed, 0.0, self.params)
                self._stabilise = StabilisedNominal(x_trim, u_trim, cfg.dt, self.params)
            self.plan = self._stabilise(x, self.plan, self.bias)
        U0 = self.plan if cfg.nominal != "trim" else np.tile(self.u_trim, (N, 1))
        pred = self.predict(x, U0)
        t_pred = time.perf_counter()
        S = pred.S
        err0 = pred.Y0 - ref.outputs()[1 : N + 1]
        err0[:, Output.PSI] = wrap_angle(err0[:, Output.PSI])

        # Applied controls U = U_app + Wα: the commands themselves (W = G) without the inner loop.
        if self.inner is None:
            U_app, A_control, H_control = U0, self.A_control, self.H_control
        else:
            U_app = pred.U
            A_control = pred.W.reshape(N * N_CONTROL, self.n_alpha)
            Ww = (pred.W * np.sqrt(self.r)[None, :, None]).reshape(-1, self.n_alpha)
            H_control = 2.0 * Ww.T @ Ww
        # Cost ½ αᵀ H α + gᵀ α of J = Σ eᵀQe + Σ (u − u_ref)ᵀR(u − u_ref); factor 2 kept in H, g.
        Sw = (S * self._sqrt_q[None, :, None]).reshape(-1, self.n_alpha)
        H = 2.0 * Sw.T @ Sw + H_control
        g = 2.0 * Sw.T @ (err0 * self._sqrt_q).ravel()
        du0 = U_app - self.u_ref
        g += 2.0 * A_control.T @ (du0 * self.r).ravel()
        t_cost = time.perf_counter()

        # Rows: control bounds (hard), then state rows (floor, extra) that may be softened.
        A_floor, lower_floor = self.floor_rows(pred, ref)
        lo_u, hi_u = self.u_min - U_app, self.u_max - U_app
        if cfg.trust_region > 0.0:
            # Step limit |δu| ≤ share · range keeps α where the linearisation about U₀ holds.
            reach = cfg.trust_region * (self.u_max - self.u_min)
            lo_u, hi_u = np.maximum(lo_u, -reach), np.minimum(hi_u, reach)
        lo_u, hi_u = lo_u.ravel(), hi_u.ravel()
        if self.prune:
            lower_floor = np.where(lower_floor < -(np.abs(A_floor) @ self._alpha_reach), -QP_INF, lower_floor)
            if not self._simple:
                free = (lo_u < -self._control_reach) & (hi_u > self._control_reach)
                lo_u, hi_u = np.where(free, -QP_INF, lo_u), np.where(free, QP_INF, hi_u)
        state_A, state_lo, state_hi = [A_floor], [lower_floor], [np.full(N, QP_INF)]
        if extra is not None and len(extra):
            A_x, lo_x, hi_x = extra.qp_rows(pred.Y0, S, N)
            state_A.append(A_x), state_lo.append(lo_x), state_hi.append(hi_x)
        if cfg.thrust_rate_limit > 0.0:
            A_r, lo_r, hi_r = self.rate_rows(U_app, A_control.reshape(N, N_CONTROL, self.n_alpha))
            state_A.append(A_r), state_lo.append(lo_r), state_hi.append(hi_r)
        A_state, lo_state, hi_state = np.vstack(state_A), np.concatenate(state_lo), np.concatenate(state_hi)
        n_bounds, warm = 0, None
        if self.soft:
            H, g, A, lower, upper = self._with_slack(H, g, A_control, lo_u, hi_u, A_state, lo_state, hi_state)
            if self._simple:  # control rows → simple bounds on α (the slack keeps its row)
                n_c, rv = self.A_control.shape[0], self._row_of_var
                A, n_bounds = A[n_c:], self.n_alpha
                lower = np.concatenate([lower[:n_c][rv], lower[n_c:]])
                upper = np.concatenate([upper[:n_c][rv], upper[n_c:]])
        else:
            if self._simple:
                A, n_bounds = A_state, self.n_alpha
                lo_u, hi_u = lo_u[self._row_of_var], hi_u[self._row_of_var]
            else:
                A = np.vstack([A_control, A_state])
            lower, upper = np.concatenate([lo_u, lo_state]), np.concatenate([hi_u, hi_state])
            if self.shift_warm_start and self._last_sign is not None:
                warm = self._shifted_working_set(lower, upper)

        # Under a supervisor, an unhealthy QP (noe.control.supervisor.qp_health) is not solved: the
        # supervisor hears why and recovers.  Without one the QP is solved as the thesis' loop did.
        # Sensitivities are per unit of control (S over each α column's peak command), so that the
        # bound does not depend on the basis' scaling.
        problem = None
        if self.health_check:
            problem = qp_health(H, g, A, lower, upper, pred.S / self._g_peak[None, None, :], pred.X0,
                                health_limits(cfg.horizon_s, cfg.update_steps))
        if problem is not None:
            return None, UpdateInfo(status=UpdateStatus.FAILED, detail=f"unhealthy QP: {problem}",
                                    iteration_time_s=time.perf_counter() - t0, disturbance=self._bias_record())
        t_rows = time.perf_counter()
        sol = self.solver.solve(H, g, A, lower, upper, n_bounds=n_bounds, warm=warm)
        t_qp = time.perf_counter()
        info = UpdateInfo(status=sol.status, qp_iterations=sol.iterations, qp_time_s=sol.solve_time_s,
                          iteration_time_s=0.0, detail=sol.detail, disturbance=self._bias_record())
        info.profile = {"prediction": t_pred - t0, "cost": t_cost - t_pred, "rows": t_rows - t_cost,
                        "qp": t_qp - t_rows}
        if sol.status is not QPStatus.OPTIMAL or not np.all(np.isfinite(sol.z)):
            if sol.status is QPStatus.OPTIMAL:
                info.status, info.detail = UpdateStatus.FAILED, "solver returned non-finite weights"
            info.iteration_time_s = time.perf_counter() - t0
            return None, info

        alpha = sol.z[: self.n_alpha]
        if self.soft:
            info.slack_m = float(max(sol.z[-1], 0.0))
        if self.inner is not None:
            alpha = self._flyable_step(x, U0, alpha, info)
        plan = U0 + self.G @ alpha
        if self.inner is None:  # commands are the controls: remove solver-tolerance overshoot only
            np.clip(plan, self.u_min, self.u_max, out=plan)
        n_u = cfg.update_steps
        self.plan = np.vstack([plan[n_u:], np.repeat(plan[-1:], n_u, axis=0)])
        # Full (linearised) horizon cost J(α) = J(0) + ½αᵀHα + gᵀα (tracking and control terms).
        n_a = self.n_alpha
        cost0 = float(np.sum(err0**2 * self.q) + np.sum(du0**2 * self.r))
        info.cost = cost0 + float(0.5 * alpha @ H[:n_a, :n_a] @ alpha + g[:n_a] @ alpha)
        info.n_active = int(np.count_nonzero(sol.active)) if sol.active is not None else 0
        n_fixed = len(self._shift_src)
        self._last_sign = (sol.active_sign[:n_fixed].copy() if not self.soft and sol.active_sign is not None
                           and len(sol.active_sign) >= n_fixed else None)
        info.iteration_time_s = time.perf_counter() - t0
        info.profile["bookkeeping"] = info.iteration_time_s - (t_qp - t0)
        self.last_prediction, self.last_alpha = pred, alpha
        if self.estimator is not None:
            self.estimator.start()  # the states and controls actuate() sees from here are recorded
        return plan[:n_u], info

    def _bias_record(self):
        """The disturbance this update predicted with, for ``UpdateInfo.disturbance`` (None when off)."""
        return self.estimator.bias if self.estimator is not None else None

    def _flyable_step(self, x: np.ndarray, U0: np.ndarray, alpha: np.ndarray, info: UpdateInfo) -> np.ndarray:
        """α, or α scaled back (½, ¼, …) until the new plan flown under the inner loop keeps |φ|, |θ|
        within FLYABLE_TILT_RAD over the horizon: the QP's step is exact only to first order, and a
        step far beyond where the linearisation holds tips the nonlinear vehicle over (backtracking,
        as an SQP's line search globalises its steps).  The scale used is ``info.detail``'s
        ``step=…``; below MIN_STEP_SCALE the last scaled step is kept."""
        inner, pars = self.inner, self.params.packed
        scale = 1.0
        while True:
            plan = U0 + self.G @ (scale * alpha)
            tilt = max_tilt_inner(np.asarray(x, dtype=float), np.ascontiguousarray(plan), self.config.dt, pars,
                                  ZERO_WIND, np.ascontiguousarray(inner.K), inner.z_index, inner.z_trim,
                                  self.u_min, self.u_max, self.bias)
            if tilt <= FLYABLE_TILT_RAD or scale <= MIN_STEP_SCALE:
                break
            scale *= 0.5
        if scale < 1.0:
            info.detail = f"step={scale:g}"
        info.step_scale = scale
        return scale * alpha

    def _shifted_working_set(self, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """The previous update's active signs moved N_U steps earlier (per-step rows only);
        rows without a predecessor, extra rows and pruned (unbounded) sides start inactive."""
        warm = np.zeros(len(lower), dtype=np.int8)
        src = self._shift_src
        warm[: len(src)] = np.where(src >= 0, self._last_sign[np.maximum(src, 0)], 0)
        warm[(warm < 0) & (lower <= -QP_INF / 2)] = 0
        warm[(warm > 0) & (upper >= QP_INF / 2)] = 0
        return warm

    def _with_slack(self, H, g, A_control, lo_u, hi_u, A_state, lo_state, hi_state):
        """QP data with one slack s ≥ 0 relaxing every state row by s, at cost w·s + ½·w·s².

        Each finite side of a state row becomes a one-sided row: a·α + s ≥ lo,
        a·α − s ≤ hi.  Control bounds stay hard (α = 0 always meets them), so
        the QP is always feasible.  With w far above the multipliers of the
        hard problem the slack stays 0 whenever that problem is feasible
        (exact penalty); otherwise it is the least uniform violation.
        """
        w, n = self.config.slack_weight, self.n_alpha
        H_s = np.zeros((n + 1, n + 1))
        H_s[:n, :n], H_s[n, n] = H, w
        has_lo, has_hi = lo_state > -QP_INF / 2, hi_state < QP_INF / 2
        rows = [np.hstack([A_control, np.zeros((A_control.shape[0], 1))]),
                np.hstack([A_state[has_lo], np.ones((has_lo.sum(), 1))]),
                np.hstack([A_state[has_hi], -np.ones((has_hi.sum(), 1))]),
                np.eye(1, n + 1, n)]
        lower = np.concatenate([lo_u, lo_state[has_lo], np.full(has_hi.sum(), -QP_INF), [0.0]])
        upper = np.concatenate([hi_u, np.full(has_lo.sum(), QP_INF), hi_state[has_hi], [QP_INF]])
        return H_s, np.append(g, w), np.vstack(rows), lower, upper


class StandardMPC(BasisMPC):
    """Standard condensed MPC (thesis §4.2): every control at every step is a decision
    variable (N_P × 4 = 804 at the defaults), i.e. the box basis with N_P members.
    Same reference, cost, constraints and interface as the basis-function MPC."""

    def __init__(self, params, terrain, u_trim, config: MPCConfig | None = None, solver=None, **options):
        cfg = config or MPCConfig()
        cfg = replace(cfg, basis=BasisSpec("box", cfg.n_steps), basis_scaling="none")  # controls are the variables
        super().__init__(params, terrain, u_trim, cfg, solver=solver, **options)


__all__ = [
    "BasisMPC",
    "CostForm",
    "FloorForm",
    "MPCConfig",
    "PREDICTIONS",
    "UpdateInfo",
    "PROFILE_STAGES",
    "StandardMPC",
    "THESIS_FORM",
    "TRACKED_OUTPUTS",
]
