"""The sampled-data funnel controller's sampling-time bound τ* for an arm (model knowledge).

Model-based, for the bound only: the high-frequency gain Γ (from MuJoCo's mass matrix) and the
drift (``qacc_smooth`` plus worst-case Coulomb friction) on the reference path, the drift scaled
by ``bound_margin`` for the rest of the reachable set. τ* is therefore an **estimate** of the
certified bound, labelled so in ``summary.json`` (``docs/funnel_family.md``).
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from ..controllers.boundaries import ExponentialBoundary
from ..controllers.sampled import PlantBounds, SampledFunnelLaw, sampling_time_bound
from ..engine.setup import Setup
from ..errors import FunnelMjError
from ..plants.arm import ArmPlant


def _path_constants(setup: Setup, n_samples: int = 201) -> dict[str, Any]:
    plant = setup.plant
    assert isinstance(plant, ArmPlant)
    m = plant.model
    d = mujoco.MjData(m)
    mv = plant.motor_vadr
    fric = m.dof_frictionloss.copy()
    t_end = setup.n_steps * setup.dt
    drift, gam, yref_dd = [], [], []
    for t in np.linspace(0.0, t_end, n_samples):
        q, qd, qdd = (np.asarray(x, dtype=np.float64) for x in setup.reference.evaluate(float(t)))
        mujoco.mj_resetData(m, d)
        d.qpos[plant.link_qadr] = q
        d.qpos[plant.motor_qadr] = q
        mujoco.mj_forward(m, d)
        tau = d.qfrc_bias[plant.link_vadr].copy()
        for k in np.nonzero(plant.elastic)[0]:
            d.qpos[plant.motor_qadr[k]] = q[k] + tau[k] / plant.stiffness[k]
        d.qvel[plant.link_vadr] = qd
        d.qvel[plant.motor_vadr] = qd
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        full = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, full)
        minv = np.linalg.inv(full)
        coulomb = np.abs(minv[mv]) @ fric
        drift.append(np.abs(d.qacc_smooth[mv]) + coulomb)
        gam.append(minv[np.ix_(mv, mv)] * plant.gear[None, :])
        yref_dd.append(qdd)
    return {"drift": np.array(drift), "gamma": np.array(gam), "yref_dd": np.array(yref_dd)}


def sampled_report(setup: Setup, bound_margin: float, control_every: int) -> dict[str, Any]:
    """τ*, the certified β and the constants for a ``funnel_sampled`` arm run (summary.json).

    ``bound_margin``: ``controller.bound_margin`` (the factor on the drift); ``control_every``:
    physics steps per control sample.

    Raises:
        FunnelMjError: not a sampled-data arm scenario, or a relative degree the bound lacks.
    """
    law = setup.law
    if not isinstance(law, SampledFunnelLaw):
        raise FunnelMjError("sampled_report: the scenario's controller is not funnel_sampled")
    c = law.params
    if not isinstance(setup.plant, ArmPlant) or c.relative_degree != 2:
        raise FunnelMjError("sampled_report: the bound is implemented for arms with r = 2")
    b = law.boundary
    assert isinstance(b, ExponentialBoundary)
    f0, f_inf, t_e = (float(np.max(getattr(b, k))) for k in ("f0", "f_inf", "t_e"))
    T = c.time_unit_s
    phi_sup, phi_inf = 1.0 / float(np.min(b.f_inf)), 1.0 / f0
    L = (f0 - f_inf) / (t_e * f0) * T  # sup φ̇/φ, per time unit
    k = _path_constants(setup)
    plant = setup.plant
    norms0 = law.initial_norms  # measured at the run's first sample, not a model quantity
    if norms0 is None:
        raise FunnelMjError("sampled_report: the law has not run yet (no initial sample)")
    limit = plant.current_limit if isinstance(plant, ArmPlant) else None
    u_bar = np.full(plant.n_channels, law.beta / law.lam)
    if limit is not None:
        u_bar = np.minimum(u_bar, limit)
    margin, T2 = bound_margin, T * T
    per_axis: list[dict[str, float]] = []
    if c.mode == "mimo":
        gam = k["gamma"]
        g_min = min(float(np.linalg.eigvalsh(0.5 * (g + g.T)).min()) for g in gam)
        g_max = max(float(np.linalg.norm(g, 2)) for g in gam)
        f_max = margin * float(np.linalg.norm(k["drift"], axis=1).max())
        yr = float(np.linalg.norm(k["yref_dd"], axis=1).max())
        pb = PlantBounds(T2 * f_max, T2 * g_min, T2 * g_max, T2 * yr)
        e0 = [float(n[0, 0]) for n in norms0]
        res = sampling_time_bound(2, law.lam, phi_sup, phi_inf, L, e0, pb)
        consts: dict[str, Any] = {"f_max_rad_s2": f_max, "g_min_rad_s2_a": g_min}
        consts["g_max_rad_s2_a"] = g_max
        consts["yref_dd_max_rad_s2"] = yr
        tau, beta = T * res["tau_star"], res["beta"]
    else:
        taus, betas = [], []
        for i in range(plant.n_channels):
            gam = k["gamma"]
            off = np.abs(gam[:, i, :]).copy()
            off[:, i] = 0.0
            g_i = gam[:, i, i]
            f_i = margin * float((k["drift"][:, i] + off @ u_bar).max())
            yr = float(np.abs(k["yref_dd"][:, i]).max())
            pb = PlantBounds(T2 * f_i, T2 * float(g_i.min()), T2 * float(g_i.max()), T2 * yr)
            e0 = [float(n[0, i]) for n in norms0]
            res = sampling_time_bound(2, law.lam, phi_sup, phi_inf, L, e0, pb)
            taus.append(T * res["tau_star"])
            betas.append(res["beta"])
            per_axis.append(
                {"f_max_rad_s2": f_i, "g_min_rad_s2_a": float(g_i.min())}
                | {"g_max_rad_s2_a": float(g_i.max())}
                | {"tau_star_s": taus[-1], "beta_certified_a": res["beta"]}
            )
        tau, beta = min(taus), max(betas)
        consts = {"per_axis": per_axis}
    out: dict[str, Any] = {
        "tau_star_s": tau,
        "control_period_s": setup.control_dt,
        "control_every": control_every,
        "lam": law.lam,
        "beta_a": law.beta,
        "u_max_a": law.beta / law.lam,
        "beta_certified_a": beta,
        "bound_margin": margin,
        "model_based_constants": True,
        "constants_note": (
            "f, g from MuJoCo's mass matrix on the reference path, drift x bound_margin: an "
            "estimate of the plant-class constants, used only for tau*; the law uses no model"
        ),
        "constants": consts,
    }
    warnings = []
    if setup.control_dt > tau:
        warnings.append(
            f"control period {setup.control_dt:.6g} s exceeds the computed tau* = {tau:.3g} s: "
            "the sampling-time guarantee does not apply"
        )
    if law.beta < beta:
        warnings.append(
            f"beta_a = {law.beta:.6g} A is below the certified beta = {beta:.3g} A: "
            "the guarantee does not apply"
        )
    out["warnings"] = warnings
    return out
