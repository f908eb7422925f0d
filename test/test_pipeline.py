"""The five steps on a synthetic frame pair with known geometry, and the frame-pair logic."""

import dataclasses
import math
import os
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from ipt_nav import pipeline
from ipt_nav.bench import read_bag_frames
from ipt_nav.camera import Intrinsics, UnusableCameraInfo
from ipt_nav.classifier import GROUND, OBSTACLE
from ipt_nav.config import Config, ConfigError
from ipt_nav.features import FrameFeatures, Matches
from ipt_nav.params import load_params_file
from ipt_nav.pipeline import Frame, Pipeline
from ipt_nav.synth import Box, FlatItem, Scene, render, room_walls

CFG = Config()
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def scene(side=1.0):
    """Build a tall box ahead on one side (left for side=+1) and a sheet of paper on the floor."""
    return Scene(boxes=(Box(1.25, side * 0.3, 0.0, 0.35, 0.35, 0.6, texture_seed=3,
                            texture='crate'),),
                 flat_items=(FlatItem(0.75, -side * 0.25, 0.2, 0.3, 0.21, texture_seed=1),),
                 floor_seed=1)


def frame(pipe, sc, x, stamp_s):
    """Render the scene from (x, 0, 0); the box is darkened so its borders are edges."""
    cam = pipe.camera(256, 192)
    r = render(cam, (x, 0.0, 0.0), sc)
    gray = np.where(r.labels == 2, r.gray // 3, r.gray).astype(np.uint8)
    return Frame(gray, int(stamp_s * 1e9), (x, 0.0, 0.0)), r


def run_pair(side=1.0, cfg=CFG):
    pipe = Pipeline(cfg)
    sc = scene(side)
    first = pipe.process(frame(pipe, sc, 0.0, 0.0)[0])
    f, r = frame(pipe, sc, 0.04, 1.0)
    return first, pipe.process(f), r


@pytest.fixture(scope='module')
def pair():
    return run_pair()


def truth_at(r, uv):
    pix = np.rint(uv).astype(int)
    return r.labels[pix[:, 1], pix[:, 0]]


def test_box_features_are_obstacles_and_floor_features_ground(pair):
    first, res, r = pair
    assert first.status == pipeline.FIRST_FRAME and not first.processed
    assert res.status == pipeline.OK and res.processed
    f = res.features
    truth = truth_at(r, f.uv)
    box, floor = truth == 2, truth == 1
    assert box.sum() >= 10 and floor.sum() >= 50
    # Box features above 1/3 of its height, or above the horizon, come out obstacle.
    tall = box & (f.zone >= 2)
    assert tall.sum() >= 5 and np.mean(f.label[tall] == OBSTACLE) >= 0.9
    assert np.mean(f.label[floor] == GROUND) >= 0.95
    assert np.all(f.label[f.zone == 3] == OBSTACLE)
    assert np.all(np.isnan(f.discrepancy_mm[f.zone == 3]))
    # No travel where D is undefined (a chain through such a feature ends there).
    undefined = np.isnan(f.discrepancy_mm)
    assert undefined.any() and np.all(np.isposinf(f.travel_m[undefined]))
    np.testing.assert_allclose(f.travel_m[~undefined], res.baseline_m)
    # Floor D is tiny where the projection is well conditioned (zone 0).
    assert np.median(f.discrepancy_mm[floor & (f.zone == 0)]) < 5.0


def test_paper_sheet_is_not_an_obstacle(pair):
    _, res, r = pair
    f = res.features
    cam = Pipeline(CFG).camera(256, 192)
    uv, inside = cam.project_base(np.array([[0.71, -0.25, 0.0]]))
    assert inside[0]
    near = np.linalg.norm(f.uv - uv, axis=1) < 12
    assert near.sum() >= 3 and np.all(f.label[near] != OBSTACLE)


def box_contacts(res, side):
    """Contacts in the ROI near the box's near face (1.075 m ahead) and their bearings."""
    c = res.contacts
    near_box = c.in_roi & (np.abs(c.range_m - 1.1) < 0.15)
    return np.degrees(c.bearing_rad[near_box])


def test_contacts_locate_the_box_and_the_robot_turns_right(pair):
    _, res, _ = pair
    bearing = box_contacts(res, 1.0)
    assert len(bearing) >= 1 and np.all((bearing > 0) & (bearing < 30))
    assert res.occupancy.occupied.any()
    assert res.steering.angle_rad < 0 and res.command.angular_rad_s < 0
    assert 0.0 < res.command.linear_m_s <= CFG.linear_speed_m_s
    assert set(res.timings_ms) >= {'features', 'matching', 'classification', 'edges',
                                   'occupancy'}


def test_mirrored_scene_puts_the_box_on_the_right():
    _, res, _ = run_pair(side=-1.0)
    bearing = box_contacts(res, -1.0)
    assert res.status == pipeline.OK
    assert len(bearing) >= 1 and np.all((bearing < 0) & (bearing > -30))


@pytest.mark.parametrize('detector', ['orb', 'klt'])
def test_other_detectors_classify_the_pair(detector):
    _, res, r = run_pair(cfg=CFG.replace(detector=detector))
    assert res.processed
    truth = truth_at(r, res.features.uv)
    assert np.mean(res.features.label[truth == 1] != OBSTACLE) >= 0.9
    assert np.mean(res.features.label[(truth == 2) & (res.features.zone >= 2)] == OBSTACLE) >= 0.8


def test_pair_needs_the_baseline_then_holds_the_last_decision():
    pipe = Pipeline(CFG)
    sc = scene()
    statuses = [pipe.process(frame(pipe, sc, x, t)[0]) for x, t in
                [(0.0, 0.0), (0.01, 0.25), (0.02, 0.5), (0.035, 0.75), (0.045, 1.0)]]
    assert [s.status for s in statuses] == [pipeline.FIRST_FRAME, pipeline.ACCUMULATING,
                                            pipeline.ACCUMULATING, pipeline.OK,
                                            pipeline.ACCUMULATING]
    # Before a decision the robot creeps forward; afterwards the decision is held.
    assert statuses[1].command.linear_m_s == CFG.startup_speed_m_s
    assert statuses[4].command == statuses[3].command
    assert statuses[3].baseline_m == pytest.approx(0.035)


def test_standing_still_gives_no_parallax_and_stop():
    pipe = Pipeline(CFG)
    sc = scene()
    f0 = frame(pipe, sc, 0.0, 0.0)[0]
    # Watched at 2 Hz, until max_pair_interval_s is over.
    for k in range(int(2 * CFG.max_pair_interval_s) + 1):
        res = pipe.process(Frame(f0.image, int(0.5e9 * k), f0.pose))
    res = pipe.process(Frame(f0.image, int((CFG.max_pair_interval_s + 0.1) * 1e9), f0.pose))
    assert res.status == pipeline.NO_PARALLAX and res.command.stop
    assert res.command.linear_m_s == 0.0 and 'baseline' in res.reason


def stand(pipe, image, pose, times_s, epoch=0):
    """Process ``image`` at ``pose`` stamped each of ``times_s`` [s]; return the results."""
    return [pipe.process(Frame(image, int(t * 1e9), pose, epoch)) for t in times_s]


def test_driving_ahead_without_parallax_stops_until_the_camera_moves():
    # Frozen odometry (or a blocked robot) while the robot creeps ahead, watched at 2 Hz.
    pipe = Pipeline(CFG)
    sc = scene()
    f0 = frame(pipe, sc, 0.0, 0.0)[0]
    window_s = CFG.max_pair_interval_s + 0.5        # a keyframe older than this gives up
    end_s = CFG.stall_windows * window_s
    results = stand(pipe, f0.image, f0.pose, np.arange(0.0, end_s + 3.0, 0.5))
    statuses = [r.status for r in results]
    gave_up = [i for i, s in enumerate(statuses) if s == pipeline.NO_PARALLAX]
    assert len(gave_up) == CFG.stall_windows - 1 and all(results[i].command.stop for i in gave_up)
    # Between the windows it creeps again, as before a first decision.
    assert results[gave_up[-1] + 1].command.linear_m_s == CFG.startup_speed_m_s
    first = statuses.index(pipeline.STALLED)
    assert results[first].stamp_ns == int(end_s * 1e9)
    assert set(statuses[first:]) == {pipeline.STALLED}
    assert all(r.command == pipeline.STOP for r in results[first:])
    assert f'driven ahead {CFG.stall_windows} times' in results[-1].reason
    assert 'odometry is frozen' in results[-1].reason
    # Once the odometry shows motion the pair is classified and the robot goes on.
    moved, _ = frame(pipe, sc, 0.04, end_s + 3.5)
    res = pipe.process(moved)
    assert res.processed and res.status != pipeline.STALLED
    # and a later stall counts afresh.
    later = stand(pipe, moved.image, moved.pose, end_s + 3.5 + np.arange(1, 5) * window_s)
    assert pipeline.STALLED not in [r.status for r in later[:CFG.stall_windows - 1]]


def test_a_camera_that_does_not_move_while_the_odometry_does_never_drives_ahead():
    # Wheels slipping against an obstacle below the view, or a camera repeating its view:
    # the odometry travels 35 mm a frame, the images differ by sensor noise alone.
    room = Scene(boxes=room_walls(-2.0, 3.5, -2.5, 2.5), floor_seed=1)
    for detector, sc in (('sift', scene()), ('orb', room)):
        pipe = Pipeline(CFG.replace(detector=detector))
        cam = pipe.camera(256, 192)
        for k in range(6):
            image = render(cam, (0.0, 0.0, 0.0), sc, noise_std=2.0, noise_seed=k).gray
            res = pipe.process(Frame(image, int(k * 0.5e9), (0.035 * k, 0.0, 0.0)))
            assert k == 0 or res.command.linear_m_s == 0.0, (detector, k, res.reason)


def test_slipping_wheels_turn_then_stall_the_robot_until_the_camera_moves_0_trusts_odometry():
    def standing(pipe, k):
        image = render(pipe.camera(256, 192), (0.0, 0.0, 0.0), scene(), noise_std=2.0,
                       noise_seed=k).gray
        return pipe.process(Frame(image, int(k * 0.5e9), (0.035 * k, 0.0, 0.0)))

    pipe = Pipeline(CFG)
    res = [standing(pipe, k) for k in range(8)]
    # The first such pair stops and turns left: it has no side to judge by.
    assert res[1].status == pipeline.BLOCKED and not res[1].processed
    assert 'the camera did not move with the odometry (35 mm): 19 in 20 of ' in res[1].reason
    assert res[1].command.linear_m_s == 0.0 and res[1].command.angular_rad_s > 0.0
    assert res[1].baseline_m == pytest.approx(0.035) and res[1].n_matches >= 100
    # stall_windows (3) of them in a row: stalled (the odometry here never turns).
    assert [r.status for r in res[2:4]] == [pipeline.BLOCKED, pipeline.STALLED]
    assert res[-1].status == pipeline.STALLED and res[-1].command == pipeline.STOP
    assert '3 pairs in a row did not move with the odometry: a frozen camera, or wheels ' \
        'slipping' in res[3].reason
    # Each such pair leaves the frame as the only keyframe: the slip is never paired across.
    assert len(pipe._keys) == 1 and pipe._keys[0].stamp_ns == res[-1].stamp_ns
    # The camera moves again (freed): the stall ends with the first pair that shows it.
    x0 = 0.035 * 7
    moved = [pipe.process(Frame(frame(pipe, scene(), x0 + 0.04 * j, 4.0 + 0.5 * j)[0].image,
                                int((4.0 + 0.5 * j) * 1e9), (x0 + 0.04 * j, 0.0, 0.0)))
             for j in range(1, 3)]
    assert moved[-1].processed and moved[-1].status != pipeline.STALLED
    trusting = Pipeline(CFG.replace(min_flow_fraction=0.0))
    assert any(standing(trusting, k).processed for k in range(3))


def test_an_obstacle_moving_away_ahead_of_a_moving_camera_turns_the_robot_away_not_stall():
    # A cart or a person 0.85 m ahead, as wide as the view, walks on at the robot's speed: its
    # features stand still in the image while the camera and the odometry move. The robot
    # drives as commanded, a frame every 0.2 s.
    pipe = Pipeline(CFG)
    cam = pipe.camera(256, 192)
    walls = room_walls(-2.0, 9.5, -2.5, 2.5)
    x = yaw = 0.0
    res = []
    for k in range(26):
        sc = Scene(boxes=walls + (Box(0.85 + 0.04 * 0.2 * k, 0.0, 0.0, 0.2, 1.2, 1.5,
                                      texture_seed=7),), floor_seed=1)
        res.append(pipe.process(Frame(render(cam, (x, 0.0, yaw), sc).gray, int(k * 0.2e9),
                                      (x, 0.0, yaw))))
        x += res[-1].command.linear_m_s * 0.2 * math.cos(yaw)
        yaw += res[-1].command.angular_rad_s * 0.2
    first = next(r for r in res if r.baseline_m >= CFG.min_baseline_m)
    assert first.status == pipeline.BLOCKED and 'did not move with the odometry' in first.reason
    assert pipeline.STALLED not in [r.status for r in res]
    assert yaw > 1.0                    # turned away, to the left


def test_a_standing_camera_that_tilts_a_few_mrad_while_the_odometry_moves_did_not_move():
    # Wheels slipping against an obstacle below the view rock the body, or the camera
    # vibrates: between the frames it tilts by 6-11 mrad (1.2-2.3 px), in pitch, yaw or both,
    # while the odometry travels 35 mm.
    for detector, pitch, yaw in (('sift', -0.006, 0.0), ('sift', 0.0, 0.006),
                                 ('sift', -0.008, -0.008), ('klt', -0.006, 0.006)):
        cfg = CFG.replace(detector=detector)
        pipe = Pipeline(cfg)
        tilted = Pipeline(cfg.replace(camera_pitch_rad=cfg.camera_pitch_rad + pitch,
                                      camera_yaw_rad=yaw))
        pipe.process(Frame(render(pipe.camera(256, 192), (0.0, 0.0, 0.0), scene(),
                                  noise_std=2.0, noise_seed=0).gray, 0, (0.0, 0.0, 0.0)))
        res = pipe.process(Frame(render(tilted.camera(256, 192), (0.0, 0.0, 0.0), scene(),
                                        noise_std=2.0, noise_seed=1).gray, int(0.5e9),
                                 (0.035, 0.0, 0.0)))
        assert res.status == pipeline.BLOCKED and res.command.linear_m_s == 0.0, \
            (detector, pitch, yaw, res.reason)
        assert 'did not move with the odometry' in res.reason


def test_the_static_camera_test_skips_pairs_whose_odometry_turned_more_than_0_2_rad():
    image = render(Pipeline(CFG).camera(256, 192), (0.0, 0.0, 0.0), scene()).gray
    for yaw, tested in ((0.19, True), (-0.19, True), (0.21, False), (-0.21, False)):
        pipe = Pipeline(CFG)
        pipe.process(Frame(image, 0, (0.0, 0.0, 0.0)))
        res = pipe.process(Frame(image, int(0.5e9), (0.035, 0.0, yaw)))
        assert ('did not move with the odometry' in res.reason) == tested, (yaw, res.reason)


def test_the_static_camera_test_measures_the_turn_across_plus_minus_pi():
    # Facing -x, the odometry yaw steps from pi - 0.05 to -pi + 0.05: a turn of 0.1 rad.
    room = Scene(boxes=room_walls(-2.5, 2.5, -2.5, 2.5), floor_seed=1)
    pipe = Pipeline(CFG)
    image = render(pipe.camera(256, 192), (0.0, 0.0, math.pi - 0.05), room).gray
    pipe.process(Frame(image, 0, (0.0, 0.0, math.pi - 0.05)))
    res = pipe.process(Frame(image, int(0.5e9), (-0.035, 0.0, -math.pi + 0.05)))
    assert 'did not move with the odometry' in res.reason, res.reason


class _PointMatcher:
    """Exact matches of world points between frames whose grey level is the frame number.

    ``points(k)`` are the (N, 3) world points at frame k [m], the same points in each frame.
    """

    def __init__(self, cam, poses, points):
        self.cam, self.poses, self.points = cam, poses, points

    def detect(self, gray):
        return FrameFeatures(np.zeros((0, 2), np.float32), None, gray)

    def _uv(self, features):
        k = int(features.gray[0, 0])
        x, y, yaw = self.poses[k]
        c, s = math.cos(yaw), math.sin(yaw)
        base = (self.points(k) - np.array([x, y, 0.0])) @ np.array([[c, -s, 0], [s, c, 0],
                                                                    [0, 0, 1]])
        return self.cam.project_base(base)

    def match(self, prev, cur):
        (uv1, in1), (uv2, in2) = self._uv(prev), self._uv(cur)
        both = in1 & in2
        return Matches(uv1[both], uv2[both], int(both.sum()), None, 0)


def run_points(points, frames=4, cfg=CFG):
    """Drive ahead 35 mm a frame with exact odometry; matches from ``points`` (_PointMatcher)."""
    poses = [(0.035 * k, 0.0, 0.0) for k in range(frames)]
    pipe = Pipeline(cfg)
    pipe._extractor = _PointMatcher(pipe.camera(256, 192), poses, points)
    return [pipe.process(Frame(np.full((192, 256), k, np.uint8), int(k * 0.5e9), poses[k]))
            for k in range(frames)]


def did_not_move(results):
    return ['did not move with the odometry' in r.reason for r in results]


def test_a_pair_stands_when_19_in_20_of_at_least_eight_features_did_not_move():
    rng = np.random.default_rng(4)

    def riding(n):          # points on something that moves with the robot, 0.7-0.9 m ahead
        return np.column_stack((rng.uniform(0.7, 0.9, n), rng.uniform(-0.3, 0.3, n),
                                rng.uniform(0.0, 0.1, n)))

    def floor(n):           # floor points 0.7-1.1 m ahead of the start
        return np.column_stack((rng.uniform(0.7, 1.1, n), rng.uniform(-0.3, 0.3, n),
                                np.zeros(n)))

    def scene_of(n_riding, n_floor):
        ride, ground = riding(n_riding), floor(n_floor)
        return lambda k: np.vstack((ride + [0.035 * k, 0.0, 0.0], ground))

    # 90 % stood still in the image, 10 % moved as floor: the camera moved.
    assert not any(did_not_move(run_points(scene_of(90, 10))))
    assert did_not_move(run_points(scene_of(97, 3)))[1:] == [True] * 3
    # Fewer than eight features counted: the odometry is trusted.
    assert not any(did_not_move(run_points(scene_of(7, 0))))
    assert did_not_move(run_points(scene_of(8, 0)))[1]


def test_features_predicted_to_move_less_than_2_px_do_not_count_in_the_static_test():
    rng = np.random.default_rng(6)
    # 100 points on the floor 1.3-1.6 m ahead that go along with the robot (1-2 px of predicted
    # motion a frame) and 4 static floor points 0.7-0.9 m ahead (about 5 px): too few to judge.
    riding = np.column_stack((rng.uniform(1.3, 1.6, 100), rng.uniform(-0.3, 0.3, 100),
                              np.zeros(100)))
    near = np.column_stack((rng.uniform(0.7, 0.9, 4), rng.uniform(-0.2, 0.2, 4), np.zeros(4)))
    # Each frame pairs with the one before (max_baseline_m 35 mm), 35 mm away.
    res = run_points(lambda k: np.vstack((riding + [0.035 * k, 0.0, 0.0], near)), 4,
                     CFG.replace(max_baseline_m=0.035))
    assert not any(did_not_move(res)), [r.reason for r in res]


def test_recover_and_a_new_odometry_epoch_end_the_count_of_static_pairs_in_a_row():
    def standing(pipe, k, epoch=0):
        image = render(pipe.camera(256, 192), (0.0, 0.0, 0.0), scene(), noise_std=2.0,
                       noise_seed=k).gray
        return pipe.process(Frame(image, int(k * 0.5e9), (0.035 * k, 0.0, 0.0), epoch))

    for restart in ('recover', 'epoch'):
        pipe = Pipeline(CFG)
        assert [standing(pipe, k).status for k in range(3)][1:] == [pipeline.BLOCKED] * 2
        if restart == 'recover':
            pipe.recover()
            res = [standing(pipe, k) for k in (3, 4)]
        else:
            res = [standing(pipe, k, epoch=1) for k in (3, 4)]
        # Two in a row before, one after: no stall (stall_windows 3).
        assert res[-1].status != pipeline.STALLED, (restart, res[-1].reason)
        assert 'did not move with the odometry' in res[-1].reason, restart


def test_a_pair_that_moved_ends_the_count_of_static_pairs_in_a_row():
    rng = np.random.default_rng(7)
    ground = np.column_stack((rng.uniform(0.7, 1.1, 60), rng.uniform(-0.3, 0.3, 60),
                              np.zeros(60)))
    static = (1, 3, 5)                  # these frames' pairs see the points go along
    # Each frame pairs with the one before (max_baseline_m 35 mm).
    res = run_points(lambda k: ground + [0.035 * sum(j <= k for j in static), 0.0, 0.0], 7,
                     CFG.replace(max_baseline_m=0.035))
    assert did_not_move(res) == [k in static for k in range(7)]
    assert pipeline.STALLED not in [r.status for r in res]


def test_a_far_wall_mirrored_in_a_glossy_floor_does_not_make_a_moving_camera_stand():
    # A plain polished floor shows the mirror image of a textured wall 4 m ahead: those points
    # lie below the floor, further along their rays, and move less than floor points would.
    rng = np.random.default_rng(2)
    wall = np.column_stack((np.full(400, 4.0), rng.uniform(-1.5, 1.5, 400),
                            rng.uniform(0.0, 2.5, 400)))
    both = np.vstack((wall, wall * [1.0, 1.0, -1.0]))
    res = run_points(lambda k: both)
    assert not any(did_not_move(res)), [r.reason for r in res]


def test_a_stall_is_forgotten_with_a_new_odometry_epoch_and_a_stop_never_stalls():
    pipe = Pipeline(CFG.replace(stall_windows=1))
    f0 = frame(pipe, scene(), 0.0, 0.0)[0]
    times_s = np.arange(0.0, 3 * (CFG.max_pair_interval_s + 0.5), 0.5)
    assert stand(pipe, f0.image, f0.pose, times_s)[-1].status == pipeline.STALLED
    res = stand(pipe, f0.image, f0.pose, [times_s[-1] + 0.5], epoch=1)[0]
    assert res.status == pipeline.FIRST_FRAME and res.command.linear_m_s > 0.0
    # Standing on purpose (no creep) is no stall.
    still = Pipeline(CFG.replace(stall_windows=1, startup_speed_m_s=0.0))
    statuses = {r.status for r in stand(still, f0.image, f0.pose, times_s)}
    assert pipeline.NO_PARALLAX in statuses and pipeline.STALLED not in statuses


def test_recover_ends_a_stall_and_keeps_a_turn_and_the_remembered_contacts():
    # Stalled driving ahead: recover() creeps again at the next frame.
    pipe = Pipeline(CFG.replace(stall_windows=1))
    f0 = frame(pipe, scene(), 0.0, 0.0)[0]
    times_s = np.arange(0.0, 3 * (CFG.max_pair_interval_s + 0.5), 0.5)
    assert stand(pipe, f0.image, f0.pose, times_s)[-1].status == pipeline.STALLED
    pipe.recover()
    res = stand(pipe, f0.image, f0.pose, [times_s[-1] + 0.5])[0]
    assert res.status == pipeline.FIRST_FRAME and res.command.linear_m_s > 0.0
    assert 'recovery requested' in res.reason
    # Stalled turning at the wall: the turn goes on, the wall stays remembered.
    pipe, blocked = blocked_by_the_wall(WIDE.replace(stall_windows=1))
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    window_s = WIDE.max_pair_interval_s
    frozen = stand(pipe, wall, (0.04, 0.0, 0.0), 1.0 + np.arange(0.5, 2 * window_s + 1.0, 0.5))
    assert frozen[-1].status == pipeline.STALLED
    remembered = len(pipe._memory.xy)
    assert remembered > 0
    pipe.recover()
    res = stand(pipe, wall, (0.04, 0.0, 0.0), [2 * window_s + 2.5])[0]
    assert res.status == pipeline.TURNING and res.command == blocked.command
    assert len(pipe._memory.xy) == remembered


def test_a_window_driven_too_slowly_to_reach_the_baseline_is_no_stall():
    pipe = Pipeline(CFG.replace(stall_windows=1))
    f0 = frame(pipe, scene(), 0.0, 0.0)[0]
    pipe.process(f0)
    # A decision to drive at 10 mm/s: 30 mm in a window, short of 1.5 x 31 mm.
    pipe._last_command = pipeline.Command(0.01, 0.0, False)
    window = stand(pipe, f0.image, f0.pose, np.arange(0.5, CFG.max_pair_interval_s + 1.0, 0.5))
    assert window[-1].status == pipeline.NO_PARALLAX and window[-1].command.stop
    # The creep that follows would have reached it: that window counts.
    times_s = 4.0 + np.arange(0.5, CFG.max_pair_interval_s + 1.0, 0.5)
    creep = stand(pipe, f0.image, f0.pose, times_s)
    assert creep[0].command.linear_m_s == CFG.startup_speed_m_s
    assert creep[-1].status == pipeline.STALLED


def test_intrinsics_of_another_aspect_ratio_stop_with_a_reason():
    K = np.array([[200.0, 0.0, 127.5], [0.0, 200.0, 127.5], [0.0, 0.0, 1.0]])
    pipe = Pipeline(CFG, Intrinsics(K, np.zeros(5), 256, 256))
    res = pipe.process(Frame(np.zeros((192, 256), np.uint8), 0, (0.0, 0.0, 0.0)))
    assert res.status == pipeline.BAD_CAMERA_INFO and res.command == pipeline.STOP
    assert 'intrinsics of a 256x256 image do not scale to the 256x192' in res.reason
    # The same intrinsics coming after frames of that size: the next frame stops too.
    pipe = Pipeline(CFG)
    sc = scene()
    f0, f1 = (frame(pipe, sc, x, t)[0] for x, t in ((0.0, 0.0), (0.04, 0.5)))
    assert pipe.process(f0).status == pipeline.FIRST_FRAME
    pipe.set_intrinsics(Intrinsics(K, np.zeros(5), 256, 256))
    res = pipe.process(f1)
    assert res.status == pipeline.BAD_CAMERA_INFO and res.command == pipeline.STOP
    assert 'intrinsics of a 256x256 image do not scale to the 256x192' in res.reason


def test_an_unusable_camera_info_stops_the_frames_as_if_they_had_not_come():
    # As in the node: the frames stop, and the pairing goes on once a usable one comes.
    pipe = Pipeline(CFG)
    sc = scene()
    f0, f1, f2 = (frame(pipe, sc, x, t)[0] for x, t in ((0.0, 0.0), (0.02, 0.5), (0.04, 1.0)))
    assert pipe.process(f0).status == pipeline.FIRST_FRAME
    pipe.set_intrinsics(UnusableCameraInfo('a fisheye'))
    res = pipe.process(f1)
    assert res.status == pipeline.BAD_CAMERA_INFO and res.command == pipeline.STOP
    assert res.reason == 'a fisheye' and not res.processed
    assert pipe.process(f0).status == pipeline.DUPLICATE      # the last frame taken is f0
    # An older stamp under it is no clock reset yet: the pipeline keeps what it had.
    back = dataclasses.replace(f0, stamp_ns=-10 ** 10, odometry_epoch=1)
    assert pipe.process(back).status == pipeline.BAD_CAMERA_INFO
    pipe.set_intrinsics(None)
    res = pipe.process(f2)
    assert res.processed and res.prev_stamp_ns == f0.stamp_ns


def test_after_a_gap_in_the_images_pairing_starts_afresh():
    pipe = Pipeline(CFG)
    sc = scene()
    late = CFG.max_pair_interval_s + 1.0
    results = [pipe.process(frame(pipe, sc, x, t)[0])
               for x, t in [(0.0, 0.0), (0.04, late), (0.08, late + 0.5)]]
    assert results[1].status == pipeline.FIRST_FRAME and not results[1].processed
    assert 'no frame for 4.0 s' in results[1].reason
    assert results[2].processed and results[2].prev_stamp_ns == int(late * 1e9)


def test_frames_that_cannot_be_paired_stop_the_creep_until_they_can():
    # Frames further apart than max_pair_interval_s: the first restart creeps, the next stops.
    pipe = Pipeline(CFG)
    sc = scene()
    apart = CFG.max_pair_interval_s + 0.5
    sparse = [pipe.process(frame(pipe, sc, 0.0, k * apart)[0]) for k in range(4)]
    assert [r.status for r in sparse] == [pipeline.FIRST_FRAME] * 2 + [pipeline.UNPAIRED] * 2
    assert sparse[1].command.linear_m_s == CFG.startup_speed_m_s
    assert all(r.command == pipeline.STOP for r in sparse[2:])
    assert 'the second restart before a pair' in sparse[2].reason
    # Frames in time: the standing robot waits a whole window without a restart, then
    # creeps for parallax again, and the frames pair.
    t0 = 3 * apart
    wait = [pipe.process(frame(pipe, sc, 0.0, t0 + t)[0])
            for t in np.arange(0.5, CFG.max_pair_interval_s + 0.75, 0.5)]
    assert {r.status for r in wait[:-1]} == {pipeline.UNPAIRED}      # held: still an error
    assert all(r.command == pipeline.STOP for r in wait)
    assert wait[-1].status == pipeline.NO_PARALLAX
    t1 = t0 + CFG.max_pair_interval_s + 1.25
    creep = [pipe.process(frame(pipe, sc, x, t1 + t)[0]) for x, t in ((0.0, 0.0), (0.04, 1.0))]
    assert creep[0].status == pipeline.ACCUMULATING
    assert creep[0].command.linear_m_s == CFG.startup_speed_m_s
    assert creep[1].processed
    # Frames of two sizes in turn (two cameras on one topic): a decision to drive is dropped
    # at the first change, and the second stops.
    pipe = Pipeline(CFG)
    drive = [pipe.process(frame(pipe, sc, x, t)[0]) for x, t in [(0.0, 0.0), (0.04, 1.0)]]
    assert drive[1].status == pipeline.OK and drive[1].command.linear_m_s > 0
    small = frame(pipe, sc, 0.08, 2.0)[0]
    sizes = [pipe.process(Frame(cv2.resize(small.image, (128, 96)), small.stamp_ns, small.pose)),
             pipe.process(frame(pipe, sc, 0.08, 2.5)[0])]
    assert [r.status for r in sizes] == [pipeline.FIRST_FRAME, pipeline.UNPAIRED]
    assert sizes[0].command.linear_m_s == CFG.startup_speed_m_s      # the decision dropped
    assert sizes[1].command == pipeline.STOP and 'a 256x192 image after 128x96' in sizes[1].reason


def test_restarts_at_every_frame_stop_instead_of_creeping_blind():
    # New parameters, intrinsics or odometry epochs at every frame: no two frames pair, and
    # the start-up creep would go on without a decision. The second restart in a row stops.
    sc = scene()
    for change in ('parameters', 'intrinsics', 'epoch'):
        pipe = Pipeline(CFG)
        results = []
        for k in range(4):
            if change == 'parameters':
                pipe.configure(CFG.replace(beta_zone1_mm=20.0 + k))
            elif change == 'intrinsics':                # a focal length 1 % longer each time
                lens = Pipeline(CFG).camera(256, 192).intrinsics
                zoom = np.diag([1.0 + 0.01 * k, 1.0 + 0.01 * k, 1.0])
                pipe.set_intrinsics(dataclasses.replace(lens, K=zoom @ lens.K))
            f = frame(pipe, sc, 0.01 * k, 0.25 * k)[0]
            results.append(pipe.process(dataclasses.replace(
                f, odometry_epoch=k if change == 'epoch' else 0)))
        assert [r.status for r in results] == [pipeline.FIRST_FRAME] * 2 + \
            [pipeline.UNPAIRED] * 2, change
        assert results[1].command.linear_m_s == CFG.startup_speed_m_s
        assert all(r.command == pipeline.STOP for r in results[2:])
        assert f'new {change}' in results[2].reason or 'new odometry epoch' in results[2].reason
        assert 'the second restart before a pair' in results[2].reason
        # A frame with no change between (of the same epoch) holds the stop.
        again = dataclasses.replace(frame(pipe, sc, 0.04, 1.0)[0],
                                    odometry_epoch=3 if change == 'epoch' else 0)
        held = pipe.process(again)
        assert held.status == pipeline.UNPAIRED and held.command == pipeline.STOP


def test_a_window_of_turning_in_place_without_a_restart_clears_the_restarts():
    # Blank frames: too few matches turn the robot 69 deg left on the spot (4 s at 0.3
    # rad/s), the odometry following the command. New parameters 0.5 s into the turn restart
    # pairing; then 3 s of turning (a window without a restart) clear the count, so one more
    # restart 4 s in creeps once the turn ends. Two restarts within the window stop instead.
    blank = np.full((192, 256), 128, np.uint8)
    for changes, status, speed in (((3, 17), pipeline.FIRST_FRAME, CFG.startup_speed_m_s),
                                   ((3, 16, 17), pipeline.UNPAIRED, 0.0)):
        pipe = Pipeline(CFG)
        x, yaw, t, results = 0.0, 0.0, 0.0, []
        for k in range(24):
            if k in changes:
                pipe.configure(CFG.replace(beta_zone1_mm=20.0 + k))
            results.append(pipe.process(Frame(blank, int(t * 1e9), (x, 0.0, yaw))))
            cmd = results[-1].command
            x, yaw = (0.04, 0.0) if k == 0 else (x + 0.25 * cmd.linear_m_s,
                                                 yaw + 0.25 * cmd.angular_rad_s)
            t += 1.0 if k == 0 else 0.25
        assert results[1].status == pipeline.TOO_FEW_FEATURES
        assert {r.status for r in results[2:changes[-1] + 1]} == {pipeline.TURNING}
        after = next(r for r in results[changes[-1]:] if r.status != pipeline.TURNING)
        assert after.status == status and after.command.linear_m_s == speed, changes


def test_a_cleared_turn_stall_counts_its_slow_windows_afresh():
    # Blank frames: too few matches start a turn in place, but the odometry's yaw never
    # follows. After stall_windows (3) slow windows of 3 s the robot is stalled; a pair (it
    # moved 4 cm) clears the stall and the turn goes on, and the next stall again takes
    # three whole windows, not what was left of the count.
    blank = np.full((192, 256), 128, np.uint8)
    pipe = Pipeline(CFG)
    x, stalls, last = 0.0, [], None
    for k in range(100):
        x = 0.04 if k == 1 else 0.08 if k == 40 else x      # driven, then moved at 10 s
        res = pipe.process(Frame(blank, int(k * 0.25e9), (x, 0.0, 0.0)))
        if res.status == pipeline.STALLED != last:          # each stall where it starts
            stalls.append((k, res.reason))
        last = res.status
        if k == 40:
            assert res.status == pipeline.TOO_FEW_FEATURES and res.command.angular_rad_s > 0
    window_s = CFG.stall_windows * CFG.max_pair_interval_s
    assert [k for k, _ in stalls] == [38, 77]
    assert 0.25 * 38 >= 0.25 + window_s and 0.25 * 77 >= 10.0 + window_s
    assert all('3 times in a row' in reason for _, reason in stalls)


def test_where_the_odometry_frame_lies_changes_nothing():
    # The same two images, their odometry turned by 0.7 rad and moved 5 m and -3 m (another
    # origin and heading of the odometry frame): the same labels, scores and command.
    def moved(pose):
        x, y, yaw = pose
        c, s = math.cos(0.7), math.sin(0.7)
        return 5.0 + c * x - s * y, -3.0 + s * x + c * y, yaw + 0.7

    sc = scene()
    for mode in ('adaptive', 'signed', 'paper'):
        cfg = CFG.replace(classifier_mode=mode)
        here, there = Pipeline(cfg), Pipeline(cfg)
        for x, t in ((0.0, 0.0), (0.04, 1.0)):
            f = frame(here, sc, x, t)[0]
            a, b = here.process(f), there.process(dataclasses.replace(f, pose=moved(f.pose)))
        assert a.status == b.status == pipeline.OK, mode
        assert np.array_equal(a.features.label, b.features.label), mode
        np.testing.assert_allclose(b.features.score_mm, a.features.score_mm, atol=1e-6)
        assert b.command.angular_rad_s == pytest.approx(a.command.angular_rad_s, abs=1e-9)
        assert b.command.linear_m_s == pytest.approx(a.command.linear_m_s, abs=1e-9)


def test_triangulated_contacts_use_the_refined_yaw():
    # The newer frame's odometry yaw 6 mrad off: the yaw refinement takes it out, and the
    # triangulated contacts (base_link at the refined pose) are those of exact odometry.
    sc = scene()
    results = []
    for error in (0.0, 0.006):
        pipe = Pipeline(CFG)
        for x, t in ((0.0, 0.0), (0.04, 1.0)):
            f = frame(pipe, sc, x, t)[0]
            res = pipe.process(dataclasses.replace(f, pose=(x, 0.0, error * t)))
        results.append(res)
    exact, off = results
    assert off.yaw_correction_rad == pytest.approx(-0.006, abs=5e-4)
    points = [r.contacts.xy_base[r.contacts.triangulated] for r in results]
    assert len(points[0]) >= 5 and points[1].shape == points[0].shape
    np.testing.assert_allclose(points[1], points[0], atol=2e-3)


def test_restarts_more_often_than_pairs_stop_the_creep():
    # A core parameter changed every 2nd or 3rd frame: between two changes the creep never
    # reaches the baseline. It stops at the second restart instead of creeping on blind.
    sc = scene()
    for every in (2, 3):
        pipe = Pipeline(CFG)
        x, results = 0.0, []
        for k in range(16):
            if k and k % every == 0:
                pipe.configure(CFG.replace(beta_zone1_mm=20.0 + k))
            results.append(pipe.process(frame(pipe, sc, x, 0.25 * k)[0]))
            x += results[-1].command.linear_m_s * 0.25
        assert not any(r.processed for r in results), every
        second = 2 * every
        assert results[second].status == pipeline.UNPAIRED
        assert all(r.command == pipeline.STOP for r in results[second:]), every
        assert x <= second * 0.25 * CFG.startup_speed_m_s + 1e-9     # crept until then only


def test_a_change_of_speed_alone_keeps_the_pairing():
    # A speed governor: linear_speed_m_s and the rates only scale the next decision's command.
    sc = scene()
    pipe = Pipeline(CFG)
    pipe.process(frame(pipe, sc, 0.0, 0.0)[0])
    pipe.configure(CFG.replace(linear_speed_m_s=0.05, max_angular_rad_s=0.4,
                               startup_speed_m_s=0.03))
    res = pipe.process(frame(pipe, sc, 0.04, 1.0)[0])
    assert res.processed and res.prev_stamp_ns == 0
    assert res.command.linear_m_s <= 0.05 and abs(res.command.angular_rad_s) <= 0.4
    assert res.command.linear_m_s > CFG.linear_speed_m_s * CFG.min_speed_fraction
    # The decision held until the next pair takes new limits at once.
    assert res.status == pipeline.OK and abs(res.command.angular_rad_s) > 0.1
    pipe.configure(pipe.cfg.replace(max_angular_rad_s=0.1, linear_speed_m_s=0.02))
    held = pipe.process(frame(pipe, sc, 0.045, 1.25)[0])
    assert held.status == pipeline.ACCUMULATING
    assert abs(held.command.angular_rad_s) == pytest.approx(0.1)
    assert 0 < held.command.linear_m_s <= 0.02


def test_unpaired_holds_its_status_and_its_stopped_window_is_no_stall():
    pipe = Pipeline(CFG.replace(stall_windows=1))
    f0 = frame(pipe, scene(), 0.0, 0.0)[0]
    apart = CFG.max_pair_interval_s + 0.5
    gaps = stand(pipe, f0.image, f0.pose, [0.0, apart, 2 * apart])
    assert gaps[-1].status == pipeline.UNPAIRED
    # Frames in time again, the robot held stopped: unpaired (an error) until a whole window
    # passed without a restart, which is no stall (it was told to stand), then the creep.
    times_s = 2 * apart + np.arange(0.5, CFG.max_pair_interval_s + 1.25, 0.5)
    after = stand(pipe, f0.image, f0.pose, times_s)
    statuses = [r.status for r in after]
    assert set(statuses[:-2]) == {pipeline.UNPAIRED} and statuses[-2] == pipeline.NO_PARALLAX
    assert all(r.command == pipeline.STOP for r in after[:-1])
    assert statuses[-1] == pipeline.ACCUMULATING
    assert after[-1].command.linear_m_s == CFG.startup_speed_m_s


def test_pairs_clear_the_restart_count_and_recover_ends_unpaired():
    pipe = Pipeline(CFG)
    sc = scene()
    apart = CFG.max_pair_interval_s + 0.5
    # A gap, a pair, a gap: one restart at a time, never unpaired.
    results = [pipe.process(frame(pipe, sc, x, t)[0])
               for x, t in ((0.0, 0.0), (0.0, apart), (0.04, apart + 1.0), (0.04, 2 * apart + 1))]
    assert [r.status for r in results[1:]] == [pipeline.FIRST_FRAME, pipeline.OK,
                                               pipeline.FIRST_FRAME]
    # Two gaps: unpaired, which recover() ends.
    unpaired = pipe.process(frame(pipe, sc, 0.04, 3 * apart + 1)[0])
    assert unpaired.status == pipeline.UNPAIRED
    pipe.recover()
    res = pipe.process(frame(pipe, sc, 0.04, 3 * apart + 1.5)[0])
    assert res.status == pipeline.FIRST_FRAME and res.command.linear_m_s > 0


def test_pairs_that_raise_count_as_restarts(monkeypatch):
    # The node restarts the pipeline when processing raises; a pair that raises every time
    # never clears the count, so the second one stops instead of creeping on towards it.
    pipe = Pipeline(CFG)
    sc = scene()

    def raises(*args):
        raise RuntimeError('a bug in step 2')
    monkeypatch.setattr(pipe, '_five_steps', raises)
    statuses = []
    for x, t in ((0.0, 0.0), (0.04, 1.0), (0.04, 1.5), (0.08, 2.5), (0.08, 3.0)):
        try:
            statuses.append(pipe.process(frame(pipe, sc, x, t)[0]).status)
        except RuntimeError:
            statuses.append('raised')
            pipe.restart('the last frame raised in processing')
    assert statuses == [pipeline.FIRST_FRAME, 'raised', pipeline.FIRST_FRAME, 'raised',
                        pipeline.UNPAIRED]


def test_pausing_a_turn_by_its_rate_is_no_turn_stall():
    pipe, blocked = blocked_by_the_wall(WIDE.replace(stall_windows=1))
    direction = np.sign(blocked.command.angular_rad_s)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    turning = [pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, direction * 0.3 * (t - 1))))
               for t in (1.5, 2.0)]
    assert {r.status for r in turning} == {pipeline.TURNING}
    yaw = direction * 0.3
    pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=0.0))           # paused
    paused = stand(pipe, wall, (0.04, 0.0, yaw), np.arange(2.5, 7.0, 0.5))
    assert all(r.command == pipeline.STOP for r in paused)
    pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=0.3))           # resumed
    resumed = [pipe.process(Frame(wall, int(t * 1e9),
                                  (0.04, 0.0, yaw + direction * 0.3 * (t - 6.5))))
               for t in (7.0, 7.5)]
    assert {r.status for r in resumed} == {pipeline.TURNING}, [r.reason for r in resumed]
    assert resumed[-1].command == blocked.command


def test_restarts_during_a_turn_do_not_stop_the_robot_after_it():
    # Two restarts early in a turn: the turn's windows are quiet ones, and once it ends the
    # robot creeps (it stood unpaired for another window).
    pipe, blocked = blocked_by_the_wall()
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    yaw, out = 0.0, []
    for t in np.arange(1.5, 10.0, 0.5):
        if t in (2.0, 2.5):
            pipe.configure(pipe.cfg.replace(edge_low=39.0 + 2 * t))
        out.append(pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, yaw))))
        yaw += out[-1].command.angular_rad_s * 0.5
    statuses = [r.status for r in out]
    assert pipeline.TURNING in statuses and pipeline.UNPAIRED not in statuses
    after = statuses.index(pipeline.FIRST_FRAME)
    assert all(r.command.linear_m_s == CFG.startup_speed_m_s for r in out[after:])


def test_a_turn_rate_that_keeps_changing_still_stalls_on_frozen_yaw():
    # A governor alternating max_angular_rad_s between 0.25 and 0.28 every 5 s: windows are
    # judged by the lowest rate in force, and a base that does not turn still stalls.
    pipe, blocked = blocked_by_the_wall()
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    statuses = []
    for k, t in enumerate(np.arange(1.5, 40.0, 0.5)):
        if k % 10 == 0:
            pipe.configure(pipe.cfg.replace(max_angular_rad_s=0.25 if k % 20 else 0.28))
        statuses.append(pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, 0.0))).status)
    assert statuses[-1] == pipeline.STALLED


def test_recover_keeps_a_paused_turn():
    pipe, blocked = blocked_by_the_wall()
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    yaw = blocked.command.angular_rad_s * 0.5
    assert pipe.process(Frame(wall, int(1.5e9), (0.04, 0.0, yaw))).status == pipeline.TURNING
    pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=0.0))           # paused
    pipe.recover()
    pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=0.3))           # resumed
    res = pipe.process(Frame(wall, int(2.0e9), (0.04, 0.0, yaw)))
    assert res.status == pipeline.TURNING and res.command == blocked.command


def turn_with_rates(pipe, wall, schedule, t_end, follow=True):
    """Frames every 0.5 s from 1.5 s, ``blocked_turn_rad_s`` set as ``schedule`` {t [s]: rate}.

    The base yaws by the commanded rate (``follow``) or not at all.
    """
    yaw, out = 0.0, []
    for t in np.arange(1.5, t_end, 0.5):
        t = round(float(t), 3)
        if t in schedule:
            pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=schedule[t]))
        r = pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, yaw)))
        out.append(r)
        if follow:
            yaw += r.command.angular_rad_s * 0.5
    return out


def test_a_rate_raised_late_in_a_window_is_no_stall():
    pipe, blocked = blocked_by_the_wall(SLOW_TURN_CFG)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    out = turn_with_rates(pipe, wall, {1.5: 0.1, 4.0: 0.3, 6.0: 0.1, 10.0: 0.3}, 13.0)
    assert pipeline.STALLED not in [r.status for r in out], [(r.status, r.reason) for r in out]


def test_a_rate_lowered_early_in_a_window_is_no_stall():
    pipe, blocked = blocked_by_the_wall(SLOW_TURN_CFG)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    out = turn_with_rates(pipe, wall, {1.5: 0.3, 2.0: 0.05}, 12.0)
    assert pipeline.STALLED not in [r.status for r in out], [(r.status, r.reason) for r in out]


def test_a_turn_frozen_from_its_start_stalls_after_one_window():
    pipe, blocked = blocked_by_the_wall(SLOW_TURN_CFG)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    out = turn_with_rates(pipe, wall, {}, 6.0, follow=False)
    assert out[-1].status == pipeline.STALLED, [(r.status, r.reason) for r in out]


def test_a_window_after_a_raise_is_judged_by_the_raised_rate():
    # Lowered to 0.05 in one window, raised to 0.3 for the next ones: a base turning at
    # 0.1 rad/s, less than half of 0.3, stalls.
    pipe, blocked = blocked_by_the_wall(SLOW_TURN_CFG)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    yaw, out = 0.0, []
    for t in np.arange(1.5, 14.0, 0.5):
        t = round(float(t), 3)
        if t in (2.0, 5.0):
            pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=0.05 if t == 2.0 else 0.3))
        r = pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, yaw)))
        out.append(r)
        yaw += np.sign(r.command.angular_rad_s) * min(abs(r.command.angular_rad_s), 0.1) * 0.5
    assert pipeline.STALLED in [r.status for r in out], [(r.status, r.reason) for r in out]


def test_recover_ends_a_plain_stop():
    # The paper's stop (no turn): nothing else ends it while the robot stands.
    pipe, blocked = blocked_by_the_wall(WIDE.replace(blocked_turn_rad_s=0.0))
    assert blocked.command == pipeline.STOP
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    held = stand(pipe, wall, (0.04, 0.0, 0.0), np.arange(1.5, 6.0, 0.5))
    assert all(r.command == pipeline.STOP for r in held)
    pipe.recover()
    res = stand(pipe, wall, (0.04, 0.0, 0.0), [6.5])[0]
    assert res.status == pipeline.FIRST_FRAME and res.command.linear_m_s > 0


def test_the_same_parameters_or_intrinsics_and_node_parameters_do_not_restart():
    # A re-set of the values in use, or a change of the node's own parameters, keeps the
    # pair: at every frame it would keep the robot creeping without a decision.
    sc = scene()
    pipe = Pipeline(CFG)
    values = dataclasses.replace(pipe.camera(256, 192).intrinsics)      # equal, not the same
    pipe.process(frame(pipe, sc, 0.0, 0.0)[0])
    pipe.set_intrinsics(None)                           # the lens parameters, as before
    pipe.configure(CFG.replace(watchdog_timeout_s=2.0, debug_image_enabled=False))
    pipe.set_intrinsics(values)
    pipe.set_intrinsics(dataclasses.replace(values))
    pipe.configure(CFG.replace(watchdog_timeout_s=2.0, debug_image_enabled=False))
    assert pipe.cfg.watchdog_timeout_s == 2.0
    res = pipe.process(frame(pipe, sc, 0.04, 0.5)[0])
    assert res.processed and res.prev_stamp_ns == 0


def test_a_slow_drive_watched_throughout_is_paired_late():
    # 2.5 mm per frame at 4 Hz: the baseline is reached after max_pair_interval_s.
    pipe = Pipeline(CFG)
    sc = scene()
    results = [pipe.process(frame(pipe, sc, 0.0025 * k, 0.25 * k)[0]) for k in range(14)]
    assert [r.status for r in results[1:13]] == [pipeline.ACCUMULATING] * 12
    assert results[13].processed and results[13].prev_stamp_ns == 0


def test_time_going_backwards_restarts_the_pairing_if_the_odometry_went_back_too():
    pipe = Pipeline(CFG)
    sc = scene()
    pipe.process(frame(pipe, sc, 0.0, 5.0)[0])
    back = frame(pipe, sc, 0.05, 1.0)[0]
    assert pipe.process(back).status == pipeline.LATE_FRAME        # a stray frame
    res = pipe.process(dataclasses.replace(back, odometry_epoch=1))
    assert res.status == pipeline.FIRST_FRAME


@pytest.mark.parametrize('image', [np.zeros((4, 4), np.uint8), np.zeros((50, 50, 2), np.uint8),
                                   np.zeros((50, 50), np.float32), 'not an image',
                                   np.zeros((7, 50), np.uint8), np.zeros((50, 7, 3), np.uint8),
                                   np.zeros((50, 50, 4), np.uint8)])
def test_bad_image_stops_with_a_reason(image):
    res = Pipeline(CFG).process(Frame(image, 0, (0.0, 0.0, 0.0)))
    assert res.status == pipeline.BAD_IMAGE and res.command.stop and res.reason


@pytest.mark.parametrize('shape', [(8, 8), (8, 8, 3), (8, 50), (50, 8, 3)])
def test_an_image_of_at_least_8x8_pixels_is_taken(shape):
    # Taken as an image (at this size the default camera sees no floor: NO_VIEW).
    res = Pipeline(CFG).process(Frame(np.zeros(shape, np.uint8), 0, (0.0, 0.0, 0.0)))
    assert res.status == pipeline.NO_VIEW


def test_featureless_pair_stops_with_a_reason():
    for cfg in (CFG, CFG.replace(blocked_turn_rad_s=0.0)):
        pipe = Pipeline(cfg)
        blank = np.full((192, 256), 128, np.uint8)
        pipe.process(Frame(blank, 0, (0.0, 0.0, 0.0)))
        res = pipe.process(Frame(blank, 10**9, (0.05, 0.0, 0.0)))
        assert res.status == pipeline.TOO_FEW_FEATURES and 'fewer than' in res.reason
        # Never forward: turn in place to look elsewhere, or stop as in the paper.
        assert res.command.linear_m_s == 0.0
        assert abs(res.command.angular_rad_s) == cfg.blocked_turn_rad_s
        assert res.command.stop == (cfg.blocked_turn_rad_s == 0.0)


def test_a_pair_with_fewer_consistent_matches_than_min_matches_is_not_judged(monkeypatch):
    for n in (CFG.min_matches - 1, CFG.min_matches):
        pipe = Pipeline(CFG)
        match = pipe._extractor.match

        def first_matches(a, b, n=n, match=match):
            m = match(a, b)
            return dataclasses.replace(m, uv_prev=m.uv_prev[:n], uv_cur=m.uv_cur[:n])
        monkeypatch.setattr(pipe._extractor, 'match', first_matches)
        sc = scene()
        pipe.process(frame(pipe, sc, 0.0, 0.0)[0])
        res = pipe.process(frame(pipe, sc, 0.04, 1.0)[0])
        assert res.n_matches == n
        assert (res.status == pipeline.TOO_FEW_FEATURES) == (n < CFG.min_matches), res.reason
        assert res.command.linear_m_s == 0.0 or n == CFG.min_matches


def test_signed_mode_scores_box_points_positive():
    _, res, r = run_pair(cfg=CFG.replace(classifier_mode='signed'))
    f = res.features
    truth = truth_at(r, f.uv)
    below = f.zone < 3
    assert np.median(f.score_mm[below & (truth == 2)]) > 20.0
    assert np.mean(f.label[truth == 1] != OBSTACLE) >= 0.95
    # Paper mode scores with |D| itself.
    _, res, _ = run_pair()
    np.testing.assert_array_equal(res.features.score_mm, res.features.discrepancy_mm)


def test_adaptive_mode_classifies_the_pair():
    _, res, r = run_pair(cfg=CFG.replace(classifier_mode='adaptive'))
    f = res.features
    truth = truth_at(r, f.uv)
    assert np.mean(f.label[truth == 1] == GROUND) >= 0.95
    tall = (truth == 2) & (f.zone >= 2)
    assert tall.sum() >= 5 and np.mean(f.label[tall] == OBSTACLE) >= 0.8
    assert res.command.angular_rad_s < 0


# A robot this wide fits only through gaps of 2 asin(1 / 1.5) = 84 deg.
WIDE = CFG.replace(robot_width_m=2.0)
# Turns long enough to watch their stall windows.
SLOW_TURN_CFG = WIDE.replace(stall_windows=1, blocked_turn_rad=6.0)


def wall_scene():
    """Build a dark wall across the whole view 0.9 m ahead."""
    return Scene(boxes=(Box(1.0, 0.0, 0.0, 0.2, 4.0, 0.8, texture_seed=5, texture='crate'),),
                 floor_seed=2)


def drive(pipe, sc, poses):
    """Process frames at poses [(x, y, yaw, t)], returning the results."""
    cam = pipe.camera(256, 192)
    out = []
    for x, y, yaw, t in poses:
        r = render(cam, (x, y, yaw), sc)
        gray = np.where(r.labels == 2, r.gray // 3, r.gray).astype(np.uint8)
        out.append(pipe.process(Frame(gray, int(t * 1e9), (x, y, yaw))))
    return out


def test_wall_ahead_is_found_by_triangulated_features_not_contours():
    # The wall has no vertical border in view: no contour is traced, triangulation finds it.
    res = drive(Pipeline(CFG), wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    c = res.contacts
    tri = c.triangulated & c.in_roi
    assert tri.sum() >= 5 and not (c.in_roi & ~c.triangulated & ~c.floor_end).any()
    assert np.all(np.abs(c.xy_base[tri, 0] - 0.86) < 0.05)    # the face, from x = 0.04
    assert res.occupancy.blocked[res.occupancy.observed].all()
    assert abs(res.steering.angle_rad) > np.radians(45)
    paper = drive(Pipeline(CFG.replace(triangulate_obstacles=False, floor_end_range_m=0.0)),
                  wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert not paper.contacts.in_roi.any() and paper.steering.angle_rad == 0.0


def test_blocked_view_stops_then_turns_in_place_then_drives_on():
    pipe = Pipeline(WIDE)
    first, blocked = drive(pipe, wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])
    assert blocked.status == pipeline.BLOCKED
    assert blocked.command.linear_m_s == 0.0 and abs(blocked.command.angular_rad_s) == 0.3
    turns = drive(pipe, wall_scene(), [(0.04, 0.0, -0.4 * k, 1.0 + k) for k in range(1, 7)])
    assert [r.status for r in turns[:4]] == [pipeline.TURNING] * 4
    assert all(r.command.linear_m_s == 0.0 and abs(r.command.angular_rad_s) == 0.3
               for r in turns[:4])
    # 1.2 rad turned, but the 2 m wide robot still has the wall's remembered contacts in its
    # corridor: 0.3 rad more, twice; then pairing starts again, creeping forward.
    assert 'remembered obstacle' in turns[2].reason
    assert [r.status for r in turns[4:]] == [pipeline.FIRST_FRAME, pipeline.ACCUMULATING]
    assert all(r.command.linear_m_s == CFG.startup_speed_m_s for r in turns[4:])


def test_a_repeated_frame_is_ignored_and_the_turn_goes_on():
    pipe = Pipeline(WIDE)
    blocked = drive(pipe, wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    again = drive(pipe, wall_scene(), [(0.04, 0.0, 0.0, 1.0)])[0]
    assert again.status == pipeline.DUPLICATE and again.command == blocked.command
    assert drive(pipe, wall_scene(), [(0.04, 0.0, -0.4, 2.0)])[0].status == pipeline.TURNING


def test_the_turn_in_place_keeps_to_the_yaw_rate_limit():
    blocked = drive(Pipeline(WIDE.replace(max_angular_rad_s=0.2)), wall_scene(),
                    [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert blocked.status == pipeline.BLOCKED and abs(blocked.command.angular_rad_s) == 0.2
    # No yaw rate at all: the paper's plain stop, not a turn that never advances.
    pipe = Pipeline(WIDE.replace(max_angular_rad_s=0.0))
    drive(pipe, wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])
    later = drive(pipe, wall_scene(), [(0.04, 0.0, 0.0, 2.0)])[0]
    assert later.status == pipeline.ACCUMULATING and later.command.stop


def test_replayed_straight_drive_is_classified_after_a_stop():
    # The recorded robot did not turn: pairs are still processed and a free view
    # ends the turn.
    pipe = Pipeline(WIDE)
    drive(pipe, wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])
    res = drive(pipe, Scene(floor_seed=2), [(0.05, 0.0, 0.0, 1.5), (0.09, 0.0, 0.0, 2.0)])
    assert [r.status for r in res] == [pipeline.TURNING, pipeline.OK]
    assert res[1].command.linear_m_s > 0


def test_without_turning_a_blocked_robot_stays_stopped():
    pipe = Pipeline(WIDE.replace(blocked_turn_rad_s=0.0))
    drive(pipe, wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])
    later = drive(pipe, wall_scene(), [(0.04, 0.0, 0.0, 2.0), (0.04, 0.0, 0.0, 5.0),
                                       (0.04, 0.0, 0.0, 6.0)])
    assert [r.status for r in later] == [pipeline.ACCUMULATING, pipeline.NO_PARALLAX,
                                         pipeline.ACCUMULATING]
    assert all(r.command.stop and r.command.linear_m_s == 0.0 for r in later)


def test_contacts_out_of_view_are_remembered_for_a_while():
    sc = scene()          # the box ahead-left
    pipe = Pipeline(CFG)
    first = drive(pipe, sc, [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert first.status == pipeline.OK and first.contacts.in_roi.any()
    # Turned 0.9 rad right, the box is out of view but still in the ROI on the left.
    later = drive(pipe, sc, [(0.05, 0.0, -0.9, 2.0), (0.09, -0.04, -0.9, 3.0)])[1]
    assert later.processed
    rng, bearing = later.remembered_xy_base[:, 0], later.remembered_xy_base[:, 1]
    assert len(rng) >= 1 and np.all(np.arctan2(bearing, rng) > np.radians(33))
    assert later.occupancy.blocked[later.occupancy.sector_centres_rad > 0.6].any()
    forgetful = Pipeline(CFG.replace(contact_memory_s=0.0))
    drive(forgetful, sc, [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])
    later = drive(forgetful, sc, [(0.05, 0.0, -0.9, 2.0), (0.09, -0.04, -0.9, 3.0)])[1]
    assert len(later.remembered_xy_base) == 0


def test_obstacle_close_ahead_turns_in_place_towards_the_heading():
    sc = Scene(boxes=(Box(0.6, 0.1, 0.0, 0.2, 0.3, 0.6, texture_seed=3),), floor_seed=1)
    res = drive(Pipeline(CFG), sc, [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert res.status == pipeline.OK and res.steering.clearance_m < CFG.stop_distance_m
    assert res.command.linear_m_s == 0.0
    assert np.sign(res.command.angular_rad_s) == np.sign(res.steering.angle_rad) != 0
    paper = drive(Pipeline(CFG.replace(blocked_turn_rad_s=0.0)), sc,
                  [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert paper.command.stop and paper.status == pipeline.BLOCKED
    assert paper.reason.endswith('ahead: stopped')


def test_an_obstacle_ahead_during_a_turn_names_the_turn_that_goes_on():
    sc = Scene(boxes=(Box(0.6, 0.1, 0.0, 0.2, 0.3, 0.6, texture_seed=3),), floor_seed=1)
    pipe = Pipeline(CFG)
    blank = np.full((192, 256), 128, np.uint8)
    pipe.process(Frame(blank, 0, (0.0, 0.0, 0.0)))
    featureless = pipe.process(Frame(blank, int(1e9), (0.04, 0.0, 0.0)))
    assert featureless.status == pipeline.TOO_FEW_FEATURES
    assert featureless.command.angular_rad_s > 0                     # a turn to the left
    box = drive(pipe, sc, [(0.0, 0.0, 0.0, 5.0), (0.04, 0.0, 0.0, 6.0)])[1]
    # The box asks for a heading to the right; the turn to the left goes on, and says so.
    assert box.steering.angle_rad < 0 and box.steering.clearance_m < CFG.stop_distance_m
    assert box.status == pipeline.TURNING and box.command.angular_rad_s > 0
    assert 'heading' not in box.reason
    assert box.reason.endswith('fewer than 12; turning 69 deg more to the left')


def go_blind(pipe, start=(0.0, 0.0, 0.0)):
    """Drive ``pipe`` on blank frames, the odometry following its commands, until ``BLIND``.

    ``start`` is the first frame's (x [m], yaw [rad], t [s]). Returns the results and the
    final (x, yaw, t).
    """
    blank = np.full((192, 256), 128, np.uint8)
    (x, yaw, t), results = start, []
    while len(results) < 600 and (not results or results[-1].status != pipeline.BLIND):
        res = pipe.process(Frame(blank, int(t * 1e9), (x, 0.0, yaw)))
        results.append(res)
        x, yaw, t = x + 0.25 * res.command.linear_m_s, yaw + 0.25 * res.command.angular_rad_s, \
            t + 0.25
    return results, (x, yaw, t)


def test_after_a_good_pair_going_blind_takes_a_whole_turn_around_again():
    # A pair that matched clears the count of turns for too few matches: blank frames after
    # it stop the robot as BLIND after as many turns as from the start, a whole turn around.
    pipe = Pipeline(CFG)
    sc = scene()
    good = [pipe.process(frame(pipe, sc, x, t)[0]) for x, t in ((0.0, 0.0), (0.04, 1.0))]
    assert good[1].status == pipeline.OK
    statuses = [r.status for r in go_blind(pipe, (0.04, 0.0, 1.25))[0]]
    assert statuses[-1] == pipeline.BLIND
    turns = math.ceil(2 * math.pi / CFG.blocked_turn_rad)
    assert statuses.count(pipeline.TOO_FEW_FEATURES) == turns


def test_a_camera_that_sees_nothing_a_whole_turn_around_stops_until_it_does():
    pipe = Pipeline(CFG)
    results, (x, yaw, t) = go_blind(pipe)
    statuses = [r.status for r in results]
    turns = math.ceil(2 * math.pi / CFG.blocked_turn_rad)          # 6 turns between 7 pairs
    assert statuses.count(pipeline.TOO_FEW_FEATURES) == turns
    assert statuses[-1] == pipeline.BLIND and results[-1].command == pipeline.STOP
    assert abs(yaw) >= turns * CFG.blocked_turn_rad - 1e-9 and x < 0.3
    assert 'a whole turn around' in results[-1].reason
    # Stopped, blind, until it sees its view again (the lights came on, the lens uncovered):
    # two frames in a row of the standing robot match, then it creeps for parallax again.
    sc = scene()
    held = [pipe.process(frame(pipe, sc, x, t + k)[0]) for k in range(1, 12)]
    assert held[0].status == pipeline.BLIND and held[0].command == pipeline.STOP
    cleared = next(i for i, r in enumerate(held) if r.status != pipeline.BLIND)
    assert cleared > CFG.max_pair_interval_s       # a blank and a textured frame do not match
    assert held[cleared].status == pipeline.NO_PARALLAX
    assert held[cleared + 1].command.linear_m_s == CFG.startup_speed_m_s
    # Frames of noise (a dark room) never match: blind it stays.
    pipe = Pipeline(CFG)
    results, (x, yaw, t) = go_blind(pipe)
    rng = np.random.default_rng(3)
    dark = [pipe.process(Frame(cv2.GaussianBlur(rng.normal(30, 10, (192, 256)).clip(0, 255)
                                                .astype(np.uint8), (3, 3), 0),
                               int((t + k) * 1e9), (x, 0.0, yaw))) for k in range(1, 12)]
    assert {r.status for r in dark} == {pipeline.BLIND}
    # Moved by hand onto a textured floor while blind: a good pair ends it for good, so a
    # later restart creeps and does not stop as blind.
    pipe = Pipeline(CFG)
    results, (x, yaw, t) = go_blind(pipe)
    pairs = [pipe.process(frame(pipe, sc, 0.04 * k, t + 0.5 * k)[0]) for k in range(1, 5)]
    assert pairs[0].status == pipeline.BLIND and pairs[1].processed
    late = pipe.process(frame(pipe, sc, 0.2, t + 8.0)[0])           # after a gap
    assert late.status == pipeline.FIRST_FRAME and not late.command.stop
    # New parameters look again, as a new odometry epoch would.
    pipe = Pipeline(CFG)
    results, (x, yaw, t) = go_blind(pipe)
    pipe.configure(CFG.replace(min_matches=10))
    again = pipe.process(Frame(np.full((192, 256), 128, np.uint8), int((t + 0.25) * 1e9),
                               (x, 0.0, yaw)))
    assert again.status == pipeline.FIRST_FRAME and not again.command.stop


def test_blind_ends_only_at_blind_self_matches_times_min_matches(monkeypatch):
    # A dark room's noise can match a little (0-30 matches): the standing robot's frames must
    # match BLIND_SELF_MATCHES times min_matches to end it.
    pipe = Pipeline(CFG)
    _, (x, yaw, t) = go_blind(pipe)
    image = frame(pipe, scene(), x, t)[0].image
    need = pipeline.BLIND_SELF_MATCHES * CFG.min_matches
    for n in (CFG.min_matches, need - 1, need):
        monkeypatch.setattr(pipe._extractor, 'match',
                            lambda a, b, n=n: SimpleNamespace(uv_cur=np.zeros((n, 2))))
        statuses = []
        for _ in range(2 * int(CFG.max_pair_interval_s) + 2):      # a keyframe grows stale
            statuses.append(pipe.process(Frame(image, int(t * 1e9), (x, 0.0, yaw))).status)
            t += 0.5
        assert (pipeline.NO_PARALLAX in statuses) == (n == need), (n, statuses)


def test_a_turn_counts_no_yaw_across_a_new_odometry_epoch():
    pipe, blocked = blocked_by_the_wall()
    direction = np.sign(blocked.command.angular_rad_s)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    r = pipe.process(Frame(wall, int(1.25e9), (0.04, 0.0, 0.0)))
    assert r.status == pipeline.TURNING and 'turning 69 deg more' in r.reason
    # The odometry restarts 0.2 rad further round (a new epoch): that is no turn.
    r = pipe.process(Frame(wall, int(1.5e9), (0.0, 0.0, direction * 0.2), 1))
    assert r.status == pipeline.TURNING and 'turning 69 deg more' in r.reason
    r = pipe.process(Frame(wall, int(1.75e9), (0.0, 0.0, direction * 0.3), 1))
    assert r.status == pipeline.TURNING and 'turning 63 deg more' in r.reason


def test_blind_counts_turns_not_pairs_with_the_camera_ahead_of_base_link():
    # The camera 0.2 m ahead moves as the robot turns: pairs close within one turn.
    results, (x, yaw, t) = go_blind(Pipeline(CFG.replace(camera_x_m=0.2)))
    statuses = [r.status for r in results]
    assert statuses[-1] == pipeline.BLIND
    assert statuses.count(pipeline.TOO_FEW_FEATURES) > 7
    assert abs(yaw) >= 2 * math.pi - 1e-9                             # a whole turn around


def test_pairs_reach_back_to_the_oldest_keyframe_within_max_baseline():
    poses = [(0.02 * k, 0.0, 0.0, 0.25 * k) for k in range(12)]
    wide = [r for r in drive(Pipeline(CFG), scene(), poses) if r.processed]
    paper = [r for r in drive(Pipeline(CFG.replace(max_baseline_m=CFG.min_baseline_m)),
                              scene(), poses) if r.processed]
    # Keyframes every 40 mm; the paper pairs consecutive ones, max_baseline_m = 0.1 two back.
    assert [round(r.baseline_m, 3) for r in paper] == [0.04] * len(paper)
    assert [round(r.baseline_m, 3) for r in wide] == [0.04, 0.08, 0.08, 0.08, 0.08]


def test_tracked_discrepancy_adds_up_along_the_chains_of_matches():
    poses = [(0.02 * k, 0.0, 0.0, 0.25 * k) for k in range(12)]
    cam = Pipeline(CFG).camera(256, 192)
    renders = [render(cam, p[:3], scene()) for p in poses]

    def run(limit_m):
        results = drive(Pipeline(CFG.replace(track_max_baseline_m=limit_m)), scene(), poses)
        return [(r, renders[k]) for k, r in enumerate(results) if r.processed]

    res, r = run(1.0)[-1]
    last = res.features
    kind = truth_at(r, last.uv)
    box, floor = (kind == 2) & (last.zone < 3), (kind == 1) & (last.zone == 0)
    assert box.sum() >= 10 and floor.sum() >= 20
    # Driving straight, a static point's floor projection moves by travel * h / (Z0 - h)
    # against the motion, so the sum over its chain is travel / baseline times the pair's
    # own D (not for points on the box's outline, which slide along it) ...
    chained = box & (last.travel_m > res.baseline_m + 1e-9)
    assert chained.sum() >= 5 and np.isfinite(last.travel_m[box]).all()
    gain = last.score_mm[chained] / last.discrepancy_mm[chained]
    assert np.median(gain / (last.travel_m[chained] / res.baseline_m)) == \
        pytest.approx(1.0, abs=0.1)
    # ... while the floor's position noise does not add up (summed lengths would give
    # about 1.2 here).
    chained = floor & (last.travel_m > res.baseline_m + 1e-9)
    gain = last.score_mm[chained] / last.discrepancy_mm[chained]
    assert chained.sum() >= 10
    assert np.median(gain / (last.travel_m[chained] / res.baseline_m)) < 1.0
    assert np.median(last.score_mm[floor]) < 5.0
    assert np.mean(last.label[kind == 1] == GROUND) >= 0.95
    # A chain may not span more than the limit: with the pair's own baseline, none goes on.
    for res, _ in run(0.08):
        f = res.features
        np.testing.assert_allclose(f.score_mm, f.discrepancy_mm, rtol=1e-12)
        np.testing.assert_array_equal(f.travel_m[f.zone < 3], res.baseline_m)


def test_chains_add_shifts_as_vectors_within_the_travel_limit():
    uv_prev = np.array([[10.0, 20.0], [30.0, 40.0], [50.0, 60.0], [70.0, 80.0]], np.float32)
    uv_cur = uv_prev + np.float32(0.5)
    shift = np.array([[3.0, 4.0], [1.0, 0.0], [0.0, 2.0], [5.0, 0.0]])
    travel = np.array([0.1, 0.1, np.inf, 0.1])
    # Chains end at the first three older pixels: one that cancels this pair's shift, one
    # that doubles it, one that would span too much travel. The fourth pixel ends none.
    keys = pipeline.position_keys(uv_prev[:3])
    order = keys.argsort()
    old = pipeline.Chains(keys[order], np.array([[-3.0, -4.0], [1.0, 0.0], [9.0, 9.0]])[order],
                          np.array([0.2, 0.3, 0.95])[order], np.full((3, 2), np.nan))
    score, spans, new = pipeline.extend_chains(old, uv_prev, uv_cur, shift, travel, 1.0)
    np.testing.assert_allclose(score, [0.0, 2.0, 2.0, 5.0])
    np.testing.assert_allclose(spans, [0.3, 0.4, np.inf, 0.1])
    # The new chains end at the newer pixels, for the next pair to find; the third one,
    # whose D was undefined, ends there.
    score2, spans2, _ = pipeline.extend_chains(new, uv_cur, uv_cur + np.float32(1.0),
                                               np.zeros((4, 2)), np.full(4, 0.1), 1.0)
    np.testing.assert_allclose(score2, [0.0, 2.0, 0.0, 5.0])
    np.testing.assert_allclose(spans2, [0.4, 0.5, 0.1, 0.2])
    # Nothing to continue: every chain starts with the pair.
    score, spans, _ = pipeline.extend_chains(pipeline.NO_CHAINS, uv_prev, uv_cur, shift,
                                             travel, 1.0)
    np.testing.assert_allclose(score, [5.0, 1.0, 2.0, 5.0])
    np.testing.assert_array_equal(spans, travel)


def test_a_triangulated_point_is_confirmed_by_its_chain_one_pair_earlier():
    uv_prev = np.array([[10.0, 20.0], [30.0, 40.0], [50.0, 60.0], [70.0, 80.0]], np.float32)
    uv_cur = uv_prev + np.float32(0.5)
    keys = pipeline.position_keys(uv_prev[:3])
    order = keys.argsort()
    # Earlier points: 5 cm off, 20 cm off, not triangulated; the fourth feature ends no chain.
    earlier = np.array([[1.0, 0.05], [2.0, 0.2], [np.nan, np.nan]])
    old = pipeline.Chains(keys[order], np.zeros((3, 2)), np.full(3, 0.1), earlier[order])
    _, _, new = pipeline.extend_chains(old, uv_prev, uv_cur, np.zeros((4, 2)), np.full(4, 0.1),
                                       1.0)
    xy = np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0], [4.0, 0.0]])
    confirmed, new = pipeline.confirm_points(old, new, uv_prev[[0, 1, 2, 3]], uv_cur, xy, 0.1)
    np.testing.assert_array_equal(confirmed, [True, False, False, False])
    # The newer frame's chains hold this pair's points, for the next pair to check against.
    confirmed, _ = pipeline.confirm_points(new, new, uv_cur[[1, 3]], uv_cur[[1, 3]],
                                           xy[[1, 3]] + 0.02, 0.1)
    np.testing.assert_array_equal(confirmed, [True, True])
    confirmed, _ = pipeline.confirm_points(pipeline.NO_CHAINS, new, uv_prev, uv_cur, xy, 0.1)
    assert not confirmed.any()


@pytest.mark.parametrize('mode', ['paper', 'signed', 'adaptive'])
def test_confirmed_triangulated_contacts_start_with_the_second_pair_of_a_chain(mode):
    # The wall of test_wall_ahead_is_found_by_triangulated_features_not_contours, seen over
    # consecutive pairs (40 mm each): its points are confirmed from the second pair on.
    poses = [(0.02 * k, 0.0, 0.0, 0.25 * k) for k in range(7)]
    cfg = CFG.replace(triangulated_confirm_m=0.1, max_baseline_m=CFG.min_baseline_m,
                      classifier_mode=mode)
    results = [r for r in drive(Pipeline(cfg), wall_scene(), poses) if r.processed]
    plain = [r for r in drive(Pipeline(cfg.replace(triangulated_confirm_m=0.0)), wall_scene(),
                              poses) if r.processed]
    assert len(results) == 3
    tri = [r.contacts.triangulated & r.contacts.in_roi for r in results]
    assert not tri[0].any() and (plain[0].contacts.triangulated & plain[0].contacts.in_roi).any()
    for r, t in zip(results[1:], tri[1:]):
        assert t.sum() >= 5
        face_m = 0.9 - r.stamp_ns * 1e-9 * 0.08          # the wall face ahead of this pose
        assert np.all(np.abs(r.contacts.xy_base[t, 0] - face_m) < 0.05)


def test_unconfirmed_triangulated_points_count_once_out_of_view():
    # One pair sees the wall: nothing confirms its points, so they do not count in view,
    # but they are remembered. Turned 0.9 rad right, the wall ahead of the start is beside
    # the view, and its remembered points count there.
    pipe = Pipeline(WIDE.replace(triangulated_confirm_m=0.1))
    first = drive(pipe, wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert first.processed and not first.contacts.triangulated.any()
    later = drive(pipe, wall_scene(), [(0.05, 0.0, -0.9, 2.0), (0.09, -0.04, -0.9, 3.0)])[1]
    assert later.processed
    x, y = later.remembered_xy_base[:, 0], later.remembered_xy_base[:, 1]
    assert len(x) >= 5 and np.all(np.arctan2(y, x) > np.radians(33))


def test_pairs_skip_keyframes_that_looked_too_far_away():
    # Driving a right curve: the first keyframe is within max_baseline_m but looked
    # more than half the field of view (33 deg) to the left of the third frame.
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, -0.3, 0.5), (0.08, -0.015, -0.75, 1.0)]
    third = drive(Pipeline(CFG), scene(), poses)[2]
    assert third.processed and third.prev_stamp_ns == int(0.5e9)
    assert third.baseline_m == pytest.approx(np.hypot(0.04, 0.015))


def plain_wall(centre_x):
    """Build a plaster (featureless) wall across the view, centred at ``centre_x`` [m].

    The wall is 0.2 m thick.
    """
    return Scene(boxes=(Box(centre_x, 0.0, 0.0, 0.2, 3.0, 1.0, texture_seed=1,
                            texture='plaster'),), floor_seed=1)


def test_a_featureless_wall_ahead_is_not_driven_into_when_floor_is_required():
    # A plain wall fills the bottom of the view: no feature, no edge, no contact, but
    # no floor is seen in the corridor either.
    sc = plain_wall(0.69)
    cam = Pipeline(CFG).camera(256, 192)
    assert np.all(render(cam, (0.04, 0.0, 0.0), sc).labels[150:, 64:192] == 2)
    res = drive(Pipeline(CFG.replace(min_floor_features=3)), sc,
                [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert res.status == pipeline.BLOCKED and 'not seen' in res.reason
    assert res.command.linear_m_s == 0.0 and res.command.angular_rad_s != 0.0
    # Without that rule the wall, its base below the image, is not seen.
    paper = drive(Pipeline(CFG), sc, [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert paper.command.linear_m_s > 0.0


def test_the_floor_counted_in_the_corridor_is_that_ahead_within_the_roi_and_half_the_width():
    # Floor points in base_link projected into the image and back: those ahead, within
    # roi_radius_m (1.5 m) and within half robot_width_m (0.19 m) aside count.
    pipe = Pipeline(CFG)
    cam = pipe.camera(256, 192)
    points = np.array([[0.8, 0.0], [1.0, 0.15], [0.9, -0.15], [1.4, 0.05],     # inside
                       [0.9, 0.25], [1.0, -0.3], [1.6, 0.0], [1.2, 0.5]])      # outside
    uv, seen = cam.project_base(np.hstack((points, np.zeros((len(points), 1)))))
    assert seen.all()
    floor = pipe._corridor_floor(SimpleNamespace(camera=cam), uv)
    np.testing.assert_allclose(floor, points[:4], atol=1e-6)


def test_without_floor_in_the_corridor_the_turn_goes_to_the_side_with_more_floor_seen():
    # A plain wall from 0.2 m right to 1.2 m left hides the corridor and the left of the view;
    # the floor is seen on the right only. Mirrored, on the left only.
    for side in (1.0, -1.0):
        sc = Scene(boxes=(Box(0.69, side * 0.5, 0.0, 0.2, 1.4, 1.0, texture_seed=1,
                              texture='plaster'),), floor_seed=1)
        res = drive(Pipeline(CFG.replace(min_floor_features=3)), sc,
                    [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
        assert res.status == pipeline.BLOCKED and 'not seen' in res.reason
        ground_u = res.features.uv[res.features.label == GROUND, 0]
        assert np.sum(side * (ground_u - 128.0) > 0) >= 20     # on the side away from the wall
        # REP-103: positive angular.z turns left; the turn goes away from the wall.
        assert res.command.linear_m_s == 0.0 and -side * res.command.angular_rad_s > 0.0


def test_a_plain_wall_is_found_where_the_textured_floor_ends():
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)]
    res = drive(Pipeline(CFG), plain_wall(1.0), poses)[1]
    c = res.contacts
    end = c.floor_end & c.in_roi
    assert end.sum() >= 5 and not (c.in_roi & ~end).any()
    # On the floor before the face (0.86 m from x = 0.04; the image shows it from 0.62 m),
    # across the view.
    assert np.all((c.xy_base[end, 0] > 0.6) & (c.xy_base[end, 0] < 0.95))
    assert 0.75 < np.median(c.xy_base[end, 0]) < 0.9
    assert np.ptp(c.xy_base[end, 1]) > 0.4
    assert res.occupancy.blocked[res.occupancy.observed].all()
    paper = drive(Pipeline(CFG.replace(floor_end_range_m=0.0)), plain_wall(1.0), poses)[1]
    assert not paper.contacts.in_roi.any() and paper.command.linear_m_s > 0.0


def test_open_floor_boxes_and_a_paper_sheet_end_no_floor():
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)]
    for sc in (Scene(floor_seed=2), scene()):
        assert not drive(Pipeline(CFG), sc, poses)[1].contacts.floor_end.any()


def test_no_triangulated_contact_lies_under_the_robot():
    # Rays of a mismatch can meet just in front of the lens: their floor point is under
    # the robot, where no obstacle can be (scenario 2 had three, 2-16 cm from the lens).
    from pathlib import Path

    from ipt_nav.bag import BagReader
    from ipt_nav.replay import FrameStats, Topics, bag_frames
    bag = Path(__file__).resolve().parents[1] / 'bags' / 'scenario2'
    pipe, pairs, nearest = Pipeline(CFG.replace(blocked_turn_rad_s=0.0)), 0, []
    with BagReader(str(bag)) as reader:
        for f, intrinsics in bag_frames(reader, Topics(), CFG, FrameStats(), None):
            pipe.set_intrinsics(intrinsics)
            res = pipe.process(f)
            if res.processed:
                pairs += 1
                tri = res.contacts.xy_base[res.contacts.triangulated]
                nearest.extend(np.hypot(tri[:, 0], tri[:, 1]))
    assert pairs >= 20 and len(nearest) >= 100
    assert min(nearest) > 0.5 * CFG.robot_width_m


def box_ahead_scene():
    """Build a dark box 0.85 m straight ahead of the origin."""
    return Scene(boxes=(Box(0.95, 0.0, 0.0, 0.2, 0.3, 0.6, texture_seed=3, texture='crate'),),
                 floor_seed=1)


def test_contacts_in_the_blind_zone_below_the_view_are_remembered():
    # A box 0.85 m ahead, then the robot 0.4 m nearer: its base lies below the
    # bottom row (the floor there is not seen), in a sector the camera does see.
    # The frames there show no box, as when a low obstacle has left the view.
    sc = box_ahead_scene()
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)]
    later_poses = [(0.4, 0.0, 0.0, 2.0), (0.44, 0.0, 0.0, 3.0)]
    cam = Pipeline(CFG).camera(256, 192)
    for keep_s in (CFG.contact_memory_s, 0.0):
        pipe = Pipeline(CFG.replace(contact_memory_s=keep_s, blocked_turn_rad_s=0.0))
        first = drive(pipe, sc, poses)[1]
        ahead = first.contacts.in_roi & (np.abs(first.contacts.bearing_rad) < 0.2)
        assert first.status == pipeline.OK and ahead.any()
        later = drive(pipe, Scene(floor_seed=1), later_poses)[1]
        assert later.processed
        if keep_s == 0.0:        # forgotten: the robot drives on into the box
            assert later.status == pipeline.OK and later.command.linear_m_s > 0
            continue
        near, occ = later.remembered_xy_base, later.occupancy
        assert len(near) and np.all((near[:, 0] > 0.2) & (near[:, 0] < 0.6))
        assert not cam.project_base(np.column_stack((near, np.zeros(len(near)))))[1].any()
        assert occ.observed[np.argmin(np.abs(occ.sector_centres_rad))]
        assert later.status == pipeline.BLOCKED and later.command.stop


@pytest.fixture(scope='module')
def to_and_fro():
    """Frames of the box ahead, driving 0.16 m towards it and back, 0.04 m a frame."""
    cam = Pipeline(CFG).camera(256, 192)
    images = []
    for k in range(5):
        r = render(cam, (0.04 * k, 0.0, 0.0), box_ahead_scene(), supersample=1)
        images.append(np.where(r.labels == 2, r.gray // 3, r.gray).astype(np.uint8))
    return [(images[k], (0.04 * k, 0.0, 0.0)) for k in (0, 1, 2, 3, 4, 3, 2, 1)]


def run_to_and_fro(pipe, path, n, dt_s):
    """Process ``n`` frames going round ``path``, ``dt_s`` apart; yield each result."""
    for k in range(n):
        image, pose = path[k % len(path)]
        yield pipe.process(Frame(image, int(k * dt_s * 1e9), pose))


def test_remembered_contacts_older_than_contact_memory_s_are_forgotten_on_a_long_run(
        to_and_fro):
    cfg = CFG.replace(contact_memory_s=1.0, blocked_turn_rad_s=0.0)
    pipe = Pipeline(cfg)
    sizes = []
    for res in run_to_and_fro(pipe, to_and_fro, 24, 0.25):
        if res.processed:
            ages_s = (res.stamp_ns - pipe._memory.stamps_ns) * 1e-9
            assert np.all(ages_s <= cfg.contact_memory_s), res.stamp_ns
            sizes.append(len(pipe._memory.xy))
    # Every pair adds contacts (the box is in view), and the memory does not grow with them.
    assert len(sizes) > 15 and min(sizes[4:]) > 0
    assert max(sizes[-8:]) < 1.5 * max(sizes[:8])


def test_contacts_from_the_far_end_of_the_int64_stamps_are_forgotten(to_and_fro):
    # Stamps from -2^63 then from near 2^63 in one odometry epoch: about 1.8e10 s apart, a
    # difference that wraps in int64 and made the old contacts look 1 s in the future.
    pipe = Pipeline(CFG.replace(contact_memory_s=1.0, blocked_turn_rad_s=0.0))
    for k in range(4):
        image, pose = to_and_fro[k]
        pipe.process(Frame(image, -2 ** 63 + k * 250_000_000, pose))
    assert len(pipe._memory.xy) > 0
    late = 2 ** 63 - 10 ** 9
    for k, (image, pose) in enumerate(to_and_fro[3:5]):
        res = pipe.process(Frame(image, late + k * 250_000_000, pose))
    assert res.processed and np.all(pipe._memory.stamps_ns == res.stamp_ns)


def test_the_memory_keeps_the_newest_max_remembered_contacts(to_and_fro, monkeypatch):
    monkeypatch.setattr(pipeline, 'MAX_REMEMBERED', 50)
    pipe = Pipeline(CFG.replace(contact_memory_s=600.0, blocked_turn_rad_s=0.0))
    stored = []
    for res in run_to_and_fro(pipe, to_and_fro, 12, 0.25):
        if res.processed:
            stored.append(int(res.contacts.in_roi.sum()))
            stamps = pipe._memory.stamps_ns
            assert len(stamps) == len(pipe._memory.xy) == len(pipe._memory.triangulated)
            assert len(stamps) == min(50, sum(stored))
            assert stamps[-1] == res.stamp_ns and np.all(np.diff(stamps) >= 0)
    assert sum(stored) > 50


def test_keyframes_stay_at_most_max_keyframes_however_many_pair(to_and_fro):
    # 10 frames a second, each closing a pair: 30 keyframes within max_pair_interval_s.
    pipe = Pipeline(CFG.replace(blocked_turn_rad_s=0.0))
    for res in run_to_and_fro(pipe, to_and_fro, 2 * pipeline.MAX_KEYFRAMES, 0.1):
        assert len(pipe._keys) <= pipeline.MAX_KEYFRAMES
    assert res.processed and len(pipe._keys) == pipeline.MAX_KEYFRAMES


def test_a_restart_or_new_parameters_keep_a_stop_instead_of_creeping_ahead():
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)]
    pipe = Pipeline(WIDE)
    blocked = drive(pipe, wall_scene(), poses)[1]
    assert blocked.status == pipeline.BLOCKED and blocked.command.angular_rad_s != 0
    pipe.configure(WIDE.replace(edge_high=40.0))
    # Odometry jumped by 3 rad meanwhile: the turn counts afresh, it does not end.
    after = drive(pipe, wall_scene(), [(0.04, 0.0, 3.0, 2.0), (0.04, 0.0, 3.1, 2.5)])
    assert [r.status for r in after] == [pipeline.TURNING] * 2
    assert all(r.command == blocked.command for r in after)
    # A configuration without a turn rate holds the stop (the paper's) ...
    pipe.configure(WIDE.replace(blocked_turn_rad_s=0.0))
    held = drive(pipe, wall_scene(), [(0.04, 0.0, 3.1, 3.0)])[0]
    assert held.command.stop and held.command.linear_m_s == held.command.angular_rad_s == 0
    # ... and turns again, the same way, once it has one.
    pipe.configure(WIDE)
    again = drive(pipe, wall_scene(), [(0.04, 0.0, 3.1, 3.5)])[0]
    assert again.status == pipeline.TURNING and again.command == blocked.command
    # Time going back forgets everything: the start-up creep.
    pipe.reset()
    fresh = drive(pipe, wall_scene(), [(0.04, 0.0, 3.1, 0.5)])[0]
    assert fresh.status == pipeline.FIRST_FRAME
    assert fresh.command.linear_m_s == WIDE.startup_speed_m_s > 0
    # A decision to drive is dropped by a restart: the start-up creep until the next pair.
    slow = WIDE.replace(startup_speed_m_s=0.02)
    pipe = Pipeline(slow)
    free = drive(pipe, Scene(floor_seed=2), poses)[1]
    assert free.status == pipeline.OK and free.command.linear_m_s > slow.startup_speed_m_s
    pipe.restart()
    first = drive(pipe, Scene(floor_seed=2), [(0.05, 0.0, 0.0, 2.0)])[0]
    assert first.status == pipeline.FIRST_FRAME
    assert first.command.linear_m_s == slow.startup_speed_m_s


def test_a_frame_ignored_after_new_parameters_gets_the_creep_not_the_dropped_decision():
    slow = WIDE.replace(startup_speed_m_s=0.02)
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)]
    pipe = Pipeline(slow)
    free = drive(pipe, Scene(floor_seed=2), poses)[1]
    assert free.status == pipeline.OK and free.command.linear_m_s > slow.startup_speed_m_s
    again = drive(pipe, Scene(floor_seed=2), poses[1:])[0]
    assert again.status == pipeline.DUPLICATE and again.command == free.command
    pipe.configure(slow.replace(edge_high=40.0))            # restarts: the decision is stale
    again = drive(pipe, Scene(floor_seed=2), poses[1:])[0]
    assert again.status == pipeline.DUPLICATE
    assert again.command.linear_m_s == slow.startup_speed_m_s


def test_new_parameters_keep_the_remembered_contacts():
    sc = box_ahead_scene()
    cfg = CFG.replace(blocked_turn_rad_s=0.0)
    pipe = Pipeline(cfg)
    drive(pipe, sc, [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])
    pipe.configure(cfg.replace(watchdog_timeout_s=2.0))
    later = drive(pipe, Scene(floor_seed=1), [(0.4, 0.0, 0.0, 2.0), (0.44, 0.0, 0.0, 3.0)])
    assert later[1].status == pipeline.BLOCKED and len(later[1].remembered_xy_base)
    pipe.restart(keep_memory=False)
    later = drive(pipe, Scene(floor_seed=1), [(0.44, 0.0, 0.0, 4.0), (0.48, 0.0, 0.0, 5.0)])
    assert later[1].status == pipeline.OK and len(later[1].remembered_xy_base) == 0


def test_a_turn_follows_the_configured_angle_and_resumes_where_it_was():
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)]
    # A plain stop, then a configuration that turns by 0: no turn.
    pipe = Pipeline(WIDE.replace(blocked_turn_rad_s=0.0))
    drive(pipe, wall_scene(), poses)
    pipe.configure(WIDE.replace(blocked_turn_rad=0.0))
    still = drive(pipe, wall_scene(), [(0.04, 0.0, 0.0, 1.5)])[0]
    assert still.status != pipeline.TURNING and still.command.stop
    # A turn paused by a configuration without turn rate goes on with what is left.
    pipe = Pipeline(WIDE)
    blocked = drive(pipe, wall_scene(), poses)[1]
    direction = np.sign(blocked.command.angular_rad_s)
    yaw, t = 0.0, 1.0
    for _ in range(4):                          # 0.8 of the 1.2 rad
        yaw, t = yaw + direction * 0.2, t + 0.25
        r = drive(pipe, wall_scene(), [(0.04, 0.0, yaw, t)])[0]
    assert r.status == pipeline.TURNING and 'turning 23 deg more' in r.reason
    pipe.configure(WIDE.replace(blocked_turn_rad_s=0.0))
    assert drive(pipe, wall_scene(), [(0.04, 0.0, yaw, 2.25)])[0].command.stop
    pipe.configure(WIDE)
    r = drive(pipe, wall_scene(), [(0.04, 0.0, yaw, 2.5)])[0]
    assert r.status == pipeline.TURNING and 'turning 23 deg more' in r.reason
    # A configuration asking for less than turned already ends the turn at the next frame,
    # as the turn's own end would: here the wall remembered ahead asks for min_turn_rad more.
    pipe.configure(WIDE.replace(blocked_turn_rad=0.5))
    r = drive(pipe, wall_scene(), [(0.04, 0.0, yaw, 2.75)])[0]
    assert r.status == pipeline.TURNING and 'remembered obstacle' in r.reason
    assert r.command.linear_m_s == 0.0 and r.command.angular_rad_s == direction * 0.3


def blocked_by_the_wall(cfg=WIDE):
    """Return a pipeline stopped at the wall (turning, if ``cfg`` turns), and its result."""
    pipe = Pipeline(cfg)
    blocked = drive(pipe, wall_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert blocked.status == pipeline.BLOCKED and blocked.command.linear_m_s == 0
    return pipe, blocked


def test_a_turn_in_place_that_does_not_turn_stalls():
    pipe, blocked = blocked_by_the_wall()
    direction = np.sign(blocked.command.angular_rad_s)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    window_s = CFG.max_pair_interval_s
    # Turning at 0.2 rad/s where 0.3 is asked for: slow, but no stall (more than half).
    slow = [pipe.process(Frame(wall, int((1.0 + t) * 1e9), (0.04, 0.0, direction * 0.2 * t)))
            for t in np.arange(0.5, 5.5, 0.5)]
    assert {r.status for r in slow} == {pipeline.TURNING}
    # Frozen yaw: after stall_windows windows of no turn, a stop until the odometry moves.
    yaw, t0 = direction * 0.2 * 5.0, 6.0
    frozen = [pipe.process(Frame(wall, int((t0 + t) * 1e9), (0.04, 0.0, yaw)))
              for t in np.arange(0.5, CFG.stall_windows * window_s + 2.0, 0.5)]
    statuses = [r.status for r in frozen]
    first = statuses.index(pipeline.STALLED)
    assert set(statuses[:first]) == {pipeline.TURNING}
    # Within stall_windows windows of the freeze (the first one began while it turned).
    assert (CFG.stall_windows - 1) * window_s < (first + 1) * 0.5 <= CFG.stall_windows * window_s
    assert set(statuses[first:]) == {pipeline.STALLED}
    assert all(r.command == pipeline.STOP for r in frozen[first:])
    assert 'the base does not turn, or the odometry is frozen' in frozen[-1].reason
    # The stop and its turn stay: the odometry restarted (a new epoch), the turn goes on,
    # and the robot does not creep towards the wall it stopped for.
    t = t0 + CFG.stall_windows * window_s + 2.5
    resumed = pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, yaw), 1))
    assert resumed.status == pipeline.TURNING
    assert resumed.command == pipeline.Command(0.0, direction * 0.3, False)
    # Its windows count afresh: a slow start (a window without turning) does not stall it
    # again, and it turns to its end.
    yaws = [yaw + direction * 0.3 * max(k - 3.5, 0.0) for k in np.arange(0.5, 6.0, 0.5)]
    later = [pipe.process(Frame(wall, int((t + 0.5 * (i + 1)) * 1e9), (0.04, 0.0, y), 1))
             for i, y in enumerate(yaws)]
    assert pipeline.STALLED not in {r.status for r in later}
    assert later[-1].status != pipeline.TURNING and not later[-1].command.stop


def test_klt_tracks_do_not_chain_so_confirmation_and_summed_scores_change_nothing():
    sc = scene()

    def last_pair(**changes):
        pipe = Pipeline(CFG.replace(detector='klt', **changes))
        for x, t in ((0.0, 0.0), (0.04, 1.0), (0.08, 2.0)):
            res = pipe.process(frame(pipe, sc, x, t)[0])
        assert res.status == pipeline.OK
        return res

    for mode in ('adaptive', 'paper'):
        plain = last_pair(classifier_mode=mode)
        assert np.count_nonzero(plain.contacts.triangulated) > 10
        for changes in (dict(triangulated_confirm_m=0.05), dict(track_max_baseline_m=1.0)):
            res = last_pair(classifier_mode=mode, **changes)
            np.testing.assert_array_equal(res.features.score_mm, plain.features.score_mm)
            np.testing.assert_array_equal(res.features.label, plain.features.label)
            np.testing.assert_array_equal(res.contacts.xy_base, plain.contacts.xy_base)


def test_without_triangulated_confirm_m_every_triangulated_point_counts_chains_or_not():
    # Chains kept for track_max_baseline_m: the first pair's triangulated contacts count
    # in view all the same (no earlier pair confirms them, none needs to).
    contacts = []
    for track_m in (0.0, 1.0):
        cfg = CFG.replace(classifier_mode='paper', track_max_baseline_m=track_m)
        _, res, _ = run_pair(cfg=cfg)
        assert res.status == pipeline.OK
        contacts.append(res.contacts)
    assert np.count_nonzero(contacts[0].triangulated) > 5
    np.testing.assert_array_equal(contacts[1].xy_base, contacts[0].xy_base)
    np.testing.assert_array_equal(contacts[1].triangulated, contacts[0].triangulated)


def test_the_betas_decide_the_signed_mode_and_the_noise_most_of_the_adaptive_one():
    # Every zone's beta from 21 mm to 500 mm: the signed mode takes most of the box's
    # features below the horizon for ground; the adaptive one decides them by their noise.
    def labels(mode, beta_mm):
        _, res, _ = run_pair(cfg=CFG.replace(
            classifier_mode=mode, beta_zone0_mm=beta_mm, beta_zone1_mm=beta_mm,
            beta_zone2_mm=beta_mm, refine_enabled=False))
        assert res.status == pipeline.OK
        return np.where(res.features.zone == 3, -1, res.features.label)    # below the horizon

    signed, signed_high = labels('signed', 21.0), labels('signed', 500.0)
    adaptive, adaptive_high = labels('adaptive', 21.0), labels('adaptive', 500.0)
    assert np.count_nonzero(signed == OBSTACLE) >= 10
    assert np.count_nonzero(signed_high == OBSTACLE) <= 3
    assert np.count_nonzero(adaptive_high == OBSTACLE) >= 10
    assert np.count_nonzero(adaptive != adaptive_high) <= 3


def test_a_stop_turns_to_the_clearer_side_and_left_when_both_are_as_clear():
    # Left is +angular.z (REP-103).
    ctx = SimpleNamespace(pose=(0.0, 0.0, 0.0))
    for left, right, sign in ((2.0, 2.0, 1.0), (2.0, 3.0, -1.0), (3.0, 2.0, 1.0)):
        pipe = Pipeline(WIDE)
        cmd = pipe._stop(ctx, 'blocked', left, right)
        assert cmd.linear_m_s == 0.0 and np.sign(cmd.angular_rad_s) == sign, (left, right)


def test_a_restart_or_a_resumed_pause_counts_a_turns_slow_windows_afresh():
    # Frozen yaw, two slow windows of 3 s to a stall: one slow window (at 4.5 s), then new
    # parameters or a pause of the turn rate at 5 s; the windows count afresh from there.
    def first_stall_s(change):
        pipe, _ = blocked_by_the_wall(WIDE.replace(stall_windows=2, blocked_turn_rad=6.0))
        wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
        for t in np.arange(1.5, 14.0, 0.5):
            if t == 5.0:
                change(pipe)
            if pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, 0.0))).status == \
                    pipeline.STALLED:
                return t

    def pause(pipe):
        pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=0.0))
        pipe.configure(pipe.cfg.replace(blocked_turn_rad_s=0.3))

    assert first_stall_s(lambda pipe: None) == 7.5
    assert first_stall_s(lambda pipe: pipe.configure(pipe.cfg.replace(edge_low=41.0))) == 11.0
    assert first_stall_s(pause) == 11.0


def test_only_yaw_towards_the_turn_counts_and_a_yaw_jump_is_no_turn():
    # 20 s without turning would stall (test_a_turn_in_place_that_does_not_turn_stalls).
    pipe, blocked = blocked_by_the_wall(WIDE.replace(stall_windows=1000))
    direction = np.sign(blocked.command.angular_rad_s)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image

    def at(yaw, t):
        return pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, yaw)))
    # Odometry jitter of +-0.01 rad at 4 Hz for 20 s, standing still: no progress.
    results = [at(0.01 * (-1) ** k, 1.0 + 0.25 * k) for k in range(1, 81)]
    assert all(r.status == pipeline.TURNING for r in results)
    assert 'turning 69 deg more' in results[-1].reason
    # Turned 0.3 rad the wrong way in 0.75 s: that is 0.3 rad more to go.
    r = at(-direction * 0.3, 22.0)
    assert r.status == pipeline.TURNING and 'turning 86 deg more' in r.reason
    # A yaw jump of 1.5 rad in 0.25 s counts as 2 * max_angular_rad_s * 0.25 s, 0.25 rad, and
    # so does the jump back: a glitch out and back costs nothing.
    r = at(direction * 1.2, 22.25)
    assert r.status == pipeline.TURNING and 'turning 72 deg more' in r.reason
    r = at(-direction * 0.3, 22.5)
    assert r.status == pipeline.TURNING and 'turning 86 deg more' in r.reason


def test_a_slightly_late_frame_is_ignored_and_a_stop_kept():
    pipe, blocked = blocked_by_the_wall(WIDE.replace(blocked_turn_rad_s=0.0))
    late = drive(pipe, wall_scene(), [(0.04, 0.0, 0.0, 0.999)])[0]
    assert late.status == pipeline.LATE_FRAME and late.command.stop
    assert drive(pipe, wall_scene(), [(0.04, 0.0, 0.0, 1.5)])[0].command.stop
    remembered = len(pipe._memory.xy)
    assert remembered > 0
    # Further back than odom_tolerance_s, but the odometry did not go back (the same epoch):
    # a stray frame, ignored; the stop and the remembered contacts stay.
    back_s = 1.5 - WIDE.odom_tolerance_s - 0.01
    stray = drive(pipe, wall_scene(), [(0.04, 0.0, 0.0, back_s)])[0]
    assert stray.status == pipeline.LATE_FRAME and stray.command.stop
    assert 'odometry did not go back' in stray.reason and len(pipe._memory.xy) == remembered
    # The odometry went back too (a new epoch): a clock reset, from scratch.
    cam = pipe.camera(256, 192)
    reset = pipe.process(Frame(render(cam, (0.04, 0.0, 0.0), wall_scene()).gray,
                               int(back_s * 1e9), (0.04, 0.0, 0.0), odometry_epoch=1))
    assert reset.status == pipeline.FIRST_FRAME and not len(pipe._memory.xy)


def test_time_going_back_with_the_odometry_starts_as_a_new_pipeline_would():
    pipe, blocked = blocked_by_the_wall()
    assert blocked.command.angular_rad_s != 0.0                     # turning in place
    cam = pipe.camera(256, 192)
    back = Frame(render(cam, (0.04, 0.0, 0.0), wall_scene()).gray, int(0.2e9),
                 (0.04, 0.0, 0.0), odometry_epoch=1)
    res, fresh = pipe.process(back), Pipeline(WIDE).process(back)
    assert (res.status, res.reason, res.command) == (fresh.status, fresh.reason, fresh.command)
    assert res.status == pipeline.FIRST_FRAME and not len(pipe._memory.xy)


def test_frame_order_tells_duplicates_late_frames_and_time_going_back():
    pipe = Pipeline(WIDE)
    assert pipe.frame_order(int(1e9)) == (None, 0.0)          # nothing taken yet
    pipe.process(frame(pipe, wall_scene(), 0.0, 1.0)[0])
    tol = WIDE.odom_tolerance_s
    assert pipe.frame_order(int(1e9)) == (pipeline.DUPLICATE, 0.0)
    assert pipe.frame_order(int(1.5e9)) == (None, -0.5)
    order, back_s = pipe.frame_order(int((1.0 - tol) * 1e9))
    assert order == pipeline.LATE_FRAME and back_s == pytest.approx(tol)
    order, back_s = pipe.frame_order(int((1.0 - tol - 0.01) * 1e9))
    assert order == pipeline.TIME_BACK and back_s == pytest.approx(tol + 0.01)
    # New parameters or intrinsics pair afresh, but time goes on: only reset() forgets it.
    pipe.configure(WIDE.replace(linear_speed_m_s=0.05))
    pipe.set_intrinsics(pipe.camera(256, 192).intrinsics)
    assert pipe.frame_order(int(1e9)) == (pipeline.DUPLICATE, 0.0)
    pipe.reset()
    assert pipe.frame_order(int(1e9)) == (None, 0.0)


def test_a_non_finite_malformed_or_absurd_pose_or_stamp_stops_and_changes_nothing():
    pipe, blocked = blocked_by_the_wall()
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    for pose in [(np.nan, 0.0, 0.0), (0.04, np.inf, 0.0), (0.04, 0.0, np.nan), None, (0.04, 0.0),
                 (0.04, 0.0, 0.0, 1.0), ('a', 0.0, 0.0), (1e300, 0.0, 0.0), (0.0, -1.1e9, 0.0)]:
        res = pipe.process(Frame(wall, int(1.25e9), pose))
        assert res.status == pipeline.BAD_POSE and res.command == pipeline.STOP
        assert 'is not three finite numbers' in res.reason
    for stamp in (np.nan, np.inf, 'a', None):
        res = pipe.process(Frame(wall, stamp, (0.04, 0.0, -0.1)))
        assert res.status == pipeline.BAD_IMAGE and res.command == pipeline.STOP
        assert 'is not a time in integer nanoseconds' in res.reason
    r = pipe.process(Frame(wall, int(1.25e9), (0.04, 0.0, -0.1)))
    assert r.status == pipeline.TURNING and r.command == blocked.command


def test_a_pose_too_large_for_a_float_or_a_stamp_beyond_int64_stops_and_changes_nothing():
    pipe, blocked = blocked_by_the_wall()
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    for pose in [(10 ** 400, 0.0, 0.0), (0.04, 0.0, -10 ** 309)]:
        res = pipe.process(Frame(wall, int(1.25e9), pose))
        assert res.status == pipeline.BAD_POSE and res.command == pipeline.STOP
    for stamp in (2 ** 63, 10 ** 30, -2 ** 63 - 1):
        res = pipe.process(Frame(wall, stamp, (0.04, 0.0, -0.1)))
        assert res.status == pipeline.BAD_IMAGE and res.command == pipeline.STOP
        assert 'is not a time in integer nanoseconds' in res.reason
    r = pipe.process(Frame(wall, int(1.25e9), (0.04, 0.0, -0.1)))
    assert r.status == pipeline.TURNING and r.command == blocked.command


def test_odometry_in_utm_coordinates_gives_the_same_decisions(pair):
    # GPS-fused odometry: positions of some 4.5e6 m are no absurd poses.
    _, res, _ = pair
    pipe, sc = Pipeline(CFG), scene()
    far = []
    for x, t in ((0.0, 0.0), (0.04, 1.0)):
        f = frame(pipe, sc, x, t)[0]
        far.append(pipe.process(dataclasses.replace(f, pose=(5e5 + x, 4.5e6, 0.0))))
    assert far[1].status == res.status and far[1].command == pytest.approx(res.command)
    np.testing.assert_array_equal(far[1].features.label, res.features.label)


@pytest.mark.parametrize('change', [dict(camera_yaw_rad=np.pi),   # looking backwards
                                    dict(roi_radius_m=0.5)])       # inside the blind zone
def test_a_camera_that_sees_no_floor_in_the_roi_stops(change):
    pipe = Pipeline(CFG.replace(**change))
    res = [pipe.process(frame(pipe, scene(), 0.01 * k, k)[0]) for k in range(3)]
    assert all(r.status == pipeline.NO_VIEW and r.command == pipeline.STOP for r in res)
    assert 'camera_*' in res[0].reason and 'roi_radius_m' in res[0].reason


def test_a_pair_needs_a_baseline_above_zero():
    with pytest.raises(ConfigError):
        Config(min_baseline_m=0.0)


def test_after_a_gap_in_the_images_a_decision_to_drive_is_not_held():
    pipe = Pipeline(CFG)
    sc = scene()
    decided = drive(pipe, sc, [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    assert decided.status == pipeline.OK and decided.command.angular_rad_s != 0
    late = drive(pipe, sc, [(0.05, 0.0, 0.0, 1.0 + CFG.max_pair_interval_s + 1.0)])[0]
    assert late.status == pipeline.FIRST_FRAME
    assert late.command == pipeline.Command(CFG.startup_speed_m_s, 0.0, False)


def test_a_remembered_contour_contact_counts_as_one_seen():
    # A low box: its one contour contact, 1.29 m ahead, blocks its sector. Once in the blind
    # zone it is remembered and still blocks (as a triangulated point it would need two).
    sc = Scene(boxes=(Box(0.95, 0.0, 0.0, 0.2, 0.2, 0.15, texture_seed=5, texture='crate'),),
               floor_seed=1)
    pipe = Pipeline(CFG.replace(blocked_turn_rad_s=0.0))
    seen = drive(pipe, sc, [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])[1]
    c = seen.contacts
    assert seen.status == pipeline.OK and c.in_roi.sum() == 1 and not c.triangulated[c.in_roi]
    later = drive(pipe, Scene(floor_seed=1), [(0.86, 0.0, 0.0, 5.0), (0.90, 0.0, 0.0, 6.0)])[1]
    assert len(later.remembered_xy_base) == 1
    assert later.status == pipeline.BLOCKED and later.command.stop


def test_a_new_odometry_epoch_pairs_afresh_and_forgets_the_remembered_contacts():
    cfg = CFG.replace(blocked_turn_rad_s=0.0)
    runs = []
    for epoch in (0, 1):
        pipe = Pipeline(cfg)
        drive(pipe, box_ahead_scene(), [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)])
        cam = pipe.camera(256, 192)
        runs.append([pipe.process(Frame(render(cam, (x, 0.0, 0.0), Scene(floor_seed=1)).gray,
                                        int(t * 1e9), (x, 0.0, 0.0), epoch))
                     for x, t in [(0.4, 2.0), (0.44, 3.0)]])
    same, broken = runs
    assert same[1].status == pipeline.BLOCKED and len(same[1].remembered_xy_base)
    assert broken[0].status == pipeline.FIRST_FRAME
    assert broken[1].status == pipeline.OK and len(broken[1].remembered_xy_base) == 0


def test_a_turn_goes_on_while_a_remembered_obstacle_lies_ahead():
    pipe, blocked = blocked_by_the_wall()
    direction = np.sign(blocked.command.angular_rad_s)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    # A contour contact remembered 0.3 m ahead of where the 1.2 rad turn ends.
    end = remembered_at_the_turn_end(pipe, direction, [(0.3, 0.0)], [False])
    yaws = direction * np.array([0.4, 0.8, 1.25, 1.6, 1.95, 2.3, 2.65, 3.0])

    def turn(pipe, yaws):
        """Process the wall frames seen at ``yaws``, one a second from 2 s on."""
        return [pipe.process(Frame(wall, int((2 + k) * 1e9), (0.04, 0.0, yaw)))
                for k, yaw in enumerate(yaws)]
    res = turn(pipe, yaws)
    assert [r.status for r in res[:2]] == [pipeline.TURNING] * 2
    # At 1.2 rad the turn would be done, but the contact is ahead: 0.3 rad more, and again
    # until it has left the corridor (past 90 deg: it is nearer than the corridor is wide).
    assert res[2].status == pipeline.TURNING
    assert 'remembered obstacle 0.30 m ahead; turning 17 deg more' in res[2].reason
    done = next(k for k, r in enumerate(res) if r.status != pipeline.TURNING)
    assert abs(yaws[done] - end) > np.pi / 2 > abs(yaws[done - 1] - end) - 0.35
    assert res[done].status == pipeline.FIRST_FRAME and res[done].command.linear_m_s > 0
    assert all(r.command.linear_m_s == 0 for r in res[:done])
    # With min_turn_rad 0 the turn goes on by blocked_turn_rad (1.2 rad) instead.
    pipe, _ = blocked_by_the_wall(WIDE.replace(min_turn_rad=0.0))
    remembered_at_the_turn_end(pipe, direction, [(0.3, 0.0)], [False])
    res = turn(pipe, yaws[:3])
    assert 'remembered obstacle 0.30 m ahead; turning 69 deg more' in res[2].reason


def remembered_at_the_turn_end(pipe, direction, points_base, triangulated, t_s=1.0):
    """Put remembered contacts at ``points_base`` (base_link where a 1.2 rad turn ends)."""
    end = direction * WIDE.blocked_turn_rad
    c, s = np.cos(end), np.sin(end)
    xy = np.array([[0.04 + c * x - s * y, s * x + c * y] for x, y in points_base])
    pipe._memory = pipeline._Memory(np.full(len(xy), int(t_s * 1e9)), xy,
                                    np.array(triangulated))
    return end


def test_the_check_after_a_turn_counts_remembered_contacts_per_sector():
    # Two triangulated points in two sectors occupy none (a stray triangulates anywhere).
    pipe, blocked = blocked_by_the_wall()
    direction = np.sign(blocked.command.angular_rad_s)
    end = remembered_at_the_turn_end(pipe, direction, [(0.3, 0.15), (0.3, -0.15)], [True, True])
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    res = [pipe.process(Frame(wall, int((2 + k) * 1e9), (0.04, 0.0, yaw)))
           for k, yaw in enumerate(np.linspace(0.0, end * 1.05, 4)[1:])]
    assert res[-1].status == pipeline.FIRST_FRAME


def test_the_check_after_a_turn_is_the_stop_rule():
    # A contact remembered 0.25 m aside ahead of the body's front is in the inflated corridor
    # that stops forward motion: the turn goes on; as far aside beside the body it is not.
    for point, held in (((0.35, 0.25), True), ((0.1, 0.25), False)):
        pipe = Pipeline(CFG)
        wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
        pipe.process(Frame(wall, int(1e9), (0.04, 0.0, 0.0)))
        pipe._last_command = pipeline.STOP
        pipe._held_turn = pipeline._Turn(1.0, 0.0, 0.0, 'obstacle 0.30 m ahead', 0.3)
        c, s = np.cos(0.4), np.sin(0.4)         # where the 0.3 rad turn is found done
        pipe._memory = pipeline._Memory(np.array([10 ** 9]), np.array(
            [[0.04 + c * point[0] - s * point[1], s * point[0] + c * point[1]]]),
            np.array([False]))
        res = [pipe.process(Frame(wall, int(t * 1e9), (0.04, 0.0, yaw)))
               for t, yaw in ((1.5, 0.2), (2.0, 0.4))]
        assert res[0].status == pipeline.TURNING
        assert (res[1].status == pipeline.TURNING) == held, point
        if held:
            assert 'remembered obstacle 0.35 m ahead' in res[1].reason


def test_without_any_turn_angle_a_remembered_contact_does_not_hold_the_robot():
    # min_turn_rad and blocked_turn_rad 0: a turn towards a heading ends, and the robot creeps
    # (there is no angle to turn on by; before, it stood for good).
    cfg = WIDE.replace(min_turn_rad=0.0, blocked_turn_rad=0.0)
    pipe = Pipeline(cfg)
    wall = frame(pipe, wall_scene(), 0.04, 0.0)[0].image
    pipe.process(Frame(wall, int(1e9), (0.04, 0.0, 0.0)))
    pipe._last_command = pipeline.STOP
    pipe._held_turn = pipeline._Turn(1.0, 0.0, 0.0, 'obstacle 0.30 m ahead', 0.3)
    remembered_at_the_turn_end(pipe, 0.0, [(0.3, 0.0)], [False])
    res = [pipe.process(Frame(wall, int((1 + 0.5 * k) * 1e9), (0.04, 0.0, 0.2 * k)))
           for k in range(1, 4)]
    assert [r.status for r in res] == [pipeline.TURNING, pipeline.FIRST_FRAME,
                                       pipeline.ACCUMULATING]
    assert res[-1].command.linear_m_s > 0


def test_a_blocked_robot_turns_away_from_a_remembered_obstacle_beside_the_view():
    poses = [(0.0, 0.0, 0.0, 0.0), (0.04, 0.0, 0.0, 1.0)]
    direction = np.sign(blocked_by_the_wall()[1].command.angular_rad_s)
    pipe = Pipeline(WIDE)
    drive(pipe, wall_scene(), poses[:1])
    # A contact remembered 0.4 m away, 80 deg to the side the robot would turn to.
    side = direction * np.radians(80.0)
    pipe._memory = pipeline._Memory(np.array([0]), np.array(
        [[0.4 * np.cos(side), 0.4 * np.sin(side)]]), np.array([False]))
    blocked = drive(pipe, wall_scene(), poses[1:])[0]
    assert blocked.status == pipeline.BLOCKED and len(blocked.remembered_xy_base) == 1
    assert np.sign(blocked.command.angular_rad_s) == -direction


def _additions_seen(cfg):
    """Pairs processed on bags/sample and what the additions beyond the paper gave in them."""
    frames = read_bag_frames([os.path.join(ROOT, 'bags', 'sample')], cfg, 81)
    pipe = Pipeline(cfg, frames[0][1])
    seen = dict(pairs=0, yaw_refined=0, triangulated=0, remembered=0, baseline_m=0.0)
    for frame, _ in frames:
        res = pipe.process(frame)
        if res.processed:
            seen['pairs'] += 1
            seen['yaw_refined'] += res.yaw_correction_rad != 0.0
            seen['triangulated'] += int(res.contacts.triangulated.sum())
            seen['remembered'] += len(res.remembered_xy_base)
            seen['baseline_m'] = max(seen['baseline_m'], res.baseline_m)
    return seen


def test_paper_overlay_runs_the_paper_method():
    paper = _additions_seen(load_params_file(os.path.join(ROOT, 'config', 'paper.yaml')))
    default = _additions_seen(CFG)
    assert default['yaw_refined'] and default['triangulated'] and default['remembered']
    assert paper['pairs'] >= 10
    assert paper['yaw_refined'] == paper['triangulated'] == paper['remembered'] == 0
    # Consecutive keyframes 31 mm apart (the next frame past it), not reaching back 0.1 m.
    assert paper['baseline_m'] < 0.05 < default['baseline_m']
