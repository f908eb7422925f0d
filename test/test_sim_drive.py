"""In-process closed loop: the pipeline steers the simulated robot around a box in its path."""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from simworlds import BOX_AHEAD, ctrl_c_at

from ipt_nav import cli, replay
from ipt_nav.config import Config
from ipt_nav.sim import drive, world
from ipt_nav.sim.drive import drive_inprocess, keeps_debug
from ipt_nav.sim.model import SimOptions, Simulator

FAST = SimOptions(render_factor=1, shadows=False, reflections=False, camera_rate_hz=4.0)
DURATION_S = 40.0


def test_straight_ahead_hits_the_box():
    sim = Simulator(world.from_dict(BOX_AHEAD), Config(), FAST)
    sim.set_command(Config().linear_speed_m_s, 0.0)
    sim.step(DURATION_S)
    assert sim.collisions >= 1


def test_pipeline_avoids_the_box(tmp_path):
    w = world.from_dict(BOX_AHEAD)
    lateral = []
    report = drive_inprocess(w, DURATION_S, Config(), FAST, out_dir=str(tmp_path),
                             debug_every=5,
                             progress=lambda t, r: lateral.append(abs(r['final_pose'][1])))
    assert report['collisions'] == 0
    assert report['duration_s'] == DURATION_S
    # It keeps exploring instead of stopping in front of the box.
    assert report['distance_m'] > 0.5 * Config().linear_speed_m_s * DURATION_S
    assert report['pairs'] > 20
    saved = json.loads((tmp_path / 'report.json').read_text())
    assert {'collisions', 'distance_m', 'stopped_s', 'duration_s'} <= set(saved)
    assert (tmp_path / 'trajectory.png').stat().st_size > 10000
    assert (tmp_path / 'frames.png').stat().st_size > 10000
    # It steered: it left the straight line through the box (where it ends up
    # after 40 s of exploring varies with any change of the pipeline).
    assert max(lateral) > 0.3
    box = w.obstacles[0].footprint()
    assert np.all(np.abs(box[:, 1]) < 0.3)


def test_the_report_counts_time_stopped_distance_and_the_exploration_ratio():
    poses = iter([(0.0, 0.0, 0.0)] * 2 + [(0.0, 0.0, 0.1)] + [(0.03, 0.04, 0.1)] * 3)
    sim = SimpleNamespace(true_pose=lambda: next(poses), odom=(0.0, 0.0, 0.0), time_s=0.0,
                          collisions=0, collision_s=0.0,
                          options=SimOptions(camera_rate_hz=4.0, render_factor=1))
    log = drive.RunLog(sim)
    log.add_motion(sim, 0.0, 1.5, False)            # standing
    log.add_motion(sim, 0.0, 0.5, False)            # turning in place
    log.add_motion(sim, 0.04, 3.0, False)           # 5 cm ahead and aside
    sim.time_s = 5.0
    report = log.report(world.from_dict(BOX_AHEAD), sim, Config())
    assert report['stopped_s'] == 2.0 and report['distance_m'] == 0.05
    assert report['exploration_ratio'] == round(0.05 / (0.04 * 5.0), 3)
    assert report['odom_error_m'] == 0.05
    idle = log.report(world.from_dict(BOX_AHEAD), sim, Config(linear_speed_m_s=0.0))
    assert idle['exploration_ratio'] == 0.0


def test_closed_loop_is_deterministic():
    w = world.from_dict(BOX_AHEAD)
    runs = [drive_inprocess(w, 8.0, Config(), FAST) for _ in range(2)]
    for report in runs:
        report.pop('mean_process_ms')               # wall-clock timing
    assert runs[0] == runs[1]


def test_duration_between_physics_steps_ends_and_debug_every_0_keeps_no_frames(tmp_path):
    frame_times = []

    def guard(t_s, report):
        frame_times.append(t_s)
        assert len(frame_times) < 20, 'the loop did not end'

    tiny = SimOptions(width_px=64, height_px=48, render_factor=1, shadows=False,
                      reflections=False, camera_rate_hz=4.0)
    (tmp_path / 'frames.png').write_bytes(b'an earlier run')
    report = drive_inprocess(world.from_dict(BOX_AHEAD), 2.001, Config(downsample_factor=16.0),
                             tiny, out_dir=str(tmp_path), debug_every=0, progress=guard)
    assert report['duration_s'] == 2.0 and report['frames'] == 8     # 2.001 s: 1000 steps
    assert report['pairs'] > 0 and not (tmp_path / 'frames.png').exists()
    assert frame_times == sorted(set(frame_times))                     # every pass advanced
    assert [keeps_debug(n, 3) for n in range(1, 8)] == [1, 0, 0, 1, 0, 0, 1]
    assert not any(keeps_debug(n, 0) for n in range(1, 8))


def test_runs_keep_debug_images_by_replays_rule():
    assert keeps_debug is replay.keeps_debug        # one --debug-every rule


def test_ctrl_c_writes_the_run_so_far_and_exits_130(tmp_path, monkeypatch, capsys):
    tiny = SimOptions(width_px=64, height_px=48, render_factor=1, shadows=False,
                      reflections=False, camera_rate_hz=4.0)
    with pytest.raises(KeyboardInterrupt):
        drive_inprocess(world.from_dict(BOX_AHEAD), 10.0, Config(downsample_factor=16.0), tiny,
                        out_dir=str(tmp_path), progress=ctrl_c_at(3))
    report = json.loads((tmp_path / 'report.json').read_text())
    assert report['interrupted'] and report['frames'] == 3 and report['duration_s'] < 1.0
    assert (tmp_path / 'trajectory.png').exists()

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(drive, 'drive_inprocess', interrupted)
    assert cli.main(['sim', 'drive', '--world', 'scenario1', '--inprocess', '--duration', '1',
                     '--quiet', '--out', str(tmp_path / 'cli')]) == 130
    assert capsys.readouterr().err.strip() == 'ipt_nav sim: interrupted'


def test_the_distance_is_the_path_length_and_collisions_are_marked_where_new():
    poses = iter([(0.0, 0.0, 0.0), (0.3, 0.4, 0.0), (0.3, 0.4, 0.0), (0.6, 0.8, 0.0)])
    sim = SimpleNamespace(true_pose=lambda: next(poses), odom=(0.0, 0.0, 0.0))
    log = drive.RunLog(sim)
    log.add_motion(sim, 0.1, 1.0, False)            # 0.5 m
    log.add_motion(sim, -0.1, 1.0, True)            # backing up against an obstacle: moving
    log.add_motion(sim, 0.1, 1.0, False)            # 0.5 m on
    assert log.distance_m == pytest.approx(1.0) and log.stopped_s == 0.0
    assert log.collision_xy == [(0.3, 0.4)]


def test_batch_totals_count_collisions_and_runs_with_collisions(tmp_path):
    reports = [dict(world=f'w{i}', collisions=c, distance_m=d, exploration_ratio=e,
                    stopped_s=0.0, duration_s=10.0, pairs=5, mean_process_ms=1.0,
                    odom_error_m=0.0)
               for i, (c, d, e) in enumerate(((3, 1.25, 0.5), (0, 2.0, 0.8), (1, 0.5, 0.2)))]
    drive._write_tables(reports, 10.0, str(tmp_path), interrupted=False)
    total = json.loads((tmp_path / 'summary.json').read_text())['total']
    assert total == dict(runs=3, collisions=4, runs_with_collisions=2, distance_m=3.75,
                         mean_exploration_ratio=0.5, interrupted=False)
    assert '3 runs of 10 s: 4 collisions in 2 runs, 3.75 m in all' in \
        (tmp_path / 'table.md').read_text()
    rows = (tmp_path / 'runs.csv').read_text().splitlines()
    assert rows[1] == 'w0,3,1.25,0.5,0.0,10.0,5,1.0,0.0'


def test_a_run_that_never_starts_is_stopped_all_along():
    tiny = SimOptions(width_px=64, height_px=48, render_factor=1, shadows=False,
                      reflections=False, camera_rate_hz=4.0)
    report = drive_inprocess(world.from_dict(BOX_AHEAD), 1.0,
                             Config(downsample_factor=16.0, startup_speed_m_s=0.0), tiny)
    assert report['statuses'] == {'first_frame': 1, 'accumulating': 3}
    assert report['stopped_s'] == report['duration_s'] == 1.0
    assert report['distance_m'] < 0.005 and report['exploration_ratio'] < 0.05
