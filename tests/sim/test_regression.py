"""The stored closed-loop flights (tests/sim/data/regression_sinehills*.json) must be reproduced.

Tolerance: 1e-6 m / 1e-6 relative.  The flight is deterministic in double
precision; what may legitimately move it is rounding — BLAS summation order,
a compiled prediction path (agrees with the reference to ~1e-12) and the QP
solver's tolerance (~1e-9) — amplified a little by 80 closed-loop updates.
Anything larger is a change of behaviour and must be explained by
regenerating the file in a commit that says why.
"""

import json

import numpy as np
import pytest
from regression_flight import STORED, figures, fly


@pytest.mark.parametrize("form", ["thesis", "default"])
def test_regression_flight_is_reproduced(form):
    stored = json.loads(STORED[form].read_text())
    now = figures(fly(form))
    assert now["status"] == stored["status"] and now["samples"] == stored["samples"]
    np.testing.assert_allclose(now["final_state"], stored["final_state"], rtol=1e-6, atol=1e-6)
    for key in ("agl_error_mean_abs_m", "agl_error_max_abs_m", "min_clearance_m", "thrust_mean"):
        assert now[key] == pytest.approx(stored[key], rel=1e-6, abs=1e-6), key
