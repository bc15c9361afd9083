"""``funnel-mj`` command line (click): list, run, compare, report, bench, sweep.

Exit codes: 0 all bounds hold, 1 a bound failed (or the simulation diverged), 2 bad input,
130 interrupted (Ctrl-C or SIGTERM).
"""

from __future__ import annotations

import gc
import itertools
import json
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, NoReturn

import click

from .errors import FunnelMjError

if TYPE_CHECKING:
    from .scenario import Scenario


def _fail(msg: str, code: int = 2) -> NoReturn:
    click.echo(f"error: {msg}", err=True)
    sys.exit(code)


def _worst(v: Any) -> float:
    """The largest value of a metric (per-channel lists: the worst channel)."""
    return float(max(v)) if isinstance(v, list) else float(v)


def _fmt(x: Any) -> str:
    if isinstance(x, list):
        return " ".join(_fmt(v) for v in x)
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def _table(summary: dict[str, Any]) -> str:
    from .tables import run_table

    return run_table(summary)


def _program_start_up() -> None:
    """Start-up settings of the ``funnel-mj`` program (not of in-process callers).

    MuJoCo's OpenGL context is never used by the CLI, so ``MUJOCO_GL=disable`` (unless the user
    set it) skips loading GLFW when mujoco is imported; the collector runs on every 100 000
    (not 700) new container objects, since the start-up allocates ~10^6 long-lived ones
    (modules, classes, numba's registries) and collecting them every 700 cost ~0.05–0.1 s
    CPU of a ``funnel-mj run`` (README "Speed").
    """
    os.environ.setdefault("MUJOCO_GL", "disable")
    gc.set_threshold(100_000, 50, 100)


class _Group(click.Group):
    """Ctrl-C or SIGTERM anywhere: one line, exit 130 (not click's "Aborted!" and 1).

    Run as a program (``funnel-mj``, i.e. ``main()``), SIGTERM is made to act like Ctrl-C and
    both are ignored once the command has finished; in-process callers (``main.main([...])``,
    click's test runner) keep their own signal handlers.
    """

    _program = False

    def __call__(self, *args: Any, **kwargs: Any) -> Any:
        from . import interrupts

        _program_start_up()
        self._program = True
        interrupts.install()
        try:
            return super().__call__(*args, **kwargs)
        finally:
            interrupts.block()  # finished: a late signal must not kill a complete run
            # The interpreter's shutdown collects every object left (numba's and MuJoCo's
            # millions): frozen, they are skipped, which took the exit from ~0.3 s to ~0.05 s.
            # Files are closed by then (write_run and the recordings close their own).
            gc.freeze()

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        """Click's usage errors as one line too: ``error: Invalid value for '--seed': ...``."""
        base: Any = super()  # click overloads main() on standalone_mode
        if not standalone_mode:
            return base.main(*args, standalone_mode=False, **kwargs)
        try:
            base.main(*args, standalone_mode=False, **kwargs)
        except click.exceptions.Exit as exc:
            sys.exit(exc.exit_code)
        except click.ClickException as exc:
            ctx = getattr(exc, "ctx", None)
            where = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
            click.echo(f"error: {exc.format_message()}{where}", err=True)
            sys.exit(exc.exit_code)
        except click.exceptions.Abort:
            click.echo("\ninterrupted", err=True)
            sys.exit(130)
        sys.exit(0)

    def invoke(self, ctx: click.Context) -> Any:
        from . import interrupts
        from ._mjlog import quiet_mujoco_log

        quiet_mujoco_log()
        try:
            return super().invoke(ctx)
        except KeyboardInterrupt:
            if self._program:
                interrupts.block()
            click.echo("\ninterrupted", err=True)
            sys.exit(interrupts.INTERRUPTED)


@click.group(cls=_Group, context_settings={"max_content_width": 100})
@click.version_option(package_name="funnel-mj")
def main() -> None:
    """funnel_mj: funnel control on MuJoCo plants (Manutec r3 arm, two-mass servo).

    Exit codes: 0 every bound holds, 1 a bound failed or a simulation diverged, 2 bad input
    (one line naming the key or option, nothing written), 130 interrupted.
    """


@main.command("list", short_help="List the packaged scenarios.")
def list_cmd() -> None:
    """List the packaged scenarios."""
    from .scenario import load_raw, packaged_scenarios

    for name in packaged_scenarios():
        raw, _ = load_raw(name)
        click.echo(f"{name:<26} {raw.get('description', '')}")


def _run_one(
    name: str,
    overrides: tuple[str, ...],
    seed: int | None,
    out: Path | None,
    record: bool,
    spawn: bool = False,
    connect: str | None = None,
    scenario: Scenario | None = None,
) -> dict[str, Any]:
    from .metrics import compute_metrics
    from .outputs import summary as make_summary
    from .outputs import write_run
    from .scenario import load_scenario
    from .simulate import simulate

    sc = scenario if scenario is not None else load_scenario(name, list(overrides), seed)
    if spawn or connect:
        from .factory import build
        from .recording import LiveStream

        setup = build(sc)
        with LiveStream(
            spawn=spawn,
            connect=connect,
            model=setup.plant.model,
            kind="two_mass" if sc.is_two_mass else "arm",
        ) as live:
            result = simulate(sc, live=live.send, setup=setup)
    else:
        result = simulate(sc)
    metrics = compute_metrics(result)
    if out is not None:
        write_run(result, metrics, out, record=record)
    return make_summary(result, metrics)


@main.command("run", short_help="Run one scenario (or a URDF arm) and check its bounds.")
@click.argument("scenario", required=False)
@click.option(
    "--urdf",
    default=None,
    metavar="PATH",
    help="Run a URDF file or example-robot-data robot on the generic template instead.",
)
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a key.")
@click.option("--seed", type=int, default=None, help="Override the scenario's seed.")
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=None,
    help="Output folder (default runs/<scenario>).",
)
@click.option("--no-record", is_flag=True, help="Do not write recording.rrd.")
@click.option(
    "--spawn",
    is_flag=True,
    help="Open a local Rerun viewer and stream live (without a display: says so, runs on).",
)
@click.option(
    "--connect",
    default=None,
    metavar="ADDR",
    help="Stream to a running viewer at HOST:PORT or rerun+http://HOST:PORT/proxy.",
)
def run_cmd(
    scenario: str | None,
    urdf: str | None,
    overrides: tuple[str, ...],
    seed: int | None,
    out: Path | None,
    no_record: bool,
    spawn: bool,
    connect: str | None,
) -> None:
    """Run SCENARIO (a packaged name or a .toml path) and check its bounds.

    With --urdf PATH (a .urdf file or an example-robot-data name) instead of SCENARIO, the arm
    runs the generic template of funnel_mj.byo: the paper's MIMO funnel + PI on the default drive
    table, a 10 deg quintic move of every joint from home.

    Writes OUT/summary.json (strict JSON: a metric without a finite value is null),
    scenario.toml, traces.parquet, manifest.json and recording.rrd.
    """
    from .simulate import SimulationError

    if (scenario is None) == (urdf is None):
        _fail("give either SCENARIO or --urdf PATH (exactly one)")
    if spawn and connect is not None:
        _fail("--spawn and --connect: give one (spawn a viewer or connect to one), not both")
    try:
        from ._outdir import check_out_dir
        from .scenario import load_scenario

        if out is not None:
            check_out_dir(out)  # before anything else: a bad --out is found in a second
        if connect is not None:
            from ._options import check_connect

            check_connect(connect)
        if spawn:
            from ._options import headless

            if headless():
                click.echo(
                    "note: --spawn: no display (DISPLAY and WAYLAND_DISPLAY unset); no viewer "
                    "opened, the run goes on and writes recording.rrd",
                    err=True,
                )
                spawn = False
        if urdf is not None:  # bring your own arm: the generic template
            from .byo import urdf_scenario

            sc = urdf_scenario(urdf, overrides, seed)
        else:
            sc = load_scenario(str(scenario), list(overrides), seed)
        target = out if out is not None else Path("runs") / sc.name
        check_out_dir(target)
        summ = _run_one(
            sc.name, overrides, seed, target, not no_record, spawn, connect, scenario=sc
        )
    except SimulationError as exc:
        _fail(str(exc), 1)
    except FunnelMjError as exc:
        _fail(str(exc), 2)
    click.echo(_table(summ))
    click.echo(f"wrote {target}/")
    sys.exit(0 if summ["passed"] else 1)


_COMPARE_ROWS = (  # worst channel of each; units from funnel_mj.tables, as in the run table
    "max_abs_error_motor_deg",
    "max_abs_error_link_deg",
    "iae_motor",
    "max_abs_error_load_rad_s",
    "max_abs_error_load_settled_rad_s",
    "iae_load_rad",
    "max_gain",
    "funnel_violations",
    "peak_input",
    "saturation_duty",
    "control_energy",
    "input_step_rms",
    "settling_time_s",
    "peak_abs_input",
    "max_pole_real_1_s",
)


@main.command("compare", short_help="Run scenarios like for like and print one metrics table.")
@click.argument("scenarios", nargs=-1, required=True)
@click.option(
    "--set", "overrides", multiple=True, metavar="KEY=VALUE", help="Override a key in every run."
)
@click.option("--seed", type=int, default=None, help="Override every scenario's seed.")
@click.option("--json", "as_json", is_flag=True, help="Print scenarios, metrics and differences.")
@click.option(
    "--allow-differences",
    is_flag=True,
    help="Run even when like-for-like settings differ (they are still printed).",
)
def compare_cmd(
    scenarios: tuple[str, ...],
    overrides: tuple[str, ...],
    seed: int | None,
    as_json: bool,
    allow_differences: bool,
) -> None:
    """Run two or more scenarios like for like and print one metrics table (worst channel).

    The overrides apply to every scenario. Settings that must match in a fair comparison
    (plant, limits, sensors, timing, reference, init mode, seed, anti-windup) are checked first:
    a set that differs is refused (exit 2) unless --allow-differences. Exit 1 when a run fails
    its bounds.
    """
    from .fairness import differences, settings
    from .scenario import load_scenario
    from .simulate import SimulationError

    if len(scenarios) < 2:
        _fail(f"compare: got {len(scenarios)} scenario ({list(scenarios)}); give two or more")
    try:
        scs = [load_scenario(name, list(overrides), seed) for name in scenarios]
    except FunnelMjError as exc:
        _fail(str(exc))
    names = [sc.name for sc in scs]
    diff = differences([settings(sc) for sc in scs], names)
    if diff and not allow_differences:
        _fail(
            f"compare: like-for-like settings differ in {sorted(diff)}: {json.dumps(diff)}; "
            "make them match (--set KEY=VALUE applies to all) or pass --allow-differences"
        )
    try:
        sums = [_run_one(sc.name, (), None, None, False, scenario=sc) for sc in scs]
    except SimulationError as exc:
        _fail(str(exc), 1)
    except FunnelMjError as exc:
        _fail(str(exc))
    from . import tables

    kind = str(sums[0].get("kind", "arm"))  # "arm", "two_mass" or "acc92"
    metrics: dict[str, dict[str, Any]] = {}
    for key in _COMPARE_ROWS:
        vals = {s["scenario"]: s["metrics"].get(key) for s in sums}
        if all(v is None for v in vals.values()):
            continue
        unit = tables.unit(key, kind)
        scale = 100.0 if key == "saturation_duty" else 1.0  # a fraction, shown in %
        label = f"{key} [{unit}]" if unit else key
        metrics[label] = {n: (None if v is None else _worst(v) * scale) for n, v in vals.items()}
    passed = {s["scenario"]: bool(s["passed"]) for s in sums}
    if as_json:
        click.echo(
            json.dumps(
                {
                    "scenarios": names,
                    "metrics": metrics,
                    "passed": passed,
                    "init_mode": {s["scenario"]: s["init_mode"] for s in sums},
                    "model_based_controller": {
                        s["scenario"]: s["model_based_controller"] for s in sums
                    },
                    "differences": diff,
                },
                indent=2,
            )
        )
    else:
        click.echo(f"{'metric (worst channel)':<40}" + "".join(f"{n:>24}" for n in names))
        for label, row in metrics.items():
            cells = "".join(f"{(_fmt(v) if v is not None else '-'):>24}" for v in row.values())
            click.echo(f"{label:<40}{cells}")
        click.echo(f"{'passed':<40}" + "".join(f"{passed[n]!s:>24}" for n in names))
        init = sums[0]["init_mode"] + (" (model-based)" if sums[0]["model_based_init"] else "")
        click.echo(
            f"like for like: init {init}; "
            + ("differences: " + json.dumps(diff) if diff else "no differences")
        )
        uses_model = [s["scenario"] for s in sums if s["model_based_controller"]]
        if uses_model:
            click.echo(f"model-based controllers (they know the plant model): {uses_model}")
    sys.exit(0 if all(passed.values()) else 1)


@main.command("report", short_help="Write PNG figures (paper Fig. 5/6 style) from run folders.")
@click.argument("run_dirs", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out",
    type=click.Path(path_type=Path),
    default=Path("runs/report"),
    show_default=True,
    help="Folder for the PNGs (see the command's help for the file names).",
)
def report_cmd(run_dirs: tuple[Path, ...], out: Path) -> None:
    """Write PNG figures (paper Fig. 5/6 style) from run folders."""
    from .report import write_report

    try:
        from ._outdir import check_out_dir

        check_out_dir(out)
        paths = write_report(list(run_dirs), out)
    except FunnelMjError as exc:
        _fail(str(exc))
    for p in paths:
        click.echo(f"wrote {p}")


@main.command("bench", short_help="Measure speed ratios (closed loop vs bare, scipy, recording).")
@click.option("--json", "as_json", is_flag=True, help="Print the ratios as JSON.")
@click.option("--sweep", is_flag=True, help="Also run the sweep benchmarks.")
def bench_cmd(as_json: bool, sweep: bool) -> None:
    """Measure speed ratios in one process (closed loop vs bare, vs scipy, recording)."""
    from .bench import run_benchmarks

    res = run_benchmarks(sweep=sweep, echo=None if as_json else click.echo)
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
    from .sweep import sweep_command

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
    """Saturation level SCENARIO's reference needs on its plant vs the current limit (issue 12)."""
    from .feasibility import check_sweep, format_report, report

    try:
        rep = report(scenario, overrides)
        if sweep_dir is not None:
            rep["sweep"] = check_sweep(scenario, sweep_dir, overrides)
    except FunnelMjError as exc:
        _fail(str(exc))
    click.echo(json.dumps(rep, indent=2) if as_json else format_report(rep))
    if sweep_dir is not None and not as_json:
        click.echo("  sweep " + json.dumps(rep["sweep"]))


@main.command("sweep-table", short_help="One comparison row per finished sweep folder.")
@click.argument("folders", nargs=-1, required=True)
@click.option("--json", "as_json", is_flag=True, help="Print JSON.")
@click.option("--bins", default=None, metavar="KEY=E0,E1,...", help="Pass rate per bin of KEY.")
def sweep_table_cmd(folders: tuple[str, ...], as_json: bool, bins: str | None) -> None:
    """One comparison row per finished sweep folder: pass rate, p50/p90, why plants failed."""
    from .sweep_table import format_bins, format_rows, sweep_row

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
    click.echo(json.dumps(rows, indent=2) if as_json else format_rows(rows))
    if bins is not None:
        click.echo("\n" + format_bins(list(folders), key.strip(), edges))
