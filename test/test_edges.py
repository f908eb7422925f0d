"""Edge map, hysteresis and contour tracing (Section 5.1)."""

import numpy as np
import pytest

from ipt_nav.config import Config
from ipt_nav.edges import (Trace, gaussian_derivative_kernel, hysteresis, obstacle_contours,
                           point_mask, vertical_edge_strength)

CFG = Config()


def test_step_edge_response_equals_step_height():
    img = np.zeros((20, 40), np.uint8)
    img[:, 20:] = 100
    s = vertical_edge_strength(img, 1.0)
    assert s.max() == pytest.approx(100.0, rel=0.02)
    assert s[:, :15].max() == pytest.approx(0.0, abs=1e-3)
    k = gaussian_derivative_kernel(1.5)
    assert k.shape == (1, 11) and k.sum() == pytest.approx(0.0, abs=1e-6)


def test_hysteresis_keeps_weak_pixels_connected_to_strong_ones():
    s = np.zeros((10, 10), np.float32)
    s[1:5, 2] = 45.0          # weak column ...
    s[5, 2] = 60.0            # ... touching a strong pixel: kept
    s[1:5, 7] = 45.0          # weak column alone: dropped
    e = hysteresis(s, 40.0, 50.0)
    assert e[1:6, 2].all() and not e[:, 7].any()


def test_hysteresis_thresholds_count_a_strength_equal_to_them():
    s = np.zeros((10, 10), np.float32)
    s[1:5, 2], s[5, 2] = 40.0, 50.0           # exactly low, touching exactly high: kept
    s[1:5, 7], s[5, 7] = 39.99, 50.0          # just under low: only the strong pixel
    e = hysteresis(s, 40.0, 50.0)
    assert e[1:6, 2].all() and e[5, 7] and not e[1:5, 7].any()
    assert not hysteresis(s, 40.0, 50.01).any()       # nothing reaches high


def test_each_vertical_step_gives_one_edge_pixel_per_row():
    # A dark band and a lighter step: three steps, the response of each several pixels wide.
    img = np.full((30, 80), 200, np.uint8)
    img[:, 20:40] = 40
    img[:, 55:] = 120
    s = vertical_edge_strength(img, CFG.edge_sigma_px)
    assert (s[0] >= CFG.edge_low).sum() > 3
    e = hysteresis(s, CFG.edge_low, CFG.edge_high)
    # Only the maximum along the row is kept: the edges are one pixel wide.
    assert np.all(e.sum(axis=1) == 3)
    for step in (20, 40, 55):
        assert np.all(e[:, step - 1:step + 2].sum(axis=1) == 1)


def test_trace_follows_a_broken_slanted_edge_to_its_bottom_and_stops_at_ground():
    edges = np.zeros((30, 20), bool)
    rows = np.arange(2, 25)
    edges[rows, 5 + rows // 6] = True
    edges[12:14] = False                   # a 2-row break
    stop = np.zeros_like(edges)
    seed = np.zeros_like(edges)
    seed[2, 5] = True
    trace = Trace.build(edges, stop, seed, max_gap_px=3)
    assert trace.ends().tolist() == [[5 + 24 // 6, 24]]
    visited = trace.visited()
    assert visited[24, 9] and visited.sum() == edges.sum()
    assert Trace.build(edges, stop, seed, max_gap_px=0).ends().tolist() == [[5 + 11 // 6, 11]]
    stop[18, 5 + 18 // 6] = True
    assert Trace.build(edges, stop, seed, max_gap_px=3).ends().tolist() == [[8, 18]]


def test_dark_box_contour_ends_where_the_box_meets_the_floor():
    img = np.full((120, 160), 200, np.uint8)
    img[30:90, 60:100] = 40                 # a dark box whose bottom is row 89
    obstacle = np.array([[60.0, 40.0]])      # a feature on its left border
    ground = np.array([[30.0, 110.0]])
    c = obstacle_contours(img, obstacle, ground, CFG)
    assert c.obstacle[30:90, 59:62].any(axis=1).all()
    assert not c.obstacle[:, 95:].any()      # the right border has no obstacle feature
    assert len(c.contact_uv) >= 1
    assert np.all(np.abs(c.contact_uv[:, 1] - 89) <= 1)
    assert np.all(np.abs(c.contact_uv[:, 0] - 59.5) <= 1.5)


def test_the_feature_window_reaches_further_up_and_down_than_sideways():
    # The window is 9 px wide and 15 px high: an edge 6 px beside a feature is outside
    # it, an edge ending 6 px above a feature inside.
    assert (CFG.window_width_px, CFG.window_height_px) == (9, 15)
    img = np.full((60, 100), 200, np.uint8)
    img[10:30, 30:60] = 40                  # its left border is column 30, rows 10-29
    ground = np.zeros((0, 2))
    beside = obstacle_contours(img, np.array([[36.0, 20.0]]), ground, CFG)
    assert beside.edges[10:30, 30].all()
    assert not beside.obstacle.any() and len(beside.contact_uv) == 0
    below = obstacle_contours(img, np.array([[30.0, 35.0]]), ground, CFG)
    assert below.obstacle[10:30, 30].all() and not below.obstacle[:, 31:].any()
    assert below.contact_uv.tolist() == [[30, 29]]


def test_hysteresis_keeps_a_diagonal_weak_chain_touching_a_strong_pixel():
    s = np.zeros((10, 12), np.float32)
    s[np.arange(5), 2 + np.arange(5)] = 45.0    # weak, one column further right per row
    s[5, 7] = 60.0                              # diagonal to the last weak pixel
    e = hysteresis(s, 40.0, 50.0)
    assert e[np.arange(6), 2 + np.arange(6)].all() and e.sum() == 6


def test_trace_follows_an_edge_slanting_to_the_left_to_its_bottom():
    # The mirror image of the slanted edge above: drift is allowed either way.
    edges = np.zeros((30, 20), bool)
    rows = np.arange(2, 25)
    edges[rows, 14 - rows // 6] = True
    stop, seed = np.zeros_like(edges), np.zeros_like(edges)
    seed[2, 14] = True
    assert Trace.build(edges, stop, seed, max_gap_px=0).ends().tolist() == [[14 - 24 // 6, 24]]


def test_contour_trace_stops_within_the_ground_stop_radius_of_a_ground_feature():
    # The box's left border is column 60; a ground feature 2 px beside it at row 70 stops
    # the trace on entering its 5x5 disc (row 69), one 3 px beside does not.
    assert CFG.ground_stop_radius_px == 2
    img = np.full((120, 160), 200, np.uint8)
    img[30:90, 60:100] = 40
    obstacle = np.array([[60.0, 40.0]])
    near = obstacle_contours(img, obstacle, np.array([[62.0, 70.0]]), CFG)
    assert near.contact_uv.tolist() == [[60, 69]]
    far = obstacle_contours(img, obstacle, np.array([[63.0, 70.0]]), CFG)
    assert far.contact_uv.tolist() == [[60, 89]]


def test_point_mask_ignores_pixels_outside_the_image():
    uv = np.array([[-2.0, 5.0], [5.0, -3.0], [10.4, 5.0], [5.0, 9.6], [3.0, 4.0]])
    mask = point_mask((10, 10), uv, np.ones((1, 1), np.uint8))
    assert mask.sum() == 1 and mask[4, 3] == 1


def test_an_edge_on_the_last_column_is_kept():
    img = np.zeros((10, 40), np.uint8)
    img[:, -1] = 200                        # the step between the last two columns
    e = hysteresis(vertical_edge_strength(img, CFG.edge_sigma_px), CFG.edge_low, CFG.edge_high)
    assert np.all(np.flatnonzero(e.any(axis=0)) == [39]) and e[:, 39].all()


def test_an_edge_on_the_first_column_is_kept_one_pixel_wide():
    # A strength map by hand (low 40, high 45): row 1 peaks at column 0, although the last
    # column of row 0 before it in memory is stronger; row 2's plateau keeps its right end.
    strength = np.zeros((3, 4), np.float32)
    strength[0, 3], strength[1, 0], strength[2, :2] = 60.0, 50.0, 50.0
    e = hysteresis(strength, 40.0, 45.0)
    assert np.argwhere(e).tolist() == [[0, 3], [1, 0], [2, 1]]


def test_point_mask_keeps_the_last_row_and_column():
    mask = point_mask((10, 8), np.array([[7.0, 9.0], [7.4, 9.4]]), np.ones((1, 1), np.uint8))
    assert mask.sum() == 1 and mask[9, 7] == 1


def test_a_trace_jumps_a_missing_row_of_a_diagonal_edge():
    # A 45 deg edge with row 5 missing: the step from row 4 to row 6 drifts two columns,
    # one per row (trace_gap_px 1).
    edges = np.zeros((10, 12), bool)
    rows = np.r_[0:5, 6:10]
    edges[rows, rows] = True
    seed = np.zeros_like(edges)
    seed[0, 0] = True
    trace = Trace.build(edges, np.zeros_like(edges), seed, max_gap_px=1)
    assert trace.ends().tolist() == [[9, 9]]


def test_a_trace_down_every_row_of_the_image_ends_on_the_last():
    # The longest trace, H - 1 steps: the pointer doubling takes enough of them at every
    # height, also just past a power of two.
    for h in range(1, 70):
        edges = np.zeros((h, 3), bool)
        edges[:, 1] = True
        seed = np.zeros_like(edges)
        seed[0, 1] = True
        assert Trace.build(edges, np.zeros_like(edges), seed).ends().tolist() == [[1, h - 1]]


def test_the_kernel_is_the_derivative_of_a_gaussian_with_unit_positive_lobe():
    # -x exp(-x^2 / (2 sigma^2)) on x = -r..r, r = ceil(3 sigma), scaled so that the
    # positive lobe sums to 1 (a step of height A answers A).
    for sigma in (1.0, 1.3, 3.0):
        k = gaussian_derivative_kernel(sigma).ravel()
        r = int(np.ceil(3.0 * sigma))
        x = np.arange(-r, r + 1)
        shape = -x * np.exp(-0.5 * (x / sigma) ** 2)
        np.testing.assert_allclose(k, shape / shape[shape > 0].sum(), rtol=1e-6, atol=1e-9)
        assert np.argmax(k) == r - round(sigma)        # the lobe peaks one sigma left


def test_an_edge_on_the_last_column_peaks_against_its_left_neighbour_only():
    # Strengths by hand, all above high: the last column is a peak when it is at least its
    # left neighbour, whatever the next row in memory or the columns further left hold.
    strength = np.array([[0, 0, 0, 0, 50, 50],       # a plateau ends there: a peak
                         [60, 0, 0, 70, 80, 50],     # below its neighbour: none
                         [0, 0, 0, 90, 46, 47],      # above it, below column 3: a peak
                         [0, 0, 100, 0, 0, 48]], np.float32)
    e = hysteresis(strength, 40.0, 45.0)
    assert np.argwhere(e).tolist() == [[0, 5], [1, 0], [1, 4], [2, 3], [2, 5], [3, 2], [3, 5]]


def test_point_mask_keeps_the_first_row_and_column():
    mask = point_mask((10, 8), np.array([[0.0, 0.0], [-0.4, 0.3]]), np.ones((1, 1), np.uint8))
    assert mask.sum() == 1 and mask[0, 0] == 1
