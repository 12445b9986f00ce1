"""One source of defaults: IKConfig() and SolverConfig() are the packaged YAML's lines."""
from dataclasses import fields

import pytest

from predictive_ik import load_config
from predictive_ik.config import (default_config_path, IKConfig, packaged_defaults,
                                  parameters_from_yaml, SolverConfig)
from predictive_ik.errors import ConfigError


@pytest.mark.parametrize('cls, section', [(IKConfig, 'ik'), (SolverConfig, 'solver')])
def test_dataclass_defaults_equal_the_packaged_yaml(cls, section):
    loaded = getattr(load_config(), section)
    built = cls()
    yaml_lines = parameters_from_yaml(default_config_path())[section]
    assert sorted(f.name for f in fields(cls)) == sorted(yaml_lines)
    for f in fields(cls):
        assert getattr(built, f.name) == getattr(loaded, f.name), f.name
    assert built == loaded == cls(**yaml_lines)


def test_the_shipped_choices_are_the_defaults():
    """The disagreements of issue 13 (smoothing, backend, polishing) are gone."""
    yaml_lines = parameters_from_yaml(default_config_path())
    assert IKConfig().smoothing == yaml_lines['ik']['smoothing']
    assert SolverConfig().backend == yaml_lines['solver']['backend']
    assert SolverConfig().polishing is yaml_lines['solver']['polishing']


def _class(names):
    return type('Probe', (), {'__annotations__': {n: object for n in names}})


def test_a_field_without_its_yaml_line_or_a_line_without_field_is_an_error():
    names = [f.name for f in fields(IKConfig)]
    probe = packaged_defaults('ik')(_class(names))
    raw = parameters_from_yaml(default_config_path())['ik']
    assert probe.instants == raw['instants'] and probe.weights == tuple(raw['weights'])
    with pytest.raises(ConfigError, match=r'field ik\.no_such_gain of Probe has no line'):
        packaged_defaults('ik')(_class(names + ['no_such_gain']))
    with pytest.raises(ConfigError, match=r'ik\.smoothing = .* is not a field of Probe'):
        packaged_defaults('ik')(_class([n for n in names if n != 'smoothing']))
    with pytest.raises(ConfigError, match='section nope is missing'):
        packaged_defaults('nope')(_class(names))
