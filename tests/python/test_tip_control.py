"""Tip control beyond the paper, from Python: the rigid-probe model against NumPy, the identification
motion, the W travel bound, tissue-attached targets, the conditions that turn each off, bad inputs."""

import math

import numpy as np
import pytest

import freewrist as fw
from freewrist import scenarios
from freewrist.experiments import population, targeting
from freewrist.experiments.conditions import Conditions, from_flags


# ---------------------------------------------------------------- the rigid-probe model against NumPy

def numpy_tip(W0, T0, J, dW):
    """T(dW) = W0 + dW + L normalise(u0 + G dW), G = (I - u0 u0^T)(J - I) / L (written from the equation)."""
    L = np.linalg.norm(T0 - W0)
    u0 = (T0 - W0) / L
    G = (np.eye(3) - np.outer(u0, u0)) @ (J - np.eye(3)) / L
    v = u0 + G @ dW
    return W0 + dW + L * v / np.linalg.norm(v)


def numpy_jacobian(W0, T0, J, dW, h=1e-7):
    return np.column_stack([(numpy_tip(W0, T0, J, dW + h * e) - numpy_tip(W0, T0, J, dW - h * e)) / (2 * h)
                            for e in np.eye(3)])


def random_case(rng):
    W0 = rng.uniform(-0.5, 0.5, 3)
    axis = rng.normal(size=3)
    T0 = W0 + rng.uniform(0.15, 0.3) * axis / np.linalg.norm(axis)
    # J of a probe along the axis: lateral gains -(L - d) / d, coupling terms, in the base frame.
    y = axis / np.linalg.norm(axis)
    x = np.cross(y, [0.3, 0.5, 0.8])
    x /= np.linalg.norm(x)
    R_OI = np.column_stack([x, y, np.cross(x, y)])
    I_J = np.diag([rng.uniform(-1.6, -0.05), 1.0, rng.uniform(-1.6, -0.05)]) + rng.uniform(-0.1, 0.1, (3, 3))
    return W0, T0, R_OI @ I_J @ R_OI.T


def test_rigid_probe_model_matches_numpy_and_its_inverse_is_exact():
    rng = np.random.default_rng(42)
    solved = tried = 0
    for _ in range(200):
        W0, T0, J = random_case(rng)
        model = fw.RigidProbeModel(W0, T0, J)
        dW = rng.uniform(-0.02, 0.02, 3)
        np.testing.assert_allclose(model.tip(dW), numpy_tip(W0, T0, J, dW), atol=1e-13)
        np.testing.assert_allclose(model.jacobian(dW), numpy_jacobian(W0, T0, J, dW), atol=1e-6)
        target = T0 + rng.uniform(-0.01, 0.01, 3)
        linear = np.linalg.solve(J, target - T0)
        if np.linalg.norm(linear) > 0.04:
            continue
        tried += 1
        solution = model.solve(target, linear)
        if solution is not None:
            solved += 1
            np.testing.assert_allclose(numpy_tip(W0, T0, J, np.asarray(solution)), target, atol=1e-9)
    assert tried > 50 and solved >= 0.95 * tried  # the rest: a fold of a coupled J (the open loop then uses Eq. 4)


def test_rigid_probe_model_refuses_bad_input():
    with pytest.raises(ValueError, match="RigidProbeModel"):
        fw.RigidProbeModel([0, 0, 0], [0, 0, 0], np.eye(3))
    with pytest.raises(ValueError, match="RigidProbeModel"):
        fw.RigidProbeModel([0, 0, 0], [0, 0.25, 0], np.full((3, 3), np.nan))
    with pytest.raises(ValueError):
        fw.RigidProbeModel([0, 0], [0, 0.25, 0], np.eye(3))
    model = fw.RigidProbeModel([0, 0, 0], [0, 0.25, 0], np.diag([-0.25, 1.0, -0.25]))
    assert model.solve([np.nan, 0, 0], [0, 0, 0]) is None
    assert model.length_m == pytest.approx(0.25)


# ---------------------------------------------------------------- configuration

@pytest.mark.parametrize("field, value, name", [
    ("max_wrist_travel_m", math.nan, "max_wrist_travel_m"),
    ("max_wrist_travel_m", 0.0, "max_wrist_travel_m"),
    ("closed_loop_singular_value_ratio", 0.0, "closed_loop_singular_value_ratio"),
    ("closed_loop_singular_value_ratio", 1.5, "closed_loop_singular_value_ratio"),
    ("closed_loop_singular_value_ratio", math.nan, "closed_loop_singular_value_ratio"),
    ("amplitude_m", 0.003, "identification.amplitude_m"),  # more than 2 mm
    ("amplitude_m", -1e-3, "identification.amplitude_m"),
    ("max_speed_m_s", math.inf, "identification.max_speed_m_s"),
    ("cycles", 0, "identification.cycles"),
])
def test_tip_control_settings_are_checked_naming_the_field(field, value, name):
    config = fw.ControllerConfig()
    t = config.targeting
    if hasattr(t, field):
        setattr(t, field, value)
    else:
        identification = t.identification
        setattr(identification, field, value)
        t.identification = identification
    config.targeting = t
    with pytest.raises(ValueError, match=name.replace(".", r"\.")):
        config.validate()


def test_conditions_turn_each_feature_off_and_round_trip_their_flags():
    off = from_flags(["--no-identification", "--linear-open-loop", "--no-feedforward", "--no-move-hysteresis"])
    assert (off.identification, off.rigid_open_loop, off.feedforward, off.move_hysteresis) == (False,) * 4
    assert from_flags(off.cli_flags()) == off
    assert "identification motion off" in off.label() and "linear open loop" in off.label()
    assert "move hysteresis off" in off.label() and off.as_dict()["move_hysteresis"] is False
    config = off.controller_config()
    assert not config.targeting.identification.enabled
    assert config.targeting.open_loop_model == fw.OpenLoopModel.LINEAR
    assert not config.targeting.tissue_feedforward
    assert config.targeting.closed_loop_singular_value_ratio == 1.0
    shipped = Conditions().controller_config()
    assert shipped.targeting.identification.enabled and shipped.targeting.tissue_feedforward
    assert shipped.targeting.open_loop_model == fw.OpenLoopModel.RIGID_PROBE
    assert shipped.targeting.closed_loop_singular_value_ratio == fw.TargetingConfig().closed_loop_singular_value_ratio == 0.2


# ---------------------------------------------------------------- on random patients

def random_patient(seed):
    return scenarios.build(population.random_patient_data(seed), f"random patient {seed}")


@pytest.mark.parametrize("seed", [3, 11])
def test_the_identification_motion_lets_an_online_estimator_take_a_move_it_refused(seed):
    patient = random_patient(seed)
    # Kalman from a J ill-conditioned laterally (the paper's J_init / 10): refused without the motion.
    start = np.diag([-0.015, 1.0, -0.015])
    refused = targeting.make_rig(fw.KalmanEstimator(start), scenario=patient, explore_seed=None,
                                 conditions=Conditions(identification=False))
    record = targeting.move(refused, [0.002, 0.0, 0.0], "CLOSED_LOOP", 1, tolerance=0.5e-3, timeout=15.0)
    assert record.outcome == "REFUSED" and not record.identified
    rig = targeting.make_rig(fw.KalmanEstimator(start), scenario=patient, explore_seed=None)
    record = targeting.move(rig, [0.002, 0.0, 0.0], "CLOSED_LOOP", 1, tolerance=0.5e-3, timeout=15.0)
    assert record.identified and record.identification_s > 1.0
    assert record.outcome in targeting.DONE, record
    assert record.estimator_updates > 5
    s = targeting.summarize_moves([record])
    assert s["identified"] == 1 and s["identified_done"] == 1


@pytest.mark.parametrize("seed", [5, 8])
def test_a_wrong_J_ends_on_the_travel_bound_never_in_a_fault(seed):
    patient = random_patient(seed)
    J = np.asarray(patient.interaction_matrix())
    wrong = np.diag([-J[0, 0], 1.0, -J[2, 2]])  # the lateral gains with the wrong sign
    rig = targeting.make_rig(fw.FixedEstimator(wrong), scenario=patient, explore_seed=None)
    record = targeting.move(rig, [0.002, 0.0, 0.0], "CLOSED_LOOP", 1, timeout=30.0)
    assert record.outcome == "ABORTED" and record.cause == "WRIST_TRAVEL", record
    assert record.supervisor_outcome == "WRIST_TRAVEL_LIMIT"
    assert rig.session.supervisor.mode == fw.Mode.LOCKED
    limit = rig.session.supervisor.config.targeting.max_wrist_travel_m * 1e3
    assert limit < record.wrist_travel_max_mm < limit + 1.0


def test_a_tissue_attached_target_is_scored_against_the_organ_and_bad_frames_are_refused():
    rig = targeting.make_rig(targeting.paper_estimator("kalman"), scenario=random_patient(3), explore_seed=1,
                             explore_sweep_m=(0.010, 0.015))
    record = targeting.move(rig, [0.002, 0.0, 0.0], "CLOSED_LOOP", 1, tolerance=0.5e-3, timeout=15.0,
                            target_frame="TISSUE")
    assert record.target_frame == "TISSUE" and record.outcome in targeting.OUTCOMES
    if record.outcome == "ARRIVED":
        assert record.within_half_mm == (record.tissue_error_max_mm <= 0.5)
    with pytest.raises(ValueError, match="target_frame"):
        targeting.move(rig, [0.002, 0.0, 0.0], "CLOSED_LOOP", 1, target_frame="organ")
