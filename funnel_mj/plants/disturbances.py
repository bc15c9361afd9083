"""Disturbances on an arm: a payload picked up, a force impulse at the flange, a sensor dropout
or fault.

A payload is a free ball welded to the flange at ``t_s`` (floating, weight cancelled, before);
an impulse is ``xfrc_applied`` on the flange's body; a dropout holds every measurement; a sensor
fault returns NaN and stops the run (:class:`SensorFault`). Events take effect at the first
physics step at or after their time. Details: ``docs/disturbances.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import mujoco
import numpy as np
from numpy.typing import NDArray

from ..errors import FunnelMjError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Payload:
    """A ball of ``mass_kg`` [kg] and ``radius_m`` [m] welded at ``offset_m`` [m] (flange frame)."""

    t_s: float
    mass_kg: float
    offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius_m: float = 0.05
    kind: str = "payload"


@dataclass(frozen=True)
class Impulse:
    """A force ``force_n`` [N] (world frame) at the flange for ``duration_s`` [s] from ``t_s``."""

    t_s: float
    duration_s: float
    force_n: tuple[float, float, float]
    kind: str = "impulse"


@dataclass(frozen=True)
class Dropout:
    """The measured signals hold their last value for ``duration_s`` [s] from ``t_s``."""

    t_s: float
    duration_s: float
    kind: str = "dropout"


@dataclass(frozen=True)
class SensorFault:
    """Sensor ``sensor`` (``pos``/``vel``) of axis ``channel`` (None: all) returns NaN from ``t_s``
    [s], for ``duration_s`` [s] (None: to the end). ``joint``: the axis's name as written."""

    t_s: float
    sensor: str
    joint: str | None = None
    duration_s: float | None = None
    channel: int | None = None
    kind: str = "sensor_fault"


Disturbance = Payload | Impulse | Dropout | SensorFault
#: the weld's softness: time constant [s], damping ratio; impedance 0.99–0.999 (MuJoCo's
#: default, 0.02 s and 0.9–0.95, lets a 5 kg ball 0.1 m off the flange tilt by 2°; this, 0.02°)
WELD_SOLREF = (0.005, 1.0)
WELD_SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)


def _quat_conj(q: FloatArray) -> FloatArray:
    return np.array([q[0], -q[1], -q[2], -q[3]], dtype=np.float64)


def _spec_flange(spec: mujoco.MjSpec, n: int) -> tuple[str, FloatArray, FloatArray] | None:
    """(body name, site position, site quaternion) of the flange in an MjSpec, or None."""
    for b in spec.bodies:
        for s in b.sites:
            if s.name == "flange":
                return str(b.name), np.array(s.pos, float), np.array(s.quat, float)
    for b in spec.bodies:
        if any(j.name == f"joint{n}" for j in b.joints):
            return str(b.name), np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])
    return None


def add_payloads(spec: mujoco.MjSpec, disturbances: Sequence[Disturbance], n: int) -> None:
    """Add each payload's ball (``payload<k>``) and its weld (inactive) to ``spec``.

    Raises:
        FunnelMjError: a disturbance at the flange on a model without one.
    """
    if not any(isinstance(x, Payload | Impulse) for x in disturbances):
        return
    flange = _spec_flange(spec, n)
    if flange is None:
        i, y = next((i, y) for i, y in enumerate(disturbances) if isinstance(y, Payload | Impulse))
        raise FunnelMjError(
            f"disturbance[{i}].kind = {y.kind!r}: the model has no flange (a site 'flange' or "
            f"a body with joint 'joint{n}'); allowed on it: 'dropout', 'sensor_fault'"
        )
    body, site_pos, site_quat = flange
    k = 0
    for x in disturbances:
        if not isinstance(x, Payload):
            continue
        k += 1
        b = spec.worldbody.add_body(name=f"payload{k}")
        b.add_freejoint(name=f"payload{k}")
        b.mass = x.mass_kg
        b.inertia = [0.4 * x.mass_kg * x.radius_m**2] * 3
        b.explicitinertial = True
        b.add_geom(
            type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[x.radius_m, 0.0, 0.0], contype=0,
            conaffinity=0, mass=0.0, density=0.0, rgba=[0.9, 0.5, 0.1, 1.0],
        )  # fmt: skip
        # relpose: the flange body in the ball's frame (ball = flange ⊕ offset, flange's axes)
        rs = np.zeros(9)
        mujoco.mju_quat2Mat(rs, site_quat / np.linalg.norm(site_quat))
        rel_pos = -(rs.reshape(3, 3).T @ site_pos + np.array(x.offset_m, float))
        e = spec.add_equality(
            type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY, name1=f"payload{k}",
            name2=body, active=False,
        )  # fmt: skip
        data = np.array(e.data, dtype=np.float64)
        data[0:3] = 0.0  # anchor: the flange body's origin
        data[3:6] = rel_pos
        data[6:10] = _quat_conj(site_quat / np.linalg.norm(site_quat))
        e.data = data
        e.solref = list(WELD_SOLREF)
        e.solimp = list(WELD_SOLIMP)
        e.name = f"payload{k}"


def _flange(m: mujoco.MjModel, n: int) -> tuple[int, FloatArray, FloatArray]:
    """(body id, position, quaternion) of the flange frame in its body, compiled model."""
    for i in range(m.nsite):
        if m.site(i).name == "flange":
            return int(m.site_bodyid[i]), m.site_pos[i].copy(), m.site_quat[i].copy()
    body = int(m.jnt_bodyid[m.joint(f"joint{n}").id])
    return body, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])


def _step(t: float, dt: float) -> int:
    """The first physics step that starts at or after ``t`` [s]."""
    return int(np.ceil(t / dt - 1e-9))


def _window(t_s: float, duration_s: float, dt: float) -> tuple[int, int]:
    k0 = _step(t_s, dt)
    return k0, max(k0 + 1, _step(t_s + duration_s, dt))


def hold_mask(
    disturbances: Sequence[Disturbance], steps: NDArray[np.int64], dt: float
) -> NDArray[np.bool_]:
    """True for each control sample (at physics ``steps``) inside a dropout."""
    mask = np.zeros(np.shape(steps), dtype=bool)
    for x in disturbances:
        if isinstance(x, Dropout):
            k0, k1 = _window(x.t_s, x.duration_s, dt)
            mask |= (steps >= k0) & (steps < k1)
    return mask


def resolve_faults(
    items: Sequence[Disturbance], joints: Sequence[str], axes: Sequence[str]
) -> tuple[Disturbance, ...]:
    """``items`` with each sensor fault's ``joint`` resolved to its index: a joint name as the
    run table shows it (``joint2``) or the axis's actuator name (``axis2``).

    Raises:
        FunnelMjError: a name that is neither.
    """
    out: list[Disturbance] = []
    for i, x in enumerate(items):
        if isinstance(x, SensorFault) and x.joint is not None:
            names = list(joints) if x.joint in joints else list(axes)
            if x.joint not in names:
                span = (
                    f"{joints[0]!r} … {joints[-1]!r} (or {axes[0]!r} … {axes[-1]!r})"
                    if joints else "none"
                )  # fmt: skip
                raise FunnelMjError(
                    f"disturbance[{i}].joint = {x.joint!r}: not an axis of the arm; allowed: "
                    f"{span}, or leave it out (every axis)"
                )
            x = replace(x, channel=names.index(x.joint))
        out.append(x)
    return tuple(out)


def fault_mask(
    disturbances: Sequence[Disturbance], steps: NDArray[np.int64], dt: float, n: int
) -> NDArray[np.bool_]:
    """(samples, 2n): True where a sensor fault makes the measured [pos..., vel...] NaN."""
    mask = np.zeros((np.size(steps), 2 * n), dtype=bool)
    for x in disturbances:
        if isinstance(x, SensorFault):
            k0 = _step(x.t_s, dt)
            on = steps >= k0
            if x.duration_s is not None:
                on &= steps < _window(x.t_s, x.duration_s, dt)[1]
            cols = np.arange(n) if x.channel is None else np.array([x.channel])
            mask[np.ix_(on, cols + (0 if x.sensor == "pos" else n))] = True
    return mask


def nan_message(pos: FloatArray, vel: FloatArray, names: Sequence[str], t: float) -> str | None:
    """``sensor pos (joint2) returned NaN at t = 1 s`` for a measurement with NaN, else None."""
    for sensor, y in (("pos", pos), ("vel", vel)):
        bad = np.isnan(np.asarray(y).reshape(-1))
        if bad.any():
            cols = np.flatnonzero(bad).tolist()
            which = "all axes" if bad.all() else ", ".join(str(names[j]) for j in cols)
            return f"sensor {sensor} ({which}) returned NaN at t = {t:.6g} s"
    return None


class Schedule:
    """The payloads and impulses of one arm run as events at physics steps.

    Args:
        model: the compiled arm (with :func:`add_payloads`' bodies).
        disturbances: in scenario order.
        n: the arm's axes.
        dt: physics step [s].
    """

    def __init__(
        self, model: mujoco.MjModel, disturbances: Sequence[Disturbance], n: int, dt: float
    ) -> None:
        self.items = list(disturbances)
        self.dt = dt
        self.m = model
        at_flange = any(isinstance(x, Payload | Impulse) for x in self.items)
        self.flange = _flange(model, n) if at_flange else None
        self.payloads: dict[int, tuple[int, int]] = {}  # item → (body id, equality id)
        events: list[tuple[int, int, int, bool]] = []  # (step, order, item, on)
        for i, x in enumerate(self.items):
            if isinstance(x, Payload):
                name = f"payload{len(self.payloads) + 1}"
                self.payloads[i] = (int(model.body(name).id), int(model.equality(name).id))
                events.append((_step(x.t_s, dt), i, i, True))
            elif isinstance(x, Impulse):
                k0, k1 = _window(x.t_s, x.duration_s, dt)
                events += [(k0, i, i, True), (k1, -1 - i, i, False)]  # offs before ons
        self.events = sorted(events, key=lambda e: (e[0], e[1] >= 0, e[1]))
        self._next = 0
        self._wrench: dict[int, FloatArray] = {}  # active impulses: force [N], moment [N·m]

    @property
    def next_step(self) -> int | None:
        """The physics step of the next event, or None."""
        return self.events[self._next][0] if self._next < len(self.events) else None

    def start(self, d: mujoco.MjData) -> None:
        """Before the first step: every payload not yet picked up floats (its weight cancelled)."""
        self._next, self._wrench = 0, {}
        g = self.m.opt.gravity
        for bid, _ in self.payloads.values():
            d.xfrc_applied[bid, :3] = -self.m.body_mass[bid] * g
            d.xfrc_applied[bid, 3:] = 0.0

    def apply(self, k: int, d: mujoco.MjData) -> None:
        """Apply the events due at physics step ``k`` (before its ``mj_step1``)."""
        m = self.m
        while self._next < len(self.events) and self.events[self._next][0] <= k:
            _, _, i, on = self.events[self._next]
            self._next += 1
            x = self.items[i]
            assert self.flange is not None
            body, fpos, fquat = self.flange
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            rb = d.xmat[body].reshape(3, 3)
            if isinstance(x, Impulse):
                if on:
                    f = np.array(x.force_n, dtype=np.float64)
                    point = d.xpos[body] + rb @ fpos
                    self._wrench[i] = np.concatenate([f, np.cross(point - d.xipos[body], f)])
                else:
                    del self._wrench[i]
                # the sum of the active impulses (0 exactly once none is left)
                total = np.zeros(6)
                for w in self._wrench.values():
                    total += w
                d.xfrc_applied[body] = total
            elif isinstance(x, Payload):
                bid, eq = self.payloads[i]
                rs = np.zeros(9)
                mujoco.mju_quat2Mat(rs, fquat)
                quat = np.zeros(4)
                mujoco.mju_mulQuat(quat, d.xquat[body], fquat)
                rp = rb @ rs.reshape(3, 3)
                pos = d.xpos[body] + rb @ fpos + rp @ np.array(x.offset_m, dtype=np.float64)
                jp, jr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
                mujoco.mj_jac(m, d, jp, jr, pos, body)
                qa, va = m.jnt_qposadr[m.body_jntadr[bid]], m.jnt_dofadr[m.body_jntadr[bid]]
                d.qpos[qa : qa + 3], d.qpos[qa + 3 : qa + 7] = pos, quat
                d.qvel[va : va + 3] = jp @ d.qvel
                d.qvel[va + 3 : va + 6] = rp.T @ (jr @ d.qvel)  # a free joint's ω: body frame
                d.xfrc_applied[bid] = 0.0
                d.eq_active[eq] = 1


def trace_layout(items: Sequence[Disturbance]) -> dict[str, list[str]]:
    """The trace channels: ``disturbance/active`` (one per item) and ``disturbance/force_n``."""
    if not items:
        return {}
    out = {"disturbance/active": [f"{i}_{x.kind}" for i, x in enumerate(items)]}
    if any(isinstance(x, Impulse) for x in items):
        out["disturbance/force_n"] = ["x", "y", "z"]
    return out


def trace_rows(
    items: Sequence[Disturbance], steps: NDArray[np.int64], dt: float
) -> dict[str, FloatArray]:
    """The trace channels' values at the control samples at physics ``steps`` (1: active)."""
    active = np.zeros((steps.size, len(items)))
    force = np.zeros((steps.size, 3))
    for i, x in enumerate(items):
        if isinstance(x, Payload) or (isinstance(x, SensorFault) and x.duration_s is None):
            on = steps >= _step(x.t_s, dt)
        elif isinstance(x, SensorFault):
            assert x.duration_s is not None
            k0, k1 = _window(x.t_s, x.duration_s, dt)
            on = (steps >= k0) & (steps < k1)
        else:
            k0, k1 = _window(x.t_s, x.duration_s, dt)
            on = (steps >= k0) & (steps < k1)
        active[:, i] = on
        if isinstance(x, Impulse):
            force[on] += np.array(x.force_n, dtype=np.float64)
    out = {"disturbance/active": active}
    if "disturbance/force_n" in trace_layout(items):
        out["disturbance/force_n"] = force
    return out
