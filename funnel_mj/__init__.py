"""funnel_mj: a MuJoCo testbed for non-identifier based adaptive control.

The maths (``boundaries``, ``controllers``) imports no MuJoCo; ``recording`` (rerun), ``report``
(matplotlib), ``urdf`` (yourdfpy) and the sweep modules are imported on demand, not here.
"""

from .boundaries import Decay as Decay
from .boundaries import ErcTube as ErcTube
from .boundaries import ExponentialBoundary as ExponentialBoundary
from .boundaries import InfiniteStartBoundary as InfiniteStartBoundary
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
from .errors import FunnelMjError as FunnelMjError
from .metrics import compute_metrics as compute_metrics
from .scenario import Scenario as Scenario
from .scenario import load_scenario as load_scenario
from .simulate import RunResult as RunResult
from .simulate import SimulationError as SimulationError
from .simulate import simulate as simulate
from .traces import Traces as Traces
from .two_mass import TwoMassParams as TwoMassParams

__version__ = "0.1.0"
