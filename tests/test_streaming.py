"""Runs of any length: the pattern and the log streamed to their CSV files as the run goes
give the files the in-memory run writes, byte for byte, while memory holds one block; the
figures of the whole run are accumulated row by row; the real-time loop's durations are
kept in bounded memory (checked against numpy over all the values)."""

from __future__ import annotations

import numpy as np
import pytest

from fake_backend import KinematicBackend
from helpers import forward_command
from shortcycle.closed_loop import WalkingController, controller
from shortcycle.closed_loop.clock import Durations
from shortcycle.generation.generator import PatternGenerator
from shortcycle.generation.pattern import CsvStream, read_csv, write_csv
from shortcycle.scenarios import Scenario, TimedCommand

#: 5 s: with blocks of BLOCK rows, the log of 5000 rows streams two blocks before the end,
#: the pattern of 250 segments two blocks of 100 segments.
DURATION, BLOCK = 5.0, 2000


def test_a_stream_of_blocks_writes_the_file_write_csv_writes(tmp_path) -> None:
    rng = np.random.default_rng(4)
    blocks = [
        {"t": rng.normal(size=n), "phase": [str(p) for p in rng.choice(["LS", "RS", "DS"], n)]}
        for n in (3, 5, 1)
    ]
    blocks[1]["t"][2] = np.nan  # an empty cell
    with CsvStream(tmp_path / "streamed.csv") as stream:
        for block in blocks:
            stream.write(block)
    phases = [p for b in blocks for p in b["phase"]]
    whole = {"t": np.concatenate([b["t"] for b in blocks]), "phase": phases}
    write_csv(tmp_path / "whole.csv", whole)
    assert (tmp_path / "streamed.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    assert not any(p.name.endswith(".spool") for p in tmp_path.iterdir())
    every = read_csv(tmp_path / "whole.csv", columns=["phase"], every=3)
    assert every == {"phase": whole["phase"][::3]}
    with CsvStream(tmp_path / "empty.csv") as stream:  # a block of no rows: the header alone
        stream.write({"t": np.zeros(0), "phase": []})
    assert (tmp_path / "empty.csv").read_bytes() == b"t,phase\r\n"
    assert len(stream.sample["t"]) == 0 and stream.sample["phase"] == []


def _csv_module(path, columns) -> None:
    """The CSV of ``columns`` as the csv module writes cells formatted one by one (floats with
    12 significant digits, empty where not finite): what write_csv must give, byte for byte."""
    import csv
    import math

    def cells(column):
        if isinstance(column, np.ndarray) and column.dtype.kind == "f":
            return [f"{v:.12g}" if math.isfinite(v) else "" for v in column.tolist()]
        return [str(v) for v in column]

    with open(path, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(columns))
        writer.writerows(zip(*(cells(c) for c in columns.values()), strict=True))


def test_write_csv_writes_what_the_csv_module_writes(tmp_path) -> None:
    rng = np.random.default_rng(6)
    n = 40
    floats = rng.normal(size=n) * 10.0 ** rng.integers(-30, 30, n)
    floats[:6] = (0.0, -0.0, 1e-300, 123456789012345.0, 0.1, 2.0 / 3.0)
    with_gaps = rng.normal(size=n)
    with_gaps[[3, 17]], with_gaps[20], with_gaps[21] = np.nan, np.inf, -np.inf
    texts = ["DS", "a,b", 'say "hi"', "two\nlines", "", "nan", "inf", "100%"] * 5
    columns = {"x": floats, "gaps": with_gaps, "text": texts, "count": np.arange(n), "empty": [""] * n}
    for chosen in (columns, {"gaps": with_gaps}, {"empty": [""] * n}, {"text": texts}):
        write_csv(tmp_path / "ours.csv", chosen)
        _csv_module(tmp_path / "csv.csv", chosen)
        assert (tmp_path / "ours.csv").read_bytes() == (tmp_path / "csv.csv").read_bytes()


def test_a_closed_stream_keeps_every_kth_row_as_read_back(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(CsvStream, "CHUNK", 7)  # chunks that do not line up with the rows kept
    rng = np.random.default_rng(7)
    stream = CsvStream(tmp_path / "s.csv", sample_rows=9)
    blocks = [5, 11, 1, 26]  # 43 rows: every 5th kept (9 rows at most)
    for n in blocks:
        t = rng.normal(size=n)
        t[rng.random(n) < 0.2] = np.nan
        stream.write({"t": t, "phase": [str(p) for p in rng.choice(["LS", "RS", "DS"], n)]})
    stream.close()
    read = read_csv(tmp_path / "s.csv", every=5)
    sample = stream.sample
    assert len(sample["phase"]) == 9 and sample["phase"] == read["phase"]
    t, back = np.asarray(sample["t"]), np.asarray(read["t"])
    assert np.array_equal(np.isnan(t), np.isnan(back))
    assert np.allclose(t[~np.isnan(t)], back[~np.isnan(back)], rtol=1e-11, atol=0.0)  # 12 digits in the file


def test_a_streamed_run_writes_what_the_in_memory_run_holds(table, tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(controller, "LOG_BLOCK", BLOCK)  # the default, 10 000 rows, takes 10 s
    walk = Scenario("fake", "six steps, cut at 5 s", (TimedCommand(0.0, forward_command(6)),), DURATION)
    written: dict[str, list[int]] = {"pattern.csv": [], "sim.csv": []}  # rows of each block
    write = CsvStream.write

    def counted(stream, columns) -> None:
        written[stream.path.name].append(len(next(iter(columns.values()))))
        write(stream, columns)

    monkeypatch.setattr(CsvStream, "write", counted)
    runs = {}
    for mode in ("memory", "streamed"):
        gen = PatternGenerator(table=table)
        folder = tmp_path / mode
        folder.mkdir()
        result = WalkingController(gen, KinematicBackend()).run(
            walk, stream_to=folder if mode == "streamed" else None
        )
        runs[mode] = result
        if mode == "memory":
            write_csv(folder / "pattern.csv", result.pattern.columns())
            write_csv(folder / "sim.csv", result.log.columns(gen.robot.joint_names))
    for name in ("pattern.csv", "sim.csv"):
        assert (tmp_path / "streamed" / name).read_bytes() == (tmp_path / "memory" / name).read_bytes()
    memory, streamed = runs["memory"], runs["streamed"]
    assert len(memory.log) == round(DURATION / 0.001) and len(streamed.log) <= BLOCK
    assert len(streamed.pattern.segments) < len(memory.pattern.segments)
    # in blocks as the run went: two whole ones and the rest (10 ms samples, 1 ms rows)
    assert written == {"pattern.csv": [200, 200, 100], "sim.csv": [BLOCK, BLOCK, 1000]}
    # the figures accumulated row by row, against numpy over the whole in-memory log
    figures = streamed.log.figures.summary()
    error = memory.log.zmp - memory.log.zmp_reference
    error = error[np.all(np.isfinite(error), axis=1)]
    assert figures["zmp_tracking_m"]["rms_x"] == pytest.approx(np.sqrt(np.mean(error[:, 0] ** 2)), rel=1e-9)
    assert figures["zmp_tracking_m"]["max_y"] == pytest.approx(np.abs(error[:, 1]).max(), rel=1e-12)
    base = memory.log.base
    assert figures["displacement_m"] == pytest.approx(np.linalg.norm(base[-1, :2] - base[0, :2]), rel=1e-12)
    path = np.vstack([base[::400, :2], base[-1:, :2]])  # sampled every 400 rows, and the last
    assert figures["distance_walked_m"] == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    assert streamed.sim_time == memory.sim_time == pytest.approx(DURATION)
    # and from the streamed sim.csv alone: its reference columns are the figures' reference
    from shortcycle.generation.pattern import read_csv

    sim = read_csv(tmp_path / "streamed" / "sim.csv")
    x = np.asarray(sim["zmp_meas_x"]) - np.asarray(sim["zmp_ref_x"])
    assert figures["zmp_tracking_m"]["rms_x"] == pytest.approx(np.sqrt(np.nanmean(x**2)), rel=1e-9)


def test_durations_in_bounded_memory_give_the_quantiles_of_all_the_values() -> None:
    rng = np.random.default_rng(5)
    values = np.concatenate([rng.gamma(20.0, 0.05, 250_000), [37.0, 250.0]])  # ms, two outliers
    durations = Durations()
    for v in values.tolist():
        durations.add(v)
    figures = durations.figures()
    # within a bin (0.01 ms) of numpy's quantiles; the largest exact, even beyond the histogram
    assert figures["median"] == pytest.approx(np.median(values), abs=Durations.BIN)
    assert figures["p99"] == pytest.approx(np.percentile(values, 99), abs=Durations.BIN)
    assert figures["max"] == 250.0
    points = durations.points()
    assert len(points) <= Durations.POINTS and max(points) == 250.0
    assert durations.span * (len(points) - 1) < values.size <= durations.span * len(points)


@pytest.mark.parametrize("slow", [41, 500])
def test_durations_beyond_100_ms_give_their_quantiles_to_1_ms(slow) -> None:
    """Generations late by many cycles: above 100 ms every value fell in one bin, and a p99
    of 215 ms read 100.005 ms."""
    rng = np.random.default_rng(slow)
    values = np.concatenate([rng.uniform(1.0, 2.0, 10_000 - slow), rng.uniform(150.0, 9_000.0, slow)])
    durations = Durations()
    for v in values.tolist():
        durations.add(v)
    figures = durations.figures()
    assert figures["p99"] == pytest.approx(np.percentile(values, 99), abs=Durations.COARSE)
    assert figures["median"] == pytest.approx(np.median(values), abs=Durations.BIN)
    durations.add(50_000.0)  # beyond the last bin: still counted, the largest exact
    assert durations.figures()["max"] == 50_000.0 and durations.count == values.size + 1
