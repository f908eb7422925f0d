"""Small bags for the bag and replay tests, written with ipt_nav.bag.BagWriter."""

import functools
from typing import Optional, Sequence

import numpy as np

from ipt_nav import synth
from ipt_nav.bag import BagWriter

NS = 1_000_000_000
T0_NS = 1_700_000_000 * NS          # a realistic epoch stamp
FRAME_DT_NS = NS // 2               # 2 images per second
STEP_M = 0.02                       # forward motion per frame [m]

IMAGE = '/camera/image_raw'
INFO = '/camera/camera_info'
ODOM = '/odom'

# A box 1 m ahead, a little to the left, on a textured floor.
SCENE = synth.Scene(boxes=(synth.Box(1.0, 0.15, 0.0, 0.3, 0.3, 0.4, texture_seed=3),))


def camera():
    """Return the paper's 256x192 camera, with the lens parameters of the default Config."""
    return synth.paper_camera()


def stamp(i: int) -> int:
    """Stamp of frame ``i`` [ns]."""
    return T0_NS + i * FRAME_DT_NS


def pose(i: int):
    """Robot pose of frame ``i``: straight ahead along x."""
    return (STEP_M * i, 0.0, 0.0)


@functools.lru_cache(maxsize=None)
def scene_image(i: int) -> np.ndarray:
    """(192, 256) uint8 rendering of :data:`SCENE` from :func:`pose` ``(i)``."""
    image = synth.render(camera(), pose(i), SCENE, supersample=1).gray
    image.flags.writeable = False
    return image


def texture(shape: Sequence[int], seed: int = 0) -> np.ndarray:
    """Random uint8 image of ``shape`` for pure I/O tests."""
    return np.random.default_rng(seed).integers(0, 256, size=tuple(shape), dtype=np.uint8)


def write_scene_bag(path, n_frames: int = 6, storage: str = 'mcap',
                    camera_info: Optional[str] = 'once', odom_frames: Optional[range] = None,
                    odom_offset_ns: int = 0) -> None:
    """Write ``n_frames`` scene images with odometry (and CameraInfo) to a new bag.

    Args:
        camera_info: 'once' (before the first image), 'every' (with each image) or None.
        odom_frames: frames that get an odometry message (default: all), each
            at the image stamp plus ``odom_offset_ns``.
    """
    odom_frames = range(n_frames) if odom_frames is None else odom_frames
    intrinsics = camera().intrinsics
    with BagWriter(path, storage=storage) as writer:
        for i in range(n_frames):
            if i in odom_frames:
                writer.write_odometry(ODOM, stamp(i) + odom_offset_ns, pose(i),
                                      twist=(STEP_M * NS / FRAME_DT_NS, 0.0))
            if camera_info == 'every' or (camera_info == 'once' and i == 0):
                writer.write_camera_info(INFO, stamp(i), intrinsics)
            writer.write_image(IMAGE, stamp(i), scene_image(i), 'mono8')
