"""The simulated robot: scene, sensors, backend, and the closed loop."""

from __future__ import annotations

import json
import math

import mujoco
import numpy as np
import pytest

from helpers import write_stand
from shortcycle.cli import main
from shortcycle.feedback.torso import TorsoFeedback
from shortcycle.feedback.zmp import measured_zmp, zmp_on_feet
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import read_csv
from shortcycle.robot.robot_file import JVRC1
from shortcycle.simulation.backend import JointCommand
from shortcycle.simulation.mujoco_backend import MujocoBackend
from shortcycle.simulation.scene import build_scene

#: The ZMP of the sensors placed by their yaw alone against the contacts', per radian of
#: the soles' tilt [m/rad]: taking a sole tilted by θ as flat turns its wrench by θ, which
#: moves the centre of pressure by θ times its distance from the sole's origin (within the
#: plate's 0.1 m half length) and mixes θ of the vertical torque into the horizontal ones.
SOLE_FLAT = 0.2


@pytest.fixture(scope="module")
def standing(table):
    gen = PatternGenerator(table=table)
    q0 = gen.last_configuration
    return gen, q0


def test_scene_builds_and_stands_a_second_without_warnings(standing) -> None:
    gen, q0 = standing
    backend = MujocoBackend(joint_names=gen.robot.joint_names)
    obs = backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    hold = JointCommand(q0[7:].copy(), np.zeros(q0.shape[0] - 7))
    for _ in range(1000):
        obs = backend.step(hold)
    assert backend.warning_counts() == {}
    assert obs.base_position[2] > 0.77
    # both soles carry the weight, 62.4 kg
    assert obs.sole_force[:, 2].sum() == pytest.approx(62.4 * 9.81, rel=0.01)
    assert not backend.non_sole_floor_contact()
    with pytest.raises(ValueError, match="non-finite"):
        backend.step(JointCommand(np.full(q0.shape[0] - 7, math.nan), np.zeros(q0.shape[0] - 7)))
    n = q0.shape[0] - 7
    for positions, velocities, torques in [
        (np.zeros(n - 3), np.zeros(n - 3), None),  # three servos would keep stale targets
        (np.zeros(n + 3), np.zeros(n + 3), None),  # beyond the actuators
        (np.zeros(n), np.zeros(n), np.zeros(n - 1)),
    ]:
        with pytest.raises(ValueError, match=f"must have {n} joints"):
            backend.step(JointCommand(positions, velocities, torques))


def test_sensor_zmp_equals_zmp_of_the_contact_forces(standing) -> None:
    """The ZMP from the two 6-axis sole sensors against the one from MuJoCo's contact forces."""
    gen, q0 = standing
    backend = MujocoBackend(joint_names=gen.robot.joint_names)
    backend.reset(q0[:3], np.array([q0[6], q0[3], q0[4], q0[5]]), q0[7:])
    rng = np.random.default_rng(2)
    target = q0[7:].copy()
    model, data = backend.model, backend.data
    for k in range(300):
        if k % 50 == 0:
            target = q0[7:] + rng.normal(scale=0.03, size=target.shape)  # sway the body
        backend.step(JointCommand(target, np.zeros_like(target)))
        mujoco.mj_forward(model, data)  # sensors and contacts of the same, current state
        obs = backend.observe()
        per_foot: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        wrench = np.zeros(6)
        for i in range(data.ncon):
            contact = data.contact[i]
            mujoco.mj_contactForce(model, data, i, wrench)
            f = contact.frame.reshape(3, 3).T @ wrench[:3]
            if model.geom_bodyid[contact.geom1] != 0:
                f = -f  # the force acts on geom2 along the normal from geom1: keep the force on the robot
            foot = model.geom_bodyid[contact.geom1] or model.geom_bodyid[contact.geom2]
            F, M = per_foot.get(foot, (np.zeros(3), np.zeros(3)))
            per_foot[foot] = (F + f, M + np.cross(contact.pos, f))
        loaded = [(F, M) for F, M in per_foot.values() if F[2] > 20.0]  # the sensor rule: loaded feet
        force = sum((F for F, _ in loaded), np.zeros(3))
        moment = sum((M for _, M in loaded), np.zeros(3))
        if force[2] > 50.0:
            from_contacts = np.array([-moment[1] / force[2], moment[0] / force[2]])
            from_sensors = measured_zmp(obs.sole_force, obs.sole_torque, obs.sole_position)
            np.testing.assert_allclose(from_sensors, from_contacts, atol=1e-6)
            # what the controller computes: the sensors in their own frames, each sole placed
            # at a given pose; at the soles' true poses it is the same ZMP (the soles lie
            # flat: only their yaw turns the sensor frames)
            R = data.site_xmat[[model.site(n).id for n in ("l_sole", "r_sole")]].reshape(2, 3, 3)
            feet = np.column_stack([obs.sole_position[:, :2], np.arctan2(R[:, 1, 0], R[:, 0, 0])])
            planned = zmp_on_feet(obs.sole_force_local, obs.sole_torque_local, feet)
            tilt = float(np.arccos(np.clip(R[:, 2, 2], -1.0, 1.0)).max())
            np.testing.assert_allclose(planned, from_contacts, atol=tilt * SOLE_FLAT)
            # the plan's feet 5 cm away: the measured ZMP moves with them, in the plan's frame
            shift = np.array([0.05, -0.02])
            moved_feet = feet + np.append(shift, 0.0)
            moved = zmp_on_feet(obs.sole_force_local, obs.sole_torque_local, moved_feet)
            np.testing.assert_allclose(moved, planned + shift, atol=1e-12)
            # ... and turned by 0.7 rad about the origin, it turns with them
            c, s_ = np.cos(0.7), np.sin(0.7)
            turn = np.array([[c, -s_], [s_, c]])
            turned_feet = np.column_stack([feet[:, :2] @ turn.T, feet[:, 2] + 0.7])
            turned = zmp_on_feet(obs.sole_force_local, obs.sole_torque_local, turned_feet)
            np.testing.assert_allclose(turned, turn @ planned, atol=1e-12)


def test_feedback_is_eq_13_and_rebases() -> None:
    feedback = TorsoFeedback(k1=1e-3)
    feedback.update(np.array([0.02, -0.01]), np.array([0.0, 0.0]))
    feedback.update(np.array([0.02, -0.01]), np.array([0.0, 0.0]))
    np.testing.assert_allclose(feedback.correction, [4e-5, -2e-5])
    feedback.update(np.array([math.nan, math.nan]), np.zeros(2))  # no foot loaded: unchanged
    np.testing.assert_allclose(feedback.correction, [4e-5, -2e-5])
    absorbed = feedback.predicted()  # method 1
    feedback.rebase(absorbed)
    np.testing.assert_allclose(feedback.correction, 0.0)


def test_model_is_built_from_the_urdf_with_sensors_and_servos() -> None:
    model = build_scene(JVRC1)
    assert model.nu == 44 and model.opt.timestep == 0.001
    names = {model.sensor(i).name for i in range(model.nsensor)}
    assert {"l_sole_force", "l_sole_torque", "r_sole_force", "r_sole_torque", "gyro", "accel"} <= names


@pytest.mark.slow
def test_walk_tour_walks_3_m_without_falling(tmp_path, capsys) -> None:
    out = tmp_path / "walk"
    assert main(["walk", "--no-video", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["fell"]
    sim = read_csv(out / "sim.csv")
    x, y = sim["base_x"] - sim["base_x"][0], sim["base_y"] - sim["base_y"][0]
    assert x.max() >= 3.0  # the straight part alone, recomputed from sim.csv
    assert np.hypot(x[-1], y[-1]) > 3.0  # the side steps go on away from the start (3.6 m planned)
    for name in ("t", "base_qw", "q_R_UTHUMB", "zmp_meas_x", "fz_left", "fz_right", "corr_x", "push_fx"):
        assert name in sim
    assert summary["real_time_factor"] > 0 and summary["mujoco_warnings"] == {}
    # both speed figures are reported; not their order: they are timed at different moments
    # on a machine the tests share (a bare step of 430 us was timed beside a Ray campaign's
    # workers, against 396 us per simulated ms for the whole walk), and no test asserts a time
    assert summary["step_wall_us"] > 0 and summary["mj_step_us"] > 0
    assert summary["step_wall_us"] == pytest.approx(1e6 * summary["wall_s"] / sim["t"].shape[0])
    assert summary["stop_reason"] is None and summary["failure_reasons"] == []
    for plot in ("zmp.png", "torso.png", "feet.png"):
        assert (out / plot).stat().st_size > 10_000


@pytest.mark.slow
def test_stepping_in_place_tracks_the_zmp_and_the_correction_resets(tmp_path) -> None:
    out = tmp_path / "stepping"
    assert main(["experiment", "stepping", "--out", str(out)]) == 0
    sim = read_csv(out / "sim.csv")
    pattern = read_csv(out / "pattern.csv")
    t = sim["t"]
    measured = np.column_stack([sim["zmp_meas_x"], sim["zmp_meas_y"]])
    reference = np.column_stack(
        [np.interp(t, pattern["t"], pattern["zmp_gen_x"]), np.interp(t, pattern["t"], pattern["zmp_gen_y"])]
    )
    ok = np.all(np.isfinite(measured), axis=1)
    rms = np.sqrt(np.mean(np.sum((measured[ok] - reference[ok]) ** 2, axis=1)))
    assert rms <= 0.015
    # at every connection the correction drops: right after it is smaller than right before
    corr = np.column_stack([sim["corr_x"], sim["corr_y"]])
    before = np.linalg.norm(corr[19::20], axis=1)[:-1]  # last ms of each cycle
    after = np.linalg.norm(corr[20::20], axis=1)  # first ms of the next
    n = min(before.shape[0], after.shape[0])
    moving = before[:n] > 1e-6
    assert np.median(after[:n][moving] / before[:n][moving]) < 0.8
    assert np.abs(corr).max() < 0.01


@pytest.mark.slow
def test_walk_writes_a_video_where_a_renderer_exists(tmp_path) -> None:
    from shortcycle.simulation.video import renderer_available

    scenario = tmp_path / "short.toml"
    write_stand(scenario, 2.0)
    out = tmp_path / "walk"
    # a light push, for its arrow among the overlays drawn
    assert main(["walk", str(scenario), "--push", "1.0:5:90", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    available, why = renderer_available()
    if available:
        assert (out / "walk.mp4").stat().st_size > 10_000
        assert summary["video"].startswith("walk.mp4")
    else:
        assert not (out / "walk.mp4").exists() and why in summary["video"]


@pytest.mark.slow
def test_a_failed_generation_is_counted_and_the_robot_keeps_stepping(table) -> None:
    from shortcycle.closed_loop import WalkingController
    from shortcycle.scenario_library import builtin_scenarios
    from shortcycle.scenarios import Scenario

    gen = PatternGenerator(table=table)
    calls = {"n": 0}
    original = gen.cycle

    def flaky(com_deviation=None):
        calls["n"] += 1
        if calls["n"] in (120, 121, 150):  # mid-walk, in single support
            raise RuntimeError("generation failed")
        return original(com_deviation)

    gen.cycle = flaky  # type: ignore[method-assign]
    controller = WalkingController(gen, MujocoBackend(joint_names=gen.robot.joint_names))
    steps = builtin_scenarios()["in-place"]
    result = controller.run(Scenario("flaky", "", steps.commands, 5.0))
    assert result.failed_generations == 3
    assert all("RuntimeError: generation failed" in reason for reason in result.failures)
    assert not result.fell and result.sim_time == pytest.approx(5.0, abs=0.01)
    assert sum(1 for e in gen.events if e.kind == "continued") == 3


@pytest.mark.slow
def test_default_push_is_survived_with_adjustment_and_not_without(tmp_path, monkeypatch) -> None:
    import shortcycle.experiments.push as push
    from shortcycle.experiments.push import PUSH_LEAD, PUSH_TIME

    videos = []  # rendering is the walk's, tested with it: here, what the push asks of it

    def video(result, gen, out, name, sim=None, pattern=None):
        videos.append((out, name, result.fell, sim is not None and pattern is not None))
        return f"{name}, 1 frames"

    monkeypatch.setattr(push, "write_video", video)

    out = tmp_path / "push"
    assert main(["experiment", "push", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["fell"] and summary["push"]["impulse_Ns"] > 0 and summary["adjustments"] > 0
    # a landing the limits held is not told as moved by (0.0, 0.0) mm (measured: one at 5.98 s)
    said = [e["message"] for e in summary["events"] if e["kind"] == "adjusted"]
    assert not any("moved by (0.0, 0.0) mm" in m or "moved by (-0.0, " in m for m in said), said
    assert any("no landing could move, generated again on this cycle's model error" in m for m in said)
    sim = read_csv(out / "sim.csv")
    assert sim["push_fx"].min() < -100.0  # the push was applied, backwards
    pattern = read_csv(out / "pattern.csv")
    after = pattern["t"] > PUSH_TIME
    # the robot stepped backwards: a foot landed well behind where it stepped in place
    assert min(pattern["lfoot_x"][after].min(), pattern["rfoot_x"][after].min()) < -0.1
    assert (out / "push.png").stat().st_size > 10_000
    plain = tmp_path / "plain"
    # a fall exits 1, and still writes its video, with the overlays
    assert main(["experiment", "push", "--no-adjust", "--video", "--out", str(plain)]) == 1
    summary = json.loads((plain / "summary.json").read_text())
    assert summary["fell"]
    assert videos == [(plain, "push.mp4", True, True)] and summary["video"] == "push.mp4, 1 frames"
    # the push comes PUSH_LEAD before a touch-down of the unchanged stepping (as in Fig. 11)
    steps = read_csv(plain / "pattern.csv")
    t, z = steps["t"], np.maximum(steps["lfoot_z"], steps["rfoot_z"])
    touch = t[1:][(z[:-1] > 1e-4) & (z[1:] <= 1e-4)]
    assert np.min(np.abs(touch - (PUSH_TIME + PUSH_LEAD))) < 0.015


@pytest.mark.slow
def test_backward_push_survived_with_adjustment_is_one_and_a_half_times_that_without(table) -> None:
    """The sweep's criterion, by bisection of the largest push survived without adjustment.

    The bounds come from the linear inverted pendulum (LIPM) of the robot: mass m, CoM
    height zh, ω = √(g / zh), pushed backwards by F for T = PUSH_DURATION. Its capture
    point ξ = x + ẋ / ω obeys ξ̇ = ω (ξ - p) - F / (m ω); standing on its sole, the ZMP p
    can go back to the heel, d = 0.099 m behind the sole centre, and the robot recovers
    as long as ξ stays ahead of the heel. With p at the heel from the push's start, the
    largest such impulse is m ω² d T / (1 - e^(-ωT)) = 25.6 N s; with p at the heel only
    from the push's end, m ω² d T / (e^(ωT) - 1) = 18.1 N s. A stiff robot tips about its
    heel within 40 ms (README), between the two.
    """
    import math

    from shortcycle.experiments.push import DIRECTIONS, PUSH_DURATION, PUSH_LEAD, survives
    from shortcycle.parameters import GaitParameters, LandingParameters
    from shortcycle.robot.model import RobotModel

    m, g, zh = RobotModel().mass, 9.81, GaitParameters().com_height
    omega, d, T = math.sqrt(g / zh), JVRC1.sole_half_size[0], PUSH_DURATION
    ankle_early = m * omega**2 * d * T / (1.0 - math.exp(-omega * T))  # 25.6 N s
    ankle_late = m * omega**2 * d * T / (math.exp(omega * T) - 1.0)  # 18.1 N s
    back = DIRECTIONS["backward"]
    low, high = 14.0, 26.0
    resolution = (high - low) / 2**4
    assert high > ankle_early  # beyond any pendulum on its heel: not survived without stepping
    assert not survives(high, back, adjust=False, table=table)
    for _ in range(4):
        mid = 0.5 * (low + high)
        if survives(mid, back, adjust=False, table=table):
            low = mid
        else:
            high = mid
    assert low >= ankle_late - resolution  # the robot uses its heel (the sweep: 19.5 N s)
    # With adjustment the step in the air, landing τ after the push's middle, can move back
    # by up to the landing region's radius a: that catches a capture point a e^(-ωτ) further
    # back at the push, so one ideal step survives 1 + (a / d) e^(-ωτ) = 1.69 times the push
    # the heel alone does. The adjustment acts only once the ZMP error passes ptor (20 mm),
    # within the free-leg limits; 1.5 asks for 72 % of the ideal step's gain (the sweep
    # measures 1.56).
    tau = PUSH_LEAD - 0.5 * PUSH_DURATION
    one_step = 1.0 + LandingParameters().radius / d * math.exp(-omega * tau)
    ratio = 1.5
    assert ratio < one_step
    assert survives(ratio * low, back, adjust=True, table=table)


@pytest.mark.slow
def test_method_2_steps_in_place_with_the_papers_lower_gain(table) -> None:
    from shortcycle.closed_loop import WalkingController
    from shortcycle.scenario_library import builtin_scenarios
    from shortcycle.scenarios import Scenario

    gen = PatternGenerator(table=table)
    controller = WalkingController(gen, MujocoBackend(joint_names=gen.robot.joint_names), k1=2e-4, method=2)
    steps = builtin_scenarios()["in-place"]
    result = controller.run(Scenario("method-2", "", steps.commands, 6.0))
    assert not result.fell
    with pytest.raises(ValueError, match="method"):
        WalkingController(gen, controller.backend, method=3)
