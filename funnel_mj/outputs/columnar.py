"""Traces as a Parquet table: the only module importing pyarrow.

One row per sample; columns ``time_s``, ``step`` and ``name[channel]`` as ``Traces.columns`` names
them. The signal layout is also stored in the schema metadata so a round trip is exact; files
without it are parsed from the column names. The 3D display frames live in the ``.rrd`` only.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from .._atomic import atomic_path
from ..engine.traces import Traces
from ..errors import FunnelMjError

_LAYOUT_KEY = b"funnel_mj.layout"


def _write_atomic(table: pa.Table, path: str | os.PathLike[str]) -> Path:
    """Write ``table`` to ``path`` under a temporary name in the same folder, then rename.

    No dictionary encoding: float samples almost never repeat, so trying it costs time and size.
    """
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, use_dictionary=False)
    return Path(path)


def traces_table(traces: Traces) -> pa.Table:
    """``traces`` as a Table: ``time_s``, ``step``, ``name[channel]``; each field has a ``unit``.

    Field metadata: ``unit`` (e.g. ``rad``, ``A``; ``1`` for flags and counts), ``signal`` and
    ``channel``; the schema metadata holds the layout (names and channel order).

    Raises:
        FunnelMjError: a signal's shape does not match its channel list.
    """
    traces.check_shapes("parquet")
    units = traces.units
    fields = [
        pa.field("time_s", pa.float64(), metadata={"unit": "s"}),
        pa.field("step", pa.int64(), metadata={"unit": "1"}),
    ]
    arrays = [
        pa.array(np.asarray(traces.time, dtype=np.float64)),
        pa.array(np.asarray(traces.step, dtype=np.int64)),
    ]
    for name, arr in traces.signals.items():
        for j, ch in enumerate(traces.channels[name]):
            meta = {"unit": units[name], "signal": name, "channel": ch}
            fields.append(pa.field(f"{name}[{ch}]", pa.float64(), metadata=meta))
            arrays.append(pa.array(np.asarray(arr[:, j], dtype=np.float64)))
    layout = {name: list(traces.channels[name]) for name in traces.signals}
    schema = pa.schema(fields, metadata={_LAYOUT_KEY: json.dumps(layout).encode()})
    return pa.Table.from_arrays(arrays, schema=schema)


def write_traces_parquet(traces: Traces, path: str | os.PathLike[str]) -> Path:
    """Write ``traces`` (:func:`traces_table`, units included) to Parquet, atomically.

    Args:
        traces: the run's traces.
        path: destination ``.parquet`` file; its folder is created if missing.

    Returns:
        The path written.

    Raises:
        FunnelMjError: a signal's shape does not match its channel list.
    """
    return _write_atomic(traces_table(traces), path)


def _layout_from_names(names: list[str]) -> dict[str, list[str]]:
    layout: dict[str, list[str]] = {}
    for col in names:
        if col in ("time_s", "step"):
            continue
        name, sep, rest = col.partition("[")  # entity paths carry no brackets; channels may
        if not sep or not rest.endswith("]"):
            raise FunnelMjError(
                f"parquet: column {col!r} is not 'name[channel]' (nor 'time_s' or 'step')"
            )
        layout.setdefault(name, []).append(rest[:-1])
    return layout


def traces_from_parquet(path: str | os.PathLike[str]) -> Traces:
    """Read traces written by :func:`write_traces_parquet` (or any ``Traces.columns()`` table).

    Args:
        path: the ``.parquet`` file.

    Returns:
        Fresh traces (no display frames). A table without a ``step`` column gets ``0 … n-1``.

    Raises:
        FunnelMjError: the file is missing, has no ``time_s`` column or a column is misnamed.
    """
    src = Path(path)
    if not src.is_file():
        raise FunnelMjError(f"parquet: no such file {src}")
    table = pq.read_table(src)
    if "time_s" not in table.column_names:
        raise FunnelMjError(f"parquet: {src} has no 'time_s' column; columns: {table.column_names}")
    meta = table.schema.metadata or {}
    if _LAYOUT_KEY in meta:
        layout: dict[str, list[str]] = json.loads(meta[_LAYOUT_KEY])
    else:
        layout = _layout_from_names(table.column_names)
    n = table.num_rows

    def col(name: str, dtype: type) -> np.ndarray:
        return np.array(table.column(name).to_numpy(zero_copy_only=False), dtype=dtype)

    step = col("step", np.int64) if "step" in table.column_names else np.arange(n, dtype=np.int64)
    signals: dict[str, np.ndarray] = {}
    for name, chans in layout.items():
        missing = [c for c in chans if f"{name}[{c}]" not in table.column_names]
        if missing:
            raise FunnelMjError(f"parquet: {src} lacks columns {[f'{name}[{c}]' for c in missing]}")
        block = np.empty((n, len(chans)))
        for j, c in enumerate(chans):
            block[:, j] = col(f"{name}[{c}]", np.float64)
        signals[name] = block
    return Traces(time=col("time_s", np.float64), step=step, signals=signals, channels=layout)


def write_sweep_table(
    columns: dict[str, object], path: str | os.PathLike[str], metadata: dict[str, str] | None = None
) -> Path:
    """Write a sweep table (one row per simulation) to Parquet, atomically.

    Args:
        columns: name -> 1-D column (numbers, booleans or strings), all of one length.
        path: destination ``.parquet`` file; its folder is created if missing.
        metadata: extra schema metadata (e.g. the sweep's manifest as JSON).

    Returns:
        The path written.

    Raises:
        FunnelMjError: columns of different lengths.
    """
    lengths = {k: int(np.asarray(v).shape[0]) for k, v in columns.items()}
    if len(set(lengths.values())) > 1:
        raise FunnelMjError(f"sweep table: columns of different lengths {lengths}")
    arrays = {}
    for k, v in columns.items():
        arr = np.asarray(v)
        arrays[k] = pa.array(arr.tolist() if arr.dtype == object else arr)
    table = pa.table(arrays)
    if metadata:
        table = table.replace_schema_metadata({k.encode(): v.encode() for k, v in metadata.items()})
    return _write_atomic(table, path)


def read_sweep_table(path: str | os.PathLike[str]) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Read a table written by :func:`write_sweep_table`: (columns, metadata).

    Numbers and booleans come back as numpy arrays of their type, strings as object arrays.

    Raises:
        FunnelMjError: the file is missing.
    """
    src = Path(path)
    if not src.is_file():
        raise FunnelMjError(f"parquet: no such file {src}")
    table = pq.read_table(src)
    cols: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_string(col.type) or pa.types.is_large_string(col.type):
            cols[name] = np.array(col.to_pylist(), dtype=object)
        else:
            cols[name] = np.asarray(col.to_numpy(zero_copy_only=False))
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()}
    return cols, meta
