"""``shortcycle robot check``: what someone porting a robot runs first.

Each check gives one line; a failed one says why. The checks, in order: the file and the
URDF load (names, leg structure); mass and leg lengths; the leg IK's round trip through
pinocchio's forward kinematics over random poses of the leg; the CoM height standing and
whether the gain table covers it; the robot standing for 2 s in MuJoCo under its servos,
without MuJoCo warnings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from shortcycle.footsteps.footstep import Side
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.model import ANKLE_ORDERS, HIP_ORDERS, RobotModel

#: Largest IK round-trip error accepted [rad] (the analytic IK is exact to rounding).
IK_TOLERANCE = 1e-9
#: Random poses per leg for the IK round trip.
IK_SAMPLES = 300
#: How long the robot must stand in MuJoCo [s], and the least share of its standing pelvis
#: height it may sink to.
STAND_TIME = 2.0
STAND_HEIGHT = 0.95


@dataclass(frozen=True)
class Check:
    """One check: its name, whether it passed, and what it found."""

    name: str
    passed: bool
    found: str


def check_robot(robot: RobotDescription, report: Callable[[Check], None] | None = None) -> list[Check]:
    """Run the checks on ``robot``, each given to ``report`` as it ends.

    Raises:
        InputError: The URDF lacks a name the file gives, or the legs are not a structure
            the IK solves (the message names what was found).
    """
    checks: list[Check] = []

    def add(check: Check) -> None:
        checks.append(check)
        if report is not None:
            report(check)

    model = RobotModel(robot)  # names and structure: raises InputError naming the field
    legs = {side: model.leg_geometry(side) for side in Side}
    left = legs[Side.LEFT]
    hip, ankle = "-".join(HIP_ORDERS[left.hip_order]), "-".join(ANKLE_ORDERS[left.ankle_order])
    thigh, shank = np.linalg.norm(left.knee), np.linalg.norm(left.ankle)
    found = f"{model.mass:.2f} kg, {model.nq - 7} joints; legs: hip {hip}, knee Y, ankle {ankle}"
    add(Check("model", True, f"{found}; thigh {thigh:.3f} m, shank {shank:.3f} m"))
    worst = max(_ik_round_trip(model, side) for side in Side)
    found = f"angles from forward-kinematics poses recovered within {worst:.1e} rad"
    add(Check("leg IK", worst <= IK_TOLERANCE, found))
    from shortcycle.generation.generator import PatternGenerator

    gen = PatternGenerator(robot=robot)
    p = gen.params.preview
    zh = gen.com_height
    covered = p.zh_min <= zh <= p.zh_max
    found = f"{zh:.3f} m standing; the gain table covers [{p.zh_min}, {p.zh_max}] m"
    add(Check("CoM height", covered, found))
    q0 = gen.last_configuration
    assert q0 is not None
    add(_stands(robot, model, q0))
    return checks


def _ik_round_trip(model: RobotModel, side: Side) -> float:
    """The largest angle error [rad] of the IK on ankle poses made by forward kinematics
    from random leg angles (within the limits; the knee bent)."""
    from shortcycle.robot.whole_body import WholeBody

    body = WholeBody(model)
    rng = np.random.default_rng(1)
    index = model.leg_q[side]
    lower = np.maximum(model.model.lowerPositionLimit[index], -0.4)
    upper = np.minimum(model.model.upperPositionLimit[index], 0.4)
    lower[3] = max(model.model.lowerPositionLimit[index[3]], 0.3)  # the knee: bent, the branch the IK takes
    upper[3] = min(model.model.upperPositionLimit[index[3]], 1.8)
    frame = model.model.getFrameId(model.description.ankle_frames[side])
    qs, pelvis, ankle = [], [], []
    for _ in range(IK_SAMPLES):
        q = model.neutral()
        q[index] = rng.uniform(lower, upper)
        pin.framesForwardKinematics(model.model, model.data, q)
        qs.append(q)
        pelvis.append(model.data.oMi[1].copy())
        ankle.append(model.data.oMf[frame].copy())
    solution = body.ik[side].solve(
        np.array([m.translation for m in pelvis]),
        np.array([m.rotation for m in pelvis]),
        np.array([m.translation for m in ankle]),
        np.array([m.rotation for m in ankle]),
    )
    return float(np.abs(solution.q - np.array(qs)[:, index]).max())


def _stands(robot: RobotDescription, model: RobotModel, q0: np.ndarray) -> Check:
    """Whether the robot stands for :data:`STAND_TIME` in MuJoCo, its servos holding ``q0``."""
    from shortcycle.simulation.backend import JointCommand
    from shortcycle.simulation.mujoco_backend import MujocoBackend

    backend = MujocoBackend(robot, joint_names=model.joint_names)
    obs = backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    hold = JointCommand(q0[7:].copy(), np.zeros(q0.shape[0] - 7), None)
    lowest = float(obs.base_position[2])
    touched = False
    for _ in range(round(STAND_TIME / backend.dt)):
        obs = backend.step(hold)
        lowest = min(lowest, float(obs.base_position[2]))
        touched = touched or backend.non_sole_floor_contact()
    warnings = backend.warning_counts()
    passed = lowest >= STAND_HEIGHT * q0[2] and not touched and not warnings
    found = (
        f"pelvis {q0[2]:.3f} m, lowest {lowest:.3f} m over {STAND_TIME:g} s"
        + ("; a body other than the soles touched the floor" if touched else "")
        + (f"; MuJoCo warnings {warnings}" if warnings else "")
    )
    return Check("stands in MuJoCo", passed, found)
