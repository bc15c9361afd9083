"""The ERC samples of the compiled loop (arm, two-mass): the law's own kernel, our buffers.

The arithmetic is :func:`funnel_mj.controllers.kernels.erc_output`, which
:class:`~funnel_mj.controllers.erc.ErcController` calls too; the exponentials (``exp(−τ/T_exp)``
and the tube's κ̄(τ), κ̲(τ)) are tables that :mod:`funnel_mj.engine._prep` evaluates with numpy, as
the class does per sample.
"""

from __future__ import annotations

import math
from typing import Any

from numba import njit

from ..controllers.kernels import erc_output
from ._kernels import (
    H_E0,
    H_EE,
    H_EKL,
    H_EKU,
    H_ERCP,
    H_FILT,
    H_N,
    H_RST,
    H_SC,
    H_SCR,
    O_BL,
    O_BU,
    O_EREF,
    O_FE,
    O_GAIN,
    O_PSI,
    O_UF,
    S_AMAX,
    S_FLOOR,
    _arm_actuate,
    _arm_aux,
    _arm_measure,
    _pi,
    _row,
)  # fmt: skip
from ._servo import _servo_aux, _servo_command


@njit(cache=True)
def _arm_erc_sample(row: int, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any) -> int:
    """One ERC (+ PI) sample of the arm: measure, aux output, ERC, PI, actuate, traces.

    Returns 3 when the error is not finite (the class's own check).
    """
    _arm_measure(row, qpos, qvel, W, L)
    _arm_aux(row, W, L)
    if _erc_core(row, W, L, T):
        return 3
    _arm_actuate(row, L[H_SCR] + 8 * L[H_N], qpos, ctrl, W, L, T)
    return 0


@njit(cache=True)
def _servo_erc_sample(
    k: int, row: int, qpos: Any, qvel: Any, ctrl: Any, W: Any, L: Any, T: Any
) -> int:
    """One ERC (+ PI, + active damping) sample of the two-mass servo; 3: error not finite."""
    _servo_aux(row, qpos, qvel, W, L)
    if _erc_core(row, W, L, T):
        return 3
    _servo_command(k, row, qpos, qvel, ctrl, W, L, T)
    return 0


@njit(cache=True)
def _erc_core(row: int, W: Any, L: Any, T: Any) -> bool:
    """ERC + PI on the error in scratch block 2 (PI output: block 8); True if e not finite."""
    n, scr, sc, P = L[H_N], L[H_SCR], L[H_SC], L[H_ERCP]
    e, es, up, lo = scr + 2 * n, scr + 3 * n, scr + 4 * n, scr + 5 * n
    al, u, ps = scr + 6 * n, scr + 7 * n, scr + 9 * n
    for i in range(n):
        if not math.isfinite(W[e + i]):
            return True
    r = row * n
    e0, fl, E, KU, KL = L[H_E0], L[H_FILT], L[H_EE] + r, L[H_EKU] + r, L[H_EKL] + r
    erc_output(
        0, W[P : P + n], W[P + n : P + 2 * n], W[P + 2 * n : P + 3 * n],
        W[P + 3 * n : P + 4 * n], W[P + 4 * n : P + 5 * n], W[P + 5 * n : P + 6 * n],
        W[P + 6 * n : P + 7 * n], W[sc + S_FLOOR], W[sc + S_AMAX], W[L[H_RST] + row] > 0.0,
        _row(W, E, n), _row(W, KU, n), _row(W, KL, n), _row(W, e, n), _row(W, e0, n),
        _row(W, fl, n), _row(W, es, n), _row(W, up, n), _row(W, lo, n), _row(W, al, n),
        _row(W, ps, n), _row(W, u, n),
    )  # fmt: skip
    for i in range(n):
        o = r + i
        T[L[O_FE] + o], T[L[O_BU] + o], T[L[O_BL] + o] = W[e + i], W[up + i], W[lo + i]
        T[L[O_EREF] + o], T[L[O_GAIN] + o] = W[es + i], W[al + i]
        T[L[O_PSI] + o], T[L[O_UF] + o] = W[ps + i], W[u + i]
    _pi(W, L, T, row)
    return False
