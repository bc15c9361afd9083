"""``funnel-mj report``, ``bench``, ``sweep``, ``feasibility``, ``sweep-table``."""

from __future__ import annotations

import itertools
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import click

from ..errors import FunnelMjError

if TYPE_CHECKING:
    pass

from .group import _fail, main


@main.command(
    "report", short_help="Write PNG figures (paper Fig. 5/6 style) from run or sweep folders."
)
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=Path("runs/report"),
    show_default=True,
    help="Folder for the PNGs (see the command's help for the file names).",
)
def report_cmd(run_dirs: tuple[Path, ...], out: Path) -> None:
    """Write PNG figures (paper Fig. 5/6 style) from run or sweep folders.

    \b
    Run folders (funnel-mj run … --out DIR):
      arm runs     -> arm__<run>+<run>….png, one column per run (robot — controller);
                      a warning when the runs simulate different robots
      two-mass     -> two_mass__<run>+….png, the runs overlaid
      ACC92        -> acc92__<run>+….png
    Sweep folders (funnel-mj sweep … --vary 'control_every=grid(…)' --out DIR):
      -> control_rate.png: the error metric and max_gain against the control
         period, one line per sweep; a sweep that does not vary control_every
         is refused.
    \b
    Example: funnel-mj report runs/rate/* --out docs   (docs/report.md)
    """
    from ..outputs.report import write_report

    try:
        from .._outdir import check_out_dir

        check_out_dir(out)
        paths = write_report(
            list(run_dirs), out, warn=lambda w: click.echo(f"warning: {w}", err=True)
        )
    except FunnelMjError as exc:
        _fail(str(exc))
    for p in paths:
        click.echo(f"wrote {p}")


@main.command("bench", short_help="Measure speed ratios (closed loop vs bare, scipy, recording).")
@click.option("--json", "as_json", is_flag=True, help="Print the ratios as JSON.")
@click.option("--sweep", is_flag=True, help="Also run the sweep benchmarks.")
@click.option(
    "--mujoco-only",
    is_flag=True,
    help="Only closed_loop_over_bare and the figures against MuJoCo (rollout, replay, sweeps).",
)
@click.option(
    "--quick",
    is_flag=True,
    help="--mujoco-only at tiny sizes, one repeat: checks that the bench runs (the numbers "
    "measure nothing).",
)
def bench_cmd(as_json: bool, sweep: bool, mujoco_only: bool, quick: bool) -> None:
    """Measure speed ratios in one process (closed loop vs bare, vs MuJoCo's rollout, vs scipy,
    recording)."""
    from ..bench.command import run_benchmarks

    res = run_benchmarks(
        sweep=sweep, mujoco_only=mujoco_only, quick=quick, echo=None if as_json else click.echo
    )
    if as_json:
        click.echo(json.dumps(res, indent=2))


@main.command("sweep", short_help="Run a scenario on N randomised plants (threads, or Dask).")
@click.argument("scenario")
@click.option("--n", "n", type=int, default=100, show_default=True, help="Number of plants.")
@click.option(
    "--vary",
    multiple=True,
    metavar="KEY=DIST",
    help="DIST: a number, uniform(a,b), loguniform(a,b), choice(a,b,...), normal(mu,sigma); "
    "payload_offset_m=ball(r). Per-axis keys also as key[k] or key[*] (one draw per axis).",
)
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a key.")
@click.option("--seed", type=int, default=None, help="Sweep seed (default: the scenario's).")
@click.option(
    "--out", type=click.Path(path_type=Path), default=None, help="Default runs/sweeps/<name>."
)
@click.option("--dask", "dask_address", default=None, metavar="ADDRESS", help="Dask scheduler.")
@click.option("--dask-local", type=int, default=None, metavar="K", help="LocalCluster, K workers.")
@click.option(
    "--chunk",
    "chunk_size",
    type=int,
    default=256,
    show_default=True,
    help="Plants per chunk (one Parquet file each in OUT/chunks; a re-run resumes).",
)
@click.option("--no-progress", is_flag=True, help="No progress bar.")
def sweep_cmd(
    scenario: str,
    n: int,
    vary: tuple[str, ...],
    overrides: tuple[str, ...],
    seed: int | None,
    out: Path | None,
    dask_address: str | None,
    dask_local: int | None,
    chunk_size: int,
    no_progress: bool,
) -> None:
    """Run SCENARIO on N randomised plants (one thread per CPU) and summarise the bounds."""
    from ..sweeps.run import sweep_command

    code = sweep_command(
        scenario,
        n,
        vary,
        seed,
        out,
        dask_address,
        dask_local,
        chunk_size,
        progress=not no_progress,
        overrides=overrides,
    )
    sys.exit(code)


@main.command("feasibility", short_help="The saturation level a reference needs vs the limit.")
@click.argument("scenario")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a key.")
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.option("--sweep", "sweep_dir", default=None, metavar="DIR", help="Check DIR/sweep.parquet.")
def feasibility_cmd(
    scenario: str, overrides: tuple[str, ...], as_json: bool, sweep_dir: str | None
) -> None:
    """The current SCENARIO's reference needs on its own plant vs the limit (model-based)."""
    from tqdm import tqdm

    from ..analysis.feasibility import check_sweep, format_report, format_sweep, report

    bar = None
    try:
        rep = report(scenario, overrides)
        if sweep_dir is not None:
            bar = tqdm(desc=f"feasibility {scenario}", unit="plant", disable=as_json)

            def tick(done: int, total: int) -> None:
                bar.total = total
                bar.update(done - bar.n)

            rep["sweep"] = check_sweep(scenario, sweep_dir, overrides, progress=tick)
    except FunnelMjError as exc:
        _fail(str(exc))
    finally:
        if bar is not None:
            bar.close()
    click.echo(json.dumps(rep, indent=2) if as_json else format_report(rep))
    if sweep_dir is not None and not as_json:
        click.echo(format_sweep(rep["sweep"]))


@main.command("sweep-table", short_help="One comparison row per finished sweep folder.")
@click.argument("folders", nargs=-1, required=True)
@click.option("--json", "as_json", is_flag=True, help="Print JSON (with --bins: {rows, bins}).")
@click.option("--bins", default=None, metavar="KEY=E0,E1,...", help="Pass rate per bin of KEY.")
def sweep_table_cmd(folders: tuple[str, ...], as_json: bool, bins: str | None) -> None:
    """One comparison row per finished sweep folder: pass rate, p50/p90, why plants failed."""
    from ..sweeps.table import bin_rows, format_bins, format_rows, sweep_row

    try:
        rows = [sweep_row(f) for f in folders]
        if bins is not None:
            key, _, spec = bins.partition("=")
            try:
                edges = [float(x) for x in spec.split(",")]
            except ValueError:
                edges = []
            if len(edges) < 2 or any(b <= a for a, b in itertools.pairwise(edges)):
                raise FunnelMjError(f"--bins {bins!r}: expected KEY=E0,E1,... increasing")
    except FunnelMjError as exc:
        _fail(str(exc))
    if as_json and bins is not None:  # one JSON document: the rows and the bins
        table = bin_rows(list(folders), key.strip(), edges)
        click.echo(json.dumps({"rows": rows, "bins": table}, indent=2))
        return
    click.echo(json.dumps(rows, indent=2) if as_json else format_rows(rows))
    if bins is not None:
        click.echo("\n" + format_bins(list(folders), key.strip(), edges))
