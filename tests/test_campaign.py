"""Campaigns (``shortcycle campaign``): the grid and bisection as read from a file, the
bisection against a known answer, ``runs.csv`` written as runs finish and resumed after an
interruption (also after a kill) without running a finished run again, the survival map
where the answers are, and the same rows on a process pool and on Ray."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from campaign_fakes import dying_fake_run, failing_fake_run, fake_run, rows_of, slow_fake_run, threshold
from shortcycle.campaign.executors import VERSION, PoolExecutor, SerialExecutor
from shortcycle.campaign.launch import launch
from shortcycle.campaign.report import point_result, summarise, survival_maps
from shortcycle.campaign.run import Task, push_phase
from shortcycle.campaign.runner import RUNS, CampaignRunError, run_campaign
from shortcycle.campaign.spec import WIDE_ENOUGH, Bisection, CampaignError, load_campaign
from shortcycle.cli import main
from shortcycle.exceptions import OutputError

TESTS = Path(__file__).parent
DIRECTIONS = [0, 90, 180, -90]


def B(grid: str, key: str, low: float = 0, high: float = 8, tolerance: float = 1) -> str:
    """A campaign text with ``grid`` lines and a bisection."""
    bisect = f'key = "{key}"\nlow = {low}\nhigh = {high}\ntolerance = {tolerance}'
    return f'scenario = "in-place"\n[grid]\n{grid}\n[bisect]\n{bisect}'


def write(tmp_path: Path, text: str, name: str = "c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def bisected(tmp_path: Path, tolerance: float = 0.5) -> Path:
    """A campaign of 4 directions x 2 push times x adjustment on/off, bisected on the impulse."""
    pushes = ", ".join(f'"{t}:0:{d}"' for t in (5.6, 5.9) for d in DIRECTIONS)
    return write(
        tmp_path,
        f"""
name = "fake-map"
scenario = "in-place"
[grid]
push = [{pushes}]
adjust = [true, false]
[bisect]
key = "push.impulse"
low = 0.0
high = 64.0
tolerance = {tolerance}
""",
    )


# -- the bisection ---------------------------------------------------------------------------


@settings(max_examples=200, deadline=None)
@given(
    limit=st.floats(0.0, 80.0),
    low=st.floats(0.0, 10.0),
    width=st.floats(1.0, 100.0),
    tolerance=st.floats(0.01, 1.0),
)
def test_the_bisection_brackets_a_known_limit(limit, low, width, tolerance) -> None:
    high = low + width
    search = Bisection("push.impulse", low, high, tolerance)
    outcomes: dict[float, bool] = {}
    while (value := search.next_value(outcomes)) is not None:
        assert value not in outcomes  # nothing simulated twice
        outcomes[value] = value <= limit
    assert len(outcomes) <= search.most_runs()
    answer = search.answer(outcomes)
    check_answer(answer, limit, low, high, tolerance, outcomes)


@pytest.mark.parametrize("limit", [0.0, 0.35, 0.45, 0.55, 0.65, 1.0])
def test_a_bisection_of_decimal_bounds_takes_no_run_beyond_its_bound(limit) -> None:
    # 0.7 - 0.3 is 0.39999999999999997 and its halvings miss 0.1 by rounding
    search = Bisection("perturb.friction", 0.3, 0.7, 0.1)
    outcomes: dict[float, bool] = {}
    while (value := search.next_value(outcomes)) is not None:
        outcomes[value] = value <= limit
    assert len(outcomes) <= search.most_runs() == 3
    check_answer(search.answer(outcomes), limit, 0.3, 0.7, 0.1, outcomes)


def check_answer(answer, limit, low, high, tolerance, outcomes) -> None:
    if limit >= high:
        assert answer == high and len(outcomes) == 1
    elif limit < low:
        assert answer == low and not any(outcomes.values())
    else:  # the largest survived value found is within one tolerance (to rounding) below the limit
        assert limit - tolerance * WIDE_ENOUGH <= answer <= limit


# -- the campaign file -----------------------------------------------------------------------


def test_the_grid_is_the_product_of_its_lists_and_a_list_of_grids_their_union(tmp_path) -> None:
    campaign = load_campaign(
        str(
            write(
                tmp_path,
                """
scenario = "in-place"
[[grid]]
push = ["5.88:8:90", "5.88:8:-90"]
adjust = [true, false]
tilt = [true, false]
[[grid]]
perturb = ["ft_noise=5"]
seed = [1, 2, 3]
""",
            )
        )
    )
    assert campaign.name == "c" and len(campaign.points) == 2 * 2 * 2 + 3
    assert campaign.grid_keys == ("push", "perturb", "seed", "adjust", "tilt")
    first = campaign.points[1]
    assert dict(first.values) == {
        "push": "5.88:8:90",
        "perturb": None,
        "seed": None,
        "adjust": True,
        "tilt": False,
    }
    assert first.pushes[0].impulse == 8.0 and first.pushes[0].direction == 90.0 and first.tilt is False
    assert [p.perturbation.seed for p in campaign.points[-3:]] == [1, 2, 3]
    assert all(p.perturbation.ft_noise == 5.0 for p in campaign.points[-3:])


def test_every_built_in_campaign_reads(tmp_path) -> None:
    sizes = {
        name: len(load_campaign(name).points)
        for name in ("push-map", "push-map-paper", "robustness", "push-sweep", "side-push", "push-timing")
    }
    assert sizes == {
        "push-map": 2 * 32 * 2,
        "push-map-paper": 2 * 32,
        "robustness": 24 + 13 * 3,
        "push-sweep": 6,
        "side-push": 4,
        "push-timing": 16 * 2,
    }


def test_the_papers_push_map_turns_the_step_timing_adjustment_off_in_its_runs(monkeypatch) -> None:
    """``quicken`` reaches the generator of a campaign's run (the robot's default: on)."""
    from shortcycle.campaign import run as run_module

    campaign = load_campaign("push-map-paper")
    assert all(p.quicken is False and p.adjust for p in campaign.points)
    assert load_campaign("push-map").points[0].quicken is None
    seen = []

    def fake_simulate(scenario, **kwargs):
        seen.append(kwargs["quicken"])
        raise RuntimeError("stop here")

    monkeypatch.setattr("shortcycle.walk_command.simulate", fake_simulate)
    for point in (campaign.points[0], load_campaign("push-map").points[0]):
        with pytest.raises(RuntimeError, match="stop here"):
            run_module.run_one(run_module.Task(campaign.robot, point, "push.impulse", 10.0))
    assert seen == [False, None]


def test_push_timing_pushes_come_while_the_right_foot_swings_on_short_steps(table) -> None:
    """The campaign's pushes come while the left foot supports and the right one is in the
    air, as the push map's do, on steps of SHORT_STEP (the phase the generator plans, read
    back)."""
    from shortcycle.generation.generator import PatternGenerator
    from shortcycle.planning import submit_due
    from shortcycle.scenario_library import SHORT_STEP
    from shortcycle.scenarios import load_scenario

    campaign = load_campaign("push-timing")
    scenario = load_scenario("stepping-short")
    steps = scenario.commands[0].command.footsteps  # type: ignore[union-attr]
    assert {s.duration for s in steps} == {SHORT_STEP}
    gen = PatternGenerator(table=table)
    pending = list(scenario.commands)
    phase: dict[float, str] = {}
    while gen.t < 6.6:
        submit_due(gen, pending)
        segment = gen.cycle()
        phase.update(zip(np.round(segment.t, 2).tolist(), segment.phase, strict=True))
    times = sorted({p.pushes[0].t for p in campaign.points})
    assert len(times) == 4
    for t in times:  # each push begins in the swing (the last, as the push map's, ends after it)
        assert phase[round(t, 2)] == "LS", t
        assert "RS" not in {phase[round(t + 0.01 * k, 2)] for k in range(10)}  # 0.1 s long


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('scenario = "in-place"\n[grid]\nwind = [1]', "grid.wind"),
        ('scenario = "in-place"\n[grid]\nadjust = ["yes"]', "grid.adjust[0]"),
        ('scenario = "in-place"\n[grid]\nadjust = []', "grid.adjust"),
        ('scenario = "in-place"\n[grid]\npush = ["3:x:0"]', "grid.push[0]"),
        ('scenario = "in-place"\n[grid]\nperturb = ["wind=3"]', "grid.perturb[0]"),  # the key: in the problem
        ('scenario = "in-place"\n[grid]\nperturb = ["seed=1"]\nseed = [2]', "grid.seed"),
        ('scenario = "in-place"\n[grid]\nptor = [0.0]', "grid.ptor[0]"),
        ('scenario = "in-place"\n[grid]\nadjust = [true, true]', "grid"),
        ("[grid]\nadjust = [true]", "scenario"),
        ('scenario = "nowhere"\n[grid]\nadjust = [true]', "scenario"),
        ('scenario = "in-place"\nrobot = "r2d2"\n[grid]\nadjust = [true]', "robot"),
        ('scenario = "in-place"\nspeed = 2\n[grid]\nadjust = [true]', "speed"),
        (
            B("adjust = [true]", "push.impulse"),
            "bisect.key",
        ),
        (
            B('push = ["1:0:0"]', "wind"),
            "bisect.key",
        ),
        (
            B('push = ["1:0:0"]', "push.impulse", low=8),
            "bisect.high",
        ),
        (
            B('push = ["1:0:0"]', "push.impulse", tolerance=0),
            "bisect.tolerance",
        ),
        (
            B('push = ["1:0:0"]', "perturb.friction"),  # low = 0: no friction is out of its range
            "bisect.low",
        ),
        (
            B('push = ["1:0:0"]', "push.impulse", high=2000),
            "bisect.high",
        ),
        ('scenario = "in-place"\nrealtime = 3\n[grid]\nadjust = [true]', "realtime"),
        # "" and a key left out read back the same from runs.csv: one point twice
        (
            'scenario = "in-place"\n[[grid]]\nperturb = ["", "friction=0.5"]\n'
            '[[grid]]\npush = ["", "5.9:8:0"]',
            "grid",
        ),
        ('scenario = "in-place"\n[grid]\nseed = [3000000000]', "grid.seed"),
        ('name = ""\nscenario = "in-place"\n[grid]\nadjust = [true]', "name"),  # out/ itself
        ('name = "../../x"\nscenario = "in-place"\n[grid]\nadjust = [true]', "name"),  # outside out/
        ("scenario = [", "c.toml"),
    ],
)
def test_a_malformed_campaign_is_refused_naming_the_field(tmp_path, text, field) -> None:
    path = write(tmp_path, text)
    with pytest.raises(CampaignError) as info:
        load_campaign(str(path))
    assert info.value.field.endswith(field) if field == "c.toml" else info.value.field == field


def closed_port() -> int:
    """A local TCP port nothing listens on (bound, then closed)."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_the_cli_refuses_a_bad_campaign_before_any_run(capsys, monkeypatch, tmp_path) -> None:
    import shortcycle.campaign.launch

    def reached(*args, **kwargs):
        raise AssertionError("a run started before the input was checked")

    monkeypatch.setattr(shortcycle.campaign.launch, "launch", reached)
    monkeypatch.chdir(tmp_path)
    bad = write(tmp_path, 'scenario = "in-place"\n[grid]\nadjust = ["yes"]')
    other = tmp_path / "other"
    other.mkdir()
    (other / RUNS).write_text("point,speed,fell\n")
    for argv, field in [
        (["campaign"], "campaign"),
        (["campaign", "no-such-campaign"], "campaign"),
        (["campaign", str(bad)], "grid.adjust[0]"),
        (["campaign", "side-push", "--workers", "0"], "--workers"),
        (["campaign", "side-push", "--ray", " "], "--ray"),
        (["campaign", "side-push", "--ray", "nohost"], "--ray"),
        (["campaign", "side-push", "--ray", f"127.0.0.1:{closed_port()}"], "--ray"),  # nothing listens
        (["campaign", "side-push", "--robot", "r2d2"], "robot"),
        (["campaign", "side-push", "--out", str(other)], "--out"),
        (["campaign", "--list", "side-push"], "--list"),
    ]:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"shortcycle: error: {field}: "), (argv, err)


def test_without_ray_installed_ray_is_refused_saying_how_to_install_it(capsys, monkeypatch, tmp_path) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray fails
    monkeypatch.chdir(tmp_path)
    assert main(["campaign", "side-push", "--ray", "local"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("shortcycle: error: --ray: Ray is not installed") and "shortcycle[cluster]" in err


# -- running, resuming -----------------------------------------------------------------------


def answers(campaign, states) -> dict[tuple, float]:
    return {tuple(s.point.values): point_result(campaign, s)["largest_survived"] for s in states}


def test_each_point_finds_its_own_limit_and_a_row_per_run(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path)))
    states = run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    for state in states:
        limit = threshold(Task(campaign.robot, state.point))
        found = point_result(campaign, state)["largest_survived"]
        assert limit - 0.5 <= found <= limit
    rows = rows_of(tmp_path / RUNS)
    assert len(rows) == sum(len(s.rows) for s in states) <= len(states) * campaign.bisect.most_runs()
    assert list(rows[0])[:4] == ["point", "push", "adjust", "push.impulse"]


def test_an_interrupted_campaign_resumes_without_running_a_finished_run_again(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path)))
    whole = tmp_path / "whole"
    whole.mkdir()
    expected = answers(campaign, run_campaign(campaign, whole, SerialExecutor(fake_run), progress=False))
    total = len(rows_of(whole / RUNS))

    calls: list[Task] = []

    def interrupted(task):
        if len(calls) == 17:
            raise KeyboardInterrupt
        calls.append(task)
        return fake_run(task)

    part = tmp_path / "part"
    part.mkdir()
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, part, SerialExecutor(interrupted), progress=False)
    assert len(rows_of(part / RUNS)) == 17  # every finished run was written before the interruption
    with (part / RUNS).open("a") as f:
        f.write("3,5.6:0:180,true,32.0,fal")  # and a line torn by a kill

    resumed: list[Task] = []

    def counting(task):
        resumed.append(task)
        return fake_run(task)

    states = run_campaign(campaign, part, SerialExecutor(counting), progress=False)
    assert len(resumed) == total - 17
    done_before = {(tuple(t.point.values), t.value) for t in calls}
    assert not done_before & {(tuple(t.point.values), t.value) for t in resumed}
    assert answers(campaign, states) == expected
    assert len(rows_of(part / RUNS)) == total
    # run again: nothing is left to do
    again: list[Task] = []
    run_campaign(campaign, part, SerialExecutor(lambda t: again.append(t) or fake_run(t)), progress=False)
    assert again == []


def test_a_campaign_killed_half_way_resumes(tmp_path) -> None:
    """SIGKILL to a pool campaign (the way a machine dies), then the same campaign again."""
    path = bisected(tmp_path, tolerance=4.0)
    out = tmp_path / "out"
    out.mkdir()
    script = (
        "import sys; sys.path.insert(0, sys.argv[3])\n"
        "from campaign_fakes import slow_fake_run\n"
        "from shortcycle.campaign.executors import PoolExecutor\n"
        "from shortcycle.campaign.runner import run_campaign\n"
        "from shortcycle.campaign.spec import load_campaign\n"
        "from pathlib import Path\n"
        "pool = PoolExecutor(slow_fake_run, 2)\n"
        "run_campaign(load_campaign(sys.argv[1]), Path(sys.argv[2]), pool, progress=False)\n"
    )
    child = subprocess.Popen(
        [sys.executable, "-c", script, str(path), str(out), str(TESTS)], start_new_session=True
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(rows_of(out / RUNS) if (out / RUNS).exists() else []) < 6:
        time.sleep(0.05)
    os.killpg(child.pid, signal.SIGKILL)  # the campaign and its workers
    child.wait()
    finished = rows_of(out / RUNS)
    assert 6 <= len(finished)
    campaign = load_campaign(str(path))
    resumed: list[Task] = []

    def counting(task):
        resumed.append(task)
        return fake_run(task)

    states = run_campaign(campaign, out, SerialExecutor(counting), progress=False)
    kept = {(r["push"], r["adjust"], float(r["push.impulse"])) for r in finished}
    again = {(dict(t.point.values)["push"], "true" if t.point.adjust else "false", t.value) for t in resumed}
    assert not kept & again  # no finished run ran again
    fresh = tmp_path / "fresh"
    fresh.mkdir()
    expected = answers(campaign, run_campaign(campaign, fresh, SerialExecutor(fake_run), progress=False))
    assert answers(campaign, states) == expected


def test_the_pool_gives_the_rows_of_this_process(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path, tolerance=2.0)))
    serial, pool = tmp_path / "serial", tmp_path / "pool"
    serial.mkdir(), pool.mkdir()
    run_campaign(campaign, serial, SerialExecutor(fake_run), progress=False)
    run_campaign(campaign, pool, PoolExecutor(fake_run, 2), progress=False)

    def keyed(path):
        return {
            (r["push"], r["adjust"], r["push.impulse"]): (r["fell"], r["distance_m"])
            for r in rows_of(path / RUNS)
        }

    assert keyed(serial) == keyed(pool)


# -- runs made otherwise, runs that fail ----------------------------------------------------


def test_a_folder_of_runs_made_otherwise_is_refused(tmp_path) -> None:
    grid = '[grid]\npush = ["5.9:8:0"]\n'
    out = tmp_path / "out"
    out.mkdir()

    def run(head: str) -> None:
        campaign = load_campaign(str(write(tmp_path, 'name = "c"\n' + head + grid)))
        run_campaign(campaign, out, SerialExecutor(fake_run), progress=False)

    run('scenario = "in-place"\n')
    rows = (out / RUNS).read_text()
    for head, what in [
        ('scenario = "stepping"\n', "top-level scenario"),  # the same grid cells
        ('scenario = "in-place"\nrobot = "talos"\n', "robot"),
        ('scenario = "in-place"\nrealtime = true\n', "realtime"),
    ]:
        with pytest.raises(OutputError) as info:
            run(head)
        assert info.value.field == "--out" and what in info.value.problem
        assert (out / RUNS).read_text() == rows  # nothing lost, nothing run
    run('scenario = "in-place"\n')  # as it was: resumed, nothing to run
    assert (out / RUNS).read_text() == rows


def test_a_folder_of_runs_made_with_the_urdf_before_an_edit_is_refused(tmp_path) -> None:
    """The robot file unchanged, the URDF it points to edited (a mass): another robot."""
    from shortcycle.robot.robot_file import JVRC1

    urdf = tmp_path / "my.urdf"
    urdf.write_text(Path(JVRC1.urdf_path).read_text())
    text = (Path(__file__).parents[1] / "src/shortcycle/robots/jvrc1.toml").read_text()
    start, end = text.index("[urdf]"), text.index("[meshes]")
    mine = (text[:start] + text[end:]).replace('name = "JVRC-1"', 'name = "JVRC-1"\nurdf = "my.urdf"')
    robot = write(tmp_path, mine, "r.toml")
    out = tmp_path / "out"
    out.mkdir()
    campaign = load_campaign(
        str(write(tmp_path, f'scenario = "in-place"\nrobot = "{robot}"\n[grid]\npush = ["5.9:8:0"]\n'))
    )
    run_campaign(campaign, out, SerialExecutor(fake_run), progress=False)
    rows = (out / RUNS).read_text()
    urdf.write_text(urdf.read_text().replace('<mass value="', '<mass value="1', 1))
    with pytest.raises(OutputError, match="another URDF"):
        run_campaign(campaign, out, SerialExecutor(fake_run), progress=False)
    assert (out / RUNS).read_text() == rows
    # a folder from before the URDF's digest was recorded resumes
    import json

    setup = json.loads((out / "campaign.json").read_text())
    del setup["urdf_digest"]
    (out / "campaign.json").write_text(json.dumps(setup))
    run_campaign(campaign, out, SerialExecutor(fake_run), progress=False)
    assert (out / RUNS).read_text() == rows


@pytest.mark.parametrize("workers", [1, 2])
def test_a_run_that_raises_stops_the_campaign_on_one_line_and_loses_no_other_run(tmp_path, workers) -> None:
    # two points: the one pushed towards -90 raises at once, the other takes 0.2 s; on the
    # pool both start together and the other one finishes after the failure
    text = 'scenario = "in-place"\n[grid]\npush = ["5.9:8:0", "5.9:8:-90"]\n'
    campaign = load_campaign(str(write(tmp_path, text)))
    executor = SerialExecutor(failing_fake_run) if workers == 1 else PoolExecutor(failing_fake_run, workers)
    with pytest.raises(CampaignRunError) as info:
        run_campaign(campaign, tmp_path, executor, progress=False)
    message = str(info.value)
    assert "\n" not in message and "ZeroDivisionError: a bug in the run" in message and "5.9:8:-90" in message
    assert [r["push"] for r in rows_of(tmp_path / RUNS)] == ["5.9:8:0"]
    resumed: list[Task] = []

    def counting(task):
        resumed.append(task)
        return fake_run(task)

    run_campaign(campaign, tmp_path, SerialExecutor(counting), progress=False)
    assert [t.point for t in resumed] == [campaign.points[1]]  # only the failed one again


def test_a_worker_process_that_dies_stops_the_campaign_on_one_line(tmp_path) -> None:
    text = 'scenario = "in-place"\n[grid]\npush = ["5.9:8:0", "5.9:8:-90"]\n'
    campaign = load_campaign(str(write(tmp_path, text)))
    with pytest.raises(CampaignRunError, match="BrokenProcessPool") as info:
        run_campaign(campaign, tmp_path, PoolExecutor(dying_fake_run, 2), progress=False)
    assert "\n" not in str(info.value)
    # which run died is not known (every run under way fails with the pool): not blamed on one
    assert "took the runs under way with it (which run it was is not known)" in str(info.value)
    assert [r["push"] for r in rows_of(tmp_path / RUNS)] == ["5.9:8:0"]  # finished before it died


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX record locks")
def test_a_second_campaign_into_the_folder_of_a_running_one_is_refused(tmp_path) -> None:
    """Two campaigns started into one folder both ran every point, each row written twice.
    Another process holding the folder (as a running campaign does) refuses this one; once
    that process is gone (killed: nothing of it is left to clean up), the folder is free."""
    import subprocess

    from shortcycle.campaign.runner import LOCK

    text = 'scenario = "in-place"\n[grid]\npush = ["5.9:8:0", "5.9:8:90"]\n'
    campaign = load_campaign(str(write(tmp_path, text)))
    holder = (
        "import fcntl, sys, time\n"
        "f = open(sys.argv[1], 'a')\n"
        "fcntl.lockf(f.fileno(), fcntl.LOCK_EX)\n"
        "print('held', flush=True)\n"
        "time.sleep(60)\n"
    )
    other = subprocess.Popen(
        [sys.executable, "-c", holder, str(tmp_path / LOCK)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert other.stdout is not None and other.stdout.readline().strip() == "held"
        with pytest.raises(OutputError, match="being written by another campaign"):
            run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
        assert not (tmp_path / RUNS).exists() or not rows_of(tmp_path / RUNS)
    finally:
        other.kill()
        other.wait()
    run_campaign(campaign, tmp_path, PoolExecutor(fake_run, 2), progress=False)
    assert len(rows_of(tmp_path / RUNS)) == 2  # once each
    run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)  # the pool's done: free


def test_a_run_that_stopped_without_falling_is_reported_as_stopped(tmp_path) -> None:
    def stopping(task):  # the generation could not go on: counted as fallen, with no fall time
        return {**fake_run(task), "fell": True, "fall_time_s": None, "stop_reason": "no plan"}

    text = 'scenario = "in-place"\n[grid]\npush = ["5.9:8:0"]\n'
    campaign = load_campaign(str(write(tmp_path, text)))
    states = run_campaign(campaign, tmp_path, SerialExecutor(stopping), progress=False)
    summarise(campaign, states, tmp_path, "this process", 1, 1.0)
    row = (tmp_path / "table.md").read_text().splitlines()[2]
    assert "| yes | stopped |" in row


def test_the_cli_exits_1_when_a_run_raised(capsys, monkeypatch, tmp_path) -> None:
    import shortcycle.walk_command

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug in the run")

    monkeypatch.setattr(shortcycle.walk_command, "simulate", broken)
    path = write(tmp_path, 'scenario = "in-place"\n[grid]\npush = ["5.9:8:0"]\n')
    assert main(["campaign", str(path), "--workers", "1", "--out", str(tmp_path / "o")]) == 1
    captured = capsys.readouterr().err
    said = [line for line in captured.splitlines() if line.startswith("shortcycle")]  # not the bars
    assert "Traceback" not in captured
    assert len(said) == 1 and "ZeroDivisionError: a bug in the run" in said[0]


def test_a_folder_whose_rows_lost_their_setup_or_are_not_text_is_refused(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path)))
    run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    (tmp_path / "campaign.json").unlink()
    with pytest.raises(OutputError, match=r"no campaign\.json"):
        run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    (tmp_path / "campaign.json").write_text('{"scenarios": [1]}')
    with pytest.raises(OutputError, match="cannot be read"):
        run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    (tmp_path / "campaign.json").unlink()
    (tmp_path / RUNS).write_bytes(b"\xff\xfe not text\n")
    with pytest.raises(OutputError, match="not text"):
        run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)


def test_a_scenario_file_whose_description_alone_changed_resumes(tmp_path) -> None:
    command = '[[command]]\nt = 0.0\ntype = "velocity"\nvx = 0.1\n'
    walk = write(tmp_path, 'name = "w"\ndescription = "one"\nduration = 8.0\n' + command, "w.toml")
    text = 'scenario = "w.toml"\n[grid]\npush = ["5.9:8:0"]\n'
    out = tmp_path / "out"
    out.mkdir()
    run_campaign(load_campaign(str(write(tmp_path, text))), out, SerialExecutor(fake_run), progress=False)
    walk.write_text('name = "w"\ndescription = "two"\nduration = 8.0\n' + command)
    run_campaign(load_campaign(str(write(tmp_path, text))), out, SerialExecutor(fake_run), progress=False)
    walk.write_text('name = "w"\ndescription = "two"\nduration = 9.0\n' + command)  # other runs
    with pytest.raises(OutputError, match="as it was before"):
        run_campaign(load_campaign(str(write(tmp_path, text))), out, SerialExecutor(fake_run), progress=False)


def test_a_runs_csv_with_garbage_numbers_or_no_header_line_is_refused(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path)))
    run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    lines = (tmp_path / RUNS).read_text().splitlines()
    header = lines[0].split(",")
    row = lines[1].split(",")
    row[header.index("distance_m")] = "zz"
    (tmp_path / RUNS).write_text("\n".join([lines[0], ",".join(row), *lines[2:]]) + "\n")
    with pytest.raises(OutputError, match=r"line 2: distance_m must be a number, got 'zz'"):
        run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    (tmp_path / RUNS).write_bytes(b"\x01\x02\x03")  # not even a header line: not overwritten
    with pytest.raises(OutputError, match="no header line"):
        run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    assert (tmp_path / RUNS).read_bytes() == b"\x01\x02\x03"


class Interrupted(PoolExecutor):
    """A pool whose campaign is interrupted (Ctrl-C) while its first runs are under way."""

    def wait(self):
        time.sleep(0.1)  # the workers started, the runs (0.3 s) not done
        raise KeyboardInterrupt


def running(pid: int) -> bool:
    """Whether the process ``pid`` runs (not gone, not a zombie), from /proc: a worker reaped
    by the pool's own thread may still look alive to its Process object."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads /proc")
def test_an_interrupted_pool_leaves_no_worker_running(tmp_path) -> None:
    import multiprocessing

    campaign = load_campaign(str(bisected(tmp_path)))
    others = set(multiprocessing.active_children())  # children of other tests, not the pool's
    with pytest.raises(KeyboardInterrupt):
        run_campaign(campaign, tmp_path, Interrupted(slow_fake_run, 2), progress=False)
    workers = set(multiprocessing.active_children()) - others
    assert not any(running(w.pid) for w in workers if w.pid)  # the runs under way were not waited for
    assert all(child.is_alive() for child in others)  # and nothing but the pool's was stopped


class OtherVersion(SerialExecutor):
    """An executor whose worker runs another shortcycle (a Ray node installed apart)."""

    def wait(self):
        tag, result = super().wait()
        return tag, {**result, VERSION: "0.0.0"}


def test_a_worker_of_another_version_stops_the_campaign(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path)))
    with pytest.raises(CampaignRunError, match=r"runs shortcycle 0\.0\.0"):
        run_campaign(campaign, tmp_path, OtherVersion(fake_run), progress=False)
    assert rows_of(tmp_path / RUNS) == []


def test_a_bisection_value_that_is_not_a_number_is_refused_naming_out(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path)))
    run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    lines = (tmp_path / RUNS).read_text().splitlines()
    lines[1] = lines[1].replace(",64.0,", ",lots,")
    (tmp_path / RUNS).write_text("\n".join(lines) + "\n")
    with pytest.raises(OutputError, match=r"push\.impulse must be a number"):
        run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)


def test_a_refused_out_keeps_the_other_campaigns_files(capsys, monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(tmp_path)
    other = tmp_path / "other"
    other.mkdir()
    (other / RUNS).write_text("point,speed,fell\n")
    (other / "map.png").write_bytes(b"a map")
    assert main(["campaign", "side-push", "--out", str(other)]) == 2
    assert "another campaign" in capsys.readouterr().err
    assert (other / "map.png").read_bytes() == b"a map"


# -- the report ------------------------------------------------------------------------------


def test_the_survival_map_puts_each_answer_at_its_direction_and_time(tmp_path) -> None:
    campaign = load_campaign(str(bisected(tmp_path)))
    states = run_campaign(campaign, tmp_path, SerialExecutor(fake_run), progress=False)
    results = [point_result(campaign, s) for s in states]
    maps = survival_maps(campaign, results)
    assert set(maps) == {(("adjust", True),), (("adjust", False),)}
    for (panel,), m in maps.items():
        assert m["directions"] == [-90.0, 0.0, 90.0, 180.0] and m["times"] == [5.6, 5.9]
        for i, d in enumerate(m["directions"]):
            limit = 10.0 + (d % 360.0) / 20.0 + (5.0 if panel[1] else 0.0)  # campaign_fakes.threshold
            assert np.all(m["largest"][i] <= limit) and np.all(m["largest"][i] >= limit - 0.5)
    summary = summarise(campaign, states, tmp_path, "this process", 1, 1.0)
    ratios = {r["direction_deg"]: r["ratio_of_means"] for r in summary["adjustment_ratio"]}
    for d, ratio in ratios.items():
        bare = 10.0 + (d % 360.0) / 20.0
        assert ratio == pytest.approx((bare + 5.0) / bare, abs=0.06)
    assert (tmp_path / "map.png").stat().st_size > 10_000
    assert (tmp_path / "table.md").read_text().count("\n") == 2 + len(states)


def test_pushes_that_differ_beyond_their_time_and_direction_are_other_maps(tmp_path) -> None:
    """A longer push and one followed by another, at the same time and direction as a
    third, were drawn into one cell of one map (the last one's answer shown)."""

    def by_shape(task) -> dict:  # each survives up to its own impulse
        pushes = task.point.pushes
        limit = 20.0 if len(pushes) > 1 else 10.0 if pushes[0].duration > 0.1 else 5.0
        impulse = task.point.with_value(task.key, task.value).pushes[0].impulse
        return {**fake_run(task), "fell": impulse > limit, "fall_time_s": 6.5 if impulse > limit else None}

    text = (
        'scenario = "in-place"\n[grid]\npush = ["5.9:0:90", "5.9:0:90:0.3", "5.9:0:90;6.6:1:0"]\n'
        '[bisect]\nkey = "push.impulse"\nlow = 0.0\nhigh = 40.0\ntolerance = 0.5\n'
    )
    campaign = load_campaign(str(write(tmp_path, text)))
    states = run_campaign(campaign, tmp_path, SerialExecutor(by_shape), progress=False)
    maps = survival_maps(campaign, [point_result(campaign, s) for s in states])
    assert len(maps) == 3
    largest = sorted(float(m["largest"][0, 0]) for m in maps.values())
    assert largest == pytest.approx([5.0, 10.0, 20.0], abs=0.5)


def test_the_table_marks_a_top_survived_and_a_point_where_every_value_fell(tmp_path) -> None:
    """``table.md`` printed 40 where the map printed ≥40, and 0 for a point where every value
    tried fell (``low`` is taken as survived, not simulated), as for a real answer."""

    def strong_or_weak(task) -> dict:  # towards 0 degrees survives everything, towards 90 nothing
        impulse = task.point.with_value(task.key, task.value).pushes[0].impulse
        falls = task.point.pushes[0].direction == 90.0 or impulse > 1e9
        return {**fake_run(task), "fell": falls, "fall_time_s": 6.5 if falls else None}

    text = (
        'scenario = "in-place"\n[grid]\npush = ["5.9:0:0", "5.9:0:90"]\n'
        '[bisect]\nkey = "push.impulse"\nlow = 0.0\nhigh = 40.0\ntolerance = 0.5\n'
    )
    campaign = load_campaign(str(write(tmp_path, text)))
    states = run_campaign(campaign, tmp_path, SerialExecutor(strong_or_weak), progress=False)
    summarise(campaign, states, tmp_path, "this process", 1, 1.0)
    rows = (tmp_path / "table.md").read_text().splitlines()[2:]
    assert "| ≥40 |" in rows[0] and "| 0 (all fell) |" in rows[1]


def test_the_push_phase_counts_from_the_lift_off() -> None:
    t = np.round(np.arange(0.0, 8.0, 0.01), 2)
    # double support until 1.6 s, then steps of 0.8 s: 0.7 s single support, 0.1 s double
    k = np.round(t * 100).astype(int) - 160  # hundredths of a second since 1.6 s
    phase = ["DS" if j < 0 or j % 80 >= 70 else ("RS", "LS")[(j // 80) % 2] for j in k]
    assert push_phase(t, phase, 5.88) == pytest.approx((5.88 - 5.6) / 0.8, abs=1e-9)
    assert push_phase(t, phase, 6.35) == pytest.approx((6.35 - 5.6) / 0.8, abs=1e-9)  # in the double support
    assert push_phase(t, phase, 1.0) is None  # before the first lift-off
    # the steps after the push shortened to 0.5 s (the step timing adjustment): the phase is
    # the one of the steps before it, whatever the run made of them
    quick = list(phase)
    for i, ti in enumerate(t):
        if ti >= 3.2:
            j = round((ti - 3.2) * 100)
            quick[i] = "DS" if j % 50 >= 40 else ("RS", "LS")[(j // 50) % 2]
    assert push_phase(t, quick, 2.6) == pytest.approx((2.6 - 2.4) / 0.8, abs=1e-9)


# -- the real thing --------------------------------------------------------------------------


@pytest.mark.slow
def test_side_push_on_the_pool_and_on_ray_gives_the_same_runs(tmp_path) -> None:
    pytest.importorskip("ray")
    campaign = load_campaign("side-push")
    pool, ray = tmp_path / "pool", tmp_path / "ray"
    pool.mkdir(), ray.mkdir()
    launch(campaign, pool, workers=2, progress=False)
    launch(campaign, ray, ray="local", workers=2, progress=False)
    a, b = rows_of(pool / RUNS), rows_of(ray / RUNS)
    assert len(a) == len(b) == 4
    key = lambda r: (r["push"], r["adjust"])  # noqa: E731
    same = {key(r): {k: v for k, v in r.items() if k not in ("point", "wall_s")} for r in a}
    assert same == {key(r): {k: v for k, v in r.items() if k not in ("point", "wall_s")} for r in b}
    # each run as walked alone, by the walk's own code path: the same fall and distance
    from shortcycle.simulation.pushes import parse_push, push_profile
    from shortcycle.walk_command import simulate

    point = campaign.points[1]  # 8 N s to the left, no adjustment
    result, _, _ = simulate(point.scenario, push=push_profile((parse_push("5.88:8:90"),)), adjust=False)
    row = same[("5.88:8:90", "false")]
    assert row["fell"] == ("true" if result.fell else "false")
    assert math.isclose(float(row["distance_m"]), result.log.figures.summary()["distance_walked_m"])


def test_a_grid_with_seeds_runs_each_point_once_and_keeps_its_seed_column(tmp_path) -> None:
    path = write(
        tmp_path,
        'scenario = "in-place"\n[[grid]]\npush = ["5.9:8:0"]\n[[grid]]\npush = ["5.9:30:90"]\n'
        'perturb = ["ft_noise=5"]\nseed = [1, 2]\n',
    )
    campaign = load_campaign(str(path))
    calls: list[Task] = []
    run_campaign(campaign, tmp_path, SerialExecutor(lambda t: calls.append(t) or fake_run(t)), progress=False)
    rows = rows_of(tmp_path / RUNS)
    assert len(calls) == len(rows) == 3
    assert [r["seed"] for r in rows] == ["", "1", "2"] and list(rows[0]).count("seed") == 1
    assert [r["fell"] for r in rows] == ["false", "true", "true"]  # 8 N s forward, 30 N s sideways
