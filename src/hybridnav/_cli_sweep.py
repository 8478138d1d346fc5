"""``hybridnav sweep run FILE --out STORE`` and ``hybridnav sweep report STORE`` (CONTRACT §3)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from hybridnav.cli import Interrupted, collector_paused, handle_errors, skip_teardown
from hybridnav.io import check_out_dir, check_out_file

__all__ = ["sweep"]


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
def sweep() -> None:
    """Monte Carlo runs and parameter sweeps into a resumable SQLite store (docs/sweeps.md)."""


@sweep.command("run")
@click.argument("file", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--out", "store", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="The SQLite store (created, or resumed when it holds this sweep); required unless --dry-run; checked before any run.")
@click.option("--engine", default="local", show_default=True, type=click.Choice(["local", "dask", "serial"]),
              help="local: every core through worker processes; dask: a dask.distributed cluster; "
                   "serial: this process only.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler address (tcp://HOST:8786). Without it, --engine dask starts a cluster on "
                   "this machine listening on 127.0.0.1 only. Tasks are pickled: use only a trusted scheduler.")
@click.option("--workers", default=None, type=click.IntRange(min=1), help="Worker processes of the local engine "
              "or of the loopback Dask cluster (default: every core).")
@click.option("--batch-size", default=None, type=click.IntRange(min=1),
              help="Runs simulated together per task (default: sweep.batch_size or chosen for the engine); "
                   "results never depend on it.")
@click.option("--dry-run", is_flag=True, help="Check FILE and list its variants and runs without running them.")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar (one is shown on a terminal only).")
@handle_errors
def run_command(file: Path, store: Path | None, engine: str, scheduler: str | None, workers: int | None,
                batch_size: int | None, dry_run: bool, quiet: bool) -> None:
    """Run the sweep FILE (a scenario plus a `sweep:` block) into STORE; re-run to resume."""
    from hybridnav.errors import ScenarioError

    if dry_run:
        from hybridnav.campaign import load_sweep

        _list_variants(load_sweep(file))
        return
    if store is None:
        raise ScenarioError("is required: give --out STORE (or --dry-run to list the runs)", path="--out")
    if engine != "dask" and scheduler:
        raise ScenarioError(f"--scheduler is for --engine dask (engine is {engine!r})", path="--scheduler")
    with collector_paused():
        from hybridnav.campaign import load_sweep, run_campaign

        campaign = load_sweep(file)
    check_out_file(store)
    click.echo(f"{campaign.name}: {campaign.describe()}", err=True)
    try:
        result = run_campaign(campaign, store, engine=engine, workers=workers, scheduler=scheduler,
                              batch_size=batch_size, progress=False if quiet else None)
    except KeyboardInterrupt:
        from hybridnav.campaign import read_store

        try:
            _, rows = read_store(store)
        except Exception:  # noqa: BLE001 - best effort message; the store itself is consistent
            raise Interrupted(f"the store {store} keeps every finished run; run the same command again to resume") \
                from None
        raise Interrupted(f"{len(rows)} of {campaign.total_runs} runs are in {store}; "
                          "run the same command again to resume") from None
    click.echo(f"{result.new_runs} runs simulated, {result.skipped} already stored; "
               f"{result.done} done, {result.failed} failed of {result.total_runs} "
               f"({result.seconds:.1f} s, {result.runs_per_second:.0f} runs/s, "
               f"{result.robot_steps / result.seconds if result.seconds else 0:.3g} robot-steps/s, "
               f"engine {result.engine} x{result.workers}, batches of {result.batch_size})")
    click.echo(f"wrote {store}")
    skip_teardown()


#: ``--dry-run`` lists at most this many variants
MAX_LISTED_VARIANTS = 1000


def _list_variants(campaign: Any) -> None:
    """Print each variant's values and run ids (the first :data:`MAX_LISTED_VARIANTS`)."""
    from hybridnav.campaign import build_variant
    from hybridnav.limits import short_repr

    click.echo(f"{campaign.name}: {campaign.describe()}")
    per = campaign.runs_per_variant
    start_keys = [campaign.keys[i] for i in range(len(campaign.sweep.vary)) if campaign.is_start_factor(i)]
    shown = min(campaign.n_variants, MAX_LISTED_VARIANTS)
    for index in range(shown):
        variant = build_variant(campaign, index)
        values = ", ".join(f"{key}={short_repr(value, 60)}" for key, value in variant.params.items()) or "base scenario"
        runs = f"runs {index * per}-{(index + 1) * per - 1}" if per > 1 else f"run {index}"
        status = f"; INVALID: {variant.error}" if variant.error else ""
        click.echo(f"variant {index}: {values}; {runs}{status}")
    if campaign.n_variants > shown:
        click.echo(f"... {campaign.n_variants - shown} more variants not listed")
    if start_keys:
        click.echo(f"start poses varied per run: {', '.join(start_keys)} ({campaign.sweep.samples} samples per start point)")
    click.echo("dry run: nothing was simulated")


@sweep.command("report")
@click.argument("store", type=click.Path(dir_okay=False, path_type=Path))
@click.option("--figures", "figures", default=None, type=click.Path(file_okay=False, path_type=Path),
              help="Directory for the figures and index.html (default: STORE's name with _report beside it).")
@click.option("--no-figures", is_flag=True, help="Print the summary only (no figures, no HTML page).")
@click.option("--by", "by", multiple=True, help="Group only by these varied parameters (repeatable).")
@click.option("--format", "fmt", default="png", show_default=True, type=click.Choice(["png", "svg", "pdf"]))
@click.option("--json", "json_out", default=None, type=click.Path(dir_okay=False, path_type=Path),
              help="Also write the summary's numbers as JSON.")
@handle_errors
def report_command(store: Path, figures: Path | None, no_figures: bool, by: tuple[str, ...], fmt: str,
                   json_out: Path | None) -> None:
    """Summarise the sweep STORE: success rate, time and clearance percentiles, switches, by parameter."""
    import json

    from hybridnav.campaign import plot_store, summarize_store

    summary = summarize_store(store, by=list(by) or None)
    out_dir = figures if figures is not None else store.with_name(store.stem + "_report")
    if json_out is not None:
        check_out_file(json_out, option="--json")
    if not no_figures:
        check_out_dir(out_dir, option="--figures")
    click.echo(summary.text)
    if json_out is not None:
        from hybridnav.io import atomic_write

        with atomic_write(json_out) as fh:
            json.dump(summary.data, fh, indent=1, allow_nan=False)
        click.echo(f"wrote {json_out}")
    if not no_figures:
        from hybridnav.campaign import write_store_page

        written = plot_store(store, out_dir, fmt=fmt)
        for path in written:
            click.echo(f"wrote {path}")
        click.echo(f"wrote {write_store_page(store, out_dir, written, summary)}")
