"""``funnel-mj bench``: the closed loop against MuJoCo itself doing the same physics.

``closed_loop_over_rollout_by_scenario`` (arm scenarios over ``mujoco.rollout`` of their own
inputs), ``closed_loop_over_replay_by_scenario`` (two-mass servo over the engine replaying its
inputs), ``sweep_over_rollout`` and ``ct_sweep_cpu_s``, with the state differences that show the
peer did the same physics; for the arm also the engine replaying the run's inputs and bare split
steps, which split the closed loop's time per step (``step_us_by_scenario``). Definitions:
``docs/bench_mujoco.md``. Best of interleaved rounds (:class:`Sizes`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import mujoco
import numpy as np
from mujoco import rollout
from numba import carray, cfunc, njit

from .._ccall import call2
from ..controllers.compiled_law import STEP_SIGNATURE, CompiledLaw
from ..engine._loop import P_D, P_M, P_STEP1, P_STEP2, native_block
from ..engine._prep import prepare
from ..engine.layout import allocate_traces
from ..engine.mjwarnings import check_warnings, warning_flags
from ..engine.run import run_loop, why_python
from ..engine.traces import Traces
from ..outputs.metrics import RunResult
from ..plants.arm import ArmPlant, TwoMassPlant
from ..runner.simulation import FRAME_RATE_HZ, frame_spacing, simulate
from ..runner.startup import initialize, n_settle_steps, start_pose
from ..scenario import Scenario, load_scenario, packaged_scenarios
from ..scenario.factory import build
from ..sweeps.rows import run_batch, threads
from ..sweeps.run import make_plan

FULL = mujoco.mjtState.mjSTATE_FULLPHYSICS
ARM_VARY = (
    "payload_mass_kg=uniform(0,15)",
    "payload_offset_m=ball(0.3)",
    "stiffness_scale=uniform(0.5,2)",
    "friction_scale=uniform(0.5,3)",
)
ROLLOUT_BATCH = 128  # trajectories per rollout call: bounds the state output (~7 MB per 128 x 1000)


@dataclass(frozen=True)
class Sizes:
    """How much each figure simulates."""

    duration_s: float = 0.5
    repeat: int = 3
    sweep_plants: int = 1024
    sweep_duration_s: float = 0.5
    ct_plants: int = 100
    ct_duration_s: float = 2.0
    settle_s: float | None = None  # None: each scenario's own settle phase
    rounds: int = 9  # interleaved rounds of each scenario's run and its peers: runs are short

    def overrides(self, duration: float) -> list[str]:
        """The ``--set`` items of a run of ``duration`` [s] at these sizes."""
        settle = [] if self.settle_s is None else [f"init.settle_s={self.settle_s}"]
        return [f"timing.duration_s={duration}", *settle]

    def __str__(self) -> str:
        return (
            f"runs of {self.duration_s:g} s, best of {self.rounds}; sweep of "
            f"{self.sweep_plants} x {self.sweep_duration_s:g} s, best of {self.repeat}; ct sweep "
            f"of {self.ct_plants} x {self.ct_duration_s:g} s"
        )


#: ``bench --quick``: tiny runs that check the bench works (its figures measure nothing)
QUICK = Sizes(0.02, 1, 4, 0.02, 2, 0.02, settle_s=0.005, rounds=1)


@cfunc(STEP_SIGNATURE, cache=True)
def _replay_step(
    t: float, dt: float, n: int, y: Any, r: Any, sat: Any, p: Any, x: Any, u: Any
) -> int:  # numba types the arguments from STEP_SIGNATURE
    """u = row ``x[0]`` of the recorded inputs ``p`` (``n`` per row); ``x[0]`` moves on."""
    xs = carray(x, 1)
    row = int(xs[0])
    ps, us = carray(p, (row + 1) * n), carray(u, n)
    for j in range(n):
        us[j] = ps[row * n + j]
    xs[0] = xs[0] + 1.0
    return 0


class Replay(CompiledLaw):
    """A compiled law that plays back recorded inputs ``applied`` (rows, n), a row a sample."""

    compiled_step = _replay_step

    def __init__(self, applied: np.ndarray, dt: float) -> None:
        super().__init__(applied.shape[1], dt)
        self.params = np.ascontiguousarray(applied, dtype=np.float64).reshape(-1)
        self.reset()

    def reset(self, nsim: int = 1, u0: np.ndarray | None = None) -> None:
        """Back to the first recorded row."""
        self.nsim = nsim
        self.state = np.zeros((nsim, 1))


def _state(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    x = np.empty(mujoco.mj_stateSize(m, FULL))
    mujoco.mj_getState(m, d, x, FULL)
    return x


@dataclass
class _Start:
    """A run's physics at t = 0 (after its start-up): state, warm start and ``ctrl``."""

    state: np.ndarray
    warmstart: np.ndarray
    ctrl: np.ndarray


def _start(sc: Scenario) -> _Start:
    """Build and start ``sc`` as :func:`simulate` does (the same seed: the same state)."""
    s = build(sc)
    initialize(sc, s, python_law=why_python(s) is not None)
    m, d = s.plant.model, s.plant.data
    return _Start(_state(m, d), d.qacc_warmstart.copy(), d.ctrl.copy())


def _run(sc: Scenario) -> tuple[RunResult, float]:
    """The run of ``sc`` and its wall time per physics step [s]."""
    r = simulate(sc, progress=False)
    return r, r.wall_time_s / r.setup.n_steps


def _prepare_s(sc: Scenario) -> float:
    """Seconds per physics step that the run spends on its per-sample tables (references,
    boundary decays, noise) before the first step: part of the closed loop's wall time."""
    s = build(sc)
    python_law = why_python(s) is not None
    initialize(sc, s, python_law=python_law)
    tr = allocate_traces(s, sc.timing.control_every, None)
    t0 = time.perf_counter()
    prepare(s, tr, sc.timing.control_every, python_law=python_law)
    return (time.perf_counter() - t0) / s.n_steps


def _replay(
    sc: Scenario, start: _Start, applied: np.ndarray, frame_every: int | None
) -> tuple[float, Traces, np.ndarray]:
    """The engine's loop on ``sc`` with its law replaced by :class:`Replay` of ``applied`` from
    ``start``: (s per step, its traces, its final physics state). ``frame_every`` None: no
    display frames."""
    s = build(sc)
    s = replace(s, law=Replay(applied, s.control_dt))
    m, d = s.plant.model, s.plant.data
    mujoco.mj_setState(m, d, start.state, FULL)
    d.qacc_warmstart[:] = start.warmstart
    d.ctrl[:] = start.ctrl
    every = sc.timing.control_every
    tr = allocate_traces(s, every, frame_every)
    wall = run_loop(
        s, tr, every=every, frame_every=frame_every or s.n_steps, progress=False, live=None,
        live_every=1, name=sc.name, check_warnings=check_warnings, warning_flags=warning_flags(d),
    )  # fmt: skip
    return wall / s.n_steps, tr, _state(m, d)


@njit(cache=True, nogil=True)
def _split_steps(P: Any, ctrl_rows: Any, ctrl: Any) -> None:
    """One ``mj_step1``/``mj_step2`` pair per row of ``ctrl_rows``, called by address as the
    engine's loop calls them, each row written to ``ctrl`` first."""
    for k in range(ctrl_rows.shape[0]):
        for j in range(ctrl.shape[0]):
            ctrl[j] = ctrl_rows[k, j]
        call2(P[P_STEP1], P[P_M], P[P_D])
        call2(P[P_STEP2], P[P_M], P[P_D])


def _arm_pair(sc: Scenario, rounds: int) -> dict[str, float]:
    """An arm scenario's closed loop, engine replay, split steps and rollout [s per step] with
    the replay's and the rollout's state differences from the run, the split steps' from the
    rollout."""
    start = _start(sc)
    r, closed = _run(sc)
    s, every = r.setup, sc.timing.control_every
    p = s.plant
    assert isinstance(p, ArmPlant)
    m, n = p.model, s.n_steps
    applied = np.asarray(r.traces["input/applied"])
    u = np.repeat(applied, every, axis=0)[:n]
    ctrl = np.tile(start.ctrl, (n, 1))
    ctrl[:, p.act_ids] = u
    data = mujoco.MjData(m)
    out = np.empty((1, n, start.state.size))
    frames = frame_spacing(FRAME_RATE_HZ, s.dt)  # simulate's display frames

    def roll() -> float:
        t0 = time.perf_counter()
        rollout.rollout(m, data, start.state[None], ctrl[None], nstep=n, state=out,
                        initial_warmstart=start.warmstart[None])  # fmt: skip
        return (time.perf_counter() - t0) / n

    split_d = mujoco.MjData(m)
    P = native_block(m, split_d)
    _split_steps(P, ctrl[:0], split_d.ctrl)  # compile or load before timing

    def split() -> float:
        mujoco.mj_setState(m, split_d, start.state, FULL)
        split_d.qacc_warmstart[:] = start.warmstart
        t0 = time.perf_counter()
        _split_steps(P, ctrl, split_d.ctrl)
        return (time.perf_counter() - t0) / n

    replay, tr, final = _replay(sc, start, applied, frames)
    peer, steps = roll(), split()
    for _ in range(rounds - 1):
        closed = min(closed, _run(sc)[1])
        replay = min(replay, _replay(sc, start, applied, frames)[0])
        peer, steps = min(peer, roll()), min(steps, split())
    qpos = out[0, :, 1 : 1 + m.nq]  # FULLPHYSICS: time, qpos, qvel, ...; row k is after step k
    rows = np.arange(1, len(r.traces)) * every  # trace row j: the state before step j·every
    end = _state(m, p.data)
    diff = float(np.max(np.abs(out[0, -1] - end)))
    rep_diff = float(np.max(np.abs(final - end)))
    for key in ("input/applied", "tracking/position_motor", "tracking/position_link"):
        got = np.asarray(tr[key]) - np.asarray(r.traces[key])
        rep_diff = max(rep_diff, float(np.max(np.abs(got), initial=0.0)))
    for key, adr in (("position_motor", p.motor_qadr), ("position_link", p.link_qadr)):
        traced = np.asarray(r.traces[f"tracking/{key}"])[1:]
        diff = max(diff, float(np.max(np.abs(traced - qpos[rows - 1][:, adr]), initial=0.0)))
    split_diff = float(np.max(np.abs(_state(m, split_d) - out[0, -1])))
    return {
        "closed": closed, "replay": replay, "split": steps, "rollout": peer, "diff": diff,
        "replay_diff": rep_diff, "split_diff": split_diff,
    }  # fmt: skip


_SERVO_SIGNALS = ("servo/speed_motor", "servo/speed_load", "servo/twist")


def _servo_pair(sc: Scenario, rounds: int) -> tuple[float, float, float]:
    """(closed-loop s per step, engine replay s per step, max state difference) of a servo
    scenario (the replay without display frames)."""
    start = _start(sc)
    r, closed = _run(sc)
    applied = np.asarray(r.traces["input/applied"])
    peer, tr, final = _replay(sc, start, applied, None)
    for _ in range(rounds - 1):
        closed = min(closed, _run(sc)[1])
        peer = min(peer, _replay(sc, start, applied, None)[0])
    diff = float(np.max(np.abs(final - _state(r.setup.plant.model, r.setup.plant.data))))
    for key in _SERVO_SIGNALS:
        diff = max(diff, float(np.max(np.abs(np.asarray(tr[key]) - np.asarray(r.traces[key])))))
    return closed, peer, diff


def _plant_kind(name: str) -> type | None:
    p = build(load_scenario(name, ["timing.duration_s=0.01"])).plant
    return type(p) if isinstance(p, ArmPlant | TwoMassPlant) else None


def by_scenario(say: Callable[[str], Any], sizes: Sizes) -> dict[str, dict[str, Any]]:
    """The per-scenario ratios over the rollout or replay, their state differences and, for the
    arm, where the closed loop's time per step goes."""
    out: dict[str, dict[str, Any]] = {
        k: {} for k in (
            "closed_loop_over_rollout_by_scenario", "rollout_max_state_diff_by_scenario",
            "closed_loop_over_replay_by_scenario", "replay_max_state_diff_by_scenario",
            "prepare_share_by_scenario", "replay_over_rollout_by_scenario",
            "law_share_by_scenario", "step_us_by_scenario", "split_max_state_diff_by_scenario",
        )
    }  # fmt: skip
    for name in sorted(packaged_scenarios()):
        kind = _plant_kind(name)
        if kind is None:
            continue
        sc = load_scenario(name, sizes.overrides(sizes.duration_s))
        if sc.disturbance:  # a weld or an applied force: not in the ctrl a rollout replays
            continue
        simulate(sc, progress=False)  # compile or load the law's kernels
        if kind is ArmPlant:
            a = _arm_pair(sc, sizes.rounds)
            closed, peer, diff = a["closed"], a["rollout"], a["diff"]
            out["closed_loop_over_rollout_by_scenario"][name] = closed / peer
            out["rollout_max_state_diff_by_scenario"][name] = diff
            out["replay_max_state_diff_by_scenario"][name] = a["replay_diff"]
            out["split_max_state_diff_by_scenario"][name] = a["split_diff"]
            out["replay_over_rollout_by_scenario"][name] = a["replay"] / peer
            law = (closed - a["replay"]) / closed
            out["law_share_by_scenario"][name] = law
            us = {k: a[k] * 1e6 for k in ("closed", "replay", "split", "rollout")}
            out["step_us_by_scenario"][name] = us
            what = (
                f"over mujoco.rollout; us per step: closed {us['closed']:.2f}, engine replay "
                f"{us['replay']:.2f}, split steps {us['split']:.2f}, rollout "
                f"{us['rollout']:.2f}; law {law:.0%}"
            )
            diff = max(diff, a["replay_diff"], a["split_diff"])
        else:
            closed, peer, diff = _servo_pair(sc, sizes.rounds)
            out["closed_loop_over_replay_by_scenario"][name] = closed / peer
            out["replay_max_state_diff_by_scenario"][name] = diff
            what = f"over engine replay: {closed * 1e6:.1f} vs {peer * 1e6:.1f} us per step"
        share = min(_prepare_s(sc) for _ in range(sizes.repeat)) / closed
        out["prepare_share_by_scenario"][name] = share
        say(
            f"  {name:24s}{closed / peer:8.2f}   ({what}; {share:.0%} of the run in its tables; "
            f"max state difference {diff:.3g})"
        )
    return out


def _sweep(n: int, over: list[str]) -> tuple[float, int, Scenario, dict[str, float]]:
    """(wall s, physics steps per plant, scenario, ``run_batch`` stats) of an ``n``-plant
    Manutec sweep."""
    plan = make_plan("manutec_r3_fc_mimo", n, ARM_VARY, overrides=over)
    stats: dict[str, float] = {}
    t0 = time.perf_counter()
    run_batch(plan.scenario, plan.vary, plan.seed, range(n), stats=stats)
    wall = time.perf_counter() - t0
    s = build(plan.scenario)
    return wall, s.n_steps + n_settle_steps(plan.scenario, s.dt), plan.scenario, stats


def sweep_over_rollout(say: Callable[[str], Any], sizes: Sizes) -> dict[str, Any]:
    """``sweep_over_rollout`` and its two costs per simulation-step."""
    n, k = sizes.sweep_plants, threads()
    over = sizes.overrides(sizes.sweep_duration_s)
    _, steps, sc, _ = _sweep(min(n, 2 * k), over)  # warm-up: kernels, models
    s = build(sc)
    p = s.plant
    assert isinstance(p, ArmPlant)
    m = p.model
    u_hold = p.rest_state(start_pose(sc, s))
    x0, w0 = _state(m, p.data), p.data.qacc_warmstart.copy()
    r = simulate(sc, progress=False)  # the nominal run's inputs after its settle phase
    every = sc.timing.control_every
    run_u = np.repeat(np.asarray(r.traces["input/applied"]), every, axis=0)[: s.n_steps]
    ctrl = np.tile(p.data.ctrl, (steps, 1))
    ctrl[steps - s.n_steps :, p.act_ids] = run_u
    ctrl[: steps - s.n_steps, p.act_ids] = u_hold
    datas = [mujoco.MjData(m) for _ in range(k)]
    batch = min(n, ROLLOUT_BATCH)
    out = np.empty((batch, steps, x0.size))

    def roll() -> float:
        t0 = time.perf_counter()
        with rollout.Rollout(nthread=k) as pool:
            for i in range(0, n, batch):
                b = min(batch, n - i)
                pool.rollout([m] * b, datas, x0[None], ctrl[None], nstep=steps, state=out[:b],
                             initial_warmstart=w0[None])  # fmt: skip
        return (time.perf_counter() - t0) / (n * steps)

    sweep = peer = math.inf
    stats: dict[str, float] = {}
    for _ in range(sizes.repeat):
        wall, _, _, st = _sweep(n, over)
        if wall / (n * steps) < sweep:
            sweep, stats = wall / (n * steps), st
        peer = min(peer, roll())
    # where a plant's time goes, thread seconds: its own Setup, the engine's run loop, the rest
    # (start-up with the settle phase, metrics, Python between compiled calls)
    ms = {k_: stats[k_] / n * 1e3 for k_ in ("plant_setup_s", "loop_s")}
    rest = (stats["wall_s"] - stats["setup_s"]) * k / n * 1e3 - sum(ms.values())
    per_plant = {"setup": ms["plant_setup_s"], "engine_loop": ms["loop_s"], "rest": rest}
    say(
        f"sweep_over_rollout      {sweep / peer:8.2f}   ({n} plants x {steps} steps on {k} "
        f"threads: {sweep * 1e6:.2f} vs {peer * 1e6:.2f} us per simulation-step; per plant "
        f"{ms['plant_setup_s']:.2f} ms setup, {ms['loop_s']:.2f} ms engine loop, {rest:.2f} ms "
        f"start-up + metrics + Python, thread time; nominal build {stats['setup_s']:.2f} s)"
    )
    return {
        "sweep_over_rollout": sweep / peer,
        "sweep_per_sim_step_us": sweep * 1e6,
        "rollout_per_sim_step_us": peer * 1e6,
        "sweep_over_rollout_plants": n,
        "sweep_over_rollout_threads": k,
        "sweep_over_rollout_per_plant_ms": per_plant,
    }


def ct_sweep_cpu_s(say: Callable[[str], Any], sizes: Sizes) -> dict[str, Any]:
    """The CPU seconds (every thread) of the ``manutec_r3_ct`` sweep."""
    n, duration = sizes.ct_plants, sizes.ct_duration_s
    plan = make_plan("manutec_r3_ct", n, ARM_VARY, overrides=sizes.overrides(duration))
    simulate(load_scenario("manutec_r3_ct", ["timing.duration_s=0.01"]), progress=False)
    stats: dict[str, float] = {}
    c0, t0 = time.process_time(), time.perf_counter()
    run_batch(plan.scenario, plan.vary, plan.seed, range(n), stats=stats)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    say(
        f"ct_sweep_cpu_s          {cpu:8.1f}   ({n} plants x {duration:g} s; {wall:.1f} s wall; "
        f"thread time: {stats['loop_s']:.1f} s in the runs' loops, "
        f"{stats['plant_setup_s']:.1f} s plant setups)"
    )
    return {
        "ct_sweep_cpu_s": cpu, "ct_sweep_plants": n, "ct_sweep_duration_s": duration,
        "ct_sweep_loop_s": stats["loop_s"], "ct_sweep_plant_setup_s": stats["plant_setup_s"],
    }  # fmt: skip
