"""The compiled loop's headers: one numba type per plant kind, and their fields name the blocks."""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
import pytest

from funnel_mj.buffers import Head
from funnel_mj.engine._prep import prepare
from funnel_mj.engine.layout import allocate_traces
from funnel_mj.engine.run import why_python
from funnel_mj.runner.startup import initialize
from funnel_mj.scenario import load_scenario, packaged_scenarios
from funnel_mj.scenario.factory import build


def _header(name: str, python_law: bool | None = None) -> tuple[Head, Any, np.ndarray, dict]:
    sc = load_scenario(name, ["timing.duration_s=0.02"])
    s = build(sc)
    py = why_python(s) is not None if python_law is None else python_law
    initialize(sc, s, python_law=py)
    tr = allocate_traces(s, sc.timing.control_every, None)
    _W, _L, h, p, T, _step = prepare(s, tr, sc.timing.control_every, python_law=py)
    return h, p, T, tr.signals


def test_every_run_has_one_header_type_per_plant_kind() -> None:
    """run_steps is compiled, and cached on disk, once per plant kind only while every run's
    headers have one numba type per kind: a flag set from a Python or numpy bool (the limit, a
    sensor flag) would type as boolean, a second compile, and a cache miss in each new process."""
    heads, plants = set(), {}
    runs = [(name, None) for name in sorted(packaged_scenarios())]
    runs += [(name, True) for name in ("manutec_r3_fc_mimo", "two_mass_fc", "acc92_fc")]
    for name, py in runs:
        h, p, _T, _sig = _header(name, python_law=py)
        heads.add(numba.typeof(h))
        plants.setdefault(type(p), set()).add(numba.typeof(p))
    assert heads == {numba.typeof(Head())}  # the defaults' types: ints int64, scalars float64
    assert len(plants) == 3  # the axis, state and servo kinds all ran
    for cls, types in plants.items():
        assert types == {numba.typeof(cls())}, cls.__name__
        assert isinstance(types.pop(), numba.types.BaseNamedTuple)


# each kind's first plant trace after the reference, written at T[p.t_pos …]
FIRST = {
    "manutec_r3_fc_mimo": "tracking/position_motor", "two_mass_fc": "servo/speed_motor",
    "acc92_fc": "acc92/x1",
}  # fmt: skip


@pytest.mark.parametrize("name", sorted(FIRST))
def test_the_header_names_the_trace_blocks(name: str) -> None:
    """The kernels write the command, applied input and saturation at ``T[h.t_cmd …]``: the
    fields locate the very arrays the run's traces are."""
    h, p, T, sig = _header(name)
    base = T.ctypes.data
    ref = next(k for k in sig if k.endswith("/reference"))
    fields = {"input/command": h.t_cmd, "input/applied": h.t_app, "input/saturated": h.t_sat}
    for key, off in (fields | {ref: h.t_ref, FIRST[name]: p.t_pos}).items():
        assert sig[key].ctypes.data == base + 8 * off, key
