"""The control-law interface every controller in funnel_mj implements.

A law is batch-vectorised (leading simulation axis ``nsim``; one run is ``nsim = 1``), owns its
state (``reset`` replaces it), is stepped once per controller sample and exposes the internal
signals of its last step in ``signals`` (name -> (nsim, k) array) for metrics and logging.
"""

from __future__ import annotations

import abc
from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from .._checks import batch, positive
from ..errors import FunnelMjError

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
Signals = Mapping[str, FloatArray]


class ControlLaw(abc.ABC):
    """Base class of the batch-vectorised control laws.

    Args:
        n_channels: number of actuated channels (columns of the output).
        dt: controller sample period [s] (integrators use it).
    """

    def __init__(self, n_channels: int, dt: float) -> None:
        if int(n_channels) < 1:
            raise FunnelMjError(f"n_channels = {n_channels!r}: allowed range is >= 1")
        self.n_channels = int(n_channels)
        self.dt = float(positive("dt", dt))
        self.nsim = 1
        self.signals: dict[str, FloatArray] = {}

    @abc.abstractmethod
    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Start a fresh run of ``nsim`` simulations.

        Args:
            nsim: batch size.
            u0: output the integrators should hold at t = 0, shape (nsim, n_channels)
                (e.g. the current that holds the arm against gravity); zero when None.
        """

    @abc.abstractmethod
    def step(
        self,
        t: float,
        meas: Signals,
        ref: Signals,
        saturated: BoolArray | None = None,
    ) -> FloatArray:
        """One controller sample.

        Args:
            t: time since the start of the run [s].
            meas: measured signals, named (nsim, k) arrays. Arm (per joint, motor side, link
                units): ``"pos"`` [rad], ``"vel"`` [rad/s]. Two-mass servo: ``"omega_m"``
                [rad/s], ``"twist"`` [rad], ``"omega_a"`` [rad/s], each (nsim, 1).
            ref: reference signals. Arm: ``"pos"``, ``"vel"`` (optionally ``"acc"``); servo:
                ``"omega_a"`` (nsim, 1).
            saturated: per-channel flags of the previous sample's actuator saturation, used by
                anti-windup; None means not saturated.

        Returns:
            The command, a fresh (nsim, n_channels) float64 array.
        """

    def traces(self, joints: list[str]) -> dict[str, list[str]]:
        """The trace signals this law writes beside the plant's and the input's: name →
        channel labels (``joints``: the input's). No signals by default."""
        return {}

    def trace_row(self, signals: dict[str, FloatArray], row: int) -> None:
        """Its :attr:`signals` of the last sample into row ``row`` of the traces
        :meth:`traces` declares (``signals``: the run's trace arrays by name)."""
        return None

    def restart_clock(self) -> None:
        """Start the clock at t = 0 again after a settle phase, keeping integrators and filters.

        Funnel boundaries and reference restarts begin afresh; the default keeps everything.
        """
        return None

    def continue_clock(self, elapsed: float) -> None:
        """Go on at t = 0 with the clock that ran ``elapsed`` [s] before (``handover =
        "continuous"``): funnels keep their width and decay on. Laws without a funnel: the same
        as :meth:`restart_clock`.
        """
        self.restart_clock()

    # helpers for subclasses -------------------------------------------------------------
    def _u0(self, nsim: int, u0: FloatArray | None) -> FloatArray:
        if u0 is None:
            return np.zeros((nsim, self.n_channels))
        return batch("u0", u0, nsim, self.n_channels).copy()

    def _get(self, signals: Signals, key: str, where: str) -> FloatArray:
        try:
            value = signals[key]
        except KeyError:
            raise FunnelMjError(
                f"{type(self).__name__}: {where} has no signal {key!r}; got {sorted(signals)}"
            ) from None
        return batch(f"{where}[{key!r}]", value, self.nsim, self.n_channels)
