"""``noe study NAME``: regenerate one of the thesis' studies (or ``all``) into a report folder."""

from __future__ import annotations

from pathlib import Path

import click

from noe.errors import ConfigError
from noe.studies import EXTRA_STUDIES, STUDIES, load_study
from noe.studies.sweep import default_workers


@click.command(short_help="Regenerate a thesis study (or all) as CSV, PNG and markdown.")
@click.argument("name", type=click.Choice([*STUDIES, *EXTRA_STUDIES, "all"]))
@click.option("--out", "out_dir", type=click.Path(file_okay=False), default="reports/thesis", show_default=True,
              help="Folder for tables, figures and the markdown report.")
@click.option("--workers", type=int, default=None, help="Parallel flights (default: the local cores).")
@click.option("--quick", is_flag=True, help="A reduced sweep (smoke test), not the full study.")
def study(name, out_dir, workers, quick):
    """Run study NAME and write CSV, PNG and a markdown section with the thesis' values beside ours."""
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {workers}")
    out = Path(out_dir)
    workers = workers or default_workers()
    names = STUDIES if name == "all" else (name,)
    modules = [load_study(n) for n in names]  # unknown / missing studies fail before any work
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    for n, module in zip(names, modules):
        click.echo(f"study {n}: {module.TITLE}", err=True)
        sections.append(module.run(out / n, workers=workers, quick=quick))
    if name == "all":
        from noe.studies.report import write_report

        path = write_report(out, sections)
        click.echo(f"report: {path}")
    else:
        click.echo(f"section: {sections[0]}")
