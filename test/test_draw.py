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
        centre = out[int(round((v + 0.5) * k)), int(round((u + 0.5) * k))]
        assert tuple(centre) == draw.FEATURE_COLOURS[label]
        # A disc of radius 2k: 2k pixels away still painted, 2k + 2 not.
        assert tuple(out[int(round((v + 0.5) * k)), int(round((u + 0.5) * k)) + 2 * k]) == \
            draw.FEATURE_COLOURS[label]
        assert tuple(out[int(round((v + 0.5) * k)), int(round((u + 0.5) * k)) + 2 * k + 2]) == \
            (100, 100, 100)
    # Later labels paint over earlier ones where dots overlap, as the colour table orders them.
    both = draw.annotate_frame(_result([(50.0, 50.0), (51.0, 50.0)], [GROUND, OBSTACLE]), gray)
    assert tuple(both[101, 103]) == draw.FEATURE_COLOURS[OBSTACLE]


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
