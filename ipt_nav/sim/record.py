"""Record a labelled rosbag2 bag of the simulated robot driving through a world.

Topics: ``/camera/image_raw`` (bgr8 or mono8), ``/camera/camera_info``,
``/odom`` (wheel odometry, noisy), ``/clock`` and the ground truth
``/ground_truth/labels`` (mono8: 0 unknown or sky, 1 floor incl. flat items,
2 obstacle; same stamp and size as the image), ``/ground_truth/depth`` (32FC1,
metres along the optical axis, NaN where nothing was hit) and
``/ground_truth/pose`` (nav_msgs/Odometry of the true base_link pose). The
world itself is kept as YAML in the metadata's ``custom_data`` under
:data:`ipt_nav.sim.world.BAG_KEY`.
"""

import math
from dataclasses import dataclass
from typing import Callable, Dict, Optional, Tuple

import cv2
import numpy as np

from ipt_nav import replay
from ipt_nav.bag import BagWriter
from ipt_nav.config import Config
from ipt_nav.sim.model import SimOptions, Simulator, sim_intrinsics
from ipt_nav.sim import world as worlds
from ipt_nav.sim.render import CameraRenderer

PATHS = ('scripted', 'wander')
ODOM_RATE_HZ = 20.0


@dataclass(frozen=True)
class Topics(replay.Topics):
    """Topic names written by the recorder: those replay reads, and the ground truth."""

    labels: str = replay.LABELS_TOPIC
    depth: str = replay.DEPTH_TOPIC
    pose: str = replay.POSE_TOPIC


class Wanderer:
    """Collision-free random exploration that uses the simulator's ground truth.

    It drives at ``speed_m_s``, turns away when horizontal rays from the robot
    find an obstacle closer than ``clearance_m`` in front, and otherwise
    steers with a seeded random yaw rate that drifts slowly.
    """

    BEARINGS_RAD = np.radians(np.arange(-60, 61, 10))
    RAY_HEIGHT_M = 0.005        # meets every obstacle but a box thinner than that [m]

    def __init__(self, speed_m_s: float, seed: int, clearance_m: float = 0.8):
        self.speed, self.clearance = speed_m_s, clearance_m
        self._rng = np.random.default_rng(seed)
        self._w = 0.0
        self._turn = 0.0

    def __call__(self, sim: Simulator, t_s: float) -> Tuple[float, float]:
        """Return the (v [m/s], w [rad/s]) command for the current state."""
        dist = np.array([sim.ray_distance(b, self.RAY_HEIGHT_M) for b in self.BEARINGS_RAD])
        # Distance from the robot's side to the obstacle along each ray.
        front = dist * np.cos(self.BEARINGS_RAD) - 0.25
        lateral = np.abs(dist * np.sin(self.BEARINGS_RAD))
        ahead = np.where(lateral < 0.3, front, np.inf).min()
        left, right = dist[self.BEARINGS_RAD > 0].mean(), dist[self.BEARINGS_RAD < 0].mean()
        if ahead < self.clearance or self._turn:
            if not self._turn:
                self._turn = 1.0 if left >= right else -1.0
            if ahead > self.clearance + 0.3:
                self._turn = 0.0
            return 0.0 if ahead < 0.35 else 0.3 * self.speed, 0.6 * self._turn
        self._w = 0.9 * self._w + 0.1 * self._rng.normal(0.0, 0.5)
        return self.speed, float(np.clip(self._w, -0.4, 0.4))


def scripted(speed_m_s: float) -> Callable[[Simulator, float], Tuple[float, float]]:
    """World-independent path: forward at ``speed_m_s`` with a slow sinusoidal yaw rate."""
    def command(sim: Simulator, t_s: float) -> Tuple[float, float]:
        return speed_m_s, 0.25 * math.sin(2.0 * math.pi * t_s / 16.0)
    return command


def write_frame(bag: BagWriter, topics: Topics, frame, intrinsics, mono: bool) -> None:
    """Write one camera frame with its camera info and ground-truth images."""
    stamp = frame.stamp_ns
    if mono:
        bag.write_image(topics.image, stamp, cv2.cvtColor(frame.bgr, cv2.COLOR_BGR2GRAY),
                        'mono8')
    else:
        bag.write_image(topics.image, stamp, frame.bgr, 'bgr8')
    bag.write_camera_info(topics.camera_info, stamp, intrinsics)
    bag.write_image(topics.labels, stamp, frame.labels, 'mono8')
    bag.write_image(topics.depth, stamp, frame.depth_m, '32FC1')


def record(world: worlds.World, out: str, cfg: Config = Config(),
           options: SimOptions = SimOptions(), path: str = 'wander',
           duration_s: float = 20.0, speed_m_s: float = 0.15, seed: int = 0,
           mono: bool = False, storage: str = 'mcap', compress: bool = True,
           progress: Optional[Callable[[int, float], None]] = None) -> Dict[str, object]:
    """Drive through ``world`` for ``duration_s`` and write the bag ``out``.

    Odometry, ground-truth pose and clock are written at ODOM_RATE_HZ, images
    at ``options.camera_rate_hz``; both from t = 0 s.

    Returns:
        summary with the frame count, distance travelled [m] and collisions.
    Raises:
        KeyboardInterrupt: Ctrl-C, after closing the bag of the run so far.
    """
    if path not in PATHS:
        raise ValueError(f"unknown path {path!r}; use {' or '.join(PATHS)}")
    sim = Simulator(world, cfg, options)
    drive = Wanderer(speed_m_s, seed) if path == 'wander' else scripted(speed_m_s)
    intrinsics = sim_intrinsics(cfg, options)
    topics = Topics()
    odom_times = np.arange(int(duration_s * ODOM_RATE_HZ + 1e-9) + 1) / ODOM_RATE_HZ
    frame_times = np.arange(int(duration_s * options.camera_rate_hz + 1e-9) + 1) \
        / options.camera_rate_hz
    events = sorted(set(np.round(np.concatenate((odom_times, frame_times)), 9)))
    odom_set, frame_set = set(np.round(odom_times, 9)), set(np.round(frame_times, 9))
    frames, distance = 0, 0.0
    last = sim.true_pose()
    writer = BagWriter(out, storage=storage, compress=compress)     # refuses an existing path
    # The renderer before the bag: an OpenGL failure leaves no bag behind.
    interrupted = False
    with CameraRenderer(sim) as camera, writer as bag:
        bag.set_custom_data(worlds.BAG_KEY, worlds.to_yaml(world))
        try:
            for t in events:
                sim.step_to(t)
                stamp = sim.stamp_ns
                if t in odom_set:
                    sim.set_command(*drive(sim, sim.time_s))
                    bag.write_clock(stamp)
                    bag.write_odometry(topics.odom, stamp, sim.odom, sim.odom_twist(),
                                       covariances=sim.odom_covariances())
                    pose = sim.true_pose()
                    bag.write_odometry(topics.pose, stamp, pose, sim.true_twist(),
                                       frame_id='world')
                    distance += math.hypot(pose[0] - last[0], pose[1] - last[1])
                    last = pose
                if t in frame_set:
                    write_frame(bag, topics, camera.render(), intrinsics, mono)
                    frames += 1
                    if progress:
                        progress(frames, sim.time_s)
        except KeyboardInterrupt:   # Ctrl-C, SIGTERM, SIGHUP: close the bag of the run so far
            interrupted = True
    if interrupted:
        raise KeyboardInterrupt
    return dict(bag=str(out), world=world.name, frames=frames, duration_s=sim.time_s,
                distance_m=distance, collisions=sim.collisions)
