"""A tiny push sweep (the bisection of a campaign, ``campaign/``, which ``run_sweep`` runs
per direction) checked by simulating its answer again.

One direction (backward), one setting (without foot placement adjustment: the ankle
alone, the sweep's reference column), a coarse grid: bisection from 32 N s in two
halvings, so 8 N s resolution. The sweep's answer ``low`` must be survived and
``low + 8 N s`` must be a fall. Both are simulated again here on a fresh generator and
MuJoCo backend with the test's own push profile, and judged without the controller's fall
guard: a survivor ran the whole 12 s with its pelvis above 0.5 m and upright; a fall is a
robot that, left to itself after the run stopped (joints held, no push), ends with its
pelvis below 0.5 m (standing, it is at 0.78 m).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from shortcycle.campaign.executors import SerialExecutor
from shortcycle.campaign.report import point_result
from shortcycle.campaign.run import run_one
from shortcycle.campaign.runner import run_campaign
from shortcycle.campaign.spec import parse_campaign
from shortcycle.closed_loop import WalkingController
from shortcycle.experiments.push import (
    DIRECTIONS,
    DURATION,
    PUSH_DURATION,
    PUSH_TIME,
    stepping_scenario,
)
from shortcycle.generation.generator import PatternGenerator
from shortcycle.parameters import Parameters
from shortcycle.simulation.backend import JointCommand
from shortcycle.simulation.mujoco_backend import MujocoBackend

HIGH, ITERATIONS = 32.0, 2  # the grid: 32, 16, 24 N s
RESOLUTION = HIGH / 2**ITERATIONS
#: The pelvis height below which the robot is down [m] (README: "fell" is the pelvis below
#: 0.5 m; it walks at 0.78 m, a knee on the floor puts it near 0.3 m).
DOWN = 0.5
#: Largest pelvis tilt of a robot still on its feet at the end [rad]: the push tips it by a
#: few degrees at most once caught (feedback/tilt.py); 0.3 rad is 17 degrees.
UPRIGHT = 0.3


def simulate_push(table, impulse: float) -> tuple[object, MujocoBackend]:
    """The stepping of the sweep, pushed backwards by ``impulse`` [N s] on the torso over
    PUSH_DURATION from PUSH_TIME, adjustment off (the test's own profile)."""
    base = Parameters()
    params = replace(base, landing=replace(base.landing, adjust=False))
    gen = PatternGenerator(params, table=table)
    backend = MujocoBackend(joint_names=gen.robot.joint_names)
    force = impulse / PUSH_DURATION * DIRECTIONS["backward"]

    def push(t: float) -> np.ndarray:
        return force if PUSH_TIME <= t < PUSH_TIME + PUSH_DURATION else np.zeros(3)

    result = WalkingController(gen, backend).run(stepping_scenario(), push=push)
    applied = np.array(result.log.push)
    assert applied[:, 0].sum() * backend.dt == pytest.approx(-impulse, rel=0.02)  # the push was applied
    return result, backend


def tilt(quaternion_wxyz: np.ndarray) -> float:
    """Angle between the pelvis z axis and the vertical [rad]."""
    w, x, y, z = quaternion_wxyz
    R = pin.Quaternion(w, x, y, z).normalized().toRotationMatrix()
    return float(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))


@pytest.mark.slow
def test_the_sweeps_largest_push_is_survived_and_the_next_one_is_not(table, tmp_path) -> None:
    campaign = parse_campaign(
        {
            "scenario": "stepping",
            "grid": {"push": [f"{PUSH_TIME}:0:180:{PUSH_DURATION}"], "adjust": [False]},
            "bisect": {"key": "push.impulse", "low": 0.0, "high": HIGH, "tolerance": RESOLUTION},
        },
        "tiny-sweep",
        Path("."),
    )
    (state,) = run_campaign(campaign, tmp_path, SerialExecutor(run_one), progress=False)
    found = point_result(campaign, state)["largest_survived"]
    assert 0.0 < found < HIGH  # the grid brackets the limit (0 would be: not even 8 N s)
    # the sweep's answer, again: it ran the whole stepping, on its feet
    survived, _ = simulate_push(table, found)
    base = np.array(survived.log.base)
    assert survived.sim_time == pytest.approx(DURATION, abs=0.002)
    assert base[:, 2].min() > DOWN
    assert tilt(base[-1, 3:7]) < UPRIGHT
    # one grid step more, again: the run stops, and the robot left to itself is down
    fallen, backend = simulate_push(table, found + RESOLUTION)
    assert fallen.sim_time < DURATION - 0.5
    obs = backend.observe()
    hold = JointCommand(obs.joint_positions.copy(), np.zeros_like(obs.joint_positions))
    for _ in range(2000):  # 2 s
        obs = backend.step(hold)
    assert obs.base_position[2] < DOWN
