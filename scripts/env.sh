# Source me: keeps every DDS packet on this machine (loopback + shared memory only).
_pik_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export FASTRTPS_DEFAULT_PROFILES_FILE="$_pik_root/config/fastdds_localhost.xml"
export FASTDDS_DEFAULT_PROFILES_FILE="$FASTRTPS_DEFAULT_PROFILES_FILE"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-$(( 100 + $$ % 100 ))}"
if [ -z "${ROS_LOG_DIR:-}" ]; then
  ROS_LOG_DIR="$(mktemp -d -t predictive_ik_roslog.XXXXXX)"
  export ROS_LOG_DIR
fi
export MUJOCO_GL="${MUJOCO_GL:-egl}"
unset _pik_root
# One BLAS thread: the 1 ms path multiplies small matrices, and OpenBLAS threads on two shared
# cores made single products take 10-30 ms (measured by
# docs/experiments/benchmark_formulations.py).
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"
