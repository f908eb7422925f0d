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
from ipt_nav.messages import NS_PER_S, ns_to_stamp_fields
from ipt_nav.params import positive_float
from ipt_nav.progress import ProgressLine, print_error

PROG = 'ipt_nav play'
CLOCK_TOPIC = '/clock'
CLOCK_RATE_HZ = 40.0        # /clock between messages with --clock (ros2 bag play's default)
QOS_DEPTH = 10
DISCOVERY_S = 5.0           # at most this long for the publishers to match their subscribers
ACK_TIMEOUT_S = 2.0         # at the end, for reliable subscribers to take the last messages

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
    arrays as bytes, other numpy arrays as lists.
    """
    out = rclpy_type(msg.__msgtype__)()
    for name, kind in out.get_fields_and_field_types().items():
        value = getattr(msg, name)
        if hasattr(value, '__msgtype__'):
            value = to_rclpy(value)
        elif isinstance(value, np.ndarray):
            value = value.tobytes() if kind.startswith('sequence<uint8') or kind.startswith(
                'uint8[') else value.tolist()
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
        PlayError: a topic asked for is not in the bag or cannot be published.
    """
    wanted = list(dict.fromkeys(topics)) if topics else sorted(reader.topics)
    chosen = []
    for topic in wanted:
        if topic not in reader.topics:
            raise PlayError(f'topic {topic} is not in bag {reader.path}; topics present: '
                            f'{reader.describe_topics()}')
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


def _wait_for_discovery(node, publishers: Dict[str, object], timeout_s: float) -> None:
    """Wait for the subscribers' discovery.

    Until one publisher has matched a subscriber and each one has matched as many
    as the ROS graph shows on its topic (a participant's subscriptions appear in
    the graph together), at most ``timeout_s``.
    """
    start = time.monotonic()
    while time.monotonic() < start + timeout_s:
        matched = {t: p.get_subscription_count() for t, p in publishers.items()}
        if any(matched.values()) and all(
                n >= node.count_subscribers(t) for t, n in matched.items()):
            break
        time.sleep(0.02)


def play(bag_path: str, rate: float = 1.0, topics: Optional[Sequence[str]] = None,
         clock: bool = False, progress=None) -> Dict[str, int]:
    """Publish the messages of ``topics`` of a bag on their topics at their recorded pace.

    Each topic gets a reliable publisher (depth 10) of its recorded type. The
    messages go out in log-time order, ``rate`` times as fast as recorded, once
    the subscribers are matched (see :func:`_wait_for_discovery`; at most
    ``DISCOVERY_S``). With ``clock``, /clock (reliable) holds the log time of each
    message just before it and, in between, the playback time at ``CLOCK_RATE_HZ``.

    Args:
        progress: stream for the progress line and warnings (stderr), or None.
    Returns:
        Messages published per topic (``'/clock'`` counts the player's own with ``clock``).
    Raises:
        BagError: the bag is missing, unreadable or corrupt.
        PlayError: see :func:`select_topics`.
        KeyboardInterrupt: Ctrl-C, after closing the ROS side.
    """
    def warn(text: str) -> None:
        if progress is not None:
            print(f'{PROG}: warning: {text}', file=progress)

    with BagReader(bag_path) as reader:
        chosen = select_topics(reader, topics, clock, warn)
        total = sum(reader.message_counts[t] for t in chosen)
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
            publishers = {t: node.create_publisher(rclpy_type(reader.topics[t]), t, qos)
                          for t in chosen}
            clock_pub = node.create_publisher(rclpy_type(CLOCK_TYPE), CLOCK_TOPIC,
                                              qos) if clock else None
            everyone = dict(publishers)
            if clock:
                everyone[CLOCK_TOPIC] = clock_pub
            _wait_for_discovery(node, everyone, DISCOVERY_S)
            counts = {t: 0 for t in chosen}
            if clock:
                counts[CLOCK_TOPIC] = 0

            def publish_clock(stamp_ns: int) -> None:
                clock_pub.publish(clock_message(stamp_ns))
                counts[CLOCK_TOPIC] += 1

            meter = ProgressLine(total, progress)
            # Converted before its time comes, so that it goes out on time.
            stream = ((m.log_time_ns, (m.topic, to_rclpy(m.msg)))
                      for m in reader.messages(chosen))
            done, first_ns, log_ns = 0, None, None
            for log_ns, (topic, msg) in paced(stream, rate,
                                              tick=publish_clock if clock else None):
                if clock:
                    publish_clock(log_ns)
                publishers[topic].publish(msg)
                counts[topic] += 1
                done += 1
                first_ns = log_ns if first_ns is None else first_ns
                meter.update(done, _progress_text(done, total, log_ns - first_ns))
            for publisher in everyone.values():
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT_S))
            played_ns = 0 if first_ns is None else log_ns - first_ns
            meter.update(done, _progress_text(done, total, played_ns), final=True)
            return counts
        finally:
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown(context=context)


def _progress_text(done: int, total: int, played_ns: int) -> str:
    return f'{PROG}: {done}/{total} messages, {played_ns / NS_PER_S:.1f} s of the bag'


def add_parser(subparsers) -> None:
    """Register the ``play`` sub-command."""
    parser = subparsers.add_parser(
        'play', help='publish a rosbag2 bag over DDS at its recorded pace (ros2 bag play)',
        description='Publish the messages of a rosbag2 bag (sqlite3 or mcap) on their '
                    'recorded topics with their types, reliable with depth 10, at the pace '
                    'of their log times. Needs rclpy and the message packages.')
    parser.add_argument('bag', help='bag directory (or its .mcap/.db3 file)')
    parser.add_argument('--rate', type=positive_float, default=1.0, metavar='R',
                        help='playback speed relative to the recording (default: %(default)s)')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='topics to play (default: every topic of a type importable here)')
    parser.add_argument('--clock', action='store_true',
                        help=f'publish /clock from the playback time: before each message and '
                             f'at {CLOCK_RATE_HZ:g} Hz in between (for bags without /clock; '
                             "the bag's own /clock is then not played)")
    parser.add_argument('--quiet', action='store_true', help='no progress line or warnings')
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ipt_nav play``; return the exit code (2 on a bad bag or topic, 130 on Ctrl-C)."""
    stderr = None if args.quiet else sys.stderr
    try:
        play(args.bag, args.rate, args.topics, args.clock, stderr)
    except (BagError, PlayError, OSError) as exc:
        print_error(PROG, exc)
        return 2
    except KeyboardInterrupt:
        print(f'\n{PROG}: interrupted', file=sys.stderr)
        return 130
    return 0
