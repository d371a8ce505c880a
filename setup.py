"""ament_python package setup: installs for colcon (ros2 run) and for pip alike."""

import ast
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'smc_control'


def plant_executables():
    """Return every ``System(executable=...)`` in systems.py (read: importing needs numpy)."""
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), package_name, 'systems.py')
    with open(path) as stream:
        tree = ast.parse(stream.read())
    return [keyword.value.value for node in ast.walk(tree)
            if isinstance(node, ast.Call) and getattr(node.func, 'id', '') == 'System'
            for keyword in node.keywords if keyword.arg == 'executable']


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name + '.descriptions': ['*.urdf'], package_name + '.models': ['*.cpp']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config', glob('config/*.yaml')),
        ('share/' + package_name + '/launch', glob('launch/*.launch.xml')),
        ('share/' + package_name + '/urdf', glob(package_name + '/descriptions/*.urdf')),
        ('share/' + package_name + '/foxglove', glob('foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='smc_control maintainers',
    maintainer_email='maintainers@users.noreply.smccontrol.example',
    description='Sliding mode and RBF neural adaptive control for robots, on ROS 2 Jazzy.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'smc_control = smc_control.cli:main',
            'controller = smc_control.nodes.controller_node:main',
            'reference = smc_control.nodes.reference_node:main',
            'recorder = smc_control.nodes.recorder_node:main',
            'switch_controller = smc_control.nodes.switch:main',
            'pd_controller = smc_control.examples.pd_controller:main',
        ] + [f'{name} = smc_control.nodes.launch:{name}' for name in plant_executables()],
    },
)
