"""MuJoCo model of a world and a Pioneer-3DX-like robot, and the simulator.

The robot's body frame is base_link (REP-103, origin on the floor midway
between the wheels). Wheel velocity servos take (v, w) commands; wheel
odometry integrates the simulated encoder angles with seeded noise and is kept
apart from the true pose. Every physics step checks for contacts between the
robot and an obstacle (walls included).
"""

import math
import os
from dataclasses import dataclass
from typing import Dict, List, Tuple

import cv2
import numpy as np

from ipt_nav.camera import Intrinsics, mount_rotation, mount_translation, undistort_points
from ipt_nav.config import Config
from ipt_nav.sim import (CAMERA_RATE_RANGE_HZ, GL_HINT, MAX_RENDER_SIDE_PX, MIN_SIDE_PX,
                         RENDER_FACTOR_RANGE, RenderError)
from ipt_nav.sim.odom import WheelOdometry
from ipt_nav.sim.textures import make_texture
from ipt_nav.sim.world import Item, Surface, World, irregular_vertices, wall_box

os.environ.setdefault('MUJOCO_GL', 'egl')
try:
    import mujoco  # noqa: E402  (MUJOCO_GL must be set before the import)
except Exception as exc:  # a missing GL library surfaces as diverse errors
    raise RenderError(f"mujoco failed to load with MUJOCO_GL={os.environ['MUJOCO_GL']} "
                      f'({type(exc).__name__}: {exc}); {GL_HINT}') from None

# Pioneer-3DX-like dimensions [m]: the body is centred on the wheel axle
# (swing radius about 0.27 m, like the P3-DX's 0.26 m).
WHEEL_RADIUS_M = 0.0975
TRACK_M = 0.33
CHASSIS_LENGTH_M = 0.455
CHASSIS_WIDTH_M = 0.28
_WHEEL_HALF_WIDTH_M = 0.0235
_CASTER_RADIUS_M = 0.04
_CASTER_X_M = -0.2

LABEL_UNKNOWN, LABEL_FLOOR, LABEL_OBSTACLE = 0, 1, 2
# Contacts closer together than this belong to one collision event [s].
COLLISION_GAP_S = 0.5
GROUP_FLOOR, GROUP_OBSTACLE, GROUP_FLAT, GROUP_ROBOT, GROUP_HIDDEN = 0, 1, 2, 3, 5


@dataclass(frozen=True)
class SimOptions:
    """Simulator settings that are not pipeline parameters.

    The camera mount and lens come from :class:`ipt_nav.config.Config`
    (``camera_*``, ``focal_length_mm``, ``pixel_size_um``, ``downsample_factor``).
    """

    width_px: int = 256             # delivered image width [px]
    height_px: int = 192            # delivered image height [px]
    render_factor: int = 4          # colour is rendered this many times larger, then
    #                                 area-downsampled (4: the paper's 1024x768 sensor)
    camera_rate_hz: float = 5.0     # image rate [Hz]
    timestep_s: float = 0.002       # physics step [s]
    odom_noise_frac: float = 0.02   # std of the relative error of each wheel increment [-]
    odom_bias_frac: float = 0.003   # std of a constant per-wheel scale error [-]
    shadows: bool = True            # render shadows of lights that cast them
    reflections: bool = True        # render floor reflections
    msaa_samples: int = 0           # multisampling of the colour render [-]
    seed: int = 0                   # odometry noise seed

    def __post_init__(self):
        checks = ((min(self.width_px, self.height_px) >= MIN_SIDE_PX,
                   f'image of at least {MIN_SIDE_PX}x{MIN_SIDE_PX} px'),
                  (RENDER_FACTOR_RANGE[0] <= self.render_factor <= RENDER_FACTOR_RANGE[1],
                   'render_factor in [{}, {}]'.format(*RENDER_FACTOR_RANGE)),
                  (max(self.width_px, self.height_px) * self.render_factor
                   <= MAX_RENDER_SIDE_PX, f'a colour render of at most {MAX_RENDER_SIDE_PX} px '
                   'a side (image side times render_factor)'),
                  (CAMERA_RATE_RANGE_HZ[0] <= self.camera_rate_hz <= CAMERA_RATE_RANGE_HZ[1],
                   'camera_rate_hz in [{:g}, {:g}]'.format(*CAMERA_RATE_RANGE_HZ)),
                  (1e-4 <= self.timestep_s <= 0.01, 'timestep_s in [1e-4, 0.01]'),
                  (self.odom_noise_frac >= 0 and self.odom_bias_frac >= 0,
                   'non-negative odometry noise'),
                  (self.msaa_samples in (0, 2, 4, 8), 'msaa_samples one of 0, 2, 4, 8'))
        for ok, what in checks:
            if not ok:
                raise ValueError(f'SimOptions: expected {what}')


def sim_intrinsics(cfg: Config, options: SimOptions) -> Intrinsics:
    """Intrinsics of the delivered image: the lens of ``cfg``, centred principal point.

    MuJoCo's symmetric frustum puts the principal point at ((W-1)/2, (H-1)/2)
    in pixel-centre coordinates. The distortion is ``cfg.distortion_coeffs``
    (OpenCV order: plumb bob or rational polynomial); the renderer applies it by
    resampling a wider pinhole render.
    """
    w, h = options.width_px, options.height_px
    centred = cfg.replace(principal_point_x_px=(w - 1) / 2.0, principal_point_y_px=(h - 1) / 2.0)
    return Intrinsics.from_config(centred, w, h)


def pixel_grid(width: int, height: int) -> np.ndarray:
    """Return the (H*W, 2) pixel centres (u, v) of an image, row by row."""
    v, u = np.mgrid[0:height, 0:width]
    return np.column_stack((u.ravel(), v.ravel())).astype(np.float64)


def undistorted_grid(intr: Intrinsics) -> np.ndarray:
    """Normalised undistorted coordinates (H, W, 2) of every pixel of ``intr``'s image."""
    uv = pixel_grid(intr.width, intr.height).reshape(-1, 1, 2)
    xy = undistort_points(uv, intr.K, intr.dist) if intr.has_distortion \
        else (uv - intr.K[:2, 2]) / np.diag(intr.K)[:2]
    return xy.reshape(intr.height, intr.width, 2)


def render_focal_px(cfg: Config, options: SimOptions) -> float:
    """Focal length [px at the delivered size] of the undistorted pinhole render.

    Equal to the lens's without distortion; shorter with it, so that the
    render covers every ray of the distorted image (plus a 2 % margin).
    """
    intr = sim_intrinsics(cfg, options)
    f = intr.K[0, 0]
    if not intr.has_distortion:
        return f
    xy = np.abs(undistorted_grid(intr))
    half_w, half_h = (options.width_px - 1) / 2.0, (options.height_px - 1) / 2.0
    need = max(float(xy[..., 0].max()) * f / half_w, float(xy[..., 1].max()) * f / half_h, 1.0)
    return f / (1.02 * need)


# ---------------------------------------------------------------- MJCF


def _vec(values) -> str:
    return ' '.join(f'{float(v):.6g}' for v in values)


class _Assets:
    """Collects textures (PNG bytes) and materials while the XML is written."""

    def __init__(self):
        self.files: Dict[str, bytes] = {}
        self.xml: List[str] = []

    def material(self, name: str, surface: Surface, mapping: str) -> str:
        """Add the material of ``surface``; ``mapping`` is '2d', 'cube' or 'uv'.

        '2d' and 'cube' tile the texture every ``surface.scale_m`` metres in the
        geom's frame; 'uv' leaves the scale to the mesh texture coordinates.
        """
        attrs = (f'specular="{surface.specular:.3g}" shininess="{surface.shininess:.3g}" '
                 f'reflectance="{surface.reflectance:.3g}"')
        if surface.texture == 'plain':
            self.xml.append(f'<material name="{name}" rgba="{_vec(surface.color)} 1" {attrs}/>')
            return name
        png = cv2.imencode('.png', make_texture(surface.texture, surface.color,
                                                surface.seed)[..., ::-1])[1].tobytes()
        self.files[name + '.png'] = png
        kind = 'cube' if mapping == 'cube' else '2d'
        rep = 1.0 if mapping == 'uv' else 1.0 / surface.scale_m
        uniform = 'false' if mapping == 'uv' else 'true'
        self.xml.append(f'<texture name="{name}" type="{kind}" file="{name}.png"/>')
        self.xml.append(f'<material name="{name}" texture="{name}" texuniform="{uniform}" '
                        f'texrepeat="{rep:.4g} {rep:.4g}" {attrs}/>')
        return name


# Outward normal n and face axes (a, b) with a x b = n, for the six faces of a box.
_BOX_FACES = (((1, 0, 0), (0, 1, 0), (0, 0, 1)), ((-1, 0, 0), (0, -1, 0), (0, 0, 1)),
              ((0, 1, 0), (-1, 0, 0), (0, 0, 1)), ((0, -1, 0), (1, 0, 0), (0, 0, 1)),
              ((0, 0, 1), (1, 0, 0), (0, 1, 0)), ((0, 0, -1), (0, 1, 0), (1, 0, 0)))


def box_mesh(half_size, scale_m: float):
    """Box mesh with per-face texture coordinates (the texture tiles every ``scale_m``).

    Returns:
        vertices (24, 3) [m], texcoords (24, 2), faces (12, 3) int; faces wind
        counter-clockwise seen from outside.
    """
    h = np.asarray(half_size, float)
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    verts, uv = [], []
    for n, a, b in _BOX_FACES:
        n, a, b = (np.array(v, float) for v in (n, a, b))
        pts = (n + corners[:, :1] * a + corners[:, 1:] * b) * h
        verts.append(pts)
        uv.append(np.column_stack((pts @ a, pts @ b)) / scale_m)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    faces = np.vstack([faces + 4 * i for i in range(6)])
    return np.vstack(verts), np.vstack(uv), faces


def _obstacle_xml(item: Item, name: str, assets: _Assets) -> str:
    # Boxes and walls are meshes with per-face texture coordinates, so that every
    # face shows the texture at its scale; round and irregular shapes use a cube map.
    mapping = 'uv' if item.kind in ('box', 'wall') else 'cube'
    mat = assets.material(name, item.surface, mapping)
    common = (f'name="{name}" material="{mat}" group="{GROUP_OBSTACLE}" '
              'contype="1" conaffinity="1"')
    if item.kind in ('box', 'wall'):
        if item.kind == 'box':
            centre, yaw, size = item.pos, item.yaw_rad, np.array(item.size) / 2
        else:
            centre, length, yaw = wall_box(item)
            size = np.array((length, item.thickness, item.height)) / 2
        verts, uv, faces = box_mesh(size, item.surface.scale_m)
        assets.xml.append(f'<mesh name="{name}_mesh" vertex="{_vec(verts.ravel())}" '
                          f'texcoord="{_vec(uv.ravel())}" '
                          f'face="{" ".join(str(i) for i in faces.ravel())}"/>')
        return (f'<geom {common} type="mesh" mesh="{name}_mesh" '
                f'pos="{_vec((*centre, size[2]))}" euler="0 0 {yaw:.6g}"/>')
    if item.kind == 'cylinder':
        return (f'<geom {common} type="cylinder" size="{item.radius:.6g} {item.height / 2:.6g}" '
                f'pos="{_vec((*item.pos, item.height / 2))}"/>')
    verts = irregular_vertices(item) - np.array([item.pos[0], item.pos[1], 0.0])
    assets.xml.append(f'<mesh name="{name}_mesh" vertex="{_vec(verts.ravel())}"/>')
    return f'<geom {common} type="mesh" mesh="{name}_mesh" pos="{_vec((*item.pos, 0))}"/>'


def _flat_xml(item: Item, name: str, assets: _Assets) -> str:
    mat = assets.material(name, item.surface, '2d')
    size = np.array(item.size) / 2
    return (f'<geom name="{name}" type="box" material="{mat}" group="{GROUP_FLAT}" '
            f'contype="0" conaffinity="0" size="{_vec(size)}" '
            f'pos="{_vec((*item.pos, size[2]))}" euler="0 0 {item.yaw_rad:.6g}"/>')


def _camera_xml(cfg: Config, options: SimOptions) -> str:
    R = mount_rotation(cfg)          # optical (x right, y down, z forward) -> base_link
    # MuJoCo cameras look along -z with +y up: x_mj = x_opt, y_mj = -y_opt.
    f_px = render_focal_px(cfg, options)
    fovy = math.degrees(2.0 * math.atan(options.height_px / 2.0 / f_px))
    return (f'<camera name="camera" pos="{_vec(mount_translation(cfg))}" '
            f'xyaxes="{_vec(R[:, 0])} {_vec(-R[:, 1])}" fovy="{fovy:.8g}"/>')


def _robot_xml(world: World, cfg: Config, options: SimOptions) -> str:
    x, y, yaw = world.start
    r, hw = WHEEL_RADIUS_M, _WHEEL_HALF_WIDTH_M
    rob = f'group="{GROUP_ROBOT}" contype="1" conaffinity="1"'
    wheels = ''.join(
        f'<body name="wheel_{side}" pos="0 {sign * TRACK_M / 2:.6g} {r:.6g}">'
        f'<joint name="wheel_{side}" type="hinge" axis="0 1 0" armature="0.01" damping="0.01"/>'
        f'<geom name="wheel_{side}" {rob} type="cylinder" size="{r:.6g} {hw:.6g}" '
        f'euler="{math.pi / 2:.6g} 0 0" mass="0.5" rgba="0.1 0.1 0.1 1" friction="1.2"/>'
        '</body>' for side, sign in (('left', 1), ('right', -1)))
    return (
        f'<body name="base_link" pos="{x:.6g} {y:.6g} 0" euler="0 0 {yaw:.6g}">'
        '<freejoint name="base"/>'
        f'<geom name="chassis" {rob} type="box" mass="3" rgba="0.7 0.1 0.1 1" '
        f'size="{CHASSIS_LENGTH_M / 2:.6g} {CHASSIS_WIDTH_M / 2:.6g} 0.08" pos="0 0 0.16"/>'
        # Batteries behind the axle keep the centre of mass over the wheels and caster.
        f'<geom name="ballast" group="{GROUP_HIDDEN}" contype="0" conaffinity="0" '
        'type="sphere" size="0.05" mass="6" pos="-0.1 0 0.14" rgba="0 0 0 0"/>'
        f'<geom name="caster" {rob} type="sphere" size="{_CASTER_RADIUS_M}" mass="0.2" '
        f'pos="{_CASTER_X_M} 0 {_CASTER_RADIUS_M}" condim="1" priority="1" '
        'rgba="0.2 0.2 0.2 1"/>'
        f'{_camera_xml(cfg, options)}{wheels}</body>')


def build_mjcf(world: World, cfg: Config, options: SimOptions) -> Tuple[str, Dict[str, bytes]]:
    """Return the MJCF XML of ``world`` with the robot, and its texture assets."""
    assets = _Assets()
    floor_mat = assets.material('floor', world.floor, '2d')
    bodies = [f'<geom name="floor" type="plane" material="{floor_mat}" group="{GROUP_FLOOR}" '
              f'size="{world.size_m[0] / 2 + 0.2:.6g} {world.size_m[1] / 2 + 0.2:.6g} 0.1"/>']
    bodies += [_obstacle_xml(o, f'obstacle{i}', assets) for i, o in enumerate(world.obstacles)]
    bodies += [_obstacle_xml(o, f'wall{i}', assets) for i, o in enumerate(world.wall_items())]
    bodies += [_flat_xml(f, f'flat{i}', assets) for i, f in enumerate(world.flat_items)]
    for li in world.lights:
        kind = 'directional' if li.directional else 'spot'
        bodies.append(
            f'<light type="{kind}" pos="{_vec(li.pos)}" dir="{_vec(li.dir)}" cutoff="85" '
            f'exponent="1" diffuse="{_vec([li.diffuse] * 3)}" '
            f'specular="{_vec([li.specular] * 3)}" castshadow="{str(li.shadows).lower()}"/>')
    bodies.append(_robot_xml(world, cfg, options))
    w, h = options.width_px * options.render_factor, options.height_px * options.render_factor
    half_diag = 0.5 * math.hypot(*world.size_m) + 1.0
    amb = world.ambient
    xml = f"""<mujoco model="{world.name}">
  <compiler angle="radian"/>
  <option timestep="{options.timestep_s:.6g}" integrator="implicitfast"/>
  <statistic extent="1" center="0 0 0.5"/>
  <visual>
    <global offwidth="{max(w, 640)}" offheight="{max(h, 480)}"/>
    <quality shadowsize="2048" offsamples="{options.msaa_samples}"/>
    <headlight ambient="{amb:.3g} {amb:.3g} {amb:.3g}" diffuse="0 0 0" specular="0 0 0"/>
    <map znear="0.02" zfar="{4 * half_diag:.4g}" shadowclip="{2 * half_diag:.4g}"/>
  </visual>
  <asset>
    {chr(10).join(assets.xml)}
  </asset>
  <worldbody>
    {chr(10).join(bodies)}
  </worldbody>
  <actuator>
    <velocity name="wheel_left" joint="wheel_left" kv="50" forcerange="-3 3"
              forcelimited="true"/>
    <velocity name="wheel_right" joint="wheel_right" kv="50" forcerange="-3 3"
              forcelimited="true"/>
  </actuator>
</mujoco>
"""
    return xml, assets.files


# ---------------------------------------------------------------- simulator


class Simulator:
    """The robot in a world: physics, wheel odometry, collisions, true camera pose.

    Attributes:
        collisions: collision events (robot-obstacle contacts; contacts less than
            COLLISION_GAP_S apart belong to one event).
        collision_s: simulated time in contact with an obstacle [s].
        in_collision: in contact after the last physics step.

    Args:
        world: the validated world.
        cfg: pipeline config (camera mount and lens).
        options: simulator settings.
    """

    def __init__(self, world: World, cfg: Config = Config(), options: SimOptions = SimOptions()):
        self.world, self.cfg, self.options = world, cfg, options
        xml, assets = build_mjcf(world, cfg, options)
        self.model = mujoco.MjModel.from_xml_string(xml, assets=assets)
        self.data = mujoco.MjData(self.model)
        m = self.model
        name = lambda i: mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, i) or ''  # noqa: E731
        names = [name(i) for i in range(m.ngeom)]
        self.geom_labels = np.array(
            [LABEL_FLOOR if n == 'floor' or n.startswith('flat') else
             LABEL_OBSTACLE if n.startswith(('obstacle', 'wall')) else LABEL_UNKNOWN
             for n in names], np.uint8)
        self._robot_geom = m.geom_group == GROUP_ROBOT
        self._obstacle_geom = self.geom_labels == LABEL_OBSTACLE
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, 'camera')
        self._body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, 'base_link')
        self._base_v = m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, 'base')]
        self._wheel_q = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                         for j in ('wheel_left', 'wheel_right')]
        self._wheel_v = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                         for j in ('wheel_left', 'wheel_right')]
        self._rng = np.random.default_rng(options.seed)
        self._bias = 1.0 + options.odom_bias_frac * self._rng.standard_normal(2)
        mujoco.mj_forward(m, self.data)
        self._last_wheels = self.data.qpos[self._wheel_q].copy()
        # Odometry starts at the true start pose.
        self._odometry = WheelOdometry(world.start, TRACK_M, options.odom_noise_frac,
                                       options.odom_bias_frac)
        self.command = (0.0, 0.0)
        self.collisions = 0
        self.collision_s = 0.0
        self.in_collision = False
        self._last_touch_s = -math.inf

    @property
    def time_s(self) -> float:
        """Simulated time [s]."""
        return float(self.data.time)

    @property
    def stamp_ns(self) -> int:
        """Simulated time [ns]."""
        return int(round(self.data.time * 1e9))

    def set_command(self, linear_m_s: float, angular_rad_s: float) -> None:
        """Set the (v [m/s], w [rad/s]) command, held until the next call."""
        self.command = (float(linear_m_s), float(angular_rad_s))
        v, w = self.command
        self.data.ctrl[0] = (v - w * TRACK_M / 2.0) / WHEEL_RADIUS_M
        self.data.ctrl[1] = (v + w * TRACK_M / 2.0) / WHEEL_RADIUS_M

    def step(self, duration_s: float) -> None:
        """Advance the physics by ``duration_s`` (rounded to whole steps)."""
        for _ in range(max(1, int(round(duration_s / self.options.timestep_s)))):
            mujoco.mj_step(self.model, self.data)
            self._update_odometry()
            self._check_contacts()

    def step_to(self, time_s: float) -> None:
        """Advance the physics to the step nearest ``time_s`` (no drift over many calls)."""
        dt = self.options.timestep_s
        n = int(round(time_s / dt)) - int(round(self.data.time / dt))
        if n > 0:
            self.step(n * dt)

    def _update_odometry(self) -> None:
        wheels = self.data.qpos[self._wheel_q]
        d_phi = wheels - self._last_wheels
        self._last_wheels = wheels.copy()
        noise = 1.0 + self.options.odom_noise_frac * self._rng.standard_normal(2)
        self._odometry.update(*(WHEEL_RADIUS_M * d_phi * self._bias * noise))

    def _check_contacts(self) -> None:
        d = self.data
        touching = False
        if d.ncon:
            g = d.contact.geom[:d.ncon]
            touching = bool(np.any((self._robot_geom[g[:, 0]] & self._obstacle_geom[g[:, 1]])
                                   | (self._robot_geom[g[:, 1]] & self._obstacle_geom[g[:, 0]])))
        if touching:
            self.collision_s += self.options.timestep_s
            if self.time_s - self._last_touch_s > COLLISION_GAP_S:
                self.collisions += 1
            self._last_touch_s = self.time_s
        self.in_collision = touching

    def true_pose(self) -> Tuple[float, float, float]:
        """Return the true base_link pose (x [m], y [m], yaw [rad]) in the world."""
        pos = self.data.xpos[self._body]
        R = self.data.xmat[self._body].reshape(3, 3)
        return float(pos[0]), float(pos[1]), math.atan2(R[1, 0], R[0, 0])

    def true_twist(self) -> Tuple[float, float]:
        """Return the true (v [m/s], w [rad/s]) of base_link in base_link (forward, yaw rate)."""
        vel = self.data.qvel[self._base_v:self._base_v + 6]   # free joint: v world, w local
        forward = self.data.xmat[self._body].reshape(3, 3)[:, 0]
        return float(forward @ vel[:3]), float(vel[5])

    @property
    def odom(self) -> Tuple[float, float, float]:
        """Wheel-odometry pose (x [m], y [m], yaw [rad]) of base_link in odom."""
        return self._odometry.pose

    def _wheel_speeds(self) -> np.ndarray:
        """(left, right) wheel speeds [m/s] with the wheels' scale errors (as the odometry)."""
        return self.data.qvel[self._wheel_v] * WHEEL_RADIUS_M * self._bias

    def odom_twist(self) -> Tuple[float, float]:
        """(v [m/s], w [rad/s]) from the wheel speeds (with their scale errors, no noise)."""
        wl, wr = self._wheel_speeds()
        return float((wl + wr) / 2.0), float((wr - wl) / TRACK_M)

    def odom_covariances(self) -> Tuple[np.ndarray, np.ndarray]:
        """(36,) covariances of the odometry pose and twist (nav_msgs/Odometry layout)."""
        return self._odometry.covariances(*self._wheel_speeds())

    def camera_pose(self) -> Tuple[np.ndarray, np.ndarray]:
        """Return the true camera pose: R_world_optical (3, 3) and the optical centre (3,) [m]."""
        R_mj = self.data.cam_xmat[self.camera_id].reshape(3, 3)
        return R_mj * np.array([1.0, -1.0, -1.0]), self.data.cam_xpos[self.camera_id].copy()

    def ray_distance(self, bearing_rad: float, height_m: float = 0.1,
                     max_m: float = 20.0) -> float:
        """Distance [m] from base_link along a horizontal ray at ``bearing_rad`` to an obstacle."""
        x, y, yaw = self.true_pose()
        vec = np.array([math.cos(yaw + bearing_rad), math.sin(yaw + bearing_rad), 0.0])
        geomgroup = np.zeros(6, np.uint8)
        geomgroup[GROUP_OBSTACLE] = 1
        geomid = np.zeros(1, np.int32)
        dist = mujoco.mj_ray(self.model, self.data, np.array([x, y, height_m]), vec, geomgroup,
                             1, -1, geomid)
        return max_m if dist < 0 else min(dist, max_m)
