"""`noe fly` on bad input: a one-line message naming the problem, exit 2, no output folder."""

from __future__ import annotations

import json

import pytest

DEMO_START, DEMO_GOAL = "36.2894,-84.2291", "36.3128,-84.2124"




@pytest.mark.parametrize(
    "args, fragments",
    [
        (["--start", "10.0,10.0", "--goal", DEMO_GOAL], ("start", "off the terrain")),
        (["--start", DEMO_START, "--goal", "36.9,-84.2"], ("goal", "off the terrain")),
        (["--start", DEMO_START], ("start and a goal",)),  # own route flags do not inherit the demo's goal
        (["--start", DEMO_START, "--goal", DEMO_START], ("same point",)),
        (["--speed-kts", "0"], ("nominal speed",)),
        (["--speed-kts", "-3"], ("nominal speed",)),
        (["--speed-kts", "900"], ("nominal speed",)),
        (["--solver", "sqopt"], ("unknown QP solver", "daqp")),
        (["--basis", "wavelet:5"], ("unknown basis family",)),
        (["--basis", "laguerre:x"], ("--basis",)),
        (["--basis", "box:500"], ("between 1 and",)),
        (["--start", "36.2", "--goal", DEMO_GOAL], ("LAT,LON",)),
        (["--dem", "/nonexistent/n46.dt0"], ("/nonexistent/n46.dt0",)),
    ],
)
def test_bad_flags_are_refused(tmp_path, args, fragments, fly_cli, refused):
    refused(*fly_cli(*args), *fragments)


def test_malformed_toml(tmp_path, fly_cli, refused):
    f = tmp_path / "bad.toml"
    f.write_text("[route\n")
    refused(*fly_cli(str(f)), "not valid TOML")


def test_unknown_key(tmp_path, fly_cli, refused):
    f = tmp_path / "typo.toml"
    f.write_text('[terrain]\ndem = ["embedded:jacksboro"]\n[route]\nspeed_knots = 10\n')
    refused(*fly_cli(str(f)), "unknown key", "speed_knots")


def test_missing_route_points(tmp_path, fly_cli, refused):
    f = tmp_path / "noroute.toml"
    f.write_text('[terrain]\ndem = ["embedded:jacksboro"]\n')
    refused(*fly_cli(str(f)), "start and a goal")


@pytest.mark.slow
def test_short_demo_flight_writes_results_and_reloads(tmp_path, fly_cli):
    """A 400 m leg of the demo at 20 kts: exit 0, files present, summary keys and values sane."""
    from noe.sim import RunResult

    result, out = fly_cli("--start", DEMO_START, "--goal", "36.2925,-84.2267")
    assert result.exit_code == 0, result.output
    summary = json.loads((out / "summary.json").read_text())
    for key in ("status", "reached_goal", "sim_time_s", "distance_flown_m", "mean_ground_speed_mps",
                "agl_error_mean_abs_m", "agl_error_max_abs_m", "min_clearance_m",
                "cross_track_error_mean_abs_m", "mpc_iterations", "mpc_iteration_ms", "qp_ms", "settings"):
        assert key in summary
    assert summary["status"] == "reached_goal" and summary["reached_goal"] is True
    for key in ("median", "p95", "max"):
        assert summary["mpc_iteration_ms"][key] > 0 and summary["qp_ms"][key] > 0
    assert summary["settings"]["speed_kts"] == 10.0 and summary["settings"]["basis"] == "laguerre"
    assert summary["settings"]["scenario"] == "flight"  # own route flags: schema defaults, not the demo's
    assert abs(summary["mean_ground_speed_mps"] - 5.14) < 0.3
    loaded = RunResult.load(out)
    assert loaded.status.value == "reached_goal" and len(loaded.t) == len(loaded.x)
    assert loaded.summary["agl_error_max_abs_m"] == pytest.approx(summary["agl_error_max_abs_m"])
