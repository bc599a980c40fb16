"""Acceptance flights on the thesis' terrain (DTED0 Mt. Adams, embedded in the package).

Thresholds are the flight-core targets: at 10 kts mean |AGL error| ≤ 0.05 m and
max ≤ 0.5 m (five times better than the thesis' Table 4-2: 0.25 m / 1.22 m);
at 20 kts max ≤ 1.5 m; at 30 kts a ≤ 10° section is flown to the goal (the
thesis aborted at 25–30 kts).  They are not tuned: the default cost, basis and
solver fly them.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from noe.mission import fly, prepare_flight
from noe.scenario import load_scenario, with_overrides
from noe.sim import RunStatus

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "scenarios"
pytestmark = pytest.mark.slow


def flight(name: str, speed_kts: float):
    scenario = load_scenario(SCENARIOS / name)
    assert scenario.terrain.dem == ("embedded:mt_adams",)  # runs in any clone, no outside data
    return fly(prepare_flight(with_overrides(scenario, route={"speed_kts": speed_kts})))


@pytest.mark.parametrize("name", ["mt_adams.toml", "mt_adams_climb.toml"])
def test_10_kts_tracks_within_five_times_the_thesis(name):
    result = flight(name, 10.0)
    s = result.summary
    assert result.status is RunStatus.REACHED_GOAL, result.message
    assert s["min_clearance_m"] > 0.0
    assert s["agl_error_mean_abs_m"] <= 0.05
    assert s["agl_error_max_abs_m"] <= 0.5


@pytest.mark.parametrize("name", ["mt_adams.toml", "mt_adams_climb.toml"])
def test_20_kts(name):
    result = flight(name, 20.0)
    assert result.status is RunStatus.REACHED_GOAL, result.message
    assert result.summary["agl_error_max_abs_m"] <= 1.5


def test_30_kts_on_a_gentle_section():
    result = flight("mt_adams_gentle.toml", 30.0)
    assert result.status is RunStatus.REACHED_GOAL, result.message
    assert result.summary["min_clearance_m"] > 0.0
