"""Bring your own arm: a generic funnel scenario for any URDF (``funnel-mj run --urdf PATH``).

The template is the paper's MIMO setting on the default drive table, with a small quintic move of
every joint from the home pose and the paper's bounds. A home pose within 5 cm of the floor is
replaced by the first single-joint turn that clears it; a pose whose gravity load needs more than
the current limit is logged as a warning (``docs/howto/robot.md``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from ..errors import FunnelMjError
from ..plants.urdf import CURRENT_LIMIT, build_spec
from . import Scenario, validate
from .load import _set

log = logging.getLogger(__name__)

STEP_DEG = 10.0  # the move of every joint [deg] (less where its range is narrower)
MARGIN_DEG = 5.0  # distance kept from every joint limit [deg]
MOVE_S, START_S, DURATION_S = 1.5, 0.1, 2.0  # quintic duration, its start, run length [s]
ELASTIC = "first3"
CLEARANCE_M = 0.05  # the move keeps the mesh-free probe this far above the floor [m]


class _Probe:
    """A mesh-free, rigid build of the robot: joint limits and floor clearance of a pose."""

    def __init__(self, urdf: str, locked: Sequence[str]) -> None:
        spec, self.names = build_spec(urdf, elastic="none", locked=locked, meshes=False)
        self.model = model = spec.compile()
        self.data = mujoco.MjData(model)
        names = {model.joint(i).name for i in range(model.njnt)}
        n = sum(1 for k in range(1, model.njnt + 1) if f"joint{k}" in names)
        joints = [model.joint(f"joint{k}") for k in range(1, n + 1)]
        self.qadr = np.array([j.qposadr[0] for j in joints], dtype=np.int64)
        self.vadr = np.array([j.dofadr[0] for j in joints], dtype=np.int64)
        self.gear = np.array([model.actuator(f"axis{k}").gear[0] for k in range(1, n + 1)])
        self.ranges: list[tuple[float, float] | None] = [
            (float(j.range[0]), float(j.range[1])) if model.jnt_limited[j.id] else None
            for j in joints
        ]
        # contacts within the clearance count: the probe's capsules are thinner than the meshes
        model.geom_margin[model.geom("floor").id] = CLEARANCE_M
        depth = np.zeros(model.nbody, dtype=np.int64)  # joints between a body and the world
        for b in range(1, model.nbody):
            depth[b] = depth[model.body_parentid[b]] + model.body_jntnum[b]
        self.riders = {model.body(b).name for b in range(model.nbody) if depth[b] <= 1}

    def touching(self, start: Sequence[float], end: Sequence[float]) -> list[str]:
        """Bodies within the clearance of the floor anywhere on the straight move start → end."""
        m, d = self.model, self.data
        hits: set[str] = set()
        for s in np.linspace(0.0, 1.0, 5):
            d.qpos[:] = m.qpos0
            d.qpos[self.qadr] = (1 - s) * np.asarray(start) + s * np.asarray(end)
            mujoco.mj_fwdPosition(m, d)
            for c in d.contact[: d.ncon]:
                hits.update(m.body(m.geom_bodyid[g]).name for g in (c.geom1, c.geom2))
        return sorted(hits - self.riders)  # the base and its first link ride on the floor

    def hold_currents(self, q: Sequence[float]) -> np.ndarray:
        """Motor currents [A] that hold the rigid arm against gravity at pose ``q``."""
        m, d = self.model, self.data
        d.qpos[:] = m.qpos0
        d.qpos[self.qadr] = q
        d.qvel[:] = 0.0
        mujoco.mj_fwdPosition(m, d)
        mujoco.mj_fwdVelocity(m, d)
        return np.asarray(d.qfrc_bias[self.vadr] / self.gear)


def home_move(
    ranges: Sequence[tuple[float, float] | None],
    home: Sequence[float] | None = None,
    step: float = math.radians(STEP_DEG),
    margin: float = math.radians(MARGIN_DEG),
) -> tuple[list[float], list[float]]:
    """Start and end of the template move, per joint [rad] (prismatic: [m]).

    Start: ``home`` (default 0), moved at least ``margin`` inside the limits (a quarter of the
    range where it is narrower). End: ``step`` towards the side with more room, shortened so that
    it keeps the same distance from the far limit. An unlimited joint moves by +``step``.

    Args:
        ranges: (lower, upper) per joint, or None for an unlimited joint.
        home: the start pose before clipping, one value per joint (default all 0).
        step: the move [rad].
        margin: distance kept from the limits [rad].
    """
    start: list[float] = []
    end: list[float] = []
    for r, h in zip(ranges, home if home is not None else [0.0] * len(ranges), strict=True):
        if r is None:
            start.append(float(h))
            end.append(float(h) + step)
            continue
        lo, hi = r
        m = min(margin, (hi - lo) / 4)
        q0 = float(np.clip(h, lo + m, hi - m))
        up, down = hi - m - q0, q0 - (lo + m)
        start.append(q0)
        end.append(q0 + min(step, up) if up >= down else q0 - min(step, down))
    return start, end


def _clear_move(probe: _Probe, urdf: str) -> tuple[list[float], list[float]]:
    """The template move from home, or, where that nears the floor, from home with one joint
    (the first in chain order that clears it) turned by ±15°…±90°."""
    n = len(probe.ranges)
    start, end = home_move(probe.ranges)
    hits = probe.touching(start, end)
    if not hits:
        return start, end
    for j in range(n):
        for off in np.radians([s * k * 15.0 for k in range(1, 7) for s in (1, -1)]):
            home = [0.0] * n
            home[j] = float(off)
            cand = home_move(probe.ranges, home)
            if abs(cand[0][j] - off) < 1e-12 and not probe.touching(*cand):
                log.info("urdf %s: home pose near the floor (%s); joint%d at %.0f deg", urdf,
                         hits, j + 1, math.degrees(off))  # fmt: skip
                return cand
    shown = hits[:3] + ([f"... {len(hits) - 3} more"] if len(hits) > 3 else [])
    raise FunnelMjError(
        f"urdf = {urdf!r}: the home pose (every joint at 0) touches the floor ({shown}) and no "
        "single joint turned by up to 90 deg clears it; give reference.start/end with --set"
    )


def _label(path_or_name: str) -> str:
    stem = Path(path_or_name).stem if path_or_name.endswith(".urdf") else path_or_name
    return "byo_" + "".join(c if c.isalnum() or c in "-_" else "_" for c in stem)


def urdf_raw(path_or_name: str | Path, locked: Sequence[str] = ()) -> dict[str, Any]:
    """The unvalidated template scenario (a TOML-shaped mapping, SI values) for a URDF.

    Args:
        path_or_name: a ``*.urdf`` file or an example-robot-data name (e.g. ``"ur5"``).
        locked: URDF joints to weld at zero (e.g. a gripper).

    Raises:
        FunnelMjError: unknown robot (lists the available ones), missing file, unsupported
            joint type, or a URDF MuJoCo rejects (mesh files are read when the plant is built).
    """
    src = str(path_or_name)
    if not src.endswith(".urdf") and (isinstance(path_or_name, Path) or Path(src).is_file()):
        raise FunnelMjError(f"urdf = {src!r}: expected a *.urdf file or a robot name")
    probe = _Probe(src, locked)
    if not probe.ranges:
        raise FunnelMjError(f"urdf = {src!r}: the robot has no actuated joint")
    start, end = _clear_move(probe, src)
    hold = np.maximum(np.abs(probe.hold_currents(start)), np.abs(probe.hold_currents(end)))
    if np.any(hold > CURRENT_LIMIT):
        k = int(np.argmax(hold))
        log.warning(
            "urdf %s: holding the template pose against gravity needs %.1f A on joint%d (%s), "
            "above the %.0f A limit of the default drive (the URDF effort limit); expect "
            "saturation", src, hold[k], k + 1, probe.names[k], CURRENT_LIMIT,
        )  # fmt: skip
    if src.endswith(".urdf"):  # absolute, so that the written scenario.toml runs from anywhere
        src = str(Path(src).resolve())
    model: dict[str, Any] = {"urdf": src, "elastic": ELASTIC}
    if locked:
        model["locked"] = list(locked)
    return {
        "name": _label(src),
        "description": (
            f"Generic template (funnel_mj.scenario.byo) for {src}: the paper's MIMO funnel + PI"
        ),
        "seed": 0,
        "model": model,
        "timing": {"duration_s": DURATION_S, "control_every": 1},
        "init": {"mode": "settle", "settle_s": 0.5},  # model-free start, as the packaged arms
        "plant": {"current_limit_a": float(CURRENT_LIMIT)},
        "reference": {
            "kind": "quintic",
            "start": start,
            "end": end,
            "start_time_s": START_S,
            "duration_s": MOVE_S,
        },
        "controller": {
            "kind": "funnel",
            "mode": "mimo",
            "psi": 10.0,
            "t_i_s": 0.1,
            "aux": {"k_p": 1.0, "k_d": 0.01},
            "boundary": {"f0_deg": 1.0, "mu_deg": 0.5, "delta_deg": 0.75, "tau_delta_s": 0.3},
        },
        "bounds": {
            "max_abs_error_motor_deg": 0.5,
            "max_abs_error_link_deg": 0.5,  # the packaged arms' link-side bound too
            "funnel_violations": 0,
        },
    }


def urdf_scenario(
    path_or_name: str | Path,
    overrides: Sequence[str] = (),
    seed: int | None = None,
    locked: Sequence[str] = (),
) -> Scenario:
    """The generic template scenario for a URDF file or an example-robot-data robot name.

    Args:
        path_or_name: a ``*.urdf`` file or a name from
        :func:`funnel_mj.plants.robots.available_robots`.
        overrides: ``key.path=value`` items applied before validation (as ``--set``);
            ``model.locked=[...]`` also removes those joints from the move.
        seed: replaces the template's seed (0).
        locked: URDF joints to weld at zero (e.g. a gripper).

    Returns:
        The validated scenario: the paper's MIMO funnel + PI, the default drive table (first three
        axes elastic, 9 A), a 10° quintic move of every joint from home over 1.5 s, 2 s run.

    Raises:
        FunnelMjError: unknown robot (the message lists the available ones), missing URDF file,
            unsupported joint type, bad override. A missing mesh file is reported when the plant
            is built (:func:`funnel_mj.scenario.factory.build`, e.g. by ``funnel-mj run``).
    """
    items = []
    for item in overrides:
        if "=" not in item:
            raise FunnelMjError(f"--set {item!r}: expected key=value")
        key, value = item.split("=", 1)
        items.append((key.strip(), value.strip()))
    given: dict[str, Any] = {}
    for key, value in items:
        _set(given, key, value)
    model = given.get("model")
    if isinstance(model, dict) and "locked" in model:  # --set model.locked shapes the move too
        locked = model["locked"]
    if not isinstance(locked, list | tuple) or not all(isinstance(j, str) for j in locked):
        raise FunnelMjError(f"model.locked = {locked!r}: expected a list of URDF joint names")
    raw = urdf_raw(path_or_name, locked)
    for key, value in items:
        _set(raw, key, value)
    if seed is not None:
        raw["seed"] = seed
    return validate(raw)
