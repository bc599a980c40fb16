"""Row pruning, simple bounds and shifted warm starts never change the MPC's solution."""

from __future__ import annotations

import numpy as np
import pytest

from noe.bench.flight import RecordingSolver
from noe.control.constraints import QP_INF
from noe.control.mpc import BasisMPC, StandardMPC
from noe.control.qp import make_solver
from noe.sim.closed_loop import initial_state

# DAQP accepts constraint violations up to primal_tol (1e-6 by default), so two exact
# active-set paths may end ~1e-5 apart in α.  The tests tighten it to 1e-10; then 1e-7
# of the control range leaves room for the different elimination orders.
ATOL = 1e-7
TIGHT = dict(primal_tol=1e-10)


def _controller(prepared, form, **options):
    _, u_trim = initial_state(prepared.terrain, prepared.route, prepared.params)
    cls = StandardMPC if form == "standard" else BasisMPC
    return cls(prepared.params, prepared.terrain, u_trim, prepared.mpc,
               solver=RecordingSolver(make_solver("daqp", **TIGHT)), **options)


def _replay(ctrl, inputs):
    """Controls of each recorded update, the nominal plan set as recorded."""
    out = []
    for x, U0, ref_h in inputs:
        ctrl.plan = U0.copy()
        plan, info = ctrl.step(x, ref_h)
        assert plan is not None, info
        out.append(plan)
    return np.array(out)


@pytest.mark.parametrize("case", ["basis", "basis_defaults", "standard"])
def test_pruning_never_changes_the_solution(case, cases):
    prepared, flight = cases[case]
    form = "standard" if case == "standard" else "basis"
    inputs = flight.controller.inputs
    pruned, full = _controller(prepared, form, prune=True), _controller(prepared, form, prune=False)
    span = prepared.params.u_max - prepared.params.u_min
    np.testing.assert_allclose(_replay(pruned, inputs) / span, _replay(full, inputs) / span, rtol=0, atol=ATOL)
    if case == "basis":
        return  # the floor lies above the nominal here: nothing is prunable, the working sets are not empty
    # Not vacuous: some rows were pruned.
    lowers = [p[3] for p in pruned.solver.problems]
    full_lowers = [p[3] for p in full.solver.problems]
    assert (sum(int(np.sum(lo <= -QP_INF / 2)) for lo in lowers)
            > sum(int(np.sum(lo <= -QP_INF / 2)) for lo in full_lowers))


@pytest.mark.parametrize("case", ["basis_defaults", "standard"])
def test_pruned_rows_are_inactive_in_the_full_problem(case, cases):
    """Every row pruned has slack at the optimum of the unpruned QP (the bound is conservative)."""
    prepared, standard_flight = cases[case]
    form = "standard" if case == "standard" else "basis"
    full = _controller(prepared, form, prune=False)
    pruned = _controller(prepared, form, prune=True)
    _replay(full, standard_flight.controller.inputs)
    _replay(pruned, standard_flight.controller.inputs)
    for (H, g, A, lo, hi, nb, _), (_, _, _, lo_p, _, _, _) in zip(full.solver.problems, pruned.solver.problems):
        z = make_solver("daqp", **TIGHT).solve(H, g, A, lo, hi, n_bounds=nb).z
        rows = A @ z
        dropped = (lo_p[nb:] <= -QP_INF / 2) & (lo[nb:] > -QP_INF / 2)
        assert np.all(rows[dropped] > lo[nb:][dropped])


@pytest.mark.parametrize("form", ["basis", "standard"])
def test_shifted_warm_start_gives_the_cold_solution(form, cases):
    prepared, flight = cases[form]
    inputs = flight.controller.inputs
    shifted = _controller(prepared, form, shift_warm_start=True)
    _, u_trim = initial_state(prepared.terrain, prepared.route, prepared.params)
    cls = StandardMPC if form == "standard" else BasisMPC
    cold = cls(prepared.params, prepared.terrain, u_trim, prepared.mpc,
               solver=make_solver("daqp", warm_start=False, **TIGHT), shift_warm_start=False)
    span = prepared.params.u_max - prepared.params.u_min
    np.testing.assert_allclose(_replay(shifted, inputs) / span, _replay(cold, inputs) / span, rtol=0, atol=ATOL)
    assert any(p[6] is not None and np.any(p[6]) for p in shifted.solver.problems), "no working set was shifted"


def test_simple_bounds_match_identity_rows(cases):
    """StandardMPC hands its control bounds to DAQP as simple bounds; with rows instead, same answer."""
    prepared, standard_flight = cases["standard"]
    with_bounds = _controller(prepared, "standard")
    assert with_bounds._simple
    rows = _controller(prepared, "standard", simple_bounds=False)
    assert not rows._simple
    span = prepared.params.u_max - prepared.params.u_min
    inputs = standard_flight.controller.inputs[:3]
    np.testing.assert_allclose(_replay(with_bounds, inputs) / span, _replay(rows, inputs) / span, rtol=0, atol=ATOL)
