"""MuJoCo's own log off: no ``MUJOCO_LOG.TXT`` in the current folder, no console copy.

MuJoCo appends every warning to ``MUJOCO_LOG.TXT`` in the working directory and prints it
(``MjLogConfig.logto_file`` / ``logto_console``, both on by default). funnel_mj turns the
warnings it checks into one :class:`funnel_mj.SimulationError` line naming the time
and joint, so both copies are redundant, and the file lands outside ``--out``. The setting is
process-wide; it is applied when :mod:`funnel_mj.runner.simulation` is imported and by the CLI.
"""

from __future__ import annotations

import mujoco


def quiet_mujoco_log() -> None:
    """Stop MuJoCo writing ``MUJOCO_LOG.TXT`` and echoing warnings (a no-op on old MuJoCo)."""
    config_type = getattr(mujoco, "MjLogConfig", None)
    if config_type is None:
        return
    cfg = config_type.get()
    cfg.logto_file = False
    cfg.logto_console = False
    cfg.set()
