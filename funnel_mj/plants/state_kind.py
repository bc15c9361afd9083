"""The kind of a plant measured as its named state (the acc92 benchmark): a
:class:`~.protocol.StateLayout` as buffers and compiled hooks (:class:`~.protocol.PlantKind`),
as ``Acc92Plant.measure``/``actuate`` do them.

The measurement ``[x1, x2, v1, v2, a2]`` is the scratch block's first five values (sensor j is
noise group j); the command is clipped to |u| ≤ the limit.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
from numba import njit

from ..buffers import Arena, FloatArray, Head, IntArray, MjArrays, put_sensors, sense
from .acc92 import accel
from .axis_kind import no_pre_step
from .protocol import PlantKind, Run, StateLayout, state_layout

_accel = njit(cache=True)(accel)  # a2: the plant's own formula, compiled
_STATE = ("x1", "x2", "v1", "v2")  # truth() keys of the traces after the reference, in order


class StateHead(NamedTuple):
    """The plant's blocks (offsets in ``W``, ``L`` and ``T``)."""

    nw: int = 0  # noise row width
    limv: int = 0  # [|u| limit, k, m2]
    qnt: int = 0  # the five sensors' quanta
    noise: int = 0  # noise rows
    ncol: int = 0  # each sensor's column in a noise row (-1: no noise)
    mq: int = 0  # qpos addresses of x1, x2, qvel addresses of v1, v2
    act: int = 0  # the actuator
    t_pos: int = 0  # x1, x2, v1, v2
    t_link: int = 0
    t_err: int = 0
    t_errl: int = 0


_FIELDS = ("t_ref", "t_pos", "t_link", "t_err", "t_errl")  # StateLayout.traces, in order


def _pack(a: Arena, sl: StateLayout, run: Run) -> dict[str, str]:
    a.put_i("mq", np.concatenate([sl.qadr, sl.vadr]))
    a.put_i("act", [sl.act_id])
    a.put_f("limv", [sl.input_limit, *sl.spring])
    put_sensors(a, list(sl.sensors), 1, run.n_rows)
    return dict(zip(sl.traces, _FIELDS, strict=True))


def _pack_steps(a: Arena, sl: StateLayout, run: Run) -> None:
    """Nothing: the plant adds no force of its own."""


@njit(cache=True)
def _measure(
    k: int, row: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: StateHead
) -> None:
    qpos, qvel = mj.qpos, mj.qvel
    ix, scr, lim = p.mq, h.scr, p.limv
    x1, x2 = qpos[L[ix]], qpos[L[ix + 1]]
    W[scr] = sense(W, L, p, row, 0, 0, x1)
    W[scr + 1] = sense(W, L, p, row, 1, 0, x2)
    W[scr + 2] = sense(W, L, p, row, 2, 0, qvel[L[ix + 2]])
    W[scr + 3] = sense(W, L, p, row, 3, 0, qvel[L[ix + 3]])
    W[scr + 4] = sense(W, L, p, row, 4, 0, _accel(W[lim + 1], W[lim + 2], x1, x2))


@njit(cache=True)
def _actuate(
    k: int, row: int, mj: MjArrays, W: FloatArray, L: IntArray, h: Head, p: StateHead,
    T: FloatArray,
) -> None:  # fmt: skip
    qpos, qvel, ctrl = mj.qpos, mj.qvel, mj.ctrl
    ix, a, sat = p.mq, L[p.act], h.sat
    c, lim = W[h.scr + 8 * h.n], W[p.limv]
    if abs(c) > lim:
        ctrl[a] = np.sign(c) * lim
        W[sat] = 1.0
    else:
        ctrl[a] = c
        W[sat] = 0.0
    T[h.t_ref + row] = W[h.ref + row * h.nref]
    T[p.t_pos + row], T[p.t_link + row] = qpos[L[ix]], qpos[L[ix + 1]]
    T[p.t_err + row], T[p.t_errl + row] = qvel[L[ix + 2]], qvel[L[ix + 3]]
    T[h.t_cmd + row], T[h.t_app + row], T[h.t_sat + row] = c, ctrl[a], W[sat]


def _channels(sl: StateLayout) -> tuple[list[str], dict[str, list[str]]]:
    return list(sl.channels), {k: list(labels) for k, labels in sl.traces.items()}


def _before_sample(
    sl: StateLayout, plant: Any, W: FloatArray, p: StateHead, k: int, t: float
) -> None:
    pass


def _trace_row(sl: StateLayout, plant: Any, sig: dict[str, Any], row: int, r_pos: Any) -> None:
    truth = plant.truth()
    ref, *state = sl.traces
    sig[ref][row] = r_pos
    for name, key in zip(state, _STATE, strict=True):
        sig[name][row] = truth[key]


def _finish(
    sl: StateLayout, plant: Any, W: FloatArray, p: StateHead, last_step: int, t: float | None
) -> None:
    pass


STATE = PlantKind(
    "state", state_layout, ("x2", "v2", "a2"), StateHead, _channels, _pack, _pack_steps,
    _FIELDS, no_pre_step, _measure, _actuate, _before_sample, _trace_row, _finish,
)  # fmt: skip
