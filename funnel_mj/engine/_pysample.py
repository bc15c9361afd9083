"""The control sample of a law without a compiled kernel, run from the compiled loop.

The compiled loop (:mod:`funnel_mj.engine._loop`) runs every physics step — the plant's
``pre_step``, ``mj_step1``, display frames, ``mj_step2``, the warning counters — and returns to
Python at each control sample of such a law (``RC_SAMPLE``). :class:`PythonSample` then does
what one sample is: reference → ``plant.measure()`` → ``law.step`` → ``plant.actuate`` → one
trace row (the plant kind's ``trace_row``), with the classes' own numpy arithmetic; the loop
resumes with the same step. So any
:class:`~funnel_mj.controllers.base.ControlLaw` runs in the one engine, called once per control
sample (slower than a compiled law: one return to Python per sample).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..controllers.compiled_law import CompiledLaw
from ..plants.disturbances import SensorFault, fault_mask, hold_mask, nan_message
from ..plants.protocol import AxisLayout
from .mjwarnings import SimulationError

if TYPE_CHECKING:
    from ..plants.protocol import PlantKind
    from .setup import Setup
    from .traces import Traces


def plant_hold(setup: Setup, k: int) -> bool:
    """True when the measurement at plant step ``k`` falls in a dropout."""
    return bool(setup.disturbances) and bool(
        hold_mask(setup.disturbances, np.array([k], dtype=np.int64), setup.dt)[0]
    )


class PythonSample:
    """One control sample of ``setup``'s law, writing row ``row`` of ``tr``.

    Args:
        setup: the run's plant, law and reference.
        tr: the trace table (its arrays are written directly).
        kind, layout: the plant's kind and layout (:mod:`funnel_mj.plants.kinds`).
        W, p: the run's buffer and the kind's header (its ``pre_step`` tables).
        k0: the plant time of step 0, in steps (a settle phase: negative).
    """

    def __init__(
        self, setup: Setup, tr: Traces, kind: PlantKind, layout: Any, W: Any, p: Any, k0: int = 0
    ) -> None:
        self.s, self.tr, self.k0 = setup, tr, k0
        self.kind, self.layout, self.W, self.p = kind, layout, W, p
        plant, law = setup.plant, setup.law
        # dropouts and sensor faults: the arm's only
        self.ax = layout if isinstance(layout, AxisLayout) else None
        self.sat = np.zeros(plant.n_channels, dtype=bool)
        self.outputs = law.outputs if isinstance(law, CompiledLaw) else {}
        self.faults = any(isinstance(x, SensorFault) for x in setup.disturbances)  # arm only

    def __call__(self, k: int, row: int) -> None:
        """The sample at physics step ``k`` (after ``mj_step1``) into trace row ``row``."""
        s, tr = self.s, self.tr
        plant, law, sig = s.plant, s.law, tr.signals
        t = k * s.dt
        kind = self.kind
        # the plant's before_step of this step (the slide's F_d, the servo's M_L for truth())
        kind.before_sample(self.layout, plant, self.W, self.p, k, t)
        r_pos, r_vel, r_acc = s.reference.evaluate(t)
        held = self.ax.held if self.ax is not None else None
        if held is not None and plant_hold(s, k + self.k0):
            meas = held()
        else:
            meas = plant.measure()
        if self.faults and self.ax is not None:  # faulted channels read NaN; a NaN stops the run
            n = plant.n_channels
            bad = fault_mask(s.disturbances, np.array([k + self.k0], dtype=np.int64), s.dt, n)[0]
            meas["pos"][0, bad[:n]] = np.nan
            meas["vel"][0, bad[n:]] = np.nan
            msg = nan_message(meas["pos"], meas["vel"], self.ax.axes, t)
            if msg is not None:
                raise SimulationError(msg)
        refs = {key: r[None] for key, r in zip(kind.reference, (r_pos, r_vel, r_acc), strict=False)}
        u = law.step(t, meas, refs, self.sat[None])
        self.sat = plant.actuate(u[0])
        tr.time[row] = t
        tr.step[row] = k
        kind.trace_row(self.layout, plant, sig, row, r_pos)
        law.trace_row(sig, row)  # its own signals (a funnel's)
        for name, sl in self.outputs.items():  # a compiled-protocol law's declared signals
            sig[name][row] = law.state[0, sl]  # type: ignore[attr-defined]
        sig["input/command"][row] = u[0]
        sig["input/applied"][row] = plant.applied()
        sig["input/saturated"][row] = self.sat
