"""A run's output folder: summary, resolved scenario, traces, manifest, recording.

Every file appears atomically (temporary name in the same folder, then ``os.replace``).
"""

from __future__ import annotations

import json
import math
import platform
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from contextlib import ExitStack
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from .._atomic import atomic_path
from ..controllers.reldeg import FamilyLaw
from ..errors import FunnelMjError
from ..interrupts import deferred
from ..scenario import FunnelCfg, RelDegCfg, SampledCfg, dump_toml
from .columnar import write_traces_parquet
from .fairness import settings
from .metrics import Metrics, RunResult


def write_text_atomic(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` via a temporary file and a rename."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return path


def strict_json(obj: Any) -> str:
    """``obj`` as strict JSON (RFC 8259): NaN and ±infinity become ``null``.

    Python's ``json`` writes ``NaN``/``Infinity`` by default, which strict readers (browsers,
    ``jq``, most non-Python parsers) reject; a metric that has no finite value reads ``null``.
    """

    def clean(x: Any) -> Any:
        if isinstance(x, float):
            return x if math.isfinite(x) else None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list | tuple):
            return [clean(v) for v in x]
        if isinstance(x, np.generic):
            return clean(x.item())
        if isinstance(x, np.ndarray):
            return clean(x.tolist())
        return x

    return json.dumps(clean(obj), indent=2, allow_nan=False)


def _version(pkg: str) -> str:
    try:
        return metadata.version(pkg)
    except metadata.PackageNotFoundError:
        return "not installed"


@cache
def _versions() -> dict[str, str]:
    """The installed versions of the packages a run depends on (looked up once per process)."""
    pkgs = ("funnel-mj", "mujoco", "numpy", "scipy", "rerun-sdk", "pydantic", "pyarrow")
    return {p: _version(p) for p in pkgs}


@cache
def _platform() -> str:
    return platform.platform()


def git_commit() -> str:
    """The git commit the package was built or runs from, or ``"unknown"``.

    From a source checkout (the package folder beside the project's ``pyproject.toml``):
    ``git rev-parse HEAD`` there, ``-dirty`` appended when tracked files differ. From an
    installed wheel: the commit the build hook (``hatch_build.py``) recorded in
    ``funnel_mj/_build_commit.txt``. A package inside some other git repository (a virtual
    environment in a user's project) never reports that repository's commit.
    """
    here = Path(__file__).resolve().parents[1]  # the funnel_mj package folder
    project = here.parent / "pyproject.toml"
    if project.is_file() and 'name = "funnel-mj"' in project.read_text(encoding="utf-8"):
        commit = _git(here, "rev-parse", "HEAD")
        if len(commit) == 40:
            dirty = _git(here, "status", "--porcelain", "--untracked-files=no")
            return commit + ("-dirty" if dirty else "")
    recorded = here / "_build_commit.txt"
    if recorded.is_file():
        return recorded.read_text(encoding="utf-8").strip() or "unknown"
    return "unknown"


def _git(here: Path, *args: str) -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(here), *args],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def manifest(result: RunResult, commit: str | None = None) -> dict[str, Any]:
    """Versions, seed, commit (``git_commit()`` unless given) and timing of a run."""
    return {
        "scenario": result.scenario.name,
        "seed": result.scenario.seed,
        "git_commit": git_commit() if commit is None else commit,
        "python": sys.version.split()[0],
        "platform": _platform(),
        "versions": dict(_versions()),
        "timestep_s": result.setup.dt,
        "control_period_s": result.setup.control_dt,
        "control_every": result.scenario.timing.control_every,
        "n_steps": result.setup.n_steps,
    }


def summary(result: RunResult, metrics: Metrics, failure: str | None = None) -> dict[str, Any]:
    """The run's summary (what ``summary.json`` holds); ``failure``: why a run stopped early
    (its rows up to there: ``passed`` false, ``failure`` the reason)."""
    sc = result.scenario
    out: dict[str, Any] = {
        "scenario": sc.name,
        "description": sc.description,
        "kind": sc.plant_kind,
        "controller": sc.controller.kind
        + (f"_{mode}" if (mode := getattr(sc.controller, "mode", None)) else ""),
        "passed": metrics.passed and failure is None,
        "tuning": sc.tuning,
        "init_mode": sc.init.mode,
        "model_based_init": sc.init.model_based,
        "bounds": metrics.bounds,
        "channels": metrics.channels,
        "funnel_violations": metrics.values["funnel_violations"],
        "customer_funnel": metrics.values["customer_funnel"],
        "max_gain": None if (g := metrics.values.get("max_gain")) is None else max(g),
        "metrics": metrics.values,
        "init": result.start,
        "engine": result.engine,  # the law compiled into the loop, or called from it (python)
        "settings": settings(sc),
    }
    if failure is not None:
        out["failure"] = failure
    if "intermediate_exits" in metrics.values:  # BIR21 / sampled-data FC, k ≥ 2
        out["intermediate_exits"] = {
            k.removeprefix("intermediate_exits_"): x
            for k, x in metrics.values.items()
            if k.startswith("intermediate_exits_e")
        } | {"any": metrics.values["intermediate_exits"]}
    law = result.setup.law
    est = law.estimate_report() if isinstance(law, FamilyLaw) else None
    if est is not None:  # BIR21 with a DT1 derivative: its placeholder samples are flagged
        out["derivative_estimate"] = est
        for t in est["placeholder_t_s"][:3]:
            out.setdefault("warnings", []).append(
                f"{est['signal'].split(' (')[0]} at t = {t:.6g} s is a placeholder 0 (the DT1 "
                "filter starts there; a derivative needs two samples)"
            )
    for key in ("max_funnel_widening", "widened_s"):
        if key in metrics.values:  # saturation-aware FC
            out[key] = metrics.values[key]
    # every run says whether its controller uses a plant model (computed torque does)
    out["model_based_controller"] = bool(
        metrics.values.get("model_based_controller", False) or sc.model_based_controller
    )
    if (report := getattr(result.setup.law, "tuning_report", None)) is not None:
        out["tuning_report"] = report  # gains a law computed itself, and how
    c = sc.controller
    if isinstance(c, FunnelCfg | RelDegCfg) and c.boundary.mu is not None:
        out["funnel"] = {"mu_rad": c.boundary.mu, "f0_rad": c.boundary.f0}
    if isinstance(c, SampledCfg) and not sc.is_two_mass:
        from ..modelbased.sampling_bound import sampled_report

        out["sampled_data"] = sampled_report(result.setup, c.bound_margin, sc.timing.control_every)
        out["warnings"] = out.get("warnings", []) + out["sampled_data"]["warnings"]
    if result.violations.time:
        v = result.violations
        out["violations"] = {
            "time_s": v.time[:100],
            "channel": v.channel[:100],
            "margin": v.margin[:100],
        }
    return out


def write_run(
    result: RunResult,
    metrics: Metrics,
    out_dir: Path,
    *,
    record: bool = True,
    failure: str | None = None,
) -> dict[str, Path]:
    """Write the output folder of one run; returns name → path.

    SIGINT/SIGTERM during the writing are held until the folder is complete
    (:func:`funnel_mj.interrupts.deferred`), then raised as ``KeyboardInterrupt``. A write
    that fails (disk full, file too large, read-only) removes the run's files from
    ``out_dir`` (and ``out_dir`` itself when that leaves it empty).

    Raises:
        FunnelMjError: ``--out runs/x: cannot write traces.parquet (No space left on device);
            nothing kept``.
    """
    with deferred():
        try:
            return _write_run(result, metrics, out_dir, record=record, failure=failure)
        except OSError as exc:
            _remove_run_files(out_dir)
            name = Path(exc.filename).name if exc.filename else ""
            if name.startswith(".") and name.endswith(".tmp"):  # atomic_path's temporary
                name = name[1:].rsplit(".", 2)[0]
            what = f" {name}" if name else ""
            raise FunnelMjError(
                f"--out {out_dir}: cannot write{what} ({exc.strerror or exc}); nothing kept"
            ) from None


RUN_FILES = ("summary.json", "manifest.json", "scenario.toml", "traces.parquet", "recording.rrd")


def _remove_run_files(out_dir: Path) -> None:
    """Remove a run folder's files and temporaries (and the folder, when that empties it)."""
    if not out_dir.is_dir():
        return
    for p in out_dir.iterdir():
        tmp = p.name.startswith(".") and p.name.endswith(".tmp")
        if p.is_file() and (p.name in RUN_FILES or tmp):
            p.unlink(missing_ok=True)
    try:
        out_dir.rmdir()
    except OSError:
        pass  # holds other files


def _write_run(
    result: RunResult,
    metrics: Metrics,
    out_dir: Path,
    *,
    record: bool = True,
    failure: str | None = None,
) -> dict[str, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    summ = summary(result, metrics, failure)
    summary_text = strict_json(summ)
    scenario_text = dump_toml(result.scenario)
    files: dict[str, Path] = {}
    # Worker threads write the Parquet file (pyarrow encodes and writes without the GIL) and
    # wait for git, while this thread hands the recording to rerun (Python work that needs
    # the GIL) and rerun's own threads encode the .rrd. The executor is entered first, so on
    # any exception its file is complete (or removed) before this function returns.
    with ThreadPoolExecutor(2, thread_name_prefix="funnel_mj-out") as pool, ExitStack() as stack:
        traces = pool.submit(write_traces_parquet, result.traces, out_dir / "traces.parquet")
        commit = pool.submit(git_commit)
        if record:
            from .recording import recording_written  # rerun is imported only when recording

            # the exit of the stack waits for rerun, writes the footer and renames the file
            files["recording"] = stack.enter_context(
                recording_written(
                    out_dir / "recording.rrd",
                    result.traces,
                    model=result.setup.plant.model,
                    documents={"scenario.toml": scenario_text, "summary.json": summary_text},
                    kind=summ["kind"],
                    settle=result.settle,
                )
            )
        files["scenario"] = write_text_atomic(out_dir / "scenario.toml", scenario_text)
        files["manifest"] = write_text_atomic(
            out_dir / "manifest.json", json.dumps(manifest(result, commit.result()), indent=2)
        )
        files["traces"] = traces.result()
    # the summary last: its presence marks a complete folder
    files["summary"] = write_text_atomic(out_dir / "summary.json", summary_text)
    return files
