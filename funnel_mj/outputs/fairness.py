"""What must match for a like-for-like comparison, and what differs in a set of runs.

Plant, sensors and noise, timing, reference, start and seed, and the saturation policy of every
law with integral action: :func:`settings` collects them from a scenario (``summary.json`` →
``"settings"``) and :func:`differences` lists those that differ (``compare`` refuses such a set).
"""

from __future__ import annotations

from typing import Any

from ..scenario import ErcCfg, FunnelCfg, PIDCfg, RelDegCfg, SampledCfg, Scenario


def has_integral_action(sc: Scenario) -> bool:
    """True when the scenario's controller integrates (FC/ERC + PI, P-PI, PID with ki, LQ+I)."""
    c = sc.controller
    if isinstance(c, FunnelCfg | ErcCfg | RelDegCfg):
        return c.t_i_s is not None
    if isinstance(c, SampledCfg):
        return False
    if isinstance(c, PIDCfg):
        ki = c.ki if isinstance(c.ki, list) else [c.ki]
        return any(k != 0 for k in ki)
    if c.kind == "computed_torque":
        return False  # PD on the model's inverse dynamics: nothing integrates
    return True  # P-PI cascade, LQ + I


def settings(sc: Scenario) -> dict[str, Any]:
    """The like-for-like settings of ``sc`` (JSON-ready).

    ``anti_windup`` is None for a controller without integral action (nothing can wind up, so
    it matches either policy).
    """
    dump = sc.model_dump(mode="json", exclude_none=True)
    c = sc.controller
    return {
        "model": dump["model"],
        "plant": dump["plant"],
        "sensors": dump.get("sensors", {}),
        "disturbance": dump.get("disturbance", []),
        "timing": dump["timing"],
        "reference": dump["reference"],
        "initial": dump.get("initial"),
        "init": {"mode": sc.init.mode}
        | (
            {"settle_s": sc.init.settle_s, "handover": sc.init.handover}
            if sc.init.mode == "settle"
            else {}
        ),
        "seed": sc.seed,
        "anti_windup": bool(getattr(c, "anti_windup", False)) if has_integral_action(sc) else None,
    }


def differences(all_settings: list[dict[str, Any]], names: list[str]) -> dict[str, Any]:
    """``{setting: {run name: value}}`` for every setting that is not the same in all runs."""
    out: dict[str, Any] = {}
    for key in all_settings[0] if all_settings else {}:
        values = [s.get(key) for s in all_settings]
        if key == "anti_windup":
            values_set = {v for v in values if v is not None}
            same = len(values_set) <= 1
        else:
            same = all(v == values[0] for v in values)
        if not same:
            dicts = [v for v in values if isinstance(v, dict)]
            if len(dicts) == len(values):  # only the entries that differ
                sub = sorted({k for v in dicts for k in v})
                values = [
                    {k: v.get(k) for k in sub if len({repr(w.get(k)) for w in dicts}) > 1}
                    for v in dicts
                ]
            out[key] = dict(zip(names, values, strict=True))
    return out


def _leaves(x: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(x, dict):
        out: dict[str, Any] = {}
        for k, v in x.items():
            out |= _leaves(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    return {prefix: x}


def differing_keys(trees: list[dict[str, Any]]) -> list[tuple[str, list[Any]]]:
    """The dotted keys (``plant.c``) whose values differ across ``trees``, with each value.

    A key that a tree lacks reads ``None`` there; keys come in the first tree's order, then
    the others'.
    """
    flat = [_leaves(t) for t in trees]
    keys = list(dict.fromkeys(k for f in flat for k in f))
    rows = [(k, [f.get(k) for f in flat]) for k in keys]
    return [(k, vals) for k, vals in rows if len({repr(v) for v in vals}) > 1]


def short_repr(value: Any, width: int = 24) -> str:
    """``repr(value)`` cut short: numbers to 4 digits, lists to 4 items, strings to ``width``."""
    import reprlib

    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, list | tuple):
        items = [short_repr(v, width) for v in value[:4]]
        return "[" + ", ".join(items) + (", ...]" if len(value) > 4 else "]")
    r = reprlib.Repr()
    r.maxstring = r.maxother = width
    r.maxdict = 4
    return r.repr(value)


def describe_differences(trees: list[dict[str, Any]], shown: int = 3) -> str:
    """The first ``shown`` differing keys as ``key: a vs b`` (long values cut)."""
    diff = differing_keys(trees)
    parts = [f"{k}: {' vs '.join(short_repr(v) for v in vals)}" for k, vals in diff[:shown]]
    more = f" (+{len(diff) - shown} more)" if len(diff) > shown else ""
    return "; ".join(parts) + more
