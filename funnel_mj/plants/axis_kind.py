"""The axis plants' kind (the arm, the slide): an :class:`~.protocol.AxisLayout` as buffers and
compiled hooks (:class:`~.protocol.PlantKind`).

Each sample: the force table's value to ``qfrc_applied``, the sensors (noise, quantum; with the
arm's sensor flags its encoder, dropout hold and sensor faults), then the command clipped to
the current limit and the tracking traces, as ``ArmPlant.measure``/``actuate`` do.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from ..buffers import Arena, FloatArray, Head, IntArray, MjArrays, put_sensors, sense
from .disturbances import fault_mask, hold_mask
from .protocol import TRACE_SLOTS, AxisLayout, PlantKind, Run, axis_layout


class AxisHead(NamedTuple):
    """An axis plant's blocks and flags (offsets in ``W``, ``L`` and ``T``)."""

    lim: int = 0  # flag: the current limit applies
    quant: int = 0  # flags of the arm's sensors: encoder quantum, speed from position
    diff: int = 0  # differences, dropout hold, sensor faults
    dropout: int = 0
    faulty: int = 0
    xtr: int = 0  # flag: a force table or the speed trace
    fdof: int = -1  # the DOF of the force table (-1: none)
    nw: int = 0  # noise row width
    # offsets in W
    limv: int = 0  # current limits (n)
    qnt: int = 0  # sensor quanta, one per group
    noise: int = 0  # noise rows
    sens: int = 0  # [encoder Δt, started, last position (n), held pos, vel (2n), quantum (n)]
    hold: int = 0  # dropout, one per sample (1: hold)
    fault: int = 0  # sensor faults (samples, 2n) (1: that pos/vel channel reads NaN)
    ftab: int = 0  # the force, one per physics step
    # offsets in L
    ncol: int = 0  # each sensor group's column in a noise row (-1: no noise)
    mq: int = 0  # qpos addresses of the measured joints
    mv: int = 0  # their qvel addresses
    lq: int = 0  # the links' qpos addresses
    act: int = 0  # actuator ids
    # offsets in T
    t_pos: int = 0
    t_link: int = 0
    t_err: int = 0
    t_errl: int = 0
    t_vel: int = 0
    t_frc: int = 0


# the trace fields by the slot (protocol.TRACE_SLOTS) the layout names
_FIELDS = dict(
    zip(TRACE_SLOTS, ("t_ref", "t_pos", "t_link", "t_err", "t_errl", "t_vel", "t_frc"), strict=True)
)


def _pack(a: Arena, ax: AxisLayout, run: Run) -> dict[str, str]:
    n = run.n
    put_sensors(a, [ax.sensors["pos"], ax.sensors["vel"]], n, run.n_rows)
    a.head["lim"] = ax.input_limit is not None
    a.put_f("limv", ax.input_limit if ax.input_limit is not None else np.zeros(n))
    for field, v in (("mq", ax.motor_qadr), ("mv", ax.motor_vadr), ("lq", ax.link_qadr)):
        a.put_i(field, v)
    a.put_i("act", ax.act_ids)
    hold = hold_mask(run.disturbances, run.steps, run.dt)
    fault = fault_mask(run.disturbances, run.steps, run.dt, n)
    q, edt = ax.encoder_quantum, ax.encoder_dt
    a.head.update(quant=q is not None, diff=edt is not None, dropout=hold.any(), faulty=fault.any())
    block = np.zeros(2 + 4 * n)
    block[0] = edt if edt is not None else 1.0
    block[2 + 3 * n :] = q if q is not None else 1.0
    a.put_f("sens", block)
    a.put_f("hold", hold.astype(np.float64))
    a.put_f("fault", fault.astype(np.float64) if fault.any() else np.zeros(0))
    extra = ax.force is not None or ax.trace("velocity") is not None
    a.head.update(xtr=extra, fdof=ax.force_dof if ax.force is not None else -1)
    ts = np.asarray((np.arange(run.n_steps, dtype=np.int64) + run.k0) * run.dt)
    a.put_f("ftab", ax.force(ts) if ax.force is not None else np.zeros(0))  # plant.before_step's
    return {k: _FIELDS[slot] for k, (slot, _) in ax.traces.items()}


def _pack_steps(a: Arena, ax: AxisLayout, run: Run) -> None:
    """Nothing: an axis plant adds no force between samples."""


@njit(cache=True)
def no_pre_step(k: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: Any) -> None:
    """The ``pre_step`` of a kind that adds no force between samples."""


@njit(cache=True)
def _measure(
    k: int, row: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: AxisHead
) -> None:
    """The force of step ``k`` (as PythonSample calls ``plant.before_step(t)`` at each sample:
    with control_every > 1 it changes only at samples), then the measured motor positions and
    speeds into scratch blocks 0 and 1."""
    qpos, qvel, qfrc = mj.qpos, mj.qvel, mj.qfrc_applied
    if p.fdof >= 0:
        qfrc[p.fdof] = W[p.ftab + k]
    n, scr, mq, mv = h.n, h.scr, p.mq, p.mv
    if not (p.quant or p.diff or p.dropout or p.faulty):
        for j in range(n):
            W[scr + j] = sense(W, L, p, row, 0, j, qpos[L[mq + j]])
            W[scr + n + j] = sense(W, L, p, row, 1, j, qvel[L[mv + j]])
        return
    b = p.sens
    started = W[b + 1] != 0.0
    hold = p.dropout != 0 and W[p.hold + row] != 0.0 and started
    last, held, quantum = b + 2, b + 2 + n, b + 2 + 3 * n
    for j in range(n):
        y = sense(W, L, p, row, 0, j, qpos[L[mq + j]])
        if p.quant:
            y = np.rint(y / W[quantum + j]) * W[quantum + j]
        if p.diff:
            v = (y - (W[last + j] if started else y)) / W[b]
            W[last + j] = y
        else:
            v = sense(W, L, p, row, 1, j, qvel[L[mv + j]])
        if not hold:
            W[held + j], W[held + n + j] = y, v
        W[scr + j], W[scr + n + j] = W[held + j], W[held + n + j]
    W[b + 1] = 1.0
    if p.faulty:
        fault = p.fault + row * 2 * n
        for j in range(2 * n):
            if W[fault + j] != 0.0:
                W[scr + j] = np.nan


@njit(cache=True)
def _actuate(
    k: int, row: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: AxisHead,
    T: FloatArray,
) -> None:  # fmt: skip
    """ArmPlant.actuate of the command (current limit) and the tracking traces."""
    qpos, qvel, ctrl = mj.qpos, mj.qvel, mj.ctrl
    n, mq, lq, sat, cmd = h.n, p.mq, p.lq, h.sat, h.scr + 8 * h.n
    for i in range(n):
        c = W[cmd + i]
        a = L[p.act + i]
        if p.lim:
            hi = W[p.limv + i]
            ctrl[a] = min(max(c, -hi), hi)
            W[sat + i] = 1.0 if abs(c) > hi else 0.0
        else:
            ctrl[a] = c
            W[sat + i] = 0.0
        r = W[h.ref + row * h.nref + i]
        pm, pl = qpos[L[mq + i]], qpos[L[lq + i]]
        o = row * n + i
        T[h.t_ref + o], T[p.t_pos + o], T[p.t_link + o] = r, pm, pl
        T[p.t_err + o], T[p.t_errl + o] = r - pm, r - pl
        T[h.t_cmd + o], T[h.t_app + o], T[h.t_sat + o] = c, ctrl[a], W[sat + i]
    if p.xtr:  # the true speeds of the measured joints and the force of step k
        for i in range(n):
            T[p.t_vel + row * n + i] = qvel[L[p.mv + i]]
        if p.fdof >= 0:
            T[p.t_frc + row] = W[p.ftab + k]


def _channels(ax: AxisLayout) -> tuple[list[str], dict[str, list[str]]]:
    return list(ax.axes), {k: list(labels) for k, (_, labels) in ax.traces.items()}


def _before_sample(
    ax: AxisLayout, plant: Any, W: FloatArray, p: AxisHead, k: int, t: float
) -> None:
    if ax.force is not None:  # the slide's F_d of this step (mj_step2 applies it)
        plant.before_step(t)


def _trace_row(ax: AxisLayout, plant: Any, sig: dict[str, Any], row: int, r_pos: Any) -> None:
    """The trace row by the slots the layout names (the values ``truth()`` reports: the joints'
    ``qpos``/``qvel`` and the force ``before_step`` wrote)."""
    d = plant.data
    pos, link = d.qpos[ax.motor_qadr], d.qpos[ax.link_qadr]
    force = d.qfrc_applied[ax.force_dof] if ax.force is not None else 0.0
    values = {
        "reference": r_pos, "position": pos, "position_link": link, "error": r_pos - pos,
        "error_link": r_pos - link, "velocity": d.qvel[ax.motor_vadr], "force": force,
    }  # fmt: skip
    for name, (slot, _) in ax.traces.items():
        sig[name][row] = values[slot]


def _finish(
    ax: AxisLayout, plant: Any, W: FloatArray, p: AxisHead, last_step: int, t: float | None
) -> None:
    if ax.force is not None and t is not None:  # as the Python law's samples leave the plant
        plant.before_step(t)


AXIS = PlantKind(
    "axis", axis_layout, ("pos", "vel"), AxisHead, _channels, _pack, _pack_steps,
    tuple(_FIELDS.values()), no_pre_step, _measure, _actuate, _before_sample, _trace_row, _finish,
)  # fmt: skip
