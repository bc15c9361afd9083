"""Rerun recordings of a run: a headless ``.rrd`` file and an optional live stream.

The only module importing rerun. Every signal of a :class:`~funnel_mj.engine.traces.Traces` becomes
a ``Scalars`` entity at its own name (``tracking/reference``, ``funnel/gain`` …), one chunk per
entity on a ``sim_time`` duration timeline (integer nanoseconds) plus a ``step`` sequence; a
file's chunks go to rerun in one ``send_chunks`` call. Series names and colours are static
``SeriesLines``; the MuJoCo model's geometry is static under ``world/<body>/<geom>`` and the body
poses are temporal ``Transform3D`` columns on ``world/<body>``. A default blueprint (tabs
Tracking, Funnel, Inputs, Servo, 3D, Documents) is stored with the data; it and the static
chunks are reused for later files of the same layout (:mod:`._cache`).
"""

from ._emit import _Emitter as _Emitter
from ._emit import recording_written as recording_written
from ._emit import write_recording as write_recording
from ._style import Kind as Kind
from .live import LiveStream as LiveStream
