"""Computed-torque baseline: inverse dynamics of the controller's own rigid-body model + PD.

The one *model-based* controller of funnel_mj (every output of a run with it says
``model_based_controller: true``). It lives outside ``controllers/`` because it needs MuJoCo.

The controller's model is a separate ``MjModel`` compiled from the nominal model file (not the
plant's: no plant variation reaches it), with

* the springs assumed stiff: each elastic axis's rotor and link joints are locked together, so
  the generalized force on axis k is ``τ_k = τ_rotor,k + τ_link,k`` of ``mj_inverse`` evaluated
  with rotor = link angle, speed and acceleration (the spring then carries no force);
* the assumed payload ``controller.model_payload_kg`` (default: the file's, 15 kg on the Manutec);
* every body mass and inertia and every reflected rotor inertia (armature) times
  ``controller.model_error`` (1 = exact nominal model);
* the constraint solver off, so the drive's Coulomb friction F_c is not in ``mj_inverse``; it is
  fed forward as ``F_c·tanh(q̇*/v_s)`` along the reference (viscous friction is in the model's
  passive forces).

Control law: computed torque as in K. M. Lynch, F. C. Park, *Modern Robotics*, §11.4,
``τ = M̃(θ)(θ̈_d + K_p θ_e + K_i ∫θ_e + K_d θ̇_e) + h̃(θ, θ̇)`` with M̃, h̃ the controller's model
(checked in the course text excerpt "Motion Control with Torque or Force Inputs, Chapter 11.4",
stored at https://huggingface.co/datasets/nvidia/Nemotron-CC-Math-v1), here with K_i = 0 (PD as
the issue asks), K_p = ω², K_d = 2ζω, on the motor-side measurement q, q̇ in link units, which
the stiff-spring model takes as the link state::

    q̈_cmd = q̈* + 2ζω (q̇* − q̇) + ω² (q* − q)            closed loop ë + 2ζω ė + ω² e = 0
    q̈*_k  = (q̇*_k − q̇*_{k−1}) / Δt                    (the runner passes q* and q̇*; 0 at k = 0)
    τ     = M̂(q) q̈_cmd + ĥ(q, q̇) + F̂_c tanh(q̇*/v_s)     (M̂, ĥ: controller model, mj_inverse)
    i     = τ / (|i_gear|·k_m)                          the model's actuator gear [N·m/A]

with the stated closed-loop bandwidth ω [rad/s] and damping ζ. The current limit is applied by
the plant exactly as for every other controller.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from ..controllers.base import BoolArray, ControlLaw, FloatArray, Signals
from ..controllers.references import Reference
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
        if not (np.isfinite(self.model_error) and 0 < self.model_error <= 10):
            raise FunnelMjError(
                f"controller.model_error = {self.model_error!r}: allowed range is (0, 10]"
            )
        p = self.model_payload_kg
        if p is not None and not (np.isfinite(p) and p >= 0):
            raise FunnelMjError(f"controller.model_payload_kg = {p!r}: allowed range is >= 0")


def controller_model(path: Path, params: ComputedTorqueParams) -> mujoco.MjModel:
    """The controller's own model: ``path`` compiled with the assumed payload and model error.

    Raises:
        FunnelMjError: the file is missing or does not compile (one line, naming the file).
    """
    if not Path(path).is_file():
        raise FunnelMjError(f"controller.model_path = {str(path)!r}: file does not exist")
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
    model.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return model


class ComputedTorque(ControlLaw):
    """Batch-vectorised computed torque on the controller's model (one ``mj_inverse`` per sim).

    Args:
        model: the controller's model (:func:`controller_model`).
        params: gains and model options.
        reference: the scenario's reference (kept for reference; q̈* is estimated from q̇*).
        dt: controller sample period [s].
    """

    model_based = True

    def __init__(
        self,
        model: mujoco.MjModel,
        params: ComputedTorqueParams,
        reference: Reference,
        dt: float,
    ) -> None:
        act = [model.actuator(i).name for i in range(model.nu)]
        n = sum(1 for a in act if a.startswith("axis"))
        super().__init__(n, dt)
        self.params, self.model, self.reference = params, model, reference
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
        self.reset()

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh run of ``nsim`` simulations (the law has no state; ``u0`` is not needed)."""
        self.nsim = int(nsim)
        self._rd_prev: FloatArray | None = None
        self.signals = {}

    def restart_clock(self) -> None:
        """After a settle phase: the reference derivative estimate starts afresh."""
        self._rd_prev = None

    def torque(self, q: FloatArray, qd: FloatArray, qdd: FloatArray) -> FloatArray:
        """Locked-spring inverse dynamics τ (nsim, n) [N·m, link side] of the controller model."""
        m, d = self.model, self.data
        out = np.empty((q.shape[0], self.n_channels))
        el = self.elastic
        for i in range(q.shape[0]):
            d.qpos[self.lq] = q[i]
            d.qpos[self.mq] = q[i]
            d.qvel[self.lv] = qd[i]
            d.qvel[self.mv] = qd[i]
            d.qacc[self.lv] = qdd[i]
            d.qacc[self.mv] = qdd[i]
            mujoco.mj_inverse(m, d)
            f = d.qfrc_inverse
            out[i] = f[self.mv] + np.where(el, f[self.lv], 0.0)
        return out

    def step(
        self,
        t: float,
        meas: Signals,
        ref: Signals,
        saturated: BoolArray | None = None,
    ) -> FloatArray:
        """One sample: τ = M̂(q)(q̈* + K_D ė + K_P e) + ĥ(q, q̇) (+ friction); returns i (nsim, n)."""
        q, qd = self._get(meas, "pos", "measurement"), self._get(meas, "vel", "measurement")
        r, rd = self._get(ref, "pos", "reference"), self._get(ref, "vel", "reference")
        rdd = (rd - self._rd_prev) / self.dt if self._rd_prev is not None else np.zeros_like(rd)
        self._rd_prev = rd.copy()
        e, ed = r - q, rd - qd
        qdd = rdd + self.kd * ed + self.kp * e
        tau = self.torque(q, qd, qdd)
        if self.params.friction_feedforward:
            tau = tau + self.coulomb * np.tanh(rd / self.params.friction_speed)
        u = tau / self.gear
        if not np.all(np.isfinite(u)):
            raise FunnelMjError(f"ComputedTorque: command at t = {t:.6g} s is not finite")
        self.signals = {"error": e, "torque": tau, "command": u}
        return np.array(u, dtype=np.float64)
