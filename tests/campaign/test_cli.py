"""``noe campaign``'s refusals: exit 2, one error line, nothing written."""

from __future__ import annotations

import pytest
from click.testing import CliRunner

from noe.cli import cli

SPEC = """
[campaign]
name = "cli"
[[vary.leg]]
start = { lat = 36.2894, lon = -84.2291 }
goal = { lat = 36.2909, lon = -84.2276 }
[vary.route]
speed_kts = [25.0, 40.0]
"""


@pytest.mark.parametrize("args, text, fragments", [
    (["--dask-workers", "2", "--scheduler", "tcp://h:8786"], SPEC, ["give one of them"]),
    (["--dask-workers", "0"], SPEC, ["--dask-workers must be at least 1"]),
    (["--timeout-s", "0"], SPEC, ["--timeout-s must be a positive"]),
    (["--scheduler", "localhost"], SPEC, ["tcp://HOST:8786"]),
    (["--only", "2"], SPEC, ["--only 2 is outside", "0…1"]),
    (["--keep-flights", "--force"], SPEC, ["--keep-flights keeps", "give one of them"]),
    ([], SPEC.replace("[25.0, 40.0]", "[25.0, 'fast']"), ["[vary.route] speed_kts", "number"]),
    ([], "[campaign\n", ["not valid TOML"]),
    ([], SPEC + "\n[vary.mpc]\nhorizon_s = [40.0]\n", ["[vary.mpc] horizon_s = 40", "out of range"]),
])
def test_bad_input_exit_2(tmp_path, refused, args, text, fragments):
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    out = tmp_path / "out"
    result = CliRunner().invoke(cli, ["campaign", str(spec), "--out", str(out), "--quiet", *args])
    refused(result, out, *fragments)


def test_missing_spec_and_a_folder_of_yours(tmp_path, refused):
    out = tmp_path / "out"
    result = CliRunner().invoke(cli, ["campaign", str(tmp_path / "none.toml"), "--out", str(out)])
    refused(result, out, "does not exist")
    spec = tmp_path / "spec.toml"
    spec.write_text(SPEC)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "data.csv").write_text("1,2\n")
    result = CliRunner().invoke(cli, ["campaign", str(spec), "--out", str(mine), "--force", "--quiet"])
    assert result.exit_code == 2 and "not a noe campaign" in result.output
    assert sorted(p.name for p in mine.iterdir()) == ["data.csv"]
