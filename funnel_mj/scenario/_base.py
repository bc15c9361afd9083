"""Shared pieces of the scenario schema: strict models, unit-suffix folding."""

from __future__ import annotations

import math
from typing import Any

from pydantic import (
    BaseModel,
    ConfigDict,
)

Vec = float | list[float]
_UNIT_SUFFIXES = {"_deg": math.pi / 180.0, "_rad": 1.0, "_rad_s": 1.0, "": 1.0}


class _Strict(BaseModel):
    # strict: no coercion ("0.2" is not a float, true is not a number, "yes" is not a bool);
    # an int is still accepted where a float is expected
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


def _tuples(v: Any) -> Any:
    """TOML arrays → tuples for tuple fields (strict mode accepts only tuples there)."""
    if isinstance(v, list):
        return tuple(_tuples(x) if isinstance(x, list) else x for x in v)
    return v


def _tuple_list(v: Any) -> Any:
    return [_tuples(x) for x in v] if isinstance(v, list) else v


def _scaled(v: Any, factor: float) -> Any:
    if isinstance(v, int | float) and not isinstance(v, bool):
        return float(v) * factor
    return v


def _deg_keys(data: Any, bases: tuple[str, ...]) -> Any:
    """Fold ``<base>_deg`` / ``<base>_rad`` / ``<base>_rad_s`` into ``<base>`` (SI)."""
    if not isinstance(data, dict):
        return data
    out = dict(data)
    for base in bases:
        found = [(base + s, f) for s, f in _UNIT_SUFFIXES.items() if base + s in out]
        if len(found) > 1:
            raise ValueError(f"give only one of {[k for k, _ in found]}")
        if found:
            key, factor = found[0]
            val = out.pop(key)
            if isinstance(val, list):  # non-numbers are left for the field's validator
                out[base] = [_scaled(v, factor) for v in val]
            else:
                out[base] = _scaled(val, factor)
    return out
