"""colcon builds the ament_python package: executables in lib/predictive_ik, index, share.

Every console entry point of setup.py is checked (installed, executable, ``--help`` runs).
"""
import ast
import os
from pathlib import Path
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.colcon

ROOT = Path(__file__).resolve().parent.parent
COLCON = Path(sys.executable).parent / 'colcon'


def _console_scripts():
    """Names of setup.py's console_scripts (read from its source, not by running it)."""
    for node in ast.walk(ast.parse((ROOT / 'setup.py').read_text())):
        if isinstance(node, ast.Dict):
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    return tuple(e.value.split('=')[0].strip() for e in value.elts)
    raise AssertionError('setup.py has no console_scripts')


EXECUTABLES = _console_scripts()


def test_every_node_is_an_entry_point():
    assert {'ik_node', 'sim_node', 'send_path', 'record', 'replay', 'analyze'} <= set(
        EXECUTABLES), EXECUTABLES


#: Not part of the package source: left out of the copy that colcon builds.
_IGNORE = shutil.ignore_patterns('.git', '.venv', 'build', 'install', 'log', '__pycache__',
                                 '*.egg-info', '.pytest_cache', 'test', 'out')


@pytest.fixture(scope='module')
def install(tmp_path_factory):
    if not COLCON.exists():
        pytest.fail(f'colcon is not installed next to {sys.executable}')
    base = tmp_path_factory.mktemp('colcon')
    src = base / 'src' / 'predictive_ik'
    shutil.copytree(ROOT, src, ignore=_IGNORE)
    result = subprocess.run(
        [str(COLCON), '--log-base', str(base / 'log'), 'build', '--base-paths', str(base / 'src'),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        cwd=base, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout + result.stderr
    return base / 'install' / 'predictive_ik'


def test_layout(install):
    for exe in EXECUTABLES:
        path = install / 'lib' / 'predictive_ik' / exe
        assert path.is_file() and os.access(path, os.X_OK), path
    assert (install / 'share' / 'ament_index' / 'resource_index' / 'packages'
            / 'predictive_ik').is_file()
    share = install / 'share' / 'predictive_ik'
    assert (share / 'package.xml').is_file()
    assert (share / 'config' / 'predictive_ik.yaml').is_file()
    assert list((share / 'config').glob('*.yaml'))
    assert list(install.glob('lib/python3*/site-packages/predictive_ik/ros/sim_node.py'))


@pytest.mark.parametrize('exe', EXECUTABLES)
def test_installed_executable_runs(install, exe):
    site = next(install.glob('lib/python3*/site-packages'))
    # what sourcing install/setup.bash sets for this package (the share folder is found by it)
    env = dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(install))
    result = subprocess.run([str(install / 'lib' / 'predictive_ik' / exe), '--help'],
                            capture_output=True, text=True, timeout=60, env=env, cwd=site)
    assert result.returncode == 0, result.stdout + result.stderr
    assert f'usage: {exe}' in result.stdout
