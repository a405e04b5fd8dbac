"""``shortcycle drive``: the key script's parser, the driver's shaping of key presses into
velocity commands and pushes, and a scripted drive in MuJoCo, in real time, checked from
sim.csv."""

from __future__ import annotations

import math

import numpy as np
import pytest

from shortcycle.drive import PUSH_DURATION, PUSH_IMPULSE, Driver, DriveSpeeds, Press, load_key_script
from shortcycle.exceptions import InputError
from shortcycle.footsteps.commands import StopCommand, VelocityCommand

SCRIPT = """
[[press]]
t = 0.5        # seconds after the start
key = "w"
hold = 5.0

[[press]]
t = 6.0
key = "q"
hold = 4.0

[[press]]
t = 10.5
key = "space"
"""


def test_a_key_script_is_read_in_time_order(tmp_path) -> None:
    path = tmp_path / "keys.toml"
    path.write_text(SCRIPT + '\n[[press]]\nt = 0.2\nkey = "p"\n')
    presses = load_key_script(path)
    assert presses == (
        Press(0.2, "p", 0.1),
        Press(0.5, "w", 5.0),
        Press(6.0, "q", 4.0),
        Press(10.5, "space", 0.1),
    )


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('[[press]]\nt = 1\nkey = "x"\n', "keys.press[0].key"),
        ('[[press]]\nt = -1\nkey = "w"\n', "keys.press[0].t"),
        ('[[press]]\nkey = "w"\n', "keys.press[0].t"),
        ('[[press]]\nt = 1\nkey = "w"\nhold = "long"\n', "keys.press[0].hold"),
        ('[[press]]\nt = 1\nkey = "w"\nheld = 2\n', "keys.press[0].held"),
        ("speed = 2\n", "keys.speed"),
        ("[[press]\n", "--keys"),
    ],
)
def test_a_malformed_key_script_is_refused_naming_the_field(tmp_path, text, field) -> None:
    path = tmp_path / "keys.toml"
    path.write_text(text)
    with pytest.raises(InputError) as info:
        load_key_script(path)
    assert info.value.field.startswith(field)


def _run(driver: Driver, until: float, start: float = 0.0, dt: float = 0.001) -> list:
    """Ask the driver every period from ``start`` to ``until`` [s] as the loop does; the
    commands with their times."""
    out = []
    for k in range(round(start / dt) + 1, round(until / dt) + 1):
        out += driver.due(k * dt)
    return out


def test_a_held_key_ramps_the_velocity_at_the_acceleration_limit_and_back_to_zero() -> None:
    speeds = DriveSpeeds()
    driver = Driver(speeds)
    driver.script((Press(0.5, "w", 1.0),))
    sent = _run(driver, 2.5)
    assert all(isinstance(c.command, VelocityCommand) for c in sent)
    t = np.array([c.t for c in sent])
    vx = np.array([c.command.vx for c in sent])
    assert np.all(np.diff(t) >= speeds.period - 1e-9)  # at most once per cycle
    # the velocity never changes faster than the limit, reaches the key's 0.2 m/s and
    # comes back to zero after the release at 1.5 s, each in 0.2 / 0.5 = 0.4 s
    assert np.all(np.abs(np.diff(vx)) <= speeds.acceleration[0] * np.diff(t) + 1e-9)
    assert vx.max() == pytest.approx(speeds.vx)
    assert t[np.argmax(vx >= speeds.vx - 1e-9)] == pytest.approx(0.5 + 0.4, abs=0.021)
    assert vx[-1] == 0.0 and t[-1] == pytest.approx(1.5 + 0.4, abs=0.021)


def test_a_folder_given_as_a_key_script_is_said_to_be_one(tmp_path) -> None:
    with pytest.raises(InputError, match="is a folder, not a TOML file"):
        load_key_script(tmp_path)


def test_a_key_held_again_before_its_release_stays_down() -> None:
    """A viewer reports a held key as repeated presses: each one moves the release on."""
    driver = Driver()
    driver.hold("q", 0.0, 0.6)
    _run(driver, 0.5)
    driver.hold("q", 0.5, 0.6)  # repeated at 0.5 s: held until 1.1 s, not released at 0.6 s
    _run(driver, 1.0, start=0.5)
    assert driver.state()["held"] == ["q"] and driver.state()["velocity"][2] == pytest.approx(0.3)
    _run(driver, 1.5, start=1.0)  # released at 1.1 s: the turn ramps down at 1 rad/s²
    assert driver.state()["held"] == [] and driver.state()["velocity"][2] == pytest.approx(0.0)


def test_space_stops_and_p_pushes_against_the_heading() -> None:
    heading = math.radians(30.0)
    driver = Driver(heading=lambda: heading)
    driver.script((Press(0.1, "w", 2.0), Press(1.0, "space", 0.1), Press(1.5, "p", 0.1)))
    sent = _run(driver, 3.0)
    stops = [c for c in sent if isinstance(c.command, StopCommand)]
    assert [c.t for c in stops] == [pytest.approx(1.0)]
    assert all(c.t < 1.0 for c in sent if isinstance(c.command, VelocityCommand))  # no walking after
    force = driver.push_force(1.55)
    back = -np.array([math.cos(heading), math.sin(heading), 0.0])
    np.testing.assert_allclose(force, PUSH_IMPULSE / PUSH_DURATION * back)
    assert not driver.push_force(1.49).any() and not driver.push_force(1.5 + PUSH_DURATION + 1e-6).any()


@pytest.mark.slow
def test_a_scripted_drive_walks_turns_and_stops(tmp_path, monkeypatch) -> None:
    """w held from 0.5 s for 5 s, q from 6 s for 4 s, space at 10.5 s, through
    ``shortcycle drive --keys``, in real time. The generation is served at once in the loop
    (helpers.SyncWorker): what a real-time run does depends on the
    machine's load, and this test is about the keys' way to the robot, not the worker."""
    import json

    from helpers import SyncWorker
    from shortcycle.cli import main
    from shortcycle.closed_loop import realtime
    from shortcycle.generation.pattern import read_csv

    monkeypatch.setattr(realtime, "start_worker", lambda kind, planner: SyncWorker(planner))

    keys = tmp_path / "keys.toml"
    keys.write_text(SCRIPT)
    out = tmp_path / "drive"
    assert main(["drive", "--keys", str(keys), "--duration", "14", "--out", str(out)]) == 0
    sim = read_csv(out / "sim.csv")
    t, x = sim["t"], sim["base_x"] - sim["base_x"][0]
    assert x[np.searchsorted(t, 6.0)] >= 0.4  # 0.2 m/s for 5 s, less the ramp and the start
    w, qx, qy, qz = sim["base_qw"], sim["base_qx"], sim["base_qy"], sim["base_qz"]
    yaw = np.unwrap(np.arctan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy**2 + qz**2)))
    assert math.degrees(yaw[-1] - yaw[0]) >= 30.0  # 0.3 rad/s for 4 s, the steps limit it
    summary = json.loads((out / "summary.json").read_text())
    assert not summary["fell"]
    # stopped: the pattern stands from before the last second, in which the pelvis moves less
    # than a centimetre, both feet loaded
    pattern = read_csv(out / "pattern.csv")
    standing = np.array([p == "STAND" for p in pattern["phase"]])
    assert standing[pattern["t"] >= t[-1] - 1.0].all()
    last = t >= t[-1] - 1.0
    xy = np.column_stack([sim["base_x"][last], sim["base_y"][last]])
    assert np.linalg.norm(xy.max(axis=0) - xy.min(axis=0)) < 0.01
    assert (sim["fz_left"][last] > 50.0).all() and (sim["fz_right"][last] > 50.0).all()
    assert summary["drive"]["adjustments_per_minute"] >= 0.0 and summary["realtime"]["cycles"] == 700


def test_the_robot_stands_until_a_motion_key_and_steps_in_place_after_its_release() -> None:
    driver = Driver()
    assert _run(driver, 0.5) == []  # no key yet: no command, the generator stands
    driver.script((Press(0.6, "a", 0.3),))
    sent = _run(driver, 2.0, start=0.5)
    assert sent and sent[-1].command == VelocityCommand(0.0, 0.0, 0.0, eased=True)  # released: in place


def test_a_drive_whose_generation_could_not_go_on_exits_3(tmp_path, monkeypatch, capsys) -> None:
    """3 is "the run failed otherwise", as for walk; 2 is bad input, which this is not."""
    import shortcycle.drive
    from shortcycle.cli import main

    def stopped(robot, out, duration, presses, options):  # the summary of a run that stopped
        return {
            "fell": False, "fall_time_s": None, "displacement_m": 0.1, "stop_reason": "no plan to continue",
            "zmp_tracking_m": {"rms_x": 0.001, "rms_y": 0.001},
            "drive": {"adjustments_per_minute": 0.0}, "realtime": {"late_generations": 0, "cycles": 10},
        }  # fmt: skip

    monkeypatch.setattr(shortcycle.drive, "run_drive", stopped)
    keys = tmp_path / "keys.toml"
    keys.write_text(SCRIPT)
    assert main(["drive", "--keys", str(keys), "--out", str(tmp_path / "drive")]) == 3
    assert "stopped early: no plan to continue" in capsys.readouterr().err
