"""Bad-input corpus, scenario keys: every key of the packaged scenarios × wrong type / NaN / unit.

Each case must be refused before anything is simulated, with one line that names the key as the
user wrote it (with its unit suffix) and, for range errors, the value in the user's unit.
"""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path
from typing import Any

import pytest

from funnel_mj.errors import FunnelMjError
from funnel_mj.scenario import load_scenario, packaged_scenarios, validate
from funnel_mj.scenario.factory import build

SCENARIOS = sorted(packaged_scenarios())  # every key of every packaged scenario


def _leaves(node: Any, path: tuple[str, ...] = ()) -> list[tuple[tuple[str, ...], Any]]:
    if isinstance(node, dict):
        return [leaf for k, v in node.items() for leaf in _leaves(v, (*path, k))]
    return [(path, node)]


def _with(raw: dict[str, Any], path: tuple[str, ...], value: Any) -> dict[str, Any]:
    out = tomllib.loads(Path(packaged_scenarios()[raw["name"]]).read_text())
    node = out
    for k in path[:-1]:
        node = node[k]
    node[path[-1]] = value
    return out


def _cases() -> list[Any]:
    cases = []
    for name in SCENARIOS:
        raw = tomllib.loads(packaged_scenarios()[name].read_text())
        for path, value in _leaves(raw):
            key = ".".join(path)
            if isinstance(value, str):
                bad: list[Any] = [1]  # a number where a string is expected
            elif isinstance(value, bool):
                bad = ["yes", 1]
            elif isinstance(value, int | float):
                bad = [str(value), True] + ([math.nan] if isinstance(value, float) else [])
            else:  # lists
                bad = ["oops", [True] * len(value)]
                if value and isinstance(value[0], float):
                    bad.append([math.nan] * len(value))
            cases += [pytest.param(name, path, b, id=f"{name}:{key}={b!r}") for b in bad]
    return cases


@pytest.mark.parametrize(("name", "path", "bad"), _cases())
def test_every_key_refuses_a_wrong_type_naming_the_key(
    name: str, path: tuple[str, ...], bad: Any
) -> None:
    raw = tomllib.loads(packaged_scenarios()[name].read_text())
    with pytest.raises(FunnelMjError) as exc:
        validate(_with(raw, path, bad))
    msg = str(exc.value)
    assert "\n" not in msg
    # the key as the user wrote it (a list item may be named as key[i]; a kind by its section)
    written = ".".join(path)
    assert written in msg or ".".join(path[:-1]) in msg, msg


STRICT = [
    # lax coercion (each was accepted before: pydantic ran in lax mode)
    ("manutec_r3_fc_mimo", 'controller.psi="0.2"', r"controller\.psi = '0\.2': expected a number"),
    ("manutec_r3_fc_mimo", "controller.t_i_s=true", r"controller\.t_i_s = True: Input should be"),
    ("manutec_r3_fc_mimo", "timing.control_every=true", r"timing\.control_every = True"),
    ("manutec_r3_fc_mimo", 'controller.anti_windup="yes"', r"anti_windup = 'yes'.*boolean"),
    ("manutec_r3_fc_mimo", "seed=true", r"seed = True"),
    ("two_mass_fc", 'plant.load_torque=[[1.0, "5"]]', r"plant\.load_torque\[0\]\[1\] = '5'"),
    ("two_mass_fc", "controller.aux.k=[0.5, 0.0, true]", r"controller\.aux\.k\[2\] = True"),
    # a numeric string under a *_deg key skipped the conversion (became 0.005 rad)
    ("manutec_r3_fc_mimo", 'controller.boundary.mu_deg="0.005"', r"mu_deg = '0\.005': expected"),
    # suffixes that do not fit the key's quantity
    ("manutec_r3_fc_mimo", "controller.boundary.mu_rad_s=0.01", r"mu_rad_s = 0\.01: .*angle"),
    ("manutec_r3_fc_mimo", "reference.end_rad_s=[0.0]", r"reference\.end_rad_s = .*angle"),
    ("manutec_r3_erc_siso", "controller.mu_rad_s=0.5", r"controller\.mu_rad_s = 0\.5"),
    ("two_mass_fc", "controller.boundary.f_inf_deg=0.2", r"f_inf_deg = 0\.2: .*speed.*f_inf_rad_s"),
    ("two_mass_fc", "reference.values_deg=[1.0, 2.0]", r"values_deg = .*speed"),
    ("two_mass_erc", "controller.mu_deg=1.0", r"controller\.mu_deg = 1\.0: .*speed"),
    # out of range: the key as written and the value in the user's unit
    ("manutec_r3_fc_mimo", "controller.boundary.mu_deg=-1", r"mu_deg = -1\.0: .*greater than 0"),
    ("manutec_r3_fc_mimo", 'reference={kind="quintic"}', r"reference\.start: missing; .*required"),
    ("manutec_r3_fc_mimo", "reference.end_deg=[1.0, 2.0, 3.0, nan, 5.0, 6.0]",
     r"reference\.end_deg\[3\] = nan: .*finite"),
]  # fmt: skip


@pytest.mark.parametrize(("name", "override", "pattern"), STRICT)
def test_strict_types_and_units(name: str, override: str, pattern: str) -> None:
    with pytest.raises(FunnelMjError) as exc:
        build(load_scenario(name, [override, "timing.duration_s=0.01"]))
    assert re.search(pattern, str(exc.value)), str(exc.value)


def test_ints_are_still_numbers() -> None:
    sc = load_scenario("manutec_r3_fc_mimo", ["controller.psi=10", "controller.boundary.f0_deg=2"])
    assert sc.controller.psi == 10.0
    assert sc.controller.boundary.f0 == pytest.approx(math.radians(2.0))  # type: ignore[union-attr]


def test_matrix_gain_of_the_wrong_shape_blames_its_own_key() -> None:
    # before: a 2×2 k_p on the 6-axis arm was reported as a k_d shape error
    sc = load_scenario("manutec_r3_fc_mimo", ["controller.aux.k_p=[[1.0, 0.0], [0.0, 1.0]]"])
    with pytest.raises(FunnelMjError, match=r"^controller\.aux\.k_p = \[\[1\.0, 0\.0\]"):
        build(sc)
