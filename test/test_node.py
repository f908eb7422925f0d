"""ipt_nav_node in this process: parameters from the schema, validated changes, threading.

The end-to-end behaviour over DDS between processes is in test_node_e2e.py.
"""

import math
import os
import signal
import threading
import time
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import TwistStamped
from rcl_interfaces.msg import ParameterType
from rclpy.context import Context
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from nav_msgs.msg import Odometry
from std_srvs.srv import Trigger

from ipt_nav import config, draw, messages, params, synth
from ipt_nav import node as node_module
from ipt_nav.config import ConfigError
from ipt_nav.messages import array_to_image_fields, ns_to_stamp_fields
from ipt_nav.node import (DEFAULTS, THROTTLE_S, IptNavNode, main, node_path, param_overrides,
                          params_file_paths)
from ipt_nav.supervision import LEVEL_ERROR, LEVEL_OK, LEVEL_WARN, Decision
from ipt_nav.steering import STOP, Command
from ros_helpers import NS, Probe, diagnostic_values, unique_domain_id

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
YAML = os.path.join(ROOT, 'config', 'ipt_nav.yaml')
PARAMS_FILE = ['--ros-args', '--params-file', YAML]


@pytest.fixture(scope='module')
def context():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=unique_domain_id(1))
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def node(context):
    n = IptNavNode(context=context, cli_args=PARAMS_FILE)
    yield n
    n.destroy_node()


@pytest.fixture
def main_signals():
    """Put back the SIGINT and SIGTERM handlers that :func:`main` installs."""
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    yield
    for s, h in handlers.items():
        signal.signal(s, h)


def test_every_key_of_the_params_file_is_declared_and_in_range(node):
    with open(YAML, encoding='utf-8') as stream:
        shipped = params.params_from_yaml(yaml.safe_load(stream))
    assert set(shipped) == {f.name for f in config.fields()}
    for name, value in shipped.items():
        assert node.has_parameter(name), name
        declared = node.get_parameter(name).value
        assert (list(declared) if isinstance(value, list) else declared) == value, name
        descriptor = node.describe_parameter(name)
        for ranges in (descriptor.floating_point_range, descriptor.integer_range):
            for r in ranges:
                assert r.from_value <= value <= r.to_value, name
    assert node.config == params.load_params_file(YAML)


def test_descriptors_come_from_the_schema(node):
    types = {bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
             float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING,
             tuple: ParameterType.PARAMETER_DOUBLE_ARRAY}
    for f in config.fields():
        meta = f.metadata
        d = node.describe_parameter(f.name)
        kind = type(getattr(DEFAULTS, f.name))
        assert d.type == types[kind], f.name
        assert d.description == meta['description'] and d.description.endswith(']')
        assert d.read_only == meta['read_only'], f.name
        if meta['low'] is not None and kind in (int, float):
            r = (d.floating_point_range or d.integer_range)[0]
            assert (r.from_value, r.to_value) == (meta['low'], meta['high']), f.name
        elif meta['low'] is not None:
            assert f"[{meta['low']}, {meta['high']}]" in d.additional_constraints
        for choice in meta['choices']:
            assert choice in d.additional_constraints, f.name
    assert node.describe_parameter('cmd_rate_hz').read_only
    assert not node.describe_parameter('roi_radius_m').read_only


def test_set_parameters_are_validated_as_a_whole_then_applied(node):
    # Cross-field rule: edge_low <= edge_high (50 by default).
    result = node.set_parameters([Parameter('edge_low', value=60.0)])[0]
    assert not result.successful and 'edge_low must not exceed edge_high' in result.reason
    assert node.get_parameter('edge_low').value == 40.0 and node.config.edge_low == 40.0
    result = node.set_parameters_atomically([Parameter('edge_low', value=60.0),
                                             Parameter('edge_high', value=70.0)])
    assert result.successful, result.reason
    assert (node.config.edge_low, node.config.edge_high) == (60.0, 70.0)
    # Choices, ranges, types and read-only flags are enforced too.
    for name, value, words in (('detector', 'surf', 'not one of sift, orb, klt'),
                               ('roi_radius_m', 100.0, ''),
                               ('roi_radius_m', 'far', ''),
                               ('cmd_rate_hz', 20.0, 'read-only'),
                               ('window_width_px', 10, 'must be odd')):
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and words in result.reason, (name, value, result.reason)
    assert node.config.roi_radius_m == 1.5 and node.config.detector == 'sift'


def diagnostics(probe):
    msg = probe.last('diagnostics')
    return diagnostic_values(msg) if msg is not None else {}


def _image(stamp_ns: int, value: int = 0, gray=None) -> Image:
    """Return a mono8 image stamped ``stamp_ns``: ``gray``, or 128x96 noise seeded by ``value``."""
    if gray is None:
        gray = np.random.default_rng(value).integers(0, 256, (96, 128), dtype=np.uint8)
    fields = array_to_image_fields(gray, 'mono8')
    msg = Image(height=fields.height, width=fields.width, encoding=fields.encoding,
                step=fields.step, data=fields.data)
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_stamp_fields(stamp_ns)
    return msg


def _odometry(stamp_ns: int, x_m: float, yaw_rad: float = 0.0) -> Odometry:
    msg = Odometry()
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_stamp_fields(stamp_ns)
    msg.pose.pose.position.x = x_m
    msg.pose.pose.orientation.z = math.sin(0.5 * yaw_rad)
    msg.pose.pose.orientation.w = math.cos(0.5 * yaw_rad)
    return msg


def test_accepted_parameters_reach_the_running_pipeline(node, context, monkeypatch):
    renders = []
    monkeypatch.setattr(draw, 'debug_image', lambda *a: renders.append(a))
    assert node.set_parameters([Parameter('detector', value='orb')])[0].successful
    probe = Probe(context=context, debug=False)
    probe._executor.add_node(node)
    try:
        images = probe.publishers_by_topic['/camera/image_raw']
        diagnostics = probe.subscriptions_by_key['diagnostics']
        # Matched both ways first: a report published before discovery ends is lost.
        odom = probe.publishers_by_topic['/odom']
        assert probe.spin_until(lambda: images.get_subscription_count() > 0
                                and odom.get_subscription_count() > 0
                                and diagnostics.get_publisher_count() > 0, 10.0)
        odom.publish(_odometry(NS, 0.0))
        assert probe.spin_until(lambda: node._odometry.latest_stamp_ns == NS, 5.0)
        sent = time.monotonic()
        images.publish(_image(NS))
        assert probe.spin_until(lambda: node._counts['images'] == 1
                                and node._inbox._item is None, 5.0)
        assert node._pipe.cfg.detector == 'orb'
        # Report now: the 1 Hz timer may only fire after the 1 s watchdog has stopped the robot.
        node._on_diagnostics_timer()
        assert probe.spin_until(lambda: any(
            diagnostic_values(m).get('status') == 'first_frame'
            for m in probe.since('diagnostics', sent)), 3.0)
        assert renders == [], 'no debug image without a subscriber'
    finally:
        probe._executor.remove_node(node)
        probe.destroy_node()


def test_slow_processing_neither_delays_the_commands_nor_queues_frames(node, context):
    calls = []
    real_process = node._pipe.process

    def slow_process(frame):
        calls.append(time.monotonic())
        time.sleep(0.6)
        return real_process(frame)
    node._pipe.process = slow_process
    probe = Probe(context=context, debug=False)
    probe._executor.add_node(node)
    try:
        images = probe.publishers_by_topic['/camera/image_raw']
        odom = probe.publishers_by_topic['/odom']
        assert probe.spin_until(lambda: images.get_subscription_count() > 0, 5.0)
        start = time.monotonic()
        for k in range(10):                         # 20 Hz for half a second
            stamp = NS + k * NS // 20
            odom.publish(_odometry(stamp, 0.01 * k))
            images.publish(_image(stamp, k))
            probe.spin_for(0.05)
        probe.spin_for(0.5)
        window = [t for t, _ in probe.received['cmd_vel'] if t > start]
        # 10 Hz commands throughout, although each frame takes 0.6 s.
        assert len(window) >= 8 and np.max(np.diff(window)) < 0.35
        probe.spin_until(lambda: node._inbox.dropped + len(calls) >= 10, 3.0)
        assert len(calls) <= 3 and node._inbox.dropped >= 7
    finally:
        probe._executor.remove_node(node)
        probe.destroy_node()


def test_best_effort_images_and_camera_info_reach_the_node(node, context):
    # Most camera drivers publish best effort: a reliable subscription would hear nothing.
    camera = rclpy.create_node('best_effort_camera', context=context)
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    images = camera.create_publisher(Image, '/camera/image_raw', qos)
    infos = camera.create_publisher(CameraInfo, '/camera/camera_info', qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        end = time.monotonic() + 5.0
        while time.monotonic() < end and not (
                node._counts['images'] and node._counts['camera_info']):
            images.publish(_image(NS))
            infos.publish(_camera_info((100.0, 0.0, 63.5, 0.0, 100.0, 47.5, 0.0, 0.0, 1.0)))
            executor.spin_once(timeout_sec=0.05)
        assert node._counts['images'] and node._counts['camera_info']
    finally:
        executor.remove_node(node)
        executor.shutdown()
        camera.destroy_node()


def test_an_obstacle_ahead_right_turns_left_and_shows_on_the_right_of_the_scan(
        node, monkeypatch):
    sent = {'cmd_vel': [], 'occupancy': []}
    monkeypatch.setattr(node._cmd_pub, 'publish', sent['cmd_vel'].append)
    monkeypatch.setattr(node._scan_pub, 'publish', sent['occupancy'].append)
    scene = synth.Scene(boxes=(synth.Box(1.25, -0.3, 0.0, 0.35, 0.35, 0.6, texture_seed=3,
                                         texture='crate'),), floor_seed=1)
    camera = synth.paper_camera()
    for k in range(3):                          # 4 cm apart: every frame closes a pair
        stamp = NS + k * NS // 4
        node._on_odometry(_odometry(stamp, 0.04 * k))
        seen = synth.render(camera, (0.04 * k, 0.0, 0.0), scene)
        gray = np.where(seen.labels == synth.LABEL_OBSTACLE, seen.gray // 3, seen.gray)
        node._image_rx.mark(node._now_ns())     # as _on_image does: the inputs are fresh
        node._handle_image(_image(stamp, gray=gray.astype(np.uint8)))
    assert node._decision.status == 'ok', node._decision
    twist = sent['cmd_vel'][-1]
    assert twist.linear.x > 0.0 and twist.angular.z > 0.0     # REP-103: positive turns left
    scan = sent['occupancy'][-1]
    assert (scan.header.stamp.sec, scan.header.stamp.nanosec) == ns_to_stamp_fields(stamp)
    assert scan.header.frame_id == 'base_link' and scan.angle_min < scan.angle_max
    ranges = np.array(scan.ranges)
    bearings = scan.angle_min + scan.angle_increment * np.arange(len(ranges))
    assert np.any(np.isfinite(ranges)) and np.all(bearings[np.isfinite(ranges)] < 0.0)
    assert scan.range_max == node.config.roi_radius_m      # no contact is kept beyond the ROI


def test_twist_stamped_output_in_the_base_frame(context):
    node = IptNavNode(context=context, cli_args=PARAMS_FILE + [
        '-p', 'use_twist_stamped:=true', '-p', 'base_frame_id:=base_footprint'])
    probe = Probe(context=context, debug=False, cmd_type=TwistStamped)
    probe._executor.add_node(node)
    try:
        assert probe.spin_until(lambda: len(probe.received['cmd_vel']) >= 2, 5.0)
        msg = probe.last('cmd_vel')
        assert msg.header.frame_id == 'base_footprint'
        assert msg.twist.linear.x == 0.0 and msg.twist.angular.z == 0.0  # no input yet
    finally:
        probe._executor.remove_node(node)
        probe.destroy_node()
        node.destroy_node()


def _compressed(stamp_ns: int, gray, ext: str = '.png') -> CompressedImage:
    msg = CompressedImage(format='mono8; png compressed' if ext == '.png' else 'jpeg',
                          data=cv2.imencode(ext, gray)[1].tobytes())
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_stamp_fields(stamp_ns)
    return msg


def test_compressed_transport_listens_beside_the_remapped_base_topic(context):
    node = IptNavNode(context=context, cli_args=PARAMS_FILE + [
        '-p', 'image_transport:=compressed', '-r', 'camera/image_raw:=/front/image_raw'])
    camera = rclpy.create_node('compressed_camera', context=context)
    qos = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)
    images = camera.create_publisher(CompressedImage, '/front/image_raw/compressed', qos)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        assert node._image_sub.topic_name == '/front/image_raw/compressed'
        assert node._image_sub.msg_type is CompressedImage
        assert node.describe_parameter('image_transport').read_only
        end = time.monotonic() + 5.0
        while time.monotonic() < end and not node._counts['images']:
            images.publish(_compressed(NS, np.zeros((96, 128), np.uint8)))
            executor.spin_once(timeout_sec=0.05)
        assert node._counts['images']
    finally:
        executor.remove_node(node)
        executor.shutdown()
        camera.destroy_node()
        node.destroy_node()
    raw = IptNavNode(context=context, cli_args=PARAMS_FILE)
    assert (raw._image_sub.topic_name, raw._image_sub.msg_type) == ('/camera/image_raw', Image)
    raw.destroy_node()
    with pytest.raises(ConfigError, match='image_transport.*theora.*raw, compressed'):
        IptNavNode(context=context, cli_args=PARAMS_FILE + ['-p', 'image_transport:=theora'])


def test_compressed_images_drive_the_pipeline_as_raw_ones_and_garbage_stops(context):
    node = IptNavNode(context=context,
                      cli_args=PARAMS_FILE + ['-p', 'image_transport:=compressed'])
    try:
        scene = synth.Scene(boxes=(synth.Box(1.25, -0.3, 0.0, 0.35, 0.35, 0.6, texture_seed=3,
                                             texture='crate'),), floor_seed=1)
        camera = synth.paper_camera()
        for k in range(3):
            stamp = NS + k * NS // 4
            node._on_odometry(_odometry(stamp, 0.04 * k))
            seen = synth.render(camera, (0.04 * k, 0.0, 0.0), scene)
            node._image_rx.mark(node._now_ns())
            node._handle_image(_compressed(stamp, seen.gray.astype(np.uint8)))
        assert node._decision.status == 'ok', node._decision
        assert node._decision.command.angular_rad_s > 0.0         # away from the box, left
        node._handle_image(CompressedImage(format='jpeg', data=b'not a jpeg'))
        assert node._decision.status == 'bad_image' and node._decision.command == STOP
        assert 'cannot decode 10-byte compressed image' in node._decision.reason
        assert node._counts['bad_images'] == 1
    finally:
        node.destroy_node()


def test_a_params_file_error_names_the_key(context, tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    roi_radius_m: 2\n')
    with pytest.raises(InvalidParameterTypeException, match='roi_radius_m'):
        IptNavNode(context=context, cli_args=['--ros-args', '--params-file', str(bad)])
    bad.write_text('/**:\n  ros__parameters:\n    refine_low_mm: 90.0\n')
    with pytest.raises(ConfigError, match='refine_low_mm must not exceed refine_high_mm'):
        IptNavNode(context=context, cli_args=['--ros-args', '--params-file', str(bad)])
    bad.write_text('ipt_nav_node:\n  ros__parameters:\n    camera_height: 0.6\n')
    with pytest.raises(ConfigError, match='unknown parameter.*camera_height'):
        IptNavNode(context=context, cli_args=['--ros-args', '--params-file', str(bad)])
    sim_time = IptNavNode(context=context, cli_args=['--ros-args', '-p', 'use_sim_time:=true'])
    sim_time.destroy_node()                 # rclpy's own parameters are no typo


def test_main_returns_2_on_bad_parameters(tmp_path, main_signals):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    detector: surf\n')
    broken = tmp_path / 'broken.yaml'         # rcl itself refuses it: no context at all
    broken.write_text('/**:\n  ros__parameters:\n    detector: [unclosed\n')
    # After a file with a number, rcl drops a quoted one silently: the node never sees it.
    quoted = tmp_path / 'quoted.yaml'
    quoted.write_text('/**:\n  ros__parameters:\n    camera_height_m: "0.5"\n')
    for path in (bad, broken, tmp_path / 'missing.yaml'):
        assert main(['ipt_nav_node', '--ros-args', '--params-file', str(path)]) == 2, path
    assert main(['ipt_nav_node', '--ros-args', '--params-file', YAML, '--params-file',
                 str(quoted)]) == 2
    # Not a ROS argument: rclpy would ignore it and run on the defaults.
    assert main(['ipt_nav_node', '--params-file', str(quoted)]) == 2
    assert main(['ipt_nav_node', '--ros-args', '--params-file', YAML, '--', 'extra']) == 2
    # A ROS argument rcl cannot parse: rclpy.init fails.
    assert main(['ipt_nav_node', '--ros-args', '-r', 'no_remap_rule']) == 2


def test_node_path_resolves_the_remaps_as_rcl():
    cases = [[], ['-r', '__ns:=/robot1'], ['-r', '__node:=nav', '-r', '__node:=second'],
             ['--remap', 'ipt_nav_node:__node:=nav'], ['-r', 'other:__node:=nav'],
             ['-r', '__name:=nav2', '-r', '__ns:=/a/b'], ['-r', '__ns:=/x', '-r', '__ns:=/y'],
             ['-r', 'cmd_vel:=/robot/cmd_vel', '-p', 'detector:=orb'],
             ['-r', '__node:=nav', '-r', 'nav:__ns:=/x'],
             ['-r', 'ipt_nav_node:__ns:=/x', '-r', '__node:=nav']]
    for remaps in cases:
        args = ['ipt_nav_node', '--ros-args', *remaps]
        ctx = Context()
        rclpy.init(context=ctx, args=args, domain_id=unique_domain_id(1))
        try:
            probe = rclpy.create_node(config.NODE_NAME, context=ctx)
            assert '/' + node_path(args) == probe.get_fully_qualified_name(), remaps
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)


def test_main_checks_the_params_files_for_its_namespace(tmp_path, main_signals):
    ns = tmp_path / 'robot1.yaml'
    args = ['ipt_nav_node', '--ros-args', '-r', '__ns:=/robot1', '--params-file', YAML,
            '--params-file', str(ns)]
    # Its section, after a number: the quoted one is found.
    ns.write_text('/robot1/ipt_nav_node:\n  ros__parameters:\n    camera_height_m: "0.5"\n')
    assert main(args) == 2
    # A file with only the namespaced node's section is no error: it runs until SIGTERM.
    ns.write_text('/robot1/ipt_nav_node:\n  ros__parameters:\n    camera_height_m: 0.5\n')
    timer = threading.Timer(1.0, signal.raise_signal, (signal.SIGTERM,))
    timer.start()
    code = main(args)
    timer.cancel()
    assert code == 0


def _main_until_sigterm(args):
    """Run :func:`main` with ``args``; SIGTERM after 1 s stops it if it runs."""
    timer = threading.Timer(1.0, signal.raise_signal, (signal.SIGTERM,))
    timer.start()
    try:
        return main(args)
    finally:
        timer.cancel()


def test_command_line_overrides_take_part_in_the_cross_field_rules(tmp_path, main_signals):
    low = tmp_path / 'low.yaml'
    low.write_text('/**:\n  ros__parameters:\n    edge_low: 60.0\n')
    args = ['ipt_nav_node', '--ros-args', '--params-file', YAML, '--params-file', str(low)]
    assert main(args) == 2              # above the default edge_high
    # rcl applies -p after the files: the parameters the node gets are valid.
    assert _main_until_sigterm(args + ['-p', 'edge_high:=70.0']) == 0
    assert _main_until_sigterm(args + ['-p', 'edge_low:=45.0']) == 0


def test_a_quoted_number_on_the_command_line_after_a_file_is_refused(main_signals):
    # As for a quoted number in a later file, rcl keeps the file's double without a word.
    assert _main_until_sigterm(['ipt_nav_node', '--ros-args', '--params-file', YAML,
                                '-p', "camera_height_m:='0.5'"]) == 2
    # Another node's rule is not this node's to check.
    assert _main_until_sigterm(['ipt_nav_node', '--ros-args', '--params-file', YAML,
                                '-p', "other:camera_height_m:='0.5'"]) == 0


def test_param_overrides_are_the_rules_for_this_node_under_its_remaps():
    args = ['ipt_nav_node', '--ros-args', '-p', 'a:=1', '-r', '__node:=nav', '--param',
            "nav:b:='x'", '-p', 'ipt_nav_node:c:=2.0', '-p', 'd:=[1.0, 2.0]']
    assert param_overrides(args) == [('a', '1'), ('b', "'x'"), ('d', '[1.0, 2.0]')]
    assert param_overrides(['ipt_nav_node', '-p', 'a:=1']) == []     # not a ROS argument


def test_check_param_override_reads_the_value_as_rcl_does():
    params.check_param_override('camera_height_m', '0.5')
    params.check_param_override('use_sim_time', 'true')
    for name, text, why in (('camera_height_m', "'0.5'", 'camera_height_m'),
                            ('camera_height_m', '1', 'is an integer'),
                            ('camera_height_m', '-0.5', 'camera_height_m'),
                            ('camera_hieght_m', '0.5', 'unknown parameter')):
        with pytest.raises(ConfigError, match=why):
            params.check_param_override(name, text)


def test_help_prints_the_usage(capsys):
    assert main(['ipt_nav_node', '--help']) == 0
    assert capsys.readouterr().out.startswith('usage: ipt_nav_node [--ros-args')


def test_params_files_are_the_ros_arguments_only():
    assert params_file_paths(['x', '--params-file', 'a', '--ros-args', '-p', 'k:=1',
                              '--params-file', 'b', '--', '--params-file', 'c', '--ros-args',
                              '--params-file', 'd']) == ['b', 'd']


def test_supervision_levels_are_diagnostic_status_levels():
    assert (LEVEL_OK, LEVEL_WARN, LEVEL_ERROR) == (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                                                   DiagnosticStatus.ERROR)


def test_held_stops_keep_the_reason_of_the_stop(node):
    node._on_odometry(_odometry(NS, 0.0))
    node._on_image(_image(NS))
    node._decide(Decision(STOP, 'blocked', 'no free gap', LEVEL_WARN))
    node._decide(Decision(STOP, 'accumulating', 'baseline 0.0 mm so far', LEVEL_WARN))
    assert node._last_stop == 'blocked: no free gap'
    # A turn in place is a stop of the base's travel too; driving on is not.
    node._decide(Decision(Command(0.0, 0.3, False), 'turning', 'turning 40 deg more',
                          LEVEL_WARN))
    assert node._last_stop == 'turning: turning 40 deg more'
    node._decide(Decision(Command(0.05, 0.1, False), 'ok', 'heading +10 deg', LEVEL_OK))
    assert node._last_stop == 'turning: turning 40 deg more'


def test_repeated_image_stamps_are_ignored_and_late_odometry_is_reordered(node):
    for k in (0, 2, 1):                       # the sample at 1 ms comes late
        node._on_odometry(_odometry(NS + k * 1_000_000, 0.0))
    assert len(node._odometry) == 3 and node._counts['time_resets'] == 0
    node._handle_image(_image(NS + 1_000_000))
    first = node._decision
    node._handle_image(_image(NS + 1_000_000))
    assert node._counts['duplicate_images'] == 1 and node._decision is first
    assert first.status == 'first_frame'
    # An image 1 ms older than the last: late, ignored (not a clock reset).
    node._handle_image(_image(NS))
    assert node._counts['late_images'] == 1 and node._decision is first
    assert node._counts['time_resets'] == 0
    # Odometry more than odom_tolerance_s older than the newest, and the next sample too:
    # the clock went back.
    node._on_odometry(_odometry(NS - int(0.5 * NS), 0.0))
    assert len(node._odometry) == 3 and node._counts['time_resets'] == 0    # held back
    node._on_odometry(_odometry(NS - int(0.45 * NS), 0.0))
    assert len(node._odometry) == 2 and node._counts['time_resets'] == 1
    # So does an image: the pipeline starts over.
    node._handle_image(_image(NS - int(0.5 * NS)))
    assert node._counts['time_resets'] == 2 and node._decision is not first
    assert node._decision.status == 'first_frame'


def test_images_going_back_reset_once_their_odometry_went_back_too(node, monkeypatch):
    resets = []
    real_reset = node._pipe.reset
    monkeypatch.setattr(node._pipe, 'reset', lambda: resets.append(1) or real_reset())
    node._on_odometry(_odometry(10 * NS, 0.0))
    node._handle_image(_image(10 * NS))
    for k in range(3):          # 5 s back, no odometry for them yet: three stops, no reset
        node._handle_image(_image(5 * NS + k * NS // 10))
        assert node._decision.status == 'no_odometry' and node._decision.command.stop
    assert not resets and node._counts['images_without_odometry'] == 3
    for k in (3, 4):                    # the clock went back: a new epoch
        node._on_odometry(_odometry(5 * NS + k * NS // 10, 0.0))
    assert node._counts['time_resets'] == 1
    node._handle_image(_image(5 * NS + 3 * NS // 10))
    assert resets == [1] and node._counts['time_resets'] == 2
    assert node._decision.status == 'first_frame'


def test_a_stray_old_image_is_ignored_and_keeps_the_pipeline(node, monkeypatch):
    resets = []
    monkeypatch.setattr(node._pipe, 'reset', lambda: resets.append(1))
    for k in range(3):
        node._on_odometry(_odometry(NS + k * NS // 2, 0.0))
    node._handle_image(_image(2 * NS))
    node._decide(Decision(STOP, 'blocked', 'no free gap', LEVEL_WARN))
    node._handle_image(_image(NS + NS // 2))      # 0.5 s back, its odometry did not go back
    assert not resets and node._counts['late_images'] == 1
    assert node._counts['time_resets'] == 0 and node._decision.status == 'blocked'


def test_an_image_ahead_of_its_odometry_waits_for_it(node, monkeypatch):
    poses = []
    real_process = node._pipe.process
    monkeypatch.setattr(node._pipe, 'process',
                        lambda frame: poses.append(frame.pose) or real_process(frame))
    node._on_odometry(_odometry(NS, 0.0))
    later = threading.Timer(0.03, node._on_odometry, (_odometry(NS + NS // 10, 0.1),))
    later.start()
    node._handle_image(_image(NS + NS // 20))     # 50 ms after the newest odometry
    later.join()
    assert poses[-1][0] == pytest.approx(0.05)    # interpolated, not the last pose (0.0)
    # No more odometry within odom_tolerance_s: the newest pose, as it is.
    node._handle_image(_image(NS + 3 * NS // 20, 1))
    assert poses[-1][0] == pytest.approx(0.1)


def test_unstamped_images_and_odometry_take_their_arrival_time(node, monkeypatch):
    inbox = []
    monkeypatch.setattr(node._inbox, 'put', inbox.append)     # the worker gets nothing
    before = node._now_ns()
    node._on_odometry(_odometry(before, 0.0))                 # a stamping odometry driver
    node._on_image(_image(0))
    node._on_odometry(_odometry(0, 0.0))
    after = node._now_ns()
    assert before <= messages.stamp_to_ns(inbox[0].header.stamp) <= after
    assert before <= node._odometry.latest_stamp_ns <= after
    node._handle_image(inbox[0])
    assert node._decision.status == 'first_frame'             # paired, not no_odometry
    assert node._counts['unstamped_images'] == 1 and node._counts['unstamped_odometry'] == 1
    assert node._counts['images_without_odometry'] == 0


def test_stamp_0_is_a_time_on_a_clock_that_starts_at_0(context, monkeypatch):
    sim = IptNavNode(context=context, cli_args=PARAMS_FILE + ['-p', 'use_sim_time:=true'])
    try:
        inbox = []
        monkeypatch.setattr(sim._inbox, 'put', inbox.append)
        assert sim._now_ns() == 0                   # no /clock yet: a simulation at its start
        sim._on_odometry(_odometry(0, 0.0))
        sim._on_image(_image(0))
        assert messages.stamp_to_ns(inbox[0].header.stamp) == 0
        assert sim._counts['unstamped_images'] == sim._counts['unstamped_odometry'] == 0
    finally:
        sim.destroy_node()


class RecordingLogger:
    """Stands in for the node's logger: records (level, text, throttle_duration_sec)."""

    def __init__(self):
        self.calls = []

    def __getattr__(self, level):
        return lambda text, throttle_duration_sec=None: self.calls.append(
            (level, text, throttle_duration_sec))


def test_new_image_errors_watchdog_stops_and_the_intrinsics_source_are_logged(
        node, monkeypatch):
    log = RecordingLogger()
    monkeypatch.setattr(node, 'get_logger', lambda: log)
    for text in ('bad a', 'bad a', 'bad b', 'bad a'):
        node._log_image_error(text)
    assert log.calls == [('error', 'bad a', None), ('error', 'bad a', THROTTLE_S),
                         ('error', 'bad b', None), ('error', 'bad a', None)]
    log.calls.clear()
    node._on_command_timer()                # no input yet: the watchdog stops the robot
    ((level, text, throttle),) = log.calls
    assert level == 'warning' and text.startswith('stopping: ') and throttle == THROTTLE_S
    # Frames without CameraInfo: where the intrinsics come from is said once.
    log.calls.clear()
    for k in range(3):
        node._on_odometry(_odometry(NS + k * NS // 2, 0.01 * k))
        node._handle_image(_image(NS + k * NS // 2, k))
    said = [text for level, text, _ in log.calls if 'no CameraInfo yet' in text]
    assert len(said) == 1 and ('info', said[0], None) in log.calls


def test_diagnostics_give_each_inputs_rate_since_the_last_report(node, monkeypatch):
    sent = []
    monkeypatch.setattr(node, '_diag_pub', SimpleNamespace(publish=sent.append))
    wall = [100.0]
    monkeypatch.setattr(node_module.time, 'monotonic', lambda: wall[0])
    node._on_diagnostics_timer()                            # the first report, at 100 s
    for key, n in (('images', 10), ('odometry', 40), ('camera_info', 2)):
        node._counts[key] += n
    wall[0] = 102.0
    node._on_diagnostics_timer()                            # 2 s later
    node._counts['images'] += 3
    wall[0] = 103.0
    node._on_diagnostics_timer()
    rates = [{k: v[k] for k in ('image_rate_hz', 'odometry_rate_hz', 'camera_info_rate_hz')}
             for v in map(diagnostic_values, sent[1:])]
    assert rates == [dict(image_rate_hz='5.00', odometry_rate_hz='20.00',
                          camera_info_rate_hz='1.00'),
                     dict(image_rate_hz='3.00', odometry_rate_hz='0.00',
                          camera_info_rate_hz='0.00')]


def test_images_the_pipeline_rejects_count_as_bad(node):
    node._on_odometry(_odometry(NS, 0.0))
    tiny = _image(NS)
    tiny.height, tiny.width, tiny.step, tiny.data = 4, 4, 4, bytes(16)
    node._handle_image(tiny)
    assert node._counts['bad_images'] == 1 and node._decision.status == 'bad_image'


def test_odometry_without_a_yaw_is_named_as_the_reason_for_stopping(node):
    bad = _odometry(NS, 0.0)
    bad.pose.pose.orientation.w = 0.0               # the zero quaternion
    node._on_odometry(bad)
    node._handle_image(_image(NS))
    assert node._decision.status == 'no_odometry' and node._decision.command == STOP
    assert 'the last odometry on /odom has a non-finite pose' in node._decision.reason
    with node._lock:
        watchdog = node._current(node._now_ns())
    assert watchdog.status == 'watchdog' and watchdog.command == STOP
    assert 'zero orientation quaternion' in watchdog.reason
    assert node._counts['odometry_invalid'] == 1 and node._counts['odometry'] == 0
    node._on_odometry(_odometry(NS, 0.0))
    with node._lock:
        assert 'quaternion' not in node._current(node._now_ns()).reason


def _camera_info(k, model='plumb_bob', d=(0.0,) * 5, size=(128, 96)) -> CameraInfo:
    msg = CameraInfo(width=size[0], height=size[1], distortion_model=model, d=list(d))
    msg.k = [float(v) for v in k]
    return msg


def test_an_unusable_camera_info_stops_until_a_usable_one_comes(node):
    calibrated = (100.0, 0.0, 63.5, 0.0, 100.0, 47.5, 0.0, 0.0, 1.0)
    node._on_odometry(_odometry(NS, 0.0))
    node._on_camera_info(_camera_info(calibrated, 'equidistant', (0.1, 0.0, 0.0, 0.0)))
    node._handle_image(_image(NS))
    decision = node._decision
    assert decision.status == 'bad_camera_info' and decision.command == STOP
    assert decision.level == LEVEL_ERROR and "'equidistant' is not supported" in decision.reason
    assert node._counts['camera_info_errors'] == 1
    node._on_camera_info(_camera_info(calibrated))
    node._handle_image(_image(NS + NS // 10))
    assert node._decision.status != 'bad_camera_info'
    assert node._intrinsics_source == 'camera_info'
    # An uncalibrated camera (K[0] = 0, as CameraInfo defines it) leaves the parameters.
    node._on_camera_info(_camera_info((0.0,) * 9))
    assert node._intrinsics_source == 'parameters (CameraInfo uncalibrated)'
    node._apply_requests()
    assert node._pipe._intrinsics is None and node._counts['camera_info_errors'] == 1


def test_a_clock_reset_under_an_unusable_camera_info_waits_for_a_usable_one(node):
    # The pipeline refuses the frame without resetting: no pipeline reset is counted until
    # a usable CameraInfo lets one through.
    calibrated = (100.0, 0.0, 63.5, 0.0, 100.0, 47.5, 0.0, 0.0, 1.0)
    node._on_odometry(_odometry(NS, 0.0))
    node._handle_image(_image(NS))
    for back_s in (0.5, 0.45):                  # the odometry went back: confirmed
        node._on_odometry(_odometry(NS - int(back_s * NS), 0.0))
    assert node._counts['time_resets'] == 1
    node._on_camera_info(_camera_info(calibrated, 'equidistant'))
    node._handle_image(_image(NS - NS // 2))
    assert node._decision.status == 'bad_camera_info' and node._counts['time_resets'] == 1
    node._on_camera_info(_camera_info(calibrated))
    node._handle_image(_image(NS - int(0.45 * NS)))
    assert node._decision.status == 'first_frame' and node._counts['time_resets'] == 2


def test_camera_info_of_another_aspect_ratio_stops(node):
    node._on_odometry(_odometry(NS, 0.0))
    node._on_camera_info(_camera_info((100.0, 0.0, 63.5, 0.0, 100.0, 63.5, 0.0, 0.0, 1.0),
                                      size=(128, 128)))
    node._handle_image(_image(NS))
    assert node._decision.status == 'bad_camera_info' and node._decision.command == STOP
    assert node._decision.level == LEVEL_ERROR and 'do not scale' in node._decision.reason


def _stalling(node, stall_s):
    """Let the node's first process() call through, then stall the later ones."""
    real_process, calls, stalled = node._pipe.process, [], threading.Event()

    def process(frame):
        calls.append(frame)
        if len(calls) > 1:
            stalled.set()
            time.sleep(stall_s)
        return real_process(frame)
    node._pipe.process = process
    return stalled


def _feed(probe, seconds, until=lambda: False):
    """Publish odometry and an image at 20 Hz for ``seconds`` (or until ``until()``)."""
    images, odom = (probe.publishers_by_topic[t] for t in ('/camera/image_raw', '/odom'))
    assert probe.spin_until(lambda: images.get_subscription_count() > 0, 5.0)
    for k in range(int(20 * seconds)):
        stamp = NS + k * NS // 20
        odom.publish(_odometry(stamp, 0.001 * k))
        images.publish(_image(stamp, k))
        probe.spin_for(0.05)
        if until():
            return


def test_a_stalled_worker_stops_the_robot(context):
    node = IptNavNode(context=context, cli_args=PARAMS_FILE + ['-p', 'watchdog_timeout_s:=0.5'])
    stalled = _stalling(node, 2.5)
    probe = Probe(context=context, debug=False)
    probe._executor.add_node(node)
    try:
        _feed(probe, 1.5)
        assert stalled.is_set()
        creep = [t for t, m in probe.received['cmd_vel'] if m.linear.x > 0.0]
        assert creep, 'the first frame gave the start-up creep'
        # Inputs stay fresh, but the decision ages: zero after watchdog_timeout_s.
        later = [m for t, m in probe.received['cmd_vel'] if t > creep[-1] + 0.01]
        assert later and all(m.linear.x == 0.0 for m in later)
        decision = node._current(node._now_ns())
        assert decision.status == 'watchdog' and 'processing stalled' in decision.reason
    finally:
        probe._executor.remove_node(node)
        probe.destroy_node()
        node.destroy_node()


def test_halt_sends_the_zero_before_waiting_for_the_worker(context):
    node = IptNavNode(context=context, cli_args=PARAMS_FILE)
    stalled = _stalling(node, 2.0)
    probe = Probe(context=context, debug=False)
    probe._executor.add_node(node)
    try:
        _feed(probe, 1.0, until=stalled.is_set)
        assert stalled.is_set() and probe.last('cmd_vel').linear.x > 0.0
        # As in main(): the spin loop has ended, no timer re-publishes the command.
        probe._executor.remove_node(node)
        asked = time.monotonic()
        halting = threading.Thread(target=node.halt)
        halting.start()
        assert probe.spin_until(lambda: any(
            t > asked and m.linear.x == 0.0 for t, m in probe.received['cmd_vel']), 1.5)
        assert halting.is_alive()           # the worker is still busy for another 0.5 s
        halting.join(5.0)
    finally:
        probe.destroy_node()
        node.destroy_node()


def test_a_tick_never_sends_an_older_decision_after_a_newer_one(node, monkeypatch):
    sent, publishing = [], threading.Event()
    real = node._publish_command

    def descheduled_tick(command, now_ns):
        if threading.current_thread().name == 'tick':   # between choosing and publishing
            publishing.set()
            time.sleep(0.05)
        sent.append(command)
        real(command, now_ns)
    monkeypatch.setattr(node, '_publish_command', descheduled_tick)
    node._on_odometry(_odometry(NS, 0.0))
    with node._lock:                    # an image just arrived: the watchdog does not stop
        node._image_rx.mark(node._now_ns())
    drive = Command(0.04, 0.0, False)
    node._decide(Decision(drive, 'ok', 'heading +0 deg', LEVEL_OK))
    tick = threading.Thread(target=node._on_command_timer, name='tick')
    tick.start()
    assert publishing.wait(5.0)
    node._decide(Decision(STOP, 'blocked', 'no free gap', LEVEL_WARN))
    tick.join(5.0)
    assert sent == [drive, drive, STOP]     # the newer decision goes out last


def test_an_odometry_jump_resets_like_a_clock_reset(node):
    node._on_odometry(_odometry(NS, 0.0))
    node._on_odometry(_odometry(NS + NS // 20, 0.05))         # 1 m/s: motion
    assert len(node._odometry) == 2 and node._counts['odometry_jumps'] == 0
    node._on_odometry(_odometry(NS + NS // 10, 2.05))         # 2 m in 50 ms: a pose reset?
    assert len(node._odometry) == 2 and node._odom_epoch == 0    # held until the next one
    node._on_odometry(_odometry(NS + 3 * NS // 20, 2.05, 0.2))     # follows it: 4 rad/s turning
    assert len(node._odometry) == 2 and node._counts['odometry_jumps'] == 1
    assert node._odom_epoch == 1 and node._counts['time_resets'] == 0
    assert 'reset' not in node._requests          # the next image's epoch restarts the pipeline
    for k, yaw in ((4, 3.0), (5, 3.0)):             # the heading reset alone
        node._on_odometry(_odometry(NS + k * NS // 20, 2.05, yaw))
    assert node._odom_epoch == 2 and node._counts['odometry_jumps'] == 2
    # One outlier, and one sample more than odom_tolerance_s late: each is dropped once the
    # next sample goes on from the history; the epoch stays.
    for k, x, stamp in ((6, 5.0, None), (7, 2.05, None), (8, 2.05, NS), (9, 2.05, None)):
        node._on_odometry(_odometry(stamp or NS + k * NS // 20, x, 3.0))
    assert node._odom_epoch == 2 and node._counts['odometry_dropped'] == 2
    assert node._counts['odometry_jumps'] == 2 and node._counts['time_resets'] == 0
    assert len(node._odometry) == 4 and node._odometry.latest_stamp_ns == NS + 9 * NS // 20


def test_pose_jumps_restart_the_pipeline_and_clock_resets_reset_it(node, monkeypatch):
    calls = []
    monkeypatch.setattr(node._pipe, 'reset', lambda: calls.append('reset'))
    monkeypatch.setattr(node._pipe, 'restart',
                        lambda why='', keep_memory=True: calls.append(('restart', keep_memory)))
    node._on_odometry(_odometry(NS, 0.0))
    node._handle_image(_image(NS))
    for k in (2, 3):                                          # a pose reset
        node._on_odometry(_odometry(NS + k * NS // 20, 2.0))
    node._handle_image(_image(NS + NS // 10))                 # of the new odometry epoch
    # The pose jump keeps a stop but not the contacts stored in the old odometry frame.
    assert calls == [('restart', False)]
    # Odometry going back alone is a new epoch too: a held stop must stay.
    for k in (0, 1):
        node._on_odometry(_odometry(NS - NS // 2 + k * NS // 20, 0.0))
    node._apply_requests()
    assert calls == [('restart', False)] and node._odom_epoch == 2
    # The images going back too: a clock reset, from scratch.
    node._handle_image(_image(NS - NS // 2))
    assert calls[1] == 'reset'


def test_an_odometry_jump_while_an_image_is_decoded_is_not_paired_across(node, monkeypatch):
    node._on_odometry(_odometry(NS, 0.0))
    node._handle_image(_image(NS))
    node._on_odometry(_odometry(NS + NS // 2, 0.04))
    decode = node._decode

    def jump_meanwhile(msg):                # as the executor thread may, during decoding
        for k in (1, 2):                    # a jump, and the sample that confirms it
            node._on_odometry(_odometry(NS + NS // 2 + k * 1_000_000, 3.0))
        return decode(msg)

    monkeypatch.setattr(node, '_decode', jump_meanwhile)
    node._handle_image(_image(NS + NS // 2 + 1_000_000, 1))
    assert node._counts['odometry_jumps'] == 1
    assert node._decision.status == 'first_frame' and node._counts['pairs'] == 0


def test_the_reset_service_recovers_the_pipeline_with_the_next_image(node, context):
    for k in range(3):
        node._on_odometry(_odometry(NS + k * NS // 10, 0.0))
    node._handle_image(_image(NS))
    node._handle_image(_image(NS + NS // 10))
    assert node._decision.status == 'accumulating'            # standing: no baseline yet
    caller = rclpy.create_node('reset_caller', context=context)
    executor = SingleThreadedExecutor(context=context)
    try:
        client = caller.create_client(Trigger, f'/{config.NODE_NAME}/reset')
        assert client.wait_for_service(timeout_sec=5.0)
        executor.add_node(node)
        executor.add_node(caller)
        future = client.call_async(Trigger.Request())
        executor.spin_until_future_complete(future, timeout_sec=5.0)
        response = future.result()
    finally:
        executor.shutdown()
        caller.destroy_node()
    assert response.success and response.message.startswith('was accumulating: ')
    # The current command stands until the next image, which pairs afresh
    # (Pipeline.recover: what it ends and keeps is tested in test_pipeline).
    assert node._counts['resets'] == 1 and node._decision.status == 'accumulating'
    node._handle_image(_image(NS + 2 * NS // 10))
    assert node._decision.status == 'first_frame'
    assert node._decision.reason == 'recovery requested: pairing afresh'


def test_parameter_sets_that_change_no_pipeline_value_keep_the_pairing(node, monkeypatch):
    restarts = []
    real_restart = node._pipe.restart
    monkeypatch.setattr(node._pipe, 'restart',
                        lambda *a, **kw: restarts.append(a) or real_restart(*a, **kw))
    for k in range(3):
        node._on_odometry(_odometry(NS + k * NS // 10, 0.0))
    node._handle_image(_image(NS))
    # The value in use again, and a parameter of the node alone: at every frame they used to
    # restart the pairing, and the robot crept on without a decision.
    assert node.set_parameters([Parameter('linear_speed_m_s', value=0.04)])[0].successful
    assert node.set_parameters([Parameter('watchdog_timeout_s', value=2.0)])[0].successful
    node._handle_image(_image(NS + NS // 10))
    assert node._decision.status == 'accumulating' and not restarts
    assert node._pipe.cfg.watchdog_timeout_s == 2.0
    # use_camera_info set to the value it has keeps the CameraInfo in use.
    node._on_camera_info(_camera_info((100.0, 0.0, 63.5, 0.0, 100.0, 47.5, 0.0, 0.0, 1.0)))
    in_use = node._info_intrinsics
    assert in_use is not None
    assert node.set_parameters([Parameter('use_camera_info', value=True)])[0].successful
    assert node._info_intrinsics is in_use and node._intrinsics_source == 'camera_info'
    node._apply_requests()
    assert restarts == [('new intrinsics',)]        # the CameraInfo's own restart
    restarts.clear()
    # A real change restarts, and a second one before two frames pair stops.
    for k, beta in ((2, 30.0), (3, 31.0)):
        node._on_odometry(_odometry(NS + k * NS // 10, 0.0))
        assert node.set_parameters([Parameter('beta_zone1_mm', value=beta)])[0].successful
        node._handle_image(_image(NS + k * NS // 10))
    assert restarts == [('new parameters',)] * 2
    assert node._decision.status == 'unpaired' and node._decision.command.stop


def test_the_diagnostic_status_is_named_after_the_node_as_remapped(context, monkeypatch):
    names = []
    for remaps, name in (([], 'ipt_nav_node'),
                         (['-r', '__ns:=/robot1', '-r', '__node:=front_nav'], 'robot1/front_nav')):
        n = IptNavNode(context=context, cli_args=['--ros-args', *remaps])
        try:
            published = []
            monkeypatch.setattr(n._diag_pub, 'publish', published.append)
            n._on_diagnostics_timer()
            names.append(published[0].status[0].name)
            assert names[-1] == f'{name}: visual navigation'
        finally:
            n.destroy_node()


def test_processing_that_raises_twice_with_no_pair_between_stops_until_reset(node, monkeypatch):
    def raises(*args):
        raise RuntimeError('a bug in step 2')
    monkeypatch.setattr(node._pipe, '_pair', raises)          # every pair raises
    for k in range(8):
        node._on_odometry(_odometry(NS + k * NS // 4, 0.05 * k))
    inbox = []
    monkeypatch.setattr(node._inbox, 'put', inbox.append)
    statuses, reasons = [], []
    for k in range(8):                  # the pipeline alone would creep on between the errors
        node._on_image(_image(NS + k * NS // 4, k))
        node._inbox.get = lambda: inbox.pop(0) if inbox else None
        node._work()
        statuses.append((node._decision.status, node._decision.command.stop))
        reasons.append(node._decision.reason)
    assert statuses[:3] == [('first_frame', False), ('error', True), ('first_frame', False)]
    assert set(statuses[3:]) == {('error', True)}
    # A frame that did not raise after the second error: held stopped by the node.
    assert reasons[4].startswith('processing raised 2 times with no pair decided between')
    # ~/reset: the pipeline recovers and the errors count afresh.
    node._request(recover=True)
    node._apply_requests()
    assert node._errors_in_a_row == 0


def test_the_error_hold_ends_with_a_decided_pair_or_a_clock_reset(node, monkeypatch):
    from test_pipeline import scene
    from ipt_nav.synth import render
    real_pair, calls = node._pipe._pair, []

    def raises_twice(ctx):
        calls.append(1)
        if len(calls) <= 2:
            raise RuntimeError('a bug in step 2')
        return real_pair(ctx)
    monkeypatch.setattr(node._pipe, '_pair', raises_twice)
    cam, sc = node._pipe.camera(256, 192), scene()
    inbox = []
    monkeypatch.setattr(node._inbox, 'put', inbox.append)
    node._inbox.get = lambda: inbox.pop(0) if inbox else None
    statuses = []
    for k in range(12):                 # odometry drives on, 2 cm a frame
        stamp = NS + k * NS // 4
        node._on_odometry(_odometry(stamp, 0.02 * k))
        node._on_image(_image(stamp, gray=render(cam, (0.02 * k, 0.0, 0.0), sc).gray))
        node._work()
        statuses.append(node._decision.status)
    held = [i for i, s in enumerate(statuses) if s == 'error']
    assert len(calls) > 2 and len(held) > 2          # two errors, then held
    assert statuses[-1] not in ('error', 'unpaired')  # a decided pair ended the hold
    assert node._errors_in_a_row == 0
    # A clock reset starts the count afresh too.
    node._errors_in_a_row = 2
    node._request(reset=True)
    node._apply_requests()
    assert node._errors_in_a_row == 0


def _arrived_ago(arrival, node, age_s):
    """Make ``arrival`` ``age_s`` old on the node clock and on the wall clock."""
    arrival.node_ns = node._now_ns() - int(age_s * NS)
    arrival.wall_ns = time.monotonic_ns() - int(age_s * NS)


def test_either_input_going_stale_alone_stops_a_driving_robot(node):
    drive = Command(0.04, 0.1, False)
    node._decide(Decision(drive, 'ok', 'heading +5 deg', LEVEL_OK))
    timeout_s = node.config.watchdog_timeout_s
    for stale, fresh, words in ((node._odom_rx, node._image_rx, 'last odometry on /odom'),
                                (node._image_rx, node._odom_rx,
                                 'last image on /camera/image_raw')):
        _arrived_ago(fresh, node, 0.0)
        _arrived_ago(stale, node, 2 * timeout_s)
        with node._lock:
            decision = node._current(node._now_ns())
        assert decision.status == 'watchdog' and decision.command == STOP
        assert words in decision.reason and decision.level == LEVEL_ERROR
        _arrived_ago(stale, node, 0.0)
        with node._lock:
            assert node._current(node._now_ns()).command == drive


def test_the_node_clock_going_back_stops_and_resets_the_pipeline(node, monkeypatch):
    resets, sent = [], []
    monkeypatch.setattr(node._pipe, 'reset', lambda: resets.append(1))
    monkeypatch.setattr(node, '_publish_command', lambda command, now_ns: sent.append(command))
    drive = Command(0.04, 0.0, False)
    node._decide(Decision(drive, 'ok', 'heading +0 deg', LEVEL_OK))
    for arrival in (node._image_rx, node._odom_rx):
        _arrived_ago(arrival, node, 0.0)
    node._on_command_timer()
    assert sent[-1] == drive and node._counts['time_resets'] == 0
    node._last_tick_ns = node._now_ns() + 10 * NS          # the next tick is 10 s earlier
    node._on_command_timer()
    # What arrived before is of another time: stopped until new inputs, the pipeline reset.
    assert sent[-1] == STOP and node._counts['time_resets'] == 1
    with node._lock:
        assert node._current(node._now_ns()).status == 'watchdog'
    node._apply_requests()
    assert resets == [1]


def test_node_clock_steps_back_within_odom_tolerance_s_add_up_to_a_reset(node, monkeypatch):
    # Each tick a little behind the one before: jitter is measured from the latest tick,
    # so a clock that keeps going back is a reset once it is odom_tolerance_s behind.
    monkeypatch.setattr(node, '_publish_command', lambda command, now_ns: None)
    step_ns = int(0.6 * node._cfg.odom_tolerance_s * NS)
    for k, resets in ((0, 0), (1, 0), (2, 1)):
        monkeypatch.setattr(node, '_now_ns', lambda k=k: 100 * NS - k * step_ns)
        node._on_command_timer()
        assert node._counts['time_resets'] == resets, k


def test_stamp_0_is_a_time_only_within_odom_tolerance_s_of_the_clock_start(node, monkeypatch):
    inbox = []
    monkeypatch.setattr(node._inbox, 'put', inbox.append)
    tolerance_ns = int(node.config.odom_tolerance_s * NS)
    for now_ns in (tolerance_ns // 2, tolerance_ns + NS // 10):
        monkeypatch.setattr(node, '_now_ns', lambda: now_ns)
        node._on_image(_image(0))
    assert [messages.stamp_to_ns(m.header.stamp) for m in inbox] == [0, tolerance_ns + NS // 10]
    assert node._counts['unstamped_images'] == 1


def test_the_camera_info_in_use_before_an_unusable_one_ends_the_stop_when_it_comes_again(node):
    calibrated = (100.0, 0.0, 63.5, 0.0, 100.0, 47.5, 0.0, 0.0, 1.0)
    statuses = []
    for k, info in enumerate((_camera_info(calibrated),
                              _camera_info(calibrated, 'equidistant', (0.1, 0.0, 0.0, 0.0)),
                              _camera_info(calibrated))):
        node._on_odometry(_odometry(NS + k * NS // 20, 0.0))
        node._on_camera_info(info)
        node._handle_image(_image(NS + k * NS // 20, k))
        statuses.append(node._decision.status)
    assert statuses[1] == 'bad_camera_info' and statuses[2] != 'bad_camera_info', statuses
    assert node._intrinsics_source == 'camera_info'


def test_camera_info_is_ignored_while_use_camera_info_is_false(node):
    calibrated = (100.0, 0.0, 63.5, 0.0, 100.0, 47.5, 0.0, 0.0, 1.0)
    node._on_camera_info(_camera_info(calibrated))
    node._apply_requests()
    assert node._pipe._intrinsics is not None and node._intrinsics_source == 'camera_info'
    # Turned off: the parameters describe the lens again, and later CameraInfo is ignored.
    assert node.set_parameters([Parameter('use_camera_info', value=False)])[0].successful
    node._apply_requests()
    assert node._pipe._intrinsics is None and node._intrinsics_source == 'parameters'
    node._on_camera_info(_camera_info(calibrated, 'equidistant', (0.1, 0.0, 0.0, 0.0)))
    node._on_camera_info(_camera_info(calibrated))
    assert 'intrinsics' not in node._requests and node._counts['camera_info'] == 3
    assert node._intrinsics_source == 'parameters' and node._counts['camera_info_errors'] == 0


class _RecordingCondition(threading.Condition):
    """A Condition that records, at each wait_for, whether its predicate made it wait."""

    def __init__(self):
        super().__init__(threading.Lock())
        self.waited = []

    def wait_for(self, predicate, timeout=None):
        self.waited.append(not predicate())
        return super().wait_for(predicate, timeout)


def test_an_image_waits_for_odometry_only_when_none_is_at_or_after_its_stamp(node):
    node._odom_lock = _RecordingCondition()
    node._on_odometry(_odometry(NS, 0.0))
    node._handle_image(_image(NS))                   # odometry at its stamp: no wait
    node._handle_image(_image(NS + NS // 100, 1))    # 10 ms after it: waits
    assert node._odom_lock.waited == [False, True]


def test_a_decision_after_halt_sends_zero(node, monkeypatch):
    sent = []
    monkeypatch.setattr(node, '_publish_command', lambda command, now_ns: sent.append(command))
    for arrival in (node._image_rx, node._odom_rx):
        arrival.mark(node._now_ns())
    node.halt()
    # The frame in progress when the node halted decides to drive: it must not go out.
    node._decide(Decision(Command(0.04, 0.0, False), 'ok', 'heading +0 deg', LEVEL_OK))
    node._on_command_timer()
    assert sent and set(sent) == {STOP}
    with node._lock:
        assert node._current(node._now_ns()).status == 'shutdown'


def test_halt_ends_an_image_waiting_for_odometry_at_once(context):
    # odom_tolerance_s may be 10 s, longer than halt waits for the worker (5 s).
    node = IptNavNode(context=context, cli_args=PARAMS_FILE + ['-p', 'odom_tolerance_s:=8.0'])
    try:
        node._on_odometry(_odometry(NS, 0.0))
        node._on_image(_image(3 * NS))           # ahead of the odometry: waits for it
        end = time.monotonic() + 5.0
        while node._inbox._item is not None and time.monotonic() < end:
            time.sleep(0.01)
        started = time.monotonic()
        node.halt()
        assert time.monotonic() - started < 2.0 and not node._worker.is_alive()
    finally:
        node.destroy_node()


def test_diagnostics_give_the_age_of_each_input(node, monkeypatch):
    published = []
    monkeypatch.setattr(node._diag_pub, 'publish', published.append)
    _arrived_ago(node._image_rx, node, 0.0)
    _arrived_ago(node._odom_rx, node, 5.0)
    node._on_diagnostics_timer()
    values = diagnostic_values(published[-1])
    assert float(values['image_age_s']) < 1.0 <= 5.0 <= float(values['odometry_age_s'])
    assert values['status'] == 'watchdog' and 'last odometry on /odom' in values['reason']


def test_an_image_that_cannot_be_decoded_stops_a_driving_robot(node):
    node._on_odometry(_odometry(NS, 0.0))
    node._decide(Decision(Command(0.04, 0.0, False), 'ok', 'heading +0 deg', LEVEL_OK))
    bad = _image(NS)
    bad.encoding = 'yuv420'
    node._handle_image(bad)
    assert node._decision.status == 'bad_image' and node._decision.command == STOP
    assert node._decision.level == LEVEL_ERROR and node._counts['bad_images'] == 1


def test_an_image_further_than_odom_tolerance_s_from_any_odometry_is_not_paired(node):
    node._on_odometry(_odometry(NS, 0.0))
    node._handle_image(_image(NS + NS // 2))     # 0.5 s after the only sample
    assert node._decision.status == 'no_odometry' and node._decision.command == STOP
    assert node._counts['images_without_odometry'] == 1


def test_a_watchdog_timeout_set_through_the_parameter_service_applies_without_an_image(
        node, context):
    # The inputs stopped 1.5 s ago (no image comes to carry the change to the pipeline): a
    # longer timeout lets the held decision out at once, a shorter one stops it again, and
    # one out of range is refused with the reason.
    probe = Probe(context=context, debug=False)
    probe._executor.add_node(node)
    try:
        drive = Command(0.04, 0.1, False)
        node._decide(Decision(drive, 'ok', 'heading +5 deg', LEVEL_OK))
        for arrival in (node._image_rx, node._odom_rx, node._decided):
            _arrived_ago(arrival, node, 1.5)
        for timeout_s, command in ((2.0, drive), (1.0, STOP)):
            result, = probe.set_remote_parameters('ipt_nav_node', watchdog_timeout_s=timeout_s)
            assert result.successful, result.reason
            with node._lock:
                assert node._current(node._now_ns()).command == command, timeout_s
        result, = probe.set_remote_parameters('ipt_nav_node', watchdog_timeout_s=0.0)
        assert not result.successful and 'watchdog_timeout_s' in result.reason
        assert node.config.watchdog_timeout_s == 1.0
    finally:
        probe._executor.remove_node(node)
        probe.destroy_node()


def test_a_clock_a_hair_behind_on_clock_keeps_a_stop_and_the_remembered_contacts(
        context, monkeypatch):
    # /clock 1 ms behind the last (two publishers of it, or a system clock stepped back):
    # no input went back, so nothing resets; it used to forget a plain stop and the
    # remembered contacts and creep ahead. Going back by more still resets.
    sim = IptNavNode(context=context, cli_args=PARAMS_FILE + ['-p', 'use_sim_time:=true'])
    resets = []
    monkeypatch.setattr(sim._pipe, 'reset', lambda: resets.append(1))
    probe = Probe(context=context, debug=False)
    probe._executor.add_node(sim)
    try:
        assert probe.spin_until(
            lambda: probe.publishers_by_topic['/clock'].get_subscription_count() > 0, 5.0)
        stop = Decision(STOP, 'blocked', 'obstacle 0.40 m ahead: stopped', LEVEL_WARN)
        for back_ns, reset in ((0, False), (NS // 1000, False), (10 * NS, True)):
            now_ns = 100 * NS - back_ns
            probe.publish_clock(now_ns)
            assert probe.spin_until(lambda: sim._now_ns() == now_ns, 5.0)
            for arrival in (sim._image_rx, sim._odom_rx):
                arrival.mark(now_ns)
            sim._decide(stop)
            probe.spin_for(0.25)                # command ticks at 10 Hz
            assert (sim._counts['time_resets'] == 1) == reset, back_ns
            sim._apply_requests()
            assert resets == [1] * reset, back_ns
        with sim._lock:
            assert sim._current(sim._now_ns()).status == 'watchdog'    # inputs forgotten
    finally:
        probe._executor.remove_node(sim)
        probe.destroy_node()
        sim.destroy_node()
