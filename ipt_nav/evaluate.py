"""``ipt_nav eval`` and ``ipt_nav train``: the classifier against ground truth (Section 6).

The bags carry, besides the camera, odometry (and optional CameraInfo) read
by :func:`ipt_nav.replay.bag_frames`, a ground-truth topic
``/ground_truth/labels`` (sensor_msgs/Image mono8 or 8UC1 with the stamp and
size of the camera image: 0 unknown, 1 floor, 2 obstacle; another encoding,
value or size is an error, :func:`labels_to_array`). Every processed pair of
the :class:`~ipt_nav.pipeline.Pipeline` is scored: each matched feature takes
the label at its (rounded) pixel in the newer frame of the pair; features on
unknown pixels (and, with ``--margin-px``, near a floor/obstacle boundary), and
pairs whose newer frame has no label image, are not scored.

The score of a feature is what the pipeline's classifier compares with beta
(``Features.score_mm``: D of eq. 4 in ``classifier_mode`` 'paper', summed along
chains of matches with ``track_max_baseline_m``; the signed D in 'signed' and
'adaptive'); the ROC runs over beta on it. Four labellings of
the same features are compared, the first three by
:func:`ipt_nav.classifier.classify` from the score and zones:

- ``single``: one beta (``--single-beta``, default the zone-0 beta, the paper's
  common optimum of 21 mm) in zones 0-2, no refinement (Table 1, left);
- ``zoned``: the configured per-zone betas, no refinement;
- ``refined``: per-zone betas and the zone-1 refinement band (Table 1, right);
- ``pipeline``: the labels the pipeline gave (in 'adaptive' mode the only one
  that uses the noise model).

``--modes paper,signed,adaptive`` runs the whole evaluation once per mode into
``OUT/<mode>/`` and prints the modes side by side.

Unclassified features (refinement band) are not counted in TP/FP/TN/FN but
are in N. Zone 3 and undefined scores are obstacle at every beta (+inf).

``eval.json`` fields:

- ``bags``: bag paths; ``params_files``: parameter files used (defaults first);
  ``classifier``: the classification parameters (``classifier_mode`` included)
  and ``single_beta_mm``;
  ``margin_px``: the label-boundary margin (``--margin-px``, see :func:`feature_truth`).
- ``frames``: per bag ``images_read``, ``frames_to_pipeline``,
  ``pairs_processed``, ``pairs_scored``, ``pairs_without_labels``,
  ``features_scored``, ``features_unknown``, ``depth`` (the bag has depth
  images), ``world`` (its contacts were scored against a world's footprints:
  it holds its world, or ``--world`` gave one, and true poses) and ``statuses``
  (count per status).
- ``overall``: :func:`ipt_nav.metrics.summary` of all scored features pooled:
  ``{'all'|'below_horizon'|'zone0'..'zone3': {n, n_obstacle, n_floor, auc,
  single|zoned|refined: {tp, fp, tn, fn, unclassified, unclassified_obstacle, n, recall,
  recall_all, fallout, fp_per_n}}}`` with ``single|zoned|refined|pipeline`` the variants
  (rates None where undefined).
- ``overall_table``: Table 1's columns of ``overall['all']`` (``N``, ``FP/N``,
  ``AUC``, ``FallOut``, ``Recall``, ``FPAF/N``, ``FallOut_ref``, ``Recall_ref``)
  and ``Uncl/N``, the share of features the refinement left unclassified.
- ``mean_pair_auc``: mean AUC over the pairs where it is defined.
- ``per_bag``: ``{bag: {'summary': ..., 'table': ...}}`` like ``overall``.
- ``pairs``: one entry per scored pair: ``bag``, ``stamp_ns``, ``prev_stamp_ns``,
  ``baseline_m``, ``n_matches``, ``summary``, ``table`` and ``roc`` (as below).
- ``roc``: pooled ROC curves ``{'all'|'zone0'|'zone1'|'zone2': Roc.to_dict()}``
  (``beta_mm``, ``fpr``, ``tpr``, ``auc``, ``n_pos``, ``n_neg``; empty lists and
  ``auc`` None where a zone has no obstacle or no floor feature).
- ``histograms``: per zone 0-2, ``bin_edges_mm`` and counts ``tp`` / ``fp`` of
  the ``zoned`` labelling over D (last bin includes everything above), Fig. 9.
- ``contacts``: None without ``/ground_truth/depth``; else for ``all`` contact
  points, those in the ``roi`` and these split into ``roi_traced`` (end of a
  traced contour, the paper's), ``roi_triangulated`` and ``roi_floor_end``: ``n``,
  ``n_unmatched`` (farther than ``CONTACT_MATCH_M`` from the true contact line),
  and over the matched ones ``range_abs_err_m``, ``range_rel_err`` (over the
  true range) and ``bearing_abs_err_deg`` as ``{median, p90}``, and
  ``range_bias_m`` (median signed error); the truth is the nearest point of the
  true contact line (:func:`true_contacts`: obstacle pixels of the labels that the
  depth image places at most ``FOOT_HEIGHT_M`` high) on the floor plane of
  base_link. Selecting by the estimate (ROI) favours under-estimated ranges: mind
  the bias there.
- ``contacts_footprints``: None unless a bag holds the simulator world it was
  recorded in (metadata ``custom_data`` key :data:`ipt_nav.sim.world.BAG_KEY`,
  written by ``ipt_nav sim record``, also inside a storage file opened alone;
  ``--world`` for a bag without) and
  ``/ground_truth/pose``; else like
  ``contacts``, with the truth the footprint boundaries of the world's obstacles
  and walls where they meet the floor (:func:`ipt_nav.sim.world.outline`) in
  base_link at the true pose:
  feet the camera does not see count too.
- ``timings_ms``: median per pipeline stage over every frame.

Outputs in ``--out``: ``eval.json``, ``table.txt`` (per bag and overall; a bag's
row is the shortest end of its path that tells it from the others, :func:`bag_labels`),
``pairs.txt`` (per pair, ``bag@stamp_ns``), ``roc.png``, ``roc_pairs.png``, ``histograms.png``.

``ipt_nav train BAG... [--delta 0.5] --out YAML`` pools the scored features of
the bags, picks per zone the beta minimising FP + delta * FN (eq. 18,
:func:`ipt_nav.metrics.optimum_beta`) and the zone-1 refinement band from the
false positives' D at that beta (:func:`ipt_nav.metrics.refinement_band`), and
writes a ROS 2 parameter overlay. ``--balanced`` weighs error rates instead of
counts and ``--zone-split`` also trains the zone 2 / zone 1 boundary
(:func:`train`). It prints the before/after table on the training bags (per-zone
betas without and with refinement: train leaves the single beta alone); score
the result with ``ipt_nav eval`` on other bags (``scripts/crossval.sh`` does
that leaving each scenario bag out in turn).
"""

import argparse
import collections
import json
import math
import os
import statistics
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Dict, Iterator, List, NamedTuple, Optional, Sequence, Tuple

import cv2
import numpy as np

from ipt_nav import classifier, metrics
from ipt_nav.bag import (IMAGE_TYPE, ODOMETRY_TYPE, BagError, BagMessage, BagReader,
                         storage_path)
from ipt_nav.camera import CameraModel
from ipt_nav.classifier import classify
from ipt_nav.config import CLASSIFIER_MODES, SCHEMA, Config, ConfigError
from ipt_nav.geometry import range_bearing, world_to_base, wrap_angle
from ipt_nav.messages import image_to_array, odometry_to_pose
from ipt_nav.occupancy import Contacts
from ipt_nav.params import (add_params_argument, in_range, load_config, non_negative_float,
                            out_dir, positive_int)
from ipt_nav.pipeline import Pipeline
from ipt_nav.progress import print_error
from ipt_nav.odometry import OdometryBuffer
from ipt_nav.replay import (DEPTH_TOPIC, LABELS_TOPIC, POSE_TOPIC, FrameStats, Topics, bag_frames,
                            no_frame_reason, read_bound_ns)
from ipt_nav.sim import world as worlds

TRUTH_UNKNOWN, TRUTH_FLOOR, TRUTH_OBSTACLE = 0, 1, 2
TRAIN_COMMAND = 'ipt_nav train'     # the overlay's first line: '# ipt_nav train OPTIONS'
LABEL_ENCODINGS = ('mono8', '8UC1')
LISTED_VALUES = 5       # wrong label values named in the error, the rest counted
VARIANTS = ('single', 'zoned', 'refined', 'pipeline')
HIST_BIN_MM = 5.0
HIST_TOP_MM = 300.0
CONTACT_MATCH_M = 0.2     # a contact this near its truth is on it [m]
FOOT_HEIGHT_M = 0.05      # an obstacle pixel at most this high is its foot [m]
MAX_MARGIN_PX = 50        # largest --margin-px: a quarter of a 256x192 frame's height [px]
CLASSIFIER_KEYS = ('classifier_mode', 'beta_zone0_mm', 'beta_zone1_mm', 'beta_zone2_mm',
                   'zone1_top_frac', 'zone0_top_frac', 'refine_enabled', 'refine_low_mm',
                   'refine_high_mm')


# The truths contact points are scored against: eval.json key -> what it is.
CONTACT_TRUTHS = {'contacts': 'the true contact line',
                  'contacts_footprints': 'the obstacle footprints'}


class EvalError(Exception):
    """Nothing could be scored; the message is one line."""


class ContactErrors(NamedTuple):
    """The contact points of one pair with a finite range, scored against one truth.

    Each field is (M,).

    Attributes:
        range_err_m, bearing_err_rad: estimated minus true range [m] and bearing
            [rad] (wrapped to [-pi, pi)); NaN where there is no truth.
        true_range_m: range of the true point [m].
        matched: the true point is within ``CONTACT_MATCH_M``.
        in_roi: the estimate lies in the ROI.
        triangulated: a triangulated feature, not a traced contour.
        floor_end: a floor end (featureless obstacle).
    """

    range_err_m: np.ndarray
    bearing_err_rad: np.ndarray
    true_range_m: np.ndarray
    matched: np.ndarray
    in_roi: np.ndarray
    triangulated: np.ndarray
    floor_end: np.ndarray


@dataclass(frozen=True)
class ScoredPair:
    """The scored features of one processed pair.

    Attributes:
        bag: bag path.
        stamp_ns, prev_stamp_ns: newer and older frame stamps [ns].
        baseline_m: camera motion between them [m].
        n_matches: features matched in the pair.
        score_mm: (N,) what the classifier compares with beta [mm]
            (``Features.score_mm``: D, or its chain's, in 'paper' mode, the signed D
            otherwise);
            NaN where undefined.
        zone: (N,) int8 image zone.
        truth: (N,) bool, True for obstacle.
        label: (N,) int8 labels the pipeline gave (its ``classifier_mode``).
        row_frac: (N,) feature row over the image height [-], to re-zone features.
        contacts: the pair's contact points scored against each truth the bag
            has, keyed like :data:`CONTACT_TRUTHS`.
    """

    bag: str
    stamp_ns: int
    prev_stamp_ns: int
    baseline_m: float
    n_matches: int
    score_mm: np.ndarray
    zone: np.ndarray
    truth: np.ndarray
    label: np.ndarray
    row_frac: np.ndarray
    contacts: Dict[str, ContactErrors] = field(default_factory=dict)


def true_contacts(camera: CameraModel, labels: np.ndarray, depth_m: np.ndarray) -> np.ndarray:
    """(K, 2) base_link floor points [m] of the true obstacle-to-ground contact line.

    That is every obstacle pixel (label 2) the depth image places at most
    ``FOOT_HEIGHT_M`` above the floor: the visible feet of obstacles, their sides'
    included (a foot the camera does not see is not on it).

    Args:
        labels: (H, W) uint8 label image (0 unknown, 1 floor, 2 obstacle).
        depth_m: (H, W) float depth along the optical axis [m]; NaN/inf: no hit.
    """
    v, u = np.nonzero(labels == TRUTH_OBSTACLE)
    z = depth_m[v, u].astype(np.float64)
    ok = np.isfinite(z) & (z > 0)
    # Rays with z = 1 in the optical frame: times the depth, the scene point.
    points = camera.rays_base(np.column_stack((u[ok], v[ok]))) * z[ok, None] + camera.t_base_cam
    return points[points[:, 2] <= FOOT_HEIGHT_M, :2]


def contact_errors(contacts: Contacts, truth_xy: np.ndarray) -> ContactErrors:
    """Error of the contact points' range and bearing (eq. 16) against a truth.

    Each contact is compared with the nearest point of ``truth_xy`` on the floor
    plane; it is matched when that is within ``CONTACT_MATCH_M``. Against the
    true contact line (:func:`true_contacts`) an unmatched contact marks no
    obstacle foot the camera sees (a phantom, or a foot hidden in the image);
    against the footprint boundaries (:func:`ipt_nav.sim.world.outline` in base_link),
    no obstacle at all.

    Args:
        contacts: the pipeline's contact points.
        truth_xy: (K, 2) true contact points in base_link [m].
    Returns:
        The errors over the contacts with a finite range; NaN and ``matched``
        False where ``truth_xy`` is empty.
    """
    ok = np.isfinite(contacts.range_m)
    xy = contacts.xy_base[ok]
    truth_xy = np.asarray(truth_xy, np.float64).reshape(-1, 2)
    if not len(truth_xy):
        truth_xy = np.full((1, 2), np.nan)          # nothing to match: all unmatched
    gap2 = ((xy[:, None, :] - truth_xy[None, :, :]) ** 2).sum(axis=2)     # (M, K) [m^2]
    nearest = gap2.argmin(axis=1) if len(xy) else np.zeros(0, np.int64)
    true_rng, true_bearing = range_bearing(truth_xy[nearest])
    with np.errstate(invalid='ignore'):
        matched = gap2[np.arange(len(xy)), nearest] <= CONTACT_MATCH_M ** 2
    return ContactErrors(contacts.range_m[ok] - true_rng,
                         wrap_angle(contacts.bearing_rad[ok] - true_bearing), true_rng,
                         matched, contacts.in_roi[ok], contacts.triangulated[ok],
                         contacts.floor_end[ok])


def feature_truth(labels: np.ndarray, uv: np.ndarray, margin_px: int = 0) -> np.ndarray:
    """Ground-truth label at each feature's pixel.

    Args:
        labels: (H, W) uint8 label image (0 unknown, 1 floor, 2 obstacle).
        uv: (N, 2) feature pixels [px].
        margin_px: pixels with both floor and obstacle within this Chebyshev
            distance count as unknown (a feature at an occluding edge may
            track either side) [px]; any margin from ``max(H, W) - 1`` up
            reaches the whole image and gives the same labels.
    Returns:
        (N,) uint8 labels at the rounded, clipped pixels.
    """
    h, w = labels.shape
    margin_px = min(margin_px, max(h, w))      # beyond that the kernel only costs memory
    if margin_px > 0:
        kernel = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8)
        near_floor = cv2.dilate((labels == TRUTH_FLOOR).astype(np.uint8), kernel)
        near_obstacle = cv2.dilate((labels == TRUTH_OBSTACLE).astype(np.uint8), kernel)
        labels = np.where((near_floor & near_obstacle) > 0, TRUTH_UNKNOWN, labels)
    uv = np.rint(np.asarray(uv, np.float64).reshape(-1, 2)).astype(np.int64)
    return labels[np.clip(uv[:, 1], 0, h - 1), np.clip(uv[:, 0], 0, w - 1)]


def depth_to_array(msg) -> np.ndarray:
    """Decode a 32FC1 sensor_msgs/Image-like depth message into (H, W) float32 [m].

    Raises:
        BagError: another encoding, or data too short for the size.
    """
    if str(msg.encoding) != '32FC1':
        raise BagError(f'depth image encoding {msg.encoding!r} is not 32FC1')
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    data = np.frombuffer(memoryview(msg.data).cast('B'), np.uint8)
    if step < 4 * w or len(data) < step * h:
        raise BagError(f'{w}x{h} 32FC1 depth image: step {step}, {len(data)} bytes')
    dtype = np.dtype('>f4' if msg.is_bigendian else '<f4')
    return np.ndarray((h, w), dtype, data, strides=(step, 4)).astype(np.float32)


def labels_to_array(msg) -> np.ndarray:
    """Decode a mono8/8UC1 label image into (H, W) uint8 (0 unknown, 1 floor, 2 obstacle).

    Raises:
        BagError: another encoding, or another value.
        ValueError: data too short for the size (:func:`image_to_array`).
    """
    if str(msg.encoding) not in LABEL_ENCODINGS:
        raise BagError(f'label image encoding {msg.encoding!r} is not '
                       f"{' or '.join(LABEL_ENCODINGS)}")
    labels = image_to_array(msg)
    bad = labels > TRUTH_OBSTACLE
    if bad.any():
        values = np.unique(labels[bad])
        found = ', '.join(str(v) for v in values[:LISTED_VALUES])
        if len(values) > LISTED_VALUES:
            found += f' and {len(values) - LISTED_VALUES} other values'
        raise BagError(f'{np.count_nonzero(bad)} label pixels hold {found}, expected only '
                       '0 (unknown), 1 (floor) or 2 (obstacle)')
    return labels


def bag_world(reader: BagReader) -> Optional[worlds.World]:
    """Return the simulator world a bag was recorded in (metadata ``custom_data``), or None.

    Raises:
        BagError: the stored world is not a valid world.
    """
    text = reader.custom_data.get(worlds.BAG_KEY)
    if text is None:
        return None
    if not isinstance(text, str):
        raise BagError(f'bag {reader.path} custom_data {worlds.BAG_KEY} is not a YAML text '
                       f'but a {type(text).__name__}')
    try:
        return worlds.from_yaml(text, f'bag {reader.path} custom_data {worlds.BAG_KEY}')
    except worlds.WorldError as exc:
        raise BagError(str(exc)) from None


def _until(reader: BagReader, topic: str, until_ns: Optional[int]) -> Iterator[BagMessage]:
    """Yield the messages of ``topic`` logged up to ``until_ns`` [ns] (None: all)."""
    for item in reader.messages([topic]):
        if until_ns is not None and item.log_time_ns > until_ns:
            return
        yield item


def read_poses(reader: BagReader, topic: str, until_ns: Optional[int] = None) -> OdometryBuffer:
    """Every pose of a nav_msgs/Odometry ``topic`` (up to log time ``until_ns`` [ns]).

    To interpolate at image stamps.

    Raises:
        BagError: the topic is missing or is not nav_msgs/Odometry.
    """
    reader.require_topic(topic, ODOMETRY_TYPE)
    poses = OdometryBuffer(history_s=math.inf)
    for item in _until(reader, topic, until_ns):
        poses.add(*odometry_to_pose(item.msg))
    return poses


def read_images(reader: BagReader, topic: str, decode,
                until_ns: Optional[int] = None) -> Dict[int, np.ndarray]:
    """Return ``{stamp_ns: (H, W) array}`` of ``topic``'s images, decoded by ``decode``.

    Every image, or those logged up to ``until_ns`` [ns].

    Raises:
        BagError: the topic is missing or is not sensor_msgs/Image, or an image
            cannot be decoded (message naming the topic and stamp).
    """
    reader.require_topic(topic, IMAGE_TYPE)
    out = {}
    for item in _until(reader, topic, until_ns):
        try:
            out[item.stamp_ns] = decode(item.msg)
        except (BagError, ValueError) as exc:
            raise BagError(f'{topic} at stamp {item.stamp_ns} ns: {exc}') from None
    return out


def score_bag(bag: str, cfg: Config, topics: Topics = Topics(), labels_topic: str = LABELS_TOPIC,
              max_frames: Optional[int] = None, margin_px: int = 0,
              depth_topic: Optional[str] = DEPTH_TOPIC,
              pose_topic: Optional[str] = POSE_TOPIC,
              world: Optional[worlds.World] = None, stats: Optional[FrameStats] = None):
    """Run the pipeline over one bag and score every processed pair.

    ``margin_px`` is passed to :func:`feature_truth`. Contact points are
    scored (:func:`contact_errors`) against the true contact line when the bag
    has ``depth_topic``, and against the obstacle footprints of the world the
    bag holds (:func:`bag_world`; ``world`` for a bag that holds none) when
    ``pose_topic`` has a true pose within ``cfg.odom_tolerance_s`` of the image
    (None for either topic: not scored against that truth). The turn in place
    after a stop is disabled (``blocked_turn_rad_s = 0``): the recorded robot
    does not obey the pipeline, and every pair must be scored. ``stats``, when
    given, receives the counts of :func:`ipt_nav.replay.bag_frames` (for
    :func:`unscored_reasons`).

    Returns:
        ``(pairs, frames, stage_ms)``: the :class:`ScoredPair` list, the
        per-bag counts of ``eval.json['frames']`` and ``{stage: [ms, ...]}``.
    Raises:
        BagError: unreadable bag, missing or mistyped topic, a label or depth
            image that cannot be decoded, a label or depth image of another size
            than its camera image.
    """
    stats = FrameStats() if stats is None else stats
    statuses = collections.Counter()
    stage_ms = collections.defaultdict(list)
    pairs: List[ScoredPair] = []
    processed = without_labels = unknown = 0
    pipe = Pipeline(cfg.replace(blocked_turn_rad_s=0.0))
    with BagReader(bag) as reader:
        until_ns = read_bound_ns(reader, topics.image, cfg, max_frames) \
            if topics.image in reader.topics else None
        labels = read_images(reader, labels_topic, labels_to_array, until_ns)
        depths = read_images(reader, depth_topic, depth_to_array, until_ns) \
            if depth_topic in reader.topics else {}
        outline = true_poses = None
        if pose_topic in reader.topics:
            world = bag_world(reader) or world
            if world is not None:
                outline = worlds.outline(world)
                true_poses = read_poses(reader, pose_topic, until_ns)
        for frame, intrinsics in bag_frames(reader, topics, cfg, stats, max_frames):
            pipe.set_intrinsics(intrinsics)
            res = pipe.process(frame)
            statuses[res.status] += 1
            for stage, ms in res.timings_ms.items():
                stage_ms[stage].append(ms)
            if not res.processed:
                continue
            processed += 1
            truth_image = labels.get(res.stamp_ns)
            if truth_image is None:
                without_labels += 1
                continue
            if truth_image.shape != frame.image.shape[:2]:
                (h, w), (img_h, img_w) = truth_image.shape, frame.image.shape[:2]
                raise BagError(f'{labels_topic} at stamp {res.stamp_ns} ns: {w}x{h} label '
                               f'image, expected the camera image size {img_w}x{img_h}')
            feats = res.features
            truth = feature_truth(truth_image, feats.uv, margin_px)
            known = truth != TRUTH_UNKNOWN
            unknown += int(np.count_nonzero(~known))
            contacts = {}
            depth = depths.get(res.stamp_ns)
            if depth is not None and depth.shape != truth_image.shape:
                (h, w), (img_h, img_w) = depth.shape, truth_image.shape
                raise BagError(f'{depth_topic} at stamp {res.stamp_ns} ns: {w}x{h} depth '
                               f'image, expected the camera image size {img_w}x{img_h}')
            if res.contacts is not None and depth is not None:
                contacts['contacts'] = contact_errors(res.contacts, true_contacts(
                    pipe.camera(depth.shape[1], depth.shape[0]), truth_image, depth))
            pose = None if true_poses is None else \
                true_poses.pose_at(res.stamp_ns, cfg.odom_tolerance_s)
            if res.contacts is not None and pose is not None:
                contacts['contacts_footprints'] = contact_errors(
                    res.contacts, world_to_base(outline, pose))
            pairs.append(ScoredPair(str(bag), res.stamp_ns, res.prev_stamp_ns, res.baseline_m,
                                    res.n_matches, feats.score_mm[known],
                                    feats.zone[known], truth[known] == TRUTH_OBSTACLE,
                                    feats.label[known],
                                    feats.uv[known, 1] / truth_image.shape[0], contacts))
    frames = dict(images_read=stats.images_read, frames_to_pipeline=stats.frames_yielded,
                  pairs_processed=processed, pairs_scored=len(pairs),
                  pairs_without_labels=without_labels,
                  features_scored=int(sum(len(p.truth) for p in pairs)),
                  features_unknown=unknown, depth=bool(depths), world=true_poses is not None,
                  statuses=dict(statuses))
    return pairs, frames, stage_ms


def unscored_reasons(frames: Dict[str, Dict], stats: Dict[str, FrameStats], topics: Topics,
                     cfg: Config) -> str:
    """One line saying why no feature was scored, per bag of :func:`score_bag`'s ``frames``.

    Per bag: why no image reached the pipeline (:func:`ipt_nav.replay.no_frame_reason`
    from its ``stats``), else its pairs processed and those without labels.
    """
    return '; '.join(
        f'{b}: {no_frame_reason(stats[b], topics, cfg)}' if not f['frames_to_pipeline'] else
        f"{b}: {f['pairs_processed']} pairs, {f['pairs_without_labels']} without labels"
        for b, f in frames.items())


def pooled(pairs: Sequence[ScoredPair],
           keys: Sequence[str] = ('score_mm', 'zone', 'truth', 'label')) -> Tuple[np.ndarray, ...]:
    """Concatenate the pairs' arrays named by ``keys`` (default: score_mm, zone, truth, label)."""
    empty = dict(score_mm=np.zeros(0), zone=np.zeros(0, np.int8), truth=np.zeros(0, bool),
                 label=np.zeros(0, np.int8), row_frac=np.zeros(0))
    if not pairs:
        return tuple(empty[k] for k in keys)
    return tuple(np.concatenate([getattr(p, k) for p in pairs]) for k in keys)


def single_beta_config(cfg: Config, single_beta_mm: float) -> Config:
    """``cfg`` with ``single_beta_mm`` as the beta of every zone (ConfigError if out of range)."""
    return cfg.replace(beta_zone0_mm=single_beta_mm, beta_zone1_mm=single_beta_mm,
                       beta_zone2_mm=single_beta_mm)


def variant_labels(d: np.ndarray, zone: np.ndarray, cfg: Config,
                   single_beta_mm: Optional[float]) -> Dict[str, np.ndarray]:
    """Labels of the ``single``, ``zoned`` and ``refined`` variants (module docstring).

    Args:
        d: (N,) scores [mm]; zone: (N,) zones; cfg: betas and refinement band.
        single_beta_mm: beta of the ``single`` variant [mm]; None leaves it out.
    """
    labels = {'zoned': classify(d, zone, cfg, refine=False),
              'refined': classify(d, zone, cfg, refine=True)}
    if single_beta_mm is not None:
        labels['single'] = classify(d, zone, single_beta_config(cfg, single_beta_mm),
                                    refine=False)
    return labels


def summarize(d, zone, truth, label, cfg: Config,
              single_beta_mm: Optional[float]) -> Tuple[Dict, Dict, Dict[str, metrics.Roc]]:
    """Return the :func:`metrics.summary`, Table 1 row and ROC curves of one feature set.

    ``label`` (the pipeline's labels, or None to leave the ``pipeline``
    variant out) is scored next to the variants of :func:`variant_labels`. Without
    ``single_beta_mm`` the row's FallOut and Recall are the zone betas' unrefined.
    """
    labels = variant_labels(d, zone, cfg, single_beta_mm)
    if label is not None:
        labels['pipeline'] = label
    s, curves = metrics.summary(metrics.roc_scores(d, zone), zone, truth, labels)
    return s, metrics.table1_row(s['all'], 'single' if 'single' in labels else 'zoned'), curves


def histograms(d, zone, truth, label) -> Dict:
    """Fig. 9: per zone 0-2, counts of TP and FP over D (``label`` of one variant)."""
    edges = np.arange(0.0, HIST_TOP_MM + HIST_BIN_MM, HIST_BIN_MM)
    out = {}
    for z in (0, 1, 2):
        sel = (zone == z) & (label == metrics.OBSTACLE) & np.isfinite(d)
        clipped = np.minimum(d, edges[-1] - 1e-9)
        out[f'zone{z}'] = dict(
            bin_edges_mm=edges.tolist(),
            tp=np.histogram(clipped[sel & truth], edges)[0].tolist(),
            fp=np.histogram(clipped[sel & ~truth], edges)[0].tolist())
    return out


def contact_summary(pairs: Sequence[ScoredPair], truth: str = 'contacts') -> Optional[Dict]:
    """Pooled contact-point errors against ``truth``.

    ``truth`` is a key of :data:`CONTACT_TRUTHS` (eval.json's key too). None where no pair
    has that truth or no contact.
    """
    scored = [p.contacts[truth] for p in pairs if truth in p.contacts]
    if not scored:
        return None
    rng, bearing, true_rng, matched, roi, tri, end = (np.concatenate(f) for f in zip(*scored))
    if not len(rng):
        return None
    out = {}
    for name, part in (('all', np.ones(len(rng), bool)), ('roi', roi),
                       ('roi_traced', roi & ~tri & ~end), ('roi_triangulated', roi & tri),
                       ('roi_floor_end', roi & end)):
        sel = part & matched
        e = rng[sel]
        out[name] = dict(n=int(part.sum()), n_unmatched=int((part & ~matched).sum()),
                         range_abs_err_m=metrics.median_p90(np.abs(e)),
                         range_bias_m=float(np.median(e)) if len(e) else None,
                         range_rel_err=metrics.median_p90(
                             np.abs(e) / np.maximum(true_rng[sel], 1e-6)),
                         bearing_abs_err_deg=metrics.median_p90(
                             np.degrees(np.abs(bearing[sel]))))
    return out


def evaluate(bags: Sequence[str], cfg: Config, out_dir: Optional[str] = None,
             single_beta_mm: Optional[float] = None, topics: Topics = Topics(),
             labels_topic: str = LABELS_TOPIC, max_frames: Optional[int] = None,
             params_files: Sequence[str] = (), margin_px: int = 0,
             world: Optional[worlds.World] = None) -> Dict:
    """Score ``bags`` and, with ``out_dir``, write eval.json, tables and plots.

    ``world``, when given, is the simulator world of the bags that hold none (the
    others use their own): the truth of ``contacts_footprints``.

    Returns:
        The eval.json dictionary.
    Raises:
        BagError: a bag cannot be read; EvalError: no feature could be scored;
        ConfigError: ``single_beta_mm`` out of the betas' range (before any bag is read).
    """
    single = cfg.beta_zone0_mm if single_beta_mm is None else float(single_beta_mm)
    single_beta_config(cfg, single)     # out of range: ConfigError before any bag is scored
    all_pairs: List[ScoredPair] = []
    frames, per_bag, stats = {}, {}, {}
    stage_ms = collections.defaultdict(list)
    for bag in bags:
        stats[str(bag)] = FrameStats()
        pairs, frames[str(bag)], ms = score_bag(bag, cfg, topics, labels_topic, max_frames,
                                                margin_px, world=world, stats=stats[str(bag)])
        for k, v in ms.items():
            stage_ms[k] += v
        if pairs:
            s, row, _ = summarize(*pooled(pairs), cfg, single)
            per_bag[str(bag)] = dict(summary=s, table=row)
        all_pairs += pairs
    d, zone, truth, label = pooled(all_pairs)
    if not len(d):
        raise EvalError('no feature could be scored: '
                        + unscored_reasons(frames, stats, topics, cfg))
    overall, table, curves = summarize(d, zone, truth, label, cfg, single)
    pair_rows = []
    for p in all_pairs:
        s, row, pair_curves = summarize(p.score_mm, p.zone, p.truth, p.label, cfg, single)
        pair_rows.append(dict(bag=p.bag, stamp_ns=p.stamp_ns, prev_stamp_ns=p.prev_stamp_ns,
                              baseline_m=p.baseline_m, n_matches=p.n_matches, summary=s,
                              table=row, roc=pair_curves['all'].to_dict()))
    aucs = [r['table']['AUC'] for r in pair_rows if r['table']['AUC'] is not None]
    rocs = {k: curves[k] for k in ('all', 'zone0', 'zone1', 'zone2')}
    zoned = variant_labels(d, zone, cfg, single)['zoned']
    result = dict(
        bags=[str(b) for b in bags], params_files=list(params_files),
        classifier=dict({k: getattr(cfg, k) for k in CLASSIFIER_KEYS}, single_beta_mm=single),
        margin_px=margin_px,
        frames=frames, overall=overall, overall_table=table,
        mean_pair_auc=statistics.fmean(aucs) if aucs else None, per_bag=per_bag,
        pairs=pair_rows, roc={k: r.to_dict() for k, r in rocs.items()},
        histograms=histograms(d, zone, truth, zoned),
        **{key: contact_summary(all_pairs, key) for key in CONTACT_TRUTHS},
        timings_ms={k: statistics.median(v) for k, v in stage_ms.items()})
    if out_dir is not None:
        write_outputs(result, rocs, cfg, out_dir)
    return result


def bag_labels(bags: Sequence[str]) -> Dict[str, str]:
    """Return ``{bag: row label}``: the shortest end of each path that no other path shares.

    A path no end tells apart (``a`` next to ``a/``) is its own label.
    """
    parts = {str(b): Path(b).parts for b in bags}
    labels = {}
    for b, p in parts.items():
        others = [q for c, q in parts.items() if c != b]
        k = next((k for k in range(1, len(p) + 1) if all(q[-k:] != p[-k:] for q in others)),
                 None)
        labels[b] = b if k is None else str(Path(*p[-k:]))
    return labels


def bag_tables(result: Dict) -> str:
    """Table 1 per bag and overall, as text.

    Of all features, then of those below the horizon (zones 0-2: above it every feature is an
    obstacle by the horizon rule, so those always count as found).
    """
    labels = bag_labels(result['bags'])
    text = []
    for part, title in (('all', ''), ('below_horizon', 'below the horizon (zones 0-2):\n')):
        rows = {labels[b]: metrics.table1_row(v['summary'][part])
                for b, v in result['per_bag'].items()}
        rows['all'] = metrics.table1_row(result['overall'][part])
        text.append(title + metrics.format_table(rows))
    return '\n'.join(text)


def write_outputs(result: Dict, rocs: Dict, cfg: Config, out_dir: str) -> None:
    """Write eval.json, table.txt, pairs.txt and the PNG plots into ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / 'eval.json', 'w', encoding='utf-8') as f:
        json.dump(result, f, indent=1, allow_nan=False)
        f.write('\n')
    (out / 'table.txt').write_text(bag_tables(result) + '\n', encoding='utf-8')
    labels = bag_labels(result['bags'])
    pair_table = {f"{labels[r['bag']]}@{r['stamp_ns']}": r['table'] for r in result['pairs']}
    (out / 'pairs.txt').write_text(metrics.format_table(pair_table) + '\n', encoding='utf-8')
    plot_roc(rocs, result['overall'], out / 'roc.png')
    plot_pair_rocs(result['pairs'], out / 'roc_pairs.png')
    plot_histograms(result['histograms'], cfg, out / 'histograms.png')


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_roc(rocs: Dict[str, metrics.Roc], overall: Dict, path) -> None:
    """Pooled ROC curves (all, zones 0-2) with the three operating points."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for name, r in rocs.items():
        if np.isfinite(r.auc):
            ax.plot(r.fpr, r.tpr, lw=2 if name == 'all' else 1,
                    label=f'{name} AUC={r.auc:.4f} ({r.n_pos}+/{r.n_neg}-)')
    for variant, marker in zip(VARIANTS, 'osD*'):
        c = overall['all'][variant]
        if c['fallout'] is not None and c['recall'] is not None:
            ax.plot(c['fallout'], c['recall'], marker, ms=7, mfc='none', label=variant)
    ax.plot([0, 1], [0, 1], 'k:', lw=0.5)
    ax.set(xlabel='fall-out', ylabel='recall', xlim=(0, 1), ylim=(0, 1.01),
           title='ROC over beta (pooled)')
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc='lower right')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_pair_rocs(pairs: Sequence[Dict], path) -> None:
    """One ROC curve per scored pair (eval.json ``pairs``), like Fig. 8 (3), (6), (9), (12)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(5.5, 5))
    for p in pairs:
        if p['roc']['auc'] is not None:
            ax.plot(p['roc']['fpr'], p['roc']['tpr'], lw=0.6, alpha=0.6)
    ax.set(xlabel='fall-out', ylabel='recall', xlim=(0, 1), ylim=(0, 1.01),
           title=f'ROC per pair ({len(pairs)} pairs)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def histogram_panel(ax, zone: str, h: Dict, cfg: Config) -> None:
    """One zone's panel of :func:`plot_histograms` on matplotlib axes ``ax``.

    A zone without positives says so, on a 0-1 count axis.
    """
    edges = np.asarray(h['bin_edges_mm'])
    width = np.diff(edges)
    ax.bar(edges[:-1], h['tp'], width, align='edge', color='tab:blue', alpha=0.6, label='TP')
    ax.bar(edges[:-1], h['fp'], width, align='edge', color='tab:red', alpha=0.6, label='FP')
    if zone == 'zone1':
        ax.axvspan(cfg.refine_low_mm, cfg.refine_high_mm, color='0.85', zorder=0,
                   label='refinement band')
    if not np.any(h['tp']) and not np.any(h['fp']):
        ax.set_ylim(0.0, 1.0)
        ax.text(0.5, 0.5, 'no positives in this zone', transform=ax.transAxes,
                ha='center', va='center', color='0.4')
    ax.set(xlabel=f'D [mm] (last bin: >= {edges[-2]:g})', ylabel='features',
           title=f'{zone}: positives at the zone betas')
    ax.legend(fontsize=8)


def plot_histograms(hist: Dict, cfg: Config, path) -> None:
    """Fig. 9: D of true and false positives in zones 0-2, with the band in zone 1."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(hist), figsize=(5.5 * len(hist), 4))
    for ax, (zone, h) in zip(np.atleast_1d(axes), hist.items()):
        histogram_panel(ax, zone, h, cfg)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


@dataclass(frozen=True)
class Training:
    """Outcome of :func:`train`.

    Attributes:
        overlay: parameter name -> trained value.
        optima: zone -> :class:`metrics.Optimum` (or None when kept).
        notes: one line per zone whose beta was kept, and why.
        split_costs: ``zone1_top_frac`` -> cost of the refined labels, for
            every split tried (empty when the split was not trained).
    """

    overlay: Dict[str, float]
    optima: Dict[int, Optional[metrics.Optimum]]
    notes: Tuple[str, ...]
    split_costs: Dict[float, float] = field(default_factory=dict)


SPLIT_STEP = 0.02
MIN_PER_CLASS = 5         # fewer obstacle or floor features in a zone: its beta is not trained


def split_candidates(row_frac: np.ndarray, zone: np.ndarray, cfg: Config) -> np.ndarray:
    """Return the ``zone1_top_frac`` values :func:`train` tries for the zone split.

    Every SPLIT_STEP from the highest feature row below the horizon down to
    ``zone0_top_frac`` (exclusive); ``row_frac`` and ``zone`` as in :func:`train`.
    """
    below = row_frac[zone != 3]
    top = np.floor(below.min() / SPLIT_STEP) * SPLIT_STEP if len(below) else 0.0
    return np.round(np.arange(top, cfg.zone0_top_frac, SPLIT_STEP), 4)


def train(d, zone, truth, cfg: Config, delta: float = 0.5, zones: Sequence[int] = (1, 2),
          percentile: float = 95.0, band_method: str = 'percentile', balanced: bool = False,
          row_frac: Optional[np.ndarray] = None, split_fracs: Sequence[float] = ()) -> Training:
    """Train per-zone betas (eq. 18), the zone-1 refinement band (Section 6.2), the zone split.

    With ``balanced`` the cost weighs error rates instead of counts,
    FP / N_floor + delta * FN / N_obstacle per zone: eq. 18 with delta scaled
    by the zone's floor-to-obstacle ratio, so a zone where floor features
    outnumber obstacles (zone 1, five to one) does not favour fall-out over
    recall by that ratio. A zone with fewer than MIN_PER_CLASS obstacle
    or floor features keeps its configured beta. The band starts at the
    zone-1 beta (trained or kept); its upper end is, with ``band_method``
    'percentile', the ``percentile`` of the zone-1 false positives' D
    (:func:`metrics.refinement_band`, the paper's reading of Fig. 9), or with
    'cost' the end that minimises the false positives left above it plus
    ``delta`` (scaled alike) times the true obstacles inside it
    (:func:`metrics.cost_band_high`), capped by the same percentile.

    The split (not in the paper, whose zones come from Fig. 6): for each
    ``zone1_top_frac`` in ``split_fracs`` the features are re-zoned from
    ``row_frac`` and trained as above; the split whose refined labels cost
    least on the training features is kept, the cost being FP + w * FN over
    all of them (unclassified features count for nothing, as in Table 1's
    refined columns) with w = delta, or delta * N_floor / N_obstacle with
    ``balanced``.

    Args:
        d, zone, truth: pooled features (see :class:`ScoredPair`).
        cfg: the configuration trained from.
        delta: weight of a false negative (eq. 18).
        zones: zones whose beta is trained.
        percentile: upper end of the band (:func:`metrics.refinement_band`).
        band_method: 'percentile' or 'cost'.
        balanced: weigh rates, not counts.
        row_frac: (N,) feature rows over the image height, needed with ``split_fracs``.
        split_fracs: ``zone1_top_frac`` values to try (:func:`split_candidates`).
    """
    if not len(split_fracs):
        return _train_zones(d, zone, truth, cfg, delta, zones, percentile, band_method,
                            balanced)
    if row_frac is None:
        raise ValueError('training the zone split needs the features\' row_frac')
    n_pos = int(np.sum(truth))
    weight = delta * (len(truth) - n_pos) / max(n_pos, 1) if balanced else delta
    costs, best = {}, None
    for frac in split_fracs:
        split = cfg.replace(zone1_top_frac=float(frac))
        rezoned = classifier.zones(row_frac, zone == 3, 1, split)
        trained = _train_zones(d, rezoned, truth, split, delta, zones, percentile,
                               band_method, balanced)
        counts = metrics.confusion(
            classify(d, rezoned, split.replace(**trained.overlay), refine=True), truth)
        costs[float(frac)] = counts.fp + weight * counts.fn
        if best is None or costs[float(frac)] < costs[best[0]]:
            best = (float(frac), trained)
    frac, trained = best
    return Training({**trained.overlay, 'zone1_top_frac': frac}, trained.optima,
                    trained.notes, costs)


def _train_zones(d, zone, truth, cfg: Config, delta: float, zones: Sequence[int],
                 percentile: float, band_method: str, balanced: bool) -> Training:
    """:func:`train` with the configured zones."""
    score = metrics.roc_scores(d, zone)
    overlay, optima, notes = {}, {}, []
    n_pos = np.bincount(zone[truth], minlength=4)
    n_neg = np.bincount(zone[~truth], minlength=4)
    weight = delta * n_neg / np.maximum(n_pos, 1) if balanced else np.full(4, delta)
    for z in zones:
        sel = zone == z
        key = f'beta_zone{z}_mm'
        if min(n_pos[z], n_neg[z]) < MIN_PER_CLASS:
            optima[z] = None
            notes.append(f'zone {z}: {n_pos[z]} obstacle and {n_neg[z]} floor features, '
                         f'fewer than {MIN_PER_CLASS}: {key} kept at {getattr(cfg, key):g}')
            continue
        optima[z] = metrics.optimum_beta(score[sel], truth[sel], weight[z])
        # The middle of an optimal interval open to a huge floor D can exceed the range.
        high = SCHEMA[key].metadata['high']
        overlay[key] = min(optima[z].beta_mm, high)
    beta1 = overlay.get('beta_zone1_mm', cfg.beta_zone1_mm)
    fp1 = (zone == 1) & ~truth & (score > beta1)
    low, high = metrics.refinement_band(score[fp1], beta1, percentile)
    if band_method == 'cost':
        z1 = zone == 1
        high = min(high, metrics.cost_band_high(score[z1], truth[z1], beta1, weight[1]))
    elif band_method != 'percentile':
        raise ValueError(f"band_method {band_method!r} is neither 'percentile' nor 'cost'")
    overlay.update(refine_low_mm=low, refine_high_mm=high)
    return Training(overlay, optima, tuple(notes))


def overlay_yaml(overlay: Dict[str, float], comment: str) -> str:
    """Return a ROS 2 parameter file (``/**: ros__parameters:``) of ``overlay``."""
    lines = [f'# {line}' for line in comment.splitlines()]
    lines += ['/**:', '  ros__parameters:']
    # Exact values (shortest round trip, never an exponent YAML 1.1 reads as text): a beta
    # may sit exactly on a feature's score.
    lines += [f'    {k}: {np.format_float_positional(float(v), unique=True, trim="0")}'
              for k, v in overlay.items()]
    return '\n'.join(lines) + '\n'


TRAINED_ON = 'bags: '       # the overlay's second comment line: the training bags


def _train_header(path) -> Optional[List[str]]:
    """Return the first two lines of an overlay ``ipt_nav train`` wrote, None for another file.

    Raises:
        OSError: the file cannot be read.
    """
    with open(path, encoding='utf-8', errors='replace') as stream:
        head = [stream.readline() for _ in range(2)]
    return head if head[0].startswith(f'# {TRAIN_COMMAND} ') else None


def trained_bags(params_path: str) -> List[str]:
    """Return the bags an overlay of ``ipt_nav train`` was trained on ([] for another file).

    As its header comment gives them, separated by spaces.
    """
    try:
        head = _train_header(params_path)
    except OSError:
        return []
    if head is None or not head[1].startswith(f'# {TRAINED_ON}'):
        return []
    return head[1][len(f'# {TRAINED_ON}'):].split()


def _same_path(a: str, b: str) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.normpath(a) == os.path.normpath(b)


def scored_on_training(params_paths: Sequence[str], bags: Sequence[str]) -> List[str]:
    """Return a warning for each overlay trained on one of ``bags``: not a test of it."""
    warnings = []
    for path in params_paths:
        both = [bag for bag in bags if any(_same_path(bag, t) for t in trained_bags(path))]
        if both:
            warnings.append(f'{path} was trained on {", ".join(both)}, scored here too: the '
                            'figures for those bags are not a test (score on other bags)')
    return warnings


def overlay_out(text: str) -> str:
    """Parse train's ``--out`` for argparse: a new file, or one that ``ipt_nav train`` wrote.

    Another existing file (``config/ipt_nav.yaml``, say) is not overwritten: the first
    line of train's overlays is ``# ipt_nav train ...`` (:func:`run_train`).
    """
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f'{text}: is a directory')
    if not os.path.lexists(path):
        out_dir(str(path.parent))
        return text
    try:
        head = _train_header(path)
    except OSError as exc:
        raise argparse.ArgumentTypeError(f'{text}: {exc.strerror}') from None
    if head is None:
        raise argparse.ArgumentTypeError(f'{text}: exists and was not written by '
                                         f'{TRAIN_COMMAND}; not overwritten')
    return text


BETA_KEYS = ('beta_zone0_mm', 'beta_zone1_mm', 'beta_zone2_mm')
BETA_ZONES = (0, 1, 2)
# --single-beta [mm]: a beta every zone's parameter accepts.
SINGLE_BETA_RANGE_MM = (max(SCHEMA[k].metadata['low'] for k in BETA_KEYS),
                        min(SCHEMA[k].metadata['high'] for k in BETA_KEYS))


def zone_list(text: str) -> Tuple[int, ...]:
    """Parse ``--zones`` for argparse: comma-separated zones among those with a beta (0-2)."""
    try:
        zones = tuple(int(z) for z in text.split(','))
    except ValueError:
        zones = ()
    if not zones or not set(zones) <= set(BETA_ZONES):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated zones among {', '.join(map(str, BETA_ZONES))} (the "
            f'zones with a beta), got {text!r}')
    return zones


def _common_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='bag directories with /ground_truth/labels')
    add_params_argument(parser, ' of config/ipt_nav.yaml')
    parser.add_argument('--image-topic', default=Topics.image)
    parser.add_argument('--camera-info-topic', metavar='T',
                        help='an error if missing (default: camera_info beside the image '
                        'topic, if the bag has it)')
    parser.add_argument('--odom-topic', default=Topics.odom)
    parser.add_argument('--labels-topic', default=LABELS_TOPIC)
    parser.add_argument('--max-frames', type=positive_int, metavar='N', help='images per bag')
    parser.add_argument('--margin-px', type=in_range(int, (0, MAX_MARGIN_PX), ' px'), default=0,
                        metavar='PX',
                        help='features within PX of both floor and obstacle pixels are not '
                        f'scored, 0 to {MAX_MARGIN_PX} (default 0: the label at the pixel)')


def add_parser(subparsers) -> None:
    """Register ``ipt_nav eval`` and ``ipt_nav train``."""
    p = subparsers.add_parser('eval', help='score the classifier on bags with ground truth '
                              '(ROC, AUC, recall, fall-out, Table 1)')
    _common_args(p)
    p.add_argument('--single-beta', type=in_range(float, SINGLE_BETA_RANGE_MM, ' mm'),
                   metavar='MM',
                   help='beta of the single-beta columns (default: beta_zone0_mm)')
    p.add_argument('--out', metavar='DIR', type=out_dir, default=os.path.join('out', 'eval'),
                   help='output directory (default: %(default)s)')
    p.add_argument('--world', metavar='W',
                   help='simulator world of the bags (bundled name or world YAML), for bags '
                   'that do not hold theirs: contacts are scored against its footprints')
    p.add_argument('--modes', metavar='M,M',
                   help=f"classifier modes to compare side by side ({','.join(CLASSIFIER_MODES)}"
                   '), each into OUT/<mode>/ (default: the configured mode only)')
    p.set_defaults(func=run_eval)
    p = subparsers.add_parser('train', help='train per-zone betas and the refinement band '
                              '(Section 6.2) into a parameter overlay')
    _common_args(p)
    p.add_argument('--delta', type=non_negative_float, default=0.5,
                   help='false-negative weight of FP + delta * FN (default 0.5)')
    p.add_argument('--zones', type=zone_list, default='1,2',
                   help='zones whose beta is trained, comma-separated among 0, 1 and 2 '
                   '(default 1,2)')
    p.add_argument('--band-percentile', type=in_range(float, (0.0, 100.0), ' %'), default=95.0,
                   help='upper end of the refinement band: this percentile of the zone-1 '
                   'false positives\' D (default 95)')
    p.add_argument('--band-method', choices=('percentile', 'cost'), default='percentile',
                   help='percentile: the band covers the zone-1 false positives up to '
                   '--band-percentile; cost: its end also minimises FP above it + delta * '
                   'obstacles inside it (default percentile)')
    p.add_argument('--balanced', action='store_true',
                   help='weigh error rates instead of counts: FP / N_floor + delta * FN / '
                   'N_obstacle per zone (default: eq. 18, FP + delta * FN)')
    p.add_argument('--zone-split', action='store_true',
                   help='also train zone1_top_frac, the boundary between zones 2 and 1, '
                   f'over rows every {SPLIT_STEP:g} of the height (default: keep it)')
    p.add_argument('--out', metavar='YAML', type=overlay_out, required=True,
                   help='parameter overlay to write (a file that exists only if train wrote it)')
    p.set_defaults(func=run_train)


def _setup(args) -> Tuple[Config, Topics, List[str]]:
    # What each path opens: a bag directory and its storage file are one bag.
    opened = [storage_path(Path(b)).resolve() for b in args.bags]
    seen = collections.Counter(opened)
    twice = next((b for b, o in zip(args.bags, opened) if seen[o] > 1), None)
    if twice is not None:
        raise EvalError(f'bag {twice} is given twice')
    cfg, files = load_config(args.params)
    return cfg, Topics.from_args(args), files


def run_eval(args) -> int:
    """Run ``ipt_nav eval``; return the exit code (2 on bad input)."""
    results = {}
    try:
        cfg, topics, files = _setup(args)
        for warning in scored_on_training(args.params, args.bags):
            print(f'ipt_nav eval: warning: {warning}', file=sys.stderr)
        world = worlds.load(args.world) if args.world else None
        modes = args.modes.split(',') if args.modes else [cfg.classifier_mode]
        # Every mode is checked (ConfigError) before the first evaluation.
        configs = {mode: cfg.replace(classifier_mode=mode) for mode in modes}
        for mode, mode_cfg in configs.items():
            out = os.path.join(args.out, mode) if args.modes else args.out
            results[mode] = evaluate(args.bags, mode_cfg, out, args.single_beta, topics,
                                     args.labels_topic, args.max_frames, files, args.margin_px,
                                     world)
    except (BagError, ConfigError, EvalError, OSError, worlds.WorldError) as exc:
        print_error('ipt_nav eval', exc)
        return 2
    if world is not None and all(r['contacts_footprints'] is None for r in results.values()):
        print(f'ipt_nav eval: warning: --world {args.world} given, but no bag has true poses '
              f'({POSE_TOPIC}): no contact errors against its footprints', file=sys.stderr)
    for mode, result in results.items():
        print(f"classifier_mode {mode}:")
        _print_result(result)
    if len(results) > 1:
        print('modes side by side (all features; R/FO/FP/N of the pipeline\'s own labels):')
        print(_mode_lines(results))
    print(f'results in {args.out}/ (eval.json, table.txt, pairs.txt, roc.png, '
          'roc_pairs.png, histograms.png' + (' per mode)' if args.modes else ')'))
    return 0


def _print_result(result: Dict) -> None:
    print(bag_tables(result))
    n_auc = sum(p['table']['AUC'] is not None for p in result['pairs'])
    print(f"mean AUC over {n_auc} of {len(result['pairs'])} pairs (those with obstacle and "
          f"floor features): {result['mean_pair_auc']:.4f}" if n_auc else 'no pair AUC defined')
    print(_zone_lines(result['overall']))
    for key, what in CONTACT_TRUTHS.items():
        c = result[key]
        for part in ('roi_traced', 'roi_triangulated', 'roi_floor_end'):
            r = None if c is None else c[part]
            if r is None or not r['n']:
                continue
            head = (f"contact points in the ROI, {part[4:].replace('_', ' ')}: {r['n']}, "
                    f"{r['n_unmatched']} farther than {100 * CONTACT_MATCH_M:.0f} cm from {what}")
            if r['range_bias_m'] is None:
                print(head)
                continue
            print(f"{head}; the others: range error median "
                  f"{100 * r['range_abs_err_m']['median']:.1f} cm (p90 "
                  f"{100 * r['range_abs_err_m']['p90']:.1f} cm, bias "
                  f"{100 * r['range_bias_m']:+.1f} cm), bearing error median "
                  f"{r['bearing_abs_err_deg']['median']:.2f} deg (p90 "
                  f"{r['bearing_abs_err_deg']['p90']:.2f} deg)")


def _mode_lines(results: Dict[str, Dict]) -> str:
    cols = ('N', 'AUC', 'Recall', 'FallOut', 'FP/N', 'Recall_ref', 'FallOut_ref')
    lines = [f"{'mode':<10}" + ''.join(f'{c:>12}' for c in cols)]
    for mode, result in results.items():
        part = result['overall']['all']
        own = part['pipeline']
        values = (part['n'], part['auc'], own['recall'], own['fallout'], own['fp_per_n'],
                  part['refined']['recall'], part['refined']['fallout'])
        lines.append(f'{mode:<10}' + ''.join(
            f"{'-':>12}" if v is None else f'{v:>12d}' if isinstance(v, int) else f'{v:>12.4f}'
            for v in values))
    return '\n'.join(lines)


def _zone_lines(overall: Dict) -> str:
    lines = [f"{'zone':<6}{'N':>7}{'obst':>7}{'AUC':>8}" + ''.join(
        f'{v + " R":>11}{v + " FO":>11}' for v in VARIANTS)]
    for part in ('zone0', 'zone1', 'zone2', 'zone3'):
        s = overall[part]
        cells = [f"{part:<6}{s['n']:>7}{s['n_obstacle']:>7}",
                 f"{s['auc']:>8.4f}" if s['auc'] is not None else f"{'-':>8}"]
        for v in VARIANTS:
            for k in ('recall', 'fallout'):
                x = s[v][k]
                cells.append(f'{x:>11.4f}' if x is not None else f"{'-':>11}")
        lines.append(''.join(cells))
    return '\n'.join(lines)


def _train_options(args) -> str:
    """Return the options of a ``train`` command line, for the overlay's header."""
    options = [f'--params {p}' for p in args.params] + [
        f'--delta {args.delta:g}', f"--zones {','.join(map(str, args.zones))}",
        f'--band-percentile {args.band_percentile:g}', f'--band-method {args.band_method}']
    options += [flag for flag, on in (('--balanced', args.balanced),
                                      ('--zone-split', args.zone_split)) if on]
    options.append(f'--margin-px {args.margin_px}')
    if args.max_frames is not None:
        options.append(f'--max-frames {args.max_frames}')
    for flag, value, default in (('--image-topic', args.image_topic, Topics.image),
                                 ('--camera-info-topic', args.camera_info_topic, None),
                                 ('--odom-topic', args.odom_topic, Topics.odom),
                                 ('--labels-topic', args.labels_topic, LABELS_TOPIC)):
        if value != default:
            options.append(f'{flag} {value}')
    return ' '.join(options)


def run_train(args) -> int:
    """Run ``ipt_nav train``; return the exit code (2 on bad input)."""
    try:
        cfg, topics, files = _setup(args)
        pairs, frames, stats = [], {}, {}
        for bag in args.bags:
            stats[bag] = FrameStats()
            # Training needs no contact scores: no depth, no true poses.
            bag_pairs, frames[bag], _ = score_bag(
                bag, cfg, topics, args.labels_topic, args.max_frames, args.margin_px,
                depth_topic=None, pose_topic=None, stats=stats[bag])
            pairs += bag_pairs
        d, zone, truth, row_frac = pooled(pairs, ('score_mm', 'zone', 'truth', 'row_frac'))
        if not len(d):
            raise EvalError('no feature could be scored in the training bags: '
                            + unscored_reasons(frames, stats, topics, cfg))
        fracs = split_candidates(row_frac, zone, cfg) if args.zone_split else ()
        trained = train(d, zone, truth, cfg, args.delta, args.zones, args.band_percentile,
                        band_method=args.band_method, balanced=args.balanced,
                        row_frac=row_frac, split_fracs=fracs)
        new_cfg = cfg.replace(**trained.overlay)
        comment = (f'{TRAIN_COMMAND} {_train_options(args)}\n'
                   f"{TRAINED_ON}{' '.join(str(b) for b in args.bags)}\n"
                   f'{len(pairs)} pairs, {len(d)} features ({int(truth.sum())} obstacle)')
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(overlay_yaml(trained.overlay, comment), encoding='utf-8')
    except (BagError, ConfigError, EvalError, OSError, ValueError) as exc:
        print_error('ipt_nav train', exc)
        return 2
    for note in trained.notes:
        print(f'ipt_nav train: warning: {note}', file=sys.stderr)
    for z, opt in trained.optima.items():
        if opt is not None:
            # Enough digits that a narrow optimal interval does not print as an empty one.
            print(f'zone {z}: beta {opt.beta_mm:.2f} mm (optimal for [{opt.low_mm:.6g}, '
                  f'{opt.high_mm:.6g}) mm), FP {opt.fp}, FN {opt.fn}, cost {opt.cost:g}')
    if trained.split_costs:
        frac = trained.overlay['zone1_top_frac']
        print(f'zone 1 starts at {frac:.2f} of the height (configured {cfg.zone1_top_frac:.2f}): '
              f'refined cost {trained.split_costs[frac]:g} (' + ', '.join(
                  f'{f:.2f}: {c:g}' for f, c in trained.split_costs.items()) + ')')
    print(f"refinement band {trained.overlay['refine_low_mm']:.2f}-"
          f"{trained.overlay['refine_high_mm']:.2f} mm")
    # Train sets the per-zone betas, not the single one: FallOut and Recall are the
    # per-zone betas' without refinement here (eval's table has the single beta's).
    rows = {name: summarize(d, z, truth, None, c, None)[1]
            for name, z, c in (('before', zone, cfg),
                               ('after', classifier.zones(row_frac, zone == 3, 1, new_cfg),
                                new_cfg))}
    print('on the training bags; FP/N, FallOut, Recall: zone betas, unrefined '
          '(score other bags with ipt_nav eval --params):')
    print(metrics.format_table(rows))
    print(f'wrote {args.out}')
    return 0
