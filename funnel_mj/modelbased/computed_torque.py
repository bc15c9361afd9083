"""Computed-torque baseline: inverse dynamics of the controller's own rigid-body model + PD.

The one *model-based* controller (its outputs say ``model_based_controller: true``); it lives
outside ``controllers/`` because it needs MuJoCo. Its model is compiled from the nominal model file
(springs stiff, assumed payload, ``model_error``), never the plant's; the law is Lynch & Park §11.4
with K_i = 0 on the motor-side measurement. Equations and tuning: ``docs/saturation.md``.
"""

from __future__ import annotations

import copy
import functools
import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numba import carray, cfunc, njit

from .._ccall import call2, f64_ptr, ufunc_loop
from ..controllers.base import ControlLaw, FloatArray
from ..controllers.compiled_law import STEP_SIGNATURE, CompiledLaw
from ..controllers.references import Reference
from ..engine import _native
from ..errors import FunnelMjError


@dataclass(frozen=True)
class ComputedTorqueParams:
    """Parameters of the computed-torque controller.

    Attributes:
        omega: closed-loop bandwidth ω > 0 [rad/s].
        zeta: closed-loop damping ζ > 0.
        model_error: factor on every mass and inertia of the controller's model, in (0, 10].
        model_payload_kg: payload mass the model assumes [kg] ≥ 0 (None: the file's).
        friction_feedforward: add the Coulomb friction of the model along the reference.
        friction_speed: v_s > 0 [rad/s] of the tanh friction feedforward.
    """

    omega: float = 100.0
    zeta: float = 1.0
    model_error: float = 1.0
    model_payload_kg: float | None = None
    friction_feedforward: bool = True
    friction_speed: float = 0.01

    def __post_init__(self) -> None:
        for name in ("omega", "zeta", "friction_speed"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise FunnelMjError(f"controller.{name} = {v!r}: allowed range is > 0")
        if not math.isfinite(self.omega**2 if self.omega < 1e154 else math.inf):
            raise FunnelMjError(
                f"controller.omega_rad_s = {self.omega!r}: K_P = ω² is not finite; allowed "
                "range is (0, 1e154)"
            )
        if not (np.isfinite(self.model_error) and 0 < self.model_error <= 10):
            raise FunnelMjError(
                f"controller.model_error = {self.model_error!r}: allowed range is (0, 10]"
            )
        p = self.model_payload_kg
        if p is not None and not (np.isfinite(p) and p >= 0):
            raise FunnelMjError(f"controller.model_payload_kg = {p!r}: allowed range is >= 0")


def controller_model(path: Path, params: ComputedTorqueParams) -> mujoco.MjModel:
    """The controller's own model: ``path`` compiled with the assumed payload and model error
    (compiled once per file version and parameters; each call returns a copy of its own).

    Raises:
        FunnelMjError: the file is missing or does not compile (one line, naming the file).
    """
    if not Path(path).is_file():
        raise FunnelMjError(f"controller.model_path = {str(path)!r}: file does not exist")
    st = Path(path).stat()
    return copy.copy(_compiled(str(path), st.st_mtime_ns, st.st_size, params))


@functools.lru_cache(maxsize=16)
def _compiled(path: str, mtime_ns: int, size: int, params: ComputedTorqueParams) -> mujoco.MjModel:
    try:
        spec = mujoco.MjSpec.from_file(str(path))
        names = {b.name for b in spec.bodies}
        if params.model_payload_kg is not None:
            if "load" not in names:
                raise FunnelMjError(f"controller.model_payload_kg: {path} has no body 'load'")
            spec.body("load").mass = float(params.model_payload_kg)
        s = params.model_error
        if s != 1.0:
            for b in spec.bodies:
                if b.name != "world":
                    b.mass = b.mass * s
                    b.inertia = [x * s for x in b.inertia]
                    b.fullinertia = [x * s for x in b.fullinertia]
            for j in spec.joints:
                j.armature = j.armature * s
        model = spec.compile()
    except FunnelMjError:
        raise
    except Exception as exc:  # MuJoCo's parser / compiler errors
        msg = " ".join(str(exc).split())
        raise FunnelMjError(f"controller model {path}: does not compile: {msg}") from None
    # the law reads qfrc_inverse only: no constraint forces in it, and no sensors evaluated
    off = mujoco.mjtDisableBit.mjDSBL_CONSTRAINT | mujoco.mjtDisableBit.mjDSBL_SENSOR
    model.opt.disableflags |= int(off)
    return model


# params: a header of addresses (int64 bits) and scalars, then per-axis blocks of n values
_M, _D, _INV, _TANH, _TANH_DATA, _QPOS, _QVEL, _QACC, _QFRC = range(9)  # addresses
_KP, _KD, _FF, _VS, _NQ, _NV = range(9, 15)
_HEAD = 15
_LQ, _LV, _MQ, _MV, _EL, _FC, _GEAR = range(7)  # block b of axis k: p[_HEAD + b·n + k]


@njit(cache=True)
def _locked_inverse(
    P: FloatArray, n: int, q: FloatArray, qd: FloatArray, qdd: FloatArray, tau: FloatArray
) -> None:
    """The locked-spring inverse dynamics τ (n) [N·m, link side] at link = rotor state ``q``,
    ``qd``, ``qdd`` (n each): ``mj_inverse`` of the model whose addresses the header of ``P``
    holds."""
    A = P.view(np.int64)
    nq, nv = int(P[_NQ]), int(P[_NV])
    qpos, qvel = carray(f64_ptr(A[_QPOS]), (nq,)), carray(f64_ptr(A[_QVEL]), (nv,))
    qacc, f = carray(f64_ptr(A[_QACC]), (nv,)), carray(f64_ptr(A[_QFRC]), (nv,))
    for k in range(n):
        lq, lv = int(P[_HEAD + _LQ * n + k]), int(P[_HEAD + _LV * n + k])
        mq, mv = int(P[_HEAD + _MQ * n + k]), int(P[_HEAD + _MV * n + k])
        qpos[lq], qpos[mq] = q[k], q[k]
        qvel[lv], qvel[mv] = qd[k], qd[k]
        qacc[lv], qacc[mv] = qdd[k], qdd[k]
    call2(A[_INV], A[_M], A[_D])
    for k in range(n):
        el = P[_HEAD + _EL * n + k] != 0.0
        tau[k] = f[int(P[_HEAD + _MV * n + k])] + (f[int(P[_HEAD + _LV * n + k])] if el else 0.0)


@njit(cache=True)
def _torque_rows(P: FloatArray, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
    """:func:`_locked_inverse` of each row of ``q``, ``qd``, ``qdd`` (rows, n)."""
    out = np.empty(q.shape)
    for i in range(q.shape[0]):
        _locked_inverse(P, q.shape[1], q[i], qd[i], qdd[i], out[i])
    return out


@cfunc(STEP_SIGNATURE, cache=True)
def _ct_step(t, dt, n, y, r, sat, p, x, u):
    """One computed-torque sample (docs/saturation.md); x = [q̇*_{k−1} (n), have q̇*_{k−1}]."""
    P = carray(p, (_HEAD + 7 * n,))
    A = P.view(np.int64)
    Y, R, X, U = carray(y, (2 * n,)), carray(r, (2 * n,)), carray(x, (n + 1,)), carray(u, (n,))
    have = X[n] != 0.0
    arg = np.empty(2 * n)  # q̈_cmd, then the tanh's argument and value
    for k in range(n):
        rd = R[n + k]
        rdd = (rd - X[k]) / dt if have else 0.0
        arg[k] = rdd + P[_KD] * (rd - Y[n + k]) + P[_KP] * (R[k] - Y[k])
    _locked_inverse(P, n, Y[:n], Y[n:], arg[:n], U)
    for k in range(n):
        arg[k] = R[n + k] / P[_VS]
    if P[_FF] != 0.0:  # numpy's tanh loop (bit for bit what np.tanh gives)
        a0 = arg.ctypes.data
        ufunc_loop(A[_TANH], A[_TANH_DATA], np.empty(5, dtype=np.int64), a0, a0 + 8 * n, n)
        for k in range(n):
            U[k] = U[k] + P[_HEAD + _FC * n + k] * arg[n + k]
    ok = True
    for k in range(n):
        U[k] = U[k] / P[_HEAD + _GEAR * n + k]
        X[k] = R[n + k]
        ok = ok and math.isfinite(U[k])
    X[n] = 1.0
    return 0 if ok else 2


class ComputedTorque(CompiledLaw):
    """Computed torque on the controller's model, compiled: its step calls ``mj_inverse`` of that
    model by address (:mod:`funnel_mj.engine._native`), one call per simulation row.

    Args:
        model: the controller's model (:func:`controller_model`).
        params: gains and model options.
        reference: the scenario's reference (q̈* is estimated from q̇*).
        dt: controller sample period [s].
    """

    model_based = True
    compiled_step = _ct_step

    def __init__(
        self,
        model: mujoco.MjModel,
        params: ComputedTorqueParams,
        reference: Reference,
        dt: float,
    ) -> None:
        act = [model.actuator(i).name for i in range(model.nu)]
        n = sum(1 for a in act if a.startswith("axis"))
        ControlLaw.__init__(self, n, dt)
        self.law_params, self.model, self.reference = params, model, reference
        self.data = mujoco.MjData(model)
        joints = {model.joint(i).name for i in range(model.njnt)}
        ids = [model.actuator(f"axis{k}").id for k in range(1, n + 1)]
        self.gear = model.actuator_gear[ids, 0].copy()
        link = [model.joint(f"joint{k}") for k in range(1, n + 1)]
        motor = [model.joint(f"rotor{k}" if f"rotor{k}" in joints else f"joint{k}") for k in
                 range(1, n + 1)]  # fmt: skip
        self.lq = np.array([j.qposadr[0] for j in link])
        self.lv = np.array([j.dofadr[0] for j in link])
        self.mq = np.array([j.qposadr[0] for j in motor])
        self.mv = np.array([j.dofadr[0] for j in motor])
        self.elastic = self.mv != self.lv
        self.coulomb = model.dof_frictionloss[self.mv] + np.where(
            self.elastic, model.dof_frictionloss[self.lv], 0.0
        )
        self.kp, self.kd = params.omega**2, 2.0 * params.zeta * params.omega
        blocks = (self.lq, self.lv, self.mq, self.mv, self.elastic, self.coulomb, self.gear)
        self._p = np.concatenate([np.zeros(_HEAD), *[np.asarray(b, np.float64) for b in blocks]])
        self.reset()

    @property
    def params(self) -> FloatArray:  # type: ignore[override]
        """The step's parameters, with the addresses of this law's own model and data."""
        p, d = self._p, self.data
        addr = (
            self.model._address, d._address, _native.INVERSE, _native.TANH_LOOP,
            _native.TANH_DATA, d.qpos.ctypes.data, d.qvel.ctypes.data, d.qacc.ctypes.data,
            d.qfrc_inverse.ctypes.data,
        )  # fmt: skip
        p[: len(addr)] = np.array(addr, dtype=np.int64).view(np.float64)
        p[[_KP, _KD, _FF, _VS, _NQ, _NV]] = (
            self.kp, self.kd, float(self.law_params.friction_feedforward),
            self.law_params.friction_speed, self.model.nq, self.model.nv,
        )  # fmt: skip
        return p

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh run of ``nsim`` simulations (``u0`` is not needed: no integrator)."""
        self.nsim = int(nsim)
        self.state = np.zeros((self.nsim, self.n_channels + 1))

    def restart_clock(self) -> None:
        """After a settle phase: the reference derivative estimate starts afresh."""
        self.state[:, self.n_channels] = 0.0

    def step_failed(self, code: int, t: float, sim: int = 0) -> FunnelMjError:
        """The one-line error of a command that is not finite (code 2)."""
        if code == 2:
            return FunnelMjError(f"ComputedTorque: command at t = {t:.6g} s is not finite")
        return super().step_failed(code, t, sim)

    def torque(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """Locked-spring inverse dynamics τ (rows, n) [N·m, link side] of the controller model at
        the states ``q``, ``qd``, ``qdd`` (rows, n): the compiled step's own."""
        rows = np.shape(q)[0]
        a = [np.ascontiguousarray(v, dtype=np.float64) for v in (q, qd, qdd)]
        want = (rows, self.n_channels)
        for name, v in zip(("q", "qd", "qdd"), a, strict=True):
            if v.shape != want:
                raise ValueError(f"ComputedTorque.torque: {name} has shape {v.shape}, not {want}")
        return np.asarray(_torque_rows(self.params, *a))
