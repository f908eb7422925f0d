"""DDS closed loop: the simulator drives ipt_nav_node (a child process) over real topics."""

import json
import os

import pytest

from ipt_nav.config import Config
from ipt_nav.sim import world
from ipt_nav.sim.model import SimOptions

BOX_AHEAD = dict(
    name='box_ahead', size_m=[5.0, 4.0],
    floor=dict(texture='terrazzo', seed=3, color=[0.6, 0.55, 0.5]),
    ambient=0.35, lights=[dict(pos=[0, 0, 2.8], diffuse=0.6)],
    obstacles=[dict(type='box', pos=[-0.9, 0.0], size=[0.4, 0.4, 0.5], yaw_deg=10,
                    texture='print', seed=5, color=[0.7, 0.6, 0.4])],
    robot=dict(start=[-2.0, 0.0, 0.0]))


@pytest.fixture
def ros_env(monkeypatch):
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(120 + os.getpid() % 60))


def test_node_drives_the_simulated_robot(ros_env, tmp_path):
    from ipt_nav.sim.ros_loop import drive_dds
    options = SimOptions(render_factor=1, shadows=False, reflections=False, camera_rate_hz=4.0)
    report = drive_dds(world.from_dict(BOX_AHEAD), 8.0, Config(), options, out_dir=str(tmp_path))
    assert report['node_exit_code'] == 0
    assert report['commands_received'] > 20          # re-published at cmd_rate_hz on sim time
    assert report['collisions'] == 0
    assert 0.08 < report['distance_m'] < 0.4         # at most 0.04 m/s for 8 s
    assert report['statuses']['published'] == 33
    saved = json.loads((tmp_path / 'report.json').read_text())
    assert {'collisions', 'distance_m', 'stopped_s', 'duration_s'} <= set(saved)
    assert (tmp_path / 'trajectory.png').exists()
    assert report['debug_images'] > 0 and (tmp_path / 'frames.png').exists()
    assert 'CameraInfo' in (tmp_path / 'node.log').read_text()
    assert report['node_diagnostics'].get('intrinsics_source')
