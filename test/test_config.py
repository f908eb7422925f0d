"""The config schema, the shipped parameter file and parameter-file loading."""

import argparse
import math
import os
import re
import subprocess
import sys

import numpy as np
import pytest
import yaml

from cliutil import one_error_line
from ipt_nav import cli, config, params
from ipt_nav.config import Config, ConfigError, from_dict
from ipt_nav.params import load_config, load_params_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
YAML_PATH = os.path.join(ROOT, 'config', 'ipt_nav.yaml')
PAPER_PATH = os.path.join(ROOT, 'config', 'paper.yaml')


def test_shipped_yaml_declares_every_parameter_at_its_default():
    shipped = params.params_from_yaml(yaml.safe_load(open(YAML_PATH)))
    names = {f.name for f in config.fields()}
    assert set(shipped) == names
    assert load_params_file(YAML_PATH) == Config()
    with open(YAML_PATH) as stream:
        assert stream.read() == params.to_params_yaml(), 'regenerate: ipt_nav params > ' \
            'config/ipt_nav.yaml'


def test_paper_values_are_the_defaults():
    cfg = Config()
    assert cfg.camera_height_m == 0.43 and cfg.roi_radius_m == 1.5
    assert cfg.camera_pitch_rad == pytest.approx(0.157, abs=1e-3)
    assert (cfg.edge_low, cfg.edge_high) == (40.0, 50.0)
    assert cfg.beta_zone0_mm == 21.0 and (cfg.refine_low_mm, cfg.refine_high_mm) == (20.0, 85.0)
    assert cfg.min_baseline_m == 0.031 and cfg.linear_speed_m_s == 0.04
    assert (cfg.window_width_px, cfg.window_height_px) == (9, 15)


def readme_paper_column():
    """``{key: value}`` of the "Paper behaviour" column of README's "Beyond the paper" table."""
    with open(os.path.join(ROOT, 'README.md'), encoding='utf-8') as stream:
        section = stream.read().split('### Beyond the paper', 1)[1].split('\n## ', 1)[0]
    rows = [line.split('|') for line in section.splitlines() if line.startswith('| ')]
    return {key: yaml.safe_load(value) for row in rows[1:]
            for key, value in re.findall(r'`(\w+): ([^`]+)`', row[3])}


def test_paper_overlay_switches_back_every_addition_the_readme_names():
    column = readme_paper_column()
    assert len(column) >= 12 and column['triangulate_obstacles'] is False
    with open(PAPER_PATH) as stream:
        assert params.params_from_yaml(yaml.safe_load(stream)) == column
    paper, default = load_params_file(PAPER_PATH), Config()
    assert paper == default.replace(**column)
    # Only the additions differ from the defaults; the paper's camera, betas and ROI stay.
    assert paper.min_baseline_m == paper.max_baseline_m == 0.031
    assert (paper.beta_zone0_mm, paper.roi_radius_m) == (default.beta_zone0_mm, 1.5)


def test_every_parameter_has_a_description_with_unit_and_a_range_or_choices():
    for f in config.fields():
        meta = f.metadata
        assert meta['description'].endswith(']'), f.name
        kind = type(f.default) if f.default is not f.default_factory else tuple
        if kind in (int, float):
            assert meta['low'] is not None and meta['high'] is not None, f.name
            assert meta['low'] <= f.default <= meta['high'], f.name


@pytest.mark.parametrize('values, message', [
    ({'roi_radius_mm': 1.0}, "unknown parameter 'roi_radius_mm'"),
    ({'roi_radius_m': 100.0}, 'roi_radius_m: 100.0 is out of range'),
    ({'odom_tolerance_s': 0.0}, 'odom_tolerance_s: 0.0 is out of range'),   # no pose at all
    ({'roi_radius_m': 'far'}, 'roi_radius_m: expected a number'),
    ({'max_features': 1.5}, 'max_features: expected an integer'),
    ({'detector': 'surf'}, "detector: 'surf' is not one of sift, orb, klt"),
    ({'edge_low': 60.0}, 'edge_low must not exceed edge_high'),
    ({'window_width_px': 8}, 'must be odd'),
    ({'distortion_coeffs': [0.1, 0.2]}, 'needs 4, 5 or 8 values'),
    ({'roi_radius_m': math.nan}, 'is not finite'),
    ({'refine_enabled': 1}, 'expected true or false'),
    # 28 mm of creep per window, less than 1.5 x 31 mm: a moving robot would read as stalled.
    ({'max_pair_interval_s': 0.7}, 'must be at least 1.5 min_baseline_m'),
    # A boolean is no number: true is not a 1 m camera height nor a 1-feature budget.
    ({'camera_height_m': True}, 'camera_height_m: expected a number, got True'),
    ({'max_features': True}, 'max_features: expected an integer, got True'),
    ({'distortion_coeffs': [True, 0.0, 0.0, 0.0, 0.0]}, 'distortion_coeffs: expected a list'),
    ({'distortion_coeffs': [0.0, 0.0, 0.0, 0.0, 1000.0]}, 'distortion_coeffs: 1000.0 is out of'),
    ({'distortion_coeffs': [0.0] * 6}, 'needs 4, 5 or 8 values'),
    ({'zone1_top_frac': 0.9}, 'zone1_top_frac must not exceed zone0_top_frac'),
    ({'klt_window_px': 10}, 'klt_window_px must be odd'),
    # 1000 matches of at most 800 features: every pair too few, the robot blind for good.
    ({'min_matches': 1000}, 'min_matches must not exceed max_features'),
    ({'max_features': 11}, 'min_matches must not exceed max_features'),
])
def test_bad_values_are_rejected_with_the_key_named(values, message):
    with pytest.raises(ConfigError, match=message.replace('[', r'\[').replace('(', r'\(')):
        from_dict(values)


def test_a_robot_that_does_not_creep_may_pair_in_any_window():
    assert from_dict({'max_pair_interval_s': 0.7, 'startup_speed_m_s': 0.0}).stall_windows == 3


def test_cross_field_rules_allow_their_equalities():
    assert from_dict({'edge_low': 50.0}).edge_low == 50.0
    # The start-up creep covers exactly 1.5 min_baseline_m (46.5 mm) per window.
    cfg = from_dict({'startup_speed_m_s': 0.031, 'max_pair_interval_s': 1.5})
    assert cfg.startup_speed_m_s * cfg.max_pair_interval_s == 1.5 * cfg.min_baseline_m
    assert from_dict({'min_matches': 800, 'max_features': 800}).min_matches == 800


def test_ints_are_accepted_for_floats_and_lists_for_arrays():
    cfg = from_dict({'roi_radius_m': 2, 'distortion_coeffs': [0, 0, 0, 0, 0]})
    assert cfg.roi_radius_m == 2.0 and isinstance(cfg.roi_radius_m, float)
    assert cfg.distortion_coeffs == (0.0,) * 5


def test_params_file_sections_and_errors(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    roi_radius_m: 2.0\n'
                    'ipt_nav_node:\n  ros__parameters:\n    camera_height_m: 0.8\n')
    cfg = load_params_file(str(path))
    assert (cfg.roi_radius_m, cfg.camera_height_m) == (2.0, 0.8)
    over = load_params_file(str(path), base=Config(sector_deg=10.0))
    assert over.sector_deg == 10.0
    with pytest.raises(ConfigError, match='cannot read'):
        load_params_file(str(tmp_path / 'missing.yaml'))


NO_SECTION = "no '/\\*\\*' or 'ipt_nav_node' section"


@pytest.mark.parametrize('text, message', [
    ('other_node:\n  ros__parameters:\n    x: 1\n', NO_SECTION),
    ('/ns/ipt_nav_node:\n  ros__parameters:\n    camera_height_m: 0.5\n', NO_SECTION),
    ('/**:\n  ros__parameters:\n    bogus_m: 1\n', "p.yaml: unknown parameter 'bogus_m'"),
    ('/**: [unclosed\n', 'not valid YAML'),
    # rcl refuses other characters in a node name; a regex is no wildcard.
    ('/.*:\n  ros__parameters:\n    camera_height_m: 0.9\n', "'/.*' is not a node name"),
    ('/**:\n  ros__parameters:\n    use_sim_time: 1\n', 'use_sim_time: expected true or false'),
    # Quoted, it is a string (as for rcl).
    ("/**:\n  ros__parameters:\n    camera_height_m: '0.5'\n",
     "camera_height_m: expected a number, got '0.5'"),
    # rcl reads these as doubles, not strings.
    ('/**:\n  ros__parameters:\n    roi_radius_m: .inf\n', 'roi_radius_m: inf is not finite'),
    ('/**:\n  ros__parameters:\n    roi_radius_m: -.INF\n', 'roi_radius_m: -inf is not finite'),
    ('/**:\n  ros__parameters:\n    camera_height_m: true\n', 'camera_height_m: expected a'),
])
def test_bad_params_files_name_the_problem(tmp_path, text, message):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        load_params_file(str(path))


def test_a_params_file_that_is_not_utf8_is_a_one_line_error(tmp_path, capsys):
    path = tmp_path / 'p.yaml'
    path.write_bytes(b'/**:\n  ros__parameters:\n    max_features: 50 \xff\n')
    assert cli.main(['params', '--params', str(path)]) == 2
    assert one_error_line(capsys.readouterr().err, 'params').endswith(
        f'parameter file {path} is not UTF-8 text (byte 45)')


ORDERED = ('ipt_nav_node:\n  ros__parameters:\n    camera_height_m: 0.5\n'
           '/**:\n  ros__parameters:\n    camera_height_m: 0.3\n    roi_radius_m: 2.0\n'
           '/ns/ipt_nav_node:\n  ros__parameters:\n    roi_radius_m: 3.0\n'
           'ns:\n  ipt_nav_node:\n    ros__parameters:\n      roi_radius_m: 3.0\n'
           '/**/ipt_nav_node:\n  ros__parameters:\n    sector_deg: 1e1\n'
           '/*:\n  ros__parameters:\n    use_sim_time: true\n    odom_tolerance_s: 1e-1\n'
           '    min_baseline_m: 3.1e-2\n    refine_enabled: off\n    max_features: 0x40\n')


def test_params_file_sections_apply_in_file_order_with_rcl_scalar_types(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(ORDERED)
    cfg = load_params_file(str(path))
    assert (cfg.camera_height_m, cfg.roi_radius_m, cfg.sector_deg) == (0.3, 2.0, 10.0)
    assert (cfg.odom_tolerance_s, cfg.min_baseline_m) == (0.1, 0.031)
    assert (cfg.refine_enabled, cfg.max_features) == (False, 64)


def rclpy_overrides(paths):
    """Return the parameter values rclpy gives ipt_nav_node for these --params-file files."""
    import rclpy
    from rclpy.node import Node

    context = rclpy.Context()
    args = ['--ros-args'] + [a for p in paths for a in ('--params-file', str(p))]
    rclpy.init(args=args, context=context)
    try:
        node = Node(config.NODE_NAME, context=context, start_parameter_services=False)
        overrides = {k: p.value for k, p in node._parameter_overrides.items()}
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    return overrides


def test_params_file_values_are_those_rclpy_gives_the_node(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text(ORDERED)
    overrides = rclpy_overrides([path])
    assert overrides.pop('use_sim_time') is True
    cfg = load_params_file(str(path))
    assert overrides == {k: getattr(cfg, k) for k in overrides}
    assert all(type(v) is type(getattr(cfg, k)) for k, v in overrides.items())


def test_params_file_booleans_and_integers_are_spelled_as_rcl_spells_them(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    refine_enabled: True\n'
                    '    triangulate_obstacles: ON\n    use_camera_info: n\n'
                    '    debug_image_enabled: Yes\n    use_twist_stamped: y\n'
                    '    min_keypoints: 010\n    max_features: 0X1F\n')
    cfg = load_params_file(str(path))
    assert (cfg.refine_enabled, cfg.triangulate_obstacles, cfg.use_camera_info,
            cfg.debug_image_enabled, cfg.use_twist_stamped) == (True, True, False, True, True)
    assert (cfg.min_keypoints, cfg.max_features) == (8, 31)      # octal and hexadecimal
    overrides = rclpy_overrides([path])
    assert overrides == {k: getattr(cfg, k) for k in overrides}


def test_sections_of_the_root_namespace_do_not_apply_to_a_namespaced_node(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/*:\n  ros__parameters:\n    roi_radius_m: 2.0\n'
                    'ipt_nav_node:\n  ros__parameters:\n    roi_radius_m: 2.5\n'
                    'ipt_nav:\n  ros__parameters:\n    camera_height_m: 0.9\n'
                    '/robot1/*:\n  ros__parameters:\n    sector_deg: 10.0\n'
                    '/**:\n  ros__parameters:\n    camera_height_m: 0.5\n')
    cfg = load_params_file(str(path), node_name='robot1/ipt_nav_node')
    assert (cfg.roi_radius_m, cfg.sector_deg, cfg.camera_height_m) == (1.5, 10.0, 0.5)
    path.write_text('ipt_nav:\n  ros__parameters:\n    camera_height_m: 0.9\n')
    with pytest.raises(ConfigError, match=NO_SECTION):
        load_params_file(str(path))


def test_checked_params_files_refuse_a_value_out_of_range_but_leave_the_cross_field_rules(
        tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    edge_low: 60.0\n')
    params.check_params_files([str(path)])
    path.write_text('/**:\n  ros__parameters:\n    linear_speed_m_s: -0.1\n')
    with pytest.raises(ConfigError, match=r'p.yaml: linear_speed_m_s: -0.1 is out of range'):
        params.check_params_files([str(path)])


def test_param_overrides_are_typed_as_rcl_types_them():
    # rcl reads 1e-1 as a double and y as true (PyYAML: strings); 1_000 is a string for rcl.
    params.check_param_override('odom_tolerance_s', '1e-1')
    params.check_param_override('refine_enabled', 'y')
    with pytest.raises(ConfigError, match="max_features: expected an integer, got '1_000'"):
        params.check_param_override('max_features', '1_000')


def test_config_dicts_hold_lists_for_the_arrays():
    values = Config().to_dict()
    assert values['distortion_coeffs'] == [0.0] * 5 and from_dict(values) == Config()


def test_argument_types_take_zero_where_they_say_so():
    assert params.natural_int('0') == 0 and params.non_negative_float('0') == 0.0
    for parse, text in ((params.natural_int, '-1'), (params.non_negative_float, '-0.1'),
                        (params.positive_int, '0'), (params.positive_float, '0')):
        with pytest.raises(argparse.ArgumentTypeError):
            parse(text)


@pytest.mark.parametrize('open_low, accepted, refused', [
    (False, ('0', '1e-9', '2'), ('-1e-9', '2.001', 'nan', 'inf')),
    (True, ('1e-9', '2'), ('0', '-0', '-1e-9', '2.001', 'nan', 'inf'))])
def test_ranges_hold_their_bounds_the_lower_one_open_on_request(open_low, accepted, refused):
    parse = params.in_range(float, (0.0, 2.0), ' s', open_low)
    assert [parse(text) for text in accepted] == [float(text) for text in accepted]
    lower = '0 (exclusive)' if open_low else '0'
    for text in refused:
        with pytest.raises(argparse.ArgumentTypeError,
                           match=fr'^expected {re.escape(lower)} to 2 s, got {text}$'):
            parse(text)


def test_a_missing_command_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main([])
    assert exit_info.value.code == 2
    assert 'the following arguments are required: command' in capsys.readouterr().err


@pytest.mark.parametrize('line, message', [
    ('roi_radius_m: 2', r'roi_radius_m: 2 is an integer; write 2\.0'),
    ('distortion_coeffs: [-0.28, 0.07, 0, 0, 0]', 'distortion_coeffs: write every value'),
    ('distortion_coeffs: [0, 0, 0, 0, 0]', 'distortion_coeffs: write every value')])
def test_params_files_refuse_what_the_node_refuses(tmp_path, line, message):
    # rcl makes these an integer or an integer (or mixed) array: the node will not start.
    path = tmp_path / 'p.yaml'
    path.write_text(f'/**:\n  ros__parameters:\n    {line}\n')
    with pytest.raises(ConfigError, match=f'{path}: {message}'):
        load_params_file(str(path))


def test_stacked_params_files_meet_the_cross_field_rules_together(tmp_path):
    low, high = tmp_path / 'low.yaml', tmp_path / 'high.yaml'
    low.write_text('/**:\n  ros__parameters:\n    refine_low_mm: 90.0\n')
    high.write_text('/**:\n  ros__parameters:\n    refine_high_mm: 120.0\n')
    cfg = params.load_params_files([str(low), str(high)])
    assert (cfg.refine_low_mm, cfg.refine_high_mm) == (90.0, 120.0)
    with pytest.raises(ConfigError, match='low.yaml: refine_low_mm must not exceed'):
        params.load_params_files([str(low)])


def stacked_params(tmp_path):
    """Two files whose values only meet the cross-field rules together, and the arguments."""
    low, high = tmp_path / 'low.yaml', tmp_path / 'high.yaml'
    low.write_text('/**:\n  ros__parameters:\n    refine_low_mm: 90.0\n')
    high.write_text('/**:\n  ros__parameters:\n    refine_high_mm: 120.0\n')
    return ['--params', str(low), '--params', str(high)], ['--params', str(low)]


def test_params_and_dmap_stack_params_files(tmp_path, capsys):
    stacked, alone = stacked_params(tmp_path)
    assert cli.main(['params'] + stacked) == 0
    out = capsys.readouterr().out
    assert 'refine_low_mm: 90.0' in out and 'refine_high_mm: 120.0' in out
    assert cli.main(['params'] + alone) == 2
    dm = ['dmap', '--size', '64x48', '--out', str(tmp_path / 'dm')]
    assert cli.main(dm + stacked) == 0 and cli.main(dm + alone) == 2


def test_params_header_tells_the_defaults_from_what_files_made(tmp_path, capsys):
    # The defaults are not all the paper's; printed with --params, they are not the defaults.
    assert 'config/paper.yaml switches those back' in params.to_params_yaml()
    stacked, _ = stacked_params(tmp_path)
    assert cli.main(['params'] + stacked) == 0
    header = capsys.readouterr().out.splitlines()[1]
    assert header == (f'# Generated by `ipt_nav params {" ".join(stacked)}`: '
                      'config/ipt_nav.yaml with those files over it.')


def test_params_errors_are_one_line(tmp_path, capsys):
    broken = tmp_path / 'broken.yaml'
    broken.write_text('/**: [unclosed\n')
    assert cli.main(['params', '--params', str(broken)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('ipt_nav params: error: ') and err.count('\n') == 1


def test_params_with_files_stacks_them_on_the_package_yaml_as_the_tools_do(tmp_path, capsys):
    # A node section before a later wildcard one: after the package's /** section it wins.
    node, wild = tmp_path / 'node.yaml', tmp_path / 'wild.yaml'
    node.write_text('/ipt_nav_node:\n  ros__parameters:\n    camera_height_m: 0.5\n')
    wild.write_text('/**:\n  ros__parameters:\n    camera_height_m: 0.6\n')
    assert cli.main(['params', '--params', str(node), '--params', str(wild)]) == 0
    assert 'camera_height_m: 0.5\n' in capsys.readouterr().out
    assert load_config([str(node), str(wild)])[0].camera_height_m == 0.5


def test_stacked_params_files_give_the_values_rclpy_gives_the_node(tmp_path):
    # rcl keeps one entry per section name, ordered by its first appearance in any file.
    names = ['/**', '/ipt_nav_node', 'ipt_nav_node', '/*', '/**/ipt_nav_node', '/other']
    rng = np.random.default_rng(3)
    for case in range(40):
        paths = []
        for i in range(int(rng.integers(1, 4))):
            text = ''
            for name in rng.choice(names, int(rng.integers(1, 4)), replace=False):
                text += f'{name}:\n  ros__parameters:\n'
                text += f'    roi_radius_m: {float(rng.integers(10, 30)) / 10}\n'
                if rng.uniform() < 0.5:
                    text += f'    sector_deg: {float(rng.integers(2, 10))}\n'
            paths.append(tmp_path / f'{case}_{i}.yaml')
            paths[-1].write_text(text)
        try:
            cfg = params.load_params_files([str(p) for p in paths])
        except ConfigError:         # a file with only '/other' (the tools refuse it)
            continue
        overrides = rclpy_overrides(paths)
        assert overrides['roi_radius_m'] == cfg.roi_radius_m, [p.read_text() for p in paths]
        assert overrides.get('sector_deg', Config().sector_deg) == cfg.sector_deg


@pytest.mark.parametrize('text', [
    '/:\n  ipt_nav_node:\n    ros__parameters:\n      roi_radius_m: 2.0\n',
    '/**:\n  ipt_nav_node:\n    ros__parameters:\n      roi_radius_m: 2.5\n',
    '/:\n  other:\n    ros__parameters:\n      roi_radius_m: 2.0\n'
    '/**:\n  ros__parameters:\n    roi_radius_m: 1.8\n'])
def test_nested_params_sections_are_read_as_rclpy_reads_them(tmp_path, text):
    path = tmp_path / 'p.yaml'
    path.write_text(text)
    assert load_params_file(str(path)).roi_radius_m == rclpy_overrides([path])['roi_radius_m']


@pytest.mark.parametrize('command', [['params'], ['sim', 'world', '--world', 'scenario1']])
def test_a_reader_that_stops_early_ends_the_command_quietly(command):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    proc = subprocess.Popen([sys.executable, '-m', 'ipt_nav', *command], cwd=root,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=dict(os.environ, PYTHONPATH=root))
    proc.stdout.close()                 # before it writes: `| head -0`
    err = proc.stderr.read().decode()
    assert proc.wait(60) == 1 and err == ''


@pytest.mark.parametrize('command', [['params'], ['bench', '--frames', '2', '--features', '']])
def test_output_to_a_full_disk_is_a_one_line_error(command, tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    # Block-buffered, as stdout to a file is: the last write fails at the flush.
    env = {k: v for k, v in os.environ.items() if k != 'PYTHONUNBUFFERED'}
    with open('/dev/full', 'w') as full:
        proc = subprocess.run([sys.executable, '-m', 'ipt_nav', *command], cwd=tmp_path,
                              stdout=full, stderr=subprocess.PIPE, timeout=60,
                              env=dict(env, PYTHONPATH=root))
    assert proc.returncode == 2
    assert one_error_line(proc.stderr.decode(), command[0]).endswith(
        '[Errno 28] No space left on device')


def test_the_node_parameters_come_under_their_own_heading():
    lines = params.to_params_yaml().splitlines()
    heading = lines.index('    # ---- ' + params.GROUP_HEADINGS['node'] + ' ----')
    after = {line.split(':')[0].strip() for line in lines[heading + 1:]
             if not line.lstrip().startswith('#')}
    assert after == {f.name for f in config.fields() if f.metadata['group'] == 'node'}
    assert {'watchdog_timeout_s', 'cmd_rate_hz'} <= after and 'roi_radius_m' not in after


def test_command_fields_are_pipeline_parameters_left_out_of_the_pairing_values():
    core = [f.name for f in config.fields() if f.metadata['group'] == 'core']
    assert config.COMMAND_FIELDS < set(core)
    cfg = config.Config()
    assert len(config.pairing_values(cfg)) == len(core) - len(config.COMMAND_FIELDS)
    for name in config.COMMAND_FIELDS:
        assert config.pairing_values(cfg.replace(**{name: getattr(cfg, name) * 0.5})) == \
            config.pairing_values(cfg), name
    assert config.pairing_values(cfg.replace(beta_zone1_mm=30.0)) != config.pairing_values(cfg)


def test_min_flow_fraction_describes_the_pipeline_s_static_check_constants():
    text = config.SCHEMA['min_flow_fraction'].metadata['description']
    assert config.STATIC_ONE_IN == 20
    assert ('fewer than one in 20 of its matched features below the horizon (at least 8 '
            'predicted to move 2 px or more)') in text
    assert 'of up to 20 mrad' in text


def test_a_leading_zero_before_a_decimal_digit_makes_a_double_as_for_rcl(tmp_path):
    # C strtol stops at the 9 of 09, so rcl reads the scalar as a double.
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    sector_deg: 09\n')
    assert load_params_file(str(path)).sector_deg == 9.0 == rclpy_overrides([path])['sector_deg']


def test_param_overrides_leave_the_builtin_parameters_and_text_that_is_not_yaml_to_rcl():
    params.check_param_override('use_sim_time', 'true')
    params.check_param_override('max_features', '[unclosed')


def test_float_argument_types_refuse_infinity():
    for parse in (params.positive_float, params.non_negative_float):
        for text in ('inf', 'nan'):
            with pytest.raises(argparse.ArgumentTypeError, match=f'finite number .* got {text}'):
                parse(text)


@pytest.mark.parametrize('where', ['colcon', 'pip', 'ament'])
def test_default_params_path_looks_in_the_install_prefixes(where, tmp_path, monkeypatch):
    # The module as colcon installs it: <prefix>/lib/python3.X/site-packages/ipt_nav.
    module = tmp_path / 'colcon' / 'lib' / 'python3.11' / 'site-packages' / 'ipt_nav' / 'p.py'
    monkeypatch.setattr(params, '__file__', str(module))
    monkeypatch.setattr(sys, 'prefix', str(tmp_path / 'pip'))
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join(
        [str(tmp_path / 'other'), str(tmp_path / 'ament')]))
    assert params.default_params_path() is None
    found = tmp_path / where / 'share' / 'ipt_nav' / 'config' / 'ipt_nav.yaml'
    found.parent.mkdir(parents=True)
    found.write_text('')
    assert params.default_params_path() == found


def test_an_empty_node_mapping_is_taken_as_rcl_takes_it_and_a_scalar_refused(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('ns: {}\n/**: {}\nipt_nav_node:\n  ros__parameters:\n    roi_radius_m: 2.0\n')
    assert load_params_file(str(path)).roi_radius_m == 2.0 == \
        rclpy_overrides([path])['roi_radius_m']
    for text in ('/**: 3\n', '/**:\n  ros__parameters: [1]\n', 'ns:\n  node: 3\n'):
        path.write_text(text)
        with pytest.raises(ConfigError, match="has no ros__parameters mapping"):
            load_params_file(str(path))


def test_a_signed_integer_with_a_leading_zero_is_octal_as_for_rcl(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    min_keypoints: +010\n')
    assert load_params_file(str(path)).min_keypoints == 8 == \
        rclpy_overrides([path])['min_keypoints']


def test_an_out_that_is_a_dangling_symlink_is_refused(tmp_path):
    link = tmp_path / 'out'
    link.symlink_to(tmp_path / 'missing')
    with pytest.raises(argparse.ArgumentTypeError, match='exists and is not a directory'):
        params.out_dir(str(link))
