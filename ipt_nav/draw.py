"""Debug overlay in the style of the chapter's figures 11-15 (OpenCV drawing only).

Left: the newer frame with ground features blue, obstacle features red,
unclassified ones grey, obstacle contours orange, contact points pink (triangles
where a textured floor ends at a plain obstacle) and the horizon row. Right: a
bird's-eye view of the semicircular ROI with the polar histogram (occupied
sectors red, sectors only blocked by an occupied neighbour's inflation dark red, observed
free ones green, unobserved ones grey), the contact points and the steering vector in green
(a red cross when the command is a stop).
"""

import math

import cv2
import numpy as np

from ipt_nav.classifier import GROUND, OBSTACLE, UNCLASSIFIED
from ipt_nav.edges import point_mask

# BGR colours.
BLUE = (255, 80, 0)
RED = (0, 0, 255)
GREY = (160, 160, 160)
ORANGE = (0, 140, 255)
PINK = (203, 102, 255)
GREEN = (0, 200, 0)
WHITE = (255, 255, 255)
FEATURE_COLOURS = {GROUND: BLUE, OBSTACLE: RED, UNCLASSIFIED: GREY}
# Polar panel sector fills: occupied, blocked by inflation only, observed free, unobserved.
OCCUPIED_FILL = (40, 40, 200)
BLOCKED_FILL = (50, 50, 110)
FREE_FILL = (60, 90, 60)
UNSEEN_FILL = (70, 70, 70)


def check_image_path(path) -> None:
    """Raise OSError unless OpenCV can write an image to ``path`` (by its extension)."""
    if not cv2.haveImageWriter(str(path)):
        raise OSError(f'cannot write {path}: unknown image type, .png or .jpg expected')


def write_image(path, image: np.ndarray) -> None:
    """Write an (H, W) or (H, W, 3) BGR uint8 image to ``path``.

    Its extension names the format; raise OSError when that is unknown or the write fails.
    """
    check_image_path(path)
    if not cv2.imwrite(str(path), image):
        raise OSError(f'cannot write {path}')


def _scale_for(height: int) -> int:
    """Integer up-scaling so small frames stay legible (256x192 -> x2)."""
    return max(1, int(round(384 / max(height, 1))))


def _to_canvas(xy, k: int):
    """Map image coordinates [px] to those of a k-fold nearest-neighbour up-scaling.

    Pixel centres are at integers: pixel x covers x*k .. x*k + k - 1, centred at (x + 0.5)*k - 0.5.
    """
    return (xy + 0.5) * k - 0.5


def _dots(canvas: np.ndarray, centres: np.ndarray, radius_px: int, colour) -> None:
    """Paint filled discs of ``radius_px`` at (N, 2) pixel ``centres`` (u, v) of a canvas.

    The (H, W, 3) canvas is painted in place, all at once (:func:`ipt_nav.edges.point_mask`
    by a disc).
    """
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius_px + 1, 2 * radius_px + 1))
    canvas[point_mask(canvas.shape[:2], centres, disc).view(bool)] = colour


def annotate_frame(result, image: np.ndarray) -> np.ndarray:
    """Return the (k*H, k*W, 3) uint8 BGR frame with the classification drawn on it.

    ``image`` is the newer frame, (H, W) mono or (H, W, 3) BGR uint8; ``k = _scale_for(H)``.
    """
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    k = _scale_for(gray.shape[0])
    canvas = cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR)
    if result.contours is not None:
        canvas[result.contours.edges] = (0.5 * canvas[result.contours.edges] + 60).astype(np.uint8)
        canvas[result.contours.obstacle | result.contours.traces] = ORANGE
    canvas = cv2.resize(canvas, (gray.shape[1] * k, gray.shape[0] * k),
                        interpolation=cv2.INTER_NEAREST)
    if math.isfinite(result.horizon_row) and 0 <= result.horizon_row < gray.shape[0]:
        y = int(round(_to_canvas(result.horizon_row, k)))
        cv2.line(canvas, (0, y), (canvas.shape[1] - 1, y), GREEN, 1, cv2.LINE_AA)
    if result.features is not None:
        pix = _to_canvas(result.features.uv, k)
        for label, colour in FEATURE_COLOURS.items():
            _dots(canvas, pix[result.features.label == label], 2 * k, colour)
    if result.contacts is not None:
        pix = np.rint(_to_canvas(result.contacts.uv, k)).astype(np.int32)
        for (u, v), inside, end in zip(pix, result.contacts.in_roi, result.contacts.floor_end):
            cv2.drawMarker(canvas, (int(u), int(v)), PINK,
                           cv2.MARKER_TRIANGLE_UP if end else cv2.MARKER_DIAMOND,
                           4 * k if inside else 2 * k, 1 + int(inside))
    text = f'{result.status}: {result.reason}'
    cv2.putText(canvas, text[:60], (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, WHITE, 1,
                cv2.LINE_AA)
    return canvas


def polar_panel(result, size_px: int, roi_radius_m: float) -> np.ndarray:
    """Return a (size_px, size_px, 3) uint8 BGR bird's-eye view of the ROI histogram."""
    panel = np.full((size_px, size_px, 3), 30, np.uint8)
    r_px = 0.45 * size_px
    centre = np.array([size_px / 2.0, 0.9 * size_px])
    m_to_px = r_px / roi_radius_m

    def to_px(rng, bearing):
        # Forward is up, left is left.
        return np.column_stack((centre[0] - rng * np.sin(bearing) * m_to_px,
                                centre[1] - rng * np.cos(bearing) * m_to_px))

    occ = result.occupancy
    if occ is not None:
        arc = np.linspace(0.0, 1.0, 8)
        for i in range(len(occ.counts)):
            lo, hi = occ.sector_edges_rad[i], occ.sector_edges_rad[i + 1]
            b = lo + (hi - lo) * arc
            poly = np.vstack((centre, to_px(np.full_like(b, roi_radius_m), b)))
            if occ.occupied[i]:
                reach = min(occ.nearest_m[i], roi_radius_m)
                colour = OCCUPIED_FILL
                poly = np.vstack((centre, to_px(np.full_like(b, reach), b)))
            elif occ.blocked[i]:
                colour = BLOCKED_FILL
            elif occ.observed[i]:
                colour = FREE_FILL
            else:
                colour = UNSEEN_FILL
            cv2.fillPoly(panel, [np.rint(poly).astype(np.int32)], colour, cv2.LINE_AA)
            cv2.polylines(panel, [np.rint(np.vstack((centre, to_px(
                np.array([roi_radius_m]), np.array([lo]))))).astype(np.int32)], False,
                (90, 90, 90), 1, cv2.LINE_AA)
    b = np.linspace(-math.pi / 2, math.pi / 2, 64)
    cv2.polylines(panel, [np.rint(to_px(np.full_like(b, roi_radius_m), b)).astype(np.int32)],
                  False, WHITE, 1, cv2.LINE_AA)
    if result.contacts is not None and len(result.contacts.uv):
        sel = result.contacts.in_roi
        _dots(panel, to_px(result.contacts.range_m[sel], result.contacts.bearing_rad[sel]), 2,
              PINK)
    tip_c = tuple(int(round(c)) for c in centre)
    cmd = result.command
    if cmd.stop:
        cv2.drawMarker(panel, tip_c, RED, cv2.MARKER_TILTED_CROSS, 20, 3)
    elif result.steering is not None and not result.steering.stop:
        # Driving, or turning in place to this heading.
        tip = to_px(np.array([roi_radius_m]), np.array([result.steering.angle_rad]))[0]
        cv2.arrowedLine(panel, tip_c, tuple(int(round(c)) for c in tip), GREEN, 2,
                        cv2.LINE_AA, tipLength=0.08)
    cv2.putText(panel, f'v {cmd.linear_m_s:.2f} m/s  w {cmd.angular_rad_s:+.2f} rad/s',
                (6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.4, WHITE, 1, cv2.LINE_AA)
    return panel


def debug_image(result, image: np.ndarray) -> np.ndarray:
    """Annotated frame and polar panel side by side: (k*H, k*W + k*H, 3) uint8 BGR.

    Args:
        result: a :class:`ipt_nav.pipeline.FrameResult`.
        image: the newer frame, (H, W) mono or (H, W, 3) BGR uint8.
    """
    frame = annotate_frame(result, image)
    # Without a histogram the panel holds no point to place: any radius draws the empty ROI.
    roi = result.occupancy.roi_radius_m if result.occupancy is not None else 1.0
    return np.hstack((frame, polar_panel(result, frame.shape[0], roi)))
