"""rosbag2 I/O without ROS: round trips in mcap and sqlite3, and one-line BagErrors."""

import math
import os
import re
import sqlite3
import struct
import subprocess
import sys
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest
import yaml

from bagutil import texture
from cliutil import one_error_line
from ipt_nav import bag as bag_module
from ipt_nav.bag import (CAMERA_INFO_TYPE, CLOCK_TYPE, IMAGE_TYPE, ODOMETRY_TYPE, BagError,
                         BagReader, BagWriter)
from ipt_nav.camera import Intrinsics
from ipt_nav.messages import camera_info_to_intrinsics, image_to_array, odometry_to_pose

S = 1_000_000_000
T0 = 1_700_000_000 * S
INTR = Intrinsics(np.array([[210.0, 0.0, 127.5], [0.0, 205.0, 95.0], [0.0, 0.0, 1.0]]),
                  np.array([0.01, -0.02, 0.001, 0.0, 0.003]), 64, 48)
ENCODINGS = ('mono8', 'bgr8', 'rgb8')


def images():
    return [texture((48, 64), 1), texture((48, 64, 3), 2), texture((48, 64, 3), 3)]


def write_bag(path, storage):
    with BagWriter(path, storage=storage) as writer:
        writer.set_custom_data('ipt_nav/note', 'two\nlines: [1, 2]')
        writer.write_camera_info('/camera/camera_info', T0, INTR)
        for i, (encoding, image) in enumerate(zip(ENCODINGS, images())):
            t = T0 + i * S // 10
            writer.write_clock(t)
            writer.write_odometry('/odom', t, (0.1 * i, -0.2 * i, 3.0 - 2.0 * i),
                                  twist=(0.5, -0.1))
            writer.write_image('/camera/image_raw', t + 1, image, encoding)


def storage_file(path):
    return next(p for p in path.iterdir() if p.suffix in ('.mcap', '.db3'))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_round_trip(tmp_path, storage):
    path = tmp_path / 'bag'
    write_bag(path, storage)
    with BagReader(path) as reader:
        assert reader.custom_data == {'ipt_nav/note': 'two\nlines: [1, 2]'}
        assert reader.topics == {'/camera/camera_info': CAMERA_INFO_TYPE, '/clock': CLOCK_TYPE,
                                 '/odom': ODOMETRY_TYPE, '/camera/image_raw': IMAGE_TYPE}
        assert reader.message_counts == {'/camera/camera_info': 1, '/clock': 3, '/odom': 3,
                                         '/camera/image_raw': 3}
        msgs = list(reader.messages(['/camera/image_raw', '/odom', '/camera/camera_info']))
        clocks = list(reader.messages(['/clock']))
    assert [m.topic for m in msgs] == ['/camera/camera_info'] + ['/odom', '/camera/image_raw'] * 3
    assert all(m.stamp_ns == m.log_time_ns for m in msgs)
    log_times = [m.log_time_ns for m in msgs]
    assert log_times == sorted(log_times)

    intr = camera_info_to_intrinsics(msgs[0].msg)
    np.testing.assert_array_equal(intr.K, INTR.K)
    np.testing.assert_array_equal(intr.dist, INTR.dist)
    assert (intr.width, intr.height) == (64, 48)
    assert msgs[0].msg.header.frame_id == 'camera_optical_frame'

    for i, (odom, image) in enumerate(zip(msgs[1::2], msgs[2::2])):
        stamp, x, y, yaw = odometry_to_pose(odom.msg)
        assert stamp == odom.stamp_ns == T0 + i * S // 10
        assert (x, y) == pytest.approx((0.1 * i, -0.2 * i))
        assert yaw == pytest.approx(math.remainder(3.0 - 2.0 * i, 2 * math.pi))
        assert odom.msg.child_frame_id == 'base_link' and odom.msg.header.frame_id == 'odom'
        assert odom.msg.twist.twist.linear.x == 0.5 and odom.msg.twist.twist.angular.z == -0.1
        assert image.stamp_ns == stamp + 1
        assert image.msg.encoding == ENCODINGS[i]
        np.testing.assert_array_equal(image_to_array(image.msg), images()[i])
    assert [m.stamp_ns for m in clocks] == [T0, T0 + S // 10, T0 + 2 * S // 10]
    assert clocks[1].msg.clock.nanosec == 100_000_000


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_storage_file_can_be_opened_directly(tmp_path, storage):
    path = tmp_path / 'bag'
    write_bag(path, storage)
    with BagReader(storage_file(path)) as reader:
        assert reader.message_counts['/odom'] == 3
    alone = tmp_path / ('alone' + storage_file(path).suffix)
    storage_file(path).rename(alone)
    with BagReader(alone) as reader:
        assert len(list(reader.messages(['/odom']))) == 3
        # The storage file keeps a copy of the metadata, custom_data included.
        assert reader.custom_data == {'ipt_nav/note': 'two\nlines: [1, 2]'}


def test_directory_without_metadata_but_one_storage_file(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, 'mcap')
    (path / 'metadata.yaml').unlink()
    with BagReader(path) as reader:
        assert len(list(reader.messages(['/camera/image_raw']))) == 3
        assert reader.custom_data == {'ipt_nav/note': 'two\nlines: [1, 2]'}


def test_a_directory_of_two_storage_files_without_metadata_is_not_a_bag(tmp_path):
    two = tmp_path / 'two'
    two.mkdir()
    for name, storage in (('a', 'mcap'), ('b', 'sqlite3')):
        write_bag(tmp_path / name, storage)
        source = storage_file(tmp_path / name)
        (two / f'{name}{source.suffix}').write_bytes(source.read_bytes())
    with pytest.raises(BagError, match='no metadata.yaml and 2 .mcap/.db3 files'):
        BagReader(two)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_storage_file_its_neighbour_metadata_does_not_list_is_read_alone(tmp_path, storage):
    # A second recording copied into a bag directory: naming it must not read the first.
    path = tmp_path / 'bag'
    write_bag(path, storage)
    listed = storage_file(path)
    with BagWriter(tmp_path / 'other', storage=storage) as writer:
        writer.write_odometry('/wheel/odom', T0, (0.0, 0.0, 0.0))
    other = path / ('other' + listed.suffix)
    other.write_bytes(storage_file(tmp_path / 'other').read_bytes())
    with BagReader(other) as reader:
        assert reader.message_counts == {'/wheel/odom': 1}
    with BagReader(listed) as reader:
        assert reader.message_counts['/odom'] == 3


def mcap_string(text):
    return struct.pack('<I', len(text.encode())) + text.encode()


def mcap_with_metadata(name, entries):
    """Minimal MCAP bytes: one metadata record, its index in the summary, the footer."""
    magic = b'\x89MCAP0\r\n'
    fields = b''.join(mcap_string(k) + mcap_string(v) for k, v in entries.items())
    body = mcap_string(name) + struct.pack('<I', len(fields)) + fields
    record = b'\x0c' + struct.pack('<Q', len(body)) + body
    index_body = struct.pack('<QQ', len(magic), len(record)) + mcap_string(name)
    index = b'\x0d' + struct.pack('<Q', len(index_body)) + index_body
    footer = b'\x02' + struct.pack('<QQQI', 20, len(magic) + len(record), 0, 0)
    return magic + record + index + footer + magic


def test_mcap_metadata_as_rosbag2_nests_it_and_unreadable_files(tmp_path):
    path = tmp_path / 'x.mcap'
    nested = 'rosbag2_bagfile_information:\n  version: 9\n  custom_data:\n    k: v\n'
    path.write_bytes(mcap_with_metadata('rosbag2', {'serialized_metadata': nested}))
    assert bag_module._embedded_custom_data(path) == {'k': 'v'}
    path.write_bytes(mcap_with_metadata('rosbag2', {'serialized_metadata': 'custom_data: {a: 1}'}))
    assert bag_module._embedded_custom_data(path) == {'a': 1}
    for data in (mcap_with_metadata('other', {'serialized_metadata': 'custom_data: {a: 1}'}),
                 mcap_with_metadata('rosbag2', {'serialized_metadata': 'custom_data: [1]'}),
                 mcap_with_metadata('rosbag2', {'serialized_metadata': ': ['}),
                 mcap_with_metadata('rosbag2', {})):
        path.write_bytes(data)
        assert bag_module._embedded_custom_data(path) == {}
    good = mcap_with_metadata('rosbag2', {'serialized_metadata': 'custom_data: {a: 1}'})
    past_the_end = b'\x02' + struct.pack('<QQQI', 20, 10 ** 9, 0, 0) + good[-8:]
    for data in (b'', good[:30], good[:-37] + past_the_end,
                 good.replace(b'\x0c', b'\x0b', 1)):      # not a metadata record
        path.write_bytes(data)
        assert bag_module._embedded_custom_data(path) == {}


def test_an_mcap_string_one_byte_short_is_refused_not_cut():
    data = mcap_string('abc')
    assert bag_module._mcap_string(data, 0) == ('abc', 7)
    with pytest.raises(ValueError, match='past the end'):
        bag_module._mcap_string(data[:-1], 0)


def test_db3_metadata_as_rosbag2_nests_it_and_without_the_table(tmp_path):
    path = tmp_path / 'x.db3'
    with closing(sqlite3.connect(path)) as db:
        db.execute('CREATE TABLE topics(id INTEGER PRIMARY KEY)')
        db.commit()
    assert bag_module._embedded_custom_data(path) == {}         # no metadata table
    with closing(sqlite3.connect(path)) as db:
        db.execute('CREATE TABLE metadata(id INTEGER PRIMARY KEY, metadata_version INTEGER, '
                   'metadata TEXT)')
        db.execute('INSERT INTO metadata(metadata_version, metadata) VALUES(9, ?)',
                   ('rosbag2_bagfile_information:\n  custom_data:\n    k: v\n',))
        db.commit()
    assert bag_module._embedded_custom_data(path) == {'k': 'v'}
    path.write_bytes(b'not a database at all')
    assert bag_module._embedded_custom_data(path) == {}


def test_custom_data_that_is_not_a_mapping_is_ignored(tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, 'mcap')
    metadata = path / 'metadata.yaml'
    text = metadata.read_text()
    start = text.index('  custom_data:')
    end = text.index('\n  ', text.index('ipt_nav/note', start))
    metadata.write_text(text[:start] + '  custom_data: oops' + text[end:])
    with BagReader(path) as reader:
        assert reader.custom_data == {} and '/odom' in reader.topics


@pytest.mark.parametrize('text', ['{ not yaml: [', '{}', 'rosbag2_bagfile_information: 3',
                                  'rosbag2_bagfile_information: {relative_file_paths: 3}'])
def test_a_storage_file_beside_an_unreadable_metadata_yaml_names_what_is_wrong_with_it(
        tmp_path, text):
    # Whether it lists the file cannot be told: the directory is opened, and rosbags says why
    # its metadata.yaml is unusable, rather than the storage file being read alone.
    path = tmp_path / 'bag'
    write_bag(path, 'mcap')
    (path / 'metadata.yaml').write_text(text)
    with pytest.raises(BagError, match='metadata'):
        BagReader(storage_file(path))


def test_missing_path(tmp_path):
    with pytest.raises(BagError, match=r'^bag .*nope does not exist$'):
        BagReader(tmp_path / 'nope')


def test_not_a_bag(tmp_path):
    with pytest.raises(BagError, match='is not a rosbag2 bag: no metadata.yaml'):
        BagReader(tmp_path)
    text = tmp_path / 'notes.txt'
    text.write_text('hello')
    with pytest.raises(BagError, match='notes.txt is not a rosbag2 bag'):
        BagReader(text)
    fake = tmp_path / 'fake.mcap'
    fake.write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='cannot open bag .*fake.mcap: truncated or corrupt'):
        BagReader(fake)


def test_a_bag_cut_after_its_magic_is_truncated_or_corrupt(tmp_path):
    # An mcap of its 8 magic bytes alone: rosbags says "ord() expected a character ...".
    write_bag(tmp_path / 'bag', 'mcap')
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(next((tmp_path / 'bag').glob('*.mcap')).read_bytes()[:8])
    with pytest.raises(BagError, match=r'cannot open bag .*cut.mcap: truncated or corrupt \('):
        BagReader(cut)


def test_missing_topic_names_it_and_lists_the_present_ones(tmp_path):
    write_bag(tmp_path / 'bag', 'mcap')
    with BagReader(tmp_path / 'bag') as reader:
        with pytest.raises(BagError) as info:
            list(reader.messages(['/odom', '/camera/image_rect']))
        text = str(info.value)
        assert 'topic /camera/image_rect is not in bag' in text
        assert '/odom (nav_msgs/msg/Odometry, 3 msgs)' in text
        assert '/camera/image_raw (sensor_msgs/msg/Image, 3 msgs)' in text
        assert '\n' not in text


def test_wrong_message_type(tmp_path):
    write_bag(tmp_path / 'bag', 'sqlite3')
    with BagReader(tmp_path / 'bag') as reader:
        reader.require_topic('/odom', ODOMETRY_TYPE)
        with pytest.raises(BagError, match='topic /clock has type rosgraph_msgs/msg/Clock, '
                                           'expected nav_msgs/msg/Odometry'):
            reader.require_topic('/clock', ODOMETRY_TYPE)


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_truncated_file(tmp_path, storage):
    path = tmp_path / 'bag'
    write_bag(path, storage)
    data = storage_file(path).read_bytes()
    storage_file(path).write_bytes(data[:len(data) // 2])
    with pytest.raises(BagError) as info:
        with BagReader(path) as reader:
            list(reader.messages(['/camera/image_raw']))
    assert str(path) in str(info.value) and '\n' not in str(info.value)


def test_damage_part_way_names_how_many_messages_came_before_it(tmp_path, monkeypatch):
    write_bag(tmp_path / 'bag', 'mcap')
    got = []
    with BagReader(tmp_path / 'bag') as reader:
        real = reader._reader.messages

        def damaged(**kwargs):
            stream = real(**kwargs)
            yield next(stream)
            yield next(stream)
            raise ValueError('chunk CRC mismatch')
        monkeypatch.setattr(reader._reader, 'messages', damaged)
        with pytest.raises(BagError, match='is truncated or corrupt after 2 messages: chunk '
                                           'CRC mismatch$'):
            got.extend(reader.messages(['/odom', '/camera/image_raw']))
    assert len(got) == 2


def set_listed_count(path, topic, count):
    """Make the bag's metadata.yaml list ``count`` messages of ``topic``."""
    metadata = yaml.safe_load((path / 'metadata.yaml').read_text())
    for entry in metadata['rosbag2_bagfile_information']['topics_with_message_count']:
        if entry['topic_metadata']['name'] == topic:
            entry['message_count'] = count
    (path / 'metadata.yaml').write_text(yaml.safe_dump(metadata))


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_a_storage_file_holding_fewer_messages_than_the_metadata_lists_is_damaged(tmp_path,
                                                                                  storage):
    path = tmp_path / 'bag'
    write_bag(path, storage)
    set_listed_count(path, '/camera/image_raw', 30)
    with BagReader(path) as reader:
        assert len(list(reader.messages(['/odom']))) == 3
        with pytest.raises(BagError) as info:
            list(reader.messages(['/odom', '/camera/image_raw']))
    assert str(path) in str(info.value) and '/camera/image_raw' in str(info.value)
    assert re.search(r'\b3\b.*\b30\b', str(info.value)), info.value


def test_a_metadata_yaml_that_lists_fewer_messages_than_its_storage_holds_reads_them_all(
        tmp_path):
    path = tmp_path / 'bag'
    write_bag(path, 'mcap')
    set_listed_count(path, '/odom', 1)
    with BagReader(path) as reader:
        assert len(list(reader.messages(['/odom']))) == 3


def mcap_records(data):
    """Yield ``(opcode, offset of the body)`` of the records of MCAP bytes, up to the footer."""
    at = 8
    while at + 9 <= len(data):
        opcode, length = struct.unpack_from('<BQ', data, at)
        yield opcode, at + 9
        if opcode == 0x02:
            return
        at += 9 + length


def test_a_chunk_index_that_skips_messages_is_damage_not_a_shorter_bag(tmp_path):
    # The chunk index says the chunk's messages start after the first one (logged at T0):
    # rosbags skips that message without a word.
    path = tmp_path / 'bag'
    write_bag(path, 'mcap')
    data = bytearray(storage_file(path).read_bytes())
    (body,) = [at for opcode, at in mcap_records(data) if opcode == 0x08]
    struct.pack_into('<Q', data, body, T0 + 1)
    storage_file(path).write_bytes(bytes(data))
    with pytest.raises(BagError, match='/odom'):
        with BagReader(path) as reader:
            list(reader.messages(['/odom']))


def test_a_topic_recorded_with_two_types_has_neither(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        writer.write_odometry('/odom', T0, (0.0, 0.0, 0.0))
        other = writer._writer.add_connection('/odom', CLOCK_TYPE, typestore=writer.typestore)
        clock = writer.typestore.types[CLOCK_TYPE](clock=writer.time(T0 + 1))
        writer._writer.write(other, T0 + 1, writer.typestore.serialize_cdr(clock, CLOCK_TYPE))
    with BagReader(tmp_path / 'bag') as reader:
        assert reader.topics == {'/odom': f'{ODOMETRY_TYPE}|{CLOCK_TYPE}'}
        assert reader.message_counts == {'/odom': 2}
        with pytest.raises(BagError, match=f'has type {ODOMETRY_TYPE}[|]{CLOCK_TYPE}, expected'):
            reader.require_topic('/odom', ODOMETRY_TYPE)


def test_writer_refuses_existing_path_unknown_storage_and_type_change(tmp_path):
    with pytest.raises(BagError, match='exists already'):
        BagWriter(tmp_path)
    with pytest.raises(BagError, match="unknown bag storage 'bag'"):
        BagWriter(tmp_path / 'x', storage='bag')
    with BagWriter(tmp_path / 'bag') as writer:
        writer.write_clock(S, topic='/t')
        with pytest.raises(BagError, match='topic /t has type rosgraph_msgs/msg/Clock'):
            writer.write_odometry('/t', S, (0.0, 0.0, 0.0))
        # builtin_interfaces/Time holds int32 seconds: 2038 is out of range, not a struct error.
        for write in (lambda t: writer.write_odometry('/odom', t, (0.0, 0.0, 0.0)),
                      lambda t: writer.write_clock(t)):
            with pytest.raises(BagError, match=f'stamp {2 ** 31 * S} ns is out of range'):
                write(2 ** 31 * S)
        writer.write_clock((2 ** 31 - 1) * S)
        # And back to 1901: the lowest int32 second, not one before it.
        assert writer.time(-2 ** 31 * S).sec == -2 ** 31
        with pytest.raises(BagError, match='out of range'):
            writer.time(-2 ** 31 * S - 1)


def test_compressed_mcap_round_trip(tmp_path):
    image = texture((48, 64), 5)
    with BagWriter(tmp_path / 'bag', compress=True) as writer:
        writer.write_image('/camera/image_raw', T0, image, 'mono8')
    with BagReader(tmp_path / 'bag') as reader:
        (msg,) = reader.messages(['/camera/image_raw'])
    np.testing.assert_array_equal(image_to_array(msg.msg), image)
    with pytest.raises(BagError, match='compress needs mcap'):
        BagWriter(tmp_path / 'x', storage='sqlite3', compress=True)


def test_without_rosbags_the_bag_tools_say_so_and_the_others_run(tmp_path):
    # A robot with only the node's dependencies: `ipt_nav params` regenerates the YAML there.
    root = Path(__file__).resolve().parent.parent
    code = ("import sys; sys.modules['rosbags'] = None; from ipt_nav.cli import main; "
            "sys.exit(main(sys.argv[1:]))")

    def run(*args):
        return subprocess.run([sys.executable, '-c', code, *args], capture_output=True,
                              text=True, cwd=root, timeout=120,
                              env=dict(os.environ, PYTHONPATH=str(root)))

    params = run('params')
    assert params.returncode == 0 and 'ros__parameters' in params.stdout
    replay = run('replay', str(root / 'bags' / 'sample'), '--out', str(tmp_path / 'r'))
    assert replay.returncode == 2
    assert one_error_line(replay.stderr, 'replay').endswith('pip install rosbags==0.11.9')
