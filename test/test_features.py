"""Detection, matching and the fundamental-matrix filter (Section 3.3)."""

import numpy as np
import pytest

from ipt_nav.config import Config
from ipt_nav.features import FeatureExtractor, FrameFeatures, epipolar_filter, sampson_distance
from ipt_nav.synth import Box, Scene, paper_camera, render

CFG = Config()
SCENE = Scene(boxes=(Box(1.4, 0.2, 0.3, 0.4, 0.4, 0.6, texture_seed=4),), floor_seed=3)


def pair_images(dx=0.04):
    cam = paper_camera()
    return render(cam, (0.0, 0.0, 0.0), SCENE).gray, render(cam, (dx, 0.0, 0.02), SCENE).gray


@pytest.mark.parametrize('detector', ['sift', 'orb', 'klt'])
def test_matches_survive_the_epipolar_filter_and_are_unique(detector):
    ext = FeatureExtractor(CFG.replace(detector=detector))
    a, b = pair_images()
    m = ext.match(ext.detect(a), ext.detect(b))
    assert len(m.uv_cur) >= 50 and m.F is not None
    assert 0.5 < m.inlier_ratio <= 1.0
    assert len(np.unique(m.uv_cur, axis=0)) == len(m.uv_cur)
    assert np.all(sampson_distance(m.F, m.uv_prev, m.uv_cur) < CFG.ransac_threshold_px)


def test_refinement_re_estimates_f_and_drops_injected_outliers():
    ext = FeatureExtractor(CFG)
    a, b = pair_images()
    uv1, uv2 = ext.correspond(ext.detect(a), ext.detect(b))
    rng = np.random.default_rng(1)
    bad = rng.uniform([0, 0], [256, 192], (20, 2))
    m = epipolar_filter(np.vstack((uv1, bad)), np.vstack((uv2, bad[::-1])), CFG)
    assert m.refinements >= 1
    kept = {tuple(p) for p in np.round(m.uv_prev, 6)}
    assert sum(tuple(p) in kept for p in np.round(bad, 6)) <= 1
    none = epipolar_filter(uv1[:5], uv2[:5], CFG)
    assert len(none.uv_cur) == 0 and none.F is None


def test_dim_frames_are_detected_again_after_contrast_equalisation():
    a, _ = pair_images()
    dim = (a * 0.15 + 10).astype(np.uint8)
    plain = FeatureExtractor(CFG.replace(contrast_clip_limit=0.0)).detect(dim)
    equalised = FeatureExtractor(CFG).detect(dim)
    assert len(plain.uv) < CFG.min_keypoints <= len(equalised.uv)
    # The frame itself is kept for tracking, also when its features come from CLAHE.
    assert equalised.gray is dim
    normal = FeatureExtractor(CFG).detect(a)
    assert normal.gray is a


def test_klt_tracks_from_a_plain_frame_into_an_equalised_one():
    a, b = pair_images()
    cfg = CFG.replace(detector='klt', klt_quality=0.35)
    dim_a, dim_b = (a * 0.1).astype(np.uint8), (b * 0.1).astype(np.uint8)
    plain, klt = FeatureExtractor(cfg.replace(contrast_clip_limit=0.0)), FeatureExtractor(cfg)
    fa, fb = klt.detect(dim_a), klt.detect(dim_b)
    # Only the second frame has too few corners and is detected again after CLAHE.
    assert len(plain.detect(dim_a).uv) == len(fa.uv) >= cfg.min_keypoints
    assert len(plain.detect(dim_b).uv) < cfg.min_keypoints <= len(fb.uv)
    assert len(klt.match(fa, fb).uv_cur) >= 0.8 * len(fa.uv)


def test_klt_forward_backward_check_only_drops_tracks():
    a, b = pair_images()
    plain = FeatureExtractor(CFG.replace(detector='klt', klt_max_fb_error_px=0.0))
    checked = FeatureExtractor(CFG.replace(detector='klt', klt_max_fb_error_px=0.5))
    fa, fb = plain.detect(a), plain.detect(b)
    u_plain, _ = plain.correspond(fa, fb)
    u_checked, _ = checked.correspond(fa, fb)
    kept = {tuple(p) for p in u_plain}
    assert 0 < len(u_checked) < len(u_plain) and all(tuple(p) in kept for p in u_checked)


@pytest.mark.parametrize('detector', ['sift', 'orb'])
def test_no_match_passing_the_ratio_test_gives_no_correspondence(detector):
    # Every descriptor has an exact twin in the other frame: nearest = second nearest.
    rng = np.random.default_rng(4)
    dtype = np.float32 if detector == 'sift' else np.uint8
    desc = rng.integers(0, 200, (1, 32)).repeat(3, axis=0).astype(dtype)
    uv = rng.uniform(0, 100, (3, 2)).astype(np.float32)
    gray = np.zeros((120, 160), np.uint8)
    ex = FeatureExtractor(Config(detector=detector))
    prev, cur = FrameFeatures(uv, desc, gray), FrameFeatures(uv + 1, desc.copy(), gray)
    uv_prev, uv_cur = ex.correspond(prev, cur)
    assert uv_prev.shape == uv_cur.shape == (0, 2)
    assert len(ex.match(prev, cur).uv_cur) == 0


def test_sampson_distance_of_a_rectified_pair_is_the_row_offset_over_root_two():
    # Pure sideways motion: epipolar lines are rows, x2^T F x1 = v1 - v2.
    F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    uv1 = np.array([[10.0, 20.0], [100.0, 50.0]])
    uv2 = np.array([[30.0, 23.0], [60.0, 50.0]])
    np.testing.assert_allclose(sampson_distance(F, uv1, uv2), [3.0 / np.sqrt(2.0), 0.0],
                               atol=1e-12)


def test_fewer_candidates_than_min_matches_keep_no_match():
    # Rectified correspondences (same row, random disparity) give F from 8 points up.
    rng = np.random.default_rng(2)
    uv1 = rng.uniform([10, 10], [240, 180], (CFG.min_matches, 2))
    uv2 = uv1 + np.column_stack((rng.uniform(2, 30, len(uv1)), np.zeros(len(uv1))))
    enough = epipolar_filter(uv1, uv2, CFG)
    assert enough.F is not None and len(enough.uv_cur) == CFG.min_matches
    few = epipolar_filter(uv1[:-2], uv2[:-2], CFG)
    assert few.F is None and len(few.uv_cur) == 0 and few.n_candidates == CFG.min_matches - 2


def _two_at_one_older_position(dist_from_0: float, dist_from_1: float):
    """Sorted (u_prev, v_prev, u_cur, v_cur) rows of the matches of a three-feature frame pair.

    Prev 0 and 1 share a pixel (SIFT gives several orientations at one position) and lie
    these descriptor distances from cur 0 at (12, 10) and cur 1 at (40, 40); prev 2 matches
    cur 2 alone.
    """
    desc = np.zeros((3, 128), np.float32)
    desc[np.arange(3), np.arange(3)] = 100.0
    cur_desc = desc.copy()
    cur_desc[0, 10] = dist_from_0
    cur_desc[1, 10] = dist_from_1
    gray = np.zeros((120, 160), np.uint8)
    prev = FrameFeatures(np.array([[10, 10], [10, 10], [50, 50]], np.float32), desc, gray)
    cur = FrameFeatures(np.array([[12, 10], [40, 40], [52, 50]], np.float32), cur_desc, gray)
    uv_prev, uv_cur = FeatureExtractor(CFG).correspond(prev, cur)
    return sorted(map(tuple, np.hstack((uv_prev, uv_cur)).tolist()))


def test_of_two_descriptors_at_one_older_position_only_the_closer_match_is_kept():
    assert _two_at_one_older_position(1.0, 5.0) == [
        (10.0, 10.0, 12.0, 10.0), (50.0, 50.0, 52.0, 50.0)]


def test_klt_drops_tracks_lost_failing_back_tracking_or_leaving_the_image(monkeypatch):
    h, w = 120, 160
    prev_gray, cur_gray = np.zeros((h, w), np.uint8), np.full((h, w), 1, np.uint8)
    p0 = np.array([[50, 60], [5, 60], [150, 60], [50, 5], [50, 115], [80, 60], [90, 60],
                   [100, 60]], np.float32)
    p1 = p0 + np.array([[2, 0], [-6, 0], [w - 150, 0], [0, -6], [0, h - 115], [2, 0], [2, 0],
                        [2, 0]], np.float32)
    # Forward: point 5 lost. Back: point 6 lost, point 7 comes back 1 px off (limit 0.5).
    status = np.array([1, 1, 1, 1, 1, 0, 1, 1], np.uint8)
    status_back = np.array([1, 1, 1, 1, 1, 1, 0, 1], np.uint8)
    p0r = p0 + np.array([[0, 0]] * 7 + [[1, 0]], np.float32)

    def lk(a, b, pts, nxt, **kw):
        forward = a is prev_gray
        assert forward or (a is cur_gray and b is prev_gray)
        out, ok = (p1, status) if forward else (p0r, status_back)
        return out.reshape(-1, 1, 2).copy(), ok.reshape(-1, 1).copy(), np.zeros((len(pts), 1))

    monkeypatch.setattr('ipt_nav.features.cv2.calcOpticalFlowPyrLK', lk)
    ext = FeatureExtractor(CFG.replace(detector='klt', klt_max_fb_error_px=0.5))
    uv_prev, uv_cur = ext.correspond(FrameFeatures(p0, None, prev_gray),
                                     FrameFeatures(p0[:1], None, cur_gray))
    # Only point 0 stays: 1 leaves left (u -1), 2 right (u = w), 3 above, 4 below (v = h).
    np.testing.assert_array_equal(uv_prev, [[50.0, 60.0]])
    np.testing.assert_array_equal(uv_cur, [[52.0, 60.0]])


def test_klt_gives_no_correspondence_between_frames_of_different_sizes():
    a, _ = pair_images()
    ext = FeatureExtractor(CFG.replace(detector='klt'))
    small = np.ascontiguousarray(a[::2, ::2])
    uv_prev, uv_cur = ext.correspond(ext.detect(a), ext.detect(small))
    assert uv_prev.shape == uv_cur.shape == (0, 2)


class _FlatClahe:
    def apply(self, gray):
        return np.zeros_like(gray)


@pytest.mark.parametrize('detector', ['sift', 'klt'])
def test_contrast_equalisation_that_finds_fewer_features_is_not_taken(detector):
    a, _ = pair_images()
    cfg = CFG.replace(detector=detector, min_keypoints=20000)
    plain = FeatureExtractor(cfg.replace(contrast_clip_limit=0.0)).detect(a)
    ext = FeatureExtractor(cfg)
    ext._clahe = _FlatClahe()          # equalisation that finds nothing
    found = ext.detect(a)
    assert 0 < len(plain.uv) < cfg.min_keypoints
    np.testing.assert_array_equal(found.uv, plain.uv)


class _NoClahe:
    def apply(self, gray):
        raise AssertionError('a frame with min_keypoints features was equalised')


def test_a_frame_with_exactly_min_keypoints_features_is_not_equalised():
    a, _ = pair_images()
    n = len(FeatureExtractor(CFG.replace(contrast_clip_limit=0.0)).detect(a).uv)
    ext = FeatureExtractor(CFG.replace(min_keypoints=n))
    ext._clahe = _NoClahe()
    assert len(ext.detect(a).uv) == n


def test_a_frame_with_one_descriptor_gives_no_correspondence():
    # The ratio test needs a second-nearest descriptor.
    desc = np.eye(3, 128, dtype=np.float32) * 100.0
    gray = np.zeros((120, 160), np.uint8)
    uv = np.array([[10, 10], [30, 30], [50, 50]], np.float32)
    prev, cur = FrameFeatures(uv, desc, gray), FrameFeatures(uv[:1] + 1, desc[:1], gray)
    for a, b in ((prev, cur), (cur, prev)):
        uv_a, uv_b = FeatureExtractor(CFG).correspond(a, b)
        assert uv_a.shape == uv_b.shape == (0, 2)


def test_of_two_descriptors_at_one_older_position_the_closer_wins_whatever_its_new_pixel():
    # The closer match's newer pixel (40, 40) sorts after the other's position key (v is
    # the high word): closeness decides, not the key order.
    assert _two_at_one_older_position(5.0, 1.0) == [
        (10.0, 10.0, 40.0, 40.0), (50.0, 50.0, 52.0, 50.0)]


def test_identical_descriptors_match_although_their_squared_distance_rounds_below_zero():
    rng = np.random.default_rng(5)
    desc = rng.uniform(0, 100, (40, 128)).astype(np.float32)
    uv = rng.permutation(80).reshape(40, 2).astype(np.float32)
    gray = np.zeros((120, 160), np.uint8)
    perm = rng.permutation(40)
    prev, cur = FrameFeatures(uv, desc, gray), FrameFeatures(uv[perm] + 1, desc[perm], gray)
    uv_prev, uv_cur = FeatureExtractor(CFG).correspond(prev, cur)
    assert len(uv_prev) == 40
    np.testing.assert_array_equal(uv_cur, uv_prev + 1)


def test_klt_keeps_tracks_on_the_border_pixels(monkeypatch):
    h, w = 120, 160
    prev_gray, cur_gray = np.zeros((h, w), np.uint8), np.full((h, w), 1, np.uint8)
    p0 = np.array([[2, 2], [w - 3, h - 3]], np.float32)
    p1 = np.array([[0, 0], [w - 1, h - 1]], np.float32)

    def lk(a, b, pts, nxt, **kw):
        return p1.reshape(-1, 1, 2).copy(), np.ones((2, 1), np.uint8), np.zeros((2, 1))

    monkeypatch.setattr('ipt_nav.features.cv2.calcOpticalFlowPyrLK', lk)
    ext = FeatureExtractor(CFG.replace(detector='klt', klt_max_fb_error_px=0.0))
    _, uv_cur = ext.correspond(FrameFeatures(p0, None, prev_gray),
                               FrameFeatures(p0, None, cur_gray))
    np.testing.assert_array_equal(uv_cur, p1)


def rectified(n, seed=2):
    """(n, 2) exact rectified correspondences: same row, random disparity [px]."""
    rng = np.random.default_rng(seed)
    uv1 = rng.uniform([10, 10], [240, 180], (n, 2))
    return uv1, uv1 + np.column_stack((rng.uniform(2, 30, n), np.zeros(n)))


def test_refinement_stops_once_the_inliers_repeat_even_at_eight():
    for n in (8, 30):
        uv1, uv2 = rectified(n)
        m = epipolar_filter(uv1, uv2, CFG.replace(min_matches=8))
        assert (len(m.uv_cur), m.refinements) == (n, 1)


def test_no_refinement_keeps_the_ransac_inliers():
    uv1, uv2 = rectified(40)
    bad = np.random.default_rng(1).uniform([0, 0], [256, 192], (8, 2))
    m = epipolar_filter(np.vstack((uv1, bad)), np.vstack((uv2, bad[::-1])),
                        CFG.replace(ransac_max_refinements=0))
    assert m.refinements == 0 and m.n_candidates == 48
    np.testing.assert_array_equal(m.uv_prev, uv1)


def test_sampson_distance_of_an_asymmetric_f():
    # x2^T F x1 = 2 v1 - v2; F x1 = (0, -1, 2 v1), F^T x2 = (0, 2, -v2): denominator 5.
    F = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 2.0, 0.0]])
    uv1 = np.array([[10.0, 20.0], [7.0, 3.0]])
    uv2 = np.array([[30.0, 35.0], [1.0, 6.0]])
    np.testing.assert_allclose(sampson_distance(F, uv1, uv2), [5 / np.sqrt(5), 0.0],
                               atol=1e-12)


def test_klt_from_a_frame_without_corners_gives_no_correspondence():
    a, _ = pair_images()
    ext = FeatureExtractor(CFG.replace(detector='klt'))
    blank = ext.detect(np.zeros_like(a))
    assert len(blank.uv) == 0
    uv_prev, uv_cur = ext.correspond(blank, ext.detect(a))
    assert uv_prev.shape == uv_cur.shape == (0, 2)


def test_descriptor_matching_of_a_frame_without_descriptors_gives_no_correspondence():
    # KLT corners (no descriptors) handed to a SIFT extractor, in either role.
    a, b = pair_images()
    corners = FeatureExtractor(CFG.replace(detector='klt')).detect(a)
    ext = FeatureExtractor(CFG)
    sift = ext.detect(b)
    for prev, cur in ((corners, sift), (sift, corners)):
        uv_prev, uv_cur = ext.correspond(prev, cur)
        assert uv_prev.shape == uv_cur.shape == (0, 2)
