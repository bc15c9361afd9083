"""Per-channel run metrics and the scenario's pass/fail bounds."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..controllers import ViolationLog
from ..engine.setup import Setup
from ..engine.traces import Traces
from ..errors import FunnelMjError
from ..scenario import BoundsCfg, Scenario, StepsCfg

FloatArray = NDArray[np.float64]
RAD2DEG = 180.0 / math.pi


def _integrals(t: FloatArray, e: FloatArray, dt: float) -> dict[str, list[float]]:
    ae = np.abs(e)
    return {
        "iae": (ae.sum(axis=0) * dt).tolist(),
        "ise": ((e * e).sum(axis=0) * dt).tolist(),
        "itae": ((t[:, None] * ae).sum(axis=0) * dt).tolist(),
    }


def step_response(
    t: FloatArray, y: FloatArray, t0: float, t1: float, y0: float, y1: float
) -> dict[str, float]:
    """Overshoot [%], 10–90 % rise time and 2 % settling time [s] of a step y0 → y1 in [t0, t1)."""
    sel = (t >= t0) & (t < t1)
    ts, ys = t[sel], y[sel]
    span = y1 - y0
    out = {"overshoot_pct": math.nan, "rise_time_s": math.nan, "settling_time_s": math.nan}
    if ts.size == 0 or span == 0:
        return out
    x = (ys - y0) / span  # normalised response
    out["overshoot_pct"] = float(max(0.0, x.max() - 1.0) * 100.0)
    above10 = np.nonzero(x >= 0.1)[0]
    above90 = np.nonzero(x >= 0.9)[0]
    if above10.size and above90.size:
        out["rise_time_s"] = float(ts[above90[0]] - ts[above10[0]])
    outside = np.nonzero(np.abs(x - 1.0) > 0.02)[0]
    if outside.size == 0:
        out["settling_time_s"] = 0.0
    elif outside[-1] + 1 < ts.size:
        out["settling_time_s"] = float(ts[outside[-1] + 1] - t0)
    return out


@dataclass
class Metrics:
    """Metrics of one run (lists are per channel) and the bounds' verdicts."""

    channels: list[str]
    values: dict[str, Any] = field(default_factory=dict)
    bounds: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: the plant: ``"arm"``, ``"two_mass"`` or ``"acc92"`` (picks the units)
    kind: str = "arm"

    @property
    def passed(self) -> bool:
        """True when every bound holds."""
        return all(b["ok"] for b in self.bounds.values())

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def __str__(self) -> str:
        from .tables import fmt, unit

        def cell(v: Any) -> str:
            if isinstance(v, dict):
                return "(" + ", ".join(f"{k} {cell(x)}" for k, x in v.items()) + ")"
            return ", ".join(cell(x) for x in v) if isinstance(v, list) else fmt(v)

        rows = [f"metrics over {', '.join(map(str, self.channels))}"]
        for k, v in self.values.items():
            u = unit(k, self.kind)
            v = [100.0 * x for x in v] if k == "saturation_duty" else v  # a fraction, in %
            rows.append(f"  {k + (f' [{u}]' if u else ''):<44} {cell(v)}")
        for k, b in self.bounds.items():
            ok = "holds" if b["ok"] else "FAILS"
            rows.append(f"  bound {k} <= {fmt(b.get('limit'))}: {ok} ({cell(b.get('value'))})")
        rows.append(f"  passed: {self.passed}")
        return "\n".join(rows)


@dataclass
class RunResult:
    """Outcome of :func:`~funnel_mj.runner.simulation.simulate`."""

    scenario: Scenario
    setup: Setup
    traces: Traces
    violations: ViolationLog
    wall_time_s: float
    start: dict[str, Any] = field(default_factory=dict)
    #: how the law ran: ``{"law": "compiled" | "python"}`` (+ ``why_python``: no kernel for what)
    engine: dict[str, str] = field(default_factory=dict)
    #: the settle phase's traces (times −settle_s … 0; ``init.mode = "settle"``), else None
    settle: Traces | None = None

    @functools.cached_property
    def metrics(self) -> Metrics:
        """Metrics and bound verdicts of this run (:func:`funnel_mj.compute_metrics`)."""
        return compute_metrics(self)

    @property
    def sim_time_s(self) -> float:
        """Simulated time [s]."""
        return float(self.setup.n_steps * self.setup.dt)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time_s / max(self.wall_time_s, 1e-12)


def compute_metrics(result: RunResult) -> Metrics:
    """Metrics of ``result`` and the verdict on its scenario's bounds."""
    sc: Scenario = result.scenario
    tr = result.traces
    t = tr.time
    dt = result.setup.control_dt
    v: dict[str, Any] = {}
    if "tracking/error_motor" in tr:
        channels = tr.channels["tracking/error_motor"]
        em, el = tr["tracking/error_motor"], tr["tracking/error_link"]
        v["max_abs_error_motor_rad"] = np.abs(em).max(axis=0).tolist()
        v["max_abs_error_link_rad"] = np.abs(el).max(axis=0).tolist()
        v["max_abs_error_motor_deg"] = (np.abs(em).max(axis=0) * RAD2DEG).tolist()
        v["max_abs_error_link_deg"] = (np.abs(el).max(axis=0) * RAD2DEG).tolist()
        v.update({f"{k}_motor": x for k, x in _integrals(t, em, dt).items()})
    elif "slide/error" in tr:
        channels = ["x"]
        e = tr["slide/error"]
        v["max_abs_error_m"] = np.abs(e).max(axis=0).tolist()
        v["final_abs_error_m"] = np.abs(e[-1]).tolist()
        v.update({f"{k}_m": x for k, x in _integrals(t, e, dt).items()})
    elif "acc92/x2" in tr:
        channels = ["u"]
        v.update(_acc92_values(result))
    else:
        channels = ["load"]
        e = tr["servo/reference"] - tr["servo/speed_load"]
        v["max_abs_error_load_rad_s"] = np.abs(e).max(axis=0).tolist()
        v.update({f"{k}_load": x for k, x in _integrals(t, e, dt).items()})
        v["iae_load_rad"] = v.pop("iae_load")[0]  # one name: the bound's (one channel)
        if isinstance(sc.reference, StepsCfg):
            times = [*sc.reference.times_s, float(t[-1]) + dt]
            vals = [0.0, *sc.reference.values]
            w = sc.bounds.settle_window_s
            settled = np.zeros(t.shape, dtype=bool)
            steps = []
            for i in range(len(sc.reference.times_s)):
                y = tr["servo/speed_load"][:, 0]
                steps.append(step_response(t, y, times[i], times[i + 1], vals[i], vals[i + 1]))
                settled |= (t >= times[i] + w) & (t < times[i + 1])
            v["steps"] = steps
            v["max_abs_error_load_settled_rad_s"] = float(np.abs(e[settled]).max(initial=0.0))
    if "funnel/gain" in tr:
        g = tr["funnel/gain"]
        v["max_gain"] = g.max(axis=0).tolist()  # per gain channel (MIMO: one)
        v["mean_gain"] = g.mean(axis=0).tolist()
        lower, upper = tr["funnel/boundary_lower"], tr["funnel/boundary_upper"]
        err = tr["funnel/error"]
        mimo = tr.channels["funnel/error"][-1] == "norm"
        e_f = err[:, -1:] if mimo else err  # MIMO: the norm against the one boundary
        margin = np.minimum(upper - e_f, e_f - lower)
        v["min_funnel_margin"] = margin.min(axis=0).tolist()
    v["customer_funnel"] = customer_funnel(tr, dt)
    if "funnel/e_k_norm" in tr:  # BIR21 / sampled-data FC: ‖e_k‖ ≥ 1 for k ≥ 2
        v |= intermediate_exits(tr["funnel/e_k_norm"], len(tr.channels["funnel/gain"]))
    from ..controllers.saturation import widening_stats

    wide = widening_stats(result.setup.law)
    if wide is not None:  # saturation-aware FC: how far and how long the funnel widened
        v |= {k: float(x[0]) for k, x in wide.items()}
    if getattr(result.setup.law, "model_based", False):  # computed torque: uses a plant model
        v["model_based_controller"] = True
    viol = result.violations
    has_funnel = "funnel/boundary_upper" in tr
    v["funnel_violations"] = len(viol) if has_funnel else None  # no funnel: does not apply
    v["first_violation_time_s"] = min(viol.time) if len(viol) else None
    cmd = tr["input/applied"]
    v["peak_input"] = np.abs(cmd).max(axis=0).tolist()
    v["saturation_duty"] = tr["input/saturated"].mean(axis=0).tolist()
    # chatter: RMS of the applied input's sample-to-sample change (noise sensitivity)
    step = np.diff(cmd, axis=0) if cmd.shape[0] > 1 else np.zeros((1, cmd.shape[1]))
    v["input_step_rms"] = np.sqrt((step * step).mean(axis=0)).tolist()
    v["control_energy"] = ((cmd * cmd).sum(axis=0) * dt).tolist()
    v["real_time_factor"] = result.real_time_factor
    v["wall_time_s"] = result.wall_time_s
    kind = "acc92" if sc.is_acc92 else "two_mass" if sc.is_two_mass else "arm"
    return Metrics(channels, v, check_bounds(sc.bounds, v), kind)


def customer_funnel(tr: Traces, dt: float) -> dict[str, Any] | None:
    """Samples outside the scenario's own boundary ∂F_des, not a widened one (None: no funnel).

    ``violations`` counts the samples with the error on or outside ∂F_des, ``time_outside_s``
    is that count times the control period [s], ``worst_ratio`` the largest ‖e‖/∂F_des (for an
    asymmetric ERC tube: the distance from its centre over its half-width); > 1 is outside.
    """
    if "funnel/boundary_upper" not in tr:
        return None
    upper, lower = tr["funnel/boundary_upper"], tr["funnel/boundary_lower"]
    if "funnel/boundary_customer" in tr:  # saturation-aware FC: the boundary before widening
        upper = tr["funnel/boundary_customer"]
        lower = -upper
    err = tr["funnel/error"]
    e_f = err[:, -1:] if tr.channels["funnel/error"][-1] == "norm" else err
    half = 0.5 * (upper - lower)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.where(np.isfinite(half), np.abs(e_f - 0.5 * (upper + lower)) / half, 0.0)
    outside = (ratio >= 1.0).any(axis=1)
    n = int(outside.sum())
    return {
        "violations": n,
        "time_outside_s": n * dt,
        "worst_ratio": float(ratio.max()) if ratio.size else 0.0,
        "last_outside_s": float(tr.time[outside][-1]) if n else None,
    }


def intermediate_exits(e_norms: FloatArray, n_gains: int) -> dict[str, Any]:
    """Samples with ‖e_k‖ ≥ 1 for some k ≥ 2 (``intermediate_exits``) and per k
    (``intermediate_exits_e<k>``), from the trace of ‖e_1‖ … ‖e_r‖ (k-major, then per gain).

    The funnel's own violations are k = 1 (‖e‖ ≥ ψ); the source's theorem keeps every
    ‖e_k‖ < 1, so an exit at k ≥ 2 is outside its guarantee even while ‖e‖ < ψ. None with
    r = 1 (no intermediate variable).
    """
    r = e_norms.shape[1] // n_gains
    if r < 2:
        return {"intermediate_exits": None}
    out_k = np.any(e_norms.reshape(-1, r, n_gains)[:, 1:, :] >= 1.0, axis=2)  # (rows, r − 1)
    out: dict[str, Any] = {"intermediate_exits": int(np.any(out_k, axis=1).sum())}
    for k in range(2, r + 1):
        out[f"intermediate_exits_e{k}"] = int(out_k[:, k - 2].sum())
    return out


def _acc92_values(result: RunResult) -> dict[str, Any]:
    """The ACC benchmark's verdict numbers (:mod:`funnel_mj.modelbased.acc92_design`)."""
    from ..modelbased.acc92_design import closed_loop_poles, impulse_metrics
    from ..plants.acc92 import Acc92Plant

    tr, s = result.traces, result.setup
    x2 = tr["acc92/x2"][:, 0] - tr["acc92/reference"][:, 0]
    out: dict[str, Any] = impulse_metrics(
        tr.time, x2, tr["input/command"][:, 0], tr["input/applied"][:, 0], s.control_dt,
        result.scenario.bounds.settle_band,
    )  # fmt: skip
    assert isinstance(s.plant, Acc92Plant)
    try:
        poles = closed_loop_poles(s.plant.params, s.law, s.control_dt)
    except FunnelMjError as exc:  # a law the benchmark cannot linearise (e.g. a user's own)
        out |= {"max_pole_real_1_s": None, "stable": None, "stable_unknown": str(exc)}
        return out
    out["max_pole_real_1_s"] = float(np.max(poles.real))
    out["stable"] = bool(out["max_pole_real_1_s"] < 0.0)
    return out


def check_bounds(b: BoundsCfg, v: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Each configured bound: ``{"value", "limit", "ok"}`` (value = worst channel)."""
    pairs: dict[str, tuple[float | None, Any]] = {
        "max_abs_error_motor_deg": (b.max_abs_error_motor_deg, v.get("max_abs_error_motor_deg")),
        "max_abs_error_link_deg": (b.max_abs_error_link_deg, v.get("max_abs_error_link_deg")),
        "max_abs_error_m": (b.max_abs_error_m, v.get("max_abs_error_m")),
        "final_abs_error_m": (b.final_abs_error_m, v.get("final_abs_error_m")),
        "funnel_violations": (b.funnel_violations, v.get("funnel_violations")),
        "max_gain": (b.max_gain, v.get("max_gain")),
        "iae_load_rad": (b.iae_load_rad, v.get("iae_load_rad")),
        "max_abs_error_load_settled_rad_s": (
            b.max_abs_error_load_settled_rad_s,
            v.get("max_abs_error_load_settled_rad_s"),
        ),
        "peak_current_a": (b.peak_current_a, v.get("peak_input")),
        "settling_time_s": (b.settling_time_s, v.get("settling_time_s")),
        "peak_abs_input": (b.peak_abs_input, v.get("peak_abs_input")),
    }
    cf = v.get("customer_funnel") or {}
    for key in ("violations", "time_outside_s", "worst_ratio"):
        pairs[f"customer_funnel_{key}"] = (getattr(b, f"customer_funnel_{key}"), cf.get(key))
    out: dict[str, dict[str, Any]] = {}
    for name, (limit, value) in pairs.items():
        if limit is None:
            continue
        if value is None:
            out[name] = {"value": None, "limit": limit, "ok": False}
            continue
        worst = float(np.max(value))
        out[name] = {"value": worst, "limit": float(limit), "ok": bool(worst <= limit)}
    if b.stable is not None:  # the sampled loop's poles: max Re < 0 (value in 1/s)
        re = v.get("max_pole_real_1_s")
        ok = re is not None and bool(v.get("stable")) == b.stable
        out["stable"] = {"value": re, "limit": 0.0, "ok": ok}
    return out
