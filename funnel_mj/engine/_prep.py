"""The flat buffers of the compiled loop, from a :class:`~funnel_mj.engine.setup.Setup`.

``W`` (float64: parameters, state, scratch and per-sample tables), ``L`` (int64: plant addresses,
the law's block), ``T`` (the traces, whose arrays in the :class:`~funnel_mj.engine.traces.Traces`
become views of it), the :class:`~funnel_mj.buffers.Head` that names the law's blocks and the
plant kind's header that names the plant's (:mod:`funnel_mj.plants.kinds`). Everything that needs
a transcendental function is evaluated here with numpy (see :mod:`funnel_mj.engine.run`).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from ..buffers import LAW_PYTHON, N_SCRATCH, Arena, FloatArray, Head, IntArray
from ..controllers.compiled_law import CompiledLaw
from ..controllers.references import QuinticPTPReference, StepSequenceReference
from ..controllers.twins import compiled_step
from ..plants.protocol import Run
from . import _native
from ._user import put_user
from .layout import plant_kind

if TYPE_CHECKING:
    from .setup import Setup
    from .traces import Traces

_POW = np.array([2.0, 3.0])  # exponents as data: math.pow(x, 2.0) must stay pow, not x*x
_COMMON = {"input/command": "t_cmd", "input/applied": "t_app", "input/saturated": "t_sat"}


def _reference_table(ref: Any, t: FloatArray, width: int) -> FloatArray:
    """Rows of the reference at the sample times ``t`` [s]: its value and, for ``width`` 2 or
    3, its derivatives, as ``ref.evaluate`` gives them."""
    if isinstance(ref, StepSequenceReference):
        pos = ref.values[np.maximum(np.searchsorted(ref.times, t, side="right") - 1, 0)]
        return np.hstack([pos] + [np.zeros_like(pos)] * (width - 1))
    if width > 2:
        return np.array([np.concatenate(ref.evaluate(float(x))) for x in t]).reshape(t.size, -1)
    dq = ref.end - ref.start
    if isinstance(ref, QuinticPTPReference):
        tab = _quintic_table(t, ref.start, dq, ref.duration, ref.start_time, _POW)
    else:
        tab = _ptp_table(t, ref.start, dq, np.array(ref._profile()), ref.start_time, _POW)
    return tab[:, : width * ref.n]


def _run(s: Setup, tr: Traces, k0: int) -> Run:
    return Run(
        s.law.n_channels, len(tr), s.dt, s.n_steps, k0, tr.step + k0, tuple(s.disturbances),
        (_native.ATAN_LOOP, _native.ATAN_DATA),
    )  # fmt: skip


def prepare(
    s: Setup, tr: Traces, every: int, *, python_law: bool = False, k0: int = 0
) -> tuple[FloatArray, IntArray, Head, Any, FloatArray, CompiledLaw | None]:
    """The buffers ``W``, ``L``, ``T``, the headers ``h`` and ``p`` (the plant kind's) of a run
    (module docstring) and the compiled-protocol law the loop calls (the law itself or its twin;
    None: a Python law); fills ``tr.time``/``step``.

    ``python_law``: only what the plant's ``pre_step`` reads (the law runs in Python,
    ``h.law = LAW_PYTHON``; ``T`` unused). ``k0``: the plant-layer time of step 0, in steps (a
    settle phase: ``-s.n_steps``).
    """
    law, plant = s.law, s.plant
    n, n_rows = law.n_channels, len(tr)
    kind, lay = plant_kind(plant)
    a = Arena()
    t = np.asarray((np.arange(n_rows, dtype=np.int64) * every) * s.dt, dtype=np.float64)
    tr.time[:] = t
    tr.step[:] = np.arange(n_rows, dtype=np.int64) * every
    if python_law:
        a.head.update(n=plant.n_channels, law=LAW_PYTHON)
        kind.pack_steps(a, lay, _run(s, tr, k0))
        return (*a.arrays(kind.header), np.zeros(1), None)
    a.head["n"] = n
    a.put_f("sat", np.zeros(n))
    a.put_f("scr", np.zeros(N_SCRATCH * n))
    tab = _reference_table(s.reference, t, len(kind.reference))  # per-sample tables
    a.put_f("ref", tab)
    a.head["nref"] = tab.shape[1]
    step = compiled_step(law, kind.name, (_native.EXP_LOOP, _native.EXP_DATA))
    outputs = put_user(a, step)  # its traced outputs; called by address
    names: dict[str, str | int] = dict(_COMMON)  # a header field, or a slot of the law's block
    names.update(kind.pack(a, lay, _run(s, tr, k0)))
    names.update({k: slot for k, slot, _ in outputs})
    # the trace arrays become views of one block the kernels write
    size = sum(v.size for k, v in tr.signals.items() if k in names)
    # the slots the plant writes and does not trace go to a tail of T that no trace views
    mapped = {names[k] for k in tr.signals if k in names}
    unused = [f for f in kind.writes if f not in mapped]
    T = np.full(size + (n_rows * n if unused else 0), np.nan)
    a.head.update(dict.fromkeys(unused, size))
    law_slots, off = {}, 0
    for name, arr in tr.signals.items():
        if name not in names:  # written by the caller (the disturbance channels)
            continue
        slot = names[name]
        if isinstance(slot, str):
            a.head[slot] = off
        else:
            law_slots[slot] = off
        tr.signals[name] = T[off : off + arr.size].reshape(arr.shape)
        off += arr.size
    W, L, h, p = a.arrays(kind.header)
    L[list(law_slots)] = list(law_slots.values())
    return W, L, h, p, T, step


@njit(cache=True)
def _quintic_table(
    t: FloatArray, start: FloatArray, dq: FloatArray, T: float, t0: float, pw: FloatArray
) -> FloatArray:
    """QuinticPTPReference.evaluate for every t: rows [pos..., vel...]."""
    n = start.size
    out = np.empty((t.size, 2 * n))
    for r in range(t.size):
        tau = (t[r] - t0) / T
        if 0.0 > tau:
            tau = 0.0
        if 1.0 < tau:
            tau = 1.0
        s = math.pow(tau, pw[1]) * (10.0 - 15.0 * tau + 6.0 * math.pow(tau, pw[0]))
        v = 30.0 * math.pow(tau, pw[0]) * math.pow(1.0 - tau, pw[0]) / T
        for j in range(n):
            out[r, j] = start[j] + dq[j] * s
            out[r, n + j] = dq[j] * v
    return out


@njit(cache=True)
def _ptp_table(
    t: FloatArray, start: FloatArray, dq: FloatArray, prof: FloatArray, t0: float, pw: FloatArray
) -> FloatArray:
    """PTPReference.evaluate for every t (prof = its (ṡ_max, s̈_max, T_a, T_e))."""
    n = start.size
    sd, sdd, ta, te = prof[0], prof[1], prof[2], prof[3]
    out = np.empty((t.size, 2 * n))
    for r in range(t.size):
        tau = t[r] - t0
        if te == 0.0 or tau <= 0.0:
            s, v = 0.0, 0.0
        elif tau < ta:
            s, v = 0.5 * sdd * math.pow(tau, pw[0]), sdd * tau
        elif tau < te - ta:
            s, v = 0.5 * sdd * math.pow(ta, pw[0]) + sd * (tau - ta), sd
        elif tau < te:
            rr = te - tau
            s, v = 1.0 - 0.5 * sdd * math.pow(rr, pw[0]), sdd * rr
        else:
            s, v = 1.0, 0.0
        for j in range(n):
            out[r, j] = start[j] + dq[j] * s
            out[r, n + j] = dq[j] * v
    return out
