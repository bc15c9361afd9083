"""Checks, MuJoCo geometry and the column emitter; the headless ``.rrd`` writer."""

from __future__ import annotations

import errno
import os
import time
import uuid
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from functools import partial
from pathlib import Path

import mujoco
import numpy as np
import rerun as rr
from rerun.chunk import Chunk
from rerun.sinks import is_recording_enabled

from ..._atomic import atomic_path
from ...engine.traces import Traces
from ...errors import FunnelMjError
from . import _cache
from ._scene import _body_path, _geometry, _static_chunk, model_key
from ._style import (
    _APP_ID,
    _KINDS,
    _MIMO_NORM,
    Kind,
    _blueprint,
    _series_style,
)


def _check_ids(application_id: str, kind: str) -> None:
    if kind not in _KINDS:
        raise FunnelMjError(f"recording: kind = {kind!r}; allowed: {list(_KINDS)}")
    if not _APP_ID.match(application_id):
        raise FunnelMjError(
            f"recording: application_id = {application_id!r}; allowed: 1-180 ASCII letters, "
            "digits and '_ - space [ ] :' (rerun rewrites '/' and '.' silently)"
        )


def _check_shapes(traces: Traces) -> None:
    traces.check_shapes("recording")


def _needs_norm(traces: Traces) -> bool:
    """MIMO funnel: a vector error against a scalar boundary gets an extra ``norm`` series."""
    if "funnel/error" not in traces or "funnel/boundary_upper" not in traces:
        return False
    ch = traces.channels["funnel/error"]
    return (
        len(ch) > 1 and _MIMO_NORM not in ch and len(traces.channels["funnel/boundary_upper"]) == 1
    )


def _ns(t: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise FunnelMjError(f"recording: {what}[{bad}] = {t[bad]}: times must be finite")
    # Round, never truncate: (t * 1e9).astype(int) puts ~1.5 % of 1 kHz samples 1 ns early.
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _style(name: str, channels: list[str], kind: str) -> Chunk:
    names, colors, widths = _series_style(name, channels, kind)
    return _static_chunk(name, rr.SeriesLines(names=names, colors=colors, widths=widths))


class _Emitter:
    """Sends traces to one RecordingStream; shared by the file writer and the live stream.

    Every method builds its rows as chunks (one per entity) and hands them to rerun in one
    ``send_chunks`` call; with ``hold=True`` they wait in ``pending`` until :meth:`send`, so
    that a whole file costs a single call.
    """

    def __init__(
        self,
        rec: rr.RecordingStream,
        model: mujoco.MjModel | None,
        *,
        hold: bool = False,
        kind: str = "arm",
    ) -> None:
        self.rec, self.model, self.hold, self.kind = rec, model, hold, kind
        self.styled: set[str] = set()
        self.norm = False
        self.frames_sent = 0
        self.pending: list[Chunk] = []

    def _out(self, chunks: list[Chunk]) -> None:
        self.pending.extend(chunks)
        if not self.hold:
            self.send()

    def send(self) -> None:
        """Hand the pending chunks to rerun (one call)."""
        if self.pending:
            self.rec.send_chunks(self.pending)
            self.pending = []

    def statics(self, traces: Traces, documents: Mapping[str, str]) -> None:
        self.norm = _needs_norm(traces)
        chunks = []
        for name, text in documents.items():
            media = rr.MediaType.MARKDOWN if name.endswith(".md") else rr.MediaType.TEXT
            path = "documents/" + rr.escape_entity_path_part(name)
            chunks.append(_static_chunk(path, rr.TextDocument(text, media_type=media)))
        if (model := self.model) is not None:
            chunks += _cache.memo("geometry", model_key(model), lambda: _geometry(model))
        self._out(chunks)

    def style(self, traces: Traces) -> None:
        chunks = []
        for name in traces.signals:
            if name not in self.styled:
                channels = list(traces.channels[name])
                if name == "funnel/error" and self.norm:
                    channels.append(_MIMO_NORM)
                key = (name, tuple(channels), self.kind)
                chunks.append(_cache.memo("style", key, partial(_style, name, channels, self.kind)))
                self.styled.add(name)
        self._out(chunks)

    def rows(self, traces: Traces, start: int, stop: int) -> None:
        if stop <= start:
            return
        index = [
            rr.TimeColumn("sim_time", duration=_ns(traces.time[start:stop], "time").view("m8[ns]")),
            rr.TimeColumn("step", sequence=np.asarray(traces.step[start:stop], dtype=np.int64)),
        ]
        chunks = []
        for name, arr in traces.items():
            block = np.asarray(arr[start:stop], dtype=np.float64)
            if name == "funnel/error" and self.norm:
                block = np.hstack([block, np.linalg.norm(block, axis=1, keepdims=True)])
            chunks.append(Chunk.from_columns(name, index, rr.Scalars.columns(scalars=block)))
        self._out(chunks)

    def frames(self, traces: Traces, stop_time: float) -> None:
        """Send the display frames not yet sent whose time is <= ``stop_time``."""
        model = self.model
        if model is None or traces.body_pos.shape[0] == 0:
            return
        ft = np.asarray(traces.frame_time[self.frames_sent :], dtype=np.float64)
        prev = traces.frame_time[self.frames_sent - 1] if self.frames_sent else -np.inf
        ok = np.isfinite(ft) & (ft <= stop_time) & (ft > np.concatenate([[prev], ft[:-1]]))
        count = len(ft) if ok.all() else int(np.argmin(ok))
        if count == 0:
            return
        a, b = self.frames_sent, self.frames_sent + count
        nb = traces.body_pos.shape[1]
        if nb not in (model.nbody, model.nbody - 1):
            raise FunnelMjError(
                f"recording: body_pos has {nb} bodies, the model has {model.nbody} "
                f"(with the world body) or {model.nbody - 1} (without)"
            )
        self._poses(traces.frame_time[a:b], traces.body_pos[a:b], traces.body_quat[a:b], nb)
        self.frames_sent = b

    def rest_pose(self, t0: float) -> None:
        """One frame at ``t0`` from ``qpos0`` when the trace carries no display frames."""
        model = self.model
        assert model is not None
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        self._poses(np.array([t0]), data.xpos[None], data.xquat[None], model.nbody)

    def _poses(self, t: np.ndarray, pos: np.ndarray, quat: np.ndarray, nb: int) -> None:
        model = self.model
        assert model is not None
        t_ns = _ns(t, "frame_time")
        index = [
            rr.TimeColumn("sim_time", duration=t_ns.view("m8[ns]")),
            rr.TimeColumn("step", sequence=np.rint(t / model.opt.timestep).astype(np.int64)),
        ]
        offset = model.nbody - nb  # 1 when the trace leaves out the world body
        chunks = []
        for b in range(1, model.nbody):
            cols = rr.Transform3D.columns(
                translation=pos[:, b - offset], quaternion=quat[:, b - offset][:, [1, 2, 3, 0]]
            )
            chunks.append(Chunk.from_columns(_body_path(model, b), index, cols))
        self._out(chunks)


class _Laps:
    """Wall seconds between successive calls, by name, into ``out`` (None: nothing)."""

    def __init__(self, out: dict[str, float] | None) -> None:
        self.out, self.t = out, time.perf_counter()

    def __call__(self, name: str) -> None:
        if self.out is not None:
            now = time.perf_counter()
            self.out[name] = self.out.get(name, 0.0) + now - self.t
            self.t = now


def write_recording(
    path: str | os.PathLike[str],
    traces: Traces,
    *,
    model: mujoco.MjModel | None,
    documents: Mapping[str, str],
    application_id: str = "funnel_mj",
    kind: Kind = "arm",
    timings: dict[str, float] | None = None,
    settle: Traces | None = None,
) -> Path:
    """Write a complete ``.rrd`` recording of one run, atomically.

    All rows, poses and static entities go to rerun in one ``send_chunks`` call; the default
    blueprint comes from :mod:`._cache` once the same layout has been written twice.

    Args:
        path: destination file; written under a temporary name in the same folder, then renamed.
        traces: the run's traces; every signal becomes a ``Scalars`` entity at its own name.
        model: the simulated model, for the 3D view (static geometry + body poses), or None.
        documents: name -> text (resolved scenario TOML, summary JSON …), logged as static
            ``TextDocument`` entities under ``documents/<name>``.
        application_id: Rerun application id (ASCII letters, digits, ``_ - space [ ] :``).
        kind: ``"arm"``, ``"two_mass"`` or ``"acc92"``: the tab shown first and the gain's unit.
        timings: if given, filled with the wall seconds of each phase (``blueprint``,
            ``statics``, ``rows``, ``poses``, ``send``, ``encode``) for ``funnel-mj bench``.
        settle: the settle phase's traces (times −settle_s … 0), recorded before the run's rows
            on the same entities and timelines, so the handover at t = 0 shows.

    Returns:
        The path written.

    Raises:
        FunnelMjError: bad kind, application id, signal shapes or times, or rerun disabled
            (``RERUN=off``) so that nothing was written.
    """
    with recording_written(
        path, traces, model=model, documents=documents, application_id=application_id,
        kind=kind, timings=timings, settle=settle,
    ) as dest:  # fmt: skip
        pass
    return dest


@contextmanager
def recording_written(
    path: str | os.PathLike[str],
    traces: Traces,
    *,
    model: mujoco.MjModel | None,
    documents: Mapping[str, str],
    application_id: str = "funnel_mj",
    kind: Kind = "arm",
    timings: dict[str, float] | None = None,
    settle: Traces | None = None,
) -> Iterator[Path]:
    """:func:`write_recording` in two halves, so that rerun encodes while the caller works.

    On entry everything is handed to rerun (its own threads encode and write it, without the
    GIL); the body of the ``with`` runs meanwhile (``write_run`` writes the Parquet file and
    the manifest there); on a clean exit rerun is flushed, the footer written and the file
    renamed to ``path``; on an exception the temporary file is removed and nothing appears.
    Same arguments as :func:`write_recording`; yields the destination path.
    """
    _check_ids(application_id, kind)
    _check_shapes(traces)
    if settle is not None:
        _check_shapes(settle)
    dest = Path(path)
    lap = _Laps(timings)
    docs = list(documents)
    key = _cache.blueprint_key(
        traces, application_id=application_id, kind=kind, world=model is not None,
        documents=docs, model=model,
    )  # fmt: skip
    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    with atomic_path(dest) as tmp:  # rerun creates tmp
        try:
            chunks = _cache.cached(key)
            if chunks is not None and is_recording_enabled(rec):
                _cache.save_with(rec, tmp, application_id, chunks)
            else:
                bp = _blueprint(
                    traces, kind=kind, world=model is not None, documents=docs, model=model
                )
                rec.save(tmp, default_blueprint=bp)
            lap("blueprint")
            em = _Emitter(rec, model, hold=True, kind=kind)
            em.statics(traces, documents)  # first: it decides on the MIMO norm series
            em.style(traces)
            lap("statics")
            if settle is not None:
                em.rows(settle, 0, len(settle))
            em.rows(traces, 0, len(traces))
            lap("rows")
            if model is not None:
                if traces.body_pos.shape[0]:
                    em.frames(traces, np.inf)
                else:
                    em.rest_pose(float(traces.time[0]) if len(traces) else 0.0)
            lap("poses")
            em.send()
            lap("send")
            yield dest
            lap("caller")
            rec.disconnect()  # waits for the encoder, writes the footer
            lap("encode")
            if not tmp.exists():
                raise FunnelMjError(
                    f"recording: nothing was written to {dest} "
                    "(is RERUN=off set in the environment?)"
                )
            _check_footer(tmp)
            if chunks is None:
                _cache.remember(key, tmp)
        except BaseException:
            rec.disconnect()
            raise


_FOOTER = b"RRF2FOOT"  # the .rrd footer's magic, a few bytes before the end of a complete file


def _check_footer(path: Path) -> None:
    """Raise OSError when rerun left the file without its footer (its writer logs, not raises).

    A write refused by the file system (full disk, a file-size limit) only makes rerun's writer
    thread log an error and stop; the file then ends where the writing stopped.
    """
    with open(path, "rb") as f:
        f.seek(max(0, path.stat().st_size - 64))
        if _FOOTER not in f.read():
            raise OSError(errno.EIO, "rerun could not finish it: no footer", str(path))
