"""The node's ROS-free rules (:mod:`ipt_nav.supervision`), without a ROS context."""

import math
import threading
import time
from types import SimpleNamespace

import numpy as np
import pytest

from ipt_nav.steering import STOP, Command
from ipt_nav.supervision import (LEVEL_ERROR, LEVEL_OK, LEVEL_WARN, Arrival, LatestOnly,
                                 scan_fields, status_level, watchdog_reason)


def _reader(box):
    """Start ``box.get()`` in a daemon thread; return the thread and the list it fills.

    A get() that never returns then fails its test instead of hanging it.
    """
    got = []
    reader = threading.Thread(target=lambda: got.append(box.get()), daemon=True)
    reader.start()
    return reader, got


def _get(box):
    """``box.get()``, failing after 2 s instead of blocking for ever."""
    reader, got = _reader(box)
    reader.join(2.0)
    assert got, 'get() did not return'
    return got[0]


def test_latest_only_keeps_the_newest_and_counts_drops():
    box = LatestOnly()
    for item in range(3):
        box.put(item)
    assert _get(box) == 2 and box.dropped == 2
    reader, got = _reader(box)
    box.put('x')
    reader.join(2.0)
    assert got == ['x']
    box.put('y')
    box.close()
    assert _get(box) is None


def test_watchdog_reason_names_the_stale_input():
    assert watchdog_reason(0.1, 0.2, 1.0, '/img', '/odom') is None
    assert watchdog_reason(1.0, 1.0, 1.0, '/img', '/odom') is None    # the largest age allowed
    assert watchdog_reason(None, 0.2, 1.0, '/img', '/odom') == 'no image received yet on /img'
    assert 'odometry on /odom is 1.50 s old' in watchdog_reason(0.1, 1.5, 1.0, '/img', '/odom')
    assert 'image on /img is 2.00 s old' in watchdog_reason(2.0, 1.5, 1.0, '/img', '/odom')


def test_scan_fields_follow_rep117():
    edges = np.linspace(-math.pi / 2, math.pi / 2, 5)
    occ = SimpleNamespace(  # the Occupancy fields scan_fields reads
        sector_edges_rad=edges, sector_centres_rad=0.5 * (edges[:-1] + edges[1:]),
        counts=np.array([0, 3, 0, 1]),
        laser_ranges=lambda: np.array([np.nan, 0.8, np.inf, 0.005], np.float32))
    f = scan_fields(occ, 1.5)
    # Beam i at the centre of sector i.
    assert f['angle_min'] == pytest.approx(-3 * math.pi / 8)
    assert f['angle_max'] == pytest.approx(3 * math.pi / 8)
    assert f['angle_increment'] == pytest.approx(math.pi / 4)
    ranges = np.array(f['ranges'])
    assert np.isnan(ranges[0]) and ranges[1] == pytest.approx(0.8) and np.isposinf(ranges[2])
    # A remembered contact under the robot is a measurement, not below range_min.
    assert ranges[3] == pytest.approx(0.005) and f['range_min'] <= ranges[3]
    assert list(f['intensities']) == [0.0, 3.0, 0.0, 1.0]
    assert f['range_max'] == 1.5
    # All beams come from one image at once: no time between beams or scans to report.
    assert f['time_increment'] == 0.0 and f['scan_time'] == 0.0


def test_a_stop_or_a_turn_on_the_spot_is_never_ok():
    drive, turn = Command(0.04, 0.1, False), Command(0.0, 0.3, False)
    assert status_level('ok', drive) == LEVEL_OK
    assert status_level('ok', turn) == status_level('accumulating', STOP) == LEVEL_WARN
    assert status_level('first_frame', drive) == LEVEL_OK
    assert status_level('blocked', STOP) == LEVEL_WARN
    assert status_level('bad_image', STOP) == status_level('stalled', STOP) == LEVEL_ERROR


@pytest.mark.parametrize('status', ['bad_image', 'bad_pose', 'bad_camera_info', 'no_view',
                                    'stalled', 'unpaired', 'blind'])
def test_failures_that_stop_the_robot_are_errors_as_the_readme_says(status):
    # Not only WARN, as for a plain stop: a mount that sees no floor, frames that cannot be
    # paired and a blind camera need someone to look.
    assert status_level(status, STOP) == LEVEL_ERROR
    assert status_level(status, Command(0.04, 0.0, False)) == LEVEL_ERROR


@pytest.mark.parametrize('status', ['turning', 'no_parallax', 'too_few_features', 'late_frame',
                                    'duplicate_frame'])
def test_waiting_statuses_are_warnings(status):
    assert status_level(status, STOP) == LEVEL_WARN
    assert status_level(status, Command(0.04, 0.0, False)) == LEVEL_WARN


def test_arrival_age_is_the_larger_of_node_and_wall_time(monkeypatch):
    wall_ns = [5_000_000_000]
    monkeypatch.setattr('ipt_nav.supervision.time.monotonic_ns', lambda: wall_ns[0])
    rx = Arrival()
    assert rx.age_s(0) is None
    rx.mark(100_000_000_000)
    assert rx.age_s(100_500_000_000) == pytest.approx(0.5)     # simulated clock runs
    wall_ns[0] += 3_000_000_000                                 # its clock stopped, the wall not
    assert rx.age_s(100_500_000_000) == pytest.approx(3.0)
    rx.forget()
    assert rx.age_s(100_500_000_000) is None


class _CountingCondition(threading.Condition):
    """A condition that counts the calls of :meth:`wait` (made with its lock held)."""

    def __init__(self):
        super().__init__()
        self.waits = 0

    def wait(self, timeout=None):
        self.waits += 1
        return super().wait(timeout)


def test_close_wakes_every_waiting_reader():
    box = LatestOnly()
    box._cond = _CountingCondition()
    readers = [_reader(box) for _ in range(2)]
    deadline, waits = time.monotonic() + 10.0, 0
    while waits < 2 and time.monotonic() < deadline:    # both wait in get(), the lock released
        threading.Event().wait(0.001)
        with box._cond:
            waits = box._cond.waits
    assert waits == 2
    box.close()
    for reader, _ in readers:
        reader.join(2.0)
    assert [got for _, got in readers] == [[None], [None]]
