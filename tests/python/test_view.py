"""``freewrist view``: the Rerun recording of a log, written without a viewer
and read back with rerun-sdk's own reader (round trip): every entity, one row
per sample, the positions of the log (Rerun stores float32), the rings, the
rotation centre the estimator gives."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import freewrist as fw
from freewrist import cli, replay, tissue, view

rerun = pytest.importorskip("rerun")  # rerun-sdk is in requirements-dev.txt: this never skips there
from rerun.chunk import RrdReader  # noqa: E402

DATA = Path(__file__).resolve().parents[1] / "data" / "logs"


def read_rrd(path):
    """{entity path: (static, [rows of {column: value}])}."""
    out = {}
    for chunk in RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        static, rows = out.setdefault(chunk.entity_path, (chunk.is_static, []))
        columns = {name: batch.column(name).to_pylist() for name in batch.schema.names}
        for k in range(chunk.num_rows):
            rows.append({name: values[k] for name, values in columns.items()})
    return out


def test_view_of_an_rt_mcap_log_round_trips(tmp_path, capsys):
    out = tmp_path / "rt.rrd"
    assert cli.main(["view", str(DATA / "rt_demo.mcap"), "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    recording = read_rrd(out)
    log = replay.read_log(DATA / "rt_demo.mcap")
    for entity in ["/world/robot", "/world/probe", "/world/W", "/world/T", "/world/rotation_centre",
                   "/plots/error_mm", "/log/mode", "/world/paths/W", "/world/paths/T"]:
        assert entity in recording, entity
    rings = [e for e in recording if e.startswith("/world/tissue/")]
    assert sorted(rings) == sorted(f"/world/tissue/{name}" for name, _ in view.mcap_rings(DATA / "rt_demo.mcap"))
    assert len(rings) == 2 and all(recording[e][0] for e in rings)  # vagina's two rings (the cervix is a contact), static
    static, rows = recording["/world/W"]
    assert not static and len(rows) == len(log)
    W = np.array([r["Points3D:positions"][0] for r in sorted(rows, key=lambda r: r["t"])])
    np.testing.assert_allclose(W, log.O_W, atol=1e-6)
    # the robot's polyline ends at W of the log's joints (resampled with the log: W of the interpolated q)
    robot = sorted(recording["/world/robot"][1], key=lambda r: r["t"])
    W_of_q = fw.Kinematics(fw.ApolloModel()).wrist_positions(log.q)
    np.testing.assert_allclose([r["LineStrips3D:strips"][0][-1] for r in robot], W_of_q, atol=1e-6)
    np.testing.assert_allclose(W_of_q, log.O_W, atol=1e-4)  # and stays within 0.1 mm of the logged W
    # the rotation centre is the estimator's, where finite
    result = replay.run_replay(log, ["broyden"]).results["broyden"]
    J = np.asarray(result.J_history).reshape(len(log), 3, 3)
    centres = tissue.instantaneous_centre(J, log.O_W, log.O_T - log.O_W, fw.ApolloModel().probe_length)
    logged = [r for r in recording["/world/rotation_centre"][1] if r.get("Points3D:positions")]
    assert len(logged) == int(np.sum(np.all(np.isfinite(centres), axis=1)))
    modes = [r["TextLog:text"][0] for r in recording["/log/mode"][1]]
    assert modes[0].startswith("mode ") and len(modes) >= 2


def test_view_of_a_ros2_bag_and_a_csv_with_a_scenario(tmp_path):
    out = tmp_path / "bag.rrd"
    assert cli.main(["view", str(DATA / "ros2_joint_states"), "--out", str(out), "--scenario", "vagina",
                     "--every", "2"]) == 0
    recording = read_rrd(out)
    log = replay.read_log(DATA / "ros2_joint_states")
    assert len(recording["/world/T"][1]) == len(range(0, len(log), 2))
    assert "/world/tissue/introitus" in recording and "/log/mode" not in recording  # a bag records no mode
    # a W/T-only log: no robot, the probe still
    path = tmp_path / "positions.csv"
    with open(path, "w") as f:
        f.write("t,W_x,W_y,W_z,T_x,T_y,T_z\n")
        for k in range(len(log)):
            f.write(",".join(repr(float(v)) for v in [log.t[k], *log.O_W[k], *log.O_T[k]]) + "\n")
    summary = view.write_recording(replay.read_log(path), tmp_path / "p.rrd")
    assert "world/robot" not in summary["entities"] and "world/probe" in summary["entities"]
    assert "/world/robot" not in read_rrd(tmp_path / "p.rrd")
