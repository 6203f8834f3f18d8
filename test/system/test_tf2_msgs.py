# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The locally built tf2_msgs: upstream type hashes, and /tf from our node decodes with it."""

from __future__ import annotations

import json
import os

from ament_index_python.packages import get_package_share_directory
from harness import Latest, ROBOTS, spin_until
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosbags.typesys import get_typestore, Stores
from tf2_msgs.msg import TFMessage


@pytest.mark.parametrize('name', ['msg/TFMessage', 'msg/TF2Error', 'srv/FrameGraph',
                                  'action/LookupTransform'])
def test_type_hashes_equal_upstream_jazzy(name):
    path = os.path.join(get_package_share_directory('tf2_msgs'), f'{name}.json')
    with open(path) as stream:
        hashes = {h['type_name']: h['hash_string'] for h in json.load(stream)['type_hashes']}
    store = get_typestore(Stores.ROS2_JAZZY)
    ours = hashes[f'tf2_msgs/{name}']
    if name.startswith('msg/'):
        assert ours == store.hash_rihs01(f'tf2_msgs/{name}')
    else:  # the store holds messages only: check the tf2/geometry messages they embed
        embedded = [t for t in hashes if t.startswith(('tf2_msgs/msg/', 'geometry_msgs/msg/'))]
        for type_name in embedded:
            assert hashes[type_name] == store.hash_rihs01(type_name), type_name
    assert ours.startswith('RIHS01_')


def test_tf_message_hash_is_the_known_upstream_value():
    path = os.path.join(get_package_share_directory('tf2_msgs'), 'msg', 'TFMessage.json')
    with open(path) as stream:
        hashes = json.load(stream)['type_hashes']
    value = next(h['hash_string'] for h in hashes if h['type_name'] == 'tf2_msgs/msg/TFMessage')
    assert value.startswith('RIHS01_e369d0f0') and value.endswith('f087')


def test_tf_published_by_the_simulator_decodes_with_the_built_type(launch, test_node):
    launch('simulator', '-r', '__ns:=/tfcheck', '--params-file',
           os.path.join(ROBOTS, 'diff_drive.yaml'), '-p', 'tf_frame_prefix:=tfcheck/')
    received = Latest()
    test_node.create_subscription(TFMessage, '/tf', received, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.RELIABLE))

    def ours():
        return next((t for m in received.messages for t in m.transforms
                     if t.child_frame_id == 'tfcheck/base_link'), None)
    transform = spin_until(test_node, ours, 15.0)
    assert transform.header.frame_id == 'tfcheck/odom'
    assert abs(transform.transform.rotation.w) == pytest.approx(1.0)
