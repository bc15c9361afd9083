"""Python entry points that do what ``funnel-mj compare`` and ``funnel-mj sweep`` do.

``simulate`` (one run) and ``load_scenario`` live in :mod:`funnel_mj.runner.simulation` and
:mod:`funnel_mj.scenario`; all four are importable from :mod:`funnel_mj`.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import FunnelMjError

if TYPE_CHECKING:
    from .outputs.metrics import Metrics, RunResult
    from .scenario import Scenario
    from .sweeps.plan import SweepPlan

Overrides = Sequence[str] | Mapping[str, Any]


def _toml_value(v: Any) -> str:
    if isinstance(v, Mapping):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return json.dumps(v)  # str, bool, int, float as TOML literals


def override_items(overrides: Overrides) -> list[str]:
    """``--set`` items (``key=value``) from a list of them or a mapping ``{key: value}``."""
    if isinstance(overrides, Mapping):
        return [f"{k}={_toml_value(v)}" for k, v in overrides.items()]
    if isinstance(overrides, str):
        raise FunnelMjError(f"overrides = {overrides!r}: give a list of 'key=value' or a dict")
    return [str(x) for x in overrides]


@dataclass
class Comparison:
    """Runs of several scenarios under like-for-like settings (``funnel-mj compare``)."""

    #: scenario name -> its run
    results: dict[str, RunResult]
    #: like-for-like settings that differ: ``{setting: {scenario: value}}`` (empty: none)
    differences: dict[str, Any] = field(default_factory=dict)

    @property
    def metrics(self) -> dict[str, Metrics]:
        """Scenario name -> metrics of its run."""
        return {name: r.metrics for name, r in self.results.items()}

    @property
    def passed(self) -> dict[str, bool]:
        """Scenario name -> whether its run held every bound."""
        return {name: m.passed for name, m in self.metrics.items()}

    def worst(self, metric: str) -> dict[str, float | None]:
        """Scenario name -> the worst channel's value of ``metric`` (None: not computed)."""
        out: dict[str, float | None] = {}
        for name, m in self.metrics.items():
            v = m.values.get(metric)
            vals = v if isinstance(v, list) else [v]
            num = [float(x) for x in vals if isinstance(x, int | float) and x is not None]
            out[name] = max(num) if num and len(num) == len(vals) else None
        return out

    def __str__(self) -> str:
        from .outputs.tables import fmt, unit

        names = list(self.results)
        kind = next(iter(self.metrics.values())).kind
        first = next(iter(self.metrics.values())).values
        shown = [k for k in first if not k.endswith(("_motor_rad", "_link_rad"))]  # deg shown
        keys = [k for k in shown if any(v is not None for v in self.worst(k).values())]
        lines = [f"{'metric (worst channel)':<44}" + "".join(f"{n:>24}" for n in names)]
        for k in keys:
            u = unit(k, kind)
            scale = 100.0 if k == "saturation_duty" else 1.0  # a fraction, shown in %
            cells = "".join(
                f"{fmt(None if v is None else v * scale):>24}" for v in self.worst(k).values()
            )
            lines.append(f"{k + (f' [{u}]' if u else ''):<44}{cells}")
        lines.append(f"{'passed':<44}" + "".join(f"{self.passed[n]!s:>24}" for n in names))
        return "\n".join(lines)


def compare(
    scenarios: Sequence[str | Scenario],
    overrides: Overrides = (),
    seed: int | None = None,
    *,
    allow_differences: bool = False,
) -> Comparison:
    """Run two or more scenarios like for like, as ``funnel-mj compare`` does.

    Args:
        scenarios: packaged names, TOML paths or loaded scenarios.
        overrides: ``["key=value", …]`` or ``{"key": value}``, applied to every named scenario.
        seed: override every named scenario's seed.
        allow_differences: run even when like-for-like settings differ.

    Raises:
        FunnelMjError: fewer than two scenarios, bad input, or settings that differ.
    """
    from .outputs.fairness import differences, settings
    from .runner.simulation import simulate
    from .scenario import Scenario, load_scenario

    if len(scenarios) < 2:
        raise FunnelMjError(f"compare: got {len(scenarios)} scenario; give two or more")
    items = override_items(overrides)
    scs = [s if isinstance(s, Scenario) else load_scenario(str(s), items, seed) for s in scenarios]
    names = [sc.name for sc in scs]
    diff = differences([settings(sc) for sc in scs], names)
    if diff and not allow_differences:
        raise FunnelMjError(
            f"compare: like-for-like settings differ in {sorted(diff)}: {json.dumps(diff)}; "
            "make them match or pass allow_differences=True"
        )
    return Comparison({sc.name: simulate(sc) for sc in scs}, diff)


@dataclass
class SweepResult:
    """A finished sweep: one row per plant and the summary ``funnel-mj sweep`` prints."""

    plan: SweepPlan
    #: column name -> one value per simulation (parameters, metrics, ``passed``, ``reason`` …)
    rows: dict[str, np.ndarray]
    #: pass rate, per-bound counts, percentiles and the worst cases
    summary: dict[str, Any]

    @property
    def pass_rate(self) -> float:
        """Fraction of plants that held every bound."""
        return float(self.summary["passed"]) / float(self.summary["n"])

    def __str__(self) -> str:
        from .sweeps.summary import format_summary

        return format_summary(self.summary)


def sweep(
    scenario: str,
    n: int,
    vary: Sequence[str] = (),
    seed: int | None = None,
    overrides: Overrides = (),
    *,
    out: str | Path | None = None,
    dask_address: str | None = None,
    dask_local: int | None = None,
    chunk_size: int = 256,
) -> SweepResult:
    """Run ``n`` randomised plants of ``scenario``, as ``funnel-mj sweep`` does.

    Args:
        scenario: packaged name or TOML path.
        n: number of plants.
        vary: ``--vary`` items, e.g. ``"payload_mass_kg=uniform(0,15)"``.
        seed: the sweep's seed (None: the scenario's).
        overrides: ``["key=value", …]`` or ``{"key": value}``.
        out: folder for ``sweep.parquet`` and the chunks (resumable); None keeps rows in memory.
        dask_address: scheduler of a running Dask cluster.
        dask_local: start a local Dask cluster of this many workers.
        chunk_size: plants per chunk.

    Raises:
        FunnelMjError: bad scenario, ``vary`` item, override or count.
    """
    from .scenario.factory import build
    from .sweeps.plan import make_plan
    from .sweeps.run import run_sweep
    from .sweeps.summary import summarize

    plan = make_plan(scenario, n, vary, seed, chunk_size, override_items(overrides))
    build(plan.scenario)  # bad input is reported before any plant runs
    rows = run_sweep(
        plan,
        None if out is None else Path(out),
        dask_address=dask_address,
        dask_local=dask_local,
    )
    assert rows is not None  # no max_chunks: every chunk ran
    return SweepResult(plan, rows, summarize(rows, plan.scenario))
