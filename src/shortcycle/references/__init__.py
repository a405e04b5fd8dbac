"""Reference design (paper Sec. 4.1.1): timeline, ZMP, feet, torso and upper body."""

from shortcycle.references.feet import FeetReference, feet_reference, phase_labels
from shortcycle.references.posture import PostureReference
from shortcycle.references.timeline import Rest, design_timeline, item_kind
from shortcycle.references.zmp import zmp_reference

__all__ = [
    "FeetReference",
    "PostureReference",
    "Rest",
    "design_timeline",
    "feet_reference",
    "item_kind",
    "phase_labels",
    "zmp_reference",
]
