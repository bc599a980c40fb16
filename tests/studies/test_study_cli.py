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
    short = cli.commands["study"].get_short_help_str(limit=200)
    assert not short.endswith("...") and len(short) <= 65, short
    listing = CliRunner().invoke(cli, ["--help"], terminal_width=80).output.split("Commands:")[1]
    assert short in listing
