"""A segment as :func:`build_segment` makes it: its fields the arguments' first samples,
read-only, and :meth:`Segment.is_finite` false for a NaN or an infinity in any of them, on
the one buffer they share and on a segment whose arrays are separate (pickled, replaced)."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest

from shortcycle.generation.segment import Segment, build_segment

N, M = 2, 5  # samples emitted, samples the arguments hold
ARRAYS = {  # argument: its shape
    "t": (N,),
    "feet": (M, 2, 4),
    "feet_velocity": (M, 2, 4),
    "torso_rpy": (M, 3),
    "upper_joints": (M, 4),
    "com": (M, 3),
    "com_velocity": (M, 3),
    "com_acceleration": (M, 3),
    "zmp_ref": (M, 2),
    "zmp_cart": (M, 2),
    "jerk": (M, 2),
    "q": (M, 7 + 12),
    "zmp_gen": (M, 2),
    "zmp_main": (M, 2),
    "correction": (M, 2),
    "landings": (2, 3),
}


def arguments(seed: int = 0) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {name: rng.normal(size=shape) for name, shape in ARRAYS.items()}


def built(args: dict[str, np.ndarray]) -> Segment:
    return build_segment(phase=("LS",) * N, **args)  # type: ignore[arg-type]


def test_the_fields_are_the_arguments_first_samples_and_read_only() -> None:
    args = arguments()
    segment = built(args)
    q = args["q"]
    for name in ARRAYS.keys() - {"q", "landings", "t"}:
        np.testing.assert_array_equal(getattr(segment, name), args[name][:N], err_msg=name)
    np.testing.assert_array_equal(segment.t, args["t"])
    # pinocchio's quaternion is x, y, z, w; the segment's base pose has w first
    np.testing.assert_array_equal(segment.base_pose, np.column_stack([q[:N, :3], q[:N, 6], q[:N, 3:6]]))
    np.testing.assert_array_equal(segment.joints, q[:N, 7:])
    np.testing.assert_array_equal(segment.landings, np.stack([args["landings"]] * N))
    for name, value in vars(segment).items():
        if isinstance(value, np.ndarray):
            assert not value.flags.writeable, name
            with pytest.raises(ValueError):
                value.flat[0] = 0.0
    args["com"][0, 0] = 99.0  # the segment holds copies
    assert segment.com[0, 0] != 99.0
    assert segment.is_finite()


@pytest.mark.parametrize("name", sorted(ARRAYS))
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_number_in_any_argument_makes_the_segment_not_finite(name: str, bad: float) -> None:
    args = arguments()
    args[name].flat[-1 if name == "landings" else 0] = bad  # a number the segment keeps
    assert not built(args).is_finite()


@pytest.mark.parametrize("name", ["com", "joints", "landings", "t"])
def test_a_segment_whose_arrays_are_separate_is_checked_as_well(name: str) -> None:
    segment = built(arguments())
    restored = pickle.loads(pickle.dumps(segment))  # each array its own again
    assert restored.is_finite()
    value = np.array(getattr(segment, name))
    value.flat[0] = np.nan
    assert not replace(segment, **{name: value}).is_finite()
    assert not replace(restored, **{name: value}).is_finite()
