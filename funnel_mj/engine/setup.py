"""What one run of the engine needs: plant, reference, law and the timing."""

from __future__ import annotations

from dataclasses import dataclass

from ..controllers import ControlLaw
from ..controllers.references import Reference
from ..plants.acc92 import Acc92Plant
from ..plants.arm import Plant
from ..plants.disturbances import Disturbance
from ..plants.slide import SlidePlant


@dataclass
class Setup:
    """Everything a run needs, built from a scenario."""

    plant: Plant | Acc92Plant | SlidePlant
    reference: Reference
    law: ControlLaw
    dt: float
    control_dt: float
    n_steps: int
    restart_times: list[float]
    #: the arm's disturbances (:mod:`funnel_mj.plants.disturbances`), in scenario order
    disturbances: tuple[Disturbance, ...] = ()
