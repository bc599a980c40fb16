"""Output constraints → QP rows, and the soft (slack) form of the state constraints."""

import math

import numpy as np

from noe.control import QP_INF, MPCConfig, OutputConstraints
from noe.sim import Route, RunStatus, run_closed_loop
from noe.terrain import Ramp, SineHills


def test_rows_in_alpha_reproduce_the_constraint_on_predicted_outputs():
    rng = np.random.default_rng(0)
    N, n_a = 30, 7
    S = rng.normal(size=(N, 4, n_a))
    Y0 = rng.normal(size=(N, 4))
    rows = OutputConstraints(step=np.array([1, 5, 30]), coeffs=rng.normal(size=(3, 4)),
                             lower=np.array([-1.0, -2.0, 0.5]), upper=np.array([2.0, 1.0, 3.0]))
    A, lo, hi = rows.qp_rows(Y0, S, N)
    alpha = rng.normal(size=n_a)
    Y = Y0 + S @ alpha
    direct = np.array([rows.coeffs[i] @ Y[k - 1] for i, k in enumerate(rows.step)])
    # lower ≤ c·y ≤ upper  ⇔  lo ≤ A α ≤ hi, shifted by the same nominal offset c·Y₀
    np.testing.assert_allclose(A @ alpha + (rows.lower - lo), direct, rtol=1e-12)
    np.testing.assert_allclose(rows.upper - hi, rows.lower - lo, rtol=1e-12)
    one_sided = OutputConstraints(step=np.array([3]), coeffs=np.eye(4)[2:3], lower=np.array([-QP_INF]),
                                  upper=np.array([QP_INF]))
    _, lo1, hi1 = one_sided.qp_rows(Y0, S, N)
    assert lo1[0] < -1e29 and hi1[0] > 1e29  # "no bound" survives the shift


def test_soft_form_equals_hard_form_when_feasible():
    """Exact penalty: where the hard QP is feasible the slack stays 0 and the flight is identical."""
    terrain = SineHills([(20.0, 400.0)])
    route = Route(start_ne=(0.0, 0.0), goal_ne=(400.0, 0.0), speed_mps=10.0)
    hard = run_closed_loop(terrain, route, MPCConfig(floor_margin_m=5.5))
    soft = run_closed_loop(terrain, route, MPCConfig(floor_margin_m=5.5, state_constraints="soft"))
    assert hard.status is soft.status is RunStatus.REACHED_GOAL
    np.testing.assert_allclose(soft.x, hard.x, atol=1e-5)


def test_soft_form_never_ends_infeasible():
    """The wall that makes the hard MPC abort: with soft state constraints the run goes on."""
    wall = Ramp(math.radians(60.0), bounds=(-5000, 5000, -5000, 5000))
    route = Route(start_ne=(-400.0, 0.0), goal_ne=(400.0, 0.0), speed_mps=30.0)
    result = run_closed_loop(wall, route, MPCConfig(state_constraints="soft"), time_limit_s=60.0)
    assert result.status is not RunStatus.INFEASIBLE
    assert set(result.mpc["status"]) == {"optimal"}
