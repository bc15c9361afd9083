"""The law's side of the compiled loop: a law of the compiled protocol (:mod:`.compiled_law`).

:func:`put_user` lays the law's parameters, state and return code into ``W``, its step's address
into the header (:class:`~funnel_mj.buffers.Head`) and its traced outputs into ``L`` (block
``L[h.outs]``, per output: its trace offset in ``T``, its offset in the state row, its width);
:func:`_user_step` calls the step by address at a control sample.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from numba import njit

from ..buffers import LAW_COMPILED, Head
from ..controllers.compiled_law import CompiledLaw, call_law

if TYPE_CHECKING:
    from ..buffers import Arena, FloatArray


def put_user(a: Arena, law: CompiledLaw) -> list[tuple[str, int, int]]:
    """The law's step address, parameters and state (row 0) into the buffers; returns each
    traced output's name, the slot in ``L`` that takes its trace offset, and its width."""
    law.check()
    a.head["law"] = LAW_COMPILED
    a.put_f("params", law.params)
    a.put_f("state", law.state[0])
    a.put_f("code", [0.0])
    outs = list(law.outputs.items())
    a.put_i("outs", [[0, sl.start, sl.stop - sl.start] for _name, sl in outs])
    a.head.update(step=law.compiled_step.address, nout=len(outs), dtc=law.dt)
    base = int(a.head["outs"])
    return [(k, int(base + 3 * i), sl.stop - sl.start) for i, (k, sl) in enumerate(outs)]


def user_state(law: CompiledLaw, W: FloatArray, h: Head) -> tuple[FloatArray, int]:
    """The law's state row as the run left it (a (1, n_state) copy), and the step's last
    return code."""
    return W[h.state : h.state + law.state.shape[1]][None].copy(), int(W[h.code])


@njit(cache=True)
def _user_step(k: int, row: int, dt: float, W: Any, L: Any, h: Head, T: Any) -> int:
    """The user's step by address on the measurement in scratch, and its declared outputs into
    their trace rows; 1 if the step returned a nonzero code (kept in its code slot)."""
    n, scr, b = h.n, h.scr, h.outs
    w = W.ctypes.data
    code = call_law(
        h.step, k * dt, h.dtc, n, w + 8 * scr, w + 8 * (h.ref + row * h.nref), w + 8 * h.sat,
        w + 8 * h.params, w + 8 * h.state, w + 8 * (scr + 8 * n),
    )  # fmt: skip
    if code != 0:
        W[h.code] = code
        return 1
    xb = h.state
    for i in range(h.nout):  # the declared outputs: state slices into their trace rows
        o, xo, width = L[b + 3 * i], L[b + 3 * i + 1], L[b + 3 * i + 2]
        for j in range(width):
            T[o + row * width + j] = W[xb + xo + j]
    return 0


def leave_law(step: CompiledLaw, tr: Any, W: FloatArray, h: Head) -> None:
    """Leave the law as its class would be after the run: the compiled step's state row read
    back, then its ``leave`` (violations, integrals, restarts)."""
    step.state = user_state(step, W, h)[0]
    step.leave(tr)


def raise_not_finite(step: CompiledLaw, t: float, W: FloatArray, h: Head) -> None:
    """Raise the law's own error for the sample at ``t`` [s] whose compiled step returned a
    nonzero code."""
    n, scr = h.n, h.scr
    step.state, code = user_state(step, W, h)
    raise step.failed(code, t, W[scr + 8 * n : scr + 9 * n][None].copy())
