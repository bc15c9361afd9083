"""Traces: preallocation, flat columns, shape checks shared by the Parquet and Rerun writers."""

from __future__ import annotations

import numpy as np
import pytest

from funnel_mj import FunnelMjError, Traces
from funnel_mj.outputs.columnar import traces_from_parquet, write_traces_parquet


def test_allocate_columns_truncate() -> None:
    tr = Traces.allocate(5, {"funnel/gain": ["norm"], "input/command": ["j1", "j2"]})
    assert np.isnan(tr["funnel/gain"]).all() and tr["input/command"].shape == (5, 2)
    tr.signals["input/command"][:] = np.arange(10.0).reshape(5, 2)
    cols = tr.columns()
    assert list(cols) == ["time_s", "funnel/gain[norm]", "input/command[j1]", "input/command[j2]"]
    np.testing.assert_array_equal(cols["input/command[j2]"], [1, 3, 5, 7, 9])
    tr.truncate(3)
    assert len(tr) == 3 and tr["input/command"].shape == (3, 2)
    with pytest.raises(FunnelMjError, match=r"no signal 'nope'; available: \['funnel/gain'"):
        tr["nope"]


def test_shape_mismatch_is_refused_before_writing(tmp_path) -> None:  # type: ignore[no-untyped-def]
    tr = Traces.allocate(4, {"input/command": ["j1", "j2"]})
    tr.signals["input/command"] = np.zeros((4, 3))
    with pytest.raises(FunnelMjError, match=r"parquet: signal 'input/command' has shape \(4, 3\)"):
        write_traces_parquet(tr, tmp_path / "t.parquet")
    assert not list(tmp_path.iterdir())  # nothing half-written


def test_parquet_round_trip_is_exact(tmp_path) -> None:  # type: ignore[no-untyped-def]
    tr = Traces.allocate(6, {"funnel/error": ["a", "norm"]})
    tr.time[:] = np.linspace(0, 1, 6)
    tr.step[:] = np.arange(6)
    tr.signals["funnel/error"][:] = np.random.default_rng(1).normal(size=(6, 2))
    back = traces_from_parquet(write_traces_parquet(tr, tmp_path / "t.parquet"))
    np.testing.assert_array_equal(back["funnel/error"], tr["funnel/error"])
    np.testing.assert_array_equal(back.time, tr.time)
    assert back.channels == tr.channels
