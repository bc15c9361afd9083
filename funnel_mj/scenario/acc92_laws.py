"""Scenario → the ACC benchmark's LQ / LQG, fixed linear and observer pieces (no TOML here)."""

from __future__ import annotations

import numpy as np

from ..controllers.base import ControlLaw
from ..controllers.linear import LinearCompensator, LinearParams
from ..controllers.observer import KalmanObserver, ObservedLaw
from ..errors import FunnelMjError
from ..modelbased.acc92_design import zoh
from ..plants.acc92 import STATE_KEYS, Acc92Params, Acc92Plant, linear_model
from . import LinearCfg, LQRCfg, ObserverCfg


def acc92_observer(cfg: ObserverCfg, plant: Acc92Plant, dt: float) -> KalmanObserver:
    """Kalman observer of x from x2 on the ``cfg.design`` plant (sampled: Q = GWGᵀ·dt, R = V/dt)."""
    d = cfg.design
    design = Acc92Params(d.k, d.m1, d.m2)
    ad, bd = zoh(design, dt)
    _, b_u, b_w2, c = linear_model(design)
    g = np.hstack([b_u, b_w2])  # w1 enters like u, w2 on mass 2
    w = [x * dt for x in cfg.w_intensity]
    return KalmanObserver(
        ad, bd, c, g, w, cfg.v_intensity / dt, STATE_KEYS, "x2", plant.input_limit
    )


def acc92_law(c: object, plant: Acc92Plant, control_dt: float) -> ControlLaw | None:
    """The benchmark's LQ (LQG with an observer) and fixed linear laws; None: neither."""
    if isinstance(c, LQRCfg):
        from ..modelbased.acc92_design import lqr_gain

        d = c.design
        gain = lqr_gain(Acc92Params(d.k, d.m1, d.m2), list(c.q_diag), c.r, control_dt)
        params = LinearParams(
            a=np.zeros((0, 0)), b=[], c=[], d=-gain, input_keys=STATE_KEYS,
            ref_keys=(None, "x2", None, None), source="LQ on the design plant",
        )  # fmt: skip
        law = LinearCompensator(params, control_dt)
        if c.observer is None:
            return law
        return ObservedLaw(law, acc92_observer(c.observer, plant, control_dt))
    if isinstance(c, LinearCfg):
        unknown = sorted(set(c.inputs) - set(STATE_KEYS))
        if unknown:
            raise FunnelMjError(
                f"controller.inputs: {unknown[0]!r} unknown; valid measurements: {list(STATE_KEYS)}"
            )
        refs = tuple("x2" if k == "x2" else None for k in c.inputs)
        lin = LinearParams(
            a=c.a, b=c.b, c=c.c, d=c.d, input_keys=tuple(c.inputs), ref_keys=refs, source=c.source
        )
        return LinearCompensator(lin, control_dt)
    return None
