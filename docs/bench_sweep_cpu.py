"""CPU time of a sweep per simulation-step over a bare ``mj_step``'s CPU time (load-robust).

``python docs/bench_sweep_cpu.py NAME N DURATION_S [--set ...]`` (from the project root) runs
``N`` plants of scenario ``NAME`` for ``DURATION_S`` through ``sweep_rows.run_batch`` (the arm
with the robustness study's plant distributions, the two-mass servo with the bench's), and
prints the process CPU time per simulation-step over the thread CPU time of one bare
``mj_step`` of the same model at rest (best of 2). Unlike the wall-clock ratios of
``funnel-mj bench --sweep`` this does not depend on how many cores the machine's other load
leaves; it does not show how well the threads overlap. Also prints the per-plant split of
``run_batch``'s ``stats`` (thread time: Setup, the engine loop, the rest).

Example: ``python docs/bench_sweep_cpu.py manutec_r3_fc_mimo 256 0.5 init.mode=rest``.
"""

from __future__ import annotations

import sys
import time

import mujoco

from funnel_mj.bench.sweep import ARM_VARY, TWO_MASS_VARY
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import Scenario, load_scenario
from funnel_mj.scenario.factory import build
from funnel_mj.sweeps.rows import run_batch
from funnel_mj.sweeps.run import make_plan


def bare_cpu(sc: Scenario, n: int = 4000) -> float:
    """Thread CPU seconds per bare ``mj_step`` (at rest, holding currents)."""
    s = build(sc)
    s.plant.rest_state(s.reference.evaluate(0.0)[0])
    m, d = s.plant.model, s.plant.data
    c = time.thread_time()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return (time.thread_time() - c) / n


def main(name: str, n: int, duration: str, sets: list[str]) -> None:
    """Print the ratio and the per-plant split (module docstring)."""
    vary = TWO_MASS_VARY if load_scenario(name).is_two_mass else ARM_VARY
    plan = make_plan(name, n, vary, overrides=[f"timing.duration_s={duration}", *sets])
    simulate(load_scenario(name, ["timing.duration_s=0.01"]), progress=False)  # compile / load
    steps = n * build(plan.scenario).n_steps
    best: tuple[float, ...] | None = None
    for _ in range(2):
        bare = bare_cpu(plan.scenario)
        stats: dict[str, float] = {}
        c, w = time.process_time(), time.perf_counter()
        run_batch(plan.scenario, plan.vary, plan.seed, range(n), stats=stats)
        cpu, wall = time.process_time() - c, time.perf_counter() - w
        bare = min(bare, bare_cpu(plan.scenario))
        run = (cpu / steps / bare, cpu, wall, bare * 1e6, stats["plant_setup_s"] / n * 1e3,
               stats["loop_s"] / n * 1e3)  # fmt: skip
        best = run if best is None or run < best else best
    assert best is not None
    print(
        f"{name} x {n} ({' '.join(sets)}): CPU per simulation-step / bare CPU step {best[0]:.2f} "
        f"(CPU {best[1]:.1f} s, wall {best[2]:.1f} s, bare {best[3]:.2f} us CPU; per plant "
        f"thread time: Setup {best[4]:.2f} ms, engine loop {best[5]:.2f} ms)"
    )


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4:])
