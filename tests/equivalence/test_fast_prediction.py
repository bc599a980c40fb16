"""The compiled prediction reproduces the pure-Python reference (the oracle) on recorded flights
(synthetic sine hills and Mt. Adams, see conftest.py)."""

from __future__ import annotations

import numpy as np
import pytest

from noe.control.mpc import BasisMPC, StandardMPC
from noe.control.prediction import predict
from noe.control.prediction_fast import FastPredictor
from noe.sim.closed_loop import initial_state


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("form", ["basis", "standard"])
def test_compiled_prediction_equals_reference(form, cases):
    _, flight = cases[form]
    mpc = flight.controller.inner
    fast = FastPredictor(mpc.G, mpc.config.dt, mpc.params)
    inputs = flight.controller.inputs[:: max(1, len(flight.controller.inputs) // 8)]
    for x, U0, _ in inputs:
        ref = predict(x, U0, mpc.G, mpc.config.dt, mpc.params)
        got = fast.predict(x, U0)
        # Same arithmetic up to summation order (and skipped exact zeros): round-off only.
        assert _rel(got.X0, ref.X0) < 1e-12
        assert _rel(got.Y0, ref.Y0) < 1e-12
        assert _rel(got.S, ref.S) < 1e-10


def test_compiled_mpc_gives_the_reference_controls(cases):
    """Same update, compiled vs reference prediction: the same controls to solver tolerance."""
    prepared, basis_flight = cases["basis"]
    _, u_trim = initial_state(prepared.terrain, prepared.route, prepared.params)
    make = lambda prediction: BasisMPC(prepared.params, prepared.terrain, u_trim, prepared.mpc,  # noqa: E731
                                       prediction=prediction)
    compiled, reference = make("compiled"), make("reference")
    span = prepared.params.u_max - prepared.params.u_min
    for x, U0, ref_h in basis_flight.controller.inputs[::5]:
        compiled.plan, reference.plan = U0.copy(), U0.copy()
        u_c, info_c = compiled.step(x, ref_h)
        u_r, info_r = reference.step(x, ref_h)
        assert info_c.status == info_r.status
        np.testing.assert_allclose(u_c / span, u_r / span, rtol=0, atol=1e-8)


def test_standard_mpc_compiled_matches_reference_once(cases):
    prepared, standard_flight = cases["standard"]
    _, u_trim = initial_state(prepared.terrain, prepared.route, prepared.params)
    x, U0, ref_h = standard_flight.controller.inputs[-1]
    out = []
    for prediction in ("compiled", "reference"):
        mpc = StandardMPC(prepared.params, prepared.terrain, u_trim, prepared.mpc, prediction=prediction)
        mpc.plan = U0.copy()
        out.append(mpc.step(x, ref_h)[0])
    span = prepared.params.u_max - prepared.params.u_min
    # The 804-variable condensed QP amplifies the ~1e-12 differences of S: over all recorded
    # updates the controls differ by 5e-8 … 4.5e-7 of the range on both terrains (1e-7 held on
    # Mt. Adams' last update only by luck).  A wrong term would move them by percent.
    np.testing.assert_allclose(out[0] / span, out[1] / span, rtol=0, atol=1e-6)
