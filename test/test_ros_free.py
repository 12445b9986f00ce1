"""The numerical core never imports rclpy or message packages (checked in a fresh interpreter)."""
import subprocess
import sys

import pytest

ROS_FREE = ['predictive_ik', 'predictive_ik.config', 'predictive_ik.core', 'predictive_ik.paths',
            'predictive_ik.robot', 'predictive_ik.sim', 'predictive_ik.evaluation',
            'predictive_ik.bags', 'predictive_ik.following']
ROS_PACKAGES = ('rclpy', 'sensor_msgs', 'trajectory_msgs', 'nav_msgs', 'std_msgs',
                'geometry_msgs', 'diagnostic_msgs')


@pytest.mark.parametrize('module', ROS_FREE)
def test_module_does_not_import_rclpy(module):
    code = (f'import sys, importlib; importlib.import_module({module!r}); '
            f'bad = [m for m in sys.modules if m.split(".")[0] in {ROS_PACKAGES!r}]; '
            'print(bad); sys.exit(1 if bad else 0)')
    result = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr
