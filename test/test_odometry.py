"""Odometry buffer: interpolation, yaw wrap, tolerance, ordering, history."""

import math

import pytest

from ipt_nav.odometry import (POSE_JUMP, TIME_RESET, BreakCheck, OdometryBuffer, late_stray,
                              odometry_break, wrap_angle)

S = 1_000_000_000


def buffer(samples, history_s=5.0):
    odo = OdometryBuffer(history_s)
    for sample in samples:
        odo.add(*sample)
    return odo


def test_linear_interpolation_and_exact_stamps():
    odo = buffer([(10 * S, 3.0, 5.0, 0.2), (11 * S, 4.0, 3.0, 0.6)])
    assert odo.pose_at(10 * S + S // 4, 0.3) == pytest.approx((3.25, 4.5, 0.3))
    assert odo.pose_at(11 * S, 0.0) == (4.0, 3.0, 0.6)
    assert odo.pose_at(10 * S, 0.0) == (3.0, 5.0, 0.2)


def test_yaw_interpolates_along_the_short_arc_across_pi():
    odo = buffer([(0, 0.0, 0.0, 3.0), (S, 0.0, 0.0, -3.0)])
    gap = 2 * math.pi - 6.0                            # short arc from 3.0 to -3.0
    assert odo.pose_at(S // 2, 1.0)[2] == pytest.approx(-math.pi)
    assert odo.pose_at(S // 4, 1.0)[2] == pytest.approx(3.0 + gap / 4)
    assert odo.pose_at(3 * S // 4, 1.0)[2] == pytest.approx(wrap_angle(3.0 + 3 * gap / 4))


def test_outside_the_buffer_the_nearest_sample_within_tolerance():
    odo = buffer([(10 * S, 1.0, 2.0, 0.3), (11 * S, 2.0, 2.0, 0.3)])
    assert odo.pose_at(10 * S - S // 10, 0.2) == (1.0, 2.0, 0.3)
    assert odo.pose_at(11 * S + S // 10, 0.2) == (2.0, 2.0, 0.3)
    assert odo.pose_at(10 * S - S // 2, 0.2) is None
    assert odo.pose_at(11 * S + S // 2, 0.2) is None


def test_a_sample_exactly_tolerance_s_away_is_used():
    odo = buffer([(10 * S, 1.0, 2.0, 0.3), (11 * S, 2.0, 2.0, 0.3)])
    assert odo.pose_at(10 * S - S // 5, 0.2) == (1.0, 2.0, 0.3)
    assert odo.pose_at(11 * S + S // 5, 0.2) == (2.0, 2.0, 0.3)
    assert odo.pose_at(11 * S + S // 5 + 1, 0.2) is None
    # Between two samples, the nearer one exactly tolerance_s away.
    odo.add(12 * S, 3.0, 2.0, 0.3)
    assert odo.pose_at(11 * S + S // 5, 0.2) == pytest.approx((2.2, 2.0, 0.3))
    assert odo.pose_at(11 * S + S // 5 + 1, 0.2) is None


def test_a_gap_in_the_odometry_is_not_bridged():
    odo = buffer([(0, 0.0, 0.0, 0.0), (4 * S, 4.0, 0.0, 0.0)])
    assert odo.pose_at(2 * S, 0.2) is None
    assert odo.pose_at(S // 10, 0.2) == pytest.approx((0.1, 0.0, 0.0))
    assert odo.pose_at(4 * S - S // 10, 0.2) == pytest.approx((3.9, 0.0, 0.0))


def test_out_of_order_samples_are_sorted_and_duplicates_replace():
    odo = buffer([(2 * S, 2.0, 0.0, 0.0), (0, 0.0, 0.0, 0.0), (S, 5.0, 0.0, 0.0)])
    assert odo.latest_stamp_ns == 2 * S and odo.oldest_stamp_ns == 0
    odo.add(S, 1.0, 0.0, 0.0)
    assert len(odo) == 3
    assert odo.pose_at(S // 2, 1.0) == pytest.approx((0.5, 0.0, 0.0))
    assert odo.pose_at(3 * S // 2, 1.0) == pytest.approx((1.5, 0.0, 0.0))


def test_history_drops_old_samples_and_detects_time_jumps():
    odo = buffer([(k * S, float(k), 0.0, 0.0) for k in range(10)], history_s=2.0)
    assert odo.oldest_stamp_ns == 7 * S and len(odo) == 3
    assert odo.pose_at(5 * S, 0.2) is None
    assert not odo.time_jumped_back(8 * S, 1.0) and not odo.time_jumped_back(9 * S, 0.0)
    assert odo.time_jumped_back(8 * S - 1, 1.0) and odo.time_jumped_back(9 * S - 1, 0.0)
    odo.clear()
    assert len(odo) == 0 and odo.latest_stamp_ns is None and odo.pose_at(0, 10.0) is None
    assert not odo.time_jumped_back(0, 0.0)


def test_unlimited_history_keeps_everything():
    odo = buffer([(k * 100 * S, float(k), 0.0, 0.0) for k in range(50)], history_s=math.inf)
    assert len(odo) == 50 and odo.pose_at(0, 0.0) == (0.0, 0.0, 0.0)


def test_invalid_history():
    with pytest.raises(ValueError, match='history_s'):
        OdometryBuffer(0.0)
    assert OdometryBuffer(0.5).history_s == 0.5


def test_wrap_angle():
    assert wrap_angle(math.pi) == pytest.approx(-math.pi)
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-0.5) == pytest.approx(-0.5)


def test_odometry_breaks_at_clock_resets_and_pose_jumps_not_at_motion():
    buf = OdometryBuffer()
    assert odometry_break(buf, 0, (5.0, 5.0, 3.0), 0.2) is None      # nothing to break yet
    buf.add(1_000_000_000, 1.0, 0.0, 3.1)
    ms = 1_000_000
    for stamp, pose, kind in [
            (1_000 * ms - 150 * ms, (1.0, 0.0, 3.1), None),        # late, within 0.2 s
            (1_000 * ms - 250 * ms, (1.0, 0.0, 3.1), TIME_RESET),  # older: the clock went back
            (1_050 * ms, (1.2, 0.0, 3.1), None),                   # 4 m/s
            (1_050 * ms, (1.3, 0.0, 3.1), POSE_JUMP),              # 6 m/s
            (1_050 * ms, (1.0, 0.09, 3.1), None),                  # 1.8 m/s, but under 0.1 m
            (1_010 * ms, (1.0, 0.09, 3.1), None),                  # 9 m/s, but under 0.1 m
            (1_010 * ms, (1.0, 0.0, 2.7), None),                   # 40 rad/s, but under 0.5 rad
            (1_050 * ms, (1.0, 0.0, -3.0), None),                  # 0.18 rad across +-pi
            (1_050 * ms, (1.0, 0.0, 2.5), POSE_JUMP),              # 0.6 rad in 50 ms
            (1_010 * ms, (1.0, 0.11, 3.1), POSE_JUMP),             # 0.11 m at 11 m/s
            (1_100 * ms, (1.0, 0.0, 2.4), POSE_JUMP),              # 0.7 rad at 7 rad/s
            (1_200 * ms, (1.0, 0.0, 2.4), None),                   # 0.7 rad at 3.5 rad/s
            (3_000 * ms, (1.0, 0.0, 0.0), None)]:                  # 3.1 rad in 2 s: turning
        broke = odometry_break(buf, stamp, pose, 0.2)
        assert (broke and broke[0]) == kind, (stamp, pose)
    assert 'went back by 0.250 s' in odometry_break(buf, 750 * ms, (1.0, 0.0, 3.1), 0.2)[1]


def test_steps_and_turns_are_measured_from_the_newest_pose_wherever_it_lies():
    buf = OdometryBuffer()
    buf.add(S, -2.0, -1.5, 0.4)
    ms = 1_000_000
    for pose, kind in [((-2.0, -1.5, 0.4), None), ((-2.05, -1.46, 0.0), None),
                       ((-2.0, -1.61, 0.4), POSE_JUMP), ((-1.89, -1.5, 0.4), POSE_JUMP),
                       ((-2.0, -1.5, -0.2), POSE_JUMP)]:
        broke = odometry_break(buf, S + 10 * ms, pose, 0.2)
        assert (broke and broke[0]) == kind, pose


def test_a_sample_at_the_newest_stamp_that_jumps_breaks_and_one_that_refines_it_does_not():
    # No time between the two: any step is infinitely fast, a jump once over ODOM_JUMP_M or
    # ODOM_JUMP_RAD, as it is 1 ns later (else it would replace the newest pose unchecked).
    buf = OdometryBuffer()
    buf.add(1_000_000_000, 1.0, 0.0, 0.0)
    for pose, kind in [((6.0, 0.0, 0.0), POSE_JUMP), ((1.0, 0.0, 3.0), POSE_JUMP),
                       ((1.05, 0.0, 0.1), None)]:
        for stamp in (1_000_000_000, 1_000_000_001):
            broke = odometry_break(buf, stamp, pose, 0.2)
            assert (broke and broke[0]) == kind, (stamp, pose)


def _settle_all(samples, tolerance_s=0.2):
    """Feed (stamp_s, x_m) samples through a BreakCheck as the node does.

    Return the histories (one per epoch, as lists of stamps [s]), the breaks and the drop
    count.
    """
    check, histories, breaks, dropped = BreakCheck(), [OdometryBuffer(math.inf)], [], 0
    for t, x in samples:
        settled = check.settle(histories[-1], int(t * S), (x, 0.0, 0.0), tolerance_s)
        if settled.broke is not None:
            breaks.append(settled.broke[0])
            histories.append(OdometryBuffer(math.inf))
        settled.add_to(histories[-1])
        dropped += settled.dropped is not None
    stamps = [[t for t, _ in samples if h.pose_at(int(t * S), 0.0) is not None]
              for h in histories]
    return stamps, breaks, dropped


def test_a_break_counts_once_the_next_sample_follows_it():
    motion = [(1.0, 0.0), (1.05, 0.01)]
    # Time went back, and the next sample too: a clock reset, both samples in the new epoch.
    stamps, breaks, dropped = _settle_all(motion + [(0.2, 0.0), (0.25, 0.0)])
    assert breaks == [TIME_RESET] and stamps == [[1.0, 1.05], [0.2, 0.25]] and not dropped
    # Back by 0.55 s, the next sample 0.05 s on from it: nearer the held sample than the
    # history's newest, and at the held sample's very stamp too.
    for after in (0.55, 0.5):
        stamps, breaks, dropped = _settle_all(motion + [(0.5, 0.0), (after, 0.0)])
        assert breaks == [TIME_RESET] and stamps[0] == [1.0, 1.05] and not dropped
    # One sample late by more than the tolerance, the next one newer: it was late, dropped.
    stamps, breaks, dropped = _settle_all(motion + [(0.7, 0.0), (1.1, 0.02)])
    assert not breaks and stamps == [[1.0, 1.05, 1.1]] and dropped == 1
    # A stray far back, then a sample a little late that does not follow it: no reset.
    stamps, breaks, dropped = _settle_all(motion + [(0.3, 0.0), (0.8, 0.01), (1.1, 0.02)])
    assert not breaks and stamps == [[1.0, 1.05, 1.1]] and dropped == 2
    # A pose jump the next sample goes on from: a driver restart.
    stamps, breaks, dropped = _settle_all(motion + [(1.1, 3.0), (1.15, 3.01)])
    assert breaks == [POSE_JUMP] and stamps == [[1.0, 1.05], [1.1, 1.15]] and not dropped
    # An outlier: the next sample is back on the old track.
    stamps, breaks, dropped = _settle_all(motion + [(1.1, 3.0), (1.15, 0.02)])
    assert not breaks and stamps == [[1.0, 1.05, 1.15]] and dropped == 1
    # A jump of 0.3 m, which the next sample could continue from either side: a break, so
    # that no pair spans it.
    stamps, breaks, dropped = _settle_all(motion + [(1.1, 0.31), (1.15, 0.32)])
    assert breaks == [POSE_JUMP] and not dropped
    # An outlier followed by another: the first is dropped, the second held in its place.
    stamps, breaks, dropped = _settle_all(motion + [(1.1, 3.0), (1.15, -3.0), (1.2, -3.0)])
    assert breaks == [POSE_JUMP] and stamps == [[1.0, 1.05], [1.15, 1.2]] and dropped == 1


def test_a_late_sample_off_the_poses_around_it_is_a_stray():
    motion = [(0.9, 0.0), (0.95, 0.01), (1.0, 0.02)]
    # Late within the tolerance, 5 m off the poses 0.02 s either side: dropped, where it
    # would have put x = 2.5 m into the interpolation at 0.96 s.
    stamps, breaks, dropped = _settle_all(motion + [(0.97, 5.0), (1.05, 0.03)])
    assert not breaks and stamps == [[0.9, 0.95, 1.0, 1.05]] and dropped == 1
    # Late and on the track: taken.
    stamps, breaks, dropped = _settle_all(motion + [(0.97, 0.014), (1.05, 0.03)])
    assert not breaks and stamps == [[0.9, 0.95, 1.0, 0.97, 1.05]] and not dropped
    # Off by what the robot could drive in the 0.02 s to its nearer neighbour at 5 m/s: taken.
    stamps, _, dropped = _settle_all(motion + [(0.97, 0.11), (1.05, 0.03)])
    assert 0.97 in stamps[0] and not dropped
    # Before the oldest sample, against it.
    stamps, _, dropped = _settle_all(motion + [(0.85, 3.0), (0.88, 0.0)])
    assert stamps == [[0.9, 0.95, 1.0, 0.88]] and dropped == 1
    # A late stray does not settle a held jump: the sample after it does.
    stamps, breaks, dropped = _settle_all(motion + [(1.05, 3.0), (0.97, 5.0), (1.1, 3.01)])
    assert breaks == [POSE_JUMP] and stamps == [[0.9, 0.95, 1.0], [1.05, 1.1]] and dropped == 1


def test_a_late_sample_that_replaces_an_older_one_is_checked_too():
    check, history = BreakCheck(), buffer([(int(0.9 * S), 0.0, 0.0, 0.0),
                                           (int(1.0 * S), 0.02, 0.0, 0.0)], math.inf)
    settled = check.settle(history, int(0.9 * S), (4.0, 0.0, 0.0), 0.2)
    assert settled.samples == () and 'late odometry sample is 4.00 m' in settled.dropped
    settled = check.settle(history, int(0.9 * S), (0.001, 0.0, 0.2), 0.2)
    assert settled.samples == ((int(0.9 * S), (0.001, 0.0, 0.2)),) and settled.dropped is None


def test_a_late_sample_is_judged_over_the_time_to_its_nearer_neighbour():
    history = buffer([(0, 0.0, 0.0, 0.0), (10 * S, 0.0, 0.0, 0.0)], math.inf)
    assert history.nearest_ns(int(0.01 * S)) == int(0.01 * S)
    assert history.nearest_ns(int(9.5 * S)) == int(0.5 * S)
    assert history.nearest_ns(11 * S) == S and history.nearest_ns(-S) == S
    assert OdometryBuffer().nearest_ns(0) is None
    # 0.3 m off 0.01 s after a sample is no motion, however far the newest sample is.
    assert '0.30 m' in late_stray(history, int(0.01 * S), (0.3, 0.0, 0.0))
