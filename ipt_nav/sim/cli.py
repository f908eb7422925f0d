"""``ipt_nav sim``: world files, labelled recordings and closed-loop runs.

Sub-commands::

    ipt_nav sim world  [--world W] [--seed N] [--out YAML] [--render PNG]
    ipt_nav sim record [--world W] [--seed N] [--path scripted|wander] --out BAG
    ipt_nav sim drive  [--world W] [--seed N] [--duration S] [--inprocess] [--out DIR]
    ipt_nav sim batch  [--scenarios] [--seeds A-B] [--duration S] [--out DIR]

``W`` is a bundled world name (scenario1, scenario2, scenario3) or a YAML
file; without it ``--seed`` (default 0) generates a random world from that seed.
"""

import argparse
import json
import re
import signal
import sys
import threading
from pathlib import Path
from typing import List

from ipt_nav import draw
from ipt_nav.config import SCHEMA, ConfigError
from ipt_nav.dmap import MAX_SIDE_PX
from ipt_nav.params import (add_params_argument, in_range, load_config, natural_int, out_dir,
                            positive_float)
from ipt_nav.progress import ProgressLine, print_error
from ipt_nav.sim import (CAMERA_RATE_RANGE_HZ, MIN_SIDE_PX, RENDER_FACTOR_RANGE, RenderError,
                         world as worlds)

PROG = 'ipt_nav sim'


def _add_world_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--world', metavar='W',
                        help='bundled world name (' + ', '.join(worlds.SCENARIOS)
                        + ') or a world YAML file; default: a random world from --seed')
    parser.add_argument('--seed', type=natural_int, default=0, metavar='N',
                        help='random world (without --world) and noise seed (default 0)')


_side_px = in_range(int, (MIN_SIDE_PX, MAX_SIDE_PX), ' px')   # a side of --size
# Longest --duration [s]: a simulated day (a recording lists its 25 event times a second
# up front; longer values overflowed the step and event counts).
MAX_DURATION_S = 86400.0
_duration_s = in_range(float, (0.0, MAX_DURATION_S), ' s', open_low=True)     # --duration
# The forward speed of a recording [m/s]: the range of the node's.
SPEED_RANGE_M_S = tuple(SCHEMA['linear_speed_m_s'].metadata[k] for k in ('low', 'high'))
# The std of each wheel increment's relative error [-] (1e308 overflowed the odometry).
ODOM_NOISE_RANGE = (0.0, 1.0)
MAX_SEEDS = 10000           # worlds of one --seeds or --jitter-seeds range


def _add_sim_args(parser: argparse.ArgumentParser, rate_hz: float) -> None:
    add_params_argument(parser, ' of config/ipt_nav.yaml (camera mount and lens, pipeline)')
    parser.add_argument('--rate', type=in_range(float, CAMERA_RATE_RANGE_HZ, ' Hz'),
                        default=rate_hz, metavar='HZ',
                        help=f'camera rate (default {rate_hz:g} Hz)')
    parser.add_argument('--render-factor', type=in_range(int, RENDER_FACTOR_RANGE), default=4,
                        metavar='K',
                        help='render colour K times larger and area-downsample (default 4: '
                        'the paper 1024x768 sensor; 1 is fastest)')
    parser.add_argument('--size', type=_side_px, nargs=2, default=(256, 192),
                        metavar=('W', 'H'), help=f'delivered image size, each side {MIN_SIDE_PX} '
                        f'to {MAX_SIDE_PX} px (default 256 192)')
    parser.add_argument('--no-shadows', action='store_true', help='do not render shadows')
    parser.add_argument('--odom-noise', type=in_range(float, ODOM_NOISE_RANGE), default=0.02,
                        metavar='FRAC', help='std of the relative error of each wheel '
                        f'increment, {ODOM_NOISE_RANGE[0]:g} to {ODOM_NOISE_RANGE[1]:g} '
                        '(default 0.02)')


def _world(args) -> worlds.World:
    if args.world:
        return worlds.load(args.world)
    return worlds.random_world(args.seed)


def _setup(args):
    """Return the world, the configuration, the simulator options and the params files read.

    The configuration is config/ipt_nav.yaml overlaid with each ``--params``
    file, as replay, eval and bench take it (:func:`ipt_nav.params.load_config`).
    """
    from ipt_nav.sim.model import SimOptions
    cfg, files = load_config(args.params)
    options = SimOptions(width_px=args.size[0], height_px=args.size[1],
                         render_factor=args.render_factor, camera_rate_hz=args.rate,
                         shadows=not args.no_shadows, odom_noise_frac=args.odom_noise,
                         seed=args.seed)
    return _world(args), cfg, options, files


def _run(func, args) -> int:
    """Run a sub-command; SIGTERM and SIGHUP stop it as Ctrl-C does (outputs so far)."""
    got: List[int] = []

    def interrupt(signum, _frame):
        got.append(signum)
        raise KeyboardInterrupt

    # Only over the default action: a signal ignored by the caller (nohup) stays ignored.
    handlers = {s: signal.signal(s, interrupt) for s in (signal.SIGTERM, signal.SIGHUP)
                if signal.getsignal(s) is signal.SIG_DFL} \
        if threading.current_thread() is threading.main_thread() else {}
    try:
        return func(args)
    except BrokenPipeError:     # a reader that stopped early: ipt_nav's main ends quietly
        raise
    except (worlds.WorldError, ConfigError, ValueError, OSError, RenderError) as exc:
        print_error(PROG, exc)
        return 2
    except KeyboardInterrupt:       # a drive in progress has written its report so far
        by = f' by {signal.Signals(got[0]).name}' if got else ''
        print(f'\n{PROG}: interrupted{by}', file=sys.stderr)
        return 128 + (got[0] if got else signal.SIGINT)
    finally:
        for s, handler in handlers.items():
            signal.signal(s, handler)


def _cmd_world(args) -> int:
    if args.render:                     # a path no image can be written to, before any work
        draw.check_image_path(args.render)
    for path in filter(None, (args.out, args.render)):     # their folders, as the tools make
        try:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise OSError(f'cannot write {path}: cannot make its folder ({exc.strerror}: '
                          f'{exc.filename})') from None
    world = _world(args)
    if args.out:
        worlds.save(world, args.out)
    else:
        import yaml
        yaml.safe_dump(world.to_dict(), sys.stdout, sort_keys=False, default_flow_style=None)
    if args.render:
        from ipt_nav.sim.model import SimOptions, Simulator
        from ipt_nav.sim.render import CameraRenderer
        with CameraRenderer(Simulator(world, load_config()[0], SimOptions())) as camera:
            draw.write_image(args.render, camera.render().bgr)
    return 0


def _progress(args) -> ProgressLine:
    """Make the progress line of a run of ``args.duration`` simulated seconds."""
    return ProgressLine(args.duration, None if args.quiet else sys.stderr)


def _record_line(frames: int, t_s: float) -> str:
    return f'{frames} frames, {t_s:.1f} s'


def _cmd_record(args) -> int:
    from ipt_nav.bag import BagError
    from ipt_nav.sim.record import record
    world, cfg, options, _ = _setup(args)
    meter = _progress(args)
    try:
        summary = record(world, args.out, cfg, options, path=args.path,
                         duration_s=args.duration, speed_m_s=args.speed, seed=args.seed,
                         mono=args.mono, storage=args.storage,
                         compress=args.storage == 'mcap' and not args.no_compress,
                         progress=lambda n, t_s: meter.update(t_s, _record_line(n, t_s)))
    except BagError as exc:
        print_error(PROG, exc)
        return 2
    meter.update(summary['duration_s'], _record_line(summary['frames'], summary['duration_s']),
                 final=True)
    print(json.dumps(summary))
    return 0


def _drive_line(t_s: float, report) -> str:
    return f"{t_s:6.1f} s  {report['distance_m']:.2f} m  {report['collisions']} collisions"


def _cmd_drive(args) -> int:
    world, cfg, options, files = _setup(args)
    meter = _progress(args)

    def show(t_s, report):
        meter.update(t_s, _drive_line(t_s, report))

    if args.inprocess:
        from ipt_nav.sim.drive import drive_inprocess
        report = drive_inprocess(world, args.duration, cfg, options, out_dir=args.out,
                                 debug_every=args.debug_every, progress=show)
    else:
        import os
        os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        os.environ.setdefault('ROS_DOMAIN_ID', str(60 + os.getpid() % 40))
        try:
            from ipt_nav.sim.ros_loop import drive_dds
        except ImportError as exc:
            print_error(PROG, f'the DDS loop needs rclpy and ipt_nav.node ({exc}); '
                        'use --inprocess')
            return 2
        try:
            report = drive_dds(world, args.duration, cfg, options, out_dir=args.out,
                               params_files=files, real_time_factor=args.rtf,
                               debug_every=args.debug_every, progress=show)
        except RuntimeError as exc:
            print_error(PROG, f'{exc} (see {args.out}/node.log)', lead='\n')
            return 1
    meter.update(report['duration_s'], _drive_line(report['duration_s'], report), final=True)
    print(json.dumps(report))
    return 0


def _seed_range(text: str) -> range:
    try:
        lo, dash, hi = text.partition('-')
        seeds = range(int(lo), int(hi if dash else lo) + 1)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not N or A-B') from None
    if not seeds:
        raise argparse.ArgumentTypeError(f'{text!r} is an empty range')
    count = seeds.stop - seeds.start    # len() overflows past sys.maxsize
    if count > MAX_SEEDS:               # every world is built before the first run
        raise argparse.ArgumentTypeError(f'{text!r} holds {count} seeds, more than {MAX_SEEDS}')
    return seeds


def _cmd_batch(args) -> int:
    from ipt_nav.sim.drive import batch
    args.world = None
    _, cfg, options, _ = _setup(args)
    runs = [worlds.load(name) for name in (worlds.SCENARIOS if args.scenarios else ())]
    runs += [worlds.random_world(seed) for seed in (args.seeds or ())]
    if args.jitter_seeds:
        runs = [worlds.jittered(w, args.jitter_mm / 1000.0, seed)
                for w in runs for seed in args.jitter_seeds]
    if not runs:
        print_error(PROG, 'nothing to run; give --scenarios and/or --seeds')
        return 2

    def show(name, report):
        if not args.quiet:
            print(f"{name}: {report['collisions']} collisions, {report['distance_m']:.2f} m, "
                  f"stopped {report['stopped_s']:.0f} s", file=sys.stderr, flush=True)

    batch(runs, args.duration, cfg, options, args.out, progress=show)
    with open(f'{args.out}/table.md', encoding='utf-8') as stream:
        print(stream.read())
    return 0


def _plain(text: str) -> str:
    """Return reST ``text`` as plain text: no literal or role markup, ``::`` as a colon."""
    text = re.sub(r':[a-z]+:`~?([^`]*)`', r'\1', text).replace('``', '')
    return re.sub(r'::$', ':', text, flags=re.MULTILINE)


def add_parser(subparsers) -> None:
    """Register ``ipt_nav sim`` and its sub-commands."""
    sim = subparsers.add_parser('sim', help='simulated Pioneer worlds (MuJoCo)',
                                description=_plain(__doc__),
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = sim.add_subparsers(dest='sim_command', required=True)

    p = sub.add_parser('world', help='validate, print or generate a world file')
    _add_world_args(p)
    p.add_argument('--out', metavar='YAML', help='write the world here instead of stdout')
    p.add_argument('--render', metavar='PNG', help='also render the view from the start pose')
    p.set_defaults(func=lambda a: _run(_cmd_world, a))

    p = sub.add_parser('record', help='record a labelled rosbag2 bag')
    _add_world_args(p)
    _add_sim_args(p, 5.0)
    p.add_argument('--path', choices=('scripted', 'wander'), default='wander',
                   help='scripted: fixed sinusoidal path; wander: ground-truth obstacle '
                   'avoidance (default)')
    p.add_argument('--duration', type=_duration_s, default=20.0, metavar='S',
                   help='simulated time (default 20 s)')
    p.add_argument('--speed', type=in_range(float, SPEED_RANGE_M_S, ' m/s'), default=0.15,
                   metavar='M_S', help='forward speed, {:g} to {:g} m/s as the node\'s '
                   'linear_speed_m_s (default 0.15 m/s)'.format(*SPEED_RANGE_M_S))
    p.add_argument('--mono', action='store_true', help='record mono8 instead of bgr8 images')
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    p.add_argument('--no-compress', action='store_true', help='no zstd compression (mcap)')
    p.add_argument('--out', required=True, metavar='BAG', help='bag directory to create')
    p.add_argument('--quiet', action='store_true', help='no progress output')
    p.set_defaults(func=lambda a: _run(_cmd_record, a))

    p = sub.add_parser('drive', help='closed-loop navigation run with the pipeline')
    _add_world_args(p)
    _add_sim_args(p, 4.0)
    p.add_argument('--duration', type=_duration_s, default=180.0, metavar='S',
                   help='simulated time (default 180 s)')
    p.add_argument('--inprocess', action='store_true',
                   help='run the pipeline in this process (no DDS, faster than real time)')
    p.add_argument('--rtf', type=positive_float, default=1.0, metavar='X',
                   help='DDS mode: simulated seconds per wall-clock second (default 1)')
    p.add_argument('--out', metavar='DIR', type=out_dir, default='out/sim_drive',
                   help='report.json, trajectory.png, frames.png (default out/sim_drive)')
    p.add_argument('--debug-every', type=natural_int, default=10, metavar='K',
                   help='keep the debug image of every K-th processed pair (default 10, '
                   '0: none)')
    p.add_argument('--quiet', action='store_true', help='no progress output')
    p.set_defaults(func=lambda a: _run(_cmd_drive, a))

    p = sub.add_parser('batch', help='in-process closed-loop runs in many worlds, one table')
    p.add_argument('--scenarios', action='store_true', help='the three bundled scenarios')
    p.add_argument('--seeds', type=_seed_range, metavar='A-B',
                   help='random worlds from these seeds, e.g. 0-19')
    p.add_argument('--seed', type=natural_int, default=0, metavar='N',
                   help='odometry noise seed')
    p.add_argument('--jitter-seeds', type=_seed_range, metavar='A-B',
                   help='instead of each world, copies with the obstacles moved by up to '
                   '--jitter-mm, one per seed (outcomes diverge on small changes)')
    p.add_argument('--jitter-mm', type=positive_float, default=2.0, metavar='MM',
                   help='largest shift of --jitter-seeds in x and y (default 2 mm)')
    _add_sim_args(p, 4.0)
    p.add_argument('--duration', type=_duration_s, default=180.0, metavar='S',
                   help='simulated time per run (default 180 s)')
    p.add_argument('--out', metavar='DIR', type=out_dir, default='out/sim_batch',
                   help='per-run outputs, runs.csv, table.md, summary.json')
    p.add_argument('--quiet', action='store_true', help='no progress output')
    p.set_defaults(func=lambda a: _run(_cmd_batch, a))
