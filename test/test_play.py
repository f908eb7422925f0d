"""``ipt_nav play``: a bag's messages over real DDS topics, in a process of its own."""

import io
import itertools
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from bagutil import IMAGE, INFO, ODOM, stamp, write_scene_bag
from cliutil import one_error_line
from ipt_nav import player
from ipt_nav.bag import BagReader, BagWriter, typestore as bag_typestore
from ipt_nav.cli import build_parser
from ipt_nav.player import (LOOP_GAP_NS, SETTLE_S, PlayError, _progress_text, _wait_for_discovery,
                            largest_log_gap, looped, paced, parse_remaps, rclpy_type,
                            remap_topics, select_topics, to_rclpy)
from ros_helpers import NS, NodeProcess, ros_env, unique_domain_id

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(ROOT, 'bags', 'sample')


def _stamp_ns(msg):
    """Header stamp of ``msg`` [ns]; for a Clock its clock."""
    t = msg.clock if hasattr(msg, 'clock') else msg.header.stamp
    return t.sec * NS + t.nanosec


class Listener(Node):
    """Subscribes to ``topics`` (name: type name) and keeps what arrives, in order."""

    def __init__(self, topics, best_effort=(), **kwargs):
        super().__init__('ipt_nav_play_listener', **kwargs)
        self.received = {t: [] for t in topics}
        for topic, msgtype in topics.items():
            qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT
                             if topic in best_effort else ReliabilityPolicy.RELIABLE)
            self.create_subscription(rclpy_type(msgtype), topic,
                                     lambda msg, t=topic: self.received[t].append(msg), qos)
        self.executor_ = SingleThreadedExecutor(context=self.context)
        self.executor_.add_node(self)

    def spin_while(self, predicate, timeout_s):
        end = time.monotonic() + timeout_s
        while predicate() and time.monotonic() < end:
            self.executor_.spin_once(timeout_sec=0.02)

    def close(self):
        self.executor_.remove_node(self)
        self.executor_.shutdown()
        self.destroy_node()


@pytest.fixture
def listener_on():
    made = []

    def make(topics, **kw):
        context = Context()
        rclpy.init(context=context, domain_id=unique_domain_id(1))
        node = Listener(topics, context=context, **kw)
        made.append((node, context))
        return node
    yield make
    for node, context in made:
        node.close()
        rclpy.try_shutdown(context=context)


def _default_sigint():
    # A suite started in the background (``pytest &``) ignores SIGINT, and so would the player.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_play(*args):
    return subprocess.Popen([sys.executable, '-m', 'ipt_nav', 'play', *map(str, args)],
                            cwd=ROOT, env=ros_env(unique_domain_id(1)), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=_default_sigint)


def play_to(listener, *args, timeout_s=60.0):
    """Run ``ipt_nav play ARGS`` while ``listener`` spins; return (exit code, stderr, wall s)."""
    start = time.monotonic()
    proc = start_play(*args)
    listener.spin_while(lambda: proc.poll() is None, timeout_s)
    listener.spin_while(lambda: True, 0.3)          # the last messages in flight
    if proc.poll() is None:
        proc.kill()
    _, err = proc.communicate(timeout=10)
    return proc.returncode, err, time.monotonic() - start


def test_every_message_arrives_in_order_with_its_stamp(listener_on):
    with BagReader(SAMPLE) as reader:
        topics = dict(reader.topics)
        recorded = {t: [m.stamp_ns for m in reader.messages([t])] for t in topics}
        span_s = (max(max(s) for s in recorded.values())
                  - min(min(s) for s in recorded.values())) / NS
    # A best-effort subscriber as the node's camera one: reliable publishers serve it too.
    listener = listener_on(topics, best_effort={ODOM})
    code, err, wall_s = play_to(listener, SAMPLE, '--rate', '2')
    assert code == 0, err
    total = sum(len(s) for s in recorded.values())
    assert f'{total}/{total} messages' in err        # every one published
    for topic, stamps in recorded.items():
        got = [_stamp_ns(m) for m in listener.received[topic]]
        # In order, none twice, none made up. DDS itself may lose a burst at the start
        # under load (16 of 421 /clock messages once in CI, reliable with depth 10).
        assert got == sorted(set(got)) and set(got) <= set(stamps), topic
        assert len(got) >= 0.9 * len(stamps), topic
        if topic != ODOM:           # reliable: the end is acknowledged
            assert got[-1] == stamps[-1], topic
    image = listener.received[IMAGE][0]
    assert image.encoding == 'mono8' and len(image.data) == image.step * image.height
    assert len(listener.received[INFO][0].k) == 9
    # At the recorded pace, twice as fast (plus start-up of the process and discovery).
    assert span_s / 2 - 0.2 < wall_s < span_s / 2 + 15.0
    assert 'ipt_nav play: ' in err and 'messages' in err


def test_clock_covers_a_bag_without_one_monotonically(listener_on, tmp_path):
    bag = tmp_path / 'bag'
    write_scene_bag(bag, n_frames=6)
    listener = listener_on({'/clock': 'rosgraph_msgs/msg/Clock',
                            IMAGE: 'sensor_msgs/msg/Image'})
    code, err, _ = play_to(listener, bag, '--clock', '--rate', '2', '--quiet')
    assert code == 0 and err == '', err
    clock = [_stamp_ns(m) for m in listener.received['/clock']]
    assert clock[0] == stamp(0) and clock[-1] == stamp(5)
    assert all(b >= a for a, b in zip(clock, clock[1:]))
    # Before each message and at about 40 Hz in between: 2.5 s of bag in 1.25 s.
    assert len(clock) > 6 * 3 + 30
    # Spread out, not bunched (a loaded machine may stall a tick: allow a few long gaps).
    gaps = np.diff(clock)
    assert np.count_nonzero(gaps > NS // 10) <= 0.1 * len(gaps), sorted(gaps)[-5:]
    assert [_stamp_ns(m) for m in listener.received[IMAGE]] == [stamp(i) for i in range(6)]


def test_topics_selects_and_recorded_clock_plays_as_a_topic(listener_on):
    listener = listener_on({'/clock': 'rosgraph_msgs/msg/Clock', ODOM: 'nav_msgs/msg/Odometry',
                            IMAGE: 'sensor_msgs/msg/Image'})
    code, err, _ = play_to(listener, SAMPLE, '--rate', '4', '--topics', '/clock', ODOM,
                           '--quiet')
    assert code == 0, err
    with BagReader(SAMPLE) as reader:
        clock = [m.stamp_ns for m in reader.messages(['/clock'])]
        n_odom = reader.message_counts[ODOM]
    assert [_stamp_ns(m) for m in listener.received['/clock']] == clock
    assert len(listener.received[ODOM]) == n_odom and not listener.received[IMAGE]


@pytest.mark.parametrize('args, words', [
    (['/nonexistent/bag'], 'does not exist'),
    ([SAMPLE, '--topics', '/odom', '/camera/image_rect'],
     'topic /camera/image_rect is not in bag'),
    ([SAMPLE, '--remap', '/odom'], '--remap /odom: expected FROM:=TO'),
    ([SAMPLE, '--remap', '/odom:=/a', '/nope:=/b'], '/nope:=/b: topic /nope is not in bag'),
])
def test_errors_are_one_line_and_exit_2(args, words):
    proc = start_play(*args)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert words in one_error_line(err, 'play') and out == ''


def test_a_bag_after_topics_is_taken_for_a_topic_and_the_error_says_where_it_goes(capsys):
    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args(['play', '--topics', ODOM, SAMPLE])
    assert exit_.value.code == 2
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last.startswith('ipt_nav play: error: ') and "or after '--'" in last
    args = build_parser().parse_args(['play', '--topics', ODOM, '--remap', '/a:=/b', '--', SAMPLE])
    assert (args.bag, args.topics, args.remap) == (SAMPLE, [ODOM], ['/a:=/b'])


@pytest.mark.parametrize('rate', ['0', '1e-300', '0.0009', '2e6', 'nan'])
def test_rate_outside_1e_3_to_1e6_is_an_argument_error(rate, capsys):
    # 1e-300 made the first wait overflow time.sleep (a traceback).
    with pytest.raises(SystemExit) as exit_:
        build_parser().parse_args(['play', '--rate', rate, SAMPLE])
    assert exit_.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == \
        f'ipt_nav play: error: argument --rate: expected 0.001 to 1e+06, got {rate}'
    assert [build_parser().parse_args(['play', '--rate', r, SAMPLE]).rate
            for r in ('0.001', '1e6')] == [0.001, 1e6]
    assert build_parser().parse_args(['play', SAMPLE]).rate == 1.0     # the recorded pace


def test_unreadable_bag_is_an_error(tmp_path):
    bag = tmp_path / 'bad'
    bag.mkdir()
    (bag / 'x.mcap').write_bytes(b'not an mcap file')
    proc = start_play(bag)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2 and one_error_line(err, 'play')


def test_ctrl_c_stops_cleanly(listener_on):
    listener = listener_on({ODOM: 'nav_msgs/msg/Odometry'})
    proc = start_play(SAMPLE, '--rate', '0.5')
    listener.spin_while(lambda: len(listener.received[ODOM]) < 5 and proc.poll() is None, 30.0)
    assert listener.received[ODOM], 'playing had started'
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130
    assert 'Traceback' not in err and err.strip().splitlines()[-1] == 'ipt_nav play: interrupted'


def test_the_cli_and_other_tools_load_no_rclpy():
    code = ('import sys; from ipt_nav.cli import build_parser; build_parser(); '
            'import ipt_nav.player; print("rclpy" in sys.modules)')
    out = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == 'False'


class _Graph:
    """A node and publishers whose matches follow ``matched`` (one count per poll) [fake]."""

    def __init__(self, in_graph, matched):
        self.in_graph, self.matched = in_graph, iter(matched)
        self.topic_name = '/t'

    def count_subscribers(self, topic):
        return self.in_graph

    def get_subscription_count(self):
        return next(self.matched, self.in_graph)


@pytest.mark.parametrize('in_graph, matched, polls', [(1, [1], 0), (2, [0, 1, 1, 2], 3)])
def test_discovery_settles_once_every_subscriber_is_matched(monkeypatch, in_graph, matched,
                                                            polls):
    # Subscribers can match the publishers after the publishers match them: without the
    # settle the first messages were lost on every topic now and then (2 of about 210 runs).
    slept = []
    monkeypatch.setattr(player.time, 'sleep', slept.append)
    graph = _Graph(in_graph, matched)
    _wait_for_discovery(graph, [graph], 5.0)
    assert slept == [0.02] * polls + [SETTLE_S] and SETTLE_S >= 0.2


def test_discovery_gives_up_without_a_settle_when_nobody_subscribes(monkeypatch):
    slept = []
    monkeypatch.setattr(player.time, 'sleep', slept.append)
    graph = _Graph(0, [])
    _wait_for_discovery(graph, [graph], 0.01)
    assert slept and set(slept) == {0.02}


def test_paced_keeps_the_pace_and_ticks_in_between():
    ticks, times = [], []
    start = time.monotonic()
    items = [(i * NS // 5, i) for i in range(5)]        # 0.8 s of recording
    got = []
    for log_ns, item in paced(items, rate=2.0, tick=ticks.append, tick_hz=40.0):
        times.append(time.monotonic() - start)
        got.append(item)
    assert got == [0, 1, 2, 3, 4]
    for k, t in enumerate(times):
        assert k * 0.1 - 0.01 <= t < k * 0.1 + 0.08
    assert ticks == sorted(ticks) and 0 < ticks[0] and ticks[-1] <= 4 * NS // 5
    assert 10 <= len(ticks) <= 17                       # 40 Hz over 0.4 s, less the items


def test_paced_ticks_start_a_period_after_each_item(monkeypatch):
    now = [100.0]                       # a wall clock that only the waits advance
    monkeypatch.setattr(player.time, 'monotonic', lambda: now[0])

    def wait(seconds):
        now[0] += max(seconds, 0.0)
    ticks = []
    items = [(0, 0), (NS // 10, 1), (NS // 5, 2)]
    assert [i for _, i in paced(items, wait=wait, tick=ticks.append, tick_hz=40.0)] == [0, 1, 2]
    # 40 Hz between the items, none at an item's own time (its clock goes out with it).
    ms = [round(t / 1e6) for t in ticks]
    assert ms == [25, 50, 75, 125, 150, 175]
    # At twice the pace, a tick 25 ms of wall time in is 50 ms into the recording.
    ticks.clear()
    assert len(list(paced(items, rate=2.0, wait=wait, tick=ticks.append, tick_hz=40.0))) == 3
    assert [round(t / 1e6) for t in ticks] == [50, 150]


def test_to_rclpy_converts_nested_and_array_fields():
    with BagReader(SAMPLE) as reader:
        info = next(m.msg for m in reader.messages([INFO]))
        odom = next(m.msg for m in reader.messages([ODOM]))
    out = to_rclpy(info)
    assert list(out.k) == list(info.k) and out.header.frame_id == info.header.frame_id
    out = to_rclpy(odom)
    assert out.pose.pose.position.x == odom.pose.pose.position.x
    assert list(out.pose.covariance) == list(odom.pose.covariance)


def test_to_rclpy_converts_fixed_size_uint8_arrays():
    # A UUID (uint8[16]), as in the action status topics of any 'ros2 bag record -a'.
    types = bag_typestore().types
    uuid = types['unique_identifier_msgs/msg/UUID'](uuid=np.arange(16, dtype=np.uint8))
    status = types['action_msgs/msg/GoalStatus'](
        goal_info=types['action_msgs/msg/GoalInfo'](
            goal_id=uuid, stamp=types['builtin_interfaces/msg/Time'](sec=1, nanosec=2)),
        status=2)
    out = to_rclpy(types['action_msgs/msg/GoalStatusArray'](status_list=[status]))
    assert list(out.status_list[0].goal_info.goal_id.uuid) == list(range(16))
    assert out.status_list[0].status == 2 and out.status_list[0].goal_info.stamp.nanosec == 2


def test_the_node_driven_by_play_drives(listener_on, tmp_path):
    listener = listener_on({'/cmd_vel': 'geometry_msgs/msg/Twist'})
    node = NodeProcess(
        sys.executable, ['-c', 'import sys; from ipt_nav.node import main; sys.exit(main())',
                         '--ros-args', '--params-file',
                         os.path.join(ROOT, 'config', 'ipt_nav.yaml'), '-p', 'use_sim_time:=true'],
        ros_env(unique_domain_id(1)), tmp_path / 'node.log')
    try:
        listener.spin_while(lambda: not listener.received['/cmd_vel'], 30.0)
        assert listener.received['/cmd_vel'], node.log()
        before = len(listener.received['/cmd_vel'])
        code, err, _ = play_to(listener, SAMPLE, '--rate', '2', '--quiet')
        assert code == 0, err
        during = listener.received['/cmd_vel'][before:]
        # Driving, and steering: frame pairs were processed (a creep goes straight).
        assert any(c.linear.x > 0.0 for c in during), node.log()
        assert any(c.angular.z != 0.0 for c in during)
    finally:
        node.stop()


def test_topic_selection_leaves_out_what_cannot_be_published(tmp_path):
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        writer.write_clock(stamp(0))
        tf = writer.typestore.types['tf2_msgs/msg/TFMessage'](transforms=[])
        writer.write_message('/tf', stamp(0), tf)      # no tf2_msgs for rclpy here
        writer.write_odometry(ODOM, stamp(0), (0.0, 0.0, 0.0))
    warnings = []
    with BagReader(bag) as reader:
        assert select_topics(reader, None, False, warnings.append) == ['/clock', ODOM]
        assert len(warnings) == 1 and '/tf left out' in warnings[0]
        # With --clock the player's own /clock replaces the bag's.
        assert select_topics(reader, None, True, warnings.append) == [ODOM]
        assert any('--clock publishes it' in w for w in warnings[1:])
        with pytest.raises(PlayError, match='tf2_msgs/msg/TFMessage, which cannot be'):
            select_topics(reader, ['/tf'], False, warnings.append)


def test_a_long_wait_for_the_next_message_is_warned_about_before_playing(tmp_path, monkeypatch):
    # A message logged a day late would keep the player silent for a day.
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        for t_ns in (stamp(0), stamp(0) + NS // 10, stamp(0) + 4 * NS // 10):
            writer.write_odometry(ODOM, t_ns, (0.0, 0.0, 0.0))
        writer.write_clock(stamp(0) + NS // 5)
    with BagReader(bag) as reader:
        assert largest_log_gap(reader, [ODOM, '/clock']) == (NS // 5, 3)
        assert largest_log_gap(reader, [ODOM]) == (3 * NS // 10, 2)
        assert largest_log_gap(reader, ['/clock']) == (0, 0)
    monkeypatch.setattr(player, 'GAP_WARN_S', 0.1)
    monkeypatch.setattr(player, 'DISCOVERY_S', 0.1)
    err = io.StringIO()
    player.play(str(bag), rate=1.5, progress=err)
    assert 'warning: the log times jump by 0.2 s after 3 of 4 messages: at the recorded ' \
        'pace (1.5x) that is a wait of 0.133333 s' in err.getvalue()
    quiet = io.StringIO()
    player.play(str(bag), rate=2.5, progress=quiet)
    assert 'jump' not in quiet.getvalue()


def test_a_wait_of_exactly_gap_warn_s_is_not_warned_about(tmp_path, monkeypatch):
    bag = tmp_path / 'bag'
    with BagWriter(bag) as writer:
        for t_ns in (stamp(0), stamp(0) + NS // 5):
            writer.write_odometry(ODOM, t_ns, (0.0, 0.0, 0.0))
    with BagReader(bag) as reader:      # two messages: one step
        assert largest_log_gap(reader, [ODOM]) == (NS // 5, 1)
    monkeypatch.setattr(player, 'GAP_WARN_S', 0.1)
    monkeypatch.setattr(player, 'DISCOVERY_S', 0.1)
    err = io.StringIO()
    # 0.2 s at 2x: a wait of 0.1 s. Each message counted once, the last progress line too.
    assert player.play(str(bag), rate=2.0, progress=err) == {ODOM: 2}
    assert 'jump' not in err.getvalue()
    assert err.getvalue().rstrip().endswith('2/2 messages, 0.2 s played')
    # With /clock: one at each message (here without the ticks in between).
    paced = player.paced
    monkeypatch.setattr(player, 'paced', lambda stream, rate, tick: paced(stream, rate))
    assert player.play(str(bag), rate=2.0, clock=True, progress=io.StringIO()) == \
        {ODOM: 2, '/clock': 2}


def test_loop_plays_again_until_ctrl_c_with_a_clock_that_keeps_increasing(listener_on):
    with BagReader(SAMPLE) as reader:
        stamps, log_ns = zip(*((m.stamp_ns, m.log_time_ns) for m in reader.messages([ODOM])))
    stamps = list(stamps)
    listener = listener_on({'/clock': 'rosgraph_msgs/msg/Clock', ODOM: 'nav_msgs/msg/Odometry'})
    proc = start_play(SAMPLE, '--topics', ODOM, '--clock', '--loop', '--rate', '5')
    odom = listener.received[ODOM]
    try:
        # Into the second tenth of the second pass, which the progress line shows.
        listener.spin_while(lambda: len(odom) < len(stamps) * 1.2 and proc.poll() is None, 30.0)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:     # it would loop on, publishing into the next tests
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, err
    assert 'Traceback' not in err and err.strip().splitlines()[-1] == 'ipt_nav play: interrupted'
    assert '(pass 2)' in err
    # The second pass starts over with the recorded header stamps.
    got = [_stamp_ns(m) for m in odom]
    assert len(got) > len(stamps) and got[:len(stamps)] == stamps
    assert got[len(stamps):] == stamps[:len(got) - len(stamps)]
    # /clock goes on: the second pass's first message one median period after the last.
    clock = [_stamp_ns(m) for m in listener.received['/clock']]
    assert all(b >= a for a, b in zip(clock, clock[1:]))
    gap_ns = int(np.median(np.diff(log_ns)))
    assert log_ns[-1] + gap_ns in clock and clock[-1] > log_ns[-1] + gap_ns


def test_remap_publishes_under_the_new_name_after_topic_selection(listener_on):
    listener = listener_on({ODOM: 'nav_msgs/msg/Odometry', '/robot/odom': 'nav_msgs/msg/Odometry',
                            INFO: 'sensor_msgs/msg/CameraInfo'})
    code, err, _ = play_to(listener, SAMPLE, '--rate', '8', '--topics', ODOM, INFO,
                           '--remap', f'{ODOM}:=/robot/odom', '--quiet')
    assert code == 0, err
    with BagReader(SAMPLE) as reader:
        stamps = {t: [m.stamp_ns for m in reader.messages([t])] for t in (ODOM, INFO)}
    assert [_stamp_ns(m) for m in listener.received['/robot/odom']] == stamps[ODOM]
    assert [_stamp_ns(m) for m in listener.received[INFO]] == stamps[INFO]
    assert not listener.received[ODOM]


def test_looped_shifts_each_pass_by_the_span_plus_the_median_interval():
    reads = []

    def read():
        reads.append(1)
        return iter([(100, 'a'), (100, 'b'), (130, 'c'), (150, 'd'), (170, 'e')])
    # Span 70, distinct intervals 30, 20, 20: a period of 90.
    got = list(itertools.islice(looped(read), 12))
    assert [item for _, item in got] == list('abcdeabcdeab')
    assert [t for t, _ in got] == [100, 100, 130, 150, 170, 190, 190, 220, 240, 260, 280, 280]
    assert len(reads) == 3
    lone = list(itertools.islice(looped(lambda: iter([(5, 'x')])), 3))
    assert lone == [(5, 'x'), (5 + LOOP_GAP_NS, 'x'), (5 + 2 * LOOP_GAP_NS, 'x')]
    assert list(looped(lambda: iter([]))) == []


def test_paced_ticks_keep_increasing_across_loop_passes():
    ticks, got = [], []
    items = [(0, 0), (NS // 20, 1), (NS // 10, 2)]      # a period of 0.15 s
    for log_ns, item in paced(itertools.islice(looped(lambda: iter(items)), 7),
                              tick=ticks.append, tick_hz=40.0):
        got.append((log_ns, item))
    assert got == [(k * 3 * NS // 20 + i * NS // 20, i) for k in range(3) for i in range(3)][:7]
    assert ticks == sorted(ticks) and ticks[-1] > NS // 10


def test_progress_counts_within_the_pass_when_looping():
    assert _progress_text(0, 4, 0) == 'ipt_nav play: 0/4 messages, 0.0 s played'
    assert _progress_text(4, 4, NS) == 'ipt_nav play: 4/4 messages, 1.0 s played'
    assert _progress_text(5, 4, NS) == 'ipt_nav play: 1/4 messages, 1.0 s played (pass 2)'
    assert _progress_text(12, 4, 2 * NS) == 'ipt_nav play: 4/4 messages, 2.0 s played (pass 3)'


@pytest.mark.parametrize('pairs, words', [
    (['/odom'], 'expected FROM:=TO'),
    ([':=/x'], 'expected FROM:=TO'),
    (['/odom:='], 'expected FROM:=TO'),
    (['/odom:=/a:=/b'], 'expected FROM:=TO'),
    (['/odom:=/a', '/odom:=/b'], '/odom is already remapped to /a'),
])
def test_malformed_remaps_are_errors(pairs, words):
    with pytest.raises(PlayError, match=words):
        parse_remaps(pairs)


def test_remaps_parse_into_a_mapping():
    assert parse_remaps(None) == {}
    assert parse_remaps(['/odom:=/a', '/clock:=/sim/clock', '/odom:=/a']) == {
        '/odom': '/a', '/clock': '/sim/clock'}


def test_remap_topics_renames_the_played_topics_and_checks_the_names():
    warnings = []
    with BagReader(SAMPLE) as reader:
        chosen = [ODOM, IMAGE]
        assert remap_topics(reader, chosen, {}, False, warnings.append) == {
            ODOM: ODOM, IMAGE: IMAGE}
        # A topic of the bag that is not played is only warned about.
        assert remap_topics(reader, chosen, {ODOM: '/robot/odom', INFO: '/x'}, False,
                            warnings.append) == {ODOM: '/robot/odom', IMAGE: IMAGE}
        assert warnings == [f'--remap {INFO}:=/x ignored: {INFO} is not played']
        # Two topics of one type may share a name; of two types not.
        assert remap_topics(reader, [ODOM, '/ground_truth/pose'], {ODOM: '/ground_truth/pose'},
                            False, warnings.append)[ODOM] == '/ground_truth/pose'
        for remaps, clock, words in [
                ({'/nope': '/x'}, False, r'--remap /nope:=/x: topic /nope is not in bag'),
                ({ODOM: 'odom'}, False, r'--remap /odom:=odom: .*must be absolute'),
                ({ODOM: '/a b'}, False, r'--remap /odom:=/a b: Invalid topic name'),
                ({ODOM: IMAGE}, False, f'{IMAGE} would carry both nav_msgs/msg/Odometry and '
                                       'sensor_msgs/msg/Image'),
                ({ODOM: '/clock'}, True, '/clock would carry both rosgraph_msgs/msg/Clock')]:
            with pytest.raises(PlayError, match=words):
                remap_topics(reader, chosen, remaps, clock, warnings.append)
