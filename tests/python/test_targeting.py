"""Tip targeting from Python: refusals, the paper's protocols on the simulator, the report."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import freewrist as fw
from freewrist import logs
from freewrist.cli import main
from freewrist.experiments import monte_carlo, targeting
from freewrist.experiments.conditions import Conditions


def test_refusals_have_a_status_and_the_robot_holds():
    # Refused at once: the identification motion off (tests/python/test_tip_control.py has it on).
    rig = targeting.make_rig(fw.FixedEstimator(np.diag([-1.2, 1.0, -1.2])), explore_seed=None,
                             conditions=Conditions(identification=False))
    sup = rig.session.supervisor
    W_locked = np.array(sup.last_tick.O_W_setpoint)
    T = np.array(sup.last_tick.O_T)
    assert sup.start_tip_move([np.nan, 0, 0]) == fw.CommandStatus.REJECTED_INVALID
    assert sup.start_tip_move(T + rig.frame.vector_to_base([0.0, 0.0, 0.09])) == \
        fw.CommandStatus.REJECTED_OUTSIDE_WORKSPACE
    assert sup.last_workspace_check == fw.WorkspaceCheck.OUTSIDE_CONE
    sup.attach_estimator(fw.FixedEstimator(np.diag([-0.01, 1.0, -1.2])))
    assert sup.start_tip_move(T + rig.frame.vector_to_base([0.001, 0, 0])) == \
        fw.CommandStatus.REJECTED_ILL_CONDITIONED
    with pytest.raises(ValueError):
        sup.start_tip_move([0.0, 0.0])
    assert sup.mode == fw.Mode.LOCKED
    tr = rig.session.run(1000)
    # Still LOCKED at the same set-point: the refusals moved nothing.
    np.testing.assert_array_equal(tr.O_W_setpoint, np.repeat(W_locked[None, :], 1000, axis=0))
    assert np.all(tr.mode == int(fw.Mode.LOCKED))


def test_supervisor_shares_ownership_of_the_estimator():
    session = fw.SimSession()
    session.enable()
    session.supervisor.attach_estimator(fw.BroydenEstimator(np.diag([-0.3, 1.0, -0.3])))  # no Python name kept
    import gc
    gc.collect()
    session.supervisor.request_mode(fw.Mode.ADJUSTMENT)
    session.supervisor.set_wrist_goal(session.supervisor.last_tick.O_W + np.array([0.0, 0.01, 0.0]))
    tr = session.run(2000)  # the estimator still runs (no dangling pointer)
    assert session.supervisor.estimator_updates > 10
    assert np.isfinite(tr.I_J).all()


@pytest.fixture(scope="module")
def study():
    return targeting.run_targeting_study(rounds=3, show_progress=False)


def test_broyden_open_loop_accuracy_beats_the_fixed_rcm(study):
    f11 = study["figure11"]
    assert set(f11) == {"fixed-rcm", "broyden", targeting.DEFAULT_ESTIMATOR}
    assert f11["broyden"]["summary"]["all"]["done"] == 24
    assert f11["fixed-rcm"]["summary"]["all"]["done"] == 24
    assert f11["broyden"]["summary"]["all"]["accuracy_percent"] > f11["fixed-rcm"]["summary"]["all"]["accuracy_percent"]
    for move in f11["broyden"]["moves"]:
        assert move["outcome"] == "ARRIVED" and move["reachable"]
        # the paper's error vs the full 3-D error (which includes the axial part)
        assert move["error_3d_mm"] >= move["error_mm"] - 1e-9
        # measured and exact tips agree to encoder resolution
        assert abs(move["error_3d_mm"] - move["error_3d_true_mm"]) < 0.05
    distances = {m["target"]: np.hypot(m["desired_mm"][0], m["desired_mm"][2]) for m in f11["broyden"]["moves"]}
    assert distances[1] == pytest.approx(20.0) and distances[5] == pytest.approx(20.0 * math.sqrt(2))


def test_table2_alam_beats_the_constant_j(study):
    t2 = study["table2"]
    assert t2["alam"]["summary"]["all"]["done"] == 4
    assert t2["alam"]["summary"]["all"]["error_mm_mean"] < t2["fixed-0.8"]["summary"]["all"]["error_mm_mean"]


def test_closed_loop_reaches_a_tenth_of_a_millimetre_and_the_updated_j_is_faster():
    results = targeting.run_closed_loop_study(show_progress=False)
    for move in results["broyden"]["moves"]:
        assert move["outcome"] == "ARRIVED"
        assert move["error_3d_mm"] < 0.1
    assert results["speedup"] > 2.0
    assert len(results["broyden"]["centres"]) > 10


def test_monte_carlo_is_seeded_and_parallel_runs_equal_serial_ones():
    a = monte_carlo.run_monte_carlo(patients=2, seed=3, estimators=["kalman", "fixed-nominal"], workers=2,
                                    show_progress=False)
    b = monte_carlo.run_monte_carlo(patients=2, seed=3, estimators=["kalman", "fixed-nominal"], workers=1,
                                    show_progress=False)
    assert targeting._jsonable(a["records"]) == targeting._jsonable(b["records"])  # NaN as None: NaN != NaN
    s = a["summary"]["OPEN_LOOP"]["fixed-nominal"]
    assert s["moves"] == 16 and s["done"] + s["aborted"] + s["refused"] == 16
    other = monte_carlo.run_monte_carlo(patients=2, seed=4, estimators=["fixed-nominal"], workers=1,
                                        show_progress=False)
    assert other["records"][0]["true_J"] != a["records"][0]["true_J"]


def test_monte_carlo_accounts_for_every_move_and_its_boxes_show_their_n(tmp_path):
    mc = monte_carlo.run_monte_carlo(patients=2, seed=5, estimators=["broyden", "kalman"], workers=2,
                                     show_progress=False, laws=monte_carlo.LAWS)
    for law in monte_carlo.LAWS:
        for name in ("broyden", "kalman"):
            rows = [r for r in mc["records"] if r["law"] == law and r["estimator"] == name]
            s = mc["summary"][law][name]
            assert s["moves"] == len(rows) == 16
            assert s["done"] + s["aborted"] + s["refused"] == 16
            assert s["reachable"] == sum(r["reachable"] for r in rows)
            done = [r["error_3d_mm"] for r in rows if r["outcome"] in targeting.DONE]
            assert s["done"] == len(done)
            if done:
                assert s["error_3d_mm_median"] == pytest.approx(float(np.median(done)))
            for r in rows:
                assert r["outcome"] in targeting.OUTCOMES
                assert bool(r["cause"]) == (r["outcome"] in ("ABORTED", "REFUSED"))
    fig = monte_carlo.plot_monte_carlo(mc, tmp_path / "mc.png")
    assert (tmp_path / "mc.png").exists()
    for law, ax in zip(mc["laws"], fig.axes):
        drawn = [tick.get_text() for tick in ax.get_xticklabels()]
        assert drawn == [f"{name}\nn = {mc['summary'][law][name]['done']}" for name in mc["estimators"]]
    text = monte_carlo.monte_carlo_markdown(mc)
    assert "closed loop at T" in text and "within 0.5 mm / reachable" in text and "refused / reachable" in text


def test_monte_carlo_runs_on_the_random_population_and_under_ablations():
    mc = monte_carlo.run_monte_carlo(patients=1, seed=2, estimators=["kalman"], workers=1, show_progress=False,
                                     population="random", conditions=Conditions(breathing=False, creep=False))
    assert mc["records"][0]["population"] == "random"
    assert "--population random" in monte_carlo.command_line(mc) and "--no-breathing" in monte_carlo.command_line(mc)
    with pytest.raises(ValueError, match="population"):
        monte_carlo.run_monte_carlo(patients=1, population="uterus", show_progress=False)
    with pytest.raises(ValueError, match="patients"):
        monte_carlo.run_monte_carlo(patients=0, show_progress=False)


def test_patients_differ_but_stay_valid_scenarios():
    from freewrist import scenarios
    Js = [np.array(scenarios.build(monte_carlo.patient_scenario_data(s), f"p{s}").interaction_matrix())
          for s in range(3)]
    assert np.std([J[0, 0] for J in Js]) > 0.005
    for J in Js:
        assert -0.5 < J[0, 0] < 0 and abs(J[1, 1] - 1.0) < 0.05


def test_progress_bar_is_shown(capsys):
    targeting.run_closed_loop_study(targets=(1,), show_progress=True, models=("broyden", "fixed-rcm"))
    err = capsys.readouterr().err
    assert "closed loop" in err and "2/2" in err


def test_targeting_cli_writes_its_outputs(tmp_path, capsys):
    assert main(["targeting", "--rounds", "1", "--estimator", "broyden", "--no-breathing", "--out", str(tmp_path),
                 "--mcap"]) == 0
    out = capsys.readouterr().out
    assert "Figure 11" in out and "conditions: breathing off" in out
    assert (tmp_path / "figure11_targeting.png").stat().st_size > 1000
    assert (tmp_path / "scene3d_targeting.png").stat().st_size > 1000
    assert (tmp_path / "targeting.json").exists()
    names = sorted(p.name for p in (tmp_path / "mcap").iterdir())
    assert names == ["figure11_broyden.mcap", "table2_broyden.mcap"]  # --estimator: that model alone
    assert all(f"MCAP log: {tmp_path / 'mcap' / name}" in out for name in names)
    document = json.loads((tmp_path / "targeting.json").read_text())
    for protocol, moves in (("figure11", 8), ("table2", 4)):
        log = logs.read_mcap(tmp_path / "mcap" / f"{protocol}_broyden.mcap")
        records = document[protocol]["broyden"]["moves"]
        assert len(records) == moves
        for m in records:  # every move's span is in its session's log, at 100 Hz
            inside = np.count_nonzero((log["t"] >= m["t_start_s"]) & (log["t"] <= m["t_start_s"] + m["duration_s"]))
            assert inside >= 0.9 * 100 * m["duration_s"] - 1, (protocol, m["target"], inside, m["duration_s"])
        assert np.all(np.diff(log["t"]) > 0)


def test_closed_loop_study_logs_each_models_session_and_draws_its_scene_in_3d(tmp_path):
    results = targeting.run_closed_loop_study(targets=(1, 5), show_progress=False, models=("broyden", "fixed-rcm"),
                                              mcap_dir=tmp_path / "mcap")
    assert sorted(Path(p).name for p in results["mcap"]) == ["closed_loop_broyden.mcap", "closed_loop_fixed-rcm.mcap"]
    for name in ("broyden", "fixed-rcm"):
        log = logs.read_mcap(tmp_path / "mcap" / f"closed_loop_{name}.mcap")
        for m in results[name]["moves"]:
            span = (log["t"] >= m["t_start_s"]) & (log["t"] <= m["t_start_s"] + m["duration_s"])
            assert np.count_nonzero(span) >= 0.9 * 100 * m["duration_s"] - 1
            # where the move ended, the logged tip is the one the record scores (100 Hz: within 10 ms of the end)
            end = np.flatnonzero(span)[-1]
            T_end = np.array([log["T_x"][end], log["T_y"][end], log["T_z"][end]])
            Td = np.array([log["Td_x"][end], log["Td_y"][end], log["Td_z"][end]])
            assert abs(np.linalg.norm(T_end - Td) * 1e3 - m["error_3d_mm"]) < 0.05
    scene = results["scene"]
    assert scene["model"] == "broyden" and scene["scenario"] == targeting.CLOSED_LOOP_SCENARIO
    W = np.asarray(scene["O_W"])
    gaps = np.flatnonzero(np.all(np.isnan(W), axis=1))
    assert len(gaps) == 1  # one NaN row between the two moves: the return to the centre is not drawn
    assert np.isfinite(W[gaps[0] + 1:]).all() and np.isfinite(W[:gaps[0]]).all()
    assert len(scene["rings"]) >= 1 and np.isfinite(np.asarray(scene["O_centre"], float)).any()
    # each move's target, where its error is measured from (the logged T at the end of the move)
    moves = results["broyden"]["moves"]
    assert np.asarray(scene["O_target"]).shape == (2, 3)
    T_end = np.asarray(scene["O_T"])[-1]  # the last move's last kept tick (10 Hz)
    assert abs(np.linalg.norm(T_end - scene["O_target"][1]) * 1e3 - moves[1]["error_3d_mm"]) < 0.1
    figure = targeting.plot_scene(scene)
    assert [ax.name for ax in figure.axes] == ["3d", "3d"]
    figures = targeting.write_closed_loop(results, tmp_path)
    assert [p.name for p in figures] == ["figure13_closed_loop.png", "scene3d_closed_loop.png"]
    assert all(p.stat().st_size > 1000 for p in figures)


def test_the_monte_carlo_takes_the_true_J_of_each_patient():
    mc = monte_carlo.run_monte_carlo(patients=1, seed=6, estimators=["fixed-true"], workers=1, show_progress=False)
    rows = mc["records"]
    from freewrist import scenarios
    J = scenarios.build(monte_carlo.patient_data(rows[0]["patient"]), "p").interaction_matrix()
    np.testing.assert_allclose(rows[0]["J_start"], J, atol=1e-12)  # the patient's own J, not the average's
    np.testing.assert_allclose(rows[0]["J_start"], rows[0]["true_J"], atol=1e-12)
    # With estimator parameters (r_eps here) it is still each patient's own J.
    tuned = monte_carlo.patient_moves(rows[0]["patient"], "fixed-true", estimator_params={"r_eps": 2e-4},
                                      targets=[1])
    np.testing.assert_allclose(tuned[0]["J_start"], J, atol=1e-12)


def test_a_study_mcap_log_that_fails_to_write_leaves_no_file(tmp_path, monkeypatch):
    def fails_half_way(path, *args, **kwargs):
        Path(path).write_bytes(b"\x89MCAP0\r\n")  # a header, then the disk fills
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(logs, "write_mcap", fails_half_way)
    with pytest.raises(OSError, match="No space"):
        targeting._write_mcap(logs.SessionLog(), tmp_path / "mcap" / "x.mcap", "test")
    assert list((tmp_path / "mcap").iterdir()) == []


def test_the_monte_carlo_boxes_draw_a_law_without_a_done_move(tmp_path):
    mc = {"laws": ["OPEN_LOOP"], "estimators": ["broyden"], "patients": 1, "population": "vagina",
          "records": [{"law": "OPEN_LOOP", "estimator": "broyden", "outcome": "ABORTED", "error_3d_mm": 4.2}]}
    fig = monte_carlo.plot_monte_carlo(mc, tmp_path / "mc.png")  # every move aborted: no box, no log axis
    assert fig.axes[0].get_xticklabels()[0].get_text() == "broyden\nn = 0"
    assert (tmp_path / "mc.png").stat().st_size > 1000
