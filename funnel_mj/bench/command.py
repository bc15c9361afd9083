"""``funnel-mj bench``: speed ratios measured in one process (never timed tests).

``closed_loop_over_bare`` (the Manutec MIMO FC+PI run per physics step over a bare ``mj_step``),
``speedup_vs_scipy`` (the two-mass FC against the same loop in scipy's LSODA, one ``solve_ivp``
per reference segment), ``recording_overhead`` (:mod:`funnel_mj.bench.recording`) and the
figures against MuJoCo itself (:mod:`funnel_mj.bench.mujoco_peer`, ``docs/bench_mujoco.md``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..runner.simulation import simulate
from ..scenario import Scenario, load_scenario
from .common import _PEER, bare_step_time, closed_loop_step_time
from .common import scipy_two_mass_fc as scipy_two_mass_fc
from .common import verdict as verdict


def run_benchmarks(
    *,
    sweep: bool = False,
    mujoco_only: bool = False,
    quick: bool = False,
    echo: Callable[[str], Any] | None = None,
) -> dict[str, Any]:
    """Measure every ratio; ``echo`` prints progress lines (None: silent).

    Timings are the best of several repeats, interleaved, in this process; the compiled loop is
    warmed up first so numba's compile (or cache load) is not counted. ``mujoco_only``: only
    ``closed_loop_over_bare`` and the figures against MuJoCo; ``quick``: those at tiny sizes with
    one repeat (checks the bench; measures nothing).
    """
    from . import mujoco_peer as peer

    say = echo or (lambda _s: None)
    out: dict[str, Any] = {}
    mujoco_only = mujoco_only or quick
    parts = 2 if mujoco_only else (5 if sweep else 4)
    say(f"[1/{parts}] closed loop vs bare mj_step (Manutec MIMO FC+PI, {1 if quick else 5} "
        "repeats) ...")  # fmt: skip
    over = ["timing.duration_s=0.02"] if quick else []
    arm = load_scenario("manutec_r3_fc_mimo", over)
    servo = load_scenario("two_mass_fc", list(_PEER))
    for name in ("manutec_r3_fc_mimo", "two_mass_fc"):  # compile / load the kernels once
        simulate(
            load_scenario(name, ["timing.duration_s=0.01"]), progress=False, engine_law="compiled"
        )
    bare, closed, py_law = math.inf, math.inf, math.inf
    for i in range(1 if quick else 5):
        bare = min(bare, bare_step_time(arm))
        closed = min(closed, closed_loop_step_time(arm, engine_law="compiled"))
        if i < 3:
            py_law = min(py_law, closed_loop_step_time(arm, engine_law="python"))
    out["bare_step_us"] = bare * 1e6
    out["closed_loop_step_us"] = closed * 1e6
    out["closed_loop_over_bare"] = closed / bare
    out["closed_loop_step_us_python_law"] = py_law * 1e6
    out["closed_loop_over_bare_python_law"] = py_law / bare
    say(
        f"closed_loop_over_bare   {closed / bare:8.2f}   (target <= 1.1: "
        f"{verdict(out, 'closed_loop_over_bare', closed / bare, '<=', 1.1)}; "
        f"{closed * 1e6:.1f} us vs {bare * 1e6:.1f} us per step; compiled loop)"
    )
    say(
        f"  Python law            {py_law / bare:8.2f}   ({py_law * 1e6:.1f} us per step; the "
        "FC+PI class called from the loop each sample; closed_loop_over_bare_python_law)"
    )

    sizes = peer.QUICK if quick else peer.Sizes()
    say(f"[2/{parts}] against MuJoCo doing the same physics ({sizes}) ...")
    out.update(peer.by_scenario(say, sizes))
    out.update(peer.sweep_over_rollout(say, sizes))
    out.update(peer.ct_sweep_cpu_s(say, sizes))
    if not quick:  # the targets hold for the full sizes only
        ratios = out["closed_loop_over_rollout_by_scenario"]
        met = [verdict(out, f"closed_loop_over_rollout_by_scenario.{k}", v, "<=", 1.10) == "met"
               for k, v in ratios.items()]  # fmt: skip
        sw = verdict(out, "sweep_over_rollout", out["sweep_over_rollout"], "<=", 1.20)
        ct = verdict(out, "ct_sweep_cpu_s", out["ct_sweep_cpu_s"], "<=", 8.0)
        say(
            f"  targets: closed_loop_over_rollout <= 1.1 met in {sum(met)} of {len(met)} arm "
            f"scenarios; sweep_over_rollout <= 1.2: {sw}; ct_sweep_cpu_s <= 8: {ct}"
        )
    if mujoco_only:
        return out

    from .scenarios import by_scenario

    out.update(by_scenario(say, out))

    say(f"[3/{parts}] two-mass FC vs scipy solve_ivp (3 repeats, timesteps 0.5/1/2 ms) ...")
    sp_wall, sp_t, sp_w = _best_scipy(servo)
    ref_w = np.zeros(0)
    for dt_ms in (0.5, 1.0, 2.0):
        sc = servo if dt_ms == 0.5 else load_scenario(
            "two_mass_fc", [*_PEER, f"model.timestep_s={dt_ms * 1e-3}"])  # fmt: skip
        res = simulate(sc, progress=False, engine_law="compiled")
        wall = min(
            simulate(sc, progress=False, engine_law="compiled").wall_time_s for _ in range(5)
        )
        mj_w = np.interp(sp_t, res.traces.time, res.traces["servo/speed_load"][:, 0])
        dev = float(np.max(np.abs(mj_w - sp_w)))
        if dt_ms == 0.5:
            ref_w = mj_w
            out["speedup_vs_scipy"] = sp_wall / wall
            out["scipy_wall_s"], out["mujoco_wall_s"] = sp_wall, wall
            out["max_load_speed_deviation_rad_s"] = dev
            out["mujoco_wall_s_python_law"] = simulate(
                sc, progress=False, engine_law="python"
            ).wall_time_s
            say(
                f"speedup_vs_scipy        {sp_wall / wall:8.2f}   (target >= 3: "
                f"{verdict(out, 'speedup_vs_scipy', sp_wall / wall, '>=', 3.0)}; scipy "
                f"{sp_wall:.3f} s, funnel_mj {wall:.3f} s; max |dΩ_A| {dev:.3g} rad/s)"
            )
            continue
        dev_mj = float(np.max(np.abs(mj_w - ref_w)))
        key = f"two_mass_dt_{dt_ms:g}ms"
        out[key] = {
            "speedup_vs_scipy": sp_wall / wall, "mujoco_wall_s": wall,
            "max_load_speed_deviation_rad_s": dev, "max_deviation_vs_0.5ms_rad_s": dev_mj,
            "funnel_violations": len(res.violations),
        }  # fmt: skip
        say(
            f"  two-mass at {dt_ms:g} ms     {sp_wall / wall:8.2f}   (speed-up; max |dΩ_A| "
            f"{dev:.3g} rad/s vs scipy, {dev_mj:.3g} rad/s vs 0.5 ms; "
            f"{len(res.violations)} violations)"
        )

    from .recording import recording_benchmarks

    say(f"[4/{parts}] recording overhead (11 interleaved pairs with and without the .rrd) ...")
    recording_benchmarks(arm, out, say, verdict)
    if sweep:
        from .sweep import sweep_benchmarks

        say(f"[5/{parts}] sweep benchmarks (1024-plant batches; the longest part) ...")
        verdicts = out.pop("verdicts")
        out.update(sweep_benchmarks(say))
        out["verdicts"] = verdicts | out.get("verdicts", {})
    return out


def _best_scipy(sc: Scenario) -> tuple[float, np.ndarray, np.ndarray]:
    runs = [scipy_two_mass_fc(sc) for _ in range(3)]
    return min(runs, key=lambda r: r[0])
