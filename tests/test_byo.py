"""Bring your own arm: URDF scenarios hold the paper's bounds; the ``run --urdf`` template."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
import yourdfpy
from click.testing import CliRunner

from funnel_mj import FunnelMjError
from funnel_mj.cli import main
from funnel_mj.outputs.metrics import compute_metrics
from funnel_mj.plants.urdf import urdf_path
from funnel_mj.runner.simulation import simulate
from funnel_mj.scenario import QuinticCfg, load_raw, load_scenario, validate
from funnel_mj.scenario.byo import home_move, urdf_raw, urdf_scenario
from funnel_mj.scenario.factory import build

ARMS = {"ur5_fc_mimo": 6, "panda_fc_siso": 7, "z1_fc_mimo": 6}  # scenario -> actuated axes
PAPER = {  # the paper's funnel settings, as in manutec_r3_fc_mimo / _siso
    "psi": 10.0,
    "t_i_s": 0.1,
    "aux": {"k_p": 1.0, "k_d": 0.01},
    "boundary": {"f0_deg": 1.0, "mu_deg": 0.5, "delta_deg": 0.75, "tau_delta_s": 0.3},
}

LINK = """<link name="{name}"><inertial><origin xyz="0 0 {z}"/><mass value="{mass}"/>
  <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  <visual><origin xyz="0 0 {z}"/><geometry>{geom}</geometry></visual></link>"""


def _toy(
    tmp_path: Path, joint2: str = "revolute", geom: str = '<box size="0.05 0.05 0.3"/>'
) -> Path:
    """A 2-joint arm standing up: base -j1 (z)- a -j2 (y, at 0.3 m)- b (0.3 m box)."""
    links = [
        LINK.format(name="base", z=0.05, mass=3.0, geom='<box size="0.2 0.2 0.1"/>'),
        LINK.format(name="a", z=0.15, mass=2.0, geom='<cylinder radius="0.04" length="0.3"/>'),
        LINK.format(name="b", z=0.15, mass=1.0, geom=geom),
    ]
    lim = '<limit lower="-2" upper="2" effort="40" velocity="2"/>'
    text = f"""<robot name="toy">{"".join(links)}
      <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
        <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>{lim}</joint>
      <joint name="j2" type="{joint2}"><parent link="a"/><child link="b"/>
        <origin xyz="0 0 0.3"/><axis xyz="0 1 0"/>{lim}</joint></robot>"""
    path = tmp_path / "toy.urdf"
    path.write_text(text)
    return path


def _cli(*args: str) -> tuple[int, str, str]:
    res = CliRunner().invoke(main, list(args))
    return res.exit_code, res.stdout, res.stderr


# -- the packaged URDF scenarios -------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(ARMS))
def test_urdf_scenario_holds_its_bounds(name: str) -> None:
    sc = load_scenario(name)
    result = simulate(sc, progress=False)
    m = compute_metrics(result)
    assert m.passed, m.bounds
    assert m.values["funnel_violations"] == 0
    assert max(m.values["max_abs_error_motor_deg"]) <= 0.5
    assert max(m.values["saturation_duty"]) == 0.0  # 9 A is never reached
    assert result.setup.plant.n_channels == ARMS[name]  # grippers locked, not actuated
    assert int(np.sum(result.setup.plant.elastic)) == 3  # "first3", as on the Manutec


@pytest.mark.parametrize("name", sorted(ARMS))
def test_urdf_scenario_keeps_the_paper_settings_and_the_joint_limits(name: str) -> None:
    raw, _ = load_raw(name)
    c = raw["controller"]
    assert {k: c[k] for k in PAPER} == PAPER
    assert raw["plant"]["current_limit_a"] == 9.0
    assert (
        raw["bounds"]["max_abs_error_motor_deg"] == 0.5 and raw["bounds"]["funnel_violations"] == 0
    )
    sc = validate(raw)
    ref = sc.reference
    assert isinstance(ref, QuinticCfg)
    robot = yourdfpy.URDF.load(str(urdf_path(str(sc.model.urdf))), load_meshes=False).robot
    locked = set(sc.model.locked)
    moving = [
        j for j in robot.joints
        if j.type != "fixed" and j.mimic is None and j.name not in locked
    ]  # fmt: skip
    assert len(moving) == len(ref.start) == len(ref.end)
    for j, a, b in zip(moving, ref.start, ref.end, strict=True):
        for q in (a, b):  # a quintic never overshoots its end points
            assert j.limit.lower <= q <= j.limit.upper, (j.name, math.degrees(q))
        peak_speed = 1.875 * abs(b - a) / ref.duration_s  # quintic: 15/8 · Δq / T
        assert peak_speed <= 0.8 * j.limit.velocity, (j.name, peak_speed)


# -- the generic template --------------------------------------------------------------------
def test_home_move_stays_inside_the_limits() -> None:
    d = math.radians
    start, end = home_move([(-1.0, 1.0), (d(-3.0), 0.0), (d(20.0), d(170.0)), None, (0.0, 0.04)])
    assert start[0] == 0.0 and end[0] == pytest.approx(d(10))
    # narrow: a quarter of the span from either limit, the move shortened to fit
    assert start[1] == pytest.approx(d(-0.75)) and end[1] == pytest.approx(d(-2.25))
    assert start[2] == pytest.approx(d(25.0)) and end[2] == pytest.approx(d(35.0))
    assert (start[3], end[3]) == (0.0, pytest.approx(d(10.0)))  # unlimited
    assert start[4] == pytest.approx(0.01) and end[4] == pytest.approx(0.03)  # prismatic [m]


def test_template_is_the_paper_mimo_setting_with_a_small_move() -> None:
    sc = urdf_scenario("ur5")
    assert sc.name == "byo_ur5" and sc.model.elastic == "first3"
    c = sc.controller
    assert c.kind == "funnel" and c.mode == "mimo" and c.psi == 10.0 and c.t_i_s == 0.1
    assert sc.bounds.max_abs_error_motor_deg == 0.5 and sc.bounds.funnel_violations == 0
    # the same bounds as the packaged arms: the link side (spring deflection included) too
    assert sc.bounds.max_abs_error_link_deg == 0.5
    ref = sc.reference
    assert isinstance(ref, QuinticCfg) and ref.duration_s == 1.5
    step = np.degrees(np.subtract(ref.end, ref.start))
    np.testing.assert_allclose(step, 10.0, atol=1e-9)
    # the UR5's zero pose (arm stretched out at 9 cm) dips into the floor: shoulder lifted 30 deg
    np.testing.assert_allclose(np.degrees(ref.start), [0, -30, 0, 0, 0, 0], atol=1e-9)


def test_template_overrides_and_absolute_path(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _toy(tmp_path)
    monkeypatch.chdir(tmp_path)
    sc = urdf_scenario("toy.urdf", ["timing.duration_s=0.4"], seed=3)
    assert sc.timing.duration_s == 0.4 and sc.seed == 3 and sc.name == "byo_toy"
    assert sc.model.urdf == str(tmp_path / "toy.urdf")


def test_template_locked_joints_leave_the_move() -> None:
    sc = urdf_scenario("panda", ['model.locked=["panda_finger_joint1"]'])
    assert sc.model.locked == ["panda_finger_joint1"]
    assert isinstance(sc.reference, QuinticCfg) and len(sc.reference.start) == 7
    with pytest.raises(FunnelMjError, match=r"model\.locked = 3: expected a list"):
        urdf_scenario("panda", ["model.locked=3"])


def test_template_holding_more_than_the_drive_warns(caplog: pytest.LogCaptureFixture) -> None:
    urdf_raw("baxter")  # its shoulders (50 N·m) cannot hold the stretched arms
    assert "gravity needs 10.2 A on joint3 (right_s1), above the 9 A limit" in caplog.text


# -- run --urdf ------------------------------------------------------------------------------
def test_cli_run_urdf_robot_name(tmp_path: Path) -> None:
    out = tmp_path / "ur5"
    code, stdout, stderr = _cli("run", "--urdf", "ur5", "--out", str(out), "--no-record")
    assert code == 0, (stdout, stderr)
    assert "scenario byo_ur5" in stdout and "PASSED" in stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["passed"] and len(s["metrics"]["max_abs_error_motor_deg"]) == 6
    assert 'urdf = "ur5"' in (out / "scenario.toml").read_text()


def test_cli_run_urdf_path(tmp_path: Path) -> None:
    out = tmp_path / "toy"
    urdf = _toy(tmp_path)
    code, stdout, stderr = _cli(
        "run", "--urdf", str(urdf), "--set", "timing.duration_s=1.0", "--out", str(out),
        "--no-record",
    )  # fmt: skip
    assert code == 0, (stdout, stderr)
    assert "scenario byo_toy" in stdout and "PASSED" in stdout
    assert load_scenario(str(out / "scenario.toml")).model.urdf == str(urdf)


def _one_line_exit_2(args: list[str], pattern: str, out: Path) -> None:
    code, stdout, stderr = _cli("run", *args, "--out", str(out), "--no-record")
    assert code == 2, (stdout, stderr)
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), stderr
    assert re.search(pattern, lines[0]), lines[0]
    assert not out.exists()


def test_cli_urdf_missing_mesh(tmp_path: Path) -> None:
    urdf = _toy(tmp_path, geom='<mesh filename="meshes/gone.stl"/>')
    pattern = r"link 'b': mesh file 'meshes/gone\.stl' not found \(looked at "
    _one_line_exit_2(["--urdf", str(urdf)], pattern, tmp_path / "o")


def test_cli_urdf_unknown_robot_lists_the_available_ones(tmp_path: Path) -> None:
    pattern = r"robot = 'ur55': unknown robot; available: \[.*'panda'.*'ur5'.*'z1'"
    _one_line_exit_2(["--urdf", "ur55"], pattern, tmp_path / "o")


def test_cli_urdf_unsupported_joint_type(tmp_path: Path) -> None:
    urdf = _toy(tmp_path, joint2="floating")
    pattern = r"joint 'j2': type 'floating' is not supported; supported types: \["
    _one_line_exit_2(["--urdf", str(urdf)], pattern, tmp_path / "o")


@pytest.mark.parametrize("args", [[], ["ur5_fc_mimo", "--urdf", "ur5"]])
def test_cli_run_needs_exactly_one_of_scenario_and_urdf(args: list[str], tmp_path: Path) -> None:
    _one_line_exit_2(args, r"give either SCENARIO or --urdf PATH", tmp_path / "o")


# -- model.locked ----------------------------------------------------------------------------
def test_locked_needs_a_urdf_model() -> None:
    raw, _ = load_raw("manutec_r3_fc_mimo")
    raw["model"]["locked"] = ["joint1"]
    with pytest.raises(FunnelMjError, match=r"model: locked = \['joint1'\]: only a urdf model"):
        validate(raw)


def test_locked_unknown_joint_lists_the_joints() -> None:
    sc = load_scenario("panda_fc_siso", ['model.locked=["finger"]'])
    with pytest.raises(
        FunnelMjError, match=r"locked: unknown joints \['finger'\]; allowed .*panda"
    ):
        build(sc)
