"""Import URDF arms (example-robot-data or any URDF file) as MuJoCo scenes with geared drives.

The scene follows the Manutec model's names: link joints ``joint1..N``, elastic axes' motor-side
joints ``rotor<k>`` coupled by tendons ``spring<k>``, actuators ``axis<k>`` taking the motor-current
reference [A], sensors ``motor_pos<k>`` … ``link_vel<k>``. yourdfpy and trimesh are used only here.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import mujoco
import numpy as np
import trimesh
import yourdfpy

from ..errors import FunnelMjError
from .robots import available_robots as available_robots
from .robots import urdf_path as urdf_path
from .urdf_drive import CURRENT_LIMIT as CURRENT_LIMIT
from .urdf_drive import DriveSpec as DriveSpec
from .urdf_drive import default_drive as default_drive

log = logging.getLogger(__name__)
_GEOM, _JNT, _EQ_JOINT = mujoco.mjtGeom, mujoco.mjtJoint, mujoco.mjtEq.mjEQ_JOINT

SUPPORTED_JOINT_TYPES = ("continuous", "fixed", "prismatic", "revolute")
ELASTIC_CHOICES = ("none", "all", "first3")
_FALLBACK_LIMITS = (100.0, 3.0)  # effort [N·m], velocity [rad/s] where the URDF gives none
_GREY = [0.7, 0.7, 0.7, 1.0]


def _pose(origin: Any) -> tuple[np.ndarray, np.ndarray]:
    tf = np.eye(4) if origin is None else np.asarray(origin, dtype=np.float64)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, tf[:3, :3].flatten())
    return tf[:3, 3].copy(), quat


def _range(j: Any) -> tuple[float, float] | None:
    lim = j.limit
    if j.type == "continuous" or lim is None or lim.lower is None or lim.upper is None:
        return None
    return (lim.lower, lim.upper) if lim.lower < lim.upper else None


def _resolve(filename: str, urdf_file: Path) -> Path:
    if filename.startswith("file://"):
        return Path(filename[7:])
    if not filename.startswith("package://"):
        return urdf_file.parent / filename
    package, _, rest = filename[10:].partition("/")
    for root in urdf_file.resolve().parents:  # <root>/<package>/rest, or root named <package>
        for cand in (root / package / rest, root / rest if root.name == package else None):
            if cand is not None and cand.is_file():
                return cand
    return urdf_file.parent / rest


def _names(names: Iterable[str], shown: int = 8) -> str:
    """Up to ``shown`` names, sorted, then how many more."""
    all_ = sorted(names)
    more = f" (+{len(all_) - shown} more)" if len(all_) > shown else ""
    return ", ".join(all_[:shown]) + more


class _Urdf:
    """A parsed URDF: links, joints in chain order, the actuated, mimic and locked joints."""

    def __init__(self, file: Path, locked: Iterable[str]) -> None:
        try:  # strict XML first: yourdfpy recovers from broken XML with a partial robot
            ElementTree.parse(file)
        except ElementTree.ParseError as exc:
            raise FunnelMjError(f"urdf = {str(file)!r}: not well-formed XML ({exc})") from None
        try:
            robot = yourdfpy.URDF.load(str(file), build_scene_graph=False, load_meshes=False).robot
        except Exception as exc:  # yourdfpy and lxml raise many types
            raise FunnelMjError(f"urdf = {str(file)!r}: could not be parsed ({exc})") from exc
        self.file, self.robot, self.links = file, robot, {ln.name: ln for ln in robot.links}
        self.children: dict[str, list[Any]] = {name: [] for name in self.links}
        for j in robot.joints:
            for side, link in (("parent", j.parent), ("child", j.child)):
                if link not in self.links:
                    raise FunnelMjError(
                        f"urdf = {str(file)!r}: joint {j.name!r}: {side} link {link!r} does "
                        f"not exist; links: {_names(self.links)}"
                    )
            if j.type not in SUPPORTED_JOINT_TYPES:
                supported = f"supported types: {list(SUPPORTED_JOINT_TYPES)}"
                raise FunnelMjError(
                    f"joint {j.name!r}: type {j.type!r} is not supported; {supported}"
                )
            self.children[j.parent].append(j)
        roots = sorted(set(self.links) - {j.child for j in robot.joints})
        if len(roots) != 1:
            raise FunnelMjError(f"urdf = {str(file)!r}: expected one root link, found {roots}")
        self.root, self.order, stack = roots[0], [], [roots[0]]
        while stack:  # depth first, children in URDF order: the chain order of the joints
            kids = self.children[stack.pop()]
            self.order += kids
            stack += [j.child for j in reversed(kids)]
        moving = [j.name for j in self.order if j.type != "fixed"]
        self.locked = set(locked)
        _known("locked", self.locked, moving)
        self.locked |= {j.name for j in self.order if j.mimic and j.mimic.joint in self.locked}
        free = [j for j in self.order if j.name in moving and j.name not in self.locked]
        self.actuated = [j for j in free if j.mimic is None]
        self.mimics = [j for j in free if j.mimic is not None]
        self.names = [j.name for j in self.actuated]
        self.mj = {j.name: f"joint{k}" for k, j in enumerate(self.actuated, start=1)}
        self.mj.update({j.name: f"mimic_{j.name}" for j in self.mimics})


class _Builder:
    """Writes a parsed URDF with its drives into a fresh MjSpec."""

    def __init__(self, urdf: _Urdf, drives: dict[str, DriveSpec], meshes: bool) -> None:
        self.urdf, self.drives, self.meshes = urdf, drives, meshes
        self.spec = spec = mujoco.MjSpec()
        spec.modelname = urdf.robot.name or urdf.file.stem
        spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
        spec.compiler.degree = False  # URDF angles are radians (MjSpec defaults to degrees)
        spec.compiler.balanceinertia = True  # some URDF inertias break the triangle inequality
        spec.option.timestep, spec.option.gravity = 5e-4, [0.0, 0.0, -9.81]
        spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
        self.colours = {m.name: m.color.rgba for m in urdf.robot.materials if m.color}
        self.cache: dict[tuple[Path, tuple[float, ...]], str | None] = {}
        self.report = {"mesh files": 0, "converted": 0, "primitive": 0}
        root = urdf.links[urdf.root]
        is_world = urdf.root == "world" and root.inertial is None
        self.link(spec.worldbody if is_world else spec.worldbody.add_body(name=urdf.root), root)
        for k, name in enumerate(urdf.names, start=1):
            motor = f"rotor{k}" if drives[name].elastic else f"joint{k}"
            for key, target in (("motor", motor), ("link", f"joint{k}")):
                for kind in ("pos", "vel"):
                    sensor = spec.add_sensor(name=f"{key}_{kind}{k}", objname=target)
                    sensor.type = getattr(mujoco.mjtSensor, f"mjSENS_JOINT{kind.upper()}")
                    sensor.objtype = mujoco.mjtObj.mjOBJ_JOINT
        spec.worldbody.add_geom(
            name="floor", type=_GEOM.mjGEOM_PLANE, size=[0, 0, 0.05], rgba=[0.25, 0.3, 0.35, 1]
        )
        spec.worldbody.add_light(name="top", pos=[0, 0, 3], dir=[0, 0, -1], diffuse=[0.8] * 3)

    def link(self, body: Any, link: Any) -> None:
        if body is not self.spec.worldbody and link.inertial is not None and link.inertial.mass:
            pos, _ = _pose(link.inertial.origin)
            rot = np.eye(3) if link.inertial.origin is None else link.inertial.origin[:3, :3]
            inertia = rot @ np.asarray(link.inertial.inertia, dtype=np.float64) @ rot.T
            if np.linalg.eigvalsh(inertia)[0] <= 0:  # point mass or rod: MuJoCo needs I > 0
                inertia += np.eye(3) * 1e-9
            body.mass, body.ipos = float(link.inertial.mass), pos
            body.fullinertia = [*np.diag(inertia), inertia[0, 1], inertia[0, 2], inertia[1, 2]]
        kids = self.urdf.children[link.name]
        self.visuals(body, link, [_pose(j.origin)[0] for j in kids])
        for j in kids:
            pos, quat = _pose(j.origin)
            child = body.add_body(name=j.child, pos=pos, quat=quat)
            if j.name in self.urdf.mj:
                self.joint(body, child, j, pos, quat)
            self.link(child, self.urdf.links[j.child])

    def joint(self, parent: Any, body: Any, j: Any, pos: np.ndarray, quat: np.ndarray) -> None:
        spec, name, limits = self.spec, self.urdf.mj[j.name], _range(j)
        kind = _JNT.mjJNT_SLIDE if j.type == "prismatic" else _JNT.mjJNT_HINGE
        axis = np.array([1.0, 0, 0]) if j.axis is None else np.asarray(j.axis, dtype=np.float64)
        jnt = body.add_joint(name=name, type=kind, axis=axis / np.linalg.norm(axis))
        jnt.limited = limits is not None
        jnt.range = limits or [0.0, 0.0]
        if j.mimic is not None:  # q = offset + multiplier · q_leader
            mimic = [
                j.mimic.offset or 0.0,
                1.0 if j.mimic.multiplier is None else j.mimic.multiplier,
            ]
            leader = self.urdf.mj[j.mimic.joint]
            spec.add_equality(type=_EQ_JOINT, name1=name, name2=leader, data=[*mimic, *[0.0] * 10])
            return
        d, motor, k = self.drives[j.name], jnt, name.removeprefix("joint")
        if d.stiffness is not None:
            # Tiny rotor body (MuJoCo needs mass on a moving body); the armature is the inertia.
            rotor = parent.add_body(
                name=f"rotor{k}", pos=pos, quat=quat, mass=1e-3, ipos=[0, 0, 0], inertia=[1e-6] * 3
            )
            motor = rotor.add_joint(name=f"rotor{k}", type=kind, axis=jnt.axis)
            i2 = d.gear_ratio**2
            spring = spec.add_tendon(name=f"spring{k}", springlength=[0, 0])
            spring.stiffness, spring.damping = [d.stiffness * i2, 0, 0], [d.damping * i2, 0, 0]
            spring.wrap_joint(f"rotor{k}", 1.0)
            spring.wrap_joint(name, -1.0)
        motor.armature, motor.frictionloss, motor.damping = d.armature, d.coulomb, [d.viscous, 0, 0]
        act = spec.add_actuator(name=f"axis{k}", target=motor.name)
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.set_to_motor()
        act.gear = [d.gear, 0, 0, 0, 0, 0]

    def visuals(self, body: Any, link: Any, child_pos: list[np.ndarray]) -> None:
        # Links never collide with each other (contype 0); conaffinity 1 lets them hit the floor.
        common = {"group": 2, "contype": 0, "conaffinity": 1}
        stick = {"size": [0.02, 0, 0], "rgba": _GREY, **common}
        added = False
        for vis in link.visuals:
            geo, mat = vis.geometry, vis.material
            rgba = mat.color.rgba if mat is not None and mat.color is not None else None
            rgba = self.colours.get(mat.name) if rgba is None and mat is not None else rgba
            kw: dict[str, Any] = {"rgba": _GREY if rgba is None else list(rgba), **common}
            if geo.box is not None:
                kw.update(type=_GEOM.mjGEOM_BOX, size=np.asarray(geo.box.size) / 2)
            elif geo.cylinder is not None:
                size = [geo.cylinder.radius, geo.cylinder.length / 2, 0]
                kw.update(type=_GEOM.mjGEOM_CYLINDER, size=size)
            elif geo.sphere is not None:
                kw.update(type=_GEOM.mjGEOM_SPHERE, size=[geo.sphere.radius, 0, 0])
            elif geo.mesh is not None and self.meshes:
                mesh = self.mesh(link.name, geo.mesh)
                if mesh is None:
                    continue
                kw.update(type=_GEOM.mjGEOM_MESH, meshname=mesh)
            else:
                continue
            pos, quat = _pose(vis.origin)
            body.add_geom(pos=pos, quat=quat, **kw)
            added = True
        if link.visuals and not added:  # stick figure: a capsule to each child joint, or a ball
            self.report["primitive"] += 1
            ends = [e for e in child_pos if np.linalg.norm(e) > 1e-3]
            for end in ends:
                body.add_geom(type=_GEOM.mjGEOM_CAPSULE, fromto=[0, 0, 0, *end], **stick)
            if not ends:
                body.add_geom(type=_GEOM.mjGEOM_SPHERE, **stick)

    def mesh(self, link: str, mesh: Any) -> str | None:
        path = _resolve(mesh.filename, self.urdf.file)
        if not path.is_file():
            msg = f"link {link!r}: mesh file {mesh.filename!r} not found (looked at {path})"
            raise FunnelMjError(msg)
        scale = tuple(np.broadcast_to(1.0 if mesh.scale is None else mesh.scale, 3).tolist())
        if (path, scale) in self.cache:
            return self.cache[path, scale]
        name = self.cache[path, scale] = f"mesh{len(self.cache)}_{path.stem}"
        if path.suffix.lower() in (".stl", ".obj"):  # MuJoCo reads these itself
            self.spec.add_mesh(name=name, file=str(path.resolve()), scale=scale)
            self.report["mesh files"] += 1
            return name
        try:  # DAE and the rest: trimesh flattens the scene into one in-memory mesh
            tm: Any = trimesh.load(str(path), force="mesh")
            tm.merge_vertices()
            if len(tm.faces) == 0:
                raise ValueError("no faces")
        except Exception as exc:  # trimesh raises many types; any failure means primitives
            log.warning("mesh %s: trimesh could not read it (%s); primitive geoms used", path, exc)
            self.cache[path, scale] = None
            return None
        vert, face = np.ravel(tm.vertices).tolist(), np.ravel(tm.faces).tolist()
        self.spec.add_mesh(name=name, scale=scale, uservert=vert, userface=face)
        self.report["converted"] += 1
        return name


def _elastic_set(elastic: set[str] | str, names: list[str]) -> set[str]:
    if isinstance(elastic, str):
        if elastic not in ELASTIC_CHOICES:
            allowed = f"allowed {list(ELASTIC_CHOICES)} or a set of joints from {names}"
            raise FunnelMjError(f"elastic = {elastic!r}: {allowed}")
        return {"none": set(), "all": set(names), "first3": set(names[:3])}[elastic]
    _known("elastic", elastic, names)
    return set(elastic)


def _known(key: str, given: Iterable[str], allowed: list[str]) -> None:
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise FunnelMjError(f"{key}: unknown joints {unknown}; allowed joints: {allowed}")


def _compile(spec: mujoco.MjSpec, what: Any) -> mujoco.MjModel:
    try:
        return spec.compile()
    except ValueError as exc:
        raise FunnelMjError(f"urdf = {str(what)!r}: MuJoCo rejected the model: {exc}") from exc


def build_spec(
    urdf: str | Path,
    *,
    drives: dict[str, DriveSpec] | None = None,
    elastic: set[str] | str = "none",
    locked: Iterable[str] = (),
    meshes: bool = True,
) -> tuple[mujoco.MjSpec, list[str]]:
    """Build a MuJoCo scene (robot, floor, light) from a URDF, with a geared drive per joint.

    Every URDF link keeps its own body and inertial (fixed joints give jointless bodies). Mimic
    joints follow their leader through a joint equality and have no actuator. Robot geoms are
    visual (group 2, contype 0, conaffinity 1): links touch the floor but never each other.

    Args:
        urdf: a name from :func:`available_robots`, or a URDF file (a Path or a "*.urdf" str).
        drives: the drive per URDF joint name; the others get :func:`default_drive` from the
            joint's effort and velocity limits (elastic ones sized by the link inertia at home,
            every joint at 0 clipped into its limits). A given drive is elastic iff it has a
            stiffness.
        elastic: which default drives are elastic: "none", "all", "first3" (the first three
            actuated joints in chain order) or a set of URDF joint names.
        locked: URDF joints welded at zero (e.g. a gripper); their mimic followers are welded too.
        meshes: load visual meshes (STL/OBJ as files, DAE and others converted with trimesh).
            False, or a mesh trimesh cannot read, gives capsules to the child joints (logged).

    Returns:
        The spec and the URDF names of the actuated joints, in the order of joint1..N.

    Raises:
        FunnelMjError: unknown robot or missing file, unsupported joint type (floating, planar),
            missing mesh file, unknown joint names in ``drives``, ``elastic`` or ``locked``.
    """
    file = Path(urdf) if isinstance(urdf, Path) or urdf.endswith(".urdf") else urdf_path(urdf)
    if not file.is_file():
        raise FunnelMjError(f"urdf = {str(urdf)!r}: no such file; robots: {available_robots()}")
    tree = _Urdf(file, locked)
    given, names = dict(drives or {}), tree.names
    _known("drives", given, names)
    soft = _elastic_set(elastic, names)
    if not isinstance(elastic, str) and any(not given[n].elastic for n in soft & set(given)):
        raise FunnelMjError(f"elastic: {sorted(soft & set(given))} have rigid drives in `drives`")
    limits = {}
    for j in tree.actuated:
        effort, speed = (j.limit.effort, j.limit.velocity) if j.limit else (None, None)
        limits[j.name] = (effort or _FALLBACK_LIMITS[0], speed or _FALLBACK_LIMITS[1])
    full = {n: given.get(n) or default_drive(*limits[n], n in soft) for n in names}
    if soft - set(given):  # size the springs by the link inertia at home (mesh-free probe)
        model = _compile(_Builder(tree, full, meshes=False).spec, file)
        data = mujoco.MjData(model)
        for j in tree.actuated:
            span = _range(j)
            home = 0.0 if span is None else np.clip(0.0, *span)
            data.qpos[model.joint(tree.mj[j.name]).qposadr[0]] = home
        mujoco.mj_forward(model, data)
        inertia = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, inertia)
        for n in soft - set(given):
            dof = model.joint(tree.mj[n]).dofadr[0]
            full[n] = default_drive(*limits[n], True, max(inertia[dof, dof], 1e-9))
    builder = _Builder(tree, full, meshes)
    builder.spec.add_numeric(name="gear_ratio", data=[abs(full[n].gear_ratio) for n in names])
    n_soft = sum(d.elastic for d in full.values())
    log.info("%s: %d joints, %d elastic; visuals %s", file.name, len(names), n_soft, builder.report)
    return builder.spec, names


def build_model(urdf: str | Path, **options: Any) -> mujoco.MjModel:
    """Compile :func:`build_spec` ``(urdf, **options)`` into a model.

    Raises:
        FunnelMjError: as :func:`build_spec`, or when MuJoCo rejects the built model.
    """
    return _compile(build_spec(urdf, **options)[0], urdf)
