"""Tests of the synthetic scene renderer against closed-form geometry."""

import math

import cv2
import numpy as np
import pytest

from ipt_nav import synth
from ipt_nav.camera import CameraModel, Intrinsics
from ipt_nav.config import Config
from ipt_nav.geometry import backproject_to_floor, camera_pose, world_to_base

POSE = (0.3, -0.2, 0.15)  # robot pose in the world (x [m], y [m], yaw [rad])


def _distorted_camera():
    cam = synth.paper_camera()
    intr = Intrinsics(cam.intrinsics.K, np.array([-0.25, 0.06, 0.001, -0.001, 0.0]),
                      cam.width, cam.height)
    return CameraModel(intr, Config())


CAMERAS = {'paper': synth.paper_camera(), 'distorted': _distorted_camera()}


def _ahead(dx_m, dy_m, pose=POSE):
    """World (x, y) of the point (dx, dy) in base_link at ``pose``."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pose[0] + c * dx_m - s * dy_m, pose[1] + s * dx_m + c * dy_m


def _scene():
    bx, by = _ahead(1.6, 0.35)
    cx, cy = _ahead(2.4, -0.6)
    px, py = _ahead(1.0, -0.1)
    return synth.Scene(
        boxes=(synth.Box(bx, by, POSE[2] + 0.3, 0.4, 0.3, 0.35, texture_seed=1),),
        cylinders=(synth.Cylinder(cx, cy, 0.12, 1.5, texture_seed=2),),
        flat_items=(synth.FlatItem(px, py, POSE[2] + 0.2, 0.297, 0.21, texture_seed=3),),
        floor_seed=5)


def _pixel(uv):
    """Integer (row, column) of the pixel containing the point ``uv`` [px]."""
    return int(round(uv[1])), int(round(uv[0]))


def _base_points(world_xyz, pose=POSE):
    """(N, 3) world points to base_link at ``pose``."""
    world_xyz = np.asarray(world_xyz, float).reshape(-1, 3)
    return np.column_stack((world_to_base(world_xyz[:, :2], pose), world_xyz[:, 2]))


def test_deterministic_and_shapes():
    cam = CAMERAS['paper']
    a = synth.render(cam, POSE, _scene())
    synth.texture.cache_clear()
    b = synth.render(cam, POSE, _scene())
    for name in ('gray', 'labels', 'depth'):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == (192, 256)
        assert x.tobytes() == y.tobytes(), name
    assert a.gray.dtype == np.uint8 and a.labels.dtype == np.uint8
    assert a.depth.dtype == np.float32
    assert set(np.unique(a.labels)) == {0, 1, 2}
    # Noise is seeded too, and changes the image.
    n1 = synth.render(cam, POSE, _scene(), noise_std=3.0, noise_seed=7).gray
    n2 = synth.render(cam, POSE, _scene(), noise_std=3.0, noise_seed=7).gray
    assert n1.tobytes() == n2.tobytes() and n1.tobytes() != a.gray.tobytes()


@pytest.mark.parametrize('name', sorted(CAMERAS))
def test_floor_depth_is_the_floor_plane_intersection(name):
    cam = CAMERAS[name]
    r = synth.render(cam, POSE, synth.Scene(), supersample=1)
    vv, uu = np.mgrid[0:cam.height, 0:cam.width]
    uv = np.column_stack((uu.ravel(), vv.ravel())).astype(float)
    xy, lam = backproject_to_floor(cam, uv, POSE)
    floor = lam > 0
    assert np.array_equal(r.labels.ravel() == synth.LABEL_FLOOR, floor)
    R_wc, C_w = camera_pose(cam, POSE)
    points = np.column_stack((xy[floor], np.zeros(floor.sum())))
    depth_closed_form = ((points - C_w) @ R_wc)[:, 2]
    np.testing.assert_allclose(r.depth.ravel()[floor], depth_closed_form, rtol=1e-6)
    assert np.all(np.isinf(r.depth.ravel()[~floor]))
    assert np.all(r.labels.ravel()[~floor] == synth.LABEL_NONE)


def test_sky_above_horizon():
    # Without distortion the horizon is a straight row (with it, the floor test
    # above checks the labels pixel by pixel).
    cam = CAMERAS['paper']
    scene = _scene()
    r = synth.render(cam, POSE, scene)
    row = cam.horizon_row()
    assert 60 < row < 70
    # Where no object is in view the rows above the horizon are sky, below floor.
    free_cols = np.flatnonzero(~np.any(r.labels == synth.LABEL_OBSTACLE, axis=0))
    assert len(free_cols) > 50
    top = int(math.floor(row)) - 3
    assert np.all(r.labels[:top][:, free_cols] == synth.LABEL_NONE)
    assert np.all(r.labels[int(math.ceil(row)) + 3:][:, free_cols] == synth.LABEL_FLOOR)
    assert np.all(np.isinf(r.depth[:top][:, free_cols]))
    assert np.all(r.gray[:top][:, free_cols] == round(scene.sky_gray))


@pytest.mark.parametrize('name', sorted(CAMERAS))
def test_box_and_paper_labels_where_they_project(name):
    cam = CAMERAS[name]
    scene = _scene()
    r = synth.render(cam, POSE, scene)
    box, cyl, paper = scene.boxes[0], scene.cylinders[0], scene.flat_items[0]
    c, s = math.cos(box.yaw_rad), math.sin(box.yaw_rad)
    # Points inside the box's visible faces, shrunk away from the edges.
    box_pts = []
    for fx, fy in ((-0.5, 0.0), (0.0, -0.5), (-0.5, -0.3), (-0.3, -0.5)):
        for z in (0.1, 0.2, 0.3):
            lx, ly = fx * box.length_m * 0.999, fy * box.width_m * 0.999
            box_pts.append((box.x_m + c * lx - s * ly, box.y_m + s * lx + c * ly, z))
    uv, ok = cam.project_base(_base_points(box_pts))
    assert ok.all()
    assert all(r.labels[_pixel(p)] == synth.LABEL_OBSTACLE for p in uv)
    # The column's axis at mid-height.
    uv, ok = cam.project_base(_base_points([(cyl.x_m, cyl.y_m, 0.5 * cyl.height_m)]))
    assert ok.all() and r.labels[_pixel(uv[0])] == synth.LABEL_OBSTACLE
    # The paper sheet: floor, and visibly brighter than the terrazzo around it.
    uv, ok = cam.project_base(_base_points([(paper.x_m, paper.y_m, 0.0)]))
    row, col = _pixel(uv[0])
    assert ok.all() and np.all(r.labels[row - 2:row + 3, col - 3:col + 4] == synth.LABEL_FLOOR)
    # The box depth matches the optical-frame depth of its front-face point.
    R_wc, C_w = camera_pose(cam, POSE)
    front = np.array(box_pts[1])
    uv, _ = cam.project_base(_base_points(front))
    assert r.depth[_pixel(uv[0])] == pytest.approx(((front - C_w) @ R_wc)[2], abs=0.03)


def test_paper_is_bright_floor():
    cam = CAMERAS['paper']
    scene = _scene()
    with_paper = synth.render(cam, POSE, scene)
    without = synth.render(cam, POSE, synth.Scene(boxes=scene.boxes, cylinders=scene.cylinders,
                                                  floor_seed=scene.floor_seed))
    assert np.array_equal(with_paper.labels, without.labels)
    changed = with_paper.gray != without.gray
    rows, cols = np.nonzero(changed)
    paper = scene.flat_items[0]
    uv, _ = cam.project_base(_base_points([(paper.x_m, paper.y_m, 0.0)]))
    assert abs(np.median(cols) - uv[0, 0]) < 5 and abs(np.median(rows) - uv[0, 1]) < 5
    assert with_paper.gray[changed].mean() > without.gray[changed].mean() + 30


@pytest.mark.parametrize('side', (1.0, -1.0))
def test_box_left_of_the_axis_appears_on_the_left(side):
    cam = CAMERAS['paper']
    bx, by = _ahead(1.5, side * 0.45)
    r = synth.render(cam, POSE, synth.Scene(boxes=(synth.Box(bx, by, 0.0, 0.3, 0.3, 0.3),)))
    cols = np.flatnonzero(np.any(r.labels == synth.LABEL_OBSTACLE, axis=0))
    assert len(cols) > 10
    if side > 0:
        assert cols.max() < cam.width / 2
    else:
        assert cols.min() > cam.width / 2


def test_nearest_surface_wins_and_walls():
    cam = CAMERAS['paper']
    near = synth.Box(*_ahead(1.2, 0.0), POSE[2], 0.2, 0.2, 0.3, texture_seed=1)
    walls = synth.room_walls(-2.0, 3.0, -2.0, 2.0, height_m=2.0)
    r = synth.render(cam, (0.0, 0.0, 0.0), synth.Scene(boxes=(near,) + walls), supersample=1)
    # Walls all round: no sky left at this height, obstacles above the horizon.
    assert not np.any(r.labels == synth.LABEL_NONE)
    assert np.all(r.labels[:int(cam.horizon_row()) - 1] == synth.LABEL_OBSTACLE)
    # The middle row of the image at the front wall: depth of the plane x = 3 m.
    R_wc, C_w = camera_pose(cam, (0.0, 0.0, 0.0))
    col = 10
    uv = np.array([[col, 20.0]])
    ray = np.append(cam.normalized(uv)[0], 1.0) @ R_wc.T
    t_wall = (3.0 - C_w[0]) / ray[0]
    assert r.depth[20, col] == pytest.approx(t_wall, rel=1e-6)


def test_textures_are_seeded_and_rich():
    import cv2
    a = synth.texture('terrazzo', 1)[0]
    assert np.array_equal(a, synth.texture('terrazzo', 1)[0])
    assert not np.array_equal(a, synth.texture('terrazzo', 2)[0])
    with pytest.raises(ValueError, match='unknown texture'):
        synth.texture('marble', 0)
    cam = CAMERAS['paper']
    gray = synth.render(cam, POSE, _scene()).gray
    assert len(cv2.SIFT_create().detect(gray, None)) > 300


def _load_script():
    import importlib.util
    from pathlib import Path
    path = Path(__file__).resolve().parents[1] / 'scripts' / 'make_sample_bag.py'
    spec = importlib.util.spec_from_file_location('make_sample_bag', path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _read_bag(path):
    from ipt_nav.bag import BagReader
    from ipt_nav.messages import image_to_array, odometry_to_pose
    out = {}
    with BagReader(path) as bag:
        topics = dict(bag.topics)
        for m in bag.messages(sorted(topics)):
            if m.topic == '/ground_truth/depth':
                value = np.frombuffer(bytes(m.msg.data), np.float32).reshape(
                    m.msg.height, m.msg.width)
            elif m.msgtype == 'sensor_msgs/msg/Image':
                value = image_to_array(m.msg)
            elif m.msgtype == 'nav_msgs/msg/Odometry':
                value = odometry_to_pose(m.msg)[1:]
            else:
                value = None
            out.setdefault(m.topic, []).append((m.stamp_ns, value))
    return topics, out


def test_sample_bag_script(tmp_path, monkeypatch, capsys):
    script = _load_script()
    monkeypatch.setattr(script, 'DURATION_S', 0.3)
    out = tmp_path / 'sample'
    assert script.main(['--out', str(out)]) == 0
    capsys.readouterr()
    assert script.main(['--out', str(out)]) == 2          # never overwritten silently
    err = capsys.readouterr().err
    assert err.startswith('make_sample_bag: error: ') and str(out) in err \
        and len(err.splitlines()) == 1
    topics, msgs = _read_bag(out)
    assert topics['/camera/image_raw'] == 'sensor_msgs/msg/Image'
    assert topics['/ground_truth/pose'] == 'nav_msgs/msg/Odometry'
    images = msgs['/camera/image_raw']
    assert len(images) == 4 and len(msgs['/camera/camera_info']) == 4
    stamps = [s for s, _ in images]
    assert np.all(np.diff(stamps) == 100_000_000)
    assert [s for s, _ in msgs['/ground_truth/labels']] == stamps
    assert [s for s, _ in msgs['/ground_truth/depth']] == stamps
    assert np.all(np.diff([s for s, _ in msgs['/odom']]) == 20_000_000)
    assert msgs['/odom'][0][0] < stamps[0] and msgs['/odom'][-1][0] > stamps[-1]
    assert len(msgs['/clock']) == len(msgs['/odom']) == len(msgs['/ground_truth/pose'])
    # Ground truth matches a fresh render at the true pose of each image.
    camera = synth.paper_camera()
    truth = dict(msgs['/ground_truth/pose'])
    for (stamp, gray), (_, labels), (_, depth) in zip(
            images, msgs['/ground_truth/labels'], msgs['/ground_truth/depth']):
        pose = truth[stamp]
        r = synth.render(camera, pose, script.SCENE)
        assert gray.shape == labels.shape == depth.shape == (192, 256)
        assert np.array_equal(labels, r.labels)
        finite = np.isfinite(r.depth)
        assert np.array_equal(np.isfinite(depth), finite)
        assert np.max(np.abs(depth[finite] - r.depth[finite])) <= script.DEPTH_STEP_M
        assert np.abs(gray.astype(int) - r.gray).mean() < 2.0   # only sensor noise
    # The robot moves forward; odometry is close to, but not exactly, the truth.
    odom = dict(msgs['/odom'])
    x_true, _, _ = truth[stamps[-1]]
    x_odom, _, _ = odom[stamps[-1]]
    assert x_true == pytest.approx(0.03, abs=1e-5)           # 0.1 m/s for 0.3 s
    assert x_odom != x_true and abs(x_odom - x_true) < 0.005


def test_committed_sample_bag():
    from pathlib import Path
    from ipt_nav.bag import BagReader
    path = Path(__file__).resolve().parents[1] / 'bags' / 'sample'
    size = sum(p.stat().st_size for p in path.iterdir())
    assert size < 8e6
    with BagReader(path) as bag:
        counts = bag.message_counts
    assert counts['/camera/image_raw'] == counts['/ground_truth/labels'] == 81
    assert counts['/ground_truth/depth'] == counts['/camera/camera_info'] == 81
    assert counts['/odom'] == counts['/ground_truth/pose'] == counts['/clock'] == 421


def _brute_force(cam, pose, boxes, cylinders):
    """Labels and depth of every pixel centre by ray-casting each solid in closed form."""
    vv, uu = np.mgrid[0:cam.height, 0:cam.width]
    xy = cam.normalized(np.column_stack((uu.ravel(), vv.ravel())).astype(float))
    R_wc, C = camera_pose(cam, pose)
    d = np.column_stack((xy, np.ones(len(xy)))) @ R_wc.T     # t along d: optical depth
    with np.errstate(divide='ignore', invalid='ignore'):
        t_floor = np.where(d[:, 2] < 0, -C[2] / d[:, 2], np.inf)
        best, label = t_floor.copy(), np.where(np.isfinite(t_floor), 1, 0)
        for b in boxes:
            c, s = math.cos(b.yaw_rad), math.sin(b.yaw_rad)
            rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])   # world -> box
            o, dl = rot @ (C - (b.x_m, b.y_m, 0.0)), d @ rot.T
            half = np.array([b.length_m / 2, b.width_m / 2])
            t_in = np.full(len(d), -np.inf)
            t_out = np.full(len(d), np.inf)
            for k, (lo, hi) in enumerate(((-half[0], half[0]), (-half[1], half[1]),
                                          (0.0, b.height_m))):
                ta, tb = (lo - o[k]) / dl[:, k], (hi - o[k]) / dl[:, k]
                t_in = np.maximum(t_in, np.minimum(ta, tb))
                t_out = np.minimum(t_out, np.maximum(ta, tb))
            t = np.where((t_in <= t_out) & (t_in > 0), t_in, np.inf)
            closer = t < best
            best[closer], label[closer] = t[closer], 2
        for cy in cylinders:
            ox, oy = C[0] - cy.x_m, C[1] - cy.y_m
            a = d[:, 0] ** 2 + d[:, 1] ** 2
            bq = 2 * (ox * d[:, 0] + oy * d[:, 1])
            disc = bq ** 2 - 4 * a * (ox ** 2 + oy ** 2 - cy.radius_m ** 2)
            t_side = (-bq - np.sqrt(disc)) / (2 * a)
            z = C[2] + t_side * d[:, 2]
            t_side = np.where((disc >= 0) & (t_side > 0) & (z >= 0) & (z <= cy.height_m),
                              t_side, np.inf)
            t_top = (cy.height_m - C[2]) / d[:, 2]
            on_cap = np.hypot(ox + t_top * d[:, 0], oy + t_top * d[:, 1]) <= cy.radius_m
            t_top = np.where((t_top > 0) & on_cap, t_top, np.inf)
            t = np.minimum(t_side, t_top)
            closer = t < best
            best[closer], label[closer] = t[closer], 2
    return label.reshape(cam.height, cam.width), best.reshape(cam.height, cam.width)


def test_labels_and_depth_of_every_pixel_are_those_of_the_nearest_solid_in_closed_form():
    cam = CAMERAS['paper']
    pose = (0.0, 0.0, 0.0)
    # A low box (its top in view) in front of a tall one, and a short column (its cap in
    # view) in front of that; the renderer must keep the nearest, whatever the order.
    boxes = (synth.Box(1.2, 0.25, 0.4, 0.3, 0.3, 0.25), synth.Box(2.2, 0.3, -0.3, 0.6, 0.5, 0.8))
    cylinders = (synth.Cylinder(1.6, -0.35, 0.15, 0.3), synth.Cylinder(1.9, 0.3, 0.1, 0.3))
    r = synth.render(cam, pose, synth.Scene(boxes=boxes, cylinders=cylinders), supersample=1)
    labels, depth = _brute_force(cam, pose, boxes, cylinders)
    assert (labels == 2).sum() > 3000
    assert np.array_equal(r.labels, labels)
    np.testing.assert_allclose(r.depth, depth, rtol=1e-6)


def test_a_turned_sheet_covers_its_own_rectangle_on_the_floor():
    cam = CAMERAS['paper']
    pose = (0.0, 0.0, 0.0)
    sheet = synth.FlatItem(1.0, 0.1, 0.5, 0.297, 0.21, texture_seed=3)
    with_sheet, without = (synth.render(cam, pose, synth.Scene(flat_items=items, floor_seed=5),
                                        supersample=1) for items in ((sheet,), ()))
    changed = with_sheet.gray != without.gray
    c, s = math.cos(sheet.yaw_rad), math.sin(sheet.yaw_rad)
    corners = [(sheet.x_m + c * a - s * b, sheet.y_m + s * a + c * b, 0.0)
               for a, b in ((-0.1485, -0.105), (0.1485, -0.105), (0.1485, 0.105),
                            (-0.1485, 0.105))]
    uv, ok = cam.project_base(_base_points(corners, pose))
    quad = np.zeros(changed.shape, np.uint8)
    cv2.fillConvexPoly(quad, np.rint(uv).astype(np.int32), 1)
    inside = quad.astype(bool)
    assert ok.all() and changed.sum() > 200
    assert (changed & ~cv2.dilate(quad, np.ones((3, 3), np.uint8)).astype(bool)).sum() == 0
    assert changed[cv2.erode(quad, np.ones((3, 3), np.uint8)).astype(bool)].mean() > 0.95
    assert inside.sum() == pytest.approx(changed.sum(), rel=0.1)
