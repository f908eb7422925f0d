"""DDS closed loop: the simulator as a ROS 2 node driving against ``ipt_nav_node``.

The simulator publishes ``/camera/image_raw`` (bgr8), ``/camera/camera_info``,
``/odom`` (20 Hz) and ``/clock`` (100 Hz) and applies the latest ``/cmd_vel``
(geometry_msgs/Twist, TwistStamped with ``use_twist_stamped``); ``ipt_nav_node``
runs in its own process on sim time.
Simulated time advances with the wall clock times ``real_time_factor``, so the
node's processing latency and frame dropping act as on a robot.

This module, ``ipt_nav/node.py`` and ``ipt_nav/player.py`` are the only ones importing rclpy.
"""

import contextlib
import os
import subprocess
import sys
import threading
import time
from typing import Callable, Dict, Iterator, List, Optional, Sequence

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image

from ipt_nav.camera import Intrinsics
from ipt_nav.config import NODE_NAME, Config
from ipt_nav.messages import (array_to_image_fields, image_to_array,
                              intrinsics_to_camera_info_fields, ns_to_stamp_fields,
                              quaternion_from_yaw)
from ipt_nav.player import clock_message
from ipt_nav.progress import stop_process
from ipt_nav.replay import keeps_debug
from ipt_nav.sim.drive import RunLog, write_outputs
from ipt_nav.sim.model import SimOptions, Simulator, sim_intrinsics
from ipt_nav.sim.record import ODOM_RATE_HZ, Topics
from ipt_nav.sim.render import CameraRenderer
from ipt_nav.sim.world import World

CLOCK_RATE_HZ = 100.0


def _stamp(msg_stamp, stamp_ns: int) -> None:
    msg_stamp.sec, msg_stamp.nanosec = ns_to_stamp_fields(stamp_ns)


def image_msg(array: np.ndarray, encoding: str, stamp_ns: int, frame_id: str) -> Image:
    """Build a sensor_msgs/Image from an array (see ``array_to_image_fields``)."""
    fields = array_to_image_fields(array, encoding)
    msg = Image(height=fields.height, width=fields.width, encoding=fields.encoding,
                is_bigendian=0, step=fields.step, data=fields.data)
    _stamp(msg.header.stamp, stamp_ns)
    msg.header.frame_id = frame_id
    return msg


def camera_info_msg(intr: Intrinsics, stamp_ns: int, frame_id: str) -> CameraInfo:
    """Build a sensor_msgs/CameraInfo (see ``intrinsics_to_camera_info_fields``)."""
    fields = intrinsics_to_camera_info_fields(intr)
    msg = CameraInfo(**dict(fields._asdict(), d=fields.d.tolist()))
    _stamp(msg.header.stamp, stamp_ns)
    msg.header.frame_id = frame_id
    return msg


def odometry_msg(pose, twist, stamp_ns: int, covariances=None) -> Odometry:
    """Build a nav_msgs/Odometry of base_link in odom from (x, y, yaw) and (v, w).

    ``covariances``: the (36,) pose and twist covariances (default zeros).
    """
    msg = Odometry()
    if covariances is not None:
        msg.pose.covariance, msg.twist.covariance = (np.asarray(c, np.float64)
                                                     for c in covariances)
    _stamp(msg.header.stamp, stamp_ns)
    msg.header.frame_id, msg.child_frame_id = 'odom', 'base_link'
    x, y, yaw = (float(v) for v in pose)
    msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
    q = msg.pose.pose.orientation
    q.x, q.y, q.z, q.w = quaternion_from_yaw(yaw)
    msg.twist.twist.linear.x, msg.twist.twist.angular.z = (float(v) for v in twist)
    return msg


class SimNode(Node):
    """Publishers of the simulated sensors and the /cmd_vel subscriber."""

    def __init__(self, debug_topic: str, debug_every: int, twist_stamped: bool):
        super().__init__('ipt_nav_sim')
        self.debug_every, self.n_debug = debug_every, 0
        qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE)
        topics = Topics()
        self.image = self.create_publisher(Image, topics.image, qos)
        self.camera_info = self.create_publisher(CameraInfo, topics.camera_info, qos)
        self.odom = self.create_publisher(Odometry, topics.odom, qos)
        self.clock = self.create_publisher(Clock, '/clock', qos)
        self.create_subscription(TwistStamped if twist_stamped else Twist, '/cmd_vel',
                                 self._on_cmd, 10)
        if debug_every > 0:             # the node draws debug images only for subscribers
            self.create_subscription(Image, debug_topic, self._on_debug, 2)
        self.create_subscription(DiagnosticArray, '/diagnostics', self._on_diagnostics, 10)
        self.diagnostics: Dict[str, str] = {}
        self.process_ms_means: List[float] = []     # the node's per-period means [ms]
        self.lock = threading.Lock()
        self.command = (0.0, 0.0)
        self.n_commands = 0
        self.debug: List[np.ndarray] = []

    def _on_cmd(self, msg) -> None:
        msg = getattr(msg, 'twist', msg)          # TwistStamped or Twist
        with self.lock:
            self.command = (float(msg.linear.x), float(msg.angular.z))
            self.n_commands += 1

    def _on_debug(self, msg: Image) -> None:
        self.n_debug += 1
        if keeps_debug(self.n_debug, self.debug_every):
            image = image_to_array(msg)
            with self.lock:
                self.debug.append(image)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for status in msg.status:
            if NODE_NAME in status.name:
                values = {kv.key: kv.value for kv in status.values}
                with self.lock:
                    self.diagnostics = values
                    if values.get('process_ms_mean', 'n/a') != 'n/a':
                        self.process_ms_means.append(float(values['process_ms_mean']))

    def publish_clock(self, stamp_ns: int) -> None:
        """Publish /clock."""
        self.clock.publish(clock_message(stamp_ns))


# The node's child process ends with the simulator, even when that is killed (Linux:
# prctl PR_SET_PDEATHSIG = 1; if the simulator is gone already, at once).
_CHILD = ('import ctypes, os, signal, sys\n'
          'if sys.platform.startswith("linux"):\n'
          '    ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)\n'
          '    if os.getppid() != {parent}:\n'
          '        sys.exit(1)\n'
          'from ipt_nav.node import main\n'
          'sys.exit(main())')


def node_command(params_files: Sequence[str] = ()) -> List[str]:
    """Command line of ipt_nav_node on sim time, with each of ``params_files`` in turn.

    ``use_sim_time`` comes after the files: given first, its ``/**`` entry would
    apply before every file's sections (see :func:`ipt_nav.params.load_params_files`).
    """
    args = [sys.executable, '-c', _CHILD.format(parent=os.getpid()), '--ros-args']
    for path in params_files:
        args += ['--params-file', str(path)]
    return args + ['-p', 'use_sim_time:=true']


def start_node(params_files: Sequence[str], log_path: str) -> subprocess.Popen:
    """Start :func:`node_command` in a child process, its output into ``log_path``.

    ROS's own log files, unless ROS_LOG_DIR says otherwise, go into ``ros_log/`` beside it.
    """
    env = dict(os.environ)
    env.setdefault('ROS_LOG_DIR', os.path.join(os.path.dirname(log_path), 'ros_log'))
    with open(log_path, 'w', encoding='utf-8') as log:
        return subprocess.Popen(node_command(params_files), stdout=log,
                                stderr=subprocess.STDOUT, env=env)


def drive_dds(world: World, duration_s: float, cfg: Config = Config(),
              options: SimOptions = SimOptions(), out_dir: str = 'out/sim_drive',
              params_files: Sequence[str] = (), real_time_factor: float = 1.0,
              debug_every: int = 10, startup_timeout_s: float = 30.0,
              progress: Optional[Callable[[float, Dict], None]] = None) -> Dict:
    """Run ``ipt_nav_node`` in the loop over DDS for ``duration_s`` of simulated time.

    ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE are taken from the
    environment (the child inherits them). Writes the same outputs as the
    in-process loop plus ``node.log``. In the report, ``frames`` and
    ``statuses`` ({'published': N}) count the images sent; ``pairs`` is the
    node's count and ``mean_process_ms`` the mean of its per-period
    ``process_ms_mean``, both from its /diagnostics (the last one at most
    ``diagnostics_period_s`` before the end).

    Raises:
        RuntimeError: the node did not subscribe to the camera within
            ``startup_timeout_s`` or exited before the end of the run.
        KeyboardInterrupt: Ctrl-C, after writing the outputs of the run so far
            (``interrupted`` true in the report).
    """
    os.makedirs(out_dir, exist_ok=True)
    sim = Simulator(world, cfg, options)
    intr = sim_intrinsics(cfg, options)
    log = RunLog(sim)
    with _spun_sim_node(debug_every, cfg.use_twist_stamped) as node:
        node_proc = start_node(params_files, os.path.join(out_dir, 'node.log'))
        try:
            _wait_for_node(node, node_proc, startup_timeout_s)
            with CameraRenderer(sim) as camera:
                interrupted = _loop(sim, camera, node, node_proc, intr, log, duration_s,
                                    real_time_factor, world, cfg, progress)
            with node.lock:
                log.debug = list(node.debug)
                n_commands, n_debug = node.n_commands, node.n_debug
                diagnostics = dict(node.diagnostics)
                log.process_ms = list(node.process_ms_means)
        finally:
            exit_code = stop_process(node_proc)
    log.pairs = int(diagnostics.get('pairs', 0))
    report = log.report(world, sim, cfg, interrupted)
    report.update(mode='dds', commands_received=n_commands, node_exit_code=exit_code,
                  real_time_factor=real_time_factor, debug_images=n_debug,
                  node_diagnostics=diagnostics)
    write_outputs(out_dir, world, report, log)
    if interrupted:
        raise KeyboardInterrupt
    return report


@contextlib.contextmanager
def _spun_sim_node(debug_every: int, twist_stamped: bool) -> Iterator[SimNode]:
    """Yield a :class:`SimNode` spun on a daemon thread; rclpy is shut down on exit."""
    # No log file in ~/.ros/log; Ctrl-C raises KeyboardInterrupt without shutting rclpy down.
    rclpy.init(args=['--ros-args', '--disable-external-lib-logs'],
               signal_handler_options=SignalHandlerOptions.NO)
    executor = SingleThreadedExecutor()
    node = None
    try:
        node = SimNode(f'/{NODE_NAME}/debug_image', debug_every, twist_stamped)
        executor.add_node(node)
        threading.Thread(target=_spin, args=(executor,), daemon=True).start()
        yield node
    finally:
        executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


def _spin(executor) -> None:
    try:
        executor.spin()
    except (ExternalShutdownException, KeyboardInterrupt):
        pass


def _wait_for_node(node: SimNode, proc: subprocess.Popen, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while node.image.get_subscription_count() == 0 or node.clock.get_subscription_count() == 0:
        if proc.poll() is not None:
            raise RuntimeError(f'{NODE_NAME} exited with code {proc.returncode} at start-up')
        if time.monotonic() > deadline:
            raise RuntimeError(f'{NODE_NAME} did not subscribe to the camera and /clock '
                               f'within {timeout_s:g} s')
        time.sleep(0.05)


def _loop(sim, camera, node, proc, intr, log, duration_s, rtf, world, cfg, progress) -> bool:
    """Step, publish and sleep to the real-time factor; return True when Ctrl-C ended it."""
    dt = 1.0 / CLOCK_RATE_HZ
    odom_every = int(round(CLOCK_RATE_HZ / ODOM_RATE_HZ))
    next_frame_s = 0.0
    wall0 = time.monotonic()
    try:
        for tick in range(int(round(duration_s * CLOCK_RATE_HZ)) + 1):
            t = tick * dt
            t_before, collisions, applied_v = sim.time_s, sim.collisions, sim.command[0]
            sim.step_to(t)
            if tick:
                log.add_motion(sim, applied_v, sim.time_s - t_before, sim.collisions > collisions)
            with node.lock:
                v, w = node.command
            stamp = sim.stamp_ns
            node.publish_clock(stamp)
            if tick % odom_every == 0:
                node.odom.publish(odometry_msg(sim.odom, sim.odom_twist(), stamp,
                                               sim.odom_covariances()))
            if t >= next_frame_s - 1e-9:
                if proc.poll() is not None:
                    raise RuntimeError(f'{NODE_NAME} exited with code {proc.returncode} '
                                       f'at t = {sim.time_s:.2f} s')
                next_frame_s += 1.0 / sim.options.camera_rate_hz
                frame = camera.render(ground_truth=False)
                node.camera_info.publish(camera_info_msg(intr, stamp, 'camera_optical_frame'))
                node.image.publish(image_msg(frame.bgr, 'bgr8', stamp, 'camera_optical_frame'))
                log.statuses['published'] += 1
                if progress:
                    progress(sim.time_s, log.report(world, sim, cfg))
            sim.set_command(v, w)
            delay = wall0 + t / rtf - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    except KeyboardInterrupt:   # Ctrl-C: the outputs of the run so far, then stop
        return True
    return False
