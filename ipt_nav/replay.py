"""``ipt_nav replay``: run the pipeline offline over a rosbag2 bag and write its results.

The bag holds camera images (sensor_msgs/Image or CompressedImage), optional
CameraInfo and nav_msgs/Odometry. Each image gets the odometry pose
interpolated at its stamp out of the samples the node would have had by then
(by log time) and goes through the same :class:`Pipeline` the node uses;
odometry breaks where the node's would (:class:`OdometryEpochs`).
Outputs in the output directory:

- ``features.csv``: one row per matched feature of the newer frame of every
  processed pair (``stamp_ns,u,v,zone,discrepancy_mm,label,prev_stamp_ns,
  u_prev,v_prev,score_mm,travel_m``); pixels in that image, discrepancy and
  travel empty where undefined; ``score_mm`` is what was compared with beta (D
  itself in the paper's classifier mode, or summed along the feature's chain of
  matches over ``travel_m`` of camera travel with ``track_max_baseline_m``; the
  signed discrepancy in 'signed' mode).
- ``steering.csv``: one row per frame that reached the pipeline (:data:`STEERING_COLUMNS`:
  the command and its reason, feature and contact counts, the keypoints of the
  frame, the pair's matches kept by the epipolar filter and their share of the
  candidates, the odometry yaw correction [rad], the baseline [m] and the time).
- ``debug/frame_<stamp_ns>.png``: annotated frames (every K-th processed pair;
  ``frame_<stamp_ns>_<pair number>.png`` for a stamp met again, in a looped bag).
- ``summary.json``: counts, timings and the configuration used.
"""

import argparse
import bisect
import collections
import csv
import itertools
import json
import math
import os
import posixpath
import statistics
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Counter, Dict, Iterator, List, Optional, TextIO, Tuple

import numpy as np

from ipt_nav import draw
from ipt_nav.bag import (CAMERA_INFO_TYPE, COMPRESSED_IMAGE_TYPE, IMAGE_TYPE, ODOMETRY_TYPE,
                         BagError, BagReader)
from ipt_nav.camera import CameraSpec, Intrinsics, IntrinsicsMismatch, UnusableCameraInfo
from ipt_nav.config import Config, ConfigError
from ipt_nav.messages import (NS_PER_S, UncalibratedCamera, compressed_image_to_array,
                              camera_info_to_intrinsics, image_to_array, odometry_to_pose)
from ipt_nav.geometry import Pose2D
from ipt_nav.odometry import BreakCheck, OdometryBuffer, Settled
from ipt_nav.params import (add_params_argument, load_config, natural_int, out_dir,
                            positive_int)
from ipt_nav.pipeline import LABEL_NAMES, Frame, FrameResult, Pipeline
from ipt_nav.progress import ProgressLine, print_error

PROG = 'ipt_nav replay'
DEFAULT_OUT = os.path.join('out', 'replay')

FEATURE_COLUMNS = ('stamp_ns', 'u', 'v', 'zone', 'discrepancy_mm', 'label', 'prev_stamp_ns',
                   'u_prev', 'v_prev', 'score_mm', 'travel_m')
STEERING_COLUMNS = ('stamp_ns', 'status', 'steer_angle_rad', 'linear_m_s', 'angular_rad_s',
                    'stop', 'n_features', 'n_obstacle', 'n_ground', 'n_unclassified',
                    'n_contacts', 'n_contacts_roi', 'n_keypoints', 'n_matches', 'inlier_ratio',
                    'yaw_correction_rad', 'baseline_m', 'process_ms', 'reason')

_DECODERS = {IMAGE_TYPE: image_to_array, COMPRESSED_IMAGE_TYPE: compressed_image_to_array}
# label -> name, indexed by label + 1 (labels are -1, 0, 1).
_LABEL_TEXT = np.array([LABEL_NAMES[k] for k in (-1, 0, 1)])


class ReplayError(Exception):
    """The bag has nothing the pipeline can use; the message is one line."""


# Ground truth of labelled recordings: written by ``ipt_nav sim record``, read by ``ipt_nav eval``.
LABELS_TOPIC = '/ground_truth/labels'
DEPTH_TOPIC = '/ground_truth/depth'
POSE_TOPIC = '/ground_truth/pose'


@dataclass(frozen=True)
class Topics:
    """Topic names read from the bag.

    A bag without ``camera_info`` is fine (the lens parameters apply) unless
    ``camera_info_given``: the user named it.
    """

    image: str = '/camera/image_raw'
    camera_info: str = '/camera/camera_info'
    odom: str = '/odom'
    camera_info_given: bool = False

    @classmethod
    def from_args(cls, args: argparse.Namespace) -> 'Topics':
        """Take ``--image-topic``, ``--camera-info-topic`` (None: not given), ``--odom-topic``.

        Not given, the CameraInfo topic is the image topic's sibling ``camera_info``, as
        image_transport pairs them (``/robot1/camera/image_raw``: ``/robot1/camera/camera_info``);
        of a compressed transport topic, its base topic's (``/camera/image_raw/compressed``:
        ``/camera/camera_info``).
        """
        given = args.camera_info_topic is not None
        base = args.image_topic         # of a transport topic (<base>/compressed), its base
        if posixpath.basename(base) == 'compressed':
            base = posixpath.dirname(base)
        sibling = posixpath.join(posixpath.dirname(base) or '/', 'camera_info')
        return cls(args.image_topic, args.camera_info_topic if given else sibling,
                   args.odom_topic, given)


@dataclass
class FrameStats:
    """What happened to the images read by :func:`bag_frames`."""

    images_read: int = 0
    frames_yielded: int = 0
    skipped_no_odometry: int = 0
    bad_images: Counter[str] = field(default_factory=collections.Counter)
    odometry_messages: int = 0
    odometry_non_finite: int = 0
    odometry_breaks: Counter[str] = field(default_factory=collections.Counter)  # by kind
    odometry_dropped: int = 0       # stray samples (:class:`BreakCheck`), or unsettled at the end
    odometry_span_ns: Optional[Tuple[int, int]] = None
    image_span_ns: Optional[Tuple[int, int]] = None
    camera_info_messages: int = 0
    camera_info_errors: Counter[str] = field(default_factory=collections.Counter)
    camera_info_uncalibrated: int = 0
    intrinsics: Optional[Intrinsics] = None      # in force at the last frame yielded


def _extend(span: Optional[Tuple[int, int]], stamp_ns: int) -> Tuple[int, int]:
    return (stamp_ns, stamp_ns) if span is None else (min(span[0], stamp_ns),
                                                      max(span[1], stamp_ns))


class Calibration:
    """Intrinsics from CameraInfo over time, kept only where they change.

    As in the node, an entry of None is an uncalibrated camera's CameraInfo (K[0] = 0): the
    lens parameters apply from its stamp on; an :class:`UnusableCameraInfo` stops the frames
    from its stamp on (``bad_camera_info``), until a usable one.
    """

    def __init__(self):
        self._stamps: List[int] = []
        self._intrinsics: List[CameraSpec] = []

    def add(self, stamp_ns: int, intrinsics: CameraSpec) -> None:
        """Record the calibration stamped ``stamp_ns``, in any order of stamps.

        It is dropped when the one it follows in stamp order is the same.
        """
        at = bisect.bisect_right(self._stamps, int(stamp_ns))
        before = self._intrinsics[at - 1] if at else None
        both = isinstance(intrinsics, Intrinsics) and isinstance(before, Intrinsics)
        same = intrinsics.same_as(before) if both else intrinsics == before
        if at == 0 or not same:
            self._stamps.insert(at, int(stamp_ns))
            self._intrinsics.insert(at, intrinsics)

    def at(self, stamp_ns: int) -> CameraSpec:
        """Return the latest calibration at or before ``stamp_ns``, else the first one.

        None when no CameraInfo came, or the one in force is uncalibrated (the lens
        parameters). Images before the first CameraInfo (a driver publishes it just after
        the image) get the first calibration.
        """
        if not self._intrinsics:
            return None
        return self._intrinsics[max(bisect.bisect_right(self._stamps, int(stamp_ns)) - 1, 0)]


class OdometryEpochs:
    """The bag's odometry split where its history breaks, and known as the node knew it.

    A break (a clock reset or a pose jump, :func:`odometry_break`) that the next
    sample confirms (:class:`BreakCheck`) starts a new epoch; stray samples and
    non-finite ones are dropped. Each image takes its pose from the epoch current
    at its log time, out of the samples the node would have had then
    (:meth:`pose_at`).

    Args:
        history_s: odometry kept behind the newest sample known, as the node's
            ``odom_history_s`` [s].
    """

    def __init__(self, history_s: float = math.inf):
        self._history_s = history_s
        self._starts_ns: List[int] = []         # log time of each epoch's confirmation
        self._arrivals: List[List[Tuple[int, Settled]]] = []    # per epoch, (log_ns, samples)
        self._history = OdometryBuffer(history_s)   # the newest epoch's, for its breaks
        self._breaks = BreakCheck()
        self._known: Optional[Tuple[int, int, OdometryBuffer]] = None   # epoch, fed, buffer
        self._known_ns = -1                     # log time up to which samples are known

    def __len__(self) -> int:
        """Return the number of samples kept."""
        return len(self._stamps_ns())

    def _stamps_ns(self) -> List[int]:
        return [ns for epoch in self._arrivals for _, settled in epoch
                for ns, _ in settled.samples]

    @property
    def holding(self) -> bool:
        """True while the last sample added waits for a next one to settle it."""
        return self._breaks.holding

    def add(self, log_ns: int, stamp_ns: int, pose: Pose2D, tolerance_s: float) -> Settled:
        """Add a sample logged at ``log_ns`` (in log-time order); return what became of it."""
        settled = self._breaks.settle(self._history, stamp_ns, pose, tolerance_s)
        if settled.broke is not None or not self._arrivals:
            self._starts_ns.append(int(log_ns))
            self._arrivals.append([])
            self._history = OdometryBuffer(self._history_s)
        settled.add_to(self._history)
        if settled.samples:
            self._arrivals[-1].append((int(log_ns), settled))
        return settled

    def pose_at(self, log_ns: int, stamp_ns: int,
                tolerance_s: float) -> Tuple[int, Optional[Pose2D]]:
        """Return the epoch of an image logged at ``log_ns`` and its pose at ``stamp_ns``.

        Call in log-time order. As the node: the samples logged up to the image
        (or known since: processing goes in order), and while the newest is older
        than ``stamp_ns`` those logged within ``tolerance_s`` after that, until one
        is at or after ``stamp_ns``; at most ``history_s`` of them. The pose is in
        that epoch; None without odometry within ``tolerance_s`` of the stamp.
        """
        epoch = max(bisect.bisect_right(self._starts_ns, int(log_ns)) - 1, 0)
        if self._known is None or self._known[0] != epoch:
            self._known = (epoch, 0, OdometryBuffer(self._history_s))
        _, fed, buffer = self._known
        arrivals = self._arrivals[epoch] if epoch < len(self._arrivals) else []
        self._known_ns = max(self._known_ns, int(log_ns))     # processing starts
        wait_ns = self._known_ns + int(round(tolerance_s * NS_PER_S))
        while fed < len(arrivals):
            arrived_ns, settled = arrivals[fed]
            behind = len(buffer) and buffer.latest_stamp_ns < stamp_ns
            if arrived_ns > self._known_ns and not (behind and arrived_ns <= wait_ns):
                break
            settled.add_to(buffer)
            self._known_ns = max(self._known_ns, arrived_ns)
            fed += 1
        self._known = (epoch, fed, buffer)
        return epoch, buffer.pose_at(stamp_ns, tolerance_s)

    def span_ns(self) -> Tuple[int, int]:
        """Oldest and newest odometry stamp [ns] over all epochs."""
        stamps = self._stamps_ns()
        return min(stamps), max(stamps)


def read_bound_ns(reader: BagReader, topic: str, cfg: Config,
                  max_images: Optional[int]) -> Optional[int]:
    """Log time [ns] past which the first ``max_images`` images of ``topic`` need nothing.

    The ``max_images``-th image's log time and ``cfg.odom_tolerance_s`` beyond, the longest
    an image waits for odometry; None (read it all) for None or a topic with fewer images.
    Only log times are read, no message is deserialised.
    """
    if max_images is None:
        return None
    # islice takes at most sys.maxsize: no bag holds more images.
    skip = min(max_images, sys.maxsize) - 1
    last = next(itertools.islice(reader.log_times_ns([topic]), skip, None), None)
    return None if last is None else last + int(round(cfg.odom_tolerance_s * NS_PER_S))


def load_odometry(reader: BagReader, topics: Topics, cfg: Config, stats: FrameStats,
                  until_ns: Optional[int] = None) -> Tuple[OdometryEpochs, Calibration]:
    """Read the odometry and (if used) the CameraInfo of the bag, up to ``until_ns``.

    ``until_ns`` is a log time [ns] (None: all the bag; :func:`read_bound_ns`); reading goes
    on past it until a pose came and, where a CameraInfo topic with messages is read, a
    CameraInfo.

    Odometry is split into :class:`OdometryEpochs` (breaks are counted in
    ``stats.odometry_breaks``, stray samples in ``stats.odometry_dropped``,
    non-finite ones in ``stats.odometry_non_finite``). CameraInfo is read when
    ``cfg.use_camera_info`` and the topic exists; an uncalibrated camera's (zero K) selects
    the lens parameters from its stamp on (``stats.camera_info_uncalibrated``), an unusable
    one stops the frames from its stamp on (:class:`Calibration`; counted in
    ``stats.camera_info_errors``).

    Raises:
        BagError: the odometry topic is missing, has another type or holds no
            usable message; the CameraInfo topic has another type, or is
            missing though ``topics.camera_info_given`` (the bag's CameraInfo
            topics are listed).
    """
    reader.require_topic(topics.odom, ODOMETRY_TYPE)
    wanted = [topics.odom]
    if cfg.use_camera_info and topics.camera_info_given \
            and topics.camera_info not in reader.topics:
        present = [f'{t} ({reader.message_counts[t]} msgs)' for t in sorted(reader.topics)
                   if reader.topics[t] == CAMERA_INFO_TYPE]
        raise BagError(f'topic {topics.camera_info} is not in bag {reader.path}; CameraInfo '
                       f"topics present: {', '.join(present) or 'none'}")
    if cfg.use_camera_info and topics.camera_info in reader.topics:
        reader.require_topic(topics.camera_info, CAMERA_INFO_TYPE)
        wanted.append(topics.camera_info)
    odometry = OdometryEpochs(cfg.odom_history_s)
    calibration = Calibration()
    awaits_info = len(wanted) > 1 and reader.message_counts[topics.camera_info] > 0
    posed = truncated = False
    for item in reader.messages(wanted):
        if until_ns is not None and item.log_time_ns > until_ns and posed and \
                (stats.camera_info_messages or not awaits_info):
            truncated = True
            break
        if item.topic == topics.odom:
            _, x, y, yaw = odometry_to_pose(item.msg)
            stats.odometry_messages += 1
            if not all(math.isfinite(v) for v in (x, y, yaw)):
                stats.odometry_non_finite += 1
                continue
            settled = odometry.add(item.log_time_ns, item.stamp_ns, (x, y, yaw),
                                   cfg.odom_tolerance_s)
            if settled.broke is not None:
                stats.odometry_breaks[settled.broke[0]] += 1
            stats.odometry_dropped += settled.dropped is not None
            posed = posed or bool(settled.samples)
            continue
        stats.camera_info_messages += 1
        try:
            calibration.add(item.stamp_ns, camera_info_to_intrinsics(item.msg))
        except UncalibratedCamera:          # the lens parameters, from here on
            calibration.add(item.stamp_ns, None)
            stats.camera_info_uncalibrated += 1
        except ValueError as exc:           # the frames stop, from here on
            calibration.add(item.stamp_ns,
                            UnusableCameraInfo(f'unusable CameraInfo on {item.topic}: {exc}'))
            stats.camera_info_errors[str(exc)] += 1
    if not truncated:
        stats.odometry_dropped += odometry.holding     # the last sample, unsettled at the end
    if not len(odometry):
        raise BagError(f'topic {topics.odom} holds no odometry message with a finite pose')
    stats.odometry_span_ns = odometry.span_ns()
    return odometry, calibration


def bag_frames(reader: BagReader, topics: Topics, cfg: Config, stats: FrameStats,
               max_images: Optional[int] = None) -> Iterator[Tuple[Frame, CameraSpec]]:
    """Return an iterator over the decodable images of the bag with their poses.

    The topics are checked and odometry (and CameraInfo) is read by
    :func:`load_odometry` before this returns, so a bad bag fails here: all of
    it, or with ``max_images`` as far as those images need (:func:`read_bound_ns`). The
    pose of each image is interpolated at its stamp
    (:meth:`OdometryEpochs.pose_at` with ``cfg.odom_tolerance_s``: the odometry
    the node would have had, ``cfg.odom_history_s`` of it). Images
    without odometry that close, and images that cannot be decoded, are
    counted in ``stats`` and skipped.

    Yields:
        ``(frame, intrinsics)`` in recording order: intrinsics of the latest
        CameraInfo at or before the image (see :meth:`Calibration.at`), None
        (then the lens parameters apply) or an :class:`UnusableCameraInfo` (the
        frame stops). The same object is yielded until the calibration changes,
        so it can go straight to :meth:`Pipeline.set_intrinsics`.
    Raises:
        BagError: a missing or mistyped topic, or a damaged file (also while
            iterating).
    """
    image_type = reader.topics.get(topics.image)
    if image_type not in _DECODERS:
        reader.require_topic(topics.image)
        raise BagError(f'topic {topics.image} has type {image_type}, expected '
                       f'{IMAGE_TYPE} or {COMPRESSED_IMAGE_TYPE}')
    odometry, calibration = load_odometry(
        reader, topics, cfg, stats, read_bound_ns(reader, topics.image, cfg, max_images))
    return _frames(reader, topics, _DECODERS[image_type], odometry, calibration, cfg, stats,
                   max_images)


def _frames(reader, topics, decode, odometry, calibration, cfg, stats, max_images):
    """Yield the frames of :func:`bag_frames` (its generator).

    Intrinsics that do not scale to an image's size are refused as an unusable CameraInfo
    (counted in ``stats.camera_info_errors`` once per CameraInfo and image size).
    """
    checked = {}        # (id of the intrinsics, image shape) -> them, or their refusal
    for item in reader.messages([topics.image]):
        if max_images is not None and stats.images_read >= max_images:
            return
        stats.images_read += 1
        stats.image_span_ns = _extend(stats.image_span_ns, item.stamp_ns)
        epoch, pose = odometry.pose_at(item.log_time_ns, item.stamp_ns, cfg.odom_tolerance_s)
        if pose is None:
            stats.skipped_no_odometry += 1
            continue
        try:
            image = decode(item.msg)
        except ValueError as exc:
            stats.bad_images[str(exc)] += 1
            continue
        stats.frames_yielded += 1
        camera = calibration.at(item.stamp_ns)
        if isinstance(camera, Intrinsics):
            key = id(camera), image.shape[:2]
            if key not in checked:
                checked[key] = camera
                try:
                    camera.scaled_to(image.shape[1], image.shape[0])
                except IntrinsicsMismatch as exc:
                    stats.camera_info_errors[str(exc)] += 1
                    checked[key] = UnusableCameraInfo(
                        f'unusable CameraInfo on {topics.camera_info}: {exc}')
            camera = checked[key]
        if not isinstance(camera, UnusableCameraInfo):   # the pipeline keeps the last one
            stats.intrinsics = camera
        yield Frame(image, item.stamp_ns, pose, epoch), camera


def _text_column(values: np.ndarray, fmt: str) -> np.ndarray:
    """Format a numeric column; non-finite values become empty strings."""
    values = np.asarray(values, dtype=np.float64)
    text = np.char.mod(fmt, values).astype(object)
    text[~np.isfinite(values)] = ''
    return text


def feature_rows(res: FrameResult) -> str:
    """Return the features.csv lines (newline-terminated) of one processed pair."""
    feats = res.features
    n = len(feats.uv)
    if n == 0:
        return ''
    columns = [
        np.full(n, str(res.stamp_ns), dtype=object),
        _text_column(feats.uv[:, 0], '%.3f'),
        _text_column(feats.uv[:, 1], '%.3f'),
        np.char.mod('%d', feats.zone).astype(object),
        _text_column(feats.discrepancy_mm, '%.3f'),
        _LABEL_TEXT[feats.label.astype(np.int64) + 1].astype(object),
        np.full(n, '' if res.prev_stamp_ns is None else str(res.prev_stamp_ns), dtype=object),
        _text_column(feats.uv_prev[:, 0], '%.3f'),
        _text_column(feats.uv_prev[:, 1], '%.3f'),
        _text_column(feats.score_mm, '%.3f'),
        _text_column(feats.travel_m, '%.4f'),
    ]
    lines = columns[0]
    for column in columns[1:]:
        lines = lines + ',' + column
    return '\n'.join(lines) + '\n'


def steering_row(res: FrameResult, process_ms: float) -> List[object]:
    """Return the steering.csv row of one frame (see :data:`STEERING_COLUMNS`)."""
    feats, contacts, steer = res.features, res.contacts, res.steering
    angle = '' if steer is None or steer.stop else f'{steer.angle_rad:.6f}'
    counts = [0, 0, 0, 0] if feats is None else [
        len(feats.label), feats.count(1), feats.count(0), feats.count(-1)]
    n_contacts = (0, 0) if contacts is None else (len(contacts.uv),
                                                  int(np.count_nonzero(contacts.in_roi)))
    cmd = res.command
    return [res.stamp_ns, res.status, angle, f'{cmd.linear_m_s:.6f}',
            f'{cmd.angular_rad_s:.6f}', int(cmd.stop), *counts, *n_contacts, res.n_keypoints,
            res.n_matches, f'{res.inlier_ratio:.4f}', f'{res.yaw_correction_rad:.6f}',
            f'{res.baseline_m:.6f}', f'{process_ms:.3f}', res.reason]


def _progress_text(images: int, total: int, pairs: int) -> str:
    return f'{PROG}: {images}/{total} images, {pairs} pairs processed'


def _ms_stats(values: List[float]) -> Dict[str, Optional[float]]:
    if not values:
        return {'mean': None, 'median': None, 'max': None}
    return {'mean': statistics.fmean(values), 'median': statistics.median(values),
            'max': max(values)}


def _intrinsics_dict(intr: Optional[Intrinsics]) -> Optional[Dict[str, object]]:
    if intr is None:
        return None
    return {'K': np.asarray(intr.K).tolist(), 'dist': np.asarray(intr.dist).tolist(),
            'width': intr.width, 'height': intr.height}


def no_frame_reason(stats: FrameStats, topics: Topics, cfg: Config) -> str:
    """One line explaining why no image of :func:`bag_frames` reached the pipeline.

    ``stats`` are the counts of a :func:`bag_frames` run that yielded no frame:
    every image read was either without odometry near its stamp or not
    decodable; when both happened, both are named (with the commonest decoding
    error).
    """
    if stats.images_read == 0:
        return f'topic {topics.image} holds no image'
    n_bad = sum(stats.bad_images.values())
    reason = stats.bad_images.most_common(1)[0][0] if n_bad else None
    if not stats.skipped_no_odometry:
        return f'none of the {stats.images_read} images could be decoded: {reason}'
    odo, img = stats.odometry_span_ns, stats.image_span_ns
    spans = (f'(odometry stamps {odo[0] * 1e-9:.3f}-{odo[1] * 1e-9:.3f} s, images '
             f'{img[0] * 1e-9:.3f}-{img[1] * 1e-9:.3f} s)')
    if not n_bad:
        return (f'no odometry within {cfg.odom_tolerance_s:g} s of any of the '
                f'{stats.images_read} images {spans}')
    return (f'{stats.skipped_no_odometry} of the {stats.images_read} images have no odometry '
            f'within {cfg.odom_tolerance_s:g} s {spans} and the other {n_bad} could not be '
            f'decoded: {reason}')


def keeps_debug(n: int, debug_every: int) -> bool:
    """Whether to keep the ``n``-th debug image (from 1): every ``debug_every``-th; 0: none.

    The rule of ``--debug-every`` for replay and the simulator runs alike.
    """
    return debug_every > 0 and (n - 1) % debug_every == 0


def _clear_debug_frames(debug_dir: Path) -> None:
    """Remove debug frames of an earlier run so the directory shows this run only."""
    for old in debug_dir.glob('frame_*.png'):
        old.unlink()


def replay(bag_path: str, cfg: Config, out_dir: str, topics: Topics = Topics(),
           max_frames: Optional[int] = None, debug_every: int = 1,
           progress: Optional[TextIO] = None, params_files: Tuple[str, ...] = ()) -> dict:
    """Replay a bag through the pipeline, write the outputs and return the summary.

    Args:
        bag_path: bag directory or storage file.
        cfg: configuration of the pipeline.
        out_dir: output directory (created; earlier outputs are replaced).
        topics: topic names.
        max_frames: stop after this many images (None: all).
        debug_every: write the debug image of every K-th processed pair (0: none).
        progress: stream for the progress line (None: silent).
        params_files: parameter files that made ``cfg`` (defaults first), for the summary.
    Returns:
        The dictionary written to ``summary.json``.
    Raises:
        BagError: the bag cannot be read (missing topic, wrong type, damage).
        ReplayError: no image reached the pipeline (after writing the outputs).
        OSError: the outputs cannot be written.
    """
    out = Path(out_dir)
    debug_dir = out / 'debug'
    stats = FrameStats()
    statuses: Counter[str] = collections.Counter()
    labels: Counter[str] = collections.Counter({name: 0 for name in LABEL_NAMES.values()})
    process_ms: List[float] = []
    stage_ms: Dict[str, List[float]] = collections.defaultdict(list)
    pairs = contacts = debug_written = 0
    pipe = Pipeline(cfg)
    with BagReader(bag_path) as reader:
        total = reader.message_counts.get(topics.image, 0)
        if max_frames is not None:
            total = min(total, max_frames)
        meter = ProgressLine(total, progress)
        frames = bag_frames(reader, topics, cfg, stats, max_frames)
        out.mkdir(parents=True, exist_ok=True)
        # Written last: without it, the CSVs are those of a run that failed part way.
        (out / 'summary.json').unlink(missing_ok=True)
        if debug_every > 0:
            debug_dir.mkdir(exist_ok=True)
        if debug_dir.is_dir():
            _clear_debug_frames(debug_dir)
        with open(out / 'features.csv', 'w', encoding='utf-8', newline='') as feat_file, \
                open(out / 'steering.csv', 'w', encoding='utf-8', newline='') as steer_file:
            feat_file.write(','.join(FEATURE_COLUMNS) + '\n')
            steer_csv = csv.writer(steer_file, lineterminator='\n')
            steer_csv.writerow(STEERING_COLUMNS)
            for frame, intrinsics in frames:
                pipe.set_intrinsics(intrinsics)
                t0 = time.perf_counter()
                res = pipe.process(frame)
                elapsed_ms = 1000.0 * (time.perf_counter() - t0)
                process_ms.append(elapsed_ms)
                for stage, ms in res.timings_ms.items():
                    stage_ms[stage].append(ms)
                statuses[res.status] += 1
                steer_csv.writerow(steering_row(res, elapsed_ms))
                if res.processed:
                    pairs += 1
                    feat_file.write(feature_rows(res))
                    labels.update({name: res.features.count(k)
                                   for k, name in LABEL_NAMES.items()})
                    contacts += 0 if res.contacts is None else len(res.contacts.uv)
                    if keeps_debug(pairs, debug_every):
                        path = debug_dir / f'frame_{res.stamp_ns}.png'
                        if path.exists():   # stamps repeat (a looped bag): keep both
                            path = debug_dir / f'frame_{res.stamp_ns}_{pairs}.png'
                        draw.write_image(path, draw.debug_image(res, frame.image))
                        debug_written += 1
                meter.update(stats.images_read, _progress_text(stats.images_read, total, pairs))
        meter.update(stats.images_read, _progress_text(stats.images_read, total, pairs),
                     final=True)
        bag_topics = {t: {'type': reader.topics[t], 'messages': reader.message_counts[t]}
                      for t in sorted(reader.topics)}
    summary = {
        'bag': str(bag_path),
        'topics_used': {'image': topics.image, 'camera_info': topics.camera_info,
                        'odom': topics.odom},
        'bag_topics': bag_topics,
        'params_files': list(params_files),
        'images_read': stats.images_read,
        'frames_to_pipeline': stats.frames_yielded,
        'pairs_processed': pairs,
        'skipped_no_odometry': stats.skipped_no_odometry,
        'bad_images': sum(stats.bad_images.values()),
        'bad_image_reasons': dict(stats.bad_images),
        'odometry_messages': stats.odometry_messages,
        'odometry_non_finite': stats.odometry_non_finite,
        'odometry_breaks': dict(stats.odometry_breaks),
        'odometry_dropped': stats.odometry_dropped,
        'camera_info_messages': stats.camera_info_messages,
        'camera_info_errors': dict(stats.camera_info_errors),
        'camera_info_uncalibrated': stats.camera_info_uncalibrated,
        'intrinsics_from_camera_info': _intrinsics_dict(stats.intrinsics),
        'statuses': dict(statuses),
        'labels': dict(labels),
        'contacts': contacts,
        'debug_images': debug_written,
        'process_ms': _ms_stats(process_ms),
        'stage_ms_mean': {k: statistics.fmean(v) for k, v in stage_ms.items()},
        'config': cfg.to_dict(),
    }
    if stats.frames_yielded == 0:
        summary['error'] = no_frame_reason(stats, topics, cfg)
    with open(out / 'summary.json', 'w', encoding='utf-8') as stream:
        json.dump(summary, stream, indent=2, allow_nan=False)
        stream.write('\n')
    if 'error' in summary:
        raise ReplayError(summary['error'])
    return summary


def _warnings(summary: dict, cfg: Config) -> List[str]:
    notes = []
    n = summary['images_read']
    if summary['skipped_no_odometry']:
        notes.append(f"{summary['skipped_no_odometry']} of {n} images skipped: no odometry "
                     f'within {cfg.odom_tolerance_s:g} s')
    for reason, count in summary['bad_image_reasons'].items():
        notes.append(f'{count} of {n} images skipped: {reason}')
    for reason, count in summary['camera_info_errors'].items():
        notes.append(f'{count} CameraInfo messages unusable ({reason}): the frames from their '
                     'stamps stop (bad_camera_info) until a usable one')
    if summary['camera_info_uncalibrated']:
        notes.append(f"{summary['camera_info_uncalibrated']} CameraInfo messages of an "
                     'uncalibrated camera (K[0] is 0): the lens parameters apply from their '
                     'stamps')
    if summary['odometry_non_finite']:
        notes.append(f"{summary['odometry_non_finite']} odometry messages ignored: non-finite "
                     'pose')
    for kind, count in summary['odometry_breaks'].items():
        notes.append(f'odometry history broken {count} times ({kind}): pairing started afresh')
    if summary['odometry_dropped']:
        notes.append(f"{summary['odometry_dropped']} stray odometry messages dropped: late, "
                     'or a pose jump the next message did not follow')
    return notes


def add_parser(subparsers) -> None:
    """Register the ``replay`` sub-command."""
    parser = subparsers.add_parser(
        'replay', help='run the pipeline over a rosbag2 bag and write CSV, PNG and JSON',
        description='Replay a rosbag2 bag (sqlite3 or mcap) through the IPT pipeline: each '
                    'image with the odometry pose interpolated at its stamp. Writes '
                    'features.csv, steering.csv, debug/frame_<stamp_ns>.png and summary.json.')
    parser.add_argument('bag', help='bag directory (or its .mcap/.db3 file)')
    add_params_argument(parser, ' of config/ipt_nav.yaml')
    parser.add_argument('--out', metavar='DIR', type=out_dir, default=DEFAULT_OUT,
                        help='output directory (default: %(default)s)')
    parser.add_argument('--image-topic', default=Topics.image,
                        help='sensor_msgs/Image or CompressedImage topic (default: %(default)s)')
    parser.add_argument('--camera-info-topic', metavar='T',
                        help='sensor_msgs/CameraInfo topic, an error if missing (default: '
                        'camera_info beside the image topic, if the bag has it)')
    parser.add_argument('--odom-topic', default=Topics.odom,
                        help='nav_msgs/Odometry topic (default: %(default)s)')
    parser.add_argument('--max-frames', type=positive_int, metavar='N',
                        help='stop after N images')
    parser.add_argument('--debug-every', type=natural_int, default=1, metavar='K',
                        help='write the debug image of every K-th processed pair; 0 for none '
                             '(default: %(default)s)')
    parser.add_argument('--quiet', action='store_true',
                        help='no progress line, warnings or final report')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ipt_nav replay``; return the exit code (2 on a bad bag or parameter file)."""
    stderr = None if args.quiet else sys.stderr
    try:
        cfg, files = load_config(args.params)
        topics = Topics.from_args(args)
        summary = replay(args.bag, cfg, args.out, topics, args.max_frames, args.debug_every,
                         stderr, tuple(files))
    except (BagError, ConfigError, ReplayError, OSError) as exc:
        print_error(PROG, exc)
        return 2
    if stderr is not None:
        for note in _warnings(summary, cfg):
            print(f'{PROG}: warning: {note}', file=stderr)
        print(f"{PROG}: {summary['images_read']} images, {summary['pairs_processed']} pairs "
              f"processed, results in {args.out}", file=stderr)
    return 0
