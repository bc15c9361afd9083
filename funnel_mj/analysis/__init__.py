"""Model-based checks of a scenario, labelled so in every output: feasibility, acc92 stability."""
