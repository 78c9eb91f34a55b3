"""The C++ tick equals an independent NumPy implementation of it, tick for tick."""

import numpy as np

import freewrist as fw
from numpy_tick import NumpyLockedTick


def test_cpp_locked_tick_equals_numpy_reference():
    model, config = fw.ApolloModel(), fw.ControllerConfig()
    backend = fw.ScriptedBackend()
    supervisor = fw.Supervisor(backend, model, config)
    q0 = fw.nominal_active_joints()
    qp = fw.nominal_joints()[3:]
    backend.script(q_active=q0, q_passive=qp)
    assert supervisor.enable(0.0) == fw.CommandStatus.ACCEPTED
    first = supervisor.last_tick
    reference = NumpyLockedTick(model, config, q0, first.O_W_setpoint, first.tau_command)

    rng = np.random.default_rng(5)
    q = q0.copy()
    limited_ticks = 0
    for k in range(1, 2001):
        q = q + rng.normal(scale=2e-4, size=3)  # an arm wandering around the set-point
        passive = qp + rng.normal(scale=1e-3, size=3)  # the wrist jittering (below the encoder-jump bound)
        backend.script(q_active=q, q_passive=passive)
        supervisor.tick(k * 1e-3)
        tau_ref, W_ref, T_ref = reference.tick(q, passive, 1e-3)
        record = supervisor.last_tick
        assert supervisor.mode == fw.Mode.LOCKED, supervisor.fault_cause
        np.testing.assert_allclose(record.O_W, W_ref, atol=1e-14)
        np.testing.assert_allclose(record.O_T, T_ref, atol=1e-14)
        np.testing.assert_allclose(record.tau_command, tau_ref, atol=1e-10, rtol=0)
        np.testing.assert_allclose(backend.last_command, tau_ref, atol=1e-10, rtol=0)
        limited_ticks += reference.limited
    # The walk is wild enough that the rate limiter and the anti-windup were exercised too.
    assert limited_ticks > 10


def test_scripted_backend_reports_derived_or_scripted_drive_velocity():
    backend = fw.ScriptedBackend()
    assert backend.configure() == fw.HalStatus.OK
    q0 = fw.nominal_active_joints()
    backend.script(q_active=q0, qd_active=[9.0, 9.0, 9.0])
    assert backend.read(0.0)[0] == fw.HalStatus.OK
    backend.script(q_active=q0 + [0.001, 0.0, -0.002])
    status, state = backend.read(0.001)
    assert status == fw.HalStatus.OK
    np.testing.assert_allclose(state.qd_active, [1.0, 0.0, -2.0], atol=1e-9)  # derived, the scripted 9s ignored
    backend.derive_velocity = False
    status, state = backend.read(0.002)
    np.testing.assert_array_equal(state.qd_active, [9.0, 9.0, 9.0])
