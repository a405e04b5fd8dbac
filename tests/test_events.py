"""What the generator reports is one enum, logged once per event, and what the logs and the
CSV files say agrees with the summary."""

from __future__ import annotations

import logging
import math
import re
from pathlib import Path

import numpy as np

from shortcycle.closed_loop.log import SimLog
from shortcycle.events import EventKind
from shortcycle.experiments.sudden_change import run_sudden_change
from shortcycle.generation.pattern import read_csv, write_csv
from shortcycle.simulation.backend import Observation


def test_adjustments_logged_are_the_adjustments_counted_and_say_what_was_taken(table, caplog) -> None:
    with caplog.at_level(logging.WARNING, logger="shortcycle"):
        result = run_sudden_change(adjust=True, table=table)
    summary = result["summary"]
    logged = [r.getMessage() for r in caplog.records if ": adjusted: " in r.getMessage()]
    assert summary["adjustments"] >= 1
    assert len(logged) == summary["adjustments"]  # one line per event, no line of a discarded attempt
    assert all(EventKind(e["kind"]) for e in summary["events"])
    # the landing the message reports is where the step in the air then goes (pattern.csv)
    columns = result["columns"]
    t = np.asarray(columns["t"])
    for event in (e for e in summary["events"] if e["kind"] == "adjusted"):
        x, y = (float(v) for v in event["message"].split(" to (")[1].split(")")[0].split(","))
        after = t > event["t"]
        landing = np.column_stack([columns["landing_adj_x"], columns["landing_adj_y"]])[after][0]
        np.testing.assert_allclose(landing, (x, y), atol=1e-3)  # the message rounds to 1 mm
    adjusted = np.asarray(columns["landing_adj_x"])
    commanded = np.asarray(columns["landing_cmd_x"])
    moved = np.nanmax(np.abs(adjusted - commanded))
    assert 0.1 < moved < 0.35  # the landing of the step in the air really moved back (Fig. 10)
    # its moves of 0.1 m and more go beyond PREDICTED_MOVE: each try is generated
    counts = [
        tuple(int(n) for n in re.findall(r"\((\d+) (?:try|tries), (\d+) generated\)", e["message"])[0])
        for e in summary["events"]
        if e["kind"] == "adjusted"
    ]
    assert any(tried >= 2 and generated == tried for tried, generated in counts), counts


def _observation(force_z: float) -> Observation:
    zeros = np.zeros((2, 3))
    force = zeros.copy()
    force[:, 2] = force_z
    return Observation(
        0.001,
        np.zeros(3),
        np.array([1.0, 0.0, 0.0, 0.0]),
        np.zeros(2),
        np.zeros(2),
        force,
        zeros,
        zeros,
        np.zeros(3),
        np.zeros(3),
        force,
        zeros,
    )


def test_sim_csv_has_an_empty_cell_where_no_foot_is_loaded(tmp_path: Path) -> None:
    log = SimLog()
    log.add(_observation(0.0), np.full(2, np.nan), np.zeros(2), np.zeros(3), np.zeros(2))
    log.add(_observation(300.0), np.array([0.01, -0.02]), np.zeros(2), np.zeros(3), np.zeros(2))
    write_csv(tmp_path / "sim.csv", log.columns(("A", "B")))
    rows = (tmp_path / "sim.csv").read_text().splitlines()
    header = rows[0].split(",")
    first = rows[1].split(",")
    assert first[header.index("zmp_meas_x")] == "" and first[header.index("zmp_meas_y")] == ""
    assert "nan" not in (tmp_path / "sim.csv").read_text().lower()
    back = read_csv(tmp_path / "sim.csv")
    assert math.isnan(back["zmp_meas_x"][0]) and back["zmp_meas_x"][1] == 0.01


def test_a_leg_held_out_of_reach_is_reported_once_not_every_cycle(table) -> None:
    from shortcycle.footsteps.footstep import Pose2D, Side
    from shortcycle.generation.generator import PatternGenerator

    # 1.6 m apart: out of reach even with the pelvis lowered by as much as it comes down
    wide = {Side.LEFT: Pose2D(0.0, 0.8), Side.RIGHT: Pose2D(0.0, -0.8)}
    gen = PatternGenerator(table=table, feet=wide)
    for _ in range(20):
        gen.cycle()
    assert sum(1 for e in gen.events if e.kind is EventKind.UNREACHABLE) == 1
