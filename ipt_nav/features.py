"""Feature detection, matching and fundamental-matrix outlier rejection (Section 3.3).

Detectors: SIFT (paper default) and ORB match descriptors with Lowe's ratio
test; KLT detects Shi-Tomasi corners once per frame and tracks the older
frame's corners into the newer one with pyramidal Lucas-Kanade. Each frame's
features are computed once (:meth:`FeatureExtractor.detect`) and reused as the
older frame of the next pair.
"""

from dataclasses import dataclass
from functools import cached_property
from typing import Optional, Tuple

import cv2
import numpy as np

from ipt_nav.config import Config


@dataclass(frozen=True)
class FrameFeatures:
    """Features of one frame.

    Attributes:
        uv: (N, 2) float32 keypoint pixels [px].
        descriptors: (N, D) descriptors (float32 SIFT, uint8 ORB) or None (KLT).
        gray: (H, W) uint8 frame as delivered (also when the features come from its
            CLAHE image), kept for KLT tracking.
    """

    uv: np.ndarray
    descriptors: Optional[np.ndarray]
    gray: np.ndarray

    @cached_property
    def squared_norms(self) -> np.ndarray:
        """(N,) float32 squared L2 norms of float32 descriptors, once per frame."""
        return np.einsum('ij,ij->i', self.descriptors, self.descriptors)


@dataclass(frozen=True)
class Matches:
    """Correspondences that survived matching and the epipolar filter.

    Attributes:
        uv_prev, uv_cur: (M, 2) float64 pixels in the older and newer frame [px].
        n_candidates: correspondences before the epipolar filter.
        F: (3, 3) fundamental matrix (x_cur^T F x_prev = 0) or None.
        refinements: number of re-estimations of F performed (paper steps 3-4).
    """

    uv_prev: np.ndarray
    uv_cur: np.ndarray
    n_candidates: int
    F: Optional[np.ndarray]
    refinements: int

    @property
    def inlier_ratio(self) -> float:
        """Share of candidates kept by the epipolar filter."""
        return len(self.uv_cur) / self.n_candidates if self.n_candidates else 0.0


class FeatureExtractor:
    """Detector and matcher chosen by ``cfg.detector``."""

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self._clahe = (cv2.createCLAHE(clipLimit=cfg.contrast_clip_limit, tileGridSize=(8, 8))
                       if cfg.contrast_clip_limit > 0 else None)
        if cfg.detector == 'sift':
            self._detector = cv2.SIFT_create(nfeatures=cfg.max_features)
            self._norm = cv2.NORM_L2
        elif cfg.detector == 'orb':
            self._detector = cv2.ORB_create(nfeatures=cfg.max_features)
            self._norm = cv2.NORM_HAMMING
        else:
            self._detector = None
            self._norm = None

    def detect(self, gray: np.ndarray) -> FrameFeatures:
        """Detect the features of one (H, W) uint8 frame.

        A frame with fewer than ``min_keypoints`` features (dim or flat) is
        detected again after CLAHE contrast equalisation, when enabled.
        """
        uv, descriptors = self._detect(gray)
        if len(uv) < self.cfg.min_keypoints and self._clahe is not None:
            uv, descriptors = max((uv, descriptors), self._detect(self._clahe.apply(gray)),
                                  key=lambda found: len(found[0]))
        # KLT tracks between the delivered frames, so that both frames of a pair look alike.
        return FrameFeatures(uv, descriptors, gray)

    def _detect(self, gray: np.ndarray) -> Tuple[np.ndarray, Optional[np.ndarray]]:
        """(N, 2) float32 keypoint pixels [px] and their (N, D) descriptors (None for KLT)."""
        if self._detector is None:
            corners = cv2.goodFeaturesToTrack(
                gray, self.cfg.max_features, self.cfg.klt_quality, self.cfg.klt_min_distance_px)
            uv = np.zeros((0, 2), np.float32) if corners is None else corners.reshape(-1, 2)
            return uv.astype(np.float32), None
        keypoints, descriptors = self._detector.detectAndCompute(gray, None)
        return np.asarray(cv2.KeyPoint_convert(keypoints), np.float32).reshape(-1, 2), descriptors

    def correspond(self, prev: FrameFeatures, cur: FrameFeatures):
        """Return candidate correspondences ((M, 2), (M, 2)) float64 before the epipolar filter.

        Pixels [px] in ``prev`` and in ``cur``; row k of both is one feature.
        """
        if self._detector is None:
            return self._track(prev, cur)
        empty = np.zeros((0, 2))
        if prev.descriptors is None or cur.descriptors is None or \
                len(prev.uv) < 2 or len(cur.uv) < 2:
            return empty, empty
        dist, nearest = two_nearest(prev, cur, self._norm)
        closest = dist[:, 0]
        good = np.flatnonzero(closest < self.cfg.ratio_test * dist[:, 1])
        # One match per keypoint position in either frame (SIFT gives several
        # orientations at one position): the closest one. The indices are kept
        # as two 1-D arrays (prev, cur): cheaper to select from than an (M, 2) array.
        order = good[np.argsort(closest[good], kind='stable')]
        idx = order, nearest[order]
        for frame, k in ((cur, 1), (prev, 0)):
            keep = _first_occurrences(position_keys(frame.uv)[idx[k]])
            idx = idx[0][keep], idx[1][keep]
        return (prev.uv.take(idx[0], axis=0).astype(np.float64),
                cur.uv.take(idx[1], axis=0).astype(np.float64))

    def _track(self, prev: FrameFeatures, cur: FrameFeatures):
        """Track the corners of ``prev`` into ``cur`` with pyramidal Lucas-Kanade.

        Returns ((M, 2), (M, 2)) float64 pixels [px] as :meth:`correspond`; tracks lost,
        failing the forward-backward check or leaving the image are dropped.
        """
        empty = np.zeros((0, 2))
        if len(prev.uv) == 0 or prev.gray.shape != cur.gray.shape:
            return empty, empty
        win = (self.cfg.klt_window_px, self.cfg.klt_window_px)
        p0 = prev.uv.reshape(-1, 1, 2)
        p1, status, _ = cv2.calcOpticalFlowPyrLK(prev.gray, cur.gray, p0, None, winSize=win,
                                                 maxLevel=self.cfg.klt_levels)
        ok = status.ravel() == 1
        if self.cfg.klt_max_fb_error_px > 0:
            # Tracking back again rejects drifting tracks (doubles the cost).
            p0r, status_back, _ = cv2.calcOpticalFlowPyrLK(
                cur.gray, prev.gray, p1, None, winSize=win, maxLevel=self.cfg.klt_levels)
            fb = np.linalg.norm((p0r - p0).reshape(-1, 2), axis=1)
            ok &= (status_back.ravel() == 1) & (fb < self.cfg.klt_max_fb_error_px)
        h, w = cur.gray.shape
        p1 = p1.reshape(-1, 2)
        ok &= (p1[:, 0] >= 0) & (p1[:, 0] <= w - 1) & (p1[:, 1] >= 0) & (p1[:, 1] <= h - 1)
        return prev.uv[ok].astype(np.float64), p1[ok].astype(np.float64)

    def match(self, prev: FrameFeatures, cur: FrameFeatures) -> Matches:
        """Correspond two frames and remove outliers with the epipolar constraint."""
        uv_prev, uv_cur = self.correspond(prev, cur)
        return epipolar_filter(uv_prev, uv_cur, self.cfg)


def two_nearest(prev: FrameFeatures, cur: FrameFeatures, norm: int):
    """Nearest and second-nearest descriptor of ``cur`` for each descriptor of ``prev``.

    Args:
        prev, cur: features with (N, D) and (M, D) descriptors, M >= 2; float32 with
            ``cv2.NORM_L2`` (one matrix product, |a - b|^2 = |a|^2 + |b|^2 - 2 a.b),
            uint8 with ``cv2.NORM_HAMMING``.
    Returns:
        (N, 2) float distances (nearest, second) and (N,) int index of the nearest in ``cur``.
    """
    a, b = prev.descriptors, cur.descriptors
    if norm != cv2.NORM_L2:
        dist, nearest = cv2.batchDistance(a, b, cv2.CV_32S, normType=norm, K=2)
        return dist.astype(np.float64), nearest[:, 0]
    # OpenCV's product, not numpy's: OpenBLAS threads left spinning would slow SIFT.
    part = cv2.gemm(a, b, -2.0, None, 0.0, flags=cv2.GEMM_2_T)
    part += cur.squared_norms
    nearest = part.argmin(axis=1)
    # Flat indices: take and put are cheaper than 2-D fancy indexing.
    row_start = np.arange(0, part.size, part.shape[1])
    at = row_start + nearest
    sq = np.empty((len(a), 2), np.float32)
    sq[:, 0] = part.take(at)
    part.put(at, np.inf)
    sq[:, 1] = part.take(row_start + part.argmin(axis=1))
    sq += prev.squared_norms[:, None]
    return np.sqrt(np.maximum(sq, 0.0, out=sq), out=sq), nearest


def _first_occurrences(keys: np.ndarray) -> np.ndarray:
    """Ascending indices of the first occurrence of each distinct value in (N,) ``keys``."""
    order = keys.argsort(kind='stable')
    ordered = keys[order]
    first = np.ones(len(keys), bool)          # also for no keys at all
    first[1:] = ordered[1:] != ordered[:-1]
    return np.sort(order[first])


def position_keys(uv: np.ndarray) -> np.ndarray:
    """(N,) int64 key equal for equal (N, 2) float32 pixel positions."""
    return np.ascontiguousarray(uv, np.float32).view(np.int64).ravel()


def sampson_distance(F: np.ndarray, uv1: np.ndarray, uv2: np.ndarray) -> np.ndarray:
    """First-order epipolar distance of (N, 2) pixel pairs under F [px].

    ``F`` is (3, 3) with x2^T F x1 = 0 for ``uv1`` (N, 2) in the first image and ``uv2``
    in the second; returns (N,) float64.
    """
    return _sampson(F, _homogeneous(uv1), _homogeneous(uv2))


def _homogeneous(uv: np.ndarray) -> np.ndarray:
    """(N, 3) float64 (u, v, 1) of (N, 2) pixels."""
    x = np.ones((len(uv), 3))
    x[:, :2] = uv
    return x


def _sampson(F: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    """(N,) :func:`sampson_distance` of (N, 3) homogeneous pixels [px]."""
    Fx1 = x1 @ F.T
    Ftx2 = x2 @ F
    num = np.einsum('ij,ij->i', x2, Fx1)
    den = Fx1[:, 0] ** 2 + Fx1[:, 1] ** 2 + Ftx2[:, 0] ** 2 + Ftx2[:, 1] ** 2
    with np.errstate(divide='ignore', invalid='ignore'):
        return np.sqrt(num ** 2 / den)


def epipolar_filter(uv_prev: np.ndarray, uv_cur: np.ndarray, cfg: Config) -> Matches:
    """RANSAC on F, then re-estimate F from the inliers and re-select (paper steps 2-4).

    Steps 3-4 repeat until the inlier set stops changing or
    ``cfg.ransac_max_refinements`` is reached. With fewer than
    ``cfg.min_matches`` candidates, or when F cannot be estimated, no match is kept.

    Args:
        uv_prev, uv_cur: (N, 2) float64 candidate pixels in the older and newer
            frame [px]; row k of both is one feature.
    """
    n = len(uv_cur)
    none = Matches(np.zeros((0, 2)), np.zeros((0, 2)), n, None, 0)
    if n < max(8, cfg.min_matches):
        return none
    F, mask = cv2.findFundamentalMat(uv_prev, uv_cur, cv2.FM_RANSAC, cfg.ransac_threshold_px,
                                     cfg.ransac_confidence)
    if F is None or F.shape != (3, 3) or mask is None:
        return none
    inliers = mask.ravel().astype(bool)
    x_prev, x_cur = _homogeneous(uv_prev), _homogeneous(uv_cur)
    refinements = 0
    while refinements < cfg.ransac_max_refinements and np.count_nonzero(inliers) >= 8:
        F_new, _ = cv2.findFundamentalMat(uv_prev.compress(inliers, axis=0),
                                          uv_cur.compress(inliers, axis=0), cv2.FM_8POINT)
        if F_new is None or F_new.shape != (3, 3):
            break
        refinements += 1
        updated = _sampson(F_new, x_prev, x_cur) < cfg.ransac_threshold_px
        F = F_new
        if np.array_equal(updated, inliers):
            break
        inliers = updated
    return Matches(uv_prev.compress(inliers, axis=0), uv_cur.compress(inliers, axis=0), n, F,
                   refinements)
