"""``noe fly --world/--seed`` and ``[world]``: the preset is flown and recorded, calm is today's flight, and
``--export``/``--report`` write their files into the run folder (checked by their own tests elsewhere)."""

import json

import numpy as np
import pytest

from noe.sim.result import EST_COLUMNS, RunResult

SHORT = ("--start", "36.2894,-84.2291", "--goal", "36.2930,-84.2265")  # the demo DEM, ~440 m


@pytest.mark.slow
def test_light_world_flies_and_records_estimate_and_world(fly_cli):
    result, out = fly_cli(*SHORT, "--world", "light", "--seed", "3", "--export", "geojson", "--export", "parquet")
    assert result.exit_code in (0, 1), result.output
    summary = json.loads((out / "summary.json").read_text())
    assert summary["settings"]["world"]["preset"] == "light" and summary["settings"]["world"]["seed"] == 3
    assert summary["estimation"]["mode"] == "estimated" and summary["estimation"]["position_m"] > 0
    run = RunResult.load(out)
    assert run.x_est is not None and np.any(run.x_est != run.x)
    assert (out / "navigation.csv").exists()
    assert (out / "track.geojson").exists() and (out / "trajectory.parquet").exists()
    header = (out / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[-12:] == EST_COLUMNS


def test_calm_world_is_the_flight_without_a_world(fly_cli, tmp_path):
    plain, out = fly_cli(*SHORT)
    assert plain.exit_code == 0, plain.output
    x_plain = RunResult.load(out).x
    calm, out = fly_cli(*SHORT, "--world", "calm", "--seed", "9")
    assert calm.exit_code == 0, calm.output
    run = RunResult.load(out)
    np.testing.assert_array_equal(run.x, x_plain)
    assert run.x_est is None and not (out / "navigation.csv").exists()
    assert "estimation" not in json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("args, fragment", [
    (("--world", "stormy"), "stormy"),
    (("--seed", "-1"), "[world] seed"),
])
def test_bad_world_flags_are_refused(fly_cli, refused, args, fragment):
    result, out = fly_cli(*SHORT, *args)
    refused(result, out, fragment)


@pytest.mark.parametrize("world_lines, fragments", [
    ('gnss_outages = [[70, 60]]', ("gnss_outages", "start < end")),
    ('truth_start = "sideways"', ("[world] truth_start", "own_trim")),
])
def test_bad_world_table_is_refused(tmp_path, fly_cli, refused, world_lines, fragments):
    f = tmp_path / "w.toml"
    f.write_text('[route]\nstart = [36.2894, -84.2291]\ngoal = [36.2930, -84.2265]\n[terrain]\n'
                 f'dem = "embedded:jacksboro"\n[world]\npreset = "moderate"\n{world_lines}\n')
    result, out = fly_cli(str(f))
    refused(result, out, *fragments)
