"""The config as ROS parameters: defaults, overrides from -p / params files, validation."""
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from predictive_ik.config import load_config
from predictive_ik.errors import ConfigError
from predictive_ik.ros.parameters import config_items, declare_config_parameters
from ros_harness import RosEnv


@pytest.fixture
def env():
    with RosEnv() as e:
        yield e


def _node(env, **overrides):
    return env.add(Node('predictive_ik', namespace=env.namespace, context=env.context,
                        parameter_overrides=[Parameter(k, value=v)
                                             for k, v in overrides.items()]))


def test_defaults_round_trip(env):
    reference = load_config()
    config = declare_config_parameters(_node(env))
    assert config_items(config) == config_items(reference)
    assert config.robot.joints == reference.robot.joints


def test_overrides_are_applied_and_typed(env):
    node = _node(env, **{'ik.horizon': 0.2, 'ik.clik_gain': 100, 'sim.payload_mass': 2,
                         'robot.qdd_max': [10] * 9, 'solver.backend': 'daqp'})
    config = declare_config_parameters(node)
    assert config.ik.horizon == 0.2 and config.ik.clik_gain == 100
    assert config.sim.payload_mass == 2
    np.testing.assert_array_equal(config.robot.qdd_max, np.full(9, 10.0))
    assert config.solver.backend == 'daqp'
    assert not node.set_parameters([Parameter('ik.horizon', value=0.3)])[0].successful


def test_bad_override_names_field(env):
    with pytest.raises(ConfigError, match='ik.order'):
        declare_config_parameters(_node(env, **{'ik.order': 7}))


def test_only_some_sections(env):
    node = _node(env)
    config = declare_config_parameters(node, sections=('sim',))
    assert node.has_parameter('sim.timestep') and not node.has_parameter('ik.horizon')
    assert config.ik == load_config().ik
