"""``funnel-mj sweep-table DIR…``: one comparison row per finished arm sweep, with failure causes.

Per sweep: pass rate, p50 / p90 of the worst-axis motor-side error, the plants that left the
funnel, and why plants failed: ``diverged`` (MuJoCo error or bad-state warning), ``at the limit``
(a current reached it) or ``below the limit`` (model error for computed torque, tuning otherwise).
"""

from __future__ import annotations

import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import FunnelMjError
from ..outputs.columnar import read_sweep_table


def sweep_row(folder: str | Path) -> dict[str, Any]:
    """The comparison row of the sweep in ``folder``."""
    from ..scenario import validate

    d = Path(folder)
    if not (d / "sweep.parquet").is_file() or not (d / "sweep.json").is_file():
        raise FunnelMjError(f"sweep-table: {d} holds no finished sweep (sweep.parquet, sweep.json)")
    t, _ = read_sweep_table(d / "sweep.parquet")
    import tomllib

    sc = validate(tomllib.loads(json.loads((d / "sweep.json").read_text())["scenario_toml"]))
    if "max_abs_error_motor_deg" not in t:
        kind = "two-mass servo" if sc.is_two_mass else "acc92" if sc.is_acc92 else "non-arm"
        raise FunnelMjError(
            f"sweep-table: {d} is a {kind} sweep ({sc.name}); sweep-table compares arm sweeps "
            "(motor-side error in degrees); its table: funnel-mj report or the sweep's summary.json"
        )
    lim_cfg = getattr(sc.plant, "current_limit_a", None)
    lim = np.inf if lim_cfg is None else float(np.min(np.asarray(lim_cfg, np.float64)))
    passed, failed = np.asarray(t["passed"], bool), np.asarray(t["failed"], bool)
    err = np.asarray(t["max_abs_error_motor_deg"], np.float64)
    at_limit = np.asarray(t["peak_input"], np.float64) >= lim * (1 - 1e-9)
    bad = ~passed & ~failed
    funnel = sc.controller.kind in ("funnel", "erc")
    return {
        "folder": str(d),
        "scenario": sc.name,
        "model_based_controller": sc.model_based_controller,
        "tuning": sc.tuning,
        "n": int(passed.size),
        "passed": int(passed.sum()),
        "p50_deg": float(np.nanpercentile(err, 50)),
        "p90_deg": float(np.nanpercentile(err, 90)),
        "max_deg": float(np.nanmax(err)),
        "funnel_left": int(np.sum(np.asarray(t["funnel_violations"]) > 0)) if funnel else None,
        "customer_left": (  # plants that left the scenario's own ∂F_des (not a widened funnel)
            int(np.sum(np.asarray(t["customer_funnel_violations"], np.float64) > 0))
            if "customer_funnel_violations" in t
            else None
        ),
        "failed_diverged": int(failed.sum()),
        "failed_at_limit": int(np.sum(bad & at_limit)),
        "failed_below_limit": int(np.sum(bad & ~at_limit)),
    }


def pass_by_bins(folder: str | Path, key: str, edges: list[float]) -> list[tuple[int, float]]:
    """(plants, pass rate) of the sweep in ``folder`` per bin ``edges[i] ≤ key < edges[i+1]``."""
    t, _ = read_sweep_table(Path(folder) / "sweep.parquet")
    if key not in t:
        raise FunnelMjError(f"--bins {key}: not a column of the sweep; varied: {sorted(t)[:12]}")
    x, ok = np.asarray(t[key], np.float64), np.asarray(t["passed"], bool)
    out = []
    for lo, hi in itertools.pairwise(edges):
        sel = (x >= lo) & ((x < hi) if hi != edges[-1] else (x <= hi))
        out.append((int(sel.sum()), float(ok[sel].mean()) if sel.any() else float("nan")))
    return out


def bin_rows(folders: list[str], key: str, edges: list[float]) -> list[dict[str, Any]]:
    """Per bin of ``key``: its edges, the plants and each sweep's pass rate (NaN: none)."""
    cols = {f: pass_by_bins(f, key, edges) for f in folders}
    return [
        {
            "key": key, "low": lo, "high": hi, "plants": cols[folders[0]][i][0],
            "pass_rate": {Path(f).name: (None if c[i][1] != c[i][1] else c[i][1])
                          for f, c in cols.items()},
        }
        for i, (lo, hi) in enumerate(itertools.pairwise(edges))
    ]  # fmt: skip


def format_bins(folders: list[str], key: str, edges: list[float]) -> str:
    """Pass rate per bin of ``key`` (rows) for each sweep (columns), as a Markdown table."""
    cols = [pass_by_bins(f, key, edges) for f in folders]
    head = f"| {key} | plants | " + " | ".join(Path(f).name for f in folders) + " |"
    lines = [head, "|" + "---|" * (len(folders) + 2)]
    for i, (lo, hi) in enumerate(itertools.pairwise(edges)):
        cells = " | ".join(f"{100.0 * c[i][1]:.1f} %" for c in cols)
        lines.append(f"| {lo:g}–{hi:g} | {cols[0][i][0]} | {cells} |")
    return "\n".join(lines)


def format_rows(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table."""
    head = (
        "| sweep | pass rate | max motor error p50 / p90 / max [°] | plants that left the funnel "
        "| plants that left the customer funnel "
        "| failing: at the current limit / below it / diverged |\n|---|---|---|---|---|---|"
    )
    lines = [head]
    for r in rows:
        left = "–" if r["funnel_left"] is None else str(r["funnel_left"])
        cust = "–" if r.get("customer_left") is None else str(r["customer_left"])
        lines.append(
            f"| {Path(r['folder']).name} ({r['scenario']}) | "
            f"{100.0 * r['passed'] / r['n']:.1f} % ({r['passed']}/{r['n']}) | "
            f"{r['p50_deg']:.3f} / {r['p90_deg']:.3f} / {r['max_deg']:.1f} | {left} | {cust} | "
            f"{r['failed_at_limit']} / {r['failed_below_limit']} / {r['failed_diverged']} |"
        )
    return "\n".join(lines)
