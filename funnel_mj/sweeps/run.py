"""Many runs of one scenario: N randomised plants, each run by the single-run engine.

Each plant gets its own Setup (:mod:`funnel_mj.sweeps.plants`), runs through
:func:`funnel_mj.simulate` and is scored by :func:`funnel_mj.outputs.metrics.compute_metrics`, so a
row equals the single run of the same plant (``tests/test_sweep.py``). What ``--vary`` changes, the
seeds and failed rows: ``docs/howto/sweeps.md``.
"""

from __future__ import annotations

import errno
import json
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from ..errors import FunnelMjError
from ..scenario.factory import build
from .params import (
    Columns,
)
from .plan import SweepPlan as SweepPlan
from .plan import concat as concat
from .plan import make_plan as make_plan
from .plan import run_chunk as run_chunk
from .plants import plant_overrides
from .summary import by_period as by_period
from .summary import format_summary as format_summary
from .summary import summarize as summarize


def run_sweep(
    plan: SweepPlan,
    out: Path | None = None,
    *,
    nthread: int = 0,
    dask_address: str | None = None,
    dask_local: int | None = None,
    max_chunks: int | None = None,
    progress: Callable[[float], None] | None = None,
) -> Columns | None:
    """Run ``plan``, locally or on Dask; returns the table sorted by ``sim``, None if unfinished.

    With ``out``, every chunk's rows go to ``out/chunks/chunk_XXXX.parquet`` (atomically) as it
    finishes, finished chunks are skipped on a re-run (its manifest must match ``plan``'s), and
    the full table lands in ``out/sweep.parquet``.

    Args:
        plan: from :func:`make_plan`.
        out: output folder, or None to keep everything in memory.
        nthread: local threads (0: one per CPU this process may use).
        dask_address: scheduler address of a running Dask cluster.
        dask_local: start a LocalCluster of this many worker processes.
        max_chunks: stop after this many chunks of this call (an interruption, for tests).
        progress: called with the number of finished simulations (fractional within a chunk).

    Raises:
        FunnelMjError: ``out`` holds a different sweep.
    """
    from ..outputs.columnar import read_sweep_table, write_sweep_table

    done: dict[int, Columns] = {}
    finished: set[int] = set()
    if out is not None:
        finished = _prepare(out, plan)
    todo = [c for c in range(plan.n_chunks) if c not in finished][:max_chunks]
    base = float(sum(len(plan.chunk(c)) for c in finished))

    def store(index: int, rows: Columns) -> None:
        nonlocal base
        if out is not None:
            write_sweep_table(rows, out / "chunks" / f"chunk_{index:04d}.parquet")
        else:
            done[index] = rows
        finished.add(index)
        base += len(plan.chunk(index))
        if progress is not None:
            progress(base)

    if dask_address is not None or dask_local is not None:
        from .cluster import run_chunks_dask

        run_chunks_dask(plan, todo, store, address=dask_address, local_workers=dask_local)
    else:
        for c in todo:
            size = len(plan.chunk(c))
            inner = None if progress is None else (lambda f, s=size: progress(base + f * s))
            store(*run_chunk(plan, c, nthread, inner))
    if len(finished) < plan.n_chunks:
        return None
    if out is None:
        return concat([done[c] for c in sorted(done)])
    table = concat(
        [
            read_sweep_table(out / "chunks" / f"chunk_{c:04d}.parquet")[0]
            for c in range(plan.n_chunks)
        ]
    )
    write_sweep_table(
        table, out / "sweep.parquet", {"funnel_mj.sweeps.run": json.dumps(plan.manifest())}
    )
    return table


_OPTIONS = {"scenario": "SCENARIO", "seed": "--seed", "vary": "--vary", "n": "--n"}
_OPTIONS |= {"chunk_size": "--chunk"}


def check_resumable(out: Path, plan: SweepPlan) -> None:
    """Refuse an ``out`` that holds another sweep, naming the option that differs.

    Raises:
        FunnelMjError: ``--out runs/x: holds a sweep made with other arguments (--n: 100
            there, 50 here); ...``.
    """
    import tomllib

    from ..outputs.fairness import differing_keys

    path, want = out / "sweep.json", plan.manifest()
    if not path.is_file():
        return
    try:
        have = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise FunnelMjError(
            f"--out {out}: {path.name} cannot be read ({exc}); use another --out or delete it"
        ) from None
    what = []
    for key in want:
        if have.get(key) == want[key]:
            continue
        if key == "scenario_toml" and isinstance(have.get(key), str):
            try:
                old = tomllib.loads(have[key])
            except tomllib.TOMLDecodeError:
                old = {}
            new = tomllib.loads(want[key])
            diff = [d for d in differing_keys([old, new]) if d[0] != "seed"]  # named as --seed
            what += [f"{k} (scenario or --set): {_there_here(*v)}" for k, v in diff[:2]]
            what += [f"+{len(diff) - 2} more scenario keys"] if len(diff) > 2 else []
        elif key != "scenario_toml":
            what.append(f"{_OPTIONS.get(key, key)}: {_there_here(have.get(key), want[key])}")
    if what:
        raise FunnelMjError(
            f"--out {out}: holds a sweep made with other arguments ({'; '.join(what)}); "
            "re-run with its arguments to resume, or use another --out or delete the folder"
        )


def _there_here(there: object, here: object) -> str:
    from ..outputs.fairness import short_repr

    return f"{short_repr(there, 30)} there, {short_repr(here, 30)} here"


def _prepare(out: Path, plan: SweepPlan) -> set[int]:
    from ..outputs.run_folder import write_text_atomic

    check_resumable(out, plan)
    path = out / "sweep.json"
    if not path.is_file():
        write_text_atomic(path, json.dumps(plan.manifest(), indent=2))
    return finished_chunks(out)


def finished_chunks(out: Path) -> set[int]:
    """Indices of the chunk files in ``out/chunks`` (each written whole, atomically)."""
    chunks = out / "chunks"
    return {int(p.stem[6:]) for p in chunks.glob("chunk_*.parquet")} if chunks.is_dir() else set()


def _kept(plan: SweepPlan, out: Path) -> int:
    """Plants whose rows lie in ``out/chunks``."""
    return sum(len(plan.chunk(c)) for c in finished_chunks(out) if c < plan.n_chunks)


def _interrupted(plan: SweepPlan, out: Path) -> str:
    """What an interrupted sweep left in ``out`` (after ``interrupted: ``)."""
    kept = _kept(plan, out)
    if kept == 0:
        return (
            f"nothing kept (no chunk of {plan.chunk_size} plants had finished; "
            "--chunk sets the size); the same command starts over"
        )
    if kept == plan.n and (out / "sweep.parquet").is_file():
        return (
            f"all {kept} plants kept in {out}/sweep.parquet, summary.json not written; "
            "the same command writes it without running a plant"
        )
    return f"{kept} of {plan.n} plants kept in {out}/chunks; the same command resumes"


def sweep_command(
    name: str,
    n: int,
    vary: Sequence[str],
    seed: int | None,
    out: str | Path | None,
    dask_address: str | None,
    dask_local: int | None,
    chunk_size: int,
    progress: bool = True,
    overrides: Sequence[str] = (),
) -> int:
    """``funnel-mj sweep``: run, write ``OUT/sweep.parquet`` and print the summary.

    Returns:
        0 when every plant held every bound, 1 when a plant failed a bound or its simulation
        failed, 2 on bad input, 130 when interrupted (finished chunks stay in ``OUT/chunks``;
        the same command resumes).
    """
    from tqdm import tqdm

    from .._outdir import check_out_dir

    bar = plan = target = None
    try:
        if dask_address is not None and dask_local is not None:
            raise FunnelMjError("give at most one of --dask ADDRESS and --dask-local K")
        if dask_local is not None and dask_local < 1:
            raise FunnelMjError(f"--dask-local = {dask_local}: must be >= 1")
        plan = make_plan(name, n, vary, seed, chunk_size, overrides)
        build(plan.scenario)  # plant, reference and law checked before the progress bar starts
        target = Path(out) if out is not None else Path("runs") / "sweeps" / plan.scenario.name
        check_out_dir(target)
        check_resumable(target, plan)  # before the progress bar
        reused = _kept(plan, target)
        if reused:
            print(
                f"resuming: {reused} of {plan.n} plants reused from {target}/chunks, "
                f"{plan.n - reused} to run",
                file=sys.stderr,
            )
        fmt = "{l_bar}{bar}| {n:.0f}/{total_fmt} [{elapsed}<{remaining}]"
        bar = tqdm(total=plan.n, desc=plan.scenario.name, disable=not progress, bar_format=fmt)
        t0 = time.perf_counter()
        table = run_sweep(
            plan,
            target,
            dask_address=dask_address,
            dask_local=dask_local,
            progress=lambda done: bar.update(done - bar.n) if bar is not None else None,
        )
        wall = time.perf_counter() - t0
    except FunnelMjError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # disk full, file too large, read-only: the chunk file is not there
        if exc.errno not in _WRITE_ERRORS:
            raise
        if bar is not None:
            bar.close()
            bar = None
        return _write_failed(exc, plan, target)
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
            bar = None
        kept = "" if plan is None or target is None else f": {_interrupted(plan, target)}"
        print(f"\ninterrupted{kept}", file=sys.stderr)
        return 130
    finally:
        if bar is not None:
            bar.close()
    assert table is not None
    try:
        return _finish(name, plan, target, table, reused, wall)
    except OSError as exc:
        if exc.errno not in _WRITE_ERRORS:
            raise
        return _write_failed(exc, plan, target)
    except KeyboardInterrupt:
        print(f"\ninterrupted: {_interrupted(plan, target)}", file=sys.stderr)
        return 130


_WRITE_ERRORS = {errno.ENOSPC, errno.EFBIG, errno.EROFS, errno.EACCES, errno.EDQUOT}


def _write_failed(exc: OSError, plan: SweepPlan | None, target: Path | None) -> int:
    """One line for a write that failed (disk full, file too large, read-only); returns 2."""
    kept = ""
    if plan is not None and target is not None:
        kept = f"; {_kept(plan, target)} of {plan.n} plants kept in {target}/chunks, the same "
        kept += "command resumes"
    print(f"error: --out {target}: cannot write ({exc.strerror or exc}){kept}", file=sys.stderr)
    return 2


def _finish(
    name: str, plan: SweepPlan, target: Path, table: Columns, reused: int, wall: float
) -> int:
    """Summary of a finished sweep: ``summary.json`` (written last) and the printed table."""
    from ..interrupts import deferred
    from ..outputs.run_folder import strict_json, write_text_atomic

    s = summarize(table, plan.scenario)
    ran = plan.n - reused
    steps = ran * build(plan.scenario).n_steps
    worst = int(np.nonzero(table["sim"] == s["worst"][0]["sim"])[0][0]) if s["worst"] else 0
    sets = [*plan.overrides, *plant_overrides(plan.scenario, table, worst)]
    s["reproduce_worst"] = " ".join(
        ["funnel-mj run", name, *(f"--set {shlex.quote(x)}" for x in sets)]
    )
    s |= {"seed": plan.seed, "vary": plan.manifest()["vary"], "wall_time_s": wall}
    s |= {"plants_run": ran, "plants_reused": reused}
    try:
        with deferred():  # summary.json is the last file: complete, or not there
            write_text_atomic(target / "summary.json", strict_json(s))
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the sweep is complete in {target}/ (sweep.parquet, summary.json)",
            file=sys.stderr,
        )
        return 130
    print(format_summary(s))
    print(f"  the worst plant alone (sensor noise aside): {s['reproduce_worst']}")
    speed = f"{wall / steps * 1e6:.3g} µs per simulation-step" if steps else "nothing run"
    resumed = f"; {reused} plants reused, {ran} run" if reused else ""
    print(f"  seed {plan.seed}; wall {wall:.1f} s ({speed}{resumed})")
    print(f"wrote {target / 'sweep.parquet'}")
    return 0 if s["passed"] == s["n"] else 1
