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

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..controllers import ErcController, FunnelLaw, ViolationLog
from ..controllers.reldeg import FamilyLaw
from ..controllers.saturation import SaturationFunnelController
from ..errors import FunnelMjError
from ..plants.acc92 import STATE_KEYS as ACC92_KEYS
from ..plants.acc92 import Acc92Plant
from ..plants.arm import ArmPlant
from ..plants.disturbances import trace_layout
from ..plants.slide import SlidePlant
from ..scenario import Scenario
from ..scenario.factory import build
from ._mjlog import quiet_mujoco_log
from .mjwarnings import SimulationError as SimulationError
from .mjwarnings import check_warnings, warning_flags
from .setup import Setup
from .startup import handover_after, initialize
from .traces import Traces

if TYPE_CHECKING:
    from ..outputs.metrics import Metrics

quiet_mujoco_log()  # MuJoCo warnings become SimulationError lines; no MUJOCO_LOG.TXT in the cwd

LiveSink = Callable[[Traces, int, int], None]


@dataclass
class RunResult:
    """Outcome of :func:`simulate`."""

    scenario: Scenario
    setup: Setup
    traces: Traces
    violations: ViolationLog
    wall_time_s: float
    start: dict[str, Any] = field(default_factory=dict)
    #: how the law ran: ``{"law": "compiled" | "python"}`` (+ ``why_python``: no kernel for what)
    engine: dict[str, str] = field(default_factory=dict)
    #: the settle phase's traces (times −settle_s … 0; ``init.mode = "settle"``), else None
    settle: Traces | None = None

    @functools.cached_property
    def metrics(self) -> Metrics:
        """Metrics and bound verdicts of this run (:func:`funnel_mj.compute_metrics`)."""
        from ..outputs.metrics import compute_metrics

        return compute_metrics(self)

    @property
    def sim_time_s(self) -> float:
        """Simulated time [s]."""
        return float(self.setup.n_steps * self.setup.dt)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / max(self.wall_time_s, 1e-12)


def _layout(setup: Setup) -> dict[str, list[str]]:
    plant, law = setup.plant, setup.law
    n = plant.n_channels
    if isinstance(plant, ArmPlant):
        joints = plant.joint_names
        layout = {
            f"tracking/{k}": joints
            for k in ("reference", "position_motor", "position_link", "error_motor", "error_link")
        }
    elif isinstance(plant, SlidePlant):
        joints = ["x"]
        layout = {f"slide/{k}": joints for k in ("reference", "position", "error")}
        layout |= {"slide/velocity": ["v"], "slide/disturbance": ["F_d"]}
    elif isinstance(plant, Acc92Plant):
        joints = ["u"]
        layout = {"acc92/reference": ["x2_ref"]} | {f"acc92/{k}": [k] for k in ACC92_KEYS}
    else:
        joints = ["load"]
        layout = {
            "servo/reference": ["omega_a_ref"],
            "servo/speed_motor": ["omega_m"],
            "servo/speed_load": ["omega_a"],
            "servo/twist": ["twist"],
            "servo/load_torque": ["m_l"],
        }
    if isinstance(law, FunnelLaw):
        mimo = not isinstance(law.core, ErcController) and law.core.params.mode == "mimo"
        gains = ["norm"] if mimo else joints
        layout["funnel/error"] = [*joints, "norm"] if mimo else joints
        for k in ("boundary_upper", "boundary_lower", "gain", "psi"):
            layout[f"funnel/{k}"] = gains
        if isinstance(law.core, ErcController):
            layout["funnel/error_reference"] = joints
        if isinstance(law.core, SaturationFunnelController):  # ∂F_des before the widening
            layout["funnel/boundary_customer"] = gains
        layout["input/u_funnel"] = joints
        layout["input/u_pi"] = joints
    elif isinstance(law, FamilyLaw):  # BIR21 / sampled-data FC: e, ψ and the ‖e_k‖ per gain
        gains = ["norm"] if law.mimo else joints
        layout["funnel/error"] = [*joints, "norm"] if law.mimo else joints
        for k in ("boundary_upper", "boundary_lower", "gain", "psi"):
            layout[f"funnel/{k}"] = gains
        r = law.params.relative_degree
        layout["funnel/e_k_norm"] = [f"e{k}_{g}" for k in range(1, r + 1) for g in gains]
        layout["input/u_funnel"] = joints
        layout["input/u_pi"] = joints
    layout["input/command"] = joints[:n]
    layout["input/applied"] = joints[:n]
    layout["input/saturated"] = joints[:n]
    return layout | trace_layout(setup.disturbances)


def allocate_traces(setup: Setup, every: int, frame_every: int | None) -> Traces:
    """The trace table of ``setup``'s run (``frame_every`` None: without display frames)."""
    n_rows = (setup.n_steps + every - 1) // every
    tr = Traces.allocate(n_rows, _layout(setup))
    nbody = setup.plant.model.nbody
    n_frames = 0 if frame_every is None else (setup.n_steps + frame_every - 1) // frame_every
    tr.frame_time = np.zeros(n_frames)
    tr.body_pos = np.zeros((n_frames, nbody, 3))
    tr.body_quat = np.zeros((n_frames, nbody, 4))
    return tr


def simulate(
    scenario: Scenario,
    *,
    progress: bool | None = None,
    live: LiveSink | None = None,
    live_every: int = 500,
    frame_rate_hz: float = 60.0,
    setup: Setup | None = None,
    fast: bool | None = None,
) -> RunResult:
    """Run ``scenario`` once, every physics step in the compiled loop (:mod:`funnel_mj.engine.run`).

    A law with a compiled kernel (see :func:`~funnel_mj.engine.run.fast_path_reason`) runs inside
    the loop; any other law is called from it once per control sample (slower, same engine).
    ``summary.json``'s ``engine.law`` says which (``RunResult.engine``).

    Args:
        scenario: validated scenario.
        progress: show a progress bar (None: only when the run is projected to take > 2 s).
        live: called as ``live(traces, start, stop)`` with new rows every ``live_every`` samples.
        live_every: rows per live batch.
        frame_rate_hz: display rate of the recorded body poses (3D view).
        setup: a prebuilt :func:`~funnel_mj.scenario.factory.build` result (benchmarks reuse one).
        fast: None: the compiled law whenever there is one; True: require it; False: run the
            law's Python class even where a compiled kernel exists (same traces, slower).

    Raises:
        SimulationError: MuJoCo reported bad accelerations or NaN; names the time and joint. A
            failure after the first sample carries ``partial``: the :class:`RunResult` of the
            rows simulated before it (traces cut there, wall time NaN).
        FunnelMjError: ``fast=True`` for a law without a compiled kernel, or the compiled
            engine's native calls failed their import check.
    """
    from .run import fast_path_reason, run_fast

    s = setup if setup is not None else build(scenario)
    every = scenario.timing.control_every
    frame_every = max(1, round(1.0 / (frame_rate_hz * s.dt)))
    tr = allocate_traces(s, every, frame_every)
    reason = fast_path_reason(s)
    if fast and reason is not None:
        raise FunnelMjError(f"fast=True: the law is not compiled for {reason}; use fast=None")
    python_law = fast is False or reason is not None
    settled: list[Traces] = []
    start = initialize(scenario, s, python_law=python_law, settle_traces=settled)
    pre = settled[0] if settled else None
    engine = {"law": "python" if python_law else "compiled"}
    if reason is not None:
        engine["why_python"] = reason
    try:
        wall = run_fast(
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
