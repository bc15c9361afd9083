"""The compiled loop's run header (:class:`Head`, read by field name) and the arm's and axis
plants' numba kernels.

The two-mass servo's kernels are :mod:`funnel_mj.engine._servo`, the step loop that calls them
:mod:`funnel_mj.engine._loop`; ``docs/reference/engine.md`` says what the loop covers and why it
is bit-identical.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import carray, njit
from numpy.typing import NDArray

from .._ccall import f64_ptr

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

LAW_USER = 100  # Head.law of a compiled-protocol law (controllers.compiled_law)
LAW_USER_STATE = 101  # the same on a plant with a state layout (plants.protocol.StateLayout)
# scratch W[h.scr + j*n ...]: the measurement y (blocks 0..7: [pos, vel], [Ω_M, Δφ, Ω_A] or
# acc92's five) and the law's command u (block 8)
N_SCRATCH = 9


class Head(NamedTuple):
    """A run's layout, read by field name: flags, sizes, the servo's scalars and the offsets of
    the blocks in ``W`` (float64), ``L`` (int64: plant addresses, the law's block) and ``T``."""

    n: int = 0  # channels
    law: int = 0  # LAW_USER, LAW_USER_STATE or engine._loop.LAW_PYTHON
    lim: int = 0  # flag: the actuator limit applies
    expl: int = 0  # flag: the servo's explicit friction
    xtr: int = 0  # flag: an axis plant's force table and extra traces
    quant: int = 0  # flags of the arm's sensors: encoder quantum, speed from position
    diff: int = 0  # differences, dropout hold, sensor faults
    dropout: int = 0
    faulty: int = 0
    fdof: int = -1  # the DOF of the force table (-1: none)
    nw: int = 0  # noise row width
    nref: int = 0  # reference row width
    step: int = 0  # the compiled law's step (address), its number of traced outputs
    nout: int = 0
    # offsets in W
    sat: int = 0  # saturation flags (n)
    limv: int = 0  # input limits
    qnt: int = 0  # sensor quanta, one per group
    scr: int = 0  # scratch (N_SCRATCH blocks of n)
    ref: int = 0  # reference rows
    noise: int = 0  # noise rows
    ml: int = 0  # the servo's load torque, one per physics step
    sens: int = 0  # [encoder Δt, started, last position (n), held pos, vel (2n), quantum (n)]
    hold: int = 0  # dropout, one per sample (1: hold)
    fault: int = 0  # sensor faults (samples, 2n) (1: that pos/vel channel reads NaN)
    ftab: int = 0  # an axis plant's force, one per physics step
    params: int = 0  # the compiled law's parameters, state row and last return code
    state: int = 0
    code: int = 0
    # offsets in L
    ncol: int = 0  # each sensor group's column in a noise row (-1: no noise)
    mq: int = 0  # qpos addresses of the measured joints (the servo's and acc92's: all)
    mv: int = 0  # their qvel addresses
    lq: int = 0  # the links' qpos addresses
    act: int = 0  # actuator ids
    outs: int = 0  # the compiled law's traced outputs (engine._user)
    # offsets in T, one (rows, k) block per signal; the servo writes Ω_M, Ω_A, Δφ, M_L and
    # acc92 x1, x2, v1, v2 to t_pos, t_link, t_err, t_errl
    t_ref: int = 0
    t_pos: int = 0
    t_link: int = 0
    t_err: int = 0
    t_errl: int = 0
    t_cmd: int = 0
    t_app: int = 0
    t_sat: int = 0
    t_vel: int = 0
    t_frc: int = 0
    dtc: float = 0.0  # the control period [s]
    coef: float = 0.0  # the two-mass servo's plant terms (plants.two_mass_terms.plant_terms)
    gr: float = 0.0
    tlim: float = 0.0  # its torque limit
    mnf0: float = 0.0
    mnf: float = 0.0
    d: float = 0.0
    abl: float = 0.0
    sharp: float = 0.0
    two: float = 2.0  # the implicit friction slope's exponent, as data (engine.run docstring)


@njit(cache=True)
def _row(W: FloatArray, a: int, n: int) -> NDArray[np.float64]:
    """``W[a:a+n]`` as a (1, n) view: the shared law kernels take (nsim, n) arrays and a row.

    Built from the address (``carray``), not by slicing: a view without numba's reference count,
    so the dozen views of a sample cost no atomic increments (a slice-and-reshape view made the
    compiled FC sample ~1 µs slower). ``W`` outlives every view (the loop holds it).
    """
    return carray(f64_ptr(W.ctypes.data + 8 * a), (1, n))


@njit(cache=True)
def _sense(W: FloatArray, L: IntArray, h: Head, row: int, group: int, j: int, x: float) -> float:
    """Channel ``j`` of sensor group ``group`` reading ``x`` at sample ``row``: noise, then the
    group's quantum (Sensor)."""
    col = L[h.ncol + group]
    y = x
    if col >= 0:
        y = y + W[h.noise + row * h.nw + col + j]
    q = W[h.qnt + group]
    if q > 0.0:
        y = np.rint(y / q) * q
    return y


@njit(cache=True)
def _arm_measure(
    row: int, qpos: FloatArray, qvel: FloatArray, W: FloatArray, L: IntArray, h: Head
) -> None:
    """The arm's sensors: measured motor positions and speeds into scratch blocks 0 and 1.

    With a sensor flag set, ArmPlant.measure's encoder (quantum, speed from position
    differences), dropout hold and sensor faults (NaN).
    """
    n, scr, mq, mv = h.n, h.scr, h.mq, h.mv
    if not (h.quant or h.diff or h.dropout or h.faulty):
        for j in range(n):
            W[scr + j] = _sense(W, L, h, row, 0, j, qpos[L[mq + j]])
            W[scr + n + j] = _sense(W, L, h, row, 1, j, qvel[L[mv + j]])
        return
    b = h.sens
    started = W[b + 1] != 0.0
    hold = h.dropout != 0 and W[h.hold + row] != 0.0 and started
    last, held, quantum = b + 2, b + 2 + n, b + 2 + 3 * n
    for j in range(n):
        y = _sense(W, L, h, row, 0, j, qpos[L[mq + j]])
        if h.quant:
            y = np.rint(y / W[quantum + j]) * W[quantum + j]
        if h.diff:
            v = (y - (W[last + j] if started else y)) / W[b]
            W[last + j] = y
        else:
            v = _sense(W, L, h, row, 1, j, qvel[L[mv + j]])
        if not hold:
            W[held + j], W[held + n + j] = y, v
        W[scr + j], W[scr + n + j] = W[held + j], W[held + n + j]
    W[b + 1] = 1.0
    if h.faulty:
        fault = h.fault + row * 2 * n
        for j in range(2 * n):
            if W[fault + j] != 0.0:
                W[scr + j] = np.nan


@njit(cache=True)
def _arm_actuate(
    row: int, cmd: int, qpos: FloatArray, ctrl: FloatArray, W: FloatArray, L: IntArray, h: Head,
    T: FloatArray,
) -> None:  # fmt: skip
    """ArmPlant.actuate of the command W[cmd:cmd+n] (current limit) and the tracking traces."""
    n, mq, lq, sat = h.n, h.mq, h.lq, h.sat
    for i in range(n):
        c = W[cmd + i]
        a = L[h.act + i]
        if h.lim:
            hi = W[h.limv + i]
            ctrl[a] = min(max(c, -hi), hi)
            W[sat + i] = 1.0 if abs(c) > hi else 0.0
        else:
            ctrl[a] = c
            W[sat + i] = 0.0
        r = W[h.ref + row * h.nref + i]
        pm, pl = qpos[L[mq + i]], qpos[L[lq + i]]
        o = row * n + i
        T[h.t_ref + o], T[h.t_pos + o], T[h.t_link + o] = r, pm, pl
        T[h.t_err + o], T[h.t_errl + o] = r - pm, r - pl
        T[h.t_cmd + o], T[h.t_app + o], T[h.t_sat + o] = c, ctrl[a], W[sat + i]


@njit(cache=True)
def _axis_force(k: int, qfrc: FloatArray, W: FloatArray, h: Head) -> None:
    """The force table's value of step ``k`` to ``qfrc_applied`` (``mj_step2`` applies it)."""
    if h.fdof >= 0:
        qfrc[h.fdof] = W[h.ftab + k]


@njit(cache=True)
def _axis_traces(k: int, row: int, qvel: FloatArray, W: FloatArray, L: IntArray, h: Head,
                 T: FloatArray) -> None:  # fmt: skip
    """The true speeds of the measured joints and the force of step ``k`` to their traces."""
    n, mv = h.n, h.mv
    for i in range(n):
        T[h.t_vel + row * n + i] = qvel[L[mv + i]]
    if h.fdof >= 0:
        T[h.t_frc + row] = W[h.ftab + k]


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
