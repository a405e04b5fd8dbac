"""Two options of the generator and the closed loop, each against an independent computation.

The tilt term (``WalkingController(tilt_term=...)``, ``feedback/tilt.py``): on the fake
robot of ``fake_backend.py`` the IMU reports a backward tipping the rest of the robot
does not show. With the term off the generator must not see it: the closed loop must
reproduce the open-loop pattern (the generator alone, never given a deviation). With it
on, the landing of the step in the air must move backwards by at least the CoM
displacement the tipping left, and stay in the landing region. (With the term on and no
tipping, the perfect robot reproduces the open-loop pattern: ``test_closed_loop_fast.py``.)
The floor is taken as level in both (``follow_floor=False``): the fake's tipping is of the
IMU alone, its soles stay flat and loaded in their middle, which is what a floor's slope
looks like (``feedback/floor.py``).

The start state ``start_method="paper"`` (eqs. 10, 11; ``generation/whole_body_stage.py``):
its CoM velocity must be the forward difference of eq. (10) over Δt = 1 ms and its
acceleration eq. (11), recomputed here with pinocchio's ``centerOfMass`` on
configurations solved by a Newton iteration on pinocchio's frame Jacobians (not the
generator's analytic leg IK); and a walk generated with it must keep its multibody ZMP,
recomputed from ``pattern.csv`` (``helpers.zmp_from_csv``), inside the support polygon.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial import ConvexHull

from fake_backend import KinematicBackend
from helpers import forward_command, open_loop_walk, zmp_from_csv
from shortcycle.closed_loop import WalkingController
from shortcycle.footsteps.footstep import Side
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import read_csv, write_csv
from shortcycle.parameters import GaitParameters, LandingParameters
from shortcycle.planning import run_plan
from shortcycle.robot.model import RobotModel
from shortcycle.robot.robot_file import JVRC1
from shortcycle.scenarios import Scenario, TimedCommand

DURATION = 5.0  # start (1.6 s), two steps of 0.8 s, the closing step, standing [s]
CYCLES = round(DURATION / 0.02)
#: The tipping the fake's IMU reports: backwards (about +y, negative) at TILT_RATE from
#: TILT_START for TILT_DURATION, then held: 0.2 m/s of CoM at 0.8 m for 80 ms, early in
#: the first swing (its horizontal motion runs from 1.67 to 2.23 s), as a push tips the
#: robot (tens of mm and tenths of m/s within 50 ms, feedback/tilt.py).
TILT_START, TILT_DURATION, TILT_RATE = 1.70, 0.08, 0.25
#: Agreement of the closed loop on the perfect fake with the open loop [m]
#: (test_closed_loop_fast.py: 2e-12 m measured, a 1 ms misalignment gives 2e-4 m).
SAME_PATTERN = 1e-6
#: Δt of eq. (10): the README's "t0 ± 1 ms" [s].
EQ10_STEP = 1e-3


def walk_scenario() -> Scenario:
    return Scenario("tilt-walk", "two steps", (TimedCommand(0.0, forward_command(2)),), DURATION)


@pytest.fixture(scope="module")
def open_loop(table):
    return open_loop_walk(table, CYCLES)


def tipping(t: float) -> np.ndarray:
    """Rotation vector of the reported tipping [rad], world frame."""
    angle = -TILT_RATE * min(max(t - TILT_START, 0.0), TILT_DURATION)
    return np.array([0.0, angle, 0.0])


def tipping_robot(open_loop) -> KinematicBackend:
    """The perfect fake (measured ZMP on the open-loop ZMP, one period late as an
    observation is) whose IMU also reports :func:`tipping`."""

    def zmp(t, soles, loaded):
        return np.array([np.interp(t - 0.001, open_loop["t"], open_loop["zmp"][:, i]) for i in range(2)])

    return KinematicBackend(zmp=zmp, tilt=tipping)


def first_landing(backend: KinematicBackend) -> np.ndarray:
    """Where the first step (left) landed: its pose when it took over the support. The
    support goes right (the first step lifts), left (it landed), right (the second landed);
    the closing step may hand it over once more before the end."""
    sides = [side for _, side, _ in backend.handovers]
    assert sides[:3] == [Side.RIGHT, Side.LEFT, Side.RIGHT] and len(sides) <= 4
    return backend.handovers[1][2].translation[:2]


def pattern_base(result) -> np.ndarray:
    cols = result.pattern.columns()
    return np.column_stack([cols[f"base_{a}"] for a in ("x", "y", "z", "qw", "qx", "qy", "qz")])


def test_without_the_tilt_term_the_imu_tipping_changes_nothing(table, open_loop) -> None:
    backend = tipping_robot(open_loop)
    gen = PatternGenerator(table=table)
    result = WalkingController(gen, backend, tilt_term=False, follow_floor=False).run(walk_scenario())
    assert not result.fell and result.failed_generations == 0
    assert not any(e.kind == "adjusted" for e in gen.events)
    np.testing.assert_allclose(pattern_base(result), open_loop["base"], rtol=0, atol=SAME_PATTERN)
    np.testing.assert_allclose(first_landing(backend), (0.2, 0.095), rtol=0, atol=1e-4)


def test_with_the_tilt_term_the_step_in_the_air_lands_behind_the_tipping(table, open_loop) -> None:
    """... and the walk goes on: the next step, commanded 0.4 m ahead of a first step that
    landed 0.16 m behind, is placed on the landing region's edge, and the adjustment moves it
    from there (a shift added to the command outside the region moved it 3.5 of 163 mm, and
    the robot fell)."""
    backend = tipping_robot(open_loop)
    gen = PatternGenerator(table=table)
    result = WalkingController(gen, backend, tilt_term=True, follow_floor=False).run(walk_scenario())
    assert not result.fell and result.failed_generations == 0
    adjusted = [e.t for e in gen.events if e.kind == "adjusted"]
    # nothing before the tipping; the first adjustment within two cycles of it (the
    # generation starting at ts >= TILT_START sees it and connects 20 ms later)
    assert adjusted and TILT_START < adjusted[0] <= TILT_START + 0.04 + 1e-9
    clamps = [e.message for e in gen.events if e.kind == "clamped"]
    assert any("the adjustment places it at" in m for m in clamps), "the next landing, beyond the region"
    x, _ = first_landing(backend)
    # the robot is left tipped back by h θ: its capture point at least that far behind; a
    # step that catches it lands at least that much further back than commanded (LIPM)
    h = GaitParameters().com_height
    displacement = h * TILT_RATE * TILT_DURATION  # 16 mm
    assert x <= 0.2 - displacement
    # ... and no further than the landing region lets it: radius a around the neutral
    # landing, beside the support foot at x = 0
    assert x >= 0.0 - LandingParameters().radius - 1e-9


# -- start_method="paper" -------------------------------------------------------------------


class PinocchioLegs:
    """Pelvis moved with the soles held: Newton on pinocchio's frame Jacobians (independent
    of the generator's analytic leg IK), and the whole-body CoM."""

    def __init__(self, robot: RobotModel) -> None:
        self.robot, self.model = robot, robot.model
        self.data = robot.model.createData()

    def com(self, q) -> np.ndarray:
        return np.asarray(pin.centerOfMass(self.model, self.data, q, False)).copy()

    def moved(self, q, dxy) -> np.ndarray:
        model, data = self.model, self.data
        pin.framesForwardKinematics(model, data, q)
        soles = {side: data.oMf[self.robot.sole_frame[side]].copy() for side in Side}
        q = q.copy()
        q[:2] += dxy
        for _ in range(20):
            pin.framesForwardKinematics(model, data, q)
            pin.computeJointJacobians(model, data, q)
            worst = 0.0
            for side in Side:
                frame = self.robot.sole_frame[side]
                error = pin.log6(soles[side].inverse() * data.oMf[frame]).vector
                J = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL)
                legs = self.robot.leg_q[side]
                q[legs] -= np.linalg.solve(J[:, legs - 1], error)  # v index = q index - 1 past the base
                worst = max(worst, float(np.abs(error).max()))
            if worst < 1e-13:
                return q
        raise AssertionError("Newton IK did not converge")


def test_paper_start_state_is_the_forward_difference_of_eq_10_and_eq_11(table) -> None:
    gen = PatternGenerator(table=table, start_method="paper")
    gen.submit(forward_command(2))
    legs = PinocchioLegs(gen.robot_model)
    checked, central_gap = 0, 0.0
    for _ in range(CYCLES - 50):
        torso = gen.state.stage.torso  # X, V, A at the connection t0, as the last cycle left them
        X, V, A = torso.position.copy(), torso.velocity.copy(), torso.acceleration.copy()
        segment = gen.cycle()
        # cycles whose references stay put over t0 + Δt: both soles down and still, same
        # posture (the start and the double supports); the swing would need its reference
        if not np.all(segment.feet[:, :, 2] <= 1e-12) or np.abs(V).max() <= 1e-3:
            continue
        if not (
            np.array_equal(segment.feet[0], segment.feet[1])
            and np.array_equal(segment.torso_rpy[0], segment.torso_rpy[1])
            and np.array_equal(segment.upper_joints[0], segment.upper_joints[1])
        ):
            continue
        b = segment.base_pose[0]
        q0 = np.concatenate([b[:3], b[4:7], b[3:4], segment.joints[0]])  # the connection, torso at X
        np.testing.assert_allclose(q0[:2], X, rtol=0, atol=1e-12)
        h = EQ10_STEP
        Q0 = legs.com(q0)[:2]
        after = legs.com(legs.moved(q0, V * h + 0.5 * A * h * h))[:2]  # the torso along V, A
        before = legs.com(legs.moved(q0, -V * h + 0.5 * A * h * h))[:2]
        forward = (after - Q0) / h  # eq. (10)
        # Newton-converged configurations (1e-13) and rounding of a 1 ms difference of ~1 m
        # (1e-13 m/s): 1e-9 m/s; the central difference differs by Q̈ Δt / 2 (below)
        np.testing.assert_allclose(segment.com_velocity[0, :2], forward, rtol=0, atol=1e-9)
        central_gap = max(central_gap, float(np.abs(forward - (after - before) / (2 * h)).max()))
        # eq. (11): Q̈ = (Q̇ / Ẋ) Ẍ, the ratio bounded to [0.5, 1.5] ρ, ρ = ∂Q/∂X (1 mm pelvis move)
        rho = np.array(
            [
                (legs.com(legs.moved(q0, np.array([1e-3, 0.0])))[0] - Q0[0]) / 1e-3,
                (legs.com(legs.moved(q0, np.array([0.0, 1e-3])))[1] - Q0[1]) / 1e-3,
            ]
        )
        ratio = np.where(np.abs(V) > 1e-3, forward / np.where(V == 0.0, 1.0, V), rho)
        expected = np.clip(ratio, 0.5 * rho, 1.5 * rho) * A
        np.testing.assert_allclose(segment.com_acceleration[0, :2], expected, rtol=0, atol=1e-6)
        checked += 1
    assert checked > 50  # the start's double support and the two between the steps
    assert central_gap > 1e-4  # the test tells eq. (10) from the default central difference


def support_margin(columns, zmp, k) -> float:
    """Signed distance [m] of the ZMP from the edge of the support polygon at sample k
    (positive inside): the convex hull of the sole plates on the floor."""
    hx, hy = JVRC1.sole_half_size
    corners = []
    for s in ("l", "r"):
        if columns[f"{s}foot_z"][k] <= 1e-6:
            x, y, yaw = (columns[f"{s}foot_{a}"][k] for a in ("x", "y", "yaw"))
            c, si = np.cos(yaw), np.sin(yaw)
            for dx, dy in ((hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)):
                corners.append((x + c * dx - si * dy, y + si * dx + c * dy))
    hull = ConvexHull(np.array(corners))
    return float(-np.max(hull.equations[:, :2] @ zmp + hull.equations[:, 2]))


def test_a_walk_with_the_papers_start_state_keeps_its_zmp_on_the_feet(table, tmp_path) -> None:
    scenario = Scenario("paper-walk", "", (TimedCommand(0.0, forward_command(3)),), 5.0)
    result = run_plan(scenario, generator=PatternGenerator(table=table, start_method="paper"))
    path = tmp_path / "pattern.csv"
    write_csv(path, result.pattern.columns())
    columns = read_csv(path)
    zmp = zmp_from_csv(path, RobotModel())
    # the bound: a ZMP the flat soles can exert, inside the support polygon at every
    # sample (eqs. 10, 11 cost ZMP accuracy, not feasibility: measured 51 mm off the reference,
    # 36 landing adjustments, and 25 mm of margin)
    margins = [support_margin(columns, zmp[k], k) for k in range(1, len(columns["t"]) - 1)]
    assert min(margins) > 0.0
