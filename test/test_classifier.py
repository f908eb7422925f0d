"""Zones, per-zone beta with refinement (paper) and the noise-aware adaptive rule."""

import numpy as np
import pytest

from ipt_nav.classifier import (GROUND, OBSTACLE, UNCLASSIFIED, adaptive_classify, classify,
                                estimate_noise_px, zones)
from ipt_nav.config import Config

CFG = Config()


def test_zones_follow_the_paper_rows_and_scale_with_height():
    v = np.array([10.0, 70.0, 89.0, 91.0, 168.0, 170.0])
    above = v < 64.3
    assert zones(v, above, 192, CFG).tolist() == [3, 2, 2, 1, 1, 0]
    # The same fractions at 768 rows.
    assert zones(4 * v, above, 768, CFG).tolist() == [3, 2, 2, 1, 1, 0]


def test_paper_rule_with_refinement_band():
    d = np.array([20.0, 22.0, 50.0, 90.0, 30.0, 70.0, np.nan, 5.0])
    zone = np.array([0, 0, 1, 1, 2, 2, 1, 3])
    assert classify(d, zone, CFG, refine=False).tolist() == [
        GROUND, OBSTACLE, OBSTACLE, OBSTACLE, GROUND, OBSTACLE, OBSTACLE, OBSTACLE]
    assert classify(d, zone, CFG).tolist() == [
        GROUND, OBSTACLE, UNCLASSIFIED, OBSTACLE, GROUND, OBSTACLE, OBSTACLE, OBSTACLE]


def test_adaptive_rule_uses_noise_where_it_decides_and_the_zone_beta_elsewhere():
    # Baseline 40 mm: a point at 3 cm shifts 40 * 0.03 / 0.40 = 3 mm.
    score = np.array([2.0, 4.0, 4.0, -30.0, 100.0, 40.0, 0.0])
    sigma = np.array([0.5, 0.5, 2.0, 1.0, 20.0, 20.0, 1.0])
    zone = np.array([0, 0, 1, 1, 2, 2, 3])
    labels = adaptive_classify(score, sigma, zone, 0.04, CFG)
    # 3-sigma noise 60 mm >= 40 mm baseline: zone 2's beta (60 mm) decides.
    assert labels.tolist() == [GROUND, OBSTACLE, GROUND, GROUND, OBSTACLE, GROUND, OBSTACLE]
    # No score (no floor projection) is an obstacle, as in the paper's rule.
    assert adaptive_classify(np.array([np.nan]), np.array([0.5]), np.array([1]), 0.04,
                             CFG).tolist() == [OBSTACLE]


def test_noise_estimate_from_the_negative_side_of_floor_residuals():
    rng = np.random.default_rng(0)
    gain = rng.uniform(5.0, 50.0, 400)
    floor = rng.normal(0.0, 0.2, 400) * gain
    obstacles = rng.uniform(50.0, 300.0, 100)
    est = estimate_noise_px(np.concatenate((floor, obstacles)),
                            np.concatenate((gain, np.full(100, 10.0))), CFG)
    assert est == pytest.approx(0.2, rel=0.15)
    # Too few samples: the configured prior.
    assert estimate_noise_px(np.array([-1.0, 2.0]), np.ones(2), CFG) == CFG.feature_noise_px


def test_a_discrepancy_equal_to_beta_is_ground_as_in_eq_4():
    d = np.array([21.0, 21.01, 25.0, 25.01, 60.0, 60.01])
    zone = np.array([0, 0, 1, 1, 2, 2])
    assert classify(d, zone, CFG, refine=False).tolist() == [
        GROUND, OBSTACLE, GROUND, OBSTACLE, GROUND, OBSTACLE]


def test_the_refinement_band_includes_both_of_its_ends():
    # Section 6.2: zone-1 features with D in [20, 85] mm are left unclassified.
    d = np.array([19.99, 20.0, 85.0, 85.01])
    assert classify(d, np.ones(4, int), CFG).tolist() == [
        GROUND, UNCLASSIFIED, UNCLASSIFIED, OBSTACLE]


def test_zone_rows_start_at_their_top_row():
    # Zone 1 from v = 90, zone 0 from v = 169 (of 192).
    v = np.array([89.99, 90.0, 168.99, 169.0])
    assert zones(v, np.zeros(4, bool), 192, CFG).tolist() == [2, 1, 1, 0]


def test_adaptive_rule_compares_with_the_closed_form_shift_of_the_lowest_obstacle():
    # Baseline 40 mm, Z0 0.43 m, h 3 cm: s h / (Z0 - h) = 3.0 mm (s h / Z0 would be 2.79).
    labels = adaptive_classify(np.array([2.9, 3.1]), np.full(2, 0.1), np.zeros(2, int), 0.04,
                               CFG)
    assert labels.tolist() == [GROUND, OBSTACLE]


def test_adaptive_rule_leaves_the_decision_to_beta_once_noise_reaches_the_baseline():
    # 3 sigma = 45 mm >= the 40 mm baseline: zone 0's beta (21 mm) decides, not the noise.
    labels = adaptive_classify(np.array([30.0, 15.0]), np.full(2, 15.0), np.zeros(2, int), 0.04,
                               CFG)
    assert labels.tolist() == [OBSTACLE, GROUND]


def test_noise_estimate_is_kept_between_its_floor_and_the_prior():
    gain = np.ones(30)
    assert estimate_noise_px(np.full(30, -0.001), gain, CFG) == pytest.approx(0.02)
    assert estimate_noise_px(np.full(30, -3.0), gain, CFG) == CFG.feature_noise_px
    # 20 negative residuals estimate, 19 are too few.
    assert estimate_noise_px(np.full(19, -0.1), gain[:19], CFG) == CFG.feature_noise_px
    assert estimate_noise_px(np.full(20, -0.1), gain[:20], CFG) == pytest.approx(0.1 / 0.6745)


def test_residuals_of_zero_gain_are_no_noise_samples():
    # 20 residuals of 0.1 px estimate 0.1 / 0.6745 px; 30 negative ones over a zero gain
    # (-inf px) are not samples, neither of the count nor of the median.
    signed = np.r_[np.full(20, -0.1), np.full(30, -1.0)]
    gain = np.r_[np.ones(20), np.zeros(30)]
    assert estimate_noise_px(signed, gain, CFG) == pytest.approx(0.1 / 0.6745)


def test_a_lowest_obstacle_above_the_camera_counts_at_nine_tenths_of_its_height():
    # h is capped at 0.9 Z0 = 0.387 m: s h / (Z0 - h) = 40 * 9 = 360 mm (h 1 m above a
    # 0.43 m camera would give a negative shift, every score above the noise an obstacle).
    cfg = CFG.replace(min_obstacle_height_m=1.0)
    labels = adaptive_classify(np.array([350.0, 370.0]), np.full(2, 0.1), np.zeros(2, int),
                               0.04, cfg)
    assert labels.tolist() == [GROUND, OBSTACLE]
