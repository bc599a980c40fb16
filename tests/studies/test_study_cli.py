"""``noe study``: bad options are one 'error:' line and exit 2, before any folder is made; the
command list of ``noe --help`` shows whole descriptions."""

import pytest
from click.testing import CliRunner

from noe.cli import cli


@pytest.mark.parametrize("workers", ["-3", "0"])
def test_study_refuses_a_worker_count_below_one(tmp_path, refused, workers):
    out = tmp_path / "report"
    result = CliRunner().invoke(cli, ["study", "weights", "--workers", workers, "--out", str(out)])
    refused(result, out, "--workers", workers)


def test_noe_help_lists_study_whole():
    listing = CliRunner().invoke(cli, ["--help"]).output.split("Commands:")[1]
    line = next(ln for ln in listing.splitlines() if ln.strip().startswith("study "))
    assert not line.rstrip().endswith("..."), line
