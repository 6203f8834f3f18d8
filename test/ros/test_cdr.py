# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
The pre-serialised CDR encoders against rclpy's own serialisation, for every kind.

Each message is built the old way (rclpy objects, as the simulator node builds them from a
driven :class:`Simulation`) and by its encoder. The encoder's bytes must (1) equal, at every
byte CDR defines, what ``rclpy.serialization.serialize_message`` gives, (2) be zero in the
alignment padding (rclpy leaves padding and the slack after its size estimate uninitialised,
so those bytes are not compared), and (3) deserialise to a message equal field for field, with
floats compared bit for bit (NaN, -0.0). Which bytes CDR defines comes from an independent
generic writer over rosidl's type description (:class:`ReferenceCdr`), not from the encoders.
"""

from __future__ import annotations

import dataclasses
import glob
import math
import os
import struct
from typing import Any

from builtin_interfaces.msg import Time
from geometry_msgs.msg import TransformStamped, Twist, TwistStamped, Vector3
from mr_dynamics_msgs.msg import WheelCommand
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from rosidl_parser.definition import AbstractString, Array, BasicType, NamespacedType
from std_msgs.msg import Header
from tf2_msgs.msg import TFMessage

from mr_dynamics import config, models, snapshot
from mr_dynamics.ros import cdr
from mr_dynamics.ros import conversions as conv
from mr_dynamics.simulation import Simulation

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ROBOT_FILES = sorted(glob.glob(os.path.join(ROOT, 'config', 'robots', '*.yaml')))
POSE_DIAGONAL = (0.001, 0.002, 1e6, 1e6, 1e6, 0.03)
TWIST_DIAGONAL = (0.004, 0.005, 1e6, 1e6, 1e6, 0.06)
MAX_TIME_NS = (2 ** 31 - 1) * 1_000_000_000 + 999_999_999
STRUCT_CODES = {'double': 'd', 'float': 'f', 'int8': 'b', 'uint8': 'B', 'int16': 'h',
                'uint16': 'H', 'int32': 'i', 'uint32': 'I', 'int64': 'q', 'uint64': 'Q',
                'boolean': '?', 'octet': 'B'}


class ReferenceCdr:
    """A slow generic XCDR1 writer of any rclpy message: its bytes, and which ones are data."""

    def __init__(self) -> None:
        self.body = bytearray()
        self.data_offsets: list[int] = []

    def _data(self, data: bytes) -> None:
        self.data_offsets += range(len(self.body), len(self.body) + len(data))
        self.body += data

    def primitive(self, code: str, value: Any) -> None:
        size = struct.calcsize(code)
        self.body += bytes(-len(self.body) % size)
        self._data(struct.pack('<' + code, value))

    def field(self, kind: Any, value: Any) -> None:
        if isinstance(kind, BasicType):
            self.primitive(STRUCT_CODES[kind.typename], value)
        elif isinstance(kind, AbstractString):
            text = value.encode('utf-8') + b'\0'
            self.primitive('I', len(text))
            self._data(text)
        elif isinstance(kind, NamespacedType):
            self.message(value)
        else:  # a fixed array, or a sequence with its count first
            if not isinstance(kind, Array):
                self.primitive('I', len(value))
            for item in value:
                self.field(kind.value_type, item)

    def message(self, msg: Any) -> None:
        for name, kind in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
            self.field(kind, getattr(msg, name))


def reference_cdr(msg: Any) -> tuple[bytes, list[int]]:
    """Return the CDR of ``msg`` with zero padding, and the offsets of its data bytes."""
    writer = ReferenceCdr()
    writer.message(msg)
    return b'\x00\x01\x00\x00' + bytes(writer.body), [0, 1, 2, 3] + [
        4 + i for i in writer.data_offsets]


def assert_fields_equal(got: Any, want: Any, path: str = 'msg') -> None:
    """Equal field for field; floats bit for bit (so NaN equals NaN, -0.0 differs from 0.0)."""
    if hasattr(want, 'get_fields_and_field_types'):
        assert type(got) is type(want), path
        for name in want.get_fields_and_field_types():
            assert_fields_equal(getattr(got, name), getattr(want, name), f'{path}.{name}')
    elif isinstance(want, float):
        assert struct.pack('<d', got) == struct.pack('<d', want), f'{path}: {got!r} != {want!r}'
    elif isinstance(want, (str, int)):
        assert got == want and type(got) is type(want), f'{path}: {got!r} != {want!r}'
    else:
        assert len(got) == len(want), f'{path}: {len(got)} items, not {len(want)}'
        for i, (a, b) in enumerate(zip(got, want)):
            assert_fields_equal(a, b, f'{path}[{i}]')


def assert_same_cdr(msg: Any, data: bytes) -> None:
    """Assert ``data`` is rclpy's CDR of ``msg`` at every data byte, and decodes to it."""
    assert isinstance(data, bytes)
    expected, data_offsets = reference_cdr(msg)
    rclpy_bytes = serialize_message(msg)
    assert len(rclpy_bytes) >= len(data) == len(expected)
    differing = [i for i in data_offsets if rclpy_bytes[i] != data[i]]
    assert not differing, f'{type(msg).__name__}: data bytes at {differing} differ from rclpy'
    assert data == expected, f'{type(msg).__name__}: padding not zero'
    assert_fields_equal(deserialize_message(data, type(msg)), msg)


def command_for(model: models.Model[Any]) -> np.ndarray:
    """Return a third of each input's limit (0.3 where unbounded), turning as well as driving."""
    _, high = model.input_limits()
    u = np.where(np.isfinite(high), high / 3.0, 0.3)
    u[-1] *= 0.5
    return u


def driven(path: str, steps: int = 400) -> Simulation:
    """Drive the robot of ``path`` for ``steps`` 1 ms steps under :func:`command_for`."""
    model, joints = config.load_robot(path)
    sim = Simulation(model, joints, 1e-3, command_timeout=10.0, odometry_every=10)
    sim.hold(command_for(model))
    for _ in range(steps):
        assert sim.step(), sim.fault
    return sim


def robot_files_of(kind: str) -> list[str]:
    return [path for path in ROBOT_FILES if config.load_robot(path)[0].kind == kind]


def simulator_outputs(sim: Simulation, odom_frame: str, base_frame: str,
                      world_frame: str) -> list[tuple[Any, bytes]]:
    """Return (message built as the simulator node builds it, encoder's bytes) per output."""
    model, u, t = sim.model, sim.applied_input(), sim.time_ns
    stamp = conv.stamp(t)
    vx, vy, wz = sim.odometry_twist
    pose = sim.odometry_pose3d()
    twist = (vx, vy, 0.0), (0.0, 0.0, wz)
    odom = conv.fill_odometry(conv.odometry_message(odom_frame, base_frame, POSE_DIAGONAL,
                                                    TWIST_DIAGONAL), stamp, *pose, *twist)
    truth_pose, truth_twist = model.pose3d(sim.x), model.body_twist3d(sim.x, u)
    truth = conv.fill_odometry(conv.odometry_message(world_frame, base_frame, [0.0] * 6,
                                                     [0.0] * 6), stamp, *truth_pose, *truth_twist)
    efforts = snapshot.wheel_efforts(sim, u)
    snap = snapshot.take(sim)
    names = sim.command_names()
    mode = WheelCommand.VOLTAGE if model.actuator_kind == 'dc_motor' else WheelCommand.EFFORT
    odom_encoder = cdr.OdometryEncoder(odom_frame, base_frame,
                                       conv.diagonal_covariance(POSE_DIAGONAL),
                                       conv.diagonal_covariance(TWIST_DIAGONAL))
    state_encoder = cdr.RobotStateEncoder(world_frame, base_frame, model.kind, sim.joint_names,
                                          model.state_names)
    return [
        (Clock(clock=stamp), cdr.ClockEncoder().encode(t)),
        (odom, odom_encoder.encode(t, *pose, *twist)),
        (TFMessage(transforms=[conv.transform_from_odometry(odom)]),
         cdr.TFMessageEncoder([(odom_frame, base_frame)]).encode(t, [pose])),
        (conv.joint_state(stamp, sim.joint_names, sim.joint_positions, sim.joint_velocities,
                          efforts),
         cdr.JointStateEncoder(sim.joint_names).encode(t, sim.joint_positions,
                                                       sim.joint_velocities, efforts)),
        (conv.robot_state(snap, world_frame, base_frame), state_encoder.encode(snap)),
        (truth, cdr.OdometryEncoder(world_frame, base_frame).encode(t, *truth_pose,
                                                                    *truth_twist)),
        (WheelCommand(header=Header(stamp=stamp), mode=mode, joint_names=list(names),
                      values=sim.command.tolist()),
         cdr.WheelCommandEncoder(mode, names).encode(t, sim.command.tolist())),
    ]


@pytest.fixture(scope='module')
def diff_drive() -> Simulation:
    return driven(os.path.join(ROOT, 'config', 'robots', 'diff_drive.yaml'))


# --- every kind ---------------------------------------------------------------------------
def test_every_kind_has_a_robot_file():
    assert {config.load_robot(path)[0].kind for path in ROBOT_FILES} == set(models.KINDS)


@pytest.mark.parametrize('kind', models.KINDS)
def test_encoders_give_rclpy_cdr_for_every_kind(kind):
    for path in robot_files_of(kind):
        sim = driven(path)
        snap = snapshot.take(sim)
        moving = max(abs(v) for v in (*snap.linear_velocity, *snap.angular_velocity))
        assert moving > 1e-3, path  # the command really drove it
        for msg, data in simulator_outputs(sim, 'robot1/odom', 'robot1/base_link', 'world'):
            assert_same_cdr(msg, data)


# --- strings, arrays and values at the edges ----------------------------------------------
@pytest.mark.parametrize('frame_length', range(1, 10))
def test_frame_ids_of_every_alignment(diff_drive, frame_length):
    frame = 'abcdefghi'[:frame_length]
    for child_length in range(1, 10):
        child = 'robot1/base_link'[:child_length]
        for msg, data in simulator_outputs(diff_drive, frame, child, frame + 'w'):
            assert_same_cdr(msg, data)


def test_non_ascii_and_empty_frames_are_utf8(diff_drive):
    for msg, data in simulator_outputs(diff_drive, 'rob\u00f6t/odom', '', '\u4e16\u754c'):
        assert_same_cdr(msg, data)


def test_joint_names_of_every_length_and_empty_arrays():
    names = ['abcdefghi'[:n] for n in range(10)]
    encoder = cdr.JointStateEncoder(names, frame_id='x')
    values = [float(i) for i in range(len(names))]
    for position, velocity, effort in ((values, values, values), ([], [], []),
                                       (values, [], values), ([], values, [])):
        msg = conv.joint_state(conv.stamp(7), names, position, velocity, effort)
        msg.header.frame_id = 'x'
        assert_same_cdr(msg, encoder.encode(7, position, velocity, effort))
    assert_same_cdr(conv.joint_state(conv.stamp(0), [], [], [], []),
                    cdr.JointStateEncoder([]).encode(0, [], [], []))


def test_robot_state_with_every_array_empty(diff_drive):
    snap = dataclasses.replace(
        snapshot.take(diff_drive), joint_names=(), wheel_position=[], wheel_velocity=[],
        wheel_effort=[], motor_voltage=[], motor_current=[], slip_ratio=[], slip_angle=[],
        contact_force=[], state_names=(), state=[])
    encoder = cdr.RobotStateEncoder('w', 'b', snap.kind, (), ())
    assert_same_cdr(conv.robot_state(snap, 'w', 'b'), encoder.encode(snap))


def test_robot_state_of_a_non_finite_state_has_nan_and_no_slip():
    sim = driven(robot_files_of('diff_drive_slip')[0], steps=50)
    assert snapshot.take(sim).slip_ratio
    sim.x = np.full(len(sim.model.state_names), math.nan)
    snap = snapshot.take(sim)
    assert math.isnan(snap.kinetic_energy) and not snap.slip_ratio and not snap.contact_force
    encoder = cdr.RobotStateEncoder('world', 'base', snap.kind, snap.joint_names,
                                    snap.state_names)
    assert_same_cdr(conv.robot_state(snap, 'world', 'base'), encoder.encode(snap))


@pytest.mark.parametrize('time_ns', [0, 1, 999_999_999, 1_000_000_000, MAX_TIME_NS, -1,
                                     -2 ** 31 * 1_000_000_000])
def test_special_values_and_times(time_ns):
    special = (math.nan, -0.0, math.inf)
    position, quaternion = (-0.0, math.nan, -math.inf), (0.0, -0.0, 1e-308, 5e-324)
    odom = conv.fill_odometry(conv.odometry_message('o', 'b', special * 2, [-0.0] * 6),
                              conv.stamp(time_ns), position, quaternion, special, special[::-1])
    encoder = cdr.OdometryEncoder('o', 'b', conv.diagonal_covariance(special * 2),
                                  conv.diagonal_covariance([-0.0] * 6))
    assert_same_cdr(odom, encoder.encode(time_ns, position, quaternion, special, special[::-1]))
    assert_same_cdr(Clock(clock=conv.stamp(time_ns)), cdr.ClockEncoder().encode(time_ns))
    joints = conv.joint_state(conv.stamp(time_ns), ['j'], [math.nan], [-0.0], [math.inf])
    assert_same_cdr(joints, cdr.JointStateEncoder(['j']).encode(time_ns, [math.nan], [-0.0],
                                                                [math.inf]))


def test_two_transforms_in_one_tf_message():
    frames = [('world', 'robot1/odom'), ('robot1/odom', 'robot1/base_link')]
    poses = [((1.0, 2.0, 0.0), (0.0, 0.0, 0.6, 0.8)), ((-0.0, 3.5, 0.0), (0.0, 0.0, 0.0, 1.0))]
    transforms = []
    for (parent, child), ((x, y, z), (qx, qy, qz, qw)) in zip(frames, poses):
        tf = TransformStamped()
        tf.header.stamp, tf.header.frame_id, tf.child_frame_id = Time(sec=3, nanosec=5), \
            parent, child
        t, r = tf.transform.translation, tf.transform.rotation
        t.x, t.y, t.z, r.x, r.y, r.z, r.w = x, y, z, qx, qy, qz, qw
        transforms.append(tf)
    data = cdr.TFMessageEncoder(frames).encode(3_000_000_005, poses)
    assert_same_cdr(TFMessage(transforms=transforms), data)


# --- bad input ----------------------------------------------------------------------------
@pytest.mark.parametrize('call, field', [
    (lambda: cdr.OdometryEncoder('o', 'b').encode(0, (1.0, 2.0), (0, 0, 0, 1, 0), (0,) * 3,
                                                  (0,) * 3), 'position'),
    (lambda: cdr.OdometryEncoder('o', 'b').encode(0, (0,) * 3, (0,) * 4, (0, 'x', 0),
                                                  (0,) * 3), 'linear'),
    (lambda: cdr.OdometryEncoder('o', 'b').encode(1.5, (0,) * 3, (0,) * 4, (0,) * 3,
                                                  (0,) * 3), 'time_ns = 1.5'),
    (lambda: cdr.ClockEncoder().encode(MAX_TIME_NS + 1), 'time_ns = 2147483648000000000'),
    (lambda: cdr.OdometryEncoder('o\0', 'b'), 'frame_id'),
    (lambda: cdr.OdometryEncoder('o', 7), 'child_frame_id = 7'),
    (lambda: cdr.OdometryEncoder('o', 'b', [0.0] * 6), 'pose_covariance'),
    (lambda: cdr.JointStateEncoder(['a']).encode(0, [0.0], ['v'], [0.0]), 'velocity'),
    (lambda: cdr.JointStateEncoder(['a', None]), r'names\[1\] = None'),
    (lambda: cdr.TFMessageEncoder([('a', 'b')]).encode(0, []), 'poses = '),
    (lambda: cdr.TFMessageEncoder([('a', 'b')]).encode(0, [((0, 0, 0), (0, 0, 1))]),
     r'poses\[0\] rotation'),
    (lambda: cdr.TFMessageEncoder([('a',)]), r'frames\[0\]'),
    (lambda: cdr.WheelCommandEncoder(0, ['a', 'b']).encode(0, [1.0]), 'values = .*need 2'),
    (lambda: cdr.WheelCommandEncoder(0, ['a']).encode(0, ['x']), 'values = '),
    (lambda: cdr.WheelCommandEncoder(256, ['a']), 'mode = 256'),
])
def test_bad_input_is_refused_naming_the_field(call, field):
    with pytest.raises(ValueError, match=field):
        call()


def test_robot_state_refuses_another_robots_snapshot_naming_the_field(diff_drive):
    snap = snapshot.take(diff_drive)
    encoder = cdr.RobotStateEncoder('w', 'b', snap.kind, snap.joint_names, snap.state_names)
    with pytest.raises(ValueError, match='snapshot kind = .car_like.'):
        encoder.encode(dataclasses.replace(snap, kind='car_like'))
    with pytest.raises(ValueError, match='snapshot joint_names'):
        encoder.encode(dataclasses.replace(snap, joint_names=('l', 'r')))
    with pytest.raises(ValueError, match='step = -1'):
        encoder.encode(dataclasses.replace(snap, step=-1))
    with pytest.raises(ValueError, match=r'contact_force\[1\]'):
        encoder.encode(dataclasses.replace(snap, contact_force=[(0, 0, 0), (0, 0)]))


# --- on a real topic ----------------------------------------------------------------------
def test_published_bytes_arrive_as_the_message(in_process, diff_drive):
    ros = in_process()
    outputs = simulator_outputs(diff_drive, 'robot1/odom', 'robot1/base_link', 'world')
    received: dict[int, Any] = {}
    publishers = []
    for i, (msg, _) in enumerate(outputs):
        topic = f'/cdr_test/topic{i}'
        publishers.append(ros.client.create_publisher(type(msg), topic, 10))
        ros.client.create_subscription(type(msg), topic,
                                       lambda m, i=i: received.setdefault(i, m), 10)

    def all_received() -> bool:
        for i, (publisher, (_, data)) in enumerate(zip(publishers, outputs)):
            if i not in received and publisher.get_subscription_count():
                publisher.publish(data)
        return len(received) == len(outputs)
    ros.spin_until(all_received)
    for i, (msg, _) in enumerate(outputs):
        assert_fields_equal(received[i], msg)


# --- decoding cmd_vel ----------------------------------------------------------------------
@pytest.mark.parametrize('frame_id', ['', 'b', 'base', 'base_lin', 'robot12/base_link'])
def test_the_twist_decoder_reads_what_rclpy_serialises(frame_id):
    values = (0.5, -1e-300, math.inf, -0.0, 2.5e7, math.nan)
    twist = Twist(linear=Vector3(x=values[0], y=values[1], z=values[2]),
                  angular=Vector3(x=values[3], y=values[4], z=values[5]))
    stamped = TwistStamped(twist=twist)
    stamped.header.frame_id = frame_id
    stamped.header.stamp = Time(sec=12, nanosec=345)
    for message, decoder in ((twist, cdr.TwistDecoder(False)),
                             (stamped, cdr.TwistDecoder(True))):
        decoded = decoder.decode(serialize_message(message))
        assert [struct.pack('<d', v) for v in decoded] == \
            [struct.pack('<d', v) for v in values]  # bit for bit: -0.0, NaN


def test_the_twist_decoder_reads_big_endian_and_refuses_short_or_foreign_data():
    big = b'\x00\x00\x00\x00' + struct.pack('>6d', 1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    assert cdr.TwistDecoder(False).decode(big) == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    data = serialize_message(Twist())
    with pytest.raises(ValueError, match=r'^51 bytes are too short for geometry_msgs/msg/Twist'):
        cdr.TwistDecoder(False).decode(data[:51])
    with pytest.raises(ValueError, match='too short for geometry_msgs/msg/TwistStamped'):
        cdr.TwistDecoder(True).decode(data[:10])
    with pytest.raises(ValueError, match=r'encapsulation 0003'):
        cdr.TwistDecoder(False).decode(b'\x00\x03' + data[2:])
    with pytest.raises(ValueError, match='encapsulation missing'):
        cdr.TwistDecoder(True).decode(b'')


def test_clock_time_is_read_from_rclpys_and_our_bytes_in_either_byte_order():
    for time_ns in (0, 1, 999_999_999, 1_000_000_000, 1_797_339_978_390_793_317):
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(time_ns, 10**9)
        assert cdr.clock_time_ns(serialize_message(message)) == time_ns
        assert cdr.clock_time_ns(cdr.ClockEncoder().encode(time_ns)) == time_ns
    assert cdr.clock_time_ns(b'\x00\x00\x00\x00' + struct.pack('>iI', 7, 5)) == 7_000_000_005
    for bad in (b'', b'\x00\x01\x00\x00\x01', b'\x00\x03\x00\x00' + bytes(8)):
        with pytest.raises(ValueError, match=f'^{len(bad)} bytes are not XCDR1 rosgraph'):
            cdr.clock_time_ns(bad)
