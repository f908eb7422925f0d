"""``ipt_nav sim record``: a labelled bag with every topic that ``ipt_nav replay`` reads."""

import dataclasses
import json
import math
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from simworlds import BOX_AHEAD
from ipt_nav import cli
from ipt_nav.bag import BagReader
from ipt_nav.messages import camera_info_to_intrinsics, image_to_array
from ipt_nav.sim import world
from ipt_nav.sim.model import SimOptions, Simulator
from ipt_nav.sim.record import Wanderer, record

TOPICS = {'/camera/image_raw': 'sensor_msgs/msg/Image',
          '/camera/camera_info': 'sensor_msgs/msg/CameraInfo',
          '/odom': 'nav_msgs/msg/Odometry', '/clock': 'rosgraph_msgs/msg/Clock',
          '/ground_truth/labels': 'sensor_msgs/msg/Image',
          '/ground_truth/depth': 'sensor_msgs/msg/Image',
          '/ground_truth/pose': 'nav_msgs/msg/Odometry'}
# Fast recordings of the robot alone: 16x16 px at 1 Hz.
TINY = SimOptions(width_px=16, height_px=16, render_factor=1, camera_rate_hz=1.0, shadows=False,
                  reflections=False)


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('sim') / 'scenario1'
    code = cli.main(['sim', 'record', '--world', 'scenario1', '--path', 'scripted',
                     '--duration', '3', '--rate', '4', '--render-factor', '1', '--no-shadows',
                     '--out', str(path), '--quiet'])
    assert code == 0
    return path


def test_bag_topics_and_ground_truth(bag):
    with BagReader(bag) as reader:
        assert reader.topics == TOPICS
        counts = reader.message_counts
        assert counts['/camera/image_raw'] == counts['/ground_truth/labels'] == 13
        assert counts['/odom'] == counts['/ground_truth/pose'] == counts['/clock'] == 61
        msgs = {}
        for m in reader.messages(['/camera/image_raw', '/ground_truth/labels',
                                  '/ground_truth/depth', '/camera/camera_info']):
            msgs.setdefault(m.topic, []).append(m)
    stamps = {t: [m.stamp_ns for m in v] for t, v in msgs.items()}
    assert stamps['/camera/image_raw'] == stamps['/ground_truth/labels'] == \
        stamps['/ground_truth/depth'] == stamps['/camera/camera_info']
    assert stamps['/camera/image_raw'][1] - stamps['/camera/image_raw'][0] == 250_000_000
    image, labels, depth = (msgs[t][-1].msg for t in (
        '/camera/image_raw', '/ground_truth/labels', '/ground_truth/depth'))
    assert (image.encoding, labels.encoding, depth.encoding) == ('bgr8', 'mono8', '32FC1')
    assert image_to_array(image).shape == (192, 256, 3)
    lab = image_to_array(labels)
    assert lab.shape == (192, 256) and set(np.unique(lab)) <= {0, 1, 2}
    assert (lab == 1).mean() > 0.3 and (lab == 0)[0].all() and (lab == 2).any()
    dep = np.frombuffer(bytes(depth.data), np.float32).reshape(192, 256)
    assert np.isnan(dep[lab == 0]).all() and np.all(dep[lab == 1] > 0.5)
    intr = camera_info_to_intrinsics(msgs['/camera/camera_info'][0].msg)
    assert intr.K[0, 0] == pytest.approx(200.0) and intr.K[0, 2] == 127.5


def test_bag_holds_its_world(bag):
    with BagReader(bag) as reader:
        assert world.from_yaml(reader.custom_data[world.BAG_KEY]) == world.load('scenario1')


def test_bag_replays(bag, tmp_path):
    out = tmp_path / 'replay'
    assert cli.main(['replay', str(bag), '--out', str(out), '--quiet']) == 0
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['frames_to_pipeline'] == 13 and summary['skipped_no_odometry'] == 0
    assert summary['pairs_processed'] >= 3
    assert summary['intrinsics_from_camera_info']['K'][0][2] == 127.5


def test_record_errors(tmp_path, capsys):
    assert cli.main(['sim', 'record', '--world', 'nowhere', '--out', str(tmp_path / 'b'),
                     '--quiet']) == 2
    assert 'no such world file' in capsys.readouterr().err
    (tmp_path / 'exists').mkdir()
    assert cli.main(['sim', 'record', '--world', 'scenario1', '--duration', '0.1',
                     '--out', str(tmp_path / 'exists'), '--quiet']) == 2
    assert 'exists already' in capsys.readouterr().err


@pytest.mark.parametrize('command', ['record', 'drive', 'batch'])
def test_a_size_too_large_to_render_is_an_argument_error(command, tmp_path, capsys):
    with pytest.raises(SystemExit):
        cli.main(['sim', command, '--size', '20000', '20000', '--out', str(tmp_path / 'b')])
    assert 'argument --size: expected 16 to 4096 px, got 20000' in capsys.readouterr().err
    assert cli.main(['sim', 'record', '--world', 'scenario1', '--size', '4096', '4096',
                     '--render-factor', '8', '--out', str(tmp_path / 'b'), '--quiet']) == 2
    assert 'a colour render of at most 16384 px a side' in capsys.readouterr().err
    assert not (tmp_path / 'b').exists()


def test_a_render_failure_leaves_no_bag(tmp_path, capsys, monkeypatch):
    from ipt_nav.sim import RenderError, record

    def no_context(sim):
        raise RenderError('offscreen rendering failed')
    monkeypatch.setattr(record, 'CameraRenderer', no_context)
    assert cli.main(['sim', 'record', '--world', 'scenario1', '--out', str(tmp_path / 'b'),
                     '--quiet']) == 2
    assert 'offscreen rendering failed' in capsys.readouterr().err
    assert not (tmp_path / 'b').exists()


@pytest.mark.parametrize('name', ['scenario1', 'scenario2', 'scenario3'])
def test_bundled_scenario_bags(name):
    path = Path(__file__).resolve().parent.parent / 'bags' / name
    with BagReader(path) as reader:
        assert reader.topics == TOPICS
        assert reader.message_counts['/ground_truth/labels'] == 31
        first = next(reader.messages(['/ground_truth/labels']))
    assert set(np.unique(image_to_array(first.msg))) == {0, 1, 2}


def test_wander_path_is_collision_free():
    for w in (world.load('scenario2'), world.random_world(3)):
        sim = Simulator(w)
        drive = Wanderer(0.15, seed=1)
        start = sim.true_pose()
        for _ in range(60 * 20):                      # 60 s at 20 Hz
            sim.set_command(*drive(sim, sim.time_s))
            sim.step(0.05)
        assert sim.collisions == 0
        assert math.dist(start[:2], sim.true_pose()[:2]) > 1.0
    # A box lower than the chassis, straight ahead: seen too.
    low = dict(BOX_AHEAD, obstacles=[dict(BOX_AHEAD['obstacles'][0], size=[0.6, 0.6, 0.03],
                                          pos=[-1.0, 0.0], yaw_deg=0)])
    sim = Simulator(world.from_dict(low))
    drive = Wanderer(0.15, seed=1)
    for _ in range(30 * 20):
        sim.set_command(*drive(sim, sim.time_s))
        sim.step(0.05)
    assert sim.collisions == 0


def _serialised(path):
    with BagReader(path) as reader:
        return [(m.topic, m.log_time_ns, bytes(reader.typestore.serialize_cdr(m.msg, m.msgtype)))
                for m in reader.messages(sorted(TOPICS))]


def test_the_same_seed_records_the_same_messages_and_another_seed_other_odometry(tmp_path):
    for name, seed in (('a', 3), ('b', 3), ('c', 4)):
        options = dataclasses.replace(TINY, camera_rate_hz=4.0, seed=seed)
        record(world.from_dict(BOX_AHEAD), tmp_path / name, options=options, duration_s=0.5,
               seed=seed)
    a, b, c = (_serialised(tmp_path / name) for name in 'abc')
    assert len(a) == 3 * 4 + 11 * 3 and a == b
    assert [m[:2] for m in c] == [m[:2] for m in a]
    differ = {topic for (topic, _, x), (_, _, y) in zip(a, c) if x != y}
    assert '/odom' in differ and '/camera/camera_info' not in differ


def test_recorded_headers_follow_rep_105_and_stamps_increase(bag):
    frames = {}
    with BagReader(bag) as reader:
        for m in reader.messages(sorted(TOPICS)):
            msg = m.msg
            if m.topic != '/clock':
                assert m.stamp_ns == m.log_time_ns
                frames.setdefault(m.topic, set()).add(
                    (msg.header.frame_id, getattr(msg, 'child_frame_id', None)))
            if m.msgtype == 'sensor_msgs/msg/Image':
                size = {'bgr8': 3, 'mono8': 1, '32FC1': 4}[msg.encoding]
                assert msg.step == msg.width * size and len(msg.data) == msg.step * msg.height
                assert msg.is_bigendian == 0
            frames.setdefault(m.topic + ' stamps', []).append(m.stamp_ns)
    optical = {('camera_optical_frame', None)}
    assert frames['/odom'] == {('odom', 'base_link')}
    assert frames['/ground_truth/pose'] == {('world', 'base_link')}
    assert frames['/camera/image_raw'] == frames['/camera/camera_info'] == optical
    assert frames['/ground_truth/labels'] == frames['/ground_truth/depth'] == optical
    for topic in TOPICS:
        stamps = frames[topic + ' stamps']
        assert stamps[0] == 0 and all(np.diff(stamps) > 0), topic


def test_odometry_turns_left_on_a_positive_yaw_rate_with_the_twist_in_base_link(bag):
    with BagReader(bag) as reader:
        odom = [m.msg for m in reader.messages(['/odom'])]
    x, y = (np.array([getattr(o.pose.pose.position, a) for o in odom]) for a in 'xy')
    yaw = np.array([2.0 * math.atan2(o.pose.pose.orientation.z, o.pose.pose.orientation.w)
                    for o in odom])
    v = np.array([o.twist.twist.linear.x for o in odom])
    w = np.array([o.twist.twist.angular.z for o in odom])
    # The scripted yaw rate 0.25 sin(2 pi t / 16) is positive for 8 s: a left turn (REP-103).
    assert (x[0], y[0], yaw[0]) == (-2.9, 0.0, 0.0)
    assert all(np.diff(x) > 0) and y[-1] > 0.01 and yaw[-1] > 0.2
    assert np.all(w[5:] > 0) and np.allclose(v[5:], 0.15, atol=0.005)
    dt = 0.05
    forward = (np.diff(x) * np.cos(yaw[:-1]) + np.diff(y) * np.sin(yaw[:-1])) / dt
    sideways = (-np.diff(x) * np.sin(yaw[:-1]) + np.diff(y) * np.cos(yaw[:-1])) / dt
    assert np.allclose(forward[5:], v[6:], atol=0.01) and np.all(np.abs(sideways) < 0.01)
    assert np.allclose(np.diff(yaw)[5:] / dt, w[6:], atol=0.02)


def test_odometry_reports_a_growing_planar_covariance_and_the_ground_truth_none(bag):
    with BagReader(bag) as reader:
        odom = [m.msg for m in reader.messages(['/odom'])]
        truth = [m.msg for m in reader.messages(['/ground_truth/pose'])]
    pose = np.array([o.pose.covariance for o in odom]).reshape(-1, 6, 6)
    twist = np.array([o.twist.covariance for o in odom]).reshape(-1, 6, 6)
    assert not pose[0, [0, 1, 5], [0, 1, 5]].any()            # the start pose is known
    var = pose[:, [0, 1, 5], [0, 1, 5]]
    assert np.all(np.diff(var, axis=0) >= 0) and np.all(var[-1] > 0)
    # 0.3 % per wheel over some 0.45 m: x to within about 1 mm (1 sigma), yaw to 6 mrad.
    assert 0.5e-3 < math.sqrt(var[-1, 0]) < 2e-3 and 2e-3 < math.sqrt(var[-1, 2]) < 1e-2
    assert np.all(pose[:, [2, 3, 4], [2, 3, 4]] == 1e6) and np.allclose(pose, pose.swapaxes(1, 2))
    assert np.all(twist[5:, 0, 0] > 0) and np.all(twist[:, [1, 2, 3, 4], [1, 2, 3, 4]] == 1e6)
    assert not any(np.any(t.pose.covariance) or np.any(t.twist.covariance) for t in truth)


def test_ground_truth_pixels_match_the_documented_camera_in_closed_form(bag):
    with BagReader(bag) as reader:
        first = {m.topic: m.msg for m in reader.messages(
            ['/ground_truth/labels', '/ground_truth/depth', '/camera/camera_info'])
            if m.stamp_ns == 0}
    intr = camera_info_to_intrinsics(first['/camera/camera_info'])
    f = 3.72 / (4.65e-3 * 4)                    # README: f = 3.72 mm, 4.65 um at 1024x768
    assert np.allclose(intr.K, [[f, 0, 127.5], [0, f, 95.5], [0, 0, 1]], rtol=1e-12)
    labels = image_to_array(first['/ground_truth/labels'])
    depth = np.frombuffer(bytes(first['/ground_truth/depth'].data), np.float32).reshape(192, 256)
    h, tilt = 0.43, math.radians(9.0)
    # Floor rows: 0.43 m below the camera, pitched 9 deg down, at the start pose (-2.9, 0, 0).
    for v in (125, 130, 180, 191):      # not the paper sheet, 1 mm thick
        y_n = (v - 95.5) / f
        assert np.all(labels[v] == 1)
        assert depth[v] == pytest.approx(h / (y_n * math.cos(tilt) + math.sin(tilt)), abs=1e-3)
    assert not (labels[:int(95.5 - f * math.tan(tilt)) + 1] == 1).any()     # the horizon
    # The front face of the first box, (-1.2, 0.25), 0.45 m deep, turned 15 deg.
    c, yaw = np.array([-1.2, 0.25]), math.radians(15.0)
    n = np.array([math.cos(yaw), math.sin(yaw)])
    C = np.array([-2.9, 0.0, h])
    for v, u in ((90, 88), (110, 104), (110, 120)):
        x_n, y_n = (u - 127.5) / f, (v - 95.5) / f
        ray = np.array([math.cos(tilt) - y_n * math.sin(tilt), -x_n,
                        -math.sin(tilt) - y_n * math.cos(tilt)])
        lam = (-0.225 - (C[:2] - c) @ n) / (ray[:2] @ n)   # ray = optical axis + offsets
        assert labels[v, u] == 2 and depth[v, u] == pytest.approx(lam, abs=1e-3)


def test_an_interrupted_record_closes_the_bag_of_the_frames_so_far(tmp_path):
    def ctrl_c(frames, t_s):
        if frames == 2:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        record(world.from_dict(BOX_AHEAD), tmp_path / 'b', options=TINY, duration_s=5.0,
               progress=ctrl_c)
    with BagReader(tmp_path / 'b') as reader:
        assert reader.message_counts['/camera/image_raw'] == 2
        assert reader.message_counts['/odom'] == 21


def test_the_ground_truth_twist_is_the_true_motion_when_the_wheels_slip(tmp_path):
    # Straight into the box 1.1 m ahead: blocked after about 3 s, the wheels spin on.
    summary = record(world.from_dict(BOX_AHEAD), tmp_path / 'b', options=TINY,
                     path='scripted', duration_s=6.0, speed_m_s=0.3)
    assert summary['collisions'] >= 1
    with BagReader(tmp_path / 'b') as reader:
        truth = [m.msg for m in reader.messages(['/ground_truth/pose'])]
    x, y = (np.array([getattr(p.pose.pose.position, a) for p in truth]) for a in 'xy')
    yaw = np.array([2.0 * math.atan2(p.pose.pose.orientation.z, p.pose.pose.orientation.w)
                    for p in truth])
    forward = (np.diff(x) * np.cos(yaw[1:]) + np.diff(y) * np.sin(yaw[1:])) / 0.05
    v = np.array([p.twist.twist.linear.x for p in truth])
    w = np.array([p.twist.twist.angular.z for p in truth])
    # Driving free, then standing against the box for the last second.
    assert np.allclose(v[10:40], forward[9:39], atol=0.01) and abs(w[10:40]).max() < 0.3
    assert np.abs(forward[-20:]).max() < 0.01 and np.abs(v[-20:]).max() < 0.02
    assert np.abs(w[-20:]).max() < 0.06             # contact chatter; the wheels: > 0.1 rad/s
    # The summary's distance is the true path length; /odom has the wheels' speed, spinning on.
    assert summary['distance_m'] == pytest.approx(np.hypot(np.diff(x), np.diff(y)).sum())
    with BagReader(tmp_path / 'b') as reader:
        odom = [m.msg for m in reader.messages(['/odom'])]
    assert np.all(np.array([o.twist.twist.linear.x for o in odom[-20:]]) > 0.02)


def test_the_wanderer_turns_to_the_freer_side_and_stops_short_of_an_obstacle():
    def fake(near_m, left_m, right_m):
        def distance(bearing, height_m):
            return near_m if abs(bearing) < 0.2 else left_m if bearing > 0 else right_m
        return SimpleNamespace(ray_distance=distance)

    for left, right, turn in ((3.0, 1.0, 1.0), (1.0, 3.0, -1.0)):
        # 0.65 m ahead: 0.4 m from the front, inside the clearance: slow, turning away.
        drive = Wanderer(0.2, seed=0)
        assert drive(fake(0.65, left, right), 0.0) == pytest.approx((0.06, 0.6 * turn))
        # 0.5 m: closer than 0.35 m to the front: turning in place, the same way.
        assert drive(fake(0.5, right, left), 0.1) == pytest.approx((0.0, 0.6 * turn))
        # Clear beyond clearance + 0.3 m: the turn ends, then on at speed, a small yaw rate.
        assert drive(fake(5.0, 5.0, 5.0), 0.2) == pytest.approx((0.06, 0.0))
        v, w = drive(fake(5.0, 5.0, 5.0), 0.3)
        assert v == 0.2 and 0.0 < abs(w) <= 0.4


def test_a_mono_bag_holds_the_grey_of_the_colour_image(tmp_path):
    for name, mono in (('bgr', False), ('mono', True)):
        record(world.from_dict(BOX_AHEAD), tmp_path / name, options=TINY, duration_s=0.0,
               mono=mono)
    images = []
    for name in ('bgr', 'mono'):
        with BagReader(tmp_path / name) as reader:
            images.append(image_to_array(next(reader.messages(['/camera/image_raw'])).msg))
    bgr, grey = images
    assert grey.shape == (16, 16) and bgr[..., 0].mean() != bgr[..., 2].mean()
    assert np.array_equal(grey, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
