"""References and initial angles checked against the model's joint ranges before simulating.

A set-point outside an active MJCF ``range`` (URDF ``<limit>`` included) would drive the link into
its stop and fail the run for the wrong reason, so the scenario is refused with one line naming
the key, the axis and the range in the user's unit.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import FunnelMjError
from ..plants.arm import ArmPlant, Plant
from . import PTPCfg, QuinticCfg, Scenario, StepsCfg


def _unit(factor: float) -> str:
    return "deg" if math.isclose(factor, math.pi / 180.0) else "rad"


def check_joint_ranges(sc: Scenario, plant: Plant) -> None:
    """Refuse reference points and initial angles outside the arm's joint ranges.

    Raises:
        FunnelMjError: e.g. ``reference.end_deg[2] = 170 deg: outside the range of joint3
            [-160, 160] deg``.
    """
    if not isinstance(plant, ArmPlant):
        return
    m = plant.model
    ids = [m.joint(j).id for j in plant.joint_names]
    limited = m.jnt_limited[ids].astype(bool)
    if not limited.any():
        return
    lo, hi = m.jnt_range[ids, 0], m.jnt_range[ids, 1]
    r = sc.reference
    points: list[tuple[str, list[float]]] = []
    if isinstance(r, QuinticCfg | PTPCfg):  # both move monotonically from start to end
        points += [("reference.start", r.start), ("reference.end", r.end)]
    elif isinstance(r, StepsCfg):
        points.append(("reference.values", r.values))
    if sc.initial is not None:
        points.append(("initial", sc.initial))
    tol = 1e-9  # rad: a set-point exactly on the stop is allowed
    for path, values in points:
        q = np.broadcast_to(np.asarray(values, np.float64), (len(ids),))
        bad = np.nonzero(limited & ((q < lo - tol) | (q > hi + tol)))[0]
        if bad.size:
            k = int(bad[0])
            key, factor = sc.user_key(path)
            unit = _unit(factor)
            lo_u, hi_u, q_u = lo[k] / factor, hi[k] / factor, q[k] / factor
            raise FunnelMjError(
                f"{key}[{k}] = {q_u:.6g} {unit}: outside the range of {plant.joint_names[k]} "
                f"[{lo_u:.6g}, {hi_u:.6g}] {unit} (the model's joint limits)"
            )
