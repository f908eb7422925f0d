"""ipt_nav bench on a few small synthetic frames (structure, not speed)."""

import argparse
import itertools
import json
import time
from pathlib import Path
from types import SimpleNamespace

import cv2
import pytest

import bagutil
from cliutil import one_error_line
from ipt_nav import bench, cli, metrics
from ipt_nav.bag import BagWriter
from ipt_nav.config import Config


def run(argv):
    parser = argparse.ArgumentParser()
    bench.add_parser(parser.add_subparsers())
    args = parser.parse_args(['bench'] + argv)
    return args.func(args)


CFG = Config().replace(downsample_factor=8.0)   # the paper's field of view at 128x96


@pytest.fixture(scope='module')
def frames():
    return bench.synthetic_frames(CFG, 128, 96, 4)


def test_synthetic_frames_close_a_pair_each(frames):
    assert len(frames) == 4 and frames[0][0].image.shape == (96, 128)
    times, matches = bench._run(CFG, frames)
    assert len(times['total']) == 3 and all(m > 0 for m in matches)


def test_bench_figures(frames):
    r = bench.bench(CFG, frames, feature_counts=(50, 100))
    assert r['pairs'] == 3 and set(r['stages']) == set(bench.STAGES)
    st = r['stages']
    assert st['total']['median'] >= st['features']['median'] > 0
    assert st['total']['p90'] >= st['total']['median']
    assert r['fps'] == pytest.approx(1000.0 / st['total']['median'])
    # Timings on a shared machine: check the definitions, not the speed.
    assert r['detection_alone_ms'] == st['features']['median'] > 0
    assert r['ratio_to_detection'] == pytest.approx(
        st['total']['median'] / r['detection_alone_ms'])
    rest = r['but_detection']
    assert 0 < rest['median'] <= rest['p90'] < st['total']['p90']
    assert r['overhead_fraction'] == pytest.approx(rest['median'] / st['features']['median'])
    assert r['peak_memory']['tracemalloc_mib'] > 0 and r['peak_memory']['max_rss_mib'] > 10
    rows = r['scaling']['rows']
    assert [row['max_features'] for row in rows] == [50, 100]
    assert rows[0]['mean_matches'] <= 50 < rows[1]['mean_matches']
    assert 'classification' in r['scaling']['fit']


def test_overhead_is_the_median_of_each_frames_difference(frames, monkeypatch):
    # Per frame total - features is 1, 9 and 5 ms: median 5, while the difference of the
    # medians (20 - 11) would be 9.
    times = {s: [0.0, 0.0, 0.0] for s in bench.STAGES}
    times.update(total=[10.0, 20.0, 30.0], features=[9.0, 11.0, 25.0])
    monkeypatch.setattr(bench, '_run', lambda cfg, frames, skipped=None: (times, [1, 1, 1]))
    r = bench.bench(CFG, frames)
    assert r['but_detection']['median'] == pytest.approx(5.0)
    assert r['overhead_fraction'] == pytest.approx(5.0 / 11.0)
    assert '5.00 ms = 45.5% of detection' in bench.format_report(dict(r, source='x', size='s'))


def test_bench_figures_use_the_shared_median_p90(frames, monkeypatch):
    times = {s: [1.0, 2.0] for s in bench.STAGES}
    monkeypatch.setattr(bench, '_run', lambda cfg, frames, skipped=None: (times, [1, 1]))
    monkeypatch.setattr(metrics, 'median_p90', lambda values: {'median': 7.0, 'p90': 8.0})
    r = bench.bench(CFG, frames, feature_counts=(50,))
    assert r['stages']['total'] == r['but_detection'] == {'median': 7.0, 'p90': 8.0}
    assert r['scaling']['rows'][0]['median_ms']['total'] == 7.0


@pytest.mark.parametrize('detector', ['orb', 'klt'])
def test_bench_command_json(detector, capsys):
    assert 'ipt_nav.bench' in cli.TOOL_MODULES
    assert run(['--detector', detector, '--size', '160x120', '--frames', '3', '--features',
                '', '--json']) == 0
    r = json.loads(capsys.readouterr().out)
    assert r['detector'] == detector and r['size'] == '160x120' and r['scaling'] is None
    # The keys the module docstring documents, no more.
    assert set(r) == {'stages', 'fps', 'detection_alone_ms', 'ratio_to_detection',
                      'but_detection', 'overhead_fraction', 'peak_memory', 'scaling', 'detector',
                      'size', 'frames', 'pairs', 'mean_matches', 'source'}
    assert set(r['stages']) == set(bench.STAGES)
    assert set(r['peak_memory']) == {'tracemalloc_mib', 'max_rss_mib'}
    assert r['pairs'] == 2 and r['stages']['total']['median'] > 0


def test_bench_stacks_params_files(tmp_path, capsys):
    first, second = tmp_path / 'robot.yaml', tmp_path / 'more.yaml'
    first.write_text('/**:\n  ros__parameters:\n    detector: orb\n')
    second.write_text('/**:\n  ros__parameters:\n    max_features: 150\n')
    assert run(['--params', str(first), '--params', str(second), '--size', '160x120',
                '--frames', '3', '--features', '', '--json']) == 0
    assert json.loads(capsys.readouterr().out)['detector'] == 'orb'


def test_linear_fit_separates_the_cost_per_feature_from_the_cost_per_pixel():
    def row(matches, mpx):
        ms = 0.5 + 0.2 * matches / 100 + 3.0 * mpx
        return dict(mean_matches=matches, megapixels=mpx, median_ms={'edges': ms})
    rows = [row(m, p) for m in (40, 90, 180) for p in (0.05, 0.3, 0.8)]
    fit = bench.linear_fit(rows, 'edges')
    assert fit['ms_per_100_features'] == pytest.approx(0.2)
    assert fit['ms_per_megapixel'] == pytest.approx(3.0)
    assert fit['intercept_ms'] == pytest.approx(0.5) and fit['r2'] == pytest.approx(1.0)
    one_size = bench.linear_fit(rows[::3], 'edges')        # 0.05 MPx only
    assert one_size['ms_per_megapixel'] is None
    assert one_size['ms_per_100_features'] == pytest.approx(0.2)
    # Matches rising with the pixels alone cannot tell the two apart.
    assert bench.linear_fit([row(40, 0.05), row(80, 0.1), row(120, 0.15)], 'edges') is None
    assert bench.linear_fit(rows[:1], 'edges') is None


def test_bench_scaling_over_sizes(capsys):
    assert run(['--size', '128x96', '--sizes', '160x120', '--frames', '3', '--features',
                '50,100', '--json']) == 0
    sc = json.loads(capsys.readouterr().out)['scaling']
    assert [(r['size'], r['max_features']) for r in sc['rows']] == [
        ('128x96', 50), ('128x96', 100), ('160x120', 50), ('160x120', 100)]
    assert sc['rows'][2]['megapixels'] == pytest.approx(160 * 120 / 1e6)
    assert all(f['ms_per_megapixel'] is not None for f in sc['fit'].values())
    assert run(['--size', '128x96', '--sizes', '160x120', '--frames', '3']) == 0
    assert 'ms/megapixel' in capsys.readouterr().out
    assert run(['--sizes', '160x120', '--features', '']) == 2
    assert '--sizes needs the scaling run' in capsys.readouterr().err


def test_bench_text_and_errors(capsys):
    assert run(['--size', '128x96', '--frames', '3', '--features', '50,100']) == 0
    text = capsys.readouterr().out
    assert 'fps' in text and 'ms/100 feat' in text and 'peak memory' in text
    assert run(['--size', 'huge']) == 2
    assert run(['/nonexistent/bag']) == 2
    assert 'does not exist' in capsys.readouterr().err
    assert run(['--features', '100,abc']) == 2
    assert "--features '100,abc' is not a comma-separated list" in capsys.readouterr().err


@pytest.mark.parametrize('argv, message', [
    (['--size', '8x8'], '--size 8x8: synthetic frames are 16 to 4096 px wide'),
    (['--size', '128x96', '--sizes', '160x120,12x9'],
     '--sizes 12x9: synthetic frames are 16 to 4096 px wide'),
    (['--size', 'huge'], "image size 'huge' is not WIDTHxHEIGHT"),
])
def test_sizes_out_of_range_name_their_option(argv, message, capsys, monkeypatch):
    rendered = []
    monkeypatch.setattr(bench, 'synthetic_frames', lambda *a: rendered.append(a) or [])
    assert run(argv + ['--frames', '2']) == 2
    assert capsys.readouterr().err.startswith(f'ipt_nav bench: error: {message}')
    assert not rendered                 # checked before any frame is rendered


def test_frames_that_close_no_pair_are_an_error_saying_why(capsys):
    # The narrowest synthetic size is taken, but its frames hold no features.
    assert run(['--size', '16x12', '--frames', '3', '--features', '', '--json']) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert one_error_line(captured.err, 'bench') == (
        'ipt_nav bench: error: no frame closed a pair, nothing to time: of the 3 frames, '
        '1 first_frame (first frame: waiting for the camera to move), 2 too_few_features '
        '(the last: 0 consistent matches (0 candidates), fewer than 12)')
    sample = Path(__file__).resolve().parent.parent / 'bags' / 'sample'
    assert run([str(sample), '--frames', '3', '--features', '']) == 2
    assert one_error_line(capsys.readouterr().err, 'bench').endswith(
        '2 accumulating (the last: baseline 20.0 mm so far)')


def test_bench_on_the_sample_bag(capsys):
    sample = Path(__file__).resolve().parent.parent / 'bags' / 'sample'
    assert run([str(sample), '--frames', '12', '--features', '', '--json']) == 0
    r = json.loads(capsys.readouterr().out)
    assert r['frames'] == 12 and r['pairs'] >= 2 and r['source'] == str(sample)
    assert r['size'] == '256x192'
    # A second bag is another odometry history: its frames pair afresh, although their
    # stamps go back.
    assert run([str(sample), str(sample), '--frames', '12', '--features', '', '--json']) == 0
    assert json.loads(capsys.readouterr().out)['pairs'] == 2 * r['pairs']
    assert run([str(sample), '--size', '640x480']) == 2     # bag frames keep their size
    assert '--size and --sizes are for synthetic frames' in capsys.readouterr().err
    assert run([str(sample), '--sizes', '640x480']) == 2
    assert '--size and --sizes are for synthetic frames' in capsys.readouterr().err


def test_a_bag_without_a_usable_frame_says_why(tmp_path, capsys):
    bagutil.write_scene_bag(tmp_path / 'bag', n_frames=3, odom_offset_ns=100 * bagutil.NS)
    assert run([str(tmp_path / 'bag'), '--features', '']) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ipt_nav bench: error: no frame to time: {tmp_path / 'bag'}: no "
                          'odometry within 0.2 s of any of the 3 images'), err


def test_bench_on_a_colour_bag(tmp_path, capsys):
    with BagWriter(tmp_path / 'bag', storage='mcap') as writer:
        for i in range(6):
            writer.write_odometry(bagutil.ODOM, bagutil.stamp(i), bagutil.pose(i))
            writer.write_image(bagutil.IMAGE, bagutil.stamp(i),
                               cv2.cvtColor(bagutil.scene_image(i), cv2.COLOR_GRAY2BGR), 'bgr8')
    assert run([str(tmp_path / 'bag'), '--features', '', '--json']) == 0
    r = json.loads(capsys.readouterr().out)
    assert r['frames'] == 6 and r['pairs'] >= 1


def test_bench_times_the_conversion_and_sizes_use_the_detector(monkeypatch):
    cfg = Config().replace(downsample_factor=8.0)
    frames = bench.synthetic_frames(cfg, 128, 96, 3)
    r = bench.bench(cfg, frames)
    assert r['stages']['conversion']['median'] > 0
    seen = []
    real = bench._run
    monkeypatch.setattr(bench, '_run',
                        lambda c, f, s=None: seen.append(c.detector) or real(c, f, s))
    # The --sizes scaling runs take the --detector too.
    assert run(['--detector', 'orb', '--size', '128x96', '--sizes', '160x120',
                '--frames', '3', '--features', '50', '--json']) == 0
    assert set(seen) == {'orb'}


def test_synthetic_frames_drive_straight_ahead_one_step_a_frame(frames):
    step = 1.03 * CFG.min_baseline_m
    assert [f.pose for f, _ in frames] == [pytest.approx((step * i, 0.0, 0.0)) for i in range(4)]


def test_mean_matches_are_means_and_memory_is_in_mib(frames, monkeypatch):
    times = {s: [1.0, 2.0, 3.0] for s in bench.STAGES}
    monkeypatch.setattr(bench, '_run', lambda cfg, frames, skipped=None: (times, [1, 1, 4]))
    monkeypatch.setattr(bench.resource, 'getrusage', lambda who: SimpleNamespace(ru_maxrss=3072))
    monkeypatch.setattr(bench.tracemalloc, 'get_traced_memory', lambda: (0, 5 * 2 ** 19))
    r = bench.bench(CFG, frames, feature_counts=(50,))
    assert r['mean_matches'] == r['scaling']['rows'][0]['mean_matches'] == 2.0
    assert r['peak_memory'] == {'tracemalloc_mib': 2.5, 'max_rss_mib': 3.0}   # RSS in KiB


@pytest.mark.parametrize('frames', ['1', '100001', '99999999999999999999'])
def test_frames_outside_2_to_100000_are_an_argument_error(frames, capsys, monkeypatch):
    # 1e20 frames sat silent for ever.
    monkeypatch.setattr(bench, 'synthetic_frames', lambda *a: pytest.fail('rendered'))
    with pytest.raises(SystemExit) as exit_info:
        run(['--frames', frames])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1].endswith(
        f' bench: error: argument --frames: expected 2 to 100000, got {frames}')


def test_stage_times_are_milliseconds_of_perf_counter(frames, monkeypatch):
    # A clock that ticks 1 ms per reading: each stage, read at its start and end, takes
    # exactly 1 ms, the decode too, and the total holds them all and the readings between,
    # the same number for every pair.
    ticks = itertools.count()
    monkeypatch.setattr(time, 'perf_counter', lambda: 1e-3 * next(ticks))
    times, _ = bench._run(CFG, frames)
    assert len(times['total']) == 3
    for stage in bench.STAGES[:-1]:
        assert times[stage] == pytest.approx([1.0] * 3), stage
    inner = len(bench.STAGES) - 2
    assert all(total == pytest.approx(round(total)) and total > inner
               for total in times['total'])
    assert len({round(total, 6) for total in times['total']}) == 1


def test_linear_fit_r2_is_one_minus_the_residual_over_the_total_variance():
    # y = 0, 1, 1 at 0, 100, 200 matches: slope 0.5 per 100, intercept 1/6, residuals
    # -1/6, 1/3, -1/6: 1 - (1/6) / (2/3) = 0.75.
    rows = [dict(mean_matches=m, megapixels=0.05, median_ms={'edges': y})
            for m, y in ((0, 0.0), (100, 1.0), (200, 1.0))]
    fit = bench.linear_fit(rows, 'edges')
    assert fit['ms_per_100_features'] == pytest.approx(0.5)
    assert fit['intercept_ms'] == pytest.approx(1 / 6) and fit['r2'] == pytest.approx(0.75)
