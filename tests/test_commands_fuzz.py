"""Random command sequences never break the generator (hypothesis, seeded)."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, seed, settings
from hypothesis import strategies as st

from shortcycle.exceptions import CommandError
from shortcycle.footsteps.commands import FootstepCommand, PostureCommand, StopCommand, VelocityCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.footsteps.landing_region import is_inside
from shortcycle.footsteps.step import Step
from shortcycle.generation.generator import PatternGenerator
from shortcycle.parameters import LandingParameters
from shortcycle.references.feet import PHASES
from shortcycle.swing.limits import SwingLimits

anything = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(-1.0, 1.0),
    st.integers(-5, 5),
    st.just("x"),
    st.none(),
)
small = st.floats(-0.6, 0.6)


def footsteps(values):
    return st.builds(
        Footstep,
        side=st.one_of(st.sampled_from(Side), st.just("left")),
        pose=st.builds(Pose2D, values, values, values),
        duration=st.one_of(st.floats(0.1, 2.0), values),
        double_support=st.one_of(st.floats(0.02, 0.3), values),
    )


commands = st.one_of(
    st.builds(
        lambda fs: FootstepCommand(tuple(fs)), st.lists(footsteps(st.one_of(small, anything)), max_size=5)
    ),
    st.builds(
        VelocityCommand, st.one_of(small, anything), st.one_of(small, anything), st.one_of(small, anything)
    ),
    st.builds(
        PostureCommand,
        st.one_of(st.none(), small, anything),
        st.one_of(st.none(), small, anything),
        st.dictionaries(
            st.sampled_from(["WAIST_P", "L_SHOULDER_P", "NOPE", "R_ELBOW_P"]),
            st.one_of(small, anything),
            max_size=3,
        ),
    ),
    st.just(StopCommand()),
    anything,
)

REGION = LandingParameters()
LIMITS = SwingLimits.of(REGION.max_velocity, REGION.max_acceleration)


def check_landings_and_limits(gen: PatternGenerator, segment) -> None:
    """Every step under way lands inside the region of its support foot, and its swing,
    as emitted, stays within the free-leg limits."""
    for item in gen.committed:
        if isinstance(item, Step):
            assert is_inside(item.target, item.support, item.swing_side, REGION, 0.19, tol=1e-6)
            side = 0 if item.swing_side is Side.LEFT else 1
            c, s = np.cos(item.support.yaw), np.sin(item.support.yaw)
            v = segment.feet_velocity[:, side]
            local = np.abs(np.column_stack([c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 3]]))
            assert np.all(local <= LIMITS.velocity + 1e-6)


@seed(20261212)
@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.tuples(st.integers(1, 40), commands), min_size=1, max_size=8))
def test_random_commands_raise_only_command_errors_and_output_stays_finite(table, sequence) -> None:
    gen = PatternGenerator(table=table)
    for gap, command in sequence:
        try:
            gen.submit(command)
        except CommandError:
            pass
        for _ in range(gap):
            segment = gen.cycle()
            assert segment.is_finite()
            assert np.all(segment.feet[:, :, 2] >= -1e-12)
            assert set(segment.phase) <= set(PHASES)
            check_landings_and_limits(gen, segment)
