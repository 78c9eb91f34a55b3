"""The stable experiment API (docs/experiments.md), called exactly as outside studies call it, and the
honest accounting of its records: reachability from the simulator's truth, outcomes and causes,
errors over done moves only."""

import inspect
import math
from types import SimpleNamespace

import numpy as np
import pytest

import freewrist as fw
from freewrist import scenarios
from freewrist.experiments import monte_carlo, population, targeting
from freewrist.experiments.conditions import Conditions

API_FIELDS = ("outcome", "status", "error_3d_mm", "error_mm")


def test_the_stable_names_and_signatures_are_there():
    assert list(inspect.signature(scenarios.build).parameters)[:2] == ["raw", "name"]
    assert list(inspect.signature(targeting.paper_estimator).parameters)[0] == "name"
    rig_params = inspect.signature(targeting.make_rig).parameters
    assert list(rig_params)[0] == "estimator"
    assert {"scenario", "explore_seed", "explore_sweep_m"} <= set(rig_params)
    move_params = inspect.signature(targeting.move).parameters
    assert list(move_params)[:4] == ["rig", "offset", "law", "index"] and "timeout" in move_params
    assert list(inspect.signature(targeting.return_to_centre).parameters)[0] == "rig"
    assert targeting.DEFAULT_ESTIMATOR in targeting.estimator_names()


def test_an_outside_study_runs_on_its_own_patient():
    raw = population.random_patient_data(11, tip_contact=False, breathing_amplitude_m=(0.0, 0.0005))
    patient = scenarios.build(raw, "outside study patient")
    rig = targeting.make_rig(targeting.paper_estimator("kalman"), scenario=patient, explore_seed=3,
                             explore_sweep_m=(0.010, 0.015))
    records = []
    for index, law in enumerate((fw.TipLaw.OPEN_LOOP, fw.TipLaw.CLOSED_LOOP)):
        record = targeting.move(rig, [0.002, 0.0, -0.001], law, index, timeout=15.0)
        records.append(record)
        targeting.return_to_centre(rig)
        for name in API_FIELDS:
            assert hasattr(record, name)
        assert record.outcome in targeting.OUTCOMES
        assert isinstance(record.status, str) and isinstance(record.error_3d_mm, float)
        assert record.target == index and record.law == law.name
    # This patient is an easy one (no tip contact, almost no breathing): both moves arrive.
    assert [r.outcome for r in records] == ["ARRIVED", "ARRIVED"], records
    assert records[0].reachable and records[0].unreachable_reasons == []
    assert records[0].error_3d_mm < 1.5 and records[1].error_3d_mm < 0.2
    assert records[0].error_mm <= records[0].error_3d_mm + 1e-9


@pytest.mark.parametrize("name", targeting.estimator_names())
def test_paper_estimator_accepts_every_factory_name_and_the_fixed_models(name):
    estimator = targeting.paper_estimator(name, scenario="vagina")
    J = np.asarray(estimator.J)
    assert J.shape == (3, 3) and np.all(np.isfinite(J))
    if name == "fixed-true":
        np.testing.assert_allclose(J, scenarios.load("vagina").interaction_matrix(), atol=1e-12)


def test_paper_estimator_refuses_unknown_names_and_takes_parameters():
    with pytest.raises(ValueError, match="unknown estimator 'magic'.*broyden"):
        targeting.paper_estimator("magic")
    with pytest.raises(ValueError, match="fixed-true"):
        targeting.paper_estimator("fixed-true")
    # alpha on top of the paper's: one update from the paper's J_init moves J by alpha of the residual.
    dW, dT = np.array([0.001, 0.0, 0.0]), np.array([-0.001, 0.0, 0.0])
    for alpha in (0.5, 0.05):
        est = targeting.paper_estimator("broyden", alpha=alpha)
        est.update(np.zeros(3), np.zeros(3))
        est.update(dW, dT)
        expected = -0.15 + alpha * (-1.0 - -0.15)
        assert np.asarray(est.J)[0, 0] == pytest.approx(expected, abs=1e-12)


# ---------------------------------------------------------------- reachability from the truth


def test_reachability_is_the_simulators_truth_not_the_estimators():
    # The trocar: J = diag(-0.25, 1, -0.25) exactly, so a 2 mm lateral tip move needs an 8 mm W step.
    for J in (np.diag([-0.25, 1.0, -0.25]), np.diag([-1.5, 1.0, -0.7])):
        rig = targeting.make_rig(fw.FixedEstimator(J), scenario="trocar", explore_seed=None)
        T = np.array(rig.session.supervisor.last_tick.O_T)
        reach = targeting.reachability(rig, T + rig.frame.vector_to_base([0.002, 0.0, 0.0]))
        assert reach.reachable and reach.reasons == []
        assert reach.true_min_singular_value == pytest.approx(0.25, abs=2e-3)
        threshold = fw.ControllerConfig().targeting.min_singular_value
        assert reach.true_singular_margin == pytest.approx(reach.true_min_singular_value / threshold)
        assert reach.true_wrist_step_m == pytest.approx(0.008, rel=2e-3)
        np.testing.assert_allclose(reach.true_J, np.diag([-0.25, 1.0, -0.25]), atol=3e-3)


def test_a_target_is_unreachable_when_the_true_J_is_below_the_threshold_even_if_the_estimate_is_not():
    # The vagina's true J has a smallest singular value ~0.1; with the threshold raised to 0.5 no move
    # is reachable, but a (wrong) fixed J of singular values >= 0.7 lets the supervisor accept it.
    conditions = Conditions(min_singular_value=0.5)
    rig = targeting.make_rig(fw.FixedEstimator(np.diag([-0.7, 1.0, -0.7])), scenario="vagina", explore_seed=None,
                             conditions=conditions)
    record = targeting.move(rig, [0.002, 0.0, 0.0], fw.TipLaw.OPEN_LOOP, 1, timeout=10.0)
    assert record.status == "ACCEPTED" and record.outcome in targeting.DONE
    assert not record.reachable and record.unreachable_reasons == ["TRUE_J_ILL_CONDITIONED"]
    assert record.true_min_singular_value < 0.5
    # Outside the workspace: refused by the supervisor and unreachable by the truth, for the same reason.
    targeting.return_to_centre(rig)
    record = targeting.move(rig, [0.0, 0.0, 0.09], fw.TipLaw.OPEN_LOOP, 2)
    assert record.outcome == "REFUSED" and record.cause == "REJECTED_OUTSIDE_WORKSPACE"
    assert "OUTSIDE_WORKSPACE (OUTSIDE_CONE)" in record.unreachable_reasons
    assert math.isnan(record.error_3d_mm) and math.isnan(record.error_mm)


def test_a_reachable_target_refused_for_the_estimates_conditioning_counts_as_a_refusal_among_reachable():
    rig = targeting.make_rig(fw.FixedEstimator(np.diag([-0.01, 1.0, -1.2])), scenario="trocar", explore_seed=None)
    record = targeting.move(rig, [0.001, 0.0, 0.0], "OPEN_LOOP", 4)
    # A fixed J learns nothing from the identification motion: refused for good after it.
    assert record.reachable and record.outcome == "REFUSED" and record.cause == "REJECTED_ILL_CONDITIONED"
    assert record.identified and record.status == "REJECTED_ILL_CONDITIONED"
    s = targeting.summarize_moves([record])
    assert s["refused_reachable"] == 1 and s["refusal_rate_reachable"] == 1.0 and s["done"] == 0


# ---------------------------------------------------------------- outcomes, causes, accounting


def test_a_fault_during_the_move_is_aborted_with_its_cause_not_done():
    rig = targeting.make_rig(fw.FixedEstimator(np.diag([-0.25, 1.0, -0.25])), scenario="trocar", explore_seed=None)
    t = rig.session.backend.sim_time
    rig.session.backend.inject(fw.InjectedFaultType.READ_ERROR, -1, t + 0.3, t + 0.4)
    record = targeting.move(rig, [0.003, 0.0, 0.0], fw.TipLaw.OPEN_LOOP, 1)
    assert record.outcome == "ABORTED" and record.supervisor_outcome == "FAULT"
    assert record.cause == f"FAULT ({rig.session.supervisor.fault_cause.name})" and "READ" in record.cause
    assert not record.done


@pytest.mark.parametrize("outcome, goal, cause", [
    ("ILL_CONDITIONED", [0.01, 0, 0], "ILL_CONDITIONED"),
    ("ILL_CONDITIONED", [0.07, 0, 0], "WRIST_TRAVEL"),  # the goal left the 6 cm travel bound
    ("ABORTED", [0.0, 0, 0], "MODE_CHANGE"),
    ("WRIST_TRAVEL_LIMIT", [0.0, 0, 0], "WRIST_TRAVEL"),  # the supervisor's own outcome for the bound
])
def test_abort_causes_are_told_apart(outcome, goal, cause):
    rig = SimpleNamespace(config=fw.ControllerConfig(), session=None)
    result = SimpleNamespace(outcome=SimpleNamespace(name=outcome), W_start=np.zeros(3), W_goal=np.array(goal))
    assert targeting._abort_cause(rig, result) == cause


def _row(outcome, reachable=True, error=1.0, cause="", within=False, margin=2.0):
    return {"target": 1, "outcome": outcome, "reachable": reachable, "unreachable_reasons": [] if reachable else ["X"],
            "true_singular_margin": margin,
            "cause": cause, "error_3d_mm": error, "error_3d_true_mm": error, "error_mm": error, "accuracy": 0.9,
            "duration_s": 1.0, "hold_error_max_mm": error, "tissue_error_max_mm": error, "time_to_half_mm_s": 1.0,
            "within_half_mm": within, "fallback_ticks": 0}


def test_the_summary_counts_every_move_once_and_takes_errors_over_done_moves_only():
    rows = [_row("ARRIVED", error=1.0, within=True), _row("TIMEOUT", error=3.0),
            _row("ABORTED", error=50.0, cause="ILL_CONDITIONED"), _row("ABORTED", error=60.0, cause="WRIST_TRAVEL"),
            _row("REFUSED", error=float("nan"), cause="REJECTED_ILL_CONDITIONED"),
            _row("REFUSED", reachable=False, error=float("nan"), cause="REJECTED_STEP_TOO_LARGE")]
    s = targeting.summarize_moves(rows)
    assert (s["moves"], s["reachable"], s["done"], s["aborted"], s["refused"]) == (6, 5, 2, 2, 2)
    assert s["aborted_causes"] == {"ILL_CONDITIONED": 1, "WRIST_TRAVEL": 1}
    assert s["refused_reachable"] == 1 and s["refusal_rate_reachable"] == pytest.approx(1 / 5)
    assert s["within_half_mm_reachable"] == 1 and s["within_rate_reachable"] == pytest.approx(1 / 5)
    assert s["error_3d_mm_median"] == pytest.approx(2.0) and s["error_3d_mm_max"] == pytest.approx(3.0)
    # Away from the edge: only reachable moves with a true margin >= WELL_CONDITIONED_MARGIN (1.5).
    assert targeting.WELL_CONDITIONED_MARGIN == 1.5
    edge = [_row("ARRIVED", within=True, margin=1.1), _row("ABORTED", cause="ILL_CONDITIONED", margin=1.02),
            _row("ARRIVED", within=True, margin=1.5), _row("TIMEOUT", margin=3.0),
            _row("ARRIVED", reachable=False, within=True, margin=0.5), _row("ARRIVED", within=True, margin=float("nan"))]
    s = targeting.summarize_moves(edge)
    assert (s["well_conditioned_reachable"], s["within_half_mm_well_conditioned"]) == (2, 1)
    assert (s["reachable"], s["within_half_mm_reachable"]) == (5, 3)


# ---------------------------------------------------------------- truth of the tissue's own motion


def test_organ_motion_is_the_tip_contacts_breathing_as_the_simulator_moves_it():
    s = scenarios.load("vagina")
    session = fw.SimSession(environment=s.environment)
    session.enable()
    session.run(3217)
    cervix = s.elements["cervix"]
    offset = targeting.organ_motion(s)(session.backend.sim_time)[0]
    np.testing.assert_allclose(np.asarray(cervix.rest_point) - np.asarray(cervix.creep_point), offset, atol=1e-12)
    assert np.linalg.norm(offset) > 1e-4  # mid-breath: the test is not vacuous
    off = Conditions(breathing=False).apply_to_scenario(s.data)
    assert np.all(targeting.organ_motion(scenarios.build(off, "still"))(np.linspace(0, 4, 9)) == 0.0)


def test_a_closed_loop_hold_on_a_still_trocar_is_within_and_base_and_tissue_errors_agree():
    config = monte_carlo.closed_loop_config(2.0)
    rig = targeting.make_rig(fw.FixedEstimator(np.diag([-0.25, 1.0, -0.25])), scenario="trocar", explore_seed=None,
                             config=config)
    record = targeting.move(rig, [0.002, 0.0, 0.001], "CLOSED_LOOP", 1, tolerance=0.5e-3, timeout=20.0, hold_s=2.0)
    assert record.outcome == "ARRIVED" and record.within_half_mm
    assert record.duration_s >= 2.0 and record.hold_s == 2.0
    assert record.hold_error_max_mm < 0.5 and record.hold_error_max_mm == pytest.approx(record.tissue_error_max_mm)
    # The hold error is the maximum over the window of the exact tip, never below its RMS or its end value.
    assert record.hold_error_max_mm >= record.hold_error_rms_mm and record.hold_error_max_mm >= record.error_3d_true_mm


def test_on_a_breathing_patient_a_base_frame_hold_misses_a_target_attached_to_the_organ():
    config = monte_carlo.closed_loop_config(5.0)
    rig = targeting.make_rig("fixed-true", scenario="vagina", explore_seed=None, config=config)
    record = targeting.move(rig, [0.002, 0.0, 0.0], "CLOSED_LOOP", 1, tolerance=0.5e-3, timeout=25.0, hold_s=5.0)
    amplitude = np.linalg.norm(scenarios.load("vagina").data["breathing"]["amplitude_m"]) * 1e3
    assert record.done
    # The organ moves by its breathing amplitude (peak) within 5 s (> half a 4 s period): a tip held in
    # the base frame is about that far from a point of the organ at some instant of the hold.
    assert record.tissue_error_max_mm > 0.5 * amplitude
    assert record.tissue_error_max_mm > record.hold_error_max_mm


def test_hold_errors_are_taken_over_the_last_window_only_and_within_needs_both():
    t = np.arange(0.0, 10.0, 0.001)
    target = np.array([0.1, 0.0, 0.0])
    error = np.where(t < 6.0, 2e-3, 0.3e-3)  # far off until 6 s, then 0.3 mm off
    O_T = target + error[:, None] * np.array([0.0, 0.0, 1.0])
    still = targeting.organ_motion(scenarios.load("trocar"))  # no breathing: the organ does not move
    held = targeting.hold_errors(t, O_T, target, still, 0.0, hold_s=4.0)
    assert held["hold_error_max_mm"] == pytest.approx(0.3) and held["tissue_error_max_mm"] == pytest.approx(0.3)
    assert targeting.hold_errors(t, O_T, target, still, 0.0, hold_s=4.5)["hold_error_max_mm"] == pytest.approx(2.0)
    moving = targeting.organ_motion(scenarios.load("vagina"))
    attached = targeting.hold_errors(t, O_T, target, moving, 0.0, hold_s=4.0)
    assert attached["tissue_error_max_mm"] > 1.0 and attached["hold_error_max_mm"] == pytest.approx(0.3)
    assert targeting.scored_within("ARRIVED", 0.5) and not targeting.scored_within("ARRIVED", 0.51)
    assert not targeting.scored_within("TIMEOUT", 0.1) and not targeting.scored_within("ABORTED", 0.1)


@pytest.mark.parametrize("kwargs, field", [
    ({"offset": [0.001, 0.0]}, "offset"), ({"offset": "up"}, "offset"), ({"offset": [[0.001, 0, 0]]}, "offset"),
    ({"timeout": float("inf")}, "timeout"), ({"timeout": 0.0}, "timeout"), ({"tolerance": -1e-3}, "tolerance"),
    ({"hold_s": float("nan")}, "hold_s"), ({"law": "sideways"}, "law")])
def test_hostile_move_arguments_are_refused_by_name_and_move_nothing(kwargs, field):
    rig = targeting.make_rig(fw.FixedEstimator(np.diag([-0.25, 1.0, -0.25])), scenario="trocar", explore_seed=None)
    W = np.array(rig.session.supervisor.last_tick.O_W)
    args = {"offset": [0.001, 0.0, 0.0], "law": "OPEN_LOOP", **kwargs}
    with pytest.raises(ValueError, match=field):
        targeting.move(rig, args.pop("offset"), args.pop("law"), 1, **args)
    assert rig.session.supervisor.mode == fw.Mode.LOCKED
    np.testing.assert_array_equal(rig.session.supervisor.last_tick.O_W, W)


def test_a_non_finite_target_is_a_refusal_not_a_crash():
    rig = targeting.make_rig(fw.FixedEstimator(np.diag([-0.25, 1.0, -0.25])), scenario="trocar", explore_seed=None)
    record = targeting.move(rig, [np.nan, 0.0, 0.0], "OPEN_LOOP", 1)
    assert record.outcome == "REFUSED" and record.cause == "REJECTED_INVALID" and not record.reachable
    assert math.isnan(record.error_3d_mm)


def test_make_rig_refuses_bad_arguments_by_name():
    with pytest.raises(ValueError, match="explore_sweep_m"):
        targeting.make_rig("kalman", scenario="trocar", explore_sweep_m=(0.02, 0.01))
    with pytest.raises(ValueError, match="unknown estimator"):
        targeting.make_rig("oracle", scenario="trocar")
    with pytest.raises(ValueError, match="uterus"):
        targeting.make_rig("kalman", scenario="uterus")
