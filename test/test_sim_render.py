"""MuJoCo simulator: determinism, ground-truth depth and labels, drive, odometry, collisions."""

import dataclasses
import math

import numpy as np
import pytest

from ipt_nav.camera import camera_model
from ipt_nav.config import Config
from ipt_nav.geometry import camera_pose, floor_points
from ipt_nav.sim import world
from ipt_nav.sim.model import (LABEL_FLOOR, LABEL_OBSTACLE, LABEL_UNKNOWN, TRACK_M,
                               WHEEL_RADIUS_M, SimOptions, Simulator, sim_intrinsics)
from ipt_nav.sim.render import CameraRenderer

WORLD = world.from_dict(dict(
    name='gt', size_m=[6.0, 4.0], walls=False,
    floor=dict(texture='terrazzo', seed=2), ambient=0.3,
    lights=[dict(pos=[0.0, 0.0, 2.5], diffuse=0.6, shadows=True)],
    obstacles=[dict(type='box', pos=[0.2, 0.5], size=[0.4, 0.4, 0.6], texture='print', seed=1),
               dict(type='cylinder', pos=[2.5, -1.5], radius=0.2, height=0.5)],
    flat_items=[dict(type='sheet', pos=[-0.6, -0.25], size=[0.3, 0.4], yaw_deg=0)],
    robot=dict(start=[-1.8, 0.0, 0.0])))
# Small render, shadows and reflections on: every code path, still fast.
OPTIONS = SimOptions(width_px=128, height_px=96, render_factor=2)
CFG = Config(downsample_factor=8.0)


@pytest.fixture(scope='module')
def rendered():
    sim = Simulator(WORLD, CFG, OPTIONS)
    sim.step(0.2)                     # settle on the wheels
    with CameraRenderer(sim) as camera:
        return sim, camera.render()


def test_intrinsics_match_renderer_fov():
    intr = sim_intrinsics(CFG, OPTIONS)
    assert intr.K[0, 0] == pytest.approx(3.72 / (4.65e-3 * 8.0))
    assert (intr.K[0, 2], intr.K[1, 2]) == (63.5, 47.5)
    sim = Simulator(WORLD, CFG, OPTIONS)
    fovy = sim.model.cam_fovy[sim.camera_id]
    assert 96 / 2 / math.tan(math.radians(fovy) / 2) == pytest.approx(intr.K[1, 1])


def test_camera_pose_is_the_configured_mount(rendered):
    sim, _ = rendered
    R_sim, C_sim = sim.camera_pose()
    R_cfg, C_cfg = camera_pose(camera_model(CFG, 128, 96), sim.true_pose())
    assert np.allclose(R_sim, R_cfg, atol=2e-3)
    assert np.allclose(C_sim, C_cfg, atol=2e-3)      # the body sinks < 2 mm into the floor


def test_floor_depth_is_the_ray_floor_intersection(rendered):
    sim, frame = rendered
    R_wc, C_w = sim.camera_pose()
    cam = camera_model(CFG, 128, 96, sim_intrinsics(CFG, OPTIONS))
    v, u = np.nonzero(frame.labels == LABEL_FLOOR)
    assert len(u) > 0.3 * frame.labels.size
    xy_n = cam.normalized(np.column_stack((u, v)))
    rays = np.column_stack((xy_n, np.ones(len(xy_n)))) @ R_wc.T
    _, lam = floor_points(rays, C_w)                 # lambda = depth along the optical axis
    err = np.abs(frame.depth_m[v, u] - lam)
    on_sheet = err > 0.005
    assert np.median(err) < 1e-3 and np.percentile(err, 99) < 0.01
    # Only the 1 mm paper sheet stands off the floor plane, and by little.
    assert on_sheet.mean() < 0.1 and err.max() < 0.03


def test_labels_sheet_is_floor_box_is_obstacle_sky_unknown(rendered):
    sim, frame = rendered
    cam = camera_model(CFG, 128, 96, sim_intrinsics(CFG, OPTIONS))
    R_wc, C_w = sim.camera_pose()

    def pixel(xyz):
        p_cam = (np.asarray(xyz, float) - C_w) @ R_wc
        uv = cam.intrinsics.K @ (p_cam / p_cam[2])
        return int(round(uv[1])), int(round(uv[0]))

    sheet = pixel((-0.6, -0.25, 0.001))
    assert frame.labels[sheet] == LABEL_FLOOR
    assert frame.bgr[sheet].mean() > frame.bgr[pixel((-0.6, 0.25, 0.0))].mean() + 40
    box_face = pixel((0.0, 0.5, 0.3))
    assert frame.labels[box_face] == LABEL_OBSTACLE
    assert frame.depth_m[box_face] == pytest.approx(
        ((np.array([0.0, 0.5, 0.3]) - C_w) @ R_wc)[2], abs=0.01)
    assert np.all(frame.labels[0] == LABEL_UNKNOWN) and np.all(np.isnan(frame.depth_m[0]))
    assert set(np.unique(frame.labels)) == {0, 1, 2}


def test_same_seed_same_images_and_odometry():
    runs = []
    for seed in (5, 5, 6):
        sim = Simulator(WORLD, CFG, SimOptions(width_px=64, height_px=48, render_factor=1,
                                               seed=seed))
        sim.set_command(0.2, 0.3)
        sim.step(0.5)
        with CameraRenderer(sim) as camera:
            runs.append((camera.render(), sim.odom, sim.true_pose()))
    (a, odom_a, pose_a), (b, odom_b, pose_b), (_, odom_c, pose_c) = runs
    assert np.array_equal(a.bgr, b.bgr) and np.array_equal(a.labels, b.labels)
    assert np.array_equal(a.depth_m, b.depth_m, equal_nan=True)
    assert odom_a == odom_b and pose_a == pose_b
    assert pose_c == pose_a and odom_c != odom_a      # the seed only changes the noise


def test_diff_drive_odometry_and_collision():
    sim = Simulator(WORLD, CFG, SimOptions(odom_noise_frac=0.0, odom_bias_frac=0.0))
    sim.set_command(0.3, 0.0)
    sim.step(2.0)
    x, y, yaw = sim.true_pose()
    assert x - (-1.8) == pytest.approx(0.6, abs=0.05) and abs(y) < 0.01 and abs(yaw) < 0.01
    assert np.allclose(sim.odom, (x, y, yaw), atol=0.01)
    sim.set_command(0.0, 0.5)
    sim.step(2.0)
    assert sim.true_pose()[2] == pytest.approx(1.0, abs=0.1)
    # Turning on the spot scrubs the wide wheels: a few per cent of yaw error.
    assert sim.odom[2] == pytest.approx(sim.true_pose()[2], abs=0.05)
    assert sim.collisions == 0
    # Drive into the box at (0.2, 0.5).
    sim = Simulator(dataclasses.replace(WORLD, start=(-1.0, 0.5, 0.0)), CFG, SimOptions())
    sim.set_command(0.3, 0.0)
    sim.step(1.0)
    assert sim.collisions == 0 and not sim.in_collision
    sim.step(5.0)
    assert sim.collisions == 1 and sim.collision_s > 0.5 and sim.in_collision
    assert sim.true_pose()[0] < 0.2 - 0.2             # it did not drive through the box
    noisy = Simulator(WORLD, CFG, SimOptions(odom_noise_frac=0.05, odom_bias_frac=0.02))
    noisy.set_command(0.3, 0.0)
    noisy.step(3.0)
    assert noisy.odom != pytest.approx(noisy.true_pose(), abs=1e-4)


def test_lens_distortion_is_rendered_and_published():
    cfg = CFG.replace(distortion_coeffs=(-0.25, 0.06, 0.0, 0.0, 0.0))
    sim = Simulator(WORLD, cfg, OPTIONS)
    intr = sim_intrinsics(cfg, OPTIONS)
    assert intr.has_distortion and intr.dist[0] == -0.25
    with CameraRenderer(sim) as camera:
        frame = camera.render()
    R_wc, C_w = sim.camera_pose()
    cam = camera_model(cfg, 128, 96, intr)
    v, u = np.nonzero(frame.labels == LABEL_FLOOR)
    xy_n = cam.normalized(np.column_stack((u, v)))            # undistorts
    _, lam = floor_points(np.column_stack((xy_n, np.ones(len(xy_n)))) @ R_wc.T, C_w)
    err = np.abs(frame.depth_m[v, u] - lam)
    # Inverse depth is resampled bilinearly (exact on planes), nearest at label edges.
    assert np.median(err) < 1e-3 and np.percentile(err, 90) < 0.005
    # Without undistortion the same check fails clearly: the distortion is really there.
    xy_pin = (np.column_stack((u, v)) - intr.K[:2, 2]) / intr.K[0, 0]
    _, lam_pin = floor_points(np.column_stack((xy_pin, np.ones(len(u)))) @ R_wc.T, C_w)
    assert np.median(np.abs(frame.depth_m[v, u] - lam_pin)) > 5 * np.median(err)


def _turn_wheels(sim, d_left_m, d_right_m):
    """Turn the wheel joints by arc lengths [m] and integrate one odometry update."""
    for joint, d in (('wheel_left', d_left_m), ('wheel_right', d_right_m)):
        sim.data.qpos[sim.model.joint(joint).qposadr[0]] += d / WHEEL_RADIUS_M
    sim._update_odometry()


def test_wheel_odometry_moves_an_arc_along_its_mid_heading_and_wraps_the_yaw():
    sim = Simulator(dataclasses.replace(WORLD, start=(1.0, -0.5, 3.0)), CFG,
                    SimOptions(width_px=16, height_px=16, render_factor=1, odom_noise_frac=0.0,
                               odom_bias_frac=0.0))
    _turn_wheels(sim, 0.1, 0.1 + 0.5 * TRACK_M)        # ds = 0.1 + T / 4, dth = +0.5 rad
    ds = 0.1 + 0.25 * TRACK_M
    assert sim.odom == pytest.approx((1.0 + ds * math.cos(3.25), -0.5 + ds * math.sin(3.25),
                                      3.5 - 2.0 * math.pi), abs=1e-9)


def test_wheel_odometry_noise_varies_per_increment_and_the_bias_is_constant():
    straight = dataclasses.replace(WORLD, start=(0.0, 0.0, 0.0))
    tiny = dict(width_px=16, height_px=16, render_factor=1)
    noisy = Simulator(straight, CFG, SimOptions(odom_noise_frac=0.1, odom_bias_frac=0.0, **tiny))
    steps = []
    for _ in range(400):
        x0, y0, _ = noisy.odom
        _turn_wheels(noisy, 0.01, 0.01)
        steps.append(math.hypot(noisy.odom[0] - x0, noisy.odom[1] - y0) / 0.01)
    # Each wheel increment is scaled by 1 + N(0, 0.1): their mean by 1 + N(0, 0.1 / sqrt 2).
    assert np.mean(steps) == pytest.approx(1.0, abs=0.02)
    assert 0.05 < np.std(steps) < 0.09
    biased = Simulator(straight, CFG, SimOptions(odom_noise_frac=0.0, odom_bias_frac=0.05, **tiny))
    poses = [biased.odom]
    for _ in range(3):
        _turn_wheels(biased, 0.01, 0.01)
        poses.append(biased.odom)
    yaws = np.diff([p[2] for p in poses])
    assert np.allclose(yaws, yaws[0], rtol=1e-9) and abs(yaws[0]) > 1e-4


def test_the_true_twist_is_the_rate_of_the_true_pose():
    sim = Simulator(WORLD, CFG, SimOptions(width_px=16, height_px=16, render_factor=1))
    for v, w in ((0.3, 0.0), (0.0, 0.5), (0.2, -0.4)):
        sim.set_command(v, w)
        sim.step(1.5)
        x0, y0, yaw0 = sim.true_pose()
        sim.step(0.1)
        x1, y1, yaw1 = sim.true_pose()
        twist = sim.true_twist()
        mid = 0.5 * (yaw0 + yaw1)
        forward = ((x1 - x0) * math.cos(mid) + (y1 - y0) * math.sin(mid)) / 0.1
        assert twist == pytest.approx((forward, (yaw1 - yaw0) / 0.1), abs=0.02), (v, w)
        assert twist == pytest.approx((v, w), abs=0.06), (v, w)


def test_rays_at_a_positive_bearing_look_left():
    sim = Simulator(WORLD, CFG, SimOptions(width_px=16, height_px=16, render_factor=1))
    x, y, _ = sim.true_pose()
    bearing = math.atan2(0.5 - y, 0.2 - x)          # the box at (0.2, 0.5), 0.4 m wide
    # It meets the box's face x = 0 (the ray is 0.45 m left of the axis there); to the right
    # there is nothing (no walls).
    assert sim.ray_distance(bearing) == pytest.approx(-x / math.cos(bearing), abs=1e-3)
    assert sim.ray_distance(-bearing) == 20.0


def test_contacts_apart_by_more_than_the_gap_are_separate_collisions():
    sim = Simulator(dataclasses.replace(WORLD, start=(-1.0, 0.5, 0.0)), CFG,
                    SimOptions(width_px=16, height_px=16, render_factor=1))
    for v, duration_s in ((0.3, 3.5), (-0.3, 1.0), (0.3, 2.0)):
        sim.set_command(v, 0.0)
        sim.step(duration_s)
    assert sim.collisions == 2 and sim.in_collision


def test_running_into_a_column_is_a_collision():
    # MuJoCo orders a contact's geoms by type: the column comes before the chassis box.
    sim = Simulator(dataclasses.replace(WORLD, start=(1.5, -1.5, 0.0)), CFG,
                    SimOptions(width_px=16, height_px=16, render_factor=1))
    sim.set_command(0.3, 0.0)
    sim.step(3.0)
    assert sim.collisions == 1 and sim.in_collision and sim.collision_s > 0.5
    assert sim.true_pose()[0] < 2.5 - 0.2
