"""The log formats (docs/logs.md), each written and read back:

* MCAP from C++ (freewrist-rt's writer thread) and from Python (PyPI mcap):
  every message valid against its channel's schema, the same topics and
  schemas from both writers, the records equal to the CSV log of the same
  session, the frames on /tf composing to the tick's T, the scene's rings;
* CSV export of a simulated session;
* ROS 2 bags (PyPI rosbags), sqlite3 and MCAP storage;
* the sample logs in tests/data/logs, written by these writers.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

import freewrist as fw
import freewrist.scenarios as scenarios
from freewrist import logs, protocols

from mcap.reader import make_reader

DATA = Path(__file__).resolve().parents[1] / "data" / "logs"


def tolerant_gains():
    config = fw.ControllerConfig()
    config.watchdog.max_tick_interval_periods = 200.0
    config.watchdog.max_consecutive_overruns = 100000
    return config


@pytest.fixture(scope="module")
def rt_session(tmp_path_factory):
    """A 1.5 s freewrist-rt session (C++ loop and writer thread) logged as CSV and MCAP."""
    folder = tmp_path_factory.mktemp("rt")
    s = scenarios.load("vagina")
    rings = logs.scene_rings(s)
    report = fw.run_rt_session("sim", s.environment, tolerant_gains(), fw.BroydenEstimator(fw.PAPER_J_INIT),
                               s.workspace(), script="demo", duration=1.5, tip_move=[0, 0.001, 0],
                               log=str(folder / "rt.csv"), mcap=str(folder / "rt.mcap"), scene_rings=rings)
    # 7: the tip move was still under way at the end (a loaded machine): the log is whole all the same
    assert report.error == "" and report.log_error == "" and report.exit_code in (0, 7), report.summary()
    assert (report.exit_code == 7) == report.tip_move_cut_by_end, report.summary()
    return folder / "rt.csv", folder / "rt.mcap", report, rings


@pytest.fixture(scope="module")
def sim_trajectory():
    """A simulated session: FREE while the hand moves the probe in the vagina scenario, then LOCKED."""
    s = scenarios.load("vagina")
    backend = fw.SimBackendConfig()
    path = protocols.movement_2_path(seed=3, sweep_m=(0.004, 0.006))
    environment, ticks = protocols.hand_guided(s.environment, path, backend, 0.1)
    session = fw.SimSession(backend, environment=environment)
    assert session.enable() == fw.CommandStatus.ACCEPTED
    estimator = fw.BroydenEstimator(fw.PAPER_J_INIT)
    session.supervisor.attach_estimator(estimator)
    session.run(200)
    session.supervisor.request_mode(fw.Mode.FREE)
    free = session.run(min(ticks, 1500))
    session.supervisor.request_mode(fw.Mode.LOCKED)
    locked = session.run(300)
    return s, estimator, free, locked


def messages(path):
    out = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            out.setdefault(channel.topic, []).append((schema, message.log_time, json.loads(message.data)))
    return out


def assert_valid_against_schemas(path):
    checked = 0
    validators = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if schema.id not in validators:
                validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[schema.id].validate(json.loads(message.data))
            checked += 1
    return checked


def test_cpp_mcap_is_valid_and_equals_the_csv_of_the_same_session(rt_session):
    csv_path, mcap_path, report, rings = rt_session
    assert assert_valid_against_schemas(mcap_path) > 0
    topics = messages(mcap_path)
    assert set(topics) == set(fw.mcap_schemas())
    ticks = topics["/freewrist/tick"]
    assert len(ticks) == report.log_records == len(topics["/joint_states"]) == len(topics["/tf"])
    with open(mcap_path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == sum(len(v) for v in topics.values())
    assert {s.name for s in summary.schemas.values()} == {name for name, _ in fw.mcap_schemas().values()}
    # The CSV of the same session holds the same records.
    with open(csv_path) as f:
        rows = [r for r in csv.DictReader(line for line in f if not line.startswith("#"))]
    assert len(rows) == len(ticks)
    for row, (_, _, tick) in zip(rows, ticks):
        assert float(row["t"]) == pytest.approx(tick["t_s"], abs=1e-6)
        assert row["mode"] == tick["mode"]
        for axis in "xyz":
            assert float(row[f"W_{axis}"]) == pytest.approx(tick["O_W"][axis], abs=1e-9)
            assert float(row[f"T_{axis}"]) == pytest.approx(tick["O_T"][axis], abs=1e-9)
        J = np.array(tick["I_J"]).reshape(3, 3)
        assert tick["J_condition"] == pytest.approx(np.linalg.cond(J), rel=1e-6)
    modes = {tick["mode"] for _, _, tick in ticks}
    assert {"FREE", "LOCKED"} <= modes
    assert any(t["estimator"]["updates_applied"] > 0 for _, _, t in ticks)
    # The rings, once, as loops around the scenario's ring centres.
    scene = topics["/freewrist/scene"]
    ring_entities = [e for _, _, m in scene for e in m["entities"] if e["id"].startswith("ring/")]
    assert sorted(e["id"] for e in ring_entities) == sorted(f"ring/{r.name}" for r in rings)
    for entity, ring in zip(sorted(ring_entities, key=lambda e: e["id"]), sorted(rings, key=lambda r: r.name)):
        points = np.array([[p["x"], p["y"], p["z"]] for p in entity["lines"][0]["points"]])
        np.testing.assert_allclose(np.linalg.norm(points - ring.O_centre_m, axis=1), ring.radius_m, rtol=1e-8)
        np.testing.assert_allclose((points - ring.O_centre_m) @ ring.O_normal, 0.0, atol=1e-10)
    # Events: the mode changes the summary counted, with their levels.
    events = [m["message"] for _, _, m in topics["/freewrist/events"]]
    assert sum("mode " in e for e in events) >= report.mode_changes
    # The Python reader gives the CSV's columns.
    table = logs.read_mcap(mcap_path)
    np.testing.assert_allclose(table["W_x"], [float(r["W_x"]) for r in rows], atol=1e-9)
    np.testing.assert_allclose(table["q5"], [float(r["q5"]) for r in rows], atol=1e-9)


def tf_compose(transforms, child):
    """The pose of child in base_link from a FrameTransforms message."""
    by_child = {t["child_frame_id"]: t for t in transforms}
    pose = np.eye(4)
    chain = []
    while child != "base_link":
        chain.append(by_child[child])
        child = by_child[child]["parent_frame_id"]
    for t in reversed(chain):
        q = t["rotation"]
        x, y, z, w = q["x"], q["y"], q["z"], q["w"]
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                      [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                      [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        step = np.eye(4)
        step[:3, :3], step[:3, 3] = R, [t["translation"][a] for a in "xyz"]
        pose = pose @ step
    return pose


@pytest.mark.parametrize("writer", ["cpp", "python"])
def test_tf_follows_the_urdf_tree_and_composes_to_T(rt_session, sim_trajectory, tmp_path, writer):
    import xml.etree.ElementTree as ET

    if writer == "cpp":
        path = rt_session[1]
    else:
        path = tmp_path / "sim.mcap"
        logs.write_mcap(path, sim_trajectory[2], decimation=50)
    urdf = ET.fromstring(fw.ApolloModel().to_urdf())
    parents = {j.find("child").get("link"): j.find("parent").get("link") for j in urdf.findall("joint")}
    topics = messages(path)
    for (_, _, tf), (_, _, tick) in list(zip(topics["/tf"], topics["/freewrist/tick"]))[::10]:
        assert [t["child_frame_id"] for t in tf["transforms"]] == [f"link{i}" for i in range(1, 7)] + ["probe", "probe_tip"]
        for t in tf["transforms"]:
            assert t["parent_frame_id"] == parents[t["child_frame_id"]]
        pose = tf_compose(tf["transforms"], "probe_tip")
        np.testing.assert_allclose(pose[:3, 3], [tick["O_T"][a] for a in "xyz"], atol=1e-8)
        W = tf_compose(tf["transforms"], "link4")[:3, 3]
        np.testing.assert_allclose(W, [tick["O_W"][a] for a in "xyz"], atol=1e-8)


def test_python_mcap_round_trip_and_same_schemas_as_cpp(sim_trajectory, rt_session, tmp_path):
    scenario, estimator, free, locked = sim_trajectory
    path = tmp_path / "sim.mcap"
    rings = logs.scene_rings(scenario)
    n = logs.write_mcap(path, free, rings=rings, decimation=10, comment="test", estimator=estimator)
    assert n == len(free.t) // 10
    assert assert_valid_against_schemas(path) > 0
    table = logs.read_mcap(path)
    rows = np.arange(9, len(free.t), 10)
    np.testing.assert_array_equal(table["t"], free.t[rows])  # JSON keeps every digit of a Python float
    np.testing.assert_array_equal(table["W_y"], free.O_W[rows, 1])
    np.testing.assert_array_equal(table["T_z"], free.O_T[rows, 2])
    np.testing.assert_array_equal(table["q4"], free.q_passive[rows, 0])
    np.testing.assert_array_equal(table["J_zx"], free.I_J[rows, 6])
    assert set(table["mode"]) == {"FREE"}
    assert table["events"][0][2].endswith("mode FREE")
    # the same topics and schema documents as the C++ writer
    with open(path, "rb") as f, open(rt_session[1], "rb") as g:
        ours, theirs = make_reader(f).get_summary(), make_reader(g).get_summary()
    as_dict = lambda s: {c.topic: (s.schemas[c.schema_id].name, s.schemas[c.schema_id].data) for c in s.channels.values()}  # noqa: E731
    assert as_dict(ours) == as_dict(theirs)
    with pytest.raises(ValueError, match="decimation"):
        logs.write_mcap(tmp_path / "x.mcap", free, decimation=0)


def test_csv_export_is_the_rt_csv(sim_trajectory, rt_session, tmp_path):
    path = tmp_path / "sim.csv"
    n = logs.write_csv(path, sim_trajectory[3], decimation=10, comment="exported\nfrom a test")
    lines = path.read_text().splitlines()
    assert lines[:2] == ["# exported", "# from a test"]
    rt_header = next(line for line in rt_session[0].read_text().splitlines() if not line.startswith("#"))
    assert lines[2] == rt_header == logs.CSV_HEADER
    assert len(lines) == 3 + n
    from freewrist import replay

    log = replay.read_log(path)
    rows = np.arange(9, len(sim_trajectory[3].t), 10)
    np.testing.assert_array_equal(log.O_W, sim_trajectory[3].O_W[rows])


def test_session_log_joins_runs_decimated_and_round_trips_through_mcap(sim_trajectory, tmp_path):
    s, estimator, free, locked = sim_trajectory
    session_log = logs.SessionLog(every=10, rings=logs.scene_rings(s))
    session_log.append(free)
    session_log.append(locked)
    kept = [np.asarray(free.t)[9::10], np.asarray(locked.t)[9::10]]
    assert len(session_log) == len(kept[0]) + len(kept[1])
    joined = session_log.trajectory()
    np.testing.assert_array_equal(joined.t, np.concatenate(kept))
    np.testing.assert_array_equal(joined.O_T, np.concatenate([np.asarray(free.O_T)[9::10], np.asarray(locked.O_T)[9::10]]))
    np.testing.assert_array_equal(joined.mode, np.concatenate([np.asarray(free.mode)[9::10],
                                                               np.asarray(locked.mode)[9::10]]))
    assert [len(run) for run in session_log.runs("O_W")] == [len(k) for k in kept]
    path = tmp_path / "study.mcap"
    assert logs.write_mcap(path, joined, rings=session_log.rings, decimation=1) == len(session_log)
    assert assert_valid_against_schemas(path) > 0
    back = logs.read_mcap(path)
    np.testing.assert_array_equal(back["t"], joined.t)
    np.testing.assert_array_equal(np.column_stack([back["T_x"], back["T_y"], back["T_z"]]), joined.O_T)
    np.testing.assert_array_equal(back["q4"], joined.q_passive[:, 0])
    assert list(back["mode"][:1]) == ["FREE"] and back["mode"][-1] == "LOCKED"
    scene = messages(path)["/freewrist/scene"][0][2]
    assert sorted(e["id"] for e in scene["entities"]) == sorted(f"ring/{r.name}" for r in session_log.rings)
    with pytest.raises(ValueError, match="time must increase"):
        session_log.append(free)  # a run before the last one's end
    for bad in (0, -1, 2.5, True):
        with pytest.raises(ValueError, match="every"):
            logs.SessionLog(every=bad)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_ros2_bag_round_trip(tmp_path, storage):
    rng = np.random.default_rng(1)
    t = np.arange(50) * 0.01
    q = np.asarray(fw.nominal_joints()) + 0.01 * rng.normal(size=(50, 6))
    qd = rng.normal(size=(50, 6))
    bag = tmp_path / f"bag_{storage}"
    logs.write_ros2_bag(bag, t, q, qd=qd, storage=storage)
    assert (bag / "metadata.yaml").exists()
    data = logs.read_ros2_bag(bag)
    np.testing.assert_array_equal(data["t_ns"], 1_700_000_000_000_000_000 + np.round(t * 1e9).astype(np.int64))
    for i in range(6):
        np.testing.assert_array_equal(data[f"joint{i + 1}"], q[:, i])
    with pytest.raises(ValueError, match="no sensor_msgs/msg/JointState topic /other"):
        logs.read_ros2_bag(bag, topic="/other")


def test_sample_logs_in_tests_data_are_the_writers_output():
    """tests/data/logs holds one log of each format, made by tests/data/logs/make_sample_logs.py."""
    rt_csv, rt_mcap = DATA / "rt_demo.csv", DATA / "rt_demo.mcap"
    assert assert_valid_against_schemas(rt_mcap) > 0
    assert assert_valid_against_schemas(DATA / "sim_session.mcap") > 0
    from freewrist import replay

    a, b = replay.read_log(rt_csv, resample=False), replay.read_log(rt_mcap, resample=False)
    np.testing.assert_allclose(a.O_W, b.O_W, atol=1e-9)  # the same session, two formats
    bag = replay.read_log(DATA / "ros2_joint_states")
    assert bag.format == "ros2" and bag.time_unit == "ns" and bag.kind == "joints"
    ns_deg = replay.read_log(DATA / "joints_ns_deg.csv", angle_unit="deg")
    assert ns_deg.time_unit == "ns" and ns_deg.time_unit_source == "column name"
    np.testing.assert_allclose(ns_deg.O_T, bag.O_T, atol=1e-9)  # the same joint states, exported two ways
