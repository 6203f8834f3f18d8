# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""The recorder as a process: real rosbag2 bags that independent readers open."""

from __future__ import annotations

import os
import re
import sqlite3
import statistics
import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray
from harness import Latest, ROBOTS, spin_for, spin_until
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import matplotlib.image
from mr_dynamics import bags, plots
from nav_msgs.msg import Odometry
import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile
from rosbags.rosbag2 import Reader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header, String
import yaml

ROBOT = os.path.join(ROBOTS, 'diff_drive.yaml')
DEFAULT_TOPICS = ('/clock', '/odom', '/ground_truth', '/joint_states', '/tf', '/robot_state')


def metadata(bag):
    with open(os.path.join(bag, 'metadata.yaml')) as stream:
        return yaml.safe_load(stream)['rosbag2_bagfile_information']


def mcap_counts(path):
    """Messages per topic in one .mcap file, each decoded from the schema the file holds."""
    counts = {}
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            assert decoded is not None
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def rosbags_read(bag):
    """(topic, time) of every message, each decoded with the project's typestore."""
    store = bags.typestore()
    seen = []
    with Reader(bag) as reader:
        for connection, time_ns, data in reader.messages():
            store.deserialize_cdr(data, connection.msgtype)
            seen.append((connection.topic, time_ns))
    return seen


def wait_subscribed(recorder, topics, timeout=15.0):
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        log = recorder.output()
        if all(f'subscribed to {t} ' in log for t in topics):
            return
        time.sleep(0.05)
    raise AssertionError(f'recorder did not subscribe to {topics}:\n{recorder.output()}')


def test_simulator_bag_opens_with_two_readers_and_matches_its_metadata(launch, test_node,
                                                                      tmp_path):
    latched = test_node.create_publisher(String, '/described', QoSProfile(
        depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    latched.publish(String(data='sent before the recorder started'))
    sim = launch('simulator', '--params-file', ROBOT)
    bag = str(tmp_path / 'run')
    recorder = launch('recorder', args=['-o', bag, '-a', '--use-sim-time'])
    wait_subscribed(recorder, DEFAULT_TOPICS + ('/described',))
    late = test_node.create_publisher(String, '/appears_later', 10)  # after the recorder
    wait_subscribed(recorder, ('/appears_later',))
    # Subscribed on the recorder's side is not yet matched on this one's (a loaded machine).
    spin_until(test_node, lambda: latched.get_subscription_count() and
               late.get_subscription_count(), 15.0)
    for _ in range(5):
        late.publish(String(data='late'))
        spin_for(test_node, 0.1)
    spin_for(test_node, 1.0)
    assert recorder.interrupt() == 0 and sim.alive()
    info = metadata(bag)
    assert info['version'] == 9 and info['storage_identifier'] == 'mcap'
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    files = info['relative_file_paths']
    in_file = mcap_counts(os.path.join(bag, files[0]))  # the mcap library's own reader
    assert len(files) == 1 and in_file == {t: n for t, n in counts.items() if n}
    seen = rosbags_read(bag)
    assert len(seen) == info['message_count'] == sum(counts.values())
    times = [t for _, t in seen]
    assert times == sorted(times)  # never backwards
    assert info['starting_time']['nanoseconds_since_epoch'] == times[0]
    assert info['duration']['nanoseconds'] == times[-1] - times[0]
    assert counts['/clock'] > 500 and counts['/robot_state'] > 50
    assert counts['/described'] == 1 and counts['/appears_later'] == 5
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in info['topics_with_message_count']}
    assert qos['/described'][0]['durability'] == 'transient_local'
    assert qos['/odom'][0]['durability'] == 'volatile'
    assert qos['/odom'][0]['reliability'] == 'reliable'
    # Stamped with sim time: the receive times lie on the simulator's /clock timeline.
    # (A backlog queued at start-up is received, and stamped, up to tens of ms late.)
    lags = [t - (m.clock.sec * 10**9 + m.clock.nanosec)
            for _, t, m in bags.read_messages(bag, ['/clock'])]
    assert min(lags) >= 0  # a /clock is never stamped before the time it carries
    assert statistics.median(lags) < 5e6 and max(lags) < 0.5e9
    # The plots of this bag: every figure the run has data for, each a full-size image.
    written, skipped = plots.render(plots.load_run(bag), tmp_path / 'figures')
    assert sorted(p.name for p in written) == ['energy.png', 'path.png', 'wheels.png']
    assert len(skipped) == 3  # no cmd_vel, no motors, no slip
    for png in written:
        image = matplotlib.image.imread(png)
        assert image.shape[:2] == (500, 800) and image[..., :3].std() > 0.05


def test_sigint_mid_stream_loses_nothing_received(launch, test_node, tmp_path):
    """1 kHz /clock and 100 Hz odometry: the bag holds an unbroken prefix of what was sent."""
    clock_pub = test_node.create_publisher(Clock, '/clock', 100)
    odom_pub = test_node.create_publisher(Odometry, '/odom', 100)
    bag = str(tmp_path / 'cut')
    recorder = launch('recorder', args=['-o', bag, '/clock', '/odom'])
    wait_subscribed(recorder, ('/clock', '/odom'))
    spin_until(test_node, lambda: clock_pub.get_subscription_count() > 0, 10.0)
    start, k = time.monotonic(), 0
    signalled_at = None
    while k < 4000:
        clock_pub.publish(Clock(clock=stamp_of(k)))
        if k % 10 == 0:
            odom_pub.publish(Odometry(header=Header(stamp=stamp_of(k))))
        k += 1
        if k == 2500:
            recorder.proc.send_signal(2)  # SIGINT while messages keep coming
            signalled_at = k
        time.sleep(max(0.0, start + k * 1e-3 - time.monotonic()))
    assert recorder.interrupt() == 0
    closed = re.search(r'closed .*: (\d+) messages', recorder.output())
    assert closed, recorder.output()
    received = int(closed.group(1))
    sent = {'/clock': [], '/odom': []}
    for topic, _, msg in bags.read_messages(bag):
        stamp = msg.clock if topic == '/clock' else msg.header.stamp
        sent[topic].append(stamp.sec * 1000 + stamp.nanosec // 1_000_000)
    assert sum(len(v) for v in sent.values()) == received
    clock_ms = sent['/clock']
    assert clock_ms == list(range(clock_ms[0], clock_ms[0] + len(clock_ms)))  # no gap
    assert clock_ms[0] == 0 and clock_ms[-1] >= signalled_at - 200  # all but the last 0.2 s
    assert sent['/odom'] == list(range(0, sent['/odom'][-1] + 1, 10))
    assert all(ms <= clock_ms[-1] + 10 for ms in sent['/odom'])


def stamp_of(k):
    """The Time of millisecond ``k``."""
    return Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_split_by_duration_gives_files_that_open_alone(launch, test_node, tmp_path, storage):
    sim = launch('simulator', '--params-file', ROBOT)
    bag = str(tmp_path / 'split')
    recorder = launch('recorder', args=['-o', bag, '-s', storage, '-d', '0.5',
                                        '--use-sim-time', '/clock', '/odom'])
    wait_subscribed(recorder, ('/clock', '/odom'))
    spin_for(test_node, 2.0)
    recorder.proc.terminate()  # SIGTERM closes the bag as SIGINT does
    assert recorder.proc.wait(15) == 0 and sim.alive()
    info = metadata(bag)
    files = info['relative_file_paths']
    assert len(files) >= 3 and [f['path'] for f in info['files']] == files
    assert sorted(os.listdir(bag)) == sorted(files + ['metadata.yaml'])  # no part left over
    total = {}
    for name, entry in zip(files, info['files']):
        if storage == 'mcap':
            per_file = mcap_counts(os.path.join(bag, name))
        else:
            per_file = sqlite_counts(os.path.join(bag, name))
        assert sum(per_file.values()) == entry['message_count']
        assert entry['duration']['nanoseconds'] < 0.5e9
        for topic, count in per_file.items():
            total[topic] = total.get(topic, 0) + count
    counts = {t['topic_metadata']['name']: t['message_count']
              for t in info['topics_with_message_count']}
    assert total == counts and len(rosbags_read(bag)) == info['message_count']


def sqlite_counts(db3):
    """Messages per topic in one .db3 file, read with sqlite3 alone."""
    with sqlite3.connect(db3) as db:
        rows = db.execute('SELECT topics.name, COUNT(*) FROM messages JOIN topics '
                          'ON messages.topic_id = topics.id GROUP BY topics.name').fetchall()
    return dict(rows)


def test_existing_or_unwritable_output_is_refused_in_one_line(launch, tmp_path):
    existing = tmp_path / 'kept'
    existing.mkdir()
    (existing / 'precious.txt').write_text('not a bag')
    refused = launch('recorder', args=['-o', str(existing), '-a'])
    assert refused.proc.wait(15) == 2
    assert os.listdir(existing) == ['precious.txt']
    assert 'exists already' in refused.output() and 'Traceback' not in refused.output()
    blocked = tmp_path / 'a_file'
    blocked.write_text('')
    unwritable = launch('recorder', args=['-o', str(blocked / 'bag'), '-a'])
    assert unwritable.proc.wait(15) == 2
    assert 'cannot create the bag directory' in unwritable.output()
    assert len(unwritable.output().strip().splitlines()) == 1


def test_recording_every_default_topic_keeps_the_simulator_real_time(launch, test_node,
                                                                    tmp_path):
    diagnostics = Latest()
    test_node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics, 10)
    sim = launch('simulator', '--params-file', ROBOT)
    recorder = launch('recorder', args=['-o', str(tmp_path / 'rt'), '-a', '--use-sim-time'])
    wait_subscribed(recorder, DEFAULT_TOPICS)
    first = len(diagnostics.messages)
    spin_until(test_node, lambda: len(diagnostics.messages) >= first + 6, 20.0)
    assert recorder.interrupt() == 0 and sim.alive()
    factors = [float(v.value) for array in diagnostics.messages[first + 1:]
               for v in array.status[0].values if v.key == 'real_time_factor']
    assert statistics.median(factors) >= 0.999 and min(factors) > 0.99, factors
