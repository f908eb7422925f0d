"""Polar histogram and steering invariants (Section 5.3, REP-103 signs)."""

import math

import numpy as np
import pytest

from ipt_nav import occupancy
from ipt_nav.camera import camera_model
from ipt_nav.config import Config
from ipt_nav.geometry import backproject_to_floor
from ipt_nav.occupancy import contact_points, floor_end_pixels, polar_histogram, sector_edges
from ipt_nav.steering import Steering, command, free_gaps, in_path, min_gap_rad, steer

# The paper's rules: no inflation of contact points, the centre of the widest gap.
CFG = Config(obstacle_inflation_m=0.0, steering_rule='widest')


def points_at(ranges, bearings_deg):
    rng = np.asarray(ranges, float)
    b = np.radians(np.asarray(bearings_deg, float))
    return np.column_stack((rng * np.cos(b), rng * np.sin(b)))


def decide(ranges, bearings_deg, cfg=CFG):
    n = len(sector_edges(cfg)) - 1
    occ = polar_histogram(points_at(ranges, bearings_deg), np.ones(n, bool), cfg)
    decision = steer(occ, cfg)
    return occ, decision, command(decision, cfg)


def test_free_roi_goes_straight_at_paper_speed():
    _, decision, cmd = decide([], [])
    assert not decision.stop and decision.angle_rad == pytest.approx(0.0)
    assert cmd.linear_m_s == pytest.approx(0.04) and cmd.angular_rad_s == 0.0


def test_obstacle_on_the_left_turns_right():
    _, decision, cmd = decide([0.8, 0.9, 1.0], [5.0, 15.0, 25.0])
    assert decision.angle_rad < 0 and cmd.angular_rad_s < 0


def test_mirrored_scene_gives_mirrored_command():
    rng = np.random.default_rng(3)
    for _ in range(20):
        n = int(rng.integers(1, 12))
        r, b = rng.uniform(0.3, 1.4, n), rng.uniform(-88, 88, n)
        _, d1, c1 = decide(r, b)
        _, d2, c2 = decide(r, -b)
        assert d1.stop == d2.stop
        if not d1.stop and abs(d1.angle_rad) > 1e-9:
            # Equal-width gaps mirrored about 0 are the only tie; it is broken to the right.
            widths = sorted(g[1] - g[0] for g in d1.gaps)
            if len(widths) > 1 and math.isclose(widths[-1], widths[-2]):
                continue
            assert d2.angle_rad == pytest.approx(-d1.angle_rad)
            assert c2.angular_rad_s == pytest.approx(-c1.angular_rad_s)


def test_fully_blocked_roi_stops():
    bearings = np.arange(-87.5, 90.0, 5.0)
    _, decision, cmd = decide(np.full(len(bearings), 1.0), bearings)
    assert decision.stop and decision.angle_rad == 0.0 and decision.gaps == []
    assert cmd.stop and cmd.linear_m_s == 0.0 and cmd.angular_rad_s == 0.0


def test_gaps_narrower_than_the_robot_are_excluded():
    # Obstacles every 10 deg leave 5 deg gaps; the robot needs 2*asin(0.19/1.5) = 14.6 deg.
    bearings = np.arange(-87.5, 90.0, 10.0)
    assert math.degrees(min_gap_rad(CFG)) == pytest.approx(14.55, abs=0.01)
    _, decision, _ = decide(np.full(len(bearings), 1.0), bearings)
    assert decision.stop
    narrow_robot = CFG.replace(robot_width_m=0.05)
    _, decision, _ = decide(np.full(len(bearings), 1.0), bearings, narrow_robot)
    assert not decision.stop


def test_contacts_outside_roi_are_ignored():
    occ, decision, _ = decide([1.6, 3.0], [0.0, 10.0])
    assert occ.counts.sum() == 0 and decision.angle_rad == pytest.approx(0.0)


def test_widest_gap_centre_is_the_heading():
    # Blocked from -90 to -30 and from 40 to 90: one gap [-30, 40], centre +5 deg.
    bearings = list(np.arange(-87.5, -30, 5.0)) + list(np.arange(42.5, 90, 5.0))
    _, decision, _ = decide(np.full(len(bearings), 1.0), bearings)
    assert math.degrees(decision.angle_rad) == pytest.approx(5.0)
    assert free_gaps(np.array([True, False, True, True]), np.arange(5.0)) == [(0, 1), (2, 4)]


def test_between_gaps_of_equal_width_the_one_nearer_straight_ahead_wins():
    # Free 10 to 30 deg and -60 to -40 deg (both 20 deg wide), and mirrored; all else blocked.
    # Then free -25 to -5 deg and 0 to 20 deg: the nearer centre (10 deg) has the gap end
    # farther from straight ahead (20 deg against 5).
    centres = np.arange(-87.5, 90.0, 5.0)
    layouts = [(((10, 30), (-60, -40)), 20.0), (((-25, -5), (0, 20)), 10.0)]
    for (a, b), heading_deg in layouts:
        for side in (1.0, -1.0):
            free = ((centres > a[0]) & (centres < a[1])) | ((centres > b[0]) & (centres < b[1]))
            bearings = side * centres[~free]
            _, decision, _ = decide(np.full(len(bearings), 1.0), bearings)
            assert len(decision.gaps) == 2
            assert math.degrees(decision.angle_rad) == pytest.approx(side * heading_deg)


def test_command_never_exceeds_its_limits():
    rng = np.random.default_rng(7)
    cfg = CFG.replace(steer_gain=5.0, max_angular_rad_s=0.3)
    for _ in range(50):
        n = int(rng.integers(0, 30))
        _, _, cmd = decide(rng.uniform(0.2, 1.5, n), rng.uniform(-90, 90, n), cfg)
        assert abs(cmd.angular_rad_s) <= 0.3 + 1e-12
        assert 0.0 <= cmd.linear_m_s <= cfg.linear_speed_m_s


def test_speed_falls_linearly_with_the_angle_to_min_speed_fraction_at_90_degrees():
    cfg = CFG.replace(min_speed_fraction=0.25)
    for angle_deg, share in ((0.0, 1.0), (45.0, 0.625), (-90.0, 0.25), (135.0, 0.25)):
        cmd = command(Steering(math.radians(angle_deg), False, []), cfg)
        assert cmd.linear_m_s == pytest.approx(share * cfg.linear_speed_m_s)


def test_laser_ranges_follow_rep117():
    n = len(sector_edges(CFG)) - 1
    observed = np.zeros(n, bool)
    observed[10:26] = True
    # A contact 2 deg left in view, and one 62 deg right beside the view (remembered).
    occ = polar_histogram(points_at([0.7, 0.9, 1.2], [2.0, 3.0, -62.0]), observed, CFG)
    ranges = occ.laser_ranges()
    i = int(np.searchsorted(occ.sector_edges_rad, math.radians(2.0)) - 1)
    assert ranges[i] == pytest.approx(0.7)
    free = observed.copy()
    free[i] = False
    assert np.all(np.isposinf(ranges[free]))
    # The contact beside the view is still a measurement; the rest unseen is NaN.
    j = int(np.searchsorted(occ.sector_edges_rad, math.radians(-62.0)) - 1)
    assert not observed[j] and ranges[j] == pytest.approx(1.2)
    unseen = ~observed
    unseen[j] = False
    assert np.all(np.isnan(ranges[unseen]))
    # The counts (the scan's intensities) are per sector: two contacts in sector i, one in j.
    counts = np.zeros(n)
    counts[i], counts[j] = 2, 1
    np.testing.assert_array_equal(occ.counts, counts)
    assert ranges.dtype == np.float32 and len(ranges) == 36


def test_inflation_keeps_the_body_clear_of_near_contacts():
    cfg = CFG.replace(obstacle_inflation_m=0.25)
    # A single contact 0.5 m ahead, 12 deg left: without inflation the robot would head
    # for the centre of [-90, 10], passing it; inflated, its sector [10, 15] blocks
    # 30 deg more on either side.
    occ, decision, _ = decide([0.5], [12.0], cfg)
    assert occ.occupied.sum() == 1 and occ.blocked.sum() == 13
    blocked = np.degrees(occ.sector_edges_rad)[np.flatnonzero(occ.blocked)[[0, -1]] + [0, 1]]
    assert blocked.tolist() == pytest.approx([-20.0, 45.0])
    assert math.degrees(decision.angle_rad) == pytest.approx(-55.0)
    # Far contacts block less: 1.4 m away, asin(0.25 / 1.4) = 10.3 deg.
    occ, _, _ = decide([1.4], [2.5], cfg)
    assert occ.blocked.sum() == 7
    # LaserScan ranges stay the nearest contact per occupied sector.
    assert np.isfinite(occ.laser_ranges()).sum() == 1


def test_a_lone_triangulated_point_does_not_occupy_a_sector():
    n = len(sector_edges(CFG)) - 1
    lone = polar_histogram(np.zeros((0, 2)), np.ones(n, bool), CFG, points_at([0.3], [0.0]))
    assert not lone.occupied.any()
    pair = polar_histogram(np.zeros((0, 2)), np.ones(n, bool), CFG,
                           points_at([0.3, 0.9, 1.0], [1.0, 2.0, 3.0]))
    # Occupied at the second-nearest range: one outlier cannot pull it in.
    assert pair.occupied.sum() == 1 and pair.nearest_m[pair.occupied][0] == pytest.approx(0.9)


def test_nearest_rule_turns_only_as_much_as_needed():
    cfg = Config()
    assert cfg.steering_rule == 'nearest'
    # Nothing ahead: straight on.
    _, decision, _ = decide([], [], cfg)
    assert decision.angle_rad == 0.0
    # A contact 1 m ahead, slightly left: sectors [0, 5] +- 14.5 deg are blocked, so the
    # nearest heading clear of them by half the robot's gap angle is -14.5 - 7.3 deg.
    occ, decision, cmd = decide([1.0], [2.0], cfg)
    lo = occ.sector_edges_rad[np.flatnonzero(occ.blocked)[0]]
    assert decision.angle_rad == pytest.approx(lo - 0.5 * min_gap_rad(cfg))
    assert cmd.angular_rad_s < 0
    # Turning slows the robot down: 30% of the speed at 90 deg.
    share = 1.0 - 0.7 * abs(decision.angle_rad) / (np.pi / 2)
    assert cmd.linear_m_s == pytest.approx(cfg.linear_speed_m_s * share)
    # Mirrored.
    _, mirrored, _ = decide([1.0], [-2.0], cfg)
    assert mirrored.angle_rad == pytest.approx(-decision.angle_rad)


def test_corridor_clearance_counts_only_obstacles_in_the_robot_path():
    cfg = Config()
    for side in (1.0, -1.0):        # left, and mirrored to the right
        # In the sector at straight ahead: its full range.
        occ, decision, _ = decide([0.6], [side * 3.0], cfg)
        assert decision.clearance_m == pytest.approx(0.6)
        # 1 m away at 40 deg is 0.64 m to the side: outside the 0.25 m corridor.
        _, decision, _ = decide([1.0], [side * 40.0], cfg)
        assert decision.clearance_m == np.inf
        # Without inflation (the paper's rule) the corridor is still the robot's width: 0.35 m
        # ahead and 0.16 m aside is in its path, counted at its sector's edge nearer ahead.
        _, decision, _ = decide([0.385], [side * 24.6], CFG)
        assert decision.clearance_m == pytest.approx(0.385 * np.cos(np.radians(20.0)))


def test_beside_the_body_only_contacts_within_its_half_width_are_in_its_path():
    cfg = Config()          # 0.38 m wide, its front 0.23 m ahead, the corridor 0.32 m
    # 0.3 m away at 80-85 deg: 0.3 m aside, short of the front; driving straight on passes
    # it 0.1 m clear of the body, so it does not stop forward motion.
    for side in (1.0, -1.0):        # left, and mirrored to the right
        _, decision, _ = decide([0.3], [side * 84.0], cfg)
        assert decision.clearance_m == np.inf
        # As far aside, but ahead of the front: inside the inflated corridor.
        _, decision, _ = decide([0.5], [side * 32.0], cfg)
        assert decision.clearance_m == pytest.approx(0.5 * np.cos(np.radians(30.0)))
        # Beside the body within its half width (a remembered contact, say): in its path.
        _, decision, _ = decide([0.2], [side * 32.0], cfg)
        assert decision.clearance_m == pytest.approx(0.2 * np.cos(np.radians(30.0)))
    xy = np.array([[0.1, 0.25], [0.3, -0.25], [0.1, -0.15], [-0.1, 0.0], [0.3, 0.33]])
    assert in_path(xy, cfg).tolist() == [False, True, True, False, False]


def test_floor_end_is_the_base_of_a_plain_patch_above_a_textured_band():
    cfg = Config(floor_end_columns=4, floor_end_min_run=1)     # bands of 64 px at 256x192
    cam = camera_model(cfg, 256, 192)
    horizon = cam.horizon_row()
    column = [[20.0, v] for v in (185.0, 178.0, 172.0)]
    ground = np.array(column + [[u + 64.0, v] for u, v in column]
                      + [[u + 128.0, v] for u, v in column] + [[200.0, 180.0]])
    keypoints = np.vstack((ground, [[80.0, 120.0],               # texture above band 1
                                    [150.0, horizon - 5.0],      # above the horizon: ignored
                                    [30.0, 168.0]]))             # on the boundary (margin)
    # A plain wall down to row 159, textured floor below.
    image = np.full((192, 256), 90, np.uint8)
    image[160:] = np.random.default_rng(1).integers(40, 200, (32, 256))
    ends = floor_end_pixels(cam, image, ground, keypoints, cfg)
    # Bands 0, 2 and 3 end at their top feature (band 3 has one ground feature, but the
    # floor is textured in a quarter of the bands); band 1 has texture above.
    assert ends.tolist() == [[20.0, 172.0], [148.0, 172.0], [200.0, 180.0]]
    # Each band's patch is its own columns: band 1's wall textured in the image (and no
    # keypoint on it) ends nothing there and leaves its neighbours' patches plain.
    textured = image.copy()
    textured[:160, 64:128] = np.random.default_rng(5).integers(40, 200, (160, 64))
    unseen = np.delete(keypoints, len(ground), axis=0)
    assert floor_end_pixels(cam, textured, ground, unseen, cfg).tolist() == ends.tolist()
    # The patch ends floor_end_margin_px (6) above the band's top ground feature: plain
    # rows 150-173 in a textured view reach into that margin in bands 0 and 2 (row 172), not
    # in band 3 (row 180).
    low = np.random.default_rng(6).integers(40, 200, (192, 256)).astype(np.uint8)
    low[150:174] = 90
    assert floor_end_pixels(cam, low, ground, keypoints, cfg).tolist() == [[200.0, 180.0]]
    low[142:150] = 90           # plain from row 142: a 24-row patch ends at row 166 = 172 - 6
    assert floor_end_pixels(cam, low, ground, keypoints, cfg).tolist() == ends.tolist()
    # Plain is a grey-level std below floor_end_max_std (6): a plain wall with camera noise of
    # std 3.7 still is, a surface of std 8.4 is not.
    noisy = image.copy()
    noisy[:160] = np.random.default_rng(4).integers(84, 97, (160, 256))
    assert floor_end_pixels(cam, noisy, ground, keypoints, cfg).tolist() == ends.tolist()
    noisy[:160] = np.random.default_rng(4).integers(76, 105, (160, 256))
    assert len(floor_end_pixels(cam, noisy, ground, keypoints, cfg)) == 0
    xy, _ = backproject_to_floor(cam, ends, (0.0, 0.0, 0.0))
    assert np.all((xy[:, 0] > 0.6) & (xy[:, 0] < 1.0))
    # Without any ground feature, a band of a textured floor ends on the bottom row.
    bare = floor_end_pixels(cam, image, ground[ground[:, 0] < 192],
                            keypoints[keypoints[:, 0] < 192], cfg)
    assert bare.tolist() == [[20.0, 172.0], [148.0, 172.0], [224.0, 191.5]]
    # There the bottom row's centre, 191.5, is the floor's end: a keypoint is texture above
    # it from floor_end_margin_px (6) higher up, and takes the band's floor end away.
    for v, ends in ((185.4, [[20.0, 172.0], [148.0, 172.0]]), (185.6, bare.tolist())):
        seen = np.vstack((keypoints[keypoints[:, 0] < 192], [[224.0, v]]))
        assert floor_end_pixels(cam, image, ground[ground[:, 0] < 192], seen, cfg).tolist() \
            == ends
    # Floor texture up to the horizon, without keypoints in it, ends nothing.
    floor = np.random.default_rng(2).integers(40, 200, (192, 256)).astype(np.uint8)
    assert len(floor_end_pixels(cam, floor, ground, keypoints, cfg)) == 0
    # The patch ends below the horizon and may reach above it (a tall plain wall beyond the
    # floor goes on there): plain rows down to the horizon's own row are not enough, one row
    # more is.
    floor[:int(horizon)] = 90
    assert len(floor_end_pixels(cam, floor, ground, keypoints, cfg)) == 0
    floor[:int(horizon) + 2] = 90
    assert len(floor_end_pixels(cam, floor, ground, keypoints, cfg)) == 3
    # The plain-patch test reads only the bands and the rows between the horizon and the
    # lowest bottom; band 1 is textured all the way up.
    cols = np.array([128, 64]), np.array([192, 128])
    image[:, 64:128] = np.random.default_rng(3).integers(40, 200, (192, 64))
    assert occupancy._plain_patch_above(image, *cols, np.array([191.0, 191.0]), horizon,
                                        cfg).tolist() == [True, False]
    for bottom in ([-np.inf, -np.inf], [horizon, horizon]):
        assert not occupancy._plain_patch_above(image, *cols, np.array(bottom), horizon,
                                                cfg).any()
    none = np.zeros(0, np.int64)
    assert len(occupancy._plain_patch_above(image, none, none, np.zeros(0), horizon, cfg)) == 0
    # Bands 2 and 3 are a run of two, not three; without a band of 3 ground features no end.
    for other in (cfg.replace(floor_end_range_m=0.5), cfg.replace(floor_end_range_m=0.0),
                  cfg.replace(floor_end_min_features=4), cfg.replace(floor_end_min_run=3)):
        assert len(floor_end_pixels(cam, image, ground, keypoints, other)) == 0


def test_nearest_rule_breaks_a_tie_of_headings_towards_the_wider_gap():
    cfg = Config()
    # Contacts 1 m ahead on either side of 0 block [-25, 25] deg; one 62.5 deg right leaves
    # a 20 deg gap there, against 65 deg on the left. Both headings are 32.3 deg off.
    # Mirrored, the wider gap is on the right.
    for side in (1.0, -1.0):
        occ, decision, cmd = decide([1.0, 1.0, 1.4], side * np.array([2.5, -2.5, -62.5]), cfg)
        assert len(decision.gaps) == 2
        assert decision.angle_rad == pytest.approx(
            side * (math.radians(25.0) + 0.5 * min_gap_rad(cfg)))
        assert side * cmd.angular_rad_s > 0     # REP-103: + turns left


def test_a_contact_straight_to_the_left_occupies_the_leftmost_sector():
    n = len(sector_edges(CFG)) - 1
    occ = polar_histogram(np.array([[0.0, 1.0]]), np.ones(n, bool), CFG)
    assert np.flatnonzero(occ.occupied).tolist() == [n - 1] and occ.counts.sum() == 1
    occ = polar_histogram(np.zeros((0, 2)), np.ones(n, bool), CFG,
                          np.array([[0.0, 1.0], [0.0, 1.1]]))
    assert np.flatnonzero(occ.occupied).tolist() == [n - 1]
    assert occ.nearest_m[n - 1] == pytest.approx(1.1)


def test_contacts_behind_the_robot_are_outside_the_semicircular_roi():
    n = len(sector_edges(CFG)) - 1
    behind = np.array([[-0.3, 0.2], [-0.3, -0.2], [-0.01, 0.5]])
    occ = polar_histogram(behind, np.ones(n, bool), CFG, behind)
    assert occ.counts.sum() == 0 and not occ.occupied.any()
    cam = camera_model(CFG, 256, 192)
    assert not contact_points(cam, np.zeros((0, 2)), CFG, np.zeros((3, 2)), behind).in_roi.any()


def test_inflation_near_the_robot_is_the_tangent_angle_asin():
    # 0.25 m around a contact 0.3 m away at 2.5 deg: asin(0.25 / 0.3) = 56.4 deg either side
    # of its sector [0, 5] (atan would give 39.8 deg).
    occ, _, _ = decide([0.3], [2.5], CFG.replace(obstacle_inflation_m=0.25))
    blocked = np.degrees(occ.sector_edges_rad)[np.flatnonzero(occ.blocked)[[0, -1]] + [0, 1]]
    assert blocked.tolist() == pytest.approx([-60.0, 65.0])


def test_contact_points_mark_floor_ends_and_triangulated_points_by_their_order():
    cam = camera_model(CFG, 256, 192)
    contours = np.array([[100.0, 150.0], [150.0, 160.0]])
    ends = np.array([[60.0, 170.0]])
    tri_uv, tri_xy = np.array([[200.0, 120.0]]), np.array([[0.9, -0.3]])
    c = contact_points(cam, contours, CFG, tri_uv, tri_xy, ends)
    assert c.floor_end.tolist() == [False, False, True, False]
    assert c.triangulated.tolist() == [False, False, False, True]
    np.testing.assert_allclose(c.uv, np.vstack((contours, ends, tri_uv)))
    np.testing.assert_allclose(c.xy_base[3], tri_xy[0])
    xy, _ = backproject_to_floor(cam, ends, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(c.xy_base[2], xy[0])


def test_floor_beyond_the_roi_is_looked_up_in_the_outer_ring():
    table = np.zeros((180, 96), bool)
    table[90, -1] = True                        # only the outer ring, just left of ahead
    pts = np.array([[2.0, 0.01], [1.49, 0.01], [1.0, 0.01]])
    assert occupancy.floor_seen(table, pts, 1.5).tolist() == [True, True, False]


def test_a_gap_exactly_as_wide_as_the_robot_is_free():
    # A robot 2 * 1.5 * sin(7.5 deg) wide needs 15 deg at the ROI radius: three sectors.
    cfg = CFG.replace(robot_width_m=2 * 1.5 * math.sin(math.radians(7.5)))
    assert math.degrees(min_gap_rad(cfg)) == pytest.approx(15.0)
    centres = np.arange(-87.5, 90.0, 5.0)
    for middle in (-7.5, 12.5, 37.5):
        blocked = centres[np.abs(centres - middle) > 8]
        _, decision, _ = decide(np.full(len(blocked), 1.0), blocked, cfg)
        assert not decision.stop and math.degrees(decision.angle_rad) == pytest.approx(middle)


def test_a_contact_nearer_than_the_inflation_blocks_every_heading():
    # 0.1 m away with 0.25 m of inflation: asin would be of 2.5, the body is on it whatever the
    # heading (pi / 2 either side): stop.
    occ, decision, _ = decide([0.1], [2.5], CFG.replace(obstacle_inflation_m=0.25))
    assert occ.occupied.sum() == 1 and occ.blocked.all() and decision.stop


def test_a_contact_on_the_roi_circle_is_inside_it():
    occ, _, _ = decide([1.5], [0.0])
    assert occ.counts.sum() == 1 and occ.occupied.sum() == 1


def test_a_robot_wider_than_the_roi_needs_the_whole_semicircle():
    cfg = CFG.replace(robot_width_m=4.0)
    assert min_gap_rad(cfg) == pytest.approx(math.pi)
    _, decision, _ = decide([], [], cfg)
    assert not decision.stop and decision.angle_rad == pytest.approx(0.0)
    assert decide([1.0], [80.0], cfg)[1].stop
