"""The compiled physics-step loop of every run: MuJoCo, plant layer, controller, traces.

Per physics step: the two-mass servo's plant-layer forces → ``mj_step1`` → at a control sample
the plant's sensors, the law's compiled step called by address (:mod:`funnel_mj.engine._user`)
and actuation with traces → display frame → ``mj_step2`` → warning counters. MuJoCo is called
through its C entry points (:mod:`funnel_mj.engine._native`). :func:`run_steps` returns early
with an ``RC_*`` code (a nonzero step code, a MuJoCo warning, a full live batch, or a Python law's
sample) and ``st`` saying where; the caller acts and calls again. It is compiled, and cached on
disk, once per plant kind (:func:`sample_tag`), never per law.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numba.extending import overload

from .._ccall import call2, call4
from ..errors import FunnelMjError
from . import _native
from ._kernels import LAW_USER, LAW_USER_STATE, Head, _axis_force, _axis_traces
from ._servo import _servo_forces
from ._user import _user_sample, _user_state_sample

# st: the loop state the caller keeps between calls
(ST_K, ST_ROW, ST_FRAME, ST_NEXT_FRAME, ST_NEXT_SAMPLE, ST_RESUME) = range(6)
N_ST = 6
# P: native addresses (model, data, functions, the arctan call's argument block)
(P_M, P_D, P_STEP1, P_STEP2, P_ATAN, P_ATAN_DATA, P_ARGS, P_DIMS, P_STEPS) = range(9)
N_P = 9
RC_DONE, RC_NOT_FINITE, RC_WARNING, RC_LIVE, RC_SAMPLE = range(5)
#: Head.law of a law without a compiled kernel: the loop returns RC_SAMPLE at its samples
LAW_PYTHON = -1


def native_block(m: Any, d: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``P`` (the native addresses the loop calls: model, data, ``mj_step1``/``mj_step2``,
    numpy's arctan loop and its argument block), ``A`` (the arctan argument and result) and
    ``U`` (``A``'s args/dims/steps block that ``P`` points at); keep all three alive while the
    loop runs.

    Raises:
        FunnelMjError: the native calls failed their import check (:mod:`._native`); there is
            no other loop to fall back on.
    """
    if _native.UNAVAILABLE is not None:
        raise FunnelMjError(
            f"{_native.UNAVAILABLE}; funnel_mj's closed loop cannot run with this MuJoCo/numpy "
            "install (reinstall the versions pinned in pyproject.toml)"
        )
    A = np.zeros(2)
    U = np.array([A.ctypes.data, A.ctypes.data + 8, 1, 8, 8], dtype=np.int64)
    P = np.zeros(N_P, dtype=np.int64)
    P[[P_M, P_D, P_STEP1, P_STEP2]] = m._address, d._address, _native.STEP1, _native.STEP2
    P[[P_ATAN, P_ATAN_DATA]] = _native.ATAN_LOOP, _native.ATAN_DATA
    P[[P_ARGS, P_DIMS, P_STEPS]] = U.ctypes.data, U.ctypes.data + 16, U.ctypes.data + 24
    return P, A, U


# The sample kernels run_steps calls, one per plant kind, one signature: (k, row, dt, qpos, qvel,
# ctrl, W, L, h, T) -> 0 or a nonzero step code. The ``law`` argument's type picks one.


@njit(cache=True)
def _user_arm(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, h: Any, T: Any
) -> int:
    return _user_sample(k, row, True, dt, qpos, qvel, ctrl, W, L, h, T)


@njit(cache=True)
def _user_servo(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, h: Any, T: Any
) -> int:
    return _user_sample(k, row, False, dt, qpos, qvel, ctrl, W, L, h, T)


@njit(cache=True)
def _python_law(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, h: Any, T: Any
) -> int:
    return 0  # never called: run_steps returns RC_SAMPLE to the caller instead


_KERNELS = (_user_arm, _user_servo, _python_law, _user_state_sample)
_INDEX = {
    (LAW_USER, True): 0, (LAW_USER, False): 1, (LAW_PYTHON, True): 2, (LAW_PYTHON, False): 2,
    (LAW_USER_STATE, True): 3,
}  # fmt: skip


def sample_tag(law: int, arm: bool) -> tuple[int, ...]:
    """The ``law`` argument of :func:`run_steps` for ``Head.law == law`` on the arm (``arm``) or
    the two-mass servo: a tuple whose length picks the sample kernel.

    The length is part of the tuple's numba type, so :func:`run_steps` is compiled (and cached
    on disk) once per kernel, and typing it with one tag compiles that kernel only. (A
    dispatcher passed as the argument would do the same in one process, but its numba type names
    the dispatcher's address, so the disk cache would miss in every new process.)
    """
    return (0,) * (_INDEX[law, arm] + 1)


def _sample(law: Any, k: int, row: int, dt: float, *arrays: Any) -> int:
    raise NotImplementedError  # only called compiled: see the overload below


@overload(_sample)
def _sample_overload(
    law: Any, k: Any, row: Any, dt: Any, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, h: Any,
    T: Any,
) -> Any:  # fmt: skip
    kernel = _KERNELS[law.count - 1]

    def impl(  # numba wants the overload's annotations
        law: Any, k: Any, row: Any, dt: Any, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any,
        h: Any, T: Any,
    ) -> Any:  # fmt: skip
        return kernel(k, row, dt, qpos, qvel, ctrl, W, L, h, T)

    return impl


@njit(cache=True, nogil=True)  # sweeps run plants on a thread pool (funnel_mj.sweeps.rows)
def run_steps(
    law: Any, st: Any, k1: int, stop_row: int, dt: float, every: int, frame_every: int,
    arm: bool, P: Any, W: Any, L: Any, h: Head, T: Any, qpos: Any, qvel: Any, ctrl: Any,
    qfrc: Any, dofd: Any, tend: Any, xpos: Any, xquat: Any, ftime: Any, bpos: Any, bquat: Any,
    warn: Any, A: Any,
) -> int:  # fmt: skip
    """Run physics steps up to ``k1`` (see the module docstring); returns an ``RC_*`` code.

    ``law`` picks the law's sample kernel (:func:`sample_tag`); ``h`` is the run's
    :class:`~funnel_mj.engine._kernels.Head`.

    ``A`` is the float64 pair (argument, result) of the arctan call that ``P[P_ARGS]`` points at.
    """
    k = st[ST_K]
    vl = 0 if arm else L[h.mq + 3]
    sharp = h.sharp
    py = h.law == LAW_PYTHON
    xtr = h.xtr != 0  # an axis plant's force table and extra traces (plants.protocol)
    while k < k1:
        if st[ST_RESUME]:
            st[ST_RESUME] = 0
        else:
            if not arm:  # the servo's plant.before_step, with numpy's own arctan loop
                A[0] = sharp * qvel[vl]
                call4(P[P_ATAN], P[P_ARGS], P[P_DIMS], P[P_STEPS], P[P_ATAN_DATA])
                _servo_forces(k, A[1], qpos, qvel, qfrc, dofd, tend, W, L, h)
            call2(P[P_STEP1], P[P_M], P[P_D])
            if k == st[ST_NEXT_SAMPLE]:
                row = st[ST_ROW]
                if py:  # the caller runs the law and the trace row, then resumes this step
                    st[ST_K], st[ST_RESUME] = k, 1
                    return RC_SAMPLE
                if xtr:  # at each control sample, as PythonSample calls plant.before_step(t):
                    # with control_every > 1 the force changes only at samples
                    _axis_force(k, qfrc, W, h)
                bad = _sample(law, k, row, dt, qpos, qvel, ctrl, W, L, h, T)
                if bad:
                    st[ST_K] = k
                    return RC_NOT_FINITE
                if xtr:
                    _axis_traces(k, row, qvel, W, L, h, T)
                st[ST_ROW] = row + 1
                st[ST_NEXT_SAMPLE] = k + every
                if row + 1 == stop_row:
                    st[ST_K], st[ST_RESUME] = k, 1
                    return RC_LIVE
        if k == st[ST_NEXT_FRAME]:
            f = st[ST_FRAME]
            ftime[f] = k * dt
            for b in range(xpos.shape[0]):
                for j in range(3):
                    bpos[f, b, j] = xpos[b, j]
                for j in range(4):
                    bquat[f, b, j] = xquat[b, j]
            st[ST_FRAME] = f + 1
            st[ST_NEXT_FRAME] = k + frame_every
        call2(P[P_STEP2], P[P_M], P[P_D])
        k += 1
        for w in range(warn.shape[0]):
            if warn[w] != 0:
                st[ST_K] = k
                return RC_WARNING
    st[ST_K] = k
    return RC_DONE
