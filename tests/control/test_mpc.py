"""Basis-function MPC: the linearised prediction against the nonlinear model, constraints, settling."""

import numpy as np
import pytest

from noe.control import BasisMPC, MPCConfig, UpdateStatus
from noe.control.mpc import THESIS_FORM
from noe.control.prediction import output_rows
from noe.guidance import StraightLineReference
from noe.sim import Route, initial_state, run_closed_loop
from noe.sim.status import RunStatus
from noe.terrain import Flat, SineHills
from noe.vehicle import HelicopterParams, State, rollout, trim_forward

PARAMS = HelicopterParams()


def perturbed_setup(seed=0, nominal="shifted"):
    """A trimmed 10 m/s state knocked off trim, and a nominal plan wiggling around trim."""
    rng = np.random.default_rng(seed)
    x, u = trim_forward(10.0, 0.3, PARAMS)
    x = np.array(x)
    x[[State.P, State.Q, State.R]] += rng.normal(scale=0.05, size=3)
    x[[State.PHI, State.THETA]] += rng.normal(scale=0.05, size=2)
    mpc = BasisMPC(PARAMS, Flat(0.0), u, MPCConfig(nominal=nominal))
    U0 = np.tile(u, (mpc.n_steps, 1)) + 0.02 * rng.normal(size=(mpc.n_steps, 4)) * [5, 0.1, 0.1, 1]
    return mpc, x, U0, rng


def test_response_matrix_predicts_the_nonlinear_rollout_to_second_order():
    """Y(U₀ + Gεd) − (Y₀ + S εd) = O(ε²): halving ε divides the error by ≈ 4 (thesis eq. 71)."""
    mpc, x, U0, rng = perturbed_setup()
    pred = mpc.predict(x, U0)
    S, Y0 = pred.S, pred.Y0
    d = rng.normal(size=mpc.n_alpha)
    d /= np.linalg.norm(d)
    errors = []
    # α of 1e-4 already moves the open-loop (unstable) helicopter by metres over 10 s
    for eps in (4e-4, 2e-4, 1e-4, 5e-5):
        alpha = eps * d
        Y = output_rows(rollout(x, U0 + mpc.G @ alpha, mpc.config.dt, PARAMS)[1:])
        errors.append(np.max(np.abs(Y - (Y0 + S @ alpha))))
        # the linear part itself is not negligible: the test is not vacuous
        assert np.max(np.abs(S @ alpha)) > 20 * errors[-1]
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((ratios > 3.6) & (ratios < 4.4)), ratios


def test_nominal_plan_is_shifted_by_the_applied_controls():
    mpc, x, U0, _ = perturbed_setup(1)
    ref = StraightLineReference(Flat(0.0), (5000.0, 0.0), 10.0, 6.0).sample((x[State.N], x[State.E]), mpc.n_steps, 0.05)
    applied, info = mpc.step(x, ref)
    assert info.status is UpdateStatus.OPTIMAL
    plan_after = mpc.plan
    n_u = mpc.config.update_steps
    assert applied.shape == (n_u, 4)
    # the stored nominal for the next update starts where the applied block ended
    alpha = mpc.last_alpha
    full = (np.tile(mpc.u_trim, (mpc.n_steps, 1)) + mpc.G @ alpha).clip(PARAMS.u_min, PARAMS.u_max)
    np.testing.assert_allclose(applied, full[:n_u])
    np.testing.assert_allclose(plan_after[: mpc.n_steps - n_u], full[n_u:])
    np.testing.assert_allclose(plan_after[-n_u:], np.repeat(full[-1:], n_u, axis=0))


def test_flat_terrain_settles_at_agl_without_steady_state_error():
    """Start 2 m high and 3 m off the line: after the transient, AGL error within a few cm."""
    terrain = Flat(100.0)
    route = Route(start_ne=(0.0, 0.0), goal_ne=(600.0, 0.0), speed_mps=5.144)
    x0, _ = initial_state(terrain, route, PARAMS)
    x0[State.D] -= 2.0
    x0[State.E] += 3.0
    result = run_closed_loop(terrain, route, MPCConfig(), x0=x0)
    assert result.status is RunStatus.REACHED_GOAL
    agl_error = result.agl - 6.0
    assert abs(agl_error[0] - 2.0) < 1e-9
    late = result.t > 60.0
    assert np.max(np.abs(agl_error[late])) < 0.03
    # Laterally it does not return to the old line: the reference is redrawn from where it is
    # to the goal (thesis §3.1), so the offset shrinks in proportion to the distance left.
    to_go = np.hypot(600.0 - result.x[:, State.N], result.x[:, State.E])
    after_transient = result.t > 20.0
    assert np.all(np.abs(result.x[after_transient, State.E]) <= 3.0 * to_go[after_transient] / 600.0 + 0.3)


def test_floor_binds_and_holds_on_steep_hills():
    """A floor 0.5 m under the 6 m reference on 17° hills at 10 m/s becomes active, and the
    flown clearance never goes below it by more than the linearisation error (observed 0 mm;
    5 cm allowed: the floor is linearised about the nominal positions and the plan is
    re-solved only every 0.5 s)."""
    terrain = SineHills([(20.0, 400.0)])
    route = Route(start_ne=(0.0, 0.0), goal_ne=(900.0, 0.0), speed_mps=10.0)
    result = run_closed_loop(terrain, route, MPCConfig(floor_margin_m=5.5))
    assert result.status is RunStatus.REACHED_GOAL
    assert np.count_nonzero(result.mpc["n_active"]) >= 1  # the floor (or a bound) bound somewhere
    assert result.summary["min_clearance_m"] > 5.5 - 0.05
    # without the floor the same flight dips below 5.5 m: the constraint did the work
    free = run_closed_loop(terrain, route, MPCConfig())
    assert free.summary["min_clearance_m"] < 5.5


def test_unknown_solver_is_refused_at_construction():
    from noe.errors import SolverError

    with pytest.raises(SolverError, match="installed"):
        BasisMPC(PARAMS, Flat(0.0), trim_forward(5.0, 0.0, PARAMS)[1], MPCConfig(solver="nope"))


def test_trust_region_limits_each_update_and_rescues_a_30_degree_heading_error():
    """Started 30° off the goal line at 10 m/s, the thesis' shifted-plan MPC loses the vehicle (its plan,
    linearised about straight flight, is far off the nonlinear rollout); limiting every
    update to 3 % of each control's range keeps the linearisation valid and it flies home.
    (Larger errors still fail — see the closing note of the flight-core issue.)"""
    terrain = Flat(0.0)
    route = Route(start_ne=(0.0, 0.0), goal_ne=(0.0, 800.0), speed_mps=10.0)
    x0, _ = initial_state(terrain, route, PARAMS)
    x_turned, _ = trim_forward(10.0, np.pi / 2 - np.radians(30.0), PARAMS)
    x0[: State.N] = x_turned[: State.N]
    line = StraightLineReference(terrain, route.goal_ne, 10.0, 6.0)  # the thesis' redrawn line
    plain = run_closed_loop(terrain, route, MPCConfig(**THESIS_FORM), x0=x0, reference=line)
    limited = run_closed_loop(terrain, route, MPCConfig(**THESIS_FORM, trust_region=0.03), x0=x0, reference=line)
    assert plain.status is not RunStatus.REACHED_GOAL
    assert limited.status is RunStatus.REACHED_GOAL
    # every update's perturbation δU = G α stays inside the step limit
    mpc = BasisMPC(PARAMS, terrain, trim_forward(10.0, np.pi / 2, PARAMS)[1],
                   MPCConfig(**THESIS_FORM, trust_region=0.03))
    ref = StraightLineReference(terrain, route.goal_ne, 10.0, 6.0).sample((0.0, 0.0), mpc.n_steps, 0.05)
    x = x0.copy()
    x[State.D] = -6.0
    assert mpc.step(x, ref)[0] is not None
    span = PARAMS.u_max - PARAMS.u_min
    delta = np.abs(mpc.G @ mpc.last_alpha)
    assert np.all(delta <= 0.03 * span + 1e-7) and np.any(delta > 0.02 * span)  # the limit binds


def start_turned(terrain, route, degrees):
    """Trimmed at the route's speed but heading ``degrees`` off the start→goal line."""
    x0, _ = initial_state(terrain, route, PARAMS)
    x_turned, _ = trim_forward(route.speed_mps, route.heading_rad - np.radians(degrees), PARAMS)
    x0[: State.N] = x_turned[: State.N]
    return x0


@pytest.mark.parametrize("speed, degrees", [(5.0, 180.0), (10.0, 60.0), (15.0, 30.0)])
def test_large_heading_errors_lose_the_thesis_form_but_not_the_remedies(speed, degrees):
    """From a large heading error, the thesis' form (shifted plan, open-loop, line redrawn from the
    vehicle) loses the vehicle; its stabilised nominal (the plan rolled out under bank/rate
    feedback) flies home, and so does noe's default (pre-stabilised MPC, route line with a
    bank-limited turn).  Grids: reports/robustness/robustness.md."""
    terrain = Flat(0.0)
    route = Route(start_ne=(0.0, 0.0), goal_ne=(0.0, 800.0), speed_mps=speed)
    x0 = start_turned(terrain, route, degrees)
    line = StraightLineReference(terrain, route.goal_ne, speed, 6.0)
    shifted = run_closed_loop(terrain, route, MPCConfig(**THESIS_FORM), x0=x0, reference=line)
    stabilised = run_closed_loop(terrain, route, MPCConfig(**THESIS_FORM, nominal="stabilised"), x0=x0,
                                 reference=line)
    default = run_closed_loop(terrain, route, MPCConfig(), x0=x0)
    assert shifted.status is not RunStatus.REACHED_GOAL
    assert stabilised.status is RunStatus.REACHED_GOAL
    assert default.status is RunStatus.REACHED_GOAL


def test_stabilised_nominal_is_the_plan_itself_in_trimmed_level_flight():
    """Feedback on [v, p, q, r, φ] is zero at straight trim: U₀' = U₀ exactly."""
    from noe.control.nominal import StabilisedNominal

    x, u = trim_forward(10.0, 0.7, PARAMS)
    stab = StabilisedNominal(x, u, 0.05, PARAMS)
    U0 = np.tile(u, (201, 1))
    np.testing.assert_allclose(stab(np.array(x), U0), U0, atol=1e-12)


def test_stabilised_nominal_keeps_the_rollout_flyable():
    """From a rolling state the open-loop plan tips over within the horizon; the stabilised
    nominal's rollout (exactly the open-loop rollout of the controls it returns) stays level."""
    from noe.control.nominal import StabilisedNominal

    x, u = trim_forward(10.0, 0.0, PARAMS)
    x = np.array(x)
    x[State.P], x[State.PHI] = 0.4, 0.2
    U0 = np.tile(u, (201, 1))
    stab = StabilisedNominal(np.array(trim_forward(10.0, 0.0, PARAMS)[0]), u, 0.05, PARAMS)
    U1 = stab(x, U0)
    open_loop = rollout(x, U0, 0.05, PARAMS)
    stabilised = rollout(x, U1, 0.05, PARAMS)
    assert np.max(np.abs(open_loop[:, State.PHI])) > np.radians(60)
    assert np.max(np.abs(stabilised[-50:, State.PHI])) < np.radians(1)
    assert np.all((U1 >= PARAMS.u_min - 1e-12) & (U1 <= PARAMS.u_max + 1e-12))


def test_thrust_rate_rows_keep_the_applied_thrust_within_the_rotor_rate():
    """A trimmed 10 m/s vehicle 4 m below its altitude reference: unconstrained, the first update asks the main
    rotor for a thrust jump of several ρ = r·dt per step (the "kick now" plan a rate-limited rotor cannot fly).
    With ``thrust_rate_limit`` r = 2 g/s the applied thrust of the plan — flown under the inner loop through the
    nonlinear model (the prediction's rollout, a second method beside the QP's linear rows) — moves by at most
    ρ per step over THRUST_RATE_ROWS_S, from the control applied last, within the linearisation error (measured
    below 0.01 % of ρ; 1 % allowed).  Unconstrained, the first step is 20 ρ."""
    from noe.control.mpc import THRUST_RATE_ROWS_S
    from noe.control.prediction import predict
    from noe.vehicle import Control

    x, u = trim_forward(10.0, 0.0, PARAMS)  # at h = 0: 2 m above the ground, 4 m below the reference
    ground = Flat(-2.0)
    ref = StraightLineReference(ground, (5000.0, 0.0), 10.0, 6.0).sample((x[State.N], x[State.E]), 201, 0.05)
    rate = 2.0 * PARAMS.g
    rho, m = rate * 0.05, int(round(THRUST_RATE_ROWS_S / 0.05))
    steps = {}
    for limit in (0.0, rate):
        mpc = BasisMPC(PARAMS, ground, u, MPCConfig(thrust_rate_limit=limit), x_trim=x)
        mpc.note_applied(u)  # trim flown until now, as the closed loop tells it before the first update
        _, info = mpc.step(x, ref)
        assert info.status is UpdateStatus.OPTIMAL
        plan = np.tile(u, (mpc.n_steps, 1)) + mpc.G @ mpc.last_alpha
        flown = predict(x, plan, mpc.G, 0.05, PARAMS, inner=mpc.inner).U[:, Control.T_MR]
        steps[limit] = np.diff(np.concatenate([[u[Control.T_MR]], flown[:m]]))
    assert np.max(np.abs(steps[0.0])) > 15.0 * rho  # the constraint has work to do (20.1 ρ measured)
    assert np.max(np.abs(steps[rate])) <= 1.01 * rho, np.max(np.abs(steps[rate])) / rho
    assert np.max(steps[rate]) > 0.9 * rho  # and it binds: the climb ramps the thrust at the rate


def test_a_rate_limited_flight_starts_and_flies_within_the_rotor_rate():
    """In the closed loop (truth = the model, the supervisor on) from 3 m under the reference over flat ground:
    the thrust flown moves by at most ρ = r·dt per control step from the start's trim on — the first update's
    rows start at the controls the loop gives it before any (``note_applied``), not at nothing — within the
    rows' linearisation error (measured: at most ρ·(1 + 2e-16) over the first 10 s; 1 % allowed for the
    linearisation, which the model truth hardly exercises); without the limit the first step is 15.1 ρ."""
    from noe.control.supervisor import Supervisor
    from noe.vehicle import Control

    terrain = Flat(100.0)
    route = Route(start_ne=(0.0, 0.0), goal_ne=(400.0, 0.0), speed_mps=10.0)
    x0, u0 = initial_state(terrain, route, PARAMS)
    x0[State.D] += 3.0
    rate = 2.0 * PARAMS.g
    rho = rate * 0.05
    jumps = {}
    for limit in (0.0, rate):
        cfg = MPCConfig(thrust_rate_limit=limit)
        mpc = Supervisor(BasisMPC(PARAMS, terrain, u0, cfg, x_trim=initial_state(terrain, route, PARAMS)[0]))
        result = run_closed_loop(terrain, route, cfg, x0=x0, controller=mpc)
        assert result.status is RunStatus.REACHED_GOAL
        thrust = result.u[:, Control.T_MR]
        jumps[limit] = np.abs(np.diff(np.concatenate([[u0[Control.T_MR]], thrust[:200]])))
    assert jumps[0.0][0] > 10.0 * rho
    assert np.max(jumps[rate]) <= 1.01 * rho, np.max(jumps[rate]) / rho
