"""Steering to the centre of the widest free polar gap, or stop (Section 5.3)."""

import math
from dataclasses import dataclass
from typing import List, Tuple

import numpy as np

from ipt_nav.config import Config
from ipt_nav.occupancy import Occupancy


@dataclass(frozen=True)
class Steering:
    """Steering decision.

    Attributes:
        angle_rad: direction to head for in base_link, positive left [rad]
            (0 when stopped).
        stop: no free gap is wide enough for the robot.
        gaps: free gaps wide enough for the robot, as (low, high) bearings [rad].
    """

    angle_rad: float
    stop: bool
    gaps: List[Tuple[float, float]]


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
    """Runs of free sectors as (low, high) bearings [rad].

    Args:
        free: (S,) bool per sector.
        edges: (S+1,) sector boundaries [rad].
    """
    padded = np.concatenate(([False], free, [False])).astype(np.int8)
    change = np.flatnonzero(np.diff(padded))
    return [(float(edges[a]), float(edges[b])) for a, b in zip(change[::2], change[1::2])]


def steer(occupancy: Occupancy, cfg: Config) -> Steering:
    """Head for the centre of the widest unblocked gap at least as wide as the robot.

    Ties go to the gap whose centre is nearest straight ahead.
    """
    gaps = [g for g in free_gaps(~occupancy.blocked, occupancy.sector_edges_rad)
            if g[1] - g[0] >= min_gap_rad(cfg) - 1e-9]
    if not gaps:
        return Steering(0.0, True, [])
    best = max(gaps, key=lambda g: (round(g[1] - g[0], 9), -abs(g[0] + g[1])))
    return Steering(0.5 * (best[0] + best[1]), False, gaps)


def command(steering: Steering, cfg: Config) -> Command:
    """Forward speed with a yaw rate proportional to the steering angle, or stop."""
    if steering.stop:
        return STOP
    w = float(np.clip(cfg.steer_gain * steering.angle_rad, -cfg.max_angular_rad_s,
                      cfg.max_angular_rad_s))
    return Command(cfg.linear_speed_m_s, w, False)
