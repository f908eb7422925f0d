"""Debug overlay: layout and what is painted where."""

import re
from types import SimpleNamespace

import numpy as np
import pytest

from ipt_nav import draw
from ipt_nav.classifier import GROUND, OBSTACLE, UNCLASSIFIED
from ipt_nav.steering import STOP, Command


def _result(uv, label):
    return SimpleNamespace(contours=None, contacts=None, occupancy=None, steering=None,
                           features=SimpleNamespace(uv=np.asarray(uv, np.float64),
                                                    label=np.asarray(label, np.int8)),
                           horizon_row=np.nan, status='ok', reason='test', command=STOP)


def test_feature_dots_take_their_label_colour_and_the_frame_keeps_its_size():
    gray = np.full((192, 256), 100, np.uint8)
    uv = [(40.0, 120.0), (200.0, 150.0), (120.0, 80.0), (-5.0, 10.0), (300.0, 500.0)]
    labels = [GROUND, OBSTACLE, UNCLASSIFIED, GROUND, OBSTACLE]     # the last two off-image
    out = draw.debug_image(_result(uv, labels), gray)
    k = 2                                                           # 192 rows -> x2
    assert out.shape == (192 * k, 256 * k + 192 * k, 3) and out.dtype == np.uint8
    for (u, v), label in list(zip(uv, labels))[:3]:
        row, col = int(round((v + 0.5) * k - 0.5)), int(round((u + 0.5) * k - 0.5))
        assert tuple(out[row, col]) == draw.FEATURE_COLOURS[label]
        # A disc of radius 2k: 2k pixels away still painted, 2k + 1 not.
        assert tuple(out[row, col + 2 * k]) == draw.FEATURE_COLOURS[label]
        assert tuple(out[row, col + 2 * k + 1]) == (100, 100, 100)
    # Later labels paint over earlier ones where dots overlap, as the colour table orders them.
    both = draw.annotate_frame(_result([(50.0, 50.0), (51.0, 50.0)], [GROUND, OBSTACLE]), gray)
    assert tuple(both[100, 102]) == draw.FEATURE_COLOURS[OBSTACLE]


def test_write_image_says_why_it_cannot_write(tmp_path):
    image = np.zeros((4, 6, 3), np.uint8)
    draw.write_image(tmp_path / 'ok.png', image)
    assert (tmp_path / 'ok.png').read_bytes()[:4] == b'\x89PNG'
    for path, why in ((tmp_path / 'view.xyz', 'unknown image type, .png or .jpg expected'),
                      (tmp_path / 'missing' / 'x.png', f'cannot write {tmp_path}')):
        with pytest.raises(OSError, match=re.escape(why)):
            draw.write_image(path, image)


def test_the_panel_shows_the_heading_unless_the_command_is_a_stop():
    heading = SimpleNamespace(stop=False, angle_rad=-1.0)          # a free gap to the right
    turning = Command(0.0, -0.3, False)                             # turning in place to it
    for command, arrow in ((Command(0.04, -0.5, False), True), (turning, True), (STOP, False)):
        result = _result(np.zeros((0, 2)), np.zeros(0))
        result.steering, result.command = heading, command
        panel = draw.polar_panel(result, 200, 1.5)
        green = np.all(panel == draw.GREEN, axis=2)
        red = np.all(panel == draw.RED, axis=2)
        assert green.any() == arrow and red.any() != arrow, command
        if arrow:                   # to the right of the robot: the right half of the panel
            assert green[:, 100:].sum() > 10 * green[:, :100].sum()
        else:                       # the cross on the robot
            rows, cols = np.nonzero(red)
            assert abs(rows.mean() - 180) < 2 and abs(cols.mean() - 100) < 2


def test_marks_are_centred_on_the_pixel_they_mark_after_up_scaling():
    # 128 rows -> x3: pixel (10, 20) covers columns 30..32 and rows 60..62, centred at (31, 61).
    gray = np.full((128, 128), 100, np.uint8)
    result = _result([(10.0, 20.0)], [OBSTACLE])
    result.horizon_row = 40.0
    canvas = draw.annotate_frame(result, gray)
    rows, cols = np.nonzero(np.all(canvas == draw.FEATURE_COLOURS[OBSTACLE], axis=2))
    assert (rows.min() + rows.max()) / 2 == 61 and (cols.min() + cols.max()) / 2 == 31
    green = canvas[:, 60:, 1].astype(int) - canvas[:, 60:, 2]       # anti-aliased: G over R
    assert np.argmax(green.sum(axis=1)) == 121                      # row 40 covers 120..122


def test_sectors_blocked_only_by_inflation_are_drawn_apart_from_free_and_occupied_ones():
    from ipt_nav.config import Config
    from ipt_nav.occupancy import polar_histogram
    cfg = Config(sector_deg=10.0, obstacle_inflation_m=0.3)
    # One contact straight ahead-left at 1 m: sector 9 (0..10 deg) occupied, its inflation
    # asin(0.3) = 17.5 deg blocks sectors 7, 8, 10 and 11; the right half is observed, the
    # far left not.
    observed = np.arange(18) < 14
    occupancy = polar_histogram(np.array([[1.0, 0.09]]), observed, cfg)
    assert occupancy.occupied.tolist() == [i == 9 for i in range(18)]
    assert np.flatnonzero(occupancy.blocked & ~occupancy.occupied).tolist() == [7, 8, 10, 11]
    result = _result(np.zeros((0, 2)), np.zeros(0))
    result.occupancy = occupancy
    size = 400
    panel = draw.polar_panel(result, size, cfg.roi_radius_m)
    centre = np.array([size / 2.0, 0.9 * size])
    for i, fill in ((9, draw.OCCUPIED_FILL), (8, draw.BLOCKED_FILL), (11, draw.BLOCKED_FILL),
                    (3, draw.FREE_FILL), (12, draw.FREE_FILL), (16, draw.UNSEEN_FILL)):
        bearing = occupancy.sector_centres_rad[i]
        reach = 0.5 * 0.45 * size                   # half the ROI's radius on the panel
        u, v = centre + reach * np.array([-np.sin(bearing), -np.cos(bearing)])
        assert tuple(panel[int(round(v)), int(round(u))]) == fill, i


def test_ground_features_are_blue_and_obstacle_features_red():
    gray = np.full((192, 256), 100, np.uint8)
    out = draw.annotate_frame(_result([(40.0, 120.0), (200.0, 150.0)], [GROUND, OBSTACLE]), gray)
    b, g, r = (int(c) for c in out[241, 81])                    # (40, 120) at x2
    assert b > 200 and r < 50                                   # BGR: blue
    b, g, r = (int(c) for c in out[301, 401])
    assert r > 200 and b < 50                                   # red


def test_contours_are_orange_and_contact_marks_say_where_the_floor_ends_and_the_roi_is():
    gray = np.full((96, 128), 100, np.uint8)                    # 96 rows -> x4
    result = _result(np.zeros((0, 2)), np.zeros(0))
    edges, obstacle = np.zeros((96, 128), bool), np.zeros((96, 128), bool)
    edges[10, 10:20] = True
    obstacle[30, 10:20] = True
    result.contours = SimpleNamespace(edges=edges, obstacle=obstacle, traces=np.zeros_like(edges))
    result.contacts = SimpleNamespace(uv=np.array([[40.0, 60.0], [100.0, 60.0]]),
                                      in_roi=np.array([True, False]),
                                      floor_end=np.array([True, False]),
                                      range_m=np.array([1.0, 2.5]),
                                      bearing_rad=np.array([0.5, -0.5]))
    canvas = draw.annotate_frame(result, gray)
    assert tuple(canvas[41, 41]) == (110, 110, 110)             # an edge, brightened grey
    assert tuple(canvas[121, 41]) == draw.ORANGE
    pink = np.all(canvas == draw.PINK, axis=2)
    for (u, v), size_px in (((40, 60), 16), ((100, 60), 8)):
        cu, cv = (u + 0.5) * 4 - 0.5, (v + 0.5) * 4 - 0.5
        rows, cols = np.nonzero(pink[int(cv) - 12:int(cv) + 13, int(cu) - 12:int(cu) + 13])
        assert cols.max() - cols.min() == pytest.approx(size_px, abs=2)
        if u == 100:    # the diamond is symmetric about the pixel's centre on the canvas
            assert (cols.min() + cols.max()) / 2 + int(cu) - 12 == pytest.approx(cu, abs=0.5)
            assert (rows.min() + rows.max()) / 2 + int(cv) - 12 == pytest.approx(cv, abs=0.5)
        width = [np.sum(rows == r) for r in (rows.min(), rows.max())]
        if u == 40:     # a triangle pointing up: a point on top, a wide base
            assert width[1] > 3 * width[0]
        else:           # a diamond: points on top and at the bottom
            assert max(width) <= 2
    # The panel: the contact in the ROI, 0.5 rad to the left, 1 m off; not the other one.
    panel = draw.polar_panel(result, 400, 1.5)
    rows, cols = np.nonzero(np.all(panel == draw.PINK, axis=2))
    reach = 1.0 * 0.45 * 400 / 1.5
    assert np.mean(cols) == pytest.approx(200 - reach * np.sin(0.5), abs=1)
    assert np.mean(rows) == pytest.approx(360 - reach * np.cos(0.5), abs=1)


def test_an_occupied_sector_is_drawn_out_to_its_nearest_contact_only():
    from ipt_nav.config import Config
    from ipt_nav.occupancy import polar_histogram
    cfg = Config(sector_deg=10.0)
    occupancy = polar_histogram(np.array([[0.75, 0.07]]), np.ones(18, bool), cfg)
    assert occupancy.occupied[9] and occupancy.nearest_m[9] == pytest.approx(0.753, abs=1e-3)
    result = _result(np.zeros((0, 2)), np.zeros(0))
    result.occupancy = occupancy
    panel = draw.polar_panel(result, 400, cfg.roi_radius_m)
    bearing = occupancy.sector_centres_rad[9]
    for range_m, fill in ((0.6, draw.OCCUPIED_FILL), (1.0, (30, 30, 30))):
        reach = range_m * 0.45 * 400 / cfg.roi_radius_m
        u, v = np.array([200.0, 360.0]) + reach * np.array([-np.sin(bearing), -np.cos(bearing)])
        assert tuple(panel[int(round(v)), int(round(u))]) == fill, range_m
