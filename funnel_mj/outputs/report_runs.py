"""Run folders for the report: loading, the reader's names and bounds, figure file names.

No matplotlib here (:mod:`funnel_mj.outputs.report` draws). A run folder holds ``traces.parquet``
and ``summary.json`` (at least ``scenario``, ``kind``, ``controller``), and usually the resolved
``scenario.toml``, read for the PI and the ERC tube's μ.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..engine.traces import Traces
from ..errors import FunnelMjError
from .columnar import traces_from_parquet

_KINDS = ("arm", "two_mass", "acc92")
_ARM_ROWS = {
    "positions": ("tracking/reference", "tracking/position_link", "tracking/position_motor"),
    "position errors": ("tracking/error_motor", "tracking/error_link"),
    "auxiliary errors": ("funnel/error",),
    "gains": ("funnel/gain",),
}


@dataclass
class RunFolder:
    folder: Path
    traces: Traces
    summary: dict[str, Any]

    @property
    def title(self) -> str:
        return f"{self.summary['controller']} — {self.summary['scenario']}"

    def has(self, *names: str) -> bool:
        return any(n in self.traces for n in names)


def load_run(folder: Path) -> RunFolder:
    summary_path, parquet = folder / "summary.json", folder / "traces.parquet"
    for f in (summary_path, parquet):
        if not f.is_file():
            raise FunnelMjError(f"report: run folder {folder} has no {f.name}")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
    except (ValueError, OSError) as exc:  # JSONDecodeError and UnicodeDecodeError are ValueErrors
        raise FunnelMjError(f"report: {summary_path}: not a valid summary.json ({exc})") from None
    if not isinstance(summary, dict):
        raise FunnelMjError(f"report: {summary_path}: expected a JSON object")
    missing = [k for k in ("scenario", "kind", "controller") if k not in summary]
    if missing:
        raise FunnelMjError(f"report: {summary_path} lacks keys {missing}")
    if summary["kind"] not in _KINDS:
        raise FunnelMjError(
            f"report: {summary_path}: kind = {summary['kind']!r}; allowed: {list(_KINDS)}"
        )
    try:
        traces = traces_from_parquet(parquet)
    except (OSError, ValueError, KeyError, TypeError) as exc:  # pyarrow's errors derive from these
        msg = " ".join(str(exc).split())[:200]
        raise FunnelMjError(f"report: {parquet}: not a readable traces file ({msg})") from None
    return RunFolder(folder, traces, summary)


def mu_of(summary: dict[str, Any]) -> np.ndarray:
    funnel = summary.get("funnel")
    if isinstance(funnel, dict) and funnel.get("mu_rad") is not None:
        return np.unique(np.atleast_1d(np.asarray(funnel["mu_rad"], dtype=np.float64)))
    return np.zeros(0)


_NAMES = {
    "funnel_mimo": "FC MIMO",
    "funnel_siso": "FC SISO",
    "erc": "ERC SISO",
    "ppi": "P-PI cascade (RobotR3)",
    "pid": "PID",
    "lq": "LQ + integral action",
    "computed_torque": "Computed torque (model-based)",
}


def scenario_of(run: RunFolder) -> dict[str, Any]:
    """The run's resolved ``scenario.toml`` (SI), or {} when the folder has none."""
    f = run.folder / "scenario.toml"
    try:
        return tomllib.loads(f.read_text(encoding="utf-8")) if f.is_file() else {}
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):
        return {}


_ROBOTS = {"manutec_r3": "Manutec r3", "two_mass": "two-mass servo", "acc92": "ACC benchmark"}


def robot_of(run: RunFolder) -> str | None:
    """The plant a run simulates: the packaged model's name, or the MJCF/URDF file's stem."""
    model = scenario_of(run).get("model", {})
    if model.get("name"):
        return _ROBOTS.get(str(model["name"]), str(model["name"]))
    for key in ("urdf", "path"):
        if model.get(key):
            return Path(str(model[key])).stem
    return None


def mixed_robots(runs: list[RunFolder]) -> str | None:
    """A warning when the runs simulate different robots (names or joints differ), else None."""
    names = [robot_of(r) for r in runs]
    key = "tracking/error_motor"
    joints = {tuple(r.traces.channels[key]) for r in runs if key in r.traces}
    known = {n for n in names if n is not None}
    if len(known) < 2 and len(joints) < 2:
        return None
    listed = ", ".join(f"{r.folder.name}: {n or '?'}" for r, n in zip(runs, names, strict=True))
    return f"different robots side by side ({listed}): compare with care"


def column_title(run: RunFolder) -> str:
    """``<robot> — <controller>``, e.g. ``Manutec r3 — FC MIMO + PI``."""
    robot = robot_of(run)
    return f"{robot} — {display_name(run)}" if robot else display_name(run)


def display_name(run: RunFolder) -> str:
    """A reader's name for the controller: ``FC MIMO + PI``, ``ERC SISO + PI``, ``P-PI ...``."""
    ctl = str(run.summary["controller"])
    name = _NAMES.get(ctl, ctl)
    cfg = scenario_of(run).get("controller", {})
    pi = cfg.get("t_i_s") is not None
    name += " + PI" if pi and ctl in ("funnel_mimo", "funnel_siso", "erc") else ""
    return name + (", saturation-aware" if "saturation" in cfg else "")


def accuracy(run: RunFolder) -> float | None:
    """The funnel's μ or the ERC tube's μ [rad]; None for a law without one."""
    mu = mu_of(run.summary)
    if mu.size:
        return float(mu.max())
    ctl = scenario_of(run).get("controller", {})
    return float(ctl["mu"]) if ctl.get("kind") == "erc" and "mu" in ctl else None


def bound_deg(run: RunFolder) -> float | None:
    b = run.summary.get("bounds", {}).get("max_abs_error_motor_deg")
    return float(b["limit"]) if isinstance(b, dict) and b.get("limit") is not None else None


def load_steps(run: RunFolder) -> list[tuple[float, float]]:
    """(time, new load torque) at every change of the recorded load torque."""
    if "servo/load_torque" not in run.traces:
        return []
    m, t = run.traces["servo/load_torque"][:, 0], run.traces.time
    idx = np.nonzero(np.abs(np.diff(m)) > 1e-9)[0] + 1
    return [(float(t[i]), float(m[i])) for i in idx]


def figure_name(kind: str, runs: list[RunFolder]) -> str:
    """``<kind>__<run folder>+<run folder>….png``: other runs never overwrite this figure.

    The run folders' names, in the order given, identify the figure; the same runs give the same
    name (a redraw replaces it). Past 120 characters the list is cut and a hash of the full
    list keeps the name unique.
    """
    names = [r.folder.resolve().name or "run" for r in runs]
    joined = "+".join(names)
    if len(joined) > 120:
        digest = hashlib.sha1("\0".join(str(r.folder.resolve()) for r in runs).encode())
        joined = f"{joined[:100]}+{len(names)}runs-{digest.hexdigest()[:8]}"
    return f"{kind}__{joined}.png"
