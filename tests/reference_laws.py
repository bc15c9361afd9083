"""Plain reference implementations of the control laws, written from the spec, for the tests.

Straight numpy / Python, one sample and one simulation at a time, deliberately not in the
production code's form (Euclidean norm by ``np.linalg.norm``, products by ``@``, anti-windup as
``push·output > 0``), so they are an independent oracle for the compiled kernels behind the
classes (``/work/shared/spec/funnel-control.md`` §3 FC and its discrete-time guard, §4 auxiliary
outputs, §5 PI; the PID and active damping (28) as their classes document them).
"""

from __future__ import annotations

import math

import mujoco
import numpy as np


def fc_gain(psi: float, f: float, norm: float, floor: float, alpha_max: float) -> float:
    """Gain (7) ``α = Ψ / d_V`` with the guard: d_V floored at ``floor·∂F``, α capped at
    ``alpha_max``; an infinite boundary gives α = 0."""
    if math.isinf(f):
        return 0.0
    d_v = max(f - norm, floor * f)
    return min(psi / d_v, alpha_max)


def fc_step(
    e: np.ndarray, f: np.ndarray, psi: np.ndarray, mimo: bool, floor: float, alpha_max: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One FC sample of one simulation: e (m,), f and psi per gain. Returns (‖e‖, α, u = α·e)."""
    if mimo:
        norm = np.array([np.linalg.norm(e)])
        alpha = np.array([fc_gain(psi[0], f[0], norm[0], floor, alpha_max)])
        return norm, alpha, alpha[0] * e
    norm = np.abs(e)
    alpha = np.array([fc_gain(psi[i], f[i], norm[i], floor, alpha_max) for i in range(e.size)])
    return norm, alpha, alpha * e


def exp_boundary(f0: float, f_inf: float, t_e: float, tau: float) -> float:
    """The exponential boundary (8) τ after its (re)start."""
    return (f0 - f_inf) * math.exp(-tau / t_e) + f_inf


def pi_run(
    u: np.ndarray, sat: np.ndarray, dt: float, t_i: np.ndarray, anti_windup: bool
) -> np.ndarray:
    """PI extension (§5) over a sequence u (K, m) of one simulation, integral starting at 0.

    ``I ← I + dt·u`` (the current sample included), ``u' = u + I/T_I``; with anti-windup a
    channel flagged saturated (previous sample) holds its integral when the increment pushes
    the output it would continue (``u + I/T_I``) further, i.e. ``du·(u + I/T_I) > 0``.
    """
    integral = np.zeros(u.shape[1])
    out = np.empty_like(u)
    for k in range(u.shape[0]):
        for i in range(u.shape[1]):
            du = dt * u[k, i]
            if anti_windup and sat[k, i] and du * (u[k, i] + integral[i] / t_i[i]) > 0:
                du = 0.0
            integral[i] += du
            out[k, i] = u[k, i] + integral[i] / t_i[i]
    return out


def pid_run(
    e: np.ndarray, de: np.ndarray | None, sat: np.ndarray, dt: float,
    kp: np.ndarray, ki: np.ndarray, kd: np.ndarray, bias: np.ndarray, integral0: np.ndarray,
    anti_windup: bool,
) -> np.ndarray:  # fmt: skip
    """PID ``u = kp·e + ki·∫e + kd·ė + bias`` over sequences e, ė (K, n) of one simulation.

    Forward rectangle: the integral the output uses excludes the current sample; with
    anti-windup it holds while the channel saturated (previous sample) and ``e·u > 0``.
    """
    integral = integral0.astype(float).copy()
    out = np.empty_like(e)
    for k in range(e.shape[0]):
        for i in range(e.shape[1]):
            u = kp[i] * e[k, i] + ki[i] * integral[i] + bias[i]
            if de is not None:
                u += kd[i] * de[k, i]
            out[k, i] = u
            if not (anti_windup and sat[k, i] and e[k, i] * u > 0):
                integral[i] += dt * e[k, i]
    return out


def robot_aux(k_p: np.ndarray, k_d: np.ndarray, dq: np.ndarray, dqd: np.ndarray) -> np.ndarray:
    """Auxiliary error (13) ``K_P (q* − q) + K_D (q̇* − q̇)`` of one simulation (matrix products)."""
    return np.asarray(k_p @ dq + k_d @ dqd)


def two_mass_aux(
    k: tuple[float, float, float], gr: float, w_m: float, x: float, w_a: float, w_ref: float
) -> float:
    """Auxiliary error (32): ``y'* − kᵀ[Ω_M, Δφ, Ω_A]`` with ``y'* = (k1·gr + k3)·Ω_A*``."""
    return (k[0] * gr + k[2]) * w_ref - float(np.dot(k, [w_m, x, w_a]))


def damping(k_d: float, gr: float, w_m: float, w_a: float) -> float:
    """Active damping (28) ``u_D = −k_D·(Ω_M/gr − Ω_A)``."""
    return -k_d * (w_m / gr - w_a)


def computed_torque(law: object, q: np.ndarray, qd: np.ndarray, r: np.ndarray, rd: np.ndarray,
                    rd_prev: np.ndarray | None, dt: float) -> np.ndarray:  # fmt: skip
    """Computed torque (Lynch & Park §11.4, the module docstring of
    ``funnel_mj.modelbased.computed_torque``) of one simulation through the MuJoCo bindings'
    ``mj_inverse`` on the law's own model: i = (M̂ q̈_cmd + ĥ + F̂_c tanh(q̇*/v_s)) / gear."""
    m, d = law.model, mujoco.MjData(law.model)  # type: ignore[attr-defined]
    p = law.law_params  # type: ignore[attr-defined]
    kp, kd = p.omega**2, 2.0 * p.zeta * p.omega
    rdd = (rd - rd_prev) / dt if rd_prev is not None else np.zeros_like(rd)
    qdd = rdd + kd * (rd - qd) + kp * (r - q)
    lq, lv, mq, mv = law.lq, law.lv, law.mq, law.mv  # type: ignore[attr-defined]
    d.qpos[lq], d.qpos[mq] = q, q
    d.qvel[lv], d.qvel[mv] = qd, qd
    d.qacc[lv], d.qacc[mv] = qdd, qdd
    mujoco.mj_inverse(m, d)
    f = d.qfrc_inverse
    tau = f[mv] + np.where(mv != lv, f[lv], 0.0)
    if p.friction_feedforward:
        tau = tau + law.coulomb * np.tanh(rd / p.friction_speed)  # type: ignore[attr-defined]
    return tau / law.gear  # type: ignore[attr-defined,no-any-return]
