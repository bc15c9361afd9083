"""What the benchmark modules share: verdicts, the bare step, the closed-loop step, the scipy peer.

:mod:`funnel_mj.bench.command` imports each part (:mod:`~funnel_mj.bench.scenarios`,
:mod:`~funnel_mj.bench.mujoco_peer`, :mod:`~funnel_mj.bench.recording`,
:mod:`~funnel_mj.bench.sweep`) when it runs; the parts share this module, never each other.
"""

from __future__ import annotations

import math
import time
from typing import Any

import mujoco
import numpy as np
from scipy.integrate import solve_ivp

from ..plants.two_mass import FRICTION_SHARPNESS
from ..runner.simulation import EngineLaw, simulate
from ..scenario import FunnelCfg, Scenario, StepsCfg, TwoMassPlantCfg
from ..scenario.factory import build

_PEER = ("sensors={}", "controller.anti_windup=false")  # what the scipy ODE peer leaves out


def verdict(out: dict[str, Any], name: str, value: float, op: str, target: float) -> str:
    """Record whether ``value op target`` holds in ``out["verdicts"]``; returns met/MISSED."""
    met = value <= target if op == "<=" else value >= target
    out.setdefault("verdicts", {})[name] = {"target": f"{op} {target:g}", "met": bool(met)}
    return "met" if met else "MISSED"


def bare_step_time(sc: Scenario, n: int = 4000) -> float:
    """Seconds per bare ``mj_step`` of the scenario's model (holding the initial currents)."""
    s = build(sc)
    plant = s.plant
    q0 = s.reference.evaluate(0.0)[0]
    plant.rest_state(q0)
    m, d = plant.model, plant.data
    t0 = time.perf_counter()
    for _ in range(n):
        mujoco.mj_step(m, d)
    return (time.perf_counter() - t0) / n


def closed_loop_step_time(sc: Scenario, *, engine_law: EngineLaw = "compiled") -> float:
    """Seconds per physics step of :func:`simulate` (setup excluded, buffering on), with the
    compiled law or its Python class called from the loop (``engine_law``)."""
    setup = build(sc)
    r = simulate(sc, progress=False, setup=setup, engine_law=engine_law)
    return r.wall_time_s / setup.n_steps


def scipy_two_mass_fc(sc: Scenario) -> tuple[float, np.ndarray, np.ndarray]:
    """The two-mass FC+PI closed loop integrated by scipy; returns (wall s, t, Ω_A(t))."""
    p, c, ref = sc.plant, sc.controller, sc.reference
    assert isinstance(p, TwoMassPlantCfg) and isinstance(c, FunnelCfg)
    assert isinstance(ref, StepsCfg) and c.aux.k is not None and c.t_i_s is not None
    k1, k2, k3 = c.aux.k[0], c.aux.k[1], c.aux.k[2]
    b = c.boundary
    f_inf, t_e, factor = float(b.f_inf or 0), float(b.t_e_s or 1), float(b.f0_factor or 2)
    psi = float(c.psi if not isinstance(c.psi, list) else c.psi[0])
    amax = c.alpha_max or math.inf
    umax = p.torque_limit_nm or math.inf
    gr, a_bl = p.gr, p.a_bl
    steps = sorted(p.load_torque)

    def load(t: float) -> float:
        return sum(v for (ts, v) in steps if t >= ts) if steps else 0.0

    def rhs(t: float, x: np.ndarray, t0: float, f0: float, r: float) -> np.ndarray:
        w_m, dphi, w_a, integ = x
        e = (k1 * gr + k3) * r - (k1 * w_m + k2 * dphi + k3 * w_a)
        f = (f0 - f_inf) * math.exp(-(t - t0) / t_e) + f_inf
        alpha = min(psi / max(f - abs(e), 1e-3 * f), amax)
        u = alpha * e
        m_m = u + integ / c.t_i_s - c.active_damping * (w_m / gr - w_a)
        m_m = max(-umax, min(umax, m_m))
        bl = dphi - a_bl if dphi >= a_bl else (dphi + a_bl if dphi <= -a_bl else 0.0)
        rate = w_m / gr - w_a
        shaft = p.c * bl + (p.d * rate if abs(dphi) >= a_bl else 0.0)
        nf = p.m_nf * w_a + math.atan(FRICTION_SHARPNESS * w_a) * p.m_nf0
        return np.array(
            [
                (m_m - shaft / gr) / p.theta_m,
                rate,
                (shaft - load(t) - nf) / p.theta_a,
                u,
            ]
        )

    bounds = [*ref.times_s, sc.timing.duration_s]
    x = np.zeros(4)
    ts, ys = [], []
    t_wall = time.perf_counter()
    for i, r in enumerate(ref.values):
        t0, t1 = bounds[i], bounds[i + 1]
        e0 = (k1 * gr + k3) * r - (k1 * x[0] + k2 * x[1] + k3 * x[2])
        f0 = factor * abs(e0) + f_inf
        sol = solve_ivp(
            rhs, (t0, t1), x, method="LSODA", rtol=1e-6, atol=1e-8, args=(t0, f0, r),
            dense_output=True,
        )  # fmt: skip
        x = sol.y[:, -1]
        grid = np.arange(t0, t1, 5e-4)
        ts.append(grid)
        ys.append(sol.sol(grid)[2])
    wall = time.perf_counter() - t_wall
    return wall, np.concatenate(ts), np.concatenate(ys)
