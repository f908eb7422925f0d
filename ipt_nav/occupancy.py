"""Range and bearing of contact points (eq. 16) and the polar occupancy histogram (Section 5.3).

Everything is in base_link (REP-103): bearing 0 straight ahead, positive to the
left, the histogram spans [-pi/2, +pi/2] over the semicircular ROI.
"""

import math
from dataclasses import dataclass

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
    """

    uv: np.ndarray
    xy_base: np.ndarray
    range_m: np.ndarray
    bearing_rad: np.ndarray
    in_roi: np.ndarray


@dataclass(frozen=True)
class Occupancy:
    """Polar histogram of contact points over the ROI.

    Attributes:
        sector_edges_rad: (S+1,) sector boundaries from -pi/2 to +pi/2 [rad].
        counts: (S,) int contact points per sector.
        nearest_m: (S,) nearest contact per sector [m], +inf where none.
        observed: (S,) bool, the camera sees part of the sector's floor.
        occupied: (S,) bool, the sector is forbidden.
        roi_radius_m: radius of the ROI [m].
    """

    sector_edges_rad: np.ndarray
    counts: np.ndarray
    nearest_m: np.ndarray
    observed: np.ndarray
    occupied: np.ndarray
    roi_radius_m: float

    @property
    def sector_centres_rad(self) -> np.ndarray:
        """(S,) sector centre bearings [rad]."""
        return 0.5 * (self.sector_edges_rad[:-1] + self.sector_edges_rad[1:])

    def laser_ranges(self) -> np.ndarray:
        """(S,) float32 LaserScan ranges per REP-117.

        The nearest contact for occupied sectors, +inf for observed free
        sectors, NaN for sectors the camera does not see.
        """
        ranges = np.where(self.occupied, self.nearest_m, np.inf)
        return np.where(self.observed | self.occupied, ranges, np.nan).astype(np.float32)


def sector_edges(cfg: Config) -> np.ndarray:
    """(S+1,) sector boundaries [rad]: S = ceil(180 deg / sector_deg), equal widths."""
    n = int(math.ceil(180.0 / cfg.sector_deg - 1e-9))
    return np.linspace(-math.pi / 2, math.pi / 2, n + 1)


def contact_points(camera: CameraModel, uv: np.ndarray, cfg: Config) -> Contacts:
    """Range and bearing in base_link of (M, 2) contact pixels, and ROI membership."""
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    xy, _ = backproject_to_floor(camera, uv, (0.0, 0.0, 0.0))
    rng, bearing = range_bearing(xy)
    with np.errstate(invalid='ignore'):
        in_roi = (rng <= cfg.roi_radius_m) & (xy[:, 0] >= 0.0)
    return Contacts(uv, xy, rng, bearing, in_roi)


def observed_sectors(camera: CameraModel, cfg: Config, samples: int = 16) -> np.ndarray:
    """(S,) bool: some floor point of the sector inside the ROI projects into the image."""
    edges = sector_edges(cfg)
    n = len(edges) - 1
    frac = (np.arange(samples) + 0.5) / samples
    bearing = edges[:-1, None, None] + np.diff(edges)[:, None, None] * frac[None, :, None]
    rng = cfg.roi_radius_m * frac[None, None, :]
    bearing, rng = np.broadcast_arrays(bearing, rng)
    pts = np.column_stack((rng.ravel() * np.cos(bearing.ravel()),
                           rng.ravel() * np.sin(bearing.ravel()), np.zeros(rng.size)))
    _, in_image = camera.project_base(pts)
    return in_image.reshape(n, -1).any(axis=1)


def polar_histogram(contacts: Contacts, observed: np.ndarray, cfg: Config) -> Occupancy:
    """Count ROI contact points per sector; sectors with enough of them are occupied."""
    edges = sector_edges(cfg)
    n = len(edges) - 1
    sel = contacts.in_roi
    idx = np.clip(np.searchsorted(edges, contacts.bearing_rad[sel], side='right') - 1, 0, n - 1)
    counts = np.bincount(idx, minlength=n)
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, idx, contacts.range_m[sel])
    occupied = counts >= cfg.min_contacts_per_sector
    return Occupancy(edges, counts, nearest, np.asarray(observed, bool), occupied,
                     cfg.roi_radius_m)
