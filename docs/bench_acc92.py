"""CPU seconds of one 30 s acc92 run, compiled against the law's Python class.

``python docs/bench_acc92.py`` (from the project root) runs ``acc92_fc`` and ``acc92_bir21`` for
30 s (3000 samples at 10 ms) with ``engine_law="auto"`` (the compiled twin) and ``"python"``
(the numpy class called once per sample), after one warm-up run each (numba's cache loaded), and
prints the best of 3 process-CPU times.
"""

from __future__ import annotations

import time

from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario


def main() -> None:
    for name in ("acc92_fc", "acc92_bir21"):
        sc = load_scenario(name, ["timing.duration_s=30.0"])
        for law in ("auto", "python"):
            simulate(sc, engine_law=law, progress=False)  # warm-up: kernels loaded
            best = []
            for _ in range(3):
                t0 = time.process_time()
                r = simulate(sc, engine_law=law, progress=False)
                best.append(time.process_time() - t0)
            print(f"{name} engine_law={law!r} ({r.engine['law']}): {min(best):.3f} s CPU")


if __name__ == "__main__":
    main()
