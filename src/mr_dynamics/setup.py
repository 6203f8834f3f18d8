# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
from glob import glob

from setuptools import find_packages, setup

package_name = 'mr_dynamics'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/config/robots', glob('config/robots/*.yaml')),
        ('share/' + package_name + '/config/foxglove', glob('config/foxglove/*.json')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='mr_dynamics developers',
    maintainer_email='dev@example.com',
    description='Wheeled mobile robot dynamics: model library and ROS 2 simulator nodes.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'simulator = mr_dynamics.nodes.simulator_node:main',
            'cmd_vel_bridge = mr_dynamics.nodes.cmd_vel_bridge_node:main',
            'recorder = mr_dynamics.nodes.recorder_node:main',
            'player = mr_dynamics.nodes.player_node:main',
            'plot = mr_dynamics.tools.plot:main',
            'sysid_run = mr_dynamics.nodes.sysid_run_node:main',
            'identify = mr_dynamics.tools.identify:main',
            'teleop = mr_dynamics.nodes.teleop_node:main',
        ],
    },
)
