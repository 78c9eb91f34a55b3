"""freewrist monte-carlo's MCAP logs and 3-D figure: the first patient's run, re-run after the sweep."""

import contextlib
import io
import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

import freewrist as fw
from freewrist import logs
from freewrist.cli import main
from freewrist.experiments import monte_carlo, targeting

# One patient, one estimator, both laws: 16 moves a sweep, in this process.
ARGS = ["monte-carlo", "--patients", "1", "--seed", "2", "--estimator", "broyden", "--law", "both", "--in-process"]
NAMES = ["open_loop_broyden.mcap", "closed_loop_broyden.mcap"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same Monte Carlo with --mcap DIR and without; what the first printed."""
    root = tmp_path_factory.mktemp("mc")
    with_mcap, without = root / "with", root / "without"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        assert main(ARGS + ["--out", str(with_mcap), "--mcap", str(root / "logs")]) == 0
    assert main(ARGS + ["--out", str(without)]) == 0
    return root, with_mcap, without, printed.getvalue()


def test_the_mcap_logs_hold_the_first_patients_run_of_each_law(runs):
    root, out, _, printed = runs
    assert sorted(p.name for p in (root / "logs").iterdir()) == sorted(NAMES)  # no .partial left
    document = json.loads((out / "monte_carlo.json").read_text())
    assert document["mcap"] == [str(root / "logs" / name) for name in NAMES]
    assert [line for line in printed.splitlines() if line.startswith("MCAP log:")] == \
        [f"MCAP log: {root / 'logs' / name}" for name in NAMES]
    for law, name in zip(monte_carlo.LAWS, NAMES):
        path = root / "logs" / name
        with open(path, "rb") as f:
            topics = {channel.topic for _, channel, _ in make_reader(f).iter_messages()}
        assert topics == set(fw.mcap_schemas())  # joint states, tick, events, tf, scene: the rt log's topics
        log = logs.read_mcap(path)
        records = [r for r in document["records"] if r["law"] == law]
        assert len(records) == 8 and {r["patient"] for r in records} == {records[0]["patient"]}
        # The same samples as the run itself: patient_moves with a session log, as the API gives it.
        session_log = logs.SessionLog()
        again = monte_carlo.patient_moves(records[0]["patient"], "broyden", law=law, session_log=session_log)
        assert [(r["t_start_s"], r["duration_s"], r["outcome"]) for r in again] == \
            [(r["t_start_s"], r["duration_s"], r["outcome"]) for r in records]
        np.testing.assert_array_equal(log["t"], session_log.trajectory().t)
        # one run of ticks per move that ran (a move refused at once has none), at 100 Hz
        ran = [r for r in records if r["outcome"] != "REFUSED" or r["identified"]]
        assert np.count_nonzero(np.diff(log["t"]) > 0.015) + 1 == len(ran)
        for r in ran:
            inside = np.count_nonzero((log["t"] >= r["t_start_s"]) & (log["t"] <= r["t_start_s"] + r["duration_s"]))
            assert inside >= 0.9 * 100 * r["duration_s"] - 1, (law, r["target"], inside)


def test_the_3d_figure_of_each_law_is_written_and_drawn_in_3d(runs):
    from matplotlib.figure import Figure

    _, out, without, _ = runs
    document = json.loads((out / "monte_carlo.json").read_text())
    for law in monte_carlo.LAWS:
        for folder in (out, without):  # without --mcap too: the report's figure
            assert (folder / f"scene3d_monte_carlo_{law.lower()}.png").stat().st_size > 1000
        scene = document["scenes"][law]
        assert scene["model"] == "broyden" and scene["patient"] == 0
        assert len(scene["O_target"]) == sum(r["outcome"] != "REFUSED" or r["identified"]
                                             for r in document["records"] if r["law"] == law)
        figure = targeting.plot_scene(scene)  # redrawn from the JSON
        assert isinstance(figure, Figure) and [ax.name for ax in figure.axes] == ["3d", "3d"]
    figures = monte_carlo.write_monte_carlo({**document, "scenes": {}}, out / "again")
    assert [p.name for p in figures] == ["monte_carlo.png"]  # no scene asked: none drawn


def test_the_rows_are_the_same_with_and_without_mcap(runs):
    from freewrist import sweep
    from test_sweep import assert_same_rows  # every column but the timings, floats bit for bit

    _, out, without, _ = runs
    a, b = (sweep.read_rows(folder) for folder in (out, without))
    assert a.num_rows == 16
    assert_same_rows(a, b)


@pytest.mark.parametrize("where", ["a_file", "a_file/below", "/proc/x"])
def test_a_bad_mcap_folder_is_one_error_before_any_work(tmp_path, capsys, where):
    (tmp_path / "a_file").write_text("kept")
    mcap = where if where.startswith("/") else str(tmp_path / where)
    out = tmp_path / "out"
    assert main(ARGS + ["--out", str(out), "--mcap", mcap]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("freewrist monte-carlo: error: MCAP folder "), lines
    assert "Traceback" not in captured.err and captured.out == ""
    assert not out.exists()  # the sweep never started
    assert (tmp_path / "a_file").read_text() == "kept"
    assert not Path("/proc/x").exists()
