"""funnel_mj: a MuJoCo testbed for non-identifier based adaptive control.

The maths (``boundaries``, ``controllers``) imports no MuJoCo; ``recording`` (rerun), ``report``
(matplotlib), ``urdf`` (yourdfpy) and the sweep modules are imported on demand, not here.

Public names load on first use (PEP 562): ``import funnel_mj`` and the CLI's ``--help`` do not
pay for MuJoCo, scipy and pydantic up front.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ._numba_cache import use_keyed_cache
from .errors import FunnelMjError as FunnelMjError

use_keyed_cache(Path(__file__).parent)  # before any module imports numba

_EXPORTS = {
    "Acc92Params": "plants.acc92",
    "Decay": "controllers.boundaries",
    "ErcTube": "controllers.boundaries",
    "ExponentialBoundary": "controllers.boundaries",
    "InfiniteStartBoundary": "controllers.boundaries",
    "ActiveDamping": "controllers",
    "ControlLaw": "controllers",
    "ErcController": "controllers",
    "ErcParams": "controllers",
    "FunnelController": "controllers",
    "FunnelLaw": "controllers",
    "FunnelParams": "controllers",
    "PIExtension": "controllers",
    "PIParams": "controllers",
    "RobotAuxOutput": "controllers",
    "TwoMassAuxOutput": "controllers",
    "StateAuxOutput": "controllers.state_aux",
    "compute_metrics": "outputs.metrics",
    "Metrics": "outputs.metrics",
    "compare": "api",
    "sweep": "api",
    "Comparison": "api",
    "SweepResult": "api",
    "Scenario": "scenario",
    "load_scenario": "scenario",
    "RunResult": "outputs.metrics",
    "SimulationError": "runner.simulation",
    "simulate": "runner.simulation",
    "Traces": "engine.traces",
    "traces_table": "outputs.columnar",
    "TwoMassParams": "plants.two_mass",
}
__all__ = ["FunnelMjError", *_EXPORTS]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'funnel_mj' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


if TYPE_CHECKING:
    from .api import Comparison as Comparison
    from .api import SweepResult as SweepResult
    from .api import compare as compare
    from .api import sweep as sweep
    from .controllers import ActiveDamping as ActiveDamping
    from .controllers import ControlLaw as ControlLaw
    from .controllers import ErcController as ErcController
    from .controllers import ErcParams as ErcParams
    from .controllers import FunnelController as FunnelController
    from .controllers import FunnelLaw as FunnelLaw
    from .controllers import FunnelParams as FunnelParams
    from .controllers import PIExtension as PIExtension
    from .controllers import PIParams as PIParams
    from .controllers import RobotAuxOutput as RobotAuxOutput
    from .controllers import TwoMassAuxOutput as TwoMassAuxOutput
    from .controllers.boundaries import Decay as Decay
    from .controllers.boundaries import ErcTube as ErcTube
    from .controllers.boundaries import ExponentialBoundary as ExponentialBoundary
    from .controllers.boundaries import InfiniteStartBoundary as InfiniteStartBoundary
    from .controllers.state_aux import StateAuxOutput as StateAuxOutput
    from .engine.traces import Traces as Traces
    from .outputs.columnar import traces_table as traces_table
    from .outputs.metrics import Metrics as Metrics
    from .outputs.metrics import RunResult as RunResult
    from .outputs.metrics import compute_metrics as compute_metrics
    from .plants.acc92 import Acc92Params as Acc92Params
    from .plants.two_mass import TwoMassParams as TwoMassParams
    from .runner.simulation import SimulationError as SimulationError
    from .runner.simulation import simulate as simulate
    from .scenario import Scenario as Scenario
    from .scenario import load_scenario as load_scenario
