"""Feasibility of a reference under the current limit: the saturation level it needs (model-based).

The necessary part of every feasibility condition: along q*(t), the current that keeps a rigid arm
(springs stiff, Coulomb friction at full value) on the reference, from ``mj_inverse`` of the
*plant's* model, must stay within the limit. An analysis with the model, never used by a law; it
also reports the shortest feasible duration of the same move (``docs/saturation.md``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import mujoco
import numpy as np

from ..controllers.references import QuinticPTPReference, Reference
from ..errors import FunnelMjError
from ..modelbased.computed_torque import ComputedTorque, ComputedTorqueParams
from ..plants.arm import ArmPlant
from ..scenario import QuinticCfg, Scenario, load_scenario
from ..scenario.factory import build_plant, build_reference

FloatArray = np.ndarray


def needed_current(
    sc: Scenario, reference: Reference | None = None, step_s: float = 2e-3
) -> FloatArray:
    """max_t |i*(t)| per axis [A] of ``sc``'s plant along its (or the given) reference."""
    plant = build_plant(sc, np.random.default_rng(0))
    if not isinstance(plant, ArmPlant):
        raise FunnelMjError("feasibility: only arm scenarios (the two-mass servo has no gear)")
    model = plant.model
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    ref = reference if reference is not None else build_reference(sc)
    law = ComputedTorque(model, ComputedTorqueParams(friction_feedforward=False), ref, step_s)
    ts = np.arange(0.0, sc.timing.duration_s + 1e-12, step_s)
    ev = [ref.evaluate(float(t)) for t in ts]
    q, qd, qdd = (np.array([e[k] for e in ev]) for k in range(3))
    tau = law.torque(q, qd, qdd) + law.coulomb * np.sign(qd)
    return np.asarray(np.abs(tau / law.gear).max(axis=0))


def shortest_duration(sc: Scenario, limit: FloatArray, tol_s: float = 1e-3) -> float | None:
    """Shortest duration [s] of ``sc``'s quintic move with every |i*| within ``limit``."""
    r = sc.reference
    if not isinstance(r, QuinticCfg):
        return None

    def ok(d: float) -> bool:
        ref = QuinticPTPReference(r.start, r.end, d, r.start_time_s)
        timing = sc.timing.model_copy(update={"duration_s": r.start_time_s + d})
        return bool(np.all(needed_current(sc.model_copy(update={"timing": timing}), ref) <= limit))

    lo, hi = 0.05, 20.0
    if not ok(hi):
        return math.inf
    while hi - lo > tol_s:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if ok(mid) else (mid, hi)
    return hi


def report(name: str, overrides: list[str] | tuple[str, ...] = ()) -> dict[str, Any]:
    """Needed saturation level per axis, the limit, the verdict and the shortest admissible move."""
    sc = load_scenario(name, list(overrides))
    if sc.is_two_mass:
        raise FunnelMjError("feasibility: only arm scenarios (the two-mass servo has no gear)")
    need = needed_current(sc)
    lim_cfg = getattr(sc.plant, "current_limit_a", None)
    if lim_cfg is None:
        raise FunnelMjError("feasibility: plant.current_limit_a is not set (no saturation)")
    limit = np.broadcast_to(np.asarray(lim_cfg, np.float64), need.shape)
    out: dict[str, Any] = {
        "scenario": sc.name,
        "needed_current_a": need.tolist(),
        "current_limit_a": limit.tolist(),
        "feasible": bool(np.all(need <= limit)),
        "worst_axis": int(np.argmax(need / limit)) + 1,
        "needed_over_limit": float(np.max(need / limit)),
    }
    r = sc.reference
    if isinstance(r, QuinticCfg):
        out["reference_duration_s"] = float(r.duration_s)
        out["shortest_admissible_duration_s"] = shortest_duration(sc, limit)
    return out


def check_sweep(
    name: str,
    sweep_dir: str,
    overrides: tuple[str, ...] = (),
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Compare the condition with a sweep's rows: predicted infeasible vs saturated vs failed.

    Each row's plant is rebuilt from its parameters
    (:func:`~funnel_mj.sweeps.plants.plant_overrides`) and its needed current computed as in
    :func:`needed_current`; ``progress(done, total)`` is called after each row.
    """
    from pathlib import Path

    from ..outputs.columnar import read_sweep_table
    from ..sweeps.plants import plant_overrides

    sc = load_scenario(name, list(overrides))
    path = Path(sweep_dir) / "sweep.parquet"
    if not path.is_file():
        raise FunnelMjError(f"--sweep {sweep_dir}: no sweep.parquet there (a finished sweep)")
    table, _ = read_sweep_table(path)
    lim = float(np.max(np.asarray(getattr(sc.plant, "current_limit_a", np.inf))))
    ratio = np.zeros(len(table["sim"]))
    if progress is not None:
        progress(0, ratio.size)
    for i in range(ratio.size):
        row = load_scenario(name, [*overrides, *plant_overrides(sc, table, i)])
        ratio[i] = float(np.max(needed_current(row) / lim))
        if progress is not None:
            progress(i + 1, ratio.size)
    infeasible = ratio > 1.0
    saturated = np.asarray(table["peak_input"]) >= lim * (1 - 1e-9)
    passed = np.asarray(table["passed"], bool)
    return {
        "n": int(ratio.size),
        "predicted_infeasible": int(infeasible.sum()),
        "saturated": int(saturated.sum()),
        "failed_bounds": int((~passed).sum()),
        "infeasible_and_failed": int((infeasible & ~passed).sum()),
        "infeasible_but_passed": int((infeasible & passed).sum()),
        "feasible_but_failed": int((~infeasible & ~passed).sum()),
        "feasible_and_saturated": int((~infeasible & saturated).sum()),
        "needed_over_limit_of_failed": sorted(np.round(ratio[~passed], 3).tolist()),
    }


def format_report(rep: dict[str, Any]) -> str:
    """The report as a few text lines."""
    lines = [f"feasibility {rep['scenario']} (rigid locked-spring model of the plant, mj_inverse)"]
    lines.append(
        "  needed |i*| per axis [A]   " + " ".join(f"{x:.3f}" for x in rep["needed_current_a"])
    )
    lines.append(
        "  current limit [A]          " + " ".join(f"{x:.3f}" for x in rep["current_limit_a"])
    )
    verdict = "feasible" if rep["feasible"] else "NOT feasible"
    lines.append(
        f"  {verdict}: worst axis {rep['worst_axis']} needs {rep['needed_over_limit']:.3f} x limit"
    )
    if "shortest_admissible_duration_s" in rep:
        lines.append(
            f"  reference move {rep['reference_duration_s']:.3f} s; shortest admissible move of "
            f"the same shape {rep['shortest_admissible_duration_s']:.3f} s"
        )
    return "\n".join(lines)


def format_sweep(rep: dict[str, Any]) -> str:
    """:func:`check_sweep`'s counts as a table: the condition's verdict against the outcome."""
    n = rep["n"]
    infeasible, failed = rep["predicted_infeasible"], rep["failed_bounds"]
    rows = [
        (
            "predicted feasible",
            n - infeasible - rep["feasible_but_failed"],
            rep["feasible_but_failed"],
        ),
        ("predicted infeasible", rep["infeasible_but_passed"], rep["infeasible_and_failed"]),
    ]
    lines = [f"  sweep: {n} plants, each checked with its own needed |i*|; counts of plants"]
    lines.append(f"  {'':<24}{'passed':>8}{'failed':>8}")
    lines += [f"  {label:<24}{p:>8}{f:>8}" for label, p, f in rows]
    lines.append(f"  {'all':<24}{n - failed:>8}{failed:>8}")
    lines.append(
        f"  saturated (peak input at the limit): {rep['saturated']} plants, "
        f"{rep['feasible_and_saturated']} of them predicted feasible"
    )
    worst = rep["needed_over_limit_of_failed"]
    if worst:
        shown = " ".join(f"{x:.3g}" for x in worst[-8:])
        more = f" (the {len(worst) - 8} lowest not shown)" if len(worst) > 8 else ""
        lines.append(f"  needed/limit of the failed plants: {shown}{more}")
    return "\n".join(lines)
