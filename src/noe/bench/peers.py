"""Peers for ``noe bench``: nonlinear MPCs of the same problem built with other tools.

    python -m benchmarks.peers [--seconds S] [--scenario FILE]   (the peers alone, as JSON)

Both peers fly the same closed loop as ours (``run_closed_loop``, same plant,
reference, update rate) and solve, at every update, the *nonlinear* problem

    min  Σ_k (y_k − r_k)ᵀ Q (y_k − r_k) + Σ_k (u_k − u_trim)ᵀ R (u_k − u_trim)
    s.t. x_{k+1} = RK4(x_k, u_k)  (k = 0 … N_P − 1),  u_min ≤ u_k ≤ u_max,
         h_k ≥ T(n₀_k, e₀_k) + ∇T·(n_k − n₀_k, e_k − e₀_k) + margin

with the helicopter equations of ``noe.vehicle.dynamics.equations`` evaluated on
CasADi symbols (the same source, with ``math`` swapped for CasADi's functions),
the cost weights, horizon (N_P = 201 at 20 Hz) and the floor linearised about
the previous solution's positions exactly as our MPC does (FloorForm.PREDICTED):

* ``do-mpc``: do-mpc's MPC on a discrete-time model (the RK4 step), IPOPT
  (exact Hessian via CasADi), warm-started from do-mpc's previous solution;
* ``casadi-sqp-rti``: a multiple-shooting NLP solved by CasADi's ``sqpmethod``
  limited to one SQP iteration per update from the shifted previous solution
  (real-time iteration), the sparse QP by OSQP through CasADi (its dense
  active-set ``qrqp`` took seconds on these 3228 variables).

Each returns ``{iteration_ms, updates, agl_error_mean_abs_m, ours_agl_error_mean_abs_m,
sim_time_s}`` or ``{error: why it could not run}``; ours is flown over the same
simulated time for the AGL comparison.

Building a peer imports do-mpc / CasADi and sets up their solvers; the
warnings they raise there about themselves (do-mpc's optional features,
CasADi's FutureWarning on do-mpc's numpy calls on CasADi values) are
filtered for that construction only (``quiet_peer_setup``); IPOPT and
sqpmethod are silenced by their own print options.
"""

from __future__ import annotations

import contextlib
import time
import types
import warnings

import numpy as np

from noe.bench.flight import fly
from noe.control.interface import OpenLoopCommands, UpdateInfo
from noe.control.qp import QPStatus
from noe.guidance.reference import Output
from noe.sim.metrics import stats
from noe.units import wrap_angle
from noe.vehicle.dynamics import equations
from noe.vehicle.params import State


@contextlib.contextmanager
def quiet_peer_setup():
    """Filter, for the duration of a peer's import and construction, the warnings do-mpc and CasADi
    raise about themselves: do-mpc's UserWarnings on optional features not installed (ONNX, opcua,
    PyTorch) and the SyntaxWarning of its source, CasADi's FutureWarning when do-mpc's setup calls a
    numpy function on a CasADi value.  Warnings from anywhere else still show."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", category=UserWarning, module=r".*do_mpc")
        warnings.filterwarnings("ignore", category=SyntaxWarning, module=r".*do_mpc")
        warnings.filterwarnings("ignore", category=FutureWarning, module=r"casadi(\.|$)")
        yield


def casadi_dynamics(ca, params):
    """(f, F): CasADi functions ẋ = f(x, u) (the project's equations) and one RK4 step F(x, u, dt)."""
    shim = types.SimpleNamespace(sin=ca.sin, cos=ca.cos, sqrt=ca.sqrt, tan=ca.tan)
    f_sym = types.FunctionType(equations.__code__, {**equations.__globals__, "math": shim}, "equations_casadi")
    x, u, h = ca.SX.sym("x", 12), ca.SX.sym("u", 4), ca.SX.sym("h")
    pars = params.packed  # the equations' parameters as floats, by name (KernelParams)

    def rhs(xv, uv):
        return ca.vertcat(*f_sym([xv[i] for i in range(12)], [uv[i] for i in range(4)], pars, (0.0, 0.0, 0.0),
                                 (0.0, 0.0, 0.0)))  # calm air, no input disturbance (as the peers' model)

    f = ca.Function("f", [x, u], [rhs(x, u)])
    k1 = rhs(x, u)
    k2 = rhs(x + h / 2 * k1, u)
    k3 = rhs(x + h / 2 * k2, u)
    k4 = rhs(x + h * k3, u)
    F = ca.Function("F", [x, u, h], [x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)])
    return f, F


class _PeerBase(OpenLoopCommands):
    """What run_closed_loop needs from a controller, around ``solve(x, ref) -> U (N_P, 4)``."""

    def __init__(self, prepared, u_trim):
        self.config = prepared.mpc
        self.n_steps = prepared.mpc.n_steps
        self.dt, self.update_steps = prepared.mpc.dt, prepared.mpc.update_steps
        self.params, self.terrain = prepared.params, prepared.terrain
        self.u_trim = np.asarray(u_trim, dtype=float)
        self.q = np.asarray(self.config.q_weights, dtype=float)
        self.r = np.asarray(self.config.r_weights, dtype=float)
        self.times: list[float] = []
        self.X_prev: np.ndarray | None = None  # (N_P + 1, 12) last solution's states
        self.U_prev: np.ndarray | None = None

    def reset(self):
        self.X_prev = self.U_prev = None

    def floor_data(self, x, ref):
        """Ground, gradient and linearisation points under the previous solution's positions (k = 1 … N_P)."""
        N = self.n_steps
        if self.X_prev is not None:
            n_u = self.config.update_steps
            X = np.vstack([self.X_prev[n_u:], np.repeat(self.X_prev[-1:], n_u, axis=0)])[1 : N + 1]
            n0, e0 = X[:, State.N], X[:, State.E]
        else:
            out = ref.outputs()[1 : N + 1]
            n0, e0 = out[:, Output.N], out[:, Output.E]
        ground, gn, ge = self.terrain.elevation_and_gradient(n0, e0)
        return np.column_stack([ground + self.config.floor_margin_m, gn, ge, n0, e0])

    def reference(self, x, ref):
        out = ref.outputs()[1 : self.n_steps + 1].copy()
        out[:, Output.PSI] = x[State.PSI] + wrap_angle(out[:, Output.PSI] - x[State.PSI])
        return out

    def floor(self, ground_m, ref, j):
        """The floor these peers enforce: the terrain under the vehicle plus the margin (m MSL)."""
        return ground_m + self.config.floor_margin_m

    def step(self, x, ref):
        t0 = time.perf_counter()
        try:
            U, ok, detail = self.solve(np.asarray(x, dtype=float), ref)
        except Exception as exc:  # noqa: BLE001 - a peer failure is reported, never raised
            U, ok, detail = None, False, f"{type(exc).__name__}: {exc}"
        elapsed = time.perf_counter() - t0
        self.times.append(elapsed)
        status = QPStatus.OPTIMAL if ok else QPStatus.FAILED
        info = UpdateInfo(status=status, qp_iterations=0, qp_time_s=elapsed, iteration_time_s=elapsed, detail=detail)
        if U is None:
            return None, info
        U = np.clip(U, self.params.u_min, self.params.u_max)
        return U[: self.config.update_steps], info


class CasadiRTI(_PeerBase):
    """Multiple shooting, one SQP iteration per update (real-time iteration), CasADi sqpmethod + OSQP."""

    def __init__(self, prepared, u_trim, sqp_iterations: int = 1):
        super().__init__(prepared, u_trim)
        import casadi as ca

        self.ca = ca
        N, dt = self.n_steps, self.config.dt
        _, F = casadi_dynamics(ca, self.params)
        X = ca.SX.sym("X", 12, N + 1)
        U = ca.SX.sym("U", 4, N)
        P = ca.SX.sym("P", 12 + N * 4 + N * 5)  # x0, reference (N × 4), floor data (N × 5)
        x0 = P[:12]
        R = ca.reshape(P[12 : 12 + 4 * N], 4, N)
        Fl = ca.reshape(P[12 + 4 * N :], 5, N)
        Fmap = F.map(N)
        Xnext = Fmap(X[:, :N], U, dt)
        g = [X[:, 0] - x0, ca.reshape(X[:, 1:] - Xnext, -1, 1)]
        Y = ca.vertcat(X[State.N, 1:], X[State.E, 1:], -X[State.D, 1:], X[State.PSI, 1:])
        E = Y - R
        dU = U - ca.DM(self.u_trim)
        J = ca.sum2(ca.sum1(ca.DM(self.q) * E**2)) + ca.sum2(ca.sum1(ca.DM(self.r) * dU**2))
        # h_k − (ground + ∇T·(δn, δe) + margin) ≥ 0
        floor = -X[State.D, 1:] - (Fl[0, :] + Fl[1, :] * (X[State.N, 1:] - Fl[3, :])
                                   + Fl[2, :] * (X[State.E, 1:] - Fl[4, :]))
        g.append(ca.reshape(floor, -1, 1))
        w = ca.vertcat(ca.reshape(X, -1, 1), ca.reshape(U, -1, 1))
        nlp = {"x": w, "f": J, "g": ca.vertcat(*g), "p": P}
        opts = {"qpsol": "osqp", "max_iter": sqp_iterations, "print_header": False, "print_iteration": False,
                "print_time": False, "print_status": False, "error_on_fail": False,
                # the exact Lagrangian Hessian is indefinite and OSQP needs it convex
                "convexify_strategy": "regularize",
                "qpsol_options": {"osqp": {"verbose": False, "eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 4000,
                                           "polish": True},
                                  "error_on_fail": False, "warm_start_primal": True, "warm_start_dual": True}}
        self.solver = ca.nlpsol("rti", "sqpmethod", nlp, opts)
        self.n_eq = 12 * (N + 1)
        self.lbg = np.concatenate([np.zeros(self.n_eq), np.zeros(N)])
        self.ubg = np.concatenate([np.zeros(self.n_eq), np.full(N, np.inf)])
        self.lbw = np.concatenate([np.full(12 * (N + 1), -np.inf), np.tile(self.params.u_min, N)])
        self.ubw = np.concatenate([np.full(12 * (N + 1), np.inf), np.tile(self.params.u_max, N)])
        self.lam_g = None

    def solve(self, x, ref):
        N, n_u = self.n_steps, self.config.update_steps
        if self.X_prev is None:
            from noe.vehicle import rollout

            U0 = np.tile(self.u_trim, (N, 1))
            X0 = rollout(x, U0, self.config.dt, self.params)
        else:
            U0 = np.vstack([self.U_prev[n_u:], np.repeat(self.U_prev[-1:], n_u, axis=0)])
            X0 = np.vstack([self.X_prev[n_u:], np.repeat(self.X_prev[-1:], n_u, axis=0)])
            X0[0] = x
        p = np.concatenate([x, self.reference(x, ref).ravel(), self.floor_data(x, ref).ravel()])
        w0 = np.concatenate([X0.ravel(), U0.ravel()])
        args = dict(x0=w0, p=p, lbg=self.lbg, ubg=self.ubg, lbx=self.lbw, ubx=self.ubw)
        if self.lam_g is not None:
            args["lam_g0"] = self.lam_g
        sol = self.solver(**args)
        stats_ = self.solver.stats()
        w = np.asarray(sol["x"]).ravel()
        self.lam_g = np.asarray(sol["lam_g"]).ravel()
        X = w[: 12 * (N + 1)].reshape(N + 1, 12)
        U = w[12 * (N + 1) :].reshape(N, 4)
        if not np.all(np.isfinite(U)):
            return None, False, f"sqpmethod: {stats_.get('return_status')}"
        self.X_prev, self.U_prev = X, U
        return U, True, str(stats_.get("return_status"))


class DoMPCPeer(_PeerBase):
    """do-mpc MPC on the discrete RK4 model, IPOPT, reference and floor as time-varying parameters."""

    def __init__(self, prepared, u_trim, max_iter: int = 500):
        super().__init__(prepared, u_trim)
        import casadi as ca
        import do_mpc

        N, dt = self.n_steps, self.config.dt
        _, F = casadi_dynamics(ca, self.params)
        model = do_mpc.model.Model("discrete")
        xs = model.set_variable("_x", "x", shape=(12, 1))
        us = model.set_variable("_u", "u", shape=(4, 1))
        ref = model.set_variable("_tvp", "ref", shape=(4, 1))
        fl = model.set_variable("_tvp", "floor", shape=(5, 1))
        model.set_rhs("x", F(xs, us, dt))
        y = ca.vertcat(xs[State.N], xs[State.E], -xs[State.D], xs[State.PSI])
        e = y - ref
        model.set_expression("stage_cost", ca.sum1(ca.DM(self.q) * e**2))
        model.set_expression("floor_gap",
                             fl[0] + fl[1] * (xs[State.N] - fl[3]) + fl[2] * (xs[State.E] - fl[4]) + xs[State.D])
        model.setup()
        mpc = do_mpc.controller.MPC(model)
        mpc.settings.n_horizon = N
        mpc.settings.t_step = dt
        mpc.settings.store_full_solution = False
        mpc.settings.nlpsol_opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0,
                                    "ipopt.max_iter": max_iter}
        # do-mpc sums lterm over k = 0 … N−1 plus mterm at N (ours: outputs k = 1 … N, a
        # one-step shift of the tracking sum); the control weight is on u − u_trim, no Δu term.
        du = us - ca.DM(self.u_trim)
        mpc.set_objective(mterm=model.aux["stage_cost"], lterm=model.aux["stage_cost"] + ca.sum1(ca.DM(self.r) * du**2))
        mpc.set_rterm(u=np.zeros(4))
        mpc.bounds["lower", "_u", "u"] = self.params.u_min
        mpc.bounds["upper", "_u", "u"] = self.params.u_max
        mpc.set_nl_cons("floor", model.aux["floor_gap"], ub=0.0)
        self._tvp = mpc.get_tvp_template()
        self._ref = np.zeros((N, 4))
        self._floor = np.zeros((N, 5))
        self._floor[:, 0] = -1e6  # (setup only calls tvp_fun once to check its shape)

        def tvp_fun(t_now):
            for k in range(N + 1):
                j = min(k, N - 1)
                self._tvp["_tvp", k, "ref"] = self._ref[j]
                self._tvp["_tvp", k, "floor"] = self._floor[j]
            return self._tvp

        mpc.set_tvp_fun(tvp_fun)
        mpc.setup()
        self.mpc = mpc
        self._initialised = False

    def solve(self, x, ref):
        self._ref = self.reference(x, ref)
        self._floor = self.floor_data(x, ref)
        x = x.reshape(-1, 1)
        if not self._initialised:
            self.mpc.x0 = x
            self.mpc.u0 = self.u_trim.reshape(-1, 1)
            self.mpc.set_initial_guess()
            self._initialised = True
        self.mpc.make_step(x)
        N = self.n_steps
        U = np.array([np.asarray(self.mpc.opt_x_num["_u", k, 0]).ravel() for k in range(N)])
        X = np.array([np.asarray(self.mpc.opt_x_num["_x", k, 0, 0]).ravel() for k in range(N + 1)])
        self.X_prev, self.U_prev = X, U
        status = self.mpc.solver_stats.get("return_status", "")
        ok = bool(self.mpc.solver_stats.get("success", False)) and np.all(np.isfinite(U))
        return (U if ok else None), ok, str(status)


PEERS = {"do-mpc": ("do_mpc", DoMPCPeer), "casadi-sqp-rti": ("casadi", CasadiRTI)}


def fly_peer(prepared, cls, seconds: float) -> dict:
    """Fly ``seconds`` of the scenario with one peer; its per-update wall time and AGL error."""
    from noe.sim import run_closed_loop
    from noe.sim.closed_loop import initial_state

    _, u_trim = initial_state(prepared.terrain, prepared.route, prepared.params)
    setup = time.perf_counter()
    with quiet_peer_setup():
        ctrl = cls(prepared, u_trim)
    setup = time.perf_counter() - setup
    result = run_closed_loop(prepared.terrain, prepared.route, params=prepared.params,
                             controller=ctrl, time_limit_s=seconds)
    times = np.array(ctrl.times) * 1e3
    return {
        "iteration_ms": stats(times[1:] if len(times) > 1 else times),  # the first update includes warm-up
        "first_update_ms": float(times[0]) if len(times) else None,
        "setup_s": setup,
        "updates": int(len(times)),
        "status": result.status.value,
        "message": result.message,
        "sim_time_s": float(result.t[-1]),
        "agl_error_mean_abs_m": float(result.summary["agl_error_mean_abs_m"]),
    }


def run_peers(prepared, quick: bool = False, progress=None, seconds: float | None = None) -> dict:
    """Every peer that can run here, over ``seconds`` of simulated flight (one update quick, 15 s full)."""
    import importlib.util

    say = progress or (lambda msg: None)
    seconds = seconds or (0.5 if quick else 15.0)
    out = {}
    ours = None
    for name, (module, cls) in PEERS.items():
        if importlib.util.find_spec(module) is None:
            out[name] = {"error": f"Python package {module!r} not installed (pip install 'noe[peers]')"}
            continue
        say(f"peer {name}, {seconds:.1f} s")
        try:
            out[name] = fly_peer(prepared, cls, seconds)
        except Exception as exc:  # noqa: BLE001 - reported in the table
            out[name] = {"error": f"{type(exc).__name__}: {exc}"}
            continue
        if ours is None:
            ours = fly(prepared, "basis", seconds=out[name]["sim_time_s"] or seconds)
        out[name]["ours_agl_error_mean_abs_m"] = ours.agl_error_mean_abs_m
        out[name]["ours_iteration_ms"] = ours.iteration_ms
    return out


__all__ = ["CasadiRTI", "DoMPCPeer", "PEERS", "casadi_dynamics", "fly_peer", "quiet_peer_setup", "run_peers"]

