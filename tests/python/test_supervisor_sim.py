"""The paper's LOCKED and FREE behaviours, run through the batch API (C++ loop)."""

import numpy as np
import pytest

import freewrist as fw


@pytest.fixture
def session():
    s = fw.SimSession()
    assert s.enable() == fw.CommandStatus.ACCEPTED
    assert s.supervisor.mode == fw.Mode.LOCKED
    return s


def test_batch_run_returns_one_row_per_tick(session):
    tr = session.run(250)
    assert len(tr) == 250
    for name in ["q_active", "qd_filtered", "q_passive", "O_W", "O_T", "O_W_setpoint", "tau_command", "O_W_true"]:
        assert getattr(tr, name).shape == (250, 3), name
    np.testing.assert_allclose(np.diff(tr.t), session.period, rtol=1e-9)
    assert session.time == pytest.approx(0.25)
    # The recorded tip is the kinematics of the recorded joints (the very same C++ code).
    kin = fw.Kinematics()
    np.testing.assert_allclose(tr.O_T, kin.tip_positions(np.hstack([tr.q_active, tr.q_passive])), atol=1e-15)


def test_locked_holds_and_resists_a_push_softly_with_zero_static_error(session):
    W_set = session.run(10).O_W_setpoint[-1]
    tr = session.run(8000, np.array([0.0, 0.0, -5.0]))
    error = np.linalg.norm(tr.O_W_true - W_set, axis=1)
    assert 5e-3 < error.max() < 20e-3          # soft: millimetres under 5 N
    assert error[-1000:].max() < 1e-4          # integral: back below 0.1 mm with the push still on
    assert np.all(tr.status != int(fw.TickStatus.FAULT))


def test_free_does_not_fall_or_drift_and_yields(session):
    assert session.supervisor.request_mode(fw.Mode.FREE) == fw.CommandStatus.ACCEPTED
    W0 = session.backend.true_wrist_position.copy()
    still = session.run(5000)
    assert np.linalg.norm(still.O_W_true - W0, axis=1).max() < 1e-3
    push = np.zeros((1000, 3))
    push[:, 1] = 2.0
    session.run(1000, push)
    assert session.backend.true_wrist_position[1] - W0[1] > 0.01


def test_per_tick_force_profile_and_shape_errors(session):
    with pytest.raises(ValueError, match="external force must have 0, 1 or n_ticks"):
        session.run(10, np.zeros((5, 3)))
    with pytest.raises(ValueError):
        session.run(10, np.zeros(4))
    with pytest.raises(ValueError, match="finite"):
        session.run(10, [np.nan, 0, 0])
    with pytest.raises(ValueError):
        session.run(-1)
    profile = np.zeros((20, 3))
    profile[10:, 2] = 1.0
    tr = session.run(20, profile)
    np.testing.assert_array_equal(tr.O_external_force, profile)


def test_hostile_goals_never_give_a_non_finite_or_over_limit_torque(session):
    limits = fw.ApolloModel().joint_torque_max[:3]
    session.supervisor.request_mode(fw.Mode.ADJUSTMENT)
    for goal in [[1e300, 0, 0], [0, -1e308, 0], [5e-324, 0, 0], [1.0, 1.0, 1.0]]:
        assert session.supervisor.set_wrist_goal(goal) == fw.CommandStatus.ACCEPTED
        tr = session.run(300)
        assert np.isfinite(tr.tau_command).all()
        assert (np.abs(tr.tau_command) <= limits + 1e-12).all()
    for bad in [[np.nan, 0, 0], [np.inf, 0, 0]]:
        assert session.supervisor.set_wrist_goal(bad) == fw.CommandStatus.REJECTED_INVALID
    with pytest.raises(ValueError):
        session.supervisor.set_wrist_goal([0, 0])


def test_hostile_pushes_never_give_a_non_finite_or_over_limit_torque(session):
    limits = fw.ApolloModel().joint_torque_max[:3]
    rng = np.random.default_rng(0)
    for mode in [fw.Mode.LOCKED, fw.Mode.FREE, fw.Mode.ADJUSTMENT]:
        session.supervisor.request_mode(mode)
        forces = rng.normal(scale=200.0, size=(500, 3))  # violent, random shoves
        tr = session.run(500, forces)
        assert np.isfinite(tr.tau_command).all()
        assert (np.abs(tr.tau_command) <= limits + 1e-12).all()


def test_fault_latches_and_needs_recover(session):
    session.run(10)
    session.backend.signal_error()                  # the drive reports an error
    tr = session.run(5)
    assert session.supervisor.mode == fw.Mode.FAULT
    assert session.supervisor.fault_cause == fw.FaultCause.BACKEND_READ_ERROR
    assert np.all(tr.tau_command == 0.0) and session.backend.brakes_engaged
    assert session.supervisor.request_mode(fw.Mode.LOCKED) == fw.CommandStatus.REJECTED_IN_FAULT
    assert session.supervisor.recover(session.time) == fw.CommandStatus.ACCEPTED
    assert session.supervisor.mode == fw.Mode.DISABLED
    assert session.enable() == fw.CommandStatus.ACCEPTED
    assert session.run(10).status[-1] == int(fw.TickStatus.OK)


def test_controller_model_error_is_simulated():
    plant = fw.SimBackendConfig()
    plant.plant_model = fw.ApolloModel()
    plant.plant_model.probe.mass_kg += 0.1  # a 0.7 kg passive mass where the controller's model says 0.6
    s = fw.SimSession(plant, fw.ApolloModel())
    s.enable()
    W_set = s.run(1).O_W_setpoint[-1]
    tr = s.run(6000)
    # LOCKED's integral absorbs a 0.1 kg gravity model error.
    assert np.linalg.norm(tr.O_W_true[-1] - W_set) < 1e-4
