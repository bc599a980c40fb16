"""Each study in quick mode writes its markdown, CSV tables and PNG figures; the report assembles them;
the repeating bases' single-iteration cost approaches the standard-MPC optimum."""

import math

import numpy as np
import pytest

from noe.studies.report import write_report


@pytest.mark.parametrize("name", ["bases", "horizon", "tfta", "weights", "sections"])
def test_study_quick_mode_writes_its_section(name, tmp_path):
    import importlib

    module = importlib.import_module(f"noe.studies.{name}")
    md = module.run(tmp_path / name, workers=1, quick=True)
    text = md.read_text()
    assert text.startswith("## ")
    for link in __import__("re").findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (md.parent / link).is_file(), link
    assert list(md.parent.glob("*.csv")), "no CSV table written"
    # the report links resolve from the report's folder
    report = write_report(tmp_path, [md])
    for link in __import__("re").findall(r"!\[[^\]]*\]\(([^)]+)\)", report.read_text()):
        assert (tmp_path / link).is_file(), link


def test_repeating_bases_approach_the_standard_optimum():
    """One unconstrained iteration: J*(n) of box/overlap-box ≥ J*_standard, decreasing along nested
    refinements (n = 1, 3, 67 divide N_P = 201, so those box partitions nest) and equal to it at n = N_P."""
    from noe.studies.bases import single_iteration_costs

    counts = [1, 3, 67, 201]
    r = single_iteration_costs(counts, families=("box", "tent", "overlap-box"))
    J = r["J_std"]
    box = np.array(r["costs"]["box"])
    assert np.all(box >= J * (1 - 1e-9))
    assert np.all(np.diff(box) < 0), box
    assert box[-1] == pytest.approx(J, rel=1e-6)
    for fam in ("tent", "overlap-box"):
        c = np.array(r["costs"][fam])
        assert np.all(c >= J * (1 - 1e-9)) and c[-2] < c[0], (fam, c)
    assert not any(math.isnan(v) for v in box)
