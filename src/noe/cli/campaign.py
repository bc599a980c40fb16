"""``noe campaign SPEC.toml``: fly a campaign on Dask into one Parquet table, a markdown and an HTML report."""

from __future__ import annotations

from pathlib import Path

import click

from noe.errors import ConfigError


@click.command(short_help="Fly a campaign of many flights (Dask), resumable, into a Parquet table and a report.")
@click.argument("spec_path", metavar="SPEC.toml", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", type=click.Path(), default=None,
              help="Campaign folder (default runs/campaigns/<name>); with --only, the flight's run folder "
                   "(default runs/<name>-<INDEX>).")
@click.option("--dask-workers", type=int, default=None,
              help="Start a local Dask cluster of N worker processes, one thread each (default: the local cores).")
@click.option("--scheduler", default=None, metavar="ADDR", help="Connect to a running Dask scheduler, tcp://HOST:8786.")
@click.option("--timeout-s", type=float, default=600.0, show_default=True,
              help="Wall time per flight; a flight past it is recorded with status timeout.")
@click.option("--only", "only", type=int, default=None, metavar="INDEX",
              help="Fly flight INDEX alone, here, into a run folder (reproduces that flight bit for bit).")
@click.option("--force", is_flag=True,
              help="Discard the flights of a campaign folder made by another spec (only noe's files; never "
                   "yours); with --only, replace the run folder as noe fly --force does.")
@click.option("--keep-flights", is_flag=True,
              help="Resume a campaign folder whose flights other noe flight code flew: keep them and fly the rest "
                   "with this code (both fingerprints recorded in campaign.json and the table).")
@click.option("--report-only", is_flag=True,
              help="Fly nothing: merge the finished flights of the campaign folder and write report.md and "
                   "report.html (e.g. of a campaign stopped part-way).")
@click.option("--quiet", is_flag=True, help="No progress output.")
def campaign(spec_path, out_dir, dask_workers, scheduler, timeout_s, only, force, keep_flights, report_only, quiet):
    """Fly every flight of SPEC.toml (docs/campaigns.md); a restart with the same command resumes."""
    from noe.campaign.spec import describe, load_spec

    if dask_workers is not None and scheduler is not None:
        raise ConfigError("--dask-workers starts a local cluster and --scheduler connects to one: give one of them")
    if dask_workers is not None and dask_workers < 1:
        raise ConfigError(f"--dask-workers must be at least 1, got {dask_workers}")
    if not timeout_s > 0:
        raise ConfigError(f"--timeout-s must be a positive number of seconds, got {timeout_s:g}")
    spec = load_spec(spec_path)
    if only is not None:
        from noe.campaign.run import fly_only

        if only < 0 or only >= spec.n_flights:
            raise ConfigError(f"--only {only} is outside the campaign's flights 0…{spec.n_flights - 1}")
        out = Path(out_dir or f"runs/{spec.name}-{only:06d}")
        row, result = fly_only(spec, only, out, timeout_s=timeout_s, force=force)
        click.echo(f"flight {only}: {row['status']}: {row['message']}")
        if result is not None:
            click.echo(f"run: {out}")
        click.get_current_context().exit(0 if row["ok"] else 1)
    from noe.campaign.html import write_report_html
    from noe.campaign.report import write_report
    from noe.campaign.run import check_scheduler, report_only_merge, run_campaign

    out = Path(out_dir or f"runs/campaigns/{spec.name}")
    if report_only:
        if force:
            raise ConfigError("--report-only flies nothing and discards nothing: drop --force")
        done, table = report_only_merge(spec, out)
        report, page = write_report(out, spec_path), write_report_html(out, spec_path)
        click.echo(f"finished {done} of {spec.n_flights}; table: {table}; report: {report}, {page}")
        return
    if scheduler is not None:
        check_scheduler(scheduler)
    if not quiet:
        click.echo(describe(spec), err=True)
    if keep_flights and force:
        raise ConfigError("--keep-flights keeps a folder's flights and --force discards them: give one of them")
    run = run_campaign(spec, out, workers=dask_workers, scheduler=scheduler, timeout_s=timeout_s, force=force,
                       quiet=quiet, keep_flights=keep_flights)
    report, page = write_report(out, spec_path), write_report_html(out, spec_path)
    click.echo(f"flown {run.flown}, already finished {run.skipped}; table: {run.table}; report: {report}, {page}")
