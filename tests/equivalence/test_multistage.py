"""The multistage (sparse, PIQP) form of the standard MPC gives the condensed StandardMPC's controls."""

from __future__ import annotations

import numpy as np
import pytest

from noe.control.mpc import StandardMPC
from noe.control.qp import make_solver
from noe.errors import ConfigError
from noe.sim.closed_loop import initial_state

pytest.importorskip("piqp")
from noe.control.multistage import MultistageMPC  # noqa: E402


def test_multistage_equals_condensed_on_recorded_updates(cases):
    prepared, flight = cases["standard"]
    _, u_trim = initial_state(prepared.terrain, prepared.route, prepared.params)
    multistage = MultistageMPC(prepared.params, prepared.terrain, u_trim, prepared.mpc, eps=1e-9)
    condensed = StandardMPC(prepared.params, prepared.terrain, u_trim, prepared.mpc,
                            solver=make_solver("daqp", primal_tol=1e-10))
    span = prepared.params.u_max - prepared.params.u_min
    active = 0
    for x, U0, ref_h in flight.controller.inputs:
        multistage.plan, condensed.plan = U0.copy(), U0.copy()
        u_m, info_m = multistage.step(x, ref_h)
        u_c, info_c = condensed.step(x, ref_h)
        assert info_m.status == info_c.status
        # Interior point to 1e-9 vs active set to 1e-10 on an ill-conditioned 804-variable QP:
        # agreement to 1e-5 of the control range over the whole plan (weights α).
        np.testing.assert_allclose(multistage.last_alpha, condensed.last_alpha, rtol=0,
                                   atol=1e-5 * span.max())
        np.testing.assert_allclose(u_m / span, u_c / span, rtol=0, atol=1e-5)
        assert info_m.cost == pytest.approx(info_c.cost, rel=1e-7, abs=1e-9)
        active = max(active, info_c.n_active)
    assert active > 0, "no constraint was active: the comparison would be vacuous"


def test_multistage_refuses_the_soft_form(cases):
    from dataclasses import replace

    prepared, _ = cases["standard"]
    _, u_trim = initial_state(prepared.terrain, prepared.route, prepared.params)
    with pytest.raises(ConfigError, match="hard"):
        MultistageMPC(prepared.params, prepared.terrain, u_trim, replace(prepared.mpc, state_constraints="soft"))
