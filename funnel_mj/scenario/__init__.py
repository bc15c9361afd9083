"""Scenario files: TOML → validated, typed objects (the only package importing pydantic/TOML).

A scenario names the model, the plant variations, sensors, actuator limits, reference, controller
and its parameters, timing, seed and the bounds the run must hold. Keys carry units where they are
not obvious (``duration_s``, ``mu_deg``); ``*_deg`` values are converted to radians on load, so the
typed objects are SI. Any key can be overridden (``controller.psi=12``) before validation.

Parts: :mod:`._base` (strict models, unit folding), :mod:`.sections` (model, timing, plants,
sensors, references), :mod:`.laws` (the controller section), :mod:`.schema` (init, bounds, the
whole scenario), :mod:`.load` (TOML in and out, overrides, one-line errors), :mod:`.registry`
(the law kinds; the packaged ones register in :mod:`.builtin_laws`).
"""

from __future__ import annotations

from ._base import Vec as Vec
from .laws import TUNING_DEFAULT as TUNING_DEFAULT
from .laws import TUNINGS as TUNINGS
from .laws import AuxCfg as AuxCfg
from .laws import BoundaryCfg as BoundaryCfg
from .laws import ComputedTorqueCfg as ComputedTorqueCfg
from .laws import ControllerCfg as ControllerCfg
from .laws import ErcCfg as ErcCfg
from .laws import FunnelCfg as FunnelCfg
from .laws import KappaCfg as KappaCfg
from .laws import LawCfg as LawCfg
from .laws import LinearCfg as LinearCfg
from .laws import LQCfg as LQCfg
from .laws import LQRCfg as LQRCfg
from .laws import ObserverCfg as ObserverCfg
from .laws import PIDCfg as PIDCfg
from .laws import PIDNominalCfg as PIDNominalCfg
from .laws import PIDRelayCfg as PIDRelayCfg
from .laws import PPICfg as PPICfg
from .laws import PythonLawCfg as PythonLawCfg
from .laws import RelDegCfg as RelDegCfg
from .laws import SampledCfg as SampledCfg
from .laws import SaturationCfg as SaturationCfg
from .load import dump_toml as dump_toml
from .load import load_raw as load_raw
from .load import load_scenario as load_scenario
from .load import packaged_scenarios as packaged_scenarios
from .load import validate as validate
from .registry import LawContext as LawContext
from .registry import LawKind as LawKind
from .registry import law_kind as law_kind
from .registry import law_kinds as law_kinds
from .registry import register_law as register_law
from .schema import BoundsCfg as BoundsCfg
from .schema import InitCfg as InitCfg
from .schema import Scenario as Scenario
from .sections import Acc92PlantCfg as Acc92PlantCfg
from .sections import ArmPlantCfg as ArmPlantCfg
from .sections import ModelCfg as ModelCfg
from .sections import PTPCfg as PTPCfg
from .sections import QuinticCfg as QuinticCfg
from .sections import ReferenceCfg as ReferenceCfg
from .sections import SensorCfg as SensorCfg
from .sections import SlidePlantCfg as SlidePlantCfg
from .sections import StepsCfg as StepsCfg
from .sections import TimingCfg as TimingCfg
from .sections import TwoMassPlantCfg as TwoMassPlantCfg

# isort: split
# the packaged law kinds register once every name above is bound (their modules import them)
from . import builtin_laws as builtin_laws
