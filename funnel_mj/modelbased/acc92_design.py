"""ACC benchmark designs and verdicts: LQ gain, published compensator, closed-loop poles, metrics.

:func:`lqr_gain` (discrete LQ on the nominal ZOH model), :data:`LMI_TOOLBOX_COMPENSATOR` (the LMI
Control Toolbox manual's fourth-order ``u = G_c(s)·x2``), :func:`closed_loop_poles` (the sampled
loop of the law's local linearisation on the run's plant: Crespo & Kenny's ``max Re(s_i) < 0``)
and :func:`impulse_metrics` (settling into ``|x2| ≤ band``, peak |u|, ∫u²dt). See ``docs/acc92.md``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FunnelMjError
from ..plants.acc92 import Acc92Params, linear_model

FloatArray = NDArray[np.float64]

#: (A_c, B_c, C_c, D_c) of u = G_c(s)·x2, LMI Control Toolbox example (IQCβ manual_test_GS.m).
LMI_TOOLBOX_COMPENSATOR: dict[str, Any] = {
    "a": [
        [0.0, -0.7195, 1.0, 0.0],
        [0.0, -2.9732, 0.0, 1.0],
        [-2.5133, 4.8548, -1.7287, -0.9616],
        [1.0063, -5.4097, -0.0081, 0.0304],
    ],
    "b": [[0.720], [2.973], [-3.37], [4.419]],
    "c": [[-1.505, 0.494, -1.738, -0.932]],
    "d": [[0.0]],
}


def zoh(params: Acc92Params, dt: float) -> tuple[FloatArray, FloatArray]:
    """ZOH discretisation (A_d, B_u,d) of the plant at period ``dt`` [s] (matrix exponential)."""
    import scipy.linalg  # here, not at import: scipy.linalg is slow to import

    a, b, _, _ = linear_model(params)
    big = scipy.linalg.expm(np.block([[a, b], [np.zeros((1, 5))]]) * dt)
    return big[:4, :4], big[:4, 4:]


def lqr_gain(params: Acc92Params, q_diag: list[float], r: float, dt: float) -> FloatArray:
    """Discrete LQ gain K (1, 4) minimising Σ xᵀQx + r·u² for the ZOH model at period ``dt``.

    Raises:
        FunnelMjError: Q not 4 values ≥ 0, r ≤ 0, or no stabilising solution.
    """
    q = np.asarray(q_diag, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)) or np.any(q < 0):
        raise FunnelMjError(f"controller.q_diag = {q_diag!r}: expected 4 finite values >= 0")
    if not (math.isfinite(r) and r > 0):
        raise FunnelMjError(f"controller.r = {r!r}: allowed range is > 0")
    import scipy.linalg

    ad, bd = zoh(params, dt)
    try:
        p = scipy.linalg.solve_discrete_are(ad, bd, np.diag(q), np.array([[r]]))
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise FunnelMjError(
            f"controller.q_diag = {q_diag!r}: Riccati equation unsolvable ((Q, A) must be "
            f"detectable, e.g. weight x2): {exc}"
        ) from None
    return np.asarray(np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad))


def law_linearisation(
    law: Any, params: Acc92Params | None = None
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Discrete local linearisation (A, B, C, D) of ``law`` from x = [x1, x2, v1, v2] to u.

    ``params`` (the plant) is needed for a law that reads the accelerometer a2 = k(x1 − x2)/m2.

    Raises:
        FunnelMjError: a law this benchmark does not know how to linearise.
    """
    from ..controllers.reldeg import RelDegFunnelLaw

    if isinstance(law, RelDegFunnelLaw):
        return _bir21_linearisation(law, params or Acc92Params())
    from ..controllers.linear import LinearCompensator
    from ..controllers.observer import ObservedFunnelLaw, ObservedLaw
    from ..controllers.state_aux import KEYS

    if isinstance(law, ObservedLaw | ObservedFunnelLaw):
        inner = law.inner if isinstance(law, ObservedLaw) else None
        gain = _static_gain(inner if inner is not None else law, observed=True)
        ob = law.observer
        eye = np.eye(4)
        filt = eye - ob.l @ ob.c  # x̂(k|k) = filt·x̂(k|k−1) + L·y
        closed = ob.a_d + ob.b_d @ gain
        sel = np.zeros((1, 4))
        sel[0, KEYS.index(ob.output_key)] = 1.0
        return closed @ filt, closed @ ob.l @ sel, gain @ filt, gain @ ob.l @ sel
    if isinstance(law, LinearCompensator):
        sel = np.zeros((len(law.params.input_keys), 4))
        for i, key in enumerate(law.params.input_keys):
            sel[i, KEYS.index(key)] = 1.0
        return law.a_d, law.b_d @ sel, law.c_d, law.d_d @ sel
    d = _static_gain(law, observed=False)
    return np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((1, 0)), d


def _static_gain(law: Any, *, observed: bool) -> FloatArray:
    """D (1, 4) of a law that is a static gain on x near the origin (LQ, funnel at ∂F∞)."""
    from ..controllers import FunnelController, FunnelLaw
    from ..controllers.boundaries import ExponentialBoundary
    from ..controllers.linear import LinearCompensator
    from ..controllers.observer import ObservedFunnelLaw
    from ..controllers.state_aux import KEYS, StateAuxOutput

    if isinstance(law, LinearCompensator) and law.a_d.shape[0] == 0:
        sel = np.zeros((len(law.params.input_keys), 4))
        for i, key in enumerate(law.params.input_keys):
            sel[i, KEYS.index(key)] = 1.0
        return np.asarray(law.d_d @ sel)
    if (
        isinstance(law, FunnelLaw)
        and (observed or not isinstance(law, ObservedFunnelLaw))
        and isinstance(law.aux, StateAuxOutput)
        and isinstance(law.core, FunnelController)
        and isinstance(law.core.boundary, ExponentialBoundary)
        and law.pi is None
        and law.damping is None
    ):
        f_inf = float(np.min(law.core.boundary.f_inf))
        psi = float(np.max(law.core.params.psi))
        gain = min(psi / f_inf, law.core.params.alpha_max)
        return -gain * np.array([law.aux.k])
    raise FunnelMjError(f"acc92: no local linearisation for {type(law).__name__}")


def _bir21_linearisation(
    law: Any, params: Acc92Params
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """BIR21 at e → 0, t → ∞ (every α = 1, ψ = ψ∞): u = −(k_u/ψ∞)·Σ_j T^j e^(j), j < r.

    e, ė, ë are x2, v2, a2 (a2 = k(x1 − x2)/m2 on the plant ``params``); the jerk is the law's
    DT1 estimate (a2 − f)·q/dt with f⁺ = f + q·(a2 − f), q = 1 − exp(−dt/T_f): one state.
    """
    from ..controllers.boundaries import ExponentialBoundary

    p = law.params
    if law.pi is not None or not isinstance(law._template, ExponentialBoundary):
        raise FunnelMjError("acc92: BIR21 linearisation needs an exponential boundary and no PI")
    k, m2 = params.k, params.m2
    rows = np.array([[0, 1, 0, 0], [0, 0, 0, 1], [k / m2, -k / m2, 0, 0]], dtype=float)
    r, t_u = p.relative_degree, p.time_unit_s
    g = p.gain_a / float(np.min(law._template.f_inf))
    d = -g * np.asarray(sum(t_u**j * rows[j] for j in range(min(r, 3))))[None, :]
    if law.derivative_tc is None:
        return np.zeros((0, 0)), np.zeros((0, 4)), np.zeros((1, 0)), np.asarray(d)
    q = 1.0 - math.exp(-law.dt / law.derivative_tc)
    w = g * t_u ** (r - 1) * q / law.dt  # weight of the jerk estimate (a2 − f)·q/dt
    a_k = np.array([[1.0 - q]])
    b_k = q * rows[2][None, :]
    return a_k, b_k, np.array([[w]]), np.asarray(d - w * rows[2][None, :])


def closed_loop_poles(params: Acc92Params, law: Any, dt: float) -> FloatArray:
    """Continuous-equivalent poles ln(z)/dt [1/s] of the sampled loop of ``law`` on ``params``."""
    ad, bd = zoh(params, dt)
    ak, bk, ck, dk = law_linearisation(law, params)
    nc = ak.shape[0]
    top = np.hstack([ad + bd @ dk, bd @ ck])
    bottom = np.hstack([bk, ak])
    z = np.linalg.eigvals(np.vstack([top, bottom]) if nc else ad + bd @ dk).astype(complex)
    return np.asarray(np.log(z) / dt)


def settling_time(t: FloatArray, x2: FloatArray, band: float) -> float:
    """Time [s] after which |x2| ≤ ``band`` for the rest of the run; inf if it ends outside."""
    outside = np.nonzero(np.abs(x2) > band)[0]
    if outside.size == 0:
        return 0.0
    last = int(outside[-1])
    return float(t[last + 1]) if last + 1 < t.size else math.inf


def impulse_metrics(
    t: FloatArray, x2: FloatArray, command: FloatArray, applied: FloatArray, dt: float, band: float
) -> dict[str, float]:
    """The benchmark's numbers for one run (1-D arrays over the controller samples)."""
    return {
        "settling_time_s": settling_time(t, x2, band),
        "peak_abs_input": float(np.max(np.abs(command))),
        "peak_abs_applied_input": float(np.max(np.abs(applied))),
        "control_effort": float(np.sum(applied * applied) * dt),
        "max_abs_x2": float(np.max(np.abs(x2))),
    }
