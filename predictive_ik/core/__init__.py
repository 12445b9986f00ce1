"""predictive_ik.core."""
