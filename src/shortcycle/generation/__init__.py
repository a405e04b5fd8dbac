"""The 20 ms generation cycle (paper Fig. 3) and its output.

``attempt.generate`` is Fig. 3 (a)-(i); ``cycle.cycle`` adds the foot placement
adjustment (Sec. 7: ``cycle.adjust``, ``tries``, ``adjustment``); ``design`` holds steps (a), (b);
``whole_body_stage`` steps (c)(d), (f)-(i); ``state`` the values a cycle hands on;
``generator.PatternGenerator`` the facade.
"""

from shortcycle.events import EventKind, GeneratorEvent
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import Pattern
from shortcycle.generation.segment import CoMState, Segment
from shortcycle.generation.state import CycleInputs, GeneratorState

__all__ = [
    "CoMState",
    "CycleInputs",
    "EventKind",
    "GeneratorEvent",
    "GeneratorState",
    "Pattern",
    "PatternGenerator",
    "Segment",
]
