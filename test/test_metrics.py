"""Metrics against hand-computed cases."""

import json
import math

import numpy as np
import pytest

from ipt_nav import metrics
from ipt_nav.classifier import classify
from ipt_nav.config import Config

# Six features: one above the horizon (+inf), a tie between an obstacle and
# a floor feature at 30 mm.
SCORE = np.array([np.inf, 50.0, 30.0, 30.0, 10.0, 5.0])
TRUTH = np.array([True, True, False, True, False, False])


def test_median_p90_is_none_when_empty():
    assert metrics.median_p90([]) == metrics.median_p90(np.zeros(0)) == \
        {'median': None, 'p90': None}
    out = metrics.median_p90([4, 1, 3, 2])
    assert out == {'median': 2.5, 'p90': pytest.approx(3.7)}
    assert all(type(v) is float for v in out.values())      # JSON-ready


def test_roc_points_by_hand():
    r = metrics.roc(SCORE, TRUTH)
    np.testing.assert_allclose(r.fpr, [0, 0, 0, 1 / 3, 2 / 3, 1])
    np.testing.assert_allclose(r.tpr, [0, 1 / 3, 2 / 3, 1, 1, 1])
    assert r.beta_mm[0] == np.inf and r.beta_mm[-1] == -np.inf
    np.testing.assert_allclose(r.beta_mm[1:-1], [50, 30, 10, 5])
    assert (r.n_pos, r.n_neg) == (3, 3)


def test_roc_point_k_is_rule_score_above_beta():
    rng = np.random.default_rng(3)
    score = np.round(rng.uniform(0, 50, 40))
    truth = rng.random(40) < 0.4
    r = metrics.roc(score, truth)
    for beta, fpr, tpr in zip(r.beta_mm, r.fpr, r.tpr):
        pred = score > beta
        assert tpr == pytest.approx(np.mean(pred[truth]))
        assert fpr == pytest.approx(np.mean(pred[~truth]))


def test_auc_ties_count_half():
    # Mann-Whitney by hand: inf beats 3 floor features, 50 beats 3,
    # 30 ties one (0.5) and beats two: 8.5 of 9 pairs.
    assert metrics.roc(SCORE, TRUTH).auc == pytest.approx(8.5 / 9)
    # All scores equal: a single diagonal, AUC one half.
    assert metrics.roc(np.ones(4), [1, 0, 1, 0]).auc == pytest.approx(0.5)
    # Perfect separation and its reverse.
    assert metrics.roc([3, 4, 1, 2], [1, 1, 0, 0]).auc == 1.0
    assert metrics.roc([1, 2, 3, 4], [1, 1, 0, 0]).auc == 0.0


def test_auc_matches_pairwise_definition():
    rng = np.random.default_rng(0)
    score = np.r_[np.round(rng.normal(20, 8, 60)), np.full(5, np.inf)]
    truth = np.r_[rng.random(60) < 0.5, [True, True, False, True, True]]
    p, n = score[truth], score[~truth]
    with np.errstate(invalid='ignore'):
        diff = p[:, None] - n[None, :]
        expected = np.mean(np.where(np.isnan(diff), 0.5, (diff > 0) + 0.5 * (diff == 0)))
    assert metrics.roc(score, truth).auc == pytest.approx(expected)


def test_roc_degenerate_and_nan():
    r = metrics.roc([1.0, 2.0], [True, True])
    assert math.isnan(r.auc) and r.n_neg == 0
    r = metrics.roc([np.nan, 1.0, 2.0], [True, False, True])
    assert r.n_pos == 1 and r.auc == 1.0
    d = r.to_dict()
    assert d['beta_mm'][0] == 'inf' and d['beta_mm'][-1] == '-inf'


def test_undefined_roc_has_no_point_and_writes_strict_json():
    r = metrics.roc([1.0, 2.0, np.inf], [False, False, False])
    assert len(r.beta_mm) == len(r.fpr) == len(r.tpr) == 0 and r.n_neg == 3
    d = json.loads(json.dumps(r.to_dict(), allow_nan=False))
    assert d == dict(beta_mm=[], fpr=[], tpr=[], auc=None, n_pos=0, n_neg=3)


def test_roc_scores_inf_for_zone3_and_undefined():
    s = metrics.roc_scores([5.0, 6.0, np.nan], [1, 3, 2])
    assert s[0] == 5.0 and np.isinf(s[1]) and np.isinf(s[2])


def test_confusion_recall_fallout():
    label = np.array([1, 1, 0, 0, -1, 1], np.int8)
    truth = np.array([1, 0, 0, 1, 1, 1], bool)
    c = metrics.confusion(label, truth)
    assert (c.tp, c.fp, c.tn, c.fn, c.unclassified) == (2, 1, 1, 1, 1)
    assert c.unclassified_obstacle == 1
    assert c.recall == pytest.approx(2 / 3)
    assert c.recall_all == pytest.approx(2 / 4)
    assert c.fallout == pytest.approx(1 / 2)
    assert c.n == 6 and c.fp_per_n == pytest.approx(1 / 6)
    assert math.isnan(metrics.confusion([0], [True]).fallout)
    # As many misses as hits: defined, one half.
    assert metrics.Counts(tp=2, fp=0, tn=0, fn=2, unclassified=0).recall == 0.5


def test_confusion_with_lead_classifier_refinement():
    cfg = Config().replace(beta_zone0_mm=21.0, beta_zone1_mm=25.0, beta_zone2_mm=60.0,
                           refine_low_mm=25.0, refine_high_mm=40.0)
    d = np.array([30.0, 30.0, 50.0, 10.0, 70.0, 1.0])
    zone = np.array([1, 1, 1, 0, 2, 3])
    truth = np.array([False, True, True, False, True, False])
    plain = metrics.confusion(classify(d, zone, cfg, refine=False), truth)
    refined = metrics.confusion(classify(d, zone, cfg, refine=True), truth)
    assert (plain.tp, plain.fp, plain.tn, plain.fn) == (3, 2, 1, 0)
    assert (refined.tp, refined.fp, refined.unclassified) == (2, 1, 2)
    assert refined.fp_per_n < plain.fp_per_n


def test_optimum_beta_by_hand():
    # Floor 1, 2, 3, 10; obstacles 5, 6, 11, 12; delta 0.5:
    # cost is 1.0 on [3, 5) and on [10, 11); the lower interval wins.
    score = np.array([1, 2, 3, 10, 5, 6, 11, 12], float)
    truth = np.array([0, 0, 0, 0, 1, 1, 1, 1], bool)
    opt = metrics.optimum_beta(score, truth, delta=0.5)
    assert (opt.low_mm, opt.high_mm, opt.beta_mm) == (3.0, 5.0, 4.0)
    assert (opt.cost, opt.fp, opt.fn) == (1.0, 1, 0)
    # A heavy false-negative weight moves it below every obstacle.
    assert metrics.optimum_beta(score, truth, delta=5.0).beta_mm == 4.0
    # A light one: [10, 11) costs 2 FN * 0.1.
    opt = metrics.optimum_beta(score, truth, delta=0.1)
    assert (opt.low_mm, opt.high_mm, opt.beta_mm, opt.fn) == (10.0, 11.0, 10.5, 2)
    # Optimum unbounded above: beta is the top score.
    opt = metrics.optimum_beta([1.0, 20.0, 5.0], [False, False, True], delta=0.1)
    assert opt.beta_mm == 20.0 and opt.high_mm == np.inf
    # Steps of equal cost next to each other are one interval: 1.0 on all of [10, 60) (FP 1
    # then FN 2), and FP and FN are those at its middle.
    opt = metrics.optimum_beta([10, 30, 30, 30, 60], [False, False, True, True, True])
    assert (opt.low_mm, opt.high_mm, opt.beta_mm, opt.fp, opt.fn) == (10.0, 60.0, 35.0, 0, 2)
    opt = metrics.optimum_beta([10, 20, 40], [False, True, True], delta=0.0)
    assert (opt.low_mm, opt.high_mm, opt.beta_mm) == (10.0, np.inf, 10.0)


def test_train_finds_known_optimum_on_synthetic_set():
    rng = np.random.default_rng(7)
    floor = rng.uniform(0.0, 20.0, 500)
    obst = rng.uniform(35.0, 150.0, 200)
    score = np.r_[floor, obst, np.full(20, np.inf)]
    truth = np.r_[np.zeros(500, bool), np.ones(220, bool)]
    opt = metrics.optimum_beta(score, truth)
    assert opt.cost == 0.0
    assert opt.beta_mm == pytest.approx(0.5 * (floor.max() + obst.min()))
    # Overlap: floor N(15, 4), obstacles N(40, 8); the optimum of
    # FP + 0.5 FN over a fine grid agrees with the trained beta.
    floor = rng.normal(15, 4, 3000)
    obst = rng.normal(40, 8, 1000)
    score = np.r_[floor, obst]
    truth = np.r_[np.zeros(3000, bool), np.ones(1000, bool)]
    opt = metrics.optimum_beta(score, truth, delta=0.5)
    grid = np.linspace(0, 60, 6001)
    cost = (floor[None] > grid[:, None]).sum(1) + 0.5 * (obst[None] <= grid[:, None]).sum(1)
    assert opt.cost == cost.min()
    assert abs(opt.beta_mm - grid[np.argmin(cost)]) < 1.0
    assert metrics.optimum_beta([], []) is None


def test_refinement_band_percentile():
    fp = np.r_[np.linspace(22, 80, 99), 900.0]
    low, high = metrics.refinement_band(fp, 21.0, percentile=95)
    assert low == 21.0 and 70 < high < 85
    assert metrics.refinement_band(fp, 21.0, percentile=100)[1] == 900.0
    assert metrics.refinement_band([], 21.0) == (21.0, 21.0)


def test_cost_band_high_by_hand():
    # beta 20; false positives at 25, 30, 300; obstacles at 28, 40, 50, 60.
    # H = 20 costs 3; H = 25: 2 + 0; H = 30: 1 + 0.5 (28); H = 300: 0 + 2.
    score = np.array([25, 30, 300, 28, 40, 50, 60, 10], float)
    truth = np.array([0, 0, 0, 1, 1, 1, 1, 0], bool)
    assert metrics.cost_band_high(score, truth, 20.0, delta=0.5) == 30.0
    # Obstacles costlier: only the band (20, 25] without obstacles is kept.
    assert metrics.cost_band_high(score, truth, 20.0, delta=3.0) == 25.0
    # An obstacle below the only false positive: no band pays off.
    assert metrics.cost_band_high([25.0, 22.0], [False, True], 20.0, delta=3.0) == 20.0
    assert metrics.cost_band_high([], [], 20.0) == 20.0


def test_summary_and_table():
    zone = np.array([3, 2, 1, 1, 0, 0])
    labels = {'single': np.array([1, 1, 1, 1, 0, 0], np.int8),
              'refined': np.array([1, 1, -1, 1, 0, 0], np.int8)}
    s, curves = metrics.summary(SCORE, zone, TRUTH, labels)
    assert s['all']['n'] == 6 and s['all']['auc'] == pytest.approx(8.5 / 9)
    assert s['zone1']['n_floor'] == 1 and s['zone1']['single']['fp'] == 1
    assert s['zone3']['auc'] is None
    # Without the obstacle above the horizon (score inf): 2 obstacles, 3 floor, one tie.
    assert s['below_horizon']['n'] == 5 and s['below_horizon']['auc'] == pytest.approx(5.5 / 6)
    # The curves behind each part's AUC come with the summary.
    assert set(curves) == set(s)
    assert all(curves[k].auc == s[k]['auc'] for k in s if s[k]['auc'] is not None)
    assert np.array_equal(curves['all'].tpr, metrics.roc(SCORE, TRUTH).tpr)
    row = metrics.table1_row(s['all'])
    assert row['FP/N'] == pytest.approx(1 / 6) and row['FPAF/N'] == 0.0
    assert row['Uncl/N'] == pytest.approx(1 / 6)
    text = metrics.format_table({'scene 1': row})
    assert 'scene 1' in text and 'FPAF/N' in text and '0.9444' in text


def test_optimum_below_every_score_is_beta_zero_side():
    # Floor at -5, -1 (signed D), obstacles at 3, 8: every beta in [0, 3) is perfect.
    opt = metrics.optimum_beta([-5.0, -1.0, 3.0, 8.0], [False, False, True, True])
    assert (opt.low_mm, opt.high_mm, opt.beta_mm, opt.cost) == (0.0, 3.0, 1.5, 0.0)


def test_refinement_band_ignores_infinite_false_positives():
    assert metrics.refinement_band([30.0, 40.0, np.inf], 25.0, percentile=100) == (25.0, 40.0)


def test_cost_band_high_counts_an_obstacle_tied_with_the_end_as_inside():
    # classify leaves D <= refine_high unclassified: the obstacle at 30 is lost with H = 30.
    assert metrics.cost_band_high([30.0, 30.0], [False, True], 20.0, delta=3.0) == 20.0


def test_table1_row_columns_by_hand():
    part = {'n': 10, 'auc': 0.9,
            'single': metrics.Counts(tp=3, fp=2, tn=4, fn=1, unclassified=0).to_dict(),
            'refined': metrics.Counts(tp=2, fp=1, tn=4, fn=1, unclassified=2,
                                      unclassified_obstacle=1).to_dict()}
    row = metrics.table1_row(part)
    assert row['FallOut'] == pytest.approx(2 / 6) and row['Recall'] == pytest.approx(3 / 4)
    assert row['FallOut_ref'] == pytest.approx(1 / 5) and row['Recall_ref'] == pytest.approx(2 / 3)


def test_auc_of_fewer_than_two_points_is_nan():
    assert math.isnan(metrics.auc([0.0], [0.0]))
    assert math.isnan(metrics.auc([], []))
    assert metrics.auc([0.0, 1.0], [0.0, 1.0]) == 0.5


def test_an_unclassified_floor_feature_is_no_unclassified_obstacle():
    c = metrics.confusion(np.array([-1, -1, 1], np.int8), np.array([False, True, True]))
    assert (c.unclassified, c.unclassified_obstacle, c.tp) == (2, 1, 1)
    assert c.recall == 1.0 and c.recall_all == pytest.approx(1 / 2)


def test_median_p90_is_the_median_not_the_mean():
    assert metrics.median_p90([1.0, 2.0, 10.0]) == {'median': 2.0, 'p90': pytest.approx(8.4)}


def test_each_summary_part_counts_its_own_obstacles_and_n_prints_as_an_integer():
    zone = np.array([3, 2, 1, 1, 0, 0])
    labels = {'single': np.array([1, 1, 1, 1, 0, 0], np.int8),
              'refined': np.array([1, 1, -1, 1, 0, 0], np.int8)}
    s, _ = metrics.summary(SCORE, zone, TRUTH, labels)
    assert [s[f'zone{z}']['n_obstacle'] for z in range(4)] == [0, 1, 1, 1]
    assert s['below_horizon']['n_obstacle'] == 2 and s['all']['n_obstacle'] == 3
    assert [s[f'zone{z}']['n_floor'] for z in range(4)] == [2, 1, 0, 0]
    assert s['all']['n_floor'] == 3
    row = metrics.format_table({'x': metrics.table1_row(s['all'])}).splitlines()[1]
    assert row.split()[1] == '6'


def test_cost_band_high_takes_the_lowest_of_equal_costs():
    # beta 20; false positives at 25 and 30, an obstacle at 28, delta 1: H = 25 and H = 30
    # both cost 1.
    assert metrics.cost_band_high([25.0, 30.0, 28.0], [False, False, True], 20.0,
                                  delta=1.0) == 25.0


def test_cost_band_high_leaves_out_features_no_band_can_reach():
    # Zone-1 floor features without a floor projection (+inf) stay obstacles whatever the
    # band: they neither weigh for a band up to +inf nor for any finite end.
    score = np.array([30.0, 40.0, np.inf, np.inf, np.inf])
    truth = np.array([False, True, False, False, False])
    assert metrics.cost_band_high(score, truth, 20.0, delta=0.5) == 30.0
