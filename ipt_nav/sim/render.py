"""Offscreen rendering of the robot camera: colour, depth and floor/obstacle labels.

Colour is rendered ``render_factor`` times larger than the delivered image and
area-downsampled, like a 1024x768 sensor binned to 256x192. Depth (metres
along the optical axis, REP-118) comes from the renderer's own depth pass and
labels from its segmentation pass, both rendered directly at the delivered
size so that every value belongs to the pixel centre.

With lens distortion (``distortion_coeffs`` of the config) a wider pinhole
view is rendered and resampled through the plumb-bob model: colour bilinearly
at the high resolution, depth and labels by nearest neighbour.
"""

import os
from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from ipt_nav.camera import Intrinsics
from ipt_nav.sim import GL_HINT, RenderError
from ipt_nav.sim.model import (GROUP_HIDDEN, LABEL_UNKNOWN, Simulator, mujoco, render_focal_px,
                               sim_intrinsics, undistorted_grid)


def _resample_map(intr: Intrinsics, render_f_px: float):
    """cv2.remap maps that take a centred pinhole render to ``intr``'s distorted image."""
    xy = undistorted_grid(intr)
    map_x = (render_f_px * xy[..., 0] + (intr.width - 1) / 2.0).astype(np.float32)
    map_y = (render_f_px * xy[..., 1] + (intr.height - 1) / 2.0).astype(np.float32)
    return map_x, map_y


def _resample_truth(labels: np.ndarray, depth: np.ndarray, maps):
    """Resample labels (nearest) and depth through the distortion maps.

    Inside a surface the inverse depth is interpolated bilinearly, which is
    exact for planes (1/z is affine in pinhole image coordinates); where the
    neighbouring labels differ the nearest depth is kept.
    """
    lab = cv2.remap(labels, *maps, cv2.INTER_NEAREST)
    near = cv2.remap(depth, *maps, cv2.INTER_NEAREST)
    mixed = cv2.remap(labels.astype(np.float32), *maps, cv2.INTER_LINEAR) != lab
    with np.errstate(divide='ignore', invalid='ignore'):
        inv = cv2.remap(np.nan_to_num(1.0 / depth, nan=0.0), *maps, cv2.INTER_LINEAR)
        smooth = 1.0 / inv
    keep = mixed | np.isnan(near) | ~(inv > 0)
    return lab, np.where(keep, near, smooth).astype(np.float32)


@dataclass(frozen=True)
class CameraFrame:
    """One rendered camera frame.

    Attributes:
        bgr: (H, W, 3) uint8 colour image, BGR.
        depth_m: (H, W) float32 depth along the optical axis [m]; NaN where no
            surface was hit (None when ground truth was not rendered).
        labels: (H, W) uint8, 0 unknown or sky, 1 floor (flat items included),
            2 obstacle (None when ground truth was not rendered).
        stamp_ns: simulated time of the frame [ns].
    """

    bgr: np.ndarray
    depth_m: Optional[np.ndarray]
    labels: Optional[np.ndarray]
    stamp_ns: int


def _renderer(model, height: int, width: int):
    try:
        return mujoco.Renderer(model, height, width)
    except Exception as exc:  # EGL/OSMesa/PyOpenGL report missing libraries diversely
        backend = os.environ.get('MUJOCO_GL', '')
        raise RenderError(f'offscreen rendering with MUJOCO_GL={backend} failed '
                          f'({type(exc).__name__}: {exc}); {GL_HINT}') from None


class CameraRenderer:
    """Renders the simulator's camera (call :meth:`close` or use ``with``).

    Raises:
        RenderError: no offscreen OpenGL context could be created.
    """

    def __init__(self, sim: Simulator):
        o = sim.options
        self.sim = sim
        self._colour = _renderer(sim.model, o.height_px * o.render_factor,
                                 o.width_px * o.render_factor)
        flags = self._colour.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = o.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = o.reflections
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self._truth = _renderer(sim.model, o.height_px, o.width_px)
        flags = self._truth.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        option = mujoco.MjvOption()
        option.geomgroup[:] = 1
        option.geomgroup[GROUP_HIDDEN] = 0
        self._option = option
        intr = sim_intrinsics(sim.cfg, o)
        self._maps = None
        if intr.has_distortion:
            k = o.render_factor
            f_r = render_focal_px(sim.cfg, o)
            w, h, f = o.width_px * k, o.height_px * k, intr.K[0, 0] * k
            hi = Intrinsics(np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0],
                                      [0.0, 0.0, 1.0]]), intr.dist, w, h)
            self._maps = (_resample_map(hi, f_r * k), _resample_map(intr, f_r))

    def render(self, ground_truth: bool = True) -> CameraFrame:
        """Render colour (and depth and labels if ``ground_truth``) at the current state."""
        sim, o = self.sim, self.sim.options
        cam = sim.camera_id
        self._colour.update_scene(sim.data, cam, self._option)
        rgb = self._colour.render()
        if self._maps is not None:
            rgb = cv2.remap(rgb, *self._maps[0], cv2.INTER_LINEAR)
        if o.render_factor > 1:
            rgb = cv2.resize(rgb, (o.width_px, o.height_px), interpolation=cv2.INTER_AREA)
        bgr = np.ascontiguousarray(rgb[..., ::-1])
        if not ground_truth:
            return CameraFrame(bgr, None, None, sim.stamp_ns)
        self._truth.update_scene(sim.data, cam, self._option)
        self._truth.enable_depth_rendering()
        depth = self._truth.render()
        self._truth.enable_segmentation_rendering()
        seg = self._truth.render()
        self._truth.disable_segmentation_rendering()
        geom = seg[..., 0]
        hit = (seg[..., 1] == mujoco.mjtObj.mjOBJ_GEOM) & (geom >= 0)
        labels = np.full(geom.shape, LABEL_UNKNOWN, np.uint8)
        labels[hit] = sim.geom_labels[geom[hit]]
        depth = np.where(geom >= 0, depth, np.nan).astype(np.float32)
        if self._maps is not None:
            labels, depth = _resample_truth(labels, depth, self._maps[1])
        return CameraFrame(bgr, depth, labels, sim.stamp_ns)

    def close(self) -> None:
        """Free the GL contexts."""
        self._colour.close()
        self._truth.close()

    def __enter__(self) -> 'CameraRenderer':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
