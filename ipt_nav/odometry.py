"""Time-indexed buffer of planar odometry poses with interpolation.

Poses are base_link in the odometry frame, ``(x_m, y_m, yaw_rad)``, the
:data:`ipt_nav.geometry.Pose2D` convention. Stamps are integer nanoseconds.
"""

import bisect
import math
from typing import List, Optional

from ipt_nav.geometry import Pose2D, wrap_angle

NS_PER_S = 1e9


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
