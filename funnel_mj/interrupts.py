"""Ctrl-C and SIGTERM: a run stops cleanly, leaving no output or only complete files.

Three pieces, used by the command line and by :func:`funnel_mj.outputs.run_folder.write_run`:

* :func:`install` makes SIGTERM behave like Ctrl-C (a ``KeyboardInterrupt`` in the main thread),
  so a ``kill`` unwinds the same ``finally`` blocks.
* :func:`deferred` holds both signals while an output folder is being written (the ``.rrd`` is
  encoded in a second thread that a ``KeyboardInterrupt`` cannot reach): the folder is finished,
  then the interrupt is raised. Without it an interrupt left ``.tmp`` files and a folder without
  ``summary.json``, and an interpreter exiting under a live Rerun thread could abort with
  ``terminate called without an active exception``.
* :func:`block` ignores both signals once a command has finished, so a late signal cannot turn a
  complete run into a killed process.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType

INTERRUPTED = 130  # the shell's code for a process ended by SIGINT (128 + 2)
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt


def install() -> None:
    """SIGTERM raises ``KeyboardInterrupt`` as SIGINT does (main thread only; else a no-op)."""
    if _main_thread():
        signal.signal(signal.SIGTERM, _raise)


@contextmanager
def deferred() -> Iterator[None]:
    """Hold SIGINT/SIGTERM inside the block; raise ``KeyboardInterrupt`` after it if one came."""
    if not _main_thread():
        yield
        return
    pending: list[int] = []
    old = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in _SIGNALS}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
    if pending:
        raise KeyboardInterrupt


def block() -> None:
    """Ignore SIGINT/SIGTERM for the rest of the process (its work is done and written).

    ``SIG_IGN`` rather than a thread's signal mask: the signal may be delivered to any thread
    (Rerun's, tqdm's), and Python resets its own handlers to the default while finalising.
    """
    if _main_thread():
        for s in _SIGNALS:
            signal.signal(s, signal.SIG_IGN)
