"""Sweeps over randomised plants: plans, draws, chunks (local or Dask), tables."""
