"""``freewrist replay LOG.csv``: position and joint logs, the insertion frame
of the first sample, statistics JSON and the Figure-7 PNG, resampling, and
malformed logs named by line and column (exit code 2)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import freewrist as fw
from freewrist import cli, replay

J_INIT = fw.PAPER_J_INIT


def probe_through_pivot(n=800, seed=0):
    """W, T (base frame) of a rigid probe through a drifting pivot, the probe
    pointing along base +x (the nominal pose), W 0.2 m before the pivot."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    I_W = np.stack([0.015 * np.sin(1.7 * t), 0.008 * np.sin(0.5 * t), 0.015 * np.cos(1.1 * t) - 0.015], axis=1)
    pivot = np.array([0.0, 0.2, 0.0]) + np.outer(t, [0.001, 0.0, 0.0005])
    u = (pivot - I_W) / np.linalg.norm(pivot - I_W, axis=1)[:, None]
    I_T = I_W + 0.25 * u + 2e-6 * rng.normal(size=I_W.shape)
    R_OI = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # insertion -> base at the nominal pose
    origin = np.array([0.3, 0.0, -0.2])
    return t, I_W @ R_OI.T + origin, I_T @ R_OI.T + origin


def write_csv(path, header, columns, comment=None, formatter=repr):
    with open(path, "w", encoding="utf-8") as f:
        if comment:
            f.write(f"# {comment}\n")
        f.write(",".join(header) + "\n")
        for row in np.column_stack(columns):
            f.write(",".join(formatter(float(v)) for v in row) + "\n")
    return path


def positions_log(tmp_path, name="log.csv", **kwargs):
    t, O_W, O_T = probe_through_pivot(**kwargs)
    header = ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"]
    return write_csv(tmp_path / name, header, [t, O_W, O_T], comment="recorded on the bench"), t, O_W, O_T


def run_cli(argv, capsys):
    code = cli.main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def insertion_frame_by_hand(W0, T0, up=(0.0, 0.0, 1.0)):
    """The documented construction (y = axis, z = up made orthogonal, x = y x z), in NumPy."""
    y = (T0 - W0) / np.linalg.norm(T0 - W0)
    up = np.asarray(up, float)
    z = up - (up @ y) * y
    z /= np.linalg.norm(z)
    return np.array([np.cross(y, z), y, z])


def test_positions_log_end_to_end(tmp_path, capsys):
    path, t, O_W, O_T = positions_log(tmp_path)
    out = tmp_path / "out"
    code, stdout, stderr = run_cli(
        ["replay", str(path), "--estimator", "alam", "--estimator", "broyden", "--estimator", "fixed",
         "--out", str(out)], capsys)
    assert code == 0, stderr
    assert "broyden" in stdout and "a posteriori" in stdout and stderr == ""
    document = json.loads((out / "statistics.json").read_text())
    assert document["log"]["kind"] == "positions" and document["log"]["samples"] == len(t)
    assert not document["log"]["resampled"]
    assert set(document["estimators"]) == {"alam", "broyden", "fixed"}
    # the frame of the first sample, built by hand
    R = insertion_frame_by_hand(O_W[0], O_T[0])
    np.testing.assert_allclose(document["frame"]["R_IO"], R, atol=1e-12)
    # the statistics are those of the batch reconstruction in that frame
    I_W, I_T = (O_W - O_W[0]) @ R.T, (O_T - O_W[0]) @ R.T
    for name, estimator in {
        "alam": fw.AdaptiveLeverArmEstimator(J_INIT),
        "broyden": fw.BroydenEstimator(J_INIT),
        "fixed": fw.FixedEstimator(J_INIT),
    }.items():
        result = fw.reconstruct(estimator, I_W, I_T)
        entry = document["estimators"][name]
        assert entry["a_posteriori"]["mean_mm"] == pytest.approx(result.statistics.mean * 1e3, rel=1e-9)
        assert entry["a_priori"]["max_mm"] == pytest.approx(result.statistics_apriori.max * 1e3, rel=1e-9)
        assert sum(entry["status_counts"].values()) == len(t)
        np.testing.assert_allclose(entry["J_final"], estimator.J, atol=1e-12)
    # the paper's ordering on a moving orifice: the estimators beat the fixed J
    stats = {n: document["estimators"][n]["a_posteriori"]["mean_mm"] for n in ("alam", "broyden", "fixed")}
    assert stats["broyden"] < stats["fixed"] and stats["alam"] < stats["fixed"]
    png = (out / "figure7.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000


def test_joint_log_matches_the_position_log(tmp_path, capsys):
    n = 600
    t = np.arange(n) * 0.01
    q = np.tile(fw.nominal_joints(), (n, 1))
    q[:, 0] += 0.05 * np.sin(1.3 * t)
    q[:, 1] += 0.04 * np.sin(0.7 * t + 0.3)
    q[:, 2] += 0.03 * np.cos(0.9 * t)
    q[:, 3] += 0.02 * np.sin(1.1 * t)
    q[:, 4] += 0.02 * np.cos(1.7 * t)
    joints = write_csv(tmp_path / "joints.csv", ["t", "q1", "q2", "q3", "q4", "q5", "q6"], [t, q])
    kinematics = fw.Kinematics(fw.ApolloModel())
    W, T = kinematics.wrist_positions(q), kinematics.tip_positions(q)
    positions = write_csv(tmp_path / "positions.csv", ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"], [t, W, T])
    log_q, log_p = replay.read_log(joints), replay.read_log(positions)
    assert log_q.kind == "joints" and log_p.kind == "positions"
    np.testing.assert_allclose(log_q.O_W, W, atol=1e-15)
    np.testing.assert_allclose(log_q.O_T, T, atol=1e-15)
    for path in (joints, positions):
        code, _, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / path.stem), "--no-plot"], capsys)
        assert code == 0, stderr
        assert not (tmp_path / path.stem / "figure7.png").exists()
    a = json.loads((tmp_path / "joints" / "statistics.json").read_text())["estimators"]
    b = json.loads((tmp_path / "positions" / "statistics.json").read_text())["estimators"]
    assert set(a) == set(replay.DEFAULT_ESTIMATORS)
    for name in a:
        assert a[name]["a_posteriori"]["mean_mm"] == pytest.approx(b[name]["a_posteriori"]["mean_mm"], rel=1e-9)


def test_all_estimators_and_parameters(tmp_path, capsys):
    path, *_ = positions_log(tmp_path)
    out = tmp_path / "all"
    code, stdout, stderr = run_cli(
        ["replay", str(path), "--estimator", "all", "--out", str(out), "--alpha", "0.3", "--lam", "0.4",
         "--J0=-0.2,1,-0.2", "--no-plot"], capsys)
    assert code == 0, stderr
    document = json.loads((out / "statistics.json").read_text())
    assert list(document["estimators"]) == replay.ESTIMATOR_NAMES
    np.testing.assert_allclose(document["estimators"]["broyden"]["J0"], np.diag([-0.2, 1, -0.2]))
    # the options reached the estimators
    log = replay.read_log(path)
    result = replay.run_replay(log, ["broyden"], J0=np.diag([-0.2, 1, -0.2]), alpha=0.3)
    assert result.estimators["broyden"].alpha == 0.3
    assert document["estimators"]["broyden"]["a_posteriori"]["mean_mm"] == pytest.approx(
        result.results["broyden"].statistics.mean * 1e3, rel=1e-12)
    assert replay.make_estimator("alam", J_INIT, lam=0.4, alam_window=5).window == 5


def test_irregular_period_is_resampled_with_a_warning(tmp_path, capsys):
    t, O_W, O_T = probe_through_pivot(n=800)
    keep = np.sort(np.random.default_rng(1).choice(len(t), size=500, replace=False))  # jittered, ~16 ms
    keep[0] = 0
    path = write_csv(tmp_path / "irregular.csv", ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"],
                     [t[keep], O_W[keep], O_T[keep]])
    log = replay.read_log(path)
    assert log.resampled and log.source_samples == 500
    assert len(log) == int(round((t[keep][-1] - t[0]) / 0.01)) + 1
    np.testing.assert_allclose(np.diff(log.t), 0.01, atol=1e-12)
    np.testing.assert_allclose(log.O_W[:, 0], np.interp(log.t, t[keep], O_W[keep, 0]))
    code, _, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert code == 0 and "warning" in stderr and "resampled" in stderr
    kept = replay.read_log(path, resample=False)
    assert not kept.resampled and len(kept) == 500 and "as recorded" in kept.warnings[0]


def test_log_in_millimetres_is_refused_naming_the_column_and_the_value(tmp_path, capsys):
    t, O_W, O_T = probe_through_pivot(n=100)
    path = write_csv(tmp_path / "mm.csv", ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"], [t, O_W * 1e3, O_T * 1e3])
    with pytest.raises(replay.LogFormatError, match=r"line 2, column 'W_x': 300 is beyond 5 m .* metres"):
        replay.read_log(path)
    code, _, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "Traceback" not in stderr and "'W_x'" in stderr


@pytest.mark.parametrize("offset_m", [0.0, 2e-4])
def test_a_first_sample_without_a_probe_axis_names_the_file_and_line(tmp_path, capsys, offset_m):
    t, O_W, O_T = probe_through_pivot(n=100)
    O_T = O_T.copy()
    O_T[0] = O_W[0] + offset_m  # W and T (nearly) coincide: no insertion axis
    path = write_csv(tmp_path / "w_is_t.csv", ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"], [t, O_W, O_T])
    with pytest.raises(replay.LogFormatError, match=r"w_is_t.csv: line 2: T is .* m from W"):
        replay.read_log(path)
    code, _, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "Traceback" not in stderr and "line 2" in stderr and "InsertionFrame" not in stderr


def test_nanosecond_time_is_detected_not_a_terabyte_resample(tmp_path, capsys):
    """ROS 2 writes epoch nanoseconds: the median step 1e7 is 10 ms only in ns."""
    t, O_W, O_T = probe_through_pivot(n=300)
    stamps = 1_734_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64)
    path = tmp_path / "ns.csv"
    with open(path, "w") as f:
        f.write("t,W_x,W_y,W_z,T_x,T_y,T_z\n")
        for k in range(len(t)):
            f.write(f"{stamps[k]}," + ",".join(repr(float(v)) for v in [*O_W[k], *O_T[k]]) + "\n")
    log = replay.read_log(path)
    assert log.time_unit == "ns" and log.time_unit_source == "detected" and not log.resampled
    assert len(log) == 300 and any("read as ns" in w for w in log.warnings)
    np.testing.assert_allclose(log.t, t, atol=1e-6)  # epoch ns minus the first: float64 keeps ~0.2 us
    reference = replay.read_log(positions_log(tmp_path, n=300)[0])
    np.testing.assert_allclose(log.O_T, reference.O_T)
    code, stdout, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert code == 0 and "in ns (detected)" in stderr
    # the same file said to be in seconds: a 54-year log is refused, not allocated
    with pytest.raises(replay.LogFormatError, match=r"column 't': the log spans .* hours .* --time-unit"):
        replay.read_log(path, time_unit="s")


@pytest.mark.parametrize("unit,scale,name", [("ms", 1e3, "t"), ("us", 1e6, "t"), ("ms", 1e3, "time_ms"),
                                             ("ns", 1e9, "stamp_ns"), ("s", 1.0, "t_s")])
def test_time_units_given_named_or_detected_give_the_same_log(tmp_path, unit, scale, name):
    t, O_W, O_T = probe_through_pivot(n=200)
    path = write_csv(tmp_path / "u.csv", [name, "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"], [t * scale, O_W, O_T])
    mapping = {} if name == "t" else {"t": name}
    log = replay.read_log(path, mapping=mapping)
    assert log.time_unit == unit and log.time_unit_source == ("detected" if name == "t" else "column name")
    given = replay.read_log(path, mapping=mapping, time_unit=unit)
    assert given.time_unit_source == "given"
    for read in (log, given):
        np.testing.assert_allclose(read.t, t, atol=1e-12)
        assert not read.resampled and len(read) == 200


def test_a_wrong_time_unit_is_refused_by_the_wrist_speed(tmp_path):
    t, O_W, O_T = probe_through_pivot(n=100)
    path = write_csv(tmp_path / "s.csv", ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"], [t, O_W, O_T])
    with pytest.raises(replay.LogFormatError, match=r"W moves .* m/s .* read as us.*--time-unit"):
        replay.read_log(path, time_unit="us")


def test_no_plausible_period_asks_for_the_unit(tmp_path):
    t, O_W, O_T = probe_through_pivot(n=50)
    path = write_csv(tmp_path / "slow.csv", ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"], [t * 1e12, O_W, O_T])
    with pytest.raises(replay.LogFormatError, match="no sample period .* give --time-unit"):
        replay.read_log(path)


def joints_log(tmp_path, name, degrees=False, header=None, n=300):
    t = np.arange(n) * 0.01
    q = np.tile(fw.nominal_joints(), (n, 1))
    q[:, 0] += 0.05 * np.sin(1.3 * t)
    q[:, 1] += 0.04 * np.sin(0.7 * t + 0.3)
    q[:, 4] += 0.02 * np.cos(1.7 * t)
    values = np.degrees(q) if degrees else q
    return write_csv(tmp_path / name, header or ["t", "q1", "q2", "q3", "q4", "q5", "q6"], [t, values]), q


def test_degrees_are_refused_naming_the_column_and_the_value_unless_said(tmp_path, capsys):
    rad, q = joints_log(tmp_path, "rad.csv")
    deg, _ = joints_log(tmp_path, "deg.csv", degrees=True)
    with pytest.raises(replay.LogFormatError,
                       match=r"line 2, column 'q2': 40[.0-9]* rad is outside joint 2's range \[-120, 120\] deg .*--angle-unit deg"):
        replay.read_log(deg)
    code, _, stderr = run_cli(["replay", str(deg), "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "Traceback" not in stderr and "--angle-unit deg" in stderr
    a, b = replay.read_log(rad), replay.read_log(deg, angle_unit="deg")
    np.testing.assert_allclose(b.O_T, a.O_T, atol=1e-12)
    code, stdout, _ = run_cli(["replay", str(deg), "--angle-unit", "deg", "--out", str(tmp_path / "d"), "--no-plot"],
                              capsys)
    assert code == 0
    # a radian value beyond a joint's stop (no unit mix-up: no degree hint)
    q_bad = q.copy()
    q_bad[5, 2] = -2.6
    bad = write_csv(tmp_path / "stop.csv", ["t", "q1", "q2", "q3", "q4", "q5", "q6"], [np.arange(len(q)) * 0.01, q_bad])
    with pytest.raises(replay.LogFormatError, match=r"line 7, column 'q3': -2.6 rad is outside joint 3's range") as info:
        replay.read_log(bad)
    assert "--angle-unit" not in str(info.value)


def test_columns_mapped_by_name(tmp_path, capsys):
    header = ["stamp_ms", "shoulder_yaw", "shoulder_pitch", "elbow", "wrist_a", "wrist_b", "wrist_c"]
    t = np.arange(300) * 10.0
    _, q = joints_log(tmp_path, "rad.csv")
    path = write_csv(tmp_path / "named.csv", header, [t, q])
    mapping = replay.parse_mapping([f"q{i + 1}={name}" for i, name in enumerate(header[1:])] + ["t=stamp_ms"])
    log = replay.read_log(path, mapping=mapping)
    assert log.kind == "joints" and log.time_unit == "ms" and log.columns["q3"] == "elbow"
    np.testing.assert_allclose(log.O_T, replay.read_log(tmp_path / "rad.csv").O_T, atol=1e-15)
    with pytest.raises(replay.LogFormatError, match=r"missing column\(s\): knee \(as q3\)"):
        replay.read_log(path, mapping={**mapping, "q3": "knee"})
    code, _, stderr = run_cli(["replay", str(path), "--map", "q9=x"], capsys)
    assert code == 2 and "'q9' is not one of" in stderr
    code, _, stderr = run_cli(["replay", str(path), "--map", "q1"], capsys)
    assert code == 2 and "expected NAME=COLUMN" in stderr
    args = ["replay", str(path), "--out", str(tmp_path / "o"), "--no-plot"]
    for item in [f"q{i + 1}={name}" for i, name in enumerate(header[1:])] + ["t=stamp_ms"]:
        args += ["--map", item]
    code, _, stderr = run_cli(args, capsys)
    assert code == 0, stderr


def test_freewrist_mcap_and_ros2_bag_replay(tmp_path, capsys):
    data = Path(__file__).resolve().parents[1] / "data" / "logs"
    for log_path in [data / "rt_demo.mcap", data / "sim_session.mcap", data / "ros2_joint_states"]:
        code, stdout, stderr = run_cli(["replay", str(log_path), "--out", str(tmp_path / log_path.stem), "--no-plot"],
                                       capsys)
        assert code == 0, stderr
        document = json.loads((tmp_path / log_path.stem / "statistics.json").read_text())
        assert document["log"]["kind"] in ("positions", "joints")
        for entry in document["estimators"].values():
            assert np.isfinite(entry["a_posteriori"]["mean_mm"])
    with pytest.raises(replay.LogFormatError, match="a folder without metadata.yaml"):
        replay.read_log(tmp_path)


def test_modes_of_a_freewrist_log_are_shaded(tmp_path):
    pytest.importorskip("matplotlib")
    data = Path(__file__).resolve().parents[1] / "data" / "logs"
    log = replay.read_log(data / "rt_demo.csv")
    assert log.modes is not None and len(log.modes) == len(log)
    assert {"FREE", "LOCKED"} <= set(log.modes)
    result = replay.run_replay(log, ["broyden"])
    fig = replay.plot_figure7(result)
    labels = {p.get_label() for ax in fig.axes for p in ax.patches}
    assert {"FREE", "LOCKED"} <= labels
    spans = [p for p in fig.axes[0].patches if p.get_label() == "FREE"]
    assert spans, "FREE is shaded"
    import matplotlib

    assert matplotlib.get_backend() == matplotlib.rcParams["backend"]  # nothing switched


def test_dataframes(tmp_path):
    pd = pytest.importorskip("pandas")
    path, t, O_W, O_T = positions_log(tmp_path, n=200)
    log = replay.read_log(path)
    frame = log.to_dataframe()
    assert isinstance(frame, pd.DataFrame) and list(frame.columns) == ["t"] + replay.POSITION_COLUMNS
    np.testing.assert_array_equal(frame["T_y"], O_T[:, 1])
    result = replay.run_replay(log, ["broyden", "fixed"])
    df = result.to_dataframe()
    assert len(df) == 200
    np.testing.assert_allclose(df["broyden_error_m"], np.linalg.norm(result.results["broyden"].error, axis=1))
    assert set(df["fixed_status"]) <= set(fw.EstimatorStatus.__members__)


def test_comments_blank_lines_and_extra_columns_are_accepted(tmp_path):
    t, O_W, O_T = probe_through_pivot(n=50)
    path = tmp_path / "extra.csv"
    with open(path, "w") as f:
        f.write("# header follows\n\n time , force, W_x,W_y,W_z,T_x,T_y,T_z \n")
        for k in range(len(t)):
            if k == 10:
                f.write("# operator note\n\n")
            f.write(",".join(str(v) for v in [t[k], 1.5, *O_W[k], *O_T[k]]) + "\n")
    with pytest.raises(replay.LogFormatError, match="missing column"):  # 'time' is not 't'
        replay.read_log(path)
    path.write_text(path.read_text().replace(" time ,", "t,"))
    log = replay.read_log(path)
    assert len(log) == 50
    np.testing.assert_allclose(log.O_T, O_T)


GOOD_HEADER = "t,W_x,W_y,W_z,T_x,T_y,T_z"


def good_rows(n=5):
    return [f"{0.01 * k:.2f},{1e-3 * k},0,0,{1e-3 * k},0.25,0" for k in range(n)]


@pytest.mark.parametrize(
    "lines,message",
    [
        (["t,W_x,W_y,T_x,T_y,T_z"] + good_rows(), r"line 1: .*missing column\(s\): W_z"),
        (["t,q1,q2,q3,q5,q6", "0,0,0,0,0,0"], r"line 1: .*missing column\(s\): q4"),
        (["W_x,W_y,W_z,T_x,T_y,T_z", "0,0,0,0,0.25,0", "0,0,0,0,0.25,0"], r"line 1: missing column\(s\): t"),
        ([GOOD_HEADER] + good_rows(3) + ["0.03,0.003,abc,0,0.003,0.25,0"] + good_rows(2),
         r"line 5, column 'W_y' \(column 3\): 'abc' is not a number"),
        ([GOOD_HEADER] + good_rows(2) + ["0.02,0.002,0,0,,0.25,0"], r"line 4, column 'T_x' \(column 5\): an empty"),
        ([GOOD_HEADER] + good_rows(3) + ["0.03,nan,nan,nan,nan,nan,nan"], r"line 5, column 'W_x'.*non-finite"),
        ([GOOD_HEADER] + good_rows(2) + ["0.02,0,0,0,0,inf,0"], r"line 4, column 'T_y'.*non-finite value 'inf'"),
        ([GOOD_HEADER, "0,0,0,0,0,0.25,0", "0.01,0,0,0,0,0.25,0", "0.01,0,0,0,0,0.25,0"],
         r"line 4, column 't': time 0.01 is not after 0.01 \(line 3\)"),
        ([GOOD_HEADER, "0.02,0,0,0,0,0.25,0", "0.01,0,0,0,0,0.25,0"], r"line 3, column 't'.*increase strictly"),
        ([GOOD_HEADER] + good_rows(2) + ["0.02,0,0,0,0,0.25"], r"line 4: expected 7 columns like the header"),
        ([GOOD_HEADER + ",W_x"] + [r + ",0" for r in good_rows()], r"line 1: duplicate column\(s\) W_x"),
        ([GOOD_HEADER, "0,0,0,0,0,0.25,0"], r"1 data row\(s\).*need at least 2"),
        (["# only a comment"], r"empty log"),
    ],
    ids=["missing-W_z", "missing-q4", "missing-t", "non-numeric", "empty-cell", "nan-row", "inf", "repeated-time",
         "time-backwards", "short-row", "duplicate", "one-row", "empty"],
)
def test_malformed_logs_name_the_line_and_column(tmp_path, capsys, lines, message):
    path = tmp_path / "bad.csv"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(replay.LogFormatError, match=message):
        replay.read_log(path)
    assert issubclass(replay.LogFormatError, ValueError)
    code, stdout, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / "o")], capsys)
    assert code == 2
    assert stderr.startswith("freewrist replay: error: ") and str(path) in stderr
    assert not (tmp_path / "o").exists()


def test_cli_argument_errors(tmp_path, capsys):
    path, *_ = positions_log(tmp_path)
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["replay", str(path), "--estimator", "nonsense"])
    assert exit_info.value.code == 2
    capsys.readouterr()
    code, _, stderr = run_cli(["replay", str(path), "--J0", "1,2", "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "--J0" in stderr
    # a J0 ALAM cannot take (off-diagonal): the estimator's own ConfigError, exit 2
    code, _, stderr = run_cli(["replay", str(path), "--J0=-0.2,0.1,0,0,1,0,0,0,-0.2", "--estimator", "alam",
                               "--out", str(tmp_path / "o")], capsys)
    assert code == 2 and "AdaptiveLeverArmEstimator.J0" in stderr
    code, _, stderr = run_cli(["replay", str(tmp_path / "missing.csv")], capsys)
    assert code == 2 and "missing.csv" in stderr


# ------------------------------------------------------------------ hostile logs (the campaign's replay family)

SAMPLES = Path(__file__).resolve().parents[1] / "data" / "logs"


@pytest.mark.parametrize("special", ["fifo", "dev_zero", "dev_null"])
def test_what_is_not_a_regular_file_is_refused_not_read_forever(tmp_path, capsys, special):
    """A FIFO blocked in open(), /dev/zero was read without end (the campaign's hangs)."""
    import os

    if special == "fifo":
        path = tmp_path / "log.csv"
        os.mkfifo(path)
    else:
        path = Path("/dev/zero" if special == "dev_zero" else "/dev/null")
    with pytest.raises(replay.LogFormatError, match=f"{path}: not a regular file"):
        replay.read_log(path)
    code, _, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert code == 2 and "not a regular file" in stderr and not (tmp_path / "o").exists()


def test_an_empty_path_or_a_nul_in_it_is_refused_naming_it(tmp_path, monkeypatch):
    """An empty path was the current folder (read as a ROS 2 bag if it held a metadata.yaml);
    a NUL byte was printed raw into the message."""
    monkeypatch.chdir(tmp_path)
    with pytest.raises(replay.LogFormatError, match="the log's path is empty"):
        replay.read_log("")
    with pytest.raises(replay.LogFormatError, match=r"'log\\x00.csv': a path with a NUL byte") as info:
        replay.read_log("log\x00.csv")
    assert "\x00" not in str(info.value)


def corrupt_mcap_message(tmp_path):
    """rt_demo.mcap with one /freewrist/tick message's JSON broken (the file itself readable)."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    path = tmp_path / "broken.mcap"
    with open(SAMPLES / "rt_demo.mcap", "rb") as f_in, open(path, "wb") as f_out:
        writer = Writer(f_out)
        writer.start()
        schemas, channels, ticks = {}, {}, 0
        for schema, channel, message in make_reader(f_in).iter_messages():
            if schema.id not in schemas:
                schemas[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
            if channel.id not in channels:
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding,
                                                               schemas[schema.id])
            data = message.data
            if channel.topic == "/freewrist/tick":
                ticks += 1
                if ticks == 5:
                    data = data[:40] + b"\xb6" + data[41:]
            writer.add_message(channels[channel.id], message.log_time, data, message.publish_time)
        writer.finish()
    return path


def test_a_corrupt_mcap_message_is_refused_naming_the_file(tmp_path, capsys):
    """json.loads' and UTF-8's own errors came through without the file ("Expecting ',' delimiter: ...")."""
    path = corrupt_mcap_message(tmp_path)
    with pytest.raises(replay.LogFormatError, match=r"broken.mcap: not a readable freewrist MCAP log: .*utf-8"):
        replay.read_log(path)
    code, _, stderr = run_cli(["replay", str(path), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert code == 2 and "broken.mcap" in stderr


def test_a_damaged_bag_is_refused_in_one_line(tmp_path, capsys):
    """A metadata.yaml that YAML cannot parse: the parser's message spans lines (the file's text quoted)."""
    import shutil

    bag = tmp_path / "bag"
    shutil.copytree(SAMPLES / "ros2_joint_states", bag)
    (bag / "metadata.yaml").write_text((bag / "metadata.yaml").read_text() + "\nlong = \"aaaa\"\n")
    with pytest.raises(replay.LogFormatError) as info:
        replay.read_log(bag)
    assert str(bag) in str(info.value) and "\n" not in str(info.value)
    code, _, stderr = run_cli(["replay", str(bag), "--out", str(tmp_path / "o"), "--no-plot"], capsys)
    assert code == 2 and stderr.count("\n") == 1 and stderr.startswith("freewrist replay: error: ")


def test_a_byte_that_is_not_utf8_is_named_by_its_line(tmp_path):
    """The error said 'line 0' (the csv reader's count before the decoder's block failed)."""
    path, *_ = positions_log(tmp_path, n=2000)
    data = path.read_bytes()
    lines = data.split(b"\n")
    lines[1500] = lines[1500][:5] + b"\xff" + lines[1500][5:]
    path.write_bytes(b"\n".join(lines))
    with pytest.raises(replay.LogFormatError, match=r"log.csv: line 1501: .*not UTF-8.* 0xff"):
        replay.read_log(path)


def test_a_gap_is_not_resampled_into_millions_of_invented_samples(tmp_path, capsys):
    """Four rows with a 9e4 s gap were resampled to 9 000 001 samples (3.9 GB, 13 s) of a straight line."""
    path = tmp_path / "gap.csv"
    path.write_text(GOOD_HEADER + "\n" + "\n".join(good_rows(3)) + "\n90000,0.002,0,0,0.002,0.25,0\n")
    with pytest.raises(replay.LogFormatError,
                       match=r"gap.csv: line 5, column 't': a gap of 9e\+04 s since line 4 .*--no-resample"):
        replay.read_log(path)
    log = replay.read_log(path, resample=False)  # as recorded, with the warning
    assert len(log) == 4 and not log.resampled
    # a pause within the bound is still resampled (the sample logs' 40 ms steps, a 1 s pause)
    path.write_text(GOOD_HEADER + "\n" + "\n".join(good_rows(3)) + "\n1.02,0.002,0,0,0.002,0.25,0\n")
    assert replay.read_log(path).resampled


@pytest.mark.parametrize("items,message", [
    (["t=t", "t=t_wake"], r"--map: 't' is mapped twice \('t', 't_wake'\)"),
    (["W_x=T_x"], r"--map: column 'T_x' would be both W_x and T_x"),
    (["t=W_x"], r"--map: column 'W_x' would be both t and W_x"),
])
def test_a_mapping_that_names_a_column_twice_is_refused(tmp_path, capsys, items, message):
    """The last of two --map t=... won silently; one column could be both W_x and T_x."""
    with pytest.raises(ValueError, match=message):
        replay.read_log(SAMPLES / "rt_demo.csv", mapping=replay.parse_mapping(items))
    argv = ["replay", str(SAMPLES / "rt_demo.csv"), "--out", str(tmp_path / "o"), "--no-plot"]
    code, _, stderr = run_cli(argv + [a for item in items for a in ("--map", item)], capsys)
    assert code == 2 and "--map" in stderr and not (tmp_path / "o").exists()


def test_a_long_comment_is_a_comment(tmp_path):
    """A comment line over the csv module's 128 KiB field limit refused the log ("field larger than field
    limit"); the line numbers after comments stay the file's."""
    path, t, *_ = positions_log(tmp_path, n=100)
    lines = path.read_text().splitlines()
    lines.insert(2, "# " + "x" * 300_000)
    lines[50] = lines[50].replace(",", ",abc,", 1)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(replay.LogFormatError, match=r"line 51: expected 7 columns"):
        replay.read_log(path)
    del lines[50]
    path.write_text("\n".join(lines) + "\n")
    assert replay.read_log(path, resample=False).source_samples == len(t) - 1
    lines.append(",".join(["1" * 300_000] + ["0"] * 6))  # a field that long is still refused, named by its line
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(replay.LogFormatError, match=rf"line {len(lines)}: field larger than field limit"):
        replay.read_log(path)


def test_a_mapped_column_that_is_not_there_is_refused(tmp_path):
    """--map T_z=w_x on a log with W, T and q1..q6 was replayed from the joints, the mapping unsaid."""
    with pytest.raises(replay.LogFormatError, match=r"rt_demo.csv: line 2: --map: missing column\(s\): w_x \(as T_z\)"):
        replay.read_log(SAMPLES / "rt_demo.csv", mapping={"T_z": "w_x"})
    with pytest.raises(replay.LogFormatError, match=r"--map: missing column\(s\): joint7 \(as q1\) \(the log has: "):
        replay.read_log(SAMPLES / "ros2_joint_states", mapping={"q1": "joint7"})
