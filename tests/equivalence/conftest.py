"""Recorded MPC problems for the equivalence tests, on two terrains.

A short flight with each MPC form is flown once per session and terrain with
recording wrappers; the tests replay the recorded updates (state, nominal
plan, reference) through differently configured controllers and compare.

Terrains (every test runs on each; ``cases`` is parametrised over them):

* ``sine_hills``: synthetic sine hills (noe.terrain.SineHills), always
  available, so a clean clone compares compiled and reference code;
* ``mt_adams``: the thesis' real terrain (scenarios/mt_adams.toml, DTED0 embedded
  in the package); skipped, naming the file, if the scenario points at
  elevation files that are not there.

Both fly the same kind of section: steeply downhill first at 10 kts, 6 m AGL,
with the thesis' MPC form (``noe.control.mpc.THESIS_FORM``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import pytest

from noe.bench.flight import fly
from noe.control import MPCConfig
from noe.control.mpc import THESIS_FORM
from noe.sim import Route
from noe.terrain import SineHills
from noe.units import kts_to_mps
from noe.vehicle import HelicopterParams

REPO = Path(__file__).resolve().parents[2]
TERRAINS = ("sine_hills", "mt_adams")


@dataclass(frozen=True)
class SyntheticFlight:
    """The part of ``noe.mission.PreparedFlight`` the replays use, on an analytic surface."""

    terrain: SineHills
    route: Route
    mpc: MPCConfig
    params: HelicopterParams


@pytest.fixture(scope="session")
def sine_hills():
    """25 m × 300 m sine hills (slope up to 28°, Mt. Adams' section: 10–27°), phased so the route
    starts down the steepest slope as that section does (an uphill start under the tight floor is
    infeasible at once).  Floor rows are active from the first standard-form update."""
    terrain = SineHills([(25.0, 300.0, 0.0, math.pi)])
    route = Route(start_ne=(0.0, 0.0), goal_ne=(1000.0, 0.0), speed_mps=kts_to_mps(10.0), agl_m=6.0)
    return SyntheticFlight(terrain=terrain, route=route, mpc=MPCConfig(), params=HelicopterParams())


@pytest.fixture(scope="session")
def mt_adams():
    from noe.mission import prepare_flight
    from noe.scenario import load_scenario

    scenario = load_scenario(REPO / "scenarios" / "mt_adams.toml")
    for item in scenario.terrain.dem:
        dem = Path(scenario.source).parent / item
        if not item.startswith("embedded:") and not dem.resolve().is_file():
            pytest.skip(f"real elevation data not found: {dem.resolve()} (the sine_hills cases still run)")
    return prepare_flight(scenario)


@pytest.fixture(scope="session", params=TERRAINS)
def cases(request):
    """form → (prepared flight, recorded Flight), each with non-empty working sets.

    Basis form: the floor 0.05 m above the 6 m reference, so that ~6 floor rows are
    active at every update (at the defaults the 10 kts flight is unconstrained).
    Standard form: the defaults (control bounds and floor rows become active).
    basis_defaults: the defaults, where the floor is rarely active but often prunable.
    """
    prepared = request.getfixturevalue(request.param)
    # The structures compared here (pruning, simple bounds, the multistage form) are those of the
    # thesis' open-loop form; the pre-stabilised prediction has its own checks (tests/control).
    prepared = replace(prepared, mpc=replace(prepared.mpc, **THESIS_FORM))
    tight = replace(prepared, mpc=replace(prepared.mpc, floor_margin_m=6.05))
    return {
        "basis": (tight, fly(tight, "basis", seconds=20.0, keep_inputs=True, record_qps=40)),
        "basis_defaults": (prepared, fly(prepared, "basis", seconds=10.0, keep_inputs=True, record_qps=20)),
        "standard": (prepared, fly(prepared, "standard", seconds=3.0, keep_inputs=True, record_qps=8)),
    }
