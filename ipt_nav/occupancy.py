"""Range and bearing of contact points (eq. 16) and the polar occupancy histogram (Section 5.3).

Everything is in base_link (REP-103): bearing 0 straight ahead, positive to the
left, the histogram spans [-pi/2, +pi/2] over the semicircular ROI.
"""

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from ipt_nav.camera import CameraModel
from ipt_nav.config import Config
from ipt_nav.geometry import backproject_to_floor, range_bearing


@dataclass(frozen=True)
class Contacts:
    """Obstacle-to-ground contact points of one frame.

    Attributes:
        uv: (M, 2) pixels [px].
        xy_base: (M, 2) floor points in base_link [m] (NaN above the horizon).
        range_m: (M,) distance from the base_link origin [m].
        bearing_rad: (M,) bearing, positive left [rad].
        in_roi: (M,) bool, inside the semicircular ROI.
        triangulated: (M,) bool, the floor point under a triangulated obstacle
            feature rather than the end of a traced contour.
        floor_end: (M,) bool, where a textured floor ends at a featureless
            obstacle (:func:`floor_end_pixels`).
    """

    uv: np.ndarray
    xy_base: np.ndarray
    range_m: np.ndarray
    bearing_rad: np.ndarray
    in_roi: np.ndarray
    triangulated: np.ndarray
    floor_end: np.ndarray


@dataclass(frozen=True)
class Occupancy:
    """Polar histogram of contact points over the ROI.

    Attributes:
        sector_edges_rad: (S+1,) sector boundaries from -pi/2 to +pi/2 [rad].
        counts: (S,) int obstacle points per sector.
        nearest_m: (S,) range of occupied sectors [m], +inf elsewhere.
        observed: (S,) bool, the camera sees part of the sector's floor.
        occupied: (S,) bool, enough points fall in the sector.
        blocked: (S,) bool, occupied or within the inflation of an occupied
            sector: headings the robot must not take.
        roi_radius_m: radius of the ROI [m].
    """

    sector_edges_rad: np.ndarray
    counts: np.ndarray
    nearest_m: np.ndarray
    observed: np.ndarray
    occupied: np.ndarray
    blocked: np.ndarray
    roi_radius_m: float

    @property
    def sector_centres_rad(self) -> np.ndarray:
        """(S,) sector centre bearings [rad]."""
        return 0.5 * (self.sector_edges_rad[:-1] + self.sector_edges_rad[1:])

    def laser_ranges(self) -> np.ndarray:
        """(S,) float32 LaserScan ranges [m] per REP-117.

        The nearest contact for occupied sectors, +inf for observed free
        sectors, NaN for sectors the camera does not see.
        """
        ranges = np.where(self.occupied, self.nearest_m, np.inf)
        return np.where(self.observed | self.occupied, ranges, np.nan).astype(np.float32)


def sector_edges(cfg: Config) -> np.ndarray:
    """(S+1,) sector boundaries [rad]: S = ceil(180 deg / sector_deg), equal widths (read-only)."""
    return _sector_edges(cfg.sector_deg)


@lru_cache(maxsize=8)
def _sector_edges(sector_deg: float) -> np.ndarray:
    """Return :func:`sector_edges` for sectors of ``sector_deg`` [deg]: (S+1,) float64 [rad]."""
    n = int(math.ceil(180.0 / sector_deg - 1e-9))
    edges = np.linspace(-math.pi / 2, math.pi / 2, n + 1)
    edges.flags.writeable = False
    return edges


def sector_index(edges: np.ndarray, bearing_rad: np.ndarray) -> np.ndarray:
    """(N,) int64 sector of each bearing [rad] among the (S+1,) ``edges``, clipped to 0..S-1."""
    idx = np.searchsorted(edges, bearing_rad, side='right') - 1
    return np.minimum(np.maximum(idx, 0), len(edges) - 2)


def contact_points(camera: CameraModel, uv: np.ndarray, cfg: Config,
                   feature_uv: np.ndarray = np.zeros((0, 2)),
                   feature_xy_base: np.ndarray = np.zeros((0, 2)),
                   floor_end_uv: np.ndarray = np.zeros((0, 2))) -> Contacts:
    """Contacts in base_link from traced contour ends, floor ends and triangulated features.

    Args:
        uv: (M, 2) contour-end pixels [px], back-projected onto the floor.
        feature_uv, feature_xy_base: (K, 2) pixels of triangulated obstacle
            features and the floor points under them in base_link [m].
        floor_end_uv: (F, 2) floor-end pixels [px], back-projected onto the floor.
    """
    pixels = np.concatenate((np.asarray(uv, np.float64).reshape(-1, 2),
                             np.asarray(floor_end_uv, np.float64).reshape(-1, 2)))
    xy, _ = backproject_to_floor(camera, pixels, (0.0, 0.0, 0.0))
    xy = np.concatenate((xy, np.asarray(feature_xy_base, np.float64).reshape(-1, 2)))
    rng, bearing = range_bearing(xy)
    in_roi = _in_roi(xy, rng, cfg.roi_radius_m)
    triangulated, floor_end = np.zeros(len(xy), bool), np.zeros(len(xy), bool)
    triangulated[len(pixels):] = True
    floor_end[len(pixels) - len(floor_end_uv):len(pixels)] = True
    return Contacts(np.concatenate((pixels, np.asarray(feature_uv, np.float64).reshape(-1, 2))),
                    xy, rng, bearing, in_roi, triangulated, floor_end)


def _in_roi(xy_base: np.ndarray, range_m: np.ndarray, roi_radius_m: float) -> np.ndarray:
    """(N,) bool: (N, 2) base_link points [m] of (N,) ``range_m`` inside the ROI.

    The ROI is the semicircle ahead; False for NaN points.
    """
    with np.errstate(invalid='ignore'):
        return (range_m <= roi_radius_m) & (xy_base[:, 0] >= 0.0)


def floor_end_pixels(camera: CameraModel, gray: np.ndarray, ground_uv: np.ndarray,
                     keypoint_uv: np.ndarray, cfg: Config) -> np.ndarray:
    """Pixels where a textured floor ends at a featureless obstacle.

    The image is cut into ``floor_end_columns`` vertical bands; the topmost
    ground feature of a band is the farthest floor seen there (the bottom row
    for a band without any). The floor beyond is hidden by something without
    texture (a plain wall, box or column) when no keypoint at all lies between
    the horizon and ``floor_end_margin_px`` above it, and a plain patch (the
    band wide, ``floor_end_patch_px`` rows high, grey-level standard deviation
    below ``floor_end_max_std``; floor texture is not plain) ends in between (it
    may reach above the horizon, where a tall plain obstacle goes on).
    That is only taken as evidence where the floor is textured (the band has
    ``floor_end_min_features`` ground features, or a quarter of all bands
    have) and in runs of at least ``floor_end_min_run`` adjacent bands. The
    end pixel is a floor end when it back-projects within ``floor_end_range_m``
    of base_link.

    Args:
        gray: (H, W) uint8 image.
        ground_uv: (G, 2) pixels of the ground features [px].
        keypoint_uv: (K, 2) all keypoints detected in the frame [px].
    Returns:
        (F, 2) float64 pixels [px] of floor ends (the topmost ground feature, or the
        band centre on the bottom row), at most one per band.
    """
    n = cfg.floor_end_columns
    ground_uv = np.asarray(ground_uv, np.float64).reshape(-1, 2)
    h, w = gray.shape
    width = w / n

    def band(uv):
        return np.minimum(np.maximum((uv[:, 0] / width).astype(np.int64), 0), n - 1)

    g = band(ground_uv)
    count = np.bincount(g, minlength=n)
    textured = count >= cfg.floor_end_min_features
    if cfg.floor_end_range_m <= 0 or not textured.any():
        return np.zeros((0, 2))
    # Row of the topmost ground feature of each band (the bottom row for none).
    top_v = np.full(n, np.inf)
    np.minimum.at(top_v, g, ground_uv[:, 1])
    top_v[count == 0] = h - 0.5
    keypoint_uv = np.asarray(keypoint_uv, np.float64).reshape(-1, 2)
    k = band(keypoint_uv)
    horizon = camera.horizon_row()
    above = (keypoint_uv[:, 1] < top_v[k] - cfg.floor_end_margin_px) & \
        (keypoint_uv[:, 1] > horizon)
    hidden = textured | (textured.sum() >= n / 4)
    hidden[k[above]] = False
    # Only runs of floor_end_min_run adjacent bands: obstacles are wider than texture gaps
    # (the plain-patch test only removes bands, so shorter runs are dropped before it too).
    cand = np.flatnonzero(_long_runs(hidden, cfg.floor_end_min_run))
    if len(cand) == 0:
        return np.zeros((0, 2))
    starts = np.minimum((cand * width).astype(np.int64), w - 1)
    stops = np.maximum(np.minimum(((cand + 1) * width).astype(np.int64), w), starts + 1)
    plain = np.zeros(n, bool)
    plain[cand] = _plain_patch_above(gray, starts, stops, top_v[cand] - cfg.floor_end_margin_px,
                                     horizon, cfg)
    keep = _long_runs(plain, cfg.floor_end_min_run)
    if not keep.any():
        return np.zeros((0, 2))
    order = np.lexsort((ground_uv[:, 1], g))
    top = order[np.minimum(np.searchsorted(g[order], np.arange(n)), len(order) - 1)]
    centre = (np.arange(n) + 0.5) * width
    found = np.where((count > 0)[:, None], ground_uv[top], np.column_stack(
        (centre, np.full(n, h - 0.5))))[keep]
    xy, _ = backproject_to_floor(camera, found, (0.0, 0.0, 0.0))
    with np.errstate(invalid='ignore'):
        return found[np.hypot(xy[:, 0], xy[:, 1]) <= cfg.floor_end_range_m]


def _long_runs(mask: np.ndarray, min_run: int) -> np.ndarray:
    """(S,) bool: the True entries of an (S,) bool ``mask`` in runs of at least ``min_run``."""
    starts, stops = true_runs(mask)
    keep = np.zeros(len(mask), bool)
    keep[mask] = np.repeat(stops - starts >= min_run, stops - starts)
    return keep


def _plain_patch_above(gray: np.ndarray, starts: np.ndarray, stops: np.ndarray,
                       bottom: np.ndarray, horizon: float, cfg: Config) -> np.ndarray:
    """(K,) bool: columns [starts, stops) of ``gray`` hold a plain patch ending below the horizon.

    A patch is ``floor_end_patch_px`` rows [r - patch, r) with r <= ``bottom``
    (K,) and r below the horizon row, plain when its grey-level standard
    deviation is below ``floor_end_max_std`` (variances from exact integer sums).

    Args:
        gray: (H, W) uint8 image.
        starts, stops: (K,) int column bounds of the bands [px].
        bottom: (K,) largest patch end r of each band [px] (v down).
        horizon: horizon row [px].
    """
    patch, h = cfg.floor_end_patch_px, gray.shape[0]
    none = np.zeros(len(starts), bool)
    if len(starts) == 0 or not horizon < h:
        return none
    # Patch ends r = lo..hi: below the horizon, above the lowest bottom, inside the image.
    lo = patch if horizon < patch else math.floor(horizon) + 1
    lowest = bottom.max()
    if lowest < lo:
        return none
    hi = math.floor(lowest) if lowest < h else h        # NaN: every row, masked below
    if hi < lo:
        return none
    c0 = starts.min()
    # Exact: int32 and float64 of integers, so the window sums do not depend on the origin.
    sums, squares = cv2.integral2(gray[lo - patch:hi, c0:stops.max()])

    def windows(table):
        rows = table[:, stops - c0] - table[:, starts - c0]     # (hi - lo + patch + 1, K)
        return (rows[patch:] - rows[:-patch]).T                 # (K, hi - lo + 1) windows

    area = patch * (stops - starts)[:, None]
    var = windows(squares) / area - (windows(sums) / area) ** 2
    plain = (var < cfg.floor_end_max_std ** 2) & (np.arange(lo, hi + 1) <= bottom[:, None])
    return plain.any(axis=1)


def true_runs(mask: np.ndarray):
    """Find the runs of True in an (S,) bool array.

    Returns (R,) start and (R,) stop (exclusive) indices.
    """
    padded = np.zeros(len(mask) + 2, bool)
    padded[1:-1] = mask
    bounds = np.flatnonzero(padded[1:] != padded[:-1])
    return bounds[::2], bounds[1::2]


def _seen_floor(camera: CameraModel, cfg: Config, edges: np.ndarray, samples: int,
                range_samples: int):
    """Floor samples inside the ROI of each of the bearing bins between (B+1,) ``edges`` [rad].

    (B, samples * range_samples) ranges [m] and whether they project into the image (bool);
    bearings and ranges at sample centres.
    """
    frac = (np.arange(samples) + 0.5) / samples
    bearing = edges[:-1, None, None] + np.diff(edges)[:, None, None] * frac[None, :, None]
    rng = cfg.roi_radius_m * (np.arange(range_samples) + 0.5)[None, None, :] / range_samples
    bearing, rng = np.broadcast_arrays(bearing, rng)
    pts = np.column_stack((rng.ravel() * np.cos(bearing.ravel()),
                           rng.ravel() * np.sin(bearing.ravel()), np.zeros(rng.size)))
    _, in_image = camera.project_base(pts)
    return rng.reshape(len(edges) - 1, -1), in_image.reshape(len(edges) - 1, -1)


def observed_sectors(camera: CameraModel, cfg: Config, samples: int = 16) -> np.ndarray:
    """(S,) bool: some floor point of the sector inside the ROI projects into the image."""
    return _seen_floor(camera, cfg, sector_edges(cfg), samples, samples)[1].any(axis=1)


def seen_floor_table(camera: CameraModel, cfg: Config, bins: int = 180,
                     range_bins: int = 96) -> np.ndarray:
    """(B, R) bool: the floor cell's centre projects into the image.

    Cells of pi / B in bearing over [-pi/2, pi/2] and ``roi_radius_m / R`` in
    range (base_link) cover the ROI; floor nearer than the bottom row, or beside
    the view, is not seen. Look points up with :func:`floor_seen`.
    """
    edges = np.linspace(-math.pi / 2, math.pi / 2, bins + 1)
    return _seen_floor(camera, cfg, edges, 1, range_bins)[1]


def blind_zone_m(table: np.ndarray, roi_radius_m: float) -> float:
    """How far ahead of base_link the camera may not see the floor [m].

    Over the bearings of a :func:`seen_floor_table` where it sees any, the largest far edge of
    the nearest cell it sees (NaN when it sees none). Nearer floor is unseen on some bearing
    of the view.
    """
    seen = table.any(axis=1)
    if not seen.any():
        return math.nan
    return float((table[seen].argmax(axis=1).max() + 1) * roi_radius_m / table.shape[1])


def floor_seen(table: np.ndarray, xy_base: np.ndarray, roi_radius_m: float) -> np.ndarray:
    """(N,) bool: the camera sees the floor at (N, 2) base_link points [m].

    Per the :func:`seen_floor_table` ``table`` (beyond the ROI as its outer ring). Points
    behind the robot (x < 0) and non-finite ones are not seen.
    """
    rng, bearing = range_bearing(xy_base)
    bins, rings = table.shape
    with np.errstate(invalid='ignore'):
        ok = np.isfinite(rng) & (np.asarray(xy_base, np.float64).reshape(-1, 2)[:, 0] >= 0)
    b = ((np.where(ok, bearing, 0.0) + math.pi / 2) * (bins / math.pi)).astype(np.int64)
    r = (np.where(ok, rng, 0.0) * (rings / roi_radius_m)).astype(np.int64)
    # A flat cell index: indexing with two index arrays is several times slower.
    cell = np.minimum(np.maximum(b, 0), bins - 1) * rings + np.minimum(r, rings - 1)
    return ok & table.ravel()[cell]


def _per_sector(point_sets, edges: np.ndarray, cfg: Config):
    """ROI points per sector and each sector's k-th nearest range (+inf) of each point set.

    Args:
        point_sets: ((M_i, 2) base_link points [m], k_i) pairs.
        edges: (S+1,) sector boundaries [rad].
    Returns:
        (P, S) int counts and (P, S) ranges [m].
    """
    n = len(edges) - 1
    sets = [np.asarray(xy, np.float64).reshape(-1, 2) for xy, _ in point_sets]
    xy = np.concatenate(sets)
    rng, bearing = range_bearing(xy)
    sel = _in_roi(xy, rng, cfg.roi_radius_m)
    # One key per (set, sector).
    key = n * np.repeat(np.arange(len(sets)), [len(p) for p in sets])[sel] + \
        sector_index(edges, bearing[sel])
    rng = rng[sel]
    counts = np.bincount(key, minlength=n * len(sets))
    # By key, then range: a range sort (ties in any order: only the ranges are read), then
    # a stable (radix) sort of the small keys, several times faster than np.lexsort.
    order = np.argsort(rng)
    order = order[np.argsort(key[order].astype(np.min_scalar_type(len(counts))), kind='stable')]
    k = np.repeat([k for _, k in point_sets], n)
    reach = np.full(len(k), np.inf)
    enough = counts >= k
    reach[enough] = rng[order[(np.cumsum(counts) - counts + k - 1)[enough]]]
    return counts.reshape(-1, n), reach.reshape(-1, n)


def polar_histogram(traced_xy: np.ndarray, observed: np.ndarray, cfg: Config,
                    triangulated_xy: np.ndarray = np.zeros((0, 2))) -> Occupancy:
    """Polar histogram of obstacle points inside the ROI.

    A sector is occupied when it holds ``min_contacts_per_sector`` contour
    contacts (the paper's rule) or ``min_triangulated_per_sector`` triangulated
    points (more, because a single mismatched feature triangulates anywhere);
    its range is that of the k-th nearest point of the set that occupies it, k
    being that set's count (the nearest one with the default of 1 contact).
    Bearings within ``asin(obstacle_inflation_m / range)`` of an occupied
    sector are blocked too, so a heading inside a free sector keeps the body
    clear of the obstacle.

    Args:
        traced_xy: (M, 2) contour contacts in base_link [m].
        observed: (S,) bool, sectors the camera sees.
        triangulated_xy: (K, 2) floor points under triangulated obstacle
            features (and remembered points) in base_link [m].
    """
    edges = sector_edges(cfg)
    counts, reach = _per_sector(((traced_xy, cfg.min_contacts_per_sector),
                                 (triangulated_xy, cfg.min_triangulated_per_sector)), edges, cfg)
    nearest = reach.min(axis=0)
    occupied = np.isfinite(nearest)
    half = np.arcsin(np.minimum(1.0, cfg.obstacle_inflation_m / np.maximum(nearest, 1e-6)))
    lo, hi = (edges[:-1] - half)[occupied], (edges[1:] + half)[occupied]
    overlap = (lo[:, None] < edges[None, 1:] - 1e-9) & (hi[:, None] > edges[None, :-1] + 1e-9)
    blocked = overlap.any(axis=0) | occupied
    return Occupancy(edges, counts.sum(axis=0), nearest, np.asarray(observed, bool), occupied,
                     blocked, cfg.roi_radius_m)
