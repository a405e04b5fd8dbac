"""What goes on between generations: the continued cycle, for when a generation fails or
is late, and the start of the next cycle shifted by the sensor feedback's torso correction
(eq. 15); and the commanded landings a segment reports (shared with :mod:`.cycle`)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import NDArray

from shortcycle.events import EventKind, GeneratorEvent
from shortcycle.exceptions import GenerationError, InputError
from shortcycle.footsteps.footstep import Side
from shortcycle.generation.design import body_references, commit_continued, retire
from shortcycle.generation.segment import CoMState, Segment, build_segment
from shortcycle.generation.setup import GeneratorSetup
from shortcycle.generation.state import GeneratorState
from shortcycle.references.feet import phase_labels
from shortcycle.references.timeline import Item, next_step
from shortcycle.references.zmp import zmp_reference

Array = NDArray[np.float64]


def commanded_landings(
    setup: GeneratorSetup, state: GeneratorState, items: tuple[Item, ...], feet: Array
) -> Array:
    """For each foot (left, right) the landing the upper layer commanded for its next step
    in ``items`` (x, y [m], yaw [rad]; before the adjustment, the region and the limits), or
    its pose at the first sample of ``feet`` (x, y, z, yaw per foot) where it has none;
    shape (2, 3)."""
    out = np.array(feet[0][:, [0, 1, 3]], dtype=float)
    for k, side in enumerate(Side):
        step = next_step(items, side, state.t)
        if step is not None:
            pose = state.book.commanded_landing(setup.key(step.t_begin)) or step.target
            out[k] = (pose.x, pose.y, pose.yaw)
    return out


def continuation(setup: GeneratorSetup, state: GeneratorState) -> tuple[Segment, GeneratorState]:
    """The next cycle from the last cycle's plan, for when a generation fails or is late:
    its torso over the 0.72 s ahead, the feet and upper body as designed then, the legs by
    IK; the multibody ZMP is not recomputed (the reference stands in for it). The plan's
    items that begin in the cycle are fixed (:func:`commit_continued`), and the stage's
    plan, its model error and the main pass's jerk move on by the cycle, so that the cycle
    after starts as it would after a generated one.

    Raises:
        GenerationError: There is no plan to continue.
    """
    references = state.references
    if setup.stage is None or state.stage is None or state.stage.plan is None or references is None:
        raise GenerationError("no previous plan to continue")
    p, g = setup.params.preview, setup.params.gait
    n, t0 = setup.n_segment, state.t
    t: Array = np.asarray(t0 + p.dt * np.arange(n + 1), dtype=np.float64)
    body, feet = body_references(setup, state, t, references.items)
    velocity, acceleration = state.stage.plan.com_rates(n, p.dt)  # before the plan moves on
    q, stage = setup.stage.continued(state.stage, body)
    assert stage.plan is not None  # continued from one
    zmp = zmp_reference(references.items, t)
    zeros = np.zeros((n, 3))
    segment = build_segment(
        landings=commanded_landings(setup, state, references.items, feet.pose),
        t=t[:n],
        phase=tuple(phase_labels(references.items, t[:n])),
        feet=feet.pose,
        feet_velocity=feet.velocity,
        torso_rpy=body.rpy,
        upper_joints=body.upper,
        com=setup.stage.body.coms(q[:n]),
        com_velocity=np.column_stack([velocity, zeros[:, 0]]),
        com_acceleration=np.column_stack([acceleration, zeros[:, 0]]),
        zmp_ref=zmp,
        zmp_cart=zmp,
        jerk=zeros[:, :2],
        q=q,
        zmp_gen=zmp,
        zmp_main=zmp,
        correction=zeros[:, :2],
    )
    events = [
        GeneratorEvent(t0, EventKind.CONTINUED, "generation failed or was late: the previous plan goes on")
    ]

    def report(kind: EventKind, message: str) -> None:
        events.append(GeneratorEvent(t0, kind, message))

    state = commit_continued(setup, state, t0 + g.cycle - 0.5 * p.dt, report)
    state = retire(setup, state, t0 + g.cycle)
    return segment, replace(
        state,
        t=round((t0 + g.cycle) / p.dt) * p.dt,
        cycles=state.cycles + 1,
        # the main pass starts from the jerk the plan had before the next cycle (its start
        # state comes from the whole body, step (c)(d))
        com=CoMState(q=state.com.q, u_prev=stage.plan.jerk[n - 1].copy()),
        stage=stage,
        events=tuple(events),
    )


def shift_torso(
    setup: GeneratorSetup, state: GeneratorState, delta_xy: Array, velocity_xy: Array | None = None
) -> GeneratorState:
    """``state`` with the start of the next cycle shifted by the sensor-feedback torso
    correction predicted at the connection time (eq. 15): ``delta_xy`` [m] (method 1),
    and ``velocity_xy`` [m/s] (method 2), world frame, each shape (2,)."""
    if setup.stage is None or state.stage is None:
        raise InputError("torso correction", "needs the whole-body model")
    delta = _vector2("delta_xy", delta_xy)
    velocity = np.zeros(2) if velocity_xy is None else _vector2("velocity_xy", velocity_xy)
    return replace(state, stage=setup.stage.shifted(state.stage, delta, velocity))


def _vector2(name: str, value: object) -> Array:
    """``value`` as a finite (x, y) array, or an :class:`InputError` naming ``name``."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(name, f"must be two numbers (x, y), got {value!r}") from exc
    if a.shape != (2,):
        raise InputError(name, f"must have shape (2,), got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise InputError(name, f"must be finite, got {a.tolist()}")
    return a
