"""The discrepancy map of Section 4.2 for the paper's camera."""

import argparse
import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from cliutil import one_error_line
from ipt_nav import cli, dmap, params
from ipt_nav.camera import camera_model
from ipt_nav.config import Config
from ipt_nav.params import load_params_file


def run_dmap(argv):
    parser = argparse.ArgumentParser()
    dmap.add_parser(parser.add_subparsers())
    args = parser.parse_args(['dmap'] + argv)
    return args.func(args)


def test_the_default_output_is_under_out():
    parser = argparse.ArgumentParser()
    dmap.add_parser(parser.add_subparsers())
    assert parser.parse_args(['dmap']).out == os.path.join('out', 'dmap')   # git-ignored


@pytest.fixture(scope='module')
def paper():
    camera = camera_model(Config(), 256, 192)
    return camera, dmap.discrepancy_map(camera, 1.5, 0.031)


def test_floor_points_have_zero_discrepancy(paper):
    camera, m = paper
    assert m.on_floor.sum() > 0.2 * m.on_floor.size
    assert np.all(np.abs(m.d_mm[m.on_floor]) < 1e-6)
    # Every pixel at the bottom of the image sees the floor within 1.5 m.
    assert m.on_floor[-1].all()
    # Points off the floor do move: D > 0, tending to 0 at the floor circle.
    off = m.d_mm[~m.on_floor & np.isfinite(m.d_mm)]
    assert np.all(off > 1e-9) and np.median(off) > 10.0


def test_zone3_boundary_is_the_horizon_row(paper):
    camera, m = paper
    horizon = camera.horizon_row()
    assert horizon == pytest.approx(64.32, abs=0.01)  # eq. 10: v < 65 in Section 6.2
    assert m.zones.horizon_row == math.ceil(horizon)
    rows = np.arange(192)
    assert np.isnan(m.d_mm[rows < horizon]).all()
    assert np.isfinite(m.d_mm[rows > horizon]).all()


def test_discrepancy_matches_height_formula(paper):
    # Principal column: a sphere point at height h gives D = s h / (Z0 - h).
    camera, m = paper
    v = np.arange(66, 120)
    uv = np.column_stack((np.full(len(v), 128.0), v))
    rays = camera.rays_base(uv)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    h = 0.43 + 1.5 * rays[:, 2]
    np.testing.assert_allclose(m.d_mm[v, 128], 31.0 * h / (0.43 - h), rtol=1e-6)


def test_maximum_is_at_the_horizon_not_row_50(paper):
    # The paper reports the maximum near v = 50 at 256x192; with a correct
    # floor back-projection D diverges as the point nears the camera height,
    # so the maximum is the first row below the horizon (v = 65), and row 50
    # (zone 3) has no floor projection at all.
    camera, m = paper
    assert int(np.nanargmax(m.profile_mm)) == m.zones.horizon_row == 65
    assert np.isnan(m.d_mm[50]).all()
    assert np.all(np.diff(m.profile_mm[65:120]) < 0)


def test_zone_boundaries_ordered_and_scale_free(paper):
    camera, m = paper
    z = m.zones
    assert z.horizon_row < z.zone1_top_row < z.zone0_top_row < 192
    assert m.profile_mm[z.zone1_top_row] <= 31.0 < m.profile_mm[z.zone1_top_row - 1]
    assert np.all(m.profile_mm[z.zone0_top_row:] < 1.0)
    big = dmap.discrepancy_map(
        camera_model(Config().replace(downsample_factor=1.0), 1024, 768), 1.5, 0.031)
    for k, frac in z.fractions().items():
        assert big.zones.fractions()[k] == pytest.approx(frac, abs=2.0 / 192)
    assert list(z.row_zone()[[0, 64, 65, 94, 95, 123, 124, 191]]) == [3, 3, 2, 2, 1, 1, 0, 0]


def test_dmap_command_writes_csv_png_and_overlay(tmp_path, capsys):
    out = tmp_path / 'dm'
    assert 'ipt_nav.dmap' in cli.TOOL_MODULES
    assert run_dmap(['--dst', '1.0', '1.5', '--size', '128x96', '--out', str(out)]) == 0
    text = capsys.readouterr().out
    assert 'horizon row 16.32' in text
    grid = np.loadtxt(out / 'dmap_1.5.csv', delimiter=',')
    assert grid.shape == (96, 128)
    prof = np.loadtxt(out / 'dmap_profile_1.csv', delimiter=',', skiprows=1)
    assert prof.shape == (96, 6) and set(prof[:, 5]) == {0, 1, 2, 3}
    for name in ('dmap_1.png', 'dmap_surface_1.5.png'):
        assert (out / name).read_bytes()[:4] == b'\x89PNG'
    overlay = load_params_file(str(out / 'dmap_zones.yaml'))
    assert 0.3 < overlay.zone1_top_frac < overlay.zone0_top_frac < 1.0
    with pytest.raises(SystemExit) as exc:
        run_dmap(['--size', 'big', '--out', str(out)])
    assert exc.value.code == 2


@pytest.mark.parametrize('text, size', [('8x8', (8, 8)), ('4096X4096', (4096, 4096)),
                                        ('7x100', None), ('100x4097', None),
                                        ('100000x100000', None), ('-256x192', None)])
def test_image_sizes_are_capped(text, size):
    if size is not None:
        assert dmap.parse_size(text) == size
        return
    with pytest.raises(ValueError, match=f"^image size '{text}' is out of range: width and "
                       'height must be 8 to 4096 px$'):
        dmap.parse_size(text)


def test_too_large_a_size_is_an_error_not_a_memory_error(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:          # was a numpy MemoryError
        run_dmap(['--size', '100000x100000', '--out', str(tmp_path / 'x')])
    assert exc.value.code == 2 and "argument --size: image size '100000x100000' is out of " \
        'range: width and height must be 8 to 4096 px' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()
    # bench takes its --size and --sizes through the same parse_size.
    assert cli.main(['bench', '--size', '100000x100000']) == 2
    assert capsys.readouterr().err.strip() == "ipt_nav bench: error: image size " \
        "'100000x100000' is out of range: width and height must be 8 to 4096 px"


def test_an_out_that_is_a_file_is_an_argument_error(tmp_path, capsys):
    afile = tmp_path / 'afile'
    afile.write_text('')
    with pytest.raises(SystemExit) as exc:
        run_dmap(['--out', str(afile)])
    captured = capsys.readouterr()
    assert exc.value.code == 2 and captured.out == ''
    assert f'argument --out: {afile}: exists and is not a directory' in captured.err


@pytest.mark.parametrize('argv, message', [
    (['--dst', '0'], 'argument --dst: expected a finite number > 0, got 0'),
    (['--dst', '1.5', 'nan'], 'argument --dst: expected a finite number > 0, got nan'),
    (['--baseline', 'inf'], 'argument --baseline: expected a finite number > 0, got inf'),
    (['--zone2-factor', '-1'], 'argument --zone2-factor: expected a finite number > 0'),
    (['--flat-mm', '-1'], 'argument --flat-mm: expected a finite number >= 0, got -1'),
])
def test_dmap_rejects_bad_numbers_before_writing(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        run_dmap(argv + ['--out', str(tmp_path / 'x')])
    assert exc.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_max_baseline_is_where_pixels_below_the_horizon_lose_their_discrepancy(paper):
    camera, _ = paper
    limit = dmap.max_baseline_m(camera, 1.5)
    assert limit == pytest.approx(0.696, abs=1e-3)
    below = np.arange(camera.height) >= dmap.discrepancy_map(camera, 1.5, 0.031).zones.horizon_row
    for baseline, lost in ((0.999 * limit, False), (1.001 * limit, True)):
        d = dmap.discrepancy_map(camera, 1.5, baseline).d_mm
        assert np.isnan(d[below]).any() == lost


def test_a_baseline_past_the_scene_is_an_error_before_writing(tmp_path, capsys):
    # It gave 'max D row -1', nan and zone fractions 1.0: every point behind the camera.
    assert run_dmap(['--baseline', '5', '--dst', '3', '1.5', '--out', str(tmp_path / 'x')]) == 2
    assert one_error_line(capsys.readouterr().err, 'dmap') == (
        'ipt_nav dmap: error: --baseline 5 m: the camera would reach scene points below the '
        'horizon (at DST 1.5 m), which then have no D; use less than 0.696 m')
    assert not (tmp_path / 'x').exists()


def test_a_file_that_cannot_be_written_is_a_one_line_error(tmp_path, capsys):
    in_the_way = tmp_path / 'dmap_surface_1.5.png'
    in_the_way.mkdir()
    assert run_dmap(['--size', '64x48', '--out', str(tmp_path)]) == 2
    assert one_error_line(capsys.readouterr().err, 'dmap').endswith(
        f"Is a directory: '{in_the_way}'")
    assert not (tmp_path / 'dmap_zones.yaml').exists()


def test_dmap_params_go_over_the_package_defaults_file(tmp_path, monkeypatch, capsys):
    # As replay, eval and bench: config/ipt_nav.yaml first, then each --params file.
    base = tmp_path / 'ipt_nav.yaml'
    base.write_text('/**:\n  ros__parameters:\n    camera_pitch_rad: 0.2\n'
                    '    downsample_factor: 2.0\n')
    over = tmp_path / 'over.yaml'
    over.write_text('/**:\n  ros__parameters:\n    downsample_factor: 8.0\n')
    monkeypatch.setattr(params, 'default_params_path', lambda: base)
    assert run_dmap(['--params', str(over), '--size', '64x48', '--out', str(tmp_path / 'd')]) == 0
    camera = camera_model(Config(camera_pitch_rad=0.2, downsample_factor=8.0), 64, 48)
    assert f'f={camera.intrinsics.K[1, 1]:.1f} px, horizon row {camera.horizon_row():.2f} ' \
        in capsys.readouterr().out


def test_dmap_zone_options_move_their_boundaries():
    camera = camera_model(Config(), 256, 192)
    base = dmap.discrepancy_map(camera, 1.5, 0.031).zones
    assert dmap.discrepancy_map(camera, 1.5, 0.031, zone2_factor=2.0).zones.zone1_top_row \
        < base.zone1_top_row
    assert dmap.discrepancy_map(camera, 1.5, 0.031, flat_mm=10.0).zones.zone0_top_row \
        < base.zone0_top_row


def test_zones_of_hand_made_profiles():
    nan = np.nan
    # Horizon at row 1; the first row at most 31 mm is row 3 (31 itself); the bottom run
    # within 1 mm of the bottom value 5.5 starts at row 5 (row 4 is 5.5 mm below it).
    profile = np.array([nan, 100.0, 50.0, 31.0, 0.0, 5.0, 5.5])
    assert dmap._zones(profile, 31.0, 1.0) == dmap.Zones(1, 3, 5, 7)
    # Flat above the zone-2 bound: no zone 1, and zone 0 does not start above it.
    assert dmap._zones(np.array([nan, 100.0, 100.0, 100.0]), 31.0, 1.0) == dmap.Zones(1, 4, 4, 4)
    # No finite row: every row is zone 3.
    z = dmap._zones(np.full(4, nan), 31.0, 1.0)
    assert z == dmap.Zones(4, 4, 4, 4) and (z.row_zone() == 3).all()


def test_zone_fractions_are_rows_over_the_height():
    assert dmap.Zones(2, 3, 6, 8).fractions() == {'zone1_top_frac': 0.375, 'zone0_top_frac': 0.75}


def test_profile_table_columns(paper):
    camera, m = paper
    t = dmap.profile_table(m, camera)
    assert t.shape == (192, 6) and np.array_equal(t[:, 0], np.arange(192))
    np.testing.assert_array_equal(t[:, 1], m.profile_mm)
    np.testing.assert_array_equal(t[:, 4], m.d_mm[:, 128])      # cx = 128 px
    np.testing.assert_array_equal(t[:, 5], m.zones.row_zone())
    rows = np.isfinite(t[:, 1])
    assert np.all(t[rows, 2] <= t[rows, 1]) and np.all(t[rows, 1] <= t[rows, 3])
    assert np.any(t[rows, 2] < t[rows, 3])


def test_the_baseline_limit_itself_and_that_of_the_smallest_dst_are_errors(tmp_path, capsys):
    limit = dmap.max_baseline_m(camera_model(Config(), 256, 192), 1.5)
    assert run_dmap(['--baseline', repr(float(limit)), '--out', str(tmp_path / 'x')]) == 2
    assert 'at DST 1.5 m' in capsys.readouterr().err
    # 0.5 m is below the limit at DST 1.5 m, not at 0.5 m (0.396 m).
    out = ['--out', str(tmp_path / 'x')]
    assert run_dmap(['--baseline', '0.5', '--dst', '0.5', '1.5'] + out) == 2
    assert 'at DST 0.5 m' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_a_partly_finite_row_has_a_profile_and_zone_1_may_start_at_the_horizon():
    nan = np.nan
    profile = dmap._row_reduce(np.array([[nan, nan, nan], [nan, 1.0, 3.0]]), np.nanmedian)
    assert np.isnan(profile[0]) and profile[1] == 2.0
    # The horizon row is already below the zone-2 bound: no zone 2.
    assert dmap._zones(np.array([nan, 10.0, 5.0, 5.0]), 31.0, 1.0) == dmap.Zones(1, 1, 2, 4)


def test_the_baseline_limit_is_that_of_the_smallest_dst_in_any_order(tmp_path, capsys):
    assert run_dmap(['--baseline', '0.5', '--dst', '1.5', '0.5',
                     '--out', str(tmp_path / 'x')]) == 2
    assert 'at DST 0.5 m' in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


def test_a_downsample_of_zero_is_an_error_not_the_default(tmp_path, capsys):
    assert run_dmap(['--downsample', '0', '--out', str(tmp_path / 'x')]) == 2
    assert 'downsample_factor: 0.0 is out of range' in capsys.readouterr().err


@pytest.mark.parametrize('dst, baseline', [(1.5, 0.0), (1.5, math.nan), (0.0, 0.031),
                                           (math.nan, 0.031)])
def test_discrepancy_map_refuses_a_dst_or_baseline_that_is_not_positive(dst, baseline):
    with pytest.raises(ValueError, match='dst_m and baseline_m must be positive'):
        dmap.discrepancy_map(camera_model(Config(), 64, 48), dst, baseline)


def test_zones_of_a_flat_profile_and_of_a_row_exactly_flat_mm_off():
    # Every row within flat_mm of the bottom one (and below the zone-2 bound): all zone 0.
    assert dmap._zones(np.array([5.0, 5.0, 5.0]), 31.0, 1.0) == dmap.Zones(0, 0, 0, 3)
    # "Within flat_mm" includes flat_mm itself: 4.5 is 1.0 mm off the bottom 5.5.
    profile = np.array([np.nan, 100.0, 4.5, 5.5])
    assert dmap._zones(profile, 31.0, 1.0) == dmap.Zones(1, 2, 2, 4)


def test_row_profiles_leave_infinite_values_out():
    profile = dmap._row_reduce(np.array([[np.inf, 1.0, 3.0], [-np.inf, np.inf, np.nan]]),
                               np.nanmedian)
    assert profile[0] == 2.0 and np.isnan(profile[1])


def test_the_principal_column_is_the_nearest_column_inside_the_image(paper):
    _, m = paper
    for cx, col in ((127.6, 128), (-3.0, 0), (300.0, 255)):
        K = np.array([[1.0, 0.0, cx], [0.0, 1.0, 96.0], [0.0, 0.0, 1.0]])
        camera = SimpleNamespace(intrinsics=SimpleNamespace(K=K), width=256)
        np.testing.assert_array_equal(dmap.profile_table(m, camera)[:, 4], m.d_mm[:, col])
