"""What the node decides around the pipeline, without ROS: levels, watchdog, scan, mailbox.

:mod:`ipt_nav.node` wires these to topics and timers; they import no rclpy or
message package, so they are tested without a ROS context. Diagnostic levels
are the bytes of ``diagnostic_msgs/DiagnosticStatus`` (OK 0, WARN 1, ERROR 2).
"""

import array
import threading
import time
from dataclasses import dataclass
from typing import Dict, Optional

import numpy as np

from ipt_nav.messages import NS_PER_S
from ipt_nav.pipeline import (ACCUMULATING, BAD_CAMERA_INFO, BAD_IMAGE, BAD_POSE, BLIND, BLOCKED,
                              FIRST_FRAME, NO_VIEW, OK, STALLED, UNPAIRED)
from ipt_nav.steering import Command

SCAN_RANGE_MIN_M = 0.0      # LaserScan range_min: a remembered contact may lie under the robot [m]

# The node's own statuses, beside the pipeline's.
WATCHDOG = 'watchdog'
NO_ODOMETRY = 'no_odometry'
ERROR = 'error'
STARTING = 'starting'

LEVEL_OK = b'\x00'
LEVEL_WARN = b'\x01'
LEVEL_ERROR = b'\x02'
# Pipeline statuses that mean "working as intended"; other stops are warnings,
# and node-side failures (watchdog, errors, bad input) are errors.
_STATUS_LEVELS = {OK: LEVEL_OK, FIRST_FRAME: LEVEL_OK, ACCUMULATING: LEVEL_OK,
                  BLOCKED: LEVEL_WARN, BAD_IMAGE: LEVEL_ERROR, BAD_POSE: LEVEL_ERROR,
                  NO_VIEW: LEVEL_ERROR, STALLED: LEVEL_ERROR, BAD_CAMERA_INFO: LEVEL_ERROR,
                  UNPAIRED: LEVEL_ERROR, BLIND: LEVEL_ERROR}


def status_level(status: str, command: Command) -> bytes:
    """Return the DiagnosticStatus level of a pipeline result.

    At least WARN when the base stands or turns on the spot (``command.linear_m_s == 0``),
    as while a held stop or turn lasts.
    """
    level = _STATUS_LEVELS.get(status, LEVEL_WARN)
    return LEVEL_WARN if level == LEVEL_OK and command.linear_m_s == 0.0 else level


def watchdog_reason(image_age_s: Optional[float], odom_age_s: Optional[float],
                    timeout_s: float, image_topic: str, odom_topic: str) -> Optional[str]:
    """Return why the inputs are stale, or None when both are fresh.

    Args:
        image_age_s, odom_age_s: age of the last image / odometry message [s],
            None when none has arrived yet.
        timeout_s: largest acceptable age [s].
    """
    for what, topic, age_s in (('image', image_topic, image_age_s),
                               ('odometry', odom_topic, odom_age_s)):
        if age_s is None:
            return f'no {what} received yet on {topic}'
        if age_s > timeout_s:
            return f'last {what} on {topic} is {age_s:.2f} s old (watchdog_timeout_s ' \
                   f'{timeout_s:g} s)'
    return None


class Arrival:
    """When a topic last delivered a message, on the node clock and on the wall clock.

    The age is the larger of the two: node time honours ``use_sim_time``, wall
    time still runs when a simulation or a bag stops publishing its clock.
    """

    def __init__(self):
        self.node_ns: Optional[int] = None
        self.wall_ns: Optional[int] = None

    def mark(self, node_ns: int) -> None:
        """Record an arrival at node time ``node_ns`` [ns] (and now on the wall clock)."""
        self.node_ns, self.wall_ns = node_ns, time.monotonic_ns()

    def forget(self) -> None:
        """Behave as if nothing had arrived yet (the node clock went back)."""
        self.node_ns = self.wall_ns = None

    def age_s(self, node_now_ns: int) -> Optional[float]:
        """Age of the last arrival [s], None before the first."""
        if self.node_ns is None:
            return None
        return max(node_now_ns - self.node_ns, time.monotonic_ns() - self.wall_ns) / NS_PER_S


def scan_fields(occupancy, range_max_m: float) -> Dict[str, object]:
    """Return the LaserScan fields of a polar histogram, REP-117 style.

    One range per sector (nearest contact, +inf observed free, NaN unobserved),
    beam i at the centre of sector i: ``angle_min`` is the first sector's centre,
    ``angle_increment`` the sector width and ``angle_max`` the last centre.
    ``intensities`` hold the contact-point counts per sector.

    Args:
        occupancy: an :class:`ipt_nav.occupancy.Occupancy` with S sectors.
        range_max_m: the ROI radius [m].
    """
    ranges = occupancy.laser_ranges()
    edges, centres = occupancy.sector_edges_rad, occupancy.sector_centres_rad
    return dict(angle_min=float(centres[0]), angle_max=float(centres[-1]),
                angle_increment=float(edges[-1] - edges[0]) / len(ranges),
                time_increment=0.0, scan_time=0.0, range_min=SCAN_RANGE_MIN_M,
                range_max=float(range_max_m), ranges=array.array('f', ranges.tobytes()),
                intensities=array.array('f', occupancy.counts.astype(np.float32).tobytes()))


@dataclass(frozen=True)
class Decision:
    """A command with why it was chosen.

    Attributes:
        command: velocity command in base_link.
        status: a pipeline status or one of the node's (watchdog, no_odometry, error).
        reason: one human-readable sentence.
        level: DiagnosticStatus level (bytes).
    """

    command: Command
    status: str
    reason: str
    level: bytes


class LatestOnly:
    """Single-slot mailbox between threads: a new item replaces an unread one.

    ``dropped`` counts the items replaced before they were taken.
    """

    def __init__(self):
        self._cond = threading.Condition()
        self._item = None
        self._closed = False
        self.dropped = 0

    def put(self, item) -> None:
        """Offer ``item`` (not None), replacing an unread one."""
        with self._cond:
            if self._item is not None:
                self.dropped += 1
            self._item = item
            self._cond.notify()

    def get(self):
        """Wait for an item and return it; return None once :meth:`close` was called."""
        with self._cond:
            while self._item is None and not self._closed:
                self._cond.wait()
            if self._closed:
                return None
            item, self._item = self._item, None
            return item

    def close(self) -> None:
        """Make every present and future :meth:`get` return None."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
