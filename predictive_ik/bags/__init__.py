"""predictive_ik.bags."""
