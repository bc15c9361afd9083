"""Numba kernels of the compiled loop: the flat layout, the per-sample and plant-layer kernels.

The two-mass servo's kernels are :mod:`funnel_mj.engine._servo`, the step loop that calls them
:mod:`funnel_mj.engine._loop`; see :mod:`funnel_mj.engine.run`
for what the compiled loop covers and why it is bit-identical.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit
from numpy.typing import NDArray

from .._ccall import f64_ptr

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# --- layout: L[H_*] is a flag, or the offset of a block in W (parameters, state, scratch and
# per-sample tables), in L (plant addresses) or in T (the traces, one (rows, k) block per signal)
(H_N, H_LIM, H_EXPL, H_NW, H_LAW, H_USER) = range(6)  # H_LAW: LAW_*; H_USER: engine._user's block
(H_NZ0, H_NZ1, H_NZ2) = range(6, 9)  # noise column of sensor group 0..2 in a noise row, or -1
(H_SAT, H_LIMV, H_QNT, H_SC, H_SCR, H_REF, H_NREF, H_NOISE) = range(9, 17)
(H_ML, H_MQ, H_MV, H_LQ, H_ACT) = range(17, 22)  # load-torque table; plant addresses
(O_REF, O_PM, O_PL, O_EM, O_EL, O_CMD, O_APP, O_SAT) = range(22, 30)
# the arm's sensor extras: flags (SENS_*), the block [encoder Δt, started, last encoder position
# (n), held pos, vel (2n), encoder quantum (n)], the per-sample dropout table (1: hold), the
# per-sample sensor fault table (samples, 2n) (1: that pos/vel channel reads NaN)
(H_SENSF, H_SENS, H_HOLD, H_FAULT) = range(30, 34)
# an axis plant's extras (plants.protocol.AxisLayout): flag, the DOF of its force table (-1: none),
# the table (one value per physics step), the traces of the true speed and of the force
(H_XTR, H_FDOF, H_FTAB, O_VEL, O_FRC) = range(34, 39)
N_HEADER = 39
SENS_QUANT, SENS_DIFF, SENS_HOLD, SENS_FAULT = 1, 2, 4, 8
LAW_USER = 100  # a compiled-protocol law (controllers.compiled_law)
LAW_USER_STATE = 101  # the same on a plant with a state layout (plants.protocol.StateLayout)
# scalars W[L[H_SC] + S_*]: the control period, then the two-mass servo's plant terms
(S_DTC, S_COEF, S_GR, S_TLIM, S_MNF0, S_MNF, S_D, S_ABL, S_SHARP, S_TWO) = range(10)
N_SC = 10
# scratch W[L[H_SCR] + j*n ...]: the measurement y (blocks 0..7: [pos, vel], [Ω_M, Δφ, Ω_A] or
# acc92's five) and the law's command u (block 8)
N_SCRATCH = 9


@njit(cache=True)
def _row(W: FloatArray, a: int, n: int) -> NDArray[np.float64]:
    """``W[a:a+n]`` as a (1, n) view: the shared law kernels take (nsim, n) arrays and a row.

    Built from the address (``carray``), not by slicing: a view without numba's reference count,
    so the dozen views of a sample cost no atomic increments (a slice-and-reshape view made the
    compiled FC sample ~1 µs slower). ``W`` outlives every view (the loop holds it).
    """
    return carray(f64_ptr(W.ctypes.data + 8 * a), (1, n))


@njit(cache=True)
def _sense(W: FloatArray, L: IntArray, row: int, group: int, j: int, x: float) -> float:
    col = L[H_NZ0 + group]
    y = x
    if col >= 0:
        y = y + W[L[H_NOISE] + row * L[H_NW] + col + j]
    q = W[L[H_QNT] + group]
    if q > 0.0:
        y = np.rint(y / q) * q
    return y


@njit(cache=True)
def _arm_measure(row: int, qpos: FloatArray, qvel: FloatArray, W: FloatArray, L: IntArray) -> None:
    """The arm's sensors: measured motor positions and speeds into scratch blocks 0 and 1.

    With ``L[H_SENSF]`` set, ArmPlant.measure's encoder (quantum, speed from position
    differences), dropout hold and sensor faults (NaN).
    """
    n, scr, mq, mv = L[H_N], L[H_SCR], L[H_MQ], L[H_MV]
    f = L[H_SENSF]
    if f == 0:
        for j in range(n):
            W[scr + j] = _sense(W, L, row, 0, j, qpos[L[mq + j]])
            W[scr + n + j] = _sense(W, L, row, 1, j, qvel[L[mv + j]])
        return
    b = L[H_SENS]
    started = W[b + 1] != 0.0
    hold = (f & SENS_HOLD) != 0 and W[L[H_HOLD] + row] != 0.0 and started
    last, held, quantum = b + 2, b + 2 + n, b + 2 + 3 * n
    for j in range(n):
        y = _sense(W, L, row, 0, j, qpos[L[mq + j]])
        if f & SENS_QUANT:
            y = np.rint(y / W[quantum + j]) * W[quantum + j]
        if f & SENS_DIFF:
            v = (y - (W[last + j] if started else y)) / W[b]
            W[last + j] = y
        else:
            v = _sense(W, L, row, 1, j, qvel[L[mv + j]])
        if not hold:
            W[held + j], W[held + n + j] = y, v
        W[scr + j], W[scr + n + j] = W[held + j], W[held + n + j]
    W[b + 1] = 1.0
    if f & SENS_FAULT:
        fault = L[H_FAULT] + row * 2 * n
        for j in range(2 * n):
            if W[fault + j] != 0.0:
                W[scr + j] = np.nan


@njit(cache=True)
def _arm_actuate(
    row: int, cmd: int, qpos: FloatArray, ctrl: FloatArray, W: FloatArray, L: IntArray,
    T: FloatArray,
) -> None:  # fmt: skip
    """ArmPlant.actuate of the command W[cmd:cmd+n] (current limit) and the tracking traces."""
    n, mq, lq = L[H_N], L[H_MQ], L[H_LQ]
    ref, nref = L[H_REF], L[H_NREF]
    sat, lim = L[H_SAT], L[H_LIMV]
    for i in range(n):
        c = W[cmd + i]
        a = L[L[H_ACT] + i]
        if L[H_LIM]:
            hi = W[lim + i]
            ctrl[a] = min(max(c, -hi), hi)
            W[sat + i] = 1.0 if abs(c) > hi else 0.0
        else:
            ctrl[a] = c
            W[sat + i] = 0.0
        r = W[ref + row * nref + i]
        pm, pl = qpos[L[mq + i]], qpos[L[lq + i]]
        o = row * n + i
        T[L[O_REF] + o], T[L[O_PM] + o], T[L[O_PL] + o] = r, pm, pl
        T[L[O_EM] + o], T[L[O_EL] + o] = r - pm, r - pl
        T[L[O_CMD] + o], T[L[O_APP] + o], T[L[O_SAT] + o] = c, ctrl[a], W[sat + i]


@njit(cache=True)
def _axis_force(k: int, qfrc: FloatArray, W: FloatArray, L: IntArray) -> None:
    """The force table's value of step ``k`` to ``qfrc_applied`` (``mj_step2`` applies it)."""
    if L[H_FDOF] >= 0:
        qfrc[L[H_FDOF]] = W[L[H_FTAB] + k]


@njit(cache=True)
def _axis_traces(k: int, row: int, qvel: FloatArray, W: FloatArray, L: IntArray,
                 T: FloatArray) -> None:  # fmt: skip
    """The true speeds of the measured joints and the force of step ``k`` to their traces."""
    n, mv = L[H_N], L[H_MV]
    for i in range(n):
        T[L[O_VEL] + row * n + i] = qvel[L[mv + i]]
    if L[H_FDOF] >= 0:
        T[L[O_FRC] + row] = W[L[H_FTAB] + k]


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
