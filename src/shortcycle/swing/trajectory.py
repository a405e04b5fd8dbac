"""The free foot during one step: height profile and horizontal plan (spec Sec. 5)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.swing.cubic import Cubic, cubic_state, evaluate_cubic, hermite_floats

Array = NDArray[np.float64]
#: (x, y, yaw) or its rate, as an array or plain floats.
Vector3 = Sequence[float] | Array

#: Zero velocity of (x, y, yaw).
_REST = (0.0, 0.0, 0.0)


def as_floats(vector: Vector3) -> list[float]:
    """(x, y, yaw) as plain floats."""
    return vector.tolist() if isinstance(vector, np.ndarray) else [float(v) for v in vector]


@dataclass(frozen=True)
class Descent:
    """The rest of a swing whose touch-down was brought forward in the air.

    Until ``t0`` the sole followed the profile of :func:`swing_height` for the touch-down
    planned before; from ``t0`` on, cubics from its height and vertical velocity then: if it
    was rising below ``clearance``, up to that height at rest at ``t_top`` (halfway to the
    new touch-down), then down to rest on the floor at the new touch-down; otherwise straight
    down. Height and velocity are continuous at ``t0``; the acceleration jumps there, as the
    horizontal motion's does at a replan.

    Attributes:
        t0: When the touch-down was brought forward [s].
        z0: Sole height then [m].
        dz0: Its vertical velocity then [m/s].
        t_land_before: The touch-down planned before [s].
        clearance: The height a sole still rising goes up to [m].
        t_top: When it gets there [s], or None if it goes straight down.
    """

    t0: float
    z0: float
    dz0: float
    t_land_before: float
    clearance: float = 0.0
    t_top: float | None = None

    @staticmethod
    def at(
        t0: float, t_lift: float, t_land_before: float, t_land: float, height: float, clearance: float
    ) -> Descent:
        """The descent of a swing from ``t_lift`` to ``t_land_before`` [s] (``height`` [m] its
        step height) brought forward at ``t0`` [s] to touch down at ``t_land`` [s], rising to
        ``clearance`` [m] first if below it on the way up."""
        z, dz, _ = swing_height(np.array([t0]), t_lift, t_land_before, height)
        z0, dz0 = float(z[0]), float(dz[0])
        rising = dz0 > 0.0 and z0 < clearance
        return Descent(t0, z0, dz0, t_land_before, clearance, 0.5 * (t0 + t_land) if rising else None)

    def cubics(self, t_land: float) -> tuple[tuple[float, Cubic], ...]:
        """The cubics of the height from ``t0`` on to a touch-down at ``t_land`` [s], each with
        the time it begins [s]."""
        if self.t_top is None:
            return ((self.t0, hermite_floats(self.t0, t_land, [self.z0], [self.dz0], [0.0], [0.0])),)
        up = hermite_floats(self.t0, self.t_top, [self.z0], [self.dz0], [self.clearance], [0.0])
        down = hermite_floats(self.t_top, t_land, [self.clearance], [0.0], [0.0], [0.0])
        return ((self.t0, up), (self.t_top, down))


def swing_height(
    t: Array, t_lift: float, t_land: float, height: float, descent: Descent | None = None
) -> tuple[Array, Array, Array]:
    """Sole height during the swing: two cubics, up then down, zero velocity at the ends.

    Each half is the cubic with zero end velocities, ``h (3 s² - 2 s³)`` of the
    normalised time ``s`` (mirrored for the way down). With ``descent``, the swing's
    touch-down was brought forward to ``t_land`` in the air: the profile for the touch-down
    before until ``descent.t0``, then the descent's cubics (:class:`Descent`).

    Args:
        t: Times [s], shape (m,).
        t_lift: Lift-off time [s].
        t_land: Touch-down time [s].
        height: Peak height at mid-swing [m].
        descent: See :class:`Descent`, or None.

    Returns:
        Height [m], vertical velocity [m/s] and acceleration [m/s²], each shape (m,).
    """
    if descent is not None:
        z, dz, ddz = swing_height(t, t_lift, descent.t_land_before, height)
        for begin, cubic in descent.cubics(t_land):
            later = t >= begin
            for values, order in ((z, 0), (dz, 1), (ddz, 2)):
                values[later] = evaluate_cubic(cubic, t[later], order)[:, 0]
        outside = (t <= t_lift) | (t >= t_land)
        return np.where(outside, 0.0, z), np.where(outside, 0.0, dz), np.where(outside, 0.0, ddz)
    half = 0.5 * (t_land - t_lift)
    if half <= 0.0:
        zero = np.zeros_like(t, dtype=float)
        return zero, zero.copy(), zero.copy()
    rising = t < t_lift + half
    # normalised time from the nearer end (lift-off going up, touch-down coming down)
    s = np.clip(np.where(rising, t - t_lift, t_land - t) / half, 0.0, 1.0)
    direction = np.where(rising, 1.0, -1.0)  # d s / d t, in units of 1 / half
    z = height * s * s * (3.0 - 2.0 * s)
    dz = direction * height * 6.0 * s * (1.0 - s) / half
    ddz = height * (6.0 - 12.0 * s) / (half * half)
    outside = (t <= t_lift) | (t >= t_land)
    return np.where(outside, 0.0, z), np.where(outside, 0.0, dz), np.where(outside, 0.0, ddz)


@dataclass(frozen=True)
class SwingPlan:
    """Horizontal motion (x, y, yaw) of the free foot in the world frame.

    A cubic from the state at ``cubic.t0`` to the landing at ``cubic.t1 = te``
    with zero end velocity. Before the swing it starts at rest at ``ts``; a
    replan during the swing starts from the current position and velocity,
    and keeps the plan it replaced for the times before it (``before``), so
    that the trajectory can still be evaluated just before the replan. That plan keeps only
    its own cubic (one level): before an earlier replan, the values are not the swing's,
    which no cycle samples (a cycle samples from 1 ms before its start on).
    """

    cubic: Cubic
    before: SwingPlan | None = None

    @staticmethod
    def pre_swing(ts: float, te: float, start: Vector3, target: Vector3) -> SwingPlan:
        """Design before the swing: rest at ``ts`` to rest at ``te`` (x [m], y [m], yaw [rad])."""
        return SwingPlan(hermite_floats(ts, te, as_floats(start), _REST, as_floats(target), _REST))

    @staticmethod
    def replan(t: float, te: float, position: Vector3, velocity: Vector3, target: Vector3) -> SwingPlan:
        """Replan at time ``t`` from the current state to ``target`` at ``te`` (spec Sec. 5)."""
        return SwingPlan(
            hermite_floats(t, te, as_floats(position), as_floats(velocity), as_floats(target), _REST)
        )

    def replanned(
        self,
        t: float,
        target: Vector3,
        state: tuple[Vector3, Vector3] | None = None,
        te: float | None = None,
    ) -> SwingPlan:
        """This plan replanned at time ``t`` [s] to ``target``, from its position and velocity at ``t``
        (``state``, if already evaluated), reaching it at ``te`` [s] (default: when this plan does).

        Before ``t`` it is this plan: its cubic, or, replanned again at the time this plan was
        (a touch-down brought forward, then the landing moved, in the same cycle), the plan
        this one replaced. The references sample the foot 1 ms before the cycle's start (the
        CoM's acceleration there, eqs. 9-11): a foot held still there would be a jump of
        the foot's velocity, which the start state would read as a CoM acceleration of about
        100 m/s²."""
        if state is None:
            state = self.state(t)
        plan = SwingPlan.replan(t, self.cubic.t1 if te is None else te, state[0], state[1], target)
        again = self.before is not None and t <= self.cubic.t0
        return SwingPlan(plan.cubic, before=self.before if again else SwingPlan(self.cubic))

    @property
    def target(self) -> Array:
        """Landing (x, y, yaw) of this plan."""
        c = self.cubic
        return np.asarray(evaluate_cubic(c, np.array([c.t1]), 0)[0])

    def state(self, t: float) -> tuple[list[float], list[float]]:
        """(x, y, yaw) and their rates at one time ``t`` [s], as plain floats (:meth:`evaluate`
        of one sample)."""
        if self.before is not None and t < self.cubic.t0:
            return self.before.state(t)
        return cubic_state(self.cubic, t)

    def position(self, t: Array) -> Array:
        """(x, y, yaw) at times ``t`` -> shape (m, 3)."""
        return self.evaluate(t, 0)

    def velocity(self, t: Array) -> Array:
        """Velocity of (x, y, yaw) at times ``t`` -> shape (m, 3)."""
        return self.evaluate(t, 1)

    def evaluate(self, t: Array, order: int) -> Array:
        """Derivative ``order`` (0, 1, 2) of the plan at times ``t`` [s], the plan it replaced
        before its start."""
        value = evaluate_cubic(self.cubic, t, order)
        if self.before is not None:
            earlier = t < self.cubic.t0
            if earlier.any():
                value[earlier] = self.before.evaluate(t[earlier], order)
        return value
