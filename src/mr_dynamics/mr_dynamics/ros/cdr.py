# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
Pre-serialised CDR of the simulator's hot messages, for ``publisher.publish(bytes)``.

An rclpy publisher sends ``bytes`` as they are (``publish_raw``): no message object is built
and none is serialised. Each encoder is made once per publisher with the fields that never
change (frame ids, joint names, covariance) already encoded, and packs the changing numbers
with one precompiled :class:`struct.Struct` call. Numbers may come as lists, tuples or numpy
arrays; lists and tuples are several times faster (``array.tolist()`` first).

The bytes are XCDR1 little-endian, as rmw_fastrtps writes them: the encapsulation header
``00 01 00 00``, then each primitive aligned to its own size counted from the end of that
header (8 for float64 and uint64), strings as a uint32 length (NUL included), the UTF-8 text
and a NUL, sequences as a uint32 count then their elements (an empty sequence adds no
alignment). Padding is zero; rclpy's own ``serialize_message`` leaves it, and the slack after
its size estimate, uninitialised.
"""

from __future__ import annotations

import numbers
import operator
import struct
from typing import Any, Callable, Iterable, Sequence

from ..snapshot import RobotSnapshot

NS_PER_S = 1_000_000_000
ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR little-endian, no options
#: builtin_interfaces/Time range: int32 seconds, nanoseconds in [0, 1e9).
TIME_NS_RANGE = (-2 ** 31 * NS_PER_S, 2 ** 31 * NS_PER_S - 1)
UINT64_RANGE = (0, 2 ** 64 - 1)
ZERO_COVARIANCE = (0.0,) * 36
_UINT32 = struct.Struct('<I')

Vector = Sequence[float]
Pack = Callable[..., bytes]
Transform = tuple[Vector, Vector]  # (translation [m], rotation quaternion (x, y, z, w))


class _Layout:
    """
    One message's CDR as a struct format, built field by field in message order.

    Runs of constant bytes (the encapsulation header, strings, fixed arrays, padding between
    them) become one ``s`` field each, returned in order by :meth:`finish`; changing numbers
    become ``i``/``I``/``Q``/``d`` fields.
    """

    def __init__(self) -> None:
        self.format = '<'
        self.constants: list[bytes] = []
        self.size = 0  # bytes after the encapsulation header, where CDR alignment counts from
        self._run = bytearray(ENCAPSULATION)

    def _pad(self, alignment: int) -> None:
        padding = -self.size % alignment
        self.size += padding
        if self._run:
            self._run += bytes(padding)
        elif padding:
            self.format += f'{padding}x'

    def _flush(self) -> None:
        if self._run:
            self.format += f'{len(self._run)}s'
            self.constants.append(bytes(self._run))
            self._run = bytearray()

    def constant(self, data: bytes, alignment: int) -> None:
        """Append bytes that never change, the first aligned to ``alignment``."""
        self._pad(alignment)
        self._run += data
        self.size += len(data)

    def string(self, text: str, field: str) -> None:
        """Append a constant string."""
        data = _utf8(text, field)
        self.constant(_UINT32.pack(len(data) + 1) + data + b'\0', 4)

    def strings(self, texts: Sequence[str], field: str) -> None:
        """Append a constant sequence of strings."""
        self.constant(_UINT32.pack(len(texts)), 4)
        for i, text in enumerate(texts):
            self.string(text, f'{field}[{i}]')

    def doubles(self, values: Sequence[float], count: int, field: str) -> None:
        """Append a constant fixed-size float64 array of ``count`` values."""
        problem = _vector_problem(field, values, count)
        if problem:
            raise ValueError(problem)
        self.constant(struct.pack(f'<{count}d', *values), 8)

    def values(self, code: str, count: int = 1) -> None:
        """Append ``count`` changing primitives of struct type ``code`` ('i', 'I', 'Q', 'd')."""
        if count == 0:  # an empty sequence's elements: no bytes, no alignment
            return
        size = struct.calcsize(code)
        self._pad(size)
        self._flush()
        self.format += f'{count}{code}'
        self.size += size * count

    def stamp(self) -> None:
        """Append a changing builtin_interfaces/Time (int32 sec, uint32 nanosec)."""
        self.values('i')
        self.values('I')

    def sequence(self, code: str, count: int) -> None:
        """Append a changing sequence of ``count`` primitives (its count is a uint32 value)."""
        self.values('I')
        self.values(code, count)

    def finish(self) -> tuple[Pack, tuple[bytes, ...]]:
        """Return the precompiled pack function and the constant runs, in order."""
        self._flush()
        return struct.Struct(self.format).pack, tuple(self.constants)


class ClockEncoder:
    """rosgraph_msgs/Clock."""

    def __init__(self) -> None:
        layout = _Layout()
        layout.stamp()
        self._pack, (self._head,) = layout.finish()

    def encode(self, time_ns: int) -> bytes:
        """CDR of the clock at ``time_ns`` [ns]."""
        try:
            sec, nanosec = divmod(time_ns, NS_PER_S)
            return self._pack(self._head, sec, nanosec)
        except (struct.error, TypeError, ValueError) as err:
            raise _error(err, [_time_problem(time_ns)]) from None


class OdometryEncoder:
    """nav_msgs/Odometry with fixed frames and covariance (row-major 6x6, 36 values each)."""

    def __init__(self, frame_id: str, child_frame_id: str,
                 pose_covariance: Vector = ZERO_COVARIANCE,
                 twist_covariance: Vector = ZERO_COVARIANCE) -> None:
        layout = _Layout()
        layout.stamp()
        layout.string(frame_id, 'frame_id')
        layout.string(child_frame_id, 'child_frame_id')
        layout.values('d', 7)
        layout.doubles(pose_covariance, 36, 'pose_covariance')
        layout.values('d', 6)
        layout.doubles(twist_covariance, 36, 'twist_covariance')
        self._pack, (self._head, self._frames, self._pose_covariance,
                     self._twist_covariance) = layout.finish()

    def encode(self, time_ns: int, position: Vector, quaternion: Vector, linear: Vector,
               angular: Vector) -> bytes:
        """
        CDR of the odometry at ``time_ns`` [ns].

        ``position`` [m] and ``quaternion`` (x, y, z, w) in frame_id; the twist ``linear``
        [m/s] and ``angular`` [rad/s] in child_frame_id.
        """
        try:
            sec, nanosec = divmod(time_ns, NS_PER_S)
            px, py, pz = position
            qx, qy, qz, qw = quaternion
            vx, vy, vz = linear
            wx, wy, wz = angular
            return self._pack(self._head, sec, nanosec, self._frames, px, py, pz,
                              qx, qy, qz, qw, self._pose_covariance, vx, vy, vz, wx, wy, wz,
                              self._twist_covariance)
        except (struct.error, TypeError, ValueError) as err:
            raise _error(err, [_time_problem(time_ns), _vector_problem('position', position, 3),
                               _vector_problem('quaternion', quaternion, 4),
                               _vector_problem('linear', linear, 3),
                               _vector_problem('angular', angular, 3)]) from None


class TFMessageEncoder:
    """tf2_msgs/TFMessage of fixed (parent frame, child frame) pairs, all with one stamp."""

    def __init__(self, frames: Sequence[tuple[str, str]]) -> None:
        layout = _Layout()
        layout.constant(_UINT32.pack(len(frames)), 4)
        for i, pair in enumerate(frames):
            if not (isinstance(pair, (tuple, list)) and len(pair) == 2):
                raise ValueError(f'frames[{i}] = {pair!r}: must be a (parent, child) pair')
            layout.stamp()
            layout.string(pair[0], f'frames[{i}] parent')
            layout.string(pair[1], f'frames[{i}] child')
            layout.values('d', 7)
        self._pack, (self._head, *self._frames) = layout.finish()

    def encode(self, time_ns: int, poses: Sequence[Transform]) -> bytes:
        """
        CDR of the transforms at ``time_ns`` [ns], one (translation, rotation) per pair.

        ``translation`` [m] and ``rotation`` (x, y, z, w) of each child in its parent.
        """
        try:
            sec, nanosec = divmod(time_ns, NS_PER_S)
            args: list[Any] = [self._head]
            for frames, (translation, rotation) in zip(self._frames, poses, strict=True):
                tx, ty, tz = translation
                qx, qy, qz, qw = rotation
                args += (sec, nanosec, frames, tx, ty, tz, qx, qy, qz, qw)
            return self._pack(*args)
        except (struct.error, TypeError, ValueError) as err:
            raise _error(err, [_time_problem(time_ns), *self._pose_problems(poses)]) from None

    def _pose_problems(self, poses: Sequence[Transform]) -> Iterable[str]:
        if not isinstance(poses, Sequence) or len(poses) != len(self._frames):
            yield (f'poses = {poses!r}: need {len(self._frames)} (translation, rotation) '
                   'pairs, one per frame pair')
            return
        for i, pose in enumerate(poses):
            if not (isinstance(pose, (tuple, list)) and len(pose) == 2):
                yield f'poses[{i}] = {pose!r}: must be a (translation, rotation) pair'
                continue
            yield _vector_problem(f'poses[{i}] translation', pose[0], 3)
            yield _vector_problem(f'poses[{i}] rotation', pose[1], 4)


class JointStateEncoder:
    """sensor_msgs/JointState of fixed joint names (and frame_id); arrays of any length."""

    def __init__(self, names: Sequence[str], frame_id: str = '') -> None:
        self.names = tuple(names)
        self.frame_id = frame_id
        self._layouts: dict[tuple[int, int, int], tuple[Pack, tuple[bytes, ...]]] = {}
        self._layout((len(self.names),) * 3)  # checks the strings now

    def _layout(self, lengths: tuple[int, int, int]) -> tuple[Pack, tuple[bytes, ...]]:
        layout = _Layout()
        layout.stamp()
        layout.string(self.frame_id, 'frame_id')
        layout.strings(self.names, 'names')
        for count in lengths:
            layout.sequence('d', count)
        self._layouts[lengths] = entry = layout.finish()
        return entry

    def encode(self, time_ns: int, position: Vector, velocity: Vector,
               effort: Vector) -> bytes:
        """CDR of joint ``position`` [rad], ``velocity`` [rad/s], ``effort`` [N·m] at time_ns."""
        try:
            key = (len(position), len(velocity), len(effort))
            pack, (head, names) = self._layouts.get(key) or self._layout(key)
            sec, nanosec = divmod(time_ns, NS_PER_S)
            return pack(head, sec, nanosec, names, key[0], *position, key[1], *velocity,
                        key[2], *effort)
        except (struct.error, TypeError, ValueError) as err:
            raise _error(err, [_time_problem(time_ns),
                               _vector_problem('position', position, None),
                               _vector_problem('velocity', velocity, None),
                               _vector_problem('effort', effort, None)]) from None


class WheelCommandEncoder:
    """mr_dynamics_msgs/WheelCommand of a fixed mode and joint names (empty frame_id)."""

    def __init__(self, mode: int, names: Sequence[str]) -> None:
        problem = _integer_problem('mode', mode, (0, 255))
        if problem:
            raise ValueError(problem)
        self.names = tuple(names)
        layout = _Layout()
        layout.stamp()
        layout.string('', 'frame_id')
        layout.constant(bytes([mode]), 1)
        layout.strings(self.names, 'joint_names')
        layout.sequence('d', len(self.names))
        self._pack, self._constants = layout.finish()

    def encode(self, time_ns: int, values: Vector) -> bytes:
        """CDR of one value per joint (efforts [N·m] or voltages [V]) stamped ``time_ns``."""
        try:
            if len(values) != len(self.names):
                raise ValueError('length')
            sec, nanosec = divmod(time_ns, NS_PER_S)
            head, *body = self._constants
            return self._pack(head, sec, nanosec, *body, len(values), *values)
        except (struct.error, TypeError, ValueError) as err:
            raise _error(err, [_time_problem(time_ns),
                               _vector_problem('values', values, len(self.names))]) from None


class RobotStateEncoder:
    """
    mr_dynamics_msgs/RobotState of :class:`~mr_dynamics.snapshot.RobotSnapshot` s.

    Frames, model kind, joint names and state names are fixed; a snapshot with others is
    refused. The per-wheel and per-state arrays may have any length.
    """

    def __init__(self, frame_id: str, child_frame_id: str, model_kind: str,
                 joint_names: Sequence[str], state_names: Sequence[str]) -> None:
        self.frame_id, self.child_frame_id = frame_id, child_frame_id
        self.model_kind = model_kind
        self.joint_names, self.state_names = tuple(joint_names), tuple(state_names)
        self._layouts: dict[tuple[int, ...], tuple[Pack, tuple[bytes, ...]]] = {}
        wheels = len(self.joint_names)
        self._layout((wheels,) * 8 + (len(self.state_names),))  # checks the strings now

    def _layout(self, lengths: tuple[int, ...]) -> tuple[Pack, tuple[bytes, ...]]:
        """Layout for the lengths of the 7 wheel arrays, contact_force and state."""
        layout = _Layout()
        layout.stamp()
        layout.string(self.frame_id, 'frame_id')
        layout.string(self.child_frame_id, 'child_frame_id')
        layout.string(self.model_kind, 'model_kind')
        layout.values('Q')
        layout.values('d', 19)  # pose (7), twist (6), accel (6)
        layout.strings(self.joint_names, 'joint_names')
        for count in lengths[:7]:
            layout.sequence('d', count)
        layout.sequence('d', 3 * lengths[7])  # Vector3 (x, y, z) elements
        layout.values('d', 2)  # kinetic_energy, dissipated_power
        layout.strings(self.state_names, 'state_names')
        layout.sequence('d', lengths[8])
        entry = layout.finish()
        self._layouts[lengths] = entry
        return entry

    def encode(self, snap: RobotSnapshot) -> bytes:
        """CDR of ``snap`` (stamp: its sim time)."""
        if (snap.kind != self.model_kind or snap.joint_names != self.joint_names
                or snap.state_names != self.state_names):
            raise ValueError(self._names_problem(snap))
        try:
            px, py, pz = snap.position
            qx, qy, qz, qw = snap.orientation
            vx, vy, vz = snap.linear_velocity
            wx, wy, wz = snap.angular_velocity
            ax, ay, az = snap.linear_acceleration
            bx, by, bz = snap.angular_acceleration
            forces = [c for fx, fy, fz in snap.contact_force for c in (fx, fy, fz)]
            wp, wv, we = snap.wheel_position, snap.wheel_velocity, snap.wheel_effort
            mv, mc, sr, sa = snap.motor_voltage, snap.motor_current, snap.slip_ratio, \
                snap.slip_angle
            state = snap.state
            key = (len(wp), len(wv), len(we), len(mv), len(mc), len(sr), len(sa),
                   len(snap.contact_force), len(state))
            pack, (head, frames, joints, states) = self._layouts.get(key) or self._layout(key)
            sec, nanosec = divmod(snap.time_ns, NS_PER_S)
            return pack(head, sec, nanosec, frames, snap.step, px, py, pz, qx, qy, qz, qw,
                        vx, vy, vz, wx, wy, wz, ax, ay, az, bx, by, bz, joints,
                        key[0], *wp, key[1], *wv, key[2], *we, key[3], *mv, key[4], *mc,
                        key[5], *sr, key[6], *sa, key[7], *forces,
                        snap.kinetic_energy, snap.dissipated_power, states, key[8], *state)
        except (struct.error, TypeError, ValueError) as err:
            raise _error(err, self._snapshot_problems(snap)) from None

    def _names_problem(self, snap: RobotSnapshot) -> str:
        for field, given, fixed in (('kind', snap.kind, self.model_kind),
                                    ('joint_names', snap.joint_names, self.joint_names),
                                    ('state_names', snap.state_names, self.state_names)):
            if given != fixed:
                return f'snapshot {field} = {given!r}: this encoder was made for {fixed!r}'
        return ''

    @staticmethod
    def _snapshot_problems(snap: RobotSnapshot) -> Iterable[str]:
        yield _time_problem(snap.time_ns)
        yield _integer_problem('step', snap.step, UINT64_RANGE)
        for field, size in (('position', 3), ('orientation', 4), ('linear_velocity', 3),
                            ('angular_velocity', 3), ('linear_acceleration', 3),
                            ('angular_acceleration', 3)):
            yield _vector_problem(field, getattr(snap, field), size)
        for field in ('wheel_position', 'wheel_velocity', 'wheel_effort', 'motor_voltage',
                      'motor_current', 'slip_ratio', 'slip_angle', 'state'):
            yield _vector_problem(field, getattr(snap, field), None)
        for i, force in enumerate(snap.contact_force):
            yield _vector_problem(f'contact_force[{i}]', force, 3)
        for field in ('kinetic_energy', 'dissipated_power'):
            value = getattr(snap, field)
            yield '' if _is_number(value) else f'{field} = {value!r}: must be a number'


def _utf8(text: str, field: str) -> bytes:
    if not isinstance(text, str) or '\0' in text:
        raise ValueError(f'{field} = {text!r}: must be a string without NUL characters')
    return text.encode('utf-8')


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real)


def _integer_problem(field: str, value: object, bounds: tuple[int, int]) -> str:
    try:
        number = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        return f'{field} = {value!r}: must be an integer'
    low, high = bounds
    return '' if low <= number <= high else f'{field} = {number}: outside [{low}, {high}]'


def _time_problem(time_ns: object) -> str:
    problem = _integer_problem('time_ns', time_ns, TIME_NS_RANGE)
    return problem and problem + ' [ns] (builtin_interfaces/Time has int32 seconds)'


def _vector_problem(field: str, value: object, size: int | None) -> str:
    """Say what is wrong with ``value`` as ``size`` numbers (any count if None); '' if nothing."""
    if not isinstance(value, Sequence) and not hasattr(value, '__array__'):
        return f'{field} = {value!r}: must be a sequence of numbers'
    values = list(value)  # type: ignore[call-overload]
    if size is not None and len(values) != size:
        return f'{field} = {value!r}: need {size} numbers, got {len(values)}'
    bad = [v for v in values if not _is_number(v)]
    return f'{field} = {value!r}: {bad[0]!r} is not a number' if bad else ''


def _error(err: Exception, problems: Iterable[str]) -> ValueError:
    """Return a ValueError naming the first bad input (else the packing error's text)."""
    return ValueError(next((p for p in problems if p), str(err)))


_CLOCK = {b'\x00\x01': struct.Struct('<iI'), b'\x00\x00': struct.Struct('>iI')}


def clock_time_ns(data: bytes) -> int:
    """Return the time [ns] a rosgraph_msgs/Clock in CDR carries; ValueError if malformed."""
    layout = _CLOCK.get(bytes(data[:2]))
    if layout is None or len(data) < len(ENCAPSULATION) + layout.size:
        raise ValueError(f'{len(data)} bytes are not XCDR1 rosgraph_msgs/Clock')
    sec, nanosec = layout.unpack_from(data, len(ENCAPSULATION))
    return sec * NS_PER_S + nanosec


class TwistDecoder:
    """
    The six numbers of a geometry_msgs/Twist or TwistStamped in CDR, without a message object.

    For subscriptions made with ``raw=True``: the values come straight from the bytes, some 20
    times faster than rclpy building the message (0.4 µs against 7.8 µs here; worth it where
    hundreds of robots take cmd_vel in one process). Either byte order of XCDR1 is read (the
    encapsulation header says which); data too short for the type is refused with its length.
    """

    _DOUBLES = {b'\x00\x01': struct.Struct('<6d'), b'\x00\x00': struct.Struct('>6d')}
    _UINT32 = {b'\x00\x01': _UINT32, b'\x00\x00': struct.Struct('>I')}

    def __init__(self, stamped: bool) -> None:
        """Decode TwistStamped if ``stamped``, else Twist."""
        self.stamped = stamped
        self.type_name = 'geometry_msgs/msg/TwistStamped' if stamped else \
            'geometry_msgs/msg/Twist'

    def decode(self, data: bytes) -> tuple[float, float, float, float, float, float]:
        """Return (linear x, y, z [m/s], angular x, y, z [rad/s]); ValueError if malformed."""
        kind = bytes(data[:2])
        doubles = self._DOUBLES.get(kind)
        if doubles is None:
            raise ValueError(f'{len(data)} bytes are not XCDR1 {self.type_name} (encapsulation '
                             f'{kind.hex() or "missing"})')
        offset = len(ENCAPSULATION)
        if self.stamped:  # stamp (8 bytes), frame_id (uint32 length, text), aligned to 8
            if len(data) < offset + 12:
                raise ValueError(f'{len(data)} bytes are too short for {self.type_name}')
            length = self._UINT32[kind].unpack_from(data, offset + 8)[0]
            offset += -(-(12 + length) // 8) * 8
        if len(data) < offset + doubles.size:
            raise ValueError(f'{len(data)} bytes are too short for {self.type_name} (the twist '
                             f'ends at byte {offset + doubles.size})')
        values: tuple[float, float, float, float, float, float] = doubles.unpack_from(
            data, offset)
        return values
