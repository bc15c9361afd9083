"""``funnel-mj run`` and ``compare``: one scenario, or several like for like."""

from __future__ import annotations

import json
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from ..errors import FunnelMjError

if TYPE_CHECKING:
    from ..scenario import Scenario

from .group import _fail, _table, _worst, main


def _run_one(
    name: str,
    overrides: tuple[str, ...],
    seed: int | None,
    out: Path | None,
    record: bool,
    spawn: bool = False,
    connect: str | None = None,
    scenario: Scenario | None = None,
    written: list[Path] | None = None,
) -> dict[str, Any]:
    from ..outputs.metrics import compute_metrics
    from ..outputs.run_folder import summary as make_summary
    from ..outputs.run_folder import write_run
    from ..scenario import load_scenario

    sc = scenario if scenario is not None else load_scenario(name, list(overrides), seed)
    if spawn or connect:
        from ..outputs.recording import LiveStream
        from ..scenario.factory import build

        setup = build(sc)
        stream = LiveStream(
            spawn=spawn,
            connect=connect,
            model=setup.plant.model,
            kind="two_mass" if sc.is_two_mass else "arm",
        )
        with warnings.catch_warnings(record=True) as caught:  # no viewer: one plain line
            warnings.simplefilter("always", RuntimeWarning)
            stream.open()
        for w in caught:
            click.echo(f"note: {w.message}", err=True)
        with stream as live:
            result = _simulate_or_keep(sc, out, record, live=live.send, setup=setup)
    else:
        result = _simulate_or_keep(sc, out, record)
    metrics = compute_metrics(result)
    if out is None:
        return make_summary(result, metrics)
    try:
        write_run(result, metrics, out, record=record)
        if written is not None:  # a signal from here on finds the folder complete
            written.append(out)
        return make_summary(result, metrics)
    except KeyboardInterrupt:  # held until the folder was complete
        raise _WrittenInterrupt(out) from None


def _simulate_or_keep(sc: Scenario, out: Path | None, record: bool, **kw: Any) -> Any:
    """``simulate(sc, **kw)``; a run that fails after its first sample writes its rows up to
    there to ``out`` (``summary.json``: ``passed`` false, ``failure`` the reason) and says so."""
    from ..outputs.metrics import compute_metrics
    from ..outputs.run_folder import write_run
    from ..runner.simulation import SimulationError, simulate

    try:
        return simulate(sc, **kw)
    except SimulationError as exc:
        part = exc.partial
        if out is None:
            raise
        if part is None:  # failed before its first sample
            raise SimulationError(f"{exc}; nothing kept") from None
        try:
            write_run(part, compute_metrics(part), out, record=record, failure=str(exc))
        except KeyboardInterrupt:
            raise _WrittenInterrupt(out) from None
        t = float(part.traces.time[-1])
        raise SimulationError(f"{exc}; outputs kept up to {t:.6g} s in {out}/") from None


class _WrittenInterrupt(KeyboardInterrupt):
    """Ctrl-C or SIGTERM that came while the run's folder was written (it is complete)."""

    def __init__(self, out: Path) -> None:
        super().__init__(str(out))
        self.out = out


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
    runs the generic template of funnel_mj.scenario.byo: the paper's MIMO funnel + PI on the default
    drive table, a 10 deg quintic move of every joint from home.

    Writes OUT/summary.json (strict JSON: a metric without a finite value is null),
    scenario.toml, traces.parquet, manifest.json and recording.rrd.
    """
    from ..runner.simulation import SimulationError

    if (scenario is None) == (urdf is None):
        _fail("give either SCENARIO or --urdf PATH (exactly one)")
    if spawn and connect is not None:
        _fail("--spawn and --connect: give one (spawn a viewer or connect to one), not both")
    target: Path | None = None
    written: list[Path] = []  # the folder, once complete (_run_one)
    try:
        from .._outdir import check_out_dir
        from ..scenario import load_scenario

        if out is not None:
            check_out_dir(out)  # before anything else: a bad --out is found in a second
        if connect is not None:
            from .._options import check_connect

            check_connect(connect)
        if spawn:
            from .._options import headless

            if headless():
                click.echo(
                    "note: --spawn: no display (DISPLAY and WAYLAND_DISPLAY unset); no viewer "
                    "opened, the run goes on and writes recording.rrd",
                    err=True,
                )
                spawn = False
        if urdf is not None:  # bring your own arm: the generic template
            from ..scenario.byo import urdf_scenario

            sc = urdf_scenario(urdf, overrides, seed)
        else:
            sc = load_scenario(str(scenario), list(overrides), seed)
        target = out if out is not None else Path("runs") / sc.name
        check_out_dir(target)
        summ = _run_one(
            sc.name, overrides, seed, target, not no_record, spawn, connect, scenario=sc,
            written=written,
        )  # fmt: skip
        click.echo(_table(summ))
        click.echo(f"wrote {target}/")
        sys.exit(0 if summ["passed"] else 1)
    except SimulationError as exc:
        _fail(str(exc), 1)
    except FunnelMjError as exc:
        _fail(str(exc), 2)
    except KeyboardInterrupt as exc:  # the folder is complete once written (or _WrittenInterrupt)
        if isinstance(exc, _WrittenInterrupt) or written:
            click.echo(f"\ninterrupted after the run: {target}/ is complete", err=True)
        else:
            where = f" to {target}/" if target is not None else ""
            click.echo(f"\ninterrupted: nothing written{where}", err=True)
        sys.exit(130)


_COMPARE_ROWS = (  # worst channel of each; units from funnel_mj.outputs.tables, as in the run table
    "max_abs_error_m",
    "final_abs_error_m",
    "max_abs_error_motor_deg",
    "max_abs_error_link_deg",
    "iae_motor",
    "max_abs_error_load_rad_s",
    "max_abs_error_load_settled_rad_s",
    "iae_load_rad",
    "max_gain",
    "funnel_violations",
    "customer_funnel_violations",
    "customer_funnel_time_outside_s",
    "customer_funnel_worst_ratio",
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
    (plant, limits, sensors, disturbances, timing, reference, init mode, seed, anti-windup) are
    checked first: a set that differs is refused (exit 2) unless --allow-differences. Exit 1 when
    a run fails its bounds.
    """
    from ..outputs.fairness import describe_differences, differences, settings
    from ..runner.simulation import SimulationError
    from ..scenario import load_scenario

    if len(scenarios) < 2:
        _fail(f"compare: got {len(scenarios)} scenario ({list(scenarios)}); give two or more")
    try:
        scs = [load_scenario(name, list(overrides), seed) for name in scenarios]
    except FunnelMjError as exc:
        _fail(str(exc))
    names = [sc.name for sc in scs]
    all_settings = [settings(sc) for sc in scs]
    diff = differences(all_settings, names)
    if diff and not allow_differences:
        _fail(
            f"compare: like-for-like settings differ ({describe_differences(all_settings)}); "
            "make them match (--set KEY=VALUE applies to all) or pass --allow-differences"
        )
    try:
        sums = [_run_one(sc.name, (), None, None, False, scenario=sc) for sc in scs]
    except SimulationError as exc:
        _fail(str(exc), 1)
    except FunnelMjError as exc:
        _fail(str(exc))
    from ..outputs import tables
    from ..scenario import TUNINGS

    order = sorted(range(len(sums)), key=lambda i: TUNINGS.index(sums[i]["tuning"]))
    sums = [sums[i] for i in order]  # grouped by tuning protocol
    names = [s["scenario"] for s in sums]
    kind = str(sums[0].get("kind", "arm"))  # "arm", "two_mass" or "acc92"
    metrics: dict[str, dict[str, Any]] = {}
    for key in _COMPARE_ROWS:
        vals = {s["scenario"]: tables.flat(s["metrics"]).get(key) for s in sums}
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
                    "tuning": {s["scenario"]: s["tuning"] for s in sums},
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
        w = max([24, *(len(n) + 2 for n in names)])  # a long scenario name keeps its column
        click.echo(f"{'metric (worst channel)':<40}" + "".join(f"{n:>{w}}" for n in names))
        click.echo(f"{'tuning':<40}" + "".join(f"{s['tuning']:>{w}}" for s in sums))
        for label, row in metrics.items():
            cells = "".join(f"{tables.fmt(v):>{w}}" for v in row.values())
            click.echo(f"{label:<40}{cells}")
        click.echo(f"{'passed':<40}" + "".join(f"{passed[n]!s:>{w}}" for n in names))
        init = sums[0]["init_mode"] + (" (model-based)" if sums[0]["model_based_init"] else "")
        click.echo(
            f"like for like: init {init}; "
            + ("differences: " + describe_differences(all_settings) if diff else "no differences")
        )
        uses_model = [s["scenario"] for s in sums if s["model_based_controller"]]
        if uses_model:
            click.echo(f"model-based controllers (they know the plant model): {uses_model}")
    sys.exit(0 if all(passed.values()) else 1)
