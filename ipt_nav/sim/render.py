"""Offscreen rendering of the robot camera: colour, depth and floor/obstacle labels.

Colour is rendered ``render_factor`` times larger than the delivered image and
area-downsampled, like a 1024x768 sensor binned to 256x192. Depth (metres
along the optical axis, REP-118) comes from the renderer's own depth pass and
labels from its segmentation pass, both rendered directly at the delivered
size so that every value belongs to the pixel centre.
"""

from dataclasses import dataclass
from typing import Optional

import cv2
import numpy as np

from ipt_nav.sim.model import LABEL_UNKNOWN, Simulator, mujoco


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


class CameraRenderer:
    """Renders the simulator's camera (call :meth:`close` or use ``with``)."""

    def __init__(self, sim: Simulator):
        o = sim.options
        self.sim = sim
        self._colour = mujoco.Renderer(sim.model, o.height_px * o.render_factor,
                                       o.width_px * o.render_factor)
        flags = self._colour.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = o.shadows
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = o.reflections
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        self._truth = mujoco.Renderer(sim.model, o.height_px, o.width_px)
        flags = self._truth.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = False
        option = mujoco.MjvOption()
        option.geomgroup[:] = 1
        self._option = option

    def render(self, ground_truth: bool = True) -> CameraFrame:
        """Render colour (and depth and labels if ``ground_truth``) at the current state."""
        sim, o = self.sim, self.sim.options
        cam = sim.camera_id
        self._colour.update_scene(sim.data, cam, self._option)
        rgb = self._colour.render()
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
        return CameraFrame(bgr, depth, labels, sim.stamp_ns)

    def close(self) -> None:
        """Free the GL contexts."""
        self._colour.close()
        self._truth.close()

    def __enter__(self) -> 'CameraRenderer':
        return self

    def __exit__(self, *exc) -> None:
        self.close()
