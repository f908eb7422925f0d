"""Pinhole camera with plumb-bob distortion, mounted on base_link.

Frames: base_link is REP-103 (x forward, y left, z up, origin on the floor
under the robot centre); the camera optical frame is REP-103's ``_optical``
convention (x right, y down, z forward). Pixels ``(u, v)`` have their origin at
the top-left pixel centre, u to the right, v down.
"""

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Optional, Union

import cv2
import numpy as np

from ipt_nav.config import Config

# Iterations of cv2.undistortPoints: its default 5 leave 0.2 px at wide-angle corners.
UNDISTORT_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-9)

# Columns are the optical axes (x right, y down, z forward) expressed in a
# forward-left-up frame with no pitch or yaw.
_R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0],
                            [-1.0, 0.0, 0.0],
                            [0.0, -1.0, 0.0]])


def undistort_points(uv: np.ndarray, K: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """(N, 1, 2) normalized undistorted coordinates of (N, 1, 2) float64 pixels [px].

    :data:`UNDISTORT_CRITERIA`'s iterations, in OpenCV 5 (a keyword of undistortPoints)
    and 4 (undistortPointsIter: rosdep's python3-opencv 4.6 on a ROS robot).
    """
    if hasattr(cv2, 'undistortPointsIter'):
        return cv2.undistortPointsIter(uv, K, dist, None, None, UNDISTORT_CRITERIA)
    return cv2.undistortPoints(uv, K, dist, criteria=UNDISTORT_CRITERIA)


def rot_z(angle_rad: float) -> np.ndarray:
    """Return the 3x3 rotation about z by ``angle_rad`` (counter-clockwise)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_y(angle_rad: float) -> np.ndarray:
    """Return the 3x3 rotation about y by ``angle_rad`` (positive tilts x down)."""
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class IntrinsicsMismatch(ValueError):
    """Intrinsics that do not scale to the image by one factor (:meth:`Intrinsics.scaled_to`)."""


@dataclass(frozen=True)
class UnusableCameraInfo:
    """A CameraInfo that gives no usable camera (another lens model, a malformed K or D).

    Handed to :meth:`ipt_nav.pipeline.Pipeline.set_intrinsics` in place of intrinsics, it
    stops every frame with ``bad_camera_info`` until usable intrinsics (or None) come.

    Attributes:
        reason: what is wrong with it, for the frames' reason.
    """

    reason: str


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of the delivered image.

    Attributes:
        K: (3, 3) float64 camera matrix [px].
        dist: (n,) float64 distortion coefficients in OpenCV order (k1, k2, p1, p2[, k3 ...]):
            plumb_bob (4 or 5) or rational_polynomial (8, 12 or 14).
        width, height: image size [px].
    """

    K: np.ndarray
    dist: np.ndarray
    width: int
    height: int

    @classmethod
    def from_config(cls, cfg: Config, width: int, height: int) -> 'Intrinsics':
        """Intrinsics from focal length, pixel pitch and down-sampling factor.

        f [px] = focal_length_mm / (pixel_size_um * 1e-3 * downsample_factor);
        a negative principal point means (width/2, height/2), the image centre of
        the paper's Fig. 3 and eq. (10) (so its horizon row at 256x192 is 64.3:
        "v < 65"). With pixel centres at integer coordinates, as in CameraInfo,
        the centre is half a pixel up and left of it; a calibrated camera sets
        the principal point or sends CameraInfo.
        """
        f_px = cfg.focal_length_mm / (cfg.pixel_size_um * 1e-3 * cfg.downsample_factor)
        cx = cfg.principal_point_x_px if cfg.principal_point_x_px >= 0 else width / 2.0
        cy = cfg.principal_point_y_px if cfg.principal_point_y_px >= 0 else height / 2.0
        K = np.array([[f_px, 0.0, cx], [0.0, f_px, cy], [0.0, 0.0, 1.0]])
        return cls(K, np.asarray(cfg.distortion_coeffs, float), int(width), int(height))

    @cached_property
    def has_distortion(self) -> bool:
        """True when any distortion coefficient is non-zero."""
        return bool(np.any(self.dist != 0.0))

    def same_as(self, other: Optional['Intrinsics']) -> bool:
        """Return True when ``other`` has the same size, camera matrix and distortion."""
        return other is not None and (self.width, self.height) == (other.width, other.height) \
            and np.array_equal(self.K, other.K) and np.array_equal(self.dist, other.dist)

    def scaled_to(self, width: int, height: int) -> 'Intrinsics':
        """Return these intrinsics rescaled to an image of another size.

        Pixel centres sit at integer coordinates (as in CameraInfo and for
        ``cv2.resize``), so a pixel coordinate maps as u' = (u + 0.5) sx - 0.5.

        Raises:
            IntrinsicsMismatch: the two sizes differ by more than one resize's
                rounding from a single scale factor (a crop, or another camera's).
        """
        if (width, height) == (self.width, self.height):
            return self
        sx, sy = width / self.width, height / self.height
        if abs(sx - sy) > 0.5 / self.width + 0.5 / self.height + 1e-9:
            raise IntrinsicsMismatch(
                f'intrinsics of a {self.width}x{self.height} image do not scale to the '
                f'{width}x{height} image by one factor (x {sx:.3f}, y {sy:.3f}): is it this '
                "camera's CameraInfo, and is a crop given in its roi?")
        K = self.K.copy()
        K[0] *= sx
        K[1] *= sy
        K[0, 2] += 0.5 * sx - 0.5
        K[1, 2] += 0.5 * sy - 0.5
        return Intrinsics(K, self.dist, int(width), int(height))


# What Pipeline.set_intrinsics takes: intrinsics, None (the lens parameters) or a refusal.
CameraSpec = Union[Intrinsics, None, UnusableCameraInfo]


def mount_rotation(cfg: Config) -> np.ndarray:
    """Return R_base_optical (3, 3): optical-frame vectors to base_link."""
    return rot_z(cfg.camera_yaw_rad) @ rot_y(cfg.camera_pitch_rad) @ _R_BODY_OPTICAL


def mount_translation(cfg: Config) -> np.ndarray:
    """Return the optical centre in base_link (3,) [m]."""
    return np.array([cfg.camera_x_m, cfg.camera_y_m, cfg.camera_height_m])


class CameraModel:
    """Intrinsics plus the mount on base_link.

    Args:
        intrinsics: the delivered image's intrinsics.
        cfg: the mount parameters (``camera_*``) are read from it.
    """

    def __init__(self, intrinsics: Intrinsics, cfg: Config):
        self.intrinsics = intrinsics
        self.R_base_cam = mount_rotation(cfg)
        self.t_base_cam = mount_translation(cfg)

    @property
    def width(self) -> int:
        """Image width [px]."""
        return self.intrinsics.width

    @property
    def height(self) -> int:
        """Image height [px]."""
        return self.intrinsics.height

    def rays_optical(self, uv: np.ndarray) -> np.ndarray:
        """Undistort pixels to viewing directions in the optical frame.

        Args:
            uv: (N, 2) distorted pixel coordinates [px].
        Returns:
            (N, 3) float64 ``(x/z, y/z, 1)`` (undistorted, unitless).
        """
        uv = np.asarray(uv, np.float64).reshape(-1, 2)
        rays = np.ones((len(uv), 3))
        K = self.intrinsics.K
        if not self.intrinsics.has_distortion:
            rays[:, 0] = (uv[:, 0] - K[0, 2]) / K[0, 0]
            rays[:, 1] = (uv[:, 1] - K[1, 2]) / K[1, 1]
        elif len(uv):
            rays[:, :2] = undistort_points(uv.reshape(-1, 1, 2), K,
                                           self.intrinsics.dist).reshape(-1, 2)
        return rays

    def normalized(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) float64 normalized coordinates ``(x/z, y/z)`` of (N, 2) distorted pixels [px].

        The coordinates are undistorted, in the optical frame (unitless).
        """
        return self.rays_optical(uv)[:, :2]

    def rays_base(self, uv: np.ndarray) -> np.ndarray:
        """Return (N, 3) float64 viewing directions in base_link (not unit length).

        ``uv``: (N, 2) distorted pixels [px].
        """
        return self.rays_optical(uv) @ self.R_base_cam.T

    def project_base(self, points: np.ndarray):
        """Project base_link points into the image.

        Args:
            points: (N, 3) points in base_link [m].
        Returns:
            uv: (N, 2) float64 distorted pixels [px] (NaN behind the camera, and with distortion
                beyond the field the image border spans);
            in_image: (N,) bool, in front of the camera and inside the image.
        """
        points = np.asarray(points, np.float64).reshape(-1, 3)
        cam = (points - self.t_base_cam) @ self.R_base_cam
        front = cam[:, 2] > 1e-9
        if self.intrinsics.has_distortion:
            # The distortion polynomial folds rays far outside the view back into it.
            front &= np.sum(cam[:, :2] ** 2, axis=1) <= self._largest_radius_sq * cam[:, 2] ** 2
        uv = np.full((len(points), 2), np.nan)
        if np.any(front):
            img, _ = cv2.projectPoints(cam[front].reshape(-1, 1, 3), np.zeros(3), np.zeros(3),
                                       self.intrinsics.K, self.intrinsics.dist)
            uv[front] = img.reshape(-1, 2)
        with np.errstate(invalid='ignore'):
            in_image = front & (uv[:, 0] >= -0.5) & (uv[:, 0] <= self.width - 0.5) & \
                (uv[:, 1] >= -0.5) & (uv[:, 1] <= self.height - 0.5)
        return uv, in_image

    def horizon_row(self) -> float:
        """Row of the horizon (eq. 10) at the principal column [px].

        Rays of rows above it point level or upwards (lambda < 0 in eq. 8).
        With distortion, -inf when the horizon lies beyond the lens' field above
        the image (the whole image looks below it), +inf beyond it below.
        """
        return self._horizon_row

    @cached_property
    def half_fov_rad(self) -> float:
        """Half the horizontal field of view, across the principal row [rad]."""
        cy = self.intrinsics.K[1, 2]
        x = self.normalized(np.array([[-0.5, cy], [self.width - 0.5, cy]]))[:, 0]
        return 0.5 * float(np.arctan(x[1]) - np.arctan(x[0]))

    @cached_property
    def _largest_radius_sq(self) -> float:
        """Squared normalized radius of the farthest image border point from the axis."""
        w, h = self.width - 0.5, self.height - 0.5
        border = [(u, v) for u in (-0.5, w / 2, w) for v in (-0.5, h / 2, h)]
        return float(np.max(np.sum(self.normalized(np.array(border)) ** 2, axis=1))) * 1.0001

    @cached_property
    def _horizon_row(self) -> float:
        # Optical-frame direction whose base_link z vanishes at x = 0:
        # z = r20 * 0 + r21 * y + r22 = 0, with r21 = -cos(camera_pitch_rad), never 0 in the
        # pitch's range (at most 1.5 rad: |r21| >= 0.07).
        r = self.R_base_cam[2]
        y_n = -r[2] / r[1]
        K = self.intrinsics.K
        if not self.intrinsics.has_distortion:
            return float(K[1, 1] * y_n + K[1, 2])
        uv, _ = self.project_base(self.t_base_cam + self.R_base_cam @ np.array([0.0, y_n, 1.0]))
        if np.isnan(uv[0, 1]):              # beyond the lens' field: above or below the image
            return -math.inf if y_n < 0 else math.inf
        return float(uv[0, 1])


def camera_model(cfg: Config, width: int, height: int,
                 intrinsics: Optional[Intrinsics] = None) -> CameraModel:
    """Camera model for a ``width`` x ``height`` image.

    ``intrinsics`` (for instance from CameraInfo) is used when given and
    ``cfg.use_camera_info`` is set, rescaled if the image size differs;
    otherwise the lens parameters of ``cfg`` are used.

    Raises:
        IntrinsicsMismatch: see :meth:`Intrinsics.scaled_to`.
    """
    if intrinsics is not None and cfg.use_camera_info:
        return CameraModel(intrinsics.scaled_to(width, height), cfg)
    return CameraModel(Intrinsics.from_config(cfg, width, height), cfg)
