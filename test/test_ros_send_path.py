"""send_path: a latched nav_msgs/Path whose stamps follow the timing law (27)."""
from nav_msgs.msg import Path
import numpy as np
import pytest

from predictive_ik.errors import InputError
from predictive_ik.paths import path_x1, path_x2, TimingLaw
from predictive_ik.ros.conversions import path_to_points
from predictive_ik.ros.runner import qos_profile
from predictive_ik.ros.send_path import (resolve_path, sample_path, SendPathNode,
                                         sigma_of_fraction, SPACING)
from ros_harness import RosEnv

TIMEOUT = 5.0  # [s]


@pytest.mark.dds
def test_late_subscriber_gets_path_with_timing_law_stamps():
    t_tot = 1.2
    sampled = sample_path(path_x2(), t_tot)
    with RosEnv() as env:
        sender = env.add(SendPathNode(sampled, context=env.context, namespace=env.namespace))
        env.spin_for(0.2)  # published well before anyone listens
        probe = env.probe()
        got = probe.listen('predictive_ik/path', Path, qos=qos_profile(1, transient_local=True))
        assert env.spin_until(lambda: len(got) == 1, TIMEOUT)
        assert sender.publisher.topic_name == env.namespace + '/predictive_ik/path'
    msg = got[0]
    assert msg.header.frame_id == 'world'
    out = path_to_points(msg)
    assert np.all(np.diff(out.t) > 0.0)
    assert out.t[-1] == pytest.approx(t_tot, abs=1e-9)
    assert out.t0_ns == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
    geometric = path_x2()
    np.testing.assert_allclose(out.points[0], geometric.start, atol=1e-9)
    np.testing.assert_allclose(out.points[-1], geometric.end, atol=1e-9)
    assert np.max(np.linalg.norm(np.diff(out.points, axis=0), axis=1)) <= SPACING + 1e-9
    # every pose lies at the arc length the timing law gives for its stamp
    ells = geometric.length * TimingLaw(t_tot).eta(out.t)
    np.testing.assert_allclose(out.points, geometric.points(ells), atol=1e-6)


def test_sigma_inversion_is_exact():
    law = TimingLaw(2.0)
    f = np.linspace(0.0, 1.0, 101)
    sigma = sigma_of_fraction(law, f)
    np.testing.assert_allclose(law.eta(sigma), f, atol=1e-12)
    assert sigma[0] == 0.0 and sigma[-1] == 2.0


def test_resolve_path_and_errors(tmp_path):
    geometric, t_tot = resolve_path('X1')
    assert t_tot == 4.0 and geometric.length == pytest.approx(path_x1().length)
    _, t_tot = resolve_path('x2', t_tot=0.8)
    assert t_tot == 0.8
    f = tmp_path / 'p.yaml'
    f.write_text('paths:\n  - {name: L, kind: points, points: [[0, 0, 1], [0.1, 0, 1], '
                 '[0.2, 0.1, 1]], t_tot: [3.0]}\n')
    geometric, t_tot = resolve_path(str(f))
    assert t_tot == 3.0 and geometric.length > 0.2
    with pytest.raises(InputError, match="'M'"):
        resolve_path(str(f), name='M')
    with pytest.raises(InputError, match='t_tot'):
        sample_path(path_x1(), 0.0)
