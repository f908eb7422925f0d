"""``ipt_nav replay`` over bags written by the tests themselves."""

import csv
import json
import os
import struct
import subprocess
import sys
from dataclasses import fields, replace
from pathlib import Path

import cv2
import numpy as np
import pytest

import bagutil
from bagutil import IMAGE, INFO, ODOM, write_scene_bag
from cliutil import one_error_line
from ipt_nav import replay as replay_module
from ipt_nav.bag import CAMERA_INFO_TYPE, BagError, BagWriter
from ipt_nav.camera import Intrinsics, UnusableCameraInfo
from ipt_nav.cli import main
from ipt_nav.config import Config
from ipt_nav.messages import array_to_image_fields
from ipt_nav.params import default_params_path
from ipt_nav.occupancy import Contacts
from ipt_nav.pipeline import Features, FrameResult
from ipt_nav.replay import FEATURE_COLUMNS, STEERING_COLUMNS, Calibration
from ipt_nav.steering import STOP, Command, Steering

ROOT = Path(__file__).resolve().parents[1]


def replay(bag, out, *extra):
    return main(['replay', str(bag), '--out', str(out), '--quiet', *extra])


def read_csv(path):
    with open(path, newline='', encoding='utf-8') as stream:
        return list(csv.DictReader(stream))


def read_summary(out):
    return json.loads((out / 'summary.json').read_text())


@pytest.fixture(scope='module')
def scene_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('scene') / 'bag'
    write_scene_bag(path, n_frames=6)
    return path


@pytest.fixture(scope='module')
def scene_run(scene_bag, tmp_path_factory):
    out = tmp_path_factory.mktemp('out')
    assert replay(scene_bag, out) == 0
    return out


def test_outputs_and_columns(scene_run):
    out = scene_run
    steering = read_csv(out / 'steering.csv')
    features = read_csv(out / 'features.csv')
    summary = read_summary(out)
    assert tuple(steering[0]) == STEERING_COLUMNS
    assert tuple(features[0]) == FEATURE_COLUMNS
    # One steering row per image; frames every 20 mm, pairs need 31 mm: every 2nd frame.
    assert [int(r['stamp_ns']) for r in steering] == [bagutil.stamp(i) for i in range(6)]
    assert [r['status'] for r in steering[:3]] == ['first_frame', 'accumulating', 'ok']
    processed = [r for r in steering if r['status'] in ('ok', 'blocked')]
    assert len(processed) == summary['pairs_processed'] == 2
    assert all(r['steer_angle_rad'] == '' for r in steering if r not in processed)
    for row in steering:
        assert abs(float(row['angular_rad_s'])) <= 0.5 + 1e-9
        assert row['stop'] in ('0', '1') and float(row['process_ms']) >= 0

    by_stamp = {}
    baseline = {r['stamp_ns']: float(r['baseline_m']) for r in steering}
    for row in features:
        by_stamp.setdefault(row['stamp_ns'], []).append(row)
        assert row['label'] in ('obstacle', 'ground', 'unclassified')
        assert 0 <= float(row['u']) < 256 and 0 <= float(row['v']) < 192
        assert row['zone'] in ('0', '1', '2', '3')
        if row['discrepancy_mm']:
            assert np.isfinite(float(row['discrepancy_mm']))
        # Paper mode compares D itself with beta, over the pair's baseline.
        assert row['score_mm'] == row['discrepancy_mm']
        if row['discrepancy_mm']:
            assert float(row['travel_m']) == pytest.approx(baseline[row['stamp_ns']], abs=1e-4)
        else:
            assert row['travel_m'] == ''
    assert sorted(by_stamp) == sorted(r['stamp_ns'] for r in processed)
    for row in processed:
        rows = by_stamp[row['stamp_ns']]
        assert len(rows) == int(row['n_features']) == int(row['n_matches'])
        # The matches kept are a share of the candidates, out of the frame's keypoints.
        assert int(row['n_keypoints']) >= int(row['n_matches']) > 0
        assert 0.0 < float(row['inlier_ratio']) <= 1.0
        assert abs(float(row['yaw_correction_rad'])) <= Config().yaw_refine_rad + 1e-9
        assert sum(r['label'] == 'obstacle' for r in rows) == int(row['n_obstacle'])
        assert sum(r['label'] == 'ground' for r in rows) == int(row['n_ground'])
        prev = {r['prev_stamp_ns'] for r in rows}
        stamp = int(row['stamp_ns'])
        earlier = {int(r['stamp_ns']) for r in steering if int(r['stamp_ns']) < stamp}
        assert len(prev) == 1 and int(prev.pop()) in earlier
    # Features above the horizon have no discrepancy but are obstacles.
    above = [r for r in features if r['zone'] == '3']
    assert all(r['discrepancy_mm'] == '' and r['label'] == 'obstacle' for r in above)
    # The floor dominates the scene; the box gives obstacle features.
    assert summary['labels']['ground'] > summary['labels']['obstacle'] > 0
    assert sum(summary['labels'].values()) == len(features)

    pngs = sorted((out / 'debug').glob('frame_*.png'))
    assert [p.name for p in pngs] == [f"frame_{r['stamp_ns']}.png" for r in processed]
    assert cv2.imread(str(pngs[0])).shape[2] == 3

    assert summary['images_read'] == summary['frames_to_pipeline'] == 6
    assert summary['skipped_no_odometry'] == summary['bad_images'] == 0
    assert sum(summary['statuses'].values()) == 6
    assert summary['camera_info_messages'] == 1
    assert summary['intrinsics_from_camera_info']['K'][0][0] == pytest.approx(200.0)
    assert summary['process_ms']['mean'] > 0
    assert summary['config']['min_baseline_m'] == pytest.approx(0.031)


def test_a_blocked_row_has_no_steering_angle_and_a_driving_one_has_its_own():
    rows = [replay_module.steering_row(
        FrameResult(1, status, 'why', command, processed=True, steering=steering), 1.0)
        for status, command, steering in (
            ('blocked', STOP, Steering(0.0, True, [])),
            ('ok', Command(0.04, 0.0, False), Steering(0.0, False, [(-0.2, 0.2)])))]
    angle = STEERING_COLUMNS.index('steer_angle_rad')
    assert [r[angle] for r in rows] == ['', '0.000000']


def test_each_field_of_a_pair_goes_to_its_own_column():
    feats = Features(uv=np.array([[10.5, 20.25], [30.0, 40.125], [50.0, 60.0]]),
                     uv_prev=np.array([[11.0, 19.5], [29.0, 39.0], [49.5, 59.5]]),
                     zone=np.array([2, 3, 0], np.int8),
                     discrepancy_mm=np.array([4.5, np.nan, 1.25]),
                     score_mm=np.array([5.5, np.nan, -0.75]),
                     label=np.array([1, -1, -1], np.int8),
                     travel_m=np.array([0.05, np.inf, 0.031]))
    contacts = Contacts(*(np.zeros((3, 2)),) * 2, *(np.zeros(3),) * 2,
                        np.array([True, False, True]), *(np.zeros(3, bool),) * 2)
    res = FrameResult(7, 'ok', 'why', Command(0.1, 0.2, False), processed=True,
                      prev_stamp_ns=5, features=feats, contacts=contacts, n_keypoints=9,
                      n_matches=3, inlier_ratio=0.75, yaw_correction_rad=0.001, baseline_m=0.05,
                      steering=Steering(0.125, False, [(0.0, 0.25)]))
    rows = [dict(zip(FEATURE_COLUMNS, line.split(',')))
            for line in replay_module.feature_rows(res).splitlines()]
    assert rows == [
        dict(stamp_ns='7', u='10.500', v='20.250', zone='2', discrepancy_mm='4.500',
             label='obstacle', prev_stamp_ns='5', u_prev='11.000', v_prev='19.500',
             score_mm='5.500', travel_m='0.0500'),
        dict(stamp_ns='7', u='30.000', v='40.125', zone='3', discrepancy_mm='',
             label='unclassified', prev_stamp_ns='5', u_prev='29.000', v_prev='39.000',
             score_mm='', travel_m=''),
        dict(stamp_ns='7', u='50.000', v='60.000', zone='0', discrepancy_mm='1.250',
             label='unclassified', prev_stamp_ns='5', u_prev='49.500', v_prev='59.500',
             score_mm='-0.750', travel_m='0.0310')]
    row = dict(zip(STEERING_COLUMNS, replay_module.steering_row(res, 2.5)))
    assert row == dict(
        stamp_ns=7, status='ok', steer_angle_rad='0.125000', linear_m_s='0.100000',
        angular_rad_s='0.200000', stop=0, n_features=3, n_obstacle=1, n_ground=0,
        n_unclassified=2, n_contacts=3, n_contacts_roi=2, n_keypoints=9, n_matches=3,
        inlier_ratio='0.7500', yaw_correction_rad='0.001000', baseline_m='0.050000',
        process_ms='2.500', reason='why')
    # A frame that closed no pair: no features, no contacts, nothing counted.
    waiting = dict(zip(STEERING_COLUMNS, replay_module.steering_row(
        FrameResult(8, 'accumulating', 'waiting', STOP), 0.5)))
    assert [waiting[c] for c in STEERING_COLUMNS[6:14]] == [0] * 8
    assert waiting['steer_angle_rad'] == '' and waiting['stop'] == 1
    assert replay_module.feature_rows(replace(res, features=replace(
        feats, **{f.name: getattr(feats, f.name)[:0] for f in fields(feats)}))) == ''


def test_features_csv_gives_the_chain_of_each_summed_score(scene_bag, tmp_path):
    # Pairs of consecutive keyframes (40 mm apart), so the second pair continues chains.
    params = tmp_path / 'chains.yaml'
    params.write_text('/**:\n  ros__parameters:\n    track_max_baseline_m: 1.0\n'
                      '    max_baseline_m: 0.031\n')
    assert replay(scene_bag, tmp_path / 'out', '--params', str(params)) == 0
    baseline = {r['stamp_ns']: float(r['baseline_m'])
                for r in read_csv(tmp_path / 'out' / 'steering.csv') if r['baseline_m']}
    rows = [r for r in read_csv(tmp_path / 'out' / 'features.csv') if r['discrepancy_mm']]
    chained = [r for r in rows if float(r['travel_m']) > baseline[r['stamp_ns']] + 1e-4]
    assert len(chained) >= 10
    assert all(float(r['travel_m']) == pytest.approx(2 * baseline[r['stamp_ns']], abs=2e-3)
               for r in chained)
    assert all(r['score_mm'] != r['discrepancy_mm'] for r in chained)
    assert all(r['score_mm'] == r['discrepancy_mm'] for r in rows if r not in chained)


def test_camera_info_with_every_image_does_not_break_pairs(tmp_path):
    write_scene_bag(tmp_path / 'bag', n_frames=4, camera_info='every', storage='sqlite3')
    assert replay(tmp_path / 'bag', tmp_path / 'out', '--debug-every', '0') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['camera_info_messages'] == 4
    assert summary['pairs_processed'] == 1
    assert not (tmp_path / 'out' / 'debug').exists()


def test_params_overlay_and_no_camera_info(scene_bag, tmp_path):
    params = tmp_path / 'p.yaml'
    params.write_text('/**:\n  ros__parameters:\n    min_baseline_m: 0.015\n'
                      '    use_camera_info: false\n')
    assert replay(scene_bag, tmp_path / 'out', '--params', str(params),
                  '--max-frames', '3', '--debug-every', '2') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['config']['min_baseline_m'] == 0.015
    assert summary['params_files'][-1] == str(params)
    assert summary['images_read'] == 3 and summary['pairs_processed'] == 2
    assert summary['intrinsics_from_camera_info'] is None
    assert summary['debug_images'] == 1


def test_max_frames_reads_the_bag_only_as_far_as_those_frames_need(tmp_path):
    # 8 frames of a bag whose odometry goes on for 60 s past them, with a non-finite sample
    # at 30 s: --max-frames 8 reads the odometry up to frame 7 and odom_tolerance_s
    # beyond, and gives the full run's rows.
    with BagWriter(tmp_path / 'long') as writer:
        for i in range(8):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(i))
            writer.write_camera_info(INFO, bagutil.stamp(i), bagutil.camera().intrinsics)
            writer.write_image(IMAGE, bagutil.stamp(i), bagutil.scene_image(i), 'mono8')
        for k in range(1, 121):
            pose = (float('nan'), 0.0, 0.0) if k == 60 else bagutil.pose(7)
            writer.write_odometry(ODOM, bagutil.stamp(7) + k * bagutil.NS // 2, pose)
    assert replay(tmp_path / 'long', tmp_path / 'all', '--debug-every', '0') == 0
    assert replay(tmp_path / 'long', tmp_path / 'some', '--max-frames', '8',
                  '--debug-every', '0') == 0
    whole, some = read_summary(tmp_path / 'all'), read_summary(tmp_path / 'some')
    assert whole['odometry_messages'] == 128 and whole['odometry_non_finite'] == 1
    assert some['odometry_messages'] == 8 and some['odometry_non_finite'] == 0
    assert some['odometry_dropped'] == 0 and some['camera_info_messages'] == 8
    rows = [{k: v for k, v in r.items() if k != 'process_ms'}
            for out in ('all', 'some') for r in read_csv(tmp_path / out / 'steering.csv')]
    assert rows[:8] == rows[8:] and len(rows) == 16


def test_max_frames_past_any_count_a_bag_holds_reads_it_all(scene_bag, scene_run, tmp_path):
    assert replay(scene_bag, tmp_path / 'out', '--max-frames', str(2 ** 64)) == 0
    assert read_summary(tmp_path / 'out')['images_read'] == read_summary(scene_run)['images_read']


def test_max_frames_leaves_a_sample_held_at_its_bound_out_of_the_dropped_ones(tmp_path):
    # A jump held when reading stops is not known to be a stray: all the bag shows it is.
    with BagWriter(tmp_path / 'bag') as writer:
        for i in range(4):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(i))
            writer.write_image(IMAGE, bagutil.stamp(i), np.zeros((16, 16), np.uint8), 'mono8')
            if i == 1:
                writer.write_odometry(ODOM, bagutil.stamp(1) + bagutil.NS // 10, (100.0, 0, 0))
    for max_frames, dropped in ((2, 0), (None, 1)):
        stats = replay_module.FrameStats()
        with replay_module.BagReader(str(tmp_path / 'bag')) as reader:
            frames = list(replay_module.bag_frames(reader, replay_module.Topics(), Config(),
                                                   stats, max_frames))
        assert stats.odometry_dropped == dropped and len(frames) == (max_frames or 4)


def test_max_frames_does_not_wait_for_camera_info_on_a_topic_without_any(tmp_path):
    with BagWriter(tmp_path / 'long') as writer:
        writer.add_topic(INFO, CAMERA_INFO_TYPE)
        for i in range(3):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(i))
            writer.write_image(IMAGE, bagutil.stamp(i), bagutil.scene_image(i), 'mono8')
        for k in range(1, 41):
            writer.write_odometry(ODOM, bagutil.stamp(2) + k * bagutil.NS // 2, bagutil.pose(2))
    assert replay(tmp_path / 'long', tmp_path / 'out', '--max-frames', '3',
                  '--debug-every', '0') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['camera_info_messages'] == 0 and summary['odometry_messages'] == 3


def test_debug_images_follow_keeps_debug(scene_bag, tmp_path, monkeypatch):
    assert [replay_module.keeps_debug(n, 2) for n in range(1, 6)] == [1, 0, 1, 0, 1]
    assert [replay_module.keeps_debug(n, 3) for n in range(1, 8)] == [1, 0, 0, 1, 0, 0, 1]
    assert not any(replay_module.keeps_debug(n, 0) for n in range(1, 6))
    kept = []
    monkeypatch.setattr(replay_module, 'keeps_debug',
                        lambda n, every: kept.append((n, every)) or n == 2)
    assert replay(scene_bag, tmp_path / 'out', '--debug-every', '3') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['pairs_processed'] >= 2
    assert kept == [(n, 3) for n in range(1, summary['pairs_processed'] + 1)]
    assert summary['debug_images'] == 1 == len(list((tmp_path / 'out' / 'debug').iterdir()))


def test_debug_every_0_clears_the_earlier_debug_frames(scene_bag, tmp_path):
    out = tmp_path / 'out'
    assert replay(scene_bag, out, '--max-frames', '3') == 0
    assert len(list((out / 'debug').glob('frame_*.png'))) == 1
    assert replay(scene_bag, out, '--max-frames', '3', '--debug-every', '0') == 0
    assert list((out / 'debug').glob('frame_*.png')) == []
    assert read_summary(out)['debug_images'] == 0


def test_params_files_stack_in_order(scene_bag, tmp_path):
    robot, overlay = tmp_path / 'robot.yaml', tmp_path / 'overlay.yaml'
    robot.write_text('/**:\n  ros__parameters:\n    min_baseline_m: 0.015\n'
                     '    camera_height_m: 0.6\n')
    overlay.write_text('/**:\n  ros__parameters:\n    min_baseline_m: 0.02\n')
    assert replay(scene_bag, tmp_path / 'out', '--params', str(robot), '--params', str(overlay),
                  '--max-frames', '2', '--debug-every', '0') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['config']['min_baseline_m'] == 0.02
    assert summary['config']['camera_height_m'] == 0.6
    assert summary['params_files'] == [str(default_params_path()), str(robot), str(overlay)]


def test_bad_params_file_names_the_key(scene_bag, tmp_path, capsys):
    params = tmp_path / 'p.yaml'
    params.write_text('ipt_nav_node:\n  ros__parameters:\n    camera_hieght_m: 0.5\n')
    assert replay(scene_bag, tmp_path / 'out', '--params', str(params)) == 2
    assert "camera_hieght_m" in one_error_line(capsys.readouterr().err, 'replay')


def test_images_without_odometry_are_skipped_and_counted(tmp_path, capsys):
    write_scene_bag(tmp_path / 'bag', n_frames=6, odom_frames=range(4))
    code = main(['replay', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out'),
                 '--debug-every', '0'])
    assert code == 0
    summary = read_summary(tmp_path / 'out')
    # Frame 4 is 0.5 s after the last odometry: beyond the 0.2 s tolerance.
    assert summary['skipped_no_odometry'] == 2
    assert summary['images_read'] == 6 and summary['frames_to_pipeline'] == 4
    assert len(read_csv(tmp_path / 'out' / 'steering.csv')) == 4
    err = capsys.readouterr().err
    assert 'warning: 2 of 6 images skipped: no odometry within 0.2 s' in err


def test_no_odometry_near_any_image_is_an_error(tmp_path, capsys):
    write_scene_bag(tmp_path / 'bag', n_frames=2, odom_offset_ns=10 ** 9 * 100)
    assert replay(tmp_path / 'bag', tmp_path / 'out') == 2
    assert 'no odometry within 0.2 s of any of the 2 images' in \
        one_error_line(capsys.readouterr().err, 'replay')
    assert 'error' in read_summary(tmp_path / 'out')


def test_max_frames_reads_on_to_the_first_odometry_to_say_how_far_off_it_is(tmp_path, capsys):
    write_scene_bag(tmp_path / 'bag', n_frames=3, odom_offset_ns=10 ** 9 * 100)
    assert replay(tmp_path / 'bag', tmp_path / 'out', '--max-frames', '2') == 2
    line = one_error_line(capsys.readouterr().err, 'replay')
    assert 'no odometry within 0.2 s of any of the 2 images (odometry stamps' in line
    assert read_summary(tmp_path / 'out')['odometry_messages'] == 1


def write_undecodable(path, n, encoding, first_with_odometry=0):
    """Write a bag of ``n`` 4x4 ``encoding`` images.

    Odometry from image ``first_with_odometry`` on.
    """
    with BagWriter(path) as writer:
        types = writer.typestore.types
        for i in range(n):
            if i >= first_with_odometry:
                writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(i))
            msg = types['sensor_msgs/msg/Image'](
                header=writer.header(bagutil.stamp(i), 'cam'), height=4, width=4,
                encoding=encoding, is_bigendian=0, step=4, data=np.zeros(16, np.uint8))
            writer.write_message(IMAGE, bagutil.stamp(i), msg)


def test_unknown_encoding_is_reported(tmp_path, capsys):
    write_undecodable(tmp_path / 'bag', 2, 'yuv420')
    assert replay(tmp_path / 'bag', tmp_path / 'out') == 2
    line = one_error_line(capsys.readouterr().err, 'replay')
    assert "none of the 2 images could be decoded: unsupported image encoding 'yuv420'" in line
    assert read_summary(tmp_path / 'out')['bad_images'] == 2


def test_images_without_odometry_and_undecodable_ones_are_both_reported(tmp_path, capsys):
    # Images 0 and 1 are a second or more before the first odometry (2); 2-4 have a
    # pose but an encoding nothing decodes.
    write_undecodable(tmp_path / 'bag', 5, 'weird', first_with_odometry=2)
    assert replay(tmp_path / 'bag', tmp_path / 'out') == 2
    line = one_error_line(capsys.readouterr().err, 'replay')
    assert '2 of the 5 images have no odometry within 0.2 s' in line
    assert "the other 3 could not be decoded: unsupported image encoding 'weird'" in line
    summary = read_summary(tmp_path / 'out')
    assert summary['skipped_no_odometry'] == 2 and summary['bad_images'] == 3
    assert summary['error'] in line


def test_compressed_images_are_replayed(tmp_path):
    with BagWriter(tmp_path / 'bag', storage='sqlite3') as writer:
        types = writer.typestore.types
        for i in range(3):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(2 * i))
            png = cv2.imencode('.png', bagutil.scene_image(2 * i))[1]
            msg = types['sensor_msgs/msg/CompressedImage'](
                header=writer.header(bagutil.stamp(i), 'cam'), format='png', data=png.ravel())
            writer.write_message('/camera/image_raw/compressed', bagutil.stamp(i), msg)
    assert replay(tmp_path / 'bag', tmp_path / 'out', '--image-topic',
                  '/camera/image_raw/compressed', '--debug-every', '0') == 0
    assert read_summary(tmp_path / 'out')['pairs_processed'] == 2


def test_wrong_odometry_type(tmp_path, capsys):
    with BagWriter(tmp_path / 'bag') as writer:
        writer.write_clock(bagutil.stamp(0), topic=ODOM)
        writer.write_image(IMAGE, bagutil.stamp(0), bagutil.texture((8, 8)), 'mono8')
    assert replay(tmp_path / 'bag', tmp_path / 'out') == 2
    assert ('topic /odom has type rosgraph_msgs/msg/Clock, expected nav_msgs/msg/Odometry'
            in one_error_line(capsys.readouterr().err, 'replay'))


def test_truncated_bag(scene_bag, tmp_path, capsys):
    bag = tmp_path / 'bag'
    bag.mkdir()
    for src in scene_bag.iterdir():
        data = src.read_bytes()
        (bag / src.name).write_bytes(data[:len(data) // 2] if src.suffix == '.mcap' else data)
    assert replay(bag, tmp_path / 'out') == 2
    assert f'cannot open bag {bag}' in one_error_line(capsys.readouterr().err, 'replay')


def test_a_chunk_index_that_hides_the_first_frame_is_an_error_not_a_shorter_replay(
        scene_bag, tmp_path, capsys):
    # The summary's chunk index says the messages start after the first frame's: rosbags
    # skips its image, odometry and CameraInfo, and the replay would go on without them.
    bag = tmp_path / 'bag'
    bag.mkdir()
    for src in scene_bag.iterdir():
        (bag / src.name).write_bytes(src.read_bytes())
    mcap = next(bag.glob('*.mcap'))
    data = bytearray(mcap.read_bytes())
    at = 8
    while data[at] != 0x08:             # the chunk index record, in the summary
        at += 9 + struct.unpack_from('<Q', data, at + 1)[0]
    struct.pack_into('<Q', data, at + 9, bagutil.stamp(0) + 1)    # its message_start_time
    mcap.write_bytes(bytes(data))
    assert replay(bag, tmp_path / 'out') == 2
    assert str(bag) in one_error_line(capsys.readouterr().err, 'replay')
    assert not (tmp_path / 'out' / 'summary.json').exists()


def test_a_bag_error_part_way_leaves_no_summary(scene_bag, tmp_path, capsys, monkeypatch):
    out = tmp_path / 'out'
    assert replay(scene_bag, out) == 0 and (out / 'summary.json').exists()
    real_frames = replay_module.bag_frames

    def damaged_after_one(*args, **kwargs):
        frames = real_frames(*args, **kwargs)
        yield next(frames)
        raise BagError('bag is truncated or corrupt after 3 messages')
    monkeypatch.setattr(replay_module, 'bag_frames', damaged_after_one)
    assert replay(scene_bag, out) == 2
    assert 'truncated or corrupt' in one_error_line(capsys.readouterr().err, 'replay')
    # The CSVs hold what was done; no summary.json describes an earlier run.
    assert not (out / 'summary.json').exists() and len(read_csv(out / 'steering.csv')) == 1


def run_module(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, '-m', 'ipt_nav', 'replay', *args], cwd=ROOT,
                          env=env, capture_output=True, text=True, timeout=60)


def test_subprocess_missing_topic_and_missing_bag_give_one_line(scene_bag, tmp_path):
    proc = run_module(str(scene_bag), '--out', str(tmp_path / 'out'), '--odom-topic',
                      '/wheel/odom')
    assert proc.returncode == 2
    assert 'Traceback' not in proc.stderr
    line = one_error_line(proc.stderr, 'replay')
    assert line.startswith('ipt_nav replay: error: topic /wheel/odom is not in bag')
    assert f'{INFO} (sensor_msgs/msg/CameraInfo, 1 msgs)' in line

    proc = run_module(str(tmp_path / 'missing'), '--out', str(tmp_path / 'out'))
    assert proc.returncode == 2 and 'Traceback' not in proc.stderr
    assert proc.stderr.strip() == f'ipt_nav replay: error: bag {tmp_path / "missing"} ' \
                                  'does not exist'


def test_a_camera_info_topic_given_must_be_in_the_bag(scene_bag, tmp_path, capsys):
    assert replay(scene_bag, tmp_path / 'out', '--camera-info-topic', '/nope') == 2
    assert one_error_line(capsys.readouterr().err, 'replay').endswith(
        f'topic /nope is not in bag {scene_bag}; CameraInfo topics present: {INFO} (1 msgs)')
    write_scene_bag(tmp_path / 'bag', n_frames=3, camera_info=None)
    assert replay(tmp_path / 'bag', tmp_path / 'out') == 0      # the default may be missing
    assert replay(tmp_path / 'bag', tmp_path / 'out', '--camera-info-topic', INFO) == 2
    assert one_error_line(capsys.readouterr().err, 'replay').endswith(
        'CameraInfo topics present: none')


def test_an_out_that_is_or_lies_under_a_file_is_an_argument_error(scene_bag, tmp_path, capsys):
    afile = tmp_path / 'afile'
    afile.write_text('')
    for out, message in ((afile, f'{afile}: exists'),
                         (afile / 'x', f'{afile / "x"}: {afile} exists')):
        with pytest.raises(SystemExit) as exc:
            replay(scene_bag, out)
        assert exc.value.code == 2
        assert f'argument --out: {message} and is not a directory' in capsys.readouterr().err


@pytest.mark.parametrize('command', [['replay', 'bag'], ['eval', 'bag'], ['dmap'],
                                     ['sim', 'drive'], ['sim', 'batch']])
def test_an_empty_out_is_an_argument_error(command, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)         # replay and eval wrote their outputs here
    with pytest.raises(SystemExit) as exc:
        main(command + ['--out', ''])
    assert exc.value.code == 2 and not os.listdir(tmp_path)
    assert capsys.readouterr().err.strip().splitlines()[-1].endswith(
        'argument --out: expected a directory, got an empty path')


def test_default_params_path_is_the_package_config():
    path = default_params_path()
    source = ROOT / 'config' / 'ipt_nav.yaml'
    if source.exists():
        assert path == source
    else:
        assert path is None or path.name == 'ipt_nav.yaml'


def test_calibration_timeline():
    a = bagutil.camera().intrinsics
    b = Intrinsics(a.K * [[2], [2], [1]], a.dist, a.width * 2, a.height * 2)
    cal = Calibration()
    assert cal.at(0) is None
    cal.add(10, a)
    cal.add(20, Intrinsics(a.K.copy(), a.dist.copy(), a.width, a.height))   # same values
    cal.add(30, b)
    assert cal.at(5) is a and cal.at(10) is a and cal.at(29) is a
    assert cal.at(30) is b and cal.at(10 ** 12) is b


def test_calibration_timeline_takes_camera_info_out_of_stamp_order():
    a = bagutil.camera().intrinsics
    b = Intrinsics(a.K * [[2], [2], [1]], a.dist, a.width * 2, a.height * 2)
    cal = Calibration()
    cal.add(30, b)                      # logged first, stamped later
    cal.add(10, a)
    cal.add(20, a)                      # same as the one before it in stamp order
    assert cal.at(5) is a and cal.at(25) is a and cal.at(29) is a
    assert cal.at(30) is b and cal.at(10 ** 12) is b
    cal.add(40, a)
    assert cal.at(35) is b and cal.at(40) is a


@pytest.mark.parametrize('log_offset_s, posed', [(0.0, 6), (0.1, 6), (0.2, 6), (0.5, 0),
                                                 (-2.5, 0)])
def test_images_get_poses_only_from_odometry_the_node_would_have_had(tmp_path, log_offset_s,
                                                                     posed):
    # 20 Hz odometry logged on time, 0.1 s or exactly odom_tolerance_s after its stamps
    # (the node waits that long for the sample at the image stamp instead of taking an
    # older one), 0.5 s after them (the node waits only odom_tolerance_s for it) or 2.5 s
    # before them (older than odom_history_s by then).
    path = tmp_path / 'bag'
    with BagWriter(path) as writer:
        for k in range(-20, 140):
            t_ns = bagutil.stamp(0) + k * bagutil.NS // 20
            writer.write_odometry(ODOM, t_ns, (0.001 * k, 0.0, 0.0),
                                  log_ns=t_ns + int(log_offset_s * bagutil.NS))
        for i in range(6):
            writer.write_image(IMAGE, bagutil.stamp(i), np.zeros((16, 16), np.uint8), 'mono8')
    stats = replay_module.FrameStats()
    with replay_module.BagReader(str(path)) as reader:
        frames = list(replay_module.bag_frames(reader, replay_module.Topics(), Config(), stats))
        # Read only as far as the 6 images need (their odometry, late as it may be), the
        # poses are the same.
        first = list(replay_module.bag_frames(reader, replay_module.Topics(), Config(),
                                              replay_module.FrameStats(), 6))
    assert len(frames) == posed and stats.skipped_no_odometry == 6 - posed
    assert [f.pose for f, _ in first] == [f.pose for f, _ in frames]
    if posed:
        assert frames[3][0].pose[0] == pytest.approx(0.001 * 30)


def write_late_image(writer, stamp_ns, log_ns, image):
    """Write a mono8 image stamped ``stamp_ns`` that the recorder got at ``log_ns``."""
    fields = array_to_image_fields(image, 'mono8')
    msg = writer.typestore.types['sensor_msgs/msg/Image'](
        header=writer.header(stamp_ns, 'cam'), height=fields.height, width=fields.width,
        encoding=fields.encoding, is_bigendian=0, step=fields.step,
        data=np.frombuffer(fields.data, dtype=np.uint8))
    writer.write_message(IMAGE, log_ns, msg)


def test_images_logged_late_take_the_odometry_logged_before_them(tmp_path):
    # Odometry 0.5 s late (more than the node waits), the images 0.6 s late: by the time
    # each image arrived its odometry had, so it is posed.
    with BagWriter(tmp_path / 'bag') as writer:
        for k in range(-20, 140):
            t_ns = bagutil.stamp(0) + k * bagutil.NS // 20
            writer.write_odometry(ODOM, t_ns, (0.001 * k, 0.0, 0.0), log_ns=t_ns + bagutil.NS // 2)
        for i in range(6):
            write_late_image(writer, bagutil.stamp(i), bagutil.stamp(i) + 6 * bagutil.NS // 10,
                             np.zeros((16, 16), np.uint8))
    stats = replay_module.FrameStats()
    with replay_module.BagReader(str(tmp_path / 'bag')) as reader:
        frames = list(replay_module.bag_frames(reader, replay_module.Topics(), Config(), stats))
    assert len(frames) == 6 and stats.skipped_no_odometry == 0
    assert frames[3][0].pose[0] == pytest.approx(0.001 * 30)


def test_the_error_gives_the_spans_of_the_stamps_not_of_the_log_times(tmp_path, capsys):
    with BagWriter(tmp_path / 'bag') as writer:
        for i in range(3):
            writer.write_odometry(ODOM, bagutil.stamp(i) + 100 * bagutil.NS, bagutil.pose(i))
            write_late_image(writer, bagutil.stamp(i), bagutil.stamp(i) + 6 * bagutil.NS // 10,
                             np.zeros((16, 16), np.uint8))
    assert replay(tmp_path / 'bag', tmp_path / 'out') == 2
    assert '(odometry stamps 1700000100.000-1700000101.000 s, images ' \
        '1700000000.000-1700000001.000 s)' in one_error_line(capsys.readouterr().err, 'replay')


def test_a_jump_in_the_last_odometry_sample_counts_as_dropped(tmp_path):
    with BagWriter(tmp_path / 'bag') as writer:
        writer.write_odometry(ODOM, bagutil.stamp(0), bagutil.pose(0))
        writer.write_odometry(ODOM, bagutil.stamp(1), (500.0, 0.0, 0.0))   # nothing settles it
    stats = replay_module.FrameStats()
    with replay_module.BagReader(str(tmp_path / 'bag')) as reader:
        odometry, _ = replay_module.load_odometry(reader, replay_module.Topics(), Config(), stats)
    assert odometry.holding and len(odometry) == 1
    assert stats.odometry_messages == 2 and stats.odometry_dropped == 1
    assert not stats.odometry_breaks


def test_uncalibrated_camera_info_selects_the_lens_parameters_with_a_warning(tmp_path, capsys):
    bad = Intrinsics(np.zeros((3, 3)), np.zeros(5), 256, 192)
    with BagWriter(tmp_path / 'bag') as writer:
        for i in range(3):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(2 * i))
            writer.write_image(IMAGE, bagutil.stamp(i), bagutil.scene_image(2 * i), 'mono8')
            writer.write_camera_info(INFO, bagutil.stamp(i), bad)
    assert main(['replay', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out'),
                 '--debug-every', '0']) == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['camera_info_messages'] == 3
    assert summary['intrinsics_from_camera_info'] is None
    assert summary['pairs_processed'] == 2 and summary['camera_info_uncalibrated'] == 3
    assert 'warning: 3 CameraInfo messages of an uncalibrated camera (K[0] is 0): the lens ' \
        'parameters apply from their stamps' in capsys.readouterr().err


def test_an_uncalibrated_camera_info_after_a_calibrated_one_selects_the_lens_parameters():
    # As in the node: K[0] = 0 means the parameters describe the lens from then on.
    calibrated = Intrinsics(np.array([[230.0, 0, 127.5], [0, 230.0, 95.5], [0, 0, 1]]),
                            np.zeros(5), 256, 192)
    timeline = replay_module.Calibration()
    for stamp, intrinsics in ((0, calibrated), (5, None), (5, None), (9, calibrated)):
        timeline.add(stamp, intrinsics)
    assert timeline.at(-1) is calibrated and timeline.at(4) is calibrated
    assert timeline.at(5) is None and timeline.at(8) is None
    assert timeline.at(9) is calibrated


def test_each_frame_gets_the_camera_info_in_force_and_the_summary_the_last_usable_one(
        tmp_path):
    lens = bagutil.camera().intrinsics
    uncalibrated = Intrinsics(np.zeros((3, 3)), np.zeros(5), 256, 192)
    broken = Intrinsics(lens.K, np.full(3, 0.01), lens.width, lens.height)
    with BagWriter(tmp_path / 'bag') as writer:
        for i, info in enumerate((lens, lens, uncalibrated, lens, broken)):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(i))
            writer.write_camera_info(INFO, bagutil.stamp(i), info)
            # 32x24: the 256x192 intrinsics scaled by one factor.
            writer.write_image(IMAGE, bagutil.stamp(i), np.zeros((24, 32), np.uint8), 'mono8')
    stats = replay_module.FrameStats()
    with replay_module.BagReader(str(tmp_path / 'bag')) as reader:
        frames = replay_module.bag_frames(reader, replay_module.Topics(), Config(), stats)
        cameras = [c for _, c in frames]
    assert cameras[2] is None and isinstance(cameras[4], UnusableCameraInfo)
    assert all(c.same_as(lens) for c in (cameras[0], cameras[1], cameras[3]))
    assert stats.camera_info_uncalibrated == 1 and sum(stats.camera_info_errors.values()) == 1
    assert stats.intrinsics is cameras[3]       # the pipeline keeps it under the unusable one


def test_max_frames_reads_on_to_a_camera_info_logged_after_those_frames(tmp_path):
    lens = bagutil.camera().intrinsics
    with BagWriter(tmp_path / 'bag') as writer:
        for i in range(3):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(i))
            # 32x24: the 256x192 intrinsics scaled by one factor.
            writer.write_image(IMAGE, bagutil.stamp(i), np.zeros((24, 32), np.uint8), 'mono8')
        for k in range(1, 21):
            writer.write_odometry(ODOM, bagutil.stamp(2) + k * bagutil.NS // 2, bagutil.pose(2))
        writer.write_camera_info(INFO, bagutil.stamp(2) + 11 * bagutil.NS, lens)
    stats = replay_module.FrameStats()
    with replay_module.BagReader(str(tmp_path / 'bag')) as reader:
        frames = replay_module.bag_frames(reader, replay_module.Topics(), Config(), stats, 2)
        cameras = [c for _, c in frames]
    assert stats.camera_info_messages == 1 and stats.odometry_messages == 23
    assert len(cameras) == 2 and all(c.same_as(lens) for c in cameras)


def test_an_uncalibrated_camera_info_first_keeps_the_lens_parameters_until_a_calibrated_one():
    calibrated = bagutil.camera().intrinsics
    timeline = replay_module.Calibration()
    timeline.add(10, None)
    timeline.add(20, calibrated)
    assert timeline.at(0) is None and timeline.at(15) is None
    assert timeline.at(20) is calibrated


def test_an_unusable_camera_info_stops_its_frames_as_the_node_does(tmp_path, capsys):
    # Frames 2 and 3 come with a CameraInfo of 3 plumb_bob coefficients, which the node
    # refuses (bad_camera_info, a stop); frame 4's usable one pairs on with frame 1.
    lens = bagutil.camera().intrinsics
    broken = Intrinsics(lens.K, np.full(3, 0.01), lens.width, lens.height)
    with BagWriter(tmp_path / 'bag') as writer:
        for i in range(6):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(2 * i))
            writer.write_image(IMAGE, bagutil.stamp(i), bagutil.scene_image(2 * i), 'mono8')
            writer.write_camera_info(INFO, bagutil.stamp(i), broken if i in (2, 3) else lens)
    assert main(['replay', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out'),
                 '--debug-every', '0']) == 0
    rows = read_csv(tmp_path / 'out' / 'steering.csv')
    assert [r['status'] for r in rows] == ['first_frame', 'ok', 'bad_camera_info',
                                           'bad_camera_info', 'ok', 'ok']
    assert rows[2]['stop'] == '1' and float(rows[2]['linear_m_s']) == 0.0
    assert rows[2]['reason'].startswith(f'unusable CameraInfo on {INFO}: ')
    summary = read_summary(tmp_path / 'out')
    assert sum(summary['camera_info_errors'].values()) == 2
    assert summary['intrinsics_from_camera_info']['width'] == lens.width
    assert summary['statuses']['bad_camera_info'] == 2
    assert '2 CameraInfo messages unusable (' in capsys.readouterr().err
    timeline = Calibration()
    for stamp, spec in ((0, lens), (5, UnusableCameraInfo('x')), (6, UnusableCameraInfo('x')),
                        (7, UnusableCameraInfo('y')), (9, lens)):
        timeline.add(stamp, spec)
    assert timeline._stamps == [0, 5, 7, 9]
    assert timeline.at(6) == UnusableCameraInfo('x') and timeline.at(9) is lens


def test_a_camera_info_that_does_not_scale_to_the_images_is_counted_and_warned_about(tmp_path,
                                                                                     capsys):
    # 320x200 intrinsics for 256x192 images: no single scale factor (a crop, another
    # camera's). The node refuses them as it refuses any unusable CameraInfo.
    lens = bagutil.camera().intrinsics
    other = Intrinsics(lens.K, lens.dist, 320, 200)
    with BagWriter(tmp_path / 'bag') as writer:
        writer.write_camera_info(INFO, bagutil.stamp(0), other)
        for i in range(4):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(2 * i))
            writer.write_image(IMAGE, bagutil.stamp(i), bagutil.scene_image(2 * i), 'mono8')
    assert main(['replay', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out'),
                 '--debug-every', '0']) == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['statuses'] == {'bad_camera_info': 4}
    assert sum(summary['camera_info_errors'].values()) == 1
    assert summary['intrinsics_from_camera_info'] is None
    warnings = [line for line in capsys.readouterr().err.splitlines() if ': warning: ' in line]
    assert any('1 CameraInfo messages unusable (' in line and 'do not scale' in line
               for line in warnings), warnings


def test_a_camera_info_is_checked_again_for_each_image_size_and_each_camera_info(tmp_path):
    # 256x192 intrinsics: fine for 256x192 images, not for 320x200 ones that follow; and a
    # second, 320x200 CameraInfo is refused for the 256x192 images it was checked against.
    lens = bagutil.camera().intrinsics
    other = Intrinsics(lens.K, lens.dist, 320, 200)
    for name, infos, sizes in (('sizes', [(0, lens)], [0, 0, 1, 1]),
                               ('infos', [(0, lens), (2, other)], [0, 0, 0, 0])):
        with BagWriter(tmp_path / name) as writer:
            for i, spec in infos:
                writer.write_camera_info(INFO, bagutil.stamp(i), spec)
            for i, wide in enumerate(sizes):
                image = bagutil.scene_image(2 * i)
                if wide:
                    image = np.ascontiguousarray(np.pad(image, ((4, 4), (32, 32)), 'edge'))
                writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(2 * i))
                writer.write_image(IMAGE, bagutil.stamp(i), image, 'mono8')
        assert main(['replay', str(tmp_path / name), '--out', str(tmp_path / name / 'out'),
                     '--debug-every', '0']) == 0
        summary = read_summary(tmp_path / name / 'out')
        assert summary['statuses']['bad_camera_info'] == 2, (name, summary['statuses'])
        assert sum(summary['camera_info_errors'].values()) == 1, name


def test_a_bag_error_leaves_no_outputs(scene_bag, tmp_path, capsys):
    out = tmp_path / 'out'
    assert replay(scene_bag, out, '--image-topic', '/camera/image_rect') == 2
    assert 'topic /camera/image_rect is not in bag' in \
        one_error_line(capsys.readouterr().err, 'replay')
    assert not out.exists()


def test_odometry_breaks_as_in_the_node_and_non_finite_odometry_is_dropped(tmp_path, capsys):
    # From frame 3 on the odometry is 3 m further along x (a driver restart), and a
    # non-finite sample comes just before it: no frame pairs across it. After frame 1 a
    # copy of frame 0's sample comes 0.5 s late: frame 2's sample shows it is a stray.
    with BagWriter(tmp_path / 'bag', storage='mcap') as writer:
        writer.write_camera_info(INFO, bagutil.stamp(0), bagutil.camera().intrinsics)
        for i in range(6):
            x, y, yaw = bagutil.pose(i)
            if i == 3:
                writer.write_odometry(ODOM, bagutil.stamp(i) - 1000, (float('nan'), y, yaw))
            writer.write_odometry(ODOM, bagutil.stamp(i), (x + 3.0 * (i >= 3), y, yaw))
            if i == 1:
                writer.write_odometry(ODOM, bagutil.stamp(0), bagutil.pose(0),
                                      log_ns=bagutil.stamp(1) + 1000)
            writer.write_image(IMAGE, bagutil.stamp(i), bagutil.scene_image(i), 'mono8')
    assert main(['replay', str(tmp_path / 'bag'), '--out', str(tmp_path / 'out'),
                 '--debug-every', '0']) == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['odometry_breaks'] == {'pose': 1} and summary['odometry_non_finite'] == 1
    assert summary['odometry_dropped'] == 1
    # Frame 3's odometry is held back until frame 4's confirms the jump, as in the node:
    # frame 3 has none within odom_tolerance_s; frame 4 starts afresh.
    assert summary['skipped_no_odometry'] == 1
    rows = read_csv(tmp_path / 'out' / 'steering.csv')
    assert [r['status'] for r in rows][:4] == ['first_frame', 'accumulating', 'ok',
                                               'first_frame']
    assert max(float(r['baseline_m']) for r in rows) < 0.1
    err = capsys.readouterr().err
    assert '1 stray odometry messages dropped' in err
    assert '1 odometry messages ignored: non-finite pose' in err
    assert 'odometry history broken 1 times (pose)' in err


def test_a_looped_bag_pairs_afresh_each_pass_and_keeps_the_debug_images_of_each(tmp_path):
    # The same 6 frames recorded three times: each pass's stamps repeat the first's (a bag
    # recorded from a looping player, or recordings merged), its log times follow them.
    span_ns = 6 * bagutil.FRAME_DT_NS
    with BagWriter(tmp_path / 'bag') as writer:
        for p in range(3):
            for i in range(6):
                log_ns = bagutil.stamp(i) + p * span_ns
                writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(i), log_ns=log_ns)
                write_late_image(writer, bagutil.stamp(i), log_ns, bagutil.scene_image(i))
    assert replay(tmp_path / 'bag', tmp_path / 'out') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['odometry_breaks'] == {'time': 2}
    rows = read_csv(tmp_path / 'out' / 'steering.csv')
    assert [r['status'] for r in rows].count('first_frame') == 3
    assert max(float(r['baseline_m']) for r in rows) < 0.1, 'no pair across the loop'
    # Each processed pair's overlay is kept: a later pass's do not overwrite an earlier
    # pass's at the same stamps (the summary counted them, the directory held fewer).
    processed = [r for r in rows if r['n_matches'] != '0']
    assert summary['debug_images'] == summary['pairs_processed'] == len(processed)
    assert len(list((tmp_path / 'out' / 'debug').glob('*.png'))) == summary['debug_images']


def test_the_camera_info_beside_a_named_image_topic_is_used(tmp_path):
    # A namespaced camera: its CameraInfo is the image topic's sibling, as image_transport
    # pairs them; it used to be looked for at /camera/camera_info, silently missing.
    lens = Intrinsics(np.array([[230.0, 0, 127.5], [0, 230.0, 95.5], [0, 0, 1]]),
                      np.zeros(5), 256, 192)
    with BagWriter(tmp_path / 'bag') as writer:
        for i in range(3):
            writer.write_odometry('/robot1/odom', bagutil.stamp(i), bagutil.pose(2 * i))
            writer.write_image('/robot1/camera/image_raw', bagutil.stamp(i),
                               bagutil.scene_image(2 * i), 'mono8')
            writer.write_camera_info('/robot1/camera/camera_info', bagutil.stamp(i), lens)
    assert replay(tmp_path / 'bag', tmp_path / 'out', '--image-topic', '/robot1/camera/image_raw',
                  '--odom-topic', '/robot1/odom') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['topics_used']['camera_info'] == '/robot1/camera/camera_info'
    assert summary['camera_info_messages'] == 3
    assert summary['intrinsics_from_camera_info'] is not None


def test_the_camera_info_of_a_compressed_image_topic_is_beside_its_base_topic(tmp_path):
    # image_transport publishes CompressedImage on <base>/compressed and the CameraInfo beside
    # <base>: /camera/image_raw/compressed goes with /camera/camera_info.
    with BagWriter(tmp_path / 'bag') as writer:
        types = writer.typestore.types
        writer.write_camera_info(INFO, bagutil.stamp(0), bagutil.camera().intrinsics)
        for i in range(3):
            writer.write_odometry(ODOM, bagutil.stamp(i), bagutil.pose(2 * i))
            png = cv2.imencode('.png', bagutil.scene_image(2 * i))[1]
            msg = types['sensor_msgs/msg/CompressedImage'](
                header=writer.header(bagutil.stamp(i), 'cam'), format='png', data=png.ravel())
            writer.write_message(IMAGE + '/compressed', bagutil.stamp(i), msg)
    assert replay(tmp_path / 'bag', tmp_path / 'out', '--image-topic', IMAGE + '/compressed',
                  '--debug-every', '0') == 0
    summary = read_summary(tmp_path / 'out')
    assert summary['topics_used']['camera_info'] == INFO
    assert summary['camera_info_messages'] == 1


def test_the_readme_figure_is_the_replay_of_scenario1_at_1_s(tmp_path):
    # README: "(`ipt_nav replay bags/scenario1`, debug/frame_1000000000.png.)"; the fourth
    # image (3 Hz) is that frame, and the three before it are all it depends on.
    assert replay(ROOT / 'bags' / 'scenario1', tmp_path, '--max-frames', '4') == 0
    made = cv2.imread(str(tmp_path / 'debug' / 'frame_1000000000.png'))
    shipped = cv2.imread(str(ROOT / 'doc' / 'debug_example.png'))
    assert made is not None and made.shape == shipped.shape
    assert np.mean(np.any(made != shipped, axis=2)) < 0.001
