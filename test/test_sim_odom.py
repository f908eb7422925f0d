"""The simulator's wheel odometry: midpoint integration and its first-order covariance."""

import math

import numpy as np
import pytest

from ipt_nav.sim.odom import (POSE_DIMS, TWIST_DIMS, UNOBSERVED_VARIANCE, WheelOdometry,
                              covariance_6x6)

T = 0.33


def straight(distance_m, steps, noise_frac, bias_frac):
    odom = WheelOdometry((1.0, 2.0, 0.0), T, noise_frac, bias_frac)
    for _ in range(steps):
        odom.update(distance_m / steps, distance_m / steps)
    return odom


def test_a_straight_run_has_the_closed_form_covariance_of_the_wheel_scale_errors():
    D, beta = 2.0, 0.01
    odom = straight(D, 100, 0.0, beta)
    assert odom.pose == pytest.approx((3.0, 2.0, 0.0))
    # x = D (1 + (el + er) / 2); yaw = D (er - el) / T; y = D^2 (er - el) / (2 T).
    expected = beta ** 2 * np.array([[D ** 2 / 2, 0.0, 0.0],
                                     [0.0, D ** 4 / (2 * T ** 2), D ** 3 / T ** 2],
                                     [0.0, D ** 3 / T ** 2, 2 * D ** 2 / T ** 2]])
    np.testing.assert_allclose(odom.covariance(), expected, rtol=1e-12, atol=1e-18)


def test_the_random_error_of_each_increment_averages_out_over_many_steps():
    D, sigma = 2.0, 0.02
    few, many = (straight(D, n, sigma, 0.0).covariance() for n in (10, 1000))
    # Independent increments: var x = n (sigma D / n)^2 / 2.
    assert few[0, 0] == pytest.approx(sigma ** 2 * D ** 2 / 20)
    assert many[0, 0] == pytest.approx(sigma ** 2 * D ** 2 / 2000)
    assert straight(D, 10, 0.0, 0.0).covariance().tolist() == np.zeros((3, 3)).tolist()


def test_the_propagated_covariance_matches_monte_carlo_runs_of_the_error_model():
    rng = np.random.default_rng(3)
    n, runs, sigma, beta = 200, 4000, 0.05, 0.01
    left = np.full(n, 0.01)
    right = 0.01 + 0.004 * np.sin(np.linspace(0.0, 2 * np.pi, n))   # a left, then a right
    odom = WheelOdometry((0.0, 0.0, 0.0), T, sigma, beta)
    for dl, dr in zip(left, right):
        odom.update(dl, dr)
    bias = 1.0 + beta * rng.standard_normal((runs, 2))
    x, y, th = np.zeros(runs), np.zeros(runs), np.zeros(runs)
    for dl, dr in zip(left, right):
        e = 1.0 + sigma * rng.standard_normal((runs, 2))
        ml, mr = dl * bias[:, 0] * e[:, 0], dr * bias[:, 1] * e[:, 1]
        ds, dth = (ml + mr) / 2.0, (mr - ml) / T
        x, y, th = x + ds * np.cos(th + dth / 2), y + ds * np.sin(th + dth / 2), th + dth
    empirical = np.cov(np.stack((x, y, th)))
    model = odom.covariance()
    scale = np.sqrt(np.outer(np.diag(model), np.diag(model)))
    np.testing.assert_allclose(empirical / scale, model / scale, atol=0.06)
    assert np.diag(empirical) == pytest.approx(np.diag(model), rel=0.08)


def test_the_pose_is_the_midpoint_rule_with_the_yaw_wrapped():
    odom = WheelOdometry((0.0, 0.0, math.pi - 0.05), T, 0.0, 0.0)
    odom.update(0.0, 0.033)                  # dth = 0.1 rad, ds = 0.0165 m
    x, y, yaw = odom.pose
    assert (x, y) == pytest.approx((0.0165 * math.cos(math.pi), 0.0165 * math.sin(math.pi)))
    assert yaw == pytest.approx(-math.pi + 0.05)


def test_the_twist_covariance_comes_from_the_scale_errors_of_the_wheel_speeds():
    odom = WheelOdometry((0.0, 0.0, 0.0), T, 0.02, 0.01)
    cov = odom.twist_covariance(0.1, 0.3)
    # v = (vl + vr) / 2, w = (vr - vl) / T, each speed off by beta of itself.
    expected = 1e-4 * np.array([[(0.01 + 0.09) / 4, (0.09 - 0.01) / (2 * T)],
                                [(0.09 - 0.01) / (2 * T), (0.01 + 0.09) / T ** 2]])
    np.testing.assert_allclose(cov, expected, rtol=1e-12)
    assert odom.twist_covariance(0.0, 0.0).tolist() == np.zeros((2, 2)).tolist()


def test_the_six_by_six_layout_puts_x_y_yaw_and_v_w_where_ros_reads_them():
    pose = covariance_6x6(np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 5.0], [3.0, 5.0, 6.0]]),
                          POSE_DIMS).reshape(6, 6)
    assert pose.shape == (6, 6) and pose[0, 0] == 1 and pose[1, 1] == 4 and pose[5, 5] == 6
    assert pose[0, 5] == pose[5, 0] == 3 and pose[1, 5] == 5 and pose[0, 1] == 2
    assert [pose[i, i] for i in (2, 3, 4)] == [UNOBSERVED_VARIANCE] * 3
    assert np.count_nonzero(pose) == 9 + 3
    twist = covariance_6x6(np.array([[1.0, 2.0], [2.0, 3.0]]), TWIST_DIMS).reshape(6, 6)
    assert (twist[0, 0], twist[0, 5], twist[5, 5]) == (1, 2, 3)
    assert [twist[i, i] for i in (1, 2, 3, 4)] == [UNOBSERVED_VARIANCE] * 4
    pose36, twist36 = WheelOdometry((0, 0, 0), T, 0.0, 0.01).covariances(0.1, 0.1)
    assert pose36.shape == twist36.shape == (36,) and twist36[0] == pytest.approx(5e-7)


def test_one_turning_step_has_the_covariance_of_the_midpoint_rule_differentiated_numerically():
    sigma, start, d = 0.05, (0.0, 0.0, 1.0), np.array([0.1, 0.2])

    def end(increments):
        odom = WheelOdometry(start, T, 0.0, 0.0)
        odom.update(*increments)
        return np.array(odom.pose)
    h = 1e-7
    G = np.stack([(end(d + h * e) - end(d - h * e)) / (2 * h) for e in np.eye(2)], axis=1)
    odom = WheelOdometry(start, T, sigma, 0.0)
    odom.update(*d)
    np.testing.assert_allclose(odom.covariance(), (G * sigma * d) @ (G * sigma * d).T,
                               rtol=1e-6, atol=1e-15)
