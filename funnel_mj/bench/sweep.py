"""Sweep speed ratios, measured in one process (``funnel-mj bench --sweep``; never timed tests).

``sweep_per_sim_step_over_bare`` (a 1024-plant Manutec sweep per simulation-step over a bare
``mj_step``, median of 3 runs each paired with bare runs), ``sweep_ratio_by_size`` and its spread
(16 … 4096 plants) and ``sweep_speedup_vs_scipy`` (1000 two-mass plants against LSODA, scipy timed
on the first plants and extrapolated). ``overrides`` (``--set`` items) are for diagnosis.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Sequence
from typing import Any

from ..runner.simulation import simulate
from ..runner.startup import n_settle_steps
from ..scenario import Scenario, load_scenario
from ..scenario.factory import build
from ..sweeps.plants import plant_overrides
from ..sweeps.rows import run_batch, threads
from ..sweeps.run import make_plan, run_sweep
from .common import bare_step_time, scipy_two_mass_fc, verdict

ARM_VARY = (
    "payload_mass_kg=uniform(0,15)",
    "payload_offset_m=ball(0.3)",
    "stiffness_scale=uniform(0.5,2)",
    "friction_scale=uniform(0.5,3)",
)
TWO_MASS_VARY = ("theta_a_scale=uniform(0.5,4)", "c_scale=uniform(0.5,2)", "a_bl=uniform(0,0.05)")
SIZES = (16, 64, 256, 1024, 4096)
SCIPY_PLANTS = 20


def _arm_sweep(
    n: int, duration: float, overrides: Sequence[str]
) -> tuple[float, float, int, dict[str, float]]:
    """(wall s, wall without the nominal build s, simulation-steps, stats) of n Manutec plants."""
    over = [f"timing.duration_s={duration}", *overrides]
    plan = make_plan("manutec_r3_fc_mimo", n, ARM_VARY, overrides=over)
    stats: dict[str, float] = {}
    t0 = time.perf_counter()
    run_batch(plan.scenario, plan.vary, plan.seed, range(n), stats=stats)
    wall = time.perf_counter() - t0
    s = build(plan.scenario)  # every physics step counts, the settle phase's too
    steps = n * (s.n_steps + n_settle_steps(plan.scenario, s.dt))
    return wall, stats["wall_s"] - stats["setup_s"], steps, stats


def _paired(
    arm: Scenario, n: int, duration: float, loop: bool, repeat: int, overrides: Sequence[str]
) -> tuple[list[float], dict[str, float]]:
    """(sweep, bare) pairs: [per-sim-step s, bare step s, ratio] of the median ratio, its stats."""
    runs = []
    for _ in range(repeat):
        before = bare_step_time(arm, 2000)
        wall, pool, steps, stats = _arm_sweep(n, duration, overrides)
        bare = min(before, bare_step_time(arm, 2000))
        per = (pool if loop else wall) / steps
        runs.append(([per, bare, per / bare], stats))
    return sorted(runs, key=lambda r: r[0][2])[len(runs) // 2]


def sweep_benchmarks(
    echo: Callable[[str], Any] | None = None, overrides: Sequence[str] = ()
) -> dict[str, Any]:
    """Measure the sweep ratios; ``echo`` prints one line per ratio (see the module docstring)."""
    say = echo or (lambda _s: None)
    arm = load_scenario("manutec_r3_fc_mimo", list(overrides))
    simulate(load_scenario("manutec_r3_fc_mimo", ["timing.duration_s=0.01"]), progress=False)
    bare_step_time(arm, 1000)  # warm-up
    (per, bare, ratio), st = _paired(arm, 1024, 0.5, False, 3, overrides)
    out: dict[str, Any] = {
        "sweep_bare_step_us": bare * 1e6,
        "sweep_per_sim_step_us": per * 1e6,
        "sweep_per_sim_step_over_bare": ratio,
        "sweep_threads": threads(),
    }
    cpu = {k: st[k] / 1024 * 1e3 for k in ("plant_setup_s", "loop_s")}
    rest = (st["wall_s"] - st["setup_s"]) * threads() / 1024 * 1e3 - sum(cpu.values())
    out["sweep_time_per_plant_ms"] = {
        "setup": cpu["plant_setup_s"], "engine_loop": cpu["loop_s"], "rest": rest,
        "nominal_build_and_draws_s": st["setup_s"],
    }  # fmt: skip
    say(
        f"sweep_per_sim_step_over_bare {ratio:6.2f}   (target <= 0.55: "
        f"{verdict(out, 'sweep_per_sim_step_over_bare', ratio, '<=', 0.55)}; 1024 plants x 0.5 s "
        f"on {threads()} threads: {per * 1e6:.2f} us per simulation-step vs {bare * 1e6:.2f} us "
        "bare)"
    )
    say(
        f"  per plant (thread time): setup {cpu['plant_setup_s']:.2f} ms, engine loop "
        f"{cpu['loop_s']:.2f} ms, start-up/settle + metrics + Python {rest:.2f} ms"
    )
    say(f"  ... the same ratio at batch sizes {list(SIZES)}")
    by_size: dict[int, float] = {}
    dt = float(arm.model.timestep_s or build(arm).dt)
    for n in SIZES:
        n_steps = max(200, min(2000, 400_000 // n))
        by_size[n] = _paired(arm, n, n_steps * dt, True, 3, overrides)[0][2]
        say(f"    {n:5d} plants: {by_size[n]:.2f}")
    median = statistics.median(by_size.values())
    spread = max(abs(r / median - 1.0) for r in by_size.values())
    out["sweep_ratio_by_size"] = by_size
    out["sweep_ratio_spread"] = spread
    cells = ", ".join(f"{n}: {r:.2f}" for n, r in by_size.items())
    met = verdict(out, "sweep_ratio_spread", spread, "<=", 0.20)
    say(f"sweep_ratio_spread           {spread:6.2f}   (target <= 0.20: {met}; {cells})")

    say(f"  ... 1000 two-mass plants as one sweep, and {SCIPY_PLANTS} of them with scipy")
    plan = make_plan(
        "two_mass_fc",
        1000,
        TWO_MASS_VARY,
        overrides=["sensors={}", "controller.anti_windup=false"],
        chunk_size=1000,
    )
    t0 = time.perf_counter()
    table = run_sweep(plan)
    sweep_wall = time.perf_counter() - t0
    assert table is not None
    scipy_wall = 0.0
    for i in range(SCIPY_PLANTS):
        sc = load_scenario(
            "two_mass_fc",
            [
                "sensors={}",
                "controller.anti_windup=false",
                *plant_overrides(plan.scenario, table, i),
            ],
        )
        scipy_wall += scipy_two_mass_fc(sc)[0]
    scipy_total = scipy_wall * plan.n / SCIPY_PLANTS
    out["sweep_two_mass_wall_s"] = sweep_wall
    out["sweep_scipy_extrapolated_s"] = scipy_total
    out["sweep_speedup_vs_scipy"] = scipy_total / sweep_wall
    say(
        f"sweep_speedup_vs_scipy       {scipy_total / sweep_wall:6.2f}   (target >= 15: "
        f"{verdict(out, 'sweep_speedup_vs_scipy', scipy_total / sweep_wall, '>=', 15.0)}; 1000 "
        f"two-mass plants: sweep {sweep_wall:.1f} s, scipy {scipy_total:.1f} s extrapolated "
        f"from {SCIPY_PLANTS} plants)"
    )
    return out
