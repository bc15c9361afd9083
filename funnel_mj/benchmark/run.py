"""Plan and run a benchmark: every (task, law) pair as a sweep of the task's plants, then scored.

Each pair runs through :func:`funnel_mj.sweeps.rows.run_batch` (a task without ``vary`` is the
nominal plant, a family draws ``n`` plants from the suite's seed), so a pair's numbers are those
``funnel-mj sweep`` gives for the same scenario, ``--vary`` and ``--seed``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import FunnelMjError
from ..scenario import TUNINGS, Scenario, law_kind, load_scenario
from ..scenario.suite import (
    PlantKind,
    Suite,
    TaskCfg,
    law_source,
    load_suite,
    pair_scenario,
    plant_kind,
)

SUITE = "fmj-1"
# the error each plant kind is scored by, with its unit (worst channel of each plant)
ERROR = {
    "arm": ("max_abs_error_motor_deg", "deg"),
    "two_mass": ("iae_load_rad", "rad"),  # its max error is the speed step itself
    "acc92": ("max_abs_x2", "m"),
}
ENERGY = {"arm": "control_energy", "two_mass": "control_energy", "acc92": "control_effort"}


@dataclass
class Law:
    """A law as the benchmark runs it: a controller table, overrides, its plant kind."""

    name: str
    controller: dict[str, Any]
    overrides: list[str]
    plant: PlantKind
    user: bool = False


@dataclass
class Pair:
    """One (task, law) cell: its scenario and plant count, or why it is skipped."""

    task: TaskCfg
    law: Law
    scenario: Scenario | None = None
    n: int = 0
    skipped: str | None = None


@dataclass
class Plan:
    """Everything validated before anything runs or is written."""

    suite: Suite
    quick: bool
    seed: int
    tasks: list[TaskCfg]
    laws: list[Law]
    pairs: list[Pair] = field(default_factory=list)
    unavailable: dict[str, str] = field(default_factory=dict)  # task → why it cannot run here
    tuning_reports: dict[str, Any] = field(default_factory=dict)


def user_law(entry: str, params: dict[str, Any], tuning: str | None, plant: PlantKind) -> Law:
    """A user's law (``file.py:Class``) with its constructor parameters and declared tuning."""
    ctl: dict[str, Any] = {"kind": "python", "entry": entry, "params": params}
    if tuning is not None:
        ctl["tuning"] = tuning
    return Law(entry, ctl, [], plant, user=True)


def make_plan(
    laws: Sequence[str] = (),
    quick: bool = True,
    n: int | None = None,
    seed: int | None = None,
    tasks: Sequence[str] = (),
    params: dict[str, Any] | None = None,
    tuning: str | None = None,
    plant: PlantKind = "arm",
) -> Plan:
    """Validate the command's inputs and every pair's scenario; nothing is run.

    Raises:
        FunnelMjError: an unknown task or law, ``--tuning`` not one of the protocols, bad
            ``--params``, or (tasks named) a law whose plant kind does not fit a named task.
    """
    suite = load_suite(SUITE)
    if tuning is not None and tuning not in TUNINGS:
        raise FunnelMjError(f"--tuning {tuning!r}: allowed: {list(TUNINGS)}")
    if n is not None and n < 1:
        raise FunnelMjError(f"--n {n}: must be an integer >= 1")
    by_task = {t.name: t for t in suite.task}
    unknown = [t for t in tasks if t not in by_task]
    if unknown:
        raise FunnelMjError(f"--task {unknown[0]!r}: unknown; tasks of {SUITE}: {sorted(by_task)}")
    packaged = {e.name: e for e in suite.law}
    chosen: list[Law] = []
    for name in laws or [e.name for e in suite.law if e.quick or not quick]:
        if name in packaged:
            ctl, sets, kind = law_source(packaged[name])
            chosen.append(Law(name, ctl, sets, kind))
        elif ":" in name:
            chosen.append(user_law(name, params or {}, tuning, plant))
        else:
            raise FunnelMjError(
                f"law {name!r}: unknown; packaged laws: {sorted(packaged)} (or a user law "
                "file.py:Class)"
            )
    if params and not any(law.user for law in chosen):
        raise FunnelMjError("--params: only a user law (file.py:Class) takes parameters")
    if tuning is not None and not any(law.user for law in chosen):
        raise FunnelMjError("--tuning: only a user law declares it (packaged laws declare theirs)")
    plan = Plan(suite, quick, suite.seed if seed is None else int(seed), [], chosen)
    plan.suite = suite.model_copy(update={"seed": plan.seed})
    plan.tasks = [by_task[t] for t in tasks] if tasks else list(suite.task)
    kinds: dict[str, PlantKind] = {}
    for task in plan.tasks:
        try:
            kinds[task.name] = plant_kind(load_scenario(task.scenario, task.set))
        except FunnelMjError as exc:
            if task.needs is None:
                raise
            why = f"task needs '{task.needs}', which this build lacks ({exc})"
            plan.unavailable[task.name] = why
    for task in plan.tasks:
        size = task.size(quick) if n is None or task.n == 1 else n
        for law in chosen:
            pair = Pair(task, law, n=size)
            plan.pairs.append(pair)
            if task.name in plan.unavailable:
                pair.skipped = plan.unavailable[task.name]
                continue
            if law.plant != kinds[task.name]:
                why = (
                    f"law {law.name!r} is for the {law.plant} plant, task {task.name!r} is "
                    f"{kinds[task.name]}"
                )
                if tasks:
                    raise FunnelMjError(why)
                pair.skipped = why
                continue
            try:
                pair.scenario = pair_scenario(
                    plan.suite, task, law.controller, law.overrides, law.plant
                )
            except FunnelMjError as exc:
                raise FunnelMjError(f"law {law.name!r} on task {task.name!r}: {exc}") from None
    built: set[str] = set()
    for pair in plan.pairs:  # named tasks, user laws: the law's own checks before anything runs
        if pair.scenario is not None and (tasks or (pair.law.user and pair.law.name not in built)):
            built.add(pair.law.name)
            err = _fit(plan, pair)
            if err is not None:
                raise FunnelMjError(err)
    return plan


def _fit(plan: Plan, pair: Pair) -> str | None:
    """Build the pair once (the law's checks, its computed gains); None, or why it does not fit."""
    from ..scenario.factory import build

    assert pair.scenario is not None
    try:
        setup = build(pair.scenario)
    except FunnelMjError as exc:
        return f"law {pair.law.name!r} does not fit task {pair.task.name!r}: {exc}"
    report = getattr(setup.law, "tuning_report", None)
    if report is not None:
        plan.tuning_reports.setdefault(pair.law.name, {})[pair.task.name] = report
    return None


def _pct(x: np.ndarray, q: float) -> float | None:
    x = x[np.isfinite(x)]
    return float(np.percentile(x, q)) if x.size else None


def score(pair: Pair, table: dict[str, Any]) -> dict[str, Any]:
    """One scorecard row from a pair's sweep table."""
    sc = pair.scenario
    assert sc is not None
    kind = plant_kind(sc)
    err_key, unit = ERROR[kind]
    passed = np.asarray(table["passed"], bool)
    err = np.asarray(table[err_key], np.float64)
    row: dict[str, Any] = {
        "task": pair.task.name,
        "law": pair.law.name,
        "tuning": sc.tuning,
        "n": int(passed.size),
        "pass_rate": float(passed.mean()),
        "diverged": int(np.sum(np.asarray(table["failed"], bool))),
        "error": f"{err_key} [{unit}]",
        "error_p50": _pct(err, 50),
        "error_p90": _pct(err, 90),
    }
    if kind == "arm":
        row["link_error_p90_deg"] = _pct(np.asarray(table["max_abs_error_link_deg"]), 90)
    row["funnel_violation_rate"] = None  # share of plants whose customer funnel was left
    if "customer_funnel_violations" in table:
        cf = np.asarray(table["customer_funnel_violations"], np.float64)
        row["funnel_violation_rate"] = float(np.mean(np.nan_to_num(cf, nan=1.0) > 0))
    elif law_kind(sc.controller.kind).funnel:
        row["funnel_violation_rate"] = float(np.mean(np.asarray(table["funnel_violations"]) > 0))
    peak = np.asarray(table["peak_input"], np.float64)
    row["peak_input_max"] = float(np.nanmax(peak)) if np.isfinite(peak).any() else None
    energy = ENERGY[kind]
    row["energy_p50"] = _pct(np.asarray(table[energy], np.float64), 50) if energy in table else None
    chat = table.get("input_step_rms")
    row["chatter_p50"] = None if chat is None else _pct(np.asarray(chat, np.float64), 50)
    return row


def run_plan(plan: Plan, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run every pair; returns the scorecard (rows grouped by task, then tuning protocol)."""
    from ..sweeps.params import parse_vary
    from ..sweeps.rows import run_batch

    rows: list[dict[str, Any]] = []
    skipped: list[dict[str, str]] = []
    for task in plan.tasks:
        if progress is not None:
            progress(task.name)
        for pair in (p for p in plan.pairs if p.task is task):
            if pair.skipped is not None or pair.scenario is None:
                skipped.append({"task": task.name, "law": pair.law.name, "why": str(pair.skipped)})
                continue
            kind = pair.scenario.controller.kind
            reported = plan.tuning_reports.get(pair.law.name, {})
            if kind in ("pid_nominal", "pid_relay") and task.n == 1 and task.name not in reported:
                pair.skipped = _fit(plan, pair)  # its gains on the task's one plant, for the card
            if pair.skipped is None:
                vary = parse_vary(task.vary, pair.scenario)
                try:
                    table = run_batch(pair.scenario, vary, plan.seed, range(pair.n))
                except FunnelMjError as exc:  # the law's own checks refuse this task's plant
                    pair.skipped = f"law {pair.law.name!r} does not fit task {task.name!r}: {exc}"
            if pair.skipped is not None:
                skipped.append({"task": task.name, "law": pair.law.name, "why": pair.skipped})
                continue
            rows.append(score(pair, table))
    rows.sort(key=lambda r: (r["task"], TUNINGS.index(r["tuning"]), r["law"]))
    order = {t.name: i for i, t in enumerate(plan.tasks)}
    rows.sort(key=lambda r: order[r["task"]])
    family = {p.task.name: p.n for p in plan.pairs if p.task.n > 1}
    return {
        "suite": plan.suite.suite,
        "size": "quick" if plan.quick else "full",
        "seed": plan.seed,
        "family_plants": family,  # plants per family task (the suite's size or --n)
        "tasks": [
            {"name": t.name, "what": t.what, "scenario": t.scenario, "vary": t.vary, "set": t.set}
            for t in plan.tasks
        ],
        "laws": [
            {
                "name": law.name,
                "plant": law.plant,
                "controller": law.controller,
                "set": law.overrides,
                "tuning_report": plan.tuning_reports.get(law.name),
            }
            for law in plan.laws
        ],
        "definitions": {
            "pass_rate": "share of the task's plants that hold its bounds (the suite's, per plant "
            "kind; the same for every law)",
            "error_p50/p90": "percentiles over the plants of the worst channel's max |error|",
            "funnel_violation_rate": "share of plants whose error left the customer funnel (the "
            "scenario's own boundary, not a widened one; null: a law without a funnel)",
            "peak_input_max": "largest applied |input| over plants and channels [A, N·m or N]",
            "energy_p50": "median over plants of the integral of the sum of squared applied inputs "
            "[A²·s, N²·m²·s]; acc92: its control_effort",
            "chatter_p50": "median over plants of the worst channel's rms sample-to-sample change "
            "of the applied input [A, N·m]",
        },
        "rows": rows,
        "skipped": skipped,
    }


def all_passed(card: dict[str, Any]) -> bool:
    """True when every scored row held its bounds on every plant."""
    return all(math.isclose(r["pass_rate"], 1.0) for r in card["rows"])
