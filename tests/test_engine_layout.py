"""The compiled loop's header: one numba type for every run, and its fields name the blocks."""

from __future__ import annotations

import numba
import numpy as np
import pytest

from funnel_mj.engine._kernels import Head
from funnel_mj.engine._prep import prepare
from funnel_mj.engine.layout import allocate_traces
from funnel_mj.engine.run import why_python
from funnel_mj.runner.startup import initialize
from funnel_mj.scenario import load_scenario, packaged_scenarios
from funnel_mj.scenario.factory import build


def _header(name: str, python_law: bool | None = None) -> tuple[Head, np.ndarray, dict]:
    sc = load_scenario(name, ["timing.duration_s=0.02"])
    s = build(sc)
    py = why_python(s) is not None if python_law is None else python_law
    initialize(sc, s, python_law=py)
    tr = allocate_traces(s, sc.timing.control_every, None)
    _W, _L, h, T, _step = prepare(s, tr, sc.timing.control_every, python_law=py)
    return h, T, tr.signals


def test_every_run_has_one_header_type() -> None:
    """run_steps is compiled, and cached on disk, once per plant kind only while every run's
    header has one numba type: a flag set from a Python or numpy bool (the limit, a sensor
    flag) would type as boolean, a second compile, and a cache miss in each new process."""
    types = {numba.typeof(_header(name)[0]) for name in sorted(packaged_scenarios())}
    types |= {numba.typeof(_header(n, python_law=True)[0]) for n in ("two_mass_fc", "acc92_fc")}
    assert len(types) == 1, types
    t = types.pop()
    assert t == numba.typeof(Head())  # the defaults' types: ints are int64, the scalars float64
    assert isinstance(t, numba.types.NamedTuple) and t.instance_class is Head


@pytest.mark.parametrize("name", ["manutec_r3_fc_mimo", "two_mass_fc", "acc92_fc"])
def test_the_header_names_the_trace_blocks(name: str) -> None:
    """The kernels write the command, applied input and saturation at ``T[h.t_cmd …]``: the
    fields locate the very arrays the run's traces are."""
    h, T, sig = _header(name)
    base = T.ctypes.data
    ref = next(k for k in sig if k.endswith("/reference"))
    fields = {"input/command": h.t_cmd, "input/applied": h.t_app, "input/saturated": h.t_sat}
    for key, off in (fields | {ref: h.t_ref}).items():
        assert sig[key].ctypes.data == base + 8 * off, key
