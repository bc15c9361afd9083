"""``funnel-mj bench`` part 4: what the default ``.rrd`` recording adds to a run, and where it goes.

``recording_overhead``: run plus ``write_run`` with the recording over the same without, minus 1
(best of interleaved pairs; ``_median`` and ``_first`` variants); ``recording_cpu_ms``: the CPU it
adds; ``recording_phases``: each phase of ``write_recording`` (blueprint, statics, rows, poses,
send, encode) as a fraction of the run without recording.
"""

from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..outputs.metrics import compute_metrics
from ..outputs.run_folder import write_run
from ..runner.simulation import EngineLaw, simulate
from ..scenario import Scenario

_PAIRS = 11  # interleaved pairs (with fewer the best scatters a lot on a loaded machine)
Verdict = Callable[[dict[str, Any], str, float, str, float], str]


def _run_and_write(
    sc: Scenario, record: bool, engine_law: EngineLaw = "auto", cpu: list[float] | None = None
) -> float:
    """Seconds of the simulation plus ``write_run``; appends the CPU seconds of the write
    (all threads: pyarrow's and rerun's included) to ``cpu``."""
    r = simulate(sc, progress=False, engine_law=engine_law)
    with tempfile.TemporaryDirectory() as tmp:
        c0, t0 = time.process_time(), time.perf_counter()
        write_run(r, compute_metrics(r), Path(tmp), record=record)
        wall = time.perf_counter() - t0
        if cpu is not None:
            cpu.append(time.process_time() - c0)
        return r.wall_time_s + wall


def _phases(sc: Scenario, repeat: int = 5) -> tuple[dict[str, float], dict[str, float]]:
    """Phase seconds of the first file of a layout and the median of ``repeat`` later ones."""
    from ..outputs.recording import _cache, write_recording

    r = simulate(sc, progress=False)
    model, docs = r.setup.plant.model, {"scenario.toml": "x" * 1300, "summary.json": "y" * 5200}
    _cache.clear()  # the first file builds its blueprint, styles and geometry afresh
    runs: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeat + 2):  # the second one fills the blueprint cache
            laps: dict[str, float] = {}
            write_recording(Path(tmp) / f"r{i}.rrd", r.traces, model=model, documents=docs,
                            timings=laps)  # fmt: skip
            runs.append(laps)
    keys = [k for k in runs[0] if k != "caller"]  # the body of the with: empty here
    warm = {k: float(np.median([laps[k] for laps in runs[2:]])) for k in keys}
    return {k: runs[0][k] for k in keys}, warm


def recording_benchmarks(
    sc: Scenario, out: dict[str, Any], say: Callable[[str], Any], verdict: Verdict
) -> None:
    """Measure the recording figures of ``sc`` into ``out``; print them with ``say``."""
    import funnel_mj.outputs.recording  # noqa: F401  (importing rerun is not the recording)

    _run_and_write(sc, False)
    first = _run_and_write(sc, True)
    plain, rec = [], []
    cpu_plain: list[float] = []
    cpu_rec: list[float] = []
    for _ in range(_PAIRS):
        plain.append(_run_and_write(sc, False, cpu=cpu_plain))
        rec.append(_run_and_write(sc, True, cpu=cpu_rec))
    ratio = min(rec) / min(plain) - 1.0
    out["recording_overhead"] = ratio
    out["recording_overhead_median"] = float(np.median(rec) / np.median(plain) - 1.0)
    out["recording_overhead_first"] = first / float(np.median(plain)) - 1.0
    out["recording_cpu_ms"] = float(np.median(cpu_rec) - np.median(cpu_plain)) * 1e3
    met = verdict(out, "recording_overhead", ratio, "<=", 0.10)
    say(
        f"recording_overhead      {ratio:8.3f}   (target <= 0.10: {met}; median "
        f"{out['recording_overhead_median']:.3f}, first recording "
        f"{out['recording_overhead_first']:.3f}; run {min(plain) * 1e3:.0f} ms without)"
    )
    say(
        f"  recording CPU         {out['recording_cpu_ms']:8.1f} ms (median CPU of write_run, all "
        f"threads, with minus without; recording_cpu_ms)"
    )
    cold, warm = _phases(sc)
    base = float(np.median(plain))
    for tag, phases in (("first file", cold), ("later files", warm)):
        key = "recording_phases" + ("_first" if phases is cold else "")
        out[key] = {k: v / base for k, v in phases.items()}
        out[key + "_ms"] = {k: v * 1e3 for k, v in phases.items()}
        say(
            f"  .rrd phases, {tag:11s} "
            + ", ".join(f"{k} {v / base:.3f}" for k, v in phases.items())
            + f" (sum {sum(phases.values()) / base:.3f} of the run; {key})"
        )
    plain_np, rec_np = math.inf, math.inf
    for _ in range(3):  # interleaved, like the pairs above
        plain_np = min(plain_np, _run_and_write(sc, False, engine_law="python"))
        rec_np = min(rec_np, _run_and_write(sc, True, engine_law="python"))
    out["recording_overhead_python_law"] = rec_np / plain_np - 1.0
    say(f"  with a Python law     {rec_np / plain_np - 1.0:8.3f}   (recording_overhead_python_law)")
