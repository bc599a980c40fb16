"""The obstacle example scenario flies (DTED0 Mt. Adams, embedded in the package), and a
two-seed smoke version of the study's campaign keeps its margins."""

from __future__ import annotations

from pathlib import Path

import pytest

from noe.mission import fly, prepare_flight
from noe.scenario import load_scenario
from noe.sim import RunStatus

REPO = Path(__file__).resolve().parents[2]


def test_mt_adams_obstacle_example():
    scenario = load_scenario(REPO / "scenarios" / "mt_adams_obstacles.toml")
    assert scenario.terrain.dem == ("embedded:mt_adams",)  # flies in any clone
    prepared = prepare_flight(scenario)
    assert len(prepared.obstacles.world.wires) == 1 and len(prepared.obstacles.world.cylinders) == 4
    result = fly(prepared)
    s = result.summary
    assert result.status is RunStatus.REACHED_GOAL, result.message
    assert s["min_wire_clearance_m"] >= 5.0 and s["min_cylinder_clearance_m"] >= 5.0 - 0.05
    assert s["obstacles_sensed"] >= 3  # the line and both trees; the pylons 400 m aside may stay unseen


@pytest.mark.parametrize("seed", [0, 1])
def test_campaign_smoke(seed):
    from noe.studies.obstacles import fly_job

    r = fly_job({"key": f"smoke-{seed}", "leg": "ABC"[seed], "speed_kts": 10, "seed": seed, "method": "bounds"})
    assert r["status"] == "reached_goal", r["message"]
    assert r["obstacle_count"] == 8
    assert r["min_obstacle_clearance_m"] >= 5.0 - 0.05
