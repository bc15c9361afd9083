"""ERC's parameters and state into the compiled loop's buffers and back.

:mod:`funnel_mj.engine._prep` calls the ``put`` functions while it lays out ``W``/``L``;
:func:`leave_law` leaves the law, after the run, as its class would have left it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..controllers import FunnelLaw, RobotAuxOutput
from ..controllers.compiled_law import CompiledLaw
from ..controllers.erc import ErcController
from ..controllers.funnel import ViolationLog
from ..controllers.rules import restarts_done, tube_margin
from ..errors import FunnelMjError
from ._kernels import (
    H_AW,
    H_DAMP,
    H_E0,
    H_EE,
    H_EKL,
    H_EKU,
    H_ERCP,
    H_FILT,
    H_INT,
    H_KD,
    H_KP,
    H_LAW,
    H_PI,
    H_RST,
    H_SCR,
    H_TI,
    LAW_ERC,
    S_AMAX,
    S_DTC,
    S_FLOOR,
    FloatArray,
    IntArray,
)  # fmt: skip
from ._user import user_state

if TYPE_CHECKING:
    from ._prep import _Arena
    from .traces import Traces


def put_pi(a: _Arena, sc: FloatArray, law: FunnelLaw) -> None:
    n = law.n_channels
    a.head[[H_PI, H_AW]] = law.pi is not None, law.pi is not None and law.pi.params.anti_windup
    a.put_f(H_TI, law.pi._t_i if law.pi is not None else np.ones(n))
    a.put_f(H_INT, law.pi.integral[0] if law.pi is not None else np.zeros(n))
    sc[S_DTC] = law.pi.dt if law.pi is not None else 0.0


def put_erc(a: _Arena, sc: FloatArray, law: FunnelLaw, t: FloatArray) -> None:
    """ERC + PI: parameters, state, and the tables of exp(-tau/T_exp), kappa(tau)."""
    core, aux = law.core, law.aux
    assert isinstance(core, ErcController)
    a.head[[H_LAW, H_DAMP]] = LAW_ERC, law.damping is not None
    put_pi(a, sc, law)
    sc[[S_FLOOR, S_AMAX]] = core.params.floor_fraction, core.params.alpha_max
    a.put_f(H_ERCP, np.concatenate(core.channel_params()))
    a.put_f(H_E0, core.e0[0])
    a.put_f(H_FILT, core._filt[0])
    rt = law.restart_times  # the restarts FunnelLaw.step makes, and the t_start they set
    count = restarts_done(rt, t)
    t_start = np.where(count > 0, np.append(rt, 0.0)[count - 1], float(core.t_start[0, 0]))
    tau = (t - t_start)[:, None]
    shape = (t.size, law.n_channels)
    a.put_f(H_EE, np.broadcast_to(np.exp(-tau / core._t_exp), shape))
    ku, kl = (np.broadcast_to(d.value(tau), shape) for d in core.decays())
    a.put_f(H_EKU, ku)
    a.put_f(H_EKL, kl)
    pending = count > np.concatenate([[law._next_restart], count[:-1]])
    pending[0] |= core._pending  # e(0) is taken at the first sample after reset or restart
    a.put_f(H_RST, pending)
    if isinstance(aux, RobotAuxOutput):
        a.put_f(H_KP, aux.k_p)
        a.put_f(H_KD, aux.k_d)


def violations(tr: Traces) -> ViolationLog:
    """ERC's tube violations, recomputed from the traces with the controller's own margin
    (the distance to the nearer tube limit)."""
    e = tr["funnel/error"]
    margin = tube_margin(e, tr["funnel/boundary_upper"], tr["funnel/boundary_lower"])
    return ViolationLog.from_margins(tr.time, margin)


def leave_law(law: Any, step: CompiledLaw | None, tr: Traces, W: FloatArray, L: IntArray) -> None:
    """Leave the law as its class would be after the run: violations, integrals, restarts.
    ``step``: the compiled-protocol law the run called (the law or its twin), or None (ERC)."""
    if step is not None:
        step.state = user_state(step, W, L)[0]
        step.leave(tr)
        return
    core, n = law.core, law.n_channels
    assert isinstance(core, ErcController)
    core.violations = violations(tr)
    if law.pi is not None:
        law.pi.integral = W[L[H_INT] : L[H_INT] + n][None].copy()
    count = int(restarts_done(law.restart_times, tr.time[-1]))
    law._next_restart = count
    if count:
        core.t_start[:] = float(law.restart_times[count - 1])
    core.e0 = W[L[H_E0] : L[H_E0] + n][None].copy()
    core._filt = W[L[H_FILT] : L[H_FILT] + n][None].copy()
    core._pending = False


def raise_not_finite(
    law: Any, step: CompiledLaw | None, t: float, W: FloatArray, L: IntArray
) -> None:
    """Raise the law's own error for the sample the compiled loop stopped at (not finite, or a
    compiled step's nonzero code)."""
    nc, scr = law.n_channels, L[H_SCR]
    if step is not None:
        step.state, code = user_state(step, W, L)
        raise step.failed(code, t, W[scr + 8 * nc : scr + 9 * nc][None].copy())
    e = W[scr + 2 * nc : scr + 3 * nc]
    assert isinstance(law, FunnelLaw) and isinstance(law.core, ErcController)
    raise FunnelMjError(f"erc error at t = {t:.6g} s is not finite: {e[None]!r}")
