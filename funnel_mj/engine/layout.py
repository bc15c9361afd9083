"""A run's plant kind and its trace table (which signals and channels its plant and law write)."""

from __future__ import annotations

from typing import Any

import numpy as np

from ..controllers.compiled_law import CompiledLaw
from ..errors import FunnelMjError
from ..plants.disturbances import trace_layout
from ..plants.kinds import kind_of
from ..plants.protocol import PlantKind
from .setup import Setup
from .traces import Traces


def plant_kind(plant: Any) -> tuple[PlantKind, Any]:
    """The plant's kind and layout (:func:`funnel_mj.plants.kinds.kind_of`).

    Raises:
        FunnelMjError: the plant has none of the layouts the engine runs.
    """
    found = kind_of(plant)
    if found is None:
        raise FunnelMjError(
            f"plant {type(plant).__name__}: the engine runs a plant with a compiled_layout(), "
            "state_layout() or servo_layout() (funnel_mj.plants.protocol); it has none"
        )
    return found


def _layout(setup: Setup) -> dict[str, list[str]]:
    plant, law = setup.plant, setup.law
    n = plant.n_channels
    kind, lay = plant_kind(plant)
    joints, layout = kind.channels(lay)  # the axis plants': the reference's labels name the axes
    layout |= law.traces(joints)  # the law's own signals (a funnel's)
    layout["input/command"] = joints[:n]
    layout["input/applied"] = joints[:n]
    layout["input/saturated"] = joints[:n]
    layout |= trace_layout(setup.disturbances)
    if isinstance(law, CompiledLaw):  # the signals the law declares (state slices)
        taken = sorted(set(law.outputs) & set(layout))
        if taken:
            raise FunnelMjError(
                f"{type(law).__name__}.outputs: {taken} are signals of the plant or the input; "
                "a law's outputs are signals of its own (e.g. 'law/integral')"
            )
        for name, sl in law.outputs.items():
            w = sl.stop - sl.start
            layout[name] = joints if w == len(joints) else [str(i) for i in range(w)]
    return layout


def allocate_traces(setup: Setup, every: int, frame_every: int | None) -> Traces:
    """The trace table of ``setup``'s run (``frame_every`` None: without display frames)."""
    n_rows = (setup.n_steps + every - 1) // every
    tr = Traces.allocate(n_rows, _layout(setup))
    nbody = setup.plant.model.nbody
    n_frames = 0 if frame_every is None else (setup.n_steps + frame_every - 1) // frame_every
    tr.frame_time = np.zeros(n_frames)
    tr.body_pos = np.zeros((n_frames, nbody, 3))
    tr.body_quat = np.zeros((n_frames, nbody, 4))
    return tr
