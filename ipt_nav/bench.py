"""``ipt_nav bench``: per-stage cost of the pipeline, its memory and its scaling.

Frames come from the bags given (:func:`ipt_nav.replay.bag_frames`, at their
recorded size) or, without bags, from :mod:`ipt_nav.synth`: a room with boxes,
a column and a sheet of paper seen while driving straight ahead, one pair per
frame (step ``1.03 * min_baseline_m``), rendered at ``--size`` before any timing
with the paper's field of view (``downsample_factor = 4 * 256 / width``).

Figures (all times [ms] per frame that closed a pair, unless stated):

- ``stages``: median and 90th percentile of each pipeline stage from
  ``FrameResult.timings_ms`` (conversion, features, matching = matching and
  RANSAC or KLT tracking, classification, edges = edges and contours,
  occupancy = occupancy and steering), plus ``message_decode`` (sensor_msgs
  Image fields -> numpy, done by the node before the pipeline) and ``total``
  (wall time of ``Pipeline.process``);
- ``fps``: 1000 / median total;
- ``detection_alone_ms``: median of :meth:`FeatureExtractor.detect` alone, as
  the pipeline runs it (the features stage); ``ratio_to_detection``: median
  total / that (one denominator with ``overhead_fraction``: a separate pass of
  the detector drifted from the pipeline's by up to a half);
  ``but_detection``: median and 90th percentile of total - features per
  frame [ms]; ``overhead_fraction``: its median / median features, i.e.
  everything but detection relative to detection;
- ``peak_memory``: ``tracemalloc_mib`` (Python and numpy allocations during a
  separate untimed pass) and ``max_rss_mib`` (process high-water mark);
- ``scaling``: the same per ``max_features`` value (``--features``) and, with
  ``--sizes``, per synthetic frame size too: ``rows`` of size, megapixels, mean
  matched features and median per stage, and ``fit`` per stage: the
  least-squares fit of the medians against the matches (and, with several
  sizes, the megapixels at once): ``ms_per_100_features``, ``ms_per_megapixel``
  (None with one size), ``intercept_ms`` and ``r2``, the fraction of variance
  it explains. A stage whose cost follows the features and not the pixels has
  a ``ms_per_megapixel`` near 0.

``--json`` prints one JSON object with these keys (plus ``detector``,
``size``, ``frames``, ``pairs``, ``mean_matches``, the mean matched features
per pair, and ``source``).
"""

import json
import math
import resource
import statistics
import time
import tracemalloc
from dataclasses import replace
from types import SimpleNamespace
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from ipt_nav import metrics, synth
from ipt_nav.bag import BagError, BagReader
from ipt_nav.camera import CameraSpec, camera_model
from ipt_nav.config import DETECTORS, SCHEMA, Config, ConfigError
from ipt_nav.dmap import MAX_SIDE_PX, SIZES, parse_size
from ipt_nav.messages import array_to_image_fields, image_to_array
from ipt_nav.params import add_params_argument, in_range, load_config
from ipt_nav.pipeline import Frame, Pipeline
from ipt_nav.progress import print_error
from ipt_nav.replay import FrameStats, Topics, bag_frames, no_frame_reason

STAGES = ('message_decode', 'conversion', 'features', 'matching', 'classification', 'edges',
          'occupancy', 'total')
SCALED_STAGES = ('features', 'matching', 'classification', 'edges', 'occupancy', 'total')
BENCH_SCENE = synth.Scene(
    boxes=(synth.Box(1.3, 0.25, 0.0, 0.3, 0.3, 0.4, texture_seed=3),
           synth.Box(1.9, -0.5, 0.3, 0.4, 0.3, 0.6, texture_seed=5))
    + synth.room_walls(-1.0, 3.5, -1.5, 1.5),
    cylinders=(synth.Cylinder(1.6, 0.6, 0.12, 0.8, texture_seed=2),),
    flat_items=(synth.FlatItem(0.8, -0.3, 0.2, 0.3, 0.21),), floor_seed=1)

FrameList = List[Tuple[Frame, CameraSpec]]
FRAMES_RANGE = (2, 100000)      # --frames per bag or synthetic run (more sat silent for ever)
FULL_WIDTH_PX = 4.0 * 256.0     # the paper's sensor width: downsample_factor = this / width


def synthetic_frames(cfg: Config, width: int, height: int, n_frames: int) -> FrameList:
    """Render ``n_frames`` of :data:`BENCH_SCENE` at ``width`` x ``height`` (see module doc)."""
    camera = camera_model(cfg, width, height)
    step = 1.03 * max(cfg.min_baseline_m, 1e-3)
    frames = []
    for i in range(n_frames):
        pose = (step * i, 0.0, 0.0)
        gray = synth.render(camera, pose, BENCH_SCENE, supersample=1).gray
        frames.append((Frame(gray, (i + 1) * 500_000_000, pose), camera.intrinsics))
    return frames


def read_bag_frames(bags: Sequence[str], cfg: Config, max_frames: int) -> FrameList:
    """Decode the frames of ``bags`` (at most ``max_frames`` per bag) and hold them in memory.

    Each bag's odometry epochs follow the previous bag's: another bag is another
    odometry history, so the pipeline starts afresh there even where time goes back.

    Raises:
        BagError: a bag cannot be read (:func:`ipt_nav.replay.bag_frames`).
        ValueError: no bag gave a frame (the message says why, per bag:
            :func:`ipt_nav.replay.no_frame_reason`).
    """
    frames: FrameList = []
    reasons = []
    for bag in bags:
        first_epoch = frames[-1][0].odometry_epoch + 1 if frames else 0
        stats = FrameStats()
        with BagReader(bag) as reader:
            frames += [(replace(frame, odometry_epoch=first_epoch + frame.odometry_epoch),
                        intrinsics) for frame, intrinsics in
                       bag_frames(reader, Topics(), cfg, stats, max_frames)]
        if not stats.frames_yielded:
            reasons.append(f'{bag}: {no_frame_reason(stats, Topics(), cfg)}')
    if not frames:
        raise ValueError('no frame to time: ' + '; '.join(reasons))
    return frames


def _image_message(image: np.ndarray) -> SimpleNamespace:
    """Wrap an (H, W) mono or (H, W, 3) BGR uint8 frame in an Image-like message."""
    fields = array_to_image_fields(image, 'bgr8' if image.ndim == 3 else 'mono8')
    return SimpleNamespace(height=fields.height, width=fields.width, encoding=fields.encoding,
                           is_bigendian=0, step=fields.step, data=fields.data)


def _run(cfg: Config, frames: FrameList, skipped: Optional[Dict[str, Tuple[int, str]]] = None
         ) -> Tuple[Dict[str, List[float]], List[int]]:
    """Time one pass; return per-stage lists over processed frames and their matches.

    Turning in place after a stop is disabled so that every frame of the
    scripted path closes a pair. ``skipped``, if given, gets per status of the
    frames that closed no pair their count and the last one's reason.
    """
    pipe = Pipeline(cfg.replace(blocked_turn_rad_s=0.0))
    times: Dict[str, List[float]] = {s: [] for s in STAGES}
    matches: List[int] = []
    for frame, intrinsics in frames:
        msg = _image_message(frame.image)
        t0 = time.perf_counter()
        image_to_array(msg)
        decode_ms = 1000.0 * (time.perf_counter() - t0)
        pipe.set_intrinsics(intrinsics)
        t0 = time.perf_counter()
        res = pipe.process(frame)
        total_ms = 1000.0 * (time.perf_counter() - t0)
        if not res.processed:
            if skipped is not None:
                skipped[res.status] = (skipped.get(res.status, (0, ''))[0] + 1, res.reason)
            continue
        times['message_decode'].append(decode_ms)
        times['total'].append(total_ms)
        for stage in STAGES[1:-1]:
            times[stage].append(res.timings_ms.get(stage, 0.0))
        matches.append(res.n_matches)
    return times, matches


def peak_memory(cfg: Config, frames: FrameList) -> Dict[str, float]:
    """Peak traced allocation of one untimed pass and the process max RSS [MiB]."""
    tracemalloc.start()
    try:
        _run(cfg, frames)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    rss_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {'tracemalloc_mib': peak / 2**20, 'max_rss_mib': rss_kib / 1024.0}


def linear_fit(rows: Sequence[Dict], stage: str) -> Optional[Dict]:
    """Least-squares fit of each stage's median time to the matches and the megapixels.

    ``median_ms[stage] = intercept + a * matches / 100 + b * megapixels`` over ``rows``
    (:func:`scaling`'s); the pixel term only where they differ.

    Returns:
        ``{ms_per_100_features, ms_per_megapixel (None without it), intercept_ms, r2}``,
        or None when the rows cannot determine it (fewer rows than terms, or
        matches or pixels that do not vary independently).
    """
    y = np.array([r['median_ms'][stage] or 0.0 for r in rows])
    matches = np.array([r['mean_matches'] for r in rows]) / 100.0
    mpx = np.array([r['megapixels'] for r in rows])
    pixels = np.ptp(mpx) > 0 if len(rows) else False
    a = np.column_stack([np.ones(len(rows)), matches] + ([mpx] if pixels else []))
    if len(rows) < a.shape[1] or np.linalg.matrix_rank(a) < a.shape[1]:
        return None
    coef = np.linalg.lstsq(a, y, rcond=None)[0]
    resid = y - a @ coef
    r2 = 1.0 - float(resid @ resid) / max(float(((y - y.mean()) ** 2).sum()), 1e-12)
    return {'ms_per_100_features': float(coef[1]),
            'ms_per_megapixel': float(coef[2]) if pixels else None,
            'intercept_ms': float(coef[0]), 'r2': r2}


def scaling(runs: Sequence[Tuple[Config, FrameList]], counts: Sequence[int]) -> Dict:
    """Per-stage medians per ``max_features``, and per stage their :func:`linear_fit`.

    The medians are taken for each ``(cfg, frames)`` of ``runs`` (one per frame size).
    """
    rows = []
    for cfg, frames in runs:
        h, w = frames[0][0].image.shape[:2]
        for n in counts:
            times, matches = _run(cfg.replace(max_features=int(n)), frames)
            rows.append(dict(size=f'{w}x{h}', megapixels=w * h / 1e6, max_features=int(n),
                             mean_matches=statistics.fmean(matches) if matches else 0.0,
                             median_ms={s: metrics.median_p90(times[s])['median']
                                        for s in SCALED_STAGES}))
    fits = {stage: linear_fit(rows, stage) for stage in SCALED_STAGES}
    return {'rows': rows, 'fit': {k: v for k, v in fits.items() if v is not None}}


def bench(cfg: Config, frames: FrameList, feature_counts: Sequence[int] = (),
          more_sizes: Sequence[Tuple[Config, FrameList]] = ()) -> Dict:
    """All figures of the module docstring for ``frames`` under ``cfg``.

    The scaling runs over ``feature_counts`` on these frames and on each of ``more_sizes``.

    Raises:
        ValueError: no frame closed a pair (the message gives the frames' statuses).
    """
    skipped: Dict[str, Tuple[int, str]] = {}
    times, matches = _run(cfg, frames, skipped)
    if not times['total']:
        raise ValueError(f'no frame closed a pair, nothing to time: of the {len(frames)} '
                         'frames, ' + ', '.join(
                             f"{n} {status} ({'' if n == 1 else 'the last: '}{reason})"
                             for status, (n, reason) in skipped.items()))
    stages = {s: metrics.median_p90(times[s]) for s in STAGES}
    total = stages['total']['median']
    feat = stages['features']['median']
    rest = metrics.median_p90([t - f for t, f in zip(times['total'], times['features'])])
    return dict(
        detector=cfg.detector, frames=len(frames), pairs=len(times['total']),
        mean_matches=statistics.fmean(matches) if matches else 0.0, stages=stages,
        fps=1000.0 / total if total else None, detection_alone_ms=feat,
        ratio_to_detection=total / feat if total and feat else None,
        but_detection=rest,
        overhead_fraction=rest['median'] / feat if total and feat else None,
        peak_memory=peak_memory(cfg, frames),
        scaling=scaling([(cfg, frames), *more_sizes], feature_counts)
        if feature_counts else None)


def format_report(result: Dict) -> str:
    """Human-readable tables of :func:`bench`'s result."""
    lines = [f"{result['source']}: {result['detector']} {result['size']}, {result['pairs']} "
             f"pairs of {result['frames']} frames, {result['mean_matches']:.0f} matches/pair",
             f"{'stage':<16}{'median ms':>10}{'p90 ms':>10}"]
    for stage, s in result['stages'].items():
        if s['median'] is not None:
            lines.append(f"{stage:<16}{s['median']:>10.2f}{s['p90']:>10.2f}")
    fmt = (lambda v, f: '-' if v is None else format(v, f))
    mem = result['peak_memory']
    lines += [f"fps {fmt(result['fps'], '.1f')}, detection alone "
              f"{fmt(result['detection_alone_ms'], '.2f')} ms, pipeline / detection "
              f"{fmt(result['ratio_to_detection'], '.2f')}, everything but detection "
              f"{fmt(result['but_detection']['median'], '.2f')} ms = "
              f"{fmt(result['overhead_fraction'], '.1%')} of detection",
              f"peak memory: traced {mem['tracemalloc_mib']:.1f} MiB, "
              f"max RSS {mem['max_rss_mib']:.0f} MiB"]
    sc = result['scaling']
    if sc:
        lines.append(f"{'size':>10}{'max_features':>13}{'matches':>9}" +
                     ''.join(f'{s:>15}' for s in SCALED_STAGES))
        for r in sc['rows']:
            lines.append(f"{r['size']:>10}{r['max_features']:>13}{r['mean_matches']:>9.0f}"
                         + ''.join(f"{fmt(r['median_ms'][s], '.2f'):>15}"
                                   for s in SCALED_STAGES))
        for key, label, f in (('ms_per_100_features', 'ms/100 feat', '.3f'),
                              ('ms_per_megapixel', 'ms/megapixel', '.2f'), ('r2', 'r2', '.2f')):
            values = [sc['fit'].get(s, {}).get(key) for s in SCALED_STAGES]
            if any(v is not None for v in values):
                lines.append(f'{label:>32}' + ''.join(f"{fmt(v, f):>15}" for v in values))
    return '\n'.join(lines)


def add_parser(subparsers) -> None:
    """Register ``ipt_nav bench``."""
    p = subparsers.add_parser('bench', help='per-stage timings, memory and feature scaling')
    p.add_argument('bags', nargs='*', metavar='BAG',
                   help='bags to take frames from (default: synthetic frames)')
    p.add_argument('--detector', choices=DETECTORS, help='override the configured detector')
    p.add_argument('--size', help=f"synthetic frame size, {'|'.join(SIZES)} or any WxH "
                   f'at least {synthetic_widths()[0]} px wide (default 256x192; bag frames '
                   'keep their own)')
    p.add_argument('--frames', type=in_range(int, FRAMES_RANGE), default=12,
                   help=f'frames per bag or synthetic run, {FRAMES_RANGE[0]} to '
                   f'{FRAMES_RANGE[1]} (default 12)')
    p.add_argument('--features', default='100,200,400,800',
                   help="max_features values of the scaling run, comma-separated; '' skips it "
                   '(default 100,200,400,800)')
    p.add_argument('--sizes', default='',
                   help='more synthetic frame sizes for the scaling run, comma-separated '
                   '(e.g. 640x480,1024x768): the fit then separates the cost per feature '
                   'from the cost per pixel')
    add_params_argument(p, ' of config/ipt_nav.yaml')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=run)


def synthetic_widths() -> Tuple[int, int]:
    """Narrowest and widest synthetic frame width [px].

    The widths are those where ``FULL_WIDTH_PX / width`` is a valid ``downsample_factor``,
    and no wider than :func:`ipt_nav.dmap.parse_size` takes.
    """
    meta = SCHEMA['downsample_factor'].metadata
    return (math.ceil(FULL_WIDTH_PX / meta['high']),
            min(math.floor(FULL_WIDTH_PX / meta['low']), MAX_SIDE_PX))


def synthetic_size(text: str, option: str = '--size') -> Tuple[int, int]:
    """(width, height) of the synthetic frame size ``text`` (WxH) given to ``option``.

    The paper's field of view at that width needs a ``downsample_factor`` of
    ``FULL_WIDTH_PX / width`` inside the parameter's range, which bounds the width.

    Raises:
        ValueError: not WxH or a side out of range (:func:`ipt_nav.dmap.parse_size`), or a
            width out of those bounds (naming ``option``).
    """
    width, height = parse_size(text)
    low, high = synthetic_widths()
    if not low <= width <= high:
        meta = SCHEMA['downsample_factor'].metadata
        raise ValueError(f'{option} {text}: synthetic frames are {low} to {high} px wide (the '
                         f"paper's field of view at downsample_factor = {FULL_WIDTH_PX:g} / "
                         f"width, which must lie in [{meta['low']:g}, {meta['high']:g}])")
    return width, height


def _synthetic_run(cfg: Config, width: int, height: int,
                   n_frames: int) -> Tuple[Config, FrameList]:
    """``cfg`` with the paper's field of view at ``width`` x ``height``, and synthetic frames."""
    cfg = cfg.replace(downsample_factor=FULL_WIDTH_PX / width)
    return cfg, synthetic_frames(cfg, width, height, n_frames)


def run(args) -> int:
    """Run ``ipt_nav bench``; return the exit code (2 on bad input)."""
    try:
        cfg, _ = load_config(args.params)
        if args.detector:
            cfg = cfg.replace(detector=args.detector)
        try:
            counts = [int(c) for c in args.features.split(',') if c.strip()]
        except ValueError:
            raise ValueError(f'--features {args.features!r} is not a comma-separated list of '
                             'whole numbers') from None
        if args.bags and (args.size or args.sizes):
            raise ValueError('--size and --sizes are for synthetic frames: bag frames keep '
                             'their size')
        if args.sizes and not counts:
            raise ValueError('--sizes needs the scaling run (--features)')
        # Every size is checked before the first rendering.
        size = synthetic_size(args.size or '256x192')
        more_sizes = [synthetic_size(s, '--sizes') for s in args.sizes.split(',') if s.strip()]
        more = [_synthetic_run(cfg, *wh, args.frames) for wh in more_sizes]
        if args.bags:
            frames = read_bag_frames(args.bags, cfg, args.frames)
            source = ' '.join(args.bags)
        else:
            cfg, frames = _synthetic_run(cfg, *size, args.frames)
            source = 'synthetic'
        result = bench(cfg, frames, counts, more)
    except (BagError, ConfigError, ValueError) as exc:
        print_error('ipt_nav bench', exc)
        return 2
    h, w = frames[0][0].image.shape[:2]
    result.update(source=source, size=f'{w}x{h}')
    print(json.dumps(result, indent=1, allow_nan=False) if args.json else format_report(result))
    return 0
