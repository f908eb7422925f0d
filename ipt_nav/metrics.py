"""Classifier metrics of Section 6: ROC over beta, AUC, recall, fall-out, training.

Conventions (all arrays are per feature, shape (N,)):

- ``truth``: bool, True for an obstacle feature (positive), False for a floor
  feature (negative). Features of unknown truth are dropped by the caller.
- ``score``: the discrepancy D [mm] the classifier compares with beta (eq. 4,
  D > beta is obstacle). Features that are obstacle whatever beta is (zone 3,
  above the horizon, and undefined D, see :func:`ipt_nav.classifier.classify`)
  score ``+inf``: :func:`roc_scores` builds the scores.
- ``label``: int8 from :func:`ipt_nav.classifier.classify` (1 obstacle,
  0 ground, -1 unclassified). Unclassified features (the refinement band of
  Section 6.2) are not counted in TP/FP/TN/FN, so recall and fall-out are
  those of the classified features (as Table 1 suggests: its recall can rise
  with refinement); ``recall_all`` counts unclassified obstacles as missed.

The ROC curve is traced over every beta; its AUC closes the curve at (0, 0)
and (1, 1), which equals the probability that an obstacle feature scores above
a floor feature, ties counted one half (Mann-Whitney). The ``+inf`` features
therefore contribute a first segment from (0, 0) as a tied group.
"""

from dataclasses import dataclass
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from ipt_nav.classifier import GROUND, OBSTACLE, UNCLASSIFIED

ZONES = (0, 1, 2, 3)


def median_p90(values) -> Dict[str, Optional[float]]:
    """``{'median': ..., 'p90': ...}`` of ``values`` (floats), both None when it is empty."""
    x = np.asarray(values, np.float64).ravel()
    if not len(x):
        return {'median': None, 'p90': None}
    return {'median': float(np.median(x)), 'p90': float(np.percentile(x, 90))}


def roc_scores(discrepancy_mm: np.ndarray, zone: np.ndarray) -> np.ndarray:
    """Return (N,) float64 ROC scores [mm]: D, or +inf where D does not matter.

    Args:
        discrepancy_mm: (N,) D [mm], NaN where undefined.
        zone: (N,) image zone 0..3.
    """
    d = np.asarray(discrepancy_mm, np.float64)
    return np.where((np.asarray(zone) == 3) | np.isnan(d), np.inf, d)


@dataclass(frozen=True)
class Roc:
    """A ROC curve over beta.

    Attributes:
        beta_mm: (K,) float64; point k gives the rates of the rule D > beta_mm[k].
            It starts at +inf (the origin: nothing exceeds +inf) and ends at
            -inf (every feature positive, the point (1, 1)). K = 0 (no curve)
            without positives or negatives.
        fpr: (K,) fall-out FP / (FP + TN), non-decreasing.
        tpr: (K,) recall TP / (TP + FN), non-decreasing.
        auc: trapezoid area under (fpr, tpr); NaN without positives or negatives.
        n_pos, n_neg: obstacle and floor features scored.
    """

    beta_mm: np.ndarray
    fpr: np.ndarray
    tpr: np.ndarray
    auc: float
    n_pos: int
    n_neg: int

    def to_dict(self) -> Dict:
        """Return a JSON-ready dict (infinite betas as the strings 'inf', '-inf')."""
        return dict(beta_mm=[_json_float(b) for b in self.beta_mm],
                    fpr=self.fpr.tolist(), tpr=self.tpr.tolist(),
                    auc=_json_float(self.auc), n_pos=self.n_pos, n_neg=self.n_neg)


def _json_float(x: float):
    x = float(x)
    if np.isnan(x):
        return None
    if np.isinf(x):
        return 'inf' if x > 0 else '-inf'
    return x


def auc(fpr: np.ndarray, tpr: np.ndarray) -> float:
    """Area under a ROC curve by the trapezoid rule (points ordered by fpr).

    ``fpr`` and ``tpr`` are (K,) rates in [0, 1]; NaN with fewer than two points or a NaN rate.
    """
    fpr, tpr = np.asarray(fpr, np.float64), np.asarray(tpr, np.float64)
    if len(fpr) < 2 or np.isnan(fpr).any() or np.isnan(tpr).any():
        return float('nan')
    return float(np.sum(np.diff(fpr) * (tpr[1:] + tpr[:-1]) / 2.0))


def roc(score: np.ndarray, truth: np.ndarray) -> Roc:
    """ROC curve of the rule ``score > beta`` over every beta.

    Equal scores form one step (one diagonal segment), so ties are counted
    one half in the AUC. NaN scores are ignored (use :func:`roc_scores`).
    Without obstacle or without floor features the curve is undefined: no
    point (empty arrays) and a NaN AUC.

    Args:
        score: (N,) float scores [mm], +inf for features that are always obstacle.
        truth: (N,) bool, True for obstacle.
    """
    score = np.asarray(score, np.float64)
    truth = np.asarray(truth, bool)
    keep = ~np.isnan(score)
    score, truth = score[keep], truth[keep]
    n_pos, n_neg = int(truth.sum()), int((~truth).sum())
    if not n_pos or not n_neg:
        empty = np.zeros(0)
        return Roc(empty, empty, empty, float('nan'), n_pos, n_neg)
    order = np.argsort(-score, kind='stable')
    s, t = score[order], truth[order]
    last = np.r_[s[1:] != s[:-1], True]
    tpr = np.r_[0.0, np.cumsum(t)[last]] / n_pos
    fpr = np.r_[0.0, np.cumsum(~t)[last]] / n_neg
    beta = np.r_[np.inf, s[last][1:], -np.inf]
    return Roc(beta, fpr, tpr, auc(fpr, tpr), n_pos, n_neg)


@dataclass(frozen=True)
class Counts:
    """Confusion counts of one labelling against the truth.

    ``unclassified`` counts every unclassified feature, ``unclassified_obstacle``
    those of them that are obstacles.
    """

    tp: int
    fp: int
    tn: int
    fn: int
    unclassified: int
    unclassified_obstacle: int = 0

    @property
    def recall(self) -> float:
        """TP / (TP + FN), eq. 17; NaN without classified obstacles."""
        return self.tp / (self.tp + self.fn) if self.tp + self.fn else float('nan')

    @property
    def recall_all(self) -> float:
        """TP over every obstacle feature, unclassified ones included; NaN without any."""
        n = self.tp + self.fn + self.unclassified_obstacle
        return self.tp / n if n else float('nan')

    @property
    def fallout(self) -> float:
        """FP / (FP + TN), eq. 17; NaN without classified floor features."""
        return self.fp / (self.fp + self.tn) if self.fp + self.tn else float('nan')

    @property
    def n(self) -> int:
        """All features counted, unclassified included (Table 1's N_br)."""
        return self.tp + self.fp + self.tn + self.fn + self.unclassified

    @property
    def fp_per_n(self) -> float:
        """FP / N, Table 1's FP/N_br (FPAF/N_br after refinement)."""
        return self.fp / self.n if self.n else float('nan')

    def to_dict(self) -> Dict:
        """Return counts and rates as a JSON-ready dict (NaN as None)."""
        d = dict(tp=self.tp, fp=self.fp, tn=self.tn, fn=self.fn,
                 unclassified=self.unclassified,
                 unclassified_obstacle=self.unclassified_obstacle, n=self.n)
        d.update({k: _json_float(getattr(self, k))
                  for k in ('recall', 'recall_all', 'fallout', 'fp_per_n')})
        return d


def confusion(label: np.ndarray, truth: np.ndarray) -> Counts:
    """Count TP, FP, TN, FN and unclassified features.

    Args:
        label: (N,) int labels (OBSTACLE, GROUND, UNCLASSIFIED).
        truth: (N,) bool, True for obstacle.
    """
    label = np.asarray(label)
    truth = np.asarray(truth, bool)
    obst, ground, uncl = label == OBSTACLE, label == GROUND, label == UNCLASSIFIED
    return Counts(tp=int(np.sum(obst & truth)), fp=int(np.sum(obst & ~truth)),
                  tn=int(np.sum(ground & ~truth)), fn=int(np.sum(ground & truth)),
                  unclassified=int(np.sum(uncl)),
                  unclassified_obstacle=int(np.sum(uncl & truth)))


@dataclass(frozen=True)
class Optimum:
    """Beta minimising f(beta) = FP(beta) + delta * FN(beta) (eq. 18).

    Attributes:
        beta_mm: chosen beta [mm]: the middle of the lowest optimal interval
            ``[low, high)`` of betas (the cost only changes at feature scores),
            or ``low`` when the interval is unbounded above.
        cost: f at the optimum.
        fp, fn: FP and FN at ``beta_mm``.
        low_mm, high_mm: the optimal interval [mm] (high may be +inf).
    """

    beta_mm: float
    cost: float
    fp: int
    fn: int
    low_mm: float
    high_mm: float


def optimum_beta(score: np.ndarray, truth: np.ndarray, delta: float = 0.5) -> Optional[Optimum]:
    """Train beta on one set of features (Section 6.1, eq. 18).

    Among betas >= 0 the cost is piecewise constant with steps at
    the finite scores; the lowest optimal interval is chosen (a tie is settled
    towards more obstacles) and its middle returned, the most robust point to
    the features of another recording.

    Args:
        score: (N,) scores [mm] (+inf ones are positive at every beta).
        truth: (N,) bool, True for obstacle.
        delta: weight of a false negative relative to a false positive.
    Returns:
        The optimum, or None when there are no scored features.
    """
    score = np.asarray(score, np.float64)
    truth = np.asarray(truth, bool)
    keep = ~np.isnan(score)
    score, truth = score[keep], truth[keep]
    if not len(score):
        return None
    finite = score[np.isfinite(score)]
    cand = np.unique(np.r_[0.0, finite[finite > 0.0]])
    pos = np.sort(score[truth])
    neg = np.sort(score[~truth])
    fp = len(neg) - np.searchsorted(neg, cand, side='right')
    fn = np.searchsorted(pos, cand, side='right')
    cost = fp + delta * fn
    k = int(np.argmin(cost))
    # Adjacent steps of the same cost (ties between scores, or delta 0) are one interval.
    end = k + int(np.argmax(np.r_[cost[k:] != cost[k], True]))
    high = cand[end] if end < len(cand) else np.inf
    beta = cand[k] if np.isinf(high) else 0.5 * (cand[k] + high)
    at = int(np.searchsorted(cand, beta, side='right')) - 1         # the step beta is on
    return Optimum(float(beta), float(cost[k]), int(fp[at]), int(fn[at]),
                   float(cand[k]), float(high))


def refinement_band(fp_score_mm: np.ndarray, beta_mm: float,
                    percentile: float = 95.0) -> Tuple[float, float]:
    """Zone-1 refinement band from the false positives' discrepancies (Section 6.2).

    The band starts at the trained beta (every false positive has D > beta)
    and ends at the ``percentile`` of the false positives' D, so a few floor
    features with a huge D do not widen the band over the true obstacles.

    Args:
        fp_score_mm: (M,) D of the zone-1 false positives at ``beta_mm`` [mm].
        beta_mm: trained zone-1 beta [mm].
        percentile: upper end's percentile of the false-positive D [0-100].
    Returns:
        (low_mm, high_mm); an empty band (beta, beta) without false positives.
    """
    d = np.asarray(fp_score_mm, np.float64)
    d = d[np.isfinite(d)]
    if not len(d):
        return float(beta_mm), float(beta_mm)
    return float(beta_mm), float(max(beta_mm, np.percentile(d, percentile)))


def cost_band_high(score: np.ndarray, truth: np.ndarray, beta_mm: float,
                   delta: float = 0.5) -> float:
    """Upper end H of the zone-1 band [beta, H] minimising FP(D > H) + delta * TP_in_band.

    The false positives left above the band weigh against the true obstacles
    the band leaves unclassified, with the weight of eq. 18.

    Args:
        score: (N,) zone-1 scores [mm]; truth: (N,) bool, True for obstacle.
        beta_mm: zone-1 beta, the band's lower end [mm].
        delta: weight of an obstacle lost to the band.
    Returns:
        H [mm] (``beta_mm`` when no band pays off); the lowest optimum.
    """
    score = np.asarray(score, np.float64)
    truth = np.asarray(truth, bool)
    above = np.isfinite(score) & (score > beta_mm)
    fp = np.sort(score[above & ~truth])
    tp = np.sort(score[above & truth])
    cand = np.unique(np.r_[beta_mm, fp])
    cost = (len(fp) - np.searchsorted(fp, cand, side='right')) + \
        delta * np.searchsorted(tp, cand, side='right')
    return float(cand[int(np.argmin(cost))])


def summary(score: np.ndarray, zone: np.ndarray, truth: np.ndarray,
            labels: Mapping[str, np.ndarray]) -> Tuple[Dict, Dict[str, Roc]]:
    """Metrics of one feature set, overall and per zone.

    Args:
        score: (N,) ROC scores from :func:`roc_scores` [mm].
        zone: (N,) zone 0..3.
        truth: (N,) bool, True for obstacle.
        labels: name -> (N,) labels of one classifier variant.
    Returns:
        ``{'all': part, 'below_horizon': part, 'zone0': part, ... 'zone3': part}``
        where ``part`` has ``n``, ``n_obstacle``, ``n_floor``, ``auc`` and
        ``{name: Counts.to_dict()}`` for each variant; ``below_horizon`` is zones
        0-2, without the features above the horizon that every variant calls
        obstacle. ``auc`` is None where undefined. Second, the :class:`Roc` of
        each part under the same keys.
    """
    zone = np.asarray(zone)
    truth = np.asarray(truth, bool)
    parts = {'all': np.ones(len(zone), bool), 'below_horizon': zone < 3}
    parts.update({f'zone{z}': zone == z for z in ZONES})
    out, curves = {}, {}
    for name, sel in parts.items():
        curves[name] = curve = roc(score[sel], truth[sel])
        part = dict(n=int(sel.sum()), n_obstacle=int(truth[sel].sum()),
                    n_floor=int((~truth[sel]).sum()), auc=_json_float(curve.auc))
        part.update({k: confusion(lab[sel], truth[sel]).to_dict() for k, lab in labels.items()})
        out[name] = part
    return out, curves


def table1_row(part: Mapping, single: str = 'single') -> Dict:
    """Table 1's columns from one :func:`summary` part.

    Returns:
        dict with N, FP/N, AUC, fall-out and recall of the variant ``single``
        (the single beta without refinement), FPAF/N, fall-out and recall of
        ``refined`` (per-zone beta and refinement), and (not in the paper)
        Uncl/N, the share left unclassified by refinement.
    """
    ref = part['refined']
    n = ref['n']
    return {'N': part['n'], 'FP/N': part[single]['fp_per_n'], 'AUC': part['auc'],
            'FallOut': part[single]['fallout'], 'Recall': part[single]['recall'],
            'FPAF/N': ref['fp_per_n'], 'FallOut_ref': ref['fallout'],
            'Recall_ref': ref['recall'], 'Uncl/N': ref['unclassified'] / n if n else None}


def format_table(rows: Mapping[str, Mapping]) -> str:
    """Render ``{scene: table1_row}`` as a fixed-width text table like Table 1."""
    cols = ('N', 'FP/N', 'AUC', 'FallOut', 'Recall', 'FPAF/N', 'FallOut_ref', 'Recall_ref',
            'Uncl/N')
    width = max([5] + [len(s) for s in rows])
    lines = [f"{'scene':<{width}} " + ' '.join(f'{c:>11}' for c in cols)]
    for scene, row in rows.items():
        cells = []
        for c in cols:
            v = row[c]
            cells.append(f'{"-":>11}' if v is None else
                         f'{v:>11d}' if isinstance(v, int) else f'{v:>11.4f}')
        lines.append(f'{scene:<{width}} ' + ' '.join(cells))
    return '\n'.join(lines)
