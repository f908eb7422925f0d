"""Wheel odometry of a differential drive and its first-order covariance.

The pose integrates wheel increments with the midpoint rule. Its covariance
follows the error model of the simulated encoders: a random relative error of
each increment (independent from increment to increment) and a constant
relative scale error per wheel (the same over the whole run, so it is carried
as the pose's sensitivity to the two scale errors, not summed as noise).
"""

import math
from typing import Sequence, Tuple

import numpy as np

# Variance given to the dimensions wheel odometry does not observe (z, roll, pitch;
# lateral, vertical and roll/pitch rates) [m^2, rad^2, (m/s)^2, (rad/s)^2].
UNOBSERVED_VARIANCE = 1e6
POSE_DIMS = (0, 1, 5)       # x, y, yaw in ROS's (x, y, z, rot x, rot y, rot z) order
TWIST_DIMS = (0, 5)         # linear x, angular z


def covariance_6x6(cov: np.ndarray, dims: Sequence[int]) -> np.ndarray:
    """Embed a covariance of some of the six ROS dimensions into a row-major (36,) array.

    Args:
        cov: (k, k) covariance of the dimensions ``dims`` (k = len(dims)).
        dims: their indices in (x, y, z, rot x, rot y, rot z).

    Returns:
        (36,) float64, the other dimensions uncorrelated with UNOBSERVED_VARIANCE.
    """
    full = np.diag(np.full(6, UNOBSERVED_VARIANCE))
    full[np.ix_(dims, dims)] = cov
    return full.ravel()


class WheelOdometry:
    """Pose of base_link in odom from wheel increments, with its covariance.

    Attributes:
        pose: (x [m], y [m], yaw [rad]).

    Args:
        start: initial pose (x [m], y [m], yaw [rad]), known exactly.
        track_m: distance between the wheels [m].
        noise_frac: std of the random relative error of each increment [-].
        bias_frac: std of the constant relative scale error of each wheel [-].
    """

    def __init__(self, start: Sequence[float], track_m: float, noise_frac: float,
                 bias_frac: float):
        self.pose = tuple(float(v) for v in start)
        self.track_m, self.noise_frac, self.bias_frac = track_m, noise_frac, bias_frac
        self._random_cov = np.zeros((3, 3))
        self._bias_jac = np.zeros((3, 2))      # d pose / d (left, right) scale error

    def update(self, d_left_m: float, d_right_m: float) -> None:
        """Integrate one pair of measured wheel increments [m]."""
        T = self.track_m
        ds, dth = (d_left_m + d_right_m) / 2.0, (d_right_m - d_left_m) / T
        x, y, th = self.pose
        mid = th + dth / 2.0
        c, s = math.cos(mid), math.sin(mid)
        self.pose = (x + ds * c, y + ds * s, math.atan2(math.sin(th + dth), math.cos(th + dth)))
        F = np.array([[1.0, 0.0, -ds * s], [0.0, 1.0, ds * c], [0.0, 0.0, 1.0]])
        k = ds / (2.0 * T)
        G = np.array([[c / 2.0 + k * s, c / 2.0 - k * s],
                      [s / 2.0 - k * c, s / 2.0 + k * c],
                      [-1.0 / T, 1.0 / T]])
        d = np.array([d_left_m, d_right_m])
        Gn = G * (self.noise_frac * d)
        self._random_cov = F @ self._random_cov @ F.T + Gn @ Gn.T
        self._bias_jac = F @ self._bias_jac + G * d

    def covariance(self) -> np.ndarray:
        """Return the (3, 3) covariance of (x, y, yaw) [m^2, m rad, rad^2]."""
        return self._random_cov + self.bias_frac ** 2 * self._bias_jac @ self._bias_jac.T

    def twist_covariance(self, v_left_m_s: float, v_right_m_s: float) -> np.ndarray:
        """Return the (2, 2) covariance of (v, w) from wheel speeds [m/s] (scale error only)."""
        J = np.array([[v_left_m_s / 2.0, v_right_m_s / 2.0],
                      [-v_left_m_s / self.track_m, v_right_m_s / self.track_m]])
        return self.bias_frac ** 2 * J @ J.T

    def covariances(self, v_left_m_s: float, v_right_m_s: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return the (36,) pose and twist covariances of a nav_msgs/Odometry."""
        return (covariance_6x6(self.covariance(), POSE_DIMS),
                covariance_6x6(self.twist_covariance(v_left_m_s, v_right_m_s), TWIST_DIMS))
