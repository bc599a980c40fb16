"""Standard MPC (thesis §4.2) checked independently: the condensed Θ of eq. 47 built by explicit
products equals the response S of the identity basis, and the box basis with N_P members reproduces
the optimum of a QP assembled here from Θ alone, on MPC problems recorded along a flight."""

from dataclasses import replace

import numpy as np
import pytest
from condensed import theta

from noe.control import BasisMPC, BasisSpec, MPCConfig, QPStatus, StandardMPC, UpdateStatus, make_solver
from noe.control.mpc import THESIS_FORM
from noe.control.prediction import C_OUTPUT, output_rows, predict
from noe.guidance import StraightLineReference
from noe.guidance.reference import Output
from noe.terrain import SineHills
from noe.units import wrap_angle
from noe.vehicle import HelicopterParams, State, rk4_step, rollout_sensitivity, trim_forward

PARAMS = HelicopterParams()
CFG = MPCConfig(horizon_s=2.0, **THESIS_FORM)  # N_P = 41: 164 variables keep Θ quick; U₀ = plan; Θ is open-loop
TERRAIN = SineHills([(8.0, 300.0)], base_m=100.0)


def step_major(S):
    """S (N, 4, 4·N) of the identity basis (columns channel-major: c·N + j) as Θ's layout:
    rows (k, output), columns (j, channel)."""
    N = S.shape[0]
    return S.reshape(N * 4, 4, N).transpose(0, 2, 1).reshape(N * 4, N * 4)


def perturbed(seed):
    rng = np.random.default_rng(seed)
    x, u = trim_forward(10.0, 0.2, PARAMS)
    x = np.array(x)
    x[[State.P, State.Q, State.R, State.PHI, State.THETA]] += rng.normal(scale=0.05, size=5)
    x[State.D] = -(float(TERRAIN.elevation(x[State.N], x[State.E])) + 6.0)
    return x, np.asarray(u), rng


def test_condensed_theta_equals_the_identity_basis_response():
    x, u, rng = perturbed(0)
    mpc = StandardMPC(PARAMS, TERRAIN, u, CFG)
    U0 = np.tile(u, (mpc.n_steps, 1)) + 0.01 * rng.normal(size=(mpc.n_steps, 4))
    _, Ad, Bd = rollout_sensitivity(x, U0, CFG.dt, PARAMS)
    Th = theta(Ad, Bd, C_OUTPUT)
    S = predict(x, U0, mpc.G, CFG.dt, PARAMS).S
    np.testing.assert_allclose(step_major(S), Th, rtol=1e-10, atol=1e-10 * np.abs(Th).max())
    # block lower-triangular: no output responds to a later control
    assert np.all(Th[:4, 4:] == 0.0)


def independent_qp(x, U0, ref, mpc):
    """The standard MPC QP from Θ alone; returns (optimal J, first control)."""
    cfg, N = mpc.config, mpc.n_steps
    X0, Ad, Bd = rollout_sensitivity(x, U0, cfg.dt, PARAMS)
    Th = theta(Ad, Bd, C_OUTPUT)
    Y0 = output_rows(X0[1:])
    e0 = Y0 - ref.outputs()[1:]
    e0[:, Output.PSI] = wrap_angle(e0[:, Output.PSI])
    W = np.tile(np.asarray(cfg.q_weights, float), N)
    Rb = np.tile(np.asarray(cfg.r_weights, float), N)
    du0 = (U0 - mpc.u_ref).ravel()
    H = 2.0 * (Th.T @ (W[:, None] * Th) + np.diag(Rb))
    g = 2.0 * (Th.T @ (W * e0.ravel()) + Rb * du0)
    rows = Th.reshape(N, 4, 4 * N)
    ground, dn, de = TERRAIN.elevation_and_gradient(Y0[:, Output.N], Y0[:, Output.E])
    A_floor = rows[:, Output.H] - dn[:, None] * rows[:, Output.N] - de[:, None] * rows[:, Output.E]
    A = np.vstack([np.eye(4 * N), A_floor])
    lower = np.concatenate([(PARAMS.u_min - U0).ravel(), ground + cfg.floor_margin_m - Y0[:, Output.H]])
    upper = np.concatenate([(PARAMS.u_max - U0).ravel(), np.full(N, 1e20)])
    sol = make_solver("daqp").solve(H, g, A, lower, upper)
    assert sol.status is QPStatus.OPTIMAL
    z = sol.z
    J = float(np.sum(W * e0.ravel() ** 2) + np.sum(Rb * du0**2) + 0.5 * z @ H @ z + g @ z)
    return J, U0[0] + z[:4]


@pytest.mark.parametrize("make", [
    lambda u: StandardMPC(PARAMS, TERRAIN, u, CFG),
    lambda u: BasisMPC(PARAMS, TERRAIN, u, replace(CFG, basis=BasisSpec("box", CFG.n_steps))),
], ids=["standard", "box-N_P"])
def test_standard_mpc_optimum_matches_the_independent_condensed_qp_on_recorded_problems(make):
    x, u, _ = perturbed(1)
    mpc = make(u)
    ref_gen = StraightLineReference(TERRAIN, (3000.0, 600.0), 10.0, 6.0)
    for _ in range(4):  # four consecutive updates of a flight: nominal = shifted previous plan
        ref = ref_gen.sample((x[State.N], x[State.E]), mpc.n_steps, CFG.dt)
        U0 = mpc.plan.copy()
        plan, info = mpc.step(x, ref)
        assert info.status is UpdateStatus.OPTIMAL
        J, u_first = independent_qp(x, U0, ref, mpc)
        assert info.cost == pytest.approx(J, rel=1e-6)
        np.testing.assert_allclose(plan[0], u_first, rtol=1e-4, atol=1e-6)
        for u_k in plan:
            x = rk4_step(x, u_k, CFG.dt, PARAMS)
