"""Obstacle/ground classification of matched features (Sections 3.2, 4.1, 6.2).

Image zones (rows of the newer frame, v down): zone 3 lies above the horizon
(lambda < 0, eq. 10) and is obstacle directly; below it zone 2 reaches down to
``zone1_top_frac * height``, zone 1 to ``zone0_top_frac * height`` and zone 0
is the rest (the paper's rows 65/90/169 of 192).
"""

import numpy as np

from ipt_nav.config import Config

OBSTACLE = 1
GROUND = 0
UNCLASSIFIED = -1
LABEL_NAMES = {OBSTACLE: 'obstacle', GROUND: 'ground', UNCLASSIFIED: 'unclassified'}


def zones(v: np.ndarray, above_horizon: np.ndarray, height: int, cfg: Config) -> np.ndarray:
    """Image zone of each feature.

    Args:
        v: (N,) feature rows in the newer frame [px].
        above_horizon: (N,) bool, the feature's ray does not reach the floor.
        height: image height [px].
    Returns:
        (N,) int8 zone in 0..3.
    """
    return zones_by_row(v, above_horizon, cfg.zone1_top_frac * height, cfg.zone0_top_frac * height)


def zones_by_row(v: np.ndarray, above_horizon: np.ndarray, zone1_top_px: float,
                 zone0_top_px: float) -> np.ndarray:
    """(N,) int8 zone of (N,) rows ``v`` [px] (v down).

    3 where the (N,) bool ``above_horizon`` is set, 2 above row ``zone1_top_px``, 1 above row
    ``zone0_top_px`` [px], else 0.
    """
    v = np.asarray(v, np.float64)
    zone = np.where(v < zone0_top_px, 1, 0)
    zone = np.where(v < zone1_top_px, 2, zone)
    return np.where(above_horizon, 3, zone).astype(np.int8)


MIN_NOISE_SAMPLES = 20


def estimate_noise_px(signed_mm: np.ndarray, gain_mm_per_px: np.ndarray, cfg: Config) -> float:
    """Feature position noise of this pair from its floor features [px].

    Floor points scatter symmetrically about zero signed discrepancy while
    points above the floor only add positive values, so the negative side of
    ``signed / gain`` measures the noise (its median is 0.6745 sigma). With
    fewer than MIN_NOISE_SAMPLES negative values, ``cfg.feature_noise_px`` is
    returned; the estimate is kept between 0.02 px and that prior.

    Args:
        signed_mm: (N,) signed discrepancy [mm].
        gain_mm_per_px: (N,) its sensitivity to one pixel of feature noise [mm/px].
    """
    with np.errstate(invalid='ignore', divide='ignore'):
        r = np.asarray(signed_mm, np.float64) / gain_mm_per_px
    neg = -r[np.isfinite(r) & (r < 0)]
    if len(neg) < MIN_NOISE_SAMPLES:
        return cfg.feature_noise_px
    return float(np.clip(np.median(neg) / 0.6745, 0.02, cfg.feature_noise_px))


def adaptive_classify(signed_mm: np.ndarray, sigma_mm: np.ndarray, zone: np.ndarray,
                      baseline_m: float, cfg: Config) -> np.ndarray:
    """Label features by their signed discrepancy against its own noise level.

    A static point at height h shifts its floor projection back along the
    camera motion by s h / (Z0 - h) for a baseline s and camera height Z0.
    Where the pixel noise allows a point at half the camera height to stand
    out (``noise_sigmas`` standard deviations below s), a feature is obstacle
    when its signed discrepancy exceeds both that noise and the shift of a
    point at ``min_obstacle_height_m``, ground otherwise. Elsewhere (rows just
    below the horizon, whose floor lies far away) the noise decides nothing
    and the zone's beta does, as in the paper (:func:`classify`).

    Args:
        signed_mm: (N,) signed discrepancy [mm], positive for points above the floor.
        sigma_mm: (N,) its standard deviation from pixel noise [mm].
        zone: (N,) image zone (3: above the horizon).
        baseline_m: camera translation between the two frames [m].
    Returns:
        (N,) int8 labels.
    """
    s_mm = 1000.0 * baseline_m
    z0 = cfg.camera_height_m
    h = min(cfg.min_obstacle_height_m, 0.9 * z0)
    noise = cfg.noise_sigmas * np.asarray(sigma_mm, np.float64)
    score = np.asarray(signed_mm, np.float64)
    label = classify(score, zone, cfg)
    with np.errstate(invalid='ignore'):
        decidable = (zone != 3) & (noise < s_mm) & ~np.isnan(score)   # NaN: as classify()
        obstacle = score > np.maximum(noise, s_mm * h / (z0 - h))
    label[decidable] = np.where(obstacle[decidable], OBSTACLE, GROUND)
    return label


def classify(discrepancy_mm: np.ndarray, zone: np.ndarray, cfg: Config,
             refine: bool = None) -> np.ndarray:
    """Label features by eq. 4 with a per-zone beta and the refinement filter.

    Args:
        discrepancy_mm: (N,) D [mm]; NaN where a floor projection is undefined.
        zone: (N,) zone from :func:`zones`.
        refine: apply the zone-1 refinement band (default ``cfg.refine_enabled``).
    Returns:
        (N,) int8 labels: OBSTACLE, GROUND or UNCLASSIFIED.
    """
    d = np.asarray(discrepancy_mm, np.float64)
    zone = np.asarray(zone)
    beta = np.array([cfg.beta_zone0_mm, cfg.beta_zone1_mm, cfg.beta_zone2_mm, 0.0])[zone]
    obstacle = (zone == 3) | np.isnan(d) | (d > beta)
    label = np.where(obstacle, OBSTACLE, GROUND).astype(np.int8)
    if cfg.refine_enabled if refine is None else refine:
        band = (zone == 1) & (d >= cfg.refine_low_mm) & (d <= cfg.refine_high_mm)
        label[band] = UNCLASSIFIED
    return label
