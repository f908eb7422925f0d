"""Simulated Pioneer-like robot in MuJoCo worlds described by YAML files.

``world`` (schema, validation, random worlds), ``textures`` and ``odom`` (wheel
odometry and its covariance) need only numpy and cv2; ``model``, ``render`` and the
tools built on them import mujoco, which is used nowhere else in ipt_nav.
"""

# Smallest delivered image side, and largest side of the colour render (image side times
# render_factor) [px]: Mesa llvmpipe's OpenGL framebuffer limit, larger fails to render.
MIN_SIDE_PX, MAX_RENDER_SIDE_PX = 16, 16384
# Ranges of SimOptions' render_factor [-] and camera_rate_hz [Hz] (inclusive).
RENDER_FACTOR_RANGE, CAMERA_RATE_RANGE_HZ = (1, 8), (0.1, 100.0)

GL_HINT = ('offscreen rendering needs the Debian packages libegl1 libegl-mesa0 libgl1-mesa-dri '
           'libopengl0 (MUJOCO_GL=egl, the default) or libosmesa6 (MUJOCO_GL=osmesa)')


class RenderError(RuntimeError):
    """MuJoCo or its offscreen OpenGL context is unavailable; the message says why."""
