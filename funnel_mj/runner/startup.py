"""How a run starts (``[init]``): at rest, after a simulated settle phase, or model-based.

``rest`` (the braked plant on the start pose, controller states zero), ``settle`` (then the
scenario's own loop holds the pose for ``settle_s`` before t = 0; ``init.handover`` picks what the
funnel does at t = 0) and ``steady_state`` (integrators preloaded from the plant model, labelled
``model_based_init``). Every run and every sweep plant starts here; ``docs/concepts.md`` and
``docs/handover.md`` describe the modes.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..controllers import FunnelLaw
from ..controllers.references import StepSequenceReference
from ..controllers.reldeg import FamilyLaw
from ..engine.mjwarnings import SimulationError, check_warnings, warning_flags
from ..engine.setup import Setup
from ..errors import FunnelMjError
from ..plants.protocol import axis_layout
from ..scenario import Scenario

if TYPE_CHECKING:
    from ..engine.traces import Traces

FloatArray = NDArray[np.float64]
RAD2DEG = 180.0 / math.pi


def hold_reference(setup: Setup) -> FloatArray:
    """The reference held during a settle phase (n,): the start pose (arm) or standstill."""
    ref = setup.reference
    if isinstance(ref, StepSequenceReference):  # speed steps: the plant rests at zero speed
        return np.zeros(ref.n)
    return np.asarray(ref.evaluate(0.0)[0], dtype=np.float64)


def start_pose(sc: Scenario, setup: Setup) -> FloatArray:
    """Link angles of the start (``initial`` or the reference at t = 0)."""
    if sc.initial is not None:
        return np.asarray(sc.initial, dtype=np.float64)
    return np.asarray(setup.reference.evaluate(0.0)[0], dtype=np.float64)


def n_settle_steps(sc: Scenario, dt: float) -> int:
    """Physics steps of the settle phase (a whole number of control periods; 0 without one)."""
    if sc.init.mode != "settle" or sc.init.settle_s is None:
        return 0
    every = sc.timing.control_every
    rows = max(1, math.ceil(sc.init.settle_s / (dt * every) - 1e-9))
    return rows * every


def _refs(keys: tuple[str, ...], pos: FloatArray) -> dict[str, FloatArray]:
    """The reference ``pos`` at rest, by the plant kind's reference keys (r, ṙ, r̈)."""
    return {k: pos[None] if i == 0 else np.zeros((1, pos.size)) for i, k in enumerate(keys)}


def initialize(
    sc: Scenario,
    setup: Setup,
    python_law: bool | None = None,
    settle_traces: list[Traces] | None = None,
) -> dict[str, Any]:
    """Put plant and law into the scenario's start state (running a settle phase if asked).

    ``python_law``: run the settle phase's law in Python (None: only where it has no compiled
    kernel; :func:`~funnel_mj.runner.simulation.simulate` passes its choice). ``settle_traces``:
    given, the settle phase's traces (times −settle_s … 0) are appended to it.

    Returns:
        The start report for ``summary.json``: ``mode``, ``model_based`` and, for ``settle``,
        ``settle_s`` and what happened while holding (errors, peak input, violations).

    Raises:
        FunnelMjError: the funnel does not contain the initial error at the start.
        SimulationError: the settle phase diverged, or left an error outside the funnel at t = 0.
    """
    from ..engine.layout import plant_kind

    plant, law = setup.plant, setup.law
    keys = plant_kind(plant)[0].reference  # what the law's reference holds
    u_hold = plant.rest_state(start_pose(sc, setup))  # the plant's own equilibrium
    mode = sc.init.mode
    if mode == "steady_state":
        law.reset(1, u_hold[None])
    else:
        law.reset(1, None)
        plant.data.ctrl[:] = 0.0  # the brake holds the plant; nothing is commanded yet
    report: dict[str, Any] = {"mode": mode, "model_based": sc.init.model_based}
    n_settle = n_settle_steps(sc, setup.dt)
    if n_settle and plant.kind == "slide":
        raise FunnelMjError(
            "init.mode = 'settle': the slide starts at rest before its disturbance; "
            "allowed: 'rest', 'steady_state'"
        )
    if n_settle and getattr(plant, "kind", "") == "acc92":
        raise FunnelMjError(
            "init.mode = 'settle': the acc92 benchmark starts with its impulse at t = 0; "
            "allowed: 'rest', 'steady_state'"
        )
    if n_settle:
        held = hold_reference(setup)
        step = np.asarray(setup.reference.evaluate(0.0)[0], dtype=np.float64)
        if sc.init.handover == "continuous" and not np.array_equal(step, held):
            raise FunnelMjError(
                f"init.handover = 'continuous': the reference steps at t = 0 (held "
                f"{held.tolist()}, then {step.tolist()}), a funnel cannot go on across a step; "
                "allowed here: 'restart'"
            )
        _check_initial(sc, law, plant.measure(ideal=True), _refs(keys, held))
        report["settle_s"] = n_settle * setup.dt
        report["settle"], tr = _settle(sc, setup, held, n_settle, python_law)
        report["handover"] = _handover_before(sc, tr)
        if settle_traces is not None:
            settle_traces.append(tr)
        if sc.init.handover == "continuous":
            law.continue_clock(n_settle * setup.dt)
        else:
            law.restart_clock()
    r0 = setup.reference.evaluate(0.0)
    ref0 = _refs(keys, np.asarray(r0[0]))
    _check_initial(sc, law, plant.measure(ideal=True), ref0, after=n_settle)
    return report


def _check_initial(
    sc: Scenario, law: Any, meas: Any, ref: dict[str, FloatArray], after: int = 0
) -> None:
    if not isinstance(law, FunnelLaw | FamilyLaw):
        return
    try:
        if isinstance(law, FunnelLaw):  # the message quotes f0 in the unit the user wrote
            law.check_initial(meas, ref, *sc.user_key("controller.boundary.f0"))
        else:
            law.check_initial(meas, ref)
    except FunnelMjError as exc:
        if not after:
            raise
        # the loop could not hold the start pose: a failed run (exit 1), not bad input
        raise SimulationError(f"after the settle phase (init.settle_s): {exc}") from None


_HANDOVER_SIGNALS = {"gain": "funnel/gain", "command": "input/command"}


def handover_after(report: dict[str, Any], tr: Any) -> None:
    """Complete ``report["handover"]`` with the run's first sample (gain and command at t = 0)
    and the jump: first run sample − last settle sample."""
    h = report.get("handover")
    if h is None or not len(tr):
        return
    for name, key in _HANDOVER_SIGNALS.items():
        if name in h:
            first = np.asarray(tr[key][0], dtype=np.float64)
            h[name]["first_run"] = first.tolist()
            h[name]["jump"] = (first - np.asarray(h[name]["last_settle"])).tolist()


def _handover_before(sc: Scenario, tr: Any) -> dict[str, Any]:
    """Gain and command of the last settle sample, and the change over that sample."""
    out: dict[str, Any] = {"rule": sc.init.handover}
    for name, key in _HANDOVER_SIGNALS.items():
        if key in tr and len(tr) >= 2:
            x = np.asarray(tr[key], dtype=np.float64)
            out[name] = {"last_settle": x[-1].tolist(), "settle_step": (x[-1] - x[-2]).tolist()}
    return out


def _settle(
    sc: Scenario, setup: Setup, held: FloatArray, n_settle: int, python_law: bool | None
) -> tuple[dict[str, Any], Traces]:
    """Hold ``held`` with the scenario's closed loop for ``n_settle`` physics steps.

    Returns what happened while holding (for the start report) and the phase's traces.

    The same engine as the run (:func:`~funnel_mj.engine.run.run_loop`): the compiled law where
    there is one, else the law called once per control sample; plant-layer time
    ``-settle_s … 0``, the law's clock from 0, no display frames.

    Returns:
        What happened while holding, and the phase's traces.
    """
    from ..engine.layout import allocate_traces
    from ..engine.run import run_loop, why_python

    plant, law = setup.plant, setup.law
    arm = axis_layout(plant) is not None  # the arm (a slide has no settle phase)
    every = sc.timing.control_every
    hold = replace(setup, reference=StepSequenceReference([0.0], held[None]), n_steps=n_settle)
    if python_law is None:
        python_law = why_python(setup) is not None
    tr = allocate_traces(hold, every, None)
    run_loop(
        hold, tr, every=every, frame_every=n_settle, progress=False, live=None, live_every=1,
        name=sc.name, check_warnings=check_warnings, warning_flags=warning_flags(plant.data),
        python_law=python_law, k0=-n_settle,
    )  # fmt: skip
    tr.time -= n_settle * setup.dt  # on the plant's clock: the phase ends at t = 0
    tr.step -= n_settle
    key, signal = ("motor_pos", "position_motor") if arm else ("omega_a", "speed_load")
    signal = ("tracking/" if arm else "servo/") + signal
    err_max = np.max(np.abs(held - tr[signal]), axis=0)
    peak = np.max(np.abs(tr["input/applied"]), axis=0)
    final = np.abs(held - plant.truth()[key])
    violations = len(law.violations) if isinstance(law, FunnelLaw | FamilyLaw) else 0
    if arm:
        out = {
            "max_abs_error_motor_deg": (err_max * RAD2DEG).tolist(),
            "final_abs_error_motor_deg": (final * RAD2DEG).tolist(),
        }
    else:
        out = {
            "max_abs_error_load_rad_s": err_max.tolist(),
            "final_abs_error_load_rad_s": final.tolist(),
        }
    return out | {"peak_input": peak.tolist(), "funnel_violations": violations}, tr
