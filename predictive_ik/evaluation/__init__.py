"""predictive_ik.evaluation."""
