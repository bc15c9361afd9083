"""The P-PI, PID and LQ+I compiled steps (funnel_mj.controllers.baseline_step) against the classes.

The engine runs these laws through their compiled twins; a twin must give the class's commands
and integrals bit for bit, sample by sample, with the previous sample's saturation flags and
anti-windup, and hand the integral back to the class.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from funnel_mj.controllers import (
    PID,
    LQIController,
    LQIParams,
    PIDParams,
    PPICascade,
    PPICascadeParams,
    two_mass_linear_model,
)
from funnel_mj.controllers.base import ControlLaw
from funnel_mj.controllers.baseline_step import twin
from funnel_mj.controllers.compiled_law import CompiledLaw
from funnel_mj.controllers.lqi import two_mass_weights

DT = 1e-3
N = 3


def _arm_signals(rng: np.random.Generator) -> tuple[dict, dict]:
    meas = {"pos": rng.normal(0, 0.1, (1, N)), "vel": rng.normal(0, 1.0, (1, N))}
    ref = {"pos": rng.normal(0, 0.1, (1, N)), "vel": rng.normal(0, 1.0, (1, N))}
    return meas, ref


def _servo_signals(rng: np.random.Generator) -> tuple[dict, dict]:
    scale = {"omega_m": 5.0, "twist": 1e-2, "omega_a": 5.0}
    meas = {k: rng.normal(0, v, (1, 1)) for k, v in scale.items()}
    return meas, {"omega_a": rng.normal(0, 5, (1, 1))}


Signals = Callable[[np.random.Generator], tuple[dict, dict]]


def _laws() -> dict[str, tuple[ControlLaw, Signals]]:
    a, b, c = two_mass_linear_model()
    q, r = two_mass_weights()
    lqi = LQIController(LQIParams(a=a, b=b, c=c, q=q, r=r, anti_windup=True), DT)
    ppi = PPICascade(PPICascadeParams(gear_ratio=[105.0, 210.0, 60.0], anti_windup=True), DT)
    # ki = 0 on channel 2: the PID's u0 becomes a fixed bias there (state, not a parameter)
    pid = PID(PIDParams(kp=[2.0, 3.0, 4.0], ki=[20.0, 0.0, 5.0], kd=0.4, anti_windup=True), N, DT)
    pid_p = PID(PIDParams(kp=2.0, ki=20.0, anti_windup=True), N, DT)  # kd = 0: no velocity term
    return {
        "ppi": (ppi, _arm_signals), "pid": (pid, _arm_signals), "pid_no_kd": (pid_p, _arm_signals),
        "lqi": (lqi, _servo_signals),
    }  # fmt: skip


@pytest.mark.parametrize("name", ["ppi", "pid", "pid_no_kd", "lqi"])
def test_the_compiled_twin_equals_the_class_sample_by_sample(name: str) -> None:
    law, signals = _laws()[name]
    n = law.n_channels
    law.reset(1, np.linspace(0.5, -0.5, n)[None])  # integrals (and the PID's bias) from u0
    comp = twin(law)
    assert isinstance(comp, CompiledLaw)
    rng = np.random.default_rng(7)
    held = 0
    for k in range(400):
        meas, ref = signals(rng)
        sat = rng.random((1, n)) < 0.4  # the previous sample's flags: anti-windup acts
        before = law.integral.copy()  # type: ignore[attr-defined]
        want = law.step(k * DT, meas, ref, sat)
        got = comp.step(k * DT, meas, ref, sat)
        held += int(np.any(law.integral == before))  # type: ignore[attr-defined]
        # bit for bit: the same kernels in the same order (no tolerance)
        assert got.tobytes() == want.tobytes(), k
        assert comp.state[:, :n].tobytes() == law.integral.tobytes(), k  # type: ignore[attr-defined]
    assert held > 0  # the anti-windup held an integral at some samples: the flags reached it
    law.reset()
    comp.leave(None)  # the integral back to the numpy law
    assert law.integral.tobytes() == comp.state[:, :n].tobytes()  # type: ignore[attr-defined]
