"""predictive_ik.robot."""
