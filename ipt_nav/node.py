"""ROS 2 node ``ipt_nav_node``: the pipeline on live topics, driving the base safely.

A thin adapter and, with :mod:`ipt_nav.player` and :mod:`ipt_nav.sim.ros_loop`, the
only module that imports rclpy and message packages. It decodes messages with
:mod:`ipt_nav.messages`, pairs each image with the
odometry pose interpolated at its stamp (:class:`ipt_nav.odometry.OdometryBuffer`),
runs the same :class:`ipt_nav.pipeline.Pipeline` as ``ipt_nav replay`` and
publishes what it decided. No algorithm lives here; the ROS-free rules around
the pipeline (diagnostic levels, the watchdog, the LaserScan fields, the
newest-image mailbox) are in :mod:`ipt_nav.supervision`.

Topics (relative names, remappable the ROS way; inputs use sensor-data QoS so
that best-effort and reliable publishers are both received, outputs are
reliable):

- subscribes ``camera/image_raw`` (sensor_msgs/Image; with ``image_transport``
  ``compressed``, sensor_msgs/CompressedImage on ``camera/image_raw/compressed``),
  ``camera/camera_info`` (sensor_msgs/CameraInfo, optional) and ``odom``
  (nav_msgs/Odometry);
- publishes ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped), ``~/occupancy``
  (sensor_msgs/LaserScan), ``~/debug_image`` (bgr8, one per processed frame pair) and
  ``/diagnostics``;
- serves ``~/reset`` (std_srvs/Trigger): with the next image a stall, ``blind``,
  ``unpaired``, a plain stop or repeated processing errors end and the pairing starts afresh
  (:meth:`ipt_nav.pipeline.Pipeline.recover`: how an operator goes on after freeing the robot).

Threads: the executor runs the subscriptions and two steady-clock timers (the
command re-publication with its watchdog, and diagnostics); one worker thread
processes only the newest image, so that a slow pair never delays the watchdog
and a backlog never builds up (superseded frames are dropped and counted).
Stamps and ages use the node clock, so ``use_sim_time`` is honoured; the
watchdog also counts wall time, so that inputs stopping together with a
simulated clock still stop the robot.
"""

import array
import math
import signal
import sys
import threading
import time
from typing import Dict, Iterator, List, Optional, Sequence, Tuple

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.logging import get_logger
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from rclpy.time import Time
from sensor_msgs.msg import CameraInfo, CompressedImage, Image, LaserScan
from std_srvs.srv import Trigger

from ipt_nav import config, draw, messages
from ipt_nav.camera import UnusableCameraInfo
from ipt_nav.config import NODE_NAME, Config, ConfigError
from ipt_nav.odometry import TIME_RESET, BreakCheck, OdometryBuffer
from ipt_nav.params import check_param_override, check_params_files
from ipt_nav.pipeline import (ACCUMULATING, BAD_CAMERA_INFO, BAD_IMAGE, DUPLICATE, LATE_FRAME,
                              TIME_BACK, Frame, Pipeline)
from ipt_nav.progress import one_line
from ipt_nav.steering import STOP, Command
from ipt_nav.supervision import (ERROR, LEVEL_ERROR, LEVEL_OK, LEVEL_WARN, NO_ODOMETRY, STARTING,
                                 WATCHDOG, Arrival, Decision, LatestOnly, scan_fields,
                                 status_level, watchdog_reason)

THROTTLE_S = 5.0            # period of repeated warnings [s]
DIAGNOSTIC_SUFFIX = ': visual navigation'   # after the node's name and namespace

_PARAMETER_TYPES = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
                    float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING,
                    tuple: ParameterType.PARAMETER_DOUBLE_ARRAY}

DEFAULTS = Config()


def parameter_descriptor(f) -> ParameterDescriptor:
    """Return the ParameterDescriptor of config field ``f`` (a :func:`config.fields` item).

    The description carries the unit; numeric bounds become a FloatingPointRange
    or IntegerRange (bounds of array parameters apply to each element and are
    stated in ``additional_constraints``, as are the choices of a string).
    """
    meta = f.metadata
    kind = type(getattr(DEFAULTS, f.name))
    descriptor = ParameterDescriptor(name=f.name, type=_PARAMETER_TYPES[kind],
                                     description=meta['description'],
                                     read_only=meta['read_only'])
    low, high = meta['low'], meta['high']
    if low is not None and kind is float:
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(low), to_value=float(high), step=0.0)]
    elif low is not None and kind is int:
        descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                 step=1)]
    elif low is not None:
        descriptor.additional_constraints = f'each value in [{low}, {high}]'
    if meta['choices']:
        descriptor.additional_constraints = 'one of: ' + ', '.join(meta['choices'])
    return descriptor


def _to_ros(value):
    """Config value -> parameter value (tuples become lists)."""
    return list(value) if isinstance(value, tuple) else value


def _from_ros(value):
    """Parameter value -> config value (arrays become lists)."""
    return list(value) if isinstance(value, (array.array, np.ndarray, tuple)) else value


class IptNavNode(Node):
    """The ``ipt_nav_node`` node; ``kwargs`` go to :class:`rclpy.node.Node`.

    Raises:
        ParameterException: a parameter override of the wrong type or out of range.
        ConfigError: the parameters break a cross-field rule.
    """

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        self.declare_parameters('', [(f.name, _to_ros(getattr(DEFAULTS, f.name)),
                                      parameter_descriptor(f)) for f in config.fields()])
        # rclpy keeps the overrides of undeclared names aside and ignores them: a typo
        # in a parameter file would silently leave the default in place.
        unknown = sorted(n for n in self._parameter_overrides if not self.has_parameter(n))
        if unknown:
            raise ConfigError(f'unknown parameter(s) for {NODE_NAME}: {", ".join(unknown)}')
        self._cfg = config.from_dict(
            {name: _from_ros(self.get_parameter(name).value) for name in config.SCHEMA})
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        cfg = self._cfg

        self._lock = threading.Lock()          # guards the fields below
        self._decision = Decision(STOP, STARTING, 'waiting for the first image', LEVEL_WARN)
        self._decided = Arrival()              # when the worker last decided
        self._image_rx = Arrival()
        self._odom_rx = Arrival()
        self._last_tick_ns: Optional[int] = None
        self._requests: Dict[str, object] = {}
        self._counts = dict(images=0, odometry=0, camera_info=0, pairs=0, bad_images=0,
                            duplicate_images=0, images_without_odometry=0, errors=0,
                            late_images=0, time_resets=0, odometry_jumps=0, odometry_dropped=0,
                            camera_info_errors=0, odometry_invalid=0, unstamped_images=0,
                            unstamped_odometry=0, resets=0)
        self._last_stop = 'none yet'
        self._blind_zone_m = math.nan          # of the last image's size
        self._process_ms: List[float] = []
        self._halted = False

        self._odom_lock = threading.Condition(threading.Lock())   # notified on new odometry
        self._odometry = OdometryBuffer(cfg.odom_history_s)
        self._odom_epoch = 0                   # counts the breaks of the odometry history
        self._odom_invalid = ''                # why the last odometry message was not used
        self._odom_breaks = BreakCheck()
        self._info_intrinsics = None             # the last CameraInfo applied
        self._intrinsics_source = 'parameters'
        self._info_unusable = False              # the last CameraInfo is unusable
        self._intrinsics_logged = False
        self._pipe = Pipeline(cfg)
        self._last_image_error = ''                       # worker thread only
        self._errors_in_a_row = 0        # frames that raised, with no pair decided between
        self._error_reason = ''          # why the last frame that raised did (worker only)

        reliable = QoSProfile(depth=10)
        self._cmd_pub = self.create_publisher(
            TwistStamped if cfg.use_twist_stamped else Twist, 'cmd_vel', reliable)
        self._scan_pub = self.create_publisher(LaserScan, '~/occupancy', reliable)
        self._debug_pub = self.create_publisher(Image, '~/debug_image', reliable)
        self._diag_pub = self.create_publisher(DiagnosticArray, '/diagnostics', reliable)
        # Held from choosing the current command to publishing it (reentrant: it also
        # guards each publish), so a tick cannot send an older decision after a newer one.
        self._publish_lock = threading.RLock()

        # As image_transport: a transport's topic is beside the (remapped) base topic.
        compressed = cfg.image_transport == 'compressed'
        self._decode = (messages.compressed_image_to_array if compressed
                        else messages.image_to_array)
        self._image_sub = self.create_subscription(
            CompressedImage if compressed else Image,
            self.resolve_topic_name('camera/image_raw') + '/compressed' if compressed
            else 'camera/image_raw', self._on_image, qos_profile_sensor_data)
        self._info_sub = self.create_subscription(
            CameraInfo, 'camera/camera_info', self._on_camera_info, qos_profile_sensor_data)
        self._odom_sub = self.create_subscription(
            Odometry, 'odom', self._on_odometry, qos_profile_sensor_data)
        self._reset_srv = self.create_service(Trigger, '~/reset', self._on_reset)

        self._inbox = LatestOnly()
        self._worker = threading.Thread(target=self._work, name='ipt_nav_worker', daemon=True)
        self._worker.start()

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_counts = dict(self._counts)
        self._diag_time_s = time.monotonic()
        self.create_timer(1.0 / cfg.cmd_rate_hz, self._on_command_timer, clock=steady)
        self.create_timer(cfg.diagnostics_period_s, self._on_diagnostics_timer, clock=steady)
        self.get_logger().info(
            f'listening on {self._image_sub.topic_name}, {self._odom_sub.topic_name} and '
            f'{self._info_sub.topic_name}; commands on {self._cmd_pub.topic_name} '
            f'({"TwistStamped" if cfg.use_twist_stamped else "Twist"}) at '
            f'{cfg.cmd_rate_hz:g} Hz')

    @property
    def diagnostic_name(self) -> str:
        """The name of the node's status on ``/diagnostics``.

        Its namespace and name as remapped (``robot1/front_nav: visual navigation``), so that
        two instances can be told apart; ``ipt_nav_node: visual navigation`` by default.
        """
        return self.get_fully_qualified_name().lstrip('/') + DIAGNOSTIC_SUFFIX

    @property
    def config(self) -> Config:
        """The configuration in use (updated by accepted parameter changes)."""
        return self._cfg

    # ---- parameters -------------------------------------------------------------------

    def _changes(self, params) -> Dict[str, object]:
        return {p.name: _from_ros(p.value) for p in params if p.name in config.SCHEMA}

    def _validate_parameters(self, params) -> SetParametersResult:
        """Accept a change only if the whole resulting Config is valid."""
        try:
            config.from_dict(self._changes(params), base=self._cfg)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, params) -> None:
        """Hand the accepted Config to the pipeline (applied before the next image)."""
        # Only what differs: a re-set of the values in use changes nothing.
        changes = {name: value for name, value in self._changes(params).items()
                   if config.plain_value(getattr(self._cfg, name)) != value}
        if not changes:
            return
        self._cfg = config.from_dict(changes, base=self._cfg)
        requests = dict(cfg=self._cfg)
        if 'use_camera_info' in changes:
            self._info_intrinsics = None
            if not self._cfg.use_camera_info:
                requests['intrinsics'] = None
                self._intrinsics_source = 'parameters'
                self._info_unusable = False
        self._request(**requests)
        self.get_logger().info('parameters changed: ' + ', '.join(
            f'{name}={value!r}' for name, value in sorted(changes.items())))

    def _request(self, **requests) -> None:
        """Queue pipeline changes for the worker thread.

        ``cfg`` (Config), ``intrinsics`` (Intrinsics or None), ``reset`` (True: forget
        everything, the clock went back) and ``recover`` (True: ``~/reset`` was called).
        """
        with self._lock:
            self._requests.update(requests)

    def _on_reset(self, request: Trigger.Request, response: Trigger.Response):
        """``~/reset``: end a stall, ``blind``, ``unpaired``, a plain stop or repeated errors.

        Applied before the next image (:meth:`ipt_nav.pipeline.Pipeline.recover`), which pairs
        afresh; until then the current command stands. A turn in progress and the remembered
        contacts stay.
        """
        self._request(recover=True)
        with self._lock:
            self._counts['resets'] += 1
            status = self._decision.status
        response.success = True
        response.message = (f'was {status}: with the next image a stall, blind, unpaired, a plain '
                            'stop or repeated errors end and the pairing starts afresh; a turn '
                            'in progress and the remembered obstacles stay')
        self.get_logger().warning(f'{self._reset_srv.service_name} called while {status}: '
                                  'the pairing starts afresh with the next image')
        return response

    # ---- inputs (executor thread) -----------------------------------------------------

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _stamp_if_unstamped(self, msg, now_ns: int, kind: str, topic: str) -> None:
        """Give ``msg`` its arrival time ``now_ns`` [ns] as stamp if its header stamp is 0.

        A zero stamp is a driver that does not stamp; the tools take the log time then
        (:func:`ipt_nav.messages.header_stamp_ns`), the node the time it got the message.
        On a clock within ``odom_tolerance_s`` of 0 (a simulation starting) 0 is a time.
        """
        if messages.header_stamp_ns(msg) is not None or \
                now_ns <= self._cfg.odom_tolerance_s * messages.NS_PER_S:
            return
        msg.header.stamp = Time(nanoseconds=now_ns).to_msg()
        with self._lock:
            self._counts[f'unstamped_{kind}'] += 1
        self.get_logger().warning(f'{topic}: {kind} with header stamp 0, stamped with the time '
                                  'it arrived (the pose is then off by the transport delay)',
                                  throttle_duration_sec=THROTTLE_S)

    def _on_image(self, msg) -> None:
        now = self._now_ns()
        self._stamp_if_unstamped(msg, now, 'images', self._image_sub.topic_name)
        with self._lock:
            self._image_rx.mark(now)
            self._counts['images'] += 1
        self._inbox.put(msg)

    def _on_camera_info(self, msg: CameraInfo) -> None:
        with self._lock:
            self._counts['camera_info'] += 1
        if not self._cfg.use_camera_info:
            return
        topic = self._info_sub.topic_name
        try:
            intrinsics, source = messages.camera_info_to_intrinsics(msg), 'camera_info'
        except messages.UncalibratedCamera:       # the parameters describe the lens
            intrinsics, source = None, 'parameters (CameraInfo uncalibrated)'
        except ValueError as exc:               # a lens model that cannot be used
            self._info_unusable = True
            with self._lock:
                self._counts['camera_info_errors'] += 1
            reason = f'unusable CameraInfo on {topic}: {exc}'
            self._request(intrinsics=UnusableCameraInfo(reason))
            self.get_logger().error(f'{reason}: stopped until a usable one arrives',
                                    throttle_duration_sec=THROTTLE_S)
            return
        if not self._info_unusable and source == self._intrinsics_source and (
                intrinsics is None or intrinsics.same_as(self._info_intrinsics)):
            return
        self._info_unusable = False
        self._info_intrinsics = intrinsics
        self._intrinsics_source = source
        self._request(intrinsics=intrinsics)
        if intrinsics is None:
            self.get_logger().info(f'CameraInfo on {topic} is of an uncalibrated camera (K[0] '
                                   f'is 0): {self._parameters_text()}')
            return
        K = intrinsics.K
        self.get_logger().info(
            f'using CameraInfo from {topic}: {intrinsics.width}x'
            f'{intrinsics.height}, fx {K[0, 0]:.1f} fy {K[1, 1]:.1f} cx {K[0, 2]:.1f} '
            f'cy {K[1, 2]:.1f} px')

    def _parameters_text(self) -> str:
        cfg = self._cfg
        return (f'using the intrinsics parameters (focal_length_mm {cfg.focal_length_mm:g}, '
                f'pixel_size_um {cfg.pixel_size_um:g}, downsample_factor '
                f'{cfg.downsample_factor:g})')

    def _on_odometry(self, msg: Odometry) -> None:
        self._stamp_if_unstamped(msg, self._now_ns(), 'odometry', self._odom_sub.topic_name)
        stamp_ns, x, y, yaw = messages.odometry_to_pose(msg)
        if not all(math.isfinite(v) for v in (x, y, yaw)):
            invalid = (f'the last odometry on {self._odom_sub.topic_name} has a non-finite pose '
                       f'({x}, {y}, {yaw}) (a zero orientation quaternion gives no yaw)')
            with self._lock:
                self._odom_invalid = invalid
                self._counts['odometry_invalid'] += 1
            self.get_logger().warning(f'ignored: {invalid}', throttle_duration_sec=THROTTLE_S)
            return
        with self._odom_lock:
            settled = self._odom_breaks.settle(self._odometry, stamp_ns, (x, y, yaw),
                                               self._cfg.odom_tolerance_s)
            broke = settled.broke
            if broke is not None:
                self._odometry.clear()
                self._odom_epoch += 1           # the pipeline pairs afresh from this epoch on
            settled.add_to(self._odometry)
            self._odom_lock.notify_all()
        now = self._now_ns()
        with self._lock:
            self._odom_rx.mark(now)
            self._odom_invalid = ''
            self._counts['odometry'] += 1
            self._counts['odometry_dropped'] += settled.dropped is not None
            if broke is not None:
                self._counts['time_resets' if broke[0] == TIME_RESET else 'odometry_jumps'] += 1
        if settled.dropped is not None:
            self.get_logger().warning(f'one odometry sample dropped: {settled.dropped}',
                                      throttle_duration_sec=THROTTLE_S)
        if broke is not None:
            # The epoch only restarts the pairing (a held stop stays); a real clock reset
            # sends images back in time as well.
            self.get_logger().warning(f'{broke[1]}, and the next sample follows it: history '
                                      'cleared, pairing afresh')

    def _current(self, now_ns: int) -> Decision:
        """Return the worker's decision unless it or the inputs are stale.

        Call with the lock held.
        """
        if self._halted:
            return Decision(STOP, 'shutdown', 'node shutting down', LEVEL_OK)
        timeout_s = self._cfg.watchdog_timeout_s
        reason = watchdog_reason(self._image_rx.age_s(now_ns), self._odom_rx.age_s(now_ns),
                                 timeout_s, self._image_sub.topic_name,
                                 self._odom_sub.topic_name)
        decided_s = self._decided.age_s(now_ns)
        if reason is None and decided_s is not None and decided_s > timeout_s:
            reason = (f'the last decision is {decided_s:.2f} s old (watchdog_timeout_s '
                      f'{timeout_s:g} s): processing stalled or every image was dropped')
        if reason is not None:
            return Decision(STOP, WATCHDOG, '; '.join(filter(None, (reason, self._odom_invalid))),
                            LEVEL_ERROR)
        return self._decision

    def _on_command_timer(self) -> None:
        """Re-publish the current command; stop when the inputs went stale."""
        now = self._now_ns()
        with self._lock:
            # The node clock went back (a simulation or bag restarted); by at most
            # odom_tolerance_s it is jitter (two /clock publishers, a clock step), as for inputs.
            back = self._last_tick_ns is not None and \
                self._last_tick_ns - now > self._cfg.odom_tolerance_s * messages.NS_PER_S
            if back:
                self._image_rx.forget()
                self._odom_rx.forget()
                self._requests['reset'] = True
                self._counts['time_resets'] += 1
            if back or self._last_tick_ns is None or now > self._last_tick_ns:
                self._last_tick_ns = now
        decision = self._publish_current()
        if decision.status == WATCHDOG:
            self.get_logger().warning(f'stopping: {decision.reason}',
                                      throttle_duration_sec=THROTTLE_S)

    def _publish_current(self) -> Decision:
        with self._publish_lock:
            now = self._now_ns()
            with self._lock:
                decision = self._current(now)
                if (decision.command.stop or decision.command.linear_m_s == 0.0) and \
                        decision.status != ACCUMULATING:     # that one holds the last stop
                    self._last_stop = f'{decision.status}: {decision.reason}'
            self._publish_command(decision.command, now)
        return decision

    def _publish_command(self, command: Command, now_ns: int) -> None:
        twist = Twist()
        twist.linear.x = float(command.linear_m_s)
        twist.angular.z = float(command.angular_rad_s)
        if self._cfg.use_twist_stamped:
            msg = TwistStamped(twist=twist)
            msg.header.stamp = Time(nanoseconds=now_ns).to_msg()
            msg.header.frame_id = self._cfg.base_frame_id
        else:
            msg = twist
        with self._publish_lock:
            self._cmd_pub.publish(msg)

    def halt(self) -> None:
        """Stop processing and send a final zero command (idempotent)."""
        with self._lock:
            if self._halted:
                return
            self._halted = True
        self._inbox.close()
        with self._odom_lock:               # an image waiting for odometry
            self._odom_lock.notify_all()
        if self.context.ok():               # stop at once, not after the frame in progress
            self._publish_command(STOP, self._now_ns())
        self._worker.join(timeout=5.0)
        if self.context.ok():
            self._publish_command(STOP, self._now_ns())
            acked = self._cmd_pub.wait_for_all_acked(Duration(seconds=messages.ACK_TIMEOUT_S))
            self.get_logger().info('final zero command sent' + (
                '' if acked else f', not acknowledged within {messages.ACK_TIMEOUT_S:g} s'))

    def destroy_node(self) -> None:
        """Halt (final zero command), then destroy the node."""
        self.halt()
        super().destroy_node()

    # ---- processing (worker thread) ---------------------------------------------------

    def _work(self) -> None:
        while True:
            msg = self._inbox.get()
            if msg is None:
                return
            try:
                self._handle_image(msg)
            except Exception as exc:  # the safety net: any failure means stop, never die
                self._pipe.restart('the last frame raised in processing')
                self._errors_in_a_row += 1
                with self._lock:
                    self._counts['errors'] += 1
                reason = f'processing raised {type(exc).__name__}: {exc}'
                self.get_logger().error(reason, throttle_duration_sec=THROTTLE_S)
                self._error_reason = reason
                self._decide(Decision(STOP, ERROR, reason, LEVEL_ERROR))

    def _decide(self, decision: Decision) -> None:
        with self._lock:
            self._decision = decision
            self._decided.mark(self._now_ns())
        self._publish_current()

    def _apply_requests(self) -> None:
        with self._lock:
            requests, self._requests = self._requests, {}
        if 'cfg' in requests:
            self._pipe.configure(requests['cfg'])
        if 'intrinsics' in requests:
            self._pipe.set_intrinsics(requests['intrinsics'])
        if requests.get('reset'):      # the clock went back: start from scratch
            self._pipe.reset()
        elif requests.get('recover'):
            self._pipe.recover()
        if requests.get('reset') or requests.get('recover'):
            self._errors_in_a_row = 0

    def _log_image_error(self, text: str) -> None:
        """Log a new kind of image error at once, repetitions of the last one throttled."""
        if text != self._last_image_error:
            self._last_image_error = text
            self.get_logger().error(text)
        else:
            self.get_logger().error(text, throttle_duration_sec=THROTTLE_S)

    def _ignore_late(self, back_s: float, why: str = '') -> None:
        with self._lock:
            self._counts['late_images'] += 1
        self.get_logger().warning(f'{self._image_sub.topic_name}: ignoring an image '
                                  f'{back_s:.3f} s older than the last one{why}',
                                  throttle_duration_sec=THROTTLE_S)

    def _handle_image(self, msg) -> None:
        self._apply_requests()
        cfg = self._pipe.cfg
        topic = self._image_sub.topic_name
        try:
            image = self._decode(msg)
        except (messages.ImageEncodingError, messages.ImageFormatError) as exc:
            with self._lock:
                self._counts['bad_images'] += 1
            self._log_image_error(f'{topic}: {exc}')
            self._decide(Decision(STOP, BAD_IMAGE, str(exc), LEVEL_ERROR))
            return
        stamp_ns = messages.stamp_to_ns(msg.header.stamp)
        # The pipeline would ignore these too; here they also skip the odometry lookup.
        order, back_s = self._pipe.frame_order(stamp_ns)
        if order == DUPLICATE:         # republished: no new view
            with self._lock:
                self._counts['duplicate_images'] += 1
            self.get_logger().warning(f'{topic}: ignoring an image with the stamp of the last '
                                      'one', throttle_duration_sec=THROTTLE_S)
            return
        if order == LATE_FRAME:
            self._ignore_late(back_s)
            return
        with self._odom_lock:     # the pose and its epoch together: a break may come any time
            # Odometry behind the image: wait, at most odom_tolerance_s, for a sample at or
            # after its stamp, so that its pose is interpolated, not the last one taken as is;
            # halt() ends the wait (odom_tolerance_s may be longer than it waits for the worker).
            self._odom_lock.wait_for(lambda: self._halted or not self._odometry or
                                     self._odometry.latest_stamp_ns >= stamp_ns,
                                     cfg.odom_tolerance_s)
            pose = self._odometry.pose_at(stamp_ns, cfg.odom_tolerance_s)
            epoch = self._odom_epoch
        if pose is None:
            with self._lock:
                self._counts['images_without_odometry'] += 1
                invalid = self._odom_invalid
            reason = '; '.join(filter(None, (f'no odometry on {self._odom_sub.topic_name} within '
                                             f'{cfg.odom_tolerance_s:g} s of the image stamp',
                                             invalid)))
            self.get_logger().warning(f'image not used: {reason}',
                                      throttle_duration_sec=THROTTLE_S)
            self._decide(Decision(STOP, NO_ODOMETRY, reason, LEVEL_ERROR))
            return
        if not self._intrinsics_logged and self._intrinsics_source == 'parameters':
            self._intrinsics_logged = True
            self.get_logger().info(
                f'no CameraInfo yet on {self._info_sub.topic_name} (or use_camera_info is '
                f'false): {self._parameters_text()}')
        res = self._pipe.process(Frame(image, stamp_ns, pose, epoch))
        if res.status == LATE_FRAME:        # went back, but its odometry did not: stray
            self._ignore_late(back_s, ', whose odometry did not go back')
            return
        if order == TIME_BACK and self._pipe.frame_order(stamp_ns)[0] != TIME_BACK:
            # The pipeline reset: it took the frame's time (frames it refused keep it behind).
            with self._lock:
                self._counts['time_resets'] += 1
            self.get_logger().warning(f'{topic} stamp went back by {back_s:.3f} s, and the '
                                      'odometry with it: pipeline reset')
        blind_m = math.nan if res.status == BAD_CAMERA_INFO else \
            self._pipe.blind_zone_m(image.shape[1], image.shape[0])
        with self._lock:
            self._blind_zone_m = blind_m
            self._counts['pairs'] += int(res.processed)
            self._counts['bad_images'] += int(res.status == BAD_IMAGE)
            self._process_ms.append(res.process_ms)
        if res.processed:
            self._errors_in_a_row = 0
        if self._errors_in_a_row > 1:
            # The pipeline would creep for parallax, towards pairs that raise again.
            self._decide(Decision(STOP, ERROR, f'processing raised {self._errors_in_a_row} '
                                  'times with no pair decided between (the last: '
                                  f'{self._error_reason}): stopped until ~/reset or a pair',
                                  LEVEL_ERROR))
        else:
            self._decide(Decision(res.command, res.status, res.reason,
                                  status_level(res.status, res.command)))
        if res.occupancy is not None:
            scan = LaserScan(**scan_fields(res.occupancy, cfg.roi_radius_m))
            scan.header.stamp = msg.header.stamp
            scan.header.frame_id = cfg.base_frame_id
            self._scan_pub.publish(scan)
        if res.processed and cfg.debug_image_enabled and \
                self._debug_pub.get_subscription_count() > 0:
            fields = messages.array_to_image_fields(draw.debug_image(res, image), 'bgr8')
            self._debug_pub.publish(Image(header=msg.header, height=fields.height,
                                          width=fields.width, encoding=fields.encoding,
                                          is_bigendian=0, step=fields.step, data=fields.data))

    # ---- diagnostics ------------------------------------------------------------------

    def _on_diagnostics_timer(self) -> None:
        now = self._now_ns()
        wall = time.monotonic()
        with self._lock:
            decision = self._current(now)
            counts = dict(self._counts)
            times, self._process_ms = self._process_ms, []
            ages = [self._image_rx.age_s(now), self._odom_rx.age_s(now)]
            last_stop = self._last_stop
            blind_m = self._blind_zone_m
        elapsed = max(wall - self._diag_time_s, 1e-9)
        rates = {k: (counts[k] - self._diag_counts[k]) / elapsed
                 for k in ('images', 'odometry', 'camera_info')}
        self._diag_counts, self._diag_time_s = counts, wall
        values = {
            'image_rate_hz': f"{rates['images']:.2f}",
            'odometry_rate_hz': f"{rates['odometry']:.2f}",
            'camera_info_rate_hz': f"{rates['camera_info']:.2f}",
            'image_age_s': 'never' if ages[0] is None else f'{ages[0]:.3f}',
            'odometry_age_s': 'never' if ages[1] is None else f'{ages[1]:.3f}',
            'process_ms_mean': f'{np.mean(times):.1f}' if times else 'n/a',
            'process_ms_max': f'{np.max(times):.1f}' if times else 'n/a',
            'status': decision.status,
            'reason': decision.reason,
            'last_stop_reason': last_stop,
            'linear_m_s': f'{decision.command.linear_m_s:.3f}',
            'angular_rad_s': f'{decision.command.angular_rad_s:.3f}',
            'intrinsics_source': self._intrinsics_source,
            'blind_zone_m': 'n/a' if math.isnan(blind_m) else f'{blind_m:.2f}',
            'frames_dropped': str(self._inbox.dropped),
        }
        values.update((k, str(v)) for k, v in counts.items())
        status = DiagnosticStatus(level=decision.level, name=self.diagnostic_name,
                                  message=f'{decision.status}: {decision.reason}',
                                  hardware_id=self._cfg.base_frame_id,
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = Time(nanoseconds=now).to_msg()
        self._diag_pub.publish(msg)


USAGE = ('usage: ipt_nav_node [--ros-args [--params-file FILE] [-p NAME:=VALUE] '
         '[-r FROM:=TO] ...]\n'
         'Visual navigation by inverse perspective transformation; parameters, topics and '
         'diagnostics are in the README of the ipt_nav package.')


def _words(args: Sequence[str]) -> Iterator[Tuple[str, bool]]:
    """Yield ``(word, is_ros)`` of a command line: ROS words follow ``--ros-args``, to ``--``."""
    ros = False
    for word in args:
        if word in ('--ros-args', '--'):
            ros = word == '--ros-args'
        else:
            yield word, ros


def _ros_options(args: Sequence[str], options: Sequence[str]) -> Iterator[str]:
    """Yield the values of ``options`` in the ROS arguments of a command line."""
    words = iter([word for word, ros in _words(args) if ros])
    for word in words:
        if word in options:
            yield next(words, '')


def params_file_paths(args: Sequence[str]) -> List[str]:
    """Return the ``--params-file`` paths among the ROS arguments of a command line."""
    return list(_ros_options(args, ('--params-file',)))


def param_overrides(args: Sequence[str]) -> List[Tuple[str, str]]:
    """Return ``(name, value text)`` of the ``-p``/``--param`` rules for this node.

    Those without a node prefix, and those whose prefix is the node's name after the remaps
    (:func:`node_path`).
    """
    name = node_path(args).rpartition('/')[2]
    rules = []
    for rule in _ros_options(args, ('-p', '--param')):
        target, _, text = rule.partition(':=')
        node, _, param = target.rpartition(':')
        if node in ('', name):
            rules.append((param, text))
    return rules


def node_path(args: Sequence[str]) -> str:
    """Return ``[namespace/]name`` of the node under the remaps of a command line.

    As rcl resolves them: the first ``-r``/``--remap`` rule for ``__node``
    (``__name``) that applies wins, then the first for ``__ns``. A rule with a
    node prefix applies only to the node of that name: the original name for
    ``__node``, the name it resolved to for ``__ns``.
    """
    rules = []                  # (node prefix or '', key, value) in order
    for rule in _ros_options(args, ('-r', '--remap')):
        target, _, value = rule.partition(':=')
        node, _, key = target.rpartition(':')
        rules.append((node, key, value.strip('/')))
    name = next((v for node, key, v in rules if key in ('__node', '__name') and
                 node in ('', NODE_NAME)), NODE_NAME)
    namespace = next((v for node, key, v in rules if key == '__ns' and node in ('', name)), '')
    return '/'.join(filter(None, (namespace, name)))


def main(args: Optional[List[str]] = None) -> int:
    """Run ``ipt_nav_node`` until SIGINT or SIGTERM, then send a final zero command.

    rclpy's own signal handlers are not installed: they shut the context down
    before a last message could be published. Nor do the signals raise
    KeyboardInterrupt, which could surface inside rclpy's C++ calls as another
    exception: they only set a flag, which the spin loop checks at least once
    per command period (the steady command timer keeps the executor waking).

    The ``--params-file`` files are read as the tools read them first, for the
    node's name and namespace after the remaps (:func:`node_path`): where two
    files give a parameter values of different types rcl keeps one without a
    word, so a quoted number after a number would go unnoticed; so would a quoted
    number given with ``-p`` (:func:`param_overrides`), which are checked too. The
    cross-field rules are the node's to check, on the values after the overrides.

    Returns:
        0 after a signal or for ``--help``, 2 when the parameters are invalid (an
        unreadable ``--params-file`` included) or an argument is not a ROS argument.
    """
    argv = sys.argv if args is None else args
    others = [word for word, ros in _words(argv[1:]) if not ros]
    if others in (['-h'], ['--help']):
        print(USAGE)
        return 0
    if others:      # rclpy would ignore them: a --params-file before --ros-args, say
        get_logger(NODE_NAME).fatal(f'unknown argument(s) {" ".join(others)}: ROS arguments '
                                    'follow --ros-args (ipt_nav_node --ros-args --params-file '
                                    'FILE)')
        return 2
    try:
        check_params_files(params_file_paths(argv), node_name=node_path(argv))
        for name, text in param_overrides(argv):
            check_param_override(name, text)
    except ConfigError as exc:
        get_logger(NODE_NAME).fatal(f'bad parameters: {exc}')
        return 2
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except _rclpy.RCLError as exc:       # e.g. a --params-file rcl cannot parse
        get_logger(NODE_NAME).fatal(f'cannot start: {one_line(exc)}')
        return 2
    signalled: List[int] = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda number, _frame: signalled.append(number))
    node = executor = None
    code = 0
    try:
        node = IptNavNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while not signalled:
            executor.spin_once(timeout_sec=1.0 / node.config.cmd_rate_hz)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ParameterException, ConfigError) as exc:
        get_logger(NODE_NAME).fatal(f'bad parameters: {exc}')
        code = 2
    finally:
        if node is not None:
            node.halt()
            node.destroy_node()
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
