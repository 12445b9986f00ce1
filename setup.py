"""ament_python set-up of predictive_ik: data files for ROS, console entry points."""
from glob import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'predictive_ik'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['robot/urdf/*.urdf', 'evaluation/data/*.json']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
        ('share/' + PACKAGE, ['package.xml']),
        (os.path.join('share', PACKAGE, 'config'), glob('config/*')),
        (os.path.join('share', PACKAGE, 'urdf'), glob('predictive_ik/robot/urdf/*.urdf')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='predictive_ik developers',
    maintainer_email='predictive-ik@example.com',
    description='Online predictive inverse kinematics with task scaling (Faroni et al. 2019).',
    license='BSD-3-Clause',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'predictive-ik-demo = predictive_ik.demo:main',
            'sim_node = predictive_ik.ros.sim_node:main',
            'record = predictive_ik.ros.record_node:main',
            'replay = predictive_ik.ros.replay_node:main',
            'send_path = predictive_ik.ros.send_path:main',
            'predictive-ik-eval = predictive_ik.evaluation.cli:main',
            'ik_node = predictive_ik.ros.ik_node:main',
            'analyze = predictive_ik.bags.analyze:main',
        ],
    },
)
