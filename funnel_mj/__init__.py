"""funnel_mj: a MuJoCo testbed for non-identifier based adaptive control."""

from .errors import FunnelMjError as FunnelMjError

__version__ = "0.1.0"
