"""Duck-typed conversion between ROS 2 messages and numpy arrays.

Nothing here imports ROS: the functions only read (or return) message fields,
so they serve rclpy messages (``sensor_msgs.msg.Image``) and messages
deserialised by rosbags alike. Images come out in the pipeline's convention:
(H, W) uint8 for grey images or (H, W, 3) uint8 in BGR channel order.
"""

import math
from dataclasses import dataclass
from typing import NamedTuple, Optional, Tuple

import cv2
import numpy as np

from ipt_nav.camera import Intrinsics

NS_PER_S = 1_000_000_000
# How long a publisher's last messages wait for acknowledgement [s] (the node's final zero
# command, play's last messages): a Fast DDS reader acknowledges at the writer's next heartbeat,
# every 3 s.
ACK_TIMEOUT_S = 3.5


class ImageEncodingError(ValueError):
    """The image encoding is not one that :func:`image_to_array` decodes."""


class ImageFormatError(ValueError):
    """The image's size, step and data length do not fit together."""


def stamp_to_ns(stamp) -> int:
    """Return a builtin_interfaces/Time (``sec``, ``nanosec``) as integer nanoseconds."""
    return int(stamp.sec) * NS_PER_S + int(stamp.nanosec)


def ns_to_stamp_fields(ns: int) -> Tuple[int, int]:
    """Return ``(sec, nanosec)`` of a time in integer nanoseconds (0 <= nanosec < 1e9)."""
    sec, nanosec = divmod(int(ns), NS_PER_S)
    return sec, nanosec


@dataclass(frozen=True)
class _Layout:
    """Memory layout of one encoding and how it becomes a pipeline image.

    ``convert`` is 'mono', 'bgr', 'rgb', 'bgra', 'rgba' or a cv2 colour
    conversion code applied to the 8-bit channels.
    """

    channels: int
    itemsize: int
    convert: object


_LAYOUTS = {
    'mono8': _Layout(1, 1, 'mono'),
    '8UC1': _Layout(1, 1, 'mono'),
    'mono16': _Layout(1, 2, 'mono'),
    '16UC1': _Layout(1, 2, 'mono'),
    'bgr8': _Layout(3, 1, 'bgr'),
    '8UC3': _Layout(3, 1, 'bgr'),
    'rgb8': _Layout(3, 1, 'rgb'),
    'bgr16': _Layout(3, 2, 'bgr'),
    'rgb16': _Layout(3, 2, 'rgb'),
    'bgra8': _Layout(4, 1, 'bgra'),
    '8UC4': _Layout(4, 1, 'bgra'),
    'rgba8': _Layout(4, 1, 'rgba'),
    # ROS names the Bayer pattern by its top-left 2x2 block, OpenCV by the
    # second row's second and third pixels.
    'bayer_rggb8': _Layout(1, 1, cv2.COLOR_BayerBG2BGR),
    'bayer_bggr8': _Layout(1, 1, cv2.COLOR_BayerRG2BGR),
    'bayer_gbrg8': _Layout(1, 1, cv2.COLOR_BayerGR2BGR),
    'bayer_grbg8': _Layout(1, 1, cv2.COLOR_BayerGB2BGR),
    # ROS 'yuv422' is UYVY byte order; 'yuv422_yuy2' is YUYV.
    'yuv422': _Layout(2, 1, cv2.COLOR_YUV2BGR_UYVY),
    'uyvy': _Layout(2, 1, cv2.COLOR_YUV2BGR_UYVY),
    'yuv422_yuy2': _Layout(2, 1, cv2.COLOR_YUV2BGR_YUYV),
    'yuyv': _Layout(2, 1, cv2.COLOR_YUV2BGR_YUYV),
}

SUPPORTED_ENCODINGS = tuple(_LAYOUTS)


def _byte_view(data) -> memoryview:
    """Return ``data`` (bytes, array.array, numpy array or list) as flat bytes."""
    try:
        view = memoryview(data)
    except TypeError:
        view = memoryview(np.asarray(data, dtype=np.uint8))
    return view.cast('B') if view.format != 'B' or view.ndim != 1 else view


def image_to_array(msg) -> np.ndarray:
    """Decode a sensor_msgs/Image-like message into a pipeline image.

    Reads ``height``, ``width``, ``encoding``, ``step``, ``is_bigendian`` and
    ``data``. Rows may be padded (``step`` larger than a row's pixels). 16-bit
    channels are reduced to 8 bits by keeping their high byte (value >> 8).

    Args:
        msg: any object with the sensor_msgs/Image fields.
    Returns:
        A new (H, W) uint8 array for mono, 8UC1, 16UC1 and mono16 images, or a
        new (H, W, 3) uint8 BGR array for colour ones (alpha dropped, Bayer and
        YUV 4:2:2 converted). It never shares memory with ``msg.data``.
    Raises:
        ImageEncodingError: the encoding is not in :data:`SUPPORTED_ENCODINGS`.
        ImageFormatError: empty image, step/data length inconsistent with
            the size and encoding, or a size the colour conversion cannot take.
    """
    encoding = str(msg.encoding)
    layout = _LAYOUTS.get(encoding)
    if layout is None:
        raise ImageEncodingError(
            f'unsupported image encoding {encoding!r}; supported: '
            + ', '.join(SUPPORTED_ENCODINGS))
    height, width, step = int(msg.height), int(msg.width), int(msg.step)
    size = f'{width}x{height} {encoding} image'
    if height <= 0 or width <= 0:
        raise ImageFormatError(f'{size}: width and height must be positive')
    pixel_bytes = layout.channels * layout.itemsize
    if step < width * pixel_bytes:
        raise ImageFormatError(
            f'{size}: step {step} is smaller than width * {pixel_bytes} bytes = '
            f'{width * pixel_bytes}')
    if step % layout.itemsize:
        raise ImageFormatError(
            f'{size}: step {step} is not a multiple of the {layout.itemsize}-byte channel')
    data = _byte_view(msg.data)
    if data.nbytes < step * height:
        raise ImageFormatError(
            f'{size}: data has {data.nbytes} bytes, expected step * height = '
            f'{step} * {height} = {step * height}')
    dtype = np.dtype(np.uint8)
    if layout.itemsize == 2:
        dtype = np.dtype('>u2' if msg.is_bigendian else '<u2')
    pixels = np.ndarray((height, width, layout.channels), dtype=dtype, buffer=data,
                        strides=(step, pixel_bytes, layout.itemsize))
    if layout.itemsize == 2:
        pixels = (pixels >> 8).astype(np.uint8)
    convert = layout.convert
    if convert == 'mono':
        return pixels[:, :, 0].copy()
    if convert in ('bgr', 'bgra'):
        return pixels[:, :, :3].copy()
    if convert in ('rgb', 'rgba'):
        return pixels[:, :, 2::-1].copy()
    channels = pixels[:, :, 0] if layout.channels == 1 else pixels
    try:
        return cv2.cvtColor(np.ascontiguousarray(channels), convert)
    except cv2.error as exc:            # e.g. YUV 4:2:2 of odd width
        raise ImageFormatError(f'{size}: cannot be converted: {exc.err}') from None


def compressed_image_to_array(msg) -> np.ndarray:
    """Decode a sensor_msgs/CompressedImage-like message (JPEG, PNG ...) with OpenCV.

    Reads ``format`` and ``data``. 16-bit images keep their high byte.

    Returns:
        A new (H, W) uint8 grey or (H, W, 3) uint8 BGR array (alpha dropped).
    Raises:
        ImageFormatError: OpenCV cannot decode the data.
    """
    data = np.frombuffer(_byte_view(msg.data), dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise ImageFormatError(
            f'cannot decode {data.size}-byte compressed image of format {str(msg.format)!r}')
    if image.dtype == np.uint16:
        image = (image >> 8).astype(np.uint8)
    if image.dtype != np.uint8:
        raise ImageFormatError(
            f'compressed image of format {str(msg.format)!r} decodes to {image.dtype.name}, '
            'not unsigned 8 or 16 bits')
    # OpenCV decodes one channel as (H, W): no (H, W, 1) comes back.
    if image.ndim == 3 and image.shape[2] == 4:
        return np.ascontiguousarray(image[:, :, :3])
    return image


class ImageFields(NamedTuple):
    """Fields of a sensor_msgs/Image (``is_bigendian`` is always 0)."""

    height: int
    width: int
    encoding: str
    step: int
    data: bytes


# encoding -> (dtype of the array passed in, channels)
_WRITABLE = {
    'mono8': (np.uint8, 1),
    'bgr8': (np.uint8, 3),
    'rgb8': (np.uint8, 3),
    'mono16': (np.uint16, 1),
    '32FC1': (np.float32, 1),
}


def array_to_image_fields(array: np.ndarray, encoding: str) -> ImageFields:
    """Return the sensor_msgs/Image fields that hold ``array``.

    The inverse of :func:`image_to_array` for 8-bit images: colour arrays are
    BGR whatever ``encoding`` says (for 'rgb8' the channels are swapped here).

    Args:
        array: (H, W) uint8 for 'mono8', (H, W, 3) uint8 BGR for 'bgr8' and
            'rgb8', (H, W) uint16 for 'mono16', (H, W) float for '32FC1'
            (stored as little-endian float32).
        encoding: one of 'mono8', 'bgr8', 'rgb8', 'mono16', '32FC1'.
    Raises:
        ImageEncodingError: unknown encoding.
        ImageFormatError: the array's shape or dtype does not fit ``encoding``.
    """
    spec = _WRITABLE.get(encoding)
    if spec is None:
        raise ImageEncodingError(
            f'cannot write image encoding {encoding!r}; supported: ' + ', '.join(_WRITABLE))
    dtype, channels = spec
    array = np.asarray(array)
    shape_ok = array.ndim == 2 if channels == 1 else (
        array.ndim == 3 and array.shape[2] == channels)
    if dtype is np.float32 and np.issubdtype(array.dtype, np.floating):
        array = array.astype(np.float32)
    if not shape_ok or array.dtype != dtype or 0 in array.shape:
        expected = '(H, W)' if channels == 1 else f'(H, W, {channels})'
        raise ImageFormatError(
            f'{encoding} needs a non-empty {expected} {np.dtype(dtype).name} array, got '
            f'{array.shape} {array.dtype.name}')
    if encoding == 'rgb8':
        array = array[:, :, ::-1]
    array = np.ascontiguousarray(array, dtype=np.dtype(dtype).newbyteorder('<'))
    height, width = array.shape[:2]
    return ImageFields(height, width, encoding, width * channels * array.itemsize,
                       array.tobytes())


_DISTORTION_LENGTHS = {
    'plumb_bob': (4, 5),
    'rational_polynomial': (8, 12, 14),
}
# Model names some drivers give a camera without distortion (with a zero or empty D).
_NO_DISTORTION_MODELS = ('', 'none', 'pinhole')


class CameraInfoFields(NamedTuple):
    """Fields of a sensor_msgs/CameraInfo: float64 ``d`` (N,), ``k``, ``r`` (9,), ``p`` (12,)."""

    height: int
    width: int
    distortion_model: str
    d: np.ndarray
    k: np.ndarray
    r: np.ndarray
    p: np.ndarray


def intrinsics_to_camera_info_fields(intrinsics: Intrinsics) -> CameraInfoFields:
    """Return the CameraInfo fields of ``intrinsics``: R = I, P = [K | 0].

    The distortion model is plumb_bob for up to 5 coefficients and
    rational_polynomial for more (the inverse of :func:`camera_info_to_intrinsics`).
    """
    K = np.asarray(intrinsics.K, dtype=np.float64).reshape(3, 3)
    dist = np.asarray(intrinsics.dist, dtype=np.float64).ravel()
    return CameraInfoFields(
        int(intrinsics.height), int(intrinsics.width),
        'plumb_bob' if len(dist) <= 5 else 'rational_polynomial', dist, K.ravel(),
        np.eye(3).ravel(), np.hstack((K, np.zeros((3, 1)))).ravel())


class UncalibratedCamera(ValueError):
    """CameraInfo with K[0] = 0: by the message's definition, an uncalibrated camera."""


def camera_info_to_intrinsics(msg) -> Intrinsics:
    """Convert a sensor_msgs/CameraInfo-like message into :class:`Intrinsics`.

    Reads ``k`` (9, row-major K [px]), ``d``, ``distortion_model``, ``width``
    and ``height``; ``binning_x``/``binning_y`` and ``roi`` are applied when
    present, so the result describes the delivered (cropped, binned) image.
    An empty or all-zero ``d`` means no distortion in plumb_bob, rational_polynomial or an
    empty, 'none' or 'pinhole' model; other models (equidistant) are refused with any ``d``.

    Raises:
        UncalibratedCamera: K[0] is 0.
        ValueError: zero image size (also after ROI and binning), an ROI past the
            image, a negative or non-finite focal length, a last row of K other than
            (0, 0, 1), non-finite distortion
            coefficients, an unsupported distortion model, or a distortion vector
            of the wrong length.
    """
    K = np.asarray(msg.k, dtype=np.float64).reshape(3, 3).copy()
    if K[0, 0] == 0.0:
        raise UncalibratedCamera('CameraInfo K[0] is 0: the camera is uncalibrated')
    width, height = int(msg.width), int(msg.height)
    if width <= 0 or height <= 0:
        raise ValueError(f'CameraInfo has zero image size {width}x{height}')
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0.0 or K[1, 1] <= 0.0:
        raise ValueError(
            f'CameraInfo K has no positive focal length (fx={K[0, 0]}, fy={K[1, 1]}); '
            'is the camera calibrated?')
    if K[2].tolist() != [0.0, 0.0, 1.0]:
        raise ValueError(f'CameraInfo K has the last row {K[2].tolist()}, not [0, 0, 1]: it '
                         'is no camera matrix')
    dist = np.asarray(msg.d, dtype=np.float64).ravel()
    model = str(msg.distortion_model)
    if not np.all(np.isfinite(dist)):
        raise ValueError(f'CameraInfo D has non-finite coefficients {dist.tolist()}')
    # Zero coefficients are a pinhole only in the pinhole models: an equidistant (fisheye)
    # lens without them still maps angles, not their tangents, to the image radius.
    undistorted = model.lower() in _NO_DISTORTION_MODELS
    if model not in _DISTORTION_LENGTHS and not (undistorted and not np.any(dist)):
        raise ValueError(
            f'CameraInfo distortion model {model!r} is not supported; supported: '
            + ', '.join(_DISTORTION_LENGTHS) + ", or an empty, 'none' or 'pinhole' model "
            'with zero D')
    if len(dist) == 0 or not np.any(dist):
        dist = np.zeros(5)
    elif len(dist) not in _DISTORTION_LENGTHS[model]:
        raise ValueError(
            f'CameraInfo {model} needs {" or ".join(map(str, _DISTORTION_LENGTHS[model]))} '
            f'distortion coefficients, got {len(dist)}')
    roi = getattr(msg, 'roi', None)
    if roi is not None and int(roi.width) > 0 and int(roi.height) > 0:
        if int(roi.x_offset) + int(roi.width) > width or \
                int(roi.y_offset) + int(roi.height) > height:
            raise ValueError(f'CameraInfo ROI {int(roi.width)}x{int(roi.height)} at '
                             f'({int(roi.x_offset)}, {int(roi.y_offset)}) extends past the '
                             f'{width}x{height} image')
        K[0, 2] -= int(roi.x_offset)
        K[1, 2] -= int(roi.y_offset)
        width, height = int(roi.width), int(roi.height)
    bin_x = max(1, int(getattr(msg, 'binning_x', 0) or 0))
    bin_y = max(1, int(getattr(msg, 'binning_y', 0) or 0))
    if bin_x > 1 or bin_y > 1:
        K[0] /= bin_x
        K[1] /= bin_y
        if width < bin_x or height < bin_y:
            raise ValueError(f'CameraInfo binning {bin_x}x{bin_y} leaves no image of the '
                             f'{width}x{height} px')
        width, height = width // bin_x, height // bin_y
    return Intrinsics(K, dist, width, height)


def quaternion_from_yaw(yaw_rad: float) -> Tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by ``yaw_rad`` [rad] about z (a planar pose's orientation)."""
    return 0.0, 0.0, math.sin(0.5 * yaw_rad), math.cos(0.5 * yaw_rad)


def yaw_from_quaternion(x: float, y: float, z: float, w: float) -> float:
    """Return the yaw [rad] (rotation about z, in (-pi, pi]) of a quaternion.

    The quaternion may have any non-zero length; NaN for a zero one (no orientation), as for
    non-finite parts.
    """
    norm2 = x * x + y * y + z * z + w * w
    if not norm2 > 0.0:
        return math.nan
    return math.atan2(2.0 * (w * z + x * y), norm2 - 2.0 * (y * y + z * z))


def odometry_to_pose(msg) -> Tuple[int, float, float, float]:
    """Return ``(stamp_ns, x_m, y_m, yaw_rad)`` of a nav_msgs/Odometry-like message.

    The pose is base_link (``child_frame_id``) in the odometry frame; only the
    planar part is kept. The yaw is NaN for a zero orientation quaternion.
    """
    position = msg.pose.pose.position
    q = msg.pose.pose.orientation
    return (stamp_to_ns(msg.header.stamp), float(position.x), float(position.y),
            yaw_from_quaternion(float(q.x), float(q.y), float(q.z), float(q.w)))


def header_stamp_ns(msg) -> Optional[int]:
    """Return the header stamp [ns] of a message, or None without a header or when it is 0."""
    header = getattr(msg, 'header', None)
    if header is None:
        return None
    ns = stamp_to_ns(header.stamp)
    return ns if ns != 0 else None
