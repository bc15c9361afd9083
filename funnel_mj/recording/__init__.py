"""Rerun recordings of a run: a headless ``.rrd`` file and an optional live stream.

The only module importing rerun. Every signal of a :class:`~funnel_mj.traces.Traces` becomes a
``Scalars`` entity at its own name (``tracking/reference``, ``funnel/gain`` …), sent with
``send_columns`` on a ``sim_time`` duration timeline (integer nanoseconds) plus a ``step``
sequence. Series names and colours are static ``SeriesLines``; the MuJoCo model's geometry is
static under ``world/<body>/<geom>`` and the body poses are temporal ``Transform3D`` columns on
``world/<body>``. A default blueprint (tabs Tracking, Funnel, Inputs, Servo, 3D, Documents) is
stored with the data.
"""

from ._emit import _Emitter as _Emitter
from ._emit import write_recording as write_recording
from ._style import Kind as Kind
from .live import LiveStream as LiveStream
