"""Careless input: every bad flag, file, folder or environment is refused before any
long computation with one line on stderr naming it (exit 2); a fall exits 1; nothing
prints a traceback."""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import shortcycle
from helpers import write_stand
from shortcycle.cli import EXIT_BROKEN_PIPE, build_parser, main
from shortcycle.cli_experiment import experiment_out
from shortcycle.exceptions import CommandError, GenerationError, InputError, ShortcycleError
from shortcycle.footsteps.commands import FootstepCommand, VelocityCommand, validate_command
from shortcycle.footsteps.footstep import Footstep, Pose2D, Side
from shortcycle.parameters import GaitParameters, LandingParameters, Parameters, PreviewParameters
from shortcycle.preview.table import CACHE_ENV, load_gain_table, table_key

SRC = Path(shortcycle.__file__).parent


def refused(capsys, argv: list[str], field: str, status: int = 2) -> str:
    """Run the command; assert its exit status and one stderr line naming ``field``."""
    assert main(argv) == status
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(f"shortcycle: error: {field}: "), lines[0]
    return lines[0]


@pytest.fixture
def no_runs(monkeypatch, tmp_path):
    """Every long computation fails the test if reached; the working folder is ``tmp_path``."""
    import shortcycle.bench
    import shortcycle.campaign.launch
    import shortcycle.drive
    import shortcycle.experiments.push
    import shortcycle.experiments.stepping
    import shortcycle.experiments.sudden_change
    import shortcycle.planning
    import shortcycle.preview.table
    import shortcycle.walk_command

    def reached(*args, **kwargs):
        raise AssertionError("a computation started before the input was checked")

    for module, name in [
        (shortcycle.walk_command, "simulate"),
        (shortcycle.planning, "run_plan"),
        (shortcycle.experiments.push, "run_push"),
        (shortcycle.experiments.push, "run_sweep"),
        (shortcycle.experiments.stepping, "run_stepping"),
        (shortcycle.experiments.sudden_change, "write_sudden_change"),
        (shortcycle.bench, "run_bench"),
        (shortcycle.preview.table, "load_gain_table"),
        (shortcycle.drive, "run_drive"),
        (shortcycle.campaign.launch, "launch"),
    ]:
        monkeypatch.setattr(module, name, reached)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def _subprocess(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=120
    )


# -- 1, 3: numeric flags ------------------------------------------------------------------


@pytest.mark.parametrize("value", ["nan", "inf", "-inf", "-0.5", "0", "0.004", "0.015", "1.61", "2"])
def test_gains_preview_must_be_whole_samples_within_the_table(capsys, no_runs, value) -> None:
    line = refused(capsys, ["gains", "--zh", "0.8", f"--preview={value}"], "--preview")
    if value == "0.004":
        assert "from one sample (0.01 s) to 1.6 s" in line and "got 0.004 s" in line


@pytest.mark.parametrize("value", ["nan", "inf", "-1", "0", "1.5"])
def test_gains_zh_must_be_finite_and_in_the_table(capsys, no_runs, value) -> None:
    refused(capsys, ["gains", f"--zh={value}"], "--zh")


@pytest.mark.parametrize("value", ["0", "-3", "1000000"])
def test_bench_cycles_in_range(capsys, no_runs, value) -> None:
    refused(capsys, ["bench", f"--cycles={value}"], "--cycles")


@pytest.mark.parametrize("value", ["inf", "nan", "-inf", "-1", "1e9"])
def test_push_impulse_must_be_finite_and_in_range(capsys, no_runs, value) -> None:
    refused(capsys, ["experiment", "push", f"--impulse={value}"], "--impulse")


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["walk", "--worker", "thread"], "--worker"),  # without --realtime
        (["walk", "--view", "--realtime"], "--realtime"),
        (["experiment", "sudden-change", "--realtime"], "--realtime"),
        (["experiment", "stepping", "--worker", "process"], "--worker"),
        (["drive", "--keys", "no-such-keys.toml"], "--keys"),
        (["drive", "--keys", "KEYS", "--duration", "0"], "--duration"),
        (["drive", "--keys", "KEYS", "--duration", "nan"], "--duration"),
        (["walk", "--perturb", "wind=3"], "--perturb wind"),
        (["walk", "--push", "3:20"], "--push"),
        (["walk", "--push", "3:20:90", "--push", "x:1:0"], "--push"),
        (["walk", "--perturb", "friction"], "--perturb"),
        (["experiment", "stepping", "--perturb", "friction=-1"], "--perturb friction"),
        (["experiment", "push-sweep", "--perturb", "seed=0.5"], "--perturb seed"),
        (["experiment", "sudden-change", "--perturb", "friction=0.5"], "--perturb"),
    ],
)
def test_real_time_and_drive_flags_are_checked_first(capsys, no_runs, argv, field) -> None:
    keys = no_runs / "keys.toml"
    keys.write_text('[[press]]\nt = 0.5\nkey = "w"\n')
    refused(capsys, [str(keys) if a == "KEYS" else a for a in argv], field)


def test_drive_without_keys_needs_a_display(capsys, no_runs, monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    line = refused(capsys, ["drive"], "DISPLAY")
    assert "--keys FILE drives headless" in line


@pytest.mark.parametrize("value", ["nan", "inf", "0", "-0.01", "5"])
def test_ptor_must_be_a_finite_positive_tolerance(capsys, no_runs, value) -> None:
    for name in ("push", "push-sweep"):
        refused(capsys, ["experiment", name, f"--ptor={value}"], "--ptor")


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["experiment", "stepping", "--impulse", "5"], "--impulse"),
        (["experiment", "sudden-change", "--ptor", "0.03"], "--ptor"),
        (["experiment", "push-sweep", "--no-adjust"], "--no-adjust"),
        (["experiment", "stepping", "--video"], "--video"),
        (["experiment", "sudden-change", "--no-tilt"], "--no-tilt"),
        (["experiment", "push", "--no-adjust", "--no-tilt"], "--no-tilt"),  # the adjustment's
        (["walk", "--view", "--out", "x"], "--out"),
        (["walk", "--view", "--no-video"], "--no-video"),
        (["plan", "--list", "--out", "x"], "--out"),
        (["plan", "--list", "forward"], "scenario"),
    ],
)
def test_flags_that_would_be_ignored_are_refused(capsys, no_runs, argv, field) -> None:
    refused(capsys, argv, field)
    assert not (no_runs / "x").exists()


# -- 2: the output folder ---------------------------------------------------------------------


def _bad_folders(tmp_path: Path) -> dict[str, Path]:
    afile = tmp_path / "a-file"
    afile.write_text("x")
    return {"file": afile, "below-a-file": afile / "sub", "proc": Path("/proc/shortcycle-test/out")}


@pytest.mark.parametrize("kind", ["file", "below-a-file", "proc"])
@pytest.mark.parametrize(
    "command",
    [
        ["walk", "--no-video"],
        ["plan", "forward"],
        ["experiment", "push"],
        ["experiment", "push-sweep"],
        ["experiment", "stepping"],
        ["experiment", "sudden-change"],
    ],
)
def test_unusable_out_is_refused_before_the_run(capsys, no_runs, kind, command) -> None:
    out = _bad_folders(no_runs)[kind]
    line = refused(capsys, [*command, "--out", str(out)], "--out")
    assert str(out) in line or "a-file" in line


def test_read_only_out_is_refused(capsys, no_runs, monkeypatch) -> None:
    import tempfile

    def read_only(*args, **kwargs):
        raise OSError(30, "Read-only file system")

    monkeypatch.setattr(tempfile, "mkstemp", read_only)
    line = refused(capsys, ["walk", "--no-video", "--out", str(no_runs / "ro")], "--out")
    assert "Read-only file system" in line


def test_a_folder_where_an_output_goes_is_refused(capsys, no_runs) -> None:
    (no_runs / "o" / "summary.json").mkdir(parents=True)
    refused(capsys, ["plan", "--out", str(no_runs / "o")], "--out")


def _fake_walk(monkeypatch, fell: bool, video: str | None) -> None:
    import shortcycle.walk_command

    summary = {
        "fell": fell,
        "fall_time_s": 3.0 if fell else None,
        "zmp_tracking_m": {"rms_x": 0.001, "rms_y": 0.001},
        "distance_walked_m": 1.0,
        "displacement_m": 0.8,
        "real_time_factor": 3.0,
        "deadline_misses": 0,
        "video": video,
    }
    monkeypatch.setattr(
        shortcycle.walk_command,
        "simulate",
        lambda scenario, **kwargs: (None, None, None),
    )
    monkeypatch.setattr(shortcycle.walk_command, "write_walk", lambda *args, **kwargs: summary)


def test_stale_video_is_removed_when_this_run_writes_none(capsys, monkeypatch, tmp_path) -> None:
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "walk"
    _fake_walk(monkeypatch, fell=False, video="walk.mp4")
    assert main(["walk", "--out", str(out)]) == 0  # an earlier run with video (its manifest)
    capsys.readouterr()
    for name in ("walk.mp4", "sim.csv", "notes.txt"):
        (out / name).write_text("old")
    _fake_walk(monkeypatch, fell=False, video=None)
    assert main(["walk", "--no-video", "--out", str(out)]) == 0
    assert not (out / "walk.mp4").exists()
    assert (out / "notes.txt").exists()  # not ours (sim.csv is this run's: the fake writes none)
    (out / "walk.mp4").write_text("old")
    _fake_walk(monkeypatch, fell=False, video="not written: no renderer")
    assert main(["walk", "--out", str(out)]) == 0
    assert not (out / "walk.mp4").exists()
    assert "walk.mp4" not in capsys.readouterr().out


def test_a_file_is_finished_whole_or_not_at_all(tmp_path) -> None:
    from shortcycle.output import finished

    path = tmp_path / "zmp.png"
    with finished(path) as part:
        part.write_text("whole")
    assert path.read_text() == "whole"
    for stop in (KeyboardInterrupt, OSError):
        with pytest.raises(stop), finished(path) as part:
            part.write_text("half")
            raise stop
        assert path.read_text() == "whole"  # the last whole one stays
    assert sorted(p.name for p in tmp_path.iterdir()) == ["zmp.png"]  # no part left


def test_a_ctrl_c_after_the_simulation_keeps_the_summary_and_no_half_figure(
    capsys, tmp_path, monkeypatch
) -> None:
    """Interrupted while the figures were drawn, a finished walk lost its ``summary.json`` (written
    last) and left a figure of 124 bytes."""
    import shortcycle.plotting
    from shortcycle.output import finished

    monkeypatch.chdir(tmp_path)
    stand = write_stand(tmp_path / "stand.toml", 0.2, "stand")
    out = tmp_path / "out"
    drawn: list[Path] = []
    whole = shortcycle.plotting.save_figure

    def interrupted(fig, path: Path) -> None:
        drawn.append(path)
        if len(drawn) < 2:
            return whole(fig, path)
        with finished(path) as part:  # the second figure, half written
            part.write_bytes(b"\x89PNG half")
            raise KeyboardInterrupt

    monkeypatch.setattr(shortcycle.plotting, "save_figure", interrupted)
    assert main(["walk", str(stand), "--no-video", "--out", str(out)]) == 130
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] is False and summary["scenario"]["name"] == "stand"
    assert drawn[0].stat().st_size > 1000 and not drawn[1].exists()
    assert not [p.name for p in out.iterdir() if ".part" in p.name]


def test_stale_push_video_is_removed_without_video(capsys, monkeypatch, tmp_path) -> None:
    import shortcycle.experiments.push

    out = tmp_path / "push"
    summary = {"fell": False, "fall_time_s": None, "adjustments": 2, "video": None}
    monkeypatch.setattr(shortcycle.experiments.push, "run_push", lambda out, **kwargs: summary)
    assert main(["experiment", "push", "--video", "--out", str(out)]) == 0
    (out / "push.mp4").write_text("old")  # that run's video
    assert main(["experiment", "push", "--out", str(out)]) == 0
    assert not (out / "push.mp4").exists()


def test_a_folder_shortcycle_never_wrote_in_keeps_files_sharing_an_outputs_name(
    capsys, monkeypatch, tmp_path
) -> None:
    """Without the folder's manifest nothing says a file is an earlier run's: a walk without
    video leaves a video and a real-time plot of the user's."""
    out = tmp_path / "mine"
    out.mkdir()
    for name in ("walk.mp4", "realtime.png"):
        (out / name).write_text("mine")
    _fake_walk(monkeypatch, fell=False, video=None)
    assert main(["walk", "--no-video", "--out", str(out)]) == 0
    assert (out / "walk.mp4").read_text() == (out / "realtime.png").read_text() == "mine"


def test_another_commands_outputs_are_removed_and_a_campaigns_runs_refused(
    capsys, monkeypatch, tmp_path
) -> None:
    """A walk into a folder of plan outputs removes the plan's figure (the folder's
    manifest lists it); a plan into a walk's folder removes the walk's files; a user's file
    that shares a name with some command's output (``walk.mp4``, ``table.md``) is left alone; nothing
    removes a campaign's runs: the folder is refused before anything changes in it."""
    from shortcycle.cli_checks import EXIT_USAGE
    from shortcycle.output import MANIFEST

    out = tmp_path / "out"
    stand = tmp_path / "stand.toml"
    write_stand(stand, 0.1, "stand")
    assert main(["plan", str(stand), "--cart-table", "--out", str(out)]) == 0
    assert (out / "pattern.png").exists()
    for name in ("walk.mp4", "notes.txt", "table.md"):
        (out / name).write_text("old")
    _fake_walk(monkeypatch, fell=False, video=None)
    assert main(["walk", "--no-video", "--out", str(out)]) == 0
    assert not (out / "pattern.png").exists()
    assert all((out / n).exists() for n in ("walk.mp4", "notes.txt", "table.md"))  # not from a run here
    assert "sim.csv" in (out / MANIFEST).read_text().split()
    for name in ("sim.csv", "zmp.png"):
        (out / name).write_text("the walk's")
    assert main(["plan", str(stand), "--cart-table", "--out", str(out)]) == 0
    assert not any((out / n).exists() for n in ("sim.csv", "zmp.png"))
    assert (out / "pattern.csv").exists() and (out / "table.md").exists()
    (out / "runs.csv").write_text("push,fell\n")
    (out / "sim.csv").write_text("old")
    assert main(["walk", "--no-video", "--out", str(out)]) == EXIT_USAGE
    assert "holds a campaign's runs (runs.csv)" in capsys.readouterr().err
    assert (out / "runs.csv").exists() and (out / "sim.csv").exists()  # nothing changed


# -- 4: messages that state the true constraint ---------------------------------------------------


def _step(duration: float, double_support: float) -> FootstepCommand:
    return FootstepCommand((Footstep(Side.LEFT, Pose2D(0.0, 0.095), duration, double_support),))


def test_single_support_of_exactly_the_minimum_is_accepted() -> None:
    validate_command(_step(0.25, 0.05), {})


def test_too_long_double_support_states_the_single_support_minimum() -> None:
    with pytest.raises(CommandError) as info:
        validate_command(_step(0.25, 0.06), {})
    assert info.value.field == "footsteps[0].double_support"
    assert "at least 0.2 s" in info.value.problem and "at most 0.05 s" in info.value.problem
    assert "got 0.06 s" in info.value.problem


def test_a_step_of_the_minimum_single_support_alone_states_why() -> None:
    with pytest.raises(CommandError) as info:
        validate_command(_step(0.2, 0.05), {})
    assert info.value.field == "footsteps[0].duration"
    assert "longer than 0.2 s" in info.value.problem


def test_velocity_step_duration_is_checked_with_the_gait_double_support() -> None:
    with pytest.raises(CommandError) as info:
        validate_command(VelocityCommand(0.1, step_duration=0.25), {}, GaitParameters())
    assert info.value.field == "step_duration"
    validate_command(VelocityCommand(0.1, step_duration=0.25, double_support=0.05), {}, GaitParameters())


# -- 5: a damaged gain cache ---------------------------------------------------------------------


def test_truncated_cache_is_rebuilt_by_the_next_command(capsys, monkeypatch, tmp_path, table) -> None:
    session_cache = Path(os.environ[CACHE_ENV])
    name = f"preview-gains-{table_key(PreviewParameters())}.npz"
    damaged = tmp_path / name
    data = (session_cache / name).read_bytes()
    damaged.write_bytes(data[: len(data) // 3])
    monkeypatch.setenv(CACHE_ENV, str(tmp_path))
    assert main(["gains", "--zh", "0.8", "--json"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["zh"] == 0.8
    assert captured.err.strip().splitlines() == [
        f"shortcycle: the cached gain table {damaged} is unreadable or damaged; rebuilding it"
    ]
    np.testing.assert_array_equal(load_gain_table(directory=tmp_path, progress=False).Gp, table.Gp)


# -- 6: a closed pipe -------------------------------------------------------------------------------


def test_closed_stdout_exits_141_quietly(table, tmp_path) -> None:
    code = "import sys; from shortcycle.cli import main; sys.exit(main(sys.argv[1:]))"
    process = subprocess.Popen(
        [sys.executable, "-c", code, "gains", "--zh", "0.8"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )
    assert process.stdout is not None and process.stderr is not None
    process.stdout.close()  # the reader is gone before anything is written, as `| head` after its lines
    status = process.wait(timeout=120)
    err = process.stderr.read()
    process.stderr.close()
    assert status == EXIT_BROKEN_PIPE
    assert err == ""


# -- 7: MUJOCO_GL ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("value", "argv"),
    [("bogus", ["walk", "--no-video"]), ("EGL2", ["experiment", "stepping"]), ("vulkan", ["walk", "--view"])],
)
def test_bad_mujoco_gl_is_refused_before_mujoco_is_imported(tmp_path, value, argv) -> None:
    """In a fresh interpreter (MUJOCO_GL is read when mujoco is imported); each bad value and
    each command that simulates once (every value against every check: below, in process)."""
    code = (
        "import sys; from shortcycle.cli import main; status = main(sys.argv[1:]); "
        "print('mujoco imported' if 'mujoco' in sys.modules else 'mujoco not imported'); sys.exit(status)"
    )
    env = {**os.environ, "MUJOCO_GL": value}
    done = _subprocess([code, *argv], env, tmp_path)
    assert done.returncode == 2, done.stderr
    assert done.stdout.strip() == "mujoco not imported"
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("shortcycle: error: MUJOCO_GL: "), done.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value", ["egl", "osmesa", "glfw", "", " EGL "])
def test_values_mujoco_accepts_pass(value) -> None:
    from shortcycle.simulation.environment import check_mujoco_gl

    check_mujoco_gl({"MUJOCO_GL": value})
    check_mujoco_gl({})


@pytest.mark.parametrize("value", ["bogus", "EGL2", "vulkan"])
def test_values_mujoco_refuses_are_named(value) -> None:
    from shortcycle.exceptions import InputError
    from shortcycle.simulation.environment import check_mujoco_gl

    with pytest.raises(InputError, match=f"MUJOCO_GL.*{value!r}"):
        check_mujoco_gl({"MUJOCO_GL": value})


def test_bad_mujoco_gl_in_process(capsys, no_runs, monkeypatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "bogus")
    refused(capsys, ["walk", "--no-video"], "MUJOCO_GL")
    refused(capsys, ["experiment", "push"], "MUJOCO_GL")


# -- 8: the display for --view ---------------------------------------------------------------------


def _free_display() -> int:
    """A display number with no X server (no socket file, no TCP listener)."""
    for number in range(87, 200):
        if Path(f"/tmp/.X11-unix/X{number}").exists():
            continue
        with socket.socket(socket.AF_UNIX) as local, socket.socket() as tcp:
            if local.connect_ex(f"\0/tmp/.X11-unix/X{number}") and tcp.connect_ex(
                ("127.0.0.1", 6000 + number)
            ):
                return number
    pytest.skip("no free X display number")


needs_linux = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="DISPLAY is probed on Linux")


@needs_linux
@pytest.mark.parametrize("form", [":{n}", ":{n}.0", "unix:{n}", "localhost:{n}.0", "127.0.0.1:{n}"])
def test_view_without_an_x_server_is_refused_before_simulating(capsys, no_runs, monkeypatch, form) -> None:
    display = form.format(n=_free_display())
    monkeypatch.setenv("DISPLAY", display)
    line = refused(capsys, ["walk", "--view"], "DISPLAY")
    assert display in line
    assert not (no_runs / "MUJOCO_LOG.TXT").exists()


def test_view_simulates_the_pushes_and_the_world_it_is_given(monkeypatch, tmp_path) -> None:
    """``walk --view`` replays the run ``walk`` would make: its ``--push`` and ``--perturb``
    were dropped without a word."""
    import shortcycle.cli
    import shortcycle.walk_command

    asked: dict = {}

    def simulate(scenario, **kwargs):
        asked.update(kwargs)
        raise KeyboardInterrupt  # stop before the viewer

    monkeypatch.setattr(shortcycle.cli, "check_mujoco_environment", lambda **kwargs: None)
    monkeypatch.setattr(shortcycle.walk_command, "simulate", simulate)
    monkeypatch.chdir(tmp_path)
    argv = ["walk", "--view", "--push", "2:10:90", "--perturb", "friction=0.5,seed=2"]
    assert main(argv) == 130
    assert asked["perturbation"].friction == 0.5 and asked["perturbation"].seed == 2
    assert asked["push"](2.05) == pytest.approx([0.0, 100.0, 0.0])  # 10 N s over 0.1 s, along +y


@needs_linux
@pytest.mark.parametrize("display", ["", "nonsense", ":x"])
def test_view_with_no_or_a_malformed_display_is_refused(capsys, no_runs, monkeypatch, display) -> None:
    monkeypatch.setenv("DISPLAY", display)
    refused(capsys, ["walk", "--view"], "DISPLAY")


@needs_linux
@pytest.mark.skipif(shutil.which("xdpyinfo") is None, reason="needs xdpyinfo")
def test_an_x_server_that_refuses_is_refused() -> None:
    """Something answers on the display's socket but refuses the X connection: xdpyinfo says so."""
    from shortcycle.simulation.environment import display_problem

    number = _free_display()
    refusal = b"\x00\x07\x0b\x00\x00\x00\x02\x00" + b"go away\x00"  # X11 setup reply "Failed"
    with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as listener:
        listener.bind(f"\0/tmp/.X11-unix/X{number}")  # abstract: no file is created
        listener.listen(4)
        listener.settimeout(0.1)
        stop = threading.Event()

        def refuse() -> None:
            while not stop.is_set():
                try:
                    connection, _ = listener.accept()
                except OSError:
                    continue
                with connection:
                    try:
                        connection.recv(1024)
                        connection.sendall(refusal)
                    except OSError:
                        pass  # the socket probe hangs up without a word

        thread = threading.Thread(target=refuse, daemon=True)
        thread.start()
        try:
            problem = display_problem(f":{number}")
        finally:
            stop.set()
            thread.join()
    assert problem is not None and "refused" in problem and f":{number}" in problem


@needs_linux
def test_view_through_the_console_script_leaves_no_mujoco_log(tmp_path) -> None:
    env = {**os.environ, "DISPLAY": f":{_free_display()}", "MUJOCO_GL": "egl"}
    code = "import sys; from shortcycle.cli import main; sys.exit(main(sys.argv[1:]))"
    done = _subprocess([code, "walk", "--view"], env, tmp_path)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1 and "DISPLAY" in done.stderr
    assert list(tmp_path.iterdir()) == []


def test_mujoco_warnings_do_not_write_a_log_file(monkeypatch, tmp_path) -> None:
    import mujoco

    from shortcycle.simulation.environment import keep_log_off_disk

    monkeypatch.chdir(tmp_path)
    keep_log_off_disk()
    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    data.qvel[:] = np.inf
    mujoco.mj_step(model, data)
    assert data.warning[mujoco.mjtWarning.mjWARN_BADQVEL].number == 1
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


# -- 9: exit status of a fall -------------------------------------------------------------------------


def test_a_fall_exits_1_in_every_command(capsys, monkeypatch, tmp_path) -> None:
    import shortcycle.experiments.push
    import shortcycle.experiments.stepping

    monkeypatch.chdir(tmp_path)
    fell = {
        "fell": True,
        "fall_time_s": 7.3,
        "adjustments": 0,
        "video": None,
        "zmp_tracking_m": {"rms_x": 0.01, "rms_y": 0.01},
    }
    monkeypatch.setattr(shortcycle.experiments.push, "run_push", lambda out, **kwargs: fell)
    monkeypatch.setattr(shortcycle.experiments.stepping, "run_stepping", lambda out, robot, **kwargs: fell)
    _fake_walk(monkeypatch, fell=True, video=None)
    assert main(["experiment", "push"]) == 1
    assert main(["experiment", "stepping"]) == 1
    assert main(["walk", "--no-video"]) == 1
    assert "FELL" in capsys.readouterr().out


def test_a_sweep_exits_0_although_pushes_fell(capsys, monkeypatch, tmp_path) -> None:
    import shortcycle.experiments.push

    def sweep(out, **kwargs):
        (out / "sweep.md").write_text("| direction |\n")
        return {"largest_survived": {}}

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(shortcycle.experiments.push, "run_sweep", sweep)
    assert main(["experiment", "push-sweep"]) == 0


@pytest.mark.parametrize(
    ("error", "status", "line"),
    [
        (OSError(28, "No space left on device"), 3, "shortcycle: error: [Errno 28] No space left on device"),
        (GenerationError("the pattern is not finite"), 3, "shortcycle: error: the pattern is not finite"),
        (KeyboardInterrupt(), 130, "shortcycle: interrupted"),
    ],
)
def test_a_run_that_fails_otherwise_says_so_in_one_line(capsys, monkeypatch, tmp_path, error, status, line):
    import shortcycle.experiments.sudden_change

    def fail(out, adjust, robot):
        raise error

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(shortcycle.experiments.sudden_change, "write_sudden_change", fail)
    assert main(["experiment", "sudden-change"]) == status
    captured = capsys.readouterr()
    assert captured.err.strip().splitlines() == [line]


def test_argparse_errors_exit_2(capsys) -> None:
    assert main(["walk", "--no-such-flag"]) == 2
    assert main(["experiment", "dance"]) == 2
    assert main(["gains", "--zh", "high"]) == 2
    assert "Traceback" not in capsys.readouterr().err


# -- 10, 11: default folders and the version ------------------------------------------------------------


def test_every_experiment_has_its_own_default_out() -> None:
    parser = build_parser()
    for name in ("sudden-change", "stepping", "push", "push-sweep"):
        assert experiment_out(parser.parse_args(["experiment", name])) == Path("out") / name
    assert experiment_out(parser.parse_args(["experiment", "push", "--out", "here"])) == Path("here")


def test_version(capsys) -> None:
    assert main(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"shortcycle {shortcycle.__version__}"


# -- 12: commands a scenario would lose ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("commands", "field"),
    [
        ('[[command]]\nt = 9.0\ntype = "stop"\n', "command[1].t"),
        ('[[command]]\nt = 0.0\ntype = "stop"\n', "command[1].t"),
    ],
)
def test_scenario_commands_that_would_be_lost_are_refused(capsys, no_runs, commands, field) -> None:
    path = no_runs / "lossy.toml"
    path.write_text('duration = 8.0\n[[command]]\nt = 0.0\ntype = "velocity"\nvx = 0.1\n' + commands)
    refused(capsys, ["plan", str(path)], field)
    refused(capsys, ["walk", str(path), "--no-video"], field)
    assert not (no_runs / "out").exists()


# -- 13: parameters ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Parameters(gait=GaitParameters(cycle=0.025)), "gait.cycle"),
        (lambda: Parameters(gait=GaitParameters(cycle=0.01)), "gait.cycle"),  # one sample
        (lambda: Parameters(gait=GaitParameters(com_height=1.5)), "gait.com_height"),
        (lambda: GaitParameters(step_height=float("nan")), "gait.step_height"),
        (lambda: GaitParameters(swing_xy_end=0.05), "gait.swing_xy_end"),
        (lambda: GaitParameters(double_support_duration=0.9), "gait.double_support_duration"),
        (lambda: PreviewParameters(dt=float("inf")), "preview.dt"),
        (lambda: PreviewParameters(preview_main=1.605), "preview.preview_main"),
        (lambda: PreviewParameters(zh_min=0.5, zh_max=0.6005), "preview.zh_max"),
        (lambda: LandingParameters(radius=-0.25), "landing.radius"),
        (lambda: LandingParameters(zmp_tolerance=float("nan")), "landing.zmp_tolerance"),
        (lambda: LandingParameters(min_distance=-0.1), "landing.min_distance"),
        (lambda: LandingParameters(max_velocity=(1.5, float("inf"), 3.0)), "landing.max_velocity[1]"),
        (lambda: LandingParameters(max_acceleration=(15.0, -5.0, 30.0)), "landing.max_acceleration[1]"),
        (lambda: LandingParameters(retreat_step=(0.0025, 0.0025)), "landing.retreat_step"),
        (lambda: LandingParameters(band="wide"), "landing.band"),
        (lambda: LandingParameters(adjust="no"), "landing.adjust"),
    ],
)
def test_parameters_are_validated_when_constructed(build, field) -> None:
    with pytest.raises(InputError) as info:
        build()
    assert info.value.field == field


def test_cycle_message_names_dt() -> None:
    with pytest.raises(InputError, match=r"^gait\.cycle: must be a whole number of samples of preview\.dt"):
        Parameters(gait=GaitParameters(cycle=0.025))
    Parameters(gait=GaitParameters(cycle=0.04))
    LandingParameters(max_yaw_in=0.0, min_distance_per_yaw=0.0)


# -- 14: every error is a ShortcycleError ---------------------------------------------------------------

MINE = [
    "cli.py",
    "parameters.py",
    "scenarios.py",
    "output.py",
    "exceptions.py",
    "footsteps/commands.py",
    "footsteps/velocity_planner.py",
    "robot/description.py",
    *[f"preview/{p.name}" for p in (SRC / "preview").glob("*.py")],
    *[f"simulation/{p.name}" for p in (SRC / "simulation").glob("*.py")],
]


@pytest.mark.parametrize("name", MINE)
def test_no_builtin_exception_is_raised_and_broad_catches_are_justified(name) -> None:
    source = (SRC / name).read_text()
    assert not re.search(r"raise (ValueError|RuntimeError|KeyError|TypeError|AssertionError)\b", source)
    for line in source.splitlines():
        if re.search(r"except (Exception|BaseException)\b|except:", line):
            assert "#" in line, line


def test_library_errors_are_shortcycle_errors(table) -> None:
    from shortcycle.preview.controller import PreviewController

    with pytest.raises(ShortcycleError):
        table.lookup(0.8, 0)
    with pytest.raises(ShortcycleError):
        PreviewController(table, 72, 160).run(0.8, np.zeros((3, 2)), np.zeros(2), np.zeros((10, 2)))
    with pytest.raises(ValueError):  # also the built-in class it stands for
        table.lookup(0.8, 0)


def test_the_output_probe_leaves_nothing_but_the_manifest(tmp_path) -> None:
    from shortcycle.output import MANIFEST, prepare_output

    prepare_output(tmp_path / "o", ["a.csv"])
    assert [p.name for p in (tmp_path / "o").iterdir()] == [MANIFEST]
    assert (tmp_path / "o" / MANIFEST).read_text() == "a.csv\n"


# -- found by a newcomer's trial ------------------------------------------------------------


@pytest.mark.parametrize(
    "argv",
    [
        ["walk", "forward", "--no-video"],
        ["plan", "forward"],
        ["experiment", "stepping"],
        ["campaign", "side-push"],
        ["drive", "--keys", "KEYS"],
    ],
)
@pytest.mark.parametrize("value", ["", " "])
def test_an_empty_out_is_refused_not_taken_for_the_default(capsys, no_runs, argv, value) -> None:
    keys = no_runs / "keys.toml"
    keys.write_text('[[press]]\nt = 0.5\nkey = "w"\n')
    refused(capsys, [str(keys) if a == "KEYS" else a for a in argv] + ["--out", value], "--out")
    assert not (no_runs / "out").exists()


@pytest.mark.parametrize("duration", ["0.001", "0.019"])
def test_a_scenario_shorter_than_one_cycle_is_refused(capsys, no_runs, duration) -> None:
    path = no_runs / "tiny.toml"
    path.write_text(f'duration = {duration}\n[[command]]\nt = 0.0\ntype = "stop"\n')
    line = refused(capsys, ["plan", str(path)], "scenario.duration")
    assert "one cycle (0.02 s)" in line


def test_a_push_after_the_scenario_ends_is_refused(capsys, no_runs) -> None:
    line = refused(capsys, ["walk", "forward", "--no-video", "--push", "100:10:90"], "--push")
    assert "after the scenario forward ends (12.4 s)" in line
    path = no_runs / "late.toml"
    path.write_text('scenario = "in-place"\n[grid]\npush = ["500:8:90"]\n')
    line = refused(capsys, ["campaign", str(path)], "grid.push")
    assert "after the scenario in-place ends" in line


def test_perturb_given_twice_adds_up_and_a_key_twice_or_an_empty_one_is_refused(capsys, no_runs) -> None:
    from shortcycle.cli import perturbation_of

    args = build_parser().parse_args(
        ["walk", "--perturb", "friction=0.4", "--perturb", "mass_scale=1.1,seed=3"]
    )
    perturbation = perturbation_of(args)
    assert (perturbation.friction, perturbation.mass_scale, perturbation.seed) == (0.4, 1.1, 3)
    refused(capsys, ["walk", "--perturb", "friction=0.4", "--perturb", "friction=0.5"], "--perturb friction")
    refused(capsys, ["walk", "--perturb", ""], "--perturb")
    refused(capsys, ["walk", "--perturb", "friction=0.4", "--perturb", " "], "--perturb")


@pytest.mark.parametrize("direction", ["1e300", "361", "-400"])
def test_a_push_direction_beyond_a_turn_is_refused(capsys, no_runs, direction) -> None:
    line = refused(capsys, ["walk", "--push", f"5:10:{direction}"], "--push")
    assert "direction" in line


def test_a_perturbation_the_bisection_sets_is_refused_in_the_grid(capsys, no_runs) -> None:
    """The grid's friction was overwritten by the bisection's in every run, without a word."""
    body = (
        'scenario = "in-place"\n[grid]\nperturb = ["seed=2", "friction=0.3,seed=1"]\n'
        '[bisect]\nkey = "perturb.friction"\nlow = 0.1\nhigh = 0.2\ntolerance = 0.1\n'
    )
    (no_runs / "c.toml").write_text(body)
    line = refused(capsys, ["campaign", "c.toml"], "grid.perturb")
    assert "friction" in line
    (no_runs / "c.toml").write_text(body.replace('"friction=0.3,seed=1"', '"mass_scale=1.1"'))
    from shortcycle.campaign.spec import load_campaign

    assert len(load_campaign(str(no_runs / "c.toml")).points) == 2  # another key is taken
    for value in ("1", "0", '"yes"'):
        (no_runs / "c.toml").write_text(
            f'scenario = "in-place"\nrealtime = {value}\n[grid]\nadjust = [true]\n'
        )
        refused(capsys, ["campaign", "c.toml"], "realtime")


def test_a_campaign_without_a_grid_or_a_bisection_is_refused(capsys, no_runs) -> None:
    for i, body in enumerate(['scenario = "in-place"\n', 'scenario = "in-place"\n[grid]\n']):
        path = no_runs / f"empty{i}.toml"
        path.write_text(body)
        refused(capsys, ["campaign", str(path)], "grid")


@pytest.mark.parametrize(
    ("old", "new", "field", "problem"),
    [
        ('match = "*"', 'match = "*NOSUCHJOINT*"', "robot.servo", "no entry matches the joint"),
        ("pelvis_height = 0.82", "pelvis_height = 2.0", "robot", "outside the gain table"),
    ],
)
def test_a_robot_a_worker_would_refuse_is_refused_before_the_pool(
    capsys, no_runs, old, new, field, problem
) -> None:
    """A joint no servo pattern matches, or a robot standing beyond its gain table, was found
    by the pool's first run (for the servos, an error that could not come back from the
    worker: a traceback, BrokenProcessPool)."""
    text = (SRC / "robots" / "jvrc1.toml").read_text()
    path = no_runs / "robot.toml"
    path.write_text(text.replace(old, new))
    assert path.read_text() != text
    line = refused(capsys, ["campaign", "side-push", "--robot", str(path)], field)
    assert problem in line


@pytest.mark.parametrize(
    "command",
    [
        ["walk", "--no-video"],
        ["plan"],
        ["experiment", "stepping"],
        ["experiment", "push"],
        ["experiment", "sudden-change"],
        ["drive", "--keys", "keys.toml"],
    ],
)
@pytest.mark.parametrize(
    ("robot_name", "field", "problem"),
    [("tall.toml", "--robot", "outside the gain table"), ("nosuch", "robot", "neither a built-in robot")],
)
def test_a_robot_that_cannot_run_is_refused_before_the_out_folder_changes(
    capsys, no_runs, command, robot_name, field, problem
) -> None:
    """A robot file standing with its CoM beyond the gain table was found by the generator of
    the run, after the output folder was prepared, and so was a robot that does not exist in the
    experiments: the last run's files there, which this run does not write, were gone. Now both
    are refused, naming the field, and the folder is as it was."""
    from shortcycle.output import MANIFEST, prepare_output

    text = (SRC / "robots" / "jvrc1.toml").read_text()
    robot = no_runs / "tall.toml"
    robot.write_text(text.replace("pelvis_height = 0.82", "pelvis_height = 2.0"))
    (no_runs / "keys.toml").write_text('[[press]]\nt = 0.5\nkey = "w"\n')
    out = no_runs / "out"
    earlier = ("walk.mp4", "zmp.png", "sim.csv", "pattern.csv", "summary.json")
    prepare_output(out, earlier)  # as the last run there left it: its manifest lists them
    for name in earlier:
        (out / name).write_text("the last run's")
    line = refused(capsys, [*command, "--robot", robot_name, "--out", str(out)], field)
    assert problem in line
    assert all((out / name).read_text() == "the last run's" for name in earlier)
    assert (out / MANIFEST).read_text().split() == list(earlier)


HUGE = "1" + "0" * 400  # a TOML integer beyond any float


@pytest.mark.parametrize(
    ("name", "text", "command", "field"),
    [
        ("s.toml", f'duration = 2.0\n[[command]]\nt = 0.0\ntype = "velocity"\nvx = {HUGE}\n',
         ["plan", "s.toml"], "command[0].vx"),
        ("c.toml", f'scenario = "in-place"\n[grid]\nptor = [{HUGE}]\n',
         ["campaign", "c.toml"], "grid.ptor[0]"),
        ("k.toml", f'[[press]]\nt = {HUGE}\nkey = "w"\n', ["drive", "--keys", "k.toml"], "keys.press[0].t"),
        ("r.toml", None, ["robot", "check", "r.toml"], "robot.pelvis_height"),
    ],
)  # fmt: skip
def test_an_integer_too_large_for_a_float_is_refused_with_its_key(
    capsys, no_runs, name, text, command, field
) -> None:
    """TOML integers have any number of digits: float() of such a one raised OverflowError,
    a traceback, in every file the tool reads."""
    if text is None:  # the built-in robot file with one number too large
        text = (SRC / "robots" / "jvrc1.toml").read_text()
        text = text.replace("pelvis_height = 0.82", f"pelvis_height = {HUGE}")
    (no_runs / name).write_text(text)
    line = refused(capsys, command, field)
    assert "too large" in line

    if name == "s.toml":  # beyond the 4300 digits Python reads: the file named
        (no_runs / name).write_text(text.replace(HUGE, "1" + "0" * 5000))
        line = refused(capsys, command, "scenario s.toml")
        assert "more than 4300 digits" in line


def test_numpy_numbers_are_numbers_and_a_pose_that_is_not_one_is_named() -> None:
    """``np.float32(0.1)`` and ``np.int64(0)`` were refused as "must be a number"; a footstep
    whose pose was a tuple raised AttributeError."""
    import numpy as np

    from shortcycle.footsteps.commands import check_finite

    assert check_finite("vx", np.float32(0.25)) == pytest.approx(0.25)
    assert check_finite("vx", np.int64(2)) == 2.0
    for bad in (True, np.bool_(False), "0.1", None):
        with pytest.raises(CommandError, match="must be a number"):
            check_finite("vx", bad)
    validate_command(VelocityCommand(vx=np.float64(0.2), vy=np.float32(0.0)), {})
    step = Footstep(Side.LEFT, (0.1, 0.1, 0.0), 0.8, 0.1)  # type: ignore[arg-type]
    with pytest.raises(CommandError, match=re.escape("footsteps[0].pose: must be a Pose2D")):
        validate_command(FootstepCommand((step,)), {})


def test_a_command_of_an_integer_too_large_for_a_float_is_a_command_error() -> None:
    for huge in (int(HUGE), 10**5000):  # beyond 4300 digits str() refuses: not asked
        with pytest.raises(CommandError, match="too large"):
            validate_command(VelocityCommand(vx=huge), {})


def test_input_errors_cross_a_process_boundary() -> None:
    """A worker process sends its error back pickled."""
    import pickle

    for error in (InputError("robot.servo", "no entry"), CommandError("command.vx", "must be finite")):
        again = pickle.loads(pickle.dumps(error))
        assert type(again) is type(error) and (again.field, again.problem, str(again)) == (
            error.field,
            error.problem,
            str(error),
        )


def test_a_runs_file_whose_outcome_is_not_true_or_false_is_refused(capsys, no_runs) -> None:
    from shortcycle.campaign.runner import RUNS, header, setup_of, write_setup
    from shortcycle.campaign.spec import load_campaign

    out = no_runs / "c"
    out.mkdir()
    write_setup(out, setup_of(load_campaign("side-push")))  # the runs were made so
    columns = header(load_campaign("side-push"))
    row = {c: "" for c in columns} | {"fell": "maybe"}
    (out / RUNS).write_text(",".join(columns) + "\n" + ",".join(row[c] for c in columns) + "\n")
    line = refused(capsys, ["campaign", "side-push", "--out", str(out)], "--out")
    assert "fell must be true or false, got 'maybe'" in line


def test_a_drive_shorter_than_its_key_script_is_refused(capsys, no_runs) -> None:
    keys = no_runs / "keys.toml"
    keys.write_text('[[press]]\nt = 0.5\nkey = "w"\n')
    line = refused(capsys, ["drive", "--keys", str(keys), "--duration", "0.1"], "--duration")
    assert "press at 0.5 s" in line


def test_a_single_number_field_is_shown_as_a_number(tmp_path) -> None:
    from shortcycle.robot.robot_file import load_robot

    path = tmp_path / "hips.toml"
    text = (SRC / "robots" / "jvrc1.toml").read_text()
    path.write_text(re_sub_hip_width(text))
    with pytest.raises(InputError, match=r"robot.hip_width: must be positive, got 0.0$"):
        load_robot(str(path))


def re_sub_hip_width(text: str) -> str:
    """The robot file with its hip width zero."""
    changed = re.sub(r"^hip_width = [0-9.]+", "hip_width = 0.0", text, flags=re.M)
    assert changed != text
    return changed


def test_a_negative_push_time_after_a_space_gets_its_own_message(capsys, no_runs) -> None:
    """``--push -1:10:90`` would look like a flag to argparse (its usage text instead of one line)."""
    line = refused(capsys, ["walk", "--push", "-1:10:90"], "--push")
    assert "time must not be negative, got -1 s" in line


def test_a_footstep_list_is_taken_as_a_tuple_and_cannot_change_afterwards() -> None:
    steps = [Footstep(Side.LEFT, Pose2D(0.2, 0.095), 0.8, 0.1)]
    command = FootstepCommand(steps)  # type: ignore[arg-type]
    steps.append(Footstep(Side.RIGHT, Pose2D(0.4, -0.095), 0.8, 0.1))
    assert command.footsteps == (Footstep(Side.LEFT, Pose2D(0.2, 0.095), 0.8, 0.1),)
    validate_command(command, {})


# -- found by a newcomer's trial ----------------------------------------------------------


@pytest.mark.parametrize(("value", "field"), [("glfw", "DISPLAY"), ("glx", "DISPLAY"), ("off", "MUJOCO_GL")])
def test_a_video_that_mujoco_gl_cannot_draw_is_refused_before_simulating(
    capsys, no_runs, monkeypatch, value, field
) -> None:
    monkeypatch.setenv("MUJOCO_GL", value)
    monkeypatch.delenv("DISPLAY", raising=False)
    line = refused(capsys, ["walk", "forward"], field)
    assert "egl or osmesa" in line
    refused(capsys, ["experiment", "push", "--video"], field)


def test_an_empty_mujoco_gl_is_taken_as_unset(capsys, no_runs, monkeypatch) -> None:
    monkeypatch.setenv("MUJOCO_GL", "")
    monkeypatch.delenv("DISPLAY", raising=False)
    with pytest.raises(AssertionError, match="a computation started"):  # checked, then the run
        main(["walk", "forward"])
    assert os.environ["MUJOCO_GL"] == "egl"


def test_without_the_video_a_display_renderer_is_no_matter(monkeypatch) -> None:
    from shortcycle.simulation.environment import check_video_renderer

    check_video_renderer({"MUJOCO_GL": "egl"})
    check_video_renderer({"MUJOCO_GL": "osmesa"})
    with pytest.raises(InputError) as info:
        check_video_renderer({"MUJOCO_GL": "glfw"})
    assert info.value.field == "DISPLAY"


def test_a_key_script_beyond_the_longest_drive_is_refused(capsys, no_runs) -> None:
    (no_runs / "k.toml").write_text('[[press]]\nt = 1e9\nkey = "w"\n')
    refused(capsys, ["drive", "--keys", "k.toml"], "keys.press[0].t")
    (no_runs / "k.toml").write_text('[[press]]\nt = 1\nkey = "w"\nhold = 1e6\n')
    refused(capsys, ["drive", "--keys", "k.toml"], "keys.press[0].hold")
    (no_runs / "k.toml").write_text('[[press]]\nt = 86000\nkey = "w"\nhold = 399\n')
    refused(capsys, ["drive", "--keys", "k.toml"], "--keys")  # with the 2 s after the last key


def test_a_push_that_lasts_beyond_the_scenario_is_refused(capsys, no_runs) -> None:
    line = refused(capsys, ["walk", "forward", "--no-video", "--push", "12.3:10:90:1"], "--push")
    assert "only part of its impulse" in line


def test_a_pool_of_more_workers_than_cores_is_refused(capsys, no_runs) -> None:
    more = str((os.cpu_count() or 1) + 1)
    line = refused(capsys, ["campaign", "side-push", "--workers", more], "--workers")
    assert "cores" in line


def test_the_sweeps_ptor_is_the_flags_not_a_grid_field(capsys, no_runs) -> None:
    refused(capsys, ["experiment", "push-sweep", "--ptor", "1.5"], "--ptor")


def test_a_broken_symbolic_link_as_out_is_named_so(capsys, no_runs) -> None:
    (no_runs / "gone").symlink_to(no_runs / "nowhere")
    line = refused(capsys, ["walk", "forward", "--no-video", "--out", "gone"], "--out")
    assert "symbolic link to nothing" in line


def test_a_robot_file_without_legs_says_they_are_missing(capsys, no_runs) -> None:
    text = (SRC / "robots" / "jvrc1.toml").read_text()
    start = text.index("[legs]")
    end = text.index("[ankle_frames]")
    (no_runs / "r.toml").write_text(text[:start] + text[end:])
    line = refused(capsys, ["robot", "check", "r.toml"], "robot.legs")
    assert "is missing" in line


def test_an_unknown_robot_in_a_campaign_is_named_as_written(capsys, no_runs) -> None:
    (no_runs / "cp").mkdir()
    text = 'scenario = "in-place"\nrobot = "nosuch"\n[grid]\nadjust = [true]\n'
    (no_runs / "cp" / "c.toml").write_text(text)
    line = refused(capsys, ["campaign", "cp/c.toml"], "robot")
    assert "'nosuch'" in line


def test_an_interrupted_walk_writes_its_files_up_to_the_interruption(capsys, monkeypatch, tmp_path) -> None:
    from shortcycle.simulation.mujoco_backend import MujocoBackend

    for name in ("sim.csv", "summary.json", "zmp.png"):
        (tmp_path / name).write_text("an earlier run's\n")
    step, periods = MujocoBackend.step, [0]

    def interrupted(self, command, push_force=None):
        periods[0] += 1
        if periods[0] > 1500:  # Ctrl-C 1.5 s in
            raise KeyboardInterrupt
        return step(self, command, push_force)

    monkeypatch.setattr(MujocoBackend, "step", interrupted)
    assert main(["walk", "forward", "--no-video", "--out", str(tmp_path)]) == 130
    assert "up to the interruption" in capsys.readouterr().err
    rows = (tmp_path / "sim.csv").read_text().splitlines()
    assert rows[0].startswith("t,") and len(rows) == 1 + 1500  # every period played
    assert len((tmp_path / "pattern.csv").read_text().splitlines()) > 100  # 10 ms samples
    assert not list(tmp_path.glob(".*.spool"))
    assert not (tmp_path / "summary.json").exists() and not (tmp_path / "zmp.png").exists()  # not this run's
    from shortcycle.output import MANIFEST

    assert sorted((tmp_path / MANIFEST).read_text().split()) == ["pattern.csv", "sim.csv"]  # what it wrote


@pytest.mark.parametrize(
    ("n", "noun", "text"),
    [
        (0, "deadline miss", "0 deadline misses"),
        (1, "deadline miss", "1 deadline miss"),
        (3, "adjustment", "3 adjustments"),
    ],
)
def test_counts_are_said_in_the_singular_for_one(n, noun, text) -> None:
    from shortcycle.output import counted

    assert counted(n, noun) == text


def test_every_mujoco_gl_the_video_check_lets_through_is_tried_for_the_video(monkeypatch) -> None:
    import mujoco

    from shortcycle.simulation.environment import MUJOCO_GL_OFF, accepted_mujoco_gl
    from shortcycle.simulation.video import renderer_available

    class Drawn:  # stands for a renderer that works (the machine's may not)
        def __init__(self, *args) -> None:
            pass

        def close(self) -> None:
            pass

    monkeypatch.setattr(mujoco, "Renderer", Drawn)
    for value in accepted_mujoco_gl():
        monkeypatch.setenv("MUJOCO_GL", value)
        works, why = renderer_available()
        assert works == (value not in MUJOCO_GL_OFF), (value, why)


# -- from a newcomer's trial: the smaller gaps ---------------------------------------------------------


def test_campaign_list_takes_no_other_flag(capsys) -> None:
    refused(capsys, ["campaign", "--list", "--workers", "2"], "--workers")


def test_an_empty_push_in_a_campaign_list_is_refused(capsys, tmp_path) -> None:
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\nscenario = "in-place"\n[grid]\npush = ["3.0:8:90;"]\n')
    message = refused(capsys, ["campaign", str(path), "--out", str(tmp_path / "out")], "grid.push[0]")
    assert "empty push" in message
    assert not (tmp_path / "out").exists()  # refused before the folder was made


def test_a_key_script_without_presses_is_refused_unless_a_duration_is_given(capsys, tmp_path) -> None:
    """Without presses nothing says how long the drive lasts (with ``--duration`` it is a
    drive standing still, which is accepted)."""
    from shortcycle.drive import load_key_script

    path = tmp_path / "keys.toml"
    path.write_text("# nothing\n")
    refused(capsys, ["drive", "--keys", str(path), "--out", str(tmp_path / "out")], f"--keys {path}")
    assert load_key_script(path) == ()


def test_commands_out_of_time_order_name_the_first_one_before_its_predecessor(capsys, tmp_path) -> None:
    path = tmp_path / "s.toml"
    path.write_text(
        'name = "s"\nduration = 4.0\n'
        '[[command]]\nt = 2.0\ntype = "velocity"\nvx = 0.1\n'
        '[[command]]\nt = 1.0\ntype = "stop"\n'
    )
    message = refused(capsys, ["plan", str(path), "--out", str(tmp_path / "out")], "command[1].t")
    assert "before command[0] at 2 s" in message


def test_a_missing_robot_number_is_said_to_be_missing(capsys, tmp_path) -> None:
    source = (SRC / "robots" / "jvrc1.toml").read_text()
    lines = [line for line in source.splitlines() if not line.startswith("hip_width")]
    assert len(lines) < len(source.splitlines())
    path = tmp_path / "r.toml"
    path.write_text("\n".join(lines) + "\n")
    message = refused(capsys, ["robot", "check", str(path)], "robot.hip_width")
    assert message.endswith("is missing (a number)")


def test_the_seed_bound_prints_as_a_whole_number(capsys) -> None:
    message = refused(capsys, ["walk", "--perturb", "seed=3e9", "--no-video"], "--perturb seed")
    assert "[0, 2147483647]" in message and "3000000000" in message
    refused(capsys, ["walk", "--perturb", "seed=2147483648", "--no-video"], "--perturb seed")  # 2^31


@pytest.mark.parametrize(
    ("flag", "value", "field", "shown"),
    [
        ("--perturb", "friction=5.00000000001", "--perturb friction", "got 5.00000000001"),
        ("--perturb", "seed=1000000000.5", "--perturb seed", "got 1000000000.5"),
        ("--push", "3:1000.0001:0", "--push", "got 1000.0001"),
        ("--push", "3:8:0:10.0000001", "--push", "got 10.0000001"),
    ],
)
def test_a_value_just_past_its_bound_is_shown_in_full(capsys, flag, value, field, shown) -> None:
    """Not "must be in [0.05, 5], got 5"."""
    assert refused(capsys, ["walk", flag, value, "--no-video"], field).endswith(shown)


def test_push_sweep_refuses_another_setups_folder_before_changing_it(capsys, tmp_path) -> None:
    out = tmp_path / "campaign"
    out.mkdir()
    (out / "runs.csv").write_text("push,fell\n")
    (out / "campaign.json").write_text('{"version": "0"}')
    for name in ("table.md", "map.png"):
        (out / name).write_text("the campaign's")
    refused(capsys, ["experiment", "push-sweep", "--out", str(out)], "--out")
    assert sorted(p.name for p in out.iterdir()) == ["campaign.json", "map.png", "runs.csv", "table.md"]


def test_plan_prints_the_events_of_the_plan_only(caplog, tmp_path) -> None:
    """The uncorrected twin that ``plan`` runs for its comparison prints none of its events
    (a "limited" line came twice)."""
    import logging

    path = tmp_path / "s.toml"
    path.write_text(
        'name = "s"\nduration = 4.0\n'
        '[[command]]\nt = 0.0\ntype = "footsteps"\n'
        'steps = [{ side = "left", x = 0.2, y = 0.095, duration = 0.8, double_support = 0.1 }]\n'
        '[[command]]\nt = 2.0\ntype = "velocity"\nvx = 0.3\nstep_duration = 0.3\ndouble_support = 0.05\n'
    )
    with caplog.at_level(logging.INFO, logger="shortcycle"):
        assert main(["plan", str(path), "--out", str(tmp_path / "out")]) == 0
    printed = [r.getMessage() for r in caplog.records if r.name.startswith("shortcycle")]
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    events = summary["events"]
    assert events  # the quick steps are clamped or held back: there is something to print
    assert len([m for m in printed if ": clamped: " in m or ": limited: " in m]) == len(
        [e for e in events if e["kind"] in ("clamped", "limited")]
    )


def test_names_too_long_for_the_file_system_are_refused_naming_the_option(capsys, tmp_path) -> None:
    long = "a" * 300  # beyond the 255 bytes of a file name
    refused(capsys, ["plan", "--cart-table", "--out", str(tmp_path / long / "x")], "--out")
    refused(capsys, ["plan", f"{long}.toml", "--out", str(tmp_path / "p")], "scenario")
    refused(capsys, ["campaign", "side-push", "--workers", "1", "--out", str(tmp_path / long)], "--out")


def test_a_campaign_folder_where_its_runs_would_go_is_a_folder_is_refused(capsys, tmp_path) -> None:
    (tmp_path / "c" / "runs.csv").mkdir(parents=True)
    line = refused(capsys, ["campaign", "side-push", "--workers", "1", "--out", str(tmp_path / "c")], "--out")
    assert "runs.csv is a folder" in line


def test_a_folder_given_as_a_scenario_is_refused_naming_the_scenario(capsys, tmp_path) -> None:
    (tmp_path / "adir").mkdir()
    line = refused(
        capsys, ["plan", str(tmp_path / "adir"), "--out", str(tmp_path / "p")], f"scenario {tmp_path}/adir"
    )
    assert line.endswith("is a folder, not a TOML file")


def test_a_toml_file_with_a_byte_order_mark_is_read(tmp_path) -> None:
    from shortcycle.scenarios import load_scenario

    path = tmp_path / "bom.toml"
    path.write_text(
        '\ufeffname = "bom"\nduration = 1.0\n[[command]]\nt = 0.0\ntype = "stop"\n', encoding="utf-8"
    )
    assert load_scenario(str(path)).name == "bom"


def test_an_unknown_flag_is_told_with_its_command_on_one_line(capsys) -> None:
    assert main(["plan", "--no-video"]) == 2
    err = capsys.readouterr().err
    assert err == (
        "shortcycle plan: error: unrecognized arguments: --no-video (see shortcycle plan --help)\n"
    )


@pytest.mark.parametrize(
    ("argv", "told"),
    [
        (
            ["bench", "--cycles", "abc"],
            "shortcycle bench: error: argument --cycles: invalid int value: 'abc'",
        ),
        (["walk", "--cycles", "5"], "shortcycle walk: error: unrecognized arguments: --cycles"),
        (["nosuch"], "shortcycle: error: argument command: invalid choice: 'nosuch'"),
        ([], "shortcycle: error: the following arguments are required: command"),
    ],
)
def test_a_malformed_command_line_is_one_line(capsys, argv, told) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(told) and err.count("\n") == 1 and "usage" not in err


def test_progress_bars_are_drawn_on_a_terminal_only(capsys, tmp_path) -> None:
    """Written to a file or a pipe, a bar's carriage returns would run into the log lines."""
    stand = tmp_path / "stand.toml"
    write_stand(stand, 0.1, "stand")
    assert main(["plan", str(stand), "--cart-table", "--out", str(tmp_path / "p")]) == 0
    assert "%|" not in capsys.readouterr().err
