"""The robot part of the demo: frames at q = 0 / home, picture and summary file."""
import json

import numpy as np

from predictive_ik import demo


def test_demo_writes_the_robot_summary_and_picture(tmp_path):
    assert demo.main(['--out', str(tmp_path), '--skip-eval', '--skip-ros']) == 0
    summary = json.loads((tmp_path / 'robot_summary.json').read_text(encoding='utf-8'))
    np.testing.assert_allclose(summary['tcp_zero'], [1.4, 0.0, 0.804], atol=1e-9)
    np.testing.assert_allclose(summary['elbow_zero'], [1.4, 0.0, 1.53], atol=1e-9)
    assert 1.6 <= summary['elbow_home'][2] <= 1.75      # elbow-up home
    assert summary['image'] is not None
    assert (tmp_path / demo.IMAGE_NAME).stat().st_size > 1000
