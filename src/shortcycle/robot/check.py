"""``shortcycle robot check``: what someone porting a robot runs first.

Each check gives one line; a failed one says why. The checks, in order: the file and the
URDF load (names, leg structure); mass and leg lengths; the leg IK's round trip through
pinocchio's forward kinematics over random poses of the leg; the CoM height standing and
whether the gain table covers it; the joint torques of standing within the torque limits;
the sole plate on the foot of the collision meshes; the robot standing for 2 s in MuJoCo
under its servos (within the torque limits), without MuJoCo warnings.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from shortcycle.exceptions import GainTableRangeError, ShortcycleError
from shortcycle.footsteps.footstep import Side
from shortcycle.robot.description import RobotDescription
from shortcycle.robot.model import ANKLE_ORDERS, HIP_ORDERS, RobotModel

#: Largest IK round-trip error accepted [rad] (the analytic IK is exact to rounding).
IK_TOLERANCE = 1e-9
#: Random poses per leg for the IK round trip.
IK_SAMPLES = 300
#: How far the sole's face may be from the foot mesh's lowest point [m], and its rectangle
#: beyond the foot's footprint [m].
SOLE_HEIGHT = 0.005
SOLE_MARGIN = 0.01
#: The least share of the footprint's length and width the sole must cover: the sole is
#: where the ZMP may go and, in MuJoCo, what touches the floor (JVRC-1's covers 88 % of the
#: length, TALOS's all of it).
SOLE_COVER = 0.75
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

    try:
        gen = PatternGenerator(robot=robot)
    except GainTableRangeError as exc:  # the generator cannot start: nothing more to check
        add(Check("CoM height", False, str(exc)))
        return checks
    p = gen.params.preview
    found = f"{gen.com_height:.3f} m standing; the gain table covers [{p.zh_min}, {p.zh_max}] m"
    add(Check("CoM height", True, found))  # outside it, the generator refuses to start (above)
    q0 = gen.last_configuration
    assert q0 is not None
    add(_standing_torques(robot, model, q0))
    add(_sole_on_foot(robot, model))
    add(_stands(robot, model, q0))
    add(_plans_a_walk(robot))
    return checks


#: How far the pelvis of the planned ``forward`` walk may come down for the legs' reach [m]
#: (``knee_margin``; :func:`_plans_a_walk`): a planned walk on a robot whose pelvis height
#: suits its strides needs none (JVRC-1's at 0.82 m: none), a pushed or tipped one may.
PLANNED_DROP = 1e-3


def _plans_a_walk(robot: RobotDescription) -> Check:
    """Whether the generator plans the built-in ``forward`` walk (10 steps of 0.2 m) with the
    legs reaching every pose of it: no leg pose clamped (a pelvis too high for the strides,
    a joint limit in the way) and the pelvis at its height (:data:`PLANNED_DROP`), the
    multibody ZMP's largest error said."""
    from shortcycle.events import EventKind, unprinted
    from shortcycle.planning import error_figures, run_plan
    from shortcycle.scenarios import load_scenario

    try:
        with unprinted():  # its events are counted here
            run = run_plan(load_scenario("forward", robot.parameters().gait, robot), robot=robot)
    except ShortcycleError as exc:
        return Check("plans a walk", False, f"forward: {exc}")
    clamped = [e for e in run.events if e.kind == EventKind.UNREACHABLE]
    error = error_figures(run.pattern.stack("zmp_gen"), run.pattern.stack("zmp_ref"))
    found = (
        f"forward: multibody ZMP error max {1e3 * error['max_x']:.1f} / {1e3 * error['max_y']:.1f} mm (x / y)"
    )
    if clamped:
        found += (
            f"; the legs could not reach the pattern from t = {clamped[0].t:.2f} s (out of reach: "
            "the pelvis too high for the strides; or at a joint limit: too low, the knees bent past theirs)"
        )
    base_z = np.asarray(run.pattern.columns()["base_z"])
    drop = robot.pelvis_height - float(base_z.min())
    lowered = drop > PLANNED_DROP
    if lowered:
        found += (
            f"; the pelvis came down by up to {1e3 * drop:.0f} mm for the legs to reach the strides "
            f"(knee_margin): pelvis_height too high for them"
        )
    return Check("plans a walk", not clamped and not lowered, found)


def _standing_torques(robot: RobotDescription, model: RobotModel, q0: np.ndarray) -> Check:
    """Whether the joint torques that hold ``q0`` still on both feet (inverse dynamics, the
    weight shared equally) are within the torque limits; the most loaded joint's share."""
    from shortcycle.robot.feedforward import contact_torques

    zero = np.zeros(model.model.nv)
    torques = np.abs(contact_torques(model, q0, zero, zero, {Side.LEFT: 0.5, Side.RIGHT: 0.5}))
    limits = np.array([robot.torque_limits[name] for name in model.joint_names])
    share = torques / limits
    worst = int(np.argmax(share))
    found = (
        f"standing needs {torques[worst]:.1f} of {limits[worst]:.4g} N m at {model.joint_names[worst]} "
        f"({100 * share[worst]:.3g} % of its limit, the most of any joint)"
    )
    return Check("torque limits", bool(share[worst] <= 1.0), found)


def _sole_on_foot(robot: RobotDescription, model: RobotModel) -> Check:
    """Whether the sole plate of the file lies on the foot of the URDF's collision meshes (the
    left foot, in the ankle frame): its face within :data:`SOLE_HEIGHT` of the mesh's lowest
    point, its rectangle within :data:`SOLE_MARGIN` of the footprint (the vertices less than
    1 cm above that point), covering at least :data:`SOLE_COVER` of its length and width."""
    footprint = foot_footprint(robot, model, Side.LEFT)
    if footprint is None:
        return Check("sole on the foot", True, "no collision mesh of the foot to compare with")
    (x0, x1, y0, y1), z = footprint
    (ox, oy, oz), (hx, hy) = robot.sole_offset, robot.sole_half_size
    inside = ox - hx >= x0 - SOLE_MARGIN and ox + hx <= x1 + SOLE_MARGIN
    inside = inside and oy - hy >= y0 - SOLE_MARGIN and oy + hy <= y1 + SOLE_MARGIN
    covers = 2.0 * hx >= SOLE_COVER * (x1 - x0) and 2.0 * hy >= SOLE_COVER * (y1 - y0)
    level = abs(oz - z) <= SOLE_HEIGHT
    found = (
        f"sole x [{ox - hx:.3f}, {ox + hx:.3f}] y [{oy - hy:.3f}, {oy + hy:.3f}] z {oz:.4f} m; the foot's "
        f"collision mesh x [{x0:.3f}, {x1:.3f}] y [{y0:.3f}, {y1:.3f}], lowest z {z:.4f} m (ankle frame)"
    )
    if not covers:
        found += f"; the sole covers less than {SOLE_COVER:.0%} of the footprint's length or width"
    return Check("sole on the foot", inside and level and covers, found)


def foot_footprint(
    robot: RobotDescription, model: RobotModel, side: Side
) -> tuple[tuple[float, float, float, float], float] | None:
    """The x and y extents [m] of the foot's collision meshes within 1 cm of their lowest
    point, and that point's z [m], in the ankle frame at q = 0; None without meshes."""
    import xml.etree.ElementTree as ET

    import trimesh

    from shortcycle.robot.meshes import mesh_path

    root_folder = robot.meshes_root
    if root_folder is None:
        return None
    last = model.model.getJointId(robot.leg_joints[side][-1])
    data = model.model.createData()
    pin.framesForwardKinematics(model.model, data, model.neutral())
    ankle = data.oMf[model.model.getFrameId(robot.ankle_frames[side])]
    links = {
        frame.name: data.oMf[i]
        for i, frame in enumerate(model.model.frames)
        if frame.parentJoint == last and frame.type == pin.FrameType.BODY
    }
    points = []
    for link in ET.parse(robot.urdf_path).getroot().findall("link"):
        placement = links.get(link.get("name", ""))
        if placement is None:
            continue
        for collision in link.findall("collision"):
            mesh = collision.find("geometry/mesh")
            path = None if mesh is None else mesh_path(mesh.get("filename", ""), root_folder)
            if path is None:
                continue
            origin = collision.find("origin")
            xyz = [float(v) for v in (origin.get("xyz", "0 0 0") if origin is not None else "0 0 0").split()]
            rpy = [float(v) for v in (origin.get("rpy", "0 0 0") if origin is not None else "0 0 0").split()]
            in_ankle = ankle.actInv(placement) * pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))
            loaded: Any = trimesh.load(path, force="mesh")
            vertices = np.asarray(loaded.vertices)
            points.append(vertices @ in_ankle.rotation.T + in_ankle.translation)
    if not points:
        return None
    cloud = np.vstack(points)
    lowest = float(cloud[:, 2].min())
    bottom = cloud[cloud[:, 2] < lowest + 0.01]
    x, y = bottom[:, 0], bottom[:, 1]
    return (float(x.min()), float(x.max()), float(y.min()), float(y.max())), lowest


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
