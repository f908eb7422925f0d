"""DDS closed loop: the simulator drives ipt_nav_node (a child process) over real topics."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml
from ros_helpers import unique_domain_id
from simworlds import BOX_AHEAD, ctrl_c_at

from ipt_nav.config import Config
from ipt_nav.sim import world
from ipt_nav.sim.model import SimOptions


@pytest.fixture
def ros_env(monkeypatch):
    """Use the second of this test process's two domains (conftest.py), localhost only.

    ROS's log directory is left to the loop.
    """
    monkeypatch.setenv('ROS_DOMAIN_ID', str(unique_domain_id(1)))
    monkeypatch.delenv('ROS_LOG_DIR', raising=False)


def test_node_drives_the_simulated_robot(ros_env, tmp_path):
    from ipt_nav.sim.ros_loop import drive_dds
    options = SimOptions(render_factor=1, shadows=False, reflections=False, camera_rate_hz=4.0)
    report = drive_dds(world.from_dict(BOX_AHEAD), 8.0, Config(), options, out_dir=str(tmp_path))
    assert report['node_exit_code'] == 0
    assert report['commands_received'] > 20          # re-published at cmd_rate_hz on sim time
    assert report['collisions'] == 0
    assert 0.08 < report['distance_m'] < 0.4         # at most 0.04 m/s for 8 s
    assert report['statuses']['published'] == 33
    # From the node's /diagnostics: no more pairs than images were published.
    assert 0 < report['pairs'] <= report['statuses']['published']
    assert report['mean_process_ms'] > 0
    saved = json.loads((tmp_path / 'report.json').read_text())
    assert {'collisions', 'distance_m', 'stopped_s', 'duration_s'} <= set(saved)
    assert (tmp_path / 'trajectory.png').exists()
    assert report['debug_images'] > 0 and (tmp_path / 'frames.png').exists()
    assert 'CameraInfo' in (tmp_path / 'node.log').read_text()
    # ROS's own log files stay in the output directory, not in ~/.ros/log.
    assert any('CameraInfo' in f.read_text() for f in (tmp_path / 'ros_log').iterdir())
    assert report['node_diagnostics'].get('intrinsics_source')


def test_ctrl_c_stops_the_node_and_writes_the_run_so_far(ros_env, tmp_path):
    from ipt_nav.sim.ros_loop import drive_dds
    options = SimOptions(render_factor=1, shadows=False, reflections=False, camera_rate_hz=4.0)
    with pytest.raises(KeyboardInterrupt):
        drive_dds(world.from_dict(BOX_AHEAD), 30.0, Config(), options, out_dir=str(tmp_path),
                  progress=ctrl_c_at(3))
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['interrupted'] and report['statuses']['published'] == 3
    assert report['duration_s'] < 1.0 and report['node_exit_code'] == 0


def test_camera_info_msg_of_an_8_coefficient_lens_is_rational_polynomial():
    from ipt_nav.messages import camera_info_to_intrinsics
    from ipt_nav.sim.model import sim_intrinsics
    from ipt_nav.sim.ros_loop import camera_info_msg
    d8 = (-0.2, 0.05, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0)
    intr = sim_intrinsics(Config(distortion_coeffs=d8), SimOptions())
    msg = camera_info_msg(intr, 5, 'camera_optical_frame')
    assert msg.distortion_model == 'rational_polynomial'
    assert tuple(camera_info_to_intrinsics(msg).dist) == d8         # the node accepts it
    assert (msg.header.stamp.nanosec, msg.header.frame_id) == (5, 'camera_optical_frame')


def test_odometry_msg_carries_the_simulators_covariances_as_rclpy_arrays():
    from ipt_nav.sim.model import Simulator
    from ipt_nav.sim.ros_loop import odometry_msg
    sim = Simulator(world.load('scenario1'), Config(), SimOptions())
    sim.set_command(0.2, 0.1)
    sim.step(0.5)
    pose_cov, twist_cov = sim.odom_covariances()
    msg = odometry_msg(sim.odom, sim.odom_twist(), 7, (pose_cov, twist_cov))
    assert list(msg.pose.covariance) == pose_cov.tolist() and pose_cov[0] > 0
    assert list(msg.twist.covariance) == twist_cov.tolist() and twist_cov[35] > 0
    assert not any(odometry_msg(sim.odom, sim.odom_twist(), 7).pose.covariance)


def _stat(pid: int):
    """Return ``(state, parent PID)`` of process ``pid`` from /proc, or None if it is gone."""
    try:
        fields = (Path('/proc') / str(pid) / 'stat').read_text().rsplit(')', 1)[1].split()
    except OSError:
        return None
    return fields[0], int(fields[1])


def _children(pid: int):
    """Return the PIDs of the live processes whose parent is ``pid``."""
    found = []
    for entry in Path('/proc').glob('[0-9]*'):
        stat = _stat(int(entry.name))
        if stat is not None and stat[0] != 'Z' and stat[1] == pid:
            found.append(int(entry.name))
    return found


def _alive(pid: int) -> bool:
    stat = _stat(pid)
    return stat is not None and stat[0] != 'Z'


@pytest.mark.parametrize('sig', [signal.SIGTERM, signal.SIGKILL])
def test_the_node_ends_with_the_simulator(ros_env, tmp_path, sig):
    world_file = tmp_path / 'world.yaml'
    world_file.write_text(yaml.safe_dump(BOX_AHEAD))
    out = tmp_path / 'run'
    sim = subprocess.Popen([sys.executable, '-m', 'ipt_nav', 'sim', 'drive', '--world',
                            str(world_file), '--duration', '120', '--render-factor', '1',
                            '--no-shadows', '--quiet', '--out', str(out)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    node = None
    try:
        deadline = time.monotonic() + 60.0
        while 'CameraInfo' not in ((out / 'node.log').read_text()
                                   if (out / 'node.log').exists() else ''):
            assert sim.poll() is None and time.monotonic() < deadline, 'the drive did not start'
            time.sleep(0.2)
        node, = _children(sim.pid)
        sim.send_signal(sig)
        sim.wait(30)
        deadline = time.monotonic() + 15.0
        while _alive(node) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(node)
        if sig == signal.SIGTERM:           # as Ctrl-C: the run so far, the node stopped
            assert sim.returncode == 128 + signal.SIGTERM
            assert sim.stderr.read().strip().endswith('interrupted by SIGTERM')
            report = json.loads((out / 'report.json').read_text())
            assert report['interrupted'] and report['node_exit_code'] == 0
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait()
        sim.stderr.close()
        if node is not None and _alive(node):       # left behind: not by the next tests
            os.kill(node, signal.SIGKILL)
