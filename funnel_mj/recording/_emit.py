"""Checks, MuJoCo geometry and the column emitter; the headless ``.rrd`` writer."""

from __future__ import annotations

import os
import uuid
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
import rerun as rr

from .._atomic import atomic_path
from ..errors import FunnelMjError
from ..traces import Traces
from ._style import (
    _APP_ID,
    _KINDS,
    _MAX_VISUAL_GROUP,
    _MIMO_NORM,
    _PLANE_HALF,
    _PLANE_THICK,
    Kind,
    _blueprint,
    _series_style,
)


def _check_ids(application_id: str, kind: str) -> None:
    if kind not in _KINDS:
        raise FunnelMjError(f"recording: kind = {kind!r}; allowed: {list(_KINDS)}")
    if not _APP_ID.match(application_id):
        raise FunnelMjError(
            f"recording: application_id = {application_id!r}; allowed: 1-180 ASCII letters, "
            "digits and '_ - space [ ] :' (rerun rewrites '/' and '.' silently)"
        )


def _check_shapes(traces: Traces) -> None:
    traces.check_shapes("recording")


def _needs_norm(traces: Traces) -> bool:
    """MIMO funnel: a vector error against a scalar boundary gets an extra ``norm`` series."""
    if "funnel/error" not in traces or "funnel/boundary_upper" not in traces:
        return False
    ch = traces.channels["funnel/error"]
    return (
        len(ch) > 1 and _MIMO_NORM not in ch and len(traces.channels["funnel/boundary_upper"]) == 1
    )


def _ns(t: np.ndarray, what: str) -> np.ndarray:
    if not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~np.isfinite(t))[0])
        raise FunnelMjError(f"recording: {what}[{bad}] = {t[bad]}: times must be finite")
    # Round, never truncate: (t * 1e9).astype(int) puts ~1.5 % of 1 kHz samples 1 ns early.
    return np.rint(np.asarray(t, dtype=np.float64) * 1e9).astype(np.int64)


def _body_path(model: mujoco.MjModel, b: int) -> str:
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b) or f"body{b}"
    return "world/" + rr.escape_entity_path_part(name)


def _geom_shape(model: mujoco.MjModel, g: int, rgba: np.ndarray) -> Any | None:
    gt, size = int(model.geom_type[g]), model.geom_size[g]
    T = mujoco.mjtGeom
    if gt == T.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if gt == T.mjGEOM_PLANE:
        hx, hy = (s if s > 0 else _PLANE_HALF for s in size[:2])
        return rr.Boxes3D(
            half_sizes=[[hx, hy, _PLANE_THICK]],
            centers=[[0.0, 0.0, -_PLANE_THICK]],
            colors=[[70, 72, 80, 255]],  # a dark floor: the arm stays visible against it
            fill_mode="solid",
        )
    if gt == T.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[rgba], fill_mode="solid")
    if gt == T.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[rgba], fill_mode="solid")
    if gt == T.mjGEOM_CAPSULE:  # rerun's capsule runs 0 -> L along z, MuJoCo's is centred
        return rr.Capsules3D(
            lengths=[2 * size[1]],
            radii=[size[0]],
            translations=[[0.0, 0.0, -size[1]]],
            colors=[rgba],
            fill_mode="solid",
        )
    if gt == T.mjGEOM_CYLINDER:
        return rr.Cylinders3D(
            lengths=[2 * size[1]], radii=[size[0]], colors=[rgba], fill_mode="solid"
        )
    if gt == T.mjGEOM_MESH:
        m = int(model.geom_dataid[g])
        va, vn = model.mesh_vertadr[m], model.mesh_vertnum[m]
        fa, fn = model.mesh_faceadr[m], model.mesh_facenum[m]
        return rr.Mesh3D(
            vertex_positions=model.mesh_vert[va : va + vn],
            triangle_indices=model.mesh_face[fa : fa + fn],
            albedo_factor=rgba,
        )
    return None  # height fields and SDFs are not drawn


class _Emitter:
    """Sends traces to one RecordingStream; shared by the file writer and the live stream."""

    def __init__(self, rec: rr.RecordingStream, model: mujoco.MjModel | None) -> None:
        self.rec, self.model = rec, model
        self.styled: set[str] = set()
        self.norm = False
        self.frames_sent = 0

    def statics(self, traces: Traces, documents: Mapping[str, str]) -> None:
        self.norm = _needs_norm(traces)
        for name, text in documents.items():
            media = rr.MediaType.MARKDOWN if name.endswith(".md") else rr.MediaType.TEXT
            path = "documents/" + rr.escape_entity_path_part(name)
            self.rec.log(path, rr.TextDocument(text, media_type=media), static=True)
        if self.model is not None:
            self._geometry(self.model)

    def style(self, traces: Traces) -> None:
        for name in traces.signals:
            if name not in self.styled:
                channels = list(traces.channels[name])
                if name == "funnel/error" and self.norm:
                    channels.append(_MIMO_NORM)
                names, colors, widths = _series_style(name, channels)
                self.rec.log(
                    name, rr.SeriesLines(names=names, colors=colors, widths=widths), static=True
                )
                self.styled.add(name)

    def rows(self, traces: Traces, start: int, stop: int) -> None:
        if stop <= start:
            return
        index = [
            rr.TimeColumn("sim_time", duration=_ns(traces.time[start:stop], "time").view("m8[ns]")),
            rr.TimeColumn("step", sequence=np.asarray(traces.step[start:stop], dtype=np.int64)),
        ]
        for name, arr in traces.items():
            block = np.asarray(arr[start:stop], dtype=np.float64)
            if name == "funnel/error" and self.norm:
                block = np.hstack([block, np.linalg.norm(block, axis=1, keepdims=True)])
            self.rec.send_columns(name, indexes=index, columns=rr.Scalars.columns(scalars=block))

    def frames(self, traces: Traces, stop_time: float) -> None:
        """Send the display frames not yet sent whose time is <= ``stop_time``."""
        model = self.model
        if model is None or traces.body_pos.shape[0] == 0:
            return
        ft = np.asarray(traces.frame_time[self.frames_sent :], dtype=np.float64)
        prev = traces.frame_time[self.frames_sent - 1] if self.frames_sent else -np.inf
        ok = np.isfinite(ft) & (ft <= stop_time) & (ft > np.concatenate([[prev], ft[:-1]]))
        count = len(ft) if ok.all() else int(np.argmin(ok))
        if count == 0:
            return
        a, b = self.frames_sent, self.frames_sent + count
        nb = traces.body_pos.shape[1]
        if nb not in (model.nbody, model.nbody - 1):
            raise FunnelMjError(
                f"recording: body_pos has {nb} bodies, the model has {model.nbody} "
                f"(with the world body) or {model.nbody - 1} (without)"
            )
        self._poses(traces.frame_time[a:b], traces.body_pos[a:b], traces.body_quat[a:b], nb)
        self.frames_sent = b

    def rest_pose(self, t0: float) -> None:
        """One frame at ``t0`` from ``qpos0`` when the trace carries no display frames."""
        model = self.model
        assert model is not None
        data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, data)
        self._poses(np.array([t0]), data.xpos[None], data.xquat[None], model.nbody)

    def _poses(self, t: np.ndarray, pos: np.ndarray, quat: np.ndarray, nb: int) -> None:
        model = self.model
        assert model is not None
        t_ns = _ns(t, "frame_time")
        index = [
            rr.TimeColumn("sim_time", duration=t_ns.view("m8[ns]")),
            rr.TimeColumn("step", sequence=np.rint(t / model.opt.timestep).astype(np.int64)),
        ]
        offset = model.nbody - nb  # 1 when the trace leaves out the world body
        for b in range(1, model.nbody):
            cols = rr.Transform3D.columns(
                translation=pos[:, b - offset], quaternion=quat[:, b - offset][:, [1, 2, 3, 0]]
            )
            self.rec.send_columns(_body_path(model, b), indexes=index, columns=cols)

    def _geometry(self, model: mujoco.MjModel) -> None:
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for g in range(model.ngeom):
            if model.geom_group[g] > _MAX_VISUAL_GROUP:
                continue
            mat = int(model.geom_matid[g])
            rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
            if rgba[3] <= 0:
                continue
            shape = _geom_shape(model, g, np.round(np.clip(rgba, 0, 1) * 255).astype(np.uint8))
            if shape is None:
                continue
            gname = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom{g}"
            body = _body_path(model, int(model.geom_bodyid[g]))
            path = f"{body}/{rr.escape_entity_path_part(gname)}"
            # Static geom-in-body pose on the child; the body entity keeps its temporal pose.
            local = rr.Transform3D(
                translation=model.geom_pos[g], quaternion=model.geom_quat[g][[1, 2, 3, 0]]
            )
            self.rec.log(path, local, shape, static=True)


def write_recording(
    path: str | os.PathLike[str],
    traces: Traces,
    *,
    model: mujoco.MjModel | None,
    documents: Mapping[str, str],
    application_id: str = "funnel_mj",
    kind: Kind = "arm",
) -> Path:
    """Write a complete ``.rrd`` recording of one run, atomically.

    Args:
        path: destination file; written under a temporary name in the same folder, then renamed.
        traces: the run's traces; every signal becomes a ``Scalars`` entity at its own name.
        model: the simulated model, for the 3D view (static geometry + body poses), or None.
        documents: name -> text (resolved scenario TOML, summary JSON …), logged as static
            ``TextDocument`` entities under ``documents/<name>``.
        application_id: Rerun application id (ASCII letters, digits, ``_ - space [ ] :``).
        kind: ``"arm"`` or ``"two_mass"``; picks the blueprint tab shown first.

    Returns:
        The path written.

    Raises:
        FunnelMjError: bad kind, application id, signal shapes or times, or rerun disabled
            (``RERUN=off``) so that nothing was written.
    """
    _check_ids(application_id, kind)
    _check_shapes(traces)
    dest = Path(path)
    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    with atomic_path(dest) as tmp:  # rerun creates tmp
        try:
            bp = _blueprint(
                traces, kind=kind, world=model is not None, documents=list(documents), model=model
            )
            rec.save(tmp, default_blueprint=bp)
            em = _Emitter(rec, model)
            em.statics(traces, documents)
            em.style(traces)
            em.rows(traces, 0, len(traces))
            if model is not None:
                if traces.body_pos.shape[0]:
                    em.frames(traces, np.inf)
                else:
                    em.rest_pose(float(traces.time[0]) if len(traces) else 0.0)
            rec.disconnect()  # flushes and writes the footer
            if not tmp.exists():
                raise FunnelMjError(
                    f"recording: nothing was written to {dest} "
                    "(is RERUN=off set in the environment?)"
                )
        except BaseException:
            rec.disconnect()
            raise
    return dest
