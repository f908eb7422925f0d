"""``ipt_nav sim record``: a labelled bag with every topic that ``ipt_nav replay`` reads."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from simworlds import BOX_AHEAD
from ipt_nav import cli
from ipt_nav.bag import BagReader
from ipt_nav.messages import camera_info_to_intrinsics, image_to_array
from ipt_nav.sim import world
from ipt_nav.sim.model import Simulator
from ipt_nav.sim.record import Wanderer

TOPICS = {'/camera/image_raw': 'sensor_msgs/msg/Image',
          '/camera/camera_info': 'sensor_msgs/msg/CameraInfo',
          '/odom': 'nav_msgs/msg/Odometry', '/clock': 'rosgraph_msgs/msg/Clock',
          '/ground_truth/labels': 'sensor_msgs/msg/Image',
          '/ground_truth/depth': 'sensor_msgs/msg/Image',
          '/ground_truth/pose': 'nav_msgs/msg/Odometry'}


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
