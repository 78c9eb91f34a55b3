"""``freewrist replay LOG.csv``: position and joint logs, the insertion frame
of the first sample, statistics JSON and the Figure-7 PNG, resampling, and
malformed logs named by line and column (exit code 2)."""

from __future__ import annotations

import json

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


def test_log_in_millimetres_is_flagged(tmp_path):
    t, O_W, O_T = probe_through_pivot(n=100)
    path = write_csv(tmp_path / "mm.csv", ["t", "W_x", "W_y", "W_z", "T_x", "T_y", "T_z"], [t, O_W * 1e3, O_T * 1e3])
    assert any("metres" in w for w in replay.read_log(path).warnings)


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
         r"line 4, column 't': time 0.01 s is not after 0.01 s \(line 3\)"),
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
