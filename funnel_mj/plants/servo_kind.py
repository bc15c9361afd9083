"""The two-mass servo's kind: a :class:`~.protocol.ServoLayout` as buffers and compiled hooks
(:class:`~.protocol.PlantKind`).

Before each ``mj_step1`` the load torque and the plant-layer terms of
:func:`~.two_mass_terms.plant_terms` (the one definition, which ``TwoMassForces.apply`` also
calls), with numpy's own arctan loop called by address; at a sample the sensors (Ω_M, Δφ, Ω_A),
the torque limit and the servo traces.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from .._ccall import ufunc_loop_at
from ..buffers import Arena, FloatArray, Head, IntArray, MjArrays, put_sensors, sense
from .protocol import SERVO_SLOTS, PlantKind, Run, ServoLayout, servo_layout
from .two_mass_terms import plant_terms


class ServoHead(NamedTuple):
    """The servo's blocks, flags and plant scalars."""

    lim: int = 0  # flag: the torque limit applies
    expl: int = 0  # flag: explicit friction
    nw: int = 0  # noise row width
    atan: int = 0  # numpy's arctan loop and its data argument (addresses)
    atan_data: int = 0
    # offsets in W
    qnt: int = 0  # sensor quanta, one per group
    noise: int = 0  # noise rows
    ml: int = 0  # the load torque, one per physics step
    atw: int = 0  # the arctan's argument and result
    # offsets in L
    ncol: int = 0  # each sensor group's column in a noise row (-1: no noise)
    mq: int = 0  # qpos of motor, load; qvel of motor, load; the shaft tendon
    act: int = 0  # the actuator
    atl: int = 0  # the arctan call's args/dims/steps block (5)
    # offsets in T: Ω_M, Ω_A, Δφ, M_L
    t_pos: int = 0
    t_link: int = 0
    t_err: int = 0
    t_errl: int = 0
    coef: float = 0.0  # plant_terms' parameters (ServoLayout)
    gr: float = 0.0
    tlim: float = 0.0  # the torque limit [N·m]
    mnf0: float = 0.0
    mnf: float = 0.0
    d: float = 0.0
    abl: float = 0.0
    sharp: float = 0.0
    two: float = 2.0  # the implicit friction slope's exponent, as data (docs/reference/engine.md)


# the trace fields by the slot (protocol.SERVO_SLOTS) the layout names
_FIELDS = dict(zip(SERVO_SLOTS, ("t_ref", "t_pos", "t_link", "t_err", "t_errl"), strict=True))


def _pack_steps(a: Arena, sv: ServoLayout, run: Run) -> None:
    a.head.update(
        coef=sv.coef_m, gr=sv.gr, tlim=sv.torque_limit or 0.0, mnf0=sv.m_nf0, mnf=sv.m_nf, d=sv.d,
        abl=sv.a_bl, sharp=sv.sharpness, lim=sv.torque_limit is not None,
        expl=not sv.implicit_friction, atan=run.atan[0], atan_data=run.atan[1],
    )  # fmt: skip
    a.put_i("mq", [sv.qpos_motor, sv.qpos_load, sv.qvel_motor, sv.qvel_load, sv.tendon])
    a.put_i("act", [sv.act_id])
    a.put_i("atl", np.zeros(5))
    a.put_f("atw", np.zeros(2))
    ts = np.asarray((np.arange(run.n_steps, dtype=np.int64) + run.k0) * run.dt)
    a.put_f("ml", sv.load_torque(ts))  # ts: the t of plant.before_step(t) at each step


def _pack(a: Arena, sv: ServoLayout, run: Run) -> dict[str, str]:
    _pack_steps(a, sv, run)
    put_sensors(a, [sv.sensors[k] for k in ("omega_m", "twist", "omega_a")], 1, run.n_rows)
    return {k: _FIELDS[slot] for k, (slot, _) in sv.traces.items()}


@njit(cache=True)
def _pre_step(k: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: ServoHead) -> None:
    """The servo's ``before_step``: load torque and the plant-layer terms."""
    qpos, qvel, qfrc = mj.qpos, mj.qvel, mj.qfrc_applied
    ix = p.mq
    W[p.atw] = p.sharp * qvel[L[ix + 3]]
    w = W.ctypes.data + 8 * p.atw
    ufunc_loop_at(p.atan, p.atan_data, L, p.atl, w, w + 8, 1)
    implicit = not p.expl
    tau_m, tau_l, damp_l, damp_s = plant_terms(
        implicit, p.coef, p.gr, p.d, p.abl, p.mnf, p.mnf0, p.sharp, p.two, qpos[L[ix]],
        qpos[L[ix + 1]], qvel[L[ix + 2]], qvel[L[ix + 3]], W[p.atw + 1], W[p.ml + k],
    )  # fmt: skip
    if implicit:
        mj.dof_damping[L[ix + 3]] = damp_l
        mj.tendon_damping[L[ix + 4]] = damp_s
    qfrc[L[ix + 2]] = tau_m
    qfrc[L[ix + 3]] = tau_l


@njit(cache=True)
def _measure(
    k: int, row: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: ServoHead
) -> None:
    """The servo's sensors: measured (Ω_M, Δφ, Ω_A) into the scratch block."""
    qpos, qvel = mj.qpos, mj.qvel
    ix, out = p.mq, h.scr
    w_m, x, w_a = qvel[L[ix + 2]], p.coef * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    W[out], W[out + 1] = sense(W, L, p, row, 0, 0, w_m), sense(W, L, p, row, 1, 0, x)
    W[out + 2] = sense(W, L, p, row, 2, 0, w_a)


@njit(cache=True)
def _actuate(
    k: int, row: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: ServoHead,
    T: FloatArray,
) -> None:  # fmt: skip
    """The servo's ``actuate`` of the command (torque limit) and the servo traces."""
    qpos, qvel, ctrl = mj.qpos, mj.qvel, mj.ctrl
    ix, c = p.mq, W[h.scr + 8 * h.n]
    w_m, x, w_a = qvel[L[ix + 2]], p.coef * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    r = W[h.ref + row * h.nref]
    a, sat = L[p.act], h.sat
    lim = p.tlim
    if p.lim and abs(c) > lim:
        ctrl[a] = np.sign(c) * lim
        W[sat] = 1.0
    else:
        ctrl[a] = c
        W[sat] = 0.0
    T[h.t_ref + row], T[p.t_pos + row], T[p.t_link + row] = r, w_m, w_a
    T[p.t_err + row], T[p.t_errl + row] = x, W[p.ml + k]
    T[h.t_cmd + row], T[h.t_app + row], T[h.t_sat + row] = c, ctrl[a], W[sat]


def _channels(sv: ServoLayout) -> tuple[list[str], dict[str, list[str]]]:
    return list(sv.channels), {k: list(labels) for k, (_, labels) in sv.traces.items()}


def _before_sample(
    sv: ServoLayout, plant: Any, W: FloatArray, p: ServoHead, k: int, t: float
) -> None:
    sv.report_load_torque(float(W[p.ml + k]))  # before_step's M_L of this step


def _trace_row(sv: ServoLayout, plant: Any, sig: dict[str, Any], row: int, r_pos: Any) -> None:
    truth = plant.truth()  # its keys are the layout's slots
    for name, (slot, _) in sv.traces.items():
        sig[name][row] = r_pos if slot == "reference" else truth[slot]


def _finish(
    sv: ServoLayout, plant: Any, W: FloatArray, p: ServoHead, last_step: int, t: float | None
) -> None:
    if last_step >= 0:  # M_L of the last step, as the plant's before_step leaves it
        sv.report_load_torque(float(W[p.ml + last_step]))


SERVO = PlantKind(
    "servo", servo_layout, ("omega_a",), ServoHead, _channels, _pack, _pack_steps,
    tuple(_FIELDS.values()), _pre_step, _measure, _actuate, _before_sample, _trace_row, _finish,
)  # fmt: skip
