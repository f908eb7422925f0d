"""Closed-form geometry: back-projection, discrepancy, horizon row (eqs. 2-4, 8-10)."""

import math
import warnings

import cv2
import numpy as np
import pytest

from ipt_nav import camera, occupancy
from ipt_nav.camera import CameraModel, Intrinsics, IntrinsicsMismatch, camera_model
from ipt_nav.config import SCHEMA, Config
from ipt_nav.geometry import (backproject_to_floor, base_to_world, camera_pose, discrepancy_mm,
                              epipolar_turn, floor_flow_ratio, floor_gradient_mm_per_px,
                              range_bearing, rotate_about, signed_discrepancy_mm, triangulate,
                              world_to_base, wrap_angle, yaw_correction)

PAPER = Config()


def paper_camera(cfg=PAPER):
    return camera_model(cfg, 256, 192)


def project_world(camera, pose, points):
    """Project world points seen from a robot pose (test helper)."""
    R_wc, C_w = camera_pose(camera, pose)
    R_wb = np.array([[math.cos(pose[2]), -math.sin(pose[2]), 0],
                     [math.sin(pose[2]), math.cos(pose[2]), 0], [0, 0, 1]])
    base = (points - np.array([pose[0], pose[1], 0.0])) @ R_wb
    return camera.project_base(base)


def test_paper_focal_length_and_horizon_row():
    cam = paper_camera()
    assert cam.intrinsics.K[0, 0] == pytest.approx(3.72 / (4 * 4.65e-3))
    # Eq. 10: v < v0 + kv f tan(phi) with phi = -9 deg: about 64.3, so "v < 65".
    v = cam.horizon_row()
    assert v == pytest.approx(96 - 200.0 * math.tan(math.radians(9)), abs=1e-6)
    assert 64.0 < v < 65.0


def test_lambda_negative_above_horizon_positive_below():
    cam = paper_camera()
    v_h = cam.horizon_row()
    uv = np.array([[128.0, v_h - 1.0], [10.0, v_h - 0.2], [128.0, v_h + 1.0], [250.0, 191.0]])
    xy, lam = backproject_to_floor(cam, uv, (0.0, 0.0, 0.0))
    assert np.all(lam[:2] < 0) and np.all(np.isnan(xy[:2]))
    assert np.all(lam[2:] > 0) and np.all(np.isfinite(xy[2:]))


def paper_eq_2_3(xp, yp, f, X0, Y0, Z0, theta, phi):
    """Eqs. (2)-(3) as printed: paper frame x right, y forward; y_p up from the centre."""
    den = yp * math.cos(phi) + f * math.sin(phi)
    x = X0 - (Z0 * xp * math.cos(theta) + (yp * math.sin(phi) - f * math.cos(phi))
              * (Z0 * math.sin(theta))) / den
    y = Y0 - (Z0 * xp * math.sin(theta) - (yp * math.sin(phi) - f * math.cos(phi))
              * (Z0 * math.cos(theta))) / den
    return x, y


@pytest.mark.parametrize('yaw', [0.0, 0.4, -1.1])
def test_matches_paper_closed_form(yaw):
    cam = paper_camera()
    pose = (0.7, -0.3, yaw)
    uv = np.array([[30.0, 100.0], [128.0, 150.0], [200.0, 190.0]])
    xy, _ = backproject_to_floor(cam, uv, pose)
    K = cam.intrinsics.K
    for (u, v), (x, y) in zip(uv, xy):
        xp, yp = u - K[0, 2], -(v - K[1, 2])       # pixels, y up
        # Paper world: x right = -y_ours, y forward = x_ours; yaw measured from forward.
        px, py = paper_eq_2_3(xp, yp, K[0, 0], -pose[1], pose[0], 0.43, yaw,
                              -PAPER.camera_pitch_rad)
        assert x == pytest.approx(py, abs=1e-9)
        assert y == pytest.approx(-px, abs=1e-9)


@pytest.mark.parametrize('pose2', [(0.05, 0.0, 0.0), (0.3, 0.1, 0.5), (-0.2, 0.4, -0.3)])
def test_floor_point_has_zero_discrepancy(pose2):
    cam = paper_camera()
    pose1 = (0.0, 0.0, 0.1)
    rng = np.random.default_rng(0)
    floor = np.column_stack((rng.uniform(0.6, 3.0, 50), rng.uniform(-1, 1, 50), np.zeros(50)))
    uv1, in1 = project_world(cam, pose1, floor)
    uv2, in2 = project_world(cam, pose2, floor)
    ok = in1 & in2
    assert ok.sum() > 5
    d = discrepancy_mm(backproject_to_floor(cam, uv1[ok], pose1)[0],
                       backproject_to_floor(cam, uv2[ok], pose2)[0])
    np.testing.assert_allclose(d, 0.0, atol=1e-6)


@pytest.mark.parametrize('h', [0.05, 0.15, 0.3])
def test_forward_motion_discrepancy_closed_form(h):
    # Under pure forward motion s a point at height h has D = s*h/(Z0 - h).
    cfg = Config(distortion_coeffs=(-0.2, 0.05, 0.001, -0.001, 0.0))
    cam = camera_model(cfg, 256, 192)
    s, z0 = 0.031, cfg.camera_height_m
    pts = np.array([[1.2, 0.2, h], [2.0, -0.3, h], [1.5, 0.0, h]])
    uv1, in1 = project_world(cam, (0.0, 0.0, 0.0), pts)
    uv2, in2 = project_world(cam, (s, 0.0, 0.0), pts)
    assert np.all(in1 & in2)
    d = discrepancy_mm(backproject_to_floor(cam, uv1, (0.0, 0.0, 0.0))[0],
                       backproject_to_floor(cam, uv2, (s, 0.0, 0.0))[0])
    np.testing.assert_allclose(d, 1000 * s * h / (z0 - h), rtol=1e-6)


def test_camera_info_intrinsics_and_mount_offsets():
    K = np.array([[300.0, 0, 159.5], [0, 310.0, 119.5], [0, 0, 1]])
    intr = Intrinsics(K, np.zeros(5), 320, 240)
    cfg = Config(camera_height_m=0.8, camera_pitch_rad=0.3, camera_x_m=0.2, camera_y_m=-0.1,
                 camera_yaw_rad=0.2)
    cam = CameraModel(intr, cfg)
    # A floor point projects and back-projects to itself.
    p = np.array([[2.0, 0.5, 0.0]])
    uv, inside = cam.project_base(p)
    assert inside[0]
    xy, _ = backproject_to_floor(cam, uv, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(xy[0], p[0, :2], atol=1e-9)
    assert cam.horizon_row() == pytest.approx(119.5 - 310.0 * math.tan(0.3))
    # Rescaled CameraInfo for a half-size image: a point lands where cv2.resize puts
    # the full image's pixel, u' = (u + 0.5) / 2 - 0.5 (a column ramp shows its convention).
    half = camera_model(cfg, 160, 120, intr)
    assert half.intrinsics.K[0, 0] == pytest.approx(150.0)
    ramp = cv2.resize(np.tile(np.arange(320, dtype=np.float32), (240, 1)), (160, 120))
    np.testing.assert_allclose(ramp[0, :3], (np.arange(3) + 0.5) * 2 - 0.5)
    uv_half, _ = half.project_base(p)
    np.testing.assert_allclose(uv_half, (uv + 0.5) / 2 - 0.5, atol=1e-9)
    # One resize's rounding is a single scale; another aspect ratio is not (a crop?).
    assert camera_model(cfg, 161, 121, intr).intrinsics.K[1, 1] == pytest.approx(310 * 121 / 240)
    with pytest.raises(IntrinsicsMismatch, match='320x240 image do not scale to the 320x180'):
        camera_model(cfg, 320, 180, intr)
    with pytest.raises(IntrinsicsMismatch, match='do not scale to the 320x232'):
        camera_model(cfg, 320, 232, intr)           # 8 rows cropped: cy would be 4 px off
    # Equal calibrations compare equal, any difference in size, K or distortion does not.
    assert intr.same_as(Intrinsics(K.copy(), np.zeros(5), 320, 240)) and not intr.same_as(None)
    assert not intr.same_as(half.intrinsics)
    assert not intr.same_as(Intrinsics(K, np.array([1e-3, 0, 0, 0, 0]), 320, 240))
    assert not intr.same_as(Intrinsics(K, np.zeros(5), 320, 241))


@pytest.mark.parametrize('h', [0.1, -0.1])
def test_signed_discrepancy_is_positive_above_and_negative_below_the_floor(h):
    # Any motion, rotation included: the projection shifts by -(C2 - C1) h / (Z0 - h).
    cam = paper_camera()
    pose1, pose2 = (0.0, 0.0, 0.0), (0.04, 0.01, 0.15)
    pts = np.array([[1.2, 0.1, h], [1.6, 0.3, h]])
    uv1, in1 = project_world(cam, pose1, pts)
    uv2, in2 = project_world(cam, pose2, pts)
    assert np.all(in1 & in2)
    xy1 = backproject_to_floor(cam, uv1, pose1)[0]
    xy2 = backproject_to_floor(cam, uv2, pose2)[0]
    motion = camera_pose(cam, pose2)[1][:2] - camera_pose(cam, pose1)[1][:2]
    expected = 1000 * np.hypot(*motion) * h / (0.43 - h)
    np.testing.assert_allclose(signed_discrepancy_mm(xy1, xy2, motion), expected, rtol=1e-6)
    np.testing.assert_allclose(discrepancy_mm(xy1, xy2), abs(expected), rtol=1e-6)


def test_triangulation_recovers_points_and_flags_parallel_rays():
    cam = paper_camera()
    pose1, pose2 = (0.0, 0.0, 0.0), (0.05, 0.02, 0.1)
    pts = np.array([[1.0, 0.3, 0.2], [0.8, -0.2, 0.6], [1.5, 0.1, 0.0]])
    uv1, _ = project_world(cam, pose1, pts)
    uv2, _ = project_world(cam, pose2, pts)
    got, parallax = triangulate(cam, uv1, pose1, uv2, pose2)
    np.testing.assert_allclose(got, pts, atol=1e-6)
    assert np.all(parallax > 0)
    same, parallax = triangulate(cam, uv1, pose1, uv1, pose1)
    assert np.all(np.isnan(same)) and np.allclose(parallax, 0.0)
    with pytest.raises(ValueError):
        triangulate(cam, uv1, pose1, np.vstack((uv2, uv2[:2])), pose2)   # 3 and 5 points
    # One pixel pair as (2,) arrays, as the other geometry functions take it.
    one, _ = triangulate(cam, uv1[0], pose1, uv2[0], pose2)
    np.testing.assert_allclose(one, pts[:1], atol=1e-6)


def test_yaw_refinement_undoes_an_odometry_yaw_error_from_floor_features():
    cam = paper_camera()
    rng = np.random.default_rng(4)
    floor = np.column_stack((rng.uniform(0.8, 2.5, 80), rng.uniform(-0.6, 0.6, 80),
                             np.zeros(80)))
    boxes = np.column_stack((rng.uniform(1.0, 2.0, 15), rng.uniform(-0.3, 0.3, 15),
                             rng.uniform(0.05, 0.3, 15)))
    pts = np.vstack((floor, boxes))
    pose1, true2 = (0.0, 0.0, 0.0), (0.04, 0.003, 0.01)
    uv1, in1 = project_world(cam, pose1, pts)
    uv2, in2 = project_world(cam, true2, pts)
    ok = in1 & in2
    odom2 = (true2[0], true2[1], true2[2] + 0.006)       # odometry yaw off by 0.34 deg
    xy1, _ = backproject_to_floor(cam, uv1[ok], pose1)
    xy2, _ = backproject_to_floor(cam, uv2[ok], odom2)
    centre1 = camera_pose(cam, pose1)[1][:2]
    fix = yaw_correction(xy1, xy2, centre1, odom2, 0.02)
    assert fix == pytest.approx(-0.006, abs=0.0006)
    assert yaw_correction(xy1, xy2, centre1, odom2, 0.0) == 0.0
    assert yaw_correction(xy1[:3], xy2[:3], centre1, odom2, 0.02) == 0.0


def _ring(n, radius_m, turn_rad=0.0):
    """Return n floor points at radius_m about the origin, and the same turned by turn_rad."""
    angle = np.linspace(-0.5, 0.5, n)
    xy1 = radius_m * np.column_stack((np.cos(angle), np.sin(angle)))
    return xy1, radius_m * np.column_stack((np.cos(angle + turn_rad), np.sin(angle + turn_rad)))


def _yaw_fix(rings, half_range_rad):
    """Return the yaw correction of the stacked ``(xy1, xy2)`` rings seen from the origin."""
    xy1, xy2 = (np.vstack([ring[k] for ring in rings]) for k in (0, 1))
    return yaw_correction(xy1, xy2, np.zeros(2), (0.0, 0.0, 0.0), half_range_rad)


def test_yaw_refinement_weighs_only_features_within_3_m_of_the_first_camera():
    # 10 points at 1.5 m agree at no correction; 40 at 5 m ask for +0.01 rad (50 mm each,
    # capped at 20 mm: 800 mm against 150 mm at the near points if they counted).
    near, far = _ring(10, 1.5), _ring(40, 5.0, -0.01)
    assert _yaw_fix([near, far], 0.02) == pytest.approx(0.0, abs=1e-12)
    # The same points just inside 3 m (29 mm each, capped) win.
    assert _yaw_fix([near, _ring(40, 2.9, -0.01)], 0.02) == pytest.approx(0.01)
    # Beyond 3 m they do not count towards the 8 usable features either.
    assert _yaw_fix([(near[0][:7], near[1][:7]), far], 0.02) == 0.0


def test_yaw_refinement_caps_what_each_feature_adds_and_skips_features_above_the_horizon():
    # 20 floor points at 1 m agree at no correction; 10 obstacle points at 2.5 m ask for
    # +0.05 rad (125 mm each): uncapped they would win (1250 mm against 1000 mm).
    floor, box = _ring(20, 1.0), _ring(10, 2.5, -0.05)
    assert _yaw_fix([floor, box], 0.05) == pytest.approx(0.0, abs=1e-12)
    # Features above the horizon (NaN from the second pose) are no floor to weigh.
    assert _yaw_fix([floor, (box[0], np.full_like(box[1], np.nan))], 0.05) == \
        pytest.approx(0.0, abs=1e-12)


def test_a_yaw_change_rotates_the_floor_projections_about_the_robot():
    cam = paper_camera()
    uv = np.array([[30.0, 150.0], [128.0, 100.0], [220.0, 180.0]])
    pose = (0.7, -0.2, 0.3)
    xy, _ = backproject_to_floor(cam, uv, pose)
    turned, _ = backproject_to_floor(cam, uv, (0.7, -0.2, 0.3 + 0.05))
    np.testing.assert_allclose(rotate_about(xy, pose, 0.05), turned, atol=1e-12)


WIDE_ANGLE = (-0.28, 0.07, 0.0, 0.0, -0.008)     # barrel distortion with a k3 term


def test_undistortion_round_trips_to_the_pixel_at_wide_angle_corners():
    cam = camera_model(Config(distortion_coeffs=WIDE_ANGLE), 256, 192)
    uv = np.array([[0.0, 0.0], [255.0, 191.0], [10.0, 180.0], [128.0, 96.0]])
    back, inside = cam.project_base(cam.t_base_cam + cam.rays_base(uv))
    assert inside.all()
    np.testing.assert_allclose(back, uv, atol=1e-6)


def test_undistortion_iterates_in_opencv_4_as_in_5(monkeypatch):
    # OpenCV 4 (rosdep's python3-opencv 4.6) takes the iterations in undistortPointsIter;
    # its undistortPoints has no criteria keyword.
    uv = np.array([[[0.0, 0.0]], [[255.0, 191.0]]])
    K = camera_model(Config(), 256, 192).intrinsics.K
    five = camera.undistort_points(uv, K, np.array(WIDE_ANGLE))
    calls = []

    def undistort_points_iter(src, K, dist, R, P, criteria):
        calls.append(criteria)
        return five

    monkeypatch.setattr(cv2, 'undistortPointsIter', undistort_points_iter, raising=False)
    monkeypatch.setattr(cv2, 'undistortPoints', None)
    assert camera.undistort_points(uv, K, np.array(WIDE_ANGLE)) is five
    assert calls == [camera.UNDISTORT_CRITERIA]


def test_rays_outside_the_lens_field_do_not_fold_back_into_the_image():
    cfg = Config(distortion_coeffs=WIDE_ANGLE)
    cam = camera_model(cfg, 256, 192)
    # The bottom corners look about 43 deg to either side.
    corners = cam.rays_base(np.array([[-0.5, 191.5], [255.5, 191.5]]))
    sides = np.degrees(np.arctan2(corners[:, 1], corners[:, 0]))
    assert np.all((np.abs(sides) > 40) & (np.abs(sides) < 46))
    bearing = np.radians(-62.5)
    floor = np.array([[r * np.cos(bearing), r * np.sin(bearing), 0.0] for r in (0.3, 0.6, 1.0)])
    uv, inside = cam.project_base(floor)
    assert not inside.any() and np.isnan(uv).all()
    edges = occupancy.sector_edges(cfg)
    centres = np.degrees(0.5 * (edges[:-1] + edges[1:]))
    observed = occupancy.observed_sectors(cam, cfg)
    assert not observed[np.abs(centres) > 50].any() and observed[np.abs(centres) < 30].all()


def test_floor_seen_is_what_projects_into_the_image_up_to_a_table_cell():
    cfg = Config()
    cam = camera_model(cfg, 256, 192)
    table = occupancy.seen_floor_table(cam, cfg)
    bins, rings = table.shape
    # Straight ahead the nearest floor seen is under the bottom row (0.5-0.8 m).
    xy, _ = backproject_to_floor(cam, np.array([[127.5, 191.5]]), (0.0, 0.0, 0.0))
    nearest = (np.argmax(table[bins // 2]) + 0.5) * cfg.roi_radius_m / rings
    assert 0.5 < xy[0, 0] < 0.8 and abs(nearest - np.hypot(*xy[0])) < cfg.roi_radius_m / rings
    # Random floor points around the robot: seen = projects into the image, except within
    # a table cell (a degree, 1.6 cm) of the view's edge; nothing behind the robot.
    rng = np.random.default_rng(1)
    r = cfg.roi_radius_m * np.sqrt(rng.uniform(0, 1, 20000))
    t = rng.uniform(-np.pi, np.pi, 20000)

    def in_image_at(r_m, t_rad):
        xyz = np.column_stack((r_m * np.cos(t_rad), r_m * np.sin(t_rad), np.zeros(len(r_m))))
        return cam.project_base(xyz)[1]

    seen = occupancy.floor_seen(table, np.column_stack((r * np.cos(t), r * np.sin(t))),
                                cfg.roi_radius_m)
    in_image = in_image_at(r, t)
    assert not seen[np.abs(t) > np.pi / 2].any()
    wrong = seen != in_image
    assert wrong.mean() < 0.01
    rw, tw, dr, dt = r[wrong], t[wrong], cfg.roi_radius_m / rings, np.pi / bins
    edge = np.zeros(len(rw), bool)
    for sr, st in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        edge |= in_image_at(rw + sr * dr, tw + st * dt) != in_image[wrong]
    assert edge.all()


def test_floor_seen_refuses_non_finite_points_and_points_behind():
    cfg = Config(camera_yaw_rad=np.radians(80.0))        # looking left, nearly sideways
    table = occupancy.seen_floor_table(camera_model(cfg, 256, 192), cfg)
    pts = np.array([[np.nan, 0.0], [np.inf, 0.0], [0.3, np.nan], [-0.05, 1.0], [-0.5, 0.5]])
    assert not occupancy.floor_seen(table, pts, cfg.roi_radius_m).any()


def test_the_blind_zone_is_the_farthest_nearest_floor_seen_over_the_view():
    cfg = Config()
    cam = camera_model(cfg, 256, 192)
    blind = occupancy.blind_zone_m(occupancy.seen_floor_table(cam, cfg), cfg.roi_radius_m)
    # The bottom row's floor: 0.62 m straight ahead, farther at the corners (as range).
    xy, _ = backproject_to_floor(cam, np.array([[127.5, 191.5], [0.0, 191.5], [255.0, 191.5]]),
                                 (0.0, 0.0, 0.0))
    ranges = np.hypot(xy[:, 0], xy[:, 1])
    assert ranges[0] < ranges[1:].min() and ranges[1:].max() <= blind <= ranges.max() + 0.05
    # Every floor point of the view farther than that is seen on its bearing.
    r = np.linspace(blind + 0.02, cfg.roi_radius_m - 0.02, 30)
    for t in np.radians([-25.0, 0.0, 25.0]):
        pts = np.column_stack((r * np.cos(t), r * np.sin(t), np.zeros(len(r))))
        assert cam.project_base(pts)[1].all()
    assert np.isnan(occupancy.blind_zone_m(np.zeros((180, 96), bool), cfg.roi_radius_m))
    # The far edge of the nearest cell seen, on the bearing where that lies farthest.
    table = np.zeros((180, 96), bool)
    table[90, 10:] = table[100, 20:] = True
    assert occupancy.blind_zone_m(table, 1.5) == pytest.approx(21 * 1.5 / 96)


@pytest.mark.parametrize('pitch, sign', [(1.2, -1.0), (-0.9, 1.0)])
def test_a_horizon_beyond_a_distorted_lens_field_is_on_the_pinhole_side(pitch, sign):
    # Looking steeply down, the whole image lies below the horizon (-inf: floor ends are
    # looked for up to the top row); looking up, above it (+inf).
    cfg = Config(camera_pitch_rad=pitch)
    pinhole = camera_model(cfg, 256, 192).horizon_row()
    assert pinhole < 0 if sign < 0 else pinhole > 192
    barrel = cfg.replace(distortion_coeffs=(-0.3, 0.1, 0.0, 0.0, 0.0))
    horizon = sign * math.inf
    assert camera_model(barrel, 256, 192).horizon_row() == horizon


def test_the_pitch_range_keeps_the_horizon_row_finite():
    # The horizon row divides by cos(camera_pitch_rad): its range stays off +-90 deg.
    meta = SCHEMA['camera_pitch_rad'].metadata
    assert -math.pi / 2 < meta['low'] and meta['high'] < math.pi / 2
    for pitch in (meta['low'], meta['high']):
        cam = camera_model(Config(camera_pitch_rad=pitch), 256, 192)
        (f, _, _), (_, _, cy) = cam.intrinsics.K[0], cam.intrinsics.K[1]
        assert cam.horizon_row() == pytest.approx(cy - f * math.tan(pitch))


def test_floor_points_keep_zero_discrepancy_with_an_offset_camera_on_a_turning_robot():
    # The mount offset turns with the robot: a camera 0.2 m ahead of base_link swings round.
    cam = camera_model(Config(camera_x_m=0.2, camera_y_m=0.05), 256, 192)
    pose1, pose2 = (0.3, -0.1, 0.2), (0.33, -0.09, 0.5)
    floor = np.array([[1.4, 0.6, 0.0], [1.8, 0.9, 0.0], [1.2, 0.3, 0.0], [2.0, 1.2, 0.0]])
    uv1, in1 = project_world(cam, pose1, floor)
    uv2, in2 = project_world(cam, pose2, floor)
    assert np.all(in1 & in2)
    xy1 = backproject_to_floor(cam, uv1, pose1)[0]
    xy2 = backproject_to_floor(cam, uv2, pose2)[0]
    np.testing.assert_allclose(xy1, floor[:, :2], atol=1e-9)
    np.testing.assert_allclose(discrepancy_mm(xy1, xy2), 0.0, atol=1e-6)


def test_rays_that_meet_behind_the_second_camera_triangulate_to_nothing():
    cam = paper_camera()
    pose1, pose2 = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)
    behind = np.array([[0.5, 0.0, 0.45]])         # in front of the first camera only
    c2 = camera_pose(cam, pose2)[1]
    ahead = 2 * c2 - behind                       # on the same line, in front of the second
    uv1, in1 = project_world(cam, pose1, behind)
    uv2, in2 = project_world(cam, pose2, ahead)
    assert in1[0] and in2[0]
    points, _ = triangulate(cam, uv1, pose1, uv2, pose2)
    assert np.isnan(points).all()


def test_world_and_base_link_points_convert_both_ways_with_rep103_yaw():
    pose = (1.0, 2.0, math.pi / 2)                # facing world +y
    world = np.array([[1.0, 3.0], [0.0, 2.0], [2.0, 2.0]])
    base = world_to_base(world, pose)
    # Ahead, to the left, to the right.
    np.testing.assert_allclose(base, [[1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], atol=1e-12)
    np.testing.assert_allclose(base_to_world(base, pose), world, atol=1e-12)
    rng = np.random.default_rng(5)
    pts, pose = rng.uniform(-3, 3, (20, 2)), (0.4, -0.7, -2.2)
    np.testing.assert_allclose(base_to_world(world_to_base(pts, pose), pose), pts, atol=1e-12)


def test_range_and_bearing_are_positive_to_the_left():
    rng, bearing = range_bearing(np.array([[1.0, 1.0], [1.0, -1.0], [0.0, 2.0], [3.0, 0.0]]))
    np.testing.assert_allclose(rng, [math.sqrt(2), math.sqrt(2), 2.0, 3.0])
    np.testing.assert_allclose(np.degrees(bearing), [45.0, -45.0, 90.0, 0.0])
    # Eq. 16 on back-projected pixels: left of the principal column is left of the robot.
    cam = paper_camera()
    xy, _ = backproject_to_floor(cam, np.array([[40.0, 150.0], [216.0, 150.0]]), (0.0, 0.0, 0.0))
    _, bearing = range_bearing(xy)
    assert bearing[0] > 0 > bearing[1] and bearing[0] == pytest.approx(-bearing[1])


def test_wrap_angle_maps_into_minus_pi_to_pi():
    angles = np.array([0.1, math.pi, -math.pi, 1.5 * math.pi, -1.5 * math.pi, 7.0])
    np.testing.assert_allclose(wrap_angle(angles),
                               [0.1, -math.pi, -math.pi, -0.5 * math.pi, 0.5 * math.pi,
                                7.0 - 2 * math.pi], atol=1e-12)
    assert wrap_angle(-0.2) == pytest.approx(-0.2)


def test_floor_gradient_matches_the_closed_form_derivative_of_the_floor_distance():
    # At the principal column of a camera pitched by phi, a row v sees the floor at
    # x = Z0 / tan(phi + atan((v - cy) / f)) ahead: dx/dv = -Z0 / sin^2(a) / (f (1 + t^2)).
    cam = paper_camera()
    f, cx, cy = cam.intrinsics.K[0, 0], cam.intrinsics.K[0, 2], cam.intrinsics.K[1, 2]
    v = np.array([100.0, 140.0, 185.0])
    t = (v - cy) / f
    a = PAPER.camera_pitch_rad + np.arctan(t)
    dx_dv = -1000.0 * PAPER.camera_height_m / np.sin(a) ** 2 / (f * (1 + t ** 2))
    uv = np.column_stack((np.full(3, cx), v))
    grad = floor_gradient_mm_per_px(cam, uv, (0.0, 0.0, 0.0), np.array([1.0, 0.0]))
    np.testing.assert_allclose(grad[:, 1], dx_dv, rtol=1e-3)
    np.testing.assert_allclose(grad[:, 0], 0.0, atol=1e-9)
    # Across the view a pixel to the right moves the floor point Zc / f to the right (-y),
    # Zc = Z0 / sin(a) / sqrt(1 + t^2) its depth along the optical axis; along x it does not
    # move. A finer step gives the same.
    depth = PAPER.camera_height_m / np.sin(a) / np.sqrt(1 + t ** 2)
    left = floor_gradient_mm_per_px(cam, uv, (0.0, 0.0, 0.0), np.array([0.0, 1.0]))
    np.testing.assert_allclose(left[:, 0], -1000.0 * depth / f, rtol=1e-3)
    np.testing.assert_allclose(left[:, 1], 0.0, atol=1e-9)
    finer = floor_gradient_mm_per_px(cam, uv, (0.0, 0.0, 0.0), np.array([0.0, 1.0]), 0.25)
    np.testing.assert_allclose(finer, left, rtol=1e-3, atol=1e-9)


def test_half_the_horizontal_field_of_view_spans_the_outer_pixel_edges():
    cam = paper_camera()
    f = cam.intrinsics.K[0, 0]
    # Principal point at u = 128: the left image edge (-0.5) is 128.5 px off, the right 127.5.
    expected = 0.5 * (math.atan(128.5 / f) + math.atan(127.5 / f))
    assert cam.half_fov_rad == pytest.approx(expected)
    assert math.degrees(cam.half_fov_rad) == pytest.approx(32.6, abs=0.1)


def flow_ratio(cam, uv1, pose1, uv2, pose2, **kw):
    """:func:`floor_flow_ratio` of pixels, the first view's floor points from ``pose1``."""
    return floor_flow_ratio(cam, cam.rays_optical(uv1), backproject_to_floor(cam, uv1, pose1)[0],
                            pose1, cam.rays_optical(uv2), pose2, **kw)


def test_floor_flow_ratio_is_one_on_the_floor_zero_standing_and_more_above_the_floor():
    cam = paper_camera()
    rng = np.random.default_rng(5)
    pose1, pose2 = (0.0, 0.0, 0.0), (0.05, 0.01, 0.03)
    floor = np.column_stack((rng.uniform(0.8, 2.5, 40), rng.uniform(-0.5, 0.5, 40), np.zeros(40)))
    uv1, _ = project_world(cam, pose1, floor)
    uv2, _ = project_world(cam, pose2, floor)
    share, counted = flow_ratio(cam, uv1, pose1, uv2, pose2)
    assert share == pytest.approx(1.0) and counted == 40
    # The same pixels seen again (the camera stood): nothing moved.
    assert flow_ratio(cam, uv1, pose1, uv1, pose2) == (0.0, 40)
    # Points 0.2 m up are nearer than the floor on their rays: driving ahead, they move about
    # Z0 / (Z0 - h) = 0.43 / 0.23 times as far.
    up, ahead = floor + np.array([0.0, 0.0, 0.2]), (0.01, 0.0, 0.0)
    share_up, _ = flow_ratio(cam, project_world(cam, pose1, up)[0], pose1,
                             project_world(cam, ahead, up)[0], ahead, min_flow_px=0.1)
    assert share_up == pytest.approx(0.43 / 0.23, rel=0.05)
    # Half-way: every percentile is one half.
    half = uv1 + 0.5 * (uv2 - uv1)
    assert flow_ratio(cam, uv1, pose1, half, pose2, percentile=80.0)[0] == \
        pytest.approx(0.5)


def test_floor_flow_ratio_takes_out_a_small_turn_of_the_camera_against_the_odometry():
    cam = paper_camera()
    rng = np.random.default_rng(8)
    # Static points at every depth: the floor, up to 0.4 m above it, a wall 4 m ahead.
    points = np.vstack([np.column_stack((rng.uniform(*x, 60), rng.uniform(*y, 60),
                                         rng.uniform(*z, 60)))
                        for x, y, z in (((0.7, 3.0), (-0.8, 0.8), (0.0, 0.0)),
                                        ((0.9, 1.5), (-0.5, 0.5), (0.05, 0.4)),
                                        ((4.0, 4.0), (-2.0, 2.0), (0.0, 1.5)))])
    pose1, pose2 = (0.0, 0.0, 0.0), (0.035, 0.0, 0.0)
    tilted = paper_camera(PAPER.replace(camera_pitch_rad=PAPER.camera_pitch_rad - 0.006,
                                        camera_yaw_rad=-0.005))
    (uv1, in1), (stood, in2), (drove, in3), (straight, in4) = (
        project_world(c, p, points) for c, p in ((cam, pose1), (tilted, pose1), (tilted, pose2),
                                                 (cam, pose2)))
    seen = in1 & in2 & in3 & in4
    uv1, stood, drove, straight = uv1[seen], stood[seen], drove[seen], straight[seen]

    def share(uv2, pose=pose2, max_turn_rad=0.02, percentile=95.0):
        return flow_ratio(cam, uv1, pose1, uv2, pose, min_flow_px=2.0, percentile=percentile,
                          max_turn_rad=max_turn_rad)

    # The camera stood and tilted 6 mrad up and 5 mrad right while the odometry drove 35 mm:
    # every point moved about 1.2 px, which the shares alone take for motion.
    assert share(stood, max_turn_rad=0.0)[0] > 0.3
    assert share(stood)[0] == pytest.approx(0.0, abs=0.01)
    # Driving while tilting: the shares of a camera that did not tilt.
    assert share(drove, max_turn_rad=0.0)[0] > share(straight, max_turn_rad=0.0)[0] + 0.3
    for percentile in (50.0, 95.0):
        assert share(drove, percentile=percentile)[0] == pytest.approx(
            share(straight, max_turn_rad=0.0, percentile=percentile)[0], abs=0.01)
    # Six mismatches 25 px off their epipolar lines are left out of the fit.
    mismatched = stood + np.where(np.arange(len(stood))[:, None] < 6, [25.0, 0.0], 0.0)
    assert share(mismatched)[0] == pytest.approx(0.0, abs=0.01)
    # The odometry turned 15 mrad, the camera did not: only the motion along the epipolar
    # lines counts (the odometry's turn alone predicts 3 px).
    assert share(uv1, (0.035, 0.0, 0.015))[0] == pytest.approx(0.0, abs=0.01)
    # It turned 0.1 rad: a larger turn than max_turn_rad is not taken out.
    assert share(uv1, (0.035, 0.0, 0.1)) == share(uv1, (0.035, 0.0, 0.1), max_turn_rad=0.0)
    # Without a baseline no epipolar line has a direction, without matches there is none:
    # nothing tells a turn, nothing counts, nothing warns.
    with warnings.catch_warnings():
        warnings.simplefilter('error', RuntimeWarning)
        for uv in (uv1, uv1[:0]):
            share_still, counted = flow_ratio(cam, uv, pose1, uv, pose1, max_turn_rad=0.02)
            assert math.isnan(share_still) and counted == 0


def test_floor_flow_ratio_takes_out_no_turn_that_few_features_in_a_strip_leave_open():
    # 15 floor points 0.7-1.5 m straight ahead, at most 5 cm aside, seen with 0.35 px of noise
    # by a camera that drove the 35 mm its odometry says: across their epipolar lines, which
    # all run down from the image centre, they barely tell a pitch, which moves them along.
    # A pitch fitted to their noise (up to 18 mrad) made a moving camera stand.
    cam = paper_camera()
    pose1, pose2 = (0.0, 0.0, 0.0), (0.035, 0.0, 0.0)
    for seed in range(60):
        rng = np.random.default_rng(seed)
        strip = np.column_stack((rng.uniform(0.7, 1.5, 15), rng.uniform(-0.05, 0.05, 15),
                                 np.zeros(15)))
        uv1, uv2 = (project_world(cam, pose, strip)[0] + rng.normal(0.0, 0.35, (15, 2))
                    for pose in (pose1, pose2))
        share, counted = flow_ratio(cam, uv1, pose1, uv2, pose2, min_flow_px=2.0,
                                    percentile=95.0, max_turn_rad=0.02)
        assert share >= 0.3 or counted < 8, seed


def test_floor_flow_ratio_counts_neither_rows_above_the_horizon_nor_short_predicted_motion():
    cam = paper_camera()
    pose1, pose2 = (0.0, 0.0, 0.0), (0.04, 0.0, 0.0)
    sky = np.array([[128.0, 10.0], [30.0, 40.0]])                # above the horizon (v 64.3)
    share, counted = flow_ratio(cam, sky, pose1, sky + 3.0, pose2)
    assert math.isnan(share) and counted == 0
    far = np.array([[128.0, 66.0]])          # the floor 30 m ahead: far less than 1 px
    near = np.array([[128.0, 180.0]])        # about 0.6 m ahead: several px
    share, counted = flow_ratio(cam, np.vstack((sky, far, near)), pose1,
                                np.vstack((sky, far, near)), pose2)
    assert (share, counted) == (0.0, 1)
    assert flow_ratio(cam, near, pose1, near, pose2, min_flow_px=50.0)[1] == 0


def test_a_principal_point_of_zero_is_the_first_pixel_not_the_centre():
    K = Intrinsics.from_config(Config(principal_point_x_px=0.0, principal_point_y_px=0.0),
                               256, 192).K
    assert K[0, 2] == 0.0 and K[1, 2] == 0.0


def test_intrinsics_scale_within_one_resize_rounding_of_one_factor_only():
    intr = Intrinsics.from_config(PAPER, 256, 192)
    # 0.5 / 256 + 0.5 / 192 = 0.0046 of a scale difference is one resize's rounding.
    assert intr.scaled_to(129, 97).width == 129                 # 0.5039 and 0.5052
    with pytest.raises(IntrinsicsMismatch):
        intr.scaled_to(128, 97)                                 # 0.5 and 0.5052: a row added


def test_the_outer_half_pixel_of_the_image_border_is_inside_the_image():
    cam = paper_camera()
    uv = np.array([[128.0, -0.4], [-0.4, 150.0], [255.4, 191.4]])
    _, inside = cam.project_base(cam.t_base_cam + cam.rays_base(uv))
    assert inside.all()


def test_negative_distortion_coefficients_alone_distort():
    intr = Intrinsics(Intrinsics.from_config(PAPER, 256, 192).K, np.array([-0.2, 0, 0, 0, 0.0]),
                      256, 192)
    cam = CameraModel(intr, PAPER)
    assert intr.has_distortion
    corner = np.array([[0.0, 0.0]])
    ray = cam.rays_optical(corner)
    # Barrel distortion: the corner pixel sees further out than the pinhole would.
    assert abs(ray[0, 0]) > abs(paper_camera().rays_optical(corner)[0, 0])
    np.testing.assert_allclose(cam.project_base(cam.t_base_cam + cam.rays_base(corner))[0],
                               corner, atol=1e-6)


def test_camera_info_is_ignored_unless_use_camera_info():
    intr = Intrinsics(np.array([[300.0, 0, 159.5], [0, 300.0, 119.5], [0, 0, 1]]), np.zeros(5),
                      320, 240)
    cam = camera_model(PAPER.replace(use_camera_info=False), 320, 240, intr)
    assert cam.intrinsics.same_as(Intrinsics.from_config(PAPER, 320, 240))


def test_a_camera_mounted_to_the_left_sees_its_own_axis_at_the_principal_point():
    cfg = Config(camera_x_m=0.1, camera_y_m=0.2, camera_pitch_rad=0.3)
    cam = paper_camera(cfg)
    # 2 m along the optical axis from (0.1, 0.2, 0.43) m in base_link.
    p = np.array([0.1 + 2 * math.cos(0.3), 0.2, 0.43 - 2 * math.sin(0.3)])
    np.testing.assert_allclose(cam.project_base(p)[0], [cam.intrinsics.K[:2, 2]], atol=1e-9)


def test_nearly_parallel_rays_triangulate_to_nothing():
    # A point 200 km away seen 5 cm apart: 3.7e-8 rad of parallax, 1 - b^2 below 1e-12.
    cam = paper_camera()
    pose1, pose2 = (0.0, 0.0, 0.0), (0.05, 0.0, 0.0)
    far = np.array([[2e5, 3e4, 0.43]])
    uv1, _ = project_world(cam, pose1, far)
    uv2, _ = project_world(cam, pose2, far)
    points, parallax = triangulate(cam, uv1, pose1, uv2, pose2)
    assert np.isnan(points).all() and 0 < parallax[0] < 1e-6


def test_yaw_refinement_needs_eight_usable_features():
    assert _yaw_fix([_ring(7, 1.5, -0.01)], 0.02) == 0.0
    assert _yaw_fix([_ring(8, 1.5, -0.01)], 0.02) == pytest.approx(0.01)


def test_signed_discrepancy_of_a_standing_camera_is_zero():
    xy1, xy2 = np.array([[1.0, 0.0]]), np.array([[1.01, 0.02]])
    assert signed_discrepancy_mm(xy1, xy2, np.zeros(2)).tolist() == [0.0]


def test_yaw_refinement_does_not_depend_on_where_the_robot_is():
    # 20 points at 1.5 m turned by 8 mrad, 40 at 5 m by -10 mrad (too far to count); then
    # the points, the camera and the pose moved 4 m and -2.5 m: the same correction.
    near, far = _ring(20, 1.5, 0.008), _ring(40, 5.0, -0.01)
    shift = np.array([4.0, -2.5])
    xy1, xy2 = (np.vstack((near[k], far[k])) for k in (0, 1))
    here = yaw_correction(xy1, xy2, np.zeros(2), (0.0, 0.0, 0.0), 0.02)
    there = yaw_correction(xy1 + shift, xy2 + shift, shift, (*shift, 0.0), 0.02)
    assert here == pytest.approx(-0.008, abs=5e-4) and there == pytest.approx(here, abs=1e-12)


def test_floor_flow_ratio_returns_the_lower_nearest_rank_of_the_shares():
    cam = paper_camera()
    rng = np.random.default_rng(6)
    pose1, pose2 = (0.0, 0.0, 0.0), (0.05, 0.0, 0.0)
    floor = np.column_stack((rng.uniform(0.8, 2.0, 40), rng.uniform(-0.4, 0.4, 40), np.zeros(40)))
    uv1, uv2 = (project_world(cam, pose, floor)[0] for pose in (pose1, pose2))
    fraction = rng.permutation(40)[:, None] / 39.0        # feature k moved this share
    moved = uv1 + fraction * (uv2 - uv1)
    for percentile, rank in ((0.0, 0), (50.0, 19), (90.0, 35), (100.0, 39)):
        share, counted = flow_ratio(cam, uv1, pose1, moved, pose2, percentile=percentile)
        assert counted == 40 and share == pytest.approx(rank / 39.0)


def _epipolar_scene(rng, n, noise):
    """Points 1-4 m ahead of a camera that moved 5 cm right and 3 cm ahead, without turning.

    Returns the second view's normalised points with ``noise`` added, the first view's rays'
    points at infinity there, and the first centre in the second view's frame.
    """
    points = np.column_stack((rng.uniform(-1.0, 1.0, n), rng.uniform(-0.5, 0.5, n),
                              rng.uniform(1.0, 4.0, n)))
    move = np.array([0.05, 0.0, 0.03])
    seen = points - move
    x2 = seen[:, :2] / seen[:, 2:] + rng.normal(0.0, noise, (n, 2))
    return x2, points[:, :2] / points[:, 2:], -move


def test_epipolar_turn_sigma_is_the_spread_of_the_fitted_turn():
    # Over seeded trials with 1 px of noise (f 200 px), the root of the summed variances
    # of the fitted turn is what sigma says it is.
    rng = np.random.default_rng(9)
    omegas, sigmas = [], []
    for _ in range(300):
        omega, _, sigma = epipolar_turn(*_epipolar_scene(rng, 60, 1.0 / 200.0))
        omegas.append(omega)
        sigmas.append(sigma)
    spread = math.sqrt(np.sum(np.var(omegas, axis=0)))
    assert np.median(sigmas) == pytest.approx(spread, rel=0.25)
    # Without noise the turn is 0 to rounding, and so is its sigma.
    omega, shift, sigma = epipolar_turn(*_epipolar_scene(rng, 60, 0.0))
    assert np.abs(omega).max() < 1e-9 and sigma < 1e-9 and np.abs(shift).max() < 1e-9


def test_epipolar_turn_leaves_out_moderate_mismatches_after_its_first_fit():
    # A tenth of the points 3 px off (f 200 px), across a view turned by a known rotation:
    # the second fit recovers the turn from the others.
    rng = np.random.default_rng(10)
    x2, far, centre1 = _epipolar_scene(rng, 80, 0.0)
    turn = np.array([0.004, -0.006, 0.003])
    rays = np.column_stack((x2, np.ones(len(x2))))
    turned = rays - np.cross(turn, rays)        # the view turned by turn: rays turn back
    x2 = turned[:, :2] / turned[:, 2:]
    x2[:8] += 3.0 / 200.0
    omega, _, _ = epipolar_turn(x2, far, centre1)
    np.testing.assert_allclose(omega, turn, atol=2e-4)


def test_the_lens_parameters_give_a_pinhole_matrix_without_skew():
    K = paper_camera().intrinsics.K
    f = 3.72 / (4 * 4.65e-3)
    np.testing.assert_allclose(K, [[f, 0.0, 128.0], [0.0, f, 96.0], [0.0, 0.0, 1.0]],
                               rtol=1e-12, atol=0.0)


def test_a_distorted_lens_puts_the_horizon_where_a_level_ray_ahead_lands():
    # Barrel distortion moves the horizon row off the pinhole's; it stays the image row of
    # a point far straight ahead at the camera's height.
    cfg = PAPER.replace(distortion_coeffs=(-0.3, 0.1, 0.0, 0.0, 0.0))
    cam = camera_model(cfg, 256, 192)
    far_ahead = cam.t_base_cam + np.array([1e6, 0.0, 0.0])
    uv, seen = cam.project_base(far_ahead)
    assert seen[0] and cam.horizon_row() == pytest.approx(uv[0, 1], abs=1e-3)
    assert abs(cam.horizon_row() - paper_camera().horizon_row()) > 0.2
