"""MuJoCo's numerical warnings as run errors (bad qacc/qpos/qvel/ctrl), checked cheaply per step."""

from __future__ import annotations

import mujoco

from ..errors import FunnelMjError

_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADCTRL,
)


class SimulationError(FunnelMjError):
    """MuJoCo reported a numerical failure (bad qacc, NaN) during a run."""


def warning_flags(d: mujoco.MjData) -> memoryview:
    """The counters of the checked warnings as a live view: ``any(flags)`` costs ~0.1 µs.

    (Reading ``d.warning[w].number`` builds a Python object per warning, ~1.5 µs each.) The
    view covers the index range of ``_WARNINGS``; :func:`check_warnings` then decides.
    """
    idx = [int(w) for w in _WARNINGS]
    return memoryview(d.warning.number[min(idx) : max(idx) + 1])


def check_warnings(m: mujoco.MjModel, d: mujoco.MjData, t: float) -> None:
    for w in _WARNINGS:
        if d.warning[w].number > 0:
            info = int(d.warning[w].lastinfo)
            if w == mujoco.mjtWarning.mjWARN_BADCTRL:  # lastinfo is an actuator index here
                ok = 0 <= info < m.nu and m.actuator_trntype[info] == mujoco.mjtTrn.mjTRN_JOINT
                name = m.actuator(info).name if 0 <= info < m.nu else "?"
                joint = m.joint(int(m.actuator_trnid[info, 0])).name if ok else "?"
                where = f"actuator {info} {name!r} on joint {joint!r}"
            else:
                joint = m.joint(int(m.dof_jntid[info])).name if 0 <= info < m.nv else "?"
                where = f"dof {info}, joint {joint!r}"
            raise SimulationError(
                f"simulation stopped at t = {t:.6f} s: MuJoCo warning {w.name} "
                f"({where}); the model or controller diverged"
            )
