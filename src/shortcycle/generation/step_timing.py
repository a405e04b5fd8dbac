"""Step timing adjustment, beyond the paper's Sec. 7: touch-downs brought forward when moving
the landings does not keep the ZMP error within ptor.

The paper's adjustment moves landings only, so after a hard push the robot waits for the
touch-down its timeline planned: up to the whole single support (0.7 s of JVRC-1's gait).
When the worst ZMP error the adjustment checked is still beyond ``landing.quick_error`` after
its tries (:func:`shortcycle.generation.cycle.cycle`; 40 mm, twice ptor: planned walks reach
20 mm, and a touch-down brought forward moves the ZMP reference suddenly, an error of its own
that only a push is worth), and the ZMP change of the robot's measured tipping alone is beyond
``landing.quick_tipping`` (:func:`tipping_error`, 0.06 m; only where the closed loop measures
it: a push tips the robot, a model unlike the robot mostly makes errors without tipping it as
much), two rules act, from the next cycle on:

1. **The next touch-down comes sooner** (the step in the air, or the one in its first double
   support whose landing can still move, before ``te``) if the error points to the side of
   the support foot where the swing foot is (the ZMP must go where that foot will land, e.g.
   a push to the right while the right foot swings): at ``quick_lead`` after the decision,
   but not before ``quick_single_support`` after lift-off, on the landing it had, or at the
   first sample after that at which the free-leg limits let the foot reach that landing
   (:meth:`~shortcycle.footsteps.step.Step.landing_sooner`; the adjustment keeps moving it
   as before). Pushed the other way, towards the outer edge of the support foot, the swing
   foot landing sooner would carry the support away from where the ZMP must go: its timing
   stays. The landing book forgets the records of the steps after it (they begin sooner).
2. **The steps that begin within** ``quick_for`` of the decision take at most
   ``quick_step_duration``, their double support at most ``quick_double_support`` and their
   single support no longer than their own (:func:`quick_footstep`): the steps that follow
   land sooner too. A velocity command's strides stay those of its own timing, so the robot
   walks faster for them. The window is not extended while it lasts (one event, and the
   steps designed ahead stay the same from cycle to cycle); it is opened only if the
   timeline has a step in it that it would shorten.

On by default, and only with the foot placement adjustment (``landing.adjust``) and a
measured tipping; ``landing.quicken = False`` leaves the paper's adjustment alone. Walks in a
world unlike the model reach 40 mm of error too; the tipping's threshold keeps most of them
from triggering it (with the errors alone, one of the robustness targets fell; with it, gyro
noise of 0.05 rad/s still makes up enough tipping to trigger it: the README's "Landing
changes" item 4, where 0.06 m was chosen by campaign: the tipping of bumps and of pushes
overlap). Plans measure no tipping: they are unchanged by it. Measured in the README's push
map section.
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
from shortcycle.generation.adjustment import worst_error
from shortcycle.generation.state import GeneratorState
from shortcycle.parameters import LandingParameters
from shortcycle.swing.limits import support_frame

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
    _, lateral, _ = support_frame((float(error[0]), float(error[1]), 0.0), step.support.yaw)
    return lateral * step.swing_side.sign > SIDEWAYS * math.hypot(float(error[0]), float(error[1]))


def quick_footstep(footstep: Footstep, landing: LandingParameters) -> Footstep:
    """``footstep`` on the quick timing of rule 2: its double support at most
    ``quick_double_support``, its single support at most ``quick_step_duration`` less that
    and at most its own [s]; unchanged if it is no longer than ``quick_step_duration``."""
    if footstep.duration <= landing.quick_step_duration:
        return footstep
    double_support = min(footstep.double_support, landing.quick_double_support)
    single_support = min(
        footstep.duration - footstep.double_support, landing.quick_step_duration - double_support
    )
    return Footstep(footstep.side, footstep.pose, single_support + double_support, double_support)


def adjust_timing(
    setup: GeneratorSetup,
    state: GeneratorState,
    worst: Array,
    com_deviation: Array | None,
    samples: int,
) -> tuple[GeneratorState, tuple[GeneratorEvent, ...]]:
    """The state after a cycle, ``state`` (at its connection time ``state.t`` [s]), with its
    step timing adjusted for the worst ZMP error ``worst`` (x, y) [m] that cycle left (rules 1
    and 2 of the module), and what was reported.

    The ZMP change of the robot's measured tipping ``com_deviation`` (:class:`CycleInputs`)
    alone, over the ``samples`` checked (:func:`tipping_error`), must be beyond
    ``quick_tipping`` too; without a measured tipping (None: a plan, or the closed loop
    without its tilt term) the timing stays."""
    lp = setup.params.landing
    if not (lp.adjust and lp.quicken) or not math.hypot(float(worst[0]), float(worst[1])) > lp.quick_error:
        return state, ()
    if com_deviation is None or not tipping_error(setup, state, com_deviation, samples) > lp.quick_tipping:
        return state, ()
    events: list[GeneratorEvent] = []
    state = _quicken_next_steps(setup, state, events)
    step = state.committed[-1] if state.committed else None
    if isinstance(step, Step) and state.t < step.te and towards_swing_side(worst, step):
        state = _land_sooner(setup, state, step, events)
    return state, tuple(events)


def tipping_error(setup: GeneratorSetup, state: GeneratorState, com_deviation: Array, samples: int) -> float:
    """The largest ZMP change [m] that preview control makes over ``samples`` samples for the
    measured tipping ``com_deviation`` ([position m; velocity m/s; acceleration m/s²] x (x,
    y), world frame) at the CoM height of ``state``: the part of the ZMP errors the robot's
    own tipping makes, large after a push and mostly smaller in a model unlike the robot
    (heavier, softer servos); 0 when it is not finite (nothing measured: the errors leave it
    out too)."""
    if not np.all(np.isfinite(com_deviation)):
        return 0.0
    largest = worst_error(setup.main.state_response(state.com_height, com_deviation, samples))
    return math.hypot(float(largest[0]), float(largest[1]))


def _quicken_next_steps(
    setup: GeneratorSetup, state: GeneratorState, events: list[GeneratorEvent]
) -> GeneratorState:
    """Rule 2: the window of the quick timing opened at ``state.t``, unless one is open or
    the timeline has no step to shorten in it."""
    lp, t = setup.params.landing, state.t
    if state.quick_until > t or lp.quick_for <= 0.0 or state.references is None:
        return state
    until = t + lp.quick_for
    if not any(
        isinstance(item, Step)
        and t <= item.t_begin < until
        and item.t_end - item.t_begin > lp.quick_step_duration + 1e-9
        for item in state.references.items
    ):
        return state
    message = (
        f"the steps that begin before {until:.2f} s take at most {lp.quick_step_duration:g} s "
        f"({lp.quick_double_support:g} s double support)"
    )
    events.append(GeneratorEvent(t, EventKind.QUICKENED, message))
    return replace(state, quick_until=until)


def _land_sooner(
    setup: GeneratorSetup, state: GeneratorState, step: Step, events: list[GeneratorEvent]
) -> GeneratorState:
    """Rule 1 for ``step``, the last committed item: the soonest touch-down the limits let it
    reach its landing by, in the state's timeline, its last references and its landing book."""
    lp, g, dt, t = setup.params.landing, setup.params.gait, setup.params.preview.dt, state.t
    if step.descent is not None:
        return state  # brought forward in the air already
    first = math.ceil(max(t + lp.quick_lead, step.t_lift + lp.quick_single_support) / dt - 1e-9)
    last = round(step.t_land / dt)  # the sample of the touch-down planned
    for sample in range(first, last):
        sooner = step.landing_sooner(
            t, sample * dt, g.step_height, g.swing_xy_end, setup.rules.limits, lp.quick_clearance
        )
        if sooner is not None:
            break
    else:
        return state
    side = step.swing_side.value
    message = f"the {side} foot touches down at {sooner.t_land:.2f} s instead of {step.t_land:.2f} s"
    events.append(GeneratorEvent(t, EventKind.QUICKENED, message))
    references = state.references
    if references is not None:  # what a continuation plays
        items = tuple(sooner if item is step else item for item in references.items)
        references = replace(references, items=items)
    return replace(
        state,
        committed=(*state.committed[:-1], sooner),
        references=references,
        book=state.book.until(setup.key(step.t_end - 0.5 * dt)),
    )
