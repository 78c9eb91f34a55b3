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
    "py_update_call_ns": 800.0, "py_wrist_position_ns": 500.0, "batch_tip_positions_ns": 120.0,
    "loop_tip_position_ns": 800.0,
}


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
    assert len(judged) == 6 and all(judged.values())
    slow = report.build_table(cpp(False), PY).as_json()
    assert [r["met"] for r in slow if r["met"] is not None] == [False] * 6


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
