"""Series styles, colours and the default blueprint of a recording."""

from __future__ import annotations

import re
from typing import Any, Literal

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from ...engine.traces import Traces

Kind = Literal["arm", "two_mass", "acc92"]
_KINDS = ("arm", "two_mass", "acc92")
_APP_ID = re.compile(r"^[A-Za-z0-9_\- \[\]:]{1,180}$")
_MIMO_NORM = "norm"
# MuJoCo's default visual groups are 0, 1, 2; Menagerie puts collision geoms in group 3.
_MAX_VISUAL_GROUP = 2
_PLANE_HALF = 2.0  # [m] half-size drawn for an infinite plane (size 0)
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
    "funnel/gain": "α",
    "funnel/psi": "ψ",
    "funnel/error_reference": "e ref",
    "input/command": "u",
    "input/saturated": "sat u",
    "servo/speed_motor": "ω motor",
    "servo/speed_load": "ω load",
    "servo/twist": "twist",
    "servo/reference": "ω ref",
}
# the gain's unit, the law's input per unit of error (funnel_mj.outputs.tables)
_GAIN_UNIT = {"arm": "A/rad", "two_mass": "N·m·s/rad", "acc92": "N/m"}
_THIN = ("tracking/reference", "servo/reference", "funnel/boundary_upper", "funnel/boundary_lower")
_TRACK_Q = ("tracking/reference", "tracking/position_motor", "tracking/position_link")
_TRACK_E = ("tracking/error_motor", "tracking/error_link")
_FUNNEL = ("funnel/error", "funnel/boundary_upper", "funnel/boundary_lower")
_ERC = ("funnel/error_reference", "funnel/psi")
_INPUT = ("input/command", "input/saturated")
_SERVO_W = ("servo/reference", "servo/speed_load", "servo/speed_motor")
_PER_JOINT_MAX = 12  # above this many channels the tracking tab uses one overlaid view


def _series_style(
    name: str, channels: list[str], kind: str = "arm"
) -> tuple[list[str], np.ndarray, list[float]]:
    label = _LABELS.get(name, name.rsplit("/", 1)[-1])
    colors = _PALETTE[np.arange(len(channels)) % len(_PALETTE)].copy()
    if name.startswith("funnel/boundary") and len(channels) == 1:
        colors[:] = 200  # one scalar boundary (MIMO): light grey on the viewer's dark background
    if channels and channels[-1] == _MIMO_NORM:
        colors[-1] = 240
    width = 1.0 if name in _THIN else 1.75
    if name == "funnel/gain":  # α [A/rad]; SISO: α joint1 [A/rad] …; MIMO: one α
        unit = f" [{_GAIN_UNIT[kind]}]" if kind in _GAIN_UNIT else ""
        one = channels == [_MIMO_NORM] or len(channels) == 1
        names = [label + ("" if one else f" {c}") + unit for c in channels]
        return names, colors, [width] * len(channels)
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


def _entity_colour(path: str, k: int) -> list[int]:
    """In a per-joint view: reference light grey, motor side the joint's colour, link side paler."""
    base = _PALETTE[k % len(_PALETTE)].astype(int)
    if path == "tracking/reference":
        return [200, 200, 200]
    if path == "tracking/position_link":
        return [int(c) for c in (base + 255) // 2]
    return [int(c) for c in base]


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
                        visible_series=[i == k for i in range(len(traces.channels[p]))],
                        colors=[_entity_colour(p, k)] * len(traces.channels[p]),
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


def _eye(model: Any) -> Any:
    """A camera that frames the model (MuJoCo's ``stat`` centre and extent), z up."""
    c = np.asarray(model.stat.center, dtype=np.float64)
    r = float(model.stat.extent)
    return rrb.EyeControls3D(
        position=(c + r * np.array([1.4, -1.4, 0.9])).tolist(),
        look_target=c.tolist(),
        eye_up=[0.0, 0.0, 1.0],
    )


def _blueprint(
    traces: Traces, *, kind: str, world: bool, documents: list[str], model: Any = None
) -> rrb.Blueprint:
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
        (f"gain α(t) [{_GAIN_UNIT.get(kind, 'input per error unit')}]", pick("funnel/gain")),
        ("ERC: e ref, ψ", pick(*_ERC)),
    )
    tab("Inputs", ("command vs saturated", pick(*_INPUT)))
    tab("Servo", ("speeds vs reference", pick(*_SERVO_W)), ("twist", pick("servo/twist")))
    if world:
        eye = _eye(model) if model is not None else None
        tabs.append(rrb.Spatial3DView(origin="/world", name="3D", line_grid=True, eye_controls=eye))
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
