"""The closed loop: one compiled engine for single runs, settle phases, sweeps and the dm_env."""
