"""``funnel-mj bench``: speed ratios measured in one process (never timed tests)."""
