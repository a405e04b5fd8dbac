"""Free-leg trajectories (spec Sec. 5): cubics that can be replanned mid-swing."""

from shortcycle.swing.cubic import Cubic, evaluate_cubic, hermite_cubic
from shortcycle.swing.trajectory import SwingPlan, swing_height

__all__ = ["Cubic", "SwingPlan", "evaluate_cubic", "hermite_cubic", "swing_height"]
