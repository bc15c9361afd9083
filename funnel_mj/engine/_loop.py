"""The compiled physics-step loop of every run: MuJoCo, plant layer, controller, traces.

One call runs physics steps ``st[ST_K] .. k1 - 1`` entirely in compiled code, in this order per
step: plant-layer forces (two-mass servo) → ``mj_step1`` → on a control sample the sample
kernel (sensors, law, saturation, ``ctrl``, traces): ERC (:mod:`funnel_mj.engine._erc`), or a
compiled-protocol law's step called by address (:mod:`funnel_mj.engine._user`: every other
compiled law, the FC, P-PI, PID and LQ+I included)
→ display frame → ``mj_step2`` → warning counters. MuJoCo is called through its C entry points
(:mod:`funnel_mj.engine._native`). It returns early, with ``st`` saying where, when

* ``RC_NOT_FINITE``: the funnel error of the sample at step ``st[ST_K]`` is not finite;
* ``RC_WARNING``: a checked MuJoCo warning counter is set after step ``st[ST_K] - 1``;
* ``RC_LIVE``: the sample at step ``st[ST_K]`` filled row ``stop_row - 1``; the caller sends the
  live batch and calls again, which finishes that step (frame, ``mj_step2``) first — so a live
  sink sees each row as soon as it is written.
* ``RC_SAMPLE``: a Python law (``L[H_LAW] == LAW_PYTHON``, no compiled step) is due at step
  ``st[ST_K]``, after ``mj_step1``: the caller runs measure → ``law.step`` → actuate → trace row,
  advances ``st[ST_ROW]``/``st[ST_NEXT_SAMPLE]`` and calls again, which finishes that step.

``arm`` means "no plant-layer forces" (the axis plants of :mod:`funnel_mj.plants.protocol`, arm
and slide, and the acc92 plant); otherwise the two-mass servo's forces are applied before each
``mj_step1``. An axis plant's force table (the slide's F_d) is written at each control sample.

Cached on disk (``cache=True``); the C functions are passed by address, never baked in.
:func:`run_steps` is compiled once per law's sample kernel (its ``law`` argument,
:func:`sample_tag`), so a run compiles, or loads, only its own law's kernels.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import njit
from numba.extending import overload

from .._ccall import call2, call4
from ..errors import FunnelMjError
from . import _native
from ._erc import _arm_erc_sample, _servo_erc_sample
from ._kernels import (
    H_LAW,
    H_MQ,
    H_SC,
    H_XTR,
    LAW_ERC,
    LAW_USER,
    LAW_USER_STATE,
    S_SHARP,
    _axis_force,
    _axis_traces,
)  # fmt: skip
from ._servo import _servo_forces
from ._user import _user_sample, _user_state_sample

# st: the loop state the caller keeps between calls
(ST_K, ST_ROW, ST_FRAME, ST_NEXT_FRAME, ST_NEXT_SAMPLE, ST_RESUME) = range(6)
N_ST = 6
# P: native addresses (model, data, functions, the arctan call's argument block)
(P_M, P_D, P_STEP1, P_STEP2, P_ATAN, P_ATAN_DATA, P_ARGS, P_DIMS, P_STEPS) = range(9)
N_P = 9
RC_DONE, RC_NOT_FINITE, RC_WARNING, RC_LIVE, RC_SAMPLE = range(5)
#: L[H_LAW] of a law without a compiled kernel: the loop returns RC_SAMPLE at its samples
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


# The sample kernels run_steps calls, one signature: (k, row, dt, qpos, qvel, ctrl, W, L, T)
# -> 0 or a "not finite" code. run_steps is compiled once per kernel (its ``law`` argument's type
# picks one), so a run compiles only its own law's kernels.


@njit(cache=True)
def _erc_arm(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> int:
    return _arm_erc_sample(row, qpos, qvel, ctrl, W, L, T)


@njit(cache=True)
def _erc_servo(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> int:
    return _servo_erc_sample(k, row, qpos, qvel, ctrl, W, L, T)


@njit(cache=True)
def _user_arm(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> int:
    return _user_sample(k, row, True, dt, qpos, qvel, ctrl, W, L, T)


@njit(cache=True)
def _user_servo(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> int:
    return _user_sample(k, row, False, dt, qpos, qvel, ctrl, W, L, T)


@njit(cache=True)
def _python_law(
    k: int, row: int, dt: float, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> int:
    return 0  # never called: run_steps returns RC_SAMPLE to the caller instead


_KERNELS = (_erc_arm, _erc_servo, _user_arm, _user_servo, _python_law, _user_state_sample)
_INDEX = {
    (LAW_ERC, True): 0, (LAW_ERC, False): 1, (LAW_USER, True): 2, (LAW_USER, False): 3,
    (LAW_PYTHON, True): 4, (LAW_PYTHON, False): 4, (LAW_USER_STATE, True): 5,
}  # fmt: skip


def sample_tag(law: int, arm: bool) -> tuple[int, ...]:
    """The ``law`` argument of :func:`run_steps` for ``L[H_LAW] == law`` on the arm (``arm``) or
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
    law: Any, k: Any, row: Any, dt: Any, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> Any:
    kernel = _KERNELS[law.count - 1]

    def impl(
        law: Any, k: Any, row: Any, dt: Any, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
    ) -> Any:  # numba wants the overload's annotations
        return kernel(k, row, dt, qpos, qvel, ctrl, W, L, T)

    return impl


@njit(cache=True, nogil=True)  # sweeps run plants on a thread pool (funnel_mj.sweeps.rows)
def run_steps(
    law: Any, st: Any, k1: int, stop_row: int, dt: float, every: int, frame_every: int,
    arm: bool, P: Any, W: Any, L: Any, T: Any, qpos: Any, qvel: Any, ctrl: Any, qfrc: Any,
    dofd: Any, tend: Any, xpos: Any, xquat: Any, ftime: Any, bpos: Any, bquat: Any, warn: Any,
    A: Any,
) -> int:  # fmt: skip
    """Run physics steps up to ``k1`` (see the module docstring); returns an ``RC_*`` code.

    ``law`` picks the law's sample kernel (:func:`sample_tag`).

    ``A`` is the float64 pair (argument, result) of the arctan call that ``P[P_ARGS]`` points at.
    """
    k = st[ST_K]
    vl = 0 if arm else L[L[H_MQ] + 3]
    sharp = W[L[H_SC] + S_SHARP]
    py = L[H_LAW] == LAW_PYTHON
    xtr = L[H_XTR] != 0  # an axis plant's force table and extra traces (plants.protocol)
    while k < k1:
        if st[ST_RESUME]:
            st[ST_RESUME] = 0
        else:
            if not arm:  # the servo's plant.before_step, with numpy's own arctan loop
                A[0] = sharp * qvel[vl]
                call4(P[P_ATAN], P[P_ARGS], P[P_DIMS], P[P_STEPS], P[P_ATAN_DATA])
                _servo_forces(k, A[1], qpos, qvel, qfrc, dofd, tend, W, L)
            call2(P[P_STEP1], P[P_M], P[P_D])
            if k == st[ST_NEXT_SAMPLE]:
                row = st[ST_ROW]
                if py:  # the caller runs the law and the trace row, then resumes this step
                    st[ST_K], st[ST_RESUME] = k, 1
                    return RC_SAMPLE
                if xtr:  # at each control sample, as PythonSample calls plant.before_step(t):
                    # with control_every > 1 the force changes only at samples
                    _axis_force(k, qfrc, W, L)
                bad = _sample(law, k, row, dt, qpos, qvel, ctrl, W, L, T)
                if bad:
                    st[ST_K] = k
                    return RC_NOT_FINITE
                if xtr:
                    _axis_traces(k, row, qvel, W, L, T)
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
