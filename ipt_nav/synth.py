"""Exact, deterministic synthetic scenes for tests and the sample bag.

A scene is a textured floor (the plane z = 0 of the world/odometry frame,
REP-103, z up) with upright boxes and cylinders standing on it and flat items
(sheets of paper) lying on it. :func:`render` ray-casts every pixel of a
:class:`~ipt_nav.camera.CameraModel` placed at a robot pose, using the camera's
own undistortion so that lens distortion in the intrinsics is honoured, and
returns the grey image together with exact per-pixel ground truth: labels
(0 nothing/sky, 1 floor including flat items, 2 obstacle) and depth along the
optical axis.

Textures are procedural and seeded (terrazzo floor, printed paper, cardboard
crates, plaster walls), evaluated at the hit point's surface coordinates in
metres, pre-filtered at several scales so that distant surfaces do not alias.
Identical inputs give bit-identical outputs.
"""

import functools
import math
from dataclasses import dataclass
from typing import Dict, Optional, Sequence, Tuple

import cv2
import numpy as np

from ipt_nav.camera import CameraModel, camera_model
from ipt_nav.config import Config
from ipt_nav.geometry import Pose2D, camera_pose

LABEL_NONE = 0
LABEL_FLOOR = 1
LABEL_OBSTACLE = 2

TEXTURES = ('terrazzo', 'paper', 'crate', 'plaster')

_TEX_SIZE = {'terrazzo': 512, 'paper': 256, 'crate': 256, 'plaster': 256}  # texels per side
# Albedo range each texture is stretched to (paper keeps its own levels).
_TEX_RANGE = {'terrazzo': (0.0, 1.0), 'crate': (0.05, 0.95), 'plaster': (0.5, 0.85)}
_MIP_LEVELS = 6                          # pre-blurred copies, level k ~ 2**k texels
_REMAP_COLS = 1024                       # cv2.remap maps must stay below 32767 per side
_LIGHT = np.array([-0.45, 0.35, 0.82])   # direction towards the light in the world
_LIGHT = _LIGHT / np.linalg.norm(_LIGHT)
_AMBIENT = 0.5                           # shade of a face turned away from the light [-]


@dataclass(frozen=True)
class Box:
    """An upright box standing on the floor.

    Attributes:
        x_m, y_m: centre of the footprint in the world [m].
        yaw_rad: rotation of the length axis from world x [rad].
        length_m, width_m, height_m: extents along its own x, y and z [m].
        texture_seed: seed of its procedural texture.
        texture: one of :data:`TEXTURES` (walls look best with 'plaster').
        texture_scale_m: side of one texture tile on its faces [m].
    """

    x_m: float
    y_m: float
    yaw_rad: float
    length_m: float
    width_m: float
    height_m: float
    texture_seed: int = 0
    texture: str = 'crate'
    texture_scale_m: float = 0.5


@dataclass(frozen=True)
class Cylinder:
    """An upright cylinder (column) standing on the floor.

    Attributes:
        x_m, y_m: axis position in the world [m].
        radius_m, height_m: size [m].
        texture_seed, texture, texture_scale_m: as for :class:`Box`.
    """

    x_m: float
    y_m: float
    radius_m: float
    height_m: float
    texture_seed: int = 0
    texture: str = 'crate'
    texture_scale_m: float = 0.5


@dataclass(frozen=True)
class FlatItem:
    """A flat sheet (paper) lying on the floor; it is floor (label 1).

    Attributes:
        x_m, y_m: centre in the world [m].
        yaw_rad: rotation of its length axis from world x [rad].
        length_m, width_m: size [m]; the texture covers the sheet exactly once.
        texture_seed, texture: its procedural texture (default printed paper).
    """

    x_m: float
    y_m: float
    yaw_rad: float
    length_m: float
    width_m: float
    texture_seed: int = 0
    texture: str = 'paper'


@dataclass(frozen=True)
class Scene:
    """Everything :func:`render` draws.

    Attributes:
        boxes, cylinders: obstacles (label 2); walls are big boxes
            (see :func:`room_walls`).
        flat_items: sheets on the floor (label 1), later ones on top.
        floor_seed: seed of the floor's terrazzo texture.
        floor_scale_m: side of one floor texture tile [m].
        sky_gray: grey level where a ray hits nothing [0-255].
    """

    boxes: Sequence[Box] = ()
    cylinders: Sequence[Cylinder] = ()
    flat_items: Sequence[FlatItem] = ()
    floor_seed: int = 0
    floor_scale_m: float = 2.0
    sky_gray: float = 190.0


@dataclass(frozen=True)
class Render:
    """Output of :func:`render`, all (H, W) at the camera's image size.

    Attributes:
        gray: uint8 image.
        labels: uint8 0 nothing (sky), 1 floor (flat items included), 2 obstacle,
            evaluated at each pixel centre.
        depth: float32 depth along the optical axis (optical-frame z) at each
            pixel centre [m]; +inf where the ray hits nothing.
    """

    gray: np.ndarray
    labels: np.ndarray
    depth: np.ndarray


def paper_camera(cfg: Optional[Config] = None, width: int = 256,
                 height: int = 192) -> CameraModel:
    """Return the paper's camera (Config defaults: 0.43 m high, 9 deg down, 3.72 mm lens).

    The intrinsics come from the lens parameters of ``cfg`` (default
    ``Config()``: f = 3.72 mm, 4 x 4.65 um pixels) at ``width`` x ``height``
    pixels; the mount from its ``camera_*`` parameters.
    """
    return camera_model(cfg or Config(), width, height)


def room_walls(x_min_m: float, x_max_m: float, y_min_m: float, y_max_m: float,
               height_m: float = 2.0, thickness_m: float = 0.1,
               texture_seed: int = 100) -> Tuple[Box, ...]:
    """Return four plaster walls whose inner faces bound [x_min, x_max] x [y_min, y_max] [m].

    Returns:
        Four :class:`Box` (front, back, left, right), seeds ``texture_seed`` + 0..3.
    """
    t = thickness_m
    cx, cy = 0.5 * (x_min_m + x_max_m), 0.5 * (y_min_m + y_max_m)
    lx, ly = x_max_m - x_min_m + 2 * t, y_max_m - y_min_m + 2 * t
    specs = ((x_max_m + t / 2, cy, t, ly), (x_min_m - t / 2, cy, t, ly),
             (cx, y_max_m + t / 2, lx, t), (cx, y_min_m - t / 2, lx, t))
    return tuple(Box(x, y, 0.0, length, width, height_m, texture_seed + k, 'plaster', 1.0)
                 for k, (x, y, length, width) in enumerate(specs))


# ----------------------------------------------------------------------------- textures

def _wrap_blur(img: np.ndarray, sigma: float) -> np.ndarray:
    """Blur a periodic (tileable) 2-D float image with a Gaussian of ``sigma`` [texels]."""
    if sigma <= 0:
        return img
    pad = int(math.ceil(3 * sigma))
    padded = np.pad(img, pad, mode='wrap')
    return cv2.GaussianBlur(padded, (0, 0), sigma)[pad:-pad, pad:-pad]


def _noise(rng: np.random.Generator, size: int, sigma: float) -> np.ndarray:
    """Return tileable (size, size) band-limited noise, zero mean, unit deviation."""
    n = _wrap_blur(rng.standard_normal((size, size)).astype(np.float32), sigma)
    return (n - n.mean()) / (n.std() + 1e-12)


def _wrapped(draw, size: int, x: float, y: float) -> None:
    """Call ``draw(x, y)`` at every periodic copy that can touch a (size, size) tile."""
    for dx in (-size, 0, size):
        for dy in (-size, 0, size):
            draw(x + dx, y + dy)


def _terrazzo(rng: np.random.Generator, n: int) -> np.ndarray:
    """Draw mid-grey cement with dense dark and bright chips of 2-9 texels: (n, n) float32."""
    img = 0.5 + 0.06 * _noise(rng, n, 12.0) + 0.04 * _noise(rng, n, 3.0)
    for _ in range(n * n // 94):
        x, y = rng.uniform(0, n, 2)
        axes = tuple(int(a) for a in rng.uniform(1.0, 4.5, 2).round())
        angle = float(rng.uniform(0, 180))
        value = float(rng.uniform(0.02, 0.25) if rng.random() < 0.5 else rng.uniform(0.75, 1.0))
        _wrapped(lambda xx, yy: cv2.ellipse(img, (int(xx), int(yy)), axes, angle, 0, 360,
                                            value, -1, cv2.LINE_8), n, x, y)
    return img + 0.03 * _noise(rng, n, 0.7)


def _crate(rng: np.random.Generator, n: int) -> np.ndarray:
    """Draw cardboard with printed patches and dots: (n, n) float32."""
    img = 0.55 + 0.08 * _noise(rng, n, 20.0) + 0.05 * _noise(rng, n, 2.0)
    for _ in range(60):
        x, y = rng.uniform(0, n, 2)
        w, h = rng.uniform(4, 40, 2)
        value = float(rng.uniform(0.0, 1.0))
        _wrapped(lambda xx, yy: cv2.rectangle(img, (int(xx), int(yy)),
                                              (int(xx + w), int(yy + h)), value, -1), n, x, y)
    for _ in range(250):
        x, y = rng.uniform(0, n, 2)
        r = int(rng.integers(1, 4))
        value = 0.05 if rng.random() < 0.5 else 0.95
        _wrapped(lambda xx, yy: cv2.circle(img, (int(xx), int(yy)), r, value, -1), n, x, y)
    return img + 0.03 * _noise(rng, n, 0.7)


def _paper(rng: np.random.Generator, n: int) -> np.ndarray:
    """Draw a white printed page: margins and lines of dark word blocks, (n, n) float32."""
    img = 0.93 + 0.015 * _noise(rng, n, 1.0)
    margin = n // 10
    y = margin
    while y < n - margin - 4:
        x = margin
        end = n - margin - (int(rng.integers(0, n // 4)) if rng.random() < 0.3 else 0)
        while x < end:
            w = int(rng.integers(6, 28))
            cv2.rectangle(img, (x, y), (min(x + w, end), y + 4),
                          float(rng.uniform(0.1, 0.3)), -1)
            x += w + int(rng.integers(4, 8))
        y += int(rng.integers(9, 13)) + (12 if rng.random() < 0.15 else 0)
    return img


def _plaster(rng: np.random.Generator, n: int) -> np.ndarray:
    """Draw a painted wall: soft blotches and a few small marks, (n, n) float32."""
    img = 0.7 + 0.08 * _noise(rng, n, 16.0) + 0.05 * _noise(rng, n, 4.0)
    for _ in range(120):
        x, y = rng.uniform(0, n, 2)
        r = int(rng.integers(1, 3))
        value = float(rng.uniform(0.2, 0.45))
        _wrapped(lambda xx, yy: cv2.circle(img, (int(xx), int(yy)), r, value, -1), n, x, y)
    return img


_MAKERS = {'terrazzo': _terrazzo, 'crate': _crate, 'paper': _paper, 'plaster': _plaster}


@functools.lru_cache(maxsize=64)
def texture(kind: str, seed: int) -> Tuple[np.ndarray, ...]:
    """Return the seeded tileable texture ``kind`` as pre-filtered levels.

    Returns:
        ``_MIP_LEVELS`` read-only float32 (n, n) albedo images in [0, 1]
        (n = 512 for terrazzo, else 256); level k is blurred for a footprint
        of about 2**k texels per sample (level 0 sharp).
    """
    if kind not in _MAKERS:
        raise ValueError(f"unknown texture {kind!r}; choose one of {', '.join(TEXTURES)}")
    rng = np.random.default_rng([seed, TEXTURES.index(kind)])
    img = _wrap_blur(_MAKERS[kind](rng, _TEX_SIZE[kind]).astype(np.float32), 0.6)
    if kind in _TEX_RANGE:
        lo, hi = np.percentile(img, (1.0, 99.0))
        a, b = _TEX_RANGE[kind]
        img = a + (b - a) * np.clip((img - lo) / max(hi - lo, 1e-6), 0.0, 1.0)
    img = np.clip(img, 0.0, 1.0)
    levels = tuple(_wrap_blur(img, 0.0 if k == 0 else 0.5 * 2.0 ** k).astype(np.float32)
                   for k in range(_MIP_LEVELS))
    for level in levels:
        level.setflags(write=False)
    return levels


def _remap(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Look ``img`` up bilinearly (wrapped) at (M,) texel coordinates.

    ``img`` is a 2-D float32 texture, ``x`` the column and ``y`` the row; returns (M,) float32.
    """
    m = len(x)
    rows = -(-m // _REMAP_COLS)
    mx = np.zeros(rows * _REMAP_COLS, np.float32)
    my = np.zeros(rows * _REMAP_COLS, np.float32)
    mx[:m], my[:m] = x, y
    out = cv2.remap(img, mx.reshape(rows, _REMAP_COLS), my.reshape(rows, _REMAP_COLS),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    return out.reshape(-1)[:m]


def _sample(kind: str, seed: int, a_m: np.ndarray, b_m: np.ndarray, tile_a_m: float,
            tile_b_m: float, footprint_m: np.ndarray) -> np.ndarray:
    """Return the albedo (M,) float32 in [0, 1] at (M,) surface coordinates (a, b) [m].

    The texture level is chosen for the (M,) sample footprint [m] (no aliasing).
    """
    levels = texture(kind, seed)
    n = levels[0].shape[0]
    x = np.mod(a_m * (n / tile_a_m), n)
    y = np.mod(b_m * (n / tile_b_m), n)
    texels = footprint_m * (n / min(tile_a_m, tile_b_m))
    lev = np.clip(np.log2(np.maximum(texels, 1e-9)), 0.0, _MIP_LEVELS - 1.0)
    out = np.zeros(len(a_m), np.float32)
    for k, img in enumerate(levels):
        weight = np.maximum(0.0, 1.0 - np.abs(lev - k)).astype(np.float32)
        if np.any(weight > 0):
            out += weight * _remap(img, x, y)
    return out


# ----------------------------------------------------------------------------- ray casting

_NEAR_M = 1e-6   # optical-frame depth where solids are clipped for ray culling [m]
# Corner k of a box has the high x, y, z bound where bit 0, 1, 2 of k is set.
_BOX_EDGES = tuple((k, k | bit) for k in range(8) for bit in (1, 2, 4) if not k & bit)


@dataclass(frozen=True)
class _Rays:
    """A bundle of camera rays in the world.

    Attributes:
        origin: (3,) optical centre [m].
        R_wc: (3, 3) optical-frame vectors to world.
        xy: (M, 2) normalized (undistorted) image coordinates of the rays.
        dirs: (M, 3) world directions, ``R_wc @ (x, y, 1)``; a ray parameter t
            along them is the depth along the optical axis [m].
    """

    origin: np.ndarray
    R_wc: np.ndarray
    xy: np.ndarray
    dirs: np.ndarray


def _shade(normals: np.ndarray) -> np.ndarray:
    """Return the Lambert-like shade (M,) in [_AMBIENT, 1] of (M, 3) unit world normals."""
    return (_AMBIENT + (1.0 - _AMBIENT) * np.maximum(normals @ _LIGHT, 0.0)).astype(np.float32)


def _box_corners(x_m: float, y_m: float, yaw_rad: float, length_m: float, width_m: float,
                 height_m: float) -> np.ndarray:
    """Return the (8, 3) world corners of an upright box, ordered for :data:`_BOX_EDGES`."""
    k = np.arange(8)
    local = np.column_stack((((k & 1) > 0) - 0.5, ((k & 2) > 0) - 0.5, (k & 4) > 0))
    local = local * (length_m, width_m, height_m)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.column_stack((x_m + c * local[:, 0] - s * local[:, 1],
                            y_m + s * local[:, 0] + c * local[:, 1], local[:, 2]))


def _candidates(corners: np.ndarray, rays: _Rays) -> np.ndarray:
    """Return the indices (K,) of the rays that can hit a box with (8, 3) world corners [m].

    The box is clipped to the half-space in front of the camera; its image is
    the convex hull of the clipped vertices' projections, so rays outside their
    bounding rectangle in normalized coordinates cannot hit it.
    """
    cam = (corners - rays.origin) @ rays.R_wc
    z = cam[:, 2]
    front = z > _NEAR_M
    pts = [cam[front]]
    for i, j in _BOX_EDGES:
        if front[i] != front[j]:
            s = (_NEAR_M - z[i]) / (z[j] - z[i])
            pts.append((cam[i] + s * (cam[j] - cam[i]))[None])
    pts = np.concatenate(pts)
    if len(pts) == 0:
        return np.zeros(0, np.intp)
    n = pts[:, :2] / pts[:, 2:]
    lo, hi = n.min(axis=0) - 1e-9, n.max(axis=0) + 1e-9
    x, y = rays.xy[:, 0], rays.xy[:, 1]
    return np.flatnonzero((x >= lo[0]) & (x <= hi[0]) & (y >= lo[1]) & (y <= hi[1]))


def _to_local(x_m: float, y_m: float, yaw_rad: float, origin: np.ndarray, dirs: np.ndarray):
    """Express a world ray origin (3,) [m] and (M, 3) directions in a frame at (x, y, yaw).

    Returns them in the same shapes.
    """
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    ox, oy = origin[0] - x_m, origin[1] - y_m
    lo = np.array([c * ox + s * oy, -s * ox + c * oy, origin[2]])
    ld = np.column_stack((c * dirs[:, 0] + s * dirs[:, 1],
                          -s * dirs[:, 0] + c * dirs[:, 1], dirs[:, 2]))
    return lo, ld


def _box_slab(box: Box, origin: np.ndarray, dirs: np.ndarray):
    """Intersect (M, 3) rays from ``origin`` with the box (slab test).

    ``origin`` (3,) [m] and ``dirs`` (M, 3) are in the world, as in :class:`_Rays`.

    Returns:
        t: (M,) entry parameter, +inf on a miss (or from inside the box).
        axis: (M,) local axis (0 x, 1 y, 2 z) of the entry face.
        lo, ld: origin (3,) and directions (M, 3) in the box frame.
    """
    lo, ld = _to_local(box.x_m, box.y_m, box.yaw_rad, origin, dirs)
    low = (-box.length_m / 2, -box.width_m / 2, 0.0)
    high = (box.length_m / 2, box.width_m / 2, box.height_m)
    t_near = np.full(len(ld), -np.inf)
    t_far = np.full(len(ld), np.inf)
    axis = np.zeros(len(ld), np.intp)
    with np.errstate(divide='ignore', invalid='ignore'):
        for k in range(3):
            inv = 1.0 / ld[:, k]
            ta = (low[k] - lo[k]) * inv
            tb = (high[k] - lo[k]) * inv
            t_in = np.fmin(ta, tb)
            axis = np.where(t_in > t_near, k, axis)
            t_near = np.fmax(t_near, t_in)
            t_far = np.fmin(t_far, np.fmax(ta, tb))
    hit = (t_near <= t_far) & (t_near > 0.0)
    return np.where(hit, t_near, np.inf), axis, lo, ld


def _box_t(box: Box, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Return the ray parameter (M,) where the rays enter the box, +inf on a miss.

    ``origin`` (3,) [m] and ``dirs`` (M, 3) as for :func:`_box_slab`.
    """
    return _box_slab(box, origin, dirs)[0]


def _box_surface(box: Box, origin: np.ndarray, dirs: np.ndarray, t: np.ndarray,
                 footprint_m: np.ndarray) -> np.ndarray:
    """Return the shaded albedo (M,) of the box where the (M, 3) rays hit it at ``t``.

    ``origin`` and ``dirs`` as for :func:`_box_slab`; ``t`` (M,) ray parameters and
    ``footprint_m`` (M,) sample footprints [m].
    """
    _, axis, lo, ld = _box_slab(box, origin, dirs)
    p = lo + t[:, None] * ld
    rows = np.arange(len(t))
    sign = -np.sign(ld[rows, axis])
    normal_local = np.zeros((len(t), 3))
    normal_local[rows, axis] = sign
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    normals = np.column_stack((c * normal_local[:, 0] - s * normal_local[:, 1],
                               s * normal_local[:, 0] + c * normal_local[:, 1],
                               normal_local[:, 2]))
    # Face coordinates: the two local axes spanning the face, each face shifted
    # by its own offset so that faces do not repeat one another.
    a = np.where(axis == 0, p[:, 1], p[:, 0])
    b = np.where(axis == 2, p[:, 1], p[:, 2])
    face = axis * 2 + (sign > 0)
    cos_inc = np.abs(np.einsum('ij,ij->i', normals, dirs)) / np.linalg.norm(dirs, axis=1)
    albedo = _sample(box.texture, box.texture_seed, a + 0.37 * face, b + 0.23 * face,
                     box.texture_scale_m, box.texture_scale_m,
                     footprint_m / np.sqrt(np.maximum(cos_inc, 0.05)))
    return albedo * _shade(normals)


def _cylinder_parts(cyl: Cylinder, origin: np.ndarray, dirs: np.ndarray):
    """Return the side and top-cap ray parameters (M,) each, +inf on a miss.

    ``origin`` (3,) [m] and ``dirs`` (M, 3) in the world, as for :func:`_box_slab`.
    """
    ox, oy, oz = origin[0] - cyl.x_m, origin[1] - cyl.y_m, origin[2]
    dx, dy, dz = dirs[:, 0], dirs[:, 1], dirs[:, 2]
    a = dx * dx + dy * dy
    b = 2.0 * (ox * dx + oy * dy)
    c = ox * ox + oy * oy - cyl.radius_m ** 2
    disc = b * b - 4.0 * a * c
    with np.errstate(divide='ignore', invalid='ignore'):
        t_side = (-b - np.sqrt(disc)) / (2.0 * a)
        z = oz + t_side * dz
        side_ok = (disc >= 0) & (a > 0) & (t_side > 0) & (z >= 0) & (z <= cyl.height_m)
        t_top = (cyl.height_m - oz) / dz
        tx, ty = ox + t_top * dx, oy + t_top * dy
        top_ok = (dz < 0) & (oz > cyl.height_m) & (tx * tx + ty * ty <= cyl.radius_m ** 2)
    return np.where(side_ok, t_side, np.inf), np.where(top_ok, t_top, np.inf)


def _cylinder_t(cyl: Cylinder, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Return the ray parameter (M,) of the first cylinder hit, +inf on a miss.

    ``origin`` (3,) [m] and ``dirs`` (M, 3) as for :func:`_box_slab`.
    """
    return np.fmin(*_cylinder_parts(cyl, origin, dirs))


def _cylinder_surface(cyl: Cylinder, origin: np.ndarray, dirs: np.ndarray, t: np.ndarray,
                      footprint_m: np.ndarray) -> np.ndarray:
    """Return the shaded albedo (M,) of the cylinder where the (M, 3) rays hit it at ``t``.

    Arguments as for :func:`_box_surface`.
    """
    t_side, t_top = _cylinder_parts(cyl, origin, dirs)
    top = t_top < t_side
    px = origin[0] - cyl.x_m + t * dirs[:, 0]
    py = origin[1] - cyl.y_m + t * dirs[:, 1]
    z = origin[2] + t * dirs[:, 2]
    # Unroll the side with a whole number of texture tiles around it (no seam).
    tiles = max(1, round(2.0 * math.pi * cyl.radius_m / cyl.texture_scale_m))
    arc = np.arctan2(py, px) / (2.0 * math.pi) * tiles * cyl.texture_scale_m
    r = np.hypot(px, py) + 1e-12
    normals = np.where(top[:, None], np.array([0.0, 0.0, 1.0]),
                       np.column_stack((px / r, py / r, np.zeros_like(r))))
    cos_inc = np.abs(np.einsum('ij,ij->i', normals, dirs)) / np.linalg.norm(dirs, axis=1)
    albedo = _sample(cyl.texture, cyl.texture_seed, np.where(top, px, arc),
                     np.where(top, py + 0.31, z), cyl.texture_scale_m, cyl.texture_scale_m,
                     footprint_m / np.sqrt(np.maximum(cos_inc, 0.05)))
    return albedo * _shade(normals)


def _solids(scene: Scene) -> list:
    """List (solid, (8, 3) bounding corners, intersection fn, surface fn) per obstacle."""
    return [(b, _box_corners(b.x_m, b.y_m, b.yaw_rad, b.length_m, b.width_m, b.height_m),
             _box_t, _box_surface) for b in scene.boxes] + \
        [(c, _box_corners(c.x_m, c.y_m, 0.0, 2 * c.radius_m, 2 * c.radius_m, c.height_m),
          _cylinder_t, _cylinder_surface) for c in scene.cylinders]


def _cast(scene: Scene, rays: _Rays, solids: list):
    """Find the nearest hit of each ray.

    Returns:
        t: (M,) ray parameter (optical-axis depth) of the nearest hit [m], +inf for none.
        hit: (M,) int, -1 nothing, 0 floor, k >= 1 the k-th entry of ``solids``.
    """
    dz = rays.dirs[:, 2]
    with np.errstate(divide='ignore', invalid='ignore'):
        t = np.where((dz < 0) & (rays.origin[2] > 0), -rays.origin[2] / dz, np.inf)
    hit = np.where(np.isfinite(t), 0, -1)
    for k, (solid, corners, t_fn, _) in enumerate(solids, start=1):
        idx = _candidates(corners, rays)
        if len(idx) == 0:
            continue
        tk = t_fn(solid, rays.origin, rays.dirs[idx])
        closer = tk < t[idx]
        t[idx[closer]] = tk[closer]
        hit[idx[closer]] = k
    return t, hit


def _floor_albedo(scene: Scene, xy: np.ndarray, footprint_m: np.ndarray) -> np.ndarray:
    """Return the albedo (M,) of the floor and its flat items at (M, 2) world points [m].

    ``footprint_m``: (M,) sample footprints on the floor [m].
    """
    albedo = _sample('terrazzo', scene.floor_seed, xy[:, 0], xy[:, 1], scene.floor_scale_m,
                     scene.floor_scale_m, footprint_m)
    for item in scene.flat_items:
        c, s = math.cos(item.yaw_rad), math.sin(item.yaw_rad)
        dx, dy = xy[:, 0] - item.x_m, xy[:, 1] - item.y_m
        a, b = c * dx + s * dy, -s * dx + c * dy
        inside = (np.abs(a) <= item.length_m / 2) & (np.abs(b) <= item.width_m / 2)
        if np.any(inside):
            albedo[inside] = _sample(item.texture, item.texture_seed,
                                     a[inside] + item.length_m / 2,
                                     b[inside] + item.width_m / 2,
                                     item.length_m, item.width_m, footprint_m[inside])
    return albedo


def _gray(scene: Scene, rays: _Rays, solids: list, f_px: float) -> np.ndarray:
    """Return the grey value (M,) float32 in [0, 255] of each ray.

    ``f_px`` is the sampling density, samples per unit of normalized coordinate.
    """
    t, hit = _cast(scene, rays, solids)
    out = np.full(len(t), scene.sky_gray / 255.0, np.float32)
    dirs = rays.dirs
    # Spacing of neighbouring samples on a surface facing the camera [m].
    footprint = t * np.linalg.norm(dirs, axis=1) / f_px
    floor = np.flatnonzero(hit == 0)
    if len(floor):
        p = rays.origin + t[floor, None] * dirs[floor]
        cos_inc = -dirs[floor, 2] / np.linalg.norm(dirs[floor], axis=1)
        albedo = _floor_albedo(scene, p[:, :2],
                               footprint[floor] / np.sqrt(np.maximum(cos_inc, 0.05)))
        out[floor] = albedo * _shade(np.array([[0.0, 0.0, 1.0]]))[0]
    for k, (solid, _, _, surface_fn) in enumerate(solids, start=1):
        mine = np.flatnonzero(hit == k)
        if len(mine):
            out[mine] = surface_fn(solid, rays.origin, dirs[mine], t[mine], footprint[mine])
    return np.clip(out * 255.0, 0.0, 255.0)


_GRID_CACHE: Dict[bytes, np.ndarray] = {}


def _grid_normalized(camera: CameraModel, supersample: int) -> np.ndarray:
    """Return normalized coordinates (M, 2) of a supersampled pixel grid, row-major.

    Sample (i, j) of the (H*s, W*s) grid sits at pixel
    ``((j + 0.5) / s - 0.5, (i + 0.5) / s - 0.5)``, so s = 1 gives pixel centres
    and each s x s block is centred on its pixel. Float64, read-only (M = H*s * W*s),
    undistorted; cached per intrinsics.
    """
    intr = camera.intrinsics
    key = b''.join((np.asarray(intr.K, np.float64).tobytes(),
                    np.asarray(intr.dist, np.float64).tobytes(),
                    np.array([intr.width, intr.height, supersample]).tobytes()))
    xy = _GRID_CACHE.get(key)
    if xy is None:
        u = (np.arange(intr.width * supersample) + 0.5) / supersample - 0.5
        v = (np.arange(intr.height * supersample) + 0.5) / supersample - 0.5
        uu, vv = np.meshgrid(u, v)
        xy = camera.normalized(np.column_stack((uu.ravel(), vv.ravel())))
        xy.setflags(write=False)
        if len(_GRID_CACHE) >= 8:
            _GRID_CACHE.clear()
        _GRID_CACHE[key] = xy
    return xy


def _camera_rays(camera: CameraModel, pose: Pose2D, supersample: int) -> _Rays:
    """Return the rays of the supersampled pixel grid of ``camera`` on a robot at ``pose``."""
    R_wc, C_w = camera_pose(camera, pose)
    xy = _grid_normalized(camera, supersample)
    return _Rays(C_w, R_wc, xy, xy @ R_wc[:, :2].T + R_wc[:, 2])


def render(camera: CameraModel, pose: Pose2D, scene: Scene, supersample: int = 2,
           noise_std: float = 0.0, noise_seed: int = 0) -> Render:
    """Ray-cast ``scene`` seen by ``camera`` on a robot at ``pose``.

    Args:
        camera: intrinsics (distortion honoured) and mount on base_link.
        pose: (x [m], y [m], yaw [rad]) of base_link in the world.
        scene: what to draw.
        supersample: samples per pixel side for the grey image (>= 1); the
            grey value is the mean of the s x s samples of each pixel.
        noise_std: standard deviation of additive Gaussian sensor noise [grey levels].
        noise_seed: seed of that noise.
    Returns:
        :class:`Render` with gray, labels and depth of shape (H, W).
    """
    s = max(1, int(supersample))
    w, h = camera.width, camera.height
    solids = _solids(scene)
    f_px = math.sqrt(abs(np.linalg.det(camera.intrinsics.K[:2, :2]))) * s
    gray = _gray(scene, _camera_rays(camera, pose, s), solids, f_px).reshape(h * s, w * s)
    if s > 1:
        gray = cv2.resize(gray, (w, h), interpolation=cv2.INTER_AREA)
    if noise_std > 0:
        gray = gray + np.random.default_rng(noise_seed).normal(0.0, noise_std, gray.shape)
    gray = np.clip(np.rint(gray), 0, 255).astype(np.uint8)

    t, hit = _cast(scene, _camera_rays(camera, pose, 1), solids)
    labels = np.select([hit == 0, hit > 0], [LABEL_FLOOR, LABEL_OBSTACLE], LABEL_NONE)
    return Render(gray, labels.astype(np.uint8).reshape(h, w),
                  t.astype(np.float32).reshape(h, w))
