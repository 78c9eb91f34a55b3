"""bench/report.py builds one table from the C++ benchmarks' JSON and the
Python figures: speed-ups are reference / measured for times and measured /
reference for rates, targets are judged on the figures, and a missing
comparator (no Pinocchio build) reads n/a instead of failing. No timing is
measured here: the records are made up."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
import report  # noqa: E402


def record(ns=None, **counters):
    r = {"real_time": ns if ns is not None else 1.0, "time_unit": "ns"}
    r.update(counters)
    return r


PY = {
    "numpy_tick_median_ns": 300e3, "py_four_calls_ns": 2000.0, "numpy_kinematics_ns": 250e3,
    "py_pin_four_calls_ns": 2500.0, "py_reconstruct_samples_per_s": 9e6, "numpy_reconstruct_samples_per_s": 2e4,
    "py_update_call_ns": 800.0, "py_wrist_position_ns": 400.0, "batch_tip_positions_ns": 120.0,
    "loop_tip_position_ns": 800.0, "py_kinematics_call_ns": 900.0,
}
# Bindings slower than Pinocchio's, and 9.5 us of overhead on a 5 us call.
PY_SLOW = dict(PY, py_four_calls_ns=3000.0, py_wrist_position_ns=14500.0)


def cpp(fast: bool):
    scale = 1.0 if fast else 100.0
    pin = {}
    for key, ours, theirs in [("WristPosition", 50, 90), ("TipPosition", 90, 160), ("WristJacobian", 60, 150),
                              ("GravityTorque", 60, 210), ("MassMatrix", 190, 130), ("CoriolisTorque", 170, 360)]:
        pin[f"Ours_{key}"] = record(ours * scale)
        pin[f"Pinocchio_{key}"] = record(theirs)
    return {
        "core": {"BM_WristPosition": record(50)},
        "rt": {"BM_TickDistribution_Controller/iterations:1": record(median_ns=400 * scale, p99_ns=700 * scale,
                                                                   p999_ns=900, max_ns=3e5)},
        "estimation": {"BM_Update_Broyden": record(30 * scale),
                       "BM_Reconstruct_Broyden/1048576": record(items_per_second=13e6 / scale)},
        "tissue": {}, "cia402": {},
        "session": {"BM_SessionTissueWithEstimator": record(sim_s_per_wall_s=550 / scale)},
        "pin": pin,
    }


def test_every_target_is_judged_on_its_figure():
    fast = report.build_table(cpp(True), PY).as_json()
    judged = {r["what"]: r["met"] for r in fast if r["met"] is not None}
    assert len(judged) == 8 and all(judged.values())
    assert judged["our bindings vs Pinocchio's"] and judged["  overhead per call"]
    slow = report.build_table(cpp(False), PY_SLOW).as_json()
    assert [r["met"] for r in slow if r["met"] is not None] == [False] * 8


def test_speed_ups_read_the_same_way_for_times_and_rates():
    rows = {r["what"]: r for r in report.build_table(cpp(True), PY).as_json()}
    assert rows["W (wrist_position)"]["ratio"] == 90 / 50                      # time: reference / measured
    assert rows["W + T + J_W + gravity"]["ratio"] == (90 + 160 + 150 + 210) / (50 + 90 + 60 + 60)
    assert rows["Broyden through Python (freewrist.reconstruct)"]["ratio"] == 9e6 / 2e4  # rate: measured / reference
    text = report.build_table(cpp(True), PY).render()
    assert text.splitlines()[0] == "| what | measured | reference | speed-up | target | met |"


def test_without_pinocchio_its_columns_read_na():
    data = cpp(True)
    data["pin"] = {}
    data["core"].update({f"BM_{k}": record(60) for k in ("TipPosition", "WristJacobian", "GravityTorque")})
    table = report.build_table(data, dict(PY, py_pin_four_calls_ns=None))
    assert "Pinocchio not built" in table.render()
    assert all(r["what"] != "W + T + J_W + gravity" for r in table.as_json())


def sweep_figures(dask_tps: float, gap: float, same: bool = True) -> dict:
    side = {"throughput_tasks_s": 1.0, "gap_over_own": 0.001, "e2e_overhead_over_own": 0.02, "task_own_s_mean": 1.5,
            "startup_s": 2.0, "worker_rss_mb": [(100.0, 101.0, 6), (100.0, 103.0, 6)]}
    dask = dict(side, throughput_tasks_s=dask_tps, gap_over_own=gap)
    return {"tasks": 12, "local": side, "dask": dask, "dask_over_local_throughput": dask_tps, "same_rows": same}


def test_the_sweep_targets_are_judged_on_their_figures():
    rows = {r["what"]: r for r in report.build_table(cpp(True), PY, sweep_figures(0.95, 0.01)).as_json()}
    assert rows["Dask LocalCluster: tasks/s (start-up included)"]["met"] is True
    assert rows["Dask LocalCluster: tasks/s (start-up included)"]["ratio"] == 0.95
    assert rows["Dask: idle gap per task on a worker / the task's own time"]["met"] is True
    assert rows["Dask: worker RSS growth, first to last task"]["value"] == 3.0
    slow = {r["what"]: r for r in report.build_table(cpp(True), PY, sweep_figures(0.85, 0.06, False)).as_json()}
    assert slow["Dask LocalCluster: tasks/s (start-up included)"]["met"] is False
    assert slow["Dask: idle gap per task on a worker / the task's own time"]["met"] is False
    assert slow["rows identical (local pool, Dask)"]["met"] is False
    # without the sweep's figures, no sweep rows (and the six C++/Python targets as before)
    assert not [r for r in report.build_table(cpp(True), PY).as_json() if "Dask" in r["what"]]
