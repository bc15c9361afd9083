"""One sweep chunk: every plant run by the single-run engine, on a thread pool, into table rows.

Each plant gets a Setup from :class:`~funnel_mj.sweeps.plants.SweepPlants`, runs through
:func:`~funnel_mj.runner.simulation.simulate` and is scored by
:func:`~funnel_mj.outputs.metrics.compute_metrics`: the code of a single run. Threads, not a numba
``prange``: the compiled loop releases the GIL, and only a single entry into the engine keeps rows
equal to single runs. A failed plant is a row with ``failed``, ``reason`` and ``fail_time_s``.
"""

from __future__ import annotations

import math
import os
import re
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from typing import Any

import numpy as np

from ..controllers import FunnelLaw
from ..controllers.reldeg import FamilyLaw
from ..controllers.saturation import widening_stats
from ..errors import FunnelMjError
from ..outputs.metrics import check_bounds, compute_metrics
from ..plants.arm import ArmPlant
from ..runner.simulation import simulate
from ..scenario import Scenario, StepsCfg
from .params import TIMING_KEYS, Columns, Distribution, draw_parameters, noise_rng
from .plants import SweepPlants

_ACC92 = ("settling_time_s", "peak_abs_input", "control_effort", "max_abs_x2")
_WIDE = ("max_funnel_widening", "widened_s")
_CUSTOMER = ("violations", "time_outside_s", "worst_ratio")
_EFFORT = ("control_energy", "input_step_rms")  # arm and two-mass rows (funnel_mj.outputs.metrics)
_CHECK_ROWS = 256  # samples between a running plant's checks for a stop request


class _Stopped(Exception):
    """A plant's run ended early because the chunk was interrupted."""


_TIME = re.compile(r"\bat t = (-?[0-9.eE+-]+) s")


def run_batch(
    sc: Scenario,
    vary: dict[str, Distribution],
    seed: int,
    sims: Sequence[int],
    nthread: int = 0,
    progress: Callable[[float], None] | None = None,
    stats: dict[str, float] | None = None,
) -> Columns:
    """Run simulations ``sims`` of a sweep; returns their table rows (in the order of ``sims``).

    Args:
        sc: the scenario (its bounds score each simulation).
        vary: from :func:`~funnel_mj.sweeps.params.parse_vary`.
        seed: sweep seed (parameters and noise of simulation i depend on (seed, i) only).
        sims: the simulation indices of this chunk.
        nthread: threads (0: :func:`threads`).
        progress: called with the finished fraction of this chunk, in the calling thread.
        stats: filled with ``setup_s`` (nominal build, draws), ``plant_setup_s`` (per-plant
            Setups, summed over plants), ``loop_s`` (the engine's run loops, summed) and
            ``wall_s`` [s].
    """
    t0 = time.perf_counter()
    idx = [int(i) for i in sims]
    cols = draw_parameters(vary, seed, idx)
    every = np.asarray(cols.get("control_every", np.full(len(idx), sc.timing.control_every)))
    periods = {k: _at_period(sc, int(k)) for k in set(every.tolist())}
    plants = SweepPlants(sc, cols, len(idx))
    names = _metric_names(sc, plants)
    spent: dict[str, list[float]] = {"plant_setup_s": [], "loop_s": []}  # list.append: atomic
    stop = threading.Event()

    def check(_tr: Any, _start: int, _stop: int) -> None:  # a "live sink": stop on Ctrl-C
        if stop.is_set():
            raise _Stopped

    def one(j: int) -> dict[str, Any]:
        sc_j = periods[int(every[j])]
        t = time.perf_counter()
        setup = plants.setup(j, sc_j, noise_rng(seed, idx[j]))
        spent["plant_setup_s"].append(time.perf_counter() - t)
        try:
            res = simulate(sc_j, setup=setup, progress=False, live=check, live_every=_CHECK_ROWS)
        except _Stopped:
            return {}
        except FunnelMjError as exc:  # SimulationError, non-finite error, outside the funnel
            m = _TIME.search(str(exc))
            row = {"failed": True, "reason": str(exc), "t": float(m.group(1)) if m else 0.0}
            part = exc.partial  # metrics up to the failure, where it ran
            return row | ({"values": compute_metrics(part).values} if part is not None else {})
        spent["loop_s"].append(res.wall_time_s)
        return {"failed": False, "values": compute_metrics(res).values}

    t1 = time.perf_counter()
    rows = _map(one, len(idx), nthread or threads(), progress, stop)
    if stats is not None:
        stats |= {k: sum(v) for k, v in spent.items()}
        stats |= {"setup_s": t1 - t0, "wall_s": time.perf_counter() - t0}
    law = plants.nominal.law
    funnel = isinstance(law, FunnelLaw | FamilyLaw)
    table = _table(sc, names, widening_stats(law) is not None, funnel, idx, cols, rows)
    if "control_every" in cols:
        dt = plants.nominal.dt
        table["control_every"] = every.astype(np.int64)
        table["control_period_s"] = np.array([int(k) * dt for k in every.tolist()])
    return table


def threads() -> int:
    """The default thread count: the CPUs this process may run on (``os.cpu_count()`` when the
    platform cannot say)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def _at_period(sc: Scenario, k: int) -> Scenario:
    if k == sc.timing.control_every:
        return sc
    return sc.model_copy(update={"timing": sc.timing.model_copy(update={"control_every": k})})


def _map(
    one: Callable[[int], dict[str, Any]],
    n: int,
    nthread: int,
    progress: Callable[[float], None] | None,
    stop: threading.Event,
) -> list[dict[str, Any]]:
    """``one(j)`` for j < n on ``nthread`` threads; progress after each, in this thread.

    An exception here (Ctrl-C, a progress callback raising) sets ``stop``: the running plants
    end at their next check (every ``_CHECK_ROWS`` samples), the others do not start.
    """
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    if nthread <= 1 or n <= 1:
        for j in range(n):
            out[j] = one(j)
            if progress is not None:
                progress((j + 1) / n)
        return out
    pool, finished_all = ThreadPoolExecutor(max_workers=min(nthread, n)), False
    try:
        # at most 2 per thread in flight: a Ctrl-C (or a progress callback raising) stops soon
        pending: dict[Future[dict[str, Any]], int] = {}
        nxt, done = 0, 0
        while done < n:
            while nxt < n and len(pending) < 2 * nthread:
                pending[pool.submit(one, nxt)] = nxt
                nxt += 1
            # a timeout: a signal caught by a worker thread wakes no blocked wait, so look often
            finished, _ = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
            for fut in finished:
                out[pending.pop(fut)] = fut.result()
                done += 1
                if progress is not None:
                    progress(done / n)
        finished_all = True
    finally:
        if not finished_all:
            stop.set()
        pool.shutdown(wait=True, cancel_futures=True)
    return out


def _metric_names(sc: Scenario, plants: SweepPlants) -> list[str]:
    """The metric columns of a row (fixed by the scenario, whatever a simulation does)."""
    p, law = plants.nominal.plant, plants.nominal.law
    r = law.params.relative_degree if isinstance(law, FamilyLaw) else 1
    exits = ["intermediate_exits", *(f"intermediate_exits_e{k}" for k in range(2, r + 1))]
    family = exits if r >= 2 else []  # BIR21 / sampled-data FC: ‖e_k‖ ≥ 1, k ≥ 2
    if sc.is_acc92:
        return [*_ACC92, "max_pole_real_1_s", "stable", "peak_input", *family]
    if isinstance(p, ArmPlant):
        names = []
        for key in ("motor", "link"):
            names += [f"max_abs_error_{key}_deg[{j}]" for j in p.joint_names]
            names.append(f"max_abs_error_{key}_deg")
        return [*names, "peak_input", *_EFFORT, *family]
    settled = ["max_abs_error_load_settled_rad_s"] if isinstance(sc.reference, StepsCfg) else []
    return ["max_abs_error_load_rad_s", "iae_load_rad", *settled, "peak_input", *_EFFORT, *family]


def _metrics(v: dict[str, Any], names: list[str], joints: list[str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in names:
        base, _, joint = name.partition("[")
        if joint:
            out[name] = v[base][joints.index(joint[:-1])]
        elif name in ("peak_input", "max_abs_error_motor_deg", "max_abs_error_link_deg"):
            out[name] = max(v[name])
        elif name == "input_step_rms":  # the worst channel's chatter
            out[name] = max(v[name])
        elif name == "control_energy":  # ∫ Σ u² dt over the channels
            out[name] = math.fsum(v[name])
        else:
            x = v[name]
            out[name] = x[0] if isinstance(x, list) else x
    return out


def _table(
    sc: Scenario,
    names: list[str],
    widening: bool,
    funnel: bool,
    sims: list[int],
    params: Columns,
    rows: list[dict[str, Any]],
) -> Columns:
    ok_names = list(check_bounds(sc.bounds, {}))
    joints = [n[len("max_abs_error_motor_deg[") : -1] for n in names if "motor_deg[" in n]
    metric: dict[str, list[Any]] = {k: [] for k in names}
    extra: dict[str, list[Any]] = {"funnel_violations": [], "max_gain": []}
    wide: dict[str, list[float]] = {k: [] for k in _WIDE} if widening else {}
    cust: dict[str, list[Any]] = {f"customer_funnel_{k}": [] for k in _CUSTOMER} if funnel else {}
    oks: dict[str, list[bool]] = {k: [] for k in ok_names}
    for r in rows:
        v = r.get("values")
        if v is None:  # failed: no metrics
            for k in names:
                metric[k].append(False if k == "stable" else math.nan)
            extra["funnel_violations"].append(0 if funnel else None)
            extra["max_gain"].append(math.nan)
            for k in wide:
                wide[k].append(math.nan)
            for k in cust:
                cust[k].append(None)
            for k in oks:
                oks[k].append(False)
            continue
        for k, x in _metrics(v, names, joints).items():
            metric[k].append(x)
        fv = v["funnel_violations"]
        extra["funnel_violations"].append(None if fv is None else int(fv))
        cf = v.get("customer_funnel") or {}
        for k in cust:
            cust[k].append(cf.get(k.removeprefix("customer_funnel_")))
        extra["max_gain"].append(max(v.get("max_gain") or [math.nan]))  # worst channel
        for k in wide:
            wide[k].append(float(v[k]))
        for k, b in check_bounds(sc.bounds, v).items():
            oks[k].append(bool(b["ok"]))
    failed = np.array([r["failed"] for r in rows], dtype=bool)
    out: Columns = {"sim": np.asarray(sims, np.int64)}
    out |= {k: np.asarray(v) for k, v in params.items() if k not in TIMING_KEYS}
    out |= {k: np.asarray(v, bool if k == "stable" else np.float64) for k, v in metric.items()}
    # a law without a funnel: None (null in Parquet), never 0
    out["funnel_violations"] = (
        np.asarray(extra["funnel_violations"], np.int64)
        if funnel
        else np.array(extra["funnel_violations"], dtype=object)
    )
    for k, vals in cust.items():  # the scenario's own ∂F_des; NaN: failed before a sample
        out[k] = np.array([math.nan if x is None else float(x) for x in vals], np.float64)
    out |= {k: np.asarray(v, np.float64) for k, v in wide.items()}  # saturation-aware FC
    out["max_gain"] = np.asarray(extra["max_gain"], np.float64)
    for k, v in oks.items():
        out[f"ok_{k}"] = np.asarray(v, bool)
    passed = np.ones(len(rows), bool)
    for k in oks:
        passed &= out[f"ok_{k}"]
    out["passed"] = passed & ~failed
    out["failed"] = failed
    out["fail_time_s"] = np.array([r["t"] if r["failed"] else math.nan for r in rows])
    out["reason"] = np.array([r.get("reason", "") for r in rows], dtype=object)
    out["tuning"] = np.array([sc.tuning] * len(rows), dtype=object)
    return out
