"""Control laws: the funnel family (FC, PI, saturation-aware, BIR21, sampled), ERC, baselines."""

from .auxiliary import ActiveDamping as ActiveDamping
from .auxiliary import RobotAuxOutput as RobotAuxOutput
from .auxiliary import TwoMassAuxOutput as TwoMassAuxOutput
from .base import ControlLaw as ControlLaw
from .baselines import PID as PID
from .baselines import PIDParams as PIDParams
from .baselines import PPICascade as PPICascade
from .baselines import PPICascadeParams as PPICascadeParams
from .erc import ErcController as ErcController
from .erc import ErcParams as ErcParams
from .erc import damping_scaling as damping_scaling
from .funnel import FunnelController as FunnelController
from .funnel import FunnelParams as FunnelParams
from .funnel import ViolationLog as ViolationLog
from .funnel import funnel_gain as funnel_gain
from .laws import FunnelLaw as FunnelLaw
from .lqi import LQIController as LQIController
from .lqi import LQIParams as LQIParams
from .lqi import two_mass_linear_model as two_mass_linear_model
from .pi import PIExtension as PIExtension
from .pi import PIParams as PIParams
