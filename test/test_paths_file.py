"""YAML path files: the shipped paper file and strict validation of every field."""
import copy

import numpy as np
import pytest
import yaml

from predictive_ik.errors import ConfigError
from predictive_ik.paths import (CirclePath, load_path_file, paper_paths_file, PAPER_T_TOT,
                                 parse_path_file, path_x1, path_x2, SinePath, SplinePath)

GOOD = {'paths': [
    {'name': 'X1', 'kind': 'circle', 'center': [0.35, -0.3, 1.3], 'radius': 0.25,
     'normal': [1, 0, 0], 'start_angle': 0.0, 'turns': 2, 't_tot': [0.5, 1, 2, 4]},
    {'name': 'X2', 'kind': 'sine', 'start': [0.5, 0.1, 1.2], 'end': [0.0, 0.1, 1.2],
     'amplitude': 0.2, 'cycles': 2, 't_tot': [0.8, 1.2, 1.6, 2.0]},
    {'name': 'P', 'kind': 'points', 'points': [[0.3, 0, 1.2], [0.4, 0.1, 1.3], [0.45, 0.3, 1.2]],
     't_tot': [2.0]},
    {'name': 'Q', 'kind': 'points', 'points': [[0, 0, 0], [0.1, 0, 0]]},
]}


def _write(tmp_path, data):
    f = tmp_path / 'paths.yaml'
    f.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return f


def test_paper_file_matches_the_factories():
    specs = load_path_file(paper_paths_file())
    assert [s.name for s in specs] == ['X1', 'X2']
    assert specs[0].path.parameters() == path_x1().parameters()
    assert specs[1].path.parameters() == path_x2().parameters()
    assert specs[0].t_tot == PAPER_T_TOT['X1'] == (0.5, 1.0, 2.0, 4.0)
    assert specs[1].t_tot == PAPER_T_TOT['X2'] == (0.8, 1.2, 1.6, 2.0)


def test_good_file(tmp_path):
    specs = load_path_file(_write(tmp_path, GOOD))
    assert [s.name for s in specs] == ['X1', 'X2', 'P', 'Q']
    assert isinstance(specs[0].path, CirclePath)
    assert isinstance(specs[1].path, SinePath)
    assert isinstance(specs[2].path, SplinePath)
    np.testing.assert_allclose(specs[0].path.start, [0.35, -0.05, 1.3], atol=1e-15)
    np.testing.assert_allclose(specs[1].path.end, [0.0, 0.1, 1.2], atol=1e-12)
    assert specs[0].t_tot == (0.5, 1.0, 2.0, 4.0)
    assert specs[2].t_tot == (2.0,)
    assert specs[3].t_tot == ()
    assert specs[3].path.length == pytest.approx(0.1, abs=1e-15)


def _bad(mutate):
    data = copy.deepcopy(GOOD)
    mutate(data['paths'])
    return data


BAD = [
    (lambda p: p[1].update(kind='helix'), r"paths\[1\]\.kind .*'helix'"),
    (lambda p: p[0].update(radius=-0.2), r'paths\[0\]\.radius must be > 0, got -0.2'),
    (lambda p: p[0].update(radius=0), r'paths\[0\]\.radius must be > 0, got 0'),
    (lambda p: p[0].pop('center'), r'paths\[0\]\.center is missing'),
    (lambda p: p[1].pop('amplitude'), r'paths\[1\]\.amplitude is missing'),
    (lambda p: p[0].pop('name'), r'paths\[0\]\.name is missing'),
    (lambda p: p[2].pop('kind'), r'paths\[2\]\.kind is missing'),
    (lambda p: p[0].update(colour='red'), r"paths\[0\]\.colour is not a key .*'red'"),
    (lambda p: p[1].update(radius=0.2), r'paths\[1\]\.radius is not a key'),
    (lambda p: p[0].update(center=[0.35, float('nan'), 1.3]), r'paths\[0\]\.center\[1\]'),
    (lambda p: p[0].update(center=[0.35, 1.3]), r'paths\[0\]\.center must have 3 entries'),
    (lambda p: p[0].update(normal=[0, 0, 0]), r'paths\[0\]\.normal must be a non-zero'),
    (lambda p: p[0].update(turns=-1), r'paths\[0\]\.turns must be > 0, got -1'),
    (lambda p: p[0].update(start_angle='zero'), r"paths\[0\]\.start_angle .*'zero'"),
    (lambda p: p[0].update(ref_dir=[1, 0, 0]), r'paths\[0\].*ref_dir must not be parallel'),
    (lambda p: p[1].update(amplitude=float('inf')), r'paths\[1\]\.amplitude .*inf'),
    (lambda p: p[1].update(cycles=0), r'paths\[1\]\.cycles must be > 0, got 0'),
    (lambda p: p[1].update(end=[0.5, 0.1, 1.2]), r'paths\[1\].*end must differ from start'),
    (lambda p: p[1].update(lateral=[-1, 0, 0]), r'paths\[1\].*lateral must not be parallel'),
    (lambda p: p[2].update(points=[[0, 0, 0]]), r'paths\[2\]\.points must hold at least 2'),
    (lambda p: p[2].update(points=[[0, 0, 0], [1, 0, 0], [1, 0, 0]]),
     r'paths\[2\]\.points\[2\] duplicates paths\[2\]\.points\[1\]'),
    (lambda p: p[2].update(points=[[0, 0, 0], [1, 0]]), r'paths\[2\]\.points\[1\] must have 3'),
    (lambda p: p[2].update(t_tot=[2.0, -1.0]), r'paths\[2\]\.t_tot\[1\] must be > 0, got -1'),
    (lambda p: p[2].update(t_tot=2.0), r'paths\[2\]\.t_tot must be a list'),
    (lambda p: p[0].update(radius=True), r'paths\[0\]\.radius .*True'),
    (lambda p: p[3].update(name='X1'), r'paths\[3\]\.name duplicates paths\[0\]\.name'),
    (lambda p: p[3].update(name=''), r'paths\[3\]\.name must be a non-empty string'),
    (lambda p: p.__setitem__(1, [1, 2]), r'paths\[1\] must be a mapping'),
]


@pytest.mark.parametrize('mutate, message', BAD)
def test_bad_field_raises_naming_it(tmp_path, mutate, message):
    with pytest.raises(ConfigError, match=message):
        load_path_file(_write(tmp_path, _bad(mutate)))


def test_bad_file_structure(tmp_path):
    with pytest.raises(ConfigError, match='paths'):
        parse_path_file({'path': []})
    with pytest.raises(ConfigError, match='non-empty list'):
        parse_path_file({'paths': []})
    with pytest.raises(ConfigError, match='top-level key'):
        parse_path_file({'paths': GOOD['paths'], 'extra': 1})
    with pytest.raises(ConfigError, match='not valid YAML'):
        load_path_file(_write(tmp_path, 'paths: [ {name: X1,'))
    with pytest.raises(ConfigError, match='cannot be read'):
        load_path_file(tmp_path / 'missing.yaml')


def test_yaml_special_floats_are_rejected(tmp_path):
    text = ('paths:\n  - {name: A, kind: circle, center: [0, 0, 0], radius: .nan, '
            'normal: [0, 0, 1]}\n')
    with pytest.raises(ConfigError, match=r'paths\[0\]\.radius .*nan'):
        load_path_file(_write(tmp_path, text))
