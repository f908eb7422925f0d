"""The five steps of the chapter over a stream of frames, one result record per frame.

A frame is kept as the reference until the camera has moved ``min_baseline_m``
from it; that frame pair is then processed: (1) features matched and
classified, (2) edge map and obstacle contours, (3) contact points in the ROI,
(4) polar histogram, (5) steering. The newer frame becomes the next reference.
The pipeline does no I/O and no logging; replay, evaluation and the node all
drive it the same way.
"""

import math
import time
from dataclasses import dataclass, field, replace
from typing import Dict, List, Optional, Tuple

import cv2
import numpy as np

from ipt_nav import classifier, config, edges, occupancy, steering
from ipt_nav.camera import (CameraModel, CameraSpec, Intrinsics, IntrinsicsMismatch,
                            UnusableCameraInfo, camera_model)
from ipt_nav.config import (STALL_TRAVEL_FACTOR, STATIC_MAX_TILT_RAD, STATIC_MAX_TURN_RAD,
                            STATIC_MIN_FEATURES, STATIC_MIN_FLOW_PX, STATIC_ONE_IN,
                            STATIC_PERCENTILE, Config)
from ipt_nav.features import FeatureExtractor, FrameFeatures, position_keys
from ipt_nav.geometry import (Pose2D, backproject_to_floor, base_to_world, camera_pose,
                              discrepancy_mm, floor_flow_ratio, floor_gradient_mm_per_px,
                              rays_to_floor, rotate_about, signed_discrepancy_mm, triangulate_rays,
                              world_to_base, wrap_angle, yaw_correction)
from ipt_nav.edges import Contours
from ipt_nav.occupancy import Contacts, Occupancy
from ipt_nav.steering import STOP, Command, Steering

LABEL_NAMES = classifier.LABEL_NAMES
MAX_KEYFRAMES = 16
# The newest contacts kept in memory at most (``contact_memory_s``): the default 10 s holds
# some 2k-6k, the allowed 600 s would grow the cost of every pair for ten minutes.
MAX_REMEMBERED = 20000
# BLIND ends when two frames of the standing robot match this many times min_matches: a
# static view matches itself (hundreds on the test scenes), noise does not (0-30).
BLIND_SELF_MATCHES = 4
# Odometry positions further out are taken as corrupt (float64 keeps 0.1 um there; UTM
# coordinates reach 1e7 m).
MAX_POSITION_M = 1e9

OK = 'ok'
BLOCKED = 'blocked'
FIRST_FRAME = 'first_frame'
ACCUMULATING = 'accumulating'
NO_PARALLAX = 'no_parallax'
TOO_FEW_FEATURES = 'too_few_features'
BAD_IMAGE = 'bad_image'
BAD_POSE = 'bad_pose'
BAD_CAMERA_INFO = 'bad_camera_info'
NO_VIEW = 'no_view'
LATE_FRAME = 'late_frame'
TURNING = 'turning'
STALLED = 'stalled'
UNPAIRED = 'unpaired'
BLIND = 'blind'
DUPLICATE = 'duplicate_frame'
TIME_BACK = 'time_back'      # :meth:`Pipeline.frame_order` only: never a frame's status


@dataclass(frozen=True)
class Frame:
    """One camera frame with the robot pose at its stamp.

    Attributes:
        image: (H, W) uint8 mono or (H, W, 3) uint8 BGR.
        stamp_ns: capture time [ns].
        pose: base_link pose (x [m], y [m], yaw [rad]) in the odometry frame.
        odometry_epoch: changes where the odometry history broke (a clock reset
            or a pose jump, :class:`ipt_nav.odometry.BreakCheck`): poses of
            other epochs do not compare, so pairing starts afresh and the
            remembered contacts are forgotten. A frame more than
            ``odom_tolerance_s`` older than the last resets the pipeline only
            with a new epoch (the clock went back for the odometry too).
    """

    image: np.ndarray
    stamp_ns: int
    pose: Pose2D
    odometry_epoch: int = 0


@dataclass(frozen=True)
class Features:
    """Matched features of a processed pair, in the newer frame.

    Attributes:
        uv, uv_prev: (N, 2) pixels in the newer and older frame [px].
        zone: (N,) int8 image zone 0..3.
        discrepancy_mm: (N,) D of eq. 4 [mm]; NaN above the horizon.
        score_mm: (N,) the value compared with beta [mm]: D in 'paper' mode (summed
            along the feature's chain with ``track_max_baseline_m``), the signed
            discrepancy in 'signed' and 'adaptive' modes.
        label: (N,) int8: 1 obstacle, 0 ground, -1 unclassified.
        travel_m: (N,) camera travel over which ``score_mm`` was summed along the
            feature's chain of matches (``track_max_baseline_m``) [m]: the pair's
            baseline where it was not; inf where D is undefined.
    """

    uv: np.ndarray
    uv_prev: np.ndarray
    zone: np.ndarray
    discrepancy_mm: np.ndarray
    score_mm: np.ndarray
    label: np.ndarray
    travel_m: np.ndarray

    def count(self, label: int) -> int:
        """Count the features with ``label``."""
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
    remembered_xy_base: Optional[np.ndarray] = None
    yaw_correction_rad: float = 0.0
    timings_ms: Dict[str, float] = field(default_factory=dict)

    @property
    def process_ms(self) -> float:
        """Total processing time of this frame [ms]."""
        return float(sum(self.timings_ms.values()))


@dataclass(frozen=True)
class Chains:
    """The chains of matches that end in a frame.

    They serve ``track_max_baseline_m`` and ``triangulated_confirm_m``.

    Attributes:
        keys: (K,) sorted int64 :func:`position_keys` of the features matched there.
        shift_mm: (K, 2) their floor-projection shifts summed along the chain,
            odometry frame [mm]; each pair's shift is that of eq. 4.
        travel_m: (K,) camera travel summed along the chain [m]; inf where a
            shift was undefined (the chain ends there).
        point_xy: (K, 2) floor point under the feature where it was triangulated
            there, odometry frame [m]; NaN elsewhere (``triangulated_confirm_m``).
    """

    keys: np.ndarray
    shift_mm: np.ndarray
    travel_m: np.ndarray
    point_xy: np.ndarray


NO_CHAINS = Chains(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)))


def _find(chains: Chains, uv: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Find the chain ending at each of (M, 2) float32 pixels.

    Returns its (M,) int index into ``chains`` and (M,) bool, whether there is one.
    """
    keys = position_keys(uv)
    if not len(chains.keys):
        return np.zeros(len(keys), np.int64), np.zeros(len(keys), bool)
    at = np.minimum(np.searchsorted(chains.keys, keys), len(chains.keys) - 1)
    return at, chains.keys.take(at) == keys


def extend_chains(old: Chains, uv_prev: np.ndarray, uv_cur: np.ndarray, shift_mm: np.ndarray,
                  travel_m: np.ndarray, limit_m: float) -> Tuple[np.ndarray, np.ndarray, Chains]:
    """Sum a pair's floor-projection shifts along the chains of matches.

    A match continues the chain of ``old`` (those ending in the pair's older
    frame) that ends at its older pixel, unless the chain would then span more
    than ``limit_m`` of camera travel; else its chain starts with this pair.
    Summed as vectors, the floor points' position noise cancels from pair to
    pair while an obstacle point's shift adds up.

    Args:
        uv_prev, uv_cur: (M, 2) matched pixels in the older and newer frame [px],
            float32 values (the frames' keypoints).
        shift_mm: (M, 2) this pair's floor-projection shifts, odometry frame [mm].
        travel_m: (M,) this pair's baseline [m], inf where its D is undefined.
    Returns:
        (M,) length of the summed shift [mm], (M,) travel it spans [m], and the
        chains that end in the newer frame.
    """
    at, found = _find(old, uv_prev)
    if found.any():
        chained = old.travel_m.take(at) + travel_m
        go_on = found & (chained <= limit_m)
        shift_mm = np.where(go_on[:, None], shift_mm + old.shift_mm.take(at, axis=0), shift_mm)
        travel_m = np.where(go_on, chained, travel_m)
    cur_keys = position_keys(uv_cur)
    order = cur_keys.argsort()
    return (np.hypot(shift_mm[:, 0], shift_mm[:, 1]), travel_m,
            Chains(cur_keys.take(order), shift_mm.take(order, axis=0), travel_m.take(order),
                   np.full((len(order), 2), np.nan)))


def confirm_points(old: Chains, new: Chains, uv_prev: np.ndarray, uv_cur: np.ndarray,
                   xy: np.ndarray, within_m: float) -> Tuple[np.ndarray, Chains]:
    """Which triangulated points the chain's point one pair earlier confirms.

    Args:
        old, new: the chains ending in the pair's older and newer frame.
        uv_prev, uv_cur: (K, 2) float32 pixels of the triangulated features [px].
        xy: (K, 2) the floor points under them, odometry frame [m].
        within_m: largest distance to the chain's earlier point [m].
    Returns:
        (K,) bool, confirmed; ``new`` holding the points.
    """
    at, found = _find(old, uv_prev)
    confirmed = found.copy()
    if found.any():
        near = old.point_xy.take(at, axis=0) - xy
        confirmed &= np.einsum('ij,ij->i', near, near) <= within_m ** 2
    at, found = _find(new, uv_cur)
    point_xy = new.point_xy.copy()
    point_xy[at[found]] = xy[found]
    return confirmed, replace(new, point_xy=point_xy)


@dataclass(frozen=True)
class _Keyframe:
    stamp_ns: int
    pose: Pose2D
    centre: np.ndarray          # (3,) optical centre in the odometry frame [m]
    features: FrameFeatures
    chains: Chains = NO_CHAINS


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
    """Frame-pair selection, the five steps, and what the robot does in between.

    Between pairs the last decision is held (before the first one the robot
    creeps straight ahead at ``startup_speed_m_s`` to gain parallax). When
    driving ahead gives no parallax ``stall_windows`` times in a row, or that many pairs in a
    row do not move with the odometry (``min_flow_fraction``; one such pair stops and turns as
    from an obstacle), the robot stops (``STALLED``) until a pair shows the camera moving or
    a new epoch starts; so does a turn
    in place that turns less than half its rate that many windows in a row. A gap in the
    frames (longer than ``max_pair_interval_s``) or a change of image size drops a decision
    to drive and starts the pairing afresh; the second restart of any kind before a pair is
    decided stops (``UNPAIRED``) until frames pair or a window of ``max_pair_interval_s``
    passes without a restart (:meth:`restart`). Too few matches
    after the turns of a whole turn around stop too (``BLIND``), until two frames of the
    standing robot match (``BLIND_SELF_MATCHES``) or a :meth:`restart`. A turn that
    stalls goes on once the stall clears. After a
    stop the command turns in place, towards the clearer side of an obstacle ahead and
    to the left after a pair without a side to judge by (blocked, too few matches),
    until ``blocked_turn_rad`` is turned (then pairing starts afresh) or a pair finds a
    free heading; ``blocked_turn_rad_s = 0`` keeps the paper's plain stop. Pairs are
    processed whenever the baseline is reached, so replayed recordings are classified
    whatever was commanded. Contacts are
    remembered in the odometry frame for ``contact_memory_s`` and count where
    the camera does not see the floor at the moment (beside the view, or
    nearer than its bottom row).

    Args:
        cfg: validated configuration.
        intrinsics: camera intrinsics (e.g. from CameraInfo); None uses the lens
            parameters of ``cfg``.
    """

    def __init__(self, cfg: Config, intrinsics: Optional[Intrinsics] = None):
        self._intrinsics = intrinsics
        self._unusable = ''         # why the last CameraInfo gives no usable camera
        self._cfg: Optional[Config] = None
        self.reset()
        self.configure(cfg)

    @property
    def cfg(self) -> Config:
        """The configuration in use."""
        return self._cfg

    def configure(self, cfg: Config) -> None:
        """Use a new configuration, after a :meth:`restart` if a pipeline parameter changed.

        The same values, parameters of the node alone (group 'node') and those that only
        scale commands (:data:`ipt_nav.config.COMMAND_FIELDS`; a held decision to drive takes
        them at once) change nothing else.
        A held stop turns by the angle ``cfg`` asks for, less what it turned
        already (at the next frame it ends, as turns end, if that is nothing);
        with no turn rate or angle in ``cfg`` it is a plain stop, and its turn
        resumes once a configuration has them.
        """
        old_rate = None if self._cfg is None else self._turn_rate()
        old, self._cfg = self._cfg, cfg
        if old is not None and config.pairing_values(old) == config.pairing_values(cfg):
            self._rescale_commands(old_rate)
            return
        self._extractor = FeatureExtractor(cfg)
        self._camera_cache: Tuple[Optional[Tuple[int, int]], Optional[_View]] = (None, None)
        self.restart('new parameters')

    def _rescale_commands(self, old_rate: float) -> None:
        """Take new command fields: the held drive at once, and the turn once at ``old_rate``.

        ``old_rate`` is the turn rate before the change [rad/s].
        """
        if self._last_command is not None and not self._last_command.stop:
            self._last_command = steering.command(self._last_steering, self._cfg)
        turn, rate = self._held_turn, self._turn_rate()
        if turn is not None and old_rate == 0.0 < rate:
            # Resumed: the paused time was no turning to judge (its window_rate of 0
            # would pass the window too; a fresh one says so).
            self._held_turn = replace(turn, window_ns=None, slow_windows=0)
        elif turn is not None and rate < turn.window_rate:
            # The window is judged by the lowest rate in force during it.
            self._held_turn = replace(turn, window_rate=rate)

    def set_intrinsics(self, intrinsics: CameraSpec) -> None:
        """Use these intrinsics from now on (None: the lens parameters).

        Intrinsics that give the camera model in use (the same values, or CameraInfo equal
        to the lens parameters) change nothing else; others restart (:meth:`restart`).
        An :class:`UnusableCameraInfo` stops every frame (``BAD_CAMERA_INFO``, nothing else
        changes) until intrinsics or None come, as if those frames had not come.
        """
        if isinstance(intrinsics, UnusableCameraInfo):
            self._unusable = intrinsics.reason
            return
        self._unusable = ''
        if intrinsics is self._intrinsics:
            return
        same = self._same_camera(intrinsics)
        self._intrinsics = intrinsics
        if not same:
            self._camera_cache = (None, None)
            self.restart('new intrinsics')

    def _same_camera(self, intrinsics: Optional[Intrinsics]) -> bool:
        """Return True when ``intrinsics`` give the camera model of the last image size."""
        if intrinsics is not None and intrinsics.same_as(self._intrinsics):
            return True
        size, view = self._camera_cache
        if view is None:
            return False
        try:
            model = camera_model(self._cfg, size[0], size[1], intrinsics)
        except IntrinsicsMismatch:
            return False
        return model.intrinsics.same_as(view.camera.intrinsics)

    def restart(self, why: str = 'restarted', keep_memory: bool = True) -> None:
        """Pair afresh: forget the keyframes and a decision to drive.

        The start-up creep follows; a stop and a turn in place in progress are kept.
        ``why`` names the cause in the next frame's reason (unless no frame came since the
        start or :meth:`reset`). A second restart before the baseline is reached (new
        parameters, intrinsics or odometry epochs again and again, or gaps) stops with
        ``UNPAIRED`` instead of creeping on without a decision, until frames pair or a
        window of ``max_pair_interval_s`` passes without a restart.

        What the robot stopped for is still there, and creeping would drive
        towards it. The turn counts its yaw afresh from the next frame (odometry
        may have jumped). The remembered contacts stay unless ``keep_memory`` is
        false (the odometry frame they are stored in jumped). ``BLIND`` ends: the
        new parameters, intrinsics or odometry look again.
        """
        self._keys: List[_Keyframe] = []       # recent keyframes, oldest first
        # Counted by the next frame (_pairing); before any frame it is the start.
        self._restart_why = why if self._last_stamp_ns is not None else None
        self._blind_turns = 0       # turns in a row started for too few matches
        self._blind = False
        self._forget_drive()
        if self._held_turn is not None:
            self._held_turn = replace(self._held_turn, last_yaw_rad=None, window_ns=None,
                                      slow_windows=0)
        if not keep_memory:
            self._memory = _NO_MEMORY
            self._stalls = self._static_pairs = 0       # counted on the odometry that jumped

    def _forget_drive(self) -> None:
        """Drop a decision to drive (a stop stays): the start-up creep follows."""
        if self._last_command is not None and not self._last_command.stop:
            self._last_command = None

    def recover(self) -> None:
        """End a stall, ``BLIND``, ``UNPAIRED`` and a plain stop, and pair afresh.

        An operator freed the robot. A turn in place in progress and the remembered contacts
        stay (what the robot stopped for may still be there): the turn goes on; else the
        start-up creep follows, and a paused turn (no rate) is kept for when a rate comes
        back, until the creep's next decision.
        """
        self._stalls = self._static_pairs = 0
        self._restarts = 0
        if self._turn is None:          # a plain stop (no turn rate now): the way is cleared
            self._last_command = None   # a paused turn stays, to resume with its rate
        self.restart('recovery requested')

    def reset(self) -> None:
        """Forget everything, for time going back (a bag looped, a simulation restarted).

        That is keyframes, decisions, turns, remembered contacts and the last frame's stamp.
        """
        self._last_command: Optional[Command] = None
        self._last_steering: Optional[Steering] = None  # of the last decision to drive
        self._held_turn: Optional[_Turn] = None     # the turn a held stop asks for, so far
        self._stalls = 0            # windows in a row driven ahead without parallax
        self._static_pairs = 0      # pairs in a row whose images did not move with the odometry
        self._stall_reason = ''     # what the last stall saw
        self._restarts = 0          # restarts (gap, size too) since a pair or a quiet window
        self._memory = _NO_MEMORY
        self._epoch: Optional[int] = None       # odometry epoch of the last frame
        self._last_stamp_ns: Optional[int] = None
        self.restart()

    def camera(self, width: int, height: int) -> CameraModel:
        """Camera model for a ``width`` x ``height`` image (cached)."""
        return self._view(width, height).camera

    def blind_zone_m(self, width: int, height: int) -> float:
        """:func:`occupancy.blind_zone_m` of the camera at ``width`` x ``height`` [m]."""
        return self._view(width, height).blind_zone_m

    def _view(self, width: int, height: int) -> '_View':
        size, view = self._camera_cache
        if size != (width, height):
            cam = camera_model(self._cfg, width, height, self._intrinsics)
            seen_floor = occupancy.seen_floor_table(cam, self._cfg)
            view = _View(cam, occupancy.observed_sectors(cam, self._cfg), seen_floor,
                         occupancy.blind_zone_m(seen_floor, self._cfg.roi_radius_m))
            self._camera_cache = ((width, height), view)
        return view

    def _turn_rate(self) -> float:
        """Yaw rate of the turn in place [rad/s]: ``blocked_turn_rad_s`` within the limit."""
        return min(self._cfg.blocked_turn_rad_s, self._cfg.max_angular_rad_s)

    def _target_rad(self, turn: '_Turn') -> float:
        """Angle ``turn`` covers [rad].

        ``blocked_turn_rad``, or max(|heading|, ``min_turn_rad``) towards a heading past an
        obstacle ahead.
        """
        return self._cfg.blocked_turn_rad if turn.heading_rad is None else \
            max(abs(turn.heading_rad), self._cfg.min_turn_rad)

    @property
    def _turn(self) -> Optional['_Turn']:
        """The turn in place in progress, or None.

        The held stop's turn, while the configuration turns and what it asks for is not yet
        turned (else the stop is a plain one).
        """
        turn = self._held_turn
        if turn is None or self._turn_rate() <= 0 or turn.turned_rad >= self._target_rad(turn):
            return None
        return turn

    def _held_command(self) -> Command:
        """Return the turn in progress, the last decision, or before any the start-up creep.

        A stall (:meth:`_stalled`), frames that cannot be paired (``UNPAIRED``) or a blind
        camera (``BLIND``) hold a stop instead of the creep.
        """
        if self._stalled():
            return STOP
        if self._turn is not None:
            return Command(0.0, self._turn.direction * self._turn_rate(), False)
        if self._last_command is not None:
            return self._last_command
        if self._restarts > 1 or self._blind:
            return STOP
        return Command(self._cfg.startup_speed_m_s, 0.0, self._cfg.startup_speed_m_s == 0.0)

    def _stalled(self) -> bool:
        """Return True once ``stall_windows`` windows in a row drove ahead without parallax.

        Or turned in place too slowly (:meth:`_turn_window`).
        """
        return self._stalls >= self._cfg.stall_windows

    def frame_order(self, stamp_ns: int) -> Tuple[Optional[str], float]:
        """How a frame stamped ``stamp_ns`` [ns] follows the last frame :meth:`process` took.

        Also how much older it is [s]. The order is None (newer, or the first), ``DUPLICATE``
        (the same stamp), ``LATE_FRAME`` (older by at most ``odom_tolerance_s``: reordered,
        ignored) or ``TIME_BACK`` (older still: time went back, and :meth:`process` resets if
        the frame's ``odometry_epoch`` is new, i.e. the odometry went back too, and else ignores
        it as a stray frame).
        """
        last = self._last_stamp_ns
        back_s = 0.0 if last is None else (last - stamp_ns) * 1e-9
        if stamp_ns == last:
            return DUPLICATE, 0.0
        if back_s <= 0.0:
            return None, back_s
        return (LATE_FRAME if back_s <= self._cfg.odom_tolerance_s else TIME_BACK), back_s

    def process(self, frame: Frame) -> FrameResult:
        """Process one frame; a pair is classified once the baseline is reached."""
        t0 = time.perf_counter()
        try:
            gray = to_gray(frame.image)
        except ValueError as exc:
            return FrameResult(frame.stamp_ns, BAD_IMAGE, str(exc), STOP)
        try:
            stamp_ns = int(frame.stamp_ns)
        except (TypeError, ValueError, OverflowError):
            stamp_ns = None
        if stamp_ns is None or not -2 ** 63 <= stamp_ns < 2 ** 63:     # int64, as memory holds it
            return FrameResult(frame.stamp_ns, BAD_IMAGE, f'stamp {frame.stamp_ns!r} is not a '
                               'time in integer nanoseconds', STOP)
        try:
            pose = tuple(float(p) for p in frame.pose)
        except (TypeError, ValueError, OverflowError):
            pose = ()
        if len(pose) != 3 or not all(math.isfinite(p) for p in pose) or \
                max(abs(pose[0]), abs(pose[1])) > MAX_POSITION_M:
            return FrameResult(stamp_ns, BAD_POSE, f'odometry pose {frame.pose!r} is not three '
                               f'finite numbers (x [m], y [m], yaw [rad]) with |x|, |y| <= '
                               f'{MAX_POSITION_M:g} m', STOP)
        order, back_s = self.frame_order(stamp_ns)
        if order == DUPLICATE:
            return FrameResult(stamp_ns, DUPLICATE, 'the stamp of the last frame: ignored',
                               self._held_command())
        if order == LATE_FRAME:
            return FrameResult(stamp_ns, LATE_FRAME, f'{back_s:.3f} s older than the last '
                               'frame (reordered): ignored', self._held_command())
        if self._unusable:
            return FrameResult(stamp_ns, BAD_CAMERA_INFO, self._unusable, STOP)
        if order == TIME_BACK:
            if frame.odometry_epoch == self._epoch:
                # The odometry did not go back with it: not a clock reset but a stray frame.
                # Resetting would drop a stop and the contacts remembered beside the view.
                return FrameResult(stamp_ns, LATE_FRAME, f'{back_s:.3f} s older than the last '
                                   'frame, but its odometry did not go back (a stray frame): '
                                   'ignored', self._held_command())
            self.reset()
        if frame.odometry_epoch != self._epoch:
            if self._epoch is not None:
                self.restart('a new odometry epoch (a pose jump or clock reset)',
                             keep_memory=False)
            self._epoch = frame.odometry_epoch
        gap_s = 0.0 if self._last_stamp_ns is None else (stamp_ns - self._last_stamp_ns) * 1e-9
        try:
            view = self._view(gray.shape[1], gray.shape[0])
        except IntrinsicsMismatch as exc:
            return FrameResult(stamp_ns, BAD_CAMERA_INFO, str(exc), STOP)
        if not view.observed.any():
            return FrameResult(stamp_ns, NO_VIEW, 'the camera sees no floor inside the ROI: '
                               'check the camera_* mount parameters and roi_radius_m', STOP)
        self._last_stamp_ns = stamp_ns
        ctx = _Context(gray, stamp_ns, gap_s, pose, camera_pose(view.camera, pose)[1], view,
                       {'conversion': _ms(t0)})
        turn = self._held_turn
        if turn is not None and self._turn_rate() > 0 and self._target_rad(turn) > 0:
            self._advance_turn(ctx)     # also one that new parameters made complete
        return self._pairing(ctx)

    def _result(self, ctx: '_Context', status: str, reason: str, command: Command, **kw):
        return FrameResult(ctx.stamp_ns, status, reason, command, timings_ms=ctx.timings,
                           horizon_row=ctx.camera.horizon_row(), **kw)

    def _keyframe(self, ctx: '_Context', keep: bool = True) -> FrameFeatures:
        """Detect this frame's features and make it the newest keyframe.

        Keyframes older than ``max_pair_interval_s`` are dropped; with
        ``keep=False`` all earlier ones are.
        """
        t = time.perf_counter()
        feats = self._extractor.detect(ctx.gray)
        ctx.timings['features'] = _ms(t)
        kept = [k for k in self._keys if ctx.pairs_with(k, self._cfg)] if keep else []
        self._keys = kept[-MAX_KEYFRAMES + 1:] + [_Keyframe(ctx.stamp_ns, ctx.pose, ctx.centre,
                                                            feats)]
        return feats

    def _partner(self, ctx: '_Context') -> Tuple[_Keyframe, float]:
        """Return the keyframe to pair with and its baseline [m].

        That is the oldest recent keyframe within ``max_baseline_m`` that looked
        less than half the horizontal field of view away, else the newest.
        """
        cfg = self._cfg
        for key in self._keys:
            base = ctx.baseline_m(key)
            if ctx.pairs_with(key, cfg) and \
                    cfg.min_baseline_m <= base <= cfg.max_baseline_m and \
                    abs(wrap_angle(ctx.pose[2] - key.pose[2])) < ctx.camera.half_fov_rad:
                return key, base
        return self._keys[-1], ctx.baseline_m(self._keys[-1])

    def _advance_turn(self, ctx: '_Context') -> None:
        """Add the yaw turned since the last frame; once complete, pair afresh and creep.

        If a remembered obstacle lies ahead, turn on instead by ``min_turn_rad`` (or
        ``blocked_turn_rad`` if that is 0; with both 0 there is no turn to make).

        Yaw in the turn's direction counts, yaw against it counts back (odometry
        jitter cancels out), and a step counts at most twice what
        ``max_angular_rad_s`` gives since the last frame, either way (a yaw jump is
        no turn).
        """
        cfg = self._cfg
        turn, yaw_rad = self._held_turn, ctx.pose[2]
        cap = 2.0 * cfg.max_angular_rad_s * ctx.gap_s
        turned = turn.turned_rad if turn.last_yaw_rad is None else turn.turned_rad + min(
            max(turn.direction * wrap_angle(yaw_rad - turn.last_yaw_rad), -cap), cap)
        if turned < self._target_rad(turn):
            self._held_turn = self._turn_window(ctx, replace(turn, turned_rad=turned,
                                                             last_yaw_rad=yaw_rad))
            return
        ahead_m = self._remembered_ahead_m(ctx) \
            if cfg.min_turn_rad > 0 or cfg.blocked_turn_rad > 0 else None
        if ahead_m is not None:
            self._held_turn = _Turn(turn.direction, 0.0, yaw_rad,
                                    f'remembered obstacle {ahead_m:.2f} m ahead',
                                    0.0 if cfg.min_turn_rad > 0 else None)
            return
        self._held_turn = None
        self._keys = []
        self._last_command = None

    def _turn_window(self, ctx: '_Context', turn: '_Turn') -> '_Turn':
        """Return ``turn`` with this frame counted in its window of ``max_pair_interval_s``.

        A window that turned less than half the lowest turn rate in force during it is slow;
        after ``stall_windows`` slow ones in a row the base does not turn (or its yaw is
        frozen): a stall, which holds a stop until it clears; the turn goes on after it.
        """
        cfg = self._cfg
        if self._stalled():                 # told to stop: a fresh window once it clears
            return replace(turn, window_ns=None, slow_windows=0)
        if turn.window_ns is None:          # a new turn, or a restart
            return replace(turn, window_ns=ctx.stamp_ns, window_rad=turn.turned_rad,
                           window_rate=self._turn_rate())
        window_s = (ctx.stamp_ns - turn.window_ns) * 1e-9
        if window_s < cfg.max_pair_interval_s:
            return turn
        progress_rad = turn.turned_rad - turn.window_rad
        rate = turn.window_rate
        slow = turn.slow_windows + 1 if progress_rad < 0.5 * rate * window_s else 0
        turn = replace(turn, window_ns=ctx.stamp_ns, window_rad=turn.turned_rad,
                       window_rate=self._turn_rate(), slow_windows=slow)
        if slow >= cfg.stall_windows:       # the stop and the turn stay, for when it clears
            self._stalls = cfg.stall_windows
            self._stall_reason = (
                f'turned {np.degrees(progress_rad):.0f} deg in the last {window_s:.1f} s, less '
                f'than half of {rate:g} rad/s, {slow} times in a row: the base does '
                'not turn, or the odometry is frozen')
        return turn

    def _remembered_ahead_m(self, ctx: '_Context') -> Optional[float]:
        """Forward distance [m] to the nearest sector of remembered contacts in the robot's path.

        Contacts as :meth:`_recall` gives them and :func:`occupancy.polar_histogram` counts
        them, in the path of the stop rule (:func:`steering.corridor_clearance_m`), when
        nearer than ``stop_distance_m``, where creeping would run into them; else None.
        """
        xy, triangulated = self._recall(ctx)
        ahead_m = steering.corridor_clearance_m(self._histogram(ctx, xy, triangulated),
                                                self._cfg)
        return ahead_m if ahead_m < self._cfg.stop_distance_m else None

    def _histogram(self, ctx: '_Context', xy: np.ndarray, triangulated: np.ndarray) -> Occupancy:
        """:func:`occupancy.polar_histogram` of (N, 2) base_link contacts [m].

        The (N,) ``triangulated`` ones are counted apart from traced contacts and floor ends.
        """
        return occupancy.polar_histogram(xy.compress(~triangulated, axis=0), ctx.view.observed,
                                         self._cfg, xy.compress(triangulated, axis=0))

    def _waiting(self, ctx: '_Context', status: str, reason: str, **kw) -> FrameResult:
        """Handle a frame that closes no pair: hold the command, or go on turning."""
        turn = self._turn
        if self._stalled():
            status = STALLED
            reason = f'{self._stall_reason}; stopped until it shows motion ({reason})'
        elif turn is not None:
            status, reason = TURNING, self._turn_text(turn)
        elif self._last_command is None and self._blind:
            status = BLIND
            reason = (f'too few matches after {self._blind_turns - 1} turns in a row, a whole '
                      'turn around: the camera sees nothing to match (covered, dark, or a '
                      'featureless room); stopped until it sees its view again, '
                      f'{BLIND_SELF_MATCHES * self._cfg.min_matches} matches ({reason})')
        elif self._last_command is None and self._restarts > 1 and status != UNPAIRED:
            status = UNPAIRED
            reason = (f'stopped after two restarts before a pair, until frames pair or a window '
                      f'of {self._cfg.max_pair_interval_s:g} s passes without a restart '
                      f'({reason})')
        return self._result(ctx, status, reason, self._held_command(), **kw)

    def _turn_text(self, turn: '_Turn') -> str:
        """Why ``turn`` turns, and how far it has to go."""
        left_rad = self._target_rad(turn) - turn.turned_rad
        return (f'{turn.reason}; turning {np.degrees(left_rad):.0f} deg more to the '
                f'{"left" if turn.direction > 0 else "right"}')

    def _stop(self, ctx: '_Context', reason: str, left: float = 1.0, right: float = 0.0,
              heading_rad: Optional[float] = None) -> Command:
        """Stop; turn in place when enabled (one turn at a time, :meth:`_target_rad`).

        The turn is left if ``left >= right``; ``heading_rad`` is the heading past an obstacle
        ahead.
        """
        self._last_command = STOP
        if self._turn is None:
            self._held_turn = _Turn(1.0 if left >= right else -1.0, 0.0, ctx.pose[2], reason,
                                    heading_rad)
        return self._held_command()

    def _pairing(self, ctx: '_Context') -> FrameResult:
        cfg = self._cfg
        ref = self._keys[-1] if self._keys else None
        why, self._restart_why = self._restart_why, None
        if ref is None and why is None:
            feats = self._keyframe(ctx, keep=False)
            return self._waiting(ctx, FIRST_FRAME, 'first frame: waiting for the camera to move',
                                 n_keypoints=len(feats.uv))
        if why is None:                 # no restart since the last frame: is it stale?
            if ref.features.gray.shape != ctx.gray.shape:
                why = (f'a {ctx.gray.shape[1]}x{ctx.gray.shape[0]} image after '
                       f'{ref.features.gray.shape[1]}x{ref.features.gray.shape[0]}')
            elif ctx.gap_s > cfg.max_pair_interval_s:
                why = f'no frame for {ctx.gap_s:.1f} s, more than {cfg.max_pair_interval_s:g} s'
        if why is not None:             # the views are stale, and so is the decision
            feats = self._keyframe(ctx, keep=False)
            self._forget_drive()
            self._restarts += 1
            if self._restarts > 1:
                return self._waiting(ctx, UNPAIRED, f'{why}, the second restart before a pair: '
                                     'stopped until frames pair, or a window of '
                                     f'{cfg.max_pair_interval_s:g} s passes without a restart',
                                     n_keypoints=len(feats.uv))
            return self._waiting(ctx, FIRST_FRAME, f'{why}: pairing afresh',
                                 n_keypoints=len(feats.uv))
        base = ctx.baseline_m(ref)
        if base < cfg.min_baseline_m:
            if ctx.pairs_with(ref, cfg):
                return self._waiting(ctx, ACCUMULATING, f'baseline {1000 * base:.1f} mm so far',
                                     baseline_m=base)
            feats = self._keyframe(ctx, keep=False)
            reason = (f'camera moved {1000 * base:.1f} mm in {cfg.max_pair_interval_s:g} s, '
                      f'less than the {1000 * cfg.min_baseline_m:.0f} mm baseline')
            if self._turn is not None:          # turning in place gives no parallax
                self._restarts = 0              # a whole window without a restart
                return self._waiting(ctx, NO_PARALLAX, reason, baseline_m=base,
                                     n_keypoints=len(feats.uv))
            # A stall only where the command would have reached the baseline with a margin.
            if self._held_command().linear_m_s * cfg.max_pair_interval_s >= \
                    STALL_TRAVEL_FACTOR * cfg.min_baseline_m:
                self._stalls += 1
                self._stall_reason = (
                    f'driven ahead {self._stalls} times for {cfg.max_pair_interval_s:g} s, the '
                    f'camera moved less than {1000 * cfg.min_baseline_m:.0f} mm each time: '
                    'blocked, or the odometry is frozen')
            self._restarts = 0          # a whole window without a restart: creep may try again
            self._forget_drive()             # commanded motion did not happen: creep again
            if self._blind and len(self._extractor.match(ref.features, feats).uv_cur) >= \
                    BLIND_SELF_MATCHES * cfg.min_matches:
                self._blind, self._blind_turns = False, 0   # it sees its view again: look round
            if self._stalled() or self._blind:
                return self._waiting(ctx, NO_PARALLAX, reason, baseline_m=base,
                                     n_keypoints=len(feats.uv))
            return self._result(ctx, NO_PARALLAX, reason, STOP, baseline_m=base,
                                n_keypoints=len(feats.uv))
        result = self._pair(ctx)
        self._restarts = 0                      # the frames paired, and a decision was made
        return result

    def _pair(self, ctx: '_Context') -> FrameResult:
        """Match the frame with its partner keyframe and decide (steps 1 to 5)."""
        cfg = self._cfg
        ref, base = self._partner(ctx)
        feats = self._keyframe(ctx)
        t = time.perf_counter()
        matches = self._extractor.match(ref.features, feats)
        # Both views' rays and the older view's floor points, for the static-camera test and
        # step 1.
        rays_prev = ctx.camera.rays_optical(matches.uv_prev)
        rays_cur = ctx.camera.rays_optical(matches.uv_cur)
        xy_prev, _ = rays_to_floor(ctx.camera, rays_prev, ref.pose)
        # Not across a turn: its views lie far apart, with few true matches.
        share, counted = floor_flow_ratio(
            ctx.camera, rays_prev, xy_prev, ref.pose, rays_cur, ctx.pose,
            STATIC_MIN_FLOW_PX, STATIC_PERCENTILE, STATIC_MAX_TILT_RAD) \
            if cfg.min_flow_fraction > 0 and \
            abs(wrap_angle(ctx.pose[2] - ref.pose[2])) <= STATIC_MAX_TURN_RAD else (math.nan, 0)
        ctx.timings['matching'] = _ms(t)
        pair = dict(baseline_m=base, prev_stamp_ns=ref.stamp_ns, n_matches=len(matches.uv_cur),
                    inlier_ratio=matches.inlier_ratio, n_keypoints=len(feats.uv))
        if counted >= STATIC_MIN_FEATURES and share < cfg.min_flow_fraction:
            return self._static_pair(ctx, share, counted, pair)
        self._stalls = self._static_pairs = 0           # the camera moved
        if len(matches.uv_cur) < cfg.min_matches:
            reason = (f'{len(matches.uv_cur)} consistent matches ({matches.n_candidates} '
                      f'candidates), fewer than {cfg.min_matches}')
            if self._turn is None and not self._blind:     # a turn would start
                self._blind_turns += 1
                if self._turn_rate() > 0 and cfg.blocked_turn_rad > 0 and self._blind_turns > \
                        math.ceil(2 * math.pi / cfg.blocked_turn_rad):
                    self._held_turn, self._last_command = None, None
                    self._blind = True
            if self._blind:
                return self._waiting(ctx, BLIND, reason, **pair)
            return self._result(ctx, TOO_FEW_FEATURES, reason, self._stop(ctx, reason), **pair)
        self._blind_turns, self._blind = 0, False
        return self._five_steps(ctx, ref, matches, xy_prev, (rays_prev, rays_cur), pair)

    def _static_pair(self, ctx: '_Context', share: float, counted: int, pair) -> FrameResult:
        """Handle a pair whose images did not move with the odometry (``min_flow_fraction``).

        Something holds the robot (its wheels slip against an obstacle below the view, or an
        object ahead moves with it), or the camera is frozen: stop and turn left (no side to
        judge by); ``stall_windows`` such pairs in a row are a stall. The frame becomes the
        only keyframe, so that the odometry in between is never paired across.
        """
        cfg = self._cfg
        self._keys = self._keys[-1:]
        self._static_pairs += 1
        reason = (f'the camera did not move with the odometry ({1000 * pair["baseline_m"]:.0f} '
                  f'mm): {STATIC_ONE_IN - 1} in {STATIC_ONE_IN} of {counted} features moved at '
                  f'most {share:.2f} of the floor motion it predicts')
        if self._static_pairs >= cfg.stall_windows:
            self._stalls = cfg.stall_windows
            self._stall_reason = (f'{self._static_pairs} pairs in a row did not move with the '
                                  'odometry: a frozen camera, or wheels slipping')
            return self._waiting(ctx, BLOCKED, reason, **pair)
        return self._result(ctx, BLOCKED, reason, self._stop(ctx, reason), **pair)

    def _classify(self, ctx: '_Context', ref: _Keyframe, matches, xy_prev: np.ndarray,
                  rays_cur: np.ndarray, base: float) -> Tuple[Features, Pose2D, Optional[Chains]]:
        """Step 1: yaw refinement, discrepancy, zones and labels of the matched features.

        ``xy_prev``: (N, 2) world floor points of ``matches.uv_prev`` from ``ref.pose`` [m];
        ``rays_cur``: (N, 3) optical rays of ``matches.uv_cur``.

        Returns the features, the newer frame's pose with the refined yaw, and the
        chains of matches that end in it (:func:`extend_chains`; None where neither
        ``track_max_baseline_m`` nor ``triangulated_confirm_m`` needs them, and for KLT).
        """
        cfg, cam = self._cfg, ctx.camera
        xy_cur, lam = rays_to_floor(cam, rays_cur, ctx.pose)
        yaw_fix = yaw_correction(xy_prev, xy_cur, ref.centre[:2], ctx.pose, cfg.yaw_refine_rad)
        pose = (ctx.pose[0], ctx.pose[1], ctx.pose[2] + yaw_fix)
        xy_cur = rotate_about(xy_cur, pose, yaw_fix)
        d = discrepancy_mm(xy_prev, xy_cur)
        zone = classifier.zones(matches.uv_cur[:, 1], ~(lam > 0), ctx.gray.shape[0], cfg)
        travel = np.where(np.isnan(d), np.inf, base)
        chains = None
        if cfg.detector != 'klt' and (cfg.track_max_baseline_m > 0 or
                                      cfg.triangulated_confirm_m > 0):
            # With track_max_baseline_m 0 no chain goes on: the chains only link the pairs.
            summed, summed_travel, chains = extend_chains(
                ref.chains, matches.uv_prev, matches.uv_cur, 1000.0 * (xy_cur - xy_prev),
                travel, cfg.track_max_baseline_m)
        if cfg.classifier_mode == 'paper':
            score = d
            if chains is not None and cfg.track_max_baseline_m > 0:
                score, travel = summed, summed_travel
            return Features(matches.uv_cur, matches.uv_prev, zone, d, score,
                            classifier.classify(score, zone, cfg), travel), pose, chains
        motion = camera_pose(cam, pose)[1][:2] - ref.centre[:2]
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
        return Features(matches.uv_cur, matches.uv_prev, zone, d, score, label, travel), pose, \
            chains

    def _triangulated(self, ctx: '_Context', ref: _Keyframe, features: Features,
                      rays: Tuple[np.ndarray, np.ndarray], pose: Pose2D,
                      chains: Optional[Chains]):
        """Pixels and floor points (base_link) under well-triangulated obstacle features.

        (K, 2) each; (K,) bool, confirmed (all, unless ``triangulated_confirm_m``); and
        ``chains`` (if any) holding the points. ``rays``: (N, 3) optical rays of
        ``features.uv_prev`` and ``features.uv``.
        """
        cfg = self._cfg
        if not cfg.triangulate_obstacles:
            return np.zeros((0, 2)), np.zeros((0, 2)), np.ones(0, bool), chains
        sel = features.label == classifier.OBSTACLE
        uv, uv_prev = features.uv.compress(sel, axis=0), features.uv_prev.compress(sel, axis=0)
        points, parallax = triangulate_rays(ctx.camera, rays[0].compress(sel, axis=0), ref.pose,
                                            rays[1].compress(sel, axis=0), pose)
        reach = points - camera_pose(ctx.camera, pose)[1]
        with np.errstate(invalid='ignore'):
            good = (parallax >= cfg.min_parallax_rad) & \
                (points[:, 2] >= cfg.min_obstacle_height_m) & \
                (np.einsum('ij,ij->i', reach, reach) >= cfg.min_triangulated_range_m ** 2)
        uv, xy = uv.compress(good, axis=0), points.compress(good, axis=0)[:, :2]
        confirmed = np.ones(len(uv), bool)
        if chains is not None and cfg.triangulated_confirm_m > 0:
            confirmed, chains = confirm_points(ref.chains, chains, uv_prev.compress(good, axis=0),
                                               uv, xy, cfg.triangulated_confirm_m)
        return uv, world_to_base(xy, pose), confirmed, chains

    def _corridor_floor(self, ctx: '_Context', ground_uv: np.ndarray) -> np.ndarray:
        """(K, 2) base_link floor points of (G, 2) ground pixels in the ROI's corridor ahead."""
        cfg = self._cfg
        xy, _ = backproject_to_floor(ctx.camera, ground_uv, (0.0, 0.0, 0.0))
        with np.errstate(invalid='ignore'):
            inside = (xy[:, 0] > 0) & (np.hypot(xy[:, 0], xy[:, 1]) <= cfg.roi_radius_m) & \
                (np.abs(xy[:, 1]) <= 0.5 * cfg.robot_width_m)
        return xy.compress(inside, axis=0)

    def _recall(self, ctx: '_Context') -> Tuple[np.ndarray, np.ndarray]:
        """Forget contacts older than ``contact_memory_s``; return those the camera cannot see.

        The remembered contacts outside the view or below its bottom row: (K, 2) base_link
        points [m] and (K,) bool, triangulated (else a traced contact or floor end, as in
        :class:`Contacts`).
        """
        cfg, m = self._cfg, self._memory
        # Compared with a Python-int bound: int64 stamp differences could wrap.
        oldest_ns = max(ctx.stamp_ns - math.floor(cfg.contact_memory_s * 1e9), -2 ** 63)
        kept = m.stamps_ns >= oldest_ns
        # compress(): boolean indexing of (N, 2) arrays is several times slower.
        self._memory = m = _Memory(m.stamps_ns[kept], m.xy.compress(kept, axis=0),
                                   m.triangulated[kept])
        xy = world_to_base(m.xy, ctx.pose)
        unseen = ~occupancy.floor_seen(ctx.view.seen_floor, xy, cfg.roi_radius_m)
        return xy.compress(unseen, axis=0), m.triangulated[unseen]

    def _remembered(self, ctx: '_Context', *contacts: Contacts) -> Tuple[np.ndarray, np.ndarray]:
        """:meth:`_recall`, then store the ROI points of this pair's ``contacts``.

        At most the newest MAX_REMEMBERED points are kept.
        """
        recalled = self._recall(ctx)
        m = self._memory
        stamps, xy, triangulated = [m.stamps_ns], [m.xy], [m.triangulated]
        for c in contacts if self._cfg.contact_memory_s > 0 else ():
            stamps.append(np.full(np.count_nonzero(c.in_roi), ctx.stamp_ns))
            xy.append(base_to_world(c.xy_base.compress(c.in_roi, axis=0), ctx.pose))
            triangulated.append(c.triangulated[c.in_roi])
        # Oldest first: the newest MAX_REMEMBERED are the tail.
        self._memory = _Memory(*(np.concatenate(part)[-MAX_REMEMBERED:]
                                 for part in (stamps, xy, triangulated)))
        return recalled

    def _five_steps(self, ctx: '_Context', ref: _Keyframe, matches, xy_prev: np.ndarray,
                    rays: Tuple[np.ndarray, np.ndarray], pair) -> FrameResult:
        """Run steps 1-5 on a pair.

        ``rays``: (N, 3) optical rays of ``matches.uv_prev`` and ``matches.uv_cur``.
        """
        cfg = self._cfg
        t = time.perf_counter()
        features, pose, chains = self._classify(ctx, ref, matches, xy_prev, rays[1],
                                                pair['baseline_m'])
        yaw_fix = pose[2] - ctx.pose[2]
        ctx.timings['classification'] = _ms(t)

        t = time.perf_counter()
        ground_uv = features.uv[features.label == classifier.GROUND]
        contours = edges.obstacle_contours(
            ctx.gray, features.uv[features.label == classifier.OBSTACLE], ground_uv, cfg)
        ctx.timings['edges'] = _ms(t)

        t = time.perf_counter()
        ends = occupancy.floor_end_pixels(ctx.camera, ctx.gray, ground_uv,
                                          self._keys[-1].features.uv, cfg)
        tri_uv, tri_xy, confirmed, chains = self._triangulated(ctx, ref, features, rays, pose,
                                                               chains)
        if chains is not None:      # the newest keyframe is this frame
            self._keys[-1] = replace(self._keys[-1], chains=chains)
        contacts = occupancy.contact_points(ctx.camera, contours.contact_uv, cfg,
                                            tri_uv.compress(confirmed, axis=0),
                                            tri_xy.compress(confirmed, axis=0), ends)
        # Unconfirmed triangulated points only count once out of view (remembered).
        unconfirmed = () if confirmed.all() else (occupancy.contact_points(
            ctx.camera, np.zeros((0, 2)), cfg, tri_uv.compress(~confirmed, axis=0),
            tri_xy.compress(~confirmed, axis=0)),)
        remembered, triangulated = self._remembered(ctx, contacts, *unconfirmed)
        # Remembered contacts count as they counted when seen.
        roi = contacts.in_roi
        occ = self._histogram(
            ctx, np.concatenate((contacts.xy_base.compress(roi, axis=0), remembered)),
            np.concatenate((contacts.triangulated[roi], triangulated)))
        decision = steering.steer(occ, cfg)
        ctx.timings['occupancy'] = _ms(t)
        kw = dict(processed=True, yaw_correction_rad=yaw_fix, features=features,
                  contours=contours, contacts=contacts,
                  remembered_xy_base=remembered, occupancy=occ, steering=decision, **pair)
        if decision.stop:
            reason = 'no free gap as wide as the robot inside the ROI'
            # Turn towards the side with more room seen; a remembered obstacle beside the
            # view counts against its side, the more the nearer.
            clear = np.where(occ.observed, np.minimum(occ.nearest_m, occ.roi_radius_m),
                             np.where(occ.occupied, occ.nearest_m - occ.roi_radius_m, 0.0))
            left = occ.sector_centres_rad > 0
            return self._result(ctx, BLOCKED, reason,
                                self._stop(ctx, reason, clear[left].sum(), clear[~left].sum()),
                                **kw)
        n_floor = len(self._corridor_floor(ctx, ground_uv)) if cfg.min_floor_features else 0
        if n_floor < cfg.min_floor_features:
            reason = (f'{n_floor} ground features in the corridor ahead, fewer than '
                      f'{cfg.min_floor_features}: the floor there is not seen')
            side = ground_uv[:, 0] < ctx.camera.intrinsics.K[0, 2]   # left half
            return self._result(ctx, BLOCKED, reason,
                                self._stop(ctx, reason, side.sum(), (~side).sum()), **kw)
        heading = f'heading {np.degrees(decision.angle_rad):+.0f} deg'
        if decision.clearance_m < cfg.stop_distance_m:
            reason = f'obstacle {decision.clearance_m:.2f} m ahead'
            running = self._turn
            cmd = self._stop(ctx, reason, decision.angle_rad, 0.0, decision.angle_rad)
            if self._turn is None:              # no turn rate: the paper's plain stop
                return self._result(ctx, BLOCKED, f'{reason}: stopped', cmd, **kw)
            if running is not None:             # one turn at a time: that one goes on
                return self._result(ctx, TURNING, f'{reason}, but {self._turn_text(running)}',
                                    cmd, **kw)
            return self._result(ctx, OK, f'{reason}: turning in place, {heading}', cmd, **kw)
        self._held_turn = None
        self._last_steering, self._last_command = decision, steering.command(decision, cfg)
        return self._result(ctx, OK, heading, self._last_command, **kw)


@dataclass(frozen=True)
class _Turn:
    direction: float        # +1 left, -1 right
    turned_rad: float
    last_yaw_rad: Optional[float]     # None: not yet seen since a reset
    reason: str
    heading_rad: Optional[float]      # past an obstacle ahead (None: blocked_turn_rad)
    window_ns: Optional[int] = None   # stamp the current window of max_pair_interval_s began
    window_rad: float = 0.0           # turned_rad then
    window_rate: float = 0.0          # the lowest turn rate in force since then [rad/s]
    slow_windows: int = 0             # windows in a row that turned too little


@dataclass(frozen=True)
class _Memory:
    """Remembered ROI contacts in the odometry frame."""

    stamps_ns: np.ndarray       # (N,) int64 stamp of the pair that found each [ns]
    xy: np.ndarray              # (N, 2) floor points [m]
    triangulated: np.ndarray    # (N,) bool, see :class:`Contacts`


_NO_MEMORY = _Memory(np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros(0, bool))


@dataclass(frozen=True)
class _View:
    """The camera model of one image size and the floor it sees."""

    camera: CameraModel
    observed: np.ndarray        # (S,) bool, sectors the camera sees
    seen_floor: np.ndarray      # (B, R) bool, see :func:`occupancy.seen_floor_table`
    blind_zone_m: float         # see :func:`occupancy.blind_zone_m`


@dataclass
class _Context:
    """What every stage of one frame needs."""

    gray: np.ndarray
    stamp_ns: int
    gap_s: float                # since the previous frame [s]
    pose: Pose2D
    centre: np.ndarray          # (3,) optical centre in the odometry frame [m]
    view: _View
    timings: Dict[str, float]

    @property
    def camera(self) -> CameraModel:
        """The camera model of this frame's size."""
        return self.view.camera

    def pairs_with(self, key: _Keyframe, cfg: Config) -> bool:
        """Return True when ``key`` is at most ``max_pair_interval_s`` older than this frame."""
        return self.stamp_ns - key.stamp_ns <= cfg.max_pair_interval_s * 1e9

    def baseline_m(self, key: _Keyframe) -> float:
        """Distance the optical centre moved since ``key`` [m]."""
        d = self.centre - key.centre
        return math.sqrt(d.dot(d))


def _ms(t0: float) -> float:
    return 1000.0 * (time.perf_counter() - t0)
