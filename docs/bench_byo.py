"""Cost per physics step of the two "bring your own controller" halves, over a bare ``mj_step``.

``python docs/bench_byo.py`` (from the project root) runs ``manutec_r3_ppi`` for 1 s with the
packaged P-PI cascade, the plain-numpy ``docs/my_pid.py`` and the compiled
``docs/my_pid_compiled.py`` (same gains as the README), and prints each run's cost per physics
step over a bare Python ``mj_step`` loop of the same model (best of 5 interleaved repeats, as
``funnel-mj bench``): ratios in one process, which scatter with the machine's load. Then the
cost of calling the step by address: a compiled loop of 2e6 samples calling
``my_pid_compiled.pid_step`` through the engine's intrinsic, against the same PID written
inline in the loop (the difference is the call). Last, the law's own compile: loading
``my_pid_compiled.py`` from a fresh folder (numba compiles ``pid_step``) and again (numba's cache).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

from funnel_mj.bench.common import bare_step_time, closed_loop_step_time
from funnel_mj.controllers.compiled_law import call_law
from funnel_mj.controllers.userlaw import load_law
from funnel_mj.engine.run import why_python
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build

HERE = Path(__file__).resolve().parent
GAINS = "params={kp=2000.0, ki=20000.0, kd=40.0}"
RUNS = {
    "packaged P-PI cascade (compiled loop)": ([], "compiled"),
    "docs/my_pid.py, plain numpy (Python law)": (["my_pid.py:MotorPID"], "python"),
    "docs/my_pid_compiled.py (compiled loop)": (["my_pid_compiled.py:CompiledMotorPID"], "compiled"),
    "docs/my_pid_compiled.py, forced Python law": (["my_pid_compiled.py:CompiledMotorPID"], "python"),
}


def main() -> None:
    over = ["timing.duration_s=1.0"]
    scs = {}
    for label, (entry, _) in RUNS.items():
        law = [f'controller={{kind="python", entry="{HERE / e}", {GAINS}}}' for e in entry]
        scs[label] = load_scenario("manutec_r3_ppi", [*over, *law])
    for label, sc in scs.items():  # compile / load the kernels first; say which path runs
        engine_law = RUNS[label][1]
        closed_loop_step_time(sc, engine_law=engine_law)
        reason = why_python(build(sc))
        compiled = engine_law == "compiled" and reason is None
        print(f"{label}: {'compiled loop' if compiled else reason or 'numpy'}")
    best = dict.fromkeys(scs, math.inf)
    for _ in range(5):
        for label, sc in scs.items():
            bare = bare_step_time(sc)
            ratio = closed_loop_step_time(sc, engine_law=RUNS[label][1]) / bare
            best[label] = min(best[label], ratio)
    for label, ratio in best.items():
        print(f"{ratio:8.2f}  {label}")
    call_overhead()
    compile_cost()


def compile_cost() -> None:
    """Seconds to load the law from a fresh folder (compiling its step), then from the cache."""
    with tempfile.TemporaryDirectory() as d:
        shutil.copy(HERE / "my_pid_compiled.py", d)
        times = []
        for _ in range(2):
            t0 = time.perf_counter()
            load_law(
                f"{d}/my_pid_compiled.py:CompiledMotorPID", 6, 5e-4, anti_windup=True,
                params={"kp": 2000.0, "ki": 20000.0, "kd": 40.0},
            )  # fmt: skip
            times.append(time.perf_counter() - t0)
    print(f"{times[0]:8.3f}  s to compile pid_step, {times[1]:.3f} s to load it from the cache")


@njit
def _by_address(fn: int, k_end: int, W: np.ndarray) -> int:
    w, code = W.ctypes.data, 0  # y, r, sat, p, x, u at W[0], W[12], W[24], W[30], W[34], W[40]
    for k in range(k_end):
        code += call_law(fn, k * 5e-4, 5e-4, 6, w, w + 96, w + 192, w + 240, w + 272, w + 320)
    return code


@njit
def _inline(k_end: int, W: np.ndarray) -> int:
    for _ in range(k_end):  # pid_step's arithmetic on the same layout
        for i in range(6):
            e = W[12 + i] - W[i]
            W[40 + i] = W[30] * e + W[31] * W[34 + i] + W[32] * (W[18 + i] - W[6 + i])
            if not (W[33] != 0.0 and W[24 + i] != 0.0 and e * W[40 + i] > 0.0):
                W[34 + i] = W[34 + i] + 5e-4 * e
    return 0


def call_overhead(k_end: int = 2_000_000) -> None:
    """Nanoseconds per control sample: the step called by address against inlined."""
    law = load_law(
        f"{HERE / 'my_pid_compiled.py'}:CompiledMotorPID", 6, 5e-4, anti_windup=True,
        params={"kp": 2000.0, "ki": 20000.0, "kd": 40.0},
    )  # fmt: skip
    W = np.random.default_rng(0).normal(size=48) * 1e-3
    W[24:30], W[30:34] = 0.0, [2000.0, 20000.0, 40.0, 1.0]
    fn = law.compiled_step.address
    _by_address(fn, 10, W.copy()), _inline(10, W.copy())
    best_a = best_i = math.inf
    for _ in range(5):
        a, b = W.copy(), W.copy()
        t0 = time.perf_counter()
        _by_address(fn, k_end, a)
        t1 = time.perf_counter()
        _inline(k_end, b)
        t2 = time.perf_counter()
        assert a[34:40].tobytes() == b[34:40].tobytes()  # the same arithmetic, the same state
        best_a, best_i = min(best_a, t1 - t0), min(best_i, t2 - t1)
    print(
        f"{best_a / k_end * 1e9:8.1f}  ns per sample, pid_step called by address "
        f"({best_i / k_end * 1e9:.1f} ns inlined)"
    )


if __name__ == "__main__":
    main()
