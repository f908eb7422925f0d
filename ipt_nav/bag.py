"""Reading and writing rosbag2 bags (sqlite3 or mcap) without ROS, through rosbags.

This is the only ipt_nav module that imports rosbags. Messages are the
rosbags (de)serialised dataclasses of the ROS 2 Jazzy type store; they have
the same field names as rclpy messages, so :mod:`ipt_nav.messages` converts
both.
"""

import mmap
import sqlite3
import struct
from contextlib import closing
from pathlib import Path
from typing import Dict, Iterator, NamedTuple, Optional, Sequence, Tuple, Union

import numpy as np
import yaml
try:
    from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
except ImportError as _exc:     # a robot that runs only the node: the other tools still start
    _NO_ROSBAGS = f'bags need rosbags ({_exc}): pip install rosbags==0.11.9'
else:
    _NO_ROSBAGS = ''

from ipt_nav.camera import Intrinsics
from ipt_nav.geometry import Pose2D
from ipt_nav.messages import (array_to_image_fields, header_stamp_ns,
                              intrinsics_to_camera_info_fields, ns_to_stamp_fields,
                              quaternion_from_yaw)
from ipt_nav.progress import one_line

IMAGE_TYPE = 'sensor_msgs/msg/Image'
COMPRESSED_IMAGE_TYPE = 'sensor_msgs/msg/CompressedImage'
CAMERA_INFO_TYPE = 'sensor_msgs/msg/CameraInfo'
ODOMETRY_TYPE = 'nav_msgs/msg/Odometry'
CLOCK_TYPE = 'rosgraph_msgs/msg/Clock'

STORAGES = ('mcap', 'sqlite3')
_STORAGE_SUFFIXES = ('.mcap', '.db3')

PathLike = Union[str, Path]


class BagError(Exception):
    """A bag cannot be read or written; the message is one line naming the problem."""


def typestore():
    """Return the ROS 2 Jazzy rosbags type store used for every bag.

    Raises:
        BagError: rosbags is not installed.
    """
    if _NO_ROSBAGS:
        raise BagError(_NO_ROSBAGS)
    return get_typestore(Stores.ROS2_JAZZY)


class BagWriter:
    """Write a rosbag2 bag of camera, odometry and clock messages.

    Use as a context manager; the bag is complete when the block exits
    normally. A message's log time is its header stamp (odometry may be given another).

    Args:
        path: bag directory to create (must not exist).
        storage: 'mcap' or 'sqlite3'.
        compress: zstd-compress the mcap chunks (mcap only).
    """

    def __init__(self, path: PathLike, storage: str = 'mcap', compress: bool = False):
        if storage not in STORAGES:
            raise BagError(f"unknown bag storage {storage!r}; use {' or '.join(STORAGES)}")
        if compress and storage != 'mcap':
            raise BagError('compress needs mcap storage')
        self.path = Path(path)
        if self.path.exists():
            raise BagError(f'{self.path} exists already; a bag is never overwritten')
        self.typestore = typestore()
        plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
        self._writer = Writer(self.path, version=Writer.VERSION_LATEST, storage_plugin=plugin)
        if compress:
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._connections: Dict[str, object] = {}

    def __enter__(self) -> 'BagWriter':
        """Create the bag directory and open the storage."""
        self._writer.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> bool:
        """Close the bag (abort it if the block raised)."""
        return self._writer.__exit__(exc_type, exc, tb)

    def set_custom_data(self, key: str, value: str) -> None:
        """Store ``key: value`` in the bag metadata's ``custom_data`` (strings)."""
        self._writer.set_custom_data(key, value)

    def time(self, stamp_ns: int):
        """Return a builtin_interfaces/Time of ``stamp_ns`` [ns].

        Raises:
            BagError: its seconds do not fit the message's int32.
        """
        sec, nanosec = ns_to_stamp_fields(stamp_ns)
        if not -2 ** 31 <= sec < 2 ** 31:
            raise BagError(f'stamp {int(stamp_ns)} ns is out of range: builtin_interfaces/Time '
                           'holds seconds as an int32 (up to January 2038)')
        return self.typestore.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)

    def header(self, stamp_ns: int, frame_id: str):
        """Return a std_msgs/Header with ``stamp_ns`` [ns] and ``frame_id`` (see :meth:`time`)."""
        return self.typestore.types['std_msgs/msg/Header'](stamp=self.time(stamp_ns),
                                                           frame_id=frame_id)

    def write_message(self, topic: str, stamp_ns: int, msg) -> None:
        """Serialise a rosbags message (built from ``self.typestore.types``) on ``topic``.

        Raises:
            BagError: ``topic`` was already written with another type.
        """
        msgtype = msg.__msgtype__
        self._writer.write(self.add_topic(topic, msgtype), int(stamp_ns),
                           self.typestore.serialize_cdr(msg, msgtype))

    def add_topic(self, topic: str, msgtype: str):
        """Return the connection of ``topic``, adding it (with no message yet) if new.

        A recorder lists a topic it subscribed to even when nothing was published on it.

        Raises:
            BagError: ``topic`` was already added with another type.
        """
        connection = self._connections.get(topic)
        if connection is None:
            connection = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            self._connections[topic] = connection
        elif connection.msgtype != msgtype:
            raise BagError(f'topic {topic} has type {connection.msgtype}, not {msgtype}')
        return connection

    def write_image(self, topic: str, stamp_ns: int, array: np.ndarray, encoding: str,
                    frame_id: str = 'camera_optical_frame') -> None:
        """Write a sensor_msgs/Image; ``array`` as for :func:`array_to_image_fields`."""
        fields = array_to_image_fields(array, encoding)
        msg = self.typestore.types[IMAGE_TYPE](
            header=self.header(stamp_ns, frame_id), height=fields.height, width=fields.width,
            encoding=fields.encoding, is_bigendian=0, step=fields.step,
            data=np.frombuffer(fields.data, dtype=np.uint8))
        self.write_message(topic, stamp_ns, msg)

    def write_camera_info(self, topic: str, stamp_ns: int, intrinsics: Intrinsics,
                          frame_id: str = 'camera_optical_frame') -> None:
        """Write a sensor_msgs/CameraInfo (see :func:`intrinsics_to_camera_info_fields`)."""
        types = self.typestore.types
        msg = types[CAMERA_INFO_TYPE](
            header=self.header(stamp_ns, frame_id),
            **intrinsics_to_camera_info_fields(intrinsics)._asdict(), binning_x=0, binning_y=0,
            roi=types['sensor_msgs/msg/RegionOfInterest'](
                x_offset=0, y_offset=0, height=0, width=0, do_rectify=False))
        self.write_message(topic, stamp_ns, msg)

    def write_odometry(self, topic: str, stamp_ns: int, pose: Pose2D,
                       twist: Tuple[float, float] = (0.0, 0.0), frame_id: str = 'odom',
                       child_frame_id: str = 'base_link', log_ns: Optional[int] = None,
                       covariances: Optional[Tuple[np.ndarray, np.ndarray]] = None) -> None:
        """Write a nav_msgs/Odometry.

        Args:
            pose: ``(x_m, y_m, yaw_rad)`` of ``child_frame_id`` in ``frame_id``.
            twist: ``(linear_x_m_s, angular_z_rad_s)`` in ``child_frame_id``.
            log_ns: when the recorder received it [ns] (default ``stamp_ns``).
            covariances: (36,) pose and twist covariances (default zeros: exact).
        """
        types = self.typestore.types
        x, y, yaw = (float(v) for v in pose)
        qx, qy, qz, qw = quaternion_from_yaw(yaw)
        vector3 = types['geometry_msgs/msg/Vector3']
        pose_cov, twist_cov = (np.zeros(36), np.zeros(36)) if covariances is None else (
            np.asarray(c, np.float64) for c in covariances)
        msg = types[ODOMETRY_TYPE](
            header=self.header(stamp_ns, frame_id), child_frame_id=child_frame_id,
            pose=types['geometry_msgs/msg/PoseWithCovariance'](
                pose=types['geometry_msgs/msg/Pose'](
                    position=types['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
                    orientation=types['geometry_msgs/msg/Quaternion'](x=qx, y=qy, z=qz, w=qw)),
                covariance=pose_cov),
            twist=types['geometry_msgs/msg/TwistWithCovariance'](
                twist=types['geometry_msgs/msg/Twist'](
                    linear=vector3(x=float(twist[0]), y=0.0, z=0.0),
                    angular=vector3(x=0.0, y=0.0, z=float(twist[1]))),
                covariance=twist_cov))
        self.write_message(topic, stamp_ns if log_ns is None else log_ns, msg)

    def write_clock(self, stamp_ns: int, topic: str = '/clock') -> None:
        """Write a rosgraph_msgs/Clock holding ``stamp_ns``."""
        self.write_message(topic, stamp_ns,
                           self.typestore.types[CLOCK_TYPE](clock=self.time(stamp_ns)))


class BagMessage(NamedTuple):
    """One deserialised message.

    ``stamp_ns`` is the header stamp when the message has a non-zero one,
    else ``log_time_ns`` (the time the recorder received it).
    """

    topic: str
    msgtype: str
    stamp_ns: int
    log_time_ns: int
    msg: object


def storage_path(path: Path) -> Path:
    """Return what rosbags should open for ``path``: a bag directory or a storage file.

    Raises:
        BagError: ``path`` does not exist or is not a rosbag2 bag.
    """
    if not path.exists():
        raise BagError(f'bag {path} does not exist')
    if path.is_dir():
        if (path / 'metadata.yaml').exists():
            return path
        files = [p for p in sorted(path.iterdir()) if p.suffix in _STORAGE_SUFFIXES]
        if len(files) == 1:
            return files[0]
        raise BagError(f'{path} is not a rosbag2 bag: no metadata.yaml and '
                       f'{len(files) or "no"} .mcap/.db3 files')
    if path.suffix not in _STORAGE_SUFFIXES:
        raise BagError(f'{path} is not a rosbag2 bag: expected a bag directory '
                       'or a .mcap or .db3 file')
    if (path.parent / 'metadata.yaml').exists() and _listed(path):
        return path.parent
    return path


def _listed(path: Path) -> bool:
    """Whether the metadata.yaml beside storage file ``path`` lists it (True if unreadable)."""
    try:
        info = yaml.safe_load((path.parent / 'metadata.yaml').read_text(encoding='utf-8'))
        files = info['rosbag2_bagfile_information']['relative_file_paths']
        return path.name in [Path(str(f)).name for f in files]
    except (OSError, ValueError, yaml.YAMLError, KeyError, TypeError):
        return True         # rosbags names what is wrong with it


def _mcap_string(data: bytes, at: int) -> Tuple[str, int]:
    """Return the MCAP string at offset ``at`` and the offset after it.

    The string is stored as a uint32 byte length, then UTF-8.
    """
    (n,) = struct.unpack_from('<I', data, at)
    if at + 4 + n > len(data):
        raise ValueError('string past the end of its record')
    return data[at + 4:at + 4 + n].decode('utf-8'), at + 4 + n


def _mcap_metadata(data) -> Dict[str, str]:
    """Return the entries of the ``rosbag2`` metadata record of MCAP file contents ``data``.

    ``data`` is bytes-like; {} without that record. Raises ValueError, IndexError or
    struct.error on a malformed file.
    """
    footer = len(data) - 37             # footer record (opcode, length, 20 bytes), magic
    if footer < 0 or data[footer] != 0x02:
        return {}
    summary_start, offsets_start = struct.unpack_from('<QQ', data, footer + 9)
    at, summary_end, record = summary_start, offsets_start or footer, None
    while summary_start and at + 9 <= summary_end:
        opcode, length = struct.unpack_from('<BQ', data, at)
        if opcode == 0x0D and _mcap_string(data, at + 25)[0] == 'rosbag2':   # metadata index
            (record,) = struct.unpack_from('<Q', data, at + 9)
            break
        at += 9 + length
    if record is None or data[record] != 0x0C:
        return {}
    _, at = _mcap_string(data, record + 9)      # the record's name, 'rosbag2'
    (size,) = struct.unpack_from('<I', data, at)
    at, end, entries = at + 4, at + 4 + size, {}
    while at < end:
        key, at = _mcap_string(data, at)
        entries[key], at = _mcap_string(data, at)
    return entries


def _embedded_metadata_text(path: Path) -> str:
    """Return the metadata.yaml text an .mcap or .db3 storage file keeps of its own, '' without.

    rosbag2 and rosbags write it into the file too: in an .mcap as the
    ``serialized_metadata`` of a metadata record named ``rosbag2``, in a .db3 into
    its ``metadata`` table.
    """
    if path.suffix == '.mcap':
        with open(path, 'rb') as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
            return _mcap_metadata(data).get('serialized_metadata', '')
    with closing(sqlite3.connect(path.resolve().as_uri() + '?mode=ro', uri=True)) as db:
        row = db.execute('SELECT metadata FROM metadata ORDER BY rowid DESC LIMIT 1').fetchone()
    return row[0] if row else ''


def _embedded_custom_data(path: Path) -> Dict[str, object]:
    """Return the ``custom_data`` of :func:`_embedded_metadata_text`; {} without or unreadable."""
    try:
        metadata = yaml.safe_load(_embedded_metadata_text(path))
    except (OSError, ValueError, IndexError, struct.error, sqlite3.Error, yaml.YAMLError):
        return {}
    if isinstance(metadata, dict):      # rosbag2 nests it as metadata.yaml does, rosbags not
        metadata = metadata.get('rosbag2_bagfile_information', metadata)
    custom = metadata.get('custom_data') if isinstance(metadata, dict) else None
    return dict(custom) if isinstance(custom, dict) else {}


def _one_line(exc: BaseException) -> str:
    return one_line(exc) or type(exc).__name__


class BagReader:
    """An open rosbag2 bag (sqlite3 or mcap) read without ROS.

    Args:
        path: the bag directory, or the .mcap/.db3 file inside it (or alone).
    Raises:
        BagError: missing path, not a rosbag2 bag, unreadable or corrupt file.
    """

    def __init__(self, path: PathLike):
        self.path = Path(path)
        storage = storage_path(self.path)
        self.typestore = typestore()
        self._reader = Reader(storage)
        try:
            self._reader.open()
        except OSError as exc:
            raise BagError(f'cannot open bag {self.path}: {_one_line(exc)}') from None
        except Exception as exc:  # rosbags and sqlite3 report corruption diversely
            raise BagError(f'cannot open bag {self.path}: truncated or corrupt '
                           f'({_one_line(exc)})') from None
        # The metadata's custom_data (rosbag2 metadata version >= 6), {} without or
        # when it is not a mapping (rosbags keeps it beside ros_distro, with no
        # property of its own); a storage file opened without its metadata.yaml
        # carries its own copy. Values are as the YAML gave them: check the type.
        custom = self._reader.storage.metadata.custom
        self.custom_data: Dict[str, object] = dict(custom) if isinstance(custom, dict) else \
            _embedded_custom_data(storage) if storage.suffix in _STORAGE_SUFFIXES else {}
        self.topics: Dict[str, str] = {}
        self.message_counts: Dict[str, int] = {}
        for connection in self._reader.connections:
            known = self.topics.setdefault(connection.topic, connection.msgtype)
            if known != connection.msgtype:
                self.topics[connection.topic] = f'{known}|{connection.msgtype}'
            self.message_counts[connection.topic] = (
                self.message_counts.get(connection.topic, 0) + connection.msgcount)

    def __enter__(self) -> 'BagReader':
        """Return self (the bag is already open)."""
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        """Close the bag."""
        self.close()

    def close(self) -> None:
        """Close the bag (idempotent)."""
        if self._reader.is_open:
            self._reader.close()

    def describe_topics(self) -> str:
        """Return ``'/a (type, n msgs), ...'`` for error messages."""
        if not self.topics:
            return 'none'
        return ', '.join(f'{t} ({self.topics[t]}, {self.message_counts[t]} msgs)'
                         for t in sorted(self.topics))

    def require_topic(self, topic: str, msgtype: Optional[str] = None) -> None:
        """Check that ``topic`` is in the bag (with type ``msgtype`` if given).

        Raises:
            BagError: the topic is missing (the topics present are listed) or
                has another type.
        """
        if topic not in self.topics:
            raise BagError(f'topic {topic} is not in bag {self.path}; topics present: '
                           f'{self.describe_topics()}')
        if msgtype is not None and self.topics[topic] != msgtype:
            raise BagError(f'topic {topic} has type {self.topics[topic]}, expected {msgtype}')

    def messages(self, topics: Sequence[str]) -> Iterator[BagMessage]:
        """Yield the messages of ``topics``, deserialised, in recording (log time) order.

        Raises:
            BagError: a topic is missing, or the file is truncated or corrupt
                (raised when the damaged part is reached).
        """
        for connection, log_time_ns, msg in self._stream(topics, decode=True):
            stamp = header_stamp_ns(msg)
            yield BagMessage(connection.topic, connection.msgtype,
                             log_time_ns if stamp is None else stamp, log_time_ns, msg)

    def log_times_ns(self, topics: Sequence[str]) -> Iterator[int]:
        """Yield the log times [ns] of the messages of ``topics`` in log order, in one pass.

        The messages are not deserialised.

        Raises:
            BagError: as :meth:`messages`.
        """
        for _, log_time_ns, _ in self._stream(topics, decode=False):
            yield log_time_ns

    def _check_counts(self, read: Dict[str, int]) -> None:
        """Raise BagError when a topic gave fewer of its messages than the bag lists.

        A damaged index (or a metadata.yaml that disagrees with its storage file) makes
        rosbags skip messages without a word.
        """
        for topic in sorted(read):
            if read[topic] < self.message_counts[topic]:
                raise BagError(f'bag {self.path} is truncated or corrupt: topic {topic} gave '
                               f'{read[topic]} of the {self.message_counts[topic]} messages '
                               'the bag lists')

    def _stream(self, topics: Sequence[str], decode: bool) -> Iterator[Tuple[object, int, object]]:
        """Yield ``(connection, log_time_ns, message or None)`` of ``topics`` in log order."""
        for topic in topics:
            self.require_topic(topic)
        wanted = set(topics)
        connections = [c for c in self._reader.connections if c.topic in wanted]
        if not connections:
            return
        count = 0
        read: Dict[str, int] = dict.fromkeys(wanted, 0)
        stream = self._reader.messages(connections=connections)
        while True:
            # Only rosbags code runs inside this try: whatever it raises means a
            # damaged file, since the consumer's code never runs in this frame.
            try:
                item = next(stream, None)
                if item is not None:
                    connection, log_time_ns, raw = item
                    msg = self.typestore.deserialize_cdr(raw, connection.msgtype) \
                        if decode else None
            except Exception as exc:
                raise BagError(f'bag {self.path} is truncated or corrupt after {count} '
                               f'messages: {_one_line(exc)}') from None
            if item is None:
                self._check_counts(read)
                return
            read[connection.topic] += 1
            count += 1
            yield connection, log_time_ns, msg
