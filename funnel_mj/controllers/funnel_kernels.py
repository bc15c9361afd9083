"""The arithmetic of the funnel controller, PI extension, auxiliary outputs and active damping.

Written once and compiled with numba, like :mod:`funnel_mj.controllers.kernels`: row kernels work on
row ``s`` of ``(nsim, ·)`` arrays and the ``*_batch`` kernels loop over the rows; the law classes
call the batch kernels, the compiled loop the row kernels. Sums follow numpy's pairwise order, so
both paths agree bit for bit. No transcendental is evaluated here: ∂F(τ) comes in as data.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import njit

# Row kernels take few arrays: with many, numba's reference-count pruning gives up and every
# inlined call pays atomic increments per row.


@njit(cache=True, inline="always")
def row_sum(v: Any, s: int, n: int) -> float:
    """``v[s, :n].sum()`` in numpy's pairwise order for n <= 128: sequential below 8, else 8
    accumulators, combined pairwise."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += v[s, i]
        return res
    r0, r1, r2, r3 = v[s, 0], v[s, 1], v[s, 2], v[s, 3]
    r4, r5, r6, r7 = v[s, 4], v[s, 5], v[s, 6], v[s, 7]
    i = 8
    while i < n - n % 8:
        r0 += v[s, i]
        r1 += v[s, i + 1]
        r2 += v[s, i + 2]
        r3 += v[s, i + 3]
        r4 += v[s, i + 4]
        r5 += v[s, i + 5]
        r6 += v[s, i + 6]
        r7 += v[s, i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += v[s, i]
        i += 1
    return res


@njit(cache=True, inline="always")
def guarded_gain(psi: float, f: float, norm: float, floor: float, alpha_max: float) -> float:
    """Gain (7) with the discrete-time guard: ``min(Ψ / max(∂F − ‖e‖, floor·∂F), α_max)``;
    0 where ∂F is infinite (FC, and ERC on the distance to the nearer tube limit); α_max where
    ∂F is 0 (IEEE Ψ/0: an ERC tube of half-width μ around an |e*| so large that float64 loses μ)."""
    if not math.isfinite(f):
        return 0.0
    dist = f - norm
    low = floor * f
    if low > dist:
        dist = low
    a = psi / dist if dist > 0.0 else math.inf
    if a > alpha_max:
        a = alpha_max
    return a


@njit(cache=True, inline="always")
def fc_norm(s: int, mimo: bool, err: Any, prod: Any, nrm: Any) -> bool:
    """‖e‖ of row ``s``: Euclidean into ``nrm[s, 0]`` (MIMO), else ``|e_i|`` into ``nrm[s, i]``.

    ``prod`` is a scratch row of e's width. Returns False when e is not finite.
    """
    n = err.shape[1]
    ok = True
    for i in range(n):
        ok = ok and math.isfinite(err[s, i])
    if mimo:
        for i in range(n):
            prod[s, i] = err[s, i] * err[s, i]
        nrm[s, 0] = math.sqrt(row_sum(prod, s, n))
    else:
        for i in range(n):
            nrm[s, i] = abs(err[s, i])
    return ok


@njit(cache=True, inline="always")
def restart_f0(s: int, factor: float, nrm: Any, f_inf: Any, f0: Any) -> None:
    """∂F0 re-chosen at a restart: ``max(factor·‖e‖ + ∂F∞, ∂F∞)`` per gain of row ``s``."""
    for k in range(nrm.shape[1]):
        v = factor * nrm[s, k] + f_inf[s, k]
        f0[s, k] = v if v >= f_inf[s, k] else f_inf[s, k]


@njit(cache=True, inline="always")
def fc_output(
    s: int, mimo: bool, psi: Any, floor: float, alpha_max: float, f: Any, nrm: Any, err: Any,
    alpha: Any, u: Any,
) -> None:  # fmt: skip
    """The FC sample of row ``s`` on boundary ``f`` (·, g): the guarded gain α
    (:func:`guarded_gain`, ``psi`` (g,)) and ``u = α·e`` (5)."""
    for k in range(nrm.shape[1]):
        alpha[s, k] = guarded_gain(psi[k], f[s, k], nrm[s, k], floor, alpha_max)
    for i in range(err.shape[1]):
        u[s, i] = alpha[s, 0 if mimo else i] * err[s, i]


@njit(cache=True, inline="always")
def pi_output(
    s: int, dt: float, anti_windup: bool, t_i: Any, u: Any, sat: Any, integral: Any, out: Any
) -> None:
    """PI extension of row ``s``: ``I ← I + dt·u``, ``u' = u + I/T_I`` (backward Euler). With
    anti-windup a channel that saturated at the previous sample holds its integral while the
    increment has the sign of the output it would continue (``sign(du) == sign(u + I/T_I)``)."""
    for i in range(u.shape[1]):
        ui = u[s, i]
        du = dt * ui
        if anti_windup and sat[s, i] != 0:
            prev = ui + integral[s, i] / t_i[i]
            if np.sign(du) == np.sign(prev):
                du = 0.0
        integral[s, i] = integral[s, i] + du
        out[s, i] = ui + integral[s, i] / t_i[i]


@njit(cache=True, inline="always")
def robot_aux_error(
    s: int, k_p: Any, k_d: Any, r_pos: Any, r_vel: Any, y_pos: Any, y_vel: Any, prod: Any,
    e: Any,
) -> None:  # fmt: skip
    """Robot auxiliary error (13) of row ``s``: ``e = K_P (q* − q) + K_D (q̇* − q̇)``, each
    product row summed pairwise (``prod`` is a scratch row of width n)."""
    n = e.shape[1]
    for i in range(n):
        a = 0.0
        for part in range(2):  # one row_sum site: it is inlined, and compiling it costs
            if part == 0:
                for j in range(n):
                    prod[s, j] = (r_pos[s, j] - y_pos[s, j]) * k_p[i, j]
            else:
                for j in range(n):
                    prod[s, j] = (r_vel[s, j] - y_vel[s, j]) * k_d[i, j]
            v = row_sum(prod, s, n)
            a = v if part == 0 else a + v
        e[s, i] = a


@njit(cache=True, inline="always")
def two_mass_aux_error(
    s: int, k1: float, k2: float, k3: float, c_ref: float, omega_m: Any, twist: Any,
    omega_a: Any, r: Any, e: Any,
) -> None:  # fmt: skip
    """Two-mass auxiliary error (32) of row ``s``: ``c_ref·Ω_A* − (k1·Ω_M + k2·Δφ + k3·Ω_A)``
    with ``c_ref = k1·gr + k3``."""
    for i in range(e.shape[1]):
        out = k1 * omega_m[s, i] + k2 * twist[s, i] + k3 * omega_a[s, i]
        e[s, i] = c_ref * r[s, i] - out


@njit(cache=True, inline="always")
def active_damping(s: int, k_d: float, gr: float, omega_m: Any, omega_a: Any, u_d: Any) -> None:
    """Active damping (28) of row ``s``: ``u_D = −k_D·(Ω_M/gr − Ω_A)``."""
    for i in range(u_d.shape[1]):
        u_d[s, i] = -k_d * (omega_m[s, i] / gr - omega_a[s, i])


# --- the rows of a batch (the classes' entry points) ------------------------------------------
@njit(cache=True)
def gain_flat(psi: Any, f: Any, norm: Any, floor: float, alpha_max: float, out: Any) -> None:
    """:func:`guarded_gain` element-wise over equally long 1-d arrays."""
    for i in range(out.shape[0]):
        out[i] = guarded_gain(psi[i], f[i], norm[i], floor, alpha_max)


@njit(cache=True)
def fc_norm_batch(mimo: bool, err: Any, nrm: Any) -> bool:
    """:func:`fc_norm` for each row; False when some error is not finite."""
    prod = np.empty(err.shape)
    ok = True
    for s in range(err.shape[0]):
        row_ok = fc_norm(s, mimo, err, prod, nrm)
        ok = ok and row_ok
    return ok


@njit(cache=True)
def restart_f0_batch(factor: float, nrm: Any, f_inf: Any, f0: Any) -> None:
    """:func:`restart_f0` for each row."""
    for s in range(nrm.shape[0]):
        restart_f0(s, factor, nrm, f_inf, f0)


@njit(cache=True)
def fc_output_batch(
    mimo: bool, psi: Any, floor: float, alpha_max: float, f: Any, nrm: Any, err: Any,
    alpha: Any, u: Any,
) -> None:  # fmt: skip
    """:func:`fc_output` for each row."""
    for s in range(err.shape[0]):
        fc_output(s, mimo, psi, floor, alpha_max, f, nrm, err, alpha, u)


@njit(cache=True)
def pi_batch(
    dt: float, anti_windup: bool, t_i: Any, u: Any, sat: Any, integral: Any, out: Any
) -> None:
    """:func:`pi_output` for each row."""
    for s in range(u.shape[0]):
        pi_output(s, dt, anti_windup, t_i, u, sat, integral, out)


@njit(cache=True)
def robot_aux_batch(
    k_p: Any, k_d: Any, r_pos: Any, r_vel: Any, y_pos: Any, y_vel: Any, e: Any
) -> None:
    """:func:`robot_aux_error` for each row."""
    prod = np.empty(e.shape)
    for s in range(e.shape[0]):
        robot_aux_error(s, k_p, k_d, r_pos, r_vel, y_pos, y_vel, prod, e)


@njit(cache=True)
def two_mass_aux_batch(
    k1: float, k2: float, k3: float, c_ref: float, omega_m: Any, twist: Any, omega_a: Any,
    r: Any, e: Any,
) -> None:  # fmt: skip
    """:func:`two_mass_aux_error` for each row."""
    for s in range(e.shape[0]):
        two_mass_aux_error(s, k1, k2, k3, c_ref, omega_m, twist, omega_a, r, e)


@njit(cache=True)
def active_damping_batch(k_d: float, gr: float, omega_m: Any, omega_a: Any, u_d: Any) -> None:
    """:func:`active_damping` for each row."""
    for s in range(u_d.shape[0]):
        active_damping(s, k_d, gr, omega_m, omega_a, u_d)
