"""The parameter schema of both nodes: derived from the config, ranged, checked, declared."""
from dataclasses import dataclass, fields

import pytest
from rcl_interfaces.msg import ParameterType

from predictive_ik.config import load_config
from predictive_ik.ros import parameters as schema

CFG = load_config()


def test_config_specs_follow_the_dataclass_fields():
    specs = schema.config_specs('ik', CFG.ik, read_only=('period',))
    assert list(specs) == [f'ik.{f.name}' for f in fields(CFG.ik)]
    assert specs['ik.order'] == schema.Spec(int, CFG.ik.order, specs['ik.order'].description,
                                            1, 3, False)
    assert specs['ik.weights'].type is list and specs['ik.weights'].default == list(
        CFG.ik.weights)
    assert specs['ik.period'].read_only and not specs['ik.horizon'].read_only

    @dataclass(frozen=True)
    class Smaller:          # a field removed from the dataclass disappears from the schema
        order: int = 2
        new_gain: float = 0.5

    smaller = schema.config_specs('ik', Smaller())
    assert list(smaller) == ['ik.order', 'ik.new_gain']
    assert smaller['ik.new_gain'].type is float and smaller['ik.new_gain'].lo is None


def test_descriptor_carries_type_range_and_description():
    d = schema.descriptor(schema.IK_NODE['approach_speed'])
    assert d.type == ParameterType.PARAMETER_DOUBLE and 'approach' in d.description
    assert d.floating_point_range[0].from_value == 1e-3
    assert d.floating_point_range[0].to_value == 2.0
    d = schema.descriptor(schema.SIM_NODE['tcp_pose_decimation'])
    assert d.type == ParameterType.PARAMETER_INTEGER and d.integer_range[0].to_value == 1000
    assert schema.descriptor(schema.COMMON['config_file']).read_only


@pytest.mark.parametrize('name, value, ok', [
    ('approach_speed', 0.2, True), ('approach_speed', 50.0, False),
    ('drift_tolerance', float('nan'), False), ('max_path_points', 1, False),
    ('publish_joint_trajectory', True, True), ('state_timeout', 0.0, False)])
def test_check_names_parameter_and_value(name, value, ok):
    reason = schema.check(schema.IK_NODE, name, value)
    assert (reason is None) == ok
    if not ok:
        assert name in reason and str(value)[:3] in reason


def test_apply_config_converts_arrays_and_validates():
    config = schema.apply_config(CFG, {'ik.weights': [1.0, 2.0, 3.0], 'solver.max_iter': 7})
    assert config.ik.weights == (1.0, 2.0, 3.0) and config.solver.max_iter == 7
    with pytest.raises(ValueError, match='formulation'):
        schema.apply_config(CFG, {'ik.formulation': 'nonsense'})


def test_both_nodes_share_the_common_parameters():
    from predictive_ik.ros import ik_node, sim_node
    for module in (ik_node, sim_node):
        epilog = module.build_parser().epilog
        assert all(name in epilog for name in schema.COMMON), epilog
