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
