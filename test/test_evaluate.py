"""ipt_nav eval / train on small synthetic bags with ground-truth labels."""

import argparse
import json
import math
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Dict

import numpy as np
import pytest

from cliutil import one_error_line
from ipt_nav import classifier, cli, evaluate, metrics, occupancy, replay, synth
from ipt_nav.bag import BagReader, BagWriter
from ipt_nav.camera import camera_model
from ipt_nav.config import Config, ConfigError
from ipt_nav.params import load_params_file
from ipt_nav.geometry import world_to_base
from ipt_nav.messages import camera_info_to_intrinsics
from ipt_nav.metrics import table1_row
from ipt_nav.sim import world

NS = 1_000_000_000
STEP_M = 0.035        # forward motion per frame: every frame closes a pair [m]
SCENES = {
    'a': synth.Scene(boxes=(synth.Box(1.0, 0.15, 0.0, 0.3, 0.3, 0.4, texture_seed=3),
                            synth.Box(1.6, -0.5, 0.3, 0.4, 0.3, 0.6, texture_seed=5)),
                     flat_items=(synth.FlatItem(0.8, -0.3, 0.2, 0.3, 0.21),)),
    'b': synth.Scene(boxes=(synth.Box(1.2, -0.2, 0.5, 0.35, 0.3, 0.5, texture_seed=8),),
                     cylinders=(synth.Cylinder(1.4, 0.45, 0.12, 0.8, texture_seed=2),),
                     floor_seed=4),
}


def write_mono8_labels(writer, stamp, labels):
    writer.write_image(evaluate.LABELS_TOPIC, stamp, labels, 'mono8')


def write_bag(path, scene, n_frames=5, label_frames=None, depth=False,
              write_labels=write_mono8_labels, world_yaml=None, true_poses=False,
              encoding='mono8'):
    camera = synth.paper_camera()
    label_frames = range(n_frames) if label_frames is None else label_frames
    with BagWriter(path) as writer:
        if world_yaml is not None:
            writer.set_custom_data(world.BAG_KEY, world_yaml)
        writer.write_camera_info('/camera/camera_info', NS, camera.intrinsics)
        for i in range(n_frames):
            stamp = NS + i * NS // 2
            pose = (STEP_M * i, 0.0, 0.0)
            r = synth.render(camera, pose, scene, supersample=1)
            writer.write_odometry('/odom', stamp, pose)
            if true_poses:
                writer.write_odometry(evaluate.POSE_TOPIC, stamp, pose, frame_id='world')
            image = r.gray if encoding == 'mono8' else np.dstack((r.gray,) * 3)
            writer.write_image('/camera/image_raw', stamp, image, encoding)
            if i in label_frames:
                write_labels(writer, stamp, r.labels)
            if depth:
                writer.write_image(evaluate.DEPTH_TOPIC, stamp, r.depth, '32FC1')


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    root = tmp_path_factory.mktemp('bags')
    paths = {}
    for name, scene in SCENES.items():
        paths[name] = str(root / name)
        write_bag(paths[name], scene, label_frames=range(1, 5) if name == 'a' else None,
                  depth=name == 'b')
    return paths


def strict_json(path):
    """Parse a JSON file, failing on NaN and Infinity (not JSON)."""
    def reject(token):
        raise ValueError(f'{path} holds {token}')
    return json.loads(Path(path).read_text(), parse_constant=reject)


def run(argv):
    parser = argparse.ArgumentParser()
    evaluate.add_parser(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_feature_truth_rounds_and_clips():
    labels = np.array([[0, 1, 2], [2, 2, 1]], np.uint8)
    uv = np.array([[0.4, 0.4], [1.6, 0.2], [5.0, 9.0], [-3.0, 0.6]])
    assert list(evaluate.feature_truth(labels, uv)) == [0, 2, 1, 2]
    labels = np.ones((5, 6), np.uint8)
    labels[:, 4:] = 2
    uv = np.array([[0.0, 2.0], [2.0, 2.0], [3.0, 2.0], [4.0, 2.0], [5.0, 2.0]])
    assert list(evaluate.feature_truth(labels, uv, margin_px=1)) == [1, 1, 0, 0, 2]


def test_a_margin_beyond_the_image_is_the_whole_image():
    # From max(H, W) - 1 on, every pixel pair is within the margin: a huge one must not
    # build a huge kernel.
    labels = np.ones((12, 16), np.uint8)
    labels[0, 0] = 2
    uv = np.array([[15.0, 11.0], [3.0, 4.0]])
    assert evaluate.feature_truth(labels, uv, 14).tolist() == [1, 0]
    for margin in (15, 10 ** 6):
        assert evaluate.feature_truth(labels, uv, margin).tolist() == [0, 0]


def test_contact_errors_against_the_true_contact_line():
    # A box whose front face is 1.1 m ahead, from y -0.3 to 0.3 m: the true contact line.
    camera = synth.paper_camera()
    scene = synth.Scene(boxes=(synth.Box(1.2, 0.0, 0.0, 0.2, 0.6, 0.3),))
    r = synth.render(camera, (0.0, 0.0, 0.0), scene, supersample=1)
    line = evaluate.true_contacts(camera, r.labels, r.depth)
    assert np.allclose(line[:, 0], 1.1, atol=0.01) and np.all(np.abs(line[:, 1]) <= 0.31)
    assert line[:, 1].min() < -0.25 and line[:, 1].max() > 0.25
    # On the line; 5 cm beside its end (bearing and range off); a phantom 0.6 m away.
    points = np.array([[1.1, 0.0], [1.1, 0.35], [0.5, -0.6]])
    contacts = occupancy.contact_points(camera, np.zeros((0, 2)), Config(),
                                        np.zeros((3, 2)), points)
    err, bearing, true_rng, matched, roi, tri, end = evaluate.contact_errors(contacts, line)
    assert matched.tolist() == [True, True, False] and tri.all() and not end.any()
    assert abs(err[0]) < 0.02 and abs(bearing[0]) < 0.01
    true_end = np.array([1.1, line[:, 1].max()])
    assert bearing[1] == pytest.approx(math.atan2(0.35, 1.1) - math.atan2(*true_end[::-1]),
                                       abs=0.005) and bearing[1] > 0.03
    assert true_rng[1] == pytest.approx(np.hypot(*true_end), abs=0.01)
    # No visible foot: every contact is unmatched, none is dropped.
    err, _, _, matched, *_ = evaluate.contact_errors(contacts, np.zeros((0, 2)))
    assert len(err) == 3 and np.all(np.isnan(err)) and not matched.any()


def test_contact_summary_uses_the_shared_median_p90(monkeypatch):
    one = np.ones(1)
    errors = evaluate.ContactErrors(0.1 * one, 0.0 * one, one, one > 0, one > 0, one < 0,
                                    one < 0)
    pair = evaluate.ScoredPair('bag', 1, 0, 0.1, 1, one, one.astype(np.int8), one > 0,
                               one.astype(np.int8), one, {'contacts': errors})
    monkeypatch.setattr(metrics, 'median_p90', lambda values: {'median': 7.0, 'p90': 8.0})
    out = evaluate.contact_summary([pair])['roi_traced']
    assert out['range_abs_err_m'] == out['range_rel_err'] == out['bearing_abs_err_deg'] == \
        {'median': 7.0, 'p90': 8.0}


def test_contact_errors_against_the_footprints_of_a_known_world():
    # The robot at (1, 0.5) faces +y; a 0.4 m box centred at (1, 2): its near face is
    # 1.3 m ahead in base_link, from y -0.2 to 0.2 m.
    w = world.from_dict({'size_m': [6.0, 6.0], 'walls': False,
                         'robot': {'start': [1, 0.5, 90]},
                         'obstacles': [{'type': 'box', 'pos': [1.0, 2.0],
                                        'size': [0.4, 0.4, 0.5]}]})
    truth = world_to_base(world.outline(w), (1.0, 0.5, math.pi / 2))
    points = np.array([[1.35, 0.0], [1.3, 0.3], [0.5, -0.6]])
    contacts = occupancy.contact_points(synth.paper_camera(), np.zeros((0, 2)), Config(),
                                        np.zeros((3, 2)), points)
    err, bearing, true_rng, matched, *_ = evaluate.contact_errors(contacts, truth)
    assert matched.tolist() == [True, True, False]
    assert err[0] == pytest.approx(0.05, abs=0.005) and abs(bearing[0]) < 0.005
    # Beside the face: the nearest footprint point is its corner (1.3, 0.2).
    assert true_rng[1] == pytest.approx(math.hypot(1.3, 0.2), abs=0.005)
    assert bearing[1] == pytest.approx(math.atan2(0.3, 1.3) - math.atan2(0.2, 1.3), abs=0.005)


@pytest.mark.parametrize('name', ['scenario1', 'scenario2', 'scenario3'])
def test_bundled_bags_hold_the_world_their_depth_shows(name):
    # The true contact line seen in the depth images lies on the footprints of the world
    # kept in the bag's metadata, placed by the true poses: the two truths agree.
    bag = str(Path(__file__).resolve().parent.parent / 'bags' / name)
    with BagReader(bag) as reader:
        kept = evaluate.bag_world(reader)
        poses = evaluate.read_poses(reader, evaluate.POSE_TOPIC)
        labels = evaluate.read_images(reader, evaluate.LABELS_TOPIC, evaluate.labels_to_array)
        depths = evaluate.read_images(reader, evaluate.DEPTH_TOPIC, evaluate.depth_to_array)
        info = next(reader.messages(['/camera/camera_info'])).msg
    assert kept == world.load(name)
    camera = camera_model(Config(), 256, 192, camera_info_to_intrinsics(info))
    outline = world.outline(kept)
    for stamp in sorted(labels)[::6]:
        line = evaluate.true_contacts(camera, labels[stamp], depths[stamp])
        truth = world_to_base(outline, poses.pose_at(stamp, 0.1))
        gap = np.sqrt(((line[:, None] - truth[None]) ** 2).sum(axis=2)).min(axis=1)
        assert len(line) > 100 and np.percentile(gap, 99) < 0.02, (stamp, gap.max())


# Scene 'b' as a simulator world (odometry frame = world frame in these bags).
WORLD_B = world.to_yaml(world.from_dict({
    'size_m': [6.0, 4.0], 'walls': False, 'robot': {'start': [0, 0, 0]},
    'obstacles': [{'type': 'box', 'pos': [1.2, -0.2], 'size': [0.35, 0.3, 0.5],
                   'yaw_deg': math.degrees(0.5)},
                  {'type': 'cylinder', 'pos': [1.4, 0.45], 'radius': 0.12, 'height': 0.8}]}))


def test_eval_scores_contacts_against_the_world_a_bag_holds(tmp_path, capsys):
    path = str(tmp_path / 'w')
    write_bag(path, SCENES['b'], n_frames=6, depth=True, world_yaml=WORLD_B, true_poses=True)
    result = evaluate.evaluate([path], Config())
    assert result['frames'][path]['world'] and result['frames'][path]['depth']
    line, feet = result['contacts'], result['contacts_footprints']
    assert feet['all']['n'] == line['all']['n'] > 0
    # Every foot is on the footprints, visible or not: nothing matches the line that
    # misses them, and the contacts on them are accurate.
    assert feet['all']['n_unmatched'] <= line['all']['n_unmatched']
    assert feet['all']['n_unmatched'] < feet['all']['n']
    assert feet['all']['range_abs_err_m']['median'] < 0.05
    assert run(['eval', path, '--out', str(tmp_path / 'e')]) == 0
    assert 'from the obstacle footprints' in capsys.readouterr().out
    # The .mcap file alone, without its metadata.yaml, holds the world too.
    alone = tmp_path / 'alone.mcap'
    alone.write_bytes(next(Path(path).glob('*.mcap')).read_bytes())
    assert evaluate.evaluate([str(alone)], Config())['contacts_footprints'] == feet
    # Without true poses the world cannot be placed: no footprint scores, no error.
    write_bag(tmp_path / 'np', SCENES['b'], n_frames=3, world_yaml=WORLD_B)
    result = evaluate.evaluate([str(tmp_path / 'np')], Config())
    assert result['contacts_footprints'] is None
    assert not result['frames'][str(tmp_path / 'np')]['world']
    capsys.readouterr()
    assert run(['eval', str(tmp_path / 'np'), '--world', 'scenario1', '--out',
                str(tmp_path / 'e1')]) == 0
    assert 'warning: --world scenario1 given, but no bag has true poses' in \
        capsys.readouterr().err
    # A bag without its world takes one from --world.
    bare = str(tmp_path / 'bare')
    write_bag(bare, SCENES['b'], n_frames=6, depth=True, true_poses=True)
    (tmp_path / 'b.yaml').write_text(WORLD_B)
    assert evaluate.evaluate([bare], Config())['contacts_footprints'] is None
    assert run(['eval', bare, '--world', str(tmp_path / 'b.yaml'),
                '--out', str(tmp_path / 'e2')]) == 0
    assert json.loads((tmp_path / 'e2' / 'eval.json').read_text())['contacts_footprints'] == feet
    assert run(['eval', bare, '--world', 'nowhere', '--out', str(tmp_path / 'e3')]) == 2
    assert 'no such world file' in capsys.readouterr().err
    # A bag that holds its world keeps it: --world only fills in for bags without.
    assert evaluate.evaluate([path], Config(), world=world.load('scenario1'))[
        'contacts_footprints'] == feet


def test_a_broken_stored_world_is_a_one_line_error(tmp_path, capsys):
    path = str(tmp_path / 'bad')
    write_bag(path, SCENES['b'], n_frames=3, world_yaml='size_m: [5, 4\n', true_poses=True)
    metadata = tmp_path / 'mapping' / 'metadata.yaml'
    write_bag(metadata.parent, SCENES['b'], n_frames=3, world_yaml='x', true_poses=True)
    # Hand-edited metadata: the world as a YAML mapping, not as the text of one.
    text = metadata.read_text()
    metadata.write_text(text.replace(f'{world.BAG_KEY}: x', f'{world.BAG_KEY}: {{size_m: 1}}'))
    for bag, message in ((path, f'custom_data {world.BAG_KEY} is not valid YAML'),
                         (str(metadata.parent), 'is not a YAML text but a dict')):
        assert run(['eval', bag, '--out', str(tmp_path / 'e')]) == 2
        assert message in one_error_line(capsys.readouterr().err, 'eval')
    # Training needs no world: it does not read it.
    assert run(['train', path, '--out', str(tmp_path / 't.yaml')]) == 0


def _documented_keys(section: str) -> set:
    """Return the ``key``: names of one bulleted section of ipt_nav.evaluate's docstring.

    The top-level names only: a bullet's first, or one after a semicolon.
    """
    doc = evaluate.__doc__
    text = doc[doc.index(section):]
    text = text[:text.index('\n\n', text.index('\n- '))]
    return set(re.findall(r'(?:^- |;\s+)``(\w+)``:', text, re.MULTILINE))


def test_eval_writes_documented_json(bags, tmp_path, capsys):
    assert 'ipt_nav.evaluate' in cli.TOOL_MODULES
    out = tmp_path / 'eval'
    assert run(['eval', bags['a'], bags['b'], '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'FPAF/N' in text and 'all' in text
    result = json.loads((out / 'eval.json').read_text())
    assert set(result) == _documented_keys('``eval.json`` fields:')
    fa = result['frames'][bags['a']]
    # 5 frames, 4 pairs; the first pair's newer frame (1) has labels, all 4 do.
    assert fa['pairs_processed'] == 4 and fa['pairs_scored'] == 4
    assert result['frames'][bags['b']]['pairs_scored'] == 4
    assert len(result['pairs']) == 8
    overall = result['overall']
    assert set(overall) == {'all', 'below_horizon', 'zone0', 'zone1', 'zone2', 'zone3'}
    n = overall['all']['n']
    assert n == sum(f['features_scored'] for f in result['frames'].values()) > 200
    assert n == sum(overall[f'zone{z}']['n'] for z in range(4))
    below = overall['below_horizon']
    assert below['n'] == n - overall['zone3']['n'] > 0
    assert below['refined']['tp'] == sum(overall[f'zone{z}']['refined']['tp'] for z in range(3))
    assert 'below the horizon (zones 0-2)' in text
    for v in evaluate.VARIANTS:
        c = overall['all'][v]
        assert c['tp'] + c['fp'] + c['tn'] + c['fn'] + c['unclassified'] == n
    assert overall['all']['single']['unclassified'] == 0
    # Paper mode with refinement: the pipeline's labels are the refined ones.
    assert overall['all']['pipeline'] == overall['all']['refined']
    assert 0.5 < overall['all']['auc'] <= 1.0
    assert set(result['overall_table']) == {'N', 'FP/N', 'AUC', 'FallOut', 'Recall',
                                            'FPAF/N', 'FallOut_ref', 'Recall_ref', 'Uncl/N'}
    pair_roc = result['pairs'][0]['roc']
    assert len(pair_roc['fpr']) == len(pair_roc['tpr']) == len(pair_roc['beta_mm'])
    assert pair_roc['auc'] == result['pairs'][0]['table']['AUC']
    roc = result['roc']['all']
    assert roc['fpr'][0] == 0 and roc['tpr'][-1] == 1 and roc['beta_mm'][0] == 'inf'
    assert set(result['histograms']) == {'zone0', 'zone1', 'zone2'}
    h = result['histograms']['zone1']
    assert len(h['bin_edges_mm']) == len(h['tp']) + 1
    assert {'features', 'matching', 'classification'} <= set(result['timings_ms'])
    assert result['frames'][bags['b']]['depth'] and not result['frames'][bags['a']]['depth']
    assert not result['frames'][bags['b']]['world'] and result['contacts_footprints'] is None
    c = result['contacts']
    assert c['all']['n'] >= c['roi']['n'] == \
        c['roi_traced']['n'] + c['roi_triangulated']['n'] + c['roi_floor_end']['n']
    assert set(c['all']) == {'n', 'n_unmatched', 'range_abs_err_m', 'range_rel_err',
                             'range_bias_m', 'bearing_abs_err_deg'}
    assert 0 <= c['all']['n_unmatched'] < c['all']['n']
    for name in ('roc.png', 'roc_pairs.png', 'histograms.png'):
        assert (out / name).read_bytes()[:4] == b'\x89PNG'
    assert 'all' in (out / 'table.txt').read_text()
    assert len((out / 'pairs.txt').read_text().splitlines()) == 9


def test_eval_skips_unlabelled_pairs_and_reports_missing_topic(bags, tmp_path, capsys):
    cfg = Config()
    pairs, frames, _ = evaluate.score_bag(bags['a'], cfg, max_frames=5)
    assert frames['pairs_without_labels'] == 0
    write_bag(tmp_path / 'c', SCENES['a'], n_frames=3, label_frames=(0, 1))
    pairs, frames, _ = evaluate.score_bag(str(tmp_path / 'c'), cfg)
    assert frames['pairs_processed'] == 2 and frames['pairs_without_labels'] == 1
    assert [p.stamp_ns for p in pairs] == [NS + NS // 2]
    assert run(['eval', str(tmp_path / 'c'), '--labels-topic', '/nope', '--out',
                str(tmp_path / 'x')]) == 2
    assert '/nope' in capsys.readouterr().err


def raw_labels(encoding, n_bytes=None):
    """Make a ``write_labels`` of the label bytes as ``encoding`` (the first ``n_bytes`` only)."""
    def write(writer, stamp, labels):
        h, w = labels.shape
        msg = writer.typestore.types['sensor_msgs/msg/Image'](
            header=writer.header(stamp, 'cam'), height=h, width=w, encoding=encoding,
            is_bigendian=0, step=w, data=labels.ravel()[:n_bytes])
        writer.write_message(evaluate.LABELS_TOPIC, stamp, msg)
    return write


BAD_LABELS = {
    'float': (lambda writer, stamp, labels: writer.write_image(
        evaluate.LABELS_TOPIC, stamp, labels.astype(np.float32), '32FC1'),
        "label image encoding '32FC1' is not mono8 or 8UC1"),
    'mono16': (lambda writer, stamp, labels: writer.write_image(
        evaluate.LABELS_TOPIC, stamp, labels.astype(np.uint16), 'mono16'),
        "label image encoding 'mono16' is not mono8 or 8UC1"),
    'truncated': (raw_labels('mono8', 1000), 'data has 1000 bytes, expected step * height'),
    'values': (lambda writer, stamp, labels: write_mono8_labels(
        writer, stamp, np.where(labels == 2, 255, labels).astype(np.uint8)),
        'label pixels hold 255, expected only 0 (unknown), 1 (floor) or 2 (obstacle)'),
    'many values': (lambda writer, stamp, labels: write_mono8_labels(
        writer, stamp, np.vstack([np.arange(256) % 253 + 3, labels[1:]]).astype(np.uint8)),
        '256 label pixels hold 3, 4, 5, 6, 7 and 248 other values, expected only 0'),
    'five values': (lambda writer, stamp, labels: write_mono8_labels(
        writer, stamp, np.vstack([np.arange(256) % 5 + 3, labels[1:]]).astype(np.uint8)),
        '256 label pixels hold 3, 4, 5, 6, 7, expected only 0'),
    'size': (lambda writer, stamp, labels: write_mono8_labels(writer, stamp, labels[::2, ::2]),
             '128x96 label image, expected the camera image size 256x192'),
}


@pytest.mark.parametrize('kind', sorted(BAD_LABELS))
def test_bad_label_images_are_one_line_errors(kind, tmp_path, capsys):
    write_labels, message = BAD_LABELS[kind]
    bag = str(tmp_path / 'bag')
    write_bag(bag, SCENES['a'], n_frames=3, write_labels=write_labels)
    for tool, out in (('eval', 'out'), ('train', 'out.yaml')):
        assert run([tool, bag, '--out', str(tmp_path / out)]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(
            f'ipt_nav {tool}: error: {evaluate.LABELS_TOPIC} at stamp '), err
        assert message in err[0]


def test_a_depth_image_of_another_size_is_a_one_line_error(tmp_path, capsys):
    # As a label image of another size: the true contact line cannot be drawn from it,
    # and eval.json must not say 'depth' while no contact was scored against it.
    camera = synth.paper_camera()
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.write_camera_info('/camera/camera_info', NS, camera.intrinsics)
        for i in range(3):
            stamp = NS + i * NS // 2
            pose = (STEP_M * i, 0.0, 0.0)
            r = synth.render(camera, pose, SCENES['a'], supersample=1)
            writer.write_odometry('/odom', stamp, pose)
            writer.write_image('/camera/image_raw', stamp, r.gray, 'mono8')
            write_mono8_labels(writer, stamp, r.labels)
            writer.write_image(evaluate.DEPTH_TOPIC, stamp,
                               np.ascontiguousarray(r.depth[::2, ::2]), '32FC1')
    assert run(['eval', str(bag), '--out', str(tmp_path / 'out')]) == 2
    line = one_error_line(capsys.readouterr().err, 'eval')
    assert f'{evaluate.DEPTH_TOPIC} at stamp ' in line and '128x96' in line, line


def test_depth_rows_shorter_than_the_width_or_data_shorter_than_the_rows_are_errors():
    depth = np.arange(12, dtype='<f4').reshape(3, 4)

    def msg(step, data):
        return SimpleNamespace(encoding='32FC1', height=3, width=4, step=step, data=data,
                               is_bigendian=False)
    # Rows padded to 20 bytes: read through the step.
    padded = np.zeros((3, 5), '<f4')
    padded[:, :4] = depth
    assert np.array_equal(evaluate.depth_to_array(msg(20, padded.tobytes())), depth)
    # A step under 4 bytes per pixel, with data enough for it; data short of the rows.
    for step, data in ((12, depth.tobytes()), (16, depth.tobytes()[:-1])):
        with pytest.raises(evaluate.BagError, match=f'4x3 32FC1 depth image: step {step}'):
            evaluate.depth_to_array(msg(step, data))


def test_eval_does_not_turn_in_place_after_a_stop(tmp_path):
    # A wall 0.6 m ahead stops the robot from the second pair on. The recorded robot drives
    # on, so eval's pipeline keeps stopping (blocked) and scoring, and never turns in place
    # (which it would report as ok, turning).
    bag = str(tmp_path / 'wall')
    write_bag(bag, synth.Scene(boxes=(synth.Box(0.75, 0.0, 0.0, 0.3, 1.2, 0.5,
                                                texture_seed=3),)), n_frames=6)
    pairs, frames, _ = evaluate.score_bag(bag, Config())
    assert len(pairs) == 5
    assert frames['statuses'] == {'first_frame': 1, 'ok': 1, 'blocked': 4}


def test_max_frames_reads_the_truth_only_as_far_as_those_frames(tmp_path, capsys):
    # The 4th frame's label image is broken: with --max-frames 3 eval never reads it.
    def labels(writer, stamp, truth):
        broken = stamp == NS + 3 * NS // 2
        write_mono8_labels(writer, stamp, truth[::2, ::2] if broken else truth)
    bag = str(tmp_path / 'bag')
    write_bag(bag, SCENES['a'], n_frames=4, write_labels=labels, depth=True, true_poses=True)
    assert run(['eval', bag, '--max-frames', '3', '--out', str(tmp_path / 'e')]) == 0
    assert run(['eval', bag, '--out', str(tmp_path / 'f')]) == 2
    assert '128x96 label image' in capsys.readouterr().err
    with BagReader(bag) as reader:
        until_ns = replay.read_bound_ns(reader, '/camera/image_raw', Config(), 3)
        assert until_ns == NS + NS + int(Config().odom_tolerance_s * NS)
        assert sorted(evaluate.read_images(reader, evaluate.DEPTH_TOPIC, evaluate.depth_to_array,
                                           until_ns)) == [NS + i * NS // 2 for i in range(3)]
        assert len(evaluate.read_poses(reader, evaluate.POSE_TOPIC, until_ns)) == 3


def test_8uc1_labels_score_like_mono8(bags, tmp_path):
    write_bag(tmp_path / 'bag', SCENES['a'], write_labels=raw_labels('8UC1'))
    frames = evaluate.score_bag(str(tmp_path / 'bag'), Config())[1]
    assert frames['features_scored'] > 0
    assert frames['features_scored'] == evaluate.score_bag(bags['a'], Config())[1][
        'features_scored']


def test_colour_camera_images_score_like_mono8(bags, tmp_path):
    # The (H, W, 3) image has the labels' (H, W) size.
    write_bag(tmp_path / 'bag', SCENES['a'], label_frames=range(1, 5), encoding='bgr8')
    frames = evaluate.score_bag(str(tmp_path / 'bag'), Config())[1]
    assert frames['features_scored'] > 0
    assert frames == evaluate.score_bag(bags['a'], Config())[1]


def test_eval_json_stays_valid_without_obstacles(tmp_path):
    # A floor-only bag: no zone has an obstacle, so no ROC curve is defined.
    write_bag(tmp_path / 'floor', synth.Scene(), n_frames=3)
    evaluate.evaluate([str(tmp_path / 'floor')], Config(), str(tmp_path / 'out'))
    result = strict_json(tmp_path / 'out' / 'eval.json')
    for part in ('all', 'zone0', 'zone1', 'zone2'):
        roc = result['roc'][part]
        assert roc['n_pos'] == 0 and roc['n_neg'] > 0, part
        assert roc['fpr'] == roc['tpr'] == roc['beta_mm'] == [] and roc['auc'] is None
    assert (tmp_path / 'out' / 'roc.png').read_bytes()[:4] == b'\x89PNG'


def write_far_odometry_bag(path, n_frames=3):
    """Labelled images whose odometry is 100 s after each of them: no image gets a pose."""
    with BagWriter(path) as writer:
        for i in range(n_frames):
            stamp = NS + i * NS // 2
            writer.write_odometry('/odom', stamp + 100 * NS, (STEP_M * i, 0.0, 0.0))
            writer.write_image('/camera/image_raw', stamp, np.zeros((12, 16), np.uint8), 'mono8')
            write_mono8_labels(writer, stamp, np.ones((12, 16), np.uint8))


@pytest.mark.parametrize('command', ['eval', 'train'])
def test_no_frame_reaching_the_pipeline_is_explained(command, tmp_path, capsys):
    write_far_odometry_bag(tmp_path / 'far')
    code = run([command, str(tmp_path / 'far'), '--out', str(tmp_path / 'out.yaml')])
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f'ipt_nav {command}: error: no feature could be scored'), err
    assert f"{tmp_path / 'far'}: no odometry within 0.2 s of any of the 3 images" in err


def test_bag_labels_are_the_shortest_distinguishing_path_ends():
    assert evaluate.bag_labels(['x/a/bag', 'y/a/bag', 'bags/s1', '/abs/bags/s1', 'c', 'c/']) == {
        'x/a/bag': 'x/a/bag', 'y/a/bag': 'y/a/bag', 'bags/s1': 'bags/s1',
        '/abs/bags/s1': 'abs/bags/s1', 'c': 'c', 'c/': 'c/'}
    assert evaluate.bag_labels(['bags/s1', 'bags/s2']) == {'bags/s1': 's1', 'bags/s2': 's2'}


def test_bags_sharing_a_name_keep_their_rows(tmp_path, capsys):
    write_bag(tmp_path / 'd1' / 'bag', SCENES['a'], n_frames=3)
    write_bag(tmp_path / 'd2' / 'bag', synth.Scene(), n_frames=3)     # floor only: no AUC
    bags = [str(tmp_path / 'd1' / 'bag'), str(tmp_path / 'd2' / 'bag')]
    assert run(['eval', *bags, '--out', str(tmp_path / 'out')]) == 0
    assert 'mean AUC over 2 of 4 pairs' in capsys.readouterr().out
    rows = [line.split()[0] for line in (tmp_path / 'out' / 'table.txt').read_text().splitlines()]
    assert rows == ['scene', 'd1/bag', 'd2/bag', 'all', 'below', 'scene', 'd1/bag', 'd2/bag',
                    'all']
    pairs = (tmp_path / 'out' / 'pairs.txt').read_text().splitlines()[1:]
    assert [line.split('@')[0] for line in pairs] == ['d1/bag', 'd1/bag', 'd2/bag', 'd2/bag']
    assert run(['eval', bags[0], bags[0] + '/', '--out', str(tmp_path / 'x')]) == 2
    assert f'error: bag {bags[0]} is given twice' in capsys.readouterr().err
    # Its storage file opens the same bag: every feature was scored twice.
    mcap = str(tmp_path / 'd1' / 'bag' / 'bag.mcap')
    assert run(['train', mcap, bags[0], '--out', str(tmp_path / 'x.yaml')]) == 2
    assert f'error: bag {mcap} is given twice' in capsys.readouterr().err


def test_eval_modes_side_by_side(bags, tmp_path, capsys):
    out = tmp_path / 'modes'
    assert run(['eval', bags['b'], '--modes', 'paper,signed', '--max-frames', '3',
                '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'modes side by side' in text and 'signed' in text.splitlines()[-2]
    paper = json.loads((out / 'paper' / 'eval.json').read_text())
    signed = json.loads((out / 'signed' / 'eval.json').read_text())
    assert signed['classifier']['classifier_mode'] == 'signed'
    assert paper['overall']['all']['n'] == signed['overall']['all']['n']
    assert run(['eval', bags['b'], '--modes', 'best', '--out', str(out)]) == 2
    # A bad mode after a good one fails before anything is evaluated or written.
    assert run(['eval', bags['b'], '--modes', 'paper,bogus', '--out', str(tmp_path / 'b')]) == 2
    assert 'bogus' in capsys.readouterr().err and not (tmp_path / 'b').exists()


def test_train_writes_overlay_and_eval_accepts_it(bags, tmp_path, capsys):
    out = tmp_path / 'trained.yaml'
    assert run(['train', bags['a'], '--delta', '0.5', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'before' in text and 'after' in text and 'refinement band' in text
    # The table's unrefined columns are the trained zone betas', so they move with them.
    header, before, after = (line.split() for line in text.splitlines()
                             if line.split()[:1] in (['scene'], ['before'], ['after']))
    rates = [header.index(c) for c in ('FP/N', 'FallOut', 'Recall')]
    assert [before[i] for i in rates] != [after[i] for i in rates]
    intervals = re.findall(r'optimal for \[([^,]+), ([^)]+)\) mm', text)
    assert intervals and all(float(lo) < float(hi) for lo, hi in intervals)
    # The after row is what eval gives with the overlay on the training bag.
    assert run(['eval', bags['a'], '--params', str(out), '--out', str(tmp_path / 'a')]) == 0
    capsys.readouterr()
    own = json.loads((tmp_path / 'a' / 'eval.json').read_text())['overall']['all']
    assert [float(after[header.index(c)]) for c in
            ('N', 'FP/N', 'FallOut', 'Recall', 'FallOut_ref', 'Recall_ref')] == pytest.approx(
        [own['n'], own['zoned']['fp_per_n'], own['zoned']['fallout'], own['zoned']['recall'],
         own['refined']['fallout'], own['refined']['recall']], abs=5e-5)
    cfg = load_params_file(str(out))
    assert cfg.refine_low_mm == pytest.approx(cfg.beta_zone1_mm, abs=1e-3)
    assert cfg.refine_high_mm >= cfg.refine_low_mm
    # Trained on a, scored on b: no warning; scoring on a too warns about a.
    assert run(['eval', bags['b'], '--params', str(out), '--out', str(tmp_path / 'e')]) == 0
    assert 'warning' not in capsys.readouterr().err
    assert run(['eval', bags['b'], os.path.join(bags['a'], '.'), '--params', str(out),
                '--out', str(tmp_path / 'ab')]) == 0
    err = capsys.readouterr().err
    assert f'warning: {out} was trained on {os.path.join(bags["a"], ".")}, scored here' in err
    assert bags['b'] not in err
    result = json.loads((tmp_path / 'e' / 'eval.json').read_text())
    assert result['classifier']['beta_zone1_mm'] == pytest.approx(cfg.beta_zone1_mm, abs=1e-3)
    assert str(out) in result['params_files']
    # The zone split is trained and written with the betas.
    split = tmp_path / 'split.yaml'
    assert run(['train', bags['a'], '--balanced', '--zone-split', '--out', str(split)]) == 0
    assert 'zone 1 starts at' in capsys.readouterr().out
    text = split.read_text()
    assert 'zone1_top_frac' in text and '--balanced --zone-split' in text
    assert 0.0 <= load_params_file(str(split)).zone1_top_frac < Config().zone0_top_frac


def test_trained_overlay_stacks_on_a_robot_params_file(bags, tmp_path, capsys):
    robot = tmp_path / 'robot.yaml'
    robot.write_text('/**:\n  ros__parameters:\n    beta_zone0_mm: 30.0\n')
    trained = tmp_path / 'trained.yaml'
    assert run(['train', bags['a'], '--params', str(robot), '--max-frames', '3',
                '--out', str(trained)]) == 0
    header = trained.read_text().splitlines()[0]
    # The whole command: every option that changes what is trained.
    assert header.startswith(f'# ipt_nav train --params {robot} --delta 0.5 ')
    assert header.endswith(' --margin-px 0 --max-frames 3') and '-topic' not in header
    assert run(['eval', bags['b'], '--params', str(robot), '--params', str(trained),
                '--max-frames', '3', '--out', str(tmp_path / 'e')]) == 0
    capsys.readouterr()
    result = strict_json(tmp_path / 'e' / 'eval.json')
    assert result['params_files'][-2:] == [str(robot), str(trained)]
    assert result['classifier']['beta_zone0_mm'] == 30.0
    beta1 = load_params_file(str(trained)).beta_zone1_mm
    assert result['classifier']['beta_zone1_mm'] == pytest.approx(beta1) != Config().beta_zone1_mm


@pytest.mark.parametrize('argv, message', [
    (['train', '--delta', 'nan'], 'argument --delta: expected a finite number >= 0, got nan'),
    (['train', '--delta', 'inf'], 'argument --delta: expected a finite number >= 0, got inf'),
    (['train', '--delta', '-1'], 'argument --delta: expected a finite number >= 0, got -1'),
    (['train', '--band-percentile', '100.5'],
     'argument --band-percentile: expected 0 to 100 %, got 100.5'),
    (['train', '--band-percentile', '-5'],
     'argument --band-percentile: expected 0 to 100 %, got -5'),
    (['eval', '--max-frames', '0'], 'argument --max-frames: expected a positive integer, got 0'),
    (['train', '--max-frames', '-2'], 'argument --max-frames: expected a positive integer'),
    (['eval', '--margin-px', '-1'],
     'argument --margin-px: expected 0 to 50 px, got -1'),
    (['eval', '--margin-px', '100000'],
     'argument --margin-px: expected 0 to 50 px, got 100000'),
    (['train', '--margin-px', '51'],
     'argument --margin-px: expected 0 to 50 px, got 51'),
    (['eval', '--single-beta', 'nan'],
     'argument --single-beta: expected 0 to 10000 mm, got nan'),
    (['eval', '--single-beta', '-5'],
     'argument --single-beta: expected 0 to 10000 mm, got -5'),
    (['train', '--zones', 'a'],
     "argument --zones: expected comma-separated zones among 0, 1, 2 (the zones with a beta), "
     "got 'a'"),
    (['train', '--zones', '1,3'], 'argument --zones: expected comma-separated zones among 0,'),
])
def test_bad_numbers_are_one_line_errors(argv, message, bags, tmp_path, capsys):
    try:
        code = cli.main(argv + [bags['a'], '--out', str(tmp_path / 'out.yaml')])
    except SystemExit as exc:       # argparse's own usage error
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith(f'ipt_nav {argv[0]}: error: {message}'), err
    assert not (tmp_path / 'out.yaml').exists()


def test_train_has_no_single_beta(bags, tmp_path, capsys):
    # train scores no single-beta variant: the option would change nothing.
    with pytest.raises(SystemExit) as exc:
        cli.main(['train', bags['a'], '--single-beta', '25', '--out', str(tmp_path / 'o.yaml')])
    assert exc.value.code == 2
    assert 'unrecognized arguments: --single-beta' in capsys.readouterr().err


def test_eval_checks_the_single_beta_before_reading_a_bag(tmp_path):
    with pytest.raises(ConfigError, match='beta_zone0_mm: -5.0 is out of range'):
        evaluate.evaluate([str(tmp_path / 'no_such_bag')], Config(), single_beta_mm=-5)


@pytest.mark.parametrize('command', ['eval', 'train'])
def test_a_camera_info_topic_given_must_be_in_the_bag(command, bags, tmp_path, capsys):
    assert run([command, bags['a'], '--camera-info-topic', '/nope', '--out',
                str(tmp_path / 'out.yaml')]) == 2
    assert one_error_line(capsys.readouterr().err, command).endswith(
        f"topic /nope is not in bag {bags['a']}; CameraInfo topics present: "
        '/camera/camera_info (1 msgs)')


def test_train_header_names_a_camera_info_topic_given(bags, tmp_path):
    out = tmp_path / 'info.yaml'
    assert run(['train', bags['a'], '--max-frames', '3', '--camera-info-topic',
                '/camera/camera_info', '--out', str(out)]) == 0
    assert out.read_text().splitlines()[0].endswith(
        ' --max-frames 3 --camera-info-topic /camera/camera_info')


def test_output_paths_are_argument_errors(bags, tmp_path, capsys):
    afile = tmp_path / 'afile'
    afile.write_text('')
    defaults = Path(__file__).resolve().parent.parent / 'config' / 'ipt_nav.yaml'
    for argv, message in (
            (['eval', '--out', str(afile)], f'{afile}: exists and is not a directory'),
            (['train', '--out', str(tmp_path)], f'{tmp_path}: is a directory'),
            (['train', '--out', str(afile / 'o.yaml')], f'{afile}: exists and is not a directory'),
            (['train', '--out', str(defaults)],
             f'{defaults}: exists and was not written by ipt_nav train; not overwritten')):
        with pytest.raises(SystemExit) as exc:
            cli.main([argv[0], bags['a'], *argv[1:]])
        assert exc.value.code == 2
        assert capsys.readouterr().err.strip().splitlines()[-1] == \
            f'ipt_nav {argv[0]}: error: argument --out: {message}'


def test_train_overwrites_its_own_overlay(bags, tmp_path):
    out = tmp_path / 'o.yaml'
    for _ in range(2):
        assert run(['train', bags['a'], '--max-frames', '3', '--out', str(out)]) == 0
    assert out.read_text().startswith('# ipt_nav train --delta 0.5 ')


def test_train_options_spell_the_zones_as_given(bags, tmp_path):
    out = tmp_path / 'new' / 'dir' / 'zones.yaml'       # its directories made too
    assert run(['train', bags['a'], bags['b'], '--zones', '2', '--out', str(out)]) == 0
    assert out.read_text().splitlines()[0].startswith('# ipt_nav train --delta 0.5 --zones 2 ')


def test_zones_may_name_every_zone_with_a_beta_in_any_order():
    assert evaluate.zone_list('2,0,1') == (2, 0, 1)


def test_train_needs_an_out(bags, capsys):
    with pytest.raises(SystemExit) as exit_:
        run(['train', bags['a']])
    assert exit_.value.code == 2 and '--out' in capsys.readouterr().err


def test_a_training_bag_gone_from_disk_is_still_recognised_by_its_path(tmp_path):
    # os.path.samefile fails for a bag that no longer exists: the normalised paths decide.
    overlay = tmp_path / 'trained.yaml'
    overlay.write_text(f'# {evaluate.TRAIN_COMMAND} --delta 0.5\n'
                       f'# {evaluate.TRAINED_ON}gone/bag\n')
    assert len(evaluate.scored_on_training([str(overlay)], ['gone/./bag'])) == 1
    assert evaluate.scored_on_training([str(overlay)], ['gone/other']) == []


def test_train_optimum_on_pooled_features():
    # Zone 1: floor below 20 mm, obstacles above 40: cost 0 at 30 mm; zone 2
    # lacks floor features and keeps its beta.
    rng = np.random.default_rng(1)
    d = np.r_[rng.uniform(0, 20, 50), rng.uniform(40, 90, 30), rng.uniform(50, 99, 10)]
    zone = np.r_[np.ones(80, int), np.full(10, 2)]
    truth = np.r_[np.zeros(50, bool), np.ones(40, bool)]
    t = evaluate.train(d, zone, truth, Config())
    assert t.optima[2] is None and 'beta_zone2_mm' not in t.overlay
    assert t.overlay['beta_zone1_mm'] == pytest.approx(0.5 * (d[:50].max() + d[50:80].min()))
    assert t.overlay['refine_low_mm'] == t.overlay['refine_high_mm']  # no false positive
    assert 'zone 2' in t.notes[0]
    # Zone-1 false positives at 40-60 mm over obstacles at 30-100 mm: the
    # percentile band covers them all, the cost band stops where obstacles
    # outweigh the false positives left above.
    d = np.r_[rng.uniform(0, 20, 200), np.linspace(40, 60, 20), rng.uniform(30, 100, 100)]
    zone = np.ones(len(d), int)
    truth = np.r_[np.zeros(220, bool), np.ones(100, bool)]
    p = evaluate.train(d, zone, truth, Config(), zones=(), percentile=100)
    assert (p.overlay['refine_low_mm'], p.overlay['refine_high_mm']) == (25.0, 60.0)
    c = evaluate.train(d, zone, truth, Config(), zones=(), percentile=100, band_method='cost')
    assert c.overlay['refine_low_mm'] == 25.0 and c.overlay['refine_high_mm'] < 60.0
    with pytest.raises(ValueError):
        evaluate.train(d, zone, truth, Config(), band_method='median')


def test_zone_split_training_finds_the_noise_boundary():
    # Rows at 0.35 of the height: noisy floor (D up to 60 mm), obstacles from
    # 70 mm. Rows at 0.42 and 0.6: clean floor (below 10 mm), low obstacles at
    # 20-40 mm. The configured split (0.47) puts rows 0.42 with the noisy ones;
    # every split between 0.35 and 0.42 separates all, the first tried is 0.36.
    rng = np.random.default_rng(4)
    d = np.r_[rng.uniform(0, 60, 40), rng.uniform(70, 100, 40),
              rng.uniform(0, 10, 80), rng.uniform(20, 40, 80)]
    row = np.r_[np.full(80, 0.35), np.tile([0.42, 0.6], 80)]
    truth = np.r_[np.zeros(40, bool), np.ones(40, bool), np.zeros(80, bool), np.ones(80, bool)]
    cfg = Config()
    zone = classifier.zones(row, np.zeros(len(d), bool), 1, cfg)
    fracs = evaluate.split_candidates(row, zone, cfg)
    assert fracs[0] == 0.34 and fracs[-1] < cfg.zone0_top_frac
    t = evaluate.train(d, zone, truth, cfg, row_frac=row, split_fracs=fracs)
    assert t.overlay['zone1_top_frac'] == 0.36
    assert t.split_costs[0.36] == 0 < t.split_costs[0.34]
    assert t.split_costs[0.46] > 0
    new = cfg.replace(**t.overlay)
    labels = classifier.classify(d, classifier.zones(row, zone == 3, 1, new), new)
    assert np.array_equal(labels == classifier.OBSTACLE, truth)
    with pytest.raises(ValueError):
        evaluate.train(d, zone, truth, cfg, split_fracs=fracs)


def test_balanced_training_weighs_rates():
    # Zone 1: 80 floor features at 5 mm and 10 at 30 mm, obstacles 10 at 20 mm
    # and 10 at 50 mm. Counts (delta 0.5): beta in [30, 50) costs 0 + 0.5 * 10,
    # the least, so 40 mm. Rates: delta becomes 0.5 * 90 / 20 = 2.25 and beta
    # in [5, 20) costs 10 FP against 22.5 for [30, 50): 12.5 mm.
    d = np.r_[np.full(80, 5.0), np.full(10, 30.0), np.full(10, 20.0), np.full(10, 50.0)]
    zone = np.ones(len(d), int)
    truth = np.r_[np.zeros(90, bool), np.ones(20, bool)]
    assert evaluate.train(d, zone, truth, Config(), zones=(1,)).overlay['beta_zone1_mm'] == 40.0
    t = evaluate.train(d, zone, truth, Config(), zones=(1,), balanced=True)
    assert t.overlay['beta_zone1_mm'] == 12.5
    assert (t.optima[1].fp, t.optima[1].fn) == (10, 0)


def test_eval_on_the_sample_bag(tmp_path, capsys):
    # The bundled bag through the command line: every documented field and output, no more.
    sample = str(Path(__file__).resolve().parent.parent / 'bags' / 'sample')
    out = tmp_path / 'eval'
    assert run(['eval', sample, '--max-frames', '30', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    # One mode: its tables and no side-by-side comparison.
    assert 'FPAF/N' in text and 'modes side by side' not in text
    result = json.loads((out / 'eval.json').read_text())
    tri = result['contacts']['roi_triangulated']
    rng, bearing = tri['range_abs_err_m'], tri['bearing_abs_err_deg']
    assert tri['n'] and (
        f"contact points in the ROI, triangulated: {tri['n']}, {tri['n_unmatched']} farther "
        'than 20 cm from the true contact line; the others: range error median '
        f"{100 * rng['median']:.1f} cm (p90 {100 * rng['p90']:.1f} cm, bias "
        f"{100 * tri['range_bias_m']:+.1f} cm), bearing error median {bearing['median']:.2f} "
        f"deg (p90 {bearing['p90']:.2f} deg)") in text.splitlines()
    assert set(result) == _documented_keys('``eval.json`` fields:')
    frames = result['frames'][sample]
    assert frames['images_read'] == 30 and frames['pairs_scored'] > 3
    # Each frame the pipeline took has one status.
    assert sum(frames['statuses'].values()) == frames['frames_to_pipeline'] == 30
    assert frames['pairs_without_labels'] == 0 and frames['depth'] and not frames['world']
    assert result['overall']['all']['auc'] > 0.9
    assert result['contacts']['roi']['n'] > 0 and result['contacts_footprints'] is None
    for name in ('table.txt', 'pairs.txt'):
        assert (out / name).read_text().strip(), name
    for name in ('roc.png', 'roc_pairs.png', 'histograms.png'):
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n', name


README_TABLE1_COLUMNS = ('N', 'FP/N', 'AUC', 'FallOut', 'Recall', 'FPAF/N', 'FallOut_ref',
                         'Recall_ref')


def _readme_table1_rows(caption: str) -> Dict[str, Dict[str, float]]:
    """Return ``{bag: {column: value}}`` of the README's Table 1 after ``caption``."""
    readme = (Path(__file__).resolve().parent.parent / 'README.md').read_text(encoding='utf-8')
    text = readme[readme.index(caption):]
    text = text[text.index('| bag | N |'):]
    rows = {}
    for line in text.splitlines()[2:]:
        if not line.startswith('|'):
            break
        cells = [c.strip() for c in line.strip('|').split('|')]
        rows[cells[0]] = dict(zip(README_TABLE1_COLUMNS, map(float, cells[1:])))
    return rows


@pytest.mark.parametrize('name', ['scenario1', 'scenario2', 'scenario3', 'sample'])
def test_the_readme_table1_rows_are_what_eval_gives_on_each_bundled_bag(name):
    # "On the four bundled recordings (... default parameters ...)": both tables, all
    # features and below the horizon, to the README's three decimals.
    bag = str(Path(__file__).resolve().parent.parent / 'bags' / name)
    overall = evaluate.evaluate([bag], Config())['overall']
    for caption, part in (('On the four bundled recordings', 'all'),
                          ('Below the horizon (zones 0-2', 'below_horizon')):
        documented = _readme_table1_rows(caption)[name]
        measured = table1_row(overall[part])
        for column, value in documented.items():
            assert measured[column] == pytest.approx(value, abs=0.0005 + 1e-9), \
                (part, column, measured[column], value)


@pytest.mark.parametrize('name', ['scenario1', 'scenario2', 'scenario3'])
def test_klt_auc_is_at_most_002_below_sifts_on_each_scenario_bag(name):
    # The evaluation issue's target for the cheap detector, with its default parameters
    # (chosen on other recordings than these), all features counted.
    bag = str(Path(__file__).resolve().parent.parent / 'bags' / name)
    auc = {d: evaluate.evaluate([bag], Config().replace(detector=d))['overall']['all']['auc']
           for d in ('sift', 'klt')}
    assert auc['klt'] >= auc['sift'] - 0.02, auc


@pytest.mark.parametrize('name', ['scenario1', 'scenario2', 'scenario3', 'sample'])
def test_discrepancy_summed_along_chains_separates_better_below_the_horizon(name):
    # The README's side-by-side: chains of matches over up to 1 m against the pair alone.
    bag = str(Path(__file__).resolve().parent.parent / 'bags' / name)
    auc = {limit: evaluate.evaluate([bag], Config().replace(track_max_baseline_m=limit),
                                    margin_px=3)['overall']['below_horizon']['auc']
           for limit in (0.0, 1.0)}
    assert auc[1.0] >= auc[0.0] + 0.001, auc


def test_confirmed_triangulated_contacts_lie_on_the_footprints():
    # The README's figures: of the triangulated contacts in the ROI of the scenario bags, 71
    # of 396 lie farther than 20 cm from every obstacle footprint; with the confirmation 2.
    root = Path(__file__).resolve().parent.parent / 'bags'
    bags = [str(root / f'scenario{k}') for k in (1, 2, 3)]
    tri = {m: evaluate.evaluate(bags, Config().replace(triangulated_confirm_m=m))[
        'contacts_footprints']['roi_triangulated'] for m in (0.0, 0.2)}
    assert tri[0.0]['n_unmatched'] >= 0.1 * tri[0.0]['n']
    assert tri[0.2]['n'] >= 100 and tri[0.2]['n_unmatched'] <= 0.03 * tri[0.2]['n']


SCENARIOS = ('scenario1', 'scenario2', 'scenario3')


def crossval(out: Path, *args: str) -> Dict[str, Dict[str, Dict]]:
    """Run scripts/crossval.sh into ``out``; return its Table 1 rows per held-out scenario bag.

    The rows of all features (``'all'``) and of those below the horizon.
    """
    root = Path(__file__).resolve().parent.parent
    env = dict(os.environ, CROSSVAL_OUT=str(out),
               PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}")
    done = subprocess.run(['bash', str(root / 'scripts' / 'crossval.sh'), *args],
                          cwd=root, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert [line.split()[0] for line in lines[1:4]] == list(SCENARIOS)
    assert lines[4] == 'below the horizon (zones 0-2):'
    assert [line.split()[0] for line in lines[6:]] == list(SCENARIOS)
    rows = {}
    for name in SCENARIOS:
        assert 'zone1_top_frac' in (out / f'{name}.yaml').read_text()
        result = json.loads((out / name / 'eval.json').read_text())
        # The trained overlay comes last: a --params file cannot override what was trained.
        assert result['params_files'][-1] == str(out / f'{name}.yaml')
        rows[name] = {'all': result['overall_table'],
                      'below_horizon': table1_row(result['overall']['below_horizon'])}
    return rows


def meets_quality_target(row: Dict) -> bool:
    """Return whether ``row`` meets the evaluation issue's target.

    AUC >= 0.97, refined recall >= 0.95 at fall-out <= 0.03.
    """
    return row['AUC'] >= 0.97 and row['Recall_ref'] >= 0.95 and row['FallOut_ref'] <= 0.03


def test_crossval_script_meets_the_quality_target_with_a_boundary_margin(tmp_path):
    # The README's leave-one-bag-out result: trained on the three other
    # bundled bags, each scenario bag reaches AUC >= 0.97 and refined recall
    # >= 0.95 at fall-out <= 0.03 when features within 3 px of a floor/obstacle
    # label boundary are not scored, counting the features above the horizon
    # (below it, the README's second table, it does not).
    rows = crossval(tmp_path, '--balanced', '--zone-split', '--delta', '1', '--margin-px', '3')
    assert all(meets_quality_target(rows[name]['all']) for name in SCENARIOS), rows


def test_crossval_with_klt_meets_the_quality_target_below_the_horizon(tmp_path):
    # The README's KLT rows: with the 3 px margin and delta 8, cross-trained KLT
    # meets the target on every scenario bag below the horizon as well.
    klt = tmp_path / 'klt.yaml'
    klt.write_text('/**:\n  ros__parameters:\n    detector: klt\n')
    # --band-percentile (its default) checks that the script gives it to train alone.
    rows = crossval(tmp_path / 'cv', '--balanced', '--zone-split', '--delta', '8',
                    '--band-percentile', '95', '--margin-px', '3', '--params', str(klt))
    for name in SCENARIOS:
        assert meets_quality_target(rows[name]['all']), rows
        assert meets_quality_target(rows[name]['below_horizon']), rows


def test_shipped_sim_overlay_is_what_train_writes(tmp_path, monkeypatch):
    root = Path(__file__).resolve().parent.parent
    shipped = root / 'config' / 'sim_trained.yaml'
    first = shipped.read_text().splitlines()[0]
    out = tmp_path / 'sim_trained.yaml'
    monkeypatch.chdir(root)     # the overlay's comment names the bags relative to the package
    assert run(first.removeprefix('# ipt_nav ').split() + [
        'bags/scenario1', 'bags/scenario2', 'bags/scenario3', 'bags/sample',
        '--out', str(out)]) == 0
    assert out.read_text() == shipped.read_text(), \
        f'regenerate: {first[2:]} bags/scenario1-3 bags/sample --out config/sim_trained.yaml'
    assert load_params_file(str(shipped)).zone1_top_frac == pytest.approx(0.36)


def test_the_overlay_holds_the_trained_values_exactly(tmp_path):
    overlay = {'beta_zone1_mm': 30.123456789012, 'refine_low_mm': 1e-5, 'beta_zone2_mm': 60.0}
    path = tmp_path / 'o.yaml'
    path.write_text(evaluate.overlay_yaml(overlay, 'test'))
    cfg = load_params_file(str(path))
    assert {k: getattr(cfg, k) for k in overlay} == overlay


def test_histogram_panel_of_a_zone_without_positives_says_so():
    plt = evaluate._pyplot()
    fig, (empty, full) = plt.subplots(1, 2)
    edges = [0.0, 10.0, 20.0, 30.0]
    evaluate.histogram_panel(empty, 'zone0', {'bin_edges_mm': edges, 'tp': [0, 0, 0],
                                              'fp': [0, 0, 0]}, Config())
    evaluate.histogram_panel(full, 'zone1', {'bin_edges_mm': edges, 'tp': [3, 0, 1],
                                             'fp': [1, 0, 0]}, Config())
    assert [t.get_text() for t in empty.texts] == ['no positives in this zone']
    assert empty.get_ylim() == (0.0, 1.0)
    assert not full.texts and full.get_ylim()[1] >= 3
    # Only zone 1 shows the refinement band; false positives alone are positives.
    assert full.get_legend_handles_labels()[1] == ['refinement band', 'TP', 'FP']
    assert empty.get_legend_handles_labels()[1] == ['TP', 'FP']
    evaluate.histogram_panel(empty, 'zone2', {'bin_edges_mm': edges, 'tp': [0, 0, 0],
                                              'fp': [0, 2, 0]}, Config())
    assert len(empty.texts) == 1
    plt.close(fig)


def test_histograms_count_true_and_false_positives_per_zone():
    d = np.array([30.0, 40.0, 10.0, 500.0, 70.0, np.nan])
    zone = np.array([1, 1, 1, 1, 2, 1])
    truth = np.array([True, False, False, True, False, True])
    label = np.array([1, 1, 0, 1, 1, 1], np.int8)
    h = evaluate.histograms(d, zone, truth, label)
    edges = np.asarray(h['zone1']['bin_edges_mm'])
    # Fig. 9's axis: 5 mm bins from 0 to 300 mm, the last one also holding all beyond.
    assert np.array_equal(edges, np.arange(0.0, 301.0, 5.0))
    tp, fp = np.asarray(h['zone1']['tp']), np.asarray(h['zone1']['fp'])
    assert tp.sum() == 2 and fp.sum() == 1
    assert tp[np.searchsorted(edges, 30.0, 'right') - 1] == 1 and tp[-1] == 1
    assert fp[np.searchsorted(edges, 40.0, 'right') - 1] == 1
    assert sum(h['zone2']['fp']) == 1 and sum(h['zone2']['tp']) == 0


def test_eval_histograms_are_the_zoned_positives(tmp_path, capsys):
    bag = str(tmp_path / 'a')
    write_bag(bag, SCENES['a'])
    assert run(['eval', bag, '--out', str(tmp_path / 'e')]) == 0
    r = json.loads((tmp_path / 'e' / 'eval.json').read_text())
    zoned, h = r['overall']['zone1']['zoned'], r['histograms']['zone1']
    assert (sum(h['tp']), sum(h['fp'])) == (zoned['tp'], zoned['fp'])
    assert r['overall']['zone1']['zoned']['fp'] != r['overall']['zone1']['refined']['fp']
    # Into an --out that exists, and one whose parents do not yet.
    for out in (tmp_path / 'e', tmp_path / 'new' / 'e'):
        assert run(['eval', bag, '--max-frames', '2', '--out', str(out)]) == 0
        assert json.loads((out / 'eval.json').read_text())['frames'][bag]['images_read'] == 2


def test_features_on_unknown_pixels_are_not_scored(tmp_path):
    def half_unknown(writer, stamp, labels):
        labels = labels.copy()
        labels[:, :labels.shape[1] // 2] = evaluate.TRUTH_UNKNOWN
        write_mono8_labels(writer, stamp, labels)
    full, half = str(tmp_path / 'full'), str(tmp_path / 'half')
    write_bag(full, SCENES['a'])
    write_bag(half, SCENES['a'], write_labels=half_unknown)
    _, f_full, _ = evaluate.score_bag(full, Config())
    _, f_half, _ = evaluate.score_bag(half, Config())
    assert f_half['features_unknown'] > f_full['features_unknown']
    assert f_half['features_scored'] + f_half['features_unknown'] == \
        f_full['features_scored'] + f_full['features_unknown']
    assert f_half['features_scored'] < f_full['features_scored']


def test_single_beta_columns_use_one_beta_in_every_zone():
    # D = 30 mm in zones 0, 1 and 2, all obstacles: the single 21 mm beta finds all three,
    # the zone betas (zone 2: 60 mm) miss the zone-2 one.
    d, zone, truth = np.full(3, 30.0), np.array([0, 1, 2]), np.ones(3, bool)
    s, row, _ = evaluate.summarize(d, zone, truth, None, Config(), 21.0)
    assert s['all']['single']['tp'] == 3 and row['Recall'] == 1.0
    assert s['all']['zoned']['tp'] == 2


def test_eval_single_beta_defaults_to_the_zone0_beta(tmp_path):
    bag = str(tmp_path / 'a')
    write_bag(bag, SCENES['a'], n_frames=3)
    r = evaluate.evaluate([bag], Config().replace(beta_zone0_mm=22.0, beta_zone1_mm=27.0))
    assert r['classifier']['single_beta_mm'] == 22.0


def test_balanced_split_cost_weighs_misses_by_the_class_ratio():
    rng = np.random.default_rng(4)
    d = np.r_[rng.uniform(0, 60, 120), rng.uniform(20, 100, 40)]
    row = rng.uniform(0.35, 0.8, 160)
    truth = np.r_[np.zeros(120, bool), np.ones(40, bool)]
    cfg = Config()
    zone = classifier.zones(row, np.zeros(160, bool), 1, cfg)
    t = evaluate.train(d, zone, truth, cfg, balanced=True, row_frac=row, split_fracs=[0.46])
    split = cfg.replace(**t.overlay)
    c = metrics.confusion(classifier.classify(d, classifier.zones(row, zone == 3, 1, split),
                                              split, refine=True), truth)
    assert c.fn > 0
    assert t.split_costs[0.46] == pytest.approx(c.fp + 0.5 * 120 / 40 * c.fn)


def test_contact_summary_by_hand():
    # In the ROI: a traced contact 0.1 m long at 1 m, a floor end 0.3 m short at 2 m, a
    # traced phantom (unmatched, bearing 0.5 rad off) and a triangulated one 5 cm long at
    # 0.5 m.
    errors = evaluate.ContactErrors(
        np.array([0.1, -0.3, 0.2, 0.05]), np.array([0.01, -0.02, 0.5, 0.03]),
        np.array([1.0, 2.0, 1.0, 0.5]), np.array([True, True, False, True]), np.ones(4, bool),
        np.array([False, False, False, True]), np.array([False, True, False, False]))
    one = np.ones(1)
    pair = evaluate.ScoredPair('bag', 1, 0, 0.1, 4, one, one.astype(np.int8), one > 0,
                               one.astype(np.int8), one, {'contacts': errors})
    out = evaluate.contact_summary([pair])
    traced = out['roi_traced']
    assert (traced['n'], traced['n_unmatched']) == (2, 1)
    assert traced['range_abs_err_m']['median'] == pytest.approx(0.1)
    end = out['roi_floor_end']
    assert end['n'] == 1 and end['range_bias_m'] == pytest.approx(-0.3)
    assert end['range_rel_err']['median'] == pytest.approx(0.3 / 2.0)     # over the true range
    everything = out['all']
    assert (everything['n'], everything['n_unmatched']) == (4, 1)
    assert everything['range_bias_m'] == pytest.approx(0.05)        # signed: 0.1, -0.3, 0.05
    assert everything['range_rel_err']['median'] == pytest.approx(0.1)  # 0.1, 0.15, 0.1
    # The phantom's bearing is not an error of a matched contact.
    assert everything['bearing_abs_err_deg']['median'] == pytest.approx(math.degrees(0.02))


def test_a_contact_is_matched_within_20_cm_of_its_truth():
    points = np.array([[1.0, 0.15], [1.0, 0.19], [1.0, 0.21], [1.0, 0.3]])
    contacts = occupancy.contact_points(synth.paper_camera(), np.zeros((0, 2)), Config(),
                                        np.zeros((4, 2)), points)
    matched = evaluate.contact_errors(contacts, np.array([[1.0, 0.0]])).matched
    assert matched.tolist() == [True, True, False, False]


def test_a_zone_with_five_of_each_class_is_trained():
    # Zone 1: five floor features at 1-5 mm, five obstacles at 50-54 mm: trained, beta 27.5.
    # Zone 2: four floor features: kept.
    d = np.r_[np.arange(1.0, 6.0), np.arange(50.0, 55.0), np.arange(1.0, 5.0),
              np.arange(100.0, 105.0)]
    zone = np.r_[np.ones(10, int), np.full(9, 2)]
    truth = np.r_[np.zeros(5, bool), np.ones(5, bool), np.zeros(4, bool), np.ones(5, bool)]
    t = evaluate.train(d, zone, truth, Config())
    assert t.overlay['beta_zone1_mm'] == 27.5 and t.optima[2] is None
    assert t.notes == ('zone 2: 5 obstacle and 4 floor features, fewer than 5: beta_zone2_mm '
                       'kept at 60',)


def test_the_band_is_that_of_the_false_positives_above_beta_capped_by_the_percentile():
    # Beta 25 mm kept: the floor feature at 25 mm is no false positive (D > beta is);
    # those at 30 and 40 mm are, median 35 mm. The cost band would end at 40 mm (no
    # obstacle inside): the percentile caps it.
    d = np.array([25.0, 30.0, 40.0, 100.0])
    zone, truth = np.ones(4, int), np.array([False, False, False, True])
    for method in ('percentile', 'cost'):
        t = evaluate.train(d, zone, truth, Config(), zones=(), percentile=50, band_method=method)
        assert (t.overlay['refine_low_mm'], t.overlay['refine_high_mm']) == (25.0, 35.0), method


def test_balanced_cost_band_weighs_an_obstacle_lost_by_the_class_ratio():
    # Zone 1: 81 floor features (one false positive at 30 mm), 9 obstacles (one at 28 mm).
    # Counts: the band to 30 mm costs 0.5 (the obstacle) < 1 (the false positive); rates:
    # 0.5 * 81 / 9 = 4.5 > 1, no band.
    d = np.r_[np.full(80, 5.0), 30.0, 28.0, np.full(8, 100.0)]
    zone, truth = np.ones(90, int), np.r_[np.zeros(81, bool), np.ones(9, bool)]
    kw = dict(zones=(), percentile=100, band_method='cost')
    assert evaluate.train(d, zone, truth, Config(), **kw).overlay['refine_high_mm'] == 30.0
    assert evaluate.train(d, zone, truth, Config(), balanced=True,
                          **kw).overlay['refine_high_mm'] == 25.0


def test_split_cost_does_not_count_obstacles_left_in_the_band():
    # Zone 1, band 25-40 mm: the false positives at 30 and 40 mm and the obstacle at 35 mm
    # are unclassified, everything else right: cost 0.
    d = np.r_[np.full(10, 5.0), 30.0, 40.0, 35.0, np.full(5, 100.0)]
    truth = np.r_[np.zeros(12, bool), np.ones(6, bool)]
    row = np.full(18, 0.6)
    zone = classifier.zones(row, np.zeros(18, bool), 1, Config())
    t = evaluate.train(d, zone, truth, Config(), zones=(), percentile=100, row_frac=row,
                       split_fracs=[0.5])
    assert t.overlay['refine_high_mm'] == 40.0 and t.split_costs == {0.5: 0.0}


def test_split_candidates_start_at_the_highest_row_below_the_horizon():
    fracs = evaluate.split_candidates(np.array([0.1, 0.35, 0.6]), np.array([3, 2, 1]), Config())
    top = Config().zone0_top_frac
    assert fracs[0] == 0.34 and fracs[-1] < top <= fracs[-1] + evaluate.SPLIT_STEP
    assert np.allclose(np.diff(fracs), evaluate.SPLIT_STEP)
    # No feature below the horizon: from the image's top row.
    fracs = evaluate.split_candidates(np.array([0.1]), np.array([3]), Config())
    assert fracs[0] == 0.0 and len(fracs) == math.ceil(top / evaluate.SPLIT_STEP)


@pytest.mark.parametrize('option, accepted, refused', [
    ('--margin-px', ('0', '50'), ('-1', '51', '1.5')),
    ('--single-beta', ('0', '10000'), ('-0.001', '10000.001', 'nan')),
    ('--band-percentile', ('0', '100'), ('-0.001', '100.001', 'nan'))])
def test_range_options_take_their_bounds(option, accepted, refused, capsys):
    command = 'eval' if option == '--single-beta' else 'train'
    dest = option[2:].replace('-', '_')
    for text in accepted:
        args = cli.build_parser().parse_args([command, 'b', option, text, '--out', 'o.yaml'])
        assert getattr(args, dest) == float(text)
    for text in refused:
        with pytest.raises(SystemExit):
            cli.build_parser().parse_args([command, 'b', option, text, '--out', 'o.yaml'])
        assert f'argument {option}: ' in capsys.readouterr().err


def test_mean_pair_auc_is_the_mean_over_the_pairs(bags):
    r = evaluate.evaluate([bags['a']], Config())
    aucs = [p['table']['AUC'] for p in r['pairs'] if p['table']['AUC'] is not None]
    assert len(aucs) >= 3 and r['mean_pair_auc'] == pytest.approx(sum(aucs) / len(aucs))


def test_row_fractions_re_zone_the_features_as_the_pipeline_zoned_them(bags):
    cfg = Config()
    pairs, _, _ = evaluate.score_bag(bags['a'], cfg)
    row, zone = evaluate.pooled(pairs, ('row_frac', 'zone'))
    assert len(zone) > 100 and len(set(zone.tolist())) == 4
    assert np.array_equal(classifier.zones(row, zone == 3, 1, cfg), zone)


def test_the_true_contact_line_holds_obstacle_pixels_up_to_5_cm_high():
    # Two obstacle pixels on a floor, with depths putting them 4.9 and 5.1 cm high.
    camera = synth.paper_camera()
    labels = np.full((camera.height, camera.width), evaluate.TRUTH_FLOOR, np.uint8)
    depth_m = np.full(labels.shape, np.inf, np.float32)
    uv = np.array([[128, 150], [100, 160]])
    rays = camera.rays_base(uv.astype(np.float64))
    heights = np.array([0.049, 0.051])
    depth = (heights - camera.t_base_cam[2]) / rays[:, 2]
    labels[uv[:, 1], uv[:, 0]] = evaluate.TRUTH_OBSTACLE
    depth_m[uv[:, 1], uv[:, 0]] = depth
    line = evaluate.true_contacts(camera, labels, depth_m)
    assert line == pytest.approx((rays[:1] * depth[0] + camera.t_base_cam)[:, :2], abs=1e-5)


def test_a_depth_of_zero_or_less_is_no_hit():
    # Obstacle labels everywhere and a non-positive depth: no scene point, so no foot (a
    # negative depth along the rays above the horizon would land below the floor).
    camera = synth.paper_camera()
    labels = np.full((camera.height, camera.width), evaluate.TRUTH_OBSTACLE, np.uint8)
    for depth in (0.0, -10.0):
        depth_m = np.full(labels.shape, depth, np.float32)
        assert len(evaluate.true_contacts(camera, labels, depth_m)) == 0
