"""predictive_ik.paths."""
