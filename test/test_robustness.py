"""Degenerate and adversarial input: the converters raise their own errors, the pipeline stops.

Seeded random messages and frame streams, and every parameter at its limits. The pipeline
never raises; each result has a reason and a finite command, a stop is zero velocity, and an
error status stops the robot.
"""

import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from ipt_nav import config, pipeline
from ipt_nav.camera import Intrinsics, UnusableCameraInfo
from ipt_nav.config import Config, ConfigError
from ipt_nav.messages import (SUPPORTED_ENCODINGS, ImageEncodingError, ImageFormatError,
                              UncalibratedCamera, camera_info_to_intrinsics,
                              compressed_image_to_array, image_to_array)
from ipt_nav.pipeline import Frame, Pipeline
from ipt_nav.synth import Box, Scene, render

CFG = Config()
ERRORS = (pipeline.BAD_IMAGE, pipeline.BAD_POSE, pipeline.BAD_CAMERA_INFO, pipeline.NO_VIEW,
          pipeline.STALLED, pipeline.UNPAIRED, pipeline.BLIND)
# Statuses that never drive ahead (a turn in place may go on).
STANDING = ERRORS + (pipeline.BLOCKED, pipeline.TURNING, pipeline.NO_PARALLAX,
                     pipeline.TOO_FEW_FEATURES)
ENCODINGS = SUPPORTED_ENCODINGS + ('32FC1', '64FC1', '16SC1', '8UC2', 'bgra16', 'nv21', '',
                                   'MONO8', 'mono8 ')
SCENE = Scene(boxes=(Box(1.25, 0.3, 0.0, 0.35, 0.35, 0.6, texture_seed=3, texture='crate'),),
              floor_seed=1)


def assert_safe(res, cfg):
    c = res.command
    assert res.reason and math.isfinite(c.linear_m_s) and math.isfinite(c.angular_rad_s)
    assert c.linear_m_s >= 0.0 and abs(c.angular_rad_s) <= cfg.max_angular_rad_s
    assert not c.stop or (c.linear_m_s, c.angular_rad_s) == (0.0, 0.0), res.reason
    if res.status in ERRORS:
        assert c == pipeline.STOP, (res.status, res.reason)
    if res.status in STANDING:
        assert c.linear_m_s == 0.0, (res.status, res.reason)


def random_image_msg(rng):
    encoding = str(rng.choice(ENCODINGS))
    height, width = (int(rng.choice([-1, 0, 1, 2, 3, 5, 8, 2 ** 31])) for _ in range(2))
    row = width * int(rng.choice([1, 2, 3, 4, 6, 8]))
    step = int(rng.choice([row, row + 1, row - 1, 0, -row, 2 * row, 2 ** 62]))
    n = max(0, min(step * height, 4096)) + int(rng.choice([-1, 0, 0, 7]))
    return SimpleNamespace(height=height, width=width, encoding=encoding, step=step,
                           is_bigendian=int(rng.choice([0, 1, 2])),
                           data=rng.integers(0, 256, max(n, 0), np.uint8).tobytes())


def test_random_image_messages_decode_to_their_size_or_raise_a_format_error():
    rng = np.random.default_rng(11)
    decoded = 0
    for _ in range(3000):
        msg = random_image_msg(rng)
        try:
            out = image_to_array(msg)
        except (ImageEncodingError, ImageFormatError):
            continue
        decoded += 1
        assert out.dtype == np.uint8 and out.shape[:2] == (msg.height, msg.width)
        assert out.ndim == 2 or (out.ndim == 3 and out.shape[2] == 3)
    assert decoded > 100


def test_garbage_and_truncated_compressed_images_raise_a_format_error():
    rng = np.random.default_rng(12)
    image = rng.integers(0, 256, (9, 17, 3), np.uint8)
    encoded = [cv2.imencode(ext, image)[1].tobytes() for ext in ('.png', '.jpg', '.bmp')]
    for k in range(300):
        data = encoded[k % 3][:int(rng.integers(0, len(encoded[k % 3])))] if k % 2 else \
            rng.integers(0, 256, int(rng.integers(0, 64)), np.uint8).tobytes()
        try:
            out = compressed_image_to_array(SimpleNamespace(format='jpeg', data=data))
        except ImageFormatError:
            continue
        assert out.dtype == np.uint8 and (out.ndim == 2 or out.shape[2] == 3)


def random_camera_info(rng):
    w, h = int(rng.choice([0, 1, 256, 640, 257])), int(rng.choice([0, 1, 192, 480]))
    f = float(rng.choice([0.0, -1.0, 1e-300, 500.0, 1e300, np.nan, np.inf, -np.inf]))
    fy = float(rng.choice([f, 2 * f, -f, np.nan]))
    cx = float(rng.choice([w / 2, 0.0, -1e6, np.nan, np.inf]))
    cy = float(rng.choice([h / 2, 1e6, np.nan]))
    n = int(rng.choice([0, 1, 4, 5, 8, 12, 14]))
    d = rng.normal(0.0, float(rng.choice([0.0, 0.1, 1e3])), n)
    if n and rng.random() < 0.2:
        d[int(rng.integers(n))] = float(rng.choice([np.nan, np.inf]))
    roi = SimpleNamespace(x_offset=int(rng.choice([0, 5, 1000])),
                          y_offset=int(rng.choice([0, 5, 1000])),
                          width=int(rng.choice([0, 0, 100, 10 ** 6])),
                          height=int(rng.choice([0, 0, 100, 10 ** 6])))
    return SimpleNamespace(
        width=w, height=h, k=[f, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0], d=list(d),
        distortion_model=str(rng.choice(['plumb_bob', 'rational_polynomial', '', 'none',
                                         'equidistant', 'Plumb_Bob'])),
        binning_x=int(rng.choice([0, 1, 2, 3, 10 ** 4])), binning_y=int(rng.choice([0, 1, 2])),
        roi=roi)


def test_random_camera_info_gives_usable_intrinsics_or_a_value_error():
    rng = np.random.default_rng(13)
    usable = 0
    for _ in range(3000):
        msg = random_camera_info(rng)
        try:
            intr = camera_info_to_intrinsics(msg)
        except ValueError as exc:               # UncalibratedCamera included
            assert str(exc)
            continue
        usable += 1
        assert np.all(np.isfinite(intr.K)) and np.all(np.isfinite(intr.dist))
        assert intr.K[0, 0] > 0 and intr.K[1, 1] > 0 and intr.width > 0 and intr.height > 0
        assert len(intr.dist) in (4, 5, 8, 12, 14)
    assert usable >= 10
    assert issubclass(UncalibratedCamera, ValueError)


@pytest.fixture(scope='module')
def views():
    """Frames of a drive towards a box, 31 mm a frame, at 128x96."""
    cam = Pipeline(CFG.replace(downsample_factor=8.0)).camera(128, 96)
    return [render(cam, (0.035 * k, 0.0, 0.0), SCENE, supersample=1).gray for k in range(4)]


def limits():
    """Every pipeline number at its lowest and highest value, with the others valid."""
    for f in config.fields():
        if f.metadata['group'] != 'core' or f.metadata['low'] is None:
            continue
        kind = config.field_type(f)
        for value in (f.metadata['low'], f.metadata['high']):
            if kind is tuple:
                yield f.name, (float(value),) * 5
            elif kind is int and value % 2 == 0 and f.name.endswith('window_px'):
                yield f.name, value - 1 if value > f.metadata['low'] else value + 1
            else:
                yield f.name, kind(value)


def at_limit(name, value):
    """CFG with ``name`` at ``value``, other values adjusted to the cross-field rules."""
    fixes = (dict(), dict(edge_low=0.0, edge_high=1000.0), dict(refine_low_mm=0.0,
             refine_high_mm=10000.0), dict(zone1_top_frac=0.0, zone0_top_frac=1.0),
             dict(startup_speed_m_s=0.0), dict(min_matches=8, max_features=20000))
    for fix in fixes:
        try:
            return CFG.replace(**{**fix, name: value})
        except ConfigError:
            continue
    raise AssertionError(f'{name}={value!r} never validates')


@pytest.mark.parametrize('name', sorted({name for name, _ in limits()}))
def test_a_parameter_at_either_limit_gives_safe_commands_with_reasons(views, name):
    for value in (v for n, v in limits() if n == name):
        cfg = at_limit(name, value)
        pipe = Pipeline(cfg)
        for k, image in enumerate(views):
            res = pipe.process(Frame(image, int(k * 0.4e9), (0.035 * k, 0.0, 0.0)))
            assert_safe(res, cfg)


def test_random_frame_streams_give_safe_commands_with_reasons(views):
    rng = np.random.default_rng(14)
    cfg = CFG.replace(downsample_factor=8.0)
    intrinsics = Pipeline(cfg).camera(128, 96).intrinsics
    choices = [None, intrinsics, UnusableCameraInfo('a fisheye'),
               Intrinsics(intrinsics.K, intrinsics.dist, 96, 96)]
    statuses = set()
    for run in range(12):
        # Views drawn at random do not move with the odometry: half the runs trust it.
        pipe = Pipeline(cfg.replace(min_flow_fraction=0.0) if run % 2 else cfg)
        x = yaw = 0.0
        stamp, epoch = 0, 0
        for _ in range(10):
            x += float(rng.choice([0.0, 0.01, 0.035, 0.3]))
            yaw += float(rng.choice([0.0, 0.0, 0.2, -1.0]))
            stamp += int(rng.choice([0, 1, 4e8, 4e8, 5e9, -1e8, -5e9]))
            epoch += int(rng.random() < 0.1)
            pose = (x, 0.0, yaw) if rng.random() > 0.1 else \
                (float(rng.choice([np.nan, np.inf, 1e10])), 0.0, yaw)
            image = views[int(rng.integers(len(views)))]
            if rng.random() < 0.15:
                image = rng.integers(0, 256, (int(rng.integers(1, 40)),
                                              int(rng.integers(1, 200))), np.uint8)
            elif rng.random() < 0.1:
                image = np.dstack([image] * 3)
            if rng.random() < 0.1:
                pipe.set_intrinsics(choices[int(rng.integers(len(choices)))])
            if rng.random() < 0.05:
                pipe.configure(cfg.replace(detector=str(rng.choice(config.DETECTORS))))
            if rng.random() < 0.05:
                pipe.recover()
            res = pipe.process(Frame(image, stamp, pose, epoch))
            assert_safe(res, pipe.cfg)
            statuses.add(res.status)
    assert statuses >= {pipeline.OK, pipeline.FIRST_FRAME, pipeline.BAD_POSE,
                        pipeline.BAD_IMAGE, pipeline.BAD_CAMERA_INFO, pipeline.LATE_FRAME}
