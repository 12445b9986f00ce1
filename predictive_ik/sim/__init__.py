"""predictive_ik.sim."""
