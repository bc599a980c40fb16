"""Every markdown table the project writes or commits renders as a table with one column count.

A table is checked through markdown-it-py's GFM table rule (what GitHub and
most viewers implement): every source line of a parsed table (header,
delimiter, rows) must split into the header's number of cells, and a line
that looks like a table row (starts and ends with ``|``) outside any parsed
table fails — that is a table the parser rejected (e.g. a header whose ``|``
inside a cell was not escaped, so it has more cells than the delimiter row).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from markdown_it import MarkdownIt
from markdown_it.rules_block.table import escapedSplit

from noe.studies.common import md_table

REPO = Path(__file__).resolve().parents[1]
COMMITTED = sorted((REPO / "reports" / "thesis").rglob("*.md")) + [REPO / "README.md"]


def _cells(line: str, delimiter: bool = False) -> list[str]:
    """The cells of one table source line, split as markdown-it's table rule splits them
    (the delimiter row on every ``|``, the others on unescaped ones; an empty first or last piece
    is the enclosing pipe's)."""
    s = line.strip()
    cells = s.split("|") if delimiter else escapedSplit(s)
    if cells and cells[0].strip() == "":
        cells.pop(0)
    if cells and cells[-1].strip() == "":
        cells.pop()
    return cells


def table_problems(text: str) -> list[str]:
    """What is wrong with the tables in ``text`` (empty: every table is well formed)."""
    md = MarkdownIt("commonmark").enable("table")
    tokens = md.parse(text)
    lines = text.splitlines()
    problems, in_table, in_code = [], set(), set()
    for tok in tokens:
        if tok.map is None:
            continue
        lo, hi = tok.map
        if tok.type == "table_open":
            in_table.update(range(lo, hi))
            header = _cells(lines[lo])
            for i in range(lo, hi):
                n = len(_cells(lines[i], delimiter=i == lo + 1))
                if n != len(header):
                    problems.append(f"line {i + 1}: {n} cells under a {len(header)}-cell header: {lines[i]!r}")
        elif tok.type in ("fence", "code_block", "html_block"):
            in_code.update(range(lo, hi))
    for i, line in enumerate(lines):
        s = line.strip()
        if i not in in_table and i not in in_code and len(s) > 1 and s.startswith("|") and s.endswith("|"):
            problems.append(f"line {i + 1}: looks like a table row but is not part of a table: {line!r}")
    return problems


def test_the_checker_catches_unescaped_pipes_and_ragged_rows():
    good = "| a | b |\n|---|---|\n| 1 | 2 |\n"
    assert table_problems(good) == []
    assert table_problems("| max |z| m | b |\n|---|---|\n| 1 | 2 |\n")  # header has 3 cells: no table
    assert table_problems("| a | b |\n|---|---|\n| 1 | 2 | 3 |\n")  # extra cell silently dropped
    assert table_problems("| a | b |\n|---|---|\n| 1 |\n")  # missing cell silently padded
    assert table_problems("```\n| a | b |\n```\n") == []  # code is not a table


@pytest.mark.parametrize("path", COMMITTED, ids=lambda p: str(p.relative_to(REPO)))
def test_committed_markdown_tables_are_well_formed(path):
    assert table_problems(path.read_text()) == []


AWKWARD = [
    ["max |z err| m", "a|b", "||", "ends with \\", "new\nline", "", "–"],
    [1.0, math.nan, "x | y", "|", "\\|", "", 0],
]


def test_md_table_escapes_pipes_and_keeps_one_column_count():
    text = md_table(AWKWARD[0], AWKWARD[1:])
    assert table_problems(text) == []
    md = MarkdownIt("commonmark").enable("table")
    tokens = md.parse(text)
    assert [t.type for t in tokens].count("table_open") == 1
    heads = [tokens[i + 1].content for i, t in enumerate(tokens) if t.type == "th_open"]
    cells = [tokens[i + 1].content if tokens[i + 1].type == "inline" else "" for i, t in enumerate(tokens)
             if t.type == "td_open"]
    assert len(heads) == len(cells) == len(AWKWARD[0])
    # the pipes survive as text: rendered, each header reads as written (newlines become spaces)
    html = md.render(text)
    assert "max |z err| m" in html and "a|b" in html and "x | y" in html


def test_md_table_refuses_rows_of_another_length():
    with pytest.raises(ValueError, match="cells"):
        md_table(["a", "b"], [[1, 2, 3]])


def test_bench_markdown_tables_are_well_formed():
    """``noe bench --markdown`` (the README's Performance tables) from the committed run, with a solver
    and a peer that could not run for a reason holding a ``|``."""
    import json

    from noe.bench import markdown

    fig = json.loads((REPO / "benchmarks" / "results" / "noe_bench_mt_adams.json").read_text())
    fig["solvers"]["basis"].append({"solver": "qp|x", "error": "cannot import name 'a|b'"})
    fig["peers"]["other"] = {"error": "ValueError: shape (1|2) mismatch"}
    text = markdown(fig)
    assert table_problems(text) == []
    md = MarkdownIt("commonmark").enable("table")
    assert [t.type for t in md.parse(text)].count("table_open") == 5
    assert "cannot import name 'a|b'" in md.render(text)
