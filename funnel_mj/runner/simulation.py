"""One closed-loop run: the controller is called between MuJoCo's velocity and actuation stages.

Each physics step: the plant layer applies its explicit forces for the current state,
``mj_step1`` computes the position/velocity stage, the controller (every ``control_every`` steps,
zero-order hold in between) reads the measurement and writes ``ctrl``, then ``mj_step2`` computes
actuation and integrates. The whole loop is the compiled engine of :mod:`funnel_mj.engine.run`
(there is no second, Python loop); a law without a compiled kernel is called from it once per
control sample. No process-global MuJoCo callback is installed. Traces go to preallocated
arrays; MuJoCo warnings stop the run with a message naming the time and the joint.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Literal

from ..controllers import FunnelLaw, ViolationLog
from ..controllers.reldeg import FamilyLaw
from ..engine._mjlog import quiet_mujoco_log
from ..engine.layout import allocate_traces
from ..engine.mjwarnings import SimulationError as SimulationError
from ..engine.mjwarnings import check_warnings, warning_flags
from ..engine.setup import Setup
from ..engine.traces import Traces
from ..errors import FunnelMjError
from ..outputs.metrics import RunResult
from ..scenario import Scenario
from ..scenario.factory import build
from .startup import handover_after, initialize

quiet_mujoco_log()  # MuJoCo warnings become SimulationError lines; no MUJOCO_LOG.TXT in the cwd

LiveSink = Callable[[Traces, int, int], None]
EngineLaw = Literal["auto", "compiled", "python"]
ENGINE_LAWS: tuple[EngineLaw, ...] = ("auto", "compiled", "python")


FRAME_RATE_HZ = 60.0
"""[Hz] The default display rate of a run's recorded body poses (3D view)."""


def frame_spacing(rate_hz: float, dt: float) -> int:
    """The physics steps between two display frames at ``rate_hz`` [Hz] with step ``dt`` [s]."""
    return max(1, round(1.0 / (rate_hz * dt)))


def simulate(
    scenario: Scenario,
    *,
    progress: bool | None = None,
    live: LiveSink | None = None,
    live_every: int = 500,
    frame_rate_hz: float = FRAME_RATE_HZ,
    setup: Setup | None = None,
    engine_law: EngineLaw = "auto",
) -> RunResult:
    """Run ``scenario`` once, every physics step in the compiled loop (:mod:`funnel_mj.engine.run`).

    A law with a compiled kernel (see :func:`~funnel_mj.engine.run.why_python`) runs inside
    the loop; any other law is called from it once per control sample (slower, same engine).
    ``summary.json``'s ``engine.law`` says which (``RunResult.engine``).

    Args:
        scenario: validated scenario.
        progress: show a progress bar (None: only when the run is projected to take > 2 s).
        live: called as ``live(traces, start, stop)`` with new rows every ``live_every`` samples.
        live_every: rows per live batch.
        frame_rate_hz: display rate of the recorded body poses (3D view).
        setup: a prebuilt :func:`~funnel_mj.scenario.factory.build` result (benchmarks reuse one).
        engine_law: ``auto``: the compiled law whenever there is one; ``compiled``: require it;
            ``python``: the law's Python class, called once per sample, even where a compiled
            kernel exists (same traces, slower).

    Raises:
        SimulationError: MuJoCo reported bad accelerations or NaN; names the time and joint. A
            failure after the first sample carries ``partial``: the :class:`RunResult` of the
            rows simulated before it (traces cut there, wall time NaN).
        FunnelMjError: ``engine_law="compiled"`` for a law without a compiled kernel, an
            unknown ``engine_law``, or the compiled engine's native calls failed their import
            check.
    """
    from ..engine.run import run_loop, why_python

    if engine_law not in ENGINE_LAWS:
        raise FunnelMjError(f"engine_law = {engine_law!r}: allowed: {list(ENGINE_LAWS)}")

    s = setup if setup is not None else build(scenario)
    every = scenario.timing.control_every
    frame_every = frame_spacing(frame_rate_hz, s.dt)
    tr = allocate_traces(s, every, frame_every)
    reason = why_python(s)
    if engine_law == "compiled" and reason is not None:
        raise FunnelMjError(
            f"engine_law = 'compiled': the law is not compiled for {reason}; allowed for this "
            "law: 'auto', 'python'"
        )
    python_law = engine_law == "python" or reason is not None
    settled: list[Traces] = []
    start = initialize(scenario, s, python_law=python_law, settle_traces=settled)
    pre = settled[0] if settled else None
    engine = {"law": "python" if python_law else "compiled"}
    if reason is not None:
        engine["why_python"] = reason
    try:
        wall = run_loop(
            s, tr, every=every, frame_every=frame_every, progress=progress, live=live,
            live_every=live_every, name=scenario.name, check_warnings=check_warnings,
            warning_flags=warning_flags(s.plant.data), python_law=python_law,
        )  # fmt: skip
    except FunnelMjError as exc:  # the rows before the failure, for a sweep's failed row
        if exc.rows_done:
            part = RunResult(scenario, s, tr, law_violations(s.law), math.nan, start, engine, pre)
            exc.partial = part
        raise
    handover_after(start, tr)
    return RunResult(scenario, s, tr, law_violations(s.law), wall, start, engine, pre)


def law_violations(law: object) -> ViolationLog:
    """The law's funnel violations (an empty log for laws without a funnel)."""
    return law.violations if isinstance(law, FunnelLaw | FamilyLaw) else ViolationLog()
