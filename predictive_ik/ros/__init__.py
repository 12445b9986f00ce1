"""predictive_ik.ros."""
