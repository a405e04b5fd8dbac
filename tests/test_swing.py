"""Cubics and the free-foot height: boundary conditions, derivatives by finite
differences, peaks against dense sampling."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st

from shortcycle.exceptions import InputError
from shortcycle.swing.cubic import Cubic, cubic_peaks, evaluate_cubic, hermite_cubic
from shortcycle.swing.limits import (
    SwingLimits,
    component_peaks,
    mean_velocity_bounds,
    peaks_in_support_frame,
    within_limits,
)
from shortcycle.swing.trajectory import SwingPlan, swing_height

finite = st.floats(-2.0, 2.0)


@seed(6)
@settings(max_examples=100, deadline=None)
@given(p0=finite, v0=finite, p1=finite, v1=finite, duration=st.floats(0.05, 2.0))
def test_hermite_cubic_meets_its_end_conditions_and_peaks(p0, v0, p1, v1, duration) -> None:
    c = hermite_cubic(1.0, 1.0 + duration, np.array([p0]), np.array([v0]), np.array([p1]), np.array([v1]))
    ends = np.array([1.0, 1.0 + duration])
    np.testing.assert_allclose(evaluate_cubic(c, ends, 0)[:, 0], [p0, p1], atol=1e-9)
    np.testing.assert_allclose(evaluate_cubic(c, ends, 1)[:, 0], [v0, v1], atol=1e-7)
    t = np.linspace(1.0, 1.0 + duration, 4001)
    v_peak, a_peak = cubic_peaks(c)
    assert v_peak[0] >= np.abs(evaluate_cubic(c, t, 1)).max() - 1e-9
    assert v_peak[0] <= np.abs(evaluate_cubic(c, t, 1)).max() * (1 + 1e-3) + 1e-6
    np.testing.assert_allclose(a_peak[0], np.abs(evaluate_cubic(c, t, 2)).max(), rtol=1e-9, atol=1e-9)


def test_cubic_derivatives_match_finite_differences() -> None:
    c = hermite_cubic(0.0, 0.8, np.array([0.1, -0.2]), np.array([0.5, 0.0]), np.array([0.4, 0.3]))
    t = np.linspace(0.05, 0.75, 50)
    h = 1e-6
    fd = (evaluate_cubic(c, t + h, 0) - evaluate_cubic(c, t - h, 0)) / (2 * h)
    np.testing.assert_allclose(evaluate_cubic(c, t, 1), fd, atol=1e-7)
    fd2 = (evaluate_cubic(c, t + h, 1) - evaluate_cubic(c, t - h, 1)) / (2 * h)
    np.testing.assert_allclose(evaluate_cubic(c, t, 2), fd2, atol=1e-5)


def test_swing_height_rises_and_lands_with_zero_velocity() -> None:
    t_lift, t_land, height = 1.0, 1.7, 0.05
    ends = np.array([t_lift, 0.5 * (t_lift + t_land), t_land])
    z, dz, _ = swing_height(ends + np.array([1e-9, 0.0, -1e-9]), t_lift, t_land, height)
    np.testing.assert_allclose(z, [0.0, height, 0.0], atol=1e-9)
    np.testing.assert_allclose(dz, 0.0, atol=1e-6)
    t = np.linspace(t_lift + 0.01, t_land - 0.01, 200)
    h = 1e-6
    z, dz, ddz = swing_height(t, t_lift, t_land, height)
    zp, dzp, _ = swing_height(t + h, t_lift, t_land, height)
    zm, dzm, _ = swing_height(t - h, t_lift, t_land, height)
    np.testing.assert_allclose(dz, (zp - zm) / (2 * h), atol=1e-6)
    away_from_top = np.abs(t - 1.35) > 1e-3  # the acceleration jumps at the top
    np.testing.assert_allclose(ddz[away_from_top], ((dzp - dzm) / (2 * h))[away_from_top], atol=1e-4)
    assert np.all(z >= 0.0) and z.max() <= height + 1e-12
    outside = swing_height(np.array([0.5, 2.0]), t_lift, t_land, height)
    assert all(np.all(x == 0.0) for x in outside)


coefficient = st.integers(-2000, 2000).map(lambda i: i / 100.0)


@seed(7)
@settings(max_examples=300, deadline=None)
@given(
    c=st.lists(coefficient, min_size=9, max_size=9),
    duration=st.floats(0.0, 1.0),
    support_yaw=st.floats(-4.0, 4.0),
    scales=st.lists(st.floats(0.5, 2.0), min_size=6, max_size=6),
)
def test_within_limits_agrees_with_the_array_peaks(c, duration, support_yaw, scales) -> None:
    """The scalar limit check (plain floats, for speed) against the array peaks it restates: the
    same verdict for limits on either side of each peak (unless within 1e-6 of it), and the same
    peaks component by component."""
    coefficients = np.vstack([np.zeros(3), np.reshape(c, (3, 3))])
    cubic = Cubic(0.5, 0.5 + duration, coefficients)
    v, a = peaks_in_support_frame(cubic, support_yaw)
    peaks = np.concatenate([v, a])
    limit = np.maximum(peaks * np.array(scales), 1e-3)
    if not np.any(np.abs(peaks - limit) <= 1e-6 * limit):
        expected = bool(np.all(peaks <= limit))
        assert within_limits(cubic, support_yaw, SwingLimits(limit[:3], limit[3:])) == expected
    for k in range(3):
        column = cubic_peaks(Cubic(0.0, duration, coefficients[:, k : k + 1]))
        np.testing.assert_allclose(
            component_peaks(*coefficients[1:, k], duration),
            [column[0][0], column[1][0]],
            rtol=1e-12,
            atol=1e-12,
        )


def test_a_plan_replanned_twice_at_one_instant_moves_as_before_until_then() -> None:
    """A touch-down brought forward and then the landing moved in the same cycle replan the
    swing twice at the cycle's start t: before t the foot must move as the first plan had it
    (the start state's CoM acceleration is a second difference across t, 1 ms each side)."""
    first = SwingPlan.pre_swing(0.1, 0.6, (0.0, 0.0, 0.0), (0.3, 0.1, 0.2))
    t = 0.35
    twice = first.replanned(t, (0.32, 0.12, 0.2), te=0.55).replanned(t, (0.34, 0.08, 0.25))
    earlier = np.array([t - 0.01, t - 0.001])
    np.testing.assert_allclose(twice.position(earlier), evaluate_cubic(first.cubic, earlier, 0), atol=1e-12)
    np.testing.assert_allclose(twice.velocity(earlier), evaluate_cubic(first.cubic, earlier, 1), atol=1e-12)
    # no jump of velocity at t: the second difference stays within the cubics' accelerations
    h = 1e-3
    x = twice.position(np.array([t - h, t, t + h]))
    second = (x[2] - 2.0 * x[1] + x[0]) / h**2
    bound = np.maximum(cubic_peaks(first.cubic)[1], cubic_peaks(twice.cubic)[1])
    assert np.all(np.abs(second) <= bound + 1e-6)


def test_the_compiled_limit_checks_refuse_what_they_would_read_past() -> None:
    """The compiled checks read three components without bounds checks: other shapes are refused
    with the field named, before they are read."""
    one = hermite_cubic(0.0, 1.0, np.array([0.0]), np.array([0.0]), np.array([1.0]))
    with pytest.raises(InputError, match="cubic"):
        within_limits(one, 0.0, SwingLimits.of((1.0, 1.0, 1.0), (1.0, 1.0, 1.0)))
    single = SwingLimits(np.array([1.0]), np.array([1.0]))
    with pytest.raises(InputError, match="v0"):
        mean_velocity_bounds([0.0, 0.0, 0.0], 0.3, single)
    three = hermite_cubic(0.0, 1.0, np.zeros(3), np.zeros(3), np.ones(3))
    with pytest.raises(InputError, match="limits"):
        within_limits(three, 0.0, single)
