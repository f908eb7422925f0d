"""The discrepancy map D(x_p, y_p) of Section 4.2 and the image zones it implies.

For every pixel of the first image the scene point lies on a sphere of radius
DST around the optical centre; where the pixel's ray meets the floor nearer
than DST the point is the floor point instead (the paper's "z <= 0" case, whose
D is therefore zero). The robot then moves ``baseline`` forward along base_link
x (the direction of motion; the camera's forward direction when the camera yaw
is zero), the point is projected into the second image, both pixels are
back-projected onto the floor (:mod:`ipt_nav.geometry`) and D is eq. 4. Pixels
above the horizon have no floor projection: their D is NaN (zone 3).

Zone boundaries, from the row profile P(v) = median over the columns of D:

- zone 3 / zone 2: the horizon, the first row with a finite D;
- zone 2 / zone 1: the first row below the horizon where P(v) <= ``zone2_factor``
  times the baseline (default 1: the sphere point is lower than half the camera
  height, since D = s h / (Z0 - h) for a point at height h);
- zone 1 / zone 0: the top of the bottom run of rows whose P(v) stays within
  ``flat_mm`` of the bottom row's value (D nearly constant at its bottom value).

Run as ``ipt_nav dmap [--dst 1.5 ...] [--baseline 0.031] [--params YAML]
[--size 256x192] [--downsample F] --out DIR``; it writes per DST ``dmap_<dst>.csv`` (D [mm],
one image row per line, ``nan`` above the horizon), ``dmap_profile_<dst>.csv``
(v, median, min, max, principal-column D, zone), ``dmap_<dst>.png`` (image and
row profile) and ``dmap_surface_<dst>.png`` (surface like Figs. 5 and 6), plus
``dmap_zones.yaml``: a parameter overlay with the implied zone fractions.
"""

import argparse
import math
import os
from dataclasses import dataclass
from typing import Optional, Tuple

import numpy as np

from ipt_nav.camera import CameraModel, camera_model
from ipt_nav.classifier import zones_by_row
from ipt_nav.config import ConfigError
from ipt_nav.geometry import backproject_to_floor, camera_pose, discrepancy_mm, floor_points
from ipt_nav.params import (add_params_argument, load_config, non_negative_float, out_dir,
                            positive_float)
from ipt_nav.progress import print_error

SIZES = ('256x192', '640x480', '1024x768')
DETAIL_MM = 100.0         # top of the linear detail plots [mm] (like Fig. 5 (b), (d), (f))
# Sides of an image size [px]. ``ipt_nav dmap`` peaks at about 0.7 kB per pixel (2.4 GB
# measured at 2048x1536), so some 12 GB at 4096x4096.
MIN_SIDE_PX, MAX_SIDE_PX = 8, 4096


def parse_size(text: str) -> Tuple[int, int]:
    """Parse ``'WxH'`` into (width, height) [px], each from MIN_SIDE_PX to MAX_SIDE_PX.

    Raises:
        ValueError: not WxH, or a side out of range (one line).
    """
    try:
        w, h = (int(x) for x in text.lower().split('x'))
    except ValueError:
        raise ValueError(f'image size {text!r} is not WIDTHxHEIGHT, e.g. 256x192') from None
    if not (MIN_SIDE_PX <= w <= MAX_SIDE_PX and MIN_SIDE_PX <= h <= MAX_SIDE_PX):
        raise ValueError(f'image size {text!r} is out of range: width and height must be '
                         f'{MIN_SIDE_PX} to {MAX_SIDE_PX} px')
    return w, h


def size_arg(text: str) -> Tuple[int, int]:
    """Parse a size for argparse by :func:`parse_size`, its error reported as the option's."""
    try:
        return parse_size(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


@dataclass(frozen=True)
class Zones:
    """Zone boundaries implied by a discrepancy map (rows, v down).

    Attributes:
        horizon_row: first row with a finite D (zone 3 is above it) [px].
        zone1_top_row: first row of zone 1 [px].
        zone0_top_row: first row of zone 0 [px].
        height: image height [px].
    """

    horizon_row: int
    zone1_top_row: int
    zone0_top_row: int
    height: int

    def row_zone(self) -> np.ndarray:
        """Return (height,) int8 zone of each row."""
        v = np.arange(self.height)
        return zones_by_row(v, v < self.horizon_row, self.zone1_top_row, self.zone0_top_row)

    def fractions(self) -> dict:
        """Return the ``zone1_top_frac`` / ``zone0_top_frac`` parameters they imply."""
        return dict(zone1_top_frac=self.zone1_top_row / self.height,
                    zone0_top_frac=self.zone0_top_row / self.height)


@dataclass(frozen=True)
class DMap:
    """A discrepancy map.

    Attributes:
        d_mm: (H, W) float64 D [mm], NaN above the horizon.
        on_floor: (H, W) bool, the pixel's ray meets the floor within DST.
        profile_mm: (H,) median over the columns of the finite D [mm] (NaN if none).
        zones: the implied zone boundaries.
        dst_m, baseline_m: sphere radius and forward motion [m].
    """

    d_mm: np.ndarray
    on_floor: np.ndarray
    profile_mm: np.ndarray
    zones: Zones
    dst_m: float
    baseline_m: float


def _scene_points(camera: CameraModel, dst_m: float):
    """Return every pixel's (u, v), unit ray, whether it meets the floor within DST, scene point.

    (N, 2) [px], (N, 3), (N,) bool and (N, 3) [m]; rays and points in base_link at the
    origin, the pixels row by row.
    """
    w, h = camera.width, camera.height
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    uv = np.column_stack((u.ravel(), v.ravel()))
    _, centre = camera_pose(camera, (0.0, 0.0, 0.0))
    rays = camera.rays_base(uv)
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    _, lam_floor = floor_points(rays, centre)
    on_floor = (lam_floor > 0) & (lam_floor <= dst_m)
    return uv, rays, on_floor, centre + np.where(on_floor, lam_floor, dst_m)[:, None] * rays


def max_baseline_m(camera: CameraModel, dst_m: float) -> float:
    """Return the forward motion [m] at which the camera reaches a scene point below the horizon.

    That is, the nearest depth along the optical axis (over its forward share) of the
    scene points of pixels below the horizon. From there on, those points are behind
    the second camera: their D is undefined (NaN) and the zones mean nothing. Infinite
    for a camera that does not look forward.
    """
    _, rays, _, points = _scene_points(camera, dst_m)
    axis = camera.R_base_cam[:, 2]
    if axis[0] <= 0:
        return math.inf
    depth_m = (points[rays[:, 2] < 0] - camera.t_base_cam) @ axis
    return float(depth_m.min()) / axis[0] if len(depth_m) else math.inf


def discrepancy_map(camera: CameraModel, dst_m: float = 1.5, baseline_m: float = 0.031,
                    zone2_factor: float = 1.0, flat_mm: float = 1.0) -> DMap:
    """Compute D for every pixel (Section 4.2, steps I-III), vectorised.

    Args:
        camera: camera model for the image size of interest.
        dst_m: distance from the optical centre to every scene point [m] (> 0).
        baseline_m: forward motion of the robot between the two images [m] (> 0; from
            :func:`max_baseline_m` on, pixels below the horizon get NaN too).
        zone2_factor: zone 2 holds the rows with D > zone2_factor * baseline [-].
        flat_mm: tolerance of "nearly constant" for zone 0 [mm].
    """
    if not (dst_m > 0 and baseline_m > 0):
        raise ValueError('dst_m and baseline_m must be positive')
    w, h = camera.width, camera.height
    pose1, pose2 = (0.0, 0.0, 0.0), (baseline_m, 0.0, 0.0)
    uv, _, on_floor, points = _scene_points(camera, dst_m)
    uv2, _ = camera.project_base(points - (baseline_m, 0.0, 0.0))
    xy1, _ = backproject_to_floor(camera, uv, pose1)
    xy2, _ = backproject_to_floor(camera, uv2, pose2)
    d = discrepancy_mm(xy1, xy2).reshape(h, w)
    profile = _row_reduce(d, np.nanmedian)
    zones = _zones(profile, baseline_m * 1000.0 * zone2_factor, flat_mm)
    return DMap(d, on_floor.reshape(h, w), profile, zones, float(dst_m), float(baseline_m))


def _row_reduce(d: np.ndarray, reduce) -> np.ndarray:
    """Apply a NaN-aware ``reduce`` to the finite values of each row; NaN for none."""
    finite = np.isfinite(d)
    out = np.full(d.shape[0], np.nan)
    rows = finite.any(axis=1)
    out[rows] = reduce(np.where(finite[rows], d[rows], np.nan), axis=1)
    return out


def _zones(profile: np.ndarray, zone2_mm: float, flat_mm: float) -> Zones:
    h = len(profile)
    finite = np.isfinite(profile)
    if not finite.any():
        return Zones(h, h, h, h)
    top = int(np.argmax(finite))            # every finite row lies at or below it
    low = finite & (profile <= zone2_mm)
    zone1 = int(np.argmax(low)) if low.any() else h
    # Bottom run of rows within flat_mm of the bottom row's value.
    flat = finite & (np.abs(profile - profile[finite][-1]) <= flat_mm)
    run = np.flatnonzero(~flat[::-1])
    zone0 = h - int(run[0]) if len(run) else top
    return Zones(top, zone1, max(zone0, zone1), h)


def profile_table(dmap: DMap, camera: CameraModel) -> np.ndarray:
    """Return (H, 6) rows: v, median, min, max, principal-column D [mm], zone."""
    d = dmap.d_mm
    lo, hi = _row_reduce(d, np.nanmin), _row_reduce(d, np.nanmax)
    col = int(np.clip(round(camera.intrinsics.K[0, 2]), 0, camera.width - 1))
    return np.column_stack((np.arange(len(d)), dmap.profile_mm, lo, hi, d[:, col],
                            dmap.zones.row_zone()))


def plot(dmap: DMap, path: str, surface_path: Optional[str] = None) -> None:
    """Save the map as an image with the row profile, and optionally a surface.

    Args:
        dmap: the map to draw.
        path: PNG path of the image + profile figure.
        surface_path: PNG path of a 3-D surface clipped at DETAIL_MM (None: skip).
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    z = dmap.zones
    h, w = dmap.d_mm.shape
    fig, (ax0, ax1, ax2) = plt.subplots(1, 3, figsize=(15, 4.5))
    with np.errstate(divide='ignore', invalid='ignore'):
        img = ax0.imshow(np.log10(np.maximum(dmap.d_mm, 1e-3)), cmap='viridis',
                         aspect='auto', vmin=-1, vmax=3)
    fig.colorbar(img, ax=ax0, label='log10 D [mm]')
    ax0.set(title=f'D, DST={dmap.dst_m:g} m, baseline={1000 * dmap.baseline_m:g} mm',
            xlabel='u [px]', ylabel='v [px]')
    v = np.arange(h)
    for ax, log in ((ax1, True), (ax2, False)):
        ax.plot(v, dmap.profile_mm, label='row median')
        ax.plot(v, _row_reduce(dmap.d_mm, np.nanmax), lw=0.8, label='row max')
        ax.set(xlabel='v [px]', ylabel='D [mm]', xlim=(0, h))
        if log:
            ax.set_yscale('log')
            ax.set_ylim(bottom=0.1)
            ax.set_title('row profile (floor pixels: D = 0)')
        else:
            ax.set_ylim(0, DETAIL_MM)
            ax.set_title('detail')
    for ax in (ax0, ax1, ax2):
        for row, name in ((z.horizon_row, '3|2'), (z.zone1_top_row, '2|1'),
                          (z.zone0_top_row, '1|0')):
            if ax is ax0:
                ax.axhline(row, color='r', lw=0.8)
                ax.text(2, row - 1, name, color='r', fontsize=8)
            else:
                ax.axvline(row, color='r', lw=0.8)
    ax1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    if surface_path:
        fig = plt.figure(figsize=(7, 5))
        ax = fig.add_subplot(projection='3d')
        step = max(1, w // 128)
        uu, vv = np.meshgrid(np.arange(0, w, step), np.arange(0, h, step))
        ax.plot_surface(uu, vv, np.clip(dmap.d_mm[::step, ::step], 0, DETAIL_MM),
                        cmap='viridis', linewidth=0)
        ax.set(xlabel='u [px]', ylabel='v [px]', zlabel='D [mm]',
               title=f'D(x_p, y_p), clipped at {DETAIL_MM:g} mm')
        fig.savefig(surface_path, dpi=90)
        plt.close(fig)


def add_parser(subparsers) -> None:
    """Register ``ipt_nav dmap``."""
    p = subparsers.add_parser('dmap', help='discrepancy map D(x_p, y_p) and its zones '
                              '(Section 4.2, Figs. 5-6)')
    p.add_argument('--dst', type=positive_float, nargs='+', default=[1.5],
                   help='sphere radius(es) DST [m] (default 1.5)')
    p.add_argument('--baseline', type=positive_float, default=0.031,
                   help='forward motion between the images [m] (default 0.031)')
    add_params_argument(p, ' of config/ipt_nav.yaml (camera mount)')
    p.add_argument('--size', type=size_arg, default='256x192', metavar='WxH',
                   help=f'image size, each side {MIN_SIDE_PX} to {MAX_SIDE_PX} px '
                   '(default 256x192)')
    p.add_argument('--downsample', type=float,
                   help='override downsample_factor (focal length in px = focal_length_mm / '
                   '(pixel_size_um * downsample)); the paper\'s 1024x768 images need 1')
    p.add_argument('--zone2-factor', type=positive_float, default=1.0,
                   help='zone 2 = rows with D > factor * baseline (default 1)')
    p.add_argument('--flat-mm', type=non_negative_float, default=1.0,
                   help='zone 0 = bottom rows within this of the bottom D [mm] (default 1)')
    p.add_argument('--out', metavar='DIR', type=out_dir, default=os.path.join('out', 'dmap'),
                   help='output directory (default: %(default)s)')
    p.set_defaults(func=run)


def run(args) -> int:
    """Run ``ipt_nav dmap``; return the exit code (2 on bad input or a file not written)."""
    try:
        _compute_and_save(args)
    except (ConfigError, OSError, ValueError) as exc:
        print_error('ipt_nav dmap', exc)
        return 2
    return 0


def _compute_and_save(args) -> None:
    """Compute, save and print the maps of ``ipt_nav dmap``."""
    cfg, _ = load_config(args.params)
    if args.downsample is not None:
        cfg = cfg.replace(downsample_factor=args.downsample)
    width, height = args.size
    camera = camera_model(cfg, width, height)
    limit_m = max_baseline_m(camera, min(args.dst))
    if args.baseline >= limit_m:
        raise ValueError(f'--baseline {args.baseline:g} m: the camera would reach scene '
                         f'points below the horizon (at DST {min(args.dst):g} m), which '
                         f'then have no D; use less than {limit_m:.3g} m')
    os.makedirs(args.out, exist_ok=True)
    print(f'camera {width}x{height}, f={camera.intrinsics.K[1, 1]:.1f} px, '
          f'horizon row {camera.horizon_row():.2f} (eq. 10)')
    print(f"{'DST [m]':>8} {'zone3|2':>8} {'zone2|1':>8} {'zone1|0':>8} "
          f"{'max D row':>10} {'max D [mm]':>11}")
    zones_last = None
    for dst in args.dst:
        dmap = discrepancy_map(camera, dst, args.baseline, args.zone2_factor, args.flat_mm)
        tag = f'{dst:g}'
        np.savetxt(os.path.join(args.out, f'dmap_{tag}.csv'), dmap.d_mm, fmt='%.4f',
                   delimiter=',')
        np.savetxt(os.path.join(args.out, f'dmap_profile_{tag}.csv'),
                   profile_table(dmap, camera), fmt='%.4f', delimiter=',',
                   header='v_px,median_mm,min_mm,max_mm,principal_column_mm,zone',
                   comments='')
        plot(dmap, os.path.join(args.out, f'dmap_{tag}.png'),
             os.path.join(args.out, f'dmap_surface_{tag}.png'))
        z = dmap.zones
        peak = int(np.nanargmax(dmap.profile_mm)) if np.isfinite(dmap.profile_mm).any() \
            else -1
        peak_d = dmap.profile_mm[peak] if peak >= 0 else math.nan
        print(f'{dst:>8g} {z.horizon_row:>8d} {z.zone1_top_row:>8d} {z.zone0_top_row:>8d} '
              f'{peak:>10d} {peak_d:>11.1f}')
        zones_last = z
    frac = zones_last.fractions()
    with open(os.path.join(args.out, 'dmap_zones.yaml'), 'w', encoding='utf-8') as f:
        f.write(f'# zones implied by ipt_nav dmap, DST={args.dst[-1]:g} m, '
                f'baseline={args.baseline:g} m, {width}x{height}\n'
                '/**:\n  ros__parameters:\n'
                + ''.join(f'    {k}: {v:.6f}\n' for k, v in frac.items()))
    print(f"wrote {args.out}/ (zone overlay dmap_zones.yaml: "
          + ', '.join(f'{k}={v:.4f}' for k, v in frac.items()) + ')')
