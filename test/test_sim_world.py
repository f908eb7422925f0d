"""World YAML schema: bundled and random worlds, validation errors, round trip."""

import argparse
import copy
import dataclasses
import hashlib
import json
import re
import signal
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
import yaml

from cliutil import one_error_line
from ipt_nav import cli, params
from ipt_nav.config import ConfigError
from ipt_nav.sim import cli as sim_cli
from ipt_nav.sim import drive, world
from ipt_nav.sim.textures import make_texture

GOOD = dict(
    name='t', size_m=[5.0, 4.0],
    obstacles=[dict(type='box', pos=[1.0, 0.0], size=[0.4, 0.4, 0.5]),
               dict(type='cylinder', pos=[0.0, 1.2], radius=0.2, height=0.6)],
    flat_items=[dict(type='sheet', pos=[-1.0, 0.0])],
    robot=dict(start=[-2.0, 0.0, 0.0]))


def with_change(path, value):
    """Copy of GOOD with the key at ``path`` (a tuple of keys/indices) set or deleted."""
    data = copy.deepcopy(GOOD)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_bundled_scenarios_load():
    for name in world.SCENARIOS:
        w = world.load(name)
        assert w.name == name
        assert len(w.obstacles) >= 5
        assert any(f.kind == 'sheet' for f in w.flat_items)
    assert world.load('scenario3').ambient < world.load('scenario1').ambient
    assert world.load('scenario3').floor.reflectance > world.load('scenario1').floor.reflectance


@pytest.mark.parametrize('path, value, message', [
    (('obstacles', 1, 'radius'), -0.2, 'obstacles[1].radius'),
    (('obstacles', 0, 'type'), 'sphere', 'obstacles[0].type'),
    (('obstacles', 0, 'colour'), [1, 0, 0], 'obstacles[0].colour: unknown key'),
    (('obstacles', 0, 'size'), [0.4, 0.4], 'obstacles[0].size: expected a list of 3'),
    (('obstacles', 0, 'pos'), [2.4, 0.0], 'obstacles[0]: lies (partly) outside'),
    (('size_m',), KeyError, 'size_m: missing required key'),
    (('floor',), dict(texture='marble'), 'floor.texture'),
    (('robot', 'start'), [1.0, 0.0, 0.0], 'robot overlaps obstacles[0]'),
    (('robot', 'start'), [2.4, 0.0, 0.0], 'robot.start'),
    (('lights',), [dict(pos=[0, 0])], 'lights[0].pos'),
    (('obstacles', 0, 'seed'), -3, 'obstacles[0].seed: expected an integer >= 0'),
    (('obstacles', 1), dict(type='irregular', pos=[0.0, 1.2], radius=0.2, height=0.6, seed=-1),
     'obstacles[1].seed: expected an integer >= 0'),
    (('floor',), dict(seed=-1), 'floor.seed'),
    (('name',), 'a"b', "name: expected letters, digits"),       # broke the MuJoCo XML
    (('name',), '../up', 'name: expected letters'),              # a run's output directory
    (('name',), '', 'name: expected letters'),
    (('ambient',), 1.5, 'ambient: 1.5 is out of range [0.0, 1.0]'),
    (('floor',), dict(scale_m=0.0), 'floor.scale_m: 0.0 is out of range'),
    (('lights',), [dict(pos=[0, 0, 2], dir=[0, 0, 0])], 'lights[0].dir: must not be the zero'),
    (('obstacles', 0), {'type': 'wall', 'from': [0, 1], 'to': [0, 1]},
     'obstacles[0]: from and to are the same point'),
])
def test_bad_world_names_the_problem(path, value, message):
    with pytest.raises(world.WorldError) as err:
        world.from_dict(with_change(path, value), 'bad.yaml')
    assert message in str(err.value)
    assert str(err.value).startswith('bad.yaml: ')


def test_world_names_may_have_dots_and_dashes():
    assert world.from_dict(with_change(('name',), 'room_2.b-c')).name == 'room_2.b-c'


def test_bad_files(tmp_path, capsys):
    broken = tmp_path / 'broken.yaml'
    broken.write_text('size_m: [5, 4\n')
    with pytest.raises(world.WorldError, match='not valid YAML'):
        world.load(str(broken))
    with pytest.raises(world.WorldError, match='no such world file or bundled world'):
        world.load('scenario9')
    bad = tmp_path / 'bad.yaml'
    bad.write_text(yaml.safe_dump(with_change(('obstacles', 1, 'height'), 'tall')))
    assert cli.main(['sim', 'world', '--world', str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert 'obstacles[1].height: expected a number' in err and '\n' not in err


def test_sim_errors_are_one_error_line(tmp_path, capsys):
    broken = tmp_path / 'broken.yaml'
    broken.write_text('size_m: [5, 4\n')               # PyYAML's message spans 6 lines
    assert cli.main(['sim', 'world', '--world', str(broken)]) == 2
    assert f'{broken} is not valid YAML: while parsing a flow sequence in' \
        in one_error_line(capsys.readouterr().err, 'sim')
    bag = tmp_path / 'bag'
    bag.mkdir()
    assert cli.main(['sim', 'record', '--world', 'scenario1', '--out', str(bag)]) == 2
    assert one_error_line(capsys.readouterr().err, 'sim').endswith(
        'exists already; a bag is never overwritten')
    assert cli.main(['sim', 'batch', '--out', str(tmp_path / 'b')]) == 2
    assert one_error_line(capsys.readouterr().err, 'sim').endswith(
        'nothing to run; give --scenarios and/or --seeds')
    latin1 = tmp_path / 'latin1.yaml'
    latin1.write_bytes(b'name: caf\xe9\n')
    assert cli.main(['sim', 'world', '--world', str(latin1)]) == 2
    assert one_error_line(capsys.readouterr().err, 'sim').endswith(
        f'world file {latin1} is not UTF-8 text (byte 9)')


def _sub_commands(parser):
    return next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices


def test_sim_help_synopsis_brackets_exactly_the_optional_options():
    commands = _sub_commands(_sub_commands(cli.build_parser())['sim'])
    synopses = [line.split()[2:] for line in sim_cli.__doc__.splitlines()
                if line.startswith('    ipt_nav sim ')]
    assert [words[0] for words in synopses] == list(commands)
    for name, *words in synopses:
        actions = commands[name]._actions
        given = re.findall(r'--[\w-]+', ' '.join(words))
        unbracketed = re.findall(r'--[\w-]+', re.sub(r'\[[^]]*\]', '', ' '.join(words)))
        assert set(given) <= {o for a in actions for o in a.option_strings}, name
        assert set(unbracketed) == {o for a in actions if a.required for o in a.option_strings
                                    if o.startswith('--')}, name


@pytest.mark.parametrize('command', ['drive', 'batch'])
def test_an_out_that_is_a_file_is_an_argument_error_before_any_run(command, tmp_path, capsys):
    afile = tmp_path / 'afile'
    afile.write_text('')
    with pytest.raises(SystemExit):
        cli.main(['sim', command, '--scenarios' if command == 'batch' else '--inprocess',
                  '--out', str(afile)])
    assert f'argument --out: {afile}: exists and is not a directory' \
        in capsys.readouterr().err


class _FakeCamera:
    """Stands in for the MuJoCo renderer of ``sim world --render``: a small grey view."""

    def __init__(self, sim):
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    def render(self):
        return SimpleNamespace(bgr=np.full((6, 8, 3), 128, np.uint8))


@pytest.fixture
def fake_render(monkeypatch):
    """Render nothing; return the list that gets the configuration of each simulator."""
    from ipt_nav.sim import model, render
    configs = []
    monkeypatch.setattr(model, 'Simulator', lambda world, cfg, options: configs.append(cfg))
    monkeypatch.setattr(render, 'CameraRenderer', _FakeCamera)
    return configs


def test_world_render_uses_the_package_defaults_file(tmp_path, monkeypatch, fake_render):
    base = tmp_path / 'ipt_nav.yaml'
    base.write_text('/**:\n  ros__parameters:\n    camera_pitch_rad: 0.3\n')
    monkeypatch.setattr(params, 'default_params_path', lambda: base)
    assert cli.main(['sim', 'world', '--world', 'scenario1', '--out', str(tmp_path / 'w.yaml'),
                     '--render', str(tmp_path / 'view.png')]) == 0
    assert [cfg.camera_pitch_rad for cfg in fake_render] == [0.3]


def test_world_render_writes_the_view_or_says_why_not(tmp_path, capsys, monkeypatch,
                                                      fake_render):
    def world_render(path):
        return cli.main(['sim', 'world', '--world', 'scenario1', '--render', str(path)])

    assert world_render(tmp_path / 'view.png') == 0
    assert cv2.imread(str(tmp_path / 'view.png')).shape == (6, 8, 3)
    capsys.readouterr()
    assert world_render(tmp_path / 'new' / 'view.png') == 0     # its folder is made
    assert cv2.imread(str(tmp_path / 'new' / 'view.png')).shape == (6, 8, 3)
    capsys.readouterr()
    (tmp_path / 'afile').write_text('')
    for option, name in (('--render', 'view.png'), ('--out', 'w.yaml')):
        under_a_file = tmp_path / 'afile' / name
        assert cli.main(['sim', 'world', '--world', 'scenario1', option, str(under_a_file)]) == 2
        captured = capsys.readouterr()       # before any work: no world printed either
        assert captured.out == '' and one_error_line(captured.err, 'sim') == \
            f'ipt_nav sim: error: cannot write {under_a_file}: cannot make its folder (File ' \
            f"exists: {tmp_path / 'afile'})"
    monkeypatch.setattr(cv2, 'imwrite', lambda path, image: False)
    assert world_render(tmp_path / 'view2.png') == 2    # cv2.imwrite returns False, raises nothing
    assert one_error_line(capsys.readouterr().err, 'sim').endswith(
        f'cannot write {tmp_path / "view2.png"}')
    assert world_render(tmp_path / 'view.xyz') == 2     # OpenCV has no writer for it
    captured = capsys.readouterr()
    assert captured.out == '' and one_error_line(captured.err, 'sim') == \
        f'ipt_nav sim: error: cannot write {tmp_path}/view.xyz: unknown image type, ' \
        '.png or .jpg expected'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['afile', 'new', 'view.png']


def test_random_worlds_valid_deterministic_and_round_trip(tmp_path):
    for seed in range(20):
        w = world.random_world(seed)
        assert w == world.random_world(seed)
        assert 5 <= len(w.obstacles) <= 10
        for it in w.obstacles:
            assert world.polygon_distance(it.footprint(), w.start[:2]) > 1.0
    assert world.random_world(1) != world.random_world(2)
    path = tmp_path / 'w.yaml'
    world.save(world.random_world(7), str(path))
    assert world.load(str(path)) == world.random_world(7)
    assert cli.main(['sim', 'world', '--seed', '7', '--out', str(tmp_path / 'c.yaml')]) == 0
    assert world.load(str(tmp_path / 'c.yaml')) == world.random_world(7)


def test_random_worlds_of_a_thousand_seeds_validate():
    # Seeds 130 and 662 had an obstacle just beyond the room size as saved (rounded);
    # in 31236 an irregular obstacle's hull reaches beyond the floor (it is drawn again).
    sizes = {tuple(world.random_world(seed).size_m) for seed in [*range(1000), 31236]}
    assert all(round(v, 2) == v for size in sizes for v in size)
    # Worlds that were valid before stay as they were: those of the README's batch table.
    digest = hashlib.sha1(repr([world.random_world(seed) for seed in range(20)]).encode())
    assert digest.hexdigest() == 'e29bc9ac7ad90c6ac8c25a5ba65067bbea781780'


def test_footprints():
    w = world.from_dict(GOOD)
    box = w.obstacles[0].footprint()
    assert np.allclose(box.min(axis=0), [0.8, -0.2]) and np.allclose(box.max(axis=0), [1.2, 0.2])
    assert world.polygon_distance(box, (1.0, 0.0)) == 0.0
    assert world.polygon_distance(box, (2.0, 0.0)) == pytest.approx(0.8)
    assert len(w.wall_items()) == 4
    assert not world.from_dict(dict(GOOD, walls=False)).wall_items()


def test_outline_samples_every_footprint_boundary_densely():
    w = world.from_dict(dict(GOOD, walls=False))
    points = world.outline(w, spacing_m=0.01)
    polygons = [it.footprint() for it in w.obstacles]
    # Every point lies on a boundary, and every boundary point has one within 5 mm.
    on = np.array([min(abs(cv2.pointPolygonTest(p.astype(np.float32), tuple(map(float, q)),
                                                True)) for p in polygons) for q in points])
    assert on.max() < 1e-4
    box = polygons[0]
    edge = box[0] + np.linspace(0, 1, 101)[:, None] * (box[1] - box[0])
    gap = np.sqrt(((edge[:, None] - points[None]) ** 2).sum(axis=2)).min(axis=1)
    assert gap.max() <= 0.005 + 1e-9
    perimeter = sum(np.hypot(*(np.roll(p, -1, axis=0) - p).T).sum() for p in polygons)
    assert perimeter / 0.01 <= len(points) <= perimeter / 0.01 + sum(map(len, polygons))
    assert len(world.outline(dataclasses.replace(w, obstacles=()))) == 0
    assert len(world.outline(world.from_dict(GOOD))) > len(points)     # the room's walls too


def test_an_irregular_obstacle_meets_the_floor_at_its_floor_ring():
    # Its collision hull takes the raised vertices too, which may overhang the ring.
    overhangs = 0
    for seed in range(20):
        for it in world.random_world(seed).obstacles:
            if it.kind != 'irregular':
                continue
            ring = world.irregular_vertices(it)[:9]
            assert np.all(ring[:, 2] == 0)
            foot = world.floor_polygon(it)
            assert len(foot) >= 3 and all(
                min(np.hypot(*(ring[:, :2] - p).T)) < 1e-12 for p in foot)
            hull = it.footprint().astype(np.float32)
            assert all(cv2.pointPolygonTest(hull, tuple(map(float, p)), True) >= -1e-6
                       for p in foot)
            overhangs += not np.array_equal(np.sort(foot, axis=0), np.sort(it.footprint(), axis=0))
    assert overhangs > 0


def test_world_yaml_text_round_trip_and_errors():
    w = world.load('scenario2')
    assert world.from_yaml(world.to_yaml(w)) == w
    with pytest.raises(world.WorldError, match='^bag x is not valid YAML'):
        world.from_yaml('size_m: [5, 4\n', 'bag x')
    with pytest.raises(world.WorldError, match='^bag x: size_m'):
        world.from_yaml('name: a\n', 'bag x')


def test_irregular_footprint_is_the_convex_hull_of_all_vertices():
    it = world.Item('irregular', pos=(0.0, 0.0), radius=0.3, height=0.5, seed=45)
    fp = it.footprint()
    assert all(world.polygon_distance(fp, v) == 0.0 for v in world.irregular_vertices(it)[:, :2])
    edges = np.roll(fp, -1, axis=0) - fp
    turns = edges[:, 0] * np.roll(edges[:, 1], -1) - edges[:, 1] * np.roll(edges[:, 0], -1)
    assert np.all(turns > 0) or np.all(turns < 0)                   # convex
    # 0.37 m from the floor ring, but the hull (MuJoCo's collision shape) reaches closer.
    data = dict(name='t', size_m=[5.0, 4.0], walls=False,
                obstacles=[dict(type='irregular', pos=[0.0, 0.0], radius=0.3, height=0.5,
                                seed=45)], robot=dict(start=[0.2, 0.2, 0.0]))
    with pytest.raises(world.WorldError, match=r'robot overlaps obstacles\[0\] \(irregular\)'):
        world.from_dict(data)


def test_textures_seeded():
    for kind in world.TEXTURES:
        a = make_texture(kind, (0.5, 0.5, 0.5), 3, 64)
        assert a.shape == (64, 64, 3) and a.dtype == np.uint8
        assert np.array_equal(a, make_texture(kind, (0.5, 0.5, 0.5), 3, 64))
        if kind != 'plain':
            assert a.std() > 5
            assert not np.array_equal(a, make_texture(kind, (0.5, 0.5, 0.5), 4, 64))


def test_sim_commands_stack_params_files(tmp_path):
    from test_config import stacked_params
    stacked, alone = stacked_params(tmp_path)

    def setup(argv):
        args = cli.build_parser().parse_args(argv)
        vars(args).setdefault('world', None)        # batch has none
        return sim_cli._setup(args)[1]

    for command in (['drive'], ['record', '--out', 'b'], ['batch']):
        cfg = setup(['sim'] + command + stacked)
        assert (cfg.refine_low_mm, cfg.refine_high_mm) == (90.0, 120.0)
        with pytest.raises(ConfigError, match='refine_low_mm must not exceed'):
            setup(['sim'] + command + alone)
    # Over config/ipt_nav.yaml, as replay, eval and bench; the DDS node gets the same files.
    base = tmp_path / 'ipt_nav.yaml'
    base.write_text('/**:\n  ros__parameters:\n    camera_height_m: 0.5\n'
                    '    refine_high_mm: 110.0\n')
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(params, 'default_params_path', lambda: base)
        for command in (['drive'], ['record', '--out', 'b'], ['batch']):
            cfg = setup(['sim'] + command + stacked)
            assert (cfg.camera_height_m, cfg.refine_low_mm, cfg.refine_high_mm) == \
                (0.5, 90.0, 120.0)
            assert setup(['sim'] + command + alone).refine_high_mm == 110.0
            args = cli.build_parser().parse_args(['sim'] + command + stacked)
            vars(args).setdefault('world', None)
            assert sim_cli._setup(args)[-1] == [str(base), stacked[1], stacked[3]]
    # The DDS loop hands every file to the node, in order.
    from ipt_nav.sim.ros_loop import node_command
    node_args = node_command(stacked[1::2])
    assert node_args[-6:] == ['--params-file', stacked[1], '--params-file', stacked[3], '-p',
                              'use_sim_time:=true']


def test_jittered_worlds_move_obstacles_a_little_and_repeatably():
    base = world.random_world(3)
    copies = [world.jittered(base, 0.002, seed) for seed in (5, 5, 6)]
    assert copies[0] == copies[1] != copies[2] and copies[0].name == 'random3_j5'
    moved = False
    for a, b in zip(base.obstacles, copies[0].obstacles):
        shift = np.subtract(b.pos, a.pos) if a.kind != 'wall' else np.zeros(2)
        assert np.all(np.abs(shift) <= 0.002 + 1e-12)
        moved |= bool(np.any(shift != 0))
        assert (a.kind, a.surface) == (b.kind, b.surface)
    assert moved and copies[0].flat_items == base.flat_items
    good = world.from_dict(GOOD)                        # a box and a column: both move
    assert all(a.pos != b.pos for a, b in zip(good.obstacles,
                                              world.jittered(good, 0.002, 5).obstacles))


def test_batch_runs_jittered_copies_of_each_world(tmp_path):
    out = tmp_path / 'batch'
    assert cli.main(['sim', 'batch', '--seeds', '0', '--jitter-seeds', '1-2', '--duration',
                     '0.5', '--render-factor', '1', '--quiet', '--out', str(out)]) == 0
    rows = (out / 'runs.csv').read_text().splitlines()[1:]
    assert [r.split(',')[0] for r in rows] == ['random0_j1', 'random0_j2']


def test_ctrl_c_in_a_batch_keeps_the_table_of_the_runs_before(tmp_path, monkeypatch, capsys):
    real = drive.drive_inprocess

    def second_interrupted(w, *args, **kwargs):
        if w.name == 'random1':
            raise KeyboardInterrupt
        return real(w, *args, **kwargs)
    monkeypatch.setattr(drive, 'drive_inprocess', second_interrupted)
    out = tmp_path / 'batch'
    assert cli.main(['sim', 'batch', '--seeds', '0-2', '--duration', '0.5', '--render-factor',
                     '1', '--quiet', '--out', str(out)]) == 130
    assert capsys.readouterr().err.strip().endswith('ipt_nav sim: interrupted')
    rows = (out / 'runs.csv').read_text().splitlines()[1:]
    assert [r.split(',')[0] for r in rows] == ['random0']
    total = json.loads((out / 'summary.json').read_text())['total']
    assert total['interrupted'] and total['runs'] == 1
    assert 'interrupted' in (out / 'table.md').read_text()


@pytest.mark.parametrize('command', [[], ['world'], ['record'], ['drive'], ['batch']])
def test_sim_help_is_plain_text(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(['sim', *command, '--help'])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert not re.search(r'``|:[a-z]+:`|::', out), out
    if not command:
        assert 'ipt_nav sim: world files,' in out and '\nSub-commands:\n' in out
        assert 'W is a bundled world name' in out and 'without it --seed (default 0)' in out
    assert sim_cli._plain('``a``: :func:`b.load` of :class:`~c.World`::\n') == \
        'a: b.load of c.World:\n'


@pytest.mark.parametrize('text, seeds, error', [
    ('3', range(3, 4), None), ('2-5', range(2, 6), None),
    ('3-', None, 'is not N or A-B'), ('-3', None, 'is not N or A-B'),
    ('5-2', None, 'is an empty range')])
def test_seed_ranges(text, seeds, error, capsys):
    if error is None:
        assert cli.build_parser().parse_args(['sim', 'batch', '--seeds', text]).seeds == seeds
        return
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(['sim', 'batch', f'--seeds={text}'])
    assert error in capsys.readouterr().err


@pytest.mark.parametrize('value', ['inf', 'nan', '0', '-1'])
def test_sim_numbers_must_be_finite_and_positive(value, capsys):
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(['sim', 'batch', '--seeds', '0', '--jitter-seeds', '1',
                                       '--jitter-mm', value])
    assert 'expected a finite number > 0' in capsys.readouterr().err


@pytest.mark.parametrize('command', ['world', 'record', 'drive', 'batch'])
def test_a_negative_seed_is_an_error_naming_the_option(command, capsys):
    with pytest.raises(SystemExit):
        cli.build_parser().parse_args(['sim', command, '--seed', '-1'])
    assert 'argument --seed: expected an integer >= 0, got -1' in capsys.readouterr().err


@pytest.mark.parametrize('command', ['record', 'drive', 'batch'])
@pytest.mark.parametrize('value, error', [
    ('-1', 'expected 0 (exclusive) to 86400 s, got -1'),
    ('0', 'expected 0 (exclusive) to 86400 s, got 0'),
    ('nan', 'expected 0 (exclusive) to 86400 s, got nan'),
    # 1e308 s overflowed the event and step counts: an OverflowError traceback.
    ('1e308', 'expected 0 (exclusive) to 86400 s, got 1e308'),
    ('86400.1', 'expected 0 (exclusive) to 86400 s, got 86400.1'),
    ('a', "invalid float value: 'a'")])
def test_a_duration_is_above_zero_and_at_most_a_day(command, value, error, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(['sim', command, '--duration', value, '--out', 'unused'])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == \
        f'ipt_nav sim {command}: error: argument --duration: {error}'
    for value in (1e-9, 86400.0):
        args = cli.build_parser().parse_args(['sim', command, '--duration', repr(value),
                                              '--out', 'u'])
        assert args.duration == value


@pytest.mark.parametrize('command', ['record', 'drive', 'batch'])
def test_an_unknown_world_or_an_out_under_a_file_is_one_error_line(command, tmp_path, capsys):
    world_args = ['--scenarios'] if command == 'batch' else ['--world', 'scenario1']
    extra = ['--inprocess'] if command == 'drive' else []
    if command != 'batch':
        assert cli.main(['sim', command, '--world', 'nowhere', *extra, '--duration', '0.1',
                         '--out', str(tmp_path / 'o'), '--quiet']) == 2
        assert one_error_line(capsys.readouterr().err, 'sim').endswith(
            'nowhere: no such world file or bundled world (bundled: scenario1, scenario2, '
            'scenario3)')
    (tmp_path / 'afile').write_text('')
    out = str(tmp_path / 'afile' / 'o')
    args = ['sim', command, *world_args, *extra, '--duration', '0.1', '--out', out, '--quiet']
    if command == 'record':             # the bag writer's own error, before any frame
        assert cli.main(args) == 2
        assert one_error_line(capsys.readouterr().err, 'sim').endswith(
            f"Not a directory: '{out}'")
    else:                               # --out is checked as an argument
        with pytest.raises(SystemExit) as exit_info:
            cli.main(args)
        assert exit_info.value.code == 2
        assert 'exists and is not a directory' in capsys.readouterr().err
    assert not (tmp_path / 'o').exists()


@pytest.mark.parametrize('option, value, error', [
    ('--rate', '0', 'expected 0.1 to 100 Hz, got 0'),
    ('--rate', '200', 'expected 0.1 to 100 Hz, got 200'),
    ('--rate', 'nan', 'expected 0.1 to 100 Hz, got nan'),
    ('--render-factor', '0', 'expected 1 to 8, got 0'),
    ('--render-factor', '9', 'expected 1 to 8, got 9'),
    ('--render-factor', '2.5', "invalid int value: '2.5'"),
    # 1e9 m/s made MuJoCo zero the wheel commands: a bag of a robot standing still, exit 0.
    ('--speed', '1e9', 'expected 0 to 5 m/s, got 1e9'),
    ('--speed', '-0.1', 'expected 0 to 5 m/s, got -0.1')])
def test_rate_render_factor_and_speed_out_of_range_are_errors_naming_the_option(
        option, value, error, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(['sim', 'record', option, value, '--out', 'unused'])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == \
        f'ipt_nav sim record: error: argument {option}: {error}'
    for edge in ('0.1', '100'):
        assert cli.build_parser().parse_args(['sim', 'drive', '--rate', edge]).rate == float(edge)
    for edge in ('0', '5'):
        assert cli.build_parser().parse_args(
            ['sim', 'record', '--speed', edge, '--out', 'x']).speed == float(edge)


@pytest.mark.parametrize('argv, error', [
    # 1e308 gave numpy warnings, 'math domain error' and a bag without metadata.yaml.
    (['drive', '--odom-noise', 'inf'], 'argument --odom-noise: expected 0 to 1, got inf'),
    (['drive', '--odom-noise', '1.5'], 'argument --odom-noise: expected 0 to 1, got 1.5'),
    (['drive', '--odom-noise', '-0.1'], 'argument --odom-noise: expected 0 to 1, got -0.1'),
    # All the worlds are built before the first run: this range hung.
    (['batch', '--seeds', '0-99999999999999999999'],
     "argument --seeds: '0-99999999999999999999' holds 100000000000000000000 seeds, more "
     'than 10000'),
    (['batch', '--jitter-seeds', '1-10001'],
     "argument --jitter-seeds: '1-10001' holds 10001 seeds, more than 10000")])
def test_odometry_noise_and_seed_ranges_are_bounded(argv, error, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.build_parser().parse_args(['sim', *argv])
    assert exit_info.value.code == 2
    assert capsys.readouterr().err.strip().splitlines()[-1] == \
        f'ipt_nav sim {argv[0]}: error: {error}'
    parse = cli.build_parser().parse_args
    assert [parse(['sim', 'drive', '--odom-noise', v]).odom_noise for v in ('0', '1')] == [0, 1]
    assert len(parse(['sim', 'batch', '--seeds', '1-10000']).seeds) == 10000


def test_sigterm_stops_a_sim_command_but_an_ignored_sighup_stays_ignored():
    seen = {}

    def command(args):
        seen.update(hup=signal.getsignal(signal.SIGHUP), term=signal.getsignal(signal.SIGTERM))
        signal.raise_signal(signal.SIGTERM)
        return 0

    before = signal.signal(signal.SIGHUP, signal.SIG_IGN)          # as under nohup
    try:
        assert sim_cli._run(command, None) == 128 + signal.SIGTERM    # as Ctrl-C: interrupted
        assert seen['hup'] is signal.SIG_IGN and callable(seen['term'])
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL      # put back
    finally:
        signal.signal(signal.SIGHUP, before)


def test_footprints_of_a_turned_box_a_wall_and_a_column_in_closed_form():
    c, s = np.cos(np.radians(30.0)), np.sin(np.radians(30.0))
    box = world.Item('box', pos=(1.0, -0.5), size=(0.4, 0.2, 0.3), yaw_rad=np.radians(30.0))
    corners = [(1.0 + c * dx - s * dy, -0.5 + s * dx + c * dy)
               for dx, dy in ((-0.2, -0.1), (0.2, -0.1), (0.2, 0.1), (-0.2, 0.1))]
    assert np.allclose(box.footprint(), corners, atol=1e-12)
    # A wall's ends reach half its thickness past from and to.
    wall = world.Item('wall', start=(0.0, 1.0), end=(0.0, 2.0), thickness=0.1, height=1.0)
    fp = wall.footprint()
    assert np.allclose(fp.min(axis=0), (-0.05, 0.95)) and np.allclose(fp.max(axis=0), (0.05, 2.05))
    column = world.Item('cylinder', pos=(0.5, 0.25), radius=0.3, height=0.5)
    assert np.allclose(np.hypot(*(column.footprint() - (0.5, 0.25)).T), 0.3)
    # The perimeter walls stand just outside the floor, their inner faces on its edges.
    walls = world.from_dict(GOOD).wall_items()
    inner = np.concatenate([w.footprint() for w in walls])
    assert np.allclose(np.abs(inner).max(axis=0), (2.6, 2.1))
    assert all(world.polygon_distance(w.footprint(), (0.0, 0.0)) == pytest.approx(d)
               for w, d in zip(walls, (2.0, 2.5, 2.0, 2.5)))


def test_an_irregular_obstacle_turns_its_floor_ring_by_its_yaw():
    straight = world.Item('irregular', pos=(0.5, -0.5), radius=0.3, height=0.5, seed=4)
    turned = dataclasses.replace(straight, yaw_rad=0.7)
    c, s = np.cos(0.7), np.sin(0.7)
    ring = world.irregular_vertices(straight)[:9, :2] - (0.5, -0.5)
    assert np.allclose(world.irregular_vertices(turned)[:9, :2] - (0.5, -0.5),
                       ring @ np.array([[c, s], [-s, c]]), atol=1e-12)


def test_a_point_inside_a_clockwise_polygon_is_at_distance_zero():
    square = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    for poly in (square, square[::-1]):
        assert world.polygon_distance(poly, (0.5, 0.5)) == 0.0
        assert world.polygon_distance(poly, (1.5, 0.5)) == pytest.approx(0.5)


def test_a_start_near_the_side_walls_is_refused():
    for start in ([0.0, 1.8, 0.0], [0.0, -1.8, 90.0]):
        with pytest.raises(world.WorldError, match='robot.start: .* closer than 0.3 m'):
            world.from_dict(with_change(('robot', 'start'), start))


def test_the_outline_of_an_overhanging_irregular_obstacle_is_its_floor_ring():
    for seed in range(50):
        item = world.Item('irregular', pos=(0.0, 1.0), radius=0.3, height=0.5, seed=seed)
        ring = world.floor_polygon(item)
        if len(ring) != len(item.footprint()) or not np.allclose(ring, item.footprint()):
            break
    data = dict(GOOD, walls=False, obstacles=[dict(type='irregular', pos=[0.0, 1.0],
                                                   radius=0.3, height=0.5, seed=seed)])
    points = world.outline(world.from_dict(data))
    dist = [abs(cv2.pointPolygonTest(ring.astype(np.float32), tuple(map(float, p)), True))
            for p in points]
    assert max(dist) < 1e-4
