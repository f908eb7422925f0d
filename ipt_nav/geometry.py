"""Floor back-projection (eqs. 2-3, 5-8), generalised to any camera pose.

World frame: the odometry frame (REP-103, z up, floor at z = 0). A robot pose
is ``(x [m], y [m], yaw [rad])`` of base_link in that frame.
"""

import math
from functools import lru_cache
from typing import Tuple

import numpy as np

from ipt_nav.camera import CameraModel, rot_z

Pose2D = Tuple[float, float, float]

# Yaw refinement (:func:`yaw_correction`): grid size, per-feature cap of the cost [mm] and the
# reach of the features it weighs [m].
YAW_STEPS = 81
YAW_CAP_MM = 20.0
YAW_MAX_RANGE_M = 3.0
# The turn fit of the static-camera test (:func:`epipolar_turn`): its second pass leaves out
# points farther from their epipolar line than TURN_CUT times the median distance; a turn is
# taken out only when known to TURN_SIGMA_RAD (the root of the summed variances of its three
# components, from the spread of the points about their lines).
TURN_CUT = 4.0
TURN_SIGMA_RAD = 0.002


def wrap_angle(angle_rad):
    """Wrap an angle (float or array) into [-pi, pi) [rad]."""
    return (angle_rad + np.pi) % (2.0 * np.pi) - np.pi


def camera_pose(camera: CameraModel, pose: Pose2D) -> Tuple[np.ndarray, np.ndarray]:
    """Compose a base_link pose with the camera mount.

    Returns:
        R_world_cam: (3, 3) optical-frame vectors to world.
        C_world: (3,) optical centre in the world [m].
    """
    x, y, yaw = pose
    R_wb = rot_z(yaw)
    return R_wb @ camera.R_base_cam, R_wb @ camera.t_base_cam + np.array([x, y, 0.0])


def floor_points(rays_world: np.ndarray, centre_world: np.ndarray):
    """Intersect rays with the floor plane z = 0 (eqs. 5 and 8).

    Args:
        rays_world: (N, 3) ray directions in the world (any length).
        centre_world: (3,) ray origin, the optical centre [m].
    Returns:
        xy: (N, 2) floor intersections [m]; NaN where lambda <= 0 (the ray
            points level or up, so the point lies above the camera plane).
        lam: (N,) lambda of eq. 8 for each ray (unit of the ray length);
            -inf where the ray points level or up.
    """
    rays_world = np.asarray(rays_world, np.float64).reshape(-1, 3)
    dz = rays_world[:, 2]
    xy = np.empty((len(dz), 2))
    with np.errstate(divide='ignore', invalid='ignore'):
        lam = np.where(dz < 0.0, -centre_world[2] / dz, -np.inf)
        scale = np.where(lam > 0.0, lam, np.nan)       # NaN rows: no floor point
        np.multiply(rays_world[:, 0], scale, out=xy[:, 0])
        np.multiply(rays_world[:, 1], scale, out=xy[:, 1])
    xy += centre_world[:2]
    return xy, lam


def backproject_to_floor(camera: CameraModel, uv: np.ndarray, pose: Pose2D):
    """Back-project pixels onto the floor from a robot pose (eqs. 2-3).

    Args:
        camera: camera model (intrinsics and mount).
        uv: (N, 2) distorted pixel coordinates [px].
        pose: base_link pose in the world.
    Returns:
        xy: (N, 2) world floor coordinates [m], NaN above the horizon.
        lam: (N,) lambda (> 0 below the horizon, -inf above it).
    """
    return rays_to_floor(camera, camera.rays_optical(uv), pose)


def rays_to_floor(camera: CameraModel, rays: np.ndarray, pose: Pose2D):
    """:func:`backproject_to_floor` of (N, 3) optical-frame rays (``camera.rays_optical``)."""
    R_wc, C_w = camera_pose(camera, pose)
    return floor_points(rays @ R_wc.T, C_w)


def triangulate(camera: CameraModel, uv1: np.ndarray, pose1: Pose2D, uv2: np.ndarray,
                pose2: Pose2D):
    """Midpoint triangulation of (N, 2) pixel pairs seen from two robot poses.

    Args:
        uv1, uv2: (N, 2) distorted pixels [px] of the same points in the images
            taken at ``pose1`` and ``pose2`` (base_link poses in the world).
    Returns:
        points: (N, 3) world points [m], NaN where the rays are parallel or the
            point lies behind either camera.
        parallax_rad: (N,) angle between the two rays [rad].
    """
    uv1, uv2 = (np.asarray(uv, np.float64).reshape(-1, 2) for uv in (uv1, uv2))
    rays = camera.rays_optical(np.concatenate((uv1, uv2)))
    n = len(uv1)                            # unequal lengths raise in triangulate_rays
    return triangulate_rays(camera, rays[:n], pose1, rays[n:], pose2)


def triangulate_rays(camera: CameraModel, rays1: np.ndarray, pose1: Pose2D, rays2: np.ndarray,
                     pose2: Pose2D):
    """:func:`triangulate` of (N, 3) optical-frame rays (``camera.rays_optical``)."""
    (R1, C1), (R2, C2) = camera_pose(camera, pose1), camera_pose(camera, pose2)
    dirs = np.empty((2, len(rays1), 3))     # unit directions of both views' rays
    np.matmul(rays1, R1.T, out=dirs[0])
    np.matmul(rays2, R2.T, out=dirs[1])
    dirs /= np.sqrt((dirs * dirs).sum(axis=2, keepdims=True))
    d1, d2 = dirs
    b = np.einsum('ij,ij->i', d1, d2)
    d, e = dirs @ (C1 - C2)
    denom = 1.0 - b ** 2
    with np.errstate(divide='ignore', invalid='ignore'):
        t1 = (b * e - d) / denom
        t2 = (e - b * d) / denom
    points = 0.5 * (C1 + t1[:, None] * d1 + C2 + t2[:, None] * d2)
    points[~((denom > 1e-12) & (t1 > 0) & (t2 > 0))] = np.nan
    return points, np.arccos(np.minimum(np.maximum(b, -1.0), 1.0))


def yaw_correction(xy1: np.ndarray, xy2: np.ndarray, centre1_xy: np.ndarray, pose2: Pose2D,
                   half_range_rad: float) -> float:
    """Correction of the second pose's yaw that best reconciles the floor projections.

    Floor points project to the same place from both poses only when the
    relative pose is right; wheel odometry's yaw is off by tenths of a degree
    between frames, which shifts far projections by centimetres. The
    correction minimises the sum of min(D, YAW_CAP_MM) over the features that project
    within YAW_MAX_RANGE_M of the first camera (mostly floor; the cap bounds
    what obstacle points add), over YAW_STEPS yaw offsets: the floor point of
    a ray rotates about the robot position with the robot (:func:`rotate_about`).

    Args:
        xy1, xy2: (N, 2) floor projections of matched features from the first
            pose and from the second, odometry, pose [m] (NaN above the horizon).
        centre1_xy: (2,) optical centre of the first view [m].
        half_range_rad: search interval [-h, h] [rad]; 0 returns 0.
    Returns:
        the yaw offset to add to ``pose2`` [rad] (0 with fewer than 8 usable features).
    """
    if half_range_rad <= 0:
        return 0.0
    with np.errstate(invalid='ignore'):
        dist = np.hypot(xy1[:, 0] - centre1_xy[0], xy1[:, 1] - centre1_xy[1])
        near = np.isfinite(xy2[:, 0]) & (dist < YAW_MAX_RANGE_M)    # dist is NaN/inf where xy1 is
    if np.count_nonzero(near) < 8:
        return 0.0
    p = np.array(pose2[:2])
    offsets, cos_t, sin_t = _yaw_grid(half_range_rad, YAW_STEPS)
    # Rotating r = xy2 - p by t about p: |p + R(t) r - xy1|^2 = a - 2 (b cos t + c sin t).
    r, q = xy2.compress(near, axis=0) - p, xy1.compress(near, axis=0) - p
    a = np.einsum('ij,ij->i', r, r) + np.einsum('ij,ij->i', q, q)
    b = np.einsum('ij,ij->i', r, q)
    c = r[:, 0] * q[:, 1] - r[:, 1] * q[:, 0]
    # (YAW_STEPS, N), in place from here on (einsum builds outer products faster than multiply).
    sq = np.einsum('i,j->ij', cos_t, b)
    sq += np.einsum('i,j->ij', sin_t, c)
    sq *= -2.0
    sq += a
    np.sqrt(np.maximum(sq, 0.0, out=sq), out=sq)
    sq *= 1000.0
    cost = np.minimum(sq, YAW_CAP_MM, out=sq).sum(axis=1)
    return float(offsets[int(np.argmin(cost))])


@lru_cache(maxsize=8)
def _yaw_grid(half_range_rad: float, steps: int):
    """Return (steps,) yaw offsets over [-h, h] [rad], their cosines and sines (read-only)."""
    offsets = np.linspace(-half_range_rad, half_range_rad, steps)
    grid = offsets, np.cos(offsets), np.sin(offsets)
    for values in grid:
        values.flags.writeable = False
    return grid


def rotate_about(xy: np.ndarray, pivot_xy, angle_rad: float) -> np.ndarray:
    """Rotate (N, 2) floor points by ``angle_rad`` about ``pivot_xy`` [m].

    ``pivot_xy`` is read as x, y: a longer sequence such as a pose from its first two entries.

    The floor projections of a view move so when its robot yaw changes by that angle.
    """
    return base_to_world(xy - np.asarray(pivot_xy, np.float64)[:2],
                         (pivot_xy[0], pivot_xy[1], angle_rad))


def discrepancy_mm(xy1: np.ndarray, xy2: np.ndarray) -> np.ndarray:
    """Eq. 4: distance between two floor projections of each feature.

    Args:
        xy1, xy2: (N, 2) floor points from the first and second pose [m].
    Returns:
        (N,) discrepancy D [mm]; NaN where either projection is undefined.
    """
    return 1000.0 * np.hypot(xy2[:, 0] - xy1[:, 0], xy2[:, 1] - xy1[:, 1])


def signed_discrepancy_mm(xy1: np.ndarray, xy2: np.ndarray, motion_xy: np.ndarray) -> np.ndarray:
    """Component of the floor-projection shift that points against the camera motion.

    A static point at height h projects onto the floor at C + (P - C) Z0 / (Z0 - h)
    from a camera centre C at height Z0, so between two views its projection
    moves by -(C2 - C1) h / (Z0 - h): backwards for points above the floor,
    forwards for mirror images below it, not at all on the floor.

    Args:
        xy1, xy2: (N, 2) floor points from the first and second pose [m].
        motion_xy: (2,) horizontal displacement of the optical centre [m].
    Returns:
        (N,) signed discrepancy [mm]; positive for points above the floor.
    """
    unit = np.asarray(motion_xy, np.float64) / max(float(np.hypot(*motion_xy)), 1e-12)
    return -1000.0 * ((xy2 - xy1) @ unit)


def floor_gradient_mm_per_px(camera: CameraModel, uv: np.ndarray, pose: Pose2D,
                             direction_xy: np.ndarray, step_px: float = 0.5) -> np.ndarray:
    """Shift of the floor projection along a unit floor direction per pixel of image motion.

    Args:
        uv: (N, 2) pixels [px]; pose: robot pose of that image.
        direction_xy: (2,) unit vector on the floor (world frame).
    Returns:
        (N, 2) derivatives with respect to u and v [mm/px] (central differences;
        NaN where a neighbour does not reach the floor).
    """
    uv = np.asarray(uv, np.float64).reshape(-1, 2)
    offsets = np.array([[step_px, 0.0], [-step_px, 0.0], [0.0, step_px], [0.0, -step_px]])
    xy, _ = backproject_to_floor(camera, (uv[:, None, :] + offsets).reshape(-1, 2), pose)
    along = 1000.0 * (xy @ np.asarray(direction_xy, np.float64)).reshape(-1, 4)
    return np.column_stack((along[:, 0] - along[:, 1], along[:, 2] - along[:, 3])) / (2 * step_px)


def floor_flow_ratio(camera: CameraModel, rays1: np.ndarray, xy1: np.ndarray, pose1: Pose2D,
                     rays2: np.ndarray, pose2: Pose2D, min_flow_px: float = 1.0,
                     percentile: float = 50.0, max_turn_rad: float = 0.0) -> Tuple[float, int]:
    """How far matched features moved, as a share of the motion the odometry predicts.

    Each feature below the horizon in the first view is taken as a floor point and
    carried into the second view: ``e`` its predicted image motion, ``o`` the observed
    one (both in undistorted coordinates), ``o.e / e.e`` its share. Static points above the
    floor are nearer along their ray than the floor and move more (driving ahead, about
    Z0 / (Z0 - h)); a camera that did not move while the odometry did (wheels slipping, a
    frozen camera) gives about 0.

    A camera that also tilts between the frames (vibration, a body rocking on slipping
    wheels) adds a few pixels of motion that shares alone take for parallax. With
    ``max_turn_rad`` the second view's turn against the odometry is fitted first
    (:func:`epipolar_turn`); when it is at most that large, it is taken out of ``o``, and
    both motions are measured from where the odometry's rotation alone carries each ray
    (its point at infinity), so that only motion along the epipolar lines counts. A larger
    turn (the odometry turned, the camera did not), or one the points do not pin down to
    ``TURN_SIGMA_RAD`` (few of them, in a small part of the view: a wrong tilt moves them
    along their lines), leaves the shares as they are.

    Args:
        rays1, rays2: (N, 3) optical-frame rays of the matched pixels of the two views
            (:meth:`CameraModel.rays_optical`: undistorted, z = 1).
        xy1: (N, 2) world floor points of ``rays1`` from the first view's pose
            (:func:`rays_to_floor`; NaN above the horizon) [m].
        pose1, pose2: the robot poses of the two views (odometry).
        min_flow_px: features predicted to move less are not counted (in units of the
            focal length fx) [px].
        percentile: which of the shares to return [%]: the lower nearest rank (50: the median).
        max_turn_rad: the largest fitted turn taken out [rad]; 0 fits none.
    Returns:
        That share [-] (NaN where no feature counts) and how many features count.
    """
    R_wc2, C2 = camera_pose(camera, pose2)
    seen = (np.hstack((xy1, np.zeros((len(xy1), 1)))) - C2) @ R_wc2     # view 2 optical frame
    f_px = camera.intrinsics.K[0, 0]
    origin, observed = rays1[:, :2], rays2[:, :2]
    if max_turn_rad > 0 and len(rays1):
        R_wc1, C1 = camera_pose(camera, pose1)
        far = rays1 @ (R_wc1.T @ R_wc2)         # the first view's rays in the second's frame
        far = far[:, :2] / far[:, 2:]
        turn, shift, sigma = epipolar_turn(observed, far, (C1 - C2) @ R_wc2)
        if turn @ turn <= max_turn_rad ** 2 and sigma <= TURN_SIGMA_RAD:
            origin, observed = far, observed + shift
    with np.errstate(invalid='ignore', divide='ignore'):
        e = seen[:, :2] / seen[:, 2:] - origin
        ee = np.einsum('ij,ij->i', e, e)
        # NaN (above the horizon) and points behind the second camera do not count.
        counted = (ee >= (min_flow_px / f_px) ** 2) & (seen[:, 2] > 0)
    n = int(counted.sum())
    if not n:
        return float('nan'), 0
    share = np.einsum('ij,ij->i', (observed - origin)[counted], e[counted]) / ee[counted]
    k = int(percentile / 100.0 * (n - 1))
    return float(np.partition(share, k)[k]), n


def epipolar_turn(x2: np.ndarray, far: np.ndarray,
                  centre1: np.ndarray) -> Tuple[np.ndarray, np.ndarray, float]:
    """Small rotation of the second view that puts its points on their epipolar lines.

    A static point on a ray of the first view shows in the second on the line from the
    epipole (the first optical centre seen from the second) through the ray's point at
    infinity: where along it depends on the point's depth, the distance across it only on a
    turn of the second view (a rotation omega moves a point x by J(x) omega, to first
    order). Least squares of those distances, then again without the points left farther
    from their line than TURN_CUT times the median distance (mismatches).

    Args:
        x2: (N, 2) the points in the second view, normalised (undistorted, z = 1).
        far: (N, 2) the points at infinity of their first-view rays there (in front of the
            second view: a small turn).
        centre1: (3,) the first optical centre in the second view's optical frame [m].
    Returns:
        omega: (3,) the rotation vector [rad] in the second view's optical frame (0 in
            directions that no point tells, as when the centres coincide).
        shift: (N, 2) J(x2) omega, what it moves each point (normalised).
        sigma: the root of the summed variances of omega's components [rad], from the
            points' spread about their lines (inf with 3 or fewer points left in the fit).
    """
    x, y = x2[:, 0], x2[:, 1]
    xy = x * y
    # J(x2) of rays turned by omega x ray: d(x, y) / d(omega), (N, 2, 3).
    jac = np.empty((len(x2), 2, 3))
    jac[:, 0, 0], jac[:, 0, 1], jac[:, 0, 2] = -xy, 1.0 + x * x, -y
    jac[:, 1, 0], jac[:, 1, 1], jac[:, 1, 2] = -1.0 - y * y, xy, x
    line = centre1[2] * far - centre1[:2]           # each epipolar line's direction
    across = line[:, ::-1] * [-1.0, 1.0]            # unit normals (0: the line has no direction)
    across /= np.maximum(np.sqrt(np.einsum('ij,ij->i', line, line)), 1e-300)[:, None]
    gap = np.einsum('ij,ij->i', across, x2 - far)   # distance from the line
    a = np.einsum('ij,ijk->ik', across, jac)        # its change per omega

    def fit(weight):
        aw = a * weight[:, None]
        normal = aw.T @ a
        normal.flat[::4] += 1e-12
        inverse = np.linalg.inv(normal)
        return -inverse @ (aw.T @ gap), inverse

    left = np.abs(gap + a @ fit(np.ones(len(x2)))[0])
    kept = left <= TURN_CUT * np.median(left)
    omega, inverse = fit(kept)
    dof = int(kept.sum()) - 3
    left = (gap + a @ omega)[kept]
    sigma = math.sqrt(left @ left / dof * np.trace(inverse)) if dof > 0 else math.inf
    return omega, (jac.reshape(-1, 3) @ omega).reshape(-1, 2), sigma


def world_to_base(xy: np.ndarray, pose: Pose2D) -> np.ndarray:
    """Express (N, 2) world floor points in base_link at ``pose`` [m]."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    dx, dy = xy[:, 0] - x, xy[:, 1] - y
    out = np.empty_like(xy)
    out[:, 0] = c * dx + s * dy
    out[:, 1] = -s * dx + c * dy
    return out


def base_to_world(xy_base: np.ndarray, pose: Pose2D) -> np.ndarray:
    """Express (N, 2) base_link floor points at ``pose`` in the world [m]."""
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    p = np.asarray(xy_base, np.float64).reshape(-1, 2)
    px, py = p[:, 0], p[:, 1]
    out = np.empty_like(p)
    out[:, 0] = x + c * px - s * py
    out[:, 1] = y + s * px + c * py
    return out


def range_bearing(xy_base: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Eq. 16 in base_link: range [m] and bearing [rad, positive left] of (N, 2) points."""
    xy_base = np.asarray(xy_base, np.float64).reshape(-1, 2)
    return np.hypot(xy_base[:, 0], xy_base[:, 1]), np.arctan2(xy_base[:, 1], xy_base[:, 0])
