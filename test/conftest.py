"""Test-wide settings: DDS stays on loopback, logs in a temporary folder, a domain per run."""
import os
from pathlib import Path
import tempfile

ROOT = Path(__file__).resolve().parent.parent

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(ROOT / 'config' / 'fastdds_localhost.xml')
os.environ['FASTDDS_DEFAULT_PROFILES_FILE'] = os.environ['FASTRTPS_DEFAULT_PROFILES_FILE']
os.environ['RMW_IMPLEMENTATION'] = 'rmw_fastrtps_cpp'
os.environ.setdefault('ROS_DOMAIN_ID', str(100 + os.getpid() % 100))
os.environ['ROS_LOG_DIR'] = tempfile.mkdtemp(prefix='predictive_ik_test_roslog_')
os.environ.setdefault('MUJOCO_GL', 'egl')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')   # see scripts/env.sh
