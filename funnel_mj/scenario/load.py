"""Scenario files in and out: TOML → :class:`Scenario` with one-line errors, overrides, TOML."""

from __future__ import annotations

import copy
import re
import tomllib
from pathlib import Path
from typing import Any

import tomli_w
from pydantic import (
    BaseModel,
    ValidationError,
)

from ..errors import FunnelMjError
from ..resources import scenarios_dir
from .laws import (
    AuxCfg,
    BoundaryCfg,
    KappaCfg,
    ObserverCfg,
    SaturationCfg,
)
from .registry import law_kinds
from .schema import BoundsCfg, InitCfg, Scenario
from .sections import (
    Acc92PlantCfg,
    ArmPlantCfg,
    DropoutCfg,
    ImpulseCfg,
    ModelCfg,
    PayloadCfg,
    PTPCfg,
    QuinticCfg,
    SensorCfg,
    SensorFaultCfg,
    SensorsCfg,
    SlidePlantCfg,
    StepsCfg,
    TimingCfg,
    TwoMassPlantCfg,
)
from .units import FACTORS, SITES, check_suffixes, in_user_unit, split_unit, user_loc

# ---------------------------------------------------------------------------------------------
_DISTURBANCES: dict[str, type[BaseModel]] = {
    "payload": PayloadCfg,
    "impulse": ImpulseCfg,
    "dropout": DropoutCfg,
    "sensor_fault": SensorFaultCfg,
}
_UNION_MEMBER = re.compile(r"^(float|int|str|bool|(list|tuple|dict)\[.*\])$")


_MEMBER_NAMES = {
    "float": "a number",
    "int": "an integer",
    "str": "a string",
    "list[float]": "a list of numbers",
    "list[list[float]]": "a matrix (a list of lists of numbers)",
}


def _union_members(err: ValidationError, loc: tuple[Any, ...]) -> list[str]:
    """The members a union field accepts (from the errors at the same field), in words."""
    tag = next((i for i, x in enumerate(loc) if _UNION_MEMBER.match(str(x))), None)
    if tag is None:
        return []
    names = [str(x["loc"][tag]) for x in err.errors() if x["loc"][:tag] == loc[:tag]]
    names = [n for n in names if len(names) > 1 and _UNION_MEMBER.match(n)]
    return list(dict.fromkeys(_MEMBER_NAMES.get(n, n) for n in names))


def _format(err: ValidationError, raw: dict[str, Any]) -> str:
    e = err.errors()[0]
    parts = [f"[{x}]" if isinstance(x, int) else str(x) for x in e["loc"]]
    parts = [p for p in parts if not p.startswith("function-")]
    tags = {"quintic", "ptp", "steps", *law_kinds()}
    if parts and parts[0] == "disturbance":  # the kind tag of [[disturbance]] (not plant.impulse)
        tags |= set(_DISTURBANCES)
    parts = [p for i, p in enumerate(parts) if not (i > 0 and p in tags)]
    parts = [p for p in parts if not p.endswith("PlantCfg")]
    parts = [p for p in parts if not _UNION_MEMBER.match(p)]  # "psi.float" → "psi"
    parts, factor = user_loc(parts, raw)
    loc = ".".join(parts).replace(".[", "[")
    value = in_user_unit(e.get("input"), factor)
    msg = str(e["msg"]).removeprefix("Value error, ")
    members = _union_members(err, e["loc"])
    if members and e["type"].endswith("_type"):
        msg = "expected " + " or ".join(members)
    if e["type"] == "extra_forbidden":
        return f"{loc} = {value!r}: unknown key; {_valid_keys(parts[:-1], raw)}"
    if e["type"] == "union_tag_not_found" and parts and parts[-1] in _kinds():
        return f"{loc}.kind: missing; allowed kinds: {list(_kinds()[parts[-1]])}"
    if e["type"] == "union_tag_invalid" and isinstance(value, dict):
        return f"{loc}.kind = {value.get('kind')!r}: {msg}"
    if e["type"] == "value_error":
        return f"{loc}: {msg}"
    if e["type"] == "missing":
        return f"{loc}: missing; this key (or section) is required"
    return f"{loc} = {value!r}: {msg}"


def _kinds() -> dict[str, dict[str, type[BaseModel]]]:
    """Section → kind → its keys (the controller's: the registered law kinds)."""
    return {
        "controller": {name: k.cfg for name, k in law_kinds().items()},
        "reference": {"quintic": QuinticCfg, "ptp": PTPCfg, "steps": StepsCfg},
    }


def _section_class(path: list[str], raw: dict[str, Any]) -> type[BaseModel] | None:
    kinds = _kinds()
    cls: Any = Scenario
    node: Any = raw
    for i, part in enumerate(path):
        node = node.get(part, {}) if isinstance(node, dict) else {}
        if i == 0 and part in kinds:
            cls = kinds[part].get(str(node.get("kind")) if isinstance(node, dict) else "")
        elif i == 0 and part == "plant":
            two = isinstance(raw.get("model"), dict) and raw["model"].get("name") == "two_mass"
            cls = TwoMassPlantCfg if two else ArmPlantCfg
            if isinstance(raw.get("model"), dict) and raw["model"].get("name") == "acc92":
                cls = Acc92PlantCfg
            if isinstance(raw.get("model"), dict) and raw["model"].get("name") == "slide":
                cls = SlidePlantCfg
        elif i == 0 and part == "sensors":
            cls = SensorsCfg
        elif i == 1 and path[0] == "sensors":
            cls = SensorCfg
        elif i == 0 and part == "disturbance":  # path: disturbance, [i]
            items = node if isinstance(node, list) else []
            j = int(path[1].strip("[]")) if len(path) == 2 and path[1].strip("[]").isdigit() else -1
            item = items[j] if 0 <= j < len(items) and isinstance(items[j], dict) else {}
            return _DISTURBANCES.get(str(item.get("kind"))) if j >= 0 else None
        else:
            sub = {
                "model": ModelCfg,
                "timing": TimingCfg,
                "bounds": BoundsCfg,
                "aux": AuxCfg,
                "boundary": BoundaryCfg,
                "kappa_upper": KappaCfg,
                "kappa_lower": KappaCfg,
                "design": TwoMassPlantCfg,
                "init": InitCfg,
                "saturation": SaturationCfg,
                "observer": ObserverCfg,
            }
            cls = sub.get(part)
        if cls is None:
            return None
    return cls


def _valid_keys(path: list[str], raw: dict[str, Any]) -> str:
    cls = _section_class(path, raw)
    if cls is None:
        return "see the scenario reference in the README"
    return f"valid keys: {sorted(cls.model_fields)}"


def _set(tree: dict[str, Any], dotted: str, raw: str) -> None:
    try:
        value: Any = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    node = tree
    keys = dotted.split(".")
    for k in keys[:-1]:
        nxt = node.setdefault(k, {})
        if not isinstance(nxt, dict):
            raise FunnelMjError(f"--set {dotted}: {k!r} is not a table")
        node = nxt
    node[keys[-1]] = value


def _drop_other_units(raw: dict[str, Any], dotted: str, written: set[str]) -> None:
    """An override in one unit (``mu_rad``) replaces the file's key in another (``mu_deg``).

    Keys that other overrides wrote stay, so two overrides of one quantity are still refused.
    """
    *path, key = dotted.split(".")
    bases = SITES.get(tuple(path))
    base = split_unit(key, bases)[0] if bases else None
    node: Any = raw
    for p in path:
        node = node.get(p) if isinstance(node, dict) else None
    if base is None or not isinstance(node, dict):
        return
    for suffix in FACTORS:
        other = base + suffix
        if other != key and other in node and ".".join((*path, other)) not in written:
            del node[other]


def packaged_scenarios() -> dict[str, Path]:
    """Packaged scenario names → file paths."""
    return {p.stem: p for p in sorted(scenarios_dir().glob("*.toml"))}


def load_raw(name_or_path: str) -> tuple[dict[str, Any], Path]:
    """Read a scenario TOML by packaged name or path, unvalidated."""
    path = Path(name_or_path)
    if not path.suffix == ".toml":
        known = packaged_scenarios()
        if name_or_path not in known:
            raise FunnelMjError(
                f"scenario {name_or_path!r}: unknown; packaged scenarios: {sorted(known)}"
            )
        path = known[name_or_path]
    if not path.is_file():
        raise FunnelMjError(f"scenario file {str(path)!r} does not exist")
    try:
        return tomllib.loads(path.read_text(encoding="utf-8")), path
    except tomllib.TOMLDecodeError as exc:
        raise FunnelMjError(f"scenario file {path}: malformed TOML: {exc}") from None
    except UnicodeDecodeError as exc:
        raise FunnelMjError(
            f"scenario file {path}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at "
            f"offset {exc.start}); TOML files are UTF-8"
        ) from None
    except OSError as exc:
        raise FunnelMjError(f"scenario file {path}: cannot be read ({exc.strerror})") from None


def load_scenario(
    name_or_path: str, overrides: list[str] | tuple[str, ...] = (), seed: int | None = None
) -> Scenario:
    """Load, override (``key.path=value``) and validate a scenario.

    Raises:
        FunnelMjError: unknown scenario, malformed TOML, unknown key, bad value or unit.
    """
    raw, _ = load_raw(name_or_path)
    written: set[str] = set()
    for item in overrides:
        if "=" not in item:
            raise FunnelMjError(f"--set {item!r}: expected key=value")
        k, v = item.split("=", 1)
        _set(raw, k.strip(), v.strip())
        written.add(k.strip())
        _drop_other_units(raw, k.strip(), written)
    if seed is not None:
        raw["seed"] = seed
    return validate(raw)


def scenario_with(
    name: str, sections: dict[str, Any], overrides: list[str], seed: int | None = None
) -> Scenario:
    """Scenario ``name`` with whole top-level ``sections`` replaced, then ``overrides`` applied."""
    raw, _ = load_raw(name)
    raw |= {k: copy.deepcopy(v) for k, v in sections.items()}
    for item in overrides:
        k, v = item.split("=", 1)
        _set(raw, k.strip(), v.strip())
    if seed is not None:
        raw["seed"] = seed
    return validate(raw)


def read_toml(path: Path, what: str) -> dict[str, Any]:
    """A TOML file as a mapping; one line naming the file when it cannot be read."""
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError, OSError) as exc:
        raise FunnelMjError(f"{what} {path}: cannot be read: {exc}") from None


def validate(raw: dict[str, Any]) -> Scenario:
    """Validate a raw scenario mapping; raises FunnelMjError with one clear line."""
    try:
        keys = check_suffixes(raw)
    except FunnelMjError as exc:
        raise FunnelMjError(f"scenario: {exc}") from None
    try:
        sc = Scenario.model_validate(raw)
    except ValidationError as exc:
        raise FunnelMjError(f"scenario: {_format(exc, raw)}") from None
    sc._user_keys = keys
    return sc


def dump_toml(scenario: Scenario) -> str:
    """The resolved scenario as TOML (SI values; ``None`` entries left out)."""
    return tomli_w.dumps(scenario.model_dump(mode="json", exclude_none=True))
