"""The text tables ``funnel-mj run``, ``compare`` and ``sweep`` print: every metric with its unit.

Per-joint metrics get one column per channel under a header naming the joints; a metric with a
single value (the MIMO funnel's one gain and margin, counts, ratios) fills the first column. A
metric that does not apply to a run (``None`` in ``summary.json``) prints as ``—``, never as 0.
"""

from __future__ import annotations

from typing import Any

# metric → (unit on an arm, unit on the two-mass servo); None: not shown for that plant
_UNITS: dict[str, tuple[str | None, str | None]] = {
    "max_abs_error_motor_deg": ("deg", None),
    "max_abs_error_link_deg": ("deg", None),
    "max_abs_error_load_rad_s": (None, "rad/s"),
    "max_abs_error_load_settled_rad_s": (None, "rad/s"),
    "max_abs_error_motor_rad": ("rad", None),
    "max_abs_error_link_rad": ("rad", None),
    "iae_motor": ("rad·s", None),
    "ise_motor": ("rad²·s", None),
    "itae_motor": ("rad·s²", None),
    "iae_load_rad": (None, "rad"),
    "ise_load": (None, "rad²/s"),
    "itae_load": (None, "rad·s"),
    "max_gain": ("A/rad", "N·m·s/rad"),  # α = Ψ/(∂F − ‖e‖): input per error unit
    "mean_gain": ("A/rad", "N·m·s/rad"),
    "min_funnel_margin": ("rad (aux. error)", "rad/s"),
    "peak_input": ("A", "N·m"),
    "saturation_duty": ("% of samples", "% of samples"),
    "funnel_violations": ("samples", "samples"),
    "customer_funnel_violations": ("samples", "samples"),
    "customer_funnel_time_outside_s": ("s", "s"),
    "customer_funnel_worst_ratio": ("‖e‖/∂F_des", "‖e‖/∂F_des"),
    "intermediate_exits": ("samples", "samples"),  # BIR21: ‖e_k‖ ≥ 1, k ≥ 2
    "control_energy": ("A²·s", "N²·m²·s"),
    "input_step_rms": ("A", "N·m"),
    "real_time_factor": ("× real time", "× real time"),
}
# the ACC benchmark plant (acc92): force [N], positions [m]; the funnel error is x2 [m] (BIR21)
# or y′ = kᵀx with k1, k2 dimensionless and k3, k4 in s (acc92_fc), so also in m
_ACC92_UNITS = {
    "max_gain": "N/m",
    "min_funnel_margin": "m",
    "settling_time_s": "s",
    "peak_abs_input": "N (commanded)",
    "control_effort": "N²·s",
    "max_pole_real_1_s": "1/s",
    "peak_input": "N",
    "saturation_duty": "% of samples",
    "funnel_violations": "samples",
    "customer_funnel_violations": "samples",
    "customer_funnel_time_outside_s": "s",
    "customer_funnel_worst_ratio": "‖e‖/∂F_des",
    "intermediate_exits": "samples",
    "control_energy": "N²·s",
    "input_step_rms": "N",
    "real_time_factor": "× real time",
    "stable": "1/s (max Re)",
}
# the slide (models/slide): force [N], position [m]
_SLIDE_UNITS = {
    "max_abs_error_m": "m",
    "final_abs_error_m": "m",
    "peak_gain": "N/m",
    "max_gain": "N/m",
    "min_funnel_margin": "m (aux. error)",
    "peak_input": "N",
    "saturation_duty": "% of samples",
    "funnel_violations": "samples",
    "customer_funnel_violations": "samples",
    "customer_funnel_time_outside_s": "s",
    "customer_funnel_worst_ratio": "‖e‖/∂F_des",
    "control_energy": "N²·s",
    "input_step_rms": "N",
    "real_time_factor": "× real time",
}
RUN_ROWS = (
    "max_abs_error_m",
    "final_abs_error_m",
    "max_abs_error_motor_deg",
    "max_abs_error_link_deg",
    "max_abs_error_load_rad_s",
    "max_abs_error_load_settled_rad_s",
    "iae_load_rad",
    "settling_time_s",
    "peak_abs_input",
    "control_effort",
    "max_pole_real_1_s",
    "max_gain",
    "min_funnel_margin",
    "peak_input",
    "saturation_duty",
    "input_step_rms",
    "funnel_violations",
    "customer_funnel_violations",
    "customer_funnel_time_outside_s",
    "customer_funnel_worst_ratio",
    "intermediate_exits",
    "real_time_factor",
)
_MIMO = ("max_gain", "min_funnel_margin")
NULL = "—"  # a metric that does not apply to the run
_BOUND_UNITS = {
    "max_abs_error_motor_deg": "deg",
    "max_abs_error_link_deg": "deg",
    "funnel_violations": "samples",
    "customer_funnel_violations": "samples",
    "customer_funnel_time_outside_s": "s",
    "customer_funnel_worst_ratio": "‖e‖/∂F_des",
    "max_gain": "A/rad",
    "iae_load_rad": "rad",
    "max_abs_error_load_settled_rad_s": "rad/s",
    "peak_current_a": "A",
}


def fmt(x: Any) -> str:
    """A number in 4 significant digits; None (does not apply) as ``—``; lists space-separated."""
    if x is None:
        return NULL
    if isinstance(x, list):
        return " ".join(fmt(v) for v in x)
    if isinstance(x, float):
        return f"{x:.4g}"
    return str(x)


def unit(metric: str, kind: str) -> str:
    """The unit of ``metric`` on a plant of ``kind`` (``"arm"``, ``"two_mass"``, ``"acc92"``, …)."""
    if kind == "acc92":
        return _ACC92_UNITS.get(metric, "")
    if kind == "slide":
        return _SLIDE_UNITS.get(metric, "")
    arm, servo = _UNITS.get(metric, ("", ""))
    return (arm if kind == "arm" else servo) or _BOUND_UNITS.get(metric, "")


def labelled(metric: str, kind: str) -> str:
    """``metric [unit]``, or the bare name for a metric without a unit."""
    u = unit(metric, kind)
    return f"{metric} [{u}]" if u else metric


def flat(metrics: dict[str, Any]) -> dict[str, Any]:
    """``metrics`` with the ``customer_funnel`` object as ``customer_funnel_<key>`` rows."""
    cf = metrics.get("customer_funnel") or {}
    keys = ("violations", "time_outside_s", "worst_ratio")
    return metrics | {f"customer_funnel_{k}": cf.get(k) for k in keys}


def _disturbance(x: dict[str, Any]) -> str:
    """One ``[[disturbance]]`` entry in words."""
    t = f"{x['t_s']:.4g} s"
    if x["kind"] == "payload":
        return f"payload {x['mass_kg']:.4g} kg picked up at {t}"
    if x["kind"] == "impulse":
        f = ", ".join(f"{v:.4g}" for v in x["force_n"])
        return f"impulse [{f}] N at {t} for {x['duration_s']:.4g} s"
    if x["kind"] == "sensor_fault":
        on = f" ({x['joint']})" if x.get("joint") else ""
        span = f" for {x['duration_s']:.4g} s" if x.get("duration_s") else ""
        return f"sensor {x['sensor']}{on} returns NaN from {t}{span}"
    return f"sensor dropout at {t} for {x['duration_s']:.4g} s"


def run_table(summary: dict[str, Any]) -> str:
    """The metrics of one run: a header naming the joints, units, bounds and the verdict."""
    m, kind = flat(summary["metrics"]), summary.get("kind", "arm")
    channels = [str(c) for c in summary.get("channels", [])]
    width = max([10, *(len(c) + 2 for c in channels)])
    lines = [f"scenario {summary['scenario']}  ({summary['controller']})"]
    start = summary.get("init", {})
    how = start.get("mode", "?") + (f" {start['settle_s']:.3g} s" if "settle_s" in start else "")
    label = "MODEL-BASED" if start.get("model_based") else "model-free"
    lines.append(f"  start: {how}, {label}")
    gain = start.get("handover", {}).get("gain", {})
    if "first_run" in gain:  # the channel whose gain changes most at t = 0
        last, first = gain["last_settle"], gain["first_run"]
        i = max(range(len(last)), key=lambda j: abs(first[j] - last[j]))
        lines.append(
            f"  handover at t = 0: {start['handover']['rule']}, gain {fmt(last[i])} -> "
            f"{fmt(first[i])} {unit('max_gain', kind)} (docs/handover.md)"
        )
    if "tuning" in summary:
        lines.append(f"  tuning: {summary['tuning']}")
    if items := summary.get("settings", {}).get("disturbance"):
        lines.append("  disturbances: " + "; ".join(_disturbance(x) for x in items))
    if summary.get("model_based_controller"):
        lines.append("  controller: MODEL-BASED (uses its own plant model)")
    engine = summary.get("engine", {})
    if engine.get("law") == "python":  # slower: the class runs at every control sample
        why = engine.get("why_python", "no compiled step")
        lines.append(f"  engine: Python law, called once per control sample ({why})")
    lines.append(f"  {'metric':<34} {'unit':<17}" + "".join(f"{c:>{width}}" for c in channels))
    for k in RUN_ROWS:
        if k not in m:
            continue
        values = m[k] if isinstance(m[k], list) else [m[k]]
        if k == "saturation_duty":
            values = [None if v is None else 100.0 * v for v in values]
        cells = "".join(f"{fmt(v):>{width}}" for v in values)
        one = len(values) == 1 and len(channels) > 1
        note = "  (MIMO: one for all joints)" if one and k in _MIMO else ""
        lines.append(f"  {k:<34} {unit(k, kind):<17}{cells}{note}")
        if k == "intermediate_exits":  # and per error variable e_k
            for name in (x for x in m if x.startswith("intermediate_exits_e")):
                label = f"  of which ||e_{name.removeprefix('intermediate_exits_e')}|| >= 1"
                lines.append(f"  {label:<34} {unit(k, kind):<17}{fmt(m[name]):>{width}}")
    for name, b in summary["bounds"].items():
        verdict = "ok" if b["ok"] else "FAIL"
        u = unit(name, kind) or _BOUND_UNITS.get(name, "")
        lines.append(
            f"  bound {name:<28} {u:<17}{fmt(b['value']):>{width}} <= {fmt(b['limit'])}  {verdict}"
        )
    for w in summary.get("warnings", []):
        lines.append(f"  warning: {w}")
    lines.append("PASSED" if summary["passed"] else "FAILED")
    return "\n".join(lines)
