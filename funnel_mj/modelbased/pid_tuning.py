"""PID gains computed by the law itself: from the nominal model, or from a relay trial on the plant.

Both give a per-axis PID on the motor angle in link units: :func:`nominal_gains` (independent-joint
control, Spong et al. ch. 8, on the inertia the motor sees at the start pose, bandwidth below the
first elastic mode and the sampling limit) and :func:`relay_experiment` with :func:`relay_gains`
(Åström–Hägglund relay, Tyreus–Luyben settings). Formulas: ``docs/results/benchmark.md``.
"""

from __future__ import annotations

import math
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import FunnelMjError
from ..plants.arm import ArmPlant

FloatArray = NDArray[np.float64]


def nominal_gains(
    nominal: ArmPlant,
    q0: FloatArray,
    control_dt: float,
    bandwidth_fraction: float,
    zeta: float,
    integral_fraction: float,
    samples_per_period: float,
) -> tuple[dict[str, FloatArray], dict[str, Any]]:
    """Independent-joint PID gains of the ``nominal`` arm at link angles ``q0`` [rad].

    Returns:
        ``{"kp", "ki", "kd"}`` per axis and the report for ``summary.json`` (inertias, modes).
    """
    m, d = nominal.model, nominal.data
    nominal.rest_state(q0)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    n = nominal.n_channels
    j_m = full[nominal.motor_vadr, nominal.motor_vadr]
    j_l = full[nominal.link_vadr, nominal.link_vadr]
    elastic = nominal.elastic
    inertia = np.where(elastic, j_m + j_l, j_m)  # rigid axis: motor DOF = link DOF
    mode = np.full(n, math.nan)
    c = nominal.stiffness
    mode[elastic] = np.sqrt(c[elastic] * (j_m + j_l)[elastic] / (j_m * j_l)[elastic])
    cap = 2.0 * math.pi / (samples_per_period * control_dt)
    omega = np.where(elastic, np.minimum(bandwidth_fraction * np.nan_to_num(mode), cap), cap)
    k_t = np.abs(nominal.gear)
    damping = m.dof_damping[nominal.motor_vadr]
    kp = inertia * omega**2 / k_t
    kd = np.maximum(2.0 * zeta * inertia * omega - damping, 0.0) / k_t
    ki = kp * integral_fraction * omega
    gains = {"kp": kp, "ki": ki, "kd": kd}
    report = {
        "rule": "independent joint (Spong et al., ch. 8): K_P = J wn^2/k_t, "
        "K_D = (2 zeta J wn - B)/k_t, K_I = K_P f_I wn",
        "inertia_kg_m2": inertia.tolist(),
        "elastic_mode_rad_s": [None if math.isnan(x) else float(x) for x in mode],
        "omega_n_rad_s": omega.tolist(),
        "sampling_cap_rad_s": cap,
        "torque_per_ampere_nm": k_t.tolist(),
        "motor_damping_nm_s": damping.tolist(),
    }
    return gains, report | {k: v.tolist() for k, v in gains.items()}


def relay_experiment(
    plant: ArmPlant,
    q0: FloatArray,
    control_every: int,
    amplitude: FloatArray,
    hysteresis: float,
    duration_s: float,
) -> dict[str, Any]:
    """Run the relay on a copy of ``plant``'s state (its own ``MjData``) from rest at ``q0``.

    Returns:
        Per axis ``amplitude_rad`` a, ``period_s`` T_u, ``ultimate_gain_a_rad`` K_u, the relay
        ``d_a``, ``phase_lag_deg`` arcsin(ε/a) of the measured point; ``duration_s`` and
        ``peak_current_a`` of the experiment.
    """
    m = plant.model
    trial = ArmPlant(m, plant.current_limit, data=mujoco.MjData(m))
    hold = trial.rest_state(q0)
    d = trial.data
    theta0 = d.qpos[trial.motor_qadr].copy()
    dt = float(m.opt.timestep)
    n_steps = max(1, math.floor(duration_s / dt + 1e-9))
    n = trial.n_channels
    errors = np.empty((n_steps, n))
    state = np.ones(n)
    switches: list[list[int]] = [[] for _ in range(n)]
    peak = 0.0
    for k in range(n_steps):
        e = theta0 - d.qpos[trial.motor_qadr]
        errors[k] = e
        if k % control_every == 0:
            new = np.where(e > hysteresis, 1.0, np.where(e < -hysteresis, -1.0, state))
            for up in np.nonzero((new > 0) & (state < 0))[0].tolist():
                switches[up].append(k)
            state = new
            trial.actuate(hold + amplitude * state)
            peak = max(peak, float(np.max(np.abs(trial.applied()))))
        mujoco.mj_step(m, d)
    if not np.all(np.isfinite(errors)):
        raise FunnelMjError("controller.kind = 'pid_relay': the relay experiment diverged")
    half = n_steps // 2
    a, period = np.empty(n), np.empty(n)
    for j in range(n):
        late = [k for k in switches[j] if k >= half]
        if len(late) < 3:
            raise FunnelMjError(
                f"controller.duration_s = {duration_s!r}: axis {j + 1} made {len(late)} relay "
                "cycles in the experiment's second half; it needs 3 (raise duration_s or "
                "relay_fraction)"
            )
        period[j] = (late[-1] - late[0]) * dt / (len(late) - 1)
        seg = errors[late[0] : late[-1], j]
        a[j] = 0.5 * (float(np.max(seg)) - float(np.min(seg)))
    k_u = 4.0 * amplitude / (math.pi * a)
    return {
        "duration_s": n_steps * dt,
        "peak_current_a": peak,
        "d_a": amplitude.tolist(),
        "hysteresis_rad": hysteresis,
        "amplitude_rad": a.tolist(),
        "period_s": period.tolist(),
        "ultimate_gain_a_rad": k_u.tolist(),
        "phase_lag_deg": np.degrees(np.arcsin(np.minimum(1.0, hysteresis / a))).tolist(),
    }


def relay_gains(experiment: dict[str, Any]) -> dict[str, FloatArray]:
    """Tyreus–Luyben PID gains from a relay experiment: ``{"kp", "ki", "kd"}`` per axis."""
    k_u = np.asarray(experiment["ultimate_gain_a_rad"], np.float64)
    t_u = np.asarray(experiment["period_s"], np.float64)
    k_c, t_i, t_d = k_u / 2.2, 2.2 * t_u, t_u / 6.3
    return {"kp": k_c, "ki": k_c / t_i, "kd": k_c * t_d}
