"""Map ≠ truth in the closed loop (issue 13): the truth decides collisions and metrics, the LIDAR's fused map
keeps the vehicle clear of terrain the map has 10 m too low, and today's flights do not change."""

from __future__ import annotations

import json

import numpy as np
import pytest
from click.testing import CliRunner
from matplotlib.figure import Figure

from noe.cli import cli
from noe.cli.fly import demo_scenario_path
from noe.control import MPCConfig
from noe.errors import ConfigError
from noe.guidance.reference import RouteLineReference
from noe.mission import fly as fly_prepared
from noe.mission import lidar_truth_setup, prepare_flight, sensed_map
from noe.plots.flight import altitude_profile
from noe.scenario import load_scenario, scenario_from_dict, with_overrides
from noe.sim import Route, RunResult, run_closed_loop
from noe.sim.closed_loop import TruthSetup
from noe.terrain.truth import LocalGrid

GRID = LocalGrid(-300.0, -300.0, 25.0, (73, 25))  # n −300 … 1500 m, e −300 … 300 m


def ramp_world():
    """Truth: level at 100 m, then a 0.12 ramp from n = 200 m; the map: the truth 10 m too low past n ≈ 300 m."""
    n, _ = GRID.mesh()
    truth_h = 100.0 + 0.12 * np.clip(n - 200.0, 0.0, 1000.0)
    low = 10.0 / (1.0 + np.exp(-(n - 300.0) / 30.0))  # 0 → 10 m over ~200 m
    return GRID.surface(truth_h, description="ramp truth"), GRID.surface(truth_h - low, description="map, 10 m low")


ROUTE = Route((0.0, 0.0), (1200.0, 0.0), speed_mps=10.0, agl_m=6.0)


def test_map_only_flight_hits_the_truth_the_map_has_too_low():
    truth, the_map = ramp_world()
    r = run_closed_loop(the_map, ROUTE, MPCConfig(), truth=TruthSetup(truth, map=the_map), supervise=True)
    assert r.status.value == "ground_collision"
    t = r.summary["truth"]
    assert t["min_truth_clearance_m"] < 0
    assert t["map_error_max_abs_under_track_m"] > 5.0 and t["lidar_points_fused"] == 0
    # The recorder's terrain column is the truth, not the map.
    np.testing.assert_allclose(r.terrain, truth.elevation(r.x[:, 9], r.x[:, 10]), atol=1e-9)


def test_lidar_and_fused_map_keep_clearance_over_the_same_truth(tmp_path):
    truth, the_map = ramp_world()
    fused, floor, _ = sensed_map(truth, the_map, 10.0, 300.0, 25.0)
    ref = RouteLineReference(fused, ROUTE.start_ne, ROUTE.goal_ne, ROUTE.speed_mps, ROUTE.agl_m)
    r = run_closed_loop(the_map, ROUTE, MPCConfig(), reference=ref, supervise=True,
                        truth=lidar_truth_setup(truth, the_map, fused, floor))
    assert r.status.ok, r.message
    t = r.summary["truth"]
    assert t["min_truth_clearance_m"] >= 3.0
    assert t["lidar_points_fused"] > 10_000 and t["fused_nodes_seen"] > 100
    assert t["fused_rms_vs_truth_under_track_seen_m"] < 0.5  # the map there is 10 m off
    assert t["map_rms_vs_truth_under_track_seen_m"] > 5.0
    assert t["agl_error_vs_truth_mean_abs_m"] < 1.0 < t["agl_error_vs_map_mean_abs_m"]
    # The map and the fused map under the vehicle are recorded: the map as carried, the fused map as it stood.
    n, e = r.x[:, 9], r.x[:, 10]
    np.testing.assert_allclose(r.map_terrain, the_map.elevation(n, e), atol=1e-9)
    late = n > 400.0  # the map 10 m low here, and the LIDAR has seen the ground under the vehicle long before
    assert np.max(np.abs(r.map_terrain[late] - r.terrain[late])) > 9.0
    assert np.max(np.abs(r.fused_terrain[late] - r.terrain[late])) < 1.0
    # The floor in force is recorded over seen cells (the fused map there: no margin by default), NaN where the
    # floor over unseen cells is dropped (SeenFloor) — never the dropped floor 1000 m down.
    seen = np.isfinite(r.floor)
    assert seen[late].all() and np.all(r.floor[seen] > r.terrain[seen] - 5.0)
    np.testing.assert_allclose(r.floor[late], r.fused_terrain[late], atol=1e-6)
    # Saved as trajectory columns, read back; the altitude profile draws both lines.
    back = RunResult.load(r.save(tmp_path / "run"))
    np.testing.assert_allclose(back.map_terrain, r.map_terrain, rtol=1e-8)
    np.testing.assert_allclose(back.fused_terrain, r.fused_terrain, rtol=1e-8)
    ax = Figure().subplots()
    altitude_profile(ax, back)
    gids = {line.get_gid() for line in ax.get_lines()}
    assert {"map_terrain", "fused_terrain"} <= gids


def test_map_error_flight_records_truth_metrics_and_settings():
    sc = with_overrides(load_scenario(demo_scenario_path()), terrain={"map_error": "srtm"}, sim={"time_limit_s": 8.0},
                        world={"seed": 3})
    p = prepare_flight(sc)
    assert p.truth is not None and p.truth.lidar is None
    assert p.settings["truth"]["map_error"] == "srtm" and p.settings["truth"]["seed"] == 3
    r = fly_prepared(p)
    t = r.summary["truth"]
    assert t["map_error_rms_under_track_m"] > 0.5
    diff = r.terrain - p.terrain.elevation(r.x[:, 9], r.x[:, 10])
    assert t["map_error_rms_under_track_m"] == pytest.approx(float(np.sqrt(np.mean(diff ** 2))), rel=1e-9)
    # The same seed draws the same truth; another seed another.
    again = prepare_flight(sc).truth.terrain
    other = prepare_flight(with_overrides(sc, world={"seed": 4})).truth.terrain
    assert np.array_equal(again.node_elevation, p.truth.terrain.node_elevation)
    assert not np.array_equal(other.node_elevation, p.truth.terrain.node_elevation)


def test_default_flight_has_no_truth_path():
    sc = load_scenario(demo_scenario_path())
    assert not sc.terrain.has_truth
    p = prepare_flight(with_overrides(sc, sim={"time_limit_s": 2.0}))
    assert p.truth is None and "truth" not in p.settings
    assert "truth" not in fly_prepared(p).summary


@pytest.mark.parametrize("terrain, match", [
    ({"map_error": "dted2"}, r"\[terrain\] map_error \(--map-error\) must be one of"),
    ({"map_reduce": 0}, r"\[terrain\] map_reduce = 0 is out of range"),
    ({"floor_sigma_k": 9.0}, r"floor_sigma_k = 9 is out of range"),
    ({"lidar": "yes"}, r"\[terrain\] lidar must be true or false"),
    ({"map_error": "dted0", "map_reduce": 10}, "the truth terrain is given twice"),
    ({"truth_dem": 3}, r"\[terrain\] truth_dem must be the path of a DEM file"),
])
def test_bad_truth_settings_are_refused_with_the_key(terrain, match):
    doc = {"terrain": terrain, "route": {"start": [36.2894, -84.2291], "goal": [36.3128, -84.2124]}}
    with pytest.raises(ConfigError, match=match):
        prepare_flight(scenario_from_dict(doc))


def test_a_mission_flies_over_the_truth_with_one_fused_map_for_all_its_legs(tmp_path):
    """Two legs (a 45° corner) on the demo terrain with a DTED0-class map error and the LIDAR: the truth
    decides, and the second leg keeps the fused map (and the LIDAR stream) of the first."""
    doc = {"terrain": {"dem": ["embedded:jacksboro"], "map_error": "dted0", "lidar": True},
           "world": {"seed": 3},
           "route": {"speed_kts": 20.0, "waypoint": [{"lat": 36.2894, "lon": -84.2291},
                                                     {"lat": 36.2919, "lon": -84.2260},
                                                     {"lat": 36.2955, "lon": -84.2260}]}}
    p = prepare_flight(scenario_from_dict(doc))
    assert len(p.legs) == 2 and p.truth is not None and p.truth.lidar is not None
    assert p.settings["truth"]["map_error"] == "dted0"
    assert all(leg.reference.terrain is p.truth.fused for leg in p.legs)  # the legs plan on the fused map
    r = fly_prepared(p)
    assert r.status.ok, r.message
    assert [leg["status"] for leg in r.summary["legs"]] == ["reached_goal", "reached_goal"]
    t = r.summary["truth"]
    assert t["min_truth_clearance_m"] == pytest.approx(r.summary["min_clearance_m"]) and t["min_truth_clearance_m"] > 3
    np.testing.assert_allclose(r.terrain, p.truth.terrain.elevation(r.x[:, 9], r.x[:, 10]), atol=1e-9)
    np.testing.assert_allclose(r.map_terrain, p.terrain.elevation(r.x[:, 9], r.x[:, 10]), atol=1e-9)
    assert r.fused_terrain.shape == r.t.shape
    # One scan per 0.1 s over the whole mission, less the ≤ 4 a leg takes after its last MPC update: the fused
    # map was not reset at the corner (the second leg alone would have fused fewer than its own duration's).
    second = r.summary["legs"][1]
    assert r.t[-1] / 0.1 - 4 * 2 <= t["lidar_scans"] <= r.t[-1] / 0.1 + 2
    assert t["lidar_scans"] > (second["end_time_s"] - second["start_time_s"]) / 0.1 + 50
    assert t["agl_error_vs_truth_mean_abs_m"] < 1.0 < t["agl_error_vs_map_mean_abs_m"]
    assert t["update_ms_median"] > t["fusion_ms_median"] > 0


def test_cli_refusals_exit_2_and_write_nothing(tmp_path):
    runner = CliRunner()
    out = tmp_path / "run"
    for args, text in ((["--map-error", "bogus"], "--map-error"), (["--truth-dem", str(tmp_path / "no.dt1")],
                                                                   "--truth-dem file")):
        res = runner.invoke(cli, ["fly", "--out", str(out), "--quiet", "--no-plots", *args])
        assert res.exit_code == 2, res.output
        assert text in res.output
        assert not out.exists()


def test_cli_flies_with_map_error_and_lidar(tmp_path):
    out = tmp_path / "run"
    scenario = tmp_path / "short.toml"
    scenario.write_text('[terrain]\ndem = ["embedded:jacksboro"]\n[route]\nstart = { lat = 36.2894, lon = -84.2291 }\n'
                        'goal = { lat = 36.2930, lon = -84.2265 }\nspeed_kts = 20.0\n[sim]\ntime_limit_s = 10.0\n')
    res = CliRunner().invoke(cli, ["fly", str(scenario), "--out", str(out), "--quiet", "--no-plots",
                                   "--map-error", "srtm", "--lidar", "--seed", "2"])
    assert res.exit_code in (0, 1), res.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["truth"]["map_error"] == "srtm" and summary["settings"]["truth"]["lidar"] is True
    assert summary["truth"]["lidar_points_fused"] > 0 and summary["truth"]["lidar"] is True


def test_truth_dem_path_builds_the_truth_from_that_file():
    sc = with_overrides(load_scenario(demo_scenario_path()), terrain={"truth_dem": "embedded:jacksboro"},
                        sim={"time_limit_s": 3.0})
    p = prepare_flight(sc)
    assert p.settings["truth"]["truth_dem"] == "embedded:jacksboro" and p.settings["truth"]["prior_sigma_m"] > 19
    np.testing.assert_array_equal(p.truth.terrain.node_elevation, p.terrain.node_elevation)  # the same DEM
    assert fly_prepared(p).summary["truth"]["map_error_rms_under_track_m"] == 0.0
