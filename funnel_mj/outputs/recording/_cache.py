"""Reuse of a recording's default blueprint between runs of the same layout in one process.

The blueprint (many small chunks, each a ``rec.log`` call) is a large share of a recording's
cost and a pure function of the signal layout, the document names, the kind and the camera frame.
Once a layout has been written twice, its blueprint chunks are read back from that file and later
files send them in one ``send_chunks`` call; the first file of a layout pays nothing extra.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any

import rerun as rr
from rerun import bindings
from rerun.chunk import Chunk, RrdReader
from rerun.recording_stream import RecordingStream

from ...engine.traces import Traces

_MAX_LAYOUTS = 8  # cached blueprints kept (least recently used dropped)
_BLUEPRINTS: OrderedDict[Hashable, list[Chunk]] = OrderedDict()
_SEEN: set[Hashable] = set()


def blueprint_key(
    traces: Traces, *, application_id: str, kind: str, world: bool, documents: list[str], model: Any
) -> Hashable:
    """Everything :func:`funnel_mj.outputs.recording._style._blueprint` reads, as a hashable key."""
    layout = tuple((n, tuple(traces.channels[n])) for n in traces.signals)
    eye = None
    if model is not None:
        eye = (tuple(float(c) for c in model.stat.center), float(model.stat.extent))
    return (application_id, kind, world, tuple(documents), layout, eye)


def cached(key: Hashable) -> list[Chunk] | None:
    """The blueprint chunks of ``key``, or None when that layout has not been read back yet."""
    chunks = _BLUEPRINTS.get(key)
    if chunks is not None:
        _BLUEPRINTS.move_to_end(key)
    return chunks


def save_with(
    rec: rr.RecordingStream, path: Path, application_id: str, chunks: list[Chunk]
) -> None:
    """``rec.save(path, default_blueprint=...)`` with the blueprint given as its chunks.

    Does what ``rerun.sinks.save`` does (a fresh blueprint stream whose memory storage becomes
    the file's default blueprint), with one ``send_chunks`` call instead of one ``log`` per
    blueprint entity.
    """
    stream = RecordingStream._from_native(
        bindings.new_blueprint(
            application_id=application_id,
            make_default=False,
            make_thread_default=False,
            default_enabled=True,
        )
    )
    memory = stream.memory_recording()
    stream.send_chunks(chunks)
    stream.flush()
    bindings.save(
        path=str(path), default_blueprint=memory.storage, recording=rec.to_native(),
        write_footer=True,
    )  # fmt: skip


def remember(key: Hashable, path: Path) -> None:
    """After a complete file of layout ``key``: note it, and on its second sighting cache it."""
    if key not in _SEEN:
        if len(_SEEN) > 64 * _MAX_LAYOUTS:
            _SEEN.clear()
        _SEEN.add(key)
        return
    reader = RrdReader(path)
    (entry,) = reader.blueprints()
    _BLUEPRINTS[key] = reader.stream(store=entry).to_chunks()
    while len(_BLUEPRINTS) > _MAX_LAYOUTS:
        _BLUEPRINTS.popitem(last=False)


def clear() -> None:
    """Forget every cached blueprint, style and geometry (tests)."""
    _BLUEPRINTS.clear()
    _SEEN.clear()
    for cache in _STATIC.values():
        cache.clear()


_STATIC: dict[str, OrderedDict[Hashable, Any]] = {"style": OrderedDict(), "geometry": OrderedDict()}
_MAX_STATIC = {"style": 256, "geometry": 4}  # a mesh-heavy model's geometry can be megabytes


def memo(kind: str, key: Hashable, build: Callable[[], Any]) -> Any:
    """``build()`` once per ``key`` of ``kind`` (LRU): a model's geometry or a series style.

    A chunk carries no recording id, so the same chunk object goes into any number of files.
    """
    cache = _STATIC[kind]
    if key in cache:
        cache.move_to_end(key)
        return cache[key]
    value = cache[key] = build()
    while len(cache) > _MAX_STATIC[kind]:
        cache.popitem(last=False)
    return value
