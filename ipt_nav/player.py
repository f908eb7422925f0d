"""``ipt_nav play``: publish a rosbag2 bag over DDS at its recorded pace, like ``ros2 bag play``.

Besides ``node.py`` (and ``sim/ros_loop.py``) this is the only module importing
rclpy, and it does so only inside the functions that publish, so that
``ipt_nav`` and its other sub-commands run without ROS. The message classes
come from the rclpy message packages found by type name
(``sensor_msgs/msg/Image`` -> ``sensor_msgs.msg.Image``): any type whose
package is importable can be played.
"""

import argparse
import importlib
import sys
import time
from typing import Callable, Dict, Iterable, Iterator, List, Optional, Sequence, Tuple, TypeVar

import numpy as np

from ipt_nav.bag import CLOCK_TYPE, BagError, BagReader
from ipt_nav.messages import ACK_TIMEOUT_S, NS_PER_S, ns_to_stamp_fields
from ipt_nav.params import in_range
from ipt_nav.progress import ProgressLine, print_error

PROG = 'ipt_nav play'
CLOCK_TOPIC = '/clock'
# --rate: a slower one made a wait overflow time.sleep (1e-300 is 1e300 times the recording).
RATE_RANGE = (1e-3, 1e6)
CLOCK_RATE_HZ = 40.0        # /clock between messages with --clock (ros2 bag play's default)
QOS_DEPTH = 10
DISCOVERY_S = 5.0           # at most this long for the publishers to match their subscribers
SETTLE_S = 0.5              # after the match, for the subscribers to match the publishers too
LOOP_GAP_NS = NS_PER_S      # between --loop passes of a bag whose messages share one log time
GAP_WARN_S = 10.0           # a wait longer than this for the next message is warned about [s]

T = TypeVar('T')

_TYPES: Dict[str, type] = {}


class PlayError(Exception):
    """The bag cannot be played as asked; the message is one line naming the problem."""


def rclpy_type(msgtype: str) -> type:
    """Return the rclpy class of a type name like ``'sensor_msgs/msg/Image'``.

    Raises:
        ImportError, AttributeError, ValueError: no such class in this Python.
    """
    if msgtype not in _TYPES:
        package, kind, name = msgtype.split('/')
        _TYPES[msgtype] = getattr(importlib.import_module(f'{package}.{kind}'), name)
    return _TYPES[msgtype]


def to_rclpy(msg):
    """Convert a rosbags message (a dataclass with ``__msgtype__``) into its rclpy twin.

    Field by field: nested messages and lists of them recursively, uint8
    sequences as bytes, other numpy arrays (fixed-size uint8 ones included) as lists.
    """
    out = rclpy_type(msg.__msgtype__)()
    for name, kind in out.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if hasattr(value, '__msgtype__'):
            value = to_rclpy(value)
        elif isinstance(value, np.ndarray):
            value = value.tobytes() if kind.startswith('sequence<uint8') else value.tolist()
        elif isinstance(value, list) and value and hasattr(value[0], '__msgtype__'):
            value = [to_rclpy(v) for v in value]
        setattr(out, name, value)
    return out


def paced(stream: Iterable[Tuple[int, T]], rate: float = 1.0,
          wait: Callable[[float], None] = lambda s: time.sleep(max(s, 0.0)),
          tick: Optional[Callable[[int], None]] = None,
          tick_hz: float = CLOCK_RATE_HZ) -> Iterator[Tuple[int, T]]:
    """Yield each ``(log_ns, item)`` of ``stream`` when its time has come.

    The first item comes at once; item k ``(log_k - log_0) / rate`` seconds of
    wall time later (at once when the loop is late). Meanwhile ``wait(seconds)``
    passes the time (it may be called with 0 or less, and may process
    callbacks); with ``tick``, ``tick(playback_ns)`` is also called ``tick_hz``
    times a second of wall time between items, with the playback time of that
    moment (non-decreasing, never past the next item's ``log_ns``).
    """
    start_wall = start_ns = None
    last_tick_wall, last_tick_ns = 0.0, None
    for log_ns, item in stream:
        if start_wall is None:
            start_wall, start_ns = time.monotonic(), log_ns
            last_tick_wall = start_wall
        due = start_wall + (log_ns - start_ns) / NS_PER_S / rate
        if tick is not None:
            period = 1.0 / tick_hz
            while True:
                # The next tick on the grid, or now when late: missed ticks are not made up.
                next_wall = max(last_tick_wall + period, time.monotonic())
                if next_wall >= due:
                    break
                wait(next_wall - time.monotonic())
                last_tick_wall = next_wall
                now_ns = start_ns + int((time.monotonic() - start_wall) * rate * NS_PER_S)
                now_ns = min(now_ns, log_ns)
                if last_tick_ns is not None:
                    now_ns = max(now_ns, last_tick_ns)
                last_tick_ns = now_ns
                tick(now_ns)
            last_tick_wall = max(last_tick_wall, due)
            last_tick_ns = log_ns if last_tick_ns is None else max(last_tick_ns, log_ns)
        wait(due - time.monotonic())
        yield log_ns, item


def looped(read: Callable[[], Iterable[Tuple[int, T]]]) -> Iterator[Tuple[int, T]]:
    """Yield the ``(log_ns, item)`` of ``read()`` pass after pass, until a pass yields nothing.

    Pass k's log times are shifted by k periods [ns], a period being the first
    pass's span plus one median interval between its distinct log times (the
    gap a recorder would have left before the next message; ``LOOP_GAP_NS``
    when all share one time), so that they keep increasing as if the recording
    had gone on. Each pass calls ``read()`` again.
    """
    offset_ns, period_ns, first_times = 0, None, []
    while True:
        count = 0
        for log_ns, item in read():
            count += 1
            if period_ns is None:
                first_times.append(log_ns)
            yield log_ns + offset_ns, item
        if not count:
            return
        if period_ns is None:
            distinct = np.unique(first_times)
            gaps = np.diff(distinct)
            period_ns = int(distinct[-1] - distinct[0]) + (
                int(np.median(gaps)) if gaps.size else LOOP_GAP_NS)
        offset_ns += period_ns


def clock_message(stamp_ns: int):
    """Return a rosgraph_msgs/Clock (rclpy) holding ``stamp_ns``."""
    from rosgraph_msgs.msg import Clock
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = ns_to_stamp_fields(stamp_ns)
    return msg


def select_topics(reader: BagReader, topics: Optional[Sequence[str]], clock: bool,
                  warn: Callable[[str], None]) -> List[str]:
    """Return the bag's topics to play: ``topics`` (default all) whose type is importable.

    A topic asked for by name must be in the bag with a type importable here; of
    all topics, those that are not are left out with a warning. With ``clock``
    the bag's own /clock is left out (the player publishes it).

    Raises:
        BagError: a topic asked for is not in the bag.
        PlayError: a topic asked for cannot be published, or none is left.
    """
    wanted = list(dict.fromkeys(topics)) if topics else sorted(reader.topics)
    chosen = []
    for topic in wanted:
        reader.require_topic(topic)
        msgtype = reader.topics[topic]
        if clock and topic == CLOCK_TOPIC:
            warn(f'{CLOCK_TOPIC} of the bag is not played: --clock publishes it')
            continue
        try:
            rclpy_type(msgtype)
        except (ImportError, AttributeError, ValueError):
            if topics:
                raise PlayError(f'topic {topic} has type {msgtype}, which cannot be '
                                'published here (no such rclpy message class)') from None
            warn(f'topic {topic} left out: type {msgtype} cannot be published here')
            continue
        chosen.append(topic)
    if not chosen:
        raise PlayError(f'no topic of bag {reader.path} to play')
    return chosen


def largest_log_gap(reader: BagReader, topics: Sequence[str]) -> Tuple[int, int]:
    """Largest step [ns] between consecutive log times of ``topics``, and the messages before it.

    Only log times are read, in one pass over the bag. ``(0, 0)`` for fewer than two messages.
    """
    times = np.fromiter(reader.log_times_ns(topics), np.int64)
    if len(times) < 2:
        return 0, 0
    steps = np.diff(times)
    k = int(steps.argmax())
    return int(steps[k]), k + 1


def parse_remaps(pairs: Optional[Sequence[str]]) -> Dict[str, str]:
    """Return ``{FROM: TO}`` of ``--remap`` pairs ``'FROM:=TO'``.

    Raises:
        PlayError: a pair is not two names joined by ``:=``, or remaps a FROM twice.
    """
    remaps: Dict[str, str] = {}
    for pair in pairs or ():
        source, _, target = pair.partition(':=')
        if not source or not target or ':=' in target:
            raise PlayError(f'--remap {pair}: expected FROM:=TO (two topic names)')
        if remaps.setdefault(source, target) != target:
            raise PlayError(f'--remap {pair}: {source} is already remapped to '
                            f'{remaps[source]}')
    return remaps


def remap_topics(reader: BagReader, chosen: Sequence[str], remaps: Dict[str, str],
                 clock: bool, warn: Callable[[str], None]) -> Dict[str, str]:
    """Return the name each topic of ``chosen`` is published under, ``remaps`` applied.

    A FROM of the bag that is not played (left out by --topics, for instance) is
    ignored with a warning.

    Raises:
        PlayError: a FROM is not in the bag, a TO is no valid absolute topic name,
            or one name would carry two types (/clock counting with ``clock``).
    """
    from rclpy.exceptions import InvalidTopicNameException
    from rclpy.validate_full_topic_name import validate_full_topic_name
    for source, target in remaps.items():
        try:
            reader.require_topic(source)
            validate_full_topic_name(target)
        except (BagError, InvalidTopicNameException) as exc:
            # rclpy's message ends in the name and a caret on lines of their own.
            raise PlayError(f'--remap {source}:={target}: '
                            f"{str(exc).splitlines()[0].rstrip(':')}") from None
        if source not in chosen:
            warn(f'--remap {source}:={target} ignored: {source} is not played')
    names = {t: remaps.get(t, t) for t in chosen}
    types = {CLOCK_TOPIC: CLOCK_TYPE} if clock else {}
    for topic, name in names.items():
        known = types.setdefault(name, reader.topics[topic])
        if known != reader.topics[topic]:
            raise PlayError(f'--remap: {name} would carry both {known} and '
                            f'{reader.topics[topic]} (from {topic})')
    return names


def _wait_for_discovery(node, publishers: Sequence, timeout_s: float) -> None:
    """Wait for the subscribers' discovery.

    Until one publisher has matched a subscriber and each one has matched as many
    as the ROS graph shows on its topic (a participant's subscriptions appear in
    the graph together), at most ``timeout_s``; then ``SETTLE_S`` more: a
    publisher can match a subscriber before that subscriber has matched it, and a
    subscriber drops what comes from a publisher it has not matched yet (without
    the settle the first messages were lost now and then, on every topic).
    """
    start = time.monotonic()
    while time.monotonic() < start + timeout_s:
        matched = [(p.topic_name, p.get_subscription_count()) for p in publishers]
        if any(n for _, n in matched) and all(
                n >= node.count_subscribers(t) for t, n in matched):
            time.sleep(SETTLE_S)
            break
        time.sleep(0.02)


def play(bag_path: str, rate: float = 1.0, topics: Optional[Sequence[str]] = None,
         clock: bool = False, progress=None, loop: bool = False,
         remaps: Optional[Dict[str, str]] = None) -> Dict[str, int]:
    """Publish the messages of ``topics`` of a bag on their topics at their recorded pace.

    Each topic gets a reliable publisher (depth 10) of its recorded type, under
    its name in ``remaps`` if there (see :func:`remap_topics`). The messages go
    out in log-time order, ``rate`` times as fast as recorded, once the
    subscribers are matched (see :func:`_wait_for_discovery`; at most
    ``DISCOVERY_S``); with ``loop``, again and again (see :func:`looped`), their
    header stamps as recorded. With ``clock``, /clock (reliable) holds the
    (looped) log time of each message just before it and, in between, the
    playback time at ``CLOCK_RATE_HZ``.

    Args:
        progress: stream for the progress line and warnings (stderr), or None.
    Returns:
        Messages published per published topic name (``'/clock'`` counts the
        player's own with ``clock``); with ``loop`` it returns only for topics without messages.
    Raises:
        BagError: the bag is missing, unreadable or corrupt.
        PlayError: see :func:`select_topics` and :func:`remap_topics`.
        KeyboardInterrupt: Ctrl-C, after closing the ROS side.
    """
    def warn(text: str) -> None:
        if progress is not None:
            print(f'{PROG}: warning: {text}', file=progress)

    with BagReader(bag_path) as reader:
        chosen = select_topics(reader, topics, clock, warn)
        names = remap_topics(reader, chosen, remaps or {}, clock, warn)
        total = sum(reader.message_counts[t] for t in chosen)
        gap_ns, before = largest_log_gap(reader, chosen)
        if gap_ns / NS_PER_S / rate > GAP_WARN_S:
            warn(f'the log times jump by {gap_ns / NS_PER_S:.6g} s after {before} of {total} '
                 f'messages: at the recorded pace ({rate:g}x) that is a wait of '
                 f'{gap_ns / NS_PER_S / rate:.6g} s')
        import rclpy
        from rclpy.duration import Duration
        from rclpy.qos import QoSProfile
        from rclpy.signals import SignalHandlerOptions
        # No log file in ~/.ros/log; Ctrl-C raises KeyboardInterrupt here.
        context = rclpy.Context()
        rclpy.init(args=['--ros-args', '--disable-external-lib-logs'], context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
        node = None
        try:
            node = rclpy.create_node('ipt_nav_player', context=context,
                                     start_parameter_services=False)
            qos = QoSProfile(depth=QOS_DEPTH)
            publishers = {t: node.create_publisher(rclpy_type(reader.topics[t]), names[t], qos)
                          for t in chosen}
            clock_pub = node.create_publisher(rclpy_type(CLOCK_TYPE), CLOCK_TOPIC,
                                              qos) if clock else None
            everyone = list(publishers.values()) + [clock_pub] * clock
            _wait_for_discovery(node, everyone, DISCOVERY_S)
            counts = {names[t]: 0 for t in chosen}
            if clock:
                counts[CLOCK_TOPIC] = 0

            def publish_clock(stamp_ns: int) -> None:
                clock_pub.publish(clock_message(stamp_ns))
                counts[CLOCK_TOPIC] += 1

            def read():
                # Converted before its time comes, so that it goes out on time.
                return ((m.log_time_ns, (m.topic, to_rclpy(m.msg)))
                        for m in reader.messages(chosen))

            meter = ProgressLine(total, progress)
            stream = looped(read) if loop else read()
            done, first_ns, log_ns = 0, None, None
            for log_ns, (topic, msg) in paced(stream, rate,
                                              tick=publish_clock if clock else None):
                if clock:
                    publish_clock(log_ns)
                publishers[topic].publish(msg)
                counts[names[topic]] += 1
                done += 1
                first_ns = log_ns if first_ns is None else first_ns
                meter.update(done, _progress_text(done, total, log_ns - first_ns))
            for publisher in everyone:
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
            played_ns = 0 if first_ns is None else log_ns - first_ns
            meter.update(done, _progress_text(done, total, played_ns), final=True)
            return counts
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)


def _progress_text(done: int, total: int, played_ns: int) -> str:
    """Return the progress line; past ``total`` (with --loop) ``done`` counts in its pass."""
    lap, in_lap = divmod(done - 1, total) if done > total else (0, done - 1)
    text = f'{PROG}: {in_lap + 1}/{total} messages, {played_ns / NS_PER_S:.1f} s played'
    return f'{text} (pass {lap + 1})' if lap else text


def add_parser(subparsers) -> None:
    """Register the ``play`` sub-command."""
    parser = subparsers.add_parser(
        'play', help='publish a rosbag2 bag over DDS at its recorded pace (ros2 bag play)',
        description='Publish the messages of a rosbag2 bag (sqlite3 or mcap) on their '
                    'recorded topics with their types, reliable with depth 10, at the pace '
                    'of their log times. Needs rclpy and the message packages.')
    parser.add_argument('bag', help='bag directory (or its .mcap/.db3 file); before --topics '
                                    "and --remap, or after '--'")
    parser.add_argument('--rate', type=in_range(float, RATE_RANGE), default=1.0, metavar='R',
                        help='playback speed relative to the recording, '
                        f'{RATE_RANGE[0]:g} to {RATE_RANGE[1]:g} (default: %(default)s)')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='topics to play (default: every topic of a type importable here)')
    parser.add_argument('--clock', action='store_true',
                        help=f'publish /clock from the playback time: before each message and '
                             f'at {CLOCK_RATE_HZ:g} Hz in between (for bags without /clock; '
                             "the bag's own /clock is then not played)")
    parser.add_argument('--loop', action='store_true',
                        help='play the bag again from the start when it ends, until Ctrl-C; '
                             'header stamps (and a recorded /clock) are published as recorded, '
                             "--clock's /clock keeps increasing: each pass later by the played "
                             "messages' span plus their median interval")
    parser.add_argument('--remap', nargs='+', metavar='FROM:=TO',
                        help='publish bag topic FROM (after --topics selection) as TO, an '
                             'absolute topic name')
    parser.add_argument('--quiet', action='store_true', help='no progress line or warnings')
    parser.set_defaults(func=run)
    error = parser.error

    def error_with_hint(message: str):
        # --topics and --remap take every word after them, a bag given last included.
        if 'required: bag' in message:
            message += " (the bag goes before --topics and --remap, or after '--')"
        error(message)
    parser.error = error_with_hint


def run(args: argparse.Namespace) -> int:
    """Run ``ipt_nav play``; return the exit code (2 on a bad bag, topic or remap)."""
    stderr = None if args.quiet else sys.stderr
    try:
        play(args.bag, args.rate, args.topics, args.clock, stderr, args.loop,
             parse_remaps(args.remap))
    except (BagError, PlayError, OSError) as exc:
        print_error(PROG, exc)
        return 2
    return 0
