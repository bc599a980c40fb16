"""QP solver adapters: one problem form in, one solution record out.

Every MPC step solves

    minimise ½ zᵀ H z + gᵀ z   subject to   lower ≤ [z[:n_bounds]; A z] ≤ upper

with the same dimensions each step: the first ``n_bounds`` entries of
lower/upper are simple bounds on the first ``n_bounds`` variables (DAQP
takes them natively, the others get identity rows), the rest belong to the
rows of A.  ``warm`` (optional) proposes a working set for the next solve,
one sign per entry of lower/upper (−1 lower active, +1 upper active, 0
inactive), e.g. the previous one shifted along the horizon; adapters that
cannot use it ignore it.  Each adapter is built once for those
dimensions and warm-starts every later solve from the previous one where the
package supports it.  Adapters are registered in ``SOLVERS``; ``make_solver``
looks the name up first and explains what is installed when it is missing.
"""

from __future__ import annotations

import enum
import importlib.util
import time
from dataclasses import dataclass

import numpy as np

from noe.errors import SolverError


class QPStatus(enum.Enum):
    """Outcome of one QP solve."""

    OPTIMAL = "optimal"
    INFEASIBLE = "infeasible"
    MAX_ITER = "max_iterations"
    FAILED = "failed"


@dataclass
class QPSolution:
    """The solver's answer with its own diagnostics."""

    z: np.ndarray | None
    status: QPStatus
    iterations: int
    solve_time_s: float
    active: np.ndarray | None = None  # boolean mask of active bounds/rows, where known
    detail: str = ""
    active_sign: np.ndarray | None = None  # −1 lower / +1 upper / 0 inactive per bound/row, where known


class QPSolver:
    """Interface: ``solve(H, g, A, lower, upper, n_bounds=0, warm=None) -> QPSolution``;
    stateful for warm starts."""

    name = "abstract"
    package = ""

    def solve(self, H, g, A, lower, upper, n_bounds=0, warm=None) -> QPSolution:  # pragma: no cover
        raise NotImplementedError


def with_bound_rows(A: np.ndarray, n_bounds: int, n: int) -> np.ndarray:
    """A with the simple bounds on z[:n_bounds] written as identity rows in front (for adapters
    without native bounds)."""
    if n_bounds == 0:
        return A
    return np.vstack([np.eye(n_bounds, n), A])


class DaqpSolver(QPSolver):
    """DAQP dual active-set solver (daqp.Model), warm-started from the last working set."""

    name = "daqp"
    package = "daqp"
    _STATUS = {1: QPStatus.OPTIMAL, 2: QPStatus.OPTIMAL, -1: QPStatus.INFEASIBLE, -4: QPStatus.MAX_ITER}

    def __init__(self, iter_limit: int = 2000, warm_start: bool = True, **settings):
        """``settings``: further DAQP settings by name (e.g. ``primal_tol``, default 1e-6)."""
        import daqp

        self._daqp = daqp
        self._settings = {"iter_limit": iter_limit, **settings}
        self._model = None
        self._shape = None
        self._iter_limit = iter_limit
        self._warm_start = warm_start  # False: a fresh workspace every solve (benchmark baseline)

    # DAQP constraint sense flags (daqp/include/constants.h).
    _ACTIVE, _LOWER = 1, 2

    def solve(self, H, g, A, lower, upper, n_bounds=0, warm=None) -> QPSolution:
        t0 = time.perf_counter()
        # daqp.Model keeps pointers into these buffers (no copy): hold them until the next solve.
        args = dict(
            H=np.ascontiguousarray(H, dtype=float),
            f=np.ascontiguousarray(g, dtype=float),
            A=np.ascontiguousarray(A, dtype=float),
            bupper=np.ascontiguousarray(upper, dtype=float),
            blower=np.ascontiguousarray(lower, dtype=float),
        )
        shape = (A.shape, n_bounds)
        fresh = self._model is None or self._shape != shape or not self._warm_start
        if not fresh and warm is not None:
            # Proposed working set, e.g. the previous one shifted by N_U steps.
            w = np.asarray(warm)
            args["sense"] = (np.where(w != 0, self._ACTIVE, 0).astype(np.int32)
                             | np.where(w < 0, self._LOWER, 0).astype(np.int32))
        self._buffers = args
        flag, z, exitflag, info = self._run(args, fresh)
        if "sense" in args and self._STATUS.get(exitflag, QPStatus.FAILED) is not QPStatus.OPTIMAL:
            # A proposed working set that DAQP cannot start from: solve again from scratch.
            args.pop("sense")
            flag, z, exitflag, info = self._run(args, True)
        self._shape = shape
        elapsed = time.perf_counter() - t0
        if flag < 0:
            # A rejected update leaves the workspace unusable: rebuild next time.
            self._model = None
            return QPSolution(None, QPStatus.FAILED, 0, elapsed, detail=f"daqp setup flag {flag}")
        status = self._STATUS.get(exitflag, QPStatus.FAILED)
        if status is not QPStatus.OPTIMAL:
            # Do not warm-start the next problem from a failed working set.
            self._model = None
            return QPSolution(None, status, int(info["iterations"]), elapsed, detail=f"daqp exitflag {exitflag}")
        lam = np.asarray(info["lam"])
        sign = np.sign(lam).astype(np.int8)  # DAQP: λ > 0 at an upper bound, λ < 0 at a lower one
        return QPSolution(np.array(z), status, int(info["iterations"]), elapsed, active=sign != 0,
                          active_sign=sign)

    def _run(self, args, fresh):
        if fresh:
            self._model = self._daqp.Model()
            setup_args = {k: v for k, v in args.items() if k != "sense"}
            flag, _ = self._model.setup(**setup_args)
            self._model.settings = self._settings
        else:
            flag = self._model.update(**args)
        if flag < 0:
            return flag, None, -100, {"iterations": 0}
        z, _, exitflag, info = self._model.solve()
        return flag, z, exitflag, info


class OsqpSolver(QPSolver):
    """OSQP (ADMM) with the dense problem stored in a fixed full sparsity pattern."""

    name = "osqp"
    package = "osqp"

    def __init__(self, eps: float = 1e-7, max_iter: int = 20000):
        import osqp
        from scipy import sparse

        self._osqp = osqp
        self._sparse = sparse
        self._solver = None
        self._shape = None
        self._settings = dict(
            eps_abs=eps, eps_rel=eps, max_iter=max_iter, warm_starting=True, polishing=True, verbose=False
        )

    def _full(self, M: np.ndarray, upper_triangle: bool = False):
        """CSC matrix that stores every entry (explicit zeros kept) so updates keep the pattern."""
        rows, cols = np.indices(M.shape)
        mask = rows <= cols if upper_triangle else np.ones(M.shape, dtype=bool)
        r, c = rows[mask], cols[mask]
        order = np.lexsort((r, c))
        r, c = r[order], c[order]
        data = M[r, c]
        indptr = np.searchsorted(c, np.arange(M.shape[1] + 1))
        return self._sparse.csc_matrix((data, r, indptr), shape=M.shape)

    def solve(self, H, g, A, lower, upper, n_bounds=0, warm=None) -> QPSolution:
        t0 = time.perf_counter()
        A = with_bound_rows(A, n_bounds, H.shape[0])
        P = self._full(H, upper_triangle=True)
        Am = self._full(A)
        lo = np.where(np.isfinite(lower), lower, -np.inf)
        hi = np.where(np.isfinite(upper), upper, np.inf)
        try:
            if self._solver is None or self._shape != A.shape:
                self._solver = self._osqp.OSQP()
                self._solver.setup(P, g, Am, lo, hi, **self._settings)
                self._shape = A.shape
            else:
                self._solver.update(Px=P.data, q=g, Ax=Am.data, l=lo, u=hi)
            res = self._solver.solve(raise_error=False)  # statuses are mapped below
        except Exception as exc:  # OSQP raises its own exception for data it rejects (e.g. P not PSD)
            self._solver = None
            return QPSolution(None, QPStatus.FAILED, 0, time.perf_counter() - t0,
                              detail=f"osqp refused the problem: {type(exc).__name__}: {exc}")
        elapsed = time.perf_counter() - t0
        status_text = str(res.info.status).lower()
        if "solved" in status_text and "inaccurate" not in status_text:
            status = QPStatus.OPTIMAL
        elif "infeasible" in status_text:
            status = QPStatus.INFEASIBLE
        elif "maximum iterations" in status_text:
            status = QPStatus.MAX_ITER
        else:
            status = QPStatus.FAILED
        z = np.array(res.x) if status is QPStatus.OPTIMAL else None
        return QPSolution(z, status, int(res.info.iter), elapsed, detail=str(res.info.status))


class ProxqpSolver(QPSolver):
    """ProxQP dense backend (proxsuite), warm-started with the previous result."""

    name = "proxsuite"
    package = "proxsuite"

    def __init__(self, eps: float = 1e-9, max_iter: int = 10000):
        from proxsuite import proxqp

        self._proxqp = proxqp
        self._qp = None
        self._shape = None
        self._eps = eps
        self._max_iter = max_iter

    def solve(self, H, g, A, lower, upper, n_bounds=0, warm=None) -> QPSolution:
        t0 = time.perf_counter()
        A = with_bound_rows(A, n_bounds, H.shape[0])
        lo = np.where(np.isfinite(lower), lower, -1e20)
        hi = np.where(np.isfinite(upper), upper, 1e20)
        if self._qp is None or self._shape != A.shape:
            qp = self._proxqp.dense.QP(A.shape[1], 0, A.shape[0])
            qp.settings.eps_abs = self._eps
            qp.settings.eps_rel = 0.0
            qp.settings.max_iter = self._max_iter
            qp.settings.verbose = False
            qp.init(H, g, None, None, A, lo, hi)
            qp.solve()
            # Only once a result exists may later solves start from it (earlier it segfaults).
            qp.settings.initial_guess = self._proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self._qp, self._shape = qp, A.shape
        else:
            self._qp.update(H, g, None, None, A, lo, hi)
            self._qp.solve()
        elapsed = time.perf_counter() - t0
        out = self._qp.results.info.status
        outputs = self._proxqp.QPSolverOutput
        if out == outputs.PROXQP_SOLVED:
            status = QPStatus.OPTIMAL
        elif out in (outputs.PROXQP_PRIMAL_INFEASIBLE, outputs.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE):
            status = QPStatus.INFEASIBLE
        elif out == outputs.PROXQP_MAX_ITER_REACHED:
            status = QPStatus.MAX_ITER
        else:
            status = QPStatus.FAILED
        z = np.array(self._qp.results.x) if status is QPStatus.OPTIMAL else None
        iterations = int(self._qp.results.info.iter)
        if status is not QPStatus.OPTIMAL:
            self._qp = None  # do not warm-start from a failed solve
        return QPSolution(z, status, iterations, elapsed, detail=str(out))


class PiqpSolver(QPSolver):
    """PIQP (proximal interior point), dense backend; simple bounds passed natively.

    An interior-point method cannot start from a working set, so ``warm`` is ignored;
    the workspace is set up once and updated."""

    name = "piqp"
    package = "piqp"
    _BIG = 1e20  # PIQP reads ±inf as no bound; QP_INF-sized bounds become that

    def __init__(self, eps: float = 1e-7, max_iter: int = 250):
        """``eps``: absolute tolerance; 1e-9 is out of reach on the 804-variable standard-MPC QPs
        (250 iterations without convergence), 1e-7 converges in ~20 and agrees with DAQP to ~1e-5."""
        import piqp

        self._piqp = piqp
        self._solver = None
        self._shape = None
        self._eps, self._max_iter = eps, max_iter

    def solve(self, H, g, A, lower, upper, n_bounds=0, warm=None) -> QPSolution:
        t0 = time.perf_counter()
        n = H.shape[0]
        lower = np.where(np.asarray(lower) > -self._BIG, lower, -np.inf)
        upper = np.where(np.asarray(upper) < self._BIG, upper, np.inf)
        x_l = np.full(n, -np.inf)
        x_u = np.full(n, np.inf)
        x_l[:n_bounds], x_u[:n_bounds] = lower[:n_bounds], upper[:n_bounds]
        G = np.asfortranarray(A, dtype=float)
        P = np.asfortranarray(H, dtype=float)
        h_l, h_u = lower[n_bounds:], upper[n_bounds:]
        shape = (A.shape, n_bounds)
        if self._solver is None or self._shape != shape:
            self._solver = self._piqp.DenseSolver()
            st = self._solver.settings
            st.verbose = False
            st.eps_abs, st.eps_rel, st.max_iter = self._eps, 0.0, self._max_iter
            self._solver.setup(P, g, None, None, G, h_l, h_u, x_l, x_u)
            self._shape = shape
        else:
            self._solver.update(P=P, c=g, G=G, h_l=h_l, h_u=h_u, x_l=x_l, x_u=x_u)
        out = self._solver.solve()
        elapsed = time.perf_counter() - t0
        statuses = self._piqp.Status if hasattr(self._piqp, "Status") else type(out)
        if out == statuses.PIQP_SOLVED:
            status = QPStatus.OPTIMAL
        elif out in (statuses.PIQP_PRIMAL_INFEASIBLE, statuses.PIQP_DUAL_INFEASIBLE):
            status = QPStatus.INFEASIBLE
        elif out == statuses.PIQP_MAX_ITER_REACHED:
            status = QPStatus.MAX_ITER
        else:
            status = QPStatus.FAILED
        res = self._solver.result
        z = np.array(res.x) if status is QPStatus.OPTIMAL else None
        if status is not QPStatus.OPTIMAL:
            self._solver = None
        return QPSolution(z, status, int(res.info.iter), elapsed, detail=str(out))


SOLVERS: dict[str, type[QPSolver]] = {cls.name: cls for cls in (DaqpSolver, OsqpSolver, ProxqpSolver, PiqpSolver)}
DEFAULT_SOLVER = "daqp"


def installed_solvers() -> list[str]:
    """Names of the registered solvers whose package is importable here."""
    return [name for name, cls in SOLVERS.items() if importlib.util.find_spec(cls.package) is not None]


def make_solver(name: str, **options) -> QPSolver:
    """Build the solver registered under ``name`` (``options`` go to its constructor);
    SolverError lists what is available."""
    cls = SOLVERS.get(name)
    available = installed_solvers()
    if cls is None:
        raise SolverError(f"unknown QP solver {name!r}; installed: {', '.join(available) or 'none'}")
    if name not in available:
        raise SolverError(
            f"QP solver {name!r} needs the Python package {cls.package!r}, which is not installed "
            f"(pip install {cls.package}); installed: {', '.join(available) or 'none'}"
        )
    return cls(**options)
