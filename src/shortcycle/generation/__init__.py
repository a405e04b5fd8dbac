"""The 20 ms generation cycle (paper Fig. 3) and its output."""

from shortcycle.generation.generator import GeneratorEvent, PatternGenerator
from shortcycle.generation.pattern import Pattern
from shortcycle.generation.segment import CoMState, Segment

__all__ = ["CoMState", "GeneratorEvent", "Pattern", "PatternGenerator", "Segment"]
