"""Standing with one foot 0.25 m ahead of the other, in MuJoCo: the robot stands still on its
feet (a closed-loop check of the servos' velocity targets, closed_loop/playback.py)."""

from __future__ import annotations

import numpy as np
import pytest

from shortcycle.closed_loop import WalkingController
from shortcycle.footsteps.commands import FootstepCommand
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.generation.generator import PatternGenerator
from shortcycle.scenarios import Scenario, TimedCommand
from shortcycle.simulation.mujoco_backend import MujocoBackend


def swaps(force: np.ndarray, least: float) -> int:
    """Periods at which a sole's force changes by more than ``least`` [N] the other way from
    the period before: the weight rocking between the feet at half the control rate."""
    change = np.diff(force)
    return int(np.sum((change[1:] * change[:-1] < 0.0) & (np.abs(change[1:]) > least)))


@pytest.mark.slow
def test_the_robot_stands_still_with_one_foot_ahead(table) -> None:
    """One step of 0.25 m, then 5 s of standing. With velocity targets that differentiated
    the torso correction raw, the soles' forces (MuJoCo's) swapped by 100 N or more 3677 times
    in 6 s, the weight rocking between the feet every millisecond, and the measured ZMP was
    104 / 66 mm RMS off its reference; low-passed over 2 ms, none, 1.2 / 2.1 mm."""
    gen = PatternGenerator(table=table)
    step = Footstep(Side.LEFT, Pose2D(0.25, 0.5 * gen.params.gait.foot_spacing), 0.8, 0.1)
    scenario = Scenario(
        "stagger", "one long step, then standing", (TimedCommand(0.0, FootstepCommand((step,))),), 6.0
    )
    result = WalkingController(gen, MujocoBackend(joint_names=gen.robot.joint_names)).run(scenario)
    assert not result.fell
    fz = np.array(result.log.fz)
    # a step's own weight shift takes tens of periods: a swap every period is the rocking
    assert swaps(fz[:, 0], 100.0) < 20 and swaps(fz[:, 1], 100.0) < 20
    t = np.array(result.log.t)
    error = (np.array(result.log.zmp) - np.array(result.log.zmp_reference))[t > 2.0]
    # standing, the measured ZMP within half the adjustment's 2 cm of its reference (RMS)
    assert np.sqrt(np.nanmean(error**2, axis=0)).max() < 0.01
