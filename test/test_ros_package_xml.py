"""package.xml declares every runtime dependency of requirements.txt and of the imports."""
import ast
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

ROOT = Path(__file__).resolve().parent.parent
#: requirements.txt distribution -> rosdep key(s) of package.xml's exec_depend.
RUNTIME = {
    'ros-jazzy-rclpy': ('rclpy', 'rmw_fastrtps_cpp'),
    'ros-jazzy-common-interfaces': ('sensor_msgs', 'trajectory_msgs', 'nav_msgs', 'std_msgs',
                                    'std_srvs', 'geometry_msgs', 'diagnostic_msgs',
                                    'rosgraph_msgs', 'builtin_interfaces', 'rcl_interfaces'),
    'pin': ('pinocchio',),
    'osqp': ('python3-osqp-pip',),
    'daqp': ('python3-daqp-pip',),
    'numba': ('python3-numba-pip',),
    'llvmlite': ('python3-numba-pip',),       # numba's compiler, installed with it
    'numpy': ('python3-numpy',),
    'scipy': ('python3-scipy',),
    'mujoco': ('python3-mujoco-pip',),
    'rosbags': ('python3-rosbags-pip',),
    'matplotlib': ('python3-matplotlib',),
    'pillow': ('python3-pil',),
    'PyYAML': ('python3-yaml',),
}
#: Requirements for tests, style and building only (test_depend or the build tool itself).
NOT_RUNTIME = {'pytest', 'hypothesis', 'colcon-common-extensions', 'setuptools', 'wheel',
               'flake8', 'flake8-docstrings', 'flake8-import-order', 'flake8-quotes'}
#: Imported module -> requirements.txt distribution (ROS packages import under their own name).
MODULES = {'pinocchio': 'pin', 'PIL': 'pillow', 'yaml': 'PyYAML', 'ament_index_python':
           'ros-jazzy-rclpy'}


def _depends(kind):
    root = ET.parse(ROOT / 'package.xml').getroot()
    return {e.text.strip() for e in root.iter(kind)}


def _requirements():
    names = []
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            names.append(re.split(r'[\[<>=!~ ]', line, maxsplit=1)[0])
    return names


def test_every_runtime_requirement_is_an_exec_depend():
    exec_depends = _depends('exec_depend')
    reqs = _requirements()
    unclassified = [r for r in reqs if r not in RUNTIME and r not in NOT_RUNTIME]
    assert not unclassified, f'classify {unclassified} in this test (RUNTIME or NOT_RUNTIME)'
    missing = {r: k for r in reqs if r in RUNTIME for k in RUNTIME[r] if k not in exec_depends}
    assert not missing, f'package.xml lacks exec_depend {missing}'


def test_every_third_party_import_is_declared():
    exec_depends = _depends('exec_depend')
    reqs = set(_requirements())
    stdlib = set(sys.stdlib_module_names)
    missing = set()
    for py in (ROOT / 'predictive_ik').rglob('*.py'):
        for node in ast.walk(ast.parse(py.read_text())):
            if isinstance(node, ast.Import):
                tops = [a.name.split('.')[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                tops = [node.module.split('.')[0]]
            else:
                continue
            for top in tops:
                if top in stdlib or top == 'predictive_ik':
                    continue
                dist = MODULES.get(top, top)
                if top in exec_depends or (dist in reqs and dist in RUNTIME):
                    continue
                missing.add(f'{top} ({py.relative_to(ROOT)})')
    assert not missing, sorted(missing)


def test_pip_keys_are_defined_in_the_local_rosdep_file():
    import yaml
    rules = yaml.safe_load((ROOT / 'rosdep.yaml').read_text())
    reqs = set(_requirements())
    for key in sorted(k for k in _depends('exec_depend') if k.endswith('-pip')):
        assert key in rules, f'{key} is not defined in rosdep.yaml'
        for distro in ('ubuntu', 'debian'):
            packages = rules[key][distro]['pip']['packages']
            assert packages and set(packages) <= reqs, (key, packages)
