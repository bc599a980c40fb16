"""Recorded MPC problems from a real flight (Mt. Adams, DTED0) for the fast-path tests.

A short flight with each MPC form is flown once per session with recording
wrappers; the tests replay the recorded updates (state, nominal plan,
reference) through differently configured controllers and compare.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from noe.cli.bench import fly
from noe.mission import prepare_flight
from noe.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def mt_adams():
    scenario = load_scenario(REPO / "scenarios" / "mt_adams.toml")
    dem = Path(scenario.source).parent / scenario.terrain.dem[0]
    if not dem.resolve().is_file():
        pytest.skip(f"real elevation data not found: {dem.resolve()}")
    return prepare_flight(scenario)


@pytest.fixture(scope="session")
def cases(mt_adams):
    """form → (prepared flight, recorded Flight), each with non-empty working sets.

    Basis form: the floor 0.05 m above the 6 m reference, so that ~6 floor rows are
    active at every update (at the defaults the 10 kts flight is unconstrained).
    Standard form: the defaults (control bounds and floor rows become active).
    basis_defaults: the defaults, where the floor is rarely active but often prunable.
    """
    tight = replace(mt_adams, mpc=replace(mt_adams.mpc, floor_margin_m=6.05))
    return {
        "basis": (tight, fly(tight, "basis", seconds=20.0, keep_inputs=True, record_qps=40)),
        "basis_defaults": (mt_adams, fly(mt_adams, "basis", seconds=10.0, keep_inputs=True, record_qps=20)),
        "standard": (mt_adams, fly(mt_adams, "standard", seconds=3.0, keep_inputs=True, record_qps=8)),
    }
