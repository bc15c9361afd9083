"""Rerun recordings of a run: a headless ``.rrd`` file and an optional live stream.

The only package importing rerun. Every signal becomes a ``Scalars`` entity at its own name on a
``sim_time`` timeline (integer ns) plus ``step``; the model's geometry and body poses go under
``world/``, and a default blueprint is stored with the data (``docs/howto/reading-runs.md``).
"""

from ._emit import _Emitter as _Emitter
from ._emit import recording_written as recording_written
from ._emit import write_recording as write_recording
from ._style import Kind as Kind
from .live import LiveStream as LiveStream
