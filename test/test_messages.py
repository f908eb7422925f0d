"""Duck-typed message <-> numpy conversion (ipt_nav.messages)."""

import math
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from ipt_nav.bag import typestore
from ipt_nav.messages import (SUPPORTED_ENCODINGS, ImageEncodingError, ImageFormatError,
                              UncalibratedCamera,
                              array_to_image_fields, camera_info_to_intrinsics,
                              intrinsics_to_camera_info_fields,
                              compressed_image_to_array, header_stamp_ns, image_to_array,
                              ns_to_stamp_fields,
                              odometry_to_pose, quaternion_from_yaw, stamp_to_ns,
                              yaw_from_quaternion)

H, W = 6, 10
RNG = np.random.default_rng(7)
BGR = RNG.integers(0, 256, (H, W, 3), dtype=np.uint8)
GRAY = BGR[:, :, 1].copy()
LOW = RNG.integers(0, 256, (H, W, 3), dtype=np.uint16)     # low bytes of 16-bit pixels


def image_msg(pixels: np.ndarray, encoding: str, pad: int = 0, bigendian: bool = False):
    """Make an Image-like record of (H, W[, C]) ``pixels`` with ``pad`` bytes after each row."""
    pixels = np.asarray(pixels)
    dtype = pixels.dtype.newbyteorder('>' if bigendian else '<')
    rows = np.ascontiguousarray(pixels, dtype=dtype).reshape(pixels.shape[0], -1)
    rows = rows.view(np.uint8).reshape(pixels.shape[0], -1)
    padded = np.concatenate((rows, np.full((len(rows), pad), 0xAB, np.uint8)), axis=1)
    return SimpleNamespace(height=pixels.shape[0], width=pixels.shape[1], encoding=encoding,
                           step=padded.shape[1], is_bigendian=int(bigendian),
                           data=padded.tobytes())


def with_alpha(bgr):
    return np.dstack((bgr, np.full(bgr.shape[:2], 77, np.uint8)))


# encoding -> (pixels as stored in the message, expected image_to_array output)
CASES = {
    'mono8': (GRAY, GRAY),
    '8UC1': (GRAY, GRAY),
    'mono16': (GRAY.astype(np.uint16) * 256 + LOW[:, :, 0], GRAY),
    '16UC1': (GRAY.astype(np.uint16) * 256 + LOW[:, :, 1], GRAY),
    'bgr8': (BGR, BGR),
    '8UC3': (BGR, BGR),
    'rgb8': (BGR[:, :, ::-1], BGR),
    'bgr16': (BGR.astype(np.uint16) * 256 + LOW, BGR),
    'rgb16': ((BGR.astype(np.uint16) * 256 + LOW)[:, :, ::-1], BGR),
    'bgra8': (with_alpha(BGR), BGR),
    '8UC4': (with_alpha(BGR), BGR),
    'rgba8': (with_alpha(BGR[:, :, ::-1]), BGR),
}


@pytest.mark.parametrize('encoding', sorted(CASES))
@pytest.mark.parametrize('pad', [0, 6])
def test_every_plain_encoding_with_and_without_row_padding(encoding, pad):
    stored, expected = CASES[encoding]
    out = image_to_array(image_msg(stored, encoding, pad=pad))
    assert out.dtype == np.uint8 and out.flags.c_contiguous
    np.testing.assert_array_equal(out, expected)


@pytest.mark.parametrize('encoding', ['mono16', '16UC1', 'bgr16'])
def test_big_endian_16_bit(encoding):
    stored, expected = CASES[encoding]
    msg = image_msg(stored, encoding, pad=4, bigendian=True)
    np.testing.assert_array_equal(image_to_array(msg), expected)


def test_result_does_not_share_memory_with_the_message():
    data = bytearray(GRAY.tobytes())
    out = image_to_array(SimpleNamespace(height=H, width=W, encoding='mono8', step=W,
                                         is_bigendian=0, data=data))
    data[0] ^= 0xFF
    assert out[0, 0] == GRAY[0, 0]
    out[0, 0] = 0  # writable


@pytest.mark.parametrize('pattern', ['rggb', 'bggr', 'gbrg', 'grbg'])
def test_bayer_patterns_recover_a_uniform_colour(pattern):
    colour = np.array([20, 120, 220], np.uint8)     # B, G, R
    mosaic = np.zeros((8, 8), np.uint8)
    channel = {'b': 0, 'g': 1, 'r': 2}
    for (dy, dx), c in zip([(0, 0), (0, 1), (1, 0), (1, 1)], pattern):
        mosaic[dy::2, dx::2] = colour[channel[c]]
    out = image_to_array(image_msg(mosaic, f'bayer_{pattern}8', pad=3))
    assert out.shape == (8, 8, 3)
    np.testing.assert_array_equal(out[2:6, 2:6], np.broadcast_to(colour, (4, 4, 3)))


@pytest.mark.parametrize('encoding,order', [('yuv422', 'uyvy'), ('uyvy', 'uyvy'),
                                            ('yuv422_yuy2', 'yuyv'), ('yuyv', 'yuyv')])
def test_yuv422_byte_orders(encoding, order):
    y = GRAY.astype(np.uint8)
    chroma = np.full_like(y, 128)
    pairs = (chroma, y) if order == 'uyvy' else (y, chroma)
    stored = np.dstack(pairs)                                  # (H, W, 2)
    out = image_to_array(image_msg(stored, encoding, pad=2))
    assert out.shape == (H, W, 3)
    grey_out = out.astype(int)
    np.testing.assert_allclose(grey_out[:, :, 0], grey_out[:, :, 2], atol=1)
    # Video-range YUV: 16..235 maps to 0..255.
    expected = np.clip((y.astype(float) - 16) * 255 / 219, 0, 255)
    np.testing.assert_allclose(grey_out[:, :, 1], expected, atol=2)


def test_unknown_encoding_names_it_and_the_supported_ones():
    msg = image_msg(GRAY, 'yuv420')
    with pytest.raises(ImageEncodingError) as info:
        image_to_array(msg)
    assert isinstance(info.value, ValueError)
    assert "'yuv420'" in str(info.value)
    for name in ('mono8', 'bgr8', 'rgb8', 'mono16'):
        assert name in str(info.value)
    assert set(SUPPORTED_ENCODINGS) >= {'mono8', 'bgr8', 'rgb8', 'mono16', 'bayer_rggb8'}


def test_inconsistent_sizes_say_what_was_expected():
    good = image_msg(BGR, 'bgr8')
    short_step = SimpleNamespace(**{**vars(good), 'step': 3 * W - 1})
    with pytest.raises(ImageFormatError, match=r'step 29 is smaller than width \* 3 bytes = 30'):
        image_to_array(short_step)
    short_data = SimpleNamespace(**{**vars(good), 'data': good.data[:-1]})
    with pytest.raises(ImageFormatError, match=r'data has 179 bytes, expected .* = 180'):
        image_to_array(short_data)
    empty = SimpleNamespace(**{**vars(good), 'width': 0})
    with pytest.raises(ImageFormatError, match='positive'):
        image_to_array(empty)
    odd = image_msg(CASES['mono16'][0], 'mono16', pad=1)
    with pytest.raises(ImageFormatError, match='multiple'):
        image_to_array(odd)
    assert issubclass(ImageFormatError, ValueError)


@pytest.mark.parametrize('encoding,array', [('mono8', GRAY), ('bgr8', BGR), ('rgb8', BGR)])
def test_array_to_image_fields_is_the_inverse(encoding, array):
    fields = array_to_image_fields(array, encoding)
    assert (fields.height, fields.width, fields.encoding) == (H, W, encoding)
    assert fields.step * fields.height == len(fields.data)
    msg = SimpleNamespace(**fields._asdict(), is_bigendian=0)
    np.testing.assert_array_equal(image_to_array(msg), array)


def test_rgb8_fields_hold_rgb_bytes():
    fields = array_to_image_fields(BGR, 'rgb8')
    np.testing.assert_array_equal(
        np.frombuffer(fields.data, np.uint8).reshape(H, W, 3), BGR[:, :, ::-1])


def test_mono16_and_float_fields_are_little_endian():
    raw = CASES['mono16'][0]
    fields = array_to_image_fields(raw, 'mono16')
    assert fields.step == 2 * W
    np.testing.assert_array_equal(np.frombuffer(fields.data, '<u2').reshape(H, W), raw)
    depth = RNG.random((H, W))
    fields = array_to_image_fields(depth, '32FC1')
    assert fields.step == 4 * W
    np.testing.assert_array_equal(np.frombuffer(fields.data, '<f4').reshape(H, W),
                                  depth.astype(np.float32))


def test_array_to_image_fields_rejects_mismatches():
    with pytest.raises(ImageFormatError, match=r'bgr8 needs a non-empty \(H, W, 3\) uint8'):
        array_to_image_fields(GRAY, 'bgr8')
    with pytest.raises(ImageFormatError, match='mono16'):
        array_to_image_fields(GRAY, 'mono16')
    with pytest.raises(ImageEncodingError, match='bayer_rggb8'):
        array_to_image_fields(GRAY, 'bayer_rggb8')


def test_rclpy_image_message():
    from sensor_msgs.msg import Image

    for encoding, array in (('mono8', GRAY), ('rgb8', BGR)):
        fields = array_to_image_fields(array, encoding)
        msg = Image(height=fields.height, width=fields.width, encoding=fields.encoding,
                    step=fields.step, is_bigendian=0, data=fields.data)
        np.testing.assert_array_equal(image_to_array(msg), array)


def test_rosbags_deserialised_image_message():
    store = typestore()
    types = store.types
    fields = array_to_image_fields(BGR, 'bgr8')
    header = types['std_msgs/msg/Header'](
        stamp=types['builtin_interfaces/msg/Time'](sec=1, nanosec=2), frame_id='cam')
    msg = types['sensor_msgs/msg/Image'](
        header=header, height=H, width=W, encoding='bgr8', is_bigendian=0, step=fields.step,
        data=np.frombuffer(fields.data, np.uint8))
    raw = store.serialize_cdr(msg, 'sensor_msgs/msg/Image')
    back = store.deserialize_cdr(raw, 'sensor_msgs/msg/Image')
    np.testing.assert_array_equal(image_to_array(back), BGR)


def test_compressed_images():
    for array in (GRAY, BGR):
        ok, png = cv2.imencode('.png', array)
        msg = SimpleNamespace(format='png', data=png.tobytes())
        np.testing.assert_array_equal(compressed_image_to_array(msg), array)
    ok, png = cv2.imencode('.png', with_alpha(BGR))
    out = compressed_image_to_array(SimpleNamespace(format='png', data=png))
    np.testing.assert_array_equal(out, BGR)
    assert out.flags.c_contiguous
    ok, png = cv2.imencode('.png', CASES['mono16'][0])
    out = compressed_image_to_array(SimpleNamespace(format='png', data=png))
    np.testing.assert_array_equal(out, GRAY)
    # One channel decodes as (H, W), not (H, W, 1), in these formats (JPEG is lossy).
    for ext in ('.jpg', '.tiff', '.bmp', '.pgm'):
        ok, data = cv2.imencode(ext, GRAY)
        out = compressed_image_to_array(SimpleNamespace(format=ext[1:], data=data))
        assert out.shape == GRAY.shape and out.dtype == np.uint8, ext
    with pytest.raises(ImageFormatError, match="4-byte compressed image of format 'jpeg'"):
        compressed_image_to_array(SimpleNamespace(format='jpeg', data=b'\x00\x01\x02\x03'))
    for dtype in (np.int8, np.int16, np.float32):     # TIFF keeps them
        ok, tiff = cv2.imencode('.tiff', GRAY.astype(dtype))
        with pytest.raises(ImageFormatError, match=f'decodes to {np.dtype(dtype).name}, not '
                           'unsigned 8 or 16 bits'):
            compressed_image_to_array(SimpleNamespace(format='tiff', data=tiff))


def camera_info(**changes):
    values = dict(width=640, height=480, distortion_model='plumb_bob',
                  d=[0.1, -0.2, 0.001, 0.002, 0.05],
                  k=[500.0, 0.0, 320.0, 0.0, 510.0, 240.0, 0.0, 0.0, 1.0],
                  binning_x=0, binning_y=0,
                  roi=SimpleNamespace(x_offset=0, y_offset=0, width=0, height=0))
    values.update(changes)
    return SimpleNamespace(**values)


def test_camera_info_plumb_bob():
    intr = camera_info_to_intrinsics(camera_info())
    np.testing.assert_array_equal(intr.K, [[500, 0, 320], [0, 510, 240], [0, 0, 1]])
    np.testing.assert_array_equal(intr.dist, [0.1, -0.2, 0.001, 0.002, 0.05])
    assert (intr.width, intr.height) == (640, 480)
    assert intr.has_distortion


def test_camera_info_rational_polynomial_and_empty_distortion_of_pinhole_models_only():
    d8 = [0.1, 0.01, 0.001, 0.002, 0.0, 0.05, 0.0, 0.0]
    intr = camera_info_to_intrinsics(camera_info(distortion_model='rational_polynomial', d=d8))
    np.testing.assert_array_equal(intr.dist, d8)
    for model in ('plumb_bob', '', 'rational_polynomial', 'none', 'Pinhole'):
        for d in ([], [0.0] * 5):
            intr = camera_info_to_intrinsics(camera_info(distortion_model=model, d=d))
            assert not intr.has_distortion and len(intr.dist) == 5
    # A fisheye without coefficients is no pinhole (r = f theta, not f tan theta), and an
    # unknown model says nothing: neither is taken as a camera without distortion.
    for model, d in (('equidistant', []), ('equidistant', [0.0] * 4), ('kannala_brandt', []),
                     ('', [0.1, 0.0, 0.0, 0.0, 0.0]), ('none', [0.1, 0.0, 0.0, 0.0])):
        with pytest.raises(ValueError, match=f'{model!r} is not supported'):
            camera_info_to_intrinsics(camera_info(distortion_model=model, d=d))


def test_camera_info_binning_and_roi_describe_the_delivered_image():
    intr = camera_info_to_intrinsics(camera_info(binning_x=2, binning_y=2))
    np.testing.assert_allclose(intr.K, [[250, 0, 160], [0, 255, 120], [0, 0, 1]])
    assert (intr.width, intr.height) == (320, 240)
    roi = SimpleNamespace(x_offset=100, y_offset=40, width=400, height=300)
    intr = camera_info_to_intrinsics(camera_info(roi=roi))
    assert (intr.K[0, 2], intr.K[1, 2], intr.width, intr.height) == (220, 200, 400, 300)
    # Binning or an ROI that leaves no image is an invalid CameraInfo, not a 0x0 camera.
    with pytest.raises(ValueError, match='binning 1024x1 leaves no image of the 640x480'):
        camera_info_to_intrinsics(camera_info(binning_x=1024))
    with pytest.raises(ValueError, match='ROI 400x300 at .600, 40. extends past the 640x480'):
        camera_info_to_intrinsics(camera_info(roi=SimpleNamespace(x_offset=600, y_offset=40,
                                                                  width=400, height=300)))


def test_camera_info_binning_scales_each_axis_by_its_own_factor():
    intr = camera_info_to_intrinsics(camera_info(binning_x=2, binning_y=4))
    np.testing.assert_allclose(intr.K, [[250, 0, 160], [0, 127.5, 60], [0, 0, 1]])
    assert (intr.width, intr.height) == (320, 120)
    with pytest.raises(ValueError, match='binning 1x1024 leaves no image of the 640x480'):
        camera_info_to_intrinsics(camera_info(binning_y=1024))


def test_an_roi_one_pixel_past_the_image_is_refused_and_one_that_fits_taken():
    fits = SimpleNamespace(x_offset=240, y_offset=180, width=400, height=300)
    intr = camera_info_to_intrinsics(camera_info(roi=fits))
    assert (intr.width, intr.height) == (400, 300)
    for roi in (SimpleNamespace(x_offset=241, y_offset=180, width=400, height=300),
                SimpleNamespace(x_offset=240, y_offset=181, width=400, height=300)):
        with pytest.raises(ValueError, match='extends past the 640x480'):
            camera_info_to_intrinsics(camera_info(roi=roi))


def test_camera_info_errors():
    with pytest.raises(UncalibratedCamera, match='K.0. is 0: the camera is uncalibrated'):
        camera_info_to_intrinsics(camera_info(k=[0.0] * 9))
    with pytest.raises(ValueError, match='no positive focal length'):
        camera_info_to_intrinsics(camera_info(k=[-200.0, 0.0, 128.0, 0.0, 200.0, 96.0,
                                                 0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match='no positive focal length'):
        camera_info_to_intrinsics(camera_info(k=[500.0, 0.0, 320.0, 0.0, -510.0, 240.0,
                                                 0.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match='zero image size 0x480'):
        camera_info_to_intrinsics(camera_info(width=0))
    with pytest.raises(ValueError, match="'equidistant' is not supported"):
        camera_info_to_intrinsics(camera_info(distortion_model='equidistant', d=[0.1] * 4))
    with pytest.raises(ValueError, match='plumb_bob needs 4 or 5 .* got 3'):
        camera_info_to_intrinsics(camera_info(d=[0.1, 0.2, 0.3]))
    with pytest.raises(ValueError, match='D has non-finite coefficients'):
        camera_info_to_intrinsics(camera_info(d=[float('nan'), 0.0, 0.0, 0.0, 0.0]))


def test_camera_info_whose_k_is_no_camera_matrix_is_refused():
    # K is [fx 0 cx; 0 fy cy; 0 0 1]: another last row is a malformed K, not a lens.
    for last_row in ([0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [0.001, 0.0, 1.0]):
        with pytest.raises(ValueError, match='last row'):
            camera_info_to_intrinsics(camera_info(
                k=[500.0, 0.0, 320.0, 0.0, 510.0, 240.0] + last_row))


@pytest.mark.parametrize('d, model', [([0.1, -0.2, 0.0, 0.0], 'plumb_bob'),
                                      ([0.1, -0.2, 0.0, 0.0, 0.05], 'plumb_bob'),
                                      ([0.1, -0.2, 0.0, 0.0, 0.05, 0.01, 0.0, 0.0],
                                       'rational_polynomial')])
def test_camera_info_fields_name_the_model_by_length_and_convert_back(d, model):
    intr = camera_info_to_intrinsics(camera_info(d=d, distortion_model=model))
    fields = intrinsics_to_camera_info_fields(intr)
    assert fields.distortion_model == model
    back = camera_info_to_intrinsics(SimpleNamespace(**fields._asdict()))
    np.testing.assert_array_equal(back.K, intr.K)
    np.testing.assert_array_equal(back.dist, d)
    np.testing.assert_array_equal(fields.p.reshape(3, 4)[:, :3], intr.K)


def test_rclpy_camera_info():
    from sensor_msgs.msg import CameraInfo

    msg = CameraInfo(width=256, height=192, distortion_model='plumb_bob', d=[0.0] * 5,
                     k=[200.0, 0, 128, 0, 200, 96, 0, 0, 1])
    intr = camera_info_to_intrinsics(msg)
    assert intr.K[0, 0] == 200 and (intr.width, intr.height) == (256, 192)


def quaternion(roll, pitch, yaw):
    """Quaternion (x, y, z, w) of R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


@pytest.mark.parametrize('yaw', [0.0, 0.5, -1.2, 2.9, -3.1, math.pi / 2])
def test_yaw_from_quaternion_ignores_roll_and_pitch(yaw):
    assert yaw_from_quaternion(*quaternion(0, 0, yaw)) == pytest.approx(yaw, abs=1e-12)
    assert yaw_from_quaternion(*quaternion(0.05, -0.08, yaw)) == pytest.approx(yaw, abs=1e-12)


@pytest.mark.parametrize('yaw', [0.0, 0.5, -1.2, 2.9, -3.1, math.pi / 2])
def test_quaternion_from_yaw_is_the_planar_rotation_and_round_trips(yaw):
    assert quaternion_from_yaw(yaw) == pytest.approx(quaternion(0, 0, yaw), abs=1e-15)
    assert yaw_from_quaternion(*quaternion_from_yaw(yaw)) == pytest.approx(yaw, abs=1e-12)


def test_yaw_from_quaternion_of_any_length_and_none_of_a_zero_one():
    q = np.array(quaternion(0.05, -0.08, 1.2))
    for scale in (1e-3, 0.9, 2.0, 1e4):     # drivers that do not normalise
        assert yaw_from_quaternion(*(scale * q)) == pytest.approx(1.2, abs=1e-12)
    assert math.isnan(yaw_from_quaternion(0.0, 0.0, 0.0, 0.0))
    assert math.isnan(yaw_from_quaternion(0.0, 0.0, math.nan, 1.0))


def test_odometry_to_pose_reads_stamp_position_and_yaw():
    x, y, z, w = quaternion(0, 0, 2.5)
    msg = SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=12, nanosec=345)),
        pose=SimpleNamespace(pose=SimpleNamespace(
            position=SimpleNamespace(x=1.5, y=-2.0, z=0.3),
            orientation=SimpleNamespace(x=x, y=y, z=z, w=w))))
    stamp, px, py, yaw = odometry_to_pose(msg)
    assert (stamp, px, py) == (12_000_000_345, 1.5, -2.0)
    assert yaw == pytest.approx(2.5)


def test_stamp_conversion_round_trip():
    for ns in (0, 1, 999_999_999, 1_700_000_000_123_456_789):
        sec, nanosec = ns_to_stamp_fields(ns)
        assert 0 <= nanosec < 1_000_000_000
        assert stamp_to_ns(SimpleNamespace(sec=sec, nanosec=nanosec)) == ns


def test_header_stamp_is_none_without_a_header_or_when_it_is_zero():
    def msg(sec, nanosec):
        return SimpleNamespace(header=SimpleNamespace(stamp=SimpleNamespace(sec=sec,
                                                                            nanosec=nanosec)))
    assert header_stamp_ns(msg(3, 5)) == 3_000_000_005
    assert header_stamp_ns(msg(0, 1)) == 1
    assert header_stamp_ns(msg(0, 0)) is None
    assert header_stamp_ns(SimpleNamespace(data=b'')) is None


def test_yuv422_of_odd_width_is_a_format_error():
    odd = SimpleNamespace(height=2, width=3, encoding='yuv422', is_bigendian=0, step=6,
                          data=bytes(12))
    with pytest.raises(ImageFormatError, match='3x2 yuv422 image: cannot be converted'):
        image_to_array(odd)


def test_zero_height_and_data_short_of_the_last_rows_padding_are_format_errors():
    good = image_msg(GRAY, 'mono8', pad=4)
    with pytest.raises(ImageFormatError, match='positive'):
        image_to_array(SimpleNamespace(**{**vars(good), 'height': 0}))
    # ROS sizes data as step * height: a last row without its padding is a short message.
    with pytest.raises(ImageFormatError, match=r'data has 80 bytes, expected .* = 84'):
        image_to_array(SimpleNamespace(**{**vars(good), 'data': good.data[:-4]}))


def test_image_data_given_as_a_list_of_byte_values():
    msg = image_msg(GRAY, 'mono8', pad=2)
    out = image_to_array(SimpleNamespace(**{**vars(msg), 'data': list(msg.data)}))
    np.testing.assert_array_equal(out, GRAY)


def test_array_to_image_fields_refuses_an_empty_array_and_a_shape_or_type_of_another():
    with pytest.raises(ImageFormatError, match='non-empty'):
        array_to_image_fields(np.zeros((0, W), np.uint8), 'mono8')
    with pytest.raises(ImageFormatError, match=r'mono8 needs a non-empty \(H, W\) uint8'):
        array_to_image_fields(BGR, 'mono8')
    # Only floats become float32: an integer depth image is no 32FC1 one.
    with pytest.raises(ImageFormatError, match='32FC1 needs .* float32 array, got .* int64'):
        array_to_image_fields(GRAY.astype(np.int64), '32FC1')


def test_camera_info_fields_have_identity_rectification_and_a_zero_fourth_column():
    fields = intrinsics_to_camera_info_fields(camera_info_to_intrinsics(camera_info()))
    np.testing.assert_array_equal(fields.r, np.eye(3).ravel())
    np.testing.assert_array_equal(fields.p, [500, 0, 320, 0, 0, 510, 240, 0, 0, 0, 1, 0])


def test_camera_info_with_a_non_finite_k_entry_is_refused():
    for i, value in ((0, math.nan), (2, math.inf), (5, -math.inf)):
        k = [500.0, 0.0, 320.0, 0.0, 510.0, 240.0, 0.0, 0.0, 1.0]
        k[i] = value
        with pytest.raises(ValueError, match='no positive focal length'):
            camera_info_to_intrinsics(camera_info(k=k))


def test_camera_info_binning_floors_the_size_and_may_leave_one_pixel():
    intr = camera_info_to_intrinsics(camera_info(width=641, height=481, binning_x=2,
                                                 binning_y=2))
    assert (intr.width, intr.height) == (320, 240)
    intr = camera_info_to_intrinsics(camera_info(binning_x=640, binning_y=480))
    assert (intr.width, intr.height) == (1, 1)
