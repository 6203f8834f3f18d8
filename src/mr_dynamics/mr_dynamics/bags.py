# Copyright 2026 mr_dynamics developers
# SPDX-License-Identifier: Apache-2.0
"""
rosbag2 bags (mcap or sqlite3, metadata version 9) written and read with ``rosbags``, no ROS.

:class:`BagWriter` keeps the publishers' serialised CDR bytes, registers every message type with
its full definition (the project's own types included, so any reader decodes them without this
workspace) and splits by duration or size into storage files that each open on their own, all
listed in the one ``metadata.yaml`` that ``ros2 bag info`` reads. :func:`read_messages`
decodes a bag for plots and identification.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
import re
import shutil
from typing import Any, Iterable, Iterator, Literal, Sequence

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader, ReaderError, StoragePlugin, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.typesys import get_types_from_msg, get_typestore, Stores
from rosbags.typesys.store import Typestore
import yaml

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
BAG_VERSION: Literal[9] = 9  # rosbag2's metadata version for Jazzy
_BUILTIN = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
            'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring', 'time', 'duration'}


class BagError(ValueError):
    """A bag that cannot be written or read: the message names the path and the reason."""


def definition_dirs() -> list[Path]:
    """Directories that may hold ``<package>/msg/<Type>.msg`` (installed shares, then sources)."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    dirs = [Path(p) / 'share' for p in prefixes]
    dirs.append(Path(os.path.realpath(__file__)).parents[2])  # the workspace's src/
    return [d for d in dirs if d.is_dir()]


def _definition_file(msgtype: str, dirs: Sequence[Path]) -> Path | None:
    package, _, name = msgtype.split('/')
    for directory in dirs:
        candidate = directory / package / 'msg' / f'{name}.msg'
        if candidate.is_file():
            return candidate
    return None


def _nested_types(text: str, package: str) -> set[str]:
    """Return the message types a .msg definition's fields name, as ``pkg/msg/Name``."""
    nested = set()
    for line in text.splitlines():
        words = line.split('#', 1)[0].split()
        if len(words) < 2 or '=' in words[1] or '=' in words[0]:
            continue
        base = re.sub(r'(\[.*\]|<=\d+)$', '', words[0])
        if base.split('<=')[0] in _BUILTIN:
            continue
        if base == 'Header':
            nested.add('std_msgs/msg/Header')
        elif '/' in base:
            pkg, name = base.split('/')[0], base.split('/')[-1]
            nested.add(f'{pkg}/msg/{name}')
        else:
            nested.add(f'{package}/msg/{base}')
    return nested


def register(store: Typestore, msgtype: str, dirs: Sequence[Path] | None = None) -> None:
    """
    Make ``msgtype`` (``pkg/msg/Name``) known to ``store`` with its full definition.

    Types not in the store are read from their ``.msg`` files (and their nested types first).
    Raises BagError naming the type when no definition is found.
    """
    if msgtype in store.fielddefs:
        return
    dirs = definition_dirs() if dirs is None else dirs
    path = _definition_file(msgtype, dirs)
    if path is None:
        raise BagError(f'{msgtype}: no message definition found (searched '
                       f'{", ".join(str(d) for d in dirs)})')
    text = path.read_text(encoding='utf-8')
    for nested in sorted(_nested_types(text, msgtype.split('/')[0]) - {msgtype}):
        register(store, nested, dirs)
    store.register(get_types_from_msg(text, msgtype))


def typestore(msgtypes: Iterable[str] = ()) -> Typestore:
    """Return the ROS 2 Jazzy typestore plus ``msgtypes`` and this project's own messages."""
    store = get_typestore(Stores.ROS2_JAZZY)
    dirs = definition_dirs()
    for msgtype in ('mr_dynamics_msgs/msg/WheelCommand', 'mr_dynamics_msgs/msg/RobotState',
                    *msgtypes):
        register(store, msgtype, dirs)
    return store


@dataclasses.dataclass
class _Topic:
    name: str
    msgtype: str
    qos: list[Qos]
    count: int = 0


class BagWriter:
    """
    A rosbag2 bag being written: topics, messages, splits, and a metadata.yaml on close.

    Split ``k`` is written by its own ``rosbags`` Writer to a part directory and its storage
    file moved into the bag directory when it closes, so every file is complete on its own.
    ``max_duration_ns`` / ``max_bytes`` (0 = off) split by message time span or payload bytes.
    """

    def __init__(self, path: str | os.PathLike[str], storage: str = 'mcap',
                 max_duration_ns: int = 0, max_bytes: int = 0,
                 store: Typestore | None = None) -> None:
        """Create the bag directory; BagError (one line) if it exists or cannot be made."""
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f'storage = {storage!r}: must be one of {", ".join(STORAGES)}')
        if self.path.exists():
            raise BagError(f'{self.path}: exists already; choose another output directory '
                           '(a bag is never overwritten)')
        try:
            self.path.mkdir(parents=True)
        except OSError as err:
            raise BagError(f'{self.path}: cannot create the bag directory: '
                           f'{err.strerror}') from None
        self.storage = storage
        self.max_duration_ns, self.max_bytes = max_duration_ns, max_bytes
        self.store = store or typestore()
        self.topics: dict[str, _Topic] = {}
        self._files: list[dict[str, Any]] = []
        self._writer: Writer | None = None
        self._connections: dict[str, Any] = {}
        self._split_start_ns: int | None = None
        self._split_bytes = 0
        self._open_split()

    def add_topic(self, topic: str, msgtype: str, qos: Sequence[Qos]) -> None:
        """Declare a topic of ``msgtype`` with the QoS profiles its publishers offer."""
        if topic in self.topics:
            return
        register(self.store, msgtype)
        self.topics[topic] = _Topic(topic, msgtype, list(qos))
        self._connect(self.topics[topic])

    def write(self, topic: str, time_ns: int, data: bytes) -> None:
        """Write one message's serialised bytes, received at ``time_ns``."""
        if self._should_split(time_ns):
            self._close_split()
            self._open_split()
        if self._split_start_ns is None:
            self._split_start_ns = time_ns
        assert self._writer is not None
        self._writer.write(self._connections[topic], time_ns, data)
        self._split_bytes += len(data)
        self.topics[topic].count += 1

    def close(self) -> None:
        """Close the open split and write metadata.yaml; the bag is complete."""
        if self._writer is None:
            return
        self._close_split()
        self._write_metadata()

    # --- splits -----------------------------------------------------------------------------
    def _split_dir(self) -> Path:
        return self.path / f'.part_{self.path.name}_{len(self._files)}'

    def _open_split(self) -> None:
        self._writer = Writer(self._split_dir(), version=BAG_VERSION,
                              storage_plugin=STORAGES[self.storage])
        try:
            self._writer.open()
        except OSError as err:
            raise BagError(f'{self.path}: cannot write the bag: {err.strerror}') from None
        self._connections = {}
        self._split_start_ns, self._split_bytes = None, 0
        for topic in self.topics.values():
            self._connect(topic)

    def _connect(self, topic: _Topic) -> None:
        assert self._writer is not None
        self._connections[topic.name] = self._writer.add_connection(
            topic.name, topic.msgtype, typestore=self.store, offered_qos_profiles=topic.qos)

    def _should_split(self, time_ns: int) -> bool:
        if self._split_start_ns is None:
            return False
        return bool((self.max_duration_ns and time_ns - self._split_start_ns
                     >= self.max_duration_ns)
                    or (self.max_bytes and self._split_bytes >= self.max_bytes))

    def _close_split(self) -> None:
        """Close the split's writer and move its storage file into the bag directory."""
        writer, self._writer = self._writer, None
        assert writer is not None
        part = writer.path
        writer.close()
        info = yaml.safe_load((part / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
        name = f'{self.path.name}_{len(self._files)}.{self.storage.replace("sqlite3", "db3")}'
        (part / info['relative_file_paths'][0]).replace(self.path / name)
        shutil.rmtree(part)
        entry = dict(info['files'][0], path=name)
        entry['topics'] = {t['topic_metadata']['name']: t['message_count']
                           for t in info['topics_with_message_count']}
        self._files.append(entry)

    def _write_metadata(self) -> None:
        """One metadata.yaml for every split, in the layout rosbags' Writer itself uses."""
        files = [f for f in self._files if f['message_count']] or self._files[:1]
        if len(files) < len(self._files):  # a last split with no message: drop its file
            for entry in self._files:
                if entry not in files:
                    (self.path / entry['path']).unlink()
        starts = [f['starting_time']['nanoseconds_since_epoch'] for f in files]
        ends = [s + f['duration']['nanoseconds'] for s, f in zip(starts, files)]
        empty = not any(f['message_count'] for f in files)
        start = 0 if empty else min(starts)
        info = {
            'version': BAG_VERSION,
            'storage_identifier': self.storage,
            'relative_file_paths': [f['path'] for f in files],
            'duration': {'nanoseconds': 0 if empty else max(ends) - start},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': sum(t.count for t in self.topics.values()),
            'topics_with_message_count': [
                {'topic_metadata': {
                    'name': t.name, 'type': t.msgtype, 'serialization_format': 'cdr',
                    'offered_qos_profiles': _dump_qos(t.qos),
                    'type_description_hash': self.store.hash_rihs01(t.msgtype)},
                 'message_count': t.count} for t in self.topics.values()],
            'compression_format': '',
            'compression_mode': '',
            'files': [{k: f[k] for k in ('path', 'starting_time', 'duration', 'message_count')}
                      for f in files],
            'custom_data': None,
            'ros_distro': 'jazzy',
        }
        text = yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False)
        tmp = self.path / 'metadata.yaml.tmp'
        tmp.write_text(text, encoding='utf-8')
        tmp.replace(self.path / 'metadata.yaml')


def _dump_qos(profiles: Sequence[Qos]) -> list[dict[str, Any]]:
    """Return QoS profiles in metadata version 9's form (a list of mappings)."""
    return [dict(p) for p in dump_qos_v9(list(profiles))]


def topic_types(path: str | os.PathLike[str]) -> dict[str, str]:
    """Return the topics of a bag and their message types; BagError if it cannot be opened."""
    try:
        with Reader(Path(path)) as reader:
            return {c.topic: c.msgtype for c in reader.connections}
    except (OSError, ValueError, ReaderError) as err:
        raise BagError(f'{path}: cannot read the bag: {err}') from None


def read_messages(path: str | os.PathLike[str], topics: Iterable[str] | None = None,
                  store: Typestore | None = None) -> Iterator[tuple[str, int, Any]]:
    """
    Yield ``(topic, receive time [ns], message)`` from a bag, in time order.

    Messages are ``rosbags`` dataclasses with the ROS field names. Types not in the store are
    registered from the definitions stored in the bag. BagError names the path when the bag
    cannot be opened.
    """
    store = store or typestore()
    try:
        with Reader(Path(path)) as reader:
            wanted = [c for c in reader.connections if topics is None or c.topic in topics]
            for connection in wanted:
                if connection.msgtype not in store.fielddefs:
                    store.register(get_types_from_msg(connection.msgdef.data,
                                                      connection.msgtype))
            for connection, time_ns, data in reader.messages(connections=wanted):
                yield connection.topic, time_ns, store.deserialize_cdr(data, connection.msgtype)
    except (OSError, ValueError, ReaderError) as err:
        raise BagError(f'{path}: cannot read the bag: {err}') from None
