"""The engine and the runner know a plant by its layout (``plants.protocol``), not its class."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import funnel_mj
from funnel_mj.runner.env import make_env
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import load_scenario
from funnel_mj.scenario.factory import build

PKG = Path(funnel_mj.__file__).parent
# a load-torque step inside the run, implicit friction, the torque limit hit: every plant-layer
# input the servo layout carries changes the traces
SERVO = [
    "timing.duration_s=0.5",
    "plant.load_torque=[[0.1, 2.0], [0.3, -1.0]]",
    "plant.torque_limit_nm=5.0",
    "controller.anti_windup=true",
]


def _plant_classes() -> set[str]:
    """The plant classes of ``funnel_mj.plants`` (``class …Plant``) and the ``Plant`` union."""
    names = {"Plant"}
    for path in (PKG / "plants").glob("*.py"):
        tree = ast.parse(path.read_text())
        names |= {n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef)}
    return {n for n in names if n.endswith("Plant")}


class _RuntimeNames(ast.NodeVisitor):
    """Names used at run time: not in annotations, not under ``if TYPE_CHECKING:``."""

    def __init__(self) -> None:
        self.found: list[tuple[int, str]] = []

    def visit_If(self, node: ast.If) -> None:
        if isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_arg(self, node: ast.arg) -> None:
        pass  # its annotation only

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        for child in (*node.decorator_list, node.args, *node.body):
            self.visit(child)

    def visit_AnnAssign(self, node: ast.AnnAssign) -> None:
        for child in (node.target, node.value):
            if child is not None:
                self.visit(child)

    def visit_Name(self, node: ast.Name) -> None:
        self.found.append((node.lineno, node.id))

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        self.found += [(node.lineno, a.name) for a in node.names]


def test_engine_and_runner_have_no_runtime_reference_to_a_plant_class() -> None:
    classes = _plant_classes()
    assert {"ArmPlant", "TwoMassPlant", "Acc92Plant", "SlidePlant"} <= classes  # the scan sees them
    hits = []
    for pkg in ("engine", "runner"):
        for path in sorted((PKG / pkg).glob("*.py")):
            v = _RuntimeNames()
            v.visit(ast.parse(path.read_text()))
            hits += [f"{pkg}/{path.name}:{ln} {name}" for ln, name in v.found if name in classes]
    assert hits == []


class _NotATwoMassPlant:
    """A servo that is no ``TwoMassPlant``: it forwards every attribute to one."""

    def __init__(self, inner: Any) -> None:
        self._inner = inner

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)


@pytest.mark.parametrize("engine_law", ["compiled", "python"])
def test_a_plant_with_the_servo_layout_runs_as_the_servo(engine_law: Any) -> None:
    """The engine steps any plant with a servo layout as the servo: same traces, bit for bit."""
    sc = load_scenario("two_mass_fc", SERVO)
    ref = simulate(sc, setup=build(sc), engine_law=engine_law)
    s = build(sc)
    s.plant = _NotATwoMassPlant(s.plant)  # type: ignore[assignment]
    got = simulate(sc, setup=s, engine_law=engine_law)
    assert got.engine["law"] == engine_law
    assert np.max(np.abs(ref.traces["input/applied"])) == 5.0  # the torque limit is hit
    for name in ref.traces.signals:
        np.testing.assert_array_equal(got.traces[name], ref.traces[name], err_msg=name)
    # the load torque the run ends with, as the plant's own before_step would leave it
    assert got.setup.plant.truth()["load_torque"][0] == -1.0


def test_the_dm_env_steps_a_plant_with_the_servo_layout_as_the_servo() -> None:
    """Held steps add the servo's plant layer from its layout: same observations, bit for bit."""
    sc = load_scenario("two_mass_fc", SERVO)
    obs = []
    for wrap in (False, True):
        s = build(sc)
        if wrap:
            s.plant = _NotATwoMassPlant(s.plant)  # type: ignore[assignment]
        env = make_env(sc, setup=s)
        env.reset()
        # 400 steps of 0.5 ms: the last one starts at 0.1995 s, after the first load step
        rows = [env.step(np.array([3.0])).observation["omega_a"] for _ in range(400)]
        obs.append(np.concatenate(rows))
        assert env.task.plant.truth()["load_torque"][0] == 2.0
    np.testing.assert_array_equal(obs[1], obs[0])
    assert np.ptp(obs[0]) > 0.0  # the load moved


def _law_classes() -> set[str]:
    """The classes of ``funnel_mj.controllers`` that are laws or their cores: every class there
    but the protocols (``ControlLaw``, ``CompiledLaw``), the references and the boundaries."""
    names = set()
    for path in (PKG / "controllers").glob("*.py"):
        if path.stem in ("references", "boundaries", "base", "compiled_law"):
            continue
        tree = ast.parse(path.read_text())
        names |= {n.name for n in ast.walk(tree) if isinstance(n, ast.ClassDef)}
    return names


def test_the_engine_has_no_runtime_reference_to_a_law_class() -> None:
    """The engine knows a law through the protocols only: a numpy law's ``traces`` and
    ``trace_row``, a compiled step by address, the twin table (``controllers.twins``)."""
    classes = _law_classes()
    assert {"FunnelLaw", "FamilyLaw", "ErcController", "PPICascade"} <= classes  # seen
    hits = []
    for path in sorted((PKG / "engine").glob("*.py")):
        v = _RuntimeNames()
        v.visit(ast.parse(path.read_text()))
        hits += [f"engine/{path.name}:{ln} {name}" for ln, name in v.found if name in classes]
    assert hits == []
