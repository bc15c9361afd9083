"""Funnel controller (FC), MIMO and SISO, with the discrete-time guard.

Gain (7) ``α = Ψ / (∂F − ‖e‖)`` and law (5) ``u = α·e``; MIMO: one gain (Euclidean norm), SISO:
one per channel. Guard (spec §3): the distance is floored at ``floor_fraction·∂F`` and α capped at
``alpha_max``; every sample with ``‖e‖ ≥ ∂F`` is recorded as a violation. ∂F = ∞ gives α = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._checks import batch, positive, scalar
from ..errors import FunnelMjError
from .boundaries import Boundary, ExponentialBoundary
from .rules import MAX_CHANNELS, funnel_margin

FloatArray = NDArray[np.float64]

MIMO_CHANNEL = -1
"""Channel index recorded for a MIMO violation (the norm of all channels)."""


def funnel_gain(
    psi: ArrayLike,
    boundary: ArrayLike,
    norm_e: ArrayLike,
    *,
    floor_fraction: float = 1e-3,
    alpha_max: float = np.inf,
) -> FloatArray:
    """Guarded funnel gain ``min(Ψ / max(∂F − ‖e‖, floor·∂F), α_max)``; 0 where ∂F is infinite.

    The arithmetic is :func:`~funnel_mj.controllers.funnel_kernels.guarded_gain`, the kernel
    the controllers and the compiled loop use.

    Args:
        psi: scaling Ψ > 0 (output unit per error unit times error unit).
        boundary: ∂F > 0 (may be +inf).
        norm_e: ‖e‖ ≥ 0.
        floor_fraction: distance floor as a fraction of ∂F, in (0, 1).
        alpha_max: gain cap (> 0, may be +inf).

    Returns:
        α ≥ 0, finite, of the broadcast shape of the three arrays.
    """
    from . import funnel_kernels as fk

    arrays = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (psi, boundary, norm_e))
    )
    p, f, n = (np.ascontiguousarray(a).reshape(-1) for a in arrays)
    out = np.empty(p.shape)
    fk.gain_flat(p, f, n, float(floor_fraction), float(alpha_max), out)
    return out.reshape(arrays[0].shape)


@dataclass
class ViolationLog:
    """Every sample where the error reached or left the funnel (or ERC tube).

    Attributes:
        time: sample time [s] of each violation.
        sim: simulation index.
        channel: channel index (``MIMO_CHANNEL`` for the MIMO norm).
        margin: ∂F − ‖e‖ (≤ 0) at that sample, error unit.
    """

    time: list[float] = field(default_factory=list)
    sim: list[int] = field(default_factory=list)
    channel: list[int] = field(default_factory=list)
    margin: list[float] = field(default_factory=list)

    def record(self, t: float, margin: FloatArray, channel_map: NDArray[np.int64] | None) -> None:
        """Append the entries of ``margin`` (nsim, k) that are ≤ 0."""
        sims, chans = np.nonzero(margin <= 0.0)
        for s, c in zip(sims.tolist(), chans.tolist(), strict=True):
            self.time.append(t)
            self.sim.append(s)
            self.channel.append(int(channel_map[c]) if channel_map is not None else c)
            self.margin.append(float(margin[s, c]))

    @classmethod
    def from_margins(cls, time: FloatArray, margin: FloatArray, mimo: bool = False) -> ViolationLog:
        """The log of one simulation's samples whose ``margin`` (rows, k) is ≤ 0, at sample
        times ``time`` (rows,) [s]; ``mimo``: every entry on channel ``MIMO_CHANNEL``."""
        rows, chans = np.nonzero(margin <= 0.0)
        return cls(
            time=[float(x) for x in time[rows]],
            sim=[0] * rows.size,
            channel=[MIMO_CHANNEL if mimo else int(c) for c in chans],
            margin=[float(x) for x in margin[rows, chans]],
        )

    @classmethod
    def from_traces(cls, tr: Any, mimo: bool) -> ViolationLog:
        """The funnel violations of a run, recomputed from its traces (``funnel/boundary_upper``,
        ``funnel/error``; MIMO: its norm column) with the controller's own margin."""
        f, e = tr["funnel/boundary_upper"], tr["funnel/error"]
        return cls.from_margins(tr.time, funnel_margin(f, e[:, -1:] if mimo else np.abs(e)), mimo)

    def __len__(self) -> int:
        return len(self.time)

    def count(self, nsim: int) -> NDArray[np.int64]:
        """Violations per simulation, shape (nsim,)."""
        return np.bincount(np.asarray(self.sim, dtype=np.int64), minlength=nsim)


@dataclass(frozen=True)
class FunnelParams:
    """Parameters of a funnel controller.

    Attributes:
        psi: scaling Ψ > 0, scalar or per gain (MIMO: scalar; SISO: per channel).
        mode: ``"mimo"`` (one gain, Euclidean norm) or ``"siso"`` (one gain per channel).
        alpha_max: gain cap > 0 (``inf`` = only the distance floor guards).
        floor_fraction: distance floor as a fraction of ∂F, in (0, 1).
        restart_f0_factor: when set, ∂F0 is re-chosen at reset and at every restart as
            ``factor·‖e‖ + ∂F∞`` (two-mass profile with reference steps); requires an
            ExponentialBoundary.
    """

    psi: float | tuple[float, ...] = 1.0
    mode: Literal["mimo", "siso"] = "mimo"
    alpha_max: float = np.inf
    floor_fraction: float = 1e-3
    restart_f0_factor: float | None = None

    def __post_init__(self) -> None:
        positive("funnel.psi", self.psi)
        if self.mode not in ("mimo", "siso"):
            raise FunnelMjError(f"funnel.mode = {self.mode!r}: allowed values are 'mimo', 'siso'")
        if not self.alpha_max > 0:
            raise FunnelMjError(f"funnel.alpha_max = {self.alpha_max!r}: allowed range is > 0")
        ff = scalar("funnel.floor_fraction", self.floor_fraction)
        if not 0 < ff < 1:
            raise FunnelMjError(f"funnel.floor_fraction = {ff!r}: allowed range is (0, 1)")
        if self.restart_f0_factor is not None and not self.restart_f0_factor > 1:
            raise FunnelMjError(
                f"funnel.restart_f0_factor = {self.restart_f0_factor!r}: allowed range is > 1"
            )


class FunnelController:
    """Batch-vectorised funnel controller ``u = α(t)·e(t)``.

    Args:
        params: controller parameters.
        boundary: the funnel boundary (parameters broadcast over (nsim, k)).
        n_channels: number of error channels m.

    The controller's time origin is its last (re)start; ``step`` takes the run time ``t``.
    """

    #: its signals hold the customer's funnel ∂F_des beside the boundary it applies
    customer_funnel = False

    def __init__(self, params: FunnelParams, boundary: Boundary, n_channels: int) -> None:
        self.params = params
        self.n_channels = int(n_channels)
        self.n_gains = 1 if params.mode == "mimo" else self.n_channels
        if params.mode == "mimo" and self.n_channels > MAX_CHANNELS:
            raise FunnelMjError(
                f"funnel.mode = 'mimo' with {self.n_channels} channels: at most {MAX_CHANNELS} "
                "(use mode = 'siso')"
            )
        psi = np.asarray(params.psi, dtype=np.float64)
        if psi.ndim > 1 or (psi.ndim == 1 and psi.shape[0] != self.n_gains):
            raise FunnelMjError(
                f"funnel.psi: expected a scalar or shape ({self.n_gains},) for mode "
                f"{params.mode!r}, got shape {psi.shape}"
            )
        self._psi = np.broadcast_to(psi, (self.n_gains,)).copy()
        if params.restart_f0_factor is not None and not isinstance(boundary, ExponentialBoundary):
            raise FunnelMjError(
                "funnel.restart_f0_factor needs an exponential boundary, got "
                f"{type(boundary).__name__}"
            )
        self._template = boundary
        from . import funnel_kernels  # numba: compiled (or loaded from its cache) only where used

        self._k = funnel_kernels
        self._exp = boundary if isinstance(boundary, ExponentialBoundary) else None
        self.boundary: Boundary = boundary
        self._channel_map = (
            np.array([MIMO_CHANNEL], dtype=np.int64) if params.mode == "mimo" else None
        )
        self.reset()

    def reset(self, nsim: int = 1) -> None:
        """Fresh state for ``nsim`` simulations (violations cleared, time origin 0)."""
        self.nsim = int(nsim)
        self.t_start = np.zeros((self.nsim, 1))
        self.boundary = self._template
        self.violations = ViolationLog()
        self._pending_restart = self.params.restart_f0_factor is not None
        self.signals: dict[str, FloatArray] = {}

    def restart(self, t: float) -> None:
        """Restart the funnel at run time ``t`` (time origin moves; ∂F0 re-chosen if configured)."""
        self.t_start[:] = t
        self._pending_restart = self.params.restart_f0_factor is not None

    def carry_on(self, elapsed: float) -> None:
        """Keep the funnel (its ∂F0 and width) for a run that starts ``elapsed`` [s] after the
        time origin's run time 0: the origin moves back by ``elapsed``; fresh violation log."""
        self.t_start -= elapsed
        self.violations = ViolationLog()
        self.signals = {}

    def norm(self, e: FloatArray) -> FloatArray:
        """‖e‖ per gain: (nsim, 1) Euclidean for MIMO, (nsim, m) absolute for SISO."""
        err = np.ascontiguousarray(e, dtype=np.float64)
        n = np.empty((err.shape[0], 1 if self.params.mode == "mimo" else err.shape[1]))
        if not self._k.fc_norm_batch(self.params.mode == "mimo", err, n):
            raise FunnelMjError(f"funnel error is not finite: {err!r}")
        return n

    def step(self, t: float, e: ArrayLike) -> FloatArray:
        """Gain and output for error ``e`` (nsim, m) at run time ``t`` [s]; returns u (nsim, m)."""
        err = np.ascontiguousarray(batch("funnel error", e, self.nsim, self.n_channels))
        n = np.empty((self.nsim, self.n_gains))
        if not self._k.fc_norm_batch(self.params.mode == "mimo", err, n):
            raise FunnelMjError(f"funnel error at t = {t:.6g} s is not finite: {err!r}")
        if self._pending_restart and self._exp is not None:
            f_inf = np.ascontiguousarray(np.broadcast_to(self._exp.f_inf, n.shape))
            f0 = np.empty_like(n)
            self._k.restart_f0_batch(float(self.params.restart_f0_factor or 0.0), n, f_inf, f0)
            self.boundary = self._exp.with_f0(f0)
            self._pending_restart = False
        tau = t - self.t_start
        f = np.broadcast_to(self.boundary.value(tau), n.shape)
        return self._feedback(t, f, n, err)

    def _feedback(self, t: float, f: FloatArray, n: FloatArray, err: FloatArray) -> FloatArray:
        """Violations against boundary ``f``, gain α and u = α·e; sets ``signals``."""
        f = np.ascontiguousarray(f, dtype=np.float64)
        err = np.ascontiguousarray(err, dtype=np.float64)
        alpha, u = np.empty_like(n), np.empty_like(err)
        p = self.params
        self._k.fc_output_batch(
            p.mode == "mimo", self._psi, float(p.floor_fraction), float(p.alpha_max), f, n, err,
            alpha, u,
        )  # fmt: skip
        margin = funnel_margin(f, n)
        if np.any(margin <= 0.0):
            self.violations.record(t, margin, self._channel_map)
        self.signals = {
            "error": err.copy(),
            "error_norm": n.copy(),
            "boundary": f.copy(),
            "distance": margin,
            "gain": alpha,
            "psi": np.broadcast_to(self._psi, alpha.shape).copy(),
            "u": u,
        }
        return u.copy()
