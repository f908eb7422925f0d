"""Steering to the centre of the widest free polar gap, or stop (Section 5.3)."""

import math
from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from ipt_nav.config import Config
from ipt_nav.occupancy import Occupancy, true_runs


@dataclass(frozen=True)
class Steering:
    """Steering decision.

    Attributes:
        angle_rad: direction to head for in base_link, positive left [rad]
            (0 when stopped).
        stop: no free gap is wide enough for the robot.
        gaps: free gaps wide enough for the robot, as (low, high) bearings [rad].
        clearance_m: distance ahead to the nearest occupied sector in the robot's
            path (:func:`in_path`) [m] (+inf if none).
    """

    angle_rad: float
    stop: bool
    gaps: List[Tuple[float, float]]
    clearance_m: float = float('inf')


@dataclass(frozen=True)
class Command:
    """Velocity command in base_link (REP-103: +angular turns left).

    Attributes:
        linear_m_s: forward speed [m/s].
        angular_rad_s: yaw rate [rad/s].
        stop: the command is a deliberate stop.
    """

    linear_m_s: float
    angular_rad_s: float
    stop: bool


STOP = Command(0.0, 0.0, True)


def min_gap_rad(cfg: Config) -> float:
    """Angle subtended by the robot width at the ROI radius [rad]."""
    return 2.0 * math.asin(min(1.0, cfg.robot_width_m / (2.0 * cfg.roi_radius_m)))


def free_gaps(free: np.ndarray, edges: np.ndarray) -> List[Tuple[float, float]]:
    """Return the runs of free sectors as (low, high) bearings [rad].

    Args:
        free: (S,) bool per sector.
        edges: (S+1,) sector boundaries [rad].
    """
    return [(float(edges[a]), float(edges[b])) for a, b in zip(*true_runs(free))]


def in_path(xy: np.ndarray, cfg: Config) -> np.ndarray:
    """Which points lie ahead in the robot's path: (N,) bool of (N, 2) base_link points [m].

    Ahead of the body's front (half ``robot_length_m`` from base_link) the path is the
    corridor within ``obstacle_inflation_m`` of the straight-ahead line, and at least half
    the robot's width; beside the body (0 < x up to its front) it is only the body's half
    width, since driving straight on passes anything further aside.
    """
    x, y = xy[:, 0], np.abs(xy[:, 1])
    # The body's half width holds ahead of the front too: the corridor is at least that.
    return (x > 0.0) & ((y < 0.5 * cfg.robot_width_m) |
                        ((x > 0.5 * cfg.robot_length_m) & (y < cfg.obstacle_inflation_m)))


def corridor_clearance_m(occupancy: Occupancy, cfg: Config) -> float:
    """Forward distance to the nearest occupied sector in the robot's path [m].

    Each occupied sector counts at its range and its bearing nearest straight ahead, when
    :func:`in_path` counts that point; +inf when no sector does.
    """
    edges = occupancy.sector_edges_rad
    occupied = np.flatnonzero(occupancy.occupied)
    # The occupied sectors' bearings nearest straight ahead.
    b = np.minimum(np.maximum(edges[occupied], 0.0), edges[occupied + 1])
    r = occupancy.nearest_m[occupied]
    xy = np.column_stack((r * np.cos(b), r * np.sin(b)))
    return float(np.min(xy[in_path(xy, cfg), 0], initial=np.inf))


def steer(occupancy: Occupancy, cfg: Config) -> Steering:
    """Choose a heading inside a free gap at least as wide as the robot, or stop.

    ``steering_rule`` 'widest' heads for the centre of the widest gap (the
    paper; ties go to the centre nearest straight ahead); 'nearest' keeps the
    heading closest to straight ahead that stays half the robot's gap angle
    inside a gap, so the robot only turns as much as an obstacle requires.
    """
    need = min_gap_rad(cfg)
    gaps = [g for g in free_gaps(~occupancy.blocked, occupancy.sector_edges_rad)
            if g[1] - g[0] >= need - 1e-9]
    clearance = corridor_clearance_m(occupancy, cfg)
    if not gaps:
        return Steering(0.0, True, [], clearance)
    if cfg.steering_rule == 'widest':
        best = max(gaps, key=lambda g: (round(g[1] - g[0], 9), -abs(g[0] + g[1])))
        return Steering(0.5 * (best[0] + best[1]), False, gaps, clearance)
    inner = [(g[0] + 0.5 * need, g[1] - 0.5 * need) for g in gaps]
    headings = [min(max(0.0, lo), hi) if lo <= hi else 0.5 * (lo + hi) for lo, hi in inner]
    best = min(range(len(gaps)), key=lambda i: (round(abs(headings[i]), 9),
                                                -(gaps[i][1] - gaps[i][0])))
    return Steering(headings[best], False, gaps, clearance)


def command(steering: Steering, cfg: Config) -> Command:
    """Yaw rate proportional to the steering angle, or stop.

    The forward speed is ``linear_speed_m_s`` scaled down linearly with the
    steering angle to ``min_speed_fraction`` of it at 90 degrees, so that sharp
    turns happen nearly on the spot while still giving parallax.
    """
    if steering.stop:
        return STOP
    w = float(np.clip(cfg.steer_gain * steering.angle_rad, -cfg.max_angular_rad_s,
                      cfg.max_angular_rad_s))
    share = 1.0 - (1.0 - cfg.min_speed_fraction) * min(1.0, abs(steering.angle_rad) / (np.pi / 2))
    return Command(cfg.linear_speed_m_s * share, w, False)
