"""The plot functions are notebook-grade: each returns its Figure, draws on the
Axes or Figure it is given, writes only when given a path, never switches
the caller's backend; without matplotlib the commands write their tables and
JSON and say in one line that the figure was left out. And the figures show
what a reader of the paper compares (Figure 13's equal axes over 2 cm and its
TIMEOUT move, Figure 7's letters and direction changes, Figure 8's J)."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
from matplotlib.figure import Figure  # noqa: E402

from freewrist import cli, plotting, replay  # noqa: E402
from freewrist.experiments import reconstruction, targeting  # noqa: E402

from test_replay import positions_log  # noqa: E402


def move(target, outcome="ARRIVED", t_half=1.0, duration=3.0, error=0.2):
    return {"target": target, "outcome": outcome, "time_to_half_mm_s": t_half, "duration_s": duration,
            "error_mm": error, "error_3d_mm": error, "cause": ""}


def closed_loop_results():
    rng = np.random.default_rng(0)
    centres = np.column_stack([rng.normal(0, 0.3e-3, 80), 0.04 + rng.normal(0, 4e-3, 80), np.zeros(80)])
    return {"models": ["broyden", "fixed-rcm"], "speedup": 3.0,
            "broyden": {"moves": [move(1, t_half=0.8), move(2, t_half=0.9)], "centres": centres},
            "fixed-rcm": {"moves": [move(1, t_half=2.4), move(2, "TIMEOUT", float("nan"), 5.0)],
                          "centres": centres + [0, 0.1, 0]}}


def test_plots_return_figures_draw_where_told_and_keep_the_backend(tmp_path):
    backend = matplotlib.get_backend()
    path, *_ = positions_log(tmp_path, n=300)
    result = replay.run_replay(replay.read_log(path), ["broyden", "fixed"])
    fig = replay.plot_figure7(result)
    assert isinstance(fig, Figure) and len(fig.axes) == 8
    given = Figure()
    assert replay.plot_figure7(result, fig=given) is given and len(given.axes) == 8
    ax = Figure().add_subplot()
    f11 = {"figure11": {"broyden": {"moves": [move(1), move(2)], "summary": {"all": {"accuracy_percent": 90.0,
                                                                                   "done": 2, "moves": 2}}}}}
    assert targeting.plot_figure11(f11, ax=ax) is ax.figure
    out = tmp_path / "f13.png"
    assert isinstance(targeting.plot_closed_loop(closed_loop_results(), out), Figure) and out.exists()
    assert not list(tmp_path.glob("*figure7*"))  # nothing written without a path
    assert matplotlib.get_backend() == backend


def test_figure13_has_equal_axes_over_2_cm_separate_titles_and_marks_the_timeout():
    fig = targeting.plot_closed_loop(closed_loop_results())
    a, b = fig.axes[0], fig.axes[1]
    assert b.get_aspect() == 1.0
    (x0, x1), (y0, y1) = b.get_xlim(), b.get_ylim()
    assert x1 - x0 == pytest.approx(y1 - y0) and x1 - x0 >= 20.0  # a 2 cm square, both axes in mm
    assert a.get_title().startswith("(a)") and b.get_title().startswith("(b)")
    assert "TIMEOUT" in [t.get_text() for t in a.texts]
    hatched = [p for p in a.patches if p.get_hatch()]
    assert len(hatched) == 1 and hatched[0].get_height() == 5.0
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    renderer = FigureCanvasAgg(fig).get_renderer()  # the titles do not overlap and stay inside the figure
    fig.draw(renderer)
    ta, tb = a.title.get_window_extent(renderer), b.title.get_window_extent(renderer)
    assert ta.x1 <= tb.x0 or ta.y1 <= tb.y0 or tb.y1 <= ta.y0
    width, height = fig.bbox.width, fig.bbox.height
    for t in (ta, tb):
        assert t.x0 >= 0 and t.x1 <= width and t.y1 <= height


def test_figure7_letters_direction_changes_and_figure8_shows_the_fixed_J(tmp_path):
    path, *_ = positions_log(tmp_path, n=800)
    result = replay.run_replay(replay.read_log(path), ["broyden", "fixed"], J0={"broyden": replay.parse_J0(None),
                                                                                "fixed": np.diag([-1.55, 1, -1.55])})
    fig = replay.plot_figure7(result)
    letters = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert letters == [f"({c})" for c in "abcdefgh"]
    turns = replay.direction_changes(result.log.t, result.I_W)
    assert len(turns) >= 1
    lines = [line for line in fig.axes[0].lines if line.get_linestyle() == ":"]
    np.testing.assert_allclose(sorted(line.get_xdata()[0] for line in lines), turns)
    assert "J = diag(-1.55, 1, -1.55)" in fig.axes[4].get_title()  # the fixed row: the paper's Figure 8
    assert "J0 = diag(-0.15, 1, -0.15)" in fig.axes[0].get_title()
    # the error panel has no legend box over its curves
    assert fig.axes[3].get_legend() is None and "a priori (grey)" in fig.axes[3].get_title()


def test_direction_changes_on_a_square_path():
    t = np.arange(400) * 0.01
    corners = np.array([[0, 0, 0], [0.01, 0, 0], [0.01, 0.01, 0], [0, 0.01, 0], [0, 0, 0]], float)
    s = t / t[-1] * 4
    W = np.array([corners[int(min(k, 3))] + (k - int(min(k, 3))) * (corners[int(min(k, 3)) + 1]
                                                                      - corners[int(min(k, 3))]) for k in s])
    np.testing.assert_allclose(replay.direction_changes(t, W), [1.0, 2.0, 3.0], atol=0.02)
    assert len(replay.direction_changes(t, np.outer(t, [1, 0, 0]))) == 0  # a straight line does not turn


def test_without_matplotlib_the_tables_are_written_and_one_line_says_so(tmp_path, capsys, monkeypatch):
    path, *_ = positions_log(tmp_path, n=200)
    for name in [m for m in sys.modules if m == "matplotlib" or m.startswith("matplotlib.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    with pytest.raises(plotting.PlottingUnavailable, match="pip install"):
        plotting.require_matplotlib()
    out = tmp_path / "out"
    assert cli.main(["replay", str(path), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "no figure" in err and "matplotlib" in err and "Traceback" not in err
    assert json.loads((out / "statistics.json").read_text())["estimators"]
    assert not (out / "figure7.png").exists()
    drawn = plotting.figure_or_note(reconstruction.plot_centre_paths, {}, tmp_path / "x.png", command="reconstruction")
    assert drawn is False and "x.png not drawn" in capsys.readouterr().err


def test_the_3d_scene_has_the_whole_probe_and_a_zoom_that_clips():
    t = np.linspace(0, 1, 50)
    W = np.column_stack([0.2 + 0.002 * np.sin(6 * t), 0.003 * np.cos(6 * t), -0.14 + 0 * t])
    T = W + [0.25, 0.0, 0.0]
    ring = (np.array([0.4, 0.0, -0.14]) + 0.01 * np.column_stack([0 * t, np.cos(6.3 * t), np.sin(6.3 * t)]))
    # the ring 2 cm behind the tip's path: the zoom holds both, at least +-15 mm
    fig = plotting.plot_scene_3d(W, T, [("introitus", ring + [0.03, 0.0, 0.0])],
                                 centres=np.tile([0.4, 0.0, -0.14], (5, 1)), probe_every=10, title="scene")
    whole, near = fig.axes
    assert whole.name == near.name == "3d"
    lo, hi = near.get_xlim()
    assert lo <= 430.0 - 1.0 and hi >= T[:, 0].max() * 1e3 and hi - lo >= 30.0
    # a ring 5 cm behind (a phantom's face far from the tip): the zoom is the tip's path's, +-15 mm
    fig = plotting.plot_scene_3d(W, T, [("introitus", ring)], centres=np.tile([0.4, 0.0, -0.14], (5, 1)),
                                 probe_every=10, title="scene")
    whole, near = fig.axes
    T_centre = (T.min(axis=0) + T.max(axis=0)) / 2 * 1e3
    assert near.get_xlim() == pytest.approx(T_centre[0] + np.array([-15, 15]), abs=1e-6)
    assert near.get_ylim() == pytest.approx(T_centre[1] + np.array([-15, 15]), abs=1e-6)
    # nothing drawn in the zoom lies outside its window (3-D axes do not clip by themselves)
    lo, hi = near.get_xlim()
    for line in near.lines:
        x = np.asarray(line.get_data_3d()[0], float)
        assert np.all(~np.isfinite(x) | ((x >= lo - 1e-9) & (x <= hi + 1e-9)))
    assert any(np.isfinite(np.asarray(line.get_data_3d()[0], float)).any() for line in near.lines)


def test_the_3d_scene_marks_the_targets_and_the_zoom_keeps_those_inside_it():
    t = np.linspace(0, 1, 50)
    W = np.column_stack([0.2 + 0.002 * np.sin(6 * t), 0.003 * np.cos(6 * t), -0.14 + 0 * t])
    T = W + [0.25, 0.0, 0.0]
    far = T[-1] + [0.0, 0.1, 0.0]  # 10 cm off the tip's path: outside the zoom
    fig = plotting.plot_scene_3d(W, T, targets=[T[-1], far, [np.nan] * 3])
    whole, near = fig.axes
    assert "targets" in [text.get_text() for text in whole.get_legend().get_texts()]
    marks = [np.column_stack(c._offsets3d) for ax in (whole, near) for c in ax.collections]
    assert [len(m) for m in marks] == [2, 1]  # NaN left out; the far one only on the whole probe
    np.testing.assert_allclose(marks[1][0], T[-1] * 1e3)
