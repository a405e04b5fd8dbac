"""What a generator is built from and never changes: parameters, robot, gain table,
preview controllers, whole-body model; and the state a walk starts from."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from shortcycle.exceptions import GainTableRangeError, InputError
from shortcycle.footsteps.footstep import Pose2D, Side
from shortcycle.footsteps.landing_book import LandingBook
from shortcycle.footsteps.landings import LandingRules
from shortcycle.generation.design import body_references
from shortcycle.generation.segment import CoMState
from shortcycle.generation.state import GeneratorState
from shortcycle.generation.upper_layer import UpperLayer
from shortcycle.generation.whole_body_stage import WholeBodyStage
from shortcycle.parameters import Parameters
from shortcycle.preview.controller import PreviewController
from shortcycle.preview.table import GainTable
from shortcycle.references.posture import PostureReference
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.model import RobotModel
from shortcycle.robot.whole_body import WholeBody
from shortcycle.swing import limits

Array = NDArray[np.float64]


@dataclass(frozen=True)
class GeneratorSetup:
    """The immutable parts of a generator, shared by every state and every fork.

    Attributes:
        params: Generator parameters.
        robot: Robot description.
        table: Preview gain table.
        main: The main preview pass (s + tp2 generated, tp1 previewed).
        rules: Landing region, free-leg limits, step keys.
        model: The robot's pinocchio model, or None without the whole-body model.
        stage: The whole-body stage (c)(d), (f)-(i), or None.
        n_segment: Samples emitted per cycle, s / T.
        n_generate: Samples generated per cycle, (s + tp2) / T.
        t_samples: Sample offsets of the references from the cycle start [s], (K + N,).
        upper_index: Index of each upper-body joint among the upper-body references.
    """

    params: Parameters
    robot: RobotDescription
    table: GainTable
    main: PreviewController
    rules: LandingRules
    model: RobotModel | None
    stage: WholeBodyStage | None
    n_segment: int
    n_generate: int
    t_samples: Array
    upper_index: Mapping[str, int]

    def key(self, t_begin: float) -> int:
        """The key of the step that begins at ``t_begin`` [s] in the landing book."""
        return self.rules.key(t_begin)


def build_setup(
    params: Parameters,
    robot: RobotDescription,
    table: GainTable,
    whole_body: bool = True,
    correction: bool = True,
    start_method: str = "central",
) -> GeneratorSetup:
    """The setup of a generator (see :class:`PatternGenerator` for the arguments).

    Raises:
        InputError: ``table`` was built for other preview parameters than ``params.preview``.
    """
    p, g = params.preview, params.gait
    table.check_serves(p)
    n_segment = round(g.cycle / p.dt)
    n_generate = n_segment + p.n_correction
    main = PreviewController(table, n_generate, p.n_main)
    model = stage = None
    if whole_body:
        model = RobotModel(robot)
        stage = WholeBodyStage(
            WholeBody(model), table, p.dt, n_segment, p.n_correction, correction, start_method
        )
    setup = GeneratorSetup(
        params=params,
        robot=robot,
        table=table,
        main=main,
        rules=LandingRules.of(params),
        model=model,
        stage=stage,
        n_segment=n_segment,
        n_generate=n_generate,
        t_samples=np.asarray(p.dt * np.arange(main.n_reference), dtype=np.float64),
        upper_index=MappingProxyType({name: i for i, name in enumerate(robot.upper_body_joints)}),
    )
    _load_kernels(setup)
    return setup


def _load_kernels(setup: GeneratorSetup) -> None:
    """Call the compiled kernels once: their first call loads them from numba's cache (a
    few tenths of a second), which the first cycle would otherwise pay against its 20 ms."""
    p = setup.params
    limits.warm_up(setup.rules.limits)
    setup.main.run(p.gait.com_height, np.zeros((3, 2)), np.zeros(2), np.zeros((setup.main.n_reference, 2)))
    if setup.stage is not None:
        q = np.tile(setup.stage.body.robot.neutral(), (3, 1))
        q[:, 2] = 1.0
        setup.stage.body.zmp(q, p.preview.dt)


def check_feet(feet: dict[Side, Pose2D]) -> None:
    """Refuse initial sole poses that are missing or not finite."""
    for side in Side:
        pose = feet.get(side)
        if not isinstance(pose, Pose2D):
            raise InputError(f"feet[{side.value}]", f"must be a Pose2D, got {pose!r}")
        if not all(math.isfinite(v) for v in (pose.x, pose.y, pose.yaw)):
            raise InputError(f"feet[{side.value}]", f"must be finite, got {pose}")


def first_state(setup: GeneratorSetup, feet: dict[Side, Pose2D]) -> GeneratorState:
    """The robot standing on ``feet`` (world frame) at t = 0, at rest with its CoM above the
    middle of the feet."""
    check_feet(feet)
    g = setup.params.gait
    mid = feet[Side.LEFT].midpoint(feet[Side.RIGHT])
    state = GeneratorState(
        t=0.0,
        cycles=0,
        committed=(),
        left=feet[Side.LEFT],
        right=feet[Side.RIGHT],
        com=CoMState.at_rest(mid.x, mid.y),
        com_height=g.com_height,
        posture=PostureReference.hold(np.concatenate([[0.0, 0.0], setup.robot.nominal_upper_body()])),
        upper=UpperLayer(g),
        book=LandingBook(),
        stage=None,
        references=None,
    )
    if setup.stage is None:
        return state
    refs, _ = body_references(setup, state, np.zeros(1), ())
    stage, com = setup.stage.initial_state(refs, np.array([mid.x, mid.y]))
    p = setup.params.preview
    if not setup.table.contains(float(com[2])):  # refused now, not at the first cycle
        raise GainTableRangeError(
            f"the robot stands with its CoM {float(com[2]):.3f} m high, outside the gain table "
            f"[{p.zh_min:g}, {p.zh_max:g}] m (its pelvis_height, or com_height_range)"
        )
    return replace(
        state, stage=stage, com=CoMState.at_rest(float(com[0]), float(com[1])), com_height=float(com[2])
    )
