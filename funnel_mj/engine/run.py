"""The one closed-loop engine (numba): every :func:`~funnel_mj.runner.simulation.simulate` uses it.

:func:`run_loop` runs a run's physics steps in compiled code (:mod:`funnel_mj.engine._loop`) in
chunks, and between chunks draws the progress bar, sends live batches, applies scheduled
disturbances and turns MuJoCo warnings into errors. A law runs compiled through its compiled
step (its own, or a packaged law's twin from :mod:`funnel_mj.controllers.twins`);
:func:`why_python` says why any other runs as a Python law. Which laws, and why the
traces equal the reference loop's bit for bit: ``docs/reference/engine.md``.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any

import mujoco
import numba
import numpy as np
from tqdm import tqdm

from ..controllers import twins
from ..controllers.references import PTPReference, QuinticPTPReference, StepSequenceReference
from ..controllers.rules import MAX_CHANNELS
from ..errors import FunnelMjError
from ..plants.disturbances import Schedule, SensorFault, fault_mask, nan_message, trace_rows
from ..plants.kinds import kind_of
from ..plants.protocol import axis_layout

if TYPE_CHECKING:
    from collections.abc import Callable

    from .setup import Setup
    from .traces import Traces

from ..buffers import Head, mj_arrays
from ._loop import (
    N_ST,
    RC_LIVE,
    RC_NOT_FINITE,
    RC_SAMPLE,
    RC_WARNING,
    ST_K,
    ST_NEXT_FRAME,
    ST_NEXT_SAMPLE,
    ST_RESUME,
    ST_ROW,
    for_kind,
    kind_tag,
    native_block,
    run_steps,
)
from ._prep import _ptp_table, _quintic_table, prepare
from ._pysample import PythonSample
from ._user import leave_law, raise_not_finite
from .layout import plant_kind
from .mjwarnings import SimulationError


def why_python(setup: Setup) -> str | None:
    """Why ``setup``'s law has no compiled sample (it then runs as a Python law), or None."""
    law, plant, ref = setup.law, setup.plant, setup.reference
    found = kind_of(plant)
    if found is None:
        return f"plant {type(plant).__name__}"
    reason = twins.why_not(law, found[0].name)
    if reason is not None:
        return reason
    if type(ref) not in (QuinticPTPReference, PTPReference, StepSequenceReference):
        return f"reference {type(ref).__name__}"
    sensors = list(plant.sensors.values())
    if any(s.spec.delay_samples > 0 for s in sensors):
        return "a sensor with delay"
    if any(s.rng is not sensors[0].rng for s in sensors):
        return "sensors with different noise generators"
    if law.n_channels != plant.n_channels:
        return f"a law with {law.n_channels} channels on a plant with {plant.n_channels}"
    if law.n_channels > MAX_CHANNELS:
        return f"{law.n_channels} channels (at most {MAX_CHANNELS} are compiled)"
    return None


# physics steps per call of the loop: while a progress bar is drawn or still to be decided, and
# without one (a call's Python side costs about as much as a few steps)
_CHUNK, _LONG = 200, 4000
_READY: set[tuple[Any, ...]] = set()  # what this process has compiled or loaded (_compile)


def _arg_key(a: Any) -> Any:
    """What numba's type of a run_steps argument depends on, read without typing it."""
    if isinstance(a, np.ndarray):
        return a.dtype.num, a.ndim, a.flags.c_contiguous, a.flags.writeable
    if isinstance(a, tuple):  # a named tuple by its class and fields' keys, the tag by its length
        return (type(a), len(a), *(_arg_key(x) for x in a if isinstance(x, np.ndarray)))
    return type(a)


def _compile(s: Setup, loop: Any = None, args: tuple[Any, ...] | None = None) -> float:
    """Compile the kernels, or load them from numba's cache; returns the seconds it took.

    Without ``args`` the reference tables (used by :func:`_prepare`), else the step ``loop``. Each
    is done once per process (a sweep's runs skip typing two dozen arguments per run).
    """
    t0 = time.perf_counter()
    key = (type(s.reference), loop, None if args is None else tuple(_arg_key(a) for a in args))
    if key in _READY:
        return 0.0
    f, f64 = numba.typeof(np.zeros(1)), numba.float64
    if args is not None:
        loop.compile(tuple(numba.typeof(a) for a in args))
    elif isinstance(s.reference, QuinticPTPReference):
        _quintic_table.compile((f, f, f, f64, f64, f))
    elif isinstance(s.reference, PTPReference):
        _ptp_table.compile((f, f, f, f, f64, f))
    _READY.add(key)
    return time.perf_counter() - t0


def _sensor_fault(
    s: Setup, st: Any, W: Any, h: Head, fault_k: int, t: float, written: bool
) -> None:
    """Raise the sensor's error when the last sample measured NaN (a sensor fault at loop step
    ``fault_k``, time ``t`` [s]); a row the law wrote for it (``written``) leaves the traces."""
    ax = axis_layout(s.plant)
    assert ax is not None  # sensor faults act on the arm only (the factory)
    nc, scr = s.plant.n_channels, h.scr
    msg = nan_message(W[scr : scr + nc], W[scr + nc : scr + 2 * nc], list(ax.axes), t)
    if msg is None:
        return
    if written and int(st[ST_ROW]) > 0 and int(st[ST_NEXT_SAMPLE]) > fault_k:
        st[ST_ROW] -= 1
    raise SimulationError(msg)


def run_loop(
    s: Setup,
    tr: Traces,
    *,
    every: int,
    frame_every: int,
    progress: bool | None,
    live: Callable[[Traces, int, int], None] | None,
    live_every: int,
    name: str,
    check_warnings: Callable[[mujoco.MjModel, mujoco.MjData, float], None],
    warning_flags: memoryview,
    python_law: bool = False,
    k0: int = 0,
) -> float:
    """The closed loop of :func:`funnel_mj.simulate`: every physics step compiled.

    A compiled law (``python_law`` False; :func:`why_python` must be None) runs its
    sample kernel inside the loop; ``tr``'s signal arrays become views of the block the kernels
    write, and the law's violation log, PI integral and restart state are left as its class
    would leave them (its ``signals`` are not). With ``python_law`` the loop returns to Python
    at each control sample (:class:`~funnel_mj.engine._pysample.PythonSample`). ``k0`` is the plant
    time of step 0 in steps (a settle phase: ``-s.n_steps``); ``tr`` without frames
    (``frame_time`` empty) records none. Returns the wall time [s] (without compiling or
    loading the kernels).

    Raises:
        FunnelMjError: the native calls failed their import check (:mod:`funnel_mj.engine._native`).
    """
    plant = s.plant
    m, d = plant.model, plant.data
    P = native_block(m, d)
    n, dt, n_rows = s.n_steps, s.dt, len(tr)
    kind, lay = plant_kind(plant)
    _compile(s)
    t_wall = time.perf_counter()
    W, L, h, p, T, step = prepare(s, tr, every, python_law=python_law, k0=k0)
    sample = PythonSample(s, tr, kind, lay, W, p, k0) if python_law else None
    sched = None
    ax = axis_layout(plant)
    if s.disturbances and ax is not None:  # the factory admits them on the arm only
        steps = np.arange(n_rows, dtype=np.int64) * every + k0
        for key, v in trace_rows(s.disturbances, steps, dt).items():
            tr.signals[key][:] = v
        sched = Schedule(m, s.disturbances, plant.n_channels, dt)
        sched.start(d)
    if hasattr(plant, "reset_measurement"):
        plant.reset_measurement()  # the arm's encoder difference and dropout hold
    fault_k = None  # the loop step of the first sample a sensor fault makes NaN (compiled law)
    if not python_law and any(isinstance(x, SensorFault) for x in s.disturbances):
        on = fault_mask(s.disturbances, np.arange(n_rows) * every + k0, dt, plant.n_channels)
        fault_k = int(np.argmax(on.any(1))) * every if on.any() else None
    st = np.zeros(N_ST, dtype=np.int64)
    st[ST_NEXT_FRAME] = 0 if tr.frame_time.size else -1
    mj = mj_arrays(m, d, np.asarray(warning_flags))  # live views (the warning counters' too)
    arrays = (P, W, L, h, p, T, mj, tr.frame_time, tr.body_pos, tr.body_quat)
    tag = kind_tag(kind)  # the loop is compiled for this plant kind's hooks
    args = (tag, st, n, n_rows + 1, dt, every, frame_every, *arrays)
    loop = for_kind(run_steps, kind)
    t_wall += _compile(s, loop, args)
    last_live = 0
    live_at = live_every if live is not None else n_rows + 1
    bar: tqdm[None] | None = None
    decided, done = progress is False, 0
    try:
        while st[ST_K] < n:
            k = int(st[ST_K])
            k1 = min(k + (_CHUNK if bar is not None or not decided else _LONG), n)
            if sched is not None:  # events before a step's mj_step1; a chunk stops at the next
                if not st[ST_RESUME]:
                    sched.apply(k + k0, d)
                nxt = sched.next_step
                if nxt is not None and nxt - k0 > k:
                    k1 = min(k1, nxt - k0)
            if fault_k is not None and k <= fault_k:  # a chunk ends after the faulted sample
                k1 = min(k1, fault_k + 1)
            rc = loop(tag, st, k1, live_at, dt, every, frame_every, *arrays)
            k = int(st[ST_K])
            if rc == RC_SAMPLE:
                assert sample is not None
                row = int(st[ST_ROW])
                sample(k, row)
                st[ST_ROW], st[ST_NEXT_SAMPLE] = row + 1, k + every
                rc = RC_LIVE if row + 1 == live_at else rc
            if fault_k is not None and (rc in (RC_NOT_FINITE, RC_WARNING) or k > fault_k):
                t_fault = (fault_k + k0) * dt
                _sensor_fault(s, st, W, h, fault_k, t_fault, written=rc != RC_NOT_FINITE)
            if rc == RC_NOT_FINITE:
                assert step is not None
                raise_not_finite(step, k * dt, W, h)
            if rc == RC_WARNING:
                check_warnings(m, d, (k - 1 + k0) * dt + dt)  # the t + dt of step k - 1
            elif rc == RC_LIVE:
                assert live is not None
                row = int(st[ST_ROW])
                live(tr, last_live, row)
                last_live, live_at = row, row + live_every
            if not decided and k >= _CHUNK and n > _CHUNK:  # decide after one chunk
                decided = True
                if progress or (time.perf_counter() - t_wall) / k * n > 2.0:
                    bar = tqdm(total=n, initial=k, unit="step", desc=name, leave=False)
                done = k
            elif bar is not None and k - done >= _CHUNK:
                bar.update(k - done)
                done = k
    except FunnelMjError as exc:  # a failed run: the rows simulated so far stay usable
        rows = int(st[ST_ROW])
        if bar is not None:
            bar.close()
        tr.truncate(rows)
        if step is not None and rows:
            leave_law(step, tr, W, h)
        exc.rows_done = rows
        raise
    wall = time.perf_counter() - t_wall
    row = int(st[ST_ROW])
    if bar is not None:
        bar.close()
    if live is not None and row > last_live:
        live(tr, last_live, row)
    t_last = float(tr.time[row - 1]) if row and not python_law else None
    kind.finish(lay, plant, W, p, n - 1, t_last)  # the plant as its own hooks leave it
    if not python_law:
        assert step is not None
        leave_law(step, tr, W, h)
    return wall
