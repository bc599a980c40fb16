"""The regression flights: 400 m over 17° sine hills at 10 m/s, in two forms.

* ``thesis`` (``regression_sinehills.json``): the thesis' MPC — the plan predicted and flown
  open-loop, the straight line redrawn from the vehicle; stored before noe's defaults changed and
  reproduced since.
* ``default`` (``regression_sinehills_default.json``): noe's defaults (pre-stabilised MPC, the
  route line), stored when they became the defaults.

``python tests/sim/regression_flight.py`` rewrites both files (only when a change of results is
intended — say why in the commit).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from noe.control import MPCConfig
from noe.control.mpc import THESIS_FORM
from noe.guidance import StraightLineReference
from noe.sim import Route, run_closed_loop
from noe.terrain import SineHills

STORED = {"thesis": Path(__file__).parent / "data" / "regression_sinehills.json",
          "default": Path(__file__).parent / "data" / "regression_sinehills_default.json"}


def fly(form: str = "thesis"):
    terrain = SineHills([(20.0, 400.0)])
    route = Route(start_ne=(0.0, 0.0), goal_ne=(400.0, 0.0), speed_mps=10.0)
    if form == "thesis":
        reference = StraightLineReference(terrain, route.goal_ne, route.speed_mps, route.agl_m)
        return run_closed_loop(terrain, route, MPCConfig(**THESIS_FORM), reference=reference)
    return run_closed_loop(terrain, route, MPCConfig())


def figures(result) -> dict:
    s = result.summary
    return {
        "status": result.status.value,
        "samples": int(len(result.t)),
        "final_state": [float(v) for v in result.x[-1]],
        "agl_error_mean_abs_m": s["agl_error_mean_abs_m"],
        "agl_error_max_abs_m": s["agl_error_max_abs_m"],
        "min_clearance_m": s["min_clearance_m"],
        "thrust_mean": float(np.mean(result.u[:, 0])),
    }


if __name__ == "__main__":
    for form, path in STORED.items():
        path.write_text(json.dumps(figures(fly(form)), indent=1) + "\n")
        print(f"wrote {path}")
