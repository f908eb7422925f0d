"""Time-indexed buffer of planar odometry poses with interpolation.

Poses are base_link in the odometry frame, ``(x_m, y_m, yaw_rad)``, the
:data:`ipt_nav.geometry.Pose2D` convention. Stamps are integer nanoseconds.
"""

import bisect
import math
from dataclasses import dataclass
from typing import List, Optional, Tuple

from ipt_nav.geometry import Pose2D, wrap_angle
from ipt_nav.messages import NS_PER_S

# Odometry stepping faster than these (and by at least the first) jumped: a driver restart
# or an EKF's pose set, not motion.
ODOM_JUMP_M, ODOM_JUMP_M_S = 0.1, 5.0
ODOM_JUMP_RAD, ODOM_JUMP_RAD_S = 0.5, 2.0 * math.pi

TIME_RESET = 'time'
POSE_JUMP = 'pose'


def odometry_break(odometry: 'OdometryBuffer', stamp_ns: int, pose: Pose2D,
                   tolerance_s: float) -> Optional[Tuple[str, str]]:
    """Whether the sample ``pose`` at ``stamp_ns`` breaks the history held in ``odometry``.

    Returns:
        None, or the kind and a description: :data:`TIME_RESET` when the stamp is
        more than ``tolerance_s`` older than the newest sample (a bag looped, a
        clock reset; less is a late sample), :data:`POSE_JUMP` when the step from
        the newest sample is longer than ``ODOM_JUMP_M`` and faster than
        ``ODOM_JUMP_M_S``, or turns more than ``ODOM_JUMP_RAD`` faster than
        ``ODOM_JUMP_RAD_S``. Either way poses before and after do not compare.
    """
    latest, last = odometry.latest_stamp_ns, odometry.latest_pose
    if latest is None:
        return None
    if odometry.time_jumped_back(stamp_ns, tolerance_s):
        return TIME_RESET, (f'odometry stamp went back by {(latest - stamp_ns) / NS_PER_S:.3f} s '
                            '(bag looped or clock reset)')
    if stamp_ns < latest:       # late; at the newest stamp, any step is infinitely fast
        return None
    dt_s = (stamp_ns - latest) / NS_PER_S
    jump = _jump(last, pose, dt_s)
    if jump is not None:
        return POSE_JUMP, f'odometry jumped {jump} in {dt_s:.3f} s (driver restart or pose reset)'
    return None


def _jump(a: Pose2D, b: Pose2D, dt_s: float) -> Optional[str]:
    """Return ``'S m and T rad'`` from ``a`` to ``b`` when no motion in ``dt_s`` [s] gives it.

    A step longer than ``ODOM_JUMP_M`` and faster than ``ODOM_JUMP_M_S``, or a turn larger
    than ``ODOM_JUMP_RAD`` and faster than ``ODOM_JUMP_RAD_S``; else None.
    """
    step_m = math.hypot(b[0] - a[0], b[1] - a[1])
    turn_rad = abs(wrap_angle(b[2] - a[2]))
    if step_m > max(ODOM_JUMP_M, ODOM_JUMP_M_S * dt_s) or \
            turn_rad > max(ODOM_JUMP_RAD, ODOM_JUMP_RAD_S * dt_s):
        return f'{step_m:.2f} m and {turn_rad:.2f} rad'
    return None


def late_stray(odometry: 'OdometryBuffer', stamp_ns: int, pose: Pose2D) -> Optional[str]:
    """Why a late sample ``pose`` at ``stamp_ns`` is a stray, or None.

    A sample older than the newest one (late, not a clock reset) is compared with
    the pose the history interpolates at its stamp (the oldest sample's before
    it): a step or turn beyond the limits of :func:`odometry_break`, over the
    time to the nearer neighbouring sample, is no motion. None for a sample at
    or after the newest stamp, and for an empty history.
    """
    latest = odometry.latest_stamp_ns
    if latest is None or stamp_ns >= latest:
        return None
    dt_s = odometry.nearest_ns(stamp_ns) / NS_PER_S
    jump = _jump(odometry.pose_at(stamp_ns, math.inf), pose, dt_s)
    if jump is not None:
        return f'a late odometry sample is {jump} off the poses around it, {dt_s:.3f} s away'
    return None


Sample = Tuple[int, Pose2D]


@dataclass(frozen=True)
class Settled:
    """What :meth:`BreakCheck.settle` makes of an odometry sample.

    Attributes:
        samples: the samples to add now, oldest first (after a break, to a fresh history).
        broke: the break they confirm, ``(kind, description)`` as from
            :func:`odometry_break`, or None.
        dropped: why a held sample was dropped as a stray, or None.
    """

    samples: Tuple[Sample, ...]
    broke: Optional[Tuple[str, str]] = None
    dropped: Optional[str] = None

    def add_to(self, history: 'OdometryBuffer') -> None:
        """Add :attr:`samples` to ``history`` (after a break, a fresh one)."""
        for stamp_ns, pose in self.samples:
            history.add(stamp_ns, *pose)


class BreakCheck:
    """Confirms a break of the odometry history with the sample after it.

    A sample that :func:`odometry_break` flags is held back, and the next one
    settles it: after a clock reset, a next sample that went back as well and
    follows the held one (nearer it than the history's newest) confirms it, any
    other shows the held one was only late, or a stray; after a pose
    jump, a next sample that goes on from the held one confirms it, one that
    goes on from the history shows an outlier. A late sample off the poses
    around it (:func:`late_stray`) is an outlier too. A stray sample is dropped, so
    it neither starts an odometry epoch nor makes the pipeline forget its
    remembered contacts; a real break is seen one sample later.
    """

    def __init__(self):
        self._held: Optional[Tuple[Sample, Tuple[str, str]]] = None

    @property
    def holding(self) -> bool:
        """True while a sample waits for the next one to settle it."""
        return self._held is not None

    def settle(self, odometry: 'OdometryBuffer', stamp_ns: int, pose: Pose2D,
               tolerance_s: float) -> Settled:
        """Settle the sample ``pose`` at ``stamp_ns`` against the history ``odometry``.

        The caller updates the history as the result says.
        """
        sample = (int(stamp_ns), tuple(float(p) for p in pose))
        broke = odometry_break(odometry, stamp_ns, pose, tolerance_s)
        stray = late_stray(odometry, stamp_ns, pose) if broke is None else None
        if stray is not None:       # dropped; a held sample waits for the next one
            return Settled((), dropped=stray)
        held, self._held = self._held, None
        dropped = None
        if held is not None:
            (held_ns, held_pose), held_broke = held
            if held_broke[0] == TIME_RESET:     # went back too, and nearer the held one
                confirmed = broke is not None and broke[0] == TIME_RESET and \
                    0 <= stamp_ns - held_ns < odometry.latest_stamp_ns - stamp_ns
            else:
                alone = OdometryBuffer()
                alone.add(held_ns, *held_pose)
                confirmed = odometry_break(alone, stamp_ns, pose, tolerance_s) is None
            if confirmed:
                return Settled((held[0], sample), held_broke)
            dropped = f'{held_broke[1]}, but the next sample does not follow it'
        if broke is None:
            return Settled((sample,), dropped=dropped)
        self._held = (sample, broke)
        return Settled((), dropped=dropped)


class OdometryBuffer:
    """Odometry samples of the last ``history_s`` seconds, sorted by stamp.

    Samples may arrive out of order; they are inserted in place. Samples older
    than ``history_s`` before the newest one are dropped (``math.inf`` keeps
    everything, as the replay does for a whole bag). A sample with the stamp of
    an existing one replaces it.

    Args:
        history_s: how much odometry to keep behind the newest sample [s].
    """

    def __init__(self, history_s: float = 5.0):
        if not history_s > 0.0:
            raise ValueError(f'history_s must be positive, got {history_s}')
        self.history_s = float(history_s)
        self._stamps: List[int] = []
        self._poses: List[Pose2D] = []

    def __len__(self) -> int:
        """Return the number of samples held."""
        return len(self._stamps)

    @property
    def latest_stamp_ns(self) -> Optional[int]:
        """Stamp of the newest sample [ns], or None when empty."""
        return self._stamps[-1] if self._stamps else None

    @property
    def latest_pose(self) -> Optional[Pose2D]:
        """Pose of the newest sample, or None when empty."""
        return self._poses[-1] if self._poses else None

    @property
    def oldest_stamp_ns(self) -> Optional[int]:
        """Stamp of the oldest sample [ns], or None when empty."""
        return self._stamps[0] if self._stamps else None

    def clear(self) -> None:
        """Forget every sample."""
        self._stamps.clear()
        self._poses.clear()

    def add(self, stamp_ns: int, x: float, y: float, yaw: float) -> None:
        """Insert the pose ``(x [m], y [m], yaw [rad])`` measured at ``stamp_ns``."""
        stamp_ns = int(stamp_ns)
        pose = (float(x), float(y), float(yaw))
        i = bisect.bisect_left(self._stamps, stamp_ns)
        if i < len(self._stamps) and self._stamps[i] == stamp_ns:
            self._poses[i] = pose
        else:
            self._stamps.insert(i, stamp_ns)
            self._poses.insert(i, pose)
        if math.isfinite(self.history_s):
            horizon = self._stamps[-1] - int(self.history_s * NS_PER_S)
            drop = bisect.bisect_left(self._stamps, horizon)
            if drop:
                del self._stamps[:drop]
                del self._poses[:drop]

    def nearest_ns(self, stamp_ns: int) -> Optional[int]:
        """Return the time [ns] from ``stamp_ns`` to the nearest sample (None: no sample)."""
        stamps = self._stamps
        i = bisect.bisect_left(stamps, stamp_ns)
        return min((abs(stamps[k] - stamp_ns) for k in (i - 1, i) if 0 <= k < len(stamps)),
                   default=None)

    def time_jumped_back(self, stamp_ns: int, limit_s: float) -> bool:
        """Return True when ``stamp_ns`` is older than the newest sample by more than ``limit_s``.

        Such a stamp means the clock was reset (a bag restarted, a simulator
        reset), not that a sample came late; the caller should :meth:`clear`
        the buffer and reset its frame-pair state.
        """
        latest = self.latest_stamp_ns
        return latest is not None and latest - int(stamp_ns) > limit_s * NS_PER_S

    def pose_at(self, stamp_ns: int, tolerance_s: float) -> Optional[Pose2D]:
        """Return the pose at ``stamp_ns``, or None when no odometry is close enough.

        Between two samples, x and y are interpolated linearly and yaw along
        the shorter arc of the circle, provided the nearer of the two samples
        is within ``tolerance_s`` (a gap in the odometry is not bridged).
        Before the first or after the last sample, that sample is used if it
        is within ``tolerance_s``.

        Args:
            stamp_ns: query time [ns].
            tolerance_s: largest distance in time to a usable sample [s].
        Returns:
            ``(x_m, y_m, yaw_rad)`` (an interpolated yaw is wrapped into [-pi, pi)),
            or None.
        """
        stamps = self._stamps
        if not stamps:
            return None
        stamp_ns = int(stamp_ns)
        tolerance_ns = tolerance_s * NS_PER_S
        i = bisect.bisect_left(stamps, stamp_ns)
        if i < len(stamps) and stamps[i] == stamp_ns:
            return self._poses[i]
        if i == 0 or i == len(stamps):
            j = 0 if i == 0 else len(stamps) - 1
            return self._poses[j] if abs(stamps[j] - stamp_ns) <= tolerance_ns else None
        t0, t1 = stamps[i - 1], stamps[i]
        if min(stamp_ns - t0, t1 - stamp_ns) > tolerance_ns:
            return None
        a = (stamp_ns - t0) / (t1 - t0)
        (x0, y0, yaw0), (x1, y1, yaw1) = self._poses[i - 1], self._poses[i]
        yaw = wrap_angle(yaw0 + a * wrap_angle(yaw1 - yaw0))
        return (x0 + a * (x1 - x0), y0 + a * (y1 - y0), yaw)
