"""The robot part of the demo: frames at q = 0 / home, picture and summary file."""
import json

import numpy as np

from predictive_ik import demo


def test_demo_writes_the_robot_summary_and_picture(tmp_path):
    assert demo.main(['--out', str(tmp_path), '--skip-eval', '--skip-ros']) == 0
    summary = json.loads((tmp_path / 'robot_summary.json').read_text(encoding='utf-8'))
    # planar base (0, 0.6) + links 0.8 + 0.6 along x; iiwa base 1.70 m, elbow 0.78 m and the
    # TCP 1.506 m below it (docs/robot.md)
    np.testing.assert_allclose(summary['tcp_zero'], [1.4, 0.6, 0.194], atol=1e-9)
    np.testing.assert_allclose(summary['elbow_zero'], [1.4, 0.6, 0.92], atol=1e-9)
    assert 1.05 <= summary['elbow_home'][2] <= 1.2      # elbow-up home: 1.113 m
    assert summary['image'] is not None
    assert (tmp_path / demo.IMAGE_NAME).stat().st_size > 1000
