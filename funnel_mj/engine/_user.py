"""The compiled loop's branch for a user law of the compiled protocol (:mod:`.compiled_law`).

:func:`put_user` lays the law's parameters and state into the compiled loop's ``W`` and its step's
address into ``L`` (block ``L[H_USER]``: address, offset of ``p``, offset of ``x``, the slot of a
nonzero return code, the number of traced outputs, then per output its trace offset in ``T``, its
offset in the state row and its width); :func:`_user_sample` is one control sample: the plant's
sensors (the same kernels as the packaged laws'), the user's step called by address, actuation and
traces, the law's declared outputs included.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numba import njit

from ..controllers.compiled_law import CompiledLaw, call_law
from ._acc92 import state_actuate, state_measure
from ._kernels import (
    H_LAW,
    H_N,
    H_NREF,
    H_REF,
    H_SAT,
    H_SC,
    H_SCR,
    H_USER,
    LAW_USER,
    LAW_USER_STATE,
    S_DTC,
    _arm_actuate,
    _arm_measure,
)
from ._servo import _servo_actuate, _servo_measure

if TYPE_CHECKING:
    from ..controllers.base import FloatArray
    from ._prep import _Arena


def _put(a: _Arena, values: Any) -> int:
    arr = np.array(values, dtype=np.float64).reshape(-1)
    off = a.nf
    a.f.append(arr)
    a.nf += arr.size
    return off


def put_user(
    a: _Arena, sc: FloatArray, law: CompiledLaw, state_plant: bool = False
) -> list[tuple[str, int, int]]:
    """The law's step address, parameters and state (row 0) into the buffers; returns each
    traced output's name, the slot in ``L`` that takes its trace offset, and its width.
    ``state_plant``: on a plant with a state layout (acc92)."""
    law.check()
    a.head[H_LAW] = LAW_USER_STATE if state_plant else LAW_USER
    p, x, code = _put(a, law.params), _put(a, law.state[0]), _put(a, [0.0])
    outs = list(law.outputs.items())
    block = [law.compiled_step.address, p, x, code, len(outs)]
    for _name, sl in outs:
        block += [0, sl.start, sl.stop - sl.start]
    a.put_i(H_USER, block)
    sc[S_DTC] = law.dt
    base = a.head[H_USER] + 5
    return [(k, int(base + 3 * i), sl.stop - sl.start) for i, (k, sl) in enumerate(outs)]


def user_state(law: CompiledLaw, W: FloatArray, L: Any) -> tuple[FloatArray, int]:
    """The law's state row as the run left it (a (1, n_state) copy), and the step's last
    return code."""
    b = L[H_USER]
    x = L[b + 2]
    return W[x : x + law.state.shape[1]][None].copy(), int(W[L[b + 3]])


@njit(cache=True)
def _user_step(k: int, row: int, dt: float, W: Any, L: Any, T: Any) -> int:
    """The user's step by address on the measurement in scratch, and its declared outputs into
    their trace rows; 1 if the step returned a nonzero code (kept in its code slot)."""
    n, scr, b = L[H_N], L[H_SCR], L[H_USER]
    w = W.ctypes.data
    code = call_law(
        L[b], k * dt, W[L[H_SC] + S_DTC], n, w + 8 * scr, w + 8 * (L[H_REF] + row * L[H_NREF]),
        w + 8 * L[H_SAT], w + 8 * L[b + 1], w + 8 * L[b + 2], w + 8 * (scr + 8 * n),
    )  # fmt: skip
    if code != 0:
        W[L[b + 3]] = code
        return 1
    xb = L[b + 2]
    for i in range(L[b + 4]):  # the declared outputs: state slices into their trace rows
        o, xo, width = L[b + 5 + 3 * i], L[b + 6 + 3 * i], L[b + 7 + 3 * i]
        for j in range(width):
            T[o + row * width + j] = W[xb + xo + j]
    return 0


@njit(cache=True)
def _user_sample(
    k: int, row: int, arm: bool, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any,
    T: Any,
) -> int:  # fmt: skip
    """One sample of a compiled user law: measure, its step by address, actuate, traces; 1 if
    the step returned a nonzero code (kept in its code slot)."""
    n, scr = L[H_N], L[H_SCR]
    u = scr + 8 * n
    if arm:
        _arm_measure(row, qpos, qvel, W, L)  # scratch blocks 0, 1: [pos..., vel...]
    else:
        _servo_measure(row, qpos, qvel, W, L, scr)  # [Ω_M, Δφ, Ω_A]
    if _user_step(k, row, dt, W, L, T):
        return 1
    if arm:
        _arm_actuate(row, u, qpos, ctrl, W, L, T)
    else:
        _servo_actuate(k, row, W[u], qpos, qvel, ctrl, W, L, T)
    return 0


@njit(cache=True)
def _user_state_sample(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> int:
    """One sample of a compiled law on a plant with a state layout (acc92): y = [x1, x2, v1,
    v2, a2], r = [x2*, ẋ2*, ẍ2*]; 1 if the step returned a nonzero code."""
    state_measure(row, qpos, qvel, W, L)
    if _user_step(k, row, dt, W, L, T):
        return 1
    state_actuate(row, L[H_SCR] + 8, qpos, qvel, ctrl, W, L, T)
    return 0


def leave_law(step: CompiledLaw, tr: Any, W: FloatArray, L: Any) -> None:
    """Leave the law as its class would be after the run: the compiled step's state row read
    back, then its ``leave`` (violations, integrals, restarts)."""
    step.state = user_state(step, W, L)[0]
    step.leave(tr)


def raise_not_finite(step: CompiledLaw, t: float, W: FloatArray, L: Any) -> None:
    """Raise the law's own error for the sample at ``t`` [s] whose compiled step returned a
    nonzero code."""
    n, scr = L[H_N], L[H_SCR]
    step.state, code = user_state(step, W, L)
    raise step.failed(code, t, W[scr + 8 * n : scr + 9 * n][None].copy())
