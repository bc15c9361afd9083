"""The compiled physics-step loop of every run: MuJoCo, the plant's hooks, the law, traces.

Per physics step: the plant kind's ``pre_step`` → ``mj_step1`` → at a control sample the plant's
``measure``, the law's compiled step called by address (:mod:`funnel_mj.engine._user`) and the
plant's ``actuate`` with traces → display frame → ``mj_step2`` → warning counters. MuJoCo is
called through its C entry points (:mod:`funnel_mj.engine._native`). :func:`run_steps` returns
early with an ``RC_*`` code (a nonzero step code, a MuJoCo warning, a full live batch, or a
Python law's sample) and ``st`` saying where; the caller acts and calls again. It is compiled,
and cached on disk, once per plant kind (:func:`kind_tag`), never per law.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numba.extending import overload

from .._ccall import call2
from ..buffers import LAW_PYTHON, Head, MjArrays
from ..errors import FunnelMjError
from ..plants import kinds
from ..plants.protocol import PlantKind
from . import _native
from ._user import _user_step

# st: the loop state the caller keeps between calls
(ST_K, ST_ROW, ST_FRAME, ST_NEXT_FRAME, ST_NEXT_SAMPLE, ST_RESUME) = range(6)
N_ST = 6
# P: native addresses (model, data, mj_step1, mj_step2)
(P_M, P_D, P_STEP1, P_STEP2) = range(4)
RC_DONE, RC_NOT_FINITE, RC_WARNING, RC_LIVE, RC_SAMPLE = range(5)


def native_block(m: Any, d: Any) -> np.ndarray:
    """``P``: the native addresses the loop calls (model, data, ``mj_step1``/``mj_step2``).

    Raises:
        FunnelMjError: the native calls failed their import check (:mod:`._native`); there is
            no other loop to fall back on.
    """
    if _native.UNAVAILABLE is not None:
        raise FunnelMjError(
            f"{_native.UNAVAILABLE}; funnel_mj's closed loop cannot run with this MuJoCo/numpy "
            "install (reinstall the versions pinned in pyproject.toml)"
        )
    return np.array([m._address, d._address, _native.STEP1, _native.STEP2], dtype=np.int64)


def kind_tag(kind: PlantKind) -> tuple[int, ...]:
    """The ``tag`` argument of :func:`run_steps` for a plant of ``kind``: a tuple whose length
    picks the kind's hooks.

    The length is part of the tuple's numba type, so :func:`run_steps` is compiled (and cached
    on disk) once per kind. (A dispatcher passed as the argument would do the same in one
    process, but its numba type names the dispatcher's address, so the disk cache would miss in
    every new process.)
    """
    return (0,) * (kinds.KINDS.index(kind) + 1)


_HERE: dict[Any, Any] = {}  # uncached twins of the loops (for_kind)


def for_kind(loop: Any, kind: PlantKind) -> Any:
    """``loop`` (:func:`run_steps` or the dm_env's ``hold_steps``) for a plant of ``kind``: the
    disk-cached dispatcher for a packaged kind, a twin compiled in this process for a kind
    registered from outside (:func:`funnel_mj.plants.kinds.register_kind`)."""
    if kinds.KINDS.index(kind) < kinds.PACKAGED:
        return loop
    if loop not in _HERE:
        _HERE[loop] = njit(nogil=True)(loop.py_func)
    return _HERE[loop]


def _hook(attr: str) -> Any:
    """A function of ``(tag, *args)`` that calls the hook ``attr`` of the tag's plant kind."""

    def hook(tag: Any, *args: Any) -> None:
        raise NotImplementedError  # only called compiled: see the overload below

    @overload(hook)
    def _typed(tag: Any, *args: Any) -> Any:
        f = getattr(kinds.KINDS[tag.count - 1], attr)

        def impl(tag: Any, *args: Any) -> Any:  # numba wants the overload's annotations
            return f(*args)

        return impl

    return hook


pre_step, _measure, _actuate = _hook("pre_step"), _hook("measure"), _hook("actuate")


@njit(cache=True, nogil=True)  # sweeps run plants on a thread pool (funnel_mj.sweeps.rows)
def run_steps(
    tag: Any, st: Any, k1: int, stop_row: int, dt: float, every: int, frame_every: int, P: Any,
    W: Any, L: Any, h: Head, p: Any, T: Any, mj: MjArrays, ftime: Any, bpos: Any, bquat: Any,
) -> int:  # fmt: skip
    """Run physics steps up to ``k1`` (see the module docstring); returns an ``RC_*`` code.

    ``tag`` picks the plant kind's hooks (:func:`kind_tag`); ``h`` is the run's
    :class:`~funnel_mj.buffers.Head`, ``p`` the kind's own header; ``ftime``, ``bpos`` and
    ``bquat`` take the display frames.
    """
    k = st[ST_K]
    py = h.law == LAW_PYTHON
    while k < k1:
        if st[ST_RESUME]:
            st[ST_RESUME] = 0
        else:
            pre_step(tag, k, mj, W, L, h, p)
            call2(P[P_STEP1], P[P_M], P[P_D])
            if k == st[ST_NEXT_SAMPLE]:
                row = st[ST_ROW]
                if py:  # the caller runs the law and the trace row, then resumes this step
                    st[ST_K], st[ST_RESUME] = k, 1
                    return RC_SAMPLE
                _measure(tag, k, row, mj, W, L, h, p)
                if _user_step(k, row, dt, W, L, h, T):
                    st[ST_K] = k
                    return RC_NOT_FINITE
                _actuate(tag, k, row, mj, W, L, h, p, T)
                st[ST_ROW] = row + 1
                st[ST_NEXT_SAMPLE] = k + every
                if row + 1 == stop_row:
                    st[ST_K], st[ST_RESUME] = k, 1
                    return RC_LIVE
        if k == st[ST_NEXT_FRAME]:
            f = st[ST_FRAME]
            ftime[f] = k * dt
            xpos, xquat = mj.xpos, mj.xquat
            for b in range(xpos.shape[0]):
                for j in range(3):
                    bpos[f, b, j] = xpos[b, j]
                for j in range(4):
                    bquat[f, b, j] = xquat[b, j]
            st[ST_FRAME] = f + 1
            st[ST_NEXT_FRAME] = k + frame_every
        call2(P[P_STEP2], P[P_M], P[P_D])
        k += 1
        warn = mj.warning
        for w in range(warn.shape[0]):
            if warn[w] != 0:
                st[ST_K] = k
                return RC_WARNING
    st[ST_K] = k
    return RC_DONE
