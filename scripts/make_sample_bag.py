#!/usr/bin/env python3
"""Generate the bundled sample recording ``bags/sample`` (rosbag2, mcap, zstd).

Usage (from the repository root)::

    python scripts/make_sample_bag.py [--out bags/sample] [--force]

The scene is the chapter's room-like situation, rendered exactly by
:mod:`ipt_nav.synth` with the paper's camera (256x192, f = 3.72 mm, 4 x 4.65 um
pixels, 0.43 m high, pitched 9 deg down): a terrazzo floor, a sheet of paper
lying on it ahead, a cardboard box ahead-left, a taller box ahead-right
further away, a column, and plaster walls. The robot drives forward at
0.1 m/s while turning gently to the right for 8 s.

Topics (all stamps on a simulated clock starting at ``START_NS``):

- ``/camera/image_raw`` sensor_msgs/Image mono8 256x192, 10 Hz;
- ``/camera/camera_info`` sensor_msgs/CameraInfo with every image;
- ``/odom`` nav_msgs/Odometry 50 Hz, wheel odometry integrated from seeded noisy
  speeds (scale error, bias and white noise), so it drifts slowly from the truth;
- ``/clock`` rosgraph_msgs/Clock 50 Hz;
- ``/ground_truth/pose`` nav_msgs/Odometry 50 Hz, the true pose and twist;
- ``/ground_truth/labels`` sensor_msgs/Image mono8, with each image (same stamp
  and size): 0 nothing (sky), 1 floor (the paper included), 2 obstacle;
- ``/ground_truth/depth`` sensor_msgs/Image 32FC1, with each image: depth along
  the optical axis [m], +inf where nothing is hit, rounded to 1/1024 m so that
  it compresses (about 8x smaller).

Everything is seeded: running the script twice gives the same messages.
"""

import argparse
import math
import shutil
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ipt_nav import synth  # noqa: E402
from ipt_nav.bag import BagError, BagWriter  # noqa: E402
from ipt_nav.progress import print_error  # noqa: E402

START_NS = 1_700_000_000 * 10**9    # stamp of the first message [ns]
DURATION_S = 8.0                    # length of the image stream [s]
IMAGE_RATE_HZ = 10.0
ODOM_RATE_HZ = 50.0
ODOM_LEAD_S = 0.2                   # odometry starts this long before the first image [s]
SPEED_M_S = 0.1                     # true forward speed [m/s]
TURN_RAD_S = -0.03                  # true yaw rate (negative: to the right) [rad/s]
SEED = 20100101
IMAGE_NOISE_STD = 1.0               # sensor noise [grey levels]
DEPTH_STEP_M = 1.0 / 1024.0         # resolution of the stored ground-truth depth [m]

SCENE = synth.Scene(
    boxes=(
        synth.Box(1.75, 0.38, 0.25, 0.40, 0.30, 0.32, texture_seed=11),   # ahead-left
        synth.Box(2.35, -0.62, -0.35, 0.50, 0.40, 0.60, texture_seed=12),  # right, further
    ) + synth.room_walls(-1.5, 4.6, -2.3, 2.3, height_m=2.5, texture_seed=20),
    cylinders=(synth.Cylinder(3.30, 0.95, 0.12, 2.5, texture_seed=13),),   # column
    flat_items=(synth.FlatItem(1.20, -0.12, 0.35, 0.297, 0.210, texture_seed=14),),
    floor_seed=10)


def true_pose(t_s: float):
    """Return the true base_link pose (x [m], y [m], yaw [rad]) at ``t_s``.

    ``t_s`` counts seconds from the first image.
    Constant speed and yaw rate from the origin (exact arc); before the first
    image (t < 0) the robot stands still at the origin.
    """
    t = max(t_s, 0.0)
    yaw = TURN_RAD_S * t
    if abs(TURN_RAD_S) < 1e-12:
        return SPEED_M_S * t, 0.0, 0.0
    r = SPEED_M_S / TURN_RAD_S
    return r * math.sin(yaw), r * (1.0 - math.cos(yaw)), yaw


def true_twist(t_s: float):
    """Return the true twist (linear [m/s], angular [rad/s]) at ``t_s``."""
    return (SPEED_M_S, TURN_RAD_S) if t_s >= 0.0 else (0.0, 0.0)


def noisy_odometry(times_s: np.ndarray, rng: np.random.Generator):
    """Integrate seeded noisy wheel speeds into odometry at ``times_s`` (K,) [s].

    Returns:
        poses: (K, 3) (x [m], y [m], yaw [rad]); twists: (K, 2) measured speeds.
    """
    scale = 1.0 + rng.normal(0.0, 0.01)          # wheel radius error [-]
    bias = rng.normal(0.0, 0.002)                # gyro-like yaw-rate bias [rad/s]
    twists = np.array([true_twist(t) for t in times_s])
    moving = twists[:, 0] != 0.0
    meas = twists.copy()
    meas[:, 0] = twists[:, 0] * scale + moving * rng.normal(0.0, 0.003, len(times_s))
    meas[:, 1] = twists[:, 1] + moving * (bias + rng.normal(0.0, 0.004, len(times_s)))
    poses = np.zeros((len(times_s), 3))
    for k in range(1, len(times_s)):
        dt = times_s[k] - times_s[k - 1]
        v, w = meas[k - 1]
        yaw_mid = poses[k - 1, 2] + 0.5 * w * dt
        poses[k] = poses[k - 1] + (v * dt * math.cos(yaw_mid), v * dt * math.sin(yaw_mid),
                                   w * dt)
    return poses, meas


def write_sample_bag(out: Path) -> int:
    """Render the scene and write the bag to ``out``; return the number of images."""
    camera = synth.paper_camera()
    rng = np.random.default_rng(SEED)
    step_ns = int(round(1e9 / ODOM_RATE_HZ))
    per_image = int(round(ODOM_RATE_HZ / IMAGE_RATE_HZ))
    lead = int(round(ODOM_LEAD_S * ODOM_RATE_HZ))
    n_ticks = lead + int(round(DURATION_S * ODOM_RATE_HZ)) + lead + 1
    times_s = (np.arange(n_ticks) - lead) / ODOM_RATE_HZ
    odom_poses, odom_twists = noisy_odometry(times_s, rng)
    n_images = 0
    with BagWriter(out, storage='mcap', compress=True) as bag:
        for k, t_s in enumerate(times_s):
            stamp = START_NS + (k - lead) * step_ns
            pose = true_pose(t_s)
            bag.write_clock(stamp)
            bag.write_odometry('/odom', stamp, odom_poses[k], twist=tuple(odom_twists[k]))
            bag.write_odometry('/ground_truth/pose', stamp, pose, twist=true_twist(t_s))
            if (k - lead) % per_image or not 0.0 <= t_s <= DURATION_S + 1e-9:
                continue
            frame = synth.render(camera, pose, SCENE, supersample=2,
                                 noise_std=IMAGE_NOISE_STD, noise_seed=SEED + n_images)
            bag.write_image('/camera/image_raw', stamp, frame.gray, 'mono8')
            bag.write_camera_info('/camera/camera_info', stamp, camera.intrinsics)
            bag.write_image('/ground_truth/labels', stamp, frame.labels, 'mono8')
            depth = (np.round(frame.depth / DEPTH_STEP_M) * DEPTH_STEP_M).astype(np.float32)
            bag.write_image('/ground_truth/depth', stamp, depth, '32FC1')
            n_images += 1
    return n_images


def main(argv=None) -> int:
    """Parse ``argv``, write the bag and return the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--out', type=Path, default=Path('bags/sample'),
                        help='bag directory to create (default: bags/sample)')
    parser.add_argument('--force', action='store_true',
                        help='replace the bag directory if it exists')
    args = parser.parse_args(argv)
    if args.force and args.out.exists():
        shutil.rmtree(args.out)
    try:
        n = write_sample_bag(args.out)
    except BagError as exc:
        print_error('make_sample_bag', exc)
        return 2
    size = sum(p.stat().st_size for p in args.out.iterdir())
    print(f'wrote {args.out}: {n} images over {DURATION_S:g} s, {size / 1e6:.2f} MB')
    return 0


if __name__ == '__main__':
    sys.exit(main())
