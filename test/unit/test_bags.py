# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""Bags written and read without ROS: splits, metadata, type definitions, errors."""

from __future__ import annotations

import os

from mr_dynamics import bags
import numpy as np
import pytest
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import Reader
from rosbags.typesys import get_typestore, Stores
import yaml

INF = QosTime(9223372036, 854775807)
LATCHED = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE, QosDurability.TRANSIENT_LOCAL,
              INF, INF, QosLiveliness.AUTOMATIC, INF, False)
CLOCK = 'rosgraph_msgs/msg/Clock'
WHEELS = 'mr_dynamics_msgs/msg/WheelCommand'


def clock_bytes(store, t_ns):
    time = store.types['builtin_interfaces/msg/Time'](t_ns // 10**9, t_ns % 10**9)
    return bytes(store.serialize_cdr(store.types[CLOCK](time), CLOCK))


def wheel_bytes(store, t_ns, values):
    header = store.types['std_msgs/msg/Header'](
        store.types['builtin_interfaces/msg/Time'](t_ns // 10**9, t_ns % 10**9), '')
    msg = store.types[WHEELS](header, 1, ['left', 'right'], np.array(values, dtype=float))
    return bytes(store.serialize_cdr(msg, WHEELS))


def metadata(path):
    with open(os.path.join(path, 'metadata.yaml')) as stream:
        return yaml.safe_load(stream)['rosbag2_bagfile_information']


@pytest.mark.parametrize('storage', sorted(bags.STORAGES))
def test_split_bag_lists_every_file_and_counts_what_each_holds(tmp_path, storage):
    store = bags.typestore()
    path = tmp_path / 'split'
    writer = bags.BagWriter(path, storage, max_duration_ns=300_000_000, store=store)
    writer.add_topic('/clock', CLOCK, [LATCHED])
    writer.add_topic('/wheels', WHEELS, [LATCHED])
    for k in range(1000):  # 1 kHz clock, 100 Hz wheel commands, 1 s
        writer.write('/clock', k * 10**6, clock_bytes(store, k * 10**6))
        if k % 10 == 0:
            writer.write('/wheels', k * 10**6, wheel_bytes(store, k * 10**6, [k, -k]))
    writer.close()
    info = metadata(path)
    assert info['version'] == 9 and info['storage_identifier'] == storage
    assert len(info['relative_file_paths']) == 4  # 0.3 s each: 0-0.299, ..., 0.9-0.999
    assert sorted(os.listdir(path)) == sorted(info['relative_file_paths'] + ['metadata.yaml'])
    assert [f['message_count'] for f in info['files']] == [330, 330, 330, 110]
    assert info['message_count'] == 1100
    assert info['starting_time']['nanoseconds_since_epoch'] == 0
    assert info['duration']['nanoseconds'] == 999 * 10**6
    for entry in info['files']:  # every split file opens as a bag of its own
        with Reader(path / entry['path']) as reader:
            assert sum(1 for _ in reader.messages()) == entry['message_count']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert topics['/wheels']['message_count'] == 100
    assert topics['/wheels']['topic_metadata']['type_description_hash'] == \
        store.hash_rihs01(WHEELS)
    assert topics['/clock']['topic_metadata']['offered_qos_profiles'][0]['durability'] == \
        'transient_local'
    wheels = [(t, list(m.values)) for _, t, m in bags.read_messages(path, ['/wheels'])]
    assert wheels == [(k * 10**6, [k, -k]) for k in range(0, 1000, 10)]


def test_split_by_size_keeps_each_file_near_the_limit(tmp_path):
    store = bags.typestore()
    size = len(clock_bytes(store, 0))
    writer = bags.BagWriter(tmp_path / 'sized', max_bytes=100 * size, store=store)
    writer.add_topic('/clock', CLOCK, [LATCHED])
    for k in range(250):
        writer.write('/clock', k, clock_bytes(store, k))
    writer.close()
    assert [f['message_count'] for f in metadata(tmp_path / 'sized')['files']] == [100, 100, 50]


def test_an_empty_bag_still_opens(tmp_path):
    writer = bags.BagWriter(tmp_path / 'empty')
    writer.add_topic('/clock', CLOCK, [LATCHED])
    writer.close()
    writer.close()  # a second close does nothing
    info = metadata(tmp_path / 'empty')
    assert info['message_count'] == 0 and len(info['relative_file_paths']) == 1
    with Reader(tmp_path / 'empty') as reader:
        assert reader.message_count == 0


def test_project_types_decode_from_the_bag_alone(tmp_path):
    """A reader with only the Jazzy types decodes WheelCommand from the stored definition."""
    store = bags.typestore()
    writer = bags.BagWriter(tmp_path / 'own', store=store)
    writer.add_topic('/wheels', WHEELS, [LATCHED])
    writer.write('/wheels', 5, wheel_bytes(store, 5, [1.5, -2.5]))
    writer.close()
    plain = get_typestore(Stores.ROS2_JAZZY)
    assert WHEELS not in plain.fielddefs
    (topic, t, msg), = bags.read_messages(tmp_path / 'own', store=plain)
    assert (topic, t, list(msg.values), msg.mode) == ('/wheels', 5, [1.5, -2.5], 1)


def test_nested_definitions_are_registered_first(tmp_path):
    msg_dir = tmp_path / 'demo_msgs' / 'msg'
    msg_dir.mkdir(parents=True)
    (msg_dir / 'Inner.msg').write_text('float64 value  # [m]\nuint8 LIMIT=3\n')
    (msg_dir / 'Outer.msg').write_text('std_msgs/Header header\nInner[] inners\n'
                                       'demo_msgs/Inner single\nstring<=8 name\n')
    store = get_typestore(Stores.ROS2_JAZZY)
    bags.register(store, 'demo_msgs/msg/Outer', [tmp_path])
    assert 'demo_msgs/msg/Inner' in store.fielddefs
    assert store.types['demo_msgs/msg/Inner'].LIMIT == 3
    with pytest.raises(bags.BagError, match='demo_msgs/msg/Missing: no message definition'):
        bags.register(store, 'demo_msgs/msg/Missing', [tmp_path])


def test_bad_outputs_and_inputs_are_refused_with_the_path(tmp_path):
    (tmp_path / 'taken').mkdir()
    with pytest.raises(bags.BagError, match='taken: exists already'):
        bags.BagWriter(tmp_path / 'taken')
    with pytest.raises(bags.BagError, match="storage = 'zip'"):
        bags.BagWriter(tmp_path / 'new', storage='zip')
    assert not (tmp_path / 'new').exists()
    (tmp_path / 'file').write_text('')
    with pytest.raises(bags.BagError, match='cannot create the bag directory'):
        bags.BagWriter(tmp_path / 'file' / 'bag')
    with pytest.raises(bags.BagError, match='nothing_here: cannot read the bag'):
        list(bags.read_messages(tmp_path / 'nothing_here'))
