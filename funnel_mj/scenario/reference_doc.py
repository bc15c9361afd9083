"""The scenario reference page, written from the pydantic schema itself (``docs/scenario.md``).

Every key of every section with its type, unit, default and allowed values; the docs build calls
:func:`scenario_reference` (``docs/hooks.py``), so the page cannot drift from the schema.
"""

from __future__ import annotations

import inspect
import re
import types
import typing
from typing import Any, Literal

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from ..plants.two_mass import _RANGES as _TWO_MASS_RANGES
from .laws import LawCfg
from .registry import law_kinds
from .schema import Scenario
from .sections import Acc92PlantCfg, TwoMassPlantCfg
from .units import SITES

# unit suffix of a key name → unit (longest first)
_SUFFIX_UNITS = (
    ("_a_s_rad", "A·s/rad"),
    ("_rad_s2", "rad/s²"),
    ("_rad_s", "rad/s"),
    ("_1_s", "1/s"),
    ("_deg", "deg"),
    ("_rad", "rad"),
    ("_kg", "kg"),
    ("_nm", "N·m"),
    ("_s", "s"),
    ("_a", "A"),
    ("_m", "m"),
)
# keys without a suffix whose unit follows the plant (arm | two-mass servo | acc92)
_PLANT_UNITS = {
    "psi": "A | N·m | N (the input)",
    "psi_0": "1 (times the input's unit)",
    "alpha_max": "A/rad | N·m·s/rad | N/m (input per error)",
    "current_limit_a": "A",
    "theta_m": "kg·m²",
    "theta_a": "kg·m²",
    "c": "N·m/rad",
    "d": "N·m·s/rad",
    "a_bl": "rad",
    "m_nf": "N·m·s/rad",
    "m_nf0": "N·m",
    "load_torque": "[(time s, torque N·m)]",
    "active_damping": "N·m·s/rad (k_D)",
    "noise_std": "the signal's unit",
    "quantum": "the signal's unit",
}
_ACC92_UNITS = {"k": "N/m", "m1": "kg", "m2": "kg", "impulse": "N·s", "input_limit": "N"}
_CONTROLLED = "angle on an arm (`_deg` or `_rad`), load speed on the servo (`_rad_s`)"
_SECTIONS = {
    "model": "Which plant model.",
    "timing": "Run length and controller period.",
    "plant": "Plant parameters: one table per plant (picked by `model.name`).",
    "sensors": "Measurement imperfections, one table per signal: `[sensors.<signal>]`.",
    "reference": "The reference, picked by `kind`.",
    "controller": "The control law, picked by `kind`.",
    "bounds": "What the run must hold: each `value <= limit`; unset bounds are not checked.",
    "init": "How a run starts.",
}


def _comments(cls: type) -> dict[str, str]:
    """``name: … # comment`` lines of a class body (the schema's own notes)."""
    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    out = {}
    for m in re.finditer(r"^\s+(\w+): [^\n#]*#\s*(.+)$", src, re.M):
        out[m.group(1)] = m.group(2).strip()
    return out


def _type(ann: Any) -> str:
    origin = typing.get_origin(ann)
    if ann is type(None):
        return "none"
    if origin is Literal:
        return " | ".join(f'`"{a}"`' if isinstance(a, str) else f"`{a}`" for a in ann.__args__)
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type(a) for a in typing.get_args(ann) if a is not type(None))
    if origin is typing.Annotated:
        return _type(typing.get_args(ann)[0])
    if origin in (list, tuple, dict):
        args = ", ".join(_type(a) for a in typing.get_args(ann) if a is not Ellipsis)
        return f"{origin.__name__}[{args}]"
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return f"table `{ann.__name__}`"
    return getattr(ann, "__name__", str(ann))


def _allowed(info: FieldInfo, model: type | None = None, key: str = "") -> str:
    parts = []
    if model is TwoMassPlantCfg and key in _TWO_MASS_RANGES:
        low, closed = _TWO_MASS_RANGES[key]
        parts.append(f"{'>=' if closed else '>'} {low:g}")
    for meta in info.metadata:
        for attr, op in (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<=")):
            v = getattr(meta, attr, None)
            if v is not None:
                parts.append(f"{op} {v:g}")
    return ", ".join(parts)


def _default(info: FieldInfo) -> str:
    if info.is_required():
        return "**required**"
    if info.default_factory is not None:
        value = info.default_factory()  # type: ignore[call-arg]
    else:
        value = info.default
    if value is PydanticUndefined:
        return "**required**"
    if isinstance(value, BaseModel):
        return "its table's defaults"
    return f"`{value!r}`".replace("|", "\\|") if value is not None else "unset"


def _rst(text: str) -> str:
    """Docstring markup as Markdown: ``x`` → `x`, :class:`~a.B` → `B`."""
    text = re.sub(r":\w+:`~?([\w.]+)`", lambda m: f"`{m.group(1).rsplit('.', 1)[-1]}`", text)
    return text.replace("``", "`")


def _unit(path: tuple[str, ...], key: str, model: type | None = None) -> str:
    if model is Acc92PlantCfg:
        return _ACC92_UNITS.get(key, "")
    if key in SITES.get(path[1:] if path and path[0] == "controller" else path, ()):
        return _CONTROLLED
    if path and path[-1] == "boundary" and key in ("f0", "f_inf", "mu", "delta"):
        return _CONTROLLED
    if key in _PLANT_UNITS:
        return _PLANT_UNITS[key]
    for suffix, unit in _SUFFIX_UNITS:
        if key.endswith(suffix):
            return unit
    return ""


def _models(ann: Any) -> list[type[BaseModel]]:
    """The table models a field's annotation can hold (one for a table, several for a union)."""
    if typing.get_origin(ann) is typing.Annotated:
        ann = typing.get_args(ann)[0]
    if ann is LawCfg:  # the controller: one of the registered law kinds
        return [k.cfg for k in law_kinds().values()]
    if isinstance(ann, type) and issubclass(ann, BaseModel):
        return [ann]
    if typing.get_origin(ann) in (typing.Union, types.UnionType):
        return [m for a in typing.get_args(ann) for m in _models(a)]
    if typing.get_origin(ann) is dict:
        return _models(typing.get_args(ann)[1])
    return []


def _table(
    model: type[BaseModel], path: tuple[str, ...], seen: set[str], out: list[str], level: int = 3
) -> None:
    title = ".".join(path)
    kind = model.model_fields.get("kind")
    if kind is not None and typing.get_origin(kind.annotation) is Literal:
        title = f'[{title}]` kind = `"{typing.get_args(kind.annotation)[0]}"'
    else:
        title = f"[{title}]"
    doc = inspect.cleandoc(model.__doc__ or "").replace("\n", " ")
    out += [f"{'#' * level} `{title}` ({model.__name__})", "", _rst(doc), ""]
    out += ["| key | type | unit | default | allowed | note |", "|---|---|---|---|---|---|"]
    notes = _comments(model)
    nested: list[tuple[type[BaseModel], tuple[str, ...]]] = []
    for key, info in model.model_fields.items():
        typ = _type(info.annotation).replace("|", "\\|")
        unit = _unit(path, key, model).replace("|", "\\|")
        note = notes.get(key, "").replace("|", "\\|")
        row = [f"`{key}`", typ, unit, _default(info), _allowed(info, model, key), note]
        out.append("| " + " | ".join(row) + " |")
        for sub in _models(info.annotation):
            name = f"{'.'.join(path)}.{key}:{sub.__name__}"
            if name not in seen:
                seen.add(name)
                nested.append((sub, (*path, key)))
    out.append("")
    for sub, sub_path in nested:
        _table(sub, sub_path, seen, out)


def scenario_reference() -> str:
    """Markdown of every scenario table and key, generated from :class:`Scenario`."""
    out = [
        "Every key a scenario TOML file may hold, generated from the schema the loader validates "
        "with. Values are SI unless the key's suffix says otherwise; a key that measures the "
        f"controlled quantity takes a unit suffix: {_CONTROLLED} (`mu_deg = 0.5`). Types are "
        'strict: `"0.2"` is not a number and `true` is not a number; an integer is accepted '
        "for a float. An unknown key is refused with its name.",
        "",
        "## Top level",
        "",
        "| key | type | unit | default | allowed |",
        "|---|---|---|---|---|",
    ]
    tables: list[tuple[str, FieldInfo]] = []
    for key, info in Scenario.model_fields.items():
        if _models(info.annotation):
            tables.append((key, info))
            continue
        typ = _type(info.annotation).replace("|", "\\|")
        unit = _unit((), key)
        out.append(f"| `{key}` | {typ} | {unit} | {_default(info)} | {_allowed(info)} |")
    out.append("")
    seen: set[str] = set()
    for key, info in tables:
        models = _models(info.annotation)
        path = (key, "<signal>") if key == "sensors" else (key,)
        if len(models) == 1:  # one table: its own heading
            _table(models[0], path, seen, out, level=2)
            continue
        out += [f"## `[{key}]`", "", _SECTIONS.get(key, ""), ""]
        for model in models:
            _table(model, path, seen, out)
    return "\n".join(out) + "\n"
