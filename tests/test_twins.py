"""A subclass of a packaged law keeps its base's compiled twin only while it computes the same."""

from __future__ import annotations

from typing import Any

import numpy as np

from funnel_mj.controllers import FunnelLaw
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build

SHORT = ["timing.duration_s=0.2"]


class LabelledFC(FunnelLaw):
    """A user's FC subclass that only adds a method: it computes what FunnelLaw computes."""

    def label(self) -> str:
        return "my FC"


class LoggingFC(FunnelLaw):
    """A subclass that redefines ``step`` (here: the same command, plus a side effect)."""

    calls = 0

    def step(self, t: float, meas: Any, ref: Any, saturated: Any = None) -> Any:
        LoggingFC.calls += 1
        return super().step(t, meas, ref, saturated)


def _run(cls: type | None) -> Any:
    sc = load_scenario("manutec_r3_fc_mimo", SHORT)
    s = build(sc)
    if cls is not None:
        s.law.__class__ = cls
    return simulate(sc, setup=s, progress=False)


def test_a_subclass_that_redefines_nothing_runs_compiled_bit_for_bit() -> None:
    base, sub = _run(None), _run(LabelledFC)
    assert base.engine["law"] == sub.engine["law"] == "compiled", sub.engine
    for key in ("funnel/error", "funnel/gain", "input/applied", "tracking/position_link"):
        assert np.array_equal(np.asarray(base.traces[key]), np.asarray(sub.traces[key])), key


def test_a_subclass_that_redefines_step_runs_its_own_step() -> None:
    LoggingFC.calls = 0
    base, sub = _run(None), _run(LoggingFC)
    assert sub.engine["law"] == "python", sub.engine
    assert "redefines FunnelLaw.step" in sub.engine["why_python"], sub.engine
    settle = len(sub.settle) if sub.settle is not None else 0
    assert LoggingFC.calls == len(sub.traces) + settle  # its own step ran at every sample
    # the same arithmetic through the Python path: the same traces (test_fastloop's guarantee)
    assert np.array_equal(np.asarray(base.traces["input/applied"]), sub.traces["input/applied"])
