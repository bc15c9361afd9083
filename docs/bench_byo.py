"""Cost per physics step of the two "bring your own controller" halves, over a bare ``mj_step``.

``python docs/bench_byo.py`` (from the project root) runs ``manutec_r3_ppi`` for 1 s with the
packaged P-PI cascade, the plain-numpy ``docs/my_pid.py`` and the compiled
``docs/my_pid_compiled.py`` (same gains as the README), and prints each run's cost per physics
step over a bare Python ``mj_step`` loop of the same model (best of 5 interleaved repeats, as
``funnel-mj bench``): ratios in one process, which scatter with the machine's load.
"""

from __future__ import annotations

import math
from pathlib import Path

from funnel_mj.bench_common import bare_step_time, closed_loop_step_time
from funnel_mj.factory import build
from funnel_mj.fastloop import fast_path_reason
from funnel_mj.scenario import load_scenario

HERE = Path(__file__).resolve().parent
GAINS = "params={kp=2000.0, ki=20000.0, kd=40.0}"
RUNS = {
    "packaged P-PI cascade (compiled loop)": ([], True),
    "docs/my_pid.py, plain numpy (numpy loop)": (["my_pid.py:MotorPID"], False),
    "docs/my_pid_compiled.py (compiled loop)": (["my_pid_compiled.py:CompiledMotorPID"], True),
    "docs/my_pid_compiled.py, forced numpy loop": (["my_pid_compiled.py:CompiledMotorPID"], False),
}


def main() -> None:
    over = ["timing.duration_s=1.0"]
    scs = {}
    for label, (entry, _) in RUNS.items():
        law = [f'controller={{kind="python", entry="{HERE / e}", {GAINS}}}' for e in entry]
        scs[label] = load_scenario("manutec_r3_ppi", [*over, *law])
    for label, sc in scs.items():  # compile / load the kernels first; say which path runs
        fast = RUNS[label][1]
        closed_loop_step_time(sc, fast=fast)
        reason = fast_path_reason(build(sc))
        print(f"{label}: {'compiled loop' if fast and reason is None else reason or 'numpy'}")
    best = dict.fromkeys(scs, math.inf)
    for _ in range(5):
        for label, sc in scs.items():
            bare = bare_step_time(sc)
            ratio = closed_loop_step_time(sc, fast=RUNS[label][1]) / bare
            best[label] = min(best[label], ratio)
    for label, ratio in best.items():
        print(f"{ratio:8.2f}  {label}")


if __name__ == "__main__":
    main()
