"""`noe fly` never loses a user's file, never ends in a traceback, and refuses unbounded or wrong settings."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from noe.cli import cli
from noe.cli.fly import build_scenario

DEMO_START, DEMO_GOAL = "36.2894,-84.2291", "36.3128,-84.2124"
SHORT_GOAL = "36.2925,-84.2267"  # a 400 m leg of the demo


def invoke(*args):
    return CliRunner().invoke(cli, ["fly", *args, "--quiet"])


def snapshot(path):
    return sorted((str(p.relative_to(path)), p.read_bytes() if p.is_file() else None) for p in path.rglob("*"))


def one_error_line(result, code=2):
    assert result.exit_code == code, result.output
    assert "Traceback" not in result.output
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1, result.output
    return lines[0]


@pytest.fixture
def user_folder(tmp_path):
    d = tmp_path / "thesis"
    d.mkdir()
    (d / "thesis.tex").write_text("\\documentclass{article}")
    (d / "chapters").mkdir()
    (d / "chapters" / "one.tex").write_text("x")
    return d


def test_out_on_a_folder_of_user_files_is_refused_untouched(tmp_path, user_folder):
    before = snapshot(user_folder)
    line = one_error_line(invoke("--out", str(user_folder), "--no-plots"))
    assert line.startswith("error: ") and "not a noe run" in line and "--force" in line
    assert snapshot(user_folder) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis"]


def test_out_dot_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "data.csv").write_text("1,2\n")
    line = one_error_line(invoke("--out", ".", "--no-plots"))
    assert "current folder" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.csv"]  # no hidden ..old.* folders


def test_out_holding_the_input_dem_is_refused_even_with_force(tmp_path):
    from noe.terrain import demo_dem_path

    d = tmp_path / "dem"
    d.mkdir()
    dem = d / "jacksboro.npz"
    dem.write_bytes(demo_dem_path().read_bytes())
    line = one_error_line(invoke("--dem", str(dem), "--start", DEMO_START, "--goal", SHORT_GOAL, "--out", str(d),
                                 "--force", "--no-plots"))
    assert "holds an input of this flight" in line and dem.exists()


def test_unwritable_out_is_refused_before_flying(tmp_path, monkeypatch):
    import noe.mission

    blocker = tmp_path / "file"
    blocker.write_text("x")
    monkeypatch.setattr(noe.mission, "fly", lambda *a, **k: pytest.fail("flew before checking --out"))
    line = one_error_line(invoke("--out", str(blocker / "run"), "--no-plots"))
    assert "cannot be written" in line


@pytest.fixture
def earlier_run(tmp_path):
    """A real earlier run of the short demo leg (with plots), to be protected or replaced."""
    out = tmp_path / "run"
    result = invoke("--start", DEMO_START, "--goal", SHORT_GOAL, "--out", str(out))
    assert result.exit_code == 0, result.output
    assert json.loads((out / "summary.json").read_text())["format"] == "noe-run/1"
    assert any(p.suffix == ".png" for p in out.iterdir())
    return out


@pytest.mark.parametrize("failure, code, text", [
    (KeyboardInterrupt, 130, "interrupted"),
    (RuntimeError("boom"), 3, "internal error: RuntimeError: boom"),
])
def test_an_interrupt_or_crash_during_the_plots_leaves_the_earlier_run_whole(earlier_run, monkeypatch, failure,
                                                                             code, text):
    import noe.plots

    before = snapshot(earlier_run)

    def broken(*args, **kwargs):
        raise failure

    monkeypatch.setattr(noe.plots, "save_flight_figures", broken)
    result = invoke("--start", DEMO_START, "--goal", SHORT_GOAL, "--out", str(earlier_run))
    line = one_error_line(result, code)
    assert text in line
    assert snapshot(earlier_run) == before
    assert sorted(p.name for p in earlier_run.parent.iterdir()) == ["run"]  # no staging, no lock left


def test_an_earlier_run_is_replaced(earlier_run):
    result = invoke("--start", DEMO_START, "--goal", SHORT_GOAL, "--out", str(earlier_run), "--no-plots")
    assert result.exit_code == 0, result.output
    assert not any(p.suffix == ".png" for p in earlier_run.iterdir())  # the new run, whole
    assert sorted(p.name for p in earlier_run.parent.iterdir()) == ["run"]


def test_own_route_flags_do_not_inherit_the_demo():
    demo = build_scenario(None)
    own = build_scenario(None, start=DEMO_START, goal=DEMO_GOAL)
    assert demo.name == "demo" and demo.route.speed_kts == 20.0
    assert own.name == "flight" and own.route.speed_kts == 10.0 and own.source is None


@pytest.mark.parametrize("toml, fragments", [
    ('[mpc]\ncost_form = "banana"\n', ("[mpc] cost_form", "'deviation'", "'banana'")),
    ('[mpc]\nfloor_form = "x"\n', ("[mpc] floor_form", "'predicted'")),
    ("[sim]\ntime_limit_s = -5\n", ("[sim] time_limit_s", "out of range")),
    ("[sim]\ncontrol_rate_hz = 100000\n", ("[sim] control_rate_hz", "out of range [5, 200] Hz")),
    ("[mpc]\nhorizon_s = 1000\n", ("[mpc] horizon_s (--horizon-s)", "out of range")),
    ("[terrain]\nmargin_m = -1000\n", ("[terrain] margin_m (--margin-m)", "-1000")),
    ("[terrain]\nspacing_m = 0.01\n", ("[terrain] spacing_m", "1/spacing²")),
    ("[obstacles]\nrandom_count = 100000\n", ("[obstacles] random_count", "[0, 2000]")),
    ("[sim]\ncontrol_rate_hz = 200.0\n[mpc]\nupdate_period_s = 0.5\nhorizon_s = 20.0\n",
     ("4000 prediction steps",)),
    ('[obstacles]\nlateral = "bounds"\navoid = "bounds"\n', ("both avoid and its alias lateral",)),
])
def test_bad_settings_are_refused_by_name(tmp_path, toml, fragments):
    f = tmp_path / "s.toml"
    f.write_text('[route]\nstart = { lat = 36.2894, lon = -84.2291 }\ngoal = { lat = 36.2925, lon = -84.2267 }\n'
                 + toml)
    out = tmp_path / "out"
    line = one_error_line(invoke(str(f), "--out", str(out), "--no-plots"))
    for fragment in fragments:
        assert fragment in line, line
    assert not out.exists()


def test_a_latitude_given_as_a_string_is_refused(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text('[route]\nstart = { lat = "36.2894", lon = -84.2291 }\ngoal = { lat = 36.2925, lon = -84.2267 }\n')
    line = one_error_line(invoke(str(f), "--out", str(tmp_path / "out"), "--no-plots"))
    assert "[route] start must hold numbers" in line


def test_the_old_key_name_lateral_is_an_alias_of_avoid():
    from noe.scenario import scenario_from_dict

    assert scenario_from_dict({"obstacles": {"lateral": "waypoint"}}).obstacles.avoid == "waypoint"


def test_a_start_exactly_on_the_tile_edge_gets_a_sentence(tmp_path):
    from noe.terrain import demo_dem_path, read_dem

    west, south, east, north = read_dem([str(demo_dem_path())]).bounds_lonlat
    line = one_error_line(invoke("--start", f"{south},{0.5 * (west + east)}", "--goal", DEMO_GOAL,
                                 "--out", str(tmp_path / "out"), "--no-plots"))
    assert "start point" in line and "edge of the terrain" in line and "(-" not in line.split("terrain")[-1]


def test_a_binary_scenario_file_and_an_update_period_off_the_control_grid_are_refused(tmp_path):
    binary = tmp_path / "s.toml"
    binary.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    assert "is not a text file" in one_error_line(invoke(str(binary), "--out", str(tmp_path / "a"), "--no-plots"))
    odd = tmp_path / "odd.toml"
    odd.write_text('[route]\nstart = { lat = 36.2894, lon = -84.2291 }\ngoal = { lat = 36.2925, lon = -84.2267 }\n'
                   "[mpc]\nupdate_period_s = 0.33\n")
    assert "whole number (≥ 1) of control periods" in one_error_line(invoke(str(odd), "--out", str(tmp_path / "b"),
                                                                            "--no-plots"))


def test_a_log_gets_a_progress_line_every_tenth_of_the_route(tmp_path):
    """CliRunner's stderr is not a terminal: the flight prints periodic one-line progress instead of a bar."""
    result = CliRunner().invoke(cli, ["fly", "--start", DEMO_START, "--goal", SHORT_GOAL, "--out",
                                      str(tmp_path / "run"), "--no-plots"])
    assert result.exit_code == 0, result.output
    lines = [line for line in result.output.splitlines() if line.startswith("flying: ")]
    assert 5 <= len(lines) <= 10 and "% of the route" in lines[0] and "s to go" in lines[0], lines
    shares = [int(line.split("flying: ")[1].split("%")[0]) for line in lines]
    assert shares == sorted(shares) and shares[-1] >= 90
