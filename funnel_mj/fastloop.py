"""Compiled fast path of :func:`~funnel_mj.simulate.simulate` for single runs (numba).

Covers a :class:`~funnel_mj.controllers.FunnelLaw` with a :class:`FunnelController` (MIMO or SISO)
on an exponential boundary (also restarted, ``restart_f0_factor``), optional PI (with or without
anti-windup), the robot auxiliary output on an :class:`ArmPlant` or the two-mass auxiliary output
(+ active damping) on a :class:`TwoMassPlant` (explicit or implicit friction), quintic / PTP /
step references, and sensors with noise and quantisation (no delay). Anything else runs the
numpy loop; :func:`fast_path_reason` says why.

The traces are the numpy loop's, bit for bit (``tests/test_fastloop.py``). What makes that hold:

* every arithmetic step is the numpy expression's, in its order (numba adds no FMA contraction
  without ``fastmath``); sums follow numpy's pairwise summation;
* transcendental functions differ between numpy (SIMD/SVML) and libm (numba), so they are never
  evaluated in the kernels: the boundary's ``exp(-τ/T_E)`` is precomputed for all samples with
  numpy (τ only depends on the fixed restart times), the two-mass ``arctan(1000·Ω_A)`` is the
  same numpy scalar call, made in Python once per physics step;
* Python's ``x**2`` is libm ``pow`` (not ``x*x``); the reference kernels call ``math.pow`` with an
  exponent read from an array so LLVM cannot turn it into a multiplication;
* the sensor noise of all samples is drawn up front from the plant's generator in the order the
  per-sample calls would draw it (per sample: each noisy sensor in turn).

Per physics step Python calls ``mj_step1``/``mj_step2`` (so MuJoCo errors still raise
``mujoco.FatalError``) and one kernel on control samples (the two-mass servo also one for its
plant forces before ``mj_step1``), exactly where the numpy loop calls the controller and the
plant layer; MuJoCo warnings are checked after every step, as there. The kernels take no array
arguments (see ``_CTX``), which keeps a call at ~0.05 µs. They are cached on disk
(``cache=True``): a fresh environment compiles them once (~5 s), later processes load them.

The law's violation log, PI integral and restart state end as the numpy loop leaves them; its
``signals`` (last sample) are not set.
"""

from __future__ import annotations

import math
import threading
import time
from typing import TYPE_CHECKING, Any

import llvmlite.binding as llvm
import mujoco
import numba
import numpy as np
from llvmlite import ir
from numba import carray, njit, types
from numba.extending import intrinsic
from numpy.typing import NDArray
from tqdm import tqdm

from .boundaries import ExponentialBoundary
from .controllers import FunnelController, FunnelLaw, RobotAuxOutput, TwoMassAuxOutput
from .controllers.auxiliary import ActiveDamping
from .controllers.funnel import MIMO_CHANNEL, ViolationLog
from .controllers.pi import PIExtension
from .errors import FunnelMjError
from .plant import ArmPlant, TwoMassPlant
from .references import PTPReference, QuinticPTPReference, StepSequenceReference
from .two_mass import FRICTION_SHARPNESS

if TYPE_CHECKING:
    from collections.abc import Callable

    from .factory import Setup
    from .traces import Traces

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

# --- layout: L[H_*] is a flag, or the offset of a block in W (parameters, state, scratch and
# per-sample tables), in L (plant addresses) or in T (the traces, one (rows, k) block per signal)
(H_N, H_G, H_MIMO, H_PI, H_AW, H_LIM, H_DAMP, H_FACTOR, H_EXPL, H_NW) = range(10)
(H_NZ0, H_NZ1, H_NZ2) = range(10, 13)  # noise column of sensor group 0..2 in a noise row, or -1
(H_KP, H_KD, H_PSI, H_F0, H_FINF, H_TI, H_INT, H_SAT, H_LIMV, H_QNT, H_SC, H_SCR) = range(13, 25)
(H_REF, H_NREF, H_EXP, H_RST, H_NOISE, H_ML, H_MQ, H_MV, H_LQ, H_ACT) = range(25, 35)
(O_REF, O_PM, O_PL, O_EM, O_EL, O_FE, O_BU, O_BL, O_GAIN, O_PSI) = range(35, 45)
(O_UF, O_UPI, O_CMD, O_APP, O_SAT) = range(45, 50)
N_HEADER = 50
# scalars W[L[H_SC] + S_*]
(S_DTC, S_FLOOR, S_AMAX, S_FACTOR, S_COEF, S_CREF, S_K1, S_K2, S_K3, S_GR) = range(10)
(S_KDAMP, S_DGR, S_TLIM, S_MNF0, S_MNF, S_D, S_ABL, S_SHARP, S_TWO) = range(10, 19)
# scratch W[L[H_SCR] + j*N ...]: measured pos/vel, error, products, norm, boundary, gain, u, u_pi
N_SCRATCH = 9


@njit(cache=True)
def _pairwise(W: FloatArray, off: int, n: int) -> float:  # numpy's pairwise_sum, n <= 128
    if n < 8:
        res = 0.0
        for i in range(n):
            res += W[off + i]
        return res
    r0, r1, r2, r3 = W[off], W[off + 1], W[off + 2], W[off + 3]
    r4, r5, r6, r7 = W[off + 4], W[off + 5], W[off + 6], W[off + 7]
    i = 8
    while i < n - n % 8:
        r0 += W[off + i]
        r1 += W[off + i + 1]
        r2 += W[off + i + 2]
        r3 += W[off + i + 3]
        r4 += W[off + i + 4]
        r5 += W[off + i + 5]
        r6 += W[off + i + 6]
        r7 += W[off + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += W[off + i]
        i += 1
    return res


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
def _core(W: FloatArray, L: IntArray, T: FloatArray, row: int) -> int:
    """Funnel + PI on the error in scratch block 2; writes the funnel traces; 1 if e not finite."""
    n, g, scr, sc = L[H_N], L[H_G], L[H_SCR], L[H_SC]
    e, prod, nrm = scr + 2 * n, scr + 3 * n, scr + 4 * n
    fb, gain, u, upi = scr + 5 * n, scr + 6 * n, scr + 7 * n, scr + 8 * n
    for i in range(n):
        if not math.isfinite(W[e + i]):
            return 1
    if L[H_MIMO]:
        for i in range(n):
            W[prod + i] = W[e + i] * W[e + i]
        W[nrm] = math.sqrt(_pairwise(W, prod, n))
    else:
        for i in range(n):
            W[nrm + i] = abs(W[e + i])
    f0, finf = L[H_F0], L[H_FINF]
    if L[H_FACTOR] and W[L[H_RST] + row] > 0.0:
        factor = W[sc + S_FACTOR]
        for k in range(g):
            v = factor * W[nrm + k] + W[finf + k]
            W[f0 + k] = v if v >= W[finf + k] else W[finf + k]
    floor, amax = W[sc + S_FLOOR], W[sc + S_AMAX]
    for k in range(g):
        f = (W[f0 + k] - W[finf + k]) * W[L[H_EXP] + row * g + k] + W[finf + k]
        W[fb + k] = f
        if math.isfinite(f):
            dist = f - W[nrm + k]
            lo = floor * f
            if lo > dist:
                dist = lo
            alpha = W[L[H_PSI] + k] / dist
            if alpha > amax:
                alpha = amax
        else:
            alpha = 0.0
        W[gain + k] = alpha
        T[L[O_BU] + row * g + k] = f
        T[L[O_BL] + row * g + k] = -f
        T[L[O_GAIN] + row * g + k] = alpha
        T[L[O_PSI] + row * g + k] = W[L[H_PSI] + k]
    dtc, ti, integ, sat = W[sc + S_DTC], L[H_TI], L[H_INT], L[H_SAT]
    w = n + 1 if L[H_MIMO] else n
    for i in range(n):
        ui = W[gain + (0 if L[H_MIMO] else i)] * W[e + i]
        W[u + i] = ui
        T[L[O_FE] + row * w + i] = W[e + i]
        T[L[O_UF] + row * n + i] = ui
        if L[H_PI]:
            du = dtc * ui
            if L[H_AW] and W[sat + i] > 0.0:
                prev = ui + W[integ + i] / W[ti + i]
                if np.sign(du) == np.sign(prev):
                    du = 0.0
            W[integ + i] = W[integ + i] + du
            ui = ui + W[integ + i] / W[ti + i]
        W[upi + i] = ui
        T[L[O_UPI] + row * n + i] = ui
    if L[H_MIMO]:
        T[L[O_FE] + row * w + n] = W[nrm]
    return 0


@njit(cache=True)
def _arm_sample(
    row: int, qpos: FloatArray, qvel: FloatArray, ctrl: FloatArray,
    W: FloatArray, L: IntArray, T: FloatArray,
) -> int:  # fmt: skip
    """One controller sample of the arm (after mj_step1): measure, FC + PI, actuate, traces."""
    n, scr, mq, mv, lq = L[H_N], L[H_SCR], L[H_MQ], L[H_MV], L[H_LQ]
    ref, nref = L[H_REF], L[H_NREF]
    ypos, yvel, e, prod = scr, scr + n, scr + 2 * n, scr + 3 * n
    for j in range(n):
        W[ypos + j] = _sense(W, L, row, 0, j, qpos[L[mq + j]])
        W[yvel + j] = _sense(W, L, row, 1, j, qvel[L[mv + j]])
    kp, kd = L[H_KP], L[H_KD]
    for i in range(n):  # (dq[:, None, :] * K_P).sum(axis=2) + (dq̇[:, None, :] * K_D).sum(axis=2)
        for j in range(n):
            W[prod + j] = (W[ref + row * nref + j] - W[ypos + j]) * W[kp + i * n + j]
        a = _pairwise(W, prod, n)
        for j in range(n):
            W[prod + j] = (W[ref + row * nref + n + j] - W[yvel + j]) * W[kd + i * n + j]
        W[e + i] = a + _pairwise(W, prod, n)
    if _core(W, L, T, row):
        return 1
    upi, sat, lim = scr + 8 * n, L[H_SAT], L[H_LIMV]
    for i in range(n):
        c = W[upi + i]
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
    return 0


@njit(cache=True)
def _servo_forces(
    k: int, atan: float, qpos: FloatArray, qvel: FloatArray, qfrc: FloatArray,
    dof_damping: FloatArray, tendon_damping: FloatArray, W: FloatArray, L: IntArray,
) -> None:  # fmt: skip
    """TwoMassPlant.before_step: load torque and the plant-layer terms (before mj_step1)."""
    sc, ix = L[H_SC], L[H_MQ]
    w_m, x, w_a = qvel[L[ix + 2]], W[sc + S_COEF] * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    m_l = W[L[H_ML] + k]
    m_nf0 = W[sc + S_MNF0]
    if L[H_EXPL]:
        f_shaft = W[sc + S_D] * (w_m / W[sc + S_GR] - w_a) if abs(x) >= W[sc + S_ABL] else 0.0
        qfrc[L[ix + 2]] = -f_shaft / W[sc + S_GR]
        qfrc[L[ix + 3]] = (f_shaft - atan * m_nf0) - m_l
    else:
        kk = W[sc + S_SHARP]
        s = kk * m_nf0 / (1.0 + math.pow(kk * w_a, W[sc + S_TWO]))
        dof_damping[L[ix + 3]] = W[sc + S_MNF] + s
        tendon_damping[L[ix + 4]] = W[sc + S_D] if abs(x) >= W[sc + S_ABL] else 0.0
        qfrc[L[ix + 2]] = 0.0
        qfrc[L[ix + 3]] = -(atan * m_nf0 - s * w_a) - m_l


@njit(cache=True)
def _servo_sample(
    k: int, row: int, qpos: FloatArray, qvel: FloatArray, ctrl: FloatArray,
    W: FloatArray, L: IntArray, T: FloatArray,
) -> int:  # fmt: skip
    """One controller sample of the two-mass servo (after mj_step1)."""
    sc, ix, scr = L[H_SC], L[H_MQ], L[H_SCR]
    w_m, x, w_a = qvel[L[ix + 2]], W[sc + S_COEF] * qpos[L[ix]] - qpos[L[ix + 1]], qvel[L[ix + 3]]
    y_m, y_x = _sense(W, L, row, 0, 0, w_m), _sense(W, L, row, 1, 0, x)
    y_a = _sense(W, L, row, 2, 0, w_a)
    r = W[L[H_REF] + row * L[H_NREF]]
    out = W[sc + S_K1] * y_m + W[sc + S_K2] * y_x + W[sc + S_K3] * y_a
    W[scr + 2] = W[sc + S_CREF] * r - out
    if _core(W, L, T, row):
        return 1
    c = W[scr + 8]
    if L[H_DAMP]:
        c = c + -W[sc + S_KDAMP] * (y_m / W[sc + S_DGR] - y_a)
    a, sat = L[L[H_ACT]], L[H_SAT]
    lim = W[sc + S_TLIM]
    if L[H_LIM] and abs(c) > lim:
        ctrl[a] = np.sign(c) * lim
        W[sat] = 1.0
    else:
        ctrl[a] = c
        W[sat] = 0.0
    T[L[O_REF] + row], T[L[O_PM] + row], T[L[O_PL] + row] = r, w_m, w_a
    T[L[O_EM] + row], T[L[O_EL] + row] = x, W[L[H_ML] + k]
    T[L[O_CMD] + row], T[L[O_APP] + row], T[L[O_SAT] + row] = c, ctrl[a], W[sat]
    return 0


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


# --- run context: the per-step kernels take (almost) no arguments ------------------------------
# A numba call costs ~0.04 µs without arguments and ~0.06 µs more per array, so the per-step
# kernels read the addresses of their arrays from _CTX, a process-global int64 array that the
# compiled code reaches through a linker symbol (registered per process, so the cached machine
# code stays valid). _LOCK serialises fast runs; a nested run restores the outer context.
(C_W, C_NW, C_L, C_NL, C_T, C_NT, C_QPOS, C_NQ, C_QVEL, C_NV, C_CTRL, C_NU) = range(12)
(C_QFRC, C_NQFRC, C_DOFD, C_NDOFD, C_TEND, C_NTEND, C_ROW) = range(12, 19)
N_CTX = 19
_CTX = np.zeros(N_CTX, dtype=np.int64)
_CTX_SYMBOL = "funnel_mj_fastloop_ctx"
llvm.add_symbol(_CTX_SYMBOL, _CTX.ctypes.data)
_LOCK = threading.RLock()


def _ctx_typer(typingctx: Any) -> Any:
    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        gv = builder.module.globals.get(_CTX_SYMBOL)
        if gv is None:
            gv = ir.GlobalVariable(builder.module, ir.IntType(64), name=_CTX_SYMBOL)
            gv.linkage = "external"
        return gv

    return types.CPointer(types.int64)(), codegen


_ctx: Any = intrinsic(_ctx_typer)  # pointer to _CTX, resolved by the linker


def _pointer_cast(dtype: Any) -> Any:
    @intrinsic
    def cast(typingctx: Any, addr: Any) -> Any:
        def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
            return builder.inttoptr(args[0], context.get_value_type(types.CPointer(dtype)))

        return types.CPointer(dtype)(types.int64), codegen

    return cast


_as_f64 = _pointer_cast(types.float64)
_as_i64 = _pointer_cast(types.int64)


@njit(cache=True)
def _vf(c: IntArray, k: int) -> FloatArray:
    return carray(_as_f64(c[k]), (c[k + 1],))


@njit(cache=True)
def _arm_step() -> int:
    """_arm_sample on the context's arrays; advances the row."""
    c = carray(_ctx(), (N_CTX,))
    row = c[C_ROW]
    c[C_ROW] = row + 1
    L = carray(_as_i64(c[C_L]), (c[C_NL],))
    return _arm_sample(
        row, _vf(c, C_QPOS), _vf(c, C_QVEL), _vf(c, C_CTRL), _vf(c, C_W), L, _vf(c, C_T)
    )


@njit(cache=True)
def _servo_pre(k: int, atan: float) -> None:
    """_servo_forces on the context's arrays."""
    c = carray(_ctx(), (N_CTX,))
    L = carray(_as_i64(c[C_L]), (c[C_NL],))
    qpos, qvel, qfrc = _vf(c, C_QPOS), _vf(c, C_QVEL), _vf(c, C_QFRC)
    _servo_forces(k, atan, qpos, qvel, qfrc, _vf(c, C_DOFD), _vf(c, C_TEND), _vf(c, C_W), L)


@njit(cache=True)
def _servo_step(k: int) -> int:
    """_servo_sample on the context's arrays; advances the row."""
    c = carray(_ctx(), (N_CTX,))
    row = c[C_ROW]
    c[C_ROW] = row + 1
    L = carray(_as_i64(c[C_L]), (c[C_NL],))
    qpos, qvel, ctrl = _vf(c, C_QPOS), _vf(c, C_QVEL), _vf(c, C_CTRL)
    return _servo_sample(k, row, qpos, qvel, ctrl, _vf(c, C_W), L, _vf(c, C_T))


def _bind(arrays: list[NDArray[Any]]) -> None:
    """Point the context at W, L, T, qpos, qvel, ctrl (and the servo's force arrays)."""
    _CTX[:] = 0
    for j, a in enumerate(arrays):
        assert a.flags.c_contiguous and a.dtype.itemsize == 8
        _CTX[2 * j], _CTX[2 * j + 1] = a.ctypes.data, a.size


_POW = np.array([2.0, 3.0])  # exponents as data: math.pow(x, 2.0) must stay pow, not x*x
_ARM_TRACES = ("reference", "position_motor", "position_link", "error_motor", "error_link")
_SERVO_TRACES = ("reference", "speed_motor", "speed_load", "twist", "load_torque")
_COMMON = {
    "funnel/error": O_FE, "funnel/boundary_upper": O_BU, "funnel/boundary_lower": O_BL,
    "funnel/gain": O_GAIN, "funnel/psi": O_PSI, "input/u_funnel": O_UF, "input/u_pi": O_UPI,
    "input/command": O_CMD, "input/applied": O_APP, "input/saturated": O_SAT,
}  # fmt: skip


def fast_path_reason(setup: Setup) -> str | None:
    """Why ``setup`` cannot run on the fast path, or None when it can."""
    law, plant, ref = setup.law, setup.plant, setup.reference
    if type(law) is not FunnelLaw:
        return f"control law {type(law).__name__} (only FunnelLaw is compiled)"
    core = law.core
    if type(core) is not FunnelController:
        return f"funnel core {type(core).__name__} (only FunnelController is compiled)"
    b = core._template
    if type(b) is not ExponentialBoundary:
        return f"boundary {type(b).__name__} (only ExponentialBoundary is compiled)"
    for name in ("f0", "f_inf", "t_e"):
        if np.size(getattr(b, name)) not in (1, core.n_gains):
            return f"boundary.{name} of shape {np.shape(getattr(b, name))}"
    if law.pi is not None and type(law.pi) is not PIExtension:
        return f"PI block {type(law.pi).__name__}"
    if type(plant) is ArmPlant:
        if type(law.aux) is not RobotAuxOutput or law.damping is not None:
            return "arm plant without the robot auxiliary output, or with active damping"
    elif type(plant) is TwoMassPlant:
        if type(law.aux) is not TwoMassAuxOutput:
            return "two-mass plant without the two-mass auxiliary output"
        if law.damping is not None and type(law.damping) is not ActiveDamping:
            return f"damping {type(law.damping).__name__}"
    else:
        return f"plant {type(plant).__name__}"
    if type(ref) not in (QuinticPTPReference, PTPReference, StepSequenceReference):
        return f"reference {type(ref).__name__}"
    sensors = list(plant.sensors.values())
    if any(s.spec.delay_samples > 0 for s in sensors):
        return "a sensor with delay"
    if any(s.rng is not sensors[0].rng for s in sensors):
        return "sensors with different noise generators"
    if law.n_channels != plant.n_channels:
        return f"a law with {law.n_channels} channels on a plant with {plant.n_channels}"
    if law.n_channels > 128:
        return f"{law.n_channels} channels (at most 128 are compiled)"
    return None


class _Arena:
    def __init__(self) -> None:
        self.f: list[FloatArray] = []
        self.i: list[IntArray] = []
        self.nf = 0
        self.ni = N_HEADER
        self.head = np.zeros(N_HEADER, dtype=np.int64)

    def put_f(self, h: int, values: Any) -> None:
        a = np.array(values, dtype=np.float64).reshape(-1)
        self.head[h] = self.nf
        self.f.append(a)
        self.nf += a.size

    def put_i(self, h: int, values: Any) -> None:
        a = np.array(values, dtype=np.int64).reshape(-1)
        self.head[h] = self.ni
        self.i.append(a)
        self.ni += a.size

    def arrays(self) -> tuple[FloatArray, IntArray]:
        W = np.concatenate([*self.f, np.zeros(1)])
        return W, np.concatenate([self.head, *self.i])


def _reference_table(ref: Any, t: FloatArray, arm: bool) -> FloatArray:
    if isinstance(ref, StepSequenceReference):
        pos = ref.values[np.maximum(np.searchsorted(ref.times, t, side="right") - 1, 0)]
        return np.hstack([pos, np.zeros_like(pos)]) if arm else pos
    dq = ref.end - ref.start
    if isinstance(ref, QuinticPTPReference):
        tab = _quintic_table(t, ref.start, dq, ref.duration, ref.start_time, _POW)
    else:
        tab = _ptp_table(t, ref.start, dq, np.array(ref._profile()), ref.start_time, _POW)
    return tab if arm else tab[:, : ref.n]


def _prepare(s: Setup, tr: Traces, every: int) -> tuple[FloatArray, IntArray, FloatArray]:
    law, plant = s.law, s.plant
    assert isinstance(law, FunnelLaw)
    core = law.core
    assert isinstance(core, FunnelController)
    n, g, n_rows = law.n_channels, core.n_gains, len(tr)
    arm = isinstance(plant, ArmPlant)
    a = _Arena()
    b = core._template
    assert isinstance(b, ExponentialBoundary)
    factor = core.params.restart_f0_factor
    flags = (n, g, core.params.mode == "mimo", law.pi is not None)
    a.head[[H_N, H_G, H_MIMO, H_PI]] = flags
    a.head[H_AW] = law.pi is not None and law.pi.params.anti_windup
    a.head[H_FACTOR] = factor is not None
    a.head[H_DAMP] = law.damping is not None
    a.put_f(H_PSI, core._psi)
    a.put_f(H_F0, np.broadcast_to(b.f0.reshape(-1), (g,)))
    a.put_f(H_FINF, np.broadcast_to(b.f_inf.reshape(-1), (g,)))
    a.put_f(H_TI, law.pi._t_i if law.pi is not None else np.ones(n))
    a.put_f(H_INT, law.pi.integral[0] if law.pi is not None else np.zeros(n))
    a.put_f(H_SAT, np.zeros(n))
    sc = np.zeros(S_TWO + 1)
    sc[[S_DTC, S_FLOOR, S_AMAX, S_FACTOR, S_TWO]] = (
        law.pi.dt if law.pi is not None else 0.0, core.params.floor_fraction,
        core.params.alpha_max, factor or 0.0, 2.0,
    )  # fmt: skip
    a.put_f(H_SCR, np.zeros(N_SCRATCH * n))
    # per-sample tables: time, reference, exp(-tau/T_E) with the restart bookkeeping, noise
    t = np.asarray((np.arange(n_rows, dtype=np.int64) * every) * s.dt, dtype=np.float64)
    tr.time[:] = t
    tr.step[:] = np.arange(n_rows, dtype=np.int64) * every
    tab = _reference_table(s.reference, t, arm)
    a.put_f(H_REF, tab)
    a.head[H_NREF] = tab.shape[1]
    rt = law.restart_times
    count = np.searchsorted(rt - 1e-12, t, side="right")
    t_start = np.where(count > 0, np.append(rt, 0.0)[count - 1], 0.0)
    te = np.broadcast_to(b.t_e.reshape(-1), (g,))
    a.put_f(H_EXP, np.exp(-(t - t_start)[:, None] / te[None, :]))
    a.put_f(H_RST, np.diff(count, prepend=-1) > 0)
    groups = ("pos", "vel") if arm else ("omega_m", "twist", "omega_a")
    width = n if arm else 1
    scales: list[float] = []
    a.put_f(H_QNT, [plant.sensors[k].spec.quantum for k in groups])
    for j, k in enumerate(groups):
        std = plant.sensors[k].spec.noise_std
        a.head[H_NZ0 + j] = len(scales) if std > 0 else -1
        scales += [std] * (width if std > 0 else 0)
    a.head[H_NW] = len(scales)
    noise = np.zeros((n_rows, 0))
    if scales:
        noise = plant.sensors[groups[0]].rng.normal(
            0.0, np.array(scales), size=(n_rows, len(scales))
        )
    a.put_f(H_NOISE, noise)
    if isinstance(plant, ArmPlant):
        assert isinstance(law.aux, RobotAuxOutput)
        a.put_f(H_KP, law.aux.k_p)
        a.put_f(H_KD, law.aux.k_d)
        a.head[H_LIM] = plant.current_limit is not None
        lim = plant.current_limit if plant.current_limit is not None else np.zeros(n)
        a.put_f(H_LIMV, lim)
        for h, v in ((H_MQ, plant.motor_qadr), (H_MV, plant.motor_vadr)):
            a.put_i(h, v)
        a.put_i(H_LQ, plant.link_qadr)
        a.put_i(H_ACT, plant.act_ids)
    else:
        aux, p, fo = law.aux, plant.params, plant.forces
        assert isinstance(aux, TwoMassAuxOutput)
        k1, k2, k3 = aux.k
        damp = law.damping
        sc[[S_COEF, S_CREF, S_K1, S_K2, S_K3, S_GR, S_KDAMP, S_DGR]] = (
            fo._coef_m, k1 * aux.gr + k3, k1, k2, k3, p.gr,
            damp.k_d if damp is not None else 0.0, damp.gr if damp is not None else 1.0,
        )  # fmt: skip
        sc[[S_TLIM, S_MNF0, S_MNF, S_D, S_ABL, S_SHARP]] = (
            plant.torque_limit or 0.0, p.m_nf0, p.m_nf, p.d, p.a_bl, FRICTION_SHARPNESS,
        )  # fmt: skip
        a.head[H_LIM] = plant.torque_limit is not None
        a.head[H_EXPL] = not fo.implicit_friction
        a.put_f(H_LIMV, np.zeros(1))
        a.put_i(H_MQ, [fo._qm, fo._ql, fo._vm, fo._vl, fo._tendon])
        a.put_i(H_ACT, [plant.act_id])
        ts = np.arange(s.n_steps, dtype=np.int64) * s.dt
        seg = np.searchsorted(plant._ml_t, ts, side="right")
        ml = plant._ml_v[np.maximum(seg - 1, 0)] if plant._ml_v.size else np.zeros(ts.size)
        a.put_f(H_ML, np.where(seg > 0, ml, 0.0))
    a.put_f(H_SC, sc)
    W, L = a.arrays()
    # the trace arrays become views of one block the kernels write
    names = dict(_COMMON)
    prefix, keys = ("tracking", _ARM_TRACES) if arm else ("servo", _SERVO_TRACES)
    names.update(
        {f"{prefix}/{k}": h for k, h in zip(keys, (O_REF, O_PM, O_PL, O_EM, O_EL), strict=True)}
    )
    T = np.full(sum(v.size for v in tr.signals.values()), np.nan)
    off = 0
    for name, arr in tr.signals.items():
        L[names[name]] = off
        tr.signals[name] = T[off : off + arr.size].reshape(arr.shape)
        off += arr.size
    return W, L, T


def _violations(tr: Traces, mimo: bool) -> ViolationLog:
    """The funnel violations, recomputed from the traces with the controller's own arithmetic."""
    f = tr["funnel/boundary_upper"]
    e = tr["funnel/error"]
    norm = e[:, -1:] if mimo else np.abs(e)
    margin = np.where(np.isfinite(f), f - norm, np.inf)
    rows, chans = np.nonzero(margin <= 0.0)
    return ViolationLog(
        time=[float(x) for x in tr.time[rows]],
        sim=[0] * rows.size,
        channel=[MIMO_CHANNEL if mimo else int(c) for c in chans],
        margin=[float(x) for x in margin[rows, chans]],
    )


def _compile(s: Setup) -> None:
    """Compile the kernels, or load them from numba's cache, before the timed loop."""
    f, f64, i64 = numba.typeof(np.zeros(1)), numba.float64, numba.int64
    if isinstance(s.reference, QuinticPTPReference):
        _quintic_table.compile((f, f, f, f64, f64, f))
    elif isinstance(s.reference, PTPReference):
        _ptp_table.compile((f, f, f, f, f64, f))
    if isinstance(s.plant, ArmPlant):
        _arm_step.compile(())
    else:
        _servo_pre.compile((i64, f64))
        _servo_step.compile((i64,))


def run_fast(
    s: Setup,
    tr: Traces,
    *,
    every: int,
    frame_every: int,
    progress: bool | None,
    live: Callable[[Traces, int, int], None] | None,
    live_every: int,
    name: str,
    check_warnings: Callable[[mujoco.MjModel, mujoco.MjData, float], None],
    warning_flags: memoryview,
) -> float:
    """The loop of :func:`~funnel_mj.simulate.simulate` on the compiled kernels.

    ``tr`` is the allocated trace table; its signal arrays are replaced by views of the block
    the kernels write. The law's violation log, PI integral and restart state are updated as
    the numpy loop would leave them (its ``signals`` are not). Returns the wall time [s].
    """
    law, plant = s.law, s.plant
    assert isinstance(law, FunnelLaw)
    core = law.core
    assert isinstance(core, FunnelController)
    m, d = plant.model, plant.data
    _compile(s)
    with _LOCK:
        outer = _CTX.copy()
        try:
            t_wall = time.perf_counter()
            W, L, T = _prepare(s, tr, every)
            views = [W, L, T, d.qpos, d.qvel, d.ctrl]
            if isinstance(plant, TwoMassPlant):
                views += [d.qfrc_applied, m.dof_damping, m.tendon_damping]
            _bind(views)
            n, dt, n_rows = s.n_steps, s.dt, len(tr)
            step1, step2 = mujoco.mj_step1, mujoco.mj_step2
            qvel, xpos, xquat = d.qvel, d.xpos, d.xquat
            arm = isinstance(plant, ArmPlant)
            vl, sharp = int(L[L[H_MQ] + 3]), FRICTION_SHARPNESS
            row, frame, next_frame, next_sample = 0, 0, 0, 0
            last_live, live_at = 0, (live_every if live is not None else n_rows + 1)
            bar: tqdm[None] | None = None
            decided = progress is False
            for k0 in range(0, n, 200):
                for k in range(k0, min(k0 + 200, n)):
                    if not arm:  # TwoMassPlant.before_step; numpy's arctan (module docstring)
                        _servo_pre(k, np.arctan(sharp * qvel[vl]))
                    step1(m, d)
                    if k == next_sample:
                        if _arm_step() if arm else _servo_step(k):
                            e = W[L[H_SCR] + 2 * law.n_channels : L[H_SCR] + 3 * law.n_channels]
                            raise FunnelMjError(
                                f"funnel error at t = {k * dt:.6g} s is not finite: {e[None]!r}"
                            )
                        row += 1
                        next_sample += every
                        if row >= live_at:
                            assert live is not None
                            live(tr, last_live, row)
                            last_live, live_at = row, row + live_every
                    if k == next_frame:
                        tr.frame_time[frame] = k * dt
                        tr.body_pos[frame] = xpos
                        tr.body_quat[frame] = xquat
                        frame += 1
                        next_frame += frame_every
                    step2(m, d)
                    if any(warning_flags):
                        check_warnings(m, d, k * dt + dt)
                done = min(k0 + 200, n)
                if not decided and n > 200:  # as the numpy loop: decide after 200 steps
                    decided = True
                    if progress or (time.perf_counter() - t_wall) / done * n > 2.0:
                        bar = tqdm(total=n, initial=done, unit="step", desc=name, leave=False)
                elif bar is not None:
                    bar.update(done - k0)
            wall = time.perf_counter() - t_wall
        finally:
            _CTX[:] = outer
    if bar is not None:
        bar.close()
    if live is not None and row > last_live:
        live(tr, last_live, row)
    # leave the law as the numpy loop would: violations, PI integral, restart state
    mimo = core.params.mode == "mimo"
    core.violations = _violations(tr, mimo)
    if law.pi is not None:
        law.pi.integral = W[L[H_INT] : L[H_INT] + law.n_channels][None].copy()
    count = int(np.searchsorted(law.restart_times - 1e-12, tr.time[-1], side="right"))
    law._next_restart = count
    if count:
        core.t_start[:] = float(law.restart_times[count - 1])
    if core.params.restart_f0_factor is not None and isinstance(core._exp, ExponentialBoundary):
        core.boundary = core._exp.with_f0(W[L[H_F0] : L[H_F0] + core.n_gains][None])
        core._pending_restart = False
    return wall
