"""predictive_ik: online predictive inverse kinematics with task scaling (Faroni et al. 2019)."""
from predictive_ik.config import Config, load_config  # noqa: F401
from predictive_ik.errors import PredictiveIKError  # noqa: F401
