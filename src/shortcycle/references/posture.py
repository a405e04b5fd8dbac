"""Torso orientation and upper-body joint references with smooth transitions.

A posture command starts a cubic from the current reference value and rate to
the target, reached with zero rate after the gait's posture transition time,
so references stay continuous in value and rate when commands follow each
other quickly. Before the command the reference is the one it replaced: the
cycle's start state differentiates the whole body across its start (eqs. 10-11),
and a reference held still before the command made a kink there (a second
posture command during a transition read as a CoM acceleration of tens of m/s²,
and metres of ZMP error).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from shortcycle.swing.cubic import Cubic, evaluate_cubic, hermite_cubic

Array = NDArray[np.float64]

#: Channel of the torso roll and pitch; upper-body joints follow from index 2.
TORSO_ROLL, TORSO_PITCH, FIRST_JOINT = 0, 1, 2


@dataclass(frozen=True)
class PostureReference:
    """Upper-body posture in time.

    Channels 0 and 1 are torso roll and pitch [rad] relative to the walking
    frame; the others the upper-body joints [rad] in the robot's order.
    """

    cubic: Cubic
    before: Cubic | None = None

    @property
    def target(self) -> Array:
        """Values at the end of the current transition."""
        return np.asarray(evaluate_cubic(self.cubic, np.array([self.cubic.t1]), 0)[0])

    @staticmethod
    def hold(values: Array) -> PostureReference:
        """Hold ``values`` for ever."""
        return PostureReference(hermite_cubic(0.0, 0.0, values, np.zeros_like(values), values))

    def retarget(self, t_now: float, targets: dict[int, float], duration: float) -> PostureReference:
        """Move the channels in ``targets`` from their current reference at ``t_now`` [s]
        to new values within ``duration`` [s]; other channels keep their targets."""
        t = np.array([t_now])
        current, rate = self.value(t)[0], self.rate(t)[0]
        end = self.target.copy()
        for index, value in targets.items():
            end[index] = value
        # what came before t_now: this cubic, or, if it begins there too (a second command of
        # the same cycle), the one it replaced
        before = self.before if self.before is not None and self.cubic.t0 >= t_now else self.cubic
        return PostureReference(hermite_cubic(t_now, t_now + duration, current, rate, end), before)

    def value(self, t: Array) -> Array:
        """All channels at times ``t`` [s] -> shape (len(t), n) [rad]."""
        return self._evaluate(t, 0)

    def rate(self, t: Array) -> Array:
        """Time derivatives at times ``t`` [s] -> shape (len(t), n) [rad/s]."""
        return self._evaluate(t, 1)

    def _evaluate(self, t: Array, order: int) -> Array:
        """Derivative ``order`` at times ``t``: on the cubic replaced before this one began."""
        out = evaluate_cubic(self.cubic, t, order)
        if self.before is not None:
            earlier = t < self.cubic.t0
            if earlier.any():
                out[earlier] = evaluate_cubic(self.before, t[earlier], order)
        return out
