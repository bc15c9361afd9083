"""Complete funnel-type control laws: auxiliary output → FC or ERC → PI → (+ active damping).

``FunnelLaw`` composes the parts of Fig. 4 into a :class:`~funnel_mj.controllers.base.ControlLaw`
the runner can step: the auxiliary output turns the measurement into the error the funnel core
works on, the optional PI block follows, and for the two-mass servo active damping is added.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .._checks import finite
from ..errors import FunnelMjError
from . import funnel_traces
from .auxiliary import ActiveDamping, RobotAuxOutput, TwoMassAuxOutput
from .base import BoolArray, ControlLaw, FloatArray, Signals
from .erc import ErcController
from .funnel import FunnelController, ViolationLog
from .pi import PIExtension, PIParams
from .rules import restarts_done
from .state_aux import StateAuxOutput


class FunnelLaw(ControlLaw):
    """FC or ERC on an auxiliary output, optionally followed by PI and active damping.

    Args:
        aux: auxiliary output (robot ``K_P q + K_D q̇`` or two-mass ``kᵀx``).
        core: a :class:`FunnelController` (MIMO/SISO) or :class:`ErcController`.
        dt: controller sample period [s].
        pi: PI-like extension parameters, or None for a pure funnel controller.
        damping: active damping (two-mass servo), or None.
        restart_times: run times [s] at which the funnel / error reference restarts (e.g. at
            the reference steps of the two-mass profile), strictly increasing.
    """

    def __init__(
        self,
        aux: RobotAuxOutput | TwoMassAuxOutput | StateAuxOutput,
        core: FunnelController | ErcController,
        dt: float,
        *,
        pi: PIParams | None = None,
        damping: ActiveDamping | None = None,
        restart_times: Sequence[float] = (),
    ) -> None:
        n = aux.n if isinstance(aux, RobotAuxOutput) else 1
        if core.n_channels != n:
            raise FunnelMjError(
                f"controller: the funnel core has {core.n_channels} channels but the auxiliary "
                f"output has {n}"
            )
        super().__init__(n, dt)
        self.aux = aux
        self.core = core
        self.pi = PIExtension(pi, n, dt) if pi is not None else None
        self.damping = damping
        rt = finite("controller.restart_times", list(restart_times)).reshape(-1)
        if rt.size and (np.any(np.diff(rt) <= 0) or rt[0] <= 0):
            raise FunnelMjError(
                f"controller.restart_times = {rt.tolist()}: must be > 0 and strictly increasing"
            )
        self.restart_times = rt
        self.reset()

    @property
    def violations(self) -> ViolationLog:
        """Funnel (or tube) violations of the current run."""
        return self.core.violations

    def traces(self, joints: list[str]) -> dict[str, list[str]]:
        """The funnel's traces (:func:`.funnel_traces.channels`)."""
        core = self.core
        if isinstance(core, ErcController):
            return funnel_traces.channels(joints, False, erc=True)
        mimo, customer = core.params.mode == "mimo", core.customer_funnel
        return funnel_traces.channels(joints, mimo, customer=customer)

    def trace_row(self, signals: dict[str, FloatArray], row: int) -> None:
        funnel_traces.row(self.signals, signals, row)

    def check_initial(
        self,
        meas: Signals,
        ref: Signals,
        key: str = "controller.boundary.f0",
        si_per_unit: float = 1.0,
    ) -> None:
        """Reject a funnel that does not contain the initial error (∂F0 ≤ ‖e(0)‖).

        Args:
            meas: measurement at the start.
            ref: reference at the start.
            key: the boundary key as the user wrote it (e.g. ``controller.boundary.f0_deg``).
            si_per_unit: SI value of one unit of ``key`` (π/180 for ``_deg``); the message
                quotes the values in that unit.

        Raises:
            FunnelMjError: naming ∂F0, ‖e(0)‖ and the allowed range.
        """
        core = self.core
        if not isinstance(core, FunnelController) or core._pending_restart:
            return  # ERC's tube and a restarted funnel contain e(0) by construction
        n = core.norm(self.aux.error(meas, ref))
        carried = np.any(core.t_start != 0.0)  # a funnel carried over a settle phase: ∂F(0)
        f0 = np.broadcast_to(
            core.boundary.value(-core.t_start) if carried else core.boundary.initial(), n.shape
        )
        if np.any(n >= f0):
            f, e = float(np.min(f0)) / si_per_unit, float(np.max(n)) / si_per_unit
            unit = " (SI units)" if si_per_unit == 1.0 and "_" not in key.rsplit(".", 1)[-1] else ""
            raise FunnelMjError(
                f"{key} = {f:.6g}: the funnel must contain the initial error ||e(0)|| = "
                f"{e:.6g}{unit}; allowed {key.rsplit('.', 1)[-1]} > {e:.6g}"
            )

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh state for ``nsim`` simulations; the PI integral holds ``u0`` at t = 0."""
        self.nsim = int(nsim)
        self.core.reset(self.nsim)
        if self.pi is not None:
            self.pi.reset(self.nsim, self._u0(self.nsim, u0))
        self._next_restart = 0
        self.signals = {}

    def restart_clock(self) -> None:
        """Fresh funnel / ERC core and restart schedule; PI integral and damping carry over."""
        self.core.reset(self.nsim)
        self._next_restart = 0
        self.signals = {}

    def continue_clock(self, elapsed: float) -> None:
        """The funnel / ERC core goes on (time origin ``elapsed`` [s] back) with a fresh
        violation log and restart schedule; PI integral and damping carry over."""
        self.core.carry_on(elapsed)
        self._next_restart = 0
        self.signals = {}

    def step(
        self,
        t: float,
        meas: Signals,
        ref: Signals,
        saturated: BoolArray | None = None,
    ) -> FloatArray:
        """One sample: error → FC/ERC → PI → + damping; returns the command (nsim, n)."""
        for i in range(self._next_restart, int(restarts_done(self.restart_times, t))):
            self.core.restart(float(self.restart_times[i]))
            self._next_restart = i + 1
        e = self.aux.error(meas, ref)
        u = self.core.step(t, e)
        u_pi = self.pi.step(u, saturated) if self.pi is not None else u
        command = u_pi
        signals = dict(self.core.signals)
        if self.damping is not None:
            u_d = self.damping.torque(meas)
            command = u_pi + u_d
            signals["u_damping"] = u_d
        signals["u_pi"] = u_pi
        signals["command"] = command
        self.signals = signals
        return np.asarray(command.copy())
