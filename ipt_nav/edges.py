"""Edge map and obstacle contours (Section 5.1).

A horizontal 1-D Gaussian-derivative convolution finds vertical edges, with
non-maximum suppression along the row and hysteresis thresholding. Edge pixels
inside a window around each obstacle feature seed traces that follow the edge
down the image to its last pixel or to a ground feature: the
obstacle-to-ground contact points.
"""

from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Optional, Tuple

import cv2
import numpy as np

from ipt_nav.config import Config


@dataclass(frozen=True)
class Contours:
    """Obstacle boundaries of one frame.

    ``obstacle`` and ``traces`` are only for display and computed on first use.

    Attributes:
        edges: (H, W) bool edge map after hysteresis.
        contact_uv: (M, 2) int32 contact pixels (u, v) [px].
        trace: the traced edge graph (:class:`Trace`).
        labels: (H, W) int32 edge component labels, valid on ``edges``.
        seed_labels: (K,) labels of the components holding a seed.
    """

    edges: np.ndarray
    contact_uv: np.ndarray
    trace: 'Trace'
    labels: np.ndarray
    seed_labels: np.ndarray

    @cached_property
    def obstacle(self) -> np.ndarray:
        """(H, W) bool edge components that touch an obstacle-feature window."""
        touched = np.zeros(self.labels.max() + 1, bool)
        touched[self.seed_labels] = True
        on = self.trace.flat
        obstacle = np.zeros(self.edges.shape, bool)
        obstacle.ravel()[on] = touched[self.labels.ravel()[on]]
        return obstacle

    @cached_property
    def traces(self) -> np.ndarray:
        """(H, W) bool pixels visited while tracing down."""
        return self.trace.visited()


def gaussian_derivative_kernel(sigma_px: float) -> np.ndarray:
    """Return a (1, 2r+1) float32 derivative-of-Gaussian kernel, r = ceil(3 sigma).

    Normalised so that an ideal step of height A gives a peak response of A.
    """
    r = int(np.ceil(3.0 * sigma_px))
    x = np.arange(-r, r + 1, dtype=np.float64)
    k = -x * np.exp(-0.5 * (x / sigma_px) ** 2)
    k /= k[k > 0].sum()
    return k.astype(np.float32).reshape(1, -1)


@lru_cache(maxsize=8)
def _correlation_kernel(sigma_px: float) -> np.ndarray:
    """Return the derivative kernel reversed, for cv2.filter2D (a correlation)."""
    return np.ascontiguousarray(gaussian_derivative_kernel(sigma_px)[:, ::-1])


def vertical_edge_strength(gray: np.ndarray, sigma_px: float) -> np.ndarray:
    """(H, W) float32 |dI/du| of an (H, W) uint8 image after Gaussian smoothing [grey levels]."""
    response = cv2.filter2D(gray.astype(np.float32), cv2.CV_32F, _correlation_kernel(sigma_px),
                            borderType=cv2.BORDER_REPLICATE)
    return np.abs(response, out=response)


def hysteresis(strength: np.ndarray, low: float, high: float) -> np.ndarray:
    """(H, W) bool edge pixels of an (H, W) float32 ``strength`` map.

    Edge pixels reach ``high``, or reach ``low`` and are 8-connected to one that reaches
    ``high`` (strength >= threshold, in its grey levels).

    Non-maxima along the row are suppressed first, so edges are one pixel wide.
    """
    return _hysteresis_components(strength, low, high)[0]


def _hysteresis_components(strength: np.ndarray, low: float, high: float):
    """Return the (H, W) bool edge map, the flat indices of its pixels and the component labels.

    The indices are (E,) int64 and ascending; the labels (H, W) int32 (valid on edges).
    """
    f = strength.ravel()
    peak = np.zeros(strength.shape, bool)
    # Along the flattened image; the first and last column are set apart.
    peak.ravel()[1:-1] = (f[1:-1] >= f[:-2]) & (f[1:-1] > f[2:])
    peak[:, 0] = strength[:, 0] > strength[:, 1]
    peak[:, -1] = strength[:, -1] >= strength[:, -2]
    weak = peak & (strength >= low)
    n, labels = cv2.connectedComponents(weak.view(np.uint8), connectivity=8)
    on = np.flatnonzero(weak)
    on_labels = labels.ravel()[on]
    keep = np.zeros(n, bool)
    keep[on_labels[f[on] >= high]] = True
    flat = on[keep[on_labels]]
    edges = np.zeros(strength.shape, bool)
    edges.ravel()[flat] = True
    return edges, flat, labels


def point_mask(shape: Tuple[int, int], uv: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """(H, W) uint8 mask: 1 at the rounded (N, 2) pixels ``uv`` inside the image, dilated.

    ``shape`` is (H, W), ``uv`` holds (u, v) [px] and ``kernel`` is the uint8 structuring
    element of the dilation.
    """
    mask = np.zeros(shape, np.uint8)
    pix = np.rint(np.asarray(uv, np.float64).reshape(-1, 2)).astype(np.int64)
    inside = (pix[:, 0] >= 0) & (pix[:, 0] < shape[1]) & (pix[:, 1] >= 0) & (pix[:, 1] < shape[0])
    mask[pix[inside, 1], pix[inside, 0]] = 1
    return cv2.dilate(mask, kernel)


def _successors(shape: Tuple[int, int], flat: np.ndarray, stop: np.ndarray,
                max_gap_px: int) -> np.ndarray:
    """Where each of the E edge pixels (``flat``, ascending flat indices) steps to.

    In an edge map of ``shape`` (H, W), the step goes to the first edge pixel,
    in order of distance, among the next ``max_gap_px + 1`` rows below,
    drifting at most one column per row. Pixels set in ``stop``, an (H, W) bool or 0/1
    mask, end their trace.

    Returns:
        (E,) int64 index of the next edge pixel (itself at an end).
    """
    h, w = shape
    pad = max_gap_px + 1
    wide = w + 2 * pad
    # Edge index of each pixel of the image padded left, right and below, -1
    # off the edges: no bounds checks, off-image is no edge.
    index = np.full((h + pad) * wide, -1, np.int32)
    ey, ex = np.divmod(flat, w)
    at = ey * wide + ex + pad
    index[at] = np.arange(len(flat))
    go = np.flatnonzero(stop.ravel()[flat] == 0)
    step = np.arange(len(flat))
    # Straight down first (most pixels of a vertical edge), then the others in order.
    nxt = index[at[go] + wide]
    down = nxt >= 0
    step[go[down]] = nxt[down]
    go = go[~down]
    below = index[at[go, None] + _search_offsets(wide, pad)]
    nxt = below[np.arange(len(go)), (below >= 0).argmax(axis=1)]
    step[go[nxt >= 0]] = nxt[nxt >= 0]
    return step


@lru_cache(maxsize=8)
def _search_offsets(wide: int, pad: int) -> np.ndarray:
    """(K,) flat offsets a trace may step to, nearest first, straight down left out (read-only).

    The rows 1..``pad`` below, in an image ``wide`` columns wide, at most one
    column of drift per row.
    """
    offsets = np.array([k * wide + dc for k in range(1, pad + 1)
                        for dc in sorted(range(-k, k + 1), key=abs)][1:])
    offsets.flags.writeable = False
    return offsets


@dataclass(frozen=True)
class Trace:
    """Downward traces from seed pixels over the E edge pixels of an (H, W) map.

    A trace steps to the nearest edge pixel in the next ``max_gap_px + 1`` rows
    below it, drifting at most one column per row (straight down first), and
    ends at its last edge pixel or on entering the ground-feature mask. Every
    edge pixel's end is found at once by pointer doubling over the successor map.

    Attributes:
        shape: (H, W).
        step: (E,) index of the edge pixel each one steps to (itself at an end).
        flat: (E,) ascending flat pixel index of each edge pixel.
        seeds: (K,) distinct edge indices the traces start from.
    """

    shape: Tuple[int, int]
    step: np.ndarray
    flat: np.ndarray
    seeds: np.ndarray

    @classmethod
    def build(cls, edges: np.ndarray, stop: np.ndarray, seed_mask: np.ndarray,
              max_gap_px: int = 0, flat: Optional[np.ndarray] = None) -> 'Trace':
        """Successor map (:func:`_successors`) and the seeds among the edge pixels.

        Args:
            edges: (H, W) bool edge map.
            stop, seed_mask: (H, W) bool or 0/1 masks of the ground features and
                of the pixels to start from (those off the edge map are ignored).
            max_gap_px: rows without edge that a trace may jump (broken borders).
            flat: ``np.flatnonzero(edges)`` when known.
        """
        flat = np.flatnonzero(edges) if flat is None else flat
        seeds = np.flatnonzero(seed_mask.ravel()[flat])
        return cls(edges.shape, _successors(edges.shape, flat, stop, max_gap_px), flat, seeds)

    def ends(self) -> np.ndarray:
        """(M, 2) int32 distinct end pixels (u, v) of the seeds' traces, by pointer doubling."""
        # Each step goes one row down or more, so a trace ends within H - 1 steps; k doublings
        # of the successor map take 2^k of them.
        end = self.step
        for _ in range(max(self.shape[0] - 2, 0).bit_length()):
            end = end[end]
        reached = np.zeros(len(self.flat), bool)
        reached[end[self.seeds]] = True
        v, u = np.divmod(self.flat[reached], self.shape[1])
        return np.column_stack((u, v)).astype(np.int32)

    def visited(self) -> np.ndarray:
        """(H, W) bool pixels the seeds' traces pass through."""
        seen = np.zeros(len(self.flat), bool)
        cur = self.seeds
        while len(cur):
            seen[cur] = True
            moved = self.step[cur]
            # A trace entering a visited pixel follows one that went on already.
            cur = moved[(moved != cur) & ~seen[moved]]
        visited = np.zeros(self.shape[0] * self.shape[1], bool)
        visited[self.flat[seen]] = True
        return visited.reshape(self.shape)


def obstacle_contours(gray: np.ndarray, obstacle_uv: np.ndarray, ground_uv: np.ndarray,
                      cfg: Config) -> Contours:
    """Edge map, obstacle boundaries and contact points of one (H, W) uint8 frame.

    Args:
        obstacle_uv, ground_uv: (N, 2) / (G, 2) pixels (u, v) of obstacle and ground
            features [px].
    """
    edges, flat, labels = _hysteresis_components(
        vertical_edge_strength(gray, cfg.edge_sigma_px), cfg.edge_low, cfg.edge_high)
    window = point_mask(edges.shape, obstacle_uv,
                        np.ones((cfg.window_height_px, cfg.window_width_px), np.uint8))
    size = 2 * cfg.ground_stop_radius_px + 1
    stop = point_mask(edges.shape, ground_uv,
                      cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size)))
    trace = Trace.build(edges, stop, window, cfg.trace_gap_px, flat)
    return Contours(edges, trace.ends(), trace, labels, labels.ravel()[flat[trace.seeds]])
