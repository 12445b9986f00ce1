"""predictive_ik: online predictive inverse kinematics with task scaling (Faroni et al. 2019)."""
import os

# The 1 ms path multiplies small matrices: BLAS threads only add latency (on two shared cores a
# single product took 10-30 ms with them), so default to one unless the user chose otherwise.
# Effective only if numpy was not imported before this package.
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

from predictive_ik.config import Config, load_config  # noqa: E402,F401
from predictive_ik.errors import PredictiveIKError  # noqa: E402,F401
