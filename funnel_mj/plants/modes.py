"""The plant's fastest oscillation mode, and the physics timestep that can resolve it.

The modes' angular frequencies are the square roots of the eigenvalues of ``M⁻¹K`` (springs of the
fixed tendons and joints, mass matrix at ``qpos0``). MuJoCo integrates springs explicitly, so
``ω·dt`` near 2 is the stability limit; ``ω·dt <= 1`` is required here.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..errors import FunnelMjError

MAX_OMEGA_DT = 1.0  # the largest ω·dt accepted


def fastest_mode(model: mujoco.MjModel) -> float:
    """The largest undamped angular frequency ω [rad/s] of the model's springs (0 without any)."""
    if model.nv == 0:
        return 0.0
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    k = np.zeros((model.nv, model.nv))
    for t in range(model.ntendon):
        if model.tendon_stiffness[t] <= 0.0:
            continue
        row = np.zeros(model.nv)
        for w in range(model.tendon_adr[t], model.tendon_adr[t] + model.tendon_num[t]):
            if model.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT:
                row[model.jnt_dofadr[model.wrap_objid[w]]] += model.wrap_prm[w]
        k += float(model.tendon_stiffness[t]) * np.outer(row, row)
    hinge = (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE)
    for j in range(model.njnt):
        if model.jnt_type[j] in hinge:
            dof = model.jnt_dofadr[j]
            k[dof, dof] += float(model.jnt_stiffness[j])
    if not np.any(k):
        return 0.0
    eig = np.linalg.eigvals(np.linalg.solve(mass, k)).real
    return math.sqrt(max(float(eig.max()), 0.0))


def check_timestep(model: mujoco.MjModel, written: float | None) -> None:
    """Refuse a physics timestep too long for the fastest mode (``ω·dt > MAX_OMEGA_DT``).

    Args:
        model: the compiled plant model (its ``opt.timestep`` is checked).
        written: ``model.timestep_s`` as the scenario gives it, or None (the model's own).

    Raises:
        FunnelMjError: ``model.timestep_s = 0.5: too long for the plant's fastest mode ...``.
    """
    dt = float(model.opt.timestep)
    omega = fastest_mode(model)
    if omega * dt <= MAX_OMEGA_DT:
        return
    key = f"model.timestep_s = {written!r}" if written is not None else f"model timestep {dt:g} s"
    raise FunnelMjError(
        f"{key}: too long for the plant's fastest mode, ω ≈ {omega:.4g} rad/s (the stiffest "
        f"spring: sqrt(k/J) at the reference pose); allowed model.timestep_s <= "
        f"{MAX_OMEGA_DT / omega:.3g} (ω·dt <= {MAX_OMEGA_DT:g})"
    )
