"""The command line: plan writes its outputs; bad input exits non-zero with the field."""

from __future__ import annotations

import json

import numpy as np

from shortcycle.cli import main
from shortcycle.generation.pattern import read_csv

REQUIRED = [
    "t",
    "com_x",
    "com_y",
    "com_z",
    "zmp_ref_x",
    "zmp_ref_y",
    "lfoot_x",
    "lfoot_y",
    "lfoot_z",
    "lfoot_yaw",
    "rfoot_x",
    "rfoot_y",
    "rfoot_z",
    "rfoot_yaw",
    "phase",
]


def test_plan_forward_writes_pattern_summary_and_plot(tmp_path, capsys) -> None:
    out = tmp_path / "plan"
    assert main(["plan", "forward", "--out", str(out)]) == 0
    columns = read_csv(out / "pattern.csv")
    assert all(name in columns for name in REQUIRED)
    t = columns["t"]
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-7)
    assert set(columns["phase"]) == {"LS", "RS", "DS", "STAND"}
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"]["name"] == "forward"
    assert (out / "pattern.png").stat().st_size > 10_000
    # the figures in the summary are those of the CSV
    error = np.hypot(columns["zmp_gen_x"] - columns["zmp_ref_x"], columns["zmp_gen_y"] - columns["zmp_ref_y"])
    assert abs(error.max() - summary["multibody_zmp_error_m"]["max_norm"]) < 1e-6
    corrected = summary["multibody_zmp_error_m"]["rms_x"]
    assert corrected <= 0.5 * summary["uncorrected_multibody_zmp_error_m"]["rms_x"]
    joints = [name for name in columns if name.startswith("q_")]
    assert len(joints) == 44 and "q_R_UTHUMB" in joints
    for name in ("base_x", "base_y", "base_z", "base_qw", "base_qx", "base_qy", "base_qz", "zmp_gen_x"):
        assert name in columns


def test_plan_cart_table_only(tmp_path) -> None:
    out = tmp_path / "plan"
    assert main(["plan", "forward", "--cart-table", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["zmp_cart_error_m"]["max_x"] <= 0.010
    assert "multibody_zmp_error_m" not in summary


def test_plan_list(capsys) -> None:
    assert main(["plan", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("forward", "turn", "side", "in-place", "velocity-tour"):
        assert name in out


def test_plan_bad_scenario_exits_non_zero_naming_the_field(tmp_path, capsys) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('[[command]]\nt = 0.0\ntype = "velocity"\nvx = inf\n')
    assert main(["plan", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "command[0].vx" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_plan_list_writes_nothing(tmp_path, monkeypatch, capsys) -> None:
    monkeypatch.chdir(tmp_path)
    assert main(["plan", "--list"]) == 0
    assert list(tmp_path.iterdir()) == []


def test_plan_into_a_file_is_refused_before_generating(tmp_path, capsys) -> None:
    target = tmp_path / "taken"
    target.write_text("mine")
    assert main(["plan", "forward", "--out", str(target)]) == 2
    assert capsys.readouterr().err == f"shortcycle: error: --out: {target} is a file\n"
    assert target.read_text() == "mine"
