"""End to end: the colcon-installed ipt_nav_node in its own process, driven over DDS.

The package is built with colcon into a temporary prefix, the executable is found
through ament_index_python exactly as ``ros2 run ipt_nav ipt_nav_node`` does, and
started with ``--ros-args --params-file`` and ``use_sim_time``. This test process
plays small synthetic bags (images, CameraInfo, odometry, /clock) into it and
checks what comes back on /cmd_vel, ~/occupancy, ~/debug_image and /diagnostics.
The tests of this module share one node process and run in file order.
"""

import math
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from ament_index_python.packages import get_package_prefix, get_package_share_directory
from rclpy.context import Context
from nav_msgs.msg import Odometry
from sensor_msgs.msg import Image

from ipt_nav import synth
from ipt_nav.bag import BagWriter
from ipt_nav.config import Config
from ipt_nav.messages import ns_to_stamp_fields
from ros_helpers import NS, NodeProcess, Probe, diagnostic_values, ros_env, unique_domain_id

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IMAGE, INFO, ODOM = '/camera/image_raw', '/camera/camera_info', '/odom'
T0_NS = 1_700_000_000 * NS
FRAMES = 7
FRAME_DT_NS = NS // 4              # 4 images per second
ODOM_DT_NS = NS // 20              # 20 odometry messages per second
STEP_M = 0.04                      # forward motion per frame: every frame closes a pair
WATCHDOG_S = 0.6
ROI_M = 1.6                        # differs from the default: proves the override file is read
SLACK_S = 0.6                      # scheduling slack on a shared machine [s]


def _is_zero(twist) -> bool:
    return twist.linear.x == 0.0 and twist.angular.z == 0.0


def left_scene() -> synth.Scene:
    """Build a tall box ahead on the left, as in the pipeline tests."""
    return synth.Scene(boxes=(synth.Box(1.25, 0.3, 0.0, 0.35, 0.35, 0.6, texture_seed=3,
                                        texture='crate'),), floor_seed=1)


def wall_scene() -> synth.Scene:
    """Build a wall across the whole view, close ahead."""
    return synth.Scene(boxes=(synth.Box(0.95, 0.0, 0.0, 0.3, 3.0, 0.6, texture_seed=3,
                                        texture='crate'),), floor_seed=1)


def write_bag(path, scene: synth.Scene) -> None:
    """FRAMES images of ``scene`` driving straight ahead, 20 Hz odometry, CameraInfo."""
    camera = synth.paper_camera()
    with BagWriter(path) as writer:
        for k in range(FRAMES * FRAME_DT_NS // ODOM_DT_NS):
            t_ns = k * ODOM_DT_NS
            writer.write_odometry(ODOM, T0_NS + t_ns, (STEP_M * t_ns / FRAME_DT_NS, 0.0, 0.0),
                                  twist=(STEP_M * NS / FRAME_DT_NS, 0.0))
            if t_ns % FRAME_DT_NS == 0:
                i = t_ns // FRAME_DT_NS
                r = synth.render(camera, (STEP_M * i, 0.0, 0.0), scene)
                # Darkened solids so that their borders are strong vertical edges.
                gray = np.where(r.labels == synth.LABEL_OBSTACLE, r.gray // 3, r.gray)
                writer.write_camera_info(INFO, T0_NS + t_ns, camera.intrinsics)
                writer.write_image(IMAGE, T0_NS + t_ns, gray.astype(np.uint8), 'mono8')


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    base = tmp_path_factory.mktemp('bags')
    paths = {'left': base / 'left', 'wall': base / 'wall'}
    write_bag(paths['left'], left_scene())
    write_bag(paths['wall'], wall_scene())
    return paths


@pytest.fixture(scope='module')
def installed(tmp_path_factory):
    """Build with colcon into a temporary prefix; return (executable, share dir, env)."""
    base = tmp_path_factory.mktemp('colcon')
    colcon = shutil.which('colcon', path=os.path.dirname(sys.executable)) or \
        shutil.which('colcon')
    assert colcon, 'colcon is not installed'
    build = subprocess.run(
        [colcon, '--log-base', str(base / 'log'), 'build', '--paths', ROOT,
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        cwd=base, capture_output=True, text=True, timeout=180)
    assert build.returncode == 0, build.stdout + build.stderr
    prefix_dir = base / 'install' / 'ipt_nav'
    site = next(prefix_dir.glob('lib/python*/site-packages'))
    with pytest.MonkeyPatch.context() as mp:
        # What sourcing install/setup.bash does for ros2 run.
        mp.setenv('AMENT_PREFIX_PATH', str(prefix_dir))
        prefix = get_package_prefix('ipt_nav')
        share = get_package_share_directory('ipt_nav')
    env = ros_env(unique_domain_id(0), AMENT_PREFIX_PATH=str(prefix_dir),
                  PYTHONPATH=str(site))
    return os.path.join(prefix, 'lib', 'ipt_nav', 'ipt_nav_node'), share, env, site


@pytest.fixture(scope='module')
def probe():
    context = Context()
    rclpy.init(context=context, domain_id=unique_domain_id(0))
    node = Probe(context=context)
    yield node
    node.destroy_node()
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def node(installed, probe, tmp_path_factory):
    executable, share, env, _ = installed
    base = tmp_path_factory.mktemp('node')
    override = base / 'override.yaml'
    override.write_text('ipt_nav_node:\n  ros__parameters:\n'
                        f'    roi_radius_m: {ROI_M}\n    watchdog_timeout_s: {WATCHDOG_S}\n')
    proc = NodeProcess(executable, ['--ros-args', '--params-file',
                                    os.path.join(share, 'config', 'ipt_nav.yaml'),
                                    '--params-file', str(override),
                                    '-p', 'use_sim_time:=true'], env, base / 'node.log')
    assert probe.wait_for_node(30.0, clock=True), 'node did not come up:\n' + proc.log()
    proc.timeline_ns = T0_NS     # where the next play starts on the simulated clock
    yield proc
    proc.stop(signal.SIGKILL)


def play(probe, node, bag, back_s: float = 0.0, **kw):
    """Play ``bag`` continuing the node's simulated timeline (or ``back_s`` before it)."""
    offset = node.timeline_ns - T0_NS - int(back_s * NS)
    sent = probe.play(bag, offset_ns=offset, **kw)
    node.timeline_ns = max(node.timeline_ns, T0_NS + offset + FRAMES * FRAME_DT_NS)
    return sent


def image_stamps(sent):
    return {stamp for topic, stamp, _ in sent if topic == IMAGE}


def moving_commands(probe, sent):
    """Commands received while the bag played (and shortly after, before the watchdog)."""
    first, last = sent[0][2], sent[-1][2]
    return [m for t, m in probe.received['cmd_vel'] if first < t <= last + WATCHDOG_S / 2]


def _stamp_ns(header) -> int:
    return header.stamp.sec * NS + header.stamp.nanosec


def test_installed_executable_is_found_like_ros2_run(installed):
    executable, share, env, site = installed
    assert executable.endswith(os.path.join('install', 'ipt_nav', 'lib', 'ipt_nav',
                                            'ipt_nav_node'))
    assert os.access(executable, os.X_OK)
    assert os.path.isfile(os.path.join(share, 'config', 'ipt_nav.yaml'))
    where = subprocess.run([sys.executable, '-c', 'import ipt_nav; print(ipt_nav.__file__)'],
                           env=env, cwd=os.path.dirname(share), capture_output=True,
                           text=True, check=True).stdout
    assert where.startswith(str(site)), 'the installed package must be the one imported'


def test_obstacle_ahead_left_turns_right_with_scan_and_debug_image(node, probe, bags):
    start = time.monotonic()
    sent = play(probe, node, bags['left'])
    probe.spin_for(0.8)
    stamps = image_stamps(sent)
    decided = moving_commands(probe, sent)
    assert decided and decided[-1].angular.z < 0.0, [c.angular.z for c in decided]

    scans = probe.since('occupancy', start)
    assert scans, node.log()
    n_sectors = math.ceil(180.0 / Config().sector_deg)
    for scan in scans:
        assert scan.header.frame_id == 'base_link'
        assert _stamp_ns(scan.header) in stamps
        # One beam per sector, at its centre.
        assert scan.angle_increment == pytest.approx(math.pi / n_sectors, abs=1e-6)
        assert scan.angle_min == pytest.approx(-math.pi / 2 + scan.angle_increment / 2, abs=1e-6)
        assert scan.angle_min + (len(scan.ranges) - 1) * scan.angle_increment == \
            pytest.approx(scan.angle_max, abs=1e-5)
        assert len(scan.ranges) == n_sectors == len(scan.intensities)
        assert scan.range_max == pytest.approx(ROI_M) and scan.range_min == 0.0
        ranges = np.array(scan.ranges)
        finite = np.isfinite(ranges)
        assert np.all((ranges[finite] >= scan.range_min) & (ranges[finite] <= scan.range_max))
        assert np.isnan(ranges[0]) and np.isnan(ranges[-1]), 'sides are not observed'
        assert np.any(np.isposinf(ranges)), 'some observed sector is free'
    angles = scans[-1].angle_min + scans[-1].angle_increment * np.arange(n_sectors)
    hits = [angles[np.isfinite(np.array(s.ranges))] for s in scans]
    assert any(np.any(h > 0.0) for h in hits), 'the box on the left is in the scan'

    images = probe.since('debug_image', start)
    assert images
    debug = images[-1]
    assert debug.encoding == 'bgr8' and debug.width > 256 and debug.height >= 192
    assert len(debug.data) == debug.step * debug.height == debug.width * 3 * debug.height
    assert _stamp_ns(debug.header) in stamps

    diag = [d for d in probe.since('diagnostics', start)
            if d.status and d.status[0].name == 'ipt_nav_node: visual navigation']
    assert diag
    # use_sim_time: the node's clock is the played /clock.
    assert T0_NS <= _stamp_ns(diag[-1].header) <= node.timeline_ns
    values = diagnostic_values(diag[-1])
    assert values['intrinsics_source'] == 'camera_info'
    assert 0.6 < float(values['blind_zone_m']) < 1.0     # for a Nav2 raytrace_min_range
    assert float(values['image_rate_hz']) > 0.0 and int(values['pairs']) >= 1
    assert values['process_ms_mean'] != 'n/a' or float(values['image_rate_hz']) == 0.0
    # An overlay only for processed pairs: the frames that also gave a scan (the two
    # topics' messages may be taken in either order).
    assert probe.spin_until(
        lambda: {_stamp_ns(i.header) for i in images}
        <= {_stamp_ns(m.header) for _, m in probe.received['occupancy']}, 2.0)


def test_run_time_parameter_changes_over_dds_are_validated(node, probe):
    results = probe.set_remote_parameters('ipt_nav_node', edge_low=60.0)
    assert not results[0].successful
    assert 'edge_low must not exceed edge_high' in results[0].reason
    results = probe.set_remote_parameters('ipt_nav_node', cmd_rate_hz=5.0)
    assert not results[0].successful and 'read-only' in results[0].reason


def test_blocked_view_gives_no_forward_motion(node, probe, bags):
    # A robot as wide as the ROI fits no gap once any sector holds a contact.
    results = probe.set_remote_parameters('ipt_nav_node', robot_width_m=2.0 * ROI_M)
    assert results[0].successful, results[0].reason
    try:
        sent = play(probe, node, bags['wall'])
    finally:
        default = Config().robot_width_m
        assert probe.set_remote_parameters('ipt_nav_node', robot_width_m=default)[0].successful
    decided = moving_commands(probe, sent)
    assert decided and decided[-1].linear.x == 0.0, [(c.linear.x, c.angular.z)
                                                     for c in decided]
    assert "parameters changed: robot_width_m=3.2" in node.log()


def test_stale_inputs_give_zero_velocity_within_the_timeout(node, probe, bags):
    sent = play(probe, node, bags['left'])
    last_sent = sent[-1][2]
    assert not _is_zero(probe.last('cmd_vel')), 'needs a moving command first'
    # The simulated clock keeps running, the camera and odometry fall silent.
    for k in range(1, 16):
        probe.publish_clock(node.timeline_ns + k * NS // 10)
        probe.spin_for(0.1)
    node.timeline_ns += 2 * NS
    stopped = [t for t, m in probe.received['cmd_vel'] if t > last_sent and _is_zero(m)]
    assert stopped, node.log()
    assert stopped[0] - last_sent <= WATCHDOG_S + SLACK_S
    assert all(_is_zero(m) for t, m in probe.received['cmd_vel'] if t > stopped[0] + 0.05)
    values = diagnostic_values(probe.last('diagnostics'))
    assert values['status'] == 'watchdog' and 'old' in values['reason']


def test_stale_odometry_alone_stops_the_robot(node, probe, bags):
    cut = {}

    def keep(topic, stamp_ns):
        # Odometry stops after the third image; images and clock go on.
        first = cut.setdefault('t0', stamp_ns)
        return topic != ODOM or stamp_ns < first + 2 * FRAME_DT_NS
    sent = play(probe, node, bags['left'], keep=keep)
    last_odom = max(t for topic, _, t in sent if topic == ODOM)
    probe.spin_for(WATCHDOG_S + 0.3)
    stopped = [t for t, m in probe.received['cmd_vel'] if t > last_odom and _is_zero(m)]
    assert stopped and stopped[0] - last_odom <= WATCHDOG_S + SLACK_S
    assert _is_zero(probe.last('cmd_vel'))
    log = node.log()
    assert 'no odometry' in log or 'last odometry' in log


def _bad_image(stamp_ns: int, **fields) -> Image:
    msg = Image(height=192, width=256, encoding='mono8', step=256, data=bytes(256 * 192))
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns_to_stamp_fields(stamp_ns)
    for name, value in fields.items():
        setattr(msg, name, value)
    return msg


def stream_bad_images(probe, node, seconds: float, **fields) -> float:
    """Publish a broken camera at 5 Hz, odometry and clock alive; return the start time."""
    start = time.monotonic()
    for k in range(int(round(seconds * 5))):
        stamp = node.timeline_ns + k * NS // 5
        probe.publish_clock(stamp)
        odom = Odometry()
        odom.header.stamp.sec, odom.header.stamp.nanosec = ns_to_stamp_fields(stamp)
        odom.pose.pose.orientation.w = 1.0
        probe.publishers_by_topic[ODOM].publish(odom)
        probe.publishers_by_topic[IMAGE].publish(_bad_image(stamp, **fields))
        probe.spin_for(0.2)
    node.timeline_ns += int(seconds * NS)
    return start


def test_unsupported_encoding_and_malformed_image_stop_without_crashing(node, probe, bags):
    play(probe, node, bags['left'])
    assert not _is_zero(probe.last('cmd_vel'))
    for fields, words in (
            (dict(encoding='32FC1', step=256 * 4, data=bytes(256 * 192 * 4)),
             "unsupported image encoding '32FC1'; supported: mono8"),
            (dict(step=100), 'step 100 is smaller than width'),
            (dict(data=bytes(1000)), 'data has 1000 bytes')):
        start = stream_bad_images(probe, node, 1.4, **fields)
        assert node.proc.poll() is None, node.log()
        # The camera keeps publishing, so the watchdog is quiet: the stop is the node's answer
        # to the bad images, and it says why.
        assert _is_zero(probe.last('cmd_vel'))
        reasons = [diagnostic_values(d) for d in probe.since('diagnostics', start)]
        assert any(v['status'] == 'bad_image' and words in v['reason'] for v in reasons), \
            reasons
        assert words in node.log()
    # It keeps answering: good images drive it again.
    sent = play(probe, node, bags['left'])
    assert moving_commands(probe, sent)[-1].angular.z < 0.0


def test_time_going_backwards_resets_and_recovers(node, probe, bags):
    sent = play(probe, node, bags['left'], back_s=60.0)   # a looped bag
    assert moving_commands(probe, sent)[-1].angular.z < 0.0, 'pairing restarts and decides'
    assert probe.spin_until(lambda: int(diagnostic_values(
        probe.last('diagnostics'))['time_resets']) >= 1, 3.0)
    assert 'went back' in node.log()


def test_sigterm_sends_a_final_zero_and_exits_cleanly(node, probe, bags):
    sent = play(probe, node, bags['left'])
    assert not _is_zero(probe.last('cmd_vel'))
    signalled = time.monotonic()
    assert signalled - sent[-1][2] < WATCHDOG_S / 2, 'signal must come before the watchdog'
    node.proc.send_signal(signal.SIGTERM)
    probe.spin_until(lambda: node.proc.poll() is not None, 10.0)
    probe.spin_for(0.3)
    assert node.proc.wait(5) == 0, node.log()
    after = probe.since('cmd_vel', signalled)
    assert after and _is_zero(after[-1]), node.log()
    # The probe's reliable subscription acknowledges it (Fast DDS: with a heartbeat, every 3 s).
    assert 'final zero command sent\n' in node.log(), node.log()


def test_bad_parameter_file_fails_with_the_reason(installed, tmp_path):
    executable, share, env, _ = installed
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    edge_low: 60.0\n')
    proc = NodeProcess(executable, ['--ros-args', '--params-file',
                                    os.path.join(share, 'config', 'ipt_nav.yaml'),
                                    '--params-file', str(bad)], env, tmp_path / 'log')
    try:
        assert proc.proc.wait(20.0) == 2
    finally:
        proc.stop()
    assert 'edge_low must not exceed edge_high' in proc.log()
