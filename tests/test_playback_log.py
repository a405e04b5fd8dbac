"""The playback's period weights and the closed loop's log, without a robot."""

from __future__ import annotations

import numpy as np
import pytest

from shortcycle.closed_loop.log import SimLog
from shortcycle.closed_loop.playback import period_weights
from shortcycle.simulation.backend import Observation


def test_period_weights_place_each_period_between_two_samples() -> None:
    k, w = period_weights(20, 10)
    assert k.tolist() == [0] * 10 + [1] * 10
    for i in range(20):  # the same floats as i / 10 split into whole and fraction
        assert w[i] == i / 10 - int(i / 10)
    assert not k.flags.writeable and not w.flags.writeable  # cached: shared by every cycle


def _observation(t: float, n: int) -> Observation:
    force = np.array([[0.0, 0.0, 100.0 * t], [0.0, 0.0, 200.0 * t]])
    return Observation(
        t,
        np.array([t, 2 * t, 0.8]),
        np.array([1.0, 0.0, 0.0, t]),
        np.full(n, t),
        np.zeros(n),
        force,
        np.zeros((2, 3)),
        np.zeros((2, 3)),
        np.zeros(3),
        np.zeros(3),
        force,
        np.zeros((2, 3)),
    )


def test_the_log_grows_past_its_first_capacity_and_keeps_every_row() -> None:
    log = SimLog(capacity=3)
    rows = 10
    for i in range(rows):
        t = 0.001 * (i + 1)
        log.add(
            _observation(t, 4),
            np.array([t, -t]),
            np.array([2 * t, 0.0]),
            np.array([0.0, 0.0, t]),
            np.zeros(2),
        )
    assert len(log) == rows and log.t.shape == (rows,) and log.joints.shape == (rows, 4)
    t = 0.001 * np.arange(1, rows + 1)
    np.testing.assert_array_equal(log.t, t)
    np.testing.assert_array_equal(log.base[:, 0], t)
    np.testing.assert_array_equal(log.base[:, 6], t)  # quaternion z, w first
    np.testing.assert_array_equal(log.fz, np.column_stack([100.0 * t, 200.0 * t]))
    np.testing.assert_array_equal(log.zmp[:, 1], -t)
    np.testing.assert_array_equal(log.correction[:, 0], 2 * t)
    np.testing.assert_array_equal(log.push[:, 2], t)
    columns = log.columns(("A", "B", "C", "D"))
    np.testing.assert_array_equal(columns["q_D"], t)
    np.testing.assert_array_equal(columns["fz_right"], 200.0 * t)
    assert all(len(c) == rows for c in columns.values())


def test_an_empty_log_has_no_rows() -> None:
    log = SimLog()
    assert len(log) == 0 and log.t.shape == (0,) and log.base.shape == (0, 7)


def test_a_playback_comes_back_from_a_worker_read_only() -> None:
    # a worker process sends its playbacks pickled; the loop's compiled kernels are loaded
    # for read-only rows, and the playback promises them
    import pickle

    from shortcycle.closed_loop.playback import Playback

    rows = {"joints": np.zeros((20, 3)), "slopes": np.zeros((20, 3, 2)), "zmp": np.zeros((20, 2))}
    playback = Playback(
        **rows,
        feet=np.zeros((20, 2, 3)),
        torques=np.zeros((20, 3)),
        com_acceleration=np.zeros((20, 3)),
        last_configuration=np.zeros(10),
    )
    back = pickle.loads(pickle.dumps(playback))
    for name in ("joints", "slopes", "zmp", "feet", "torques", "com_acceleration", "last_configuration"):
        assert not getattr(back, name).flags.writeable, name
        np.testing.assert_array_equal(getattr(back, name), getattr(playback, name))


def test_the_pelvis_path_counts_the_stretch_after_its_last_sampled_point() -> None:
    """A straight line of 0.3 s (fewer rows than one path sample): its path is its length,
    and never shorter than the displacement (a fall's last 0.4 s were left out before)."""
    from shortcycle.closed_loop.log import PATH_ROWS, LogFigures

    figures = LogFigures()
    rows = PATH_ROWS + 300
    for k in range(rows):
        figures.add(0.001 * k, (0.001 * k, 0.0), np.zeros(2), np.zeros(2), np.zeros(2))
    summary = figures.summary()
    assert summary["distance_walked_m"] == pytest.approx(0.001 * (rows - 1), abs=1e-12)
    assert summary["distance_walked_m"] >= summary["displacement_m"] - 1e-12


def _playback(joints: np.ndarray, slopes: np.ndarray):
    from shortcycle.closed_loop.playback import Playback

    periods, n = joints.shape
    return Playback(
        joints=joints,
        slopes=slopes,
        zmp=np.zeros((periods, 2)),
        feet=np.zeros((periods, 2, 3)),
        torques=None,
        com_acceleration=np.zeros((periods, 3)),
        last_configuration=np.zeros(7 + n),
    )


def test_the_velocity_targets_follow_a_ramp_as_a_first_order_filter() -> None:
    """Angles rising at r [rad/s] from rest: the k-th velocity target is r (1 - (1 - a)^k),
    a = dt / (tau + dt), the step response of the first-order low-pass, in closed form."""
    from shortcycle.closed_loop.playback import VELOCITY_TIME_CONSTANT

    dt, r, periods = 0.001, 0.7, 20
    joints = (r * dt * np.arange(periods))[:, None] * np.array([1.0, -2.0])
    playback = _playback(joints, np.zeros((periods, 2, 2)))
    last, rates = None, []
    for i in range(periods):
        last = playback.command(i, np.zeros(2), last, dt)
        assert last is not None
        rates.append(last.velocities.copy())
    a = dt / (VELOCITY_TIME_CONSTANT + dt)
    k = np.arange(periods)
    expected = (r * (1.0 - (1.0 - a) ** k))[:, None] * np.array([1.0, -2.0])
    np.testing.assert_allclose(np.array(rates), expected, rtol=1e-9, atol=1e-12)


def test_a_correction_that_swings_every_period_reaches_the_velocity_targets_damped() -> None:
    """A torso correction of +-c [m] from one period to the next (a measured ZMP jumping between
    the feet) moves the angles by +-c s (slopes s [rad/m]): differentiated raw, a rate of 2 c s
    / dt of alternating sign. The low-pass answers that alternation with |H(-1)| = a / (2 - a)
    of it (the filter's gain at half the control rate), once its start has died out."""
    from shortcycle.closed_loop.playback import VELOCITY_TIME_CONSTANT

    dt, c, periods = 0.001, 1e-4, 200
    slopes = np.tile(np.array([[1.5, 0.0], [0.0, -0.8]]), (periods, 1, 1))
    playback = _playback(np.zeros((periods, 2)), slopes)
    last, rates = None, []
    for i in range(periods):
        swing = c if i % 2 else -c
        last = playback.command(i, np.array([swing, swing]), last, dt)
        assert last is not None
        rates.append(last.velocities.copy())
    a = dt / (VELOCITY_TIME_CONSTANT + dt)
    raw = 2.0 * c * np.abs(slopes[0].sum(axis=1)) / dt
    np.testing.assert_allclose(np.abs(rates[-1]), a / (2.0 - a) * raw, rtol=1e-6)
    assert a / (2.0 - a) < 0.25  # what makes the loop of the measured ZMP lose that swing
