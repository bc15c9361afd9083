"""Scenario → the post-paper funnel laws (BIR21 relative degree r, sampled-data FC).

Kept apart from :mod:`funnel_mj.scenario.factory` so the shared factory only dispatches here. What
each plant output's relative degree is, and which measured signals give its derivatives:

* arm, motor side (rotor angle in link units): r = 2 — the motor current acts on the rotor's
  acceleration directly (rotor inertia, gear, spring; elastic and rigid axes alike); ``pos`` and
  the motor-side speed sensor ``vel`` give e and ė;
* two-mass servo, load speed Ω_A: r = 2 outside the backlash gap when the shaft damping d > 0
  (Θ_A Ω̇_A = c Δφ + d(Ω_M/gr − Ω_A) − …, and Ω̇_M contains the motor torque), r = 3 with d = 0,
  and no relative degree inside the gap (no coupling). Ω̇_A is not measured (sensors: Ω_M, Δφ,
  Ω_A): ``derivative_tc_s`` gives a filtered (DT1) estimate of it from the measured load speed —
  an estimate, labelled as such; the funnel restarts at the reference steps (``f0_factor``).
* acc92 (Wie & Bernstein benchmark), x2: r = 4 (u → x2 = k/(s²(m1 m2 s² + k(m1 + m2)))); x2, v2
  and an accelerometer on mass 2 (a2) are measured, the jerk is the DT1 estimate of
  ``derivative_tc_s`` from a2.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from ..controllers.base import ControlLaw
from ..controllers.boundaries import ExponentialBoundary
from ..controllers.pi import PIParams
from ..controllers.reldeg import ARM_SIGNALS, RelDegFunnelLaw, RelDegParams
from ..controllers.sampled import SampledFunnelLaw
from ..errors import FunnelMjError
from ..plants.acc92 import Acc92Plant
from ..plants.arm import Plant, TwoMassPlant
from . import BoundaryCfg, RelDegCfg, SampledCfg

#: relative degree of the arm's motor-side position
ARM_RELATIVE_DEGREE = 2
#: the two-mass servo's output (load speed); its derivative is not measured
TWO_MASS_SIGNALS = ("omega_a",)
#: acc92 (Wie & Bernstein benchmark): u → x2 has relative degree 4; x2, v2 and the
#: accelerometer a2 give e, ė, ë; the jerk needs ``derivative_tc_s`` (a DT1 estimate)
ACC92_RELATIVE_DEGREE = 4
ACC92_SIGNALS = ("x2", "v2", "a2")


def family_boundary(b: BoundaryCfg) -> ExponentialBoundary:
    """The exponential funnel ψ(t) of a boundary section (specs or direct form)."""
    if b.mu is not None:
        return ExponentialBoundary.from_specs(b.delta, b.tau_delta_s, b.mu, b.f0)  # type: ignore[arg-type]
    f0 = b.f0 if b.f0 is not None else 2.0 * float(b.f_inf)  # type: ignore[arg-type]
    return ExponentialBoundary(f0, b.f_inf, b.t_e_s)  # type: ignore[arg-type]


def two_mass_relative_degree(plant: TwoMassPlant) -> int:
    """Relative degree of the load speed outside the backlash gap: 2 with shaft damping, else 3."""
    return 2 if plant.params.d > 0 else 3


def build_family_law(
    c: RelDegCfg | SampledCfg,
    plant: Plant | Acc92Plant,
    control_dt: float,
    restarts: Sequence[float] = (),
) -> ControlLaw:
    """The BIR21 or sampled-data law of ``c`` for ``plant``."""
    gain = c.gain_a if isinstance(c, RelDegCfg) else 1.0
    params = RelDegParams(c.relative_degree, c.mode, gain, c.time_unit_s)
    boundary = family_boundary(c.boundary)
    n = plant.n_channels
    common: dict[str, Any] = {"plant_relative_degree": ARM_RELATIVE_DEGREE, "signals": ARM_SIGNALS}
    if isinstance(plant, TwoMassPlant):
        if not isinstance(c, RelDegCfg):
            raise FunnelMjError(
                f"controller.kind = {c.kind!r}: on the two-mass servo only 'funnel_reldeg' "
                "(the sampling-time bound is implemented for the arm)"
            )
        common = {
            "plant_relative_degree": two_mass_relative_degree(plant),
            "signals": TWO_MASS_SIGNALS,
            "derivative_tc_s": c.derivative_tc_s,
            "restart_times": restarts,
            "f0_factor": c.boundary.f0_factor,
        }
    elif isinstance(plant, Acc92Plant):
        if not isinstance(c, RelDegCfg):
            raise FunnelMjError(
                f"controller.kind = {c.kind!r}: on the acc92 plant only 'funnel_reldeg'"
            )
        common = {
            "plant_relative_degree": ACC92_RELATIVE_DEGREE,
            "signals": ACC92_SIGNALS,
            "derivative_tc_s": c.derivative_tc_s,
            "restart_times": restarts,
            "f0_factor": c.boundary.f0_factor,
        }
    elif c.boundary.f0_factor is not None:
        raise FunnelMjError("controller.boundary.f0_factor: on the arm give a fixed f0")
    if isinstance(c, RelDegCfg):
        pi = PIParams(c.t_i_s, c.anti_windup) if c.t_i_s is not None else None
        return RelDegFunnelLaw(params, boundary, n, control_dt, pi=pi, **common)
    return SampledFunnelLaw(params, boundary, n, control_dt, lam=c.lam, beta=c.beta_a, **common)
