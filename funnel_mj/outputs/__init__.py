"""What a run leaves: traces, metrics, tables, the run folder, Parquet, Rerun, figures."""
