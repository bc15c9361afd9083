"""The arithmetic of the P-PI, PID, LQ+I and ERC laws, written once and compiled with numba.

The law classes call these kernels for their ``(nsim, n)`` batch and the compiled steps
(:mod:`.baseline_step`, :mod:`.erc_step`) call the row kernels on ``(1, n)``
views of their buffers (``s = 0``), so single runs and sweeps share one implementation. Each
kernel keeps the numpy expression's order of operations (no FMA contraction without
``fastmath``), so the numpy and compiled paths agree bit for bit. Cached on disk.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

from .funnel_kernels import guarded_gain


@njit(cache=True, inline="always")
def ppi_output(
    s: int, kp: float, ts: float, gain: Any, r_pos: Any, r_vel: Any, y_pos: Any, y_vel: Any,
    integral: Any, e_q: Any, e: Any, u: Any,
) -> bool:  # fmt: skip
    """One P-PI sample of simulation (row) ``s``: ``e_q``, ``e`` and ``u`` (see ``PPICascade``).

    ``e_q = r_pos − y_pos``, ``e = r_vel + kp·e_q − y_vel``, ``u = gain·(e + integral/ts)``.
    Returns True when every ``u`` is finite.
    """
    ok = True
    for i in range(u.shape[1]):
        eq = r_pos[s, i] - y_pos[s, i]
        ei = r_vel[s, i] + kp * eq - y_vel[s, i]
        ui = gain[i] * (ei + integral[s, i] / ts)
        e_q[s, i], e[s, i], u[s, i] = eq, ei, ui
        ok = ok and math.isfinite(ui)
    return ok


@njit(cache=True, inline="always")
def pid_output(
    s: int, kp: Any, ki: Any, kd: Any, use_kd: bool, bias: Any, r_pos: Any, r_vel: Any,
    y_pos: Any, y_vel: Any, integral: Any, e: Any, u: Any,
) -> bool:  # fmt: skip
    """One PID sample of row ``s`` (see ``PID``); gains (n,), ``bias`` (·, n).

    ``e = r_pos − y_pos``, ``u = kp·e + ki·I + bias``, and with ``use_kd``
    ``u += kd·(r_vel − y_vel)``. Returns True when every ``u`` is finite.
    """
    ok = True
    for i in range(u.shape[1]):
        ei = r_pos[s, i] - y_pos[s, i]
        ui = kp[i] * ei + ki[i] * integral[s, i] + bias[s, i]
        if use_kd:
            ui = ui + kd[i] * (r_vel[s, i] - y_vel[s, i])
        e[s, i], u[s, i] = ei, ui
        ok = ok and math.isfinite(ui)
    return ok


@njit(cache=True, inline="always")
def pid_batch(
    kp: Any, ki: Any, kd: Any, use_kd: bool, bias: Any, r_pos: Any, r_vel: Any, y_pos: Any,
    y_vel: Any, integral: Any, e: Any, u: Any,
) -> bool:  # fmt: skip
    """:func:`pid_output` for each row of ``(nsim, n)`` arrays; True when all ``u`` are finite."""
    ok = True
    for s in range(u.shape[0]):
        row_ok = pid_output(s, kp, ki, kd, use_kd, bias, r_pos, r_vel, y_pos, y_vel, integral, e, u)
        ok = ok and row_ok
    return ok


@njit(cache=True, inline="always")
def integrate(
    s: int, dt: float, anti_windup: bool, u: Any, push: Any, sat: Any, integral: Any
) -> None:
    """Forward-rectangle integral ``I += dt·push`` of row ``s``, held (conditional anti-windup)
    where the channel saturated at the previous sample and ``push·u > 0``."""
    for i in range(u.shape[1]):
        if not (anti_windup and sat[s, i] != 0 and push[s, i] * u[s, i] > 0.0):
            integral[s, i] = integral[s, i] + dt * push[s, i]


@njit(cache=True, inline="always")
def ppi_batch(
    kp: float, ts: float, gain: Any, r_pos: Any, r_vel: Any, y_pos: Any, y_vel: Any,
    integral: Any, e_q: Any, e: Any, u: Any,
) -> bool:  # fmt: skip
    """:func:`ppi_output` for each row of ``(nsim, n)`` arrays; True when all ``u`` are finite."""
    ok = True
    for s in range(u.shape[0]):
        row_ok = ppi_output(s, kp, ts, gain, r_pos, r_vel, y_pos, y_vel, integral, e_q, e, u)
        ok = ok and row_ok
    return ok


@njit(cache=True, inline="always")
def integrate_batch(
    dt: float, anti_windup: bool, u: Any, push: Any, sat: Any, integral: Any
) -> None:
    """:func:`integrate` for each row of ``(nsim, n)`` arrays."""
    for s in range(u.shape[0]):
        integrate(s, dt, anti_windup, u, push, sat, integral)


@njit(cache=True, inline="always")
def matvec(mat: Any, x: Any, s: int, out: Any) -> None:
    """``out[s] = mat·x[s]`` for ``mat`` (k, n), summed in ``_matvec``'s order."""
    for i in range(mat.shape[0]):
        acc = x[s, 0] * mat[i, 0]
        for j in range(1, mat.shape[1]):
            acc = acc + x[s, j] * mat[i, j]
        out[s, i] = acc


@njit(cache=True, inline="always")
def lqi_output(
    s: int, c: Any, n_u: Any, k_x: Any, n_x: Any, k_i: Any, x: Any, r: Any, integral: Any,
    e: Any, u_ss: Any, u: Any, push: Any, xd: Any, tmp: Any,
) -> bool:  # fmt: skip
    """One LQ+I sample of row ``s`` (see ``LQIController``); True when ``u`` is finite.

    ``e = r − C·x``, ``u_ss = N_u·r``, ``u = (u_ss − K_x·(x − N_x·r)) + K_i·z``, and
    ``push = K_i·e`` for the anti-windup test. ``xd`` (·, n) and ``tmp`` (·, ≥ max(n, m)) are
    scratch rows of the same ``s``.
    """
    m = u.shape[1]
    matvec(c, x, s, tmp)
    for i in range(m):
        e[s, i] = r[s, i] - tmp[s, i]
    matvec(n_u, r, s, u_ss)
    matvec(n_x, r, s, xd)
    for j in range(x.shape[1]):
        xd[s, j] = x[s, j] - xd[s, j]
    matvec(k_x, xd, s, u)
    matvec(k_i, integral, s, tmp)
    ok = True
    for i in range(m):
        u[s, i] = (u_ss[s, i] - u[s, i]) + tmp[s, i]
        ok = ok and math.isfinite(u[s, i])
    matvec(k_i, e, s, push)
    return ok


@njit(cache=True, inline="always")
def integrate_all(
    s: int, dt: float, anti_windup: bool, u: Any, push: Any, sat: Any, integral: Any, e: Any
) -> None:
    """``z += dt·e`` for row ``s`` unless (anti-windup) any channel saturated at the previous
    sample with ``push·u > 0`` — then all of the simulation's integrals hold."""
    hold = False
    if anti_windup:
        for i in range(u.shape[1]):
            if sat[s, i] != 0 and push[s, i] * u[s, i] > 0.0:
                hold = True
    if not hold:
        for i in range(integral.shape[1]):
            integral[s, i] = integral[s, i] + dt * e[s, i]


@njit(cache=True, inline="always")
def lqi_batch(
    c: Any, n_u: Any, k_x: Any, n_x: Any, k_i: Any, x: Any, r: Any, integral: Any,
    e: Any, u_ss: Any, u: Any, push: Any,
) -> bool:  # fmt: skip
    """:func:`lqi_output` for each row of ``(nsim, ·)`` arrays; True when all ``u`` are finite."""
    xd = np.empty(x.shape)
    tmp = np.empty((x.shape[0], max(x.shape[1], u.shape[1])))
    ok = True
    for s in range(u.shape[0]):
        row_ok = lqi_output(s, c, n_u, k_x, n_x, k_i, x, r, integral, e, u_ss, u, push, xd, tmp)
        ok = ok and row_ok
    return ok


@njit(cache=True, inline="always")
def integrate_all_batch(
    dt: float, anti_windup: bool, u: Any, push: Any, sat: Any, integral: Any, e: Any
) -> None:
    """:func:`integrate_all` for each row of ``(nsim, ·)`` arrays."""
    for s in range(u.shape[0]):
        integrate_all(s, dt, anti_windup, u, push, sat, integral, e)


@njit(cache=True, inline="always")
def erc_output(
    s: int, t_exp: Any, psi_0: Any, mu: Any, psi_d: Any, psi_d_max: Any, tc: Any, c_filt: Any,
    floor: float, alpha_max: float, pending: bool, E: Any, KU: Any, KL: Any, err: Any,
    e0: Any, filt: Any, e_star: Any, upper: Any, lower: Any, alpha: Any, psi: Any, u: Any,
) -> None:  # fmt: skip
    """One ERC sample of row ``s`` (see ``ErcController``), per channel i; the parameters
    ``t_exp`` … ``c_filt`` are (n,).

    ``E = exp(−τ/T_exp)``, ``KU``/``KL`` = κ̄(τ)/κ̲(τ), ``c_filt = 1 − exp(−dt/T_f)`` come from
    numpy (transcendentals stay there); ``pending`` takes e(0) and the filter state from ``err``
    first. Updates ``e0``/``filt``; writes e*, the tube, the gain (21), Ψ (24) and u (19).
    """
    for i in range(u.shape[1]):
        if pending:
            e0[s, i], filt[s, i] = err[s, i], err[s, i]
        x = err[s, i]
        es = e0[s, i] * E[s, i]
        es_rate = -es / t_exp[i]
        up = es + mu[i] * (1.0 + KU[s, i])
        lo = es - mu[i] * (1.0 + KL[s, i])
        e_rate = (x - filt[s, i]) / tc[i]
        filt[s, i] = filt[s, i] + (x - filt[s, i]) * c_filt[i]
        dev = x - es
        ps = psi_d[i] * dev * (e_rate - es_rate)  # (24): clip(Ψ_D·dev·dev_rate, 0, Ψ_D,max) + Ψ_0
        if ps < 0.0:
            ps = 0.0
        if ps > psi_d_max[i]:
            ps = psi_d_max[i]
        ps = ps + psi_0[i]
        half = 0.5 * (up - lo)  # the FC gain on the distance to the nearer limit
        a = guarded_gain(ps, half, abs(x - 0.5 * (up + lo)), floor, alpha_max)
        e_star[s, i], upper[s, i], lower[s, i] = es, up, lo
        alpha[s, i], psi[s, i], u[s, i] = a, ps, a * dev


@njit(cache=True, inline="always")
def erc_batch(
    t_exp: Any, psi_0: Any, mu: Any, psi_d: Any, psi_d_max: Any, tc: Any, c_filt: Any,
    floor: float, alpha_max: float, pending: bool, E: Any, KU: Any, KL: Any, err: Any,
    e0: Any, filt: Any, e_star: Any, upper: Any, lower: Any, alpha: Any, psi: Any, u: Any,
) -> None:  # fmt: skip
    """:func:`erc_output` for each row of ``(nsim, n)`` arrays."""
    for s in range(u.shape[0]):
        erc_output(
            s, t_exp, psi_0, mu, psi_d, psi_d_max, tc, c_filt, floor, alpha_max, pending, E,
            KU, KL, err, e0, filt, e_star, upper, lower, alpha, psi, u,
        )  # fmt: skip
