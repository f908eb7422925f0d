"""The five steps of the chapter over a stream of frames, one result record per frame.

A frame is kept as the reference until the camera has moved ``min_baseline_m``
from it; that frame pair is then processed: (1) features matched and
classified, (2) edge map and obstacle contours, (3) contact points in the ROI,
(4) polar histogram, (5) steering. The newer frame becomes the next reference.
The pipeline does no I/O and no logging; replay, evaluation and the node all
drive it the same way.
"""

import time
from dataclasses import dataclass, field
from typing import Dict, Optional, Tuple

import cv2
import numpy as np

from ipt_nav import classifier, edges, occupancy, steering
from ipt_nav.camera import CameraModel, Intrinsics, camera_model
from ipt_nav.config import Config
from ipt_nav.features import FeatureExtractor, FrameFeatures
from ipt_nav.geometry import (Pose2D, backproject_to_floor, baseline_m, camera_pose,
                              discrepancy_mm, floor_gradient_mm_per_px, signed_discrepancy_mm)
from ipt_nav.edges import Contours
from ipt_nav.occupancy import Contacts, Occupancy
from ipt_nav.steering import STOP, Command, Steering

LABEL_NAMES = classifier.LABEL_NAMES

OK = 'ok'
BLOCKED = 'blocked'
FIRST_FRAME = 'first_frame'
ACCUMULATING = 'accumulating'
NO_PARALLAX = 'no_parallax'
TOO_FEW_FEATURES = 'too_few_features'
BAD_IMAGE = 'bad_image'


@dataclass(frozen=True)
class Frame:
    """One camera frame with the robot pose at its stamp.

    Attributes:
        image: (H, W) uint8 mono or (H, W, 3) uint8 BGR.
        stamp_ns: capture time [ns].
        pose: base_link pose (x [m], y [m], yaw [rad]) in the odometry frame.
    """

    image: np.ndarray
    stamp_ns: int
    pose: Pose2D


@dataclass(frozen=True)
class Features:
    """Matched features of a processed pair, in the newer frame.

    Attributes:
        uv, uv_prev: (N, 2) pixels in the newer and older frame [px].
        zone: (N,) int8 image zone 0..3.
        discrepancy_mm: (N,) D of eq. 4 [mm]; NaN above the horizon.
        score_mm: (N,) the value compared with beta [mm]: D in 'paper' mode, the
            signed discrepancy in 'signed' mode.
        label: (N,) int8: 1 obstacle, 0 ground, -1 unclassified.
    """

    uv: np.ndarray
    uv_prev: np.ndarray
    zone: np.ndarray
    discrepancy_mm: np.ndarray
    score_mm: np.ndarray
    label: np.ndarray

    def count(self, label: int) -> int:
        """Number of features with ``label``."""
        return int(np.count_nonzero(self.label == label))


@dataclass
class FrameResult:
    """Everything the pipeline found for one frame.

    ``processed`` is True when the frame closed a pair; the per-pair fields are
    None otherwise. ``command`` is always a safe velocity command.
    """

    stamp_ns: int
    status: str
    reason: str
    command: Command
    processed: bool = False
    prev_stamp_ns: Optional[int] = None
    baseline_m: float = 0.0
    horizon_row: float = float('nan')
    n_keypoints: int = 0
    n_matches: int = 0
    inlier_ratio: float = 0.0
    features: Optional[Features] = None
    contours: Optional[Contours] = None
    contacts: Optional[Contacts] = None
    occupancy: Optional[Occupancy] = None
    steering: Optional[Steering] = None
    timings_ms: Dict[str, float] = field(default_factory=dict)

    @property
    def process_ms(self) -> float:
        """Total processing time of this frame [ms]."""
        return float(sum(self.timings_ms.values()))


@dataclass(frozen=True)
class _Keyframe:
    stamp_ns: int
    pose: Pose2D
    features: FrameFeatures


def to_gray(image: np.ndarray) -> np.ndarray:
    """Return an (H, W) uint8 grey image from mono or BGR uint8 input.

    Raises:
        ValueError: any other array layout.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError('image must be a uint8 numpy array')
    if image.ndim == 2 and min(image.shape) >= 8:
        return image
    if image.ndim == 3 and image.shape[2] == 3 and min(image.shape[:2]) >= 8:
        return cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    raise ValueError(f'image of shape {image.shape} is neither (H, W) mono nor (H, W, 3) BGR '
                     'of at least 8x8 pixels')


class Pipeline:
    """Frame-pair selection and the five steps.

    Args:
        cfg: validated configuration.
        intrinsics: camera intrinsics (e.g. from CameraInfo); None uses the lens
            parameters of ``cfg``.
    """

    def __init__(self, cfg: Config, intrinsics: Optional[Intrinsics] = None):
        self._intrinsics = intrinsics
        self.configure(cfg)

    @property
    def cfg(self) -> Config:
        """The configuration in use."""
        return self._cfg

    def configure(self, cfg: Config) -> None:
        """Use a new configuration; the reference frame is dropped."""
        self._cfg = cfg
        self._extractor = FeatureExtractor(cfg)
        self._camera_cache: Tuple[Optional[Tuple[int, int]], Optional[CameraModel],
                                  Optional[np.ndarray]] = (None, None, None)
        self.reset()

    def set_intrinsics(self, intrinsics: Optional[Intrinsics]) -> None:
        """Use these intrinsics from now on (None: the lens parameters)."""
        if intrinsics is self._intrinsics:
            return
        self._intrinsics = intrinsics
        self._camera_cache = (None, None, None)
        self.reset()

    def reset(self) -> None:
        """Forget the reference frame and the last decision (e.g. time jumped back)."""
        self._ref: Optional[_Keyframe] = None
        self._last_command: Optional[Command] = None

    def camera(self, width: int, height: int) -> CameraModel:
        """Camera model for a ``width`` x ``height`` image (cached)."""
        return self._camera_and_observed(width, height)[0]

    def _camera_and_observed(self, width: int, height: int):
        size, cam, observed = self._camera_cache
        if size != (width, height):
            cam = camera_model(self._cfg, width, height, self._intrinsics)
            observed = occupancy.observed_sectors(cam, self._cfg)
            self._camera_cache = ((width, height), cam, observed)
        return cam, observed

    def _held_command(self) -> Command:
        """The last decision, or the start-up creep before any."""
        if self._last_command is not None:
            return self._last_command
        return Command(self._cfg.startup_speed_m_s, 0.0, self._cfg.startup_speed_m_s == 0.0)

    def process(self, frame: Frame) -> FrameResult:
        """Process one frame; a pair is classified once the baseline is reached."""
        cfg = self._cfg
        t0 = time.perf_counter()
        try:
            gray = to_gray(frame.image)
        except ValueError as exc:
            return FrameResult(frame.stamp_ns, BAD_IMAGE, str(exc), STOP)
        h, w = gray.shape
        cam, observed = self._camera_and_observed(w, h)
        stamp_ns = int(frame.stamp_ns)
        pose = tuple(float(p) for p in frame.pose)
        timings = {'conversion': _ms(t0)}
        ref = self._ref

        def result(status, reason, command, **kw):
            return FrameResult(stamp_ns, status, reason, command, timings_ms=timings,
                               horizon_row=cam.horizon_row(), **kw)

        def keyframe():
            t = time.perf_counter()
            feats = self._extractor.detect(gray)
            timings['features'] = _ms(t)
            self._ref = _Keyframe(stamp_ns, pose, feats)
            return feats

        if ref is not None and (stamp_ns <= ref.stamp_ns or ref.features.gray.shape != gray.shape):
            self.reset()
            ref = None
        if ref is None:
            feats = keyframe()
            return result(FIRST_FRAME, 'first frame: waiting for the camera to move',
                          self._held_command(), n_keypoints=len(feats.uv))
        base = baseline_m(ref.pose, pose, cam)
        if base < cfg.min_baseline_m:
            if (stamp_ns - ref.stamp_ns) * 1e-9 <= cfg.max_pair_interval_s:
                return result(ACCUMULATING, f'baseline {1000 * base:.1f} mm so far',
                              self._held_command(), baseline_m=base)
            feats = keyframe()
            self._last_command = None
            return result(NO_PARALLAX,
                          f'camera moved {1000 * base:.1f} mm in {cfg.max_pair_interval_s:g} s, '
                          f'less than the {1000 * cfg.min_baseline_m:.0f} mm baseline', STOP,
                          baseline_m=base, n_keypoints=len(feats.uv))
        feats = keyframe()

        t = time.perf_counter()
        matches = self._extractor.match(ref.features, feats)
        timings['matching'] = _ms(t)
        pair = dict(baseline_m=base, prev_stamp_ns=ref.stamp_ns, n_matches=len(matches.uv_cur),
                    inlier_ratio=matches.inlier_ratio, n_keypoints=len(feats.uv))
        if len(matches.uv_cur) < cfg.min_matches:
            self._last_command = None
            return result(TOO_FEW_FEATURES,
                          f'{len(matches.uv_cur)} consistent matches '
                          f'({matches.n_candidates} candidates), fewer than {cfg.min_matches}',
                          STOP, **pair)

        t = time.perf_counter()
        xy_prev, _ = backproject_to_floor(cam, matches.uv_prev, ref.pose)
        xy_cur, lam = backproject_to_floor(cam, matches.uv_cur, pose)
        d = discrepancy_mm(xy_prev, xy_cur)
        above = ~(lam > 0)
        zone = classifier.zones(matches.uv_cur[:, 1], above, h, cfg)
        if cfg.classifier_mode == 'paper':
            score = d
            label = classifier.classify(score, zone, cfg)
        else:
            motion = camera_pose(cam, pose)[1][:2] - camera_pose(cam, ref.pose)[1][:2]
            score = signed_discrepancy_mm(xy_prev, xy_cur, motion)
            if cfg.classifier_mode == 'signed':
                label = classifier.classify(score, zone, cfg)
            else:
                unit = motion / max(float(np.linalg.norm(motion)), 1e-12)
                grads = np.hstack((floor_gradient_mm_per_px(cam, matches.uv_prev, ref.pose, unit),
                                   floor_gradient_mm_per_px(cam, matches.uv_cur, pose, unit)))
                gain = np.sqrt(np.sum(grads ** 2, axis=1))
                noise_px = classifier.estimate_noise_px(score, gain, cfg)
                label = classifier.adaptive_classify(score, noise_px * gain, zone, base, cfg)
        features = Features(matches.uv_cur, matches.uv_prev, zone, d, score, label)
        timings['classification'] = _ms(t)

        t = time.perf_counter()
        contours = edges.obstacle_contours(gray, matches.uv_cur[label == classifier.OBSTACLE],
                                           matches.uv_cur[label == classifier.GROUND], cfg)
        timings['edges'] = _ms(t)

        t = time.perf_counter()
        contacts = occupancy.contact_points(cam, contours.contact_uv, cfg)
        occ = occupancy.polar_histogram(contacts, observed, cfg)
        decision = steering.steer(occ, cfg)
        cmd = steering.command(decision, cfg)
        timings['occupancy'] = _ms(t)
        self._last_command = cmd
        if decision.stop:
            status, reason = BLOCKED, 'no free gap as wide as the robot inside the ROI'
        else:
            status = OK
            reason = f'heading {np.degrees(decision.angle_rad):+.0f} deg'
        return result(status, reason, cmd, processed=True, features=features,
                      contours=contours, contacts=contacts, occupancy=occ, steering=decision,
                      **pair)


def _ms(t0: float) -> float:
    return 1000.0 * (time.perf_counter() - t0)
