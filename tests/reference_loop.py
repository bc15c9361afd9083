"""A plain reference implementation of one run: the closed loop written out in Python/numpy.

This is the oracle of ``tests/test_fastloop.py``: the package's numpy loop and settle phase as
they were before the compiled engine became the only loop (each physics step in Python:
``plant.before_step`` → ``mj_step1`` → at a sample measure → ``law.step`` → actuate → trace row →
display frame → ``mj_step2`` → warning check). It uses the plant, law and reference classes, and
the start-up checks of :mod:`funnel_mj.runner.startup`, but none of the engine's code.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
import reference_plant

from funnel_mj.controllers import ErcController, FunnelLaw, ViolationLog
from funnel_mj.controllers.reldeg import FamilyLaw
from funnel_mj.engine.layout import _layout
from funnel_mj.engine.mjwarnings import check_warnings, warning_flags
from funnel_mj.engine.setup import Setup
from funnel_mj.engine.traces import Traces
from funnel_mj.errors import FunnelMjError
from funnel_mj.plants.acc92 import STATE_KEYS as ACC92_KEYS
from funnel_mj.plants.acc92 import Acc92Plant
from funnel_mj.plants.arm import ArmPlant, TwoMassPlant
from funnel_mj.plants.disturbances import Schedule, hold_mask, trace_rows
from funnel_mj.plants.slide import SlidePlant
from funnel_mj.runner.startup import (
    RAD2DEG,
    _check_initial,
    hold_reference,
    n_settle_steps,
    start_pose,
)
from funnel_mj.scenario import Scenario
from funnel_mj.scenario.factory import build


def _before_step(plant: Any, t: float) -> None:
    """The plant's pre-step terms; the two-mass servo's from the numpy oracle."""
    if isinstance(plant, TwoMassPlant):
        reference_plant.before_step(plant, t)
    else:
        plant.before_step(t)


def reference_run(
    scenario: Scenario, setup: Setup | None = None, frame_rate_hz: float = 60.0
) -> tuple[Traces, ViolationLog, dict[str, Any]]:
    """Run ``scenario`` with the reference loop; returns (traces, violations, start report)."""
    s = setup if setup is not None else build(scenario)
    plant, law, ref = s.plant, s.law, s.reference
    m, d = plant.model, plant.data
    every = scenario.timing.control_every
    n_rows = (s.n_steps + every - 1) // every
    tr = Traces.allocate(n_rows, _layout(s))
    frame_every = max(1, round(1.0 / (frame_rate_hz * s.dt)))
    n_frames = (s.n_steps + frame_every - 1) // frame_every
    tr.frame_time = np.zeros(n_frames)
    tr.body_pos = np.zeros((n_frames, m.nbody, 3))
    tr.body_quat = np.zeros((n_frames, m.nbody, 4))
    arm = isinstance(plant, ArmPlant)
    acc92 = isinstance(plant, Acc92Plant)
    slide = isinstance(plant, SlidePlant)
    start = _initialize(scenario, s)
    flags = warning_flags(d)
    funnel = isinstance(law, FunnelLaw | FamilyLaw)
    family = "funnel/e_k_norm" in tr.channels
    erc = isinstance(law, FunnelLaw) and isinstance(law.core, ErcController)
    mimo = "norm" in tr.channels.get("funnel/error", [])
    sig = tr.signals
    sat = np.zeros(plant.n_channels, dtype=bool)
    row = frame = 0
    sched = _disturbances(s, tr, every)
    for k in range(s.n_steps):
        t = k * s.dt
        _before_step(plant, t)
        if sched is not None:
            sched.apply(k, d)
        mujoco.mj_step1(m, d)
        if k % every == 0:
            r_pos, r_vel, r_acc = ref.evaluate(t)
            hold = bool(s.disturbances) and bool(hold_mask(s.disturbances, np.array([k]), s.dt)[0])
            meas = plant.measure(hold=True) if hold else plant.measure()
            if arm or slide:
                refs = {"pos": r_pos[None], "vel": r_vel[None]}
            elif acc92:
                refs = {"x2": r_pos[None], "v2": r_vel[None], "a2": r_acc[None]}
            else:
                refs = {"omega_a": r_pos[None]}
            u = law.step(t, meas, refs, sat[None])
            sat = plant.actuate(u[0])
            tr.time[row] = t
            tr.step[row] = k
            truth = plant.truth()
            if arm:
                sig["tracking/reference"][row] = r_pos
                sig["tracking/position_motor"][row] = truth["motor_pos"]
                sig["tracking/position_link"][row] = truth["link_pos"]
                sig["tracking/error_motor"][row] = r_pos - truth["motor_pos"]
                sig["tracking/error_link"][row] = r_pos - truth["link_pos"]
            elif slide:
                sig["slide/reference"][row] = r_pos
                sig["slide/position"][row] = truth["pos"]
                sig["slide/velocity"][row] = truth["vel"]
                sig["slide/error"][row] = r_pos - truth["pos"]
                sig["slide/disturbance"][row] = truth["disturbance"]
            elif acc92:
                sig["acc92/reference"][row] = r_pos
                for key in ACC92_KEYS:
                    sig[f"acc92/{key}"][row] = truth[key]
            else:
                sig["servo/reference"][row] = r_pos
                sig["servo/speed_motor"][row] = truth["omega_m"]
                sig["servo/speed_load"][row] = truth["omega_a"]
                sig["servo/twist"][row] = truth["twist"]
                sig["servo/load_torque"][row] = truth["load_torque"]
            if funnel:
                ls = law.signals
                if mimo:
                    sig["funnel/error"][row, :-1] = ls["error"][0]
                    sig["funnel/error"][row, -1] = ls["error_norm"][0, 0]
                else:
                    sig["funnel/error"][row] = ls["error"][0]
                if erc:
                    sig["funnel/boundary_upper"][row] = ls["boundary_upper"][0]
                    sig["funnel/boundary_lower"][row] = ls["boundary_lower"][0]
                    sig["funnel/error_reference"][row] = ls["error_reference"][0]
                else:
                    sig["funnel/boundary_upper"][row] = ls["boundary"][0]
                    sig["funnel/boundary_lower"][row] = -ls["boundary"][0]
                if "funnel/boundary_customer" in sig:  # saturation-aware FC: ∂F_des
                    sig["funnel/boundary_customer"][row] = ls["boundary_customer"][0]
                sig["funnel/gain"][row] = ls["gain"][0]
                sig["funnel/psi"][row] = ls["psi"][0]
                sig["input/u_funnel"][row] = ls["u"][0]
                sig["input/u_pi"][row] = ls["u_pi"][0]
                if family:
                    sig["funnel/e_k_norm"][row] = ls["e_norms"][0]
            for name, sl in getattr(law, "outputs", {}).items():  # a compiled law's own signals
                sig[name][row] = law.state[0, sl]
            sig["input/command"][row] = u[0]
            sig["input/applied"][row] = plant.applied()
            sig["input/saturated"][row] = sat
            row += 1
        if k % frame_every == 0:
            tr.frame_time[frame] = t
            tr.body_pos[frame] = d.xpos
            tr.body_quat[frame] = d.xquat
            frame += 1
        mujoco.mj_step2(m, d)
        if any(flags):
            check_warnings(m, d, t + s.dt)
    violations = law.violations if isinstance(law, FunnelLaw | FamilyLaw) else ViolationLog()
    for name, key in (("gain", "funnel/gain"), ("command", "input/command")):
        h = start.get("handover", {}).get(name)
        if h is not None:  # the run's first sample against the settle phase's last
            h["first_run"] = tr[key][0].tolist()
            h["jump"] = (tr[key][0] - np.asarray(h["last_settle"])).tolist()
    return tr, violations, start


def _disturbances(s: Setup, tr: Traces, every: int) -> Schedule | None:
    """A run's start: a fresh measurement, floating payloads and the disturbance trace rows."""
    if isinstance(s.plant, ArmPlant):
        s.plant.reset_measurement()
    if not s.disturbances or not isinstance(s.plant, ArmPlant):
        return None
    steps = np.arange(len(tr), dtype=np.int64) * every
    for name, v in trace_rows(s.disturbances, steps, s.dt).items():
        tr.signals[name][:] = v
    sched = Schedule(s.plant.model, s.disturbances, s.plant.n_channels, s.dt)
    sched.start(s.plant.data)
    return sched


def _refs(arm: bool, pos: Any, key: str = "omega_a") -> dict[str, Any]:
    """The reference ``pos`` at rest, as the law of each plant reads it."""
    if arm:
        return {"pos": pos[None], "vel": np.zeros((1, pos.size))}
    if key == "x2":  # acc92: the x2 set-point, at rest
        return {"x2": pos[None], "v2": np.zeros((1, pos.size)), "a2": np.zeros((1, pos.size))}
    return {key: pos[None]}  # two-mass: load speed


def _initialize(sc: Scenario, setup: Setup) -> dict[str, Any]:
    """``startup.initialize`` with the reference settle phase below."""
    plant, law = setup.plant, setup.law
    arm = isinstance(plant, ArmPlant) or isinstance(plant, SlidePlant)  # pos/vel references
    key = "x2" if getattr(plant, "kind", "") == "acc92" else "omega_a"
    u_hold = plant.rest_state(start_pose(sc, setup))
    mode = sc.init.mode
    if mode == "steady_state":
        law.reset(1, u_hold[None])
    else:
        law.reset(1, None)
        plant.data.ctrl[:] = 0.0
    report: dict[str, Any] = {"mode": mode, "model_based": sc.init.model_based}
    n_settle = n_settle_steps(sc, setup.dt)
    if n_settle and key == "x2":
        raise FunnelMjError("init.mode = 'settle': not for the acc92 plant")
    if n_settle:
        held = hold_reference(setup)
        _check_initial(sc, law, plant.measure(ideal=True), _refs(arm, held, key))
        report["settle_s"] = n_settle * setup.dt
        report["settle"], report["handover"] = _settle(sc, setup, held, n_settle)
        if sc.init.handover == "continuous":
            law.continue_clock(n_settle * setup.dt)
        else:
            law.restart_clock()
    r0 = setup.reference.evaluate(0.0)
    _check_initial(
        sc, law, plant.measure(ideal=True), _refs(arm, np.asarray(r0[0]), key), after=n_settle
    )
    return report


def _settle(
    sc: Scenario, setup: Setup, held: Any, n_settle: int
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Hold ``held`` with the scenario's closed loop for ``n_settle`` physics steps; the
    report and the handover's settle side (gain and command of the last two samples)."""
    plant, law = setup.plant, setup.law
    m, d = plant.model, plant.data
    arm = isinstance(plant, ArmPlant)
    every, dt = sc.timing.control_every, setup.dt
    refs = _refs(arm, held)
    key = "motor_pos" if arm else "omega_a"
    sat = np.zeros(plant.n_channels, dtype=bool)
    err_max = np.zeros(plant.n_channels)
    peak = np.zeros(plant.n_channels)
    flags = warning_flags(d)
    funnel = isinstance(law, FunnelLaw | FamilyLaw)
    last: list[dict[str, Any]] = []
    if arm:
        plant.reset_measurement()
        if setup.disturbances:  # none acts before t = 0; the payloads float
            Schedule(m, setup.disturbances, plant.n_channels, dt).start(d)
    for k in range(n_settle):
        t_plant = (k - n_settle) * dt
        _before_step(plant, t_plant)
        mujoco.mj_step1(m, d)
        if k % every == 0:
            u = law.step(k * dt, plant.measure(), refs, sat[None])
            last.append({"command": u[0].copy()})
            if funnel:
                last[-1]["gain"] = law.signals["gain"][0].copy()
            sat = plant.actuate(u[0])
            np.maximum(err_max, np.abs(held - plant.truth()[key]), out=err_max)
            np.maximum(peak, np.abs(plant.applied()), out=peak)
        mujoco.mj_step2(m, d)
        if any(flags):
            check_warnings(m, d, t_plant + dt)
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
    handover: dict[str, Any] = {"rule": sc.init.handover}
    if len(last) >= 2:
        for name in last[-1]:
            x1, x0 = last[-1][name], last[-2][name]
            handover[name] = {"last_settle": x1.tolist(), "settle_step": (x1 - x0).tolist()}
    return out | {"peak_input": peak.tolist(), "funnel_violations": violations}, handover
