"""The package's base exception: bad input and failed runs, each as one line."""

from __future__ import annotations

from typing import Any


class FunnelMjError(ValueError):
    """Raised for every invalid input: the message names the key, the value and what is allowed.

    A run that stopped part-way (a non-finite error; a MuJoCo warning raises the subclass
    :class:`~funnel_mj.SimulationError`) raises it with ``rows_done`` (the control samples it
    completed) and, from :func:`~funnel_mj.runner.simulation.simulate`, ``partial``: the run's
    result up to there.
    """

    rows_done: int = 0
    partial: Any = None
