"""URDF import: robot lookup, drive sizing, inertials, limits and kinematics, gravity hold."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yourdfpy
from numpy.testing import assert_allclose

from funnel_mj import FunnelMjError
from funnel_mj.plants.urdf import (
    DriveSpec,
    available_robots,
    build_model,
    build_spec,
    default_drive,
    urdf_path,
)

ROBOTS = ["ur5", "panda", "z1", "xarm"]  # DAE converted (ur5, panda, z1), STL files (xarm)
ROTOR_MASS = 1e-3  # the tiny rotor bodies' mass, kg

LINK = """<link name="{name}"><inertial><origin xyz="0 0 0.1" rpy="0.3 -0.2 0.5"/>
  <mass value="{mass}"/><inertia ixx="0.02" iyy="0.03" izz="0.04" ixy="0.001" ixz="-0.002"
  iyz="0.003"/></inertial><visual><geometry>{geom}</geometry></visual></link>"""
BOX = '<box size="0.1 0.1 0.2"/>'


def _urdf(tmp_path: Path, joint2: str = "revolute", geom2: str = BOX) -> Path:
    """A 2-link arm on a fixed base plus a follower finger: base -j1- a -j2- b -(mimic)- c."""
    links = [
        LINK.format(name=n, mass=m, geom=g)
        for n, m, g in [
            ("base", 2.0, BOX),
            ("a", 1.5, '<cylinder radius="0.05" length="0.3"/>'),
            ("b", 1.0, geom2),
            ("c", 0.2, '<sphere radius="0.03"/>'),
        ]
    ]
    lim = '<limit lower="-1.5" upper="2.0" effort="50" velocity="2"/>'
    text = f"""<robot name="toy">{"".join(links)}
      <joint name="j1" type="continuous"><parent link="base"/><child link="a"/>
        <origin xyz="0 0 0.2"/><axis xyz="0 0 1"/><limit effort="80" velocity="2"/></joint>
      <joint name="j2" type="{joint2}"><parent link="a"/><child link="b"/>
        <origin xyz="0 0.1 0.3" rpy="0.2 0 0"/><axis xyz="0 1 0"/>{lim}</joint>
      <joint name="j3" type="revolute"><parent link="b"/><child link="c"/>
        <origin xyz="0 0 0.2"/><axis xyz="1 0 0"/>{lim}<mimic joint="j2" multiplier="0.5"/>
      </joint></robot>"""
    path = tmp_path / "toy.urdf"
    path.write_text(text)
    return path


def _hold_state(model: mujoco.MjModel, q: np.ndarray) -> tuple[mujoco.MjData, np.ndarray]:
    """Link pose q, springs preloaded (rotor = q + τ_g/(c·i²)) and the gravity-holding currents."""
    data = mujoco.MjData(model)
    n = model.nu
    link = [model.joint(f"joint{k}") for k in range(1, n + 1)]
    for jnt, qk in zip(link, q, strict=True):
        data.qpos[jnt.qposadr[0]] = qk
    joint_eqs = [e for e in range(model.neq) if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT]
    for e in joint_eqs:  # mimic follower: q1 = a0 + a1·q2
        a, b = model.jnt_qposadr[model.eq_obj1id[e]], model.jnt_qposadr[model.eq_obj2id[e]]
        data.qpos[a] = model.eq_data[e, 0] + model.eq_data[e, 1] * data.qpos[b]
    mujoco.mj_forward(model, data)  # rotors still at q: springs unloaded, qfrc_bias = gravity
    tau = data.qfrc_bias.copy()
    for e in joint_eqs:  # the leader's motor carries the follower's gravity load
        tau[model.jnt_dofadr[model.eq_obj2id[e]]] += (
            model.eq_data[e, 1] * tau[model.jnt_dofadr[model.eq_obj1id[e]]]
        )
    ctrl = np.zeros(n)
    for k, jnt in enumerate(link, start=1):
        t = tau[jnt.dofadr[0]]
        tendon = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"spring{k}")
        if tendon >= 0:  # the rotor dof has no gravity of its own; its motor balances the spring
            rotor = model.joint(f"rotor{k}").qposadr[0]
            data.qpos[rotor] = q[k - 1] + t / model.tendon_stiffness[tendon]
        ctrl[k - 1] = t / model.actuator_gear[k - 1, 0]
    data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    return data, ctrl


def _home(model: mujoco.MjModel) -> np.ndarray:
    ids = [model.joint(f"joint{k}").id for k in range(1, model.nu + 1)]
    lo, hi = model.jnt_range[ids].T
    return np.where(model.jnt_limited[ids], np.clip(0.0, lo, hi), 0.0)


def _random_pose(model: mujoco.MjModel, rng: np.random.Generator) -> np.ndarray:
    ids = [model.joint(f"joint{k}").id for k in range(1, model.nu + 1)]
    lo, hi = model.jnt_range[ids].T
    limited = model.jnt_limited[ids].astype(bool)
    return rng.uniform(np.where(limited, lo, -math.pi), np.where(limited, hi, math.pi))


def _free_pose(model: mujoco.MjModel, seed: int) -> tuple[np.ndarray, mujoco.MjData, np.ndarray]:
    """A seeded random pose clear of the floor (the links touch nothing else), held."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        q = _random_pose(model, rng)
        data, ctrl = _hold_state(model, q)
        if data.ncon == 0:
            return q, data, ctrl
    raise AssertionError("no pose clear of the floor found")


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request: pytest.FixtureRequest) -> tuple[str, mujoco.MjModel, list[str]]:
    spec, names = build_spec(request.param, elastic="first3")
    return request.param, spec.compile(), names


# -- robot lookup ------------------------------------------------------------------------------


def test_available_robots_resolve_to_urdf_files() -> None:
    robots = available_robots()
    for name in [*ROBOTS, "kinova", "so101"]:
        assert name in robots
        assert urdf_path(name).suffix == ".urdf" and urdf_path(name).is_file()


def test_unknown_robot_lists_the_available_ones() -> None:
    with pytest.raises(FunnelMjError, match=r"robot = 'r2d2': unknown robot; available: \[.*'ur5'"):
        urdf_path("r2d2")
    with pytest.raises(FunnelMjError, match="unknown robot"):
        build_model("r2d2")


# -- drives ------------------------------------------------------------------------------------


def test_default_drive_reproduces_manutec_axis_1() -> None:
    # Manutec axis 1: 1098 N·m at 9 A, 3 rad/s -> i = 105, k_m = 1.1616 N·m/A, J = 1.3e-3 kg·m².
    d = default_drive(1098.0, 3.0, elastic=True)
    assert_allclose([d.gear_ratio, d.k_m, d.rotor_inertia], [105, 1.1619, 1.3e-3], rtol=1e-3)
    assert_allclose(d.torque_limit, 1098.0, rtol=1e-12)  # 9 A · k_m · |i| = effort limit
    assert d.stiffness is not None  # without a link inertia: locked-link mode √(c/J) = 150 rad/s
    assert_allclose(math.sqrt(d.stiffness / d.rotor_inertia), 150.0, rtol=1e-12)


def test_default_drive_sizes_the_spring_by_the_link_inertia() -> None:
    d = default_drive(87.0, 2.175, elastic=True, link_inertia=0.4)
    assert d.stiffness is not None
    assert_allclose(math.sqrt(d.stiffness * d.gear_ratio**2 / 0.4), 150.0, rtol=1e-12)
    assert_allclose(d.damping, 0.1 * math.sqrt(d.stiffness * d.rotor_inertia), rtol=1e-12)
    rigid = default_drive(87.0, 2.175, elastic=False)
    assert rigid.stiffness is None and not rigid.elastic and rigid.damping == 0.0
    assert_allclose([rigid.coulomb, rigid.viscous], [0.05 * 87, 0.03 * 87 / 2.175])


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("gear_ratio", 0.0, "gear_ratio = 0"),
        ("rotor_inertia", -1.0, "rotor_inertia = -1.0: allowed range is > 0"),
        ("stiffness", 0.0, "stiffness = 0.0: allowed range is > 0"),
        ("coulomb", -0.1, "coulomb = -0.1: allowed range is >= 0"),
        ("k_m", math.nan, "k_m = nan: must be finite"),
    ],
)
def test_drive_spec_rejects_bad_values(key: str, value: float, match: str) -> None:
    good = {
        "gear_ratio": -50.0,
        "rotor_inertia": 1e-4,
        "stiffness": 10.0,
        "damping": 0.0,
        "coulomb": 1.0,
        "viscous": 0.1,
        "k_m": 0.2,
        "current_limit": 9.0,
    }
    assert DriveSpec(**good).gear == 50.0 * 0.2  # |i|·k_m
    with pytest.raises(FunnelMjError, match=match):
        DriveSpec(**{**good, key: value})


# -- the example-robot-data arms ---------------------------------------------------------------


def test_names_follow_the_package_conventions(robot: tuple) -> None:
    name, model, joints = robot
    n = len(joints)
    assert model.nu == n and n >= 6
    for k in range(1, n + 1):
        motor = f"rotor{k}" if k <= 3 else f"joint{k}"
        assert model.actuator(f"axis{k}").trnid[0] == model.joint(motor).id
        for sensor, target in [
            ("motor_pos", motor),
            ("motor_vel", motor),
            ("link_pos", f"joint{k}"),
            ("link_vel", f"joint{k}"),
        ]:
            assert model.sensor(f"{sensor}{k}").objid[0] == model.joint(target).id
    for k in (1, 2, 3):  # the spring couples +rotor, -joint
        tendon = model.tendon(f"spring{k}")
        wraps = model.wrap_objid[model.tendon_adr[tendon.id] : model.tendon_adr[tendon.id] + 2]
        assert list(wraps) == [model.joint(f"rotor{k}").id, model.joint(f"joint{k}").id]
        assert_allclose(
            model.wrap_prm[model.tendon_adr[tendon.id] : model.tendon_adr[tendon.id] + 2],
            [1.0, -1.0],
        )
        assert model.joint(f"rotor{k}").armature > 0 and model.joint(f"joint{k}").armature == 0
        assert (
            model.body(f"rotor{k}").parentid
            == model.body(int(model.joint(f"joint{k}").bodyid[0])).parentid
        )
    assert (
        model.opt.timestep == 5e-4
        and model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    )
    assert_allclose(model.opt.gravity, [0, 0, -9.81])
    assert model.geom("floor").type == mujoco.mjtGeom.mjGEOM_PLANE and model.nlight >= 1
    assert model.nmesh > 0, f"{name}: visual meshes expected"


def test_masses_limits_and_kinematics_match_the_urdf(robot: tuple) -> None:
    name, model, joints = robot
    ref = yourdfpy.URDF.load(str(urdf_path(name)), build_scene_graph=True, load_meshes=False)
    masses = {ln.name: ln.inertial.mass if ln.inertial else 0.0 for ln in ref.robot.links}
    # Every link keeps its own body (fixed joints give jointless bodies): one-to-one, exact.
    for link, mass in masses.items():
        if link != "world":
            assert model.body(link).mass[0] == pytest.approx(mass, rel=1e-12, abs=1e-15)
    assert_allclose(model.body_subtreemass[0], sum(masses.values()) + 3 * ROTOR_MASS, rtol=1e-12)
    for k, joint in enumerate(joints, start=1):
        urdf_joint, jnt = ref.joint_map[joint], model.joint(f"joint{k}")
        if urdf_joint.type == "continuous":
            assert not jnt.limited[0]
        else:
            assert jnt.limited[0]
            assert_allclose(jnt.range, [urdf_joint.limit.lower, urdf_joint.limit.upper], rtol=0)
        # Default drive: 9 A through gear |i|·k_m gives the URDF effort limit.
        assert_allclose(9.0 * model.actuator_gear[k - 1, 0], urdf_joint.limit.effort, rtol=1e-12)
    # World CoM and world inertia of every link at a random pose against yourdfpy's FK.
    q = _random_pose(model, np.random.default_rng(7))
    ref.update_cfg({j: q[k] for k, j in enumerate(joints)})
    data, _ = _hold_state(model, q)
    for link in masses:
        inertial = ref.link_map[link].inertial
        if link == "world" or inertial is None or not inertial.mass:
            continue
        tf = ref.get_transform(link, ref.base_link) @ inertial.origin  # the root sits at 0
        body = model.body(link).id
        assert_allclose(data.xipos[body], tf[:3, 3], atol=1e-9)
        rot = data.ximat[body].reshape(3, 3)
        world = rot @ np.diag(model.body_inertia[body]) @ rot.T
        expected = tf[:3, :3] @ inertial.inertia @ tf[:3, :3].T
        assert_allclose(world, expected, atol=1e-8)  # 1e-9 floor on singular tensors


def test_mass_matrix_is_positive_definite_over_random_poses(robot: tuple) -> None:
    _, model, _ = robot
    rng = np.random.default_rng(1)
    mass = np.zeros((model.nv, model.nv))
    for _ in range(20):
        data, _ = _hold_state(model, _random_pose(model, rng))
        mujoco.mj_fullM(model, data, mass)
        assert_allclose(mass, mass.T, atol=1e-12)
        assert np.linalg.eigvalsh(mass)[0] > 0


def test_scene_holds_a_pose_for_one_second_without_warnings(robot: tuple) -> None:
    name, model, _ = robot
    model = copy.copy(model)
    model.dof_frictionloss[:] = 0.0  # so that only the currents hold the arm, not friction
    q, data, ctrl = _free_pose(model, seed=3)
    ids = [model.joint(f"joint{k}").qposadr[0] for k in range(1, model.nu + 1)]
    for _ in range(round(1.0 / model.opt.timestep)):
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning), f"{name}: MuJoCo warnings"
    assert data.ncon == 0
    # Exact to ~1e-12 rad for ur5, z1, xarm; the Panda's soft finger equality (mimic) needs a small
    # violation to carry the follower finger, a transient that moves the wrist by ~3e-5 rad.
    assert_allclose(data.qpos[ids], q, atol=1e-4)
    assert np.max(np.abs(data.qvel)) < 1e-3


@pytest.mark.parametrize("name", ["kinova", "so101"])
def test_all_elastic_springs_set_a_150_rad_s_locked_rotor_mode(name: str) -> None:
    model = build_model(name, elastic="all", meshes=False)
    data = mujoco.MjData(model)
    q = _home(model)
    for k in range(model.nu):  # home: 0 clipped into the limits, rotors aligned
        data.qpos[model.joint(f"joint{k + 1}").qposadr[0]] = q[k]
        data.qpos[model.joint(f"rotor{k + 1}").qposadr[0]] = q[k]
    mujoco.mj_forward(model, data)
    mass = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, mass)
    dofs = [model.joint(f"joint{k + 1}").dofadr[0] for k in range(model.nu)]
    assert_allclose(np.sqrt(model.tendon_stiffness / mass[dofs, dofs]), 150.0, rtol=1e-9)
    _, data, ctrl = _free_pose(model, seed=5)
    for _ in range(1000):  # the stiffest coupled modes stay well inside the 0.5 ms step
        data.ctrl[:] = ctrl
        mujoco.mj_step(model, data)
    assert all(w.number == 0 for w in data.warning) and np.all(np.isfinite(data.qpos))
    assert np.max(np.abs(data.qvel)) < 1e-6


# -- small URDFs: prismatic, mimic, locked, primitives, errors ---------------------------------


def test_toy_urdf_primitives_mimic_locked_and_rotated_inertia(tmp_path: Path) -> None:
    model = build_model(_urdf(tmp_path, joint2="prismatic"), elastic={"j1"})
    assert model.nu == 2 and model.ntendon == 1 and model.neq == 1  # j3 follows j2
    assert model.eq_obj2id[0] == model.joint("joint2").id and model.eq_data[0, 1] == 0.5
    assert model.jnt_type[model.joint("joint2").id] == mujoco.mjtJoint.mjJNT_SLIDE
    assert not model.jnt_limited[model.joint("joint1").id]  # continuous
    assert {model.geom_type[g] for g in range(model.ngeom)} >= {2, 5, 6}  # sphere, cylinder, box
    base = model.body("base").id
    flat = np.zeros(9)
    mujoco.mju_quat2Mat(flat, model.body_iquat[base])
    rot = flat.reshape(3, 3)
    (cr, cp, cy), (sr, sp, sy) = np.cos([0.3, -0.2, 0.5]), np.sin([0.3, -0.2, 0.5])
    rpy = np.array(  # URDF rpy = Rz(yaw)·Ry(pitch)·Rx(roll)
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )
    tensor = np.array([[0.02, 0.001, -0.002], [0.001, 0.03, 0.003], [-0.002, 0.003, 0.04]])
    body_tensor = rot @ np.diag(model.body_inertia[base]) @ rot.T
    assert_allclose(body_tensor, rpy @ tensor @ rpy.T, atol=1e-12)  # eigen-decomposition round-off
    assert_allclose(model.body_ipos[base], [0, 0, 0.1], atol=1e-15)
    locked = build_model(tmp_path / "toy.urdf", locked=["j2"])
    assert locked.nu == 1 and locked.neq == 0 and locked.njnt == 1  # j3 welded with its leader
    drives = {"j1": default_drive(80.0, 2.0, elastic=True)}
    spec, names = build_spec(tmp_path / "toy.urdf", drives=drives, meshes=False)
    assert names == ["j1", "j2"] and spec.compile().ntendon == 1


def test_unreadable_mesh_falls_back_to_a_stick_figure(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    (tmp_path / "broken.dae").write_text("not collada")
    model = build_model(_urdf(tmp_path, geom2='<mesh filename="broken.dae"/>'))
    assert "broken.dae: trimesh could not read it" in caplog.text
    body = model.body("b").id
    assert model.body_geomnum[body] == 1
    assert model.geom_type[model.body_geomadr[body]] == mujoco.mjtGeom.mjGEOM_CAPSULE


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_unsupported_joint_types_are_named(tmp_path: Path, kind: str) -> None:
    match = rf"joint 'j2': type '{kind}' is not supported; supported types: \['continuous'"
    with pytest.raises(FunnelMjError, match=match):
        build_spec(_urdf(tmp_path, joint2=kind))


@pytest.mark.parametrize("filename", ["package://nowhere/m.stl", "meshes/m.dae"])
def test_missing_mesh_file_is_named(tmp_path: Path, filename: str) -> None:
    match = rf"link 'b': mesh file '{filename}' not found \(looked at "
    with pytest.raises(FunnelMjError, match=match.replace(".", r"\.")):
        build_spec(_urdf(tmp_path, geom2=f'<mesh filename="{filename}"/>'))


def test_bad_options_name_the_allowed_values(tmp_path: Path) -> None:
    path = _urdf(tmp_path)
    with pytest.raises(
        FunnelMjError, match=r"elastic = 'some': allowed \['none', 'all', 'first3'\]"
    ):
        build_spec(path, elastic="some")
    with pytest.raises(
        FunnelMjError, match=r"elastic: unknown joints \['j9'\]; allowed joints: \['j1', 'j2'\]"
    ):
        build_spec(path, elastic={"j9"})
    with pytest.raises(FunnelMjError, match=r"drives: unknown joints \['j3'\]"):
        build_spec(path, drives={"j3": default_drive(1.0, 1.0, elastic=False)})
    with pytest.raises(
        FunnelMjError, match=r"locked: unknown joints \['x'\]; allowed joints: \['j1', 'j2', 'j3'\]"
    ):
        build_spec(path, locked=["x"])
    with pytest.raises(FunnelMjError, match="have rigid drives"):
        build_spec(path, elastic={"j1"}, drives={"j1": default_drive(1.0, 1.0, elastic=False)})
    with pytest.raises(FunnelMjError, match="no such file"):
        build_spec(tmp_path / "absent.urdf")
