"""Bearing model, angle wrapping and the ambiguous split (thesis Eq 3.1-3.2, 3.9-3.11, sec 5.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twin.estimation import (
    ambiguous_pair,
    angle_diff,
    axial_diff,
    bearing,
    circular_mean,
    circular_resultant_length,
    compass_deg_to_math_rad,
    jacobian,
    math_rad_to_compass_deg,
    split_ambiguous,
    wrap_angle,
)

PI = math.pi


@pytest.mark.parametrize(
    "a, expected",
    [(PI, -PI), (-PI, -PI), (1.5 * PI, -0.5 * PI), (-1.5 * PI, 0.5 * PI), (7.0, 7.0 - 2 * PI),
     (-7.0, -7.0 + 2 * PI), (0.0, 0.0), (PI - 1e-12, PI - 1e-12), (20 * PI + 0.3, 0.3)],
)
def test_wrap_angle_half_open_interval(a, expected):
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-9)
    assert float(wrap_angle(np.array([a]))[0]) == pytest.approx(expected, abs=1e-9)


def test_wrap_angle_array_range():
    a = np.random.default_rng(0).uniform(-50, 50, 10_000)
    w = wrap_angle(a)
    assert np.all(w >= -PI) and np.all(w < PI)
    assert np.allclose(np.sin(w), np.sin(a)) and np.allclose(np.cos(w), np.cos(a))


def test_residual_across_the_branch_cut():
    # z just below +pi, prediction just above -pi: 0.02 rad apart, not 2 pi - 0.02
    assert angle_diff(PI - 0.01, -PI + 0.01) == pytest.approx(-0.02, abs=1e-12)
    assert angle_diff(-PI + 0.01, PI - 0.01) == pytest.approx(0.02, abs=1e-12)
    assert np.allclose(angle_diff(np.array([PI - 0.01, 0.1]), np.array([-PI + 0.01, -0.1])),
                       [-0.02, 0.2])


def test_axial_residual_is_residual_of_nearer_half():
    assert axial_diff(0.1, PI) == pytest.approx(0.1)
    assert axial_diff(0.5 * PI + 0.1, -0.5 * PI) == pytest.approx(0.1)
    assert axial_diff(0.3, 0.1) == pytest.approx(0.2)
    d = axial_diff(np.linspace(-10, 10, 1001), 0.4)
    assert np.all(d >= -0.5 * PI) and np.all(d < 0.5 * PI)


def test_circular_mean_wraps():
    # arithmetic mean of pi - 0.1 and -pi + 0.1 is 0, the wrong way round
    m = circular_mean([PI - 0.1, -PI + 0.1])
    assert abs(angle_diff(m, PI)) < 1e-12
    assert circular_mean([0.0, 0.5 * PI]) == pytest.approx(0.25 * PI)
    assert circular_mean([0.0, 0.5 * PI], weights=[3.0, 1.0]) == pytest.approx(math.atan2(1, 3))
    with pytest.raises(ValueError):
        circular_mean([0.3, 0.3 + PI])
    with pytest.raises(ValueError):
        circular_mean([])
    assert circular_resultant_length([1.0, 1.0, 1.0]) == pytest.approx(1.0)
    assert circular_resultant_length([0.0, PI]) == pytest.approx(0.0, abs=1e-12)


def test_bearing_function_eq_3_2():
    assert bearing([0, 0], [1, 1]) == pytest.approx(PI / 4)
    assert bearing([5, 5], [5, 9]) == pytest.approx(PI / 2)
    assert abs(angle_diff(bearing([0, 0], [-3, 0]), PI)) < 1e-15
    S = np.array([[0, 0], [10, 0], [0, 10.0]])
    assert np.allclose(bearing(S, [10, 10]), [PI / 4, PI / 2, 0.0])


def test_jacobian_matches_finite_differences_on_the_branch_cut():
    # target due west of the sensor: h = pi, where a naive difference of h jumps by 2 pi
    s = np.array([0.0, 0.0])
    x = np.array([-50.0, 0.0])
    H = jacobian(s, x)
    eps = 1e-5
    num = np.array([
        angle_diff(bearing(s, x + [eps, 0]), bearing(s, x - [eps, 0])) / (2 * eps),
        angle_diff(bearing(s, x + [0, eps]), bearing(s, x - [0, eps])) / (2 * eps),
    ])
    assert np.allclose(H, num, rtol=1e-6)
    assert np.allclose(H, [0.0, -1.0 / 50.0])  # Eq 3.10: [(s2-x2)/r^2, (x1-s1)/r^2]
    rng = np.random.default_rng(3)
    S = rng.uniform(-100, 100, (20, 2))
    x = np.array([12.0, -7.0])
    Hs = jacobian(S, x)
    r = np.hypot(*(S - x).T)
    alpha = np.arctan2(S[:, 1] - x[1], S[:, 0] - x[0])  # sensor seen from the target
    # Eq 3.11 up to the sign convention of alpha: |H| = 1/r, H perpendicular to the line
    assert np.allclose(Hs, np.c_[np.sin(alpha), -np.cos(alpha)] / r[:, None])
    assert np.all(np.isfinite(jacobian([1.0, 1.0], [1.0, 1.0])))


def test_ambiguous_pair_and_forward_backward_split():
    z, zp = ambiguous_pair(0.3)
    assert z == pytest.approx(0.3) and zp == pytest.approx(0.3 - PI)
    # the estimate is east of the sensor; the reading points west: forward is the east ray
    fwd, back = split_ambiguous(PI - 0.05, [0, 0], [10, 0.5])
    assert fwd == pytest.approx(-0.05) and back == pytest.approx(PI - 0.05)
    fwd, back = split_ambiguous(-0.05, [0, 0], [10, 0.5])
    assert fwd == pytest.approx(-0.05) and back == pytest.approx(PI - 0.05)
    # forward deviates at most pi/2 from the expected bearing, backward at least pi/2
    rng = np.random.default_rng(1)
    for _ in range(200):
        s, ref, zz = rng.normal(0, 50, 2), rng.normal(0, 50, 2), rng.uniform(-PI, PI)
        f, b = split_ambiguous(zz, s, ref)
        zh = bearing(s, ref)
        assert abs(angle_diff(f, zh)) <= 0.5 * PI + 1e-12 <= abs(angle_diff(b, zh)) + 2e-12
        assert abs(abs(angle_diff(f, b)) - PI) < 1e-12


@pytest.mark.parametrize("deg, rad", [(0, PI / 2), (90, 0.0), (180, -PI / 2), (270, -PI),
                                      (45, PI / 4), (315, 3 * PI / 4), (360, PI / 2)])
def test_field_bearing_conversion(deg, rad):
    assert abs(angle_diff(compass_deg_to_math_rad(deg), rad)) < 1e-12
    assert math_rad_to_compass_deg(rad) == pytest.approx(deg % 360, abs=1e-9)


def test_field_bearing_roundtrip_arrays():
    d = np.random.default_rng(5).uniform(0, 360, 500)
    assert np.allclose(math_rad_to_compass_deg(compass_deg_to_math_rad(d)), d)
