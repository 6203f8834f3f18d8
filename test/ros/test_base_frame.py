# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The robot_description's root link is the simulator's base frame, so odom -> it reaches the wheels."""

from __future__ import annotations

import xml.etree.ElementTree as ElementTree

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from tf2_msgs.msg import TFMessage

from mr_dynamics.config import ConfigError
from mr_dynamics.nodes.simulator_node import SimulatorNode

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def test_the_urdf_root_and_the_static_joints_hang_from_base_frame_id(in_process):
    ros = in_process('-r', '__ns:=/bf', '-p', 'mode:=lockstep', '-p', 'foxglove_port:=0',
                     '-p', 'base_frame_id:=base_footprint', '-p', 'tf_frame_prefix:=r1/')
    ros.add(SimulatorNode(context=ros.context))
    got: dict[str, object] = {}
    ros.client.create_subscription(String, '/bf/robot_description',
                                   lambda m: got.setdefault('urdf', m.data), LATCHED)
    ros.client.create_subscription(TFMessage, '/tf_static',
                                   lambda m: got.setdefault('static', m), LATCHED)
    ros.spin_until(lambda: 'urdf' in got and 'static' in got)
    robot = ElementTree.fromstring(got['urdf'])
    links = {link.get('name') for link in robot.iter('link')}
    children = {joint.find('child').get('link') for joint in robot.iter('joint')}
    assert links - children == {'r1/base_footprint'}  # the one root
    assert 'r1/base_link' not in links
    parents = {t.header.frame_id for t in got['static'].transforms}
    assert parents == {'r1/base_footprint'}


def test_a_base_frame_that_names_a_link_of_the_model_is_refused(in_process):
    ros = in_process('-p', 'mode:=lockstep', '-p', 'foxglove_port:=0',
                     '-p', 'base_frame_id:=chassis')
    with pytest.raises(ConfigError, match=r"base_frame_id = 'chassis': cannot be the root link"):
        SimulatorNode(context=ros.context)
