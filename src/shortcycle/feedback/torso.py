"""Torso correction for ZMP tracking, eq. (13), without pull-back, reflected into
generation through the start state, eq. (15) with method 1."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from shortcycle.feedback.period import torso_step

Array = NDArray[np.float64]


@dataclass
class TorsoFeedback:
    """ΔXh(ti) = ΔXh(ti-1) + k1 (Pm(ti) - Ps(ti)), eq. (13).

    The correction is relative to the pattern being executed. When a pattern
    generated from the predicted correction takes over, the part it absorbed
    is taken off (:meth:`rebase`), so the correction returns near zero every
    cycle (Fig. 6).

    Attributes:
        k1: Gain per 1 ms control period (paper: 1e-3 with method 1).
        limit: Largest correction magnitude per axis [m] (a guard, not in the paper).
        correction: ΔXh, horizontal torso correction [m], shape (2,).
    """

    k1: float = 1e-3
    limit: float = 0.05
    correction: Array = field(default_factory=lambda: np.zeros(2))

    def update(self, zmp_measured: Array, zmp_reference: Array) -> Array:
        """One control period; a NaN measurement (no foot loaded) leaves ΔXh as it is."""
        correction = np.array(self.correction, dtype=np.float64)
        measured, reference = (np.asarray(z, dtype=np.float64) for z in (zmp_measured, zmp_reference))
        torso_step(correction, measured, reference, self.k1, self.limit)
        self.correction = correction
        return self.correction

    def predicted(self) -> Array:
        """ΔXh at the connection time tu, eq. (15), method 1: ΔXh(tu) = ΔXh(ts)."""
        return self.correction.copy()

    def rebase(self, absorbed: Array) -> None:
        """A pattern that absorbed ``absorbed`` [m] of the correction takes over."""
        self.correction = self.correction - absorbed
