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
    v = np.asarray(v, np.float64)
    zone = np.where(v < cfg.zone0_top_frac * height, 1, 0)
    zone = np.where(v < cfg.zone1_top_frac * height, 2, zone)
    return np.where(above_horizon, 3, zone).astype(np.int8)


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
