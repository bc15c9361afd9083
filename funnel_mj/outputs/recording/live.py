"""Live streaming of a running simulation to a Rerun viewer."""

from __future__ import annotations

import socket
import uuid
import warnings
from collections.abc import Mapping
from types import TracebackType
from urllib.parse import urlsplit

import mujoco
import rerun as rr

from ...engine.traces import Traces
from ...errors import FunnelMjError
from ._emit import _check_ids, _check_shapes, _Emitter
from ._style import Kind, _blueprint


def _grpc_url(addr: str) -> str:
    return addr if "://" in addr else f"rerun+http://{addr}/proxy"


def _reachable(url: str, timeout_s: float) -> bool:
    parts = urlsplit(url)
    try:
        port = parts.port or 9876
    except ValueError:
        raise FunnelMjError(f"live stream: bad viewer address {url!r}; use HOST:PORT") from None
    try:
        with socket.create_connection((parts.hostname or "127.0.0.1", port), timeout=timeout_s):
            return True
    except OSError:
        return False


class LiveStream:
    """Stream a running simulation to a Rerun viewer, a block of rows at a time.

    With neither ``spawn`` nor ``connect`` the stream is inactive and :meth:`send` does nothing,
    so a runner can always open one. ``connect`` first probes the address with a plain TCP
    connect (``probe_timeout_s``); when nothing listens it warns and stays inactive instead of
    letting the gRPC client wait ~5 s at connect and again at close.

    Args:
        spawn: start a local viewer (``rec.spawn()``) and stream to it.
        connect: viewer address, ``HOST:PORT`` or a full ``rerun+http://HOST:PORT/proxy`` URL.
        model: the model, for the 3D view, or None.
        documents: name -> text, logged once as static text documents.
        application_id: Rerun application id.
        kind: ``"arm"``, ``"two_mass"`` or ``"acc92"`` (tab shown first, the gain's unit).
        probe_timeout_s: TCP probe timeout for ``connect`` [s].

    Example:
        >>> with LiveStream(connect="127.0.0.1:9876") as live:  # doctest: +SKIP
        ...     live.send(traces, 0, 500)
    """

    def __init__(
        self,
        *,
        spawn: bool = False,
        connect: str | None = None,
        model: mujoco.MjModel | None = None,
        documents: Mapping[str, str] | None = None,
        application_id: str = "funnel_mj",
        kind: Kind = "arm",
        probe_timeout_s: float = 0.5,
    ) -> None:
        if spawn and connect:
            raise FunnelMjError("live stream: give spawn=True or connect=ADDR, not both")
        _check_ids(application_id, kind)
        self._spawn, self._url = spawn, _grpc_url(connect) if connect else None
        self._model, self._docs = model, dict(documents or {})
        self._app, self._kind, self._probe = application_id, kind, probe_timeout_s
        self._rec: rr.RecordingStream | None = None
        self._em: _Emitter | None = None
        self._opened = self._started = False

    @property
    def active(self) -> bool:
        """True while connected to (or spawning) a viewer."""
        return self._rec is not None

    def open(self) -> LiveStream:
        """Connect or spawn; on failure warn and stay inactive. Called by ``with``."""
        if self._opened:
            return self
        self._opened = True
        if not (self._spawn or self._url):
            return self
        rec = rr.RecordingStream(self._app, recording_id=uuid.uuid4())
        try:
            if self._url is not None:
                if not _reachable(self._url, self._probe):
                    warnings.warn(
                        f"live stream: no Rerun viewer at {self._url}; continuing without it",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                    return self
                rec.connect_grpc(self._url)
            else:
                rec.spawn(hide_welcome_screen=True)
        except Exception as exc:  # a missing viewer binary must not stop the run
            warnings.warn(
                f"live stream: {exc}; continuing without it", RuntimeWarning, stacklevel=2
            )
            return self
        self._rec, self._em = rec, _Emitter(rec, self._model, kind=self._kind)
        return self

    def send(self, traces: Traces, start: int, stop: int) -> None:
        """Send rows ``[start, stop)`` of ``traces`` (and the display frames up to them).

        Args:
            traces: the run's (partly filled) traces.
            start: first row to send.
            stop: one past the last row to send; ``0 <= start <= stop <= len(traces)``.

        Raises:
            FunnelMjError: bad row range.
        """
        if not 0 <= start <= stop <= len(traces):
            raise FunnelMjError(
                f"live stream: rows [{start}, {stop}) outside 0..{len(traces)} of the traces"
            )
        self.open()
        em = self._em
        if em is None or self._rec is None or stop == start:
            return
        if not self._started:
            _check_shapes(traces)
            self._started = True
            em.statics(traces, self._docs)
            bp = _blueprint(
                traces,
                kind=self._kind,
                world=self._model is not None,
                documents=list(self._docs),
                model=self._model,
            )
            self._rec.send_blueprint(bp, make_active=True, make_default=True)
        em.style(traces)
        em.rows(traces, start, stop)
        em.frames(traces, float(traces.time[stop - 1]))

    def close(self) -> None:
        """Flush and disconnect (returns at once when inactive)."""
        if self._rec is not None:
            self._rec.disconnect()
            self._rec = self._em = None

    def __enter__(self) -> LiveStream:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
