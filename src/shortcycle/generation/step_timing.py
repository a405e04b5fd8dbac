"""Step timing adjustment, beyond the paper's Sec. 7: touch-downs brought forward when moving
the landings does not keep the ZMP error within ptor.

The paper's adjustment moves landings only, so after a hard push the robot waits for the
touch-down its timeline planned: up to the whole single support (0.7 s of JVRC-1's gait).
When the worst ZMP error the adjustment checked is still beyond ``landing.quick_error`` after
its tries (:func:`shortcycle.generation.cycle.cycle`; 40 mm, twice ptor: planned walks reach
20 mm, and a touch-down brought forward moves the ZMP reference suddenly, an error of its own
that only a push is worth), two rules act, from the next cycle on:

1. **The step in the air touches down sooner** if the error points to the side of the
   support foot where the swing foot is (the ZMP must go where that foot will land, e.g. a
   push to the right while the right foot swings): at ``quick_lead`` after the decision,
   but not before ``quick_single_support`` after lift-off, on the landing it had, or at the
   first sample after that at which the free-leg limits let the foot reach that landing
   (:meth:`~shortcycle.footsteps.step.Step.landing_sooner`; the adjustment keeps moving it
   as before). Landing sooner but short of the landing (the farthest the limits let the foot
   reach by then) survived less: 28 / 23.5 / 16.5 / 13 N s against 27 / 24 / 19 / 13 at the
   push map's four phases (pushed right while stepping). Pushed the other way, towards the outer edge
   of the support foot, the swing foot landing sooner would carry the support away from
   where the ZMP must go: its timing stays.
2. **The steps that begin within** ``quick_for`` of the decision take
   ``quick_step_duration`` with ``quick_double_support`` where their command asked for
   longer (:func:`quick_footstep`): the steps that follow land sooner too. A velocity
   command's strides stay those of its own timing, so the robot walks faster for them.

Both are part of the foot placement adjustment (off with ``landing.adjust``) and can be
turned off alone (``landing.quicken``). The plans of the README's scenarios and the sudden
change are unchanged by them (byte for byte; ``quick-steps`` and ``quick-side`` trigger rule 2,
but their 0.25 s steps are quicker already). Measured in the README's push map section.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind, GeneratorEvent
from shortcycle.footsteps.footstep import Footstep
from shortcycle.footsteps.step import Step
from shortcycle.generation.state import GeneratorState
from shortcycle.parameters import LandingParameters

if TYPE_CHECKING:  # the setup module builds the first state with the design, which uses this one
    from shortcycle.generation.setup import GeneratorSetup

Array = NDArray[np.float64]

#: The error points to the swing foot's side when its lateral component in the support
#: foot's frame, towards that side, is at least this fraction of its length (within 60
#: degrees of the lateral axis): a push mostly forward or backward leaves the swing's timing.
SIDEWAYS = 0.5


def towards_swing_side(error: Array, step: Step) -> bool:
    """Whether the ZMP error ``error`` (x, y) [m], world frame, points from the support foot
    to the side of the foot swinging in ``step`` (see :data:`SIDEWAYS`)."""
    yaw = step.support.yaw
    lateral = (-math.sin(yaw) * float(error[0]) + math.cos(yaw) * float(error[1])) * step.swing_side.sign
    return lateral > SIDEWAYS * math.hypot(float(error[0]), float(error[1]))


def quick_footstep(footstep: Footstep, landing: LandingParameters) -> Footstep:
    """``footstep`` on the quick timing of rule 2, where it is shorter than its own."""
    duration = min(footstep.duration, landing.quick_step_duration)
    double_support = min(footstep.double_support, landing.quick_double_support)
    if duration == footstep.duration and double_support == footstep.double_support:
        return footstep
    return Footstep(footstep.side, footstep.pose, duration, double_support)


def adjust_timing(
    setup: GeneratorSetup, state: GeneratorState, worst: Array
) -> tuple[GeneratorState, tuple[GeneratorEvent, ...]]:
    """The state after a cycle, ``state`` (at its connection time ``state.t``), with its step
    timing adjusted for the worst ZMP error ``worst`` (x, y) [m] that cycle left (rules 1
    and 2 of the module), and what was reported."""
    lp, g, dt = setup.params.landing, setup.params.gait, setup.params.preview.dt
    if not (lp.adjust and lp.quicken) or not math.hypot(float(worst[0]), float(worst[1])) > lp.quick_error:
        return state, ()
    t = state.t
    events: list[GeneratorEvent] = []
    if lp.quick_for > 0.0:
        if state.quick_until <= t:
            events.append(
                GeneratorEvent(
                    t,
                    EventKind.QUICKENED,
                    f"the steps that begin before {t + lp.quick_for:.2f} s take at most "
                    f"{lp.quick_step_duration:g} s ({lp.quick_double_support:g} s double support)",
                )
            )
        state = replace(state, quick_until=t + lp.quick_for)
    step = state.committed[-1] if state.committed else None
    if isinstance(step, Step) and t < step.te and towards_swing_side(worst, step):
        soonest = max(t + lp.quick_lead, step.t_lift + lp.quick_single_support)
        t_land = math.ceil(soonest / dt - 1e-9) * dt  # on the sampling grid
        sooner = None
        while sooner is None and t_land < step.t_land - 0.5 * dt:  # the soonest the limits let it reach
            sooner = step.landing_sooner(t, t_land, g.step_height, g.swing_xy_end, setup.rules.limits)
            t_land += dt
        if sooner is not None:
            events.append(
                GeneratorEvent(
                    t,
                    EventKind.QUICKENED,
                    f"the {step.swing_side.value} foot touches down at {sooner.t_land:.2f} s "
                    f"instead of {step.t_land:.2f} s",
                )
            )
            state = replace(state, committed=(*state.committed[:-1], sooner))
    return state, tuple(events)
