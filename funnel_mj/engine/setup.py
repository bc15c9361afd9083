"""What one run of the engine needs: plant, reference, law and the timing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..controllers import ControlLaw
from ..controllers.references import Reference
from ..plants.disturbances import Disturbance

if TYPE_CHECKING:  # the engine reads a plant through its layout (plants.protocol) only
    from ..plants.acc92 import Acc92Plant
    from ..plants.arm import Plant
    from ..plants.slide import SlidePlant

    #: the plants the factory builds
    AnyPlant = Plant | Acc92Plant | SlidePlant


@dataclass
class Setup:
    """Everything a run needs, built from a scenario."""

    plant: AnyPlant
    reference: Reference
    law: ControlLaw
    dt: float
    control_dt: float
    n_steps: int
    restart_times: list[float]
    #: the arm's disturbances (:mod:`funnel_mj.plants.disturbances`), in scenario order
    disturbances: tuple[Disturbance, ...] = ()
