"""Rerun recordings of a run: a headless ``.rrd`` file and an optional live stream.

The only module importing rerun. Every signal of a :class:`~funnel_mj.traces.Traces` becomes a
``Scalars`` entity at its own name (``tracking/reference``, ``funnel/gain`` …), sent with
``send_columns`` on a ``sim_time`` duration timeline (integer nanoseconds) plus a ``step``
sequence. Series names and colours are static ``SeriesLines``; the MuJoCo model's geometry is
static under ``world/<body>/<geom>`` and the body poses are temporal ``Transform3D`` columns on
``world/<body>``. A default blueprint (tabs Tracking, Funnel, Inputs, Servo, 3D, Documents) is
stored with the data.
"""

from __future__ import annotations

import os
import re
import socket
import uuid
import warnings
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import Any, Literal
from urllib.parse import urlsplit

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from .errors import FunnelMjError
from .traces import Traces

Kind = Literal["arm", "two_mass"]
_KINDS = ("arm", "two_mass")
_APP_ID = re.compile(r"^[A-Za-z0-9_\- \[\]:]{1,180}$")
_MIMO_NORM = "norm"
# MuJoCo's default visual groups are 0, 1, 2; Menagerie puts collision geoms in group 3.
_MAX_VISUAL_GROUP = 2
_PLANE_HALF = 5.0  # [m] half-size drawn for an infinite plane (size 0)
_PLANE_THICK = 0.002  # [m] half-thickness of the flat box standing in for a plane

_PALETTE = np.array(
    [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189],
     [140, 86, 75], [227, 119, 194], [127, 127, 127], [188, 189, 34], [23, 190, 207]],
    dtype=np.uint8,
)  # fmt: skip
# Legend prefix per known entity ("ref q1", "motor q1" …) so overlaid entities stay apart.
_LABELS = {
    "tracking/reference": "ref",
    "tracking/position_motor": "motor",
    "tracking/position_link": "link",
    "tracking/error_motor": "e motor",
    "tracking/error_link": "e link",
    "funnel/error": "e",
    "funnel/boundary_upper": "+∂F",
    "funnel/boundary_lower": "−∂F",
    "funnel/gain": "k",
    "funnel/psi": "ψ",
    "funnel/error_reference": "e ref",
    "input/command": "u",
    "input/saturated": "sat u",
    "servo/speed_motor": "ω motor",
    "servo/speed_load": "ω load",
    "servo/twist": "twist",
    "servo/reference": "ω ref",
}
_THIN = ("tracking/reference", "servo/reference", "funnel/boundary_upper", "funnel/boundary_lower")
_TRACK_Q = ("tracking/reference", "tracking/position_motor", "tracking/position_link")
_TRACK_E = ("tracking/error_motor", "tracking/error_link")
_FUNNEL = ("funnel/error", "funnel/boundary_upper", "funnel/boundary_lower")
_ERC = ("funnel/error_reference", "funnel/psi")
_INPUT = ("input/command", "input/saturated")
_SERVO_W = ("servo/reference", "servo/speed_load", "servo/speed_motor")
_PER_JOINT_MAX = 12  # above this many channels the tracking tab uses one overlaid view


def _series_style(name: str, channels: list[str]) -> tuple[list[str], np.ndarray, list[float]]:
    label = _LABELS.get(name, name.rsplit("/", 1)[-1])
    colors = _PALETTE[np.arange(len(channels)) % len(_PALETTE)].copy()
    if name.startswith("funnel/boundary") and len(channels) == 1:
        colors[:] = 90  # one scalar boundary (MIMO): dark grey
    if channels and channels[-1] == _MIMO_NORM:
        colors[-1] = 0
    width = 1.0 if name in _THIN else 1.75
    return [f"{label} {c}" for c in channels], colors, [width] * len(channels)


def _ts(name: str, paths: list[str], overrides: Any = None) -> Any:
    return rrb.TimeSeriesView(
        name=name,
        origin="/",
        contents=[f"+ /{p}" for p in paths],
        overrides=overrides,
        axis_x=rrb.TimeAxis(link="LinkToGlobal"),
        plot_legend=rrb.PlotLegend(visible=True),
    )


def _tracking(traces: Traces, q: list[str], e: list[str]) -> Any:
    parts: list[Any] = []
    joints = traces.channels[q[0]] if q else []
    if 1 < len(joints) <= _PER_JOINT_MAX:  # one view per joint: only series j of each entity
        views = [
            _ts(
                f"{j}: position vs reference",
                q,
                {
                    f"/{p}": rr.SeriesLines.from_fields(
                        visible_series=[i == k for i in range(len(traces.channels[p]))]
                    )
                    for p in q
                },
            )
            for k, j in enumerate(joints)
        ]
        parts.append(rrb.Grid(*views, grid_columns=min(3, len(joints))))
    elif q:
        parts.append(_ts("position vs reference", q))
    if e:
        parts.append(_ts("position errors", e))
    return rrb.Vertical(*parts, name="Tracking", row_shares=[2, 1][: len(parts)])


def _blueprint(traces: Traces, *, kind: str, world: bool, documents: list[str]) -> rrb.Blueprint:
    """One tab per figure of the paper, for the signals present; the rest under "Other"."""
    used: set[str] = set()

    def pick(*group: str) -> list[str]:
        got = [n for n in group if n in traces.signals]
        used.update(got)
        return got

    def tab(name: str, *views: tuple[str, list[str]]) -> None:
        if shown := [_ts(title, paths) for title, paths in views if paths]:
            tabs.append(rrb.Vertical(*shown, name=name))

    tabs: list[Any] = []
    q, e = pick(*_TRACK_Q), pick(*_TRACK_E)
    if q or e:
        tabs.append(_tracking(traces, q, e))
    tab(
        "Funnel",
        ("error inside ±∂F", pick(*_FUNNEL)),
        ("gain k(t)", pick("funnel/gain")),
        ("ERC: e ref, ψ", pick(*_ERC)),
    )
    tab("Inputs", ("command vs saturated", pick(*_INPUT)))
    tab("Servo", ("speeds vs reference", pick(*_SERVO_W)), ("twist", pick("servo/twist")))
    if world:
        tabs.append(rrb.Spatial3DView(origin="/world", name="3D", line_grid=True))
    if documents:
        paths = ["/documents/" + rr.escape_entity_path_part(d) for d in documents]
        docs = [
            rrb.TextDocumentView(origin=p, name=d) for p, d in zip(paths, documents, strict=True)
        ]
        tabs.append(rrb.Horizontal(*docs, name="Documents"))
    if other := [n for n in traces.signals if n not in used]:
        tabs.append(rrb.Grid(*[_ts(n, [n]) for n in other], name="Other"))
    names = [t.name for t in tabs]
    first = "Servo" if kind == "two_mass" else "Tracking"
    return rrb.Blueprint(
        rrb.Tabs(*tabs, active_tab=names.index(first) if first in names else 0),
        rrb.TimePanel(timeline="sim_time"),
        collapse_panels=False,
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
    n = len(traces)
    for name, arr in traces.items():
        k = len(traces.channels.get(name, []))
        if arr.shape != (n, k):
            raise FunnelMjError(
                f"recording: signal {name!r} has shape {arr.shape}, expected {(n, k)} "
                f"(rows, channels {traces.channels.get(name)})"
            )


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
            colors=[rgba],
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
    dest.parent.mkdir(parents=True, exist_ok=True)
    tmp = dest.with_name(f".{dest.name}.{uuid.uuid4().hex[:12]}.tmp")  # rerun creates it
    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    try:
        bp = _blueprint(traces, kind=kind, world=model is not None, documents=list(documents))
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
                f"recording: nothing was written to {dest} (is RERUN=off set in the environment?)"
            )
        os.replace(tmp, dest)
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    return dest


def _grpc_url(addr: str) -> str:
    return addr if "://" in addr else f"rerun+http://{addr}/proxy"


def _reachable(url: str, timeout_s: float) -> bool:
    parts = urlsplit(url)
    try:
        port = parts.port or 9876
    except ValueError:
        raise FunnelMjError(f"live stream: bad viewer address {url!r}; use HOST:PORT") from None
    try:
        with socket.create_connection((parts.hostname or "127.0.0.1", port), timeout=timeout_s):
            return True
    except OSError:
        return False


class LiveStream:
    """Stream a running simulation to a Rerun viewer, a block of rows at a time.

    With neither ``spawn`` nor ``connect`` the stream is inactive and :meth:`send` does nothing,
    so a runner can always open one. ``connect`` first probes the address with a plain TCP
    connect (``probe_timeout_s``); when nothing listens it warns and stays inactive instead of
    letting the gRPC client wait ~5 s at connect and again at close.

    Args:
        spawn: start a local viewer (``rec.spawn()``) and stream to it.
        connect: viewer address, ``HOST:PORT`` or a full ``rerun+http://HOST:PORT/proxy`` URL.
        model: the model, for the 3D view, or None.
        documents: name -> text, logged once as static text documents.
        application_id: Rerun application id.
        kind: ``"arm"`` or ``"two_mass"`` (blueprint tab shown first).
        probe_timeout_s: TCP probe timeout for ``connect`` [s].

    Example:
        >>> with LiveStream(connect="127.0.0.1:9876") as live:  # doctest: +SKIP
        ...     live.send(traces, 0, 500)
    """

    def __init__(
        self,
        *,
        spawn: bool = False,
        connect: str | None = None,
        model: mujoco.MjModel | None = None,
        documents: Mapping[str, str] | None = None,
        application_id: str = "funnel_mj",
        kind: Kind = "arm",
        probe_timeout_s: float = 0.5,
    ) -> None:
        if spawn and connect:
            raise FunnelMjError("live stream: give spawn=True or connect=ADDR, not both")
        _check_ids(application_id, kind)
        self._spawn, self._url = spawn, _grpc_url(connect) if connect else None
        self._model, self._docs = model, dict(documents or {})
        self._app, self._kind, self._probe = application_id, kind, probe_timeout_s
        self._rec: rr.RecordingStream | None = None
        self._em: _Emitter | None = None
        self._opened = self._started = False

    @property
    def active(self) -> bool:
        """True while connected to (or spawning) a viewer."""
        return self._rec is not None

    def open(self) -> LiveStream:
        """Connect or spawn; on failure warn and stay inactive. Called by ``with``."""
        if self._opened:
            return self
        self._opened = True
        if not (self._spawn or self._url):
            return self
        rec = rr.RecordingStream(self._app, recording_id=uuid.uuid4())
        try:
            if self._url is not None:
                if not _reachable(self._url, self._probe):
                    warnings.warn(
                        f"live stream: no Rerun viewer at {self._url}; continuing without it",
                        RuntimeWarning,
                        stacklevel=2,
                    )
                    return self
                rec.connect_grpc(self._url)
            else:
                rec.spawn(hide_welcome_screen=True)
        except Exception as exc:  # a missing viewer binary must not stop the run
            warnings.warn(
                f"live stream: {exc}; continuing without it", RuntimeWarning, stacklevel=2
            )
            return self
        self._rec, self._em = rec, _Emitter(rec, self._model)
        return self

    def send(self, traces: Traces, start: int, stop: int) -> None:
        """Send rows ``[start, stop)`` of ``traces`` (and the display frames up to them).

        Args:
            traces: the run's (partly filled) traces.
            start: first row to send.
            stop: one past the last row to send; ``0 <= start <= stop <= len(traces)``.

        Raises:
            FunnelMjError: bad row range.
        """
        if not 0 <= start <= stop <= len(traces):
            raise FunnelMjError(
                f"live stream: rows [{start}, {stop}) outside 0..{len(traces)} of the traces"
            )
        self.open()
        em = self._em
        if em is None or self._rec is None or stop == start:
            return
        if not self._started:
            _check_shapes(traces)
            self._started = True
            em.statics(traces, self._docs)
            bp = _blueprint(
                traces, kind=self._kind, world=self._model is not None, documents=list(self._docs)
            )
            self._rec.send_blueprint(bp, make_active=True, make_default=True)
        em.style(traces)
        em.rows(traces, start, stop)
        em.frames(traces, float(traces.time[stop - 1]))

    def close(self) -> None:
        """Flush and disconnect (returns at once when inactive)."""
        if self._rec is not None:
            self._rec.disconnect()
            self._rec = self._em = None

    def __enter__(self) -> LiveStream:
        return self.open()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
