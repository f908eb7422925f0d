"""DDS helpers for the node tests: isolated domains, a bag player and an output probe.

Every process that touches DDS runs with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
and a ROS_DOMAIN_ID of its own (see :func:`unique_domain_id`), so concurrent test
runs never hear each other.
"""

import os
import signal
import subprocess
import time
from typing import Callable, Dict, List, Optional, Sequence, Tuple

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image, LaserScan

from ipt_nav.bag import BagReader
from ipt_nav.messages import ns_to_stamp_fields
from ipt_nav.player import clock_message, paced, rclpy_type, to_rclpy
from ipt_nav.progress import stop_process

NS = 1_000_000_000


def unique_domain_id(offset: int = 0) -> int:
    """Return this test process's ROS_DOMAIN_ID (set by conftest.py) plus ``offset`` (0 or 1)."""
    return int(os.environ['ROS_DOMAIN_ID']) + offset


def ros_env(domain_id: int, **extra: str) -> Dict[str, str]:
    """Return the environment of a child process on ``domain_id``, localhost discovery only."""
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.update(extra)
    return env


def shift_stamp(msg, offset_ns: int) -> int:
    """Add ``offset_ns`` to ``msg.header.stamp`` in place; return the new stamp [ns]."""
    stamp = msg.header.stamp
    ns = stamp.sec * NS + stamp.nanosec + offset_ns
    stamp.sec, stamp.nanosec = ns_to_stamp_fields(ns)
    return ns


class NodeProcess:
    """A node started as ``executable ARGS`` (like ``ros2 run``), its output into ``log_path``."""

    def __init__(self, executable, args, env, log_path):
        self.log_path = log_path
        self._log = open(log_path, 'w')
        self.proc = subprocess.Popen([executable] + list(args), env=env, stdout=self._log,
                                     stderr=subprocess.STDOUT,
                                     cwd=os.path.dirname(log_path))

    def log(self) -> str:
        if not self._log.closed:
            self._log.flush()
        with open(self.log_path) as stream:
            return stream.read()

    def stop(self, sig=signal.SIGINT, timeout_s: float = 10.0) -> int:
        try:
            return stop_process(self.proc, sig, timeout_s)
        finally:
            self._log.close()


class Probe(Node):
    """Records the node's outputs (with their arrival wall time) and plays inputs.

    Args:
        node_name: the node under test, for its private topics.
        debug: subscribe to ``~/debug_image`` (the node renders it only then).
    """

    def __init__(self, node_name: str = 'ipt_nav_node', debug: bool = True,
                 cmd_type: type = Twist, **kwargs):
        super().__init__('ipt_nav_test_probe', **kwargs)
        reliable = QoSProfile(depth=50)
        self.received: Dict[str, List[Tuple[float, object]]] = {
            'cmd_vel': [], 'occupancy': [], 'debug_image': [], 'diagnostics': []}
        subs = [('cmd_vel', cmd_type, '/cmd_vel'),
                ('occupancy', LaserScan, f'/{node_name}/occupancy'),
                ('diagnostics', DiagnosticArray, '/diagnostics')]
        if debug:
            subs.append(('debug_image', Image, f'/{node_name}/debug_image'))
        self.subscriptions_by_key = {
            key: self.create_subscription(kind, topic, self._recorder(key), reliable)
            for key, kind, topic in subs}
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.publishers_by_topic = {}
        # Images and CameraInfo reliable, odometry best effort: the node takes both.
        for topic, kind, qos in (('/camera/image_raw', Image, reliable),
                                 ('/camera/camera_info', rclpy_type(
                                     'sensor_msgs/msg/CameraInfo'), reliable),
                                 ('/odom', rclpy_type('nav_msgs/msg/Odometry'), best_effort),
                                 ('/clock', Clock, reliable)):
            self.publishers_by_topic[topic] = self.create_publisher(kind, topic, qos)
        self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(self)

    def _recorder(self, key: str) -> Callable:
        def record(msg):
            self.received[key].append((time.monotonic(), msg))
        return record

    def spin_for(self, seconds: float) -> None:
        """Process callbacks for ``seconds`` of wall time."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._executor.spin_once(timeout_sec=min(0.02, max(end - time.monotonic(), 0.0)))

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Process callbacks until ``predicate()`` holds; return whether it did."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if predicate():
                return True
            self._executor.spin_once(timeout_sec=0.02)
        return predicate()

    def wait_for_node(self, timeout_s: float = 20.0, clock: bool = False) -> bool:
        """Wait until the node under test subscribes to the inputs and publishes commands."""
        topics = ['/camera/image_raw', '/camera/camera_info', '/odom'] + ['/clock'] * clock
        return self.spin_until(lambda: all(
            self.publishers_by_topic[t].get_subscription_count() > 0 for t in topics)
            and self.received['cmd_vel'], timeout_s)

    def destroy_node(self) -> None:
        """Remove the node from its executor, then destroy it."""
        self._executor.remove_node(self)
        self._executor.shutdown()
        super().destroy_node()

    def publish_clock(self, stamp_ns: int) -> None:
        """Publish ``stamp_ns`` on /clock."""
        self.publishers_by_topic['/clock'].publish(clock_message(stamp_ns))

    def play(self, bag_path, offset_ns: int = 0, rate: float = 1.0, clock: bool = True,
             keep: Optional[Callable[[str, int], bool]] = None,
             topics: Sequence[str] = ('/camera/image_raw', '/camera/camera_info', '/odom'),
             ) -> List[Tuple[str, int, float]]:
        """Publish a bag's messages in real time (scaled by ``rate``), spinning meanwhile.

        Paced by :func:`ipt_nav.player.paced`, as ``ipt_nav play`` is. Header stamps
        are shifted by ``offset_ns``; with ``clock`` each message is
        preceded by /clock at its (shifted) time, as a bag player with a clock does.

        Args:
            keep: ``keep(topic, shifted_stamp_ns)`` decides whether a message is sent.
        Returns:
            ``(topic, shifted stamp [ns], wall time sent)`` of every message sent.
        """
        sent = []
        with BagReader(bag_path) as reader:
            items = [(m.log_time_ns, (m.topic, to_rclpy(m.msg))) for m in reader.messages(
                [t for t in topics if t in reader.topics])]
        for _, (topic, msg) in paced(items, rate, self.spin_for):
            stamp_ns = shift_stamp(msg, offset_ns)
            if keep is not None and not keep(topic, stamp_ns):
                if clock:
                    self.publish_clock(stamp_ns)
                continue
            if clock:
                self.publish_clock(stamp_ns)
            self.publishers_by_topic[topic].publish(msg)
            sent.append((topic, stamp_ns, time.monotonic()))
        return sent

    def set_remote_parameters(self, node_name: str, timeout_s: float = 10.0,
                              **values) -> list:
        """Call ``/<node_name>/set_parameters`` over DDS; return the SetParametersResults."""
        client = self.create_client(SetParameters, f'/{node_name}/set_parameters')
        try:
            assert client.wait_for_service(timeout_sec=timeout_s), 'no parameter service'
            request = SetParameters.Request(parameters=[
                Parameter(name, value=value).to_parameter_msg()
                for name, value in values.items()])
            future = client.call_async(request)
            assert self.spin_until(future.done, timeout_s), 'set_parameters timed out'
            return list(future.result().results)
        finally:
            self.destroy_client(client)

    def last(self, key: str):
        """Return the newest message received on ``key``, or None."""
        return self.received[key][-1][1] if self.received[key] else None

    def since(self, key: str, wall_s: float) -> list:
        """Messages on ``key`` that arrived after ``wall_s`` (time.monotonic)."""
        return [m for t, m in self.received[key] if t > wall_s]


def diagnostic_values(msg: DiagnosticArray) -> Dict[str, str]:
    """Key/value pairs of the first status of a DiagnosticArray, plus 'message'."""
    status = msg.status[0]
    values = {kv.key: kv.value for kv in status.values}
    values['message'] = status.message
    return values
