"""Funnel control for relative degree r without an auxiliary output (Berger, Ilchmann, Ryan 2021).

``e_1 = φ e``, ``e_{k+1} = φ (T^k e^{(k)}) + α(‖e_k‖²) e_k``, ``u = −k_u α(‖e_r‖²) e_r`` with
φ = 1/ψ and α(s) = 1/(1 − s); the time unit T and the input scale k_u are exact reparametrisations.
Error derivatives come from measured signals. Source, what was checked and the discrete-time guard:
``docs/funnel_family.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from .._checks import positive, scalar
from ..errors import FunnelMjError
from . import funnel_traces
from .base import BoolArray, ControlLaw, FloatArray, Signals
from .boundaries import Boundary, ExponentialBoundary
from .funnel import MIMO_CHANNEL, ViolationLog
from .pi import PIExtension, PIParams
from .rules import restarts_done


def alpha(s: FloatArray, floor: float = 0.0) -> FloatArray:
    """α(s) = 1/(1 − s) on [0, 1), the argument clipped at ``1 − floor`` (floor in [0, 1))."""
    return np.asarray(1.0 / (1.0 - np.minimum(s, 1.0 - floor)))


def error_variables(
    phi: FloatArray,
    derivs: list[FloatArray],
    *,
    mimo: bool,
    time_unit: float = 1.0,
    floor: float = 0.0,
) -> tuple[list[FloatArray], list[FloatArray], list[FloatArray]]:
    """The recursion e_1 … e_r of BIR21 for errors and their derivatives ``derivs``.

    Args:
        phi: φ = 1/ψ, broadcastable to the norms (nsim, 1) MIMO or (nsim, m) SISO.
        derivs: [e, ė, …, e^{(r−1)}], each (nsim, m) (e = y − y_ref).
        mimo: Euclidean norm over channels (True) or per channel (False).
        time_unit: T [s]; the k-th derivative is weighted by T^k.
        floor: α's argument clipped at 1 − floor.

    Returns:
        (e_k list, ‖e_k‖ list, α(‖e_k‖²) list), k = 1 … r.
    """
    es: list[FloatArray] = []
    norms: list[FloatArray] = []
    alphas: list[FloatArray] = []
    for k, d in enumerate(derivs):
        e_k = phi * (time_unit**k * d) if k == 0 else phi * (time_unit**k * d) + alphas[-1] * es[-1]
        n = np.sqrt(np.sum(e_k * e_k, axis=1, keepdims=True)) if mimo else np.abs(e_k)
        es.append(e_k)
        norms.append(n)
        alphas.append(alpha(n * n, floor))
    return es, norms, alphas


@dataclass(frozen=True)
class RelDegParams:
    """Parameters of the relative-degree-r funnel controller (and of the sampled-data variant).

    Attributes:
        relative_degree: r ≥ 1, at most the plant output's relative degree.
        mode: ``"mimo"`` (Euclidean norms) or ``"siso"`` (one recursion per joint).
        gain_a: k_u > 0, output unit per unit of e_r (A for the arm).
        time_unit_s: T > 0 [s], weight T^k on the k-th error derivative (1 = source as printed).
        floor: α's argument is clipped at 1 − floor, in (0, 1).
    """

    relative_degree: int = 2
    mode: Literal["mimo", "siso"] = "mimo"
    gain_a: float = 1.0
    time_unit_s: float = 1.0
    floor: float = 1e-3

    def __post_init__(self) -> None:
        r = self.relative_degree
        if isinstance(r, bool) or not isinstance(r, int) or r < 1:
            raise FunnelMjError(
                f"controller.relative_degree = {r!r}: allowed values are integers >= 1"
            )
        if self.mode not in ("mimo", "siso"):
            raise FunnelMjError(
                f"controller.mode = {self.mode!r}: allowed values are 'mimo', 'siso'"
            )
        positive("controller.gain_a", self.gain_a)
        positive("controller.time_unit_s", self.time_unit_s)
        f = scalar("controller.floor", self.floor)
        if not 0 < f < 1:
            raise FunnelMjError(f"controller.floor = {f!r}: allowed range is (0, 1)")


#: measured derivative signals per plant output: (position-like, its derivatives, …)
ARM_SIGNALS = ("pos", "vel")


class FamilyLaw(ControlLaw):
    """Shared part of the BIR21 law and its sampled-data variant (error variables, funnel log).

    Args:
        params: parameters.
        boundary: the funnel ψ(t) on the output error (broadcast over (nsim, k)).
        n_channels: outputs m = inputs.
        dt: controller sample period [s].
        plant_relative_degree: relative degree of the plant output (arm motor side: 2).
        signals: names of the measured output and its derivatives (``meas``/``ref`` keys).
        pi: optional PI-like extension after the law (as for the auxiliary-output FC).
        derivative_tc_s: when the plant measures one derivative fewer than r − 1 needs, the
            missing one is estimated by a first-order filtered derivative (DT1, time constant
            [s]) of the highest measured signal; the reference's derivative is taken as 0
            (step references). Labelled in the docs: an estimate, not a measurement.
        restart_times: run times [s] at which the funnel restarts (reference steps).
        f0_factor: at reset and at every restart ψ(0) = f0_factor·‖e‖ + ψ∞ (exponential ψ).
    """

    def __init__(
        self,
        params: RelDegParams,
        boundary: Boundary,
        n_channels: int,
        dt: float,
        *,
        plant_relative_degree: int = 2,
        signals: tuple[str, ...] = ARM_SIGNALS,
        pi: PIParams | None = None,
        derivative_tc_s: float | None = None,
        restart_times: Sequence[float] = (),
        f0_factor: float | None = None,
    ) -> None:
        super().__init__(n_channels, dt)
        r = params.relative_degree
        if r > plant_relative_degree:
            raise FunnelMjError(
                f"controller.relative_degree = {r}: larger than the plant output's relative "
                f"degree {plant_relative_degree}; allowed 1 … {plant_relative_degree}"
            )
        missing = r - len(signals)
        if missing > (0 if derivative_tc_s is None else 1):
            raise FunnelMjError(
                f"controller.relative_degree = {r}: needs {r - 1} measured derivatives, the "
                f"plant measures {list(signals)}; controller.derivative_tc_s estimates one"
            )
        if f0_factor is not None and not isinstance(boundary, ExponentialBoundary):
            raise FunnelMjError("controller.boundary.f0_factor needs an exponential boundary")
        tc = None if missing <= 0 else float(positive("derivative_tc_s", derivative_tc_s))
        self.derivative_tc = tc
        self.restart_times = np.sort(np.asarray(list(restart_times), dtype=np.float64))
        self.f0_factor = f0_factor
        self._template = boundary
        self.params = params
        self.boundary = boundary
        self.mimo = params.mode == "mimo"
        self.n_gains = 1 if self.mimo else self.n_channels
        self.keys = signals[: min(r, len(signals))]
        self.pi = PIExtension(pi, self.n_channels, self.dt) if pi is not None else None
        self._channel_map = np.array([MIMO_CHANNEL], dtype=np.int64) if self.mimo else None
        self.reset()

    def traces(self, joints: list[str]) -> dict[str, list[str]]:
        """e, ψ, the funnel and PI outputs and the ‖e_k‖ per gain (:mod:`.funnel_traces`)."""
        return funnel_traces.channels(joints, self.mimo, e_k=self.params.relative_degree)

    def trace_row(self, signals: dict[str, FloatArray], row: int) -> None:
        funnel_traces.row(self.signals, signals, row)

    def reset(self, nsim: int = 1, u0: FloatArray | None = None) -> None:
        """Fresh state for ``nsim`` simulations; a PI block holds ``u0`` at t = 0."""
        self.nsim = int(nsim)
        self.violations = ViolationLog()
        self.intermediate_exits = np.zeros(self.nsim, dtype=np.int64)
        self.initial_norms: list[FloatArray] | None = None
        self.boundary = self._template
        self._t0, self._next_restart = 0.0, 0
        self._pending = self.f0_factor is not None
        self._filt: FloatArray | None = None
        self.estimate_placeholders: list[float] = []
        if self.pi is not None:
            self.pi.reset(self.nsim, self._u0(self.nsim, u0))
        self.signals = {}

    def restart_clock(self) -> None:
        """Funnel from ψ(0) again and a fresh violation log; PI integral and filter carry over."""
        self.violations = ViolationLog()
        self.intermediate_exits = np.zeros(self.nsim, dtype=np.int64)
        self.initial_norms = None
        self.estimate_placeholders = []
        self.boundary = self._template
        self._t0, self._next_restart = 0.0, 0
        self._pending = self.f0_factor is not None
        self.signals = {}

    def estimate_report(self) -> dict[str, Any] | None:
        """What the DT1 derivative estimate is, and the samples where it is a placeholder
        (``summary.json`` ``derivative_estimate``); None without an estimate."""
        if self.derivative_tc is None:
            return None
        return {
            "signal": f"d/dt {self.keys[-1]} (DT1 estimate, not measured)",
            "tc_s": self.derivative_tc,
            "placeholder_t_s": list(self.estimate_placeholders),
            "placeholder": "0: the filter starts at the first measurement, a derivative needs "
            "two samples",
        }

    def continue_clock(self, elapsed: float) -> None:
        """ψ goes on (time origin ``elapsed`` [s] back, a re-chosen ψ(0) kept) with a fresh
        violation log and restart schedule; PI integral and filter carry over."""
        self.violations = ViolationLog()
        self.intermediate_exits = np.zeros(self.nsim, dtype=np.int64)
        self.initial_norms = None
        self.estimate_placeholders = []
        self._t0 -= elapsed
        self._next_restart = 0
        self.signals = {}

    def check_initial(self, meas: Signals, ref: Signals) -> None:
        """Reject a start with ‖e_k(0)‖ ≥ 1 for some k (the source's initial condition)."""
        _, norms, _ = self._variables(0.0, meas, ref)
        for k, n in enumerate(norms, start=1):
            if np.any(n >= 1.0):
                raise FunnelMjError(
                    f"controller.boundary.f0: the initial error variable ||e_{k}(0)|| = "
                    f"{float(np.max(n)):.6g} must be < 1 (widen f0 or lower time_unit_s)"
                )

    def _variables(
        self, t: float, meas: Signals, ref: Signals
    ) -> tuple[list[FloatArray], list[FloatArray], list[FloatArray]]:
        derivs = [self._get(meas, k, "meas") - self._get(ref, k, "ref") for k in self.keys]
        if self.derivative_tc is not None:
            y = self._get(meas, self.keys[-1], "meas")
            filt = y if self._filt is None else self._filt
            # (1 − e^{−dt/T})/dt instead of 1/T: exact for a ramp (no O(dt/T) bias)
            q = 1.0 - np.exp(-self.dt / self.derivative_tc)
            derivs.append((y - filt) * (q / self.dt))
        if self._pending and isinstance(self._template, ExponentialBoundary):
            e = derivs[0]
            n = np.sqrt(np.sum(e * e, axis=1, keepdims=True)) if self.mimo else np.abs(e)
            f_inf = np.broadcast_to(self._template.f_inf, n.shape)
            self.boundary = self._template.with_f0(float(self.f0_factor or 0.0) * n + f_inf)
        psi = np.broadcast_to(self.boundary.value(t - self._t0), (self.nsim, self.n_gains))
        self._psi_now = np.array(psi, dtype=np.float64)
        p = self.params
        return error_variables(
            1.0 / self._psi_now, derivs, mimo=self.mimo, time_unit=p.time_unit_s, floor=p.floor
        )

    def _raw_output(
        self, es: list[FloatArray], norms: list[FloatArray], alphas: list[FloatArray]
    ) -> tuple[FloatArray, FloatArray]:
        """(u, gain) of the law; subclasses define it."""
        raise NotImplementedError

    def step(
        self, t: float, meas: Signals, ref: Signals, saturated: BoolArray | None = None
    ) -> FloatArray:
        """One sample: error variables → law → optional PI; returns the command (nsim, m)."""
        rt = self.restart_times
        for i in range(self._next_restart, int(restarts_done(rt, t))):
            self._t0, self._pending = float(rt[i]), self.f0_factor is not None
            self._next_restart = i + 1
        es, norms, alphas = self._variables(t, meas, ref)
        self._pending = False
        if self.derivative_tc is not None:  # DT1 state update (as the ERC's filter)
            y = self._get(meas, self.keys[-1], "meas")
            if self._filt is None:  # no earlier sample: this sample's estimate is a placeholder 0
                self.estimate_placeholders.append(float(t))
            filt = y if self._filt is None else self._filt
            self._filt = filt + (y - filt) * (1.0 - np.exp(-self.dt / self.derivative_tc))
        if not all(np.all(np.isfinite(e)) for e in es):
            raise FunnelMjError(f"funnel error variables at t = {t:.6g} s are not finite")
        if self.initial_norms is None:
            self.initial_norms = [n.copy() for n in norms]
        psi = self._psi_now
        err = -es[0] * psi  # e = ref − y (the testbed's sign) [rad]
        n_e = norms[0] * psi
        margin = psi - n_e
        if np.any(margin <= 0.0):
            self.violations.record(t, margin, self._channel_map)
        for n in norms[1:]:
            self.intermediate_exits += np.any(n >= 1.0, axis=1)
        u, gain = self._raw_output(es, norms, alphas)
        command = self.pi.step(u, saturated) if self.pi is not None else u
        self.signals = {
            "error": err,
            "error_norm": n_e,
            "boundary": psi.copy(),
            "distance": margin,
            "gain": gain,
            "psi": np.full(gain.shape, self.params.gain_a),
            "e_norms": np.concatenate(norms, axis=1),
            "u": u,
            "u_pi": command,
            "command": command,
        }
        return np.asarray(command.copy())


class RelDegFunnelLaw(FamilyLaw):
    """BIR21 funnel controller ``u = −k_u α(‖e_r‖²) e_r`` (see the module docstring)."""

    def _raw_output(
        self, es: list[FloatArray], norms: list[FloatArray], alphas: list[FloatArray]
    ) -> tuple[FloatArray, FloatArray]:
        k = self.params.gain_a
        u = -k * alphas[-1] * es[-1]
        gain = k * np.prod(np.stack(alphas), axis=0) / self._psi_now
        return np.asarray(u), np.asarray(gain)
