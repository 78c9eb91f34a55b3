"""Property-based tests (hypothesis): hostile inputs to every public entry point
never crash the process, never give a non-finite or over-limit torque, never
corrupt an estimator's state; and a stateful test drives the supervisor through
every mode against every event."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

import freewrist as fw

HOSTILE_FLOATS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 5e-324, -5e-324, 1e308, -1e308, 0.0, -0.0]),
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.floats(min_value=-10.0, max_value=10.0),
)
SETTINGS = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
TORQUE_LIMITS = np.array(fw.ApolloModel().joint_torque_max[:3])


def hostile_arrays(min_len=0, max_len=7):
    """Arrays of any shape (0-D to 2-D), hostile values and varied dtypes, or non-arrays."""
    shapes = st.one_of(st.just(()), st.tuples(st.integers(min_len, max_len)),
                       st.tuples(st.integers(0, 4), st.integers(0, 7)))
    numeric = st.builds(lambda shape, seed, dtype: _fill(shape, seed, dtype), shapes, st.integers(0, 2**32 - 1),
                        st.sampled_from(["float64", "float32", "int64", "bool", "complex128"]))
    junk = st.sampled_from([None, "abc", b"xyz", [1, "a", 3], {"a": 1}, object()])
    return st.one_of(numeric, junk, st.lists(HOSTILE_FLOATS, min_size=min_len, max_size=max_len))


def _fill(shape, seed, dtype):
    rng = np.random.default_rng(seed)
    pool = np.array([math.nan, math.inf, -math.inf, 5e-324, 1e308, -1e308, 0.0, 1.0, -0.3, 2.5])
    values = pool[rng.integers(0, len(pool), size=shape)] if shape else pool[rng.integers(0, len(pool))]
    with np.errstate(all="ignore"):
        return np.asarray(values).astype(dtype)


def call_safely(fn, *args):
    """A bad argument is a clear Python exception, never a crash."""
    try:
        return fn(*args)
    except (ValueError, TypeError, OverflowError):
        return None


KIN = fw.Kinematics()


@SETTINGS
@given(hostile_arrays())
def test_kinematics_entry_points_never_crash(q):
    for name in ["wrist_position", "tip_position", "probe_axis", "wrist_jacobian", "wrist_jacobian_condition",
                 "gravity_torque", "mass_matrix", "wrist_positions", "tip_positions"]:
        call_safely(getattr(KIN, name), q)
    call_safely(KIN.frame, 4, q)
    call_safely(KIN.passive_angles_for_axis, q, q)
    call_safely(KIN.coriolis_torque, q, q)


@SETTINGS
@given(hostile_arrays(), hostile_arrays())
def test_estimators_never_crash_and_their_state_stays_sane(dW, dT):
    for estimator in [fw.FixedEstimator(np.diag([-0.3, 1, -0.3])), fw.BroydenEstimator(np.diag([-0.3, 1, -0.3])),
                      fw.AdaptiveLeverArmEstimator(np.diag([-0.3, 1, -0.3])),
                      fw.RlsEstimator(np.diag([-0.3, 1, -0.3])), fw.KalmanEstimator(np.diag([-0.3, 1, -0.3])),
                      fw.LeakyBroydenEstimator(np.diag([-0.3, 1, -0.3])), fw.FulcrumEstimator(np.diag([-0.3, 1, -0.3]))]:
        before = np.array(estimator.J)
        status = call_safely(estimator.update, dW, dT)
        after = np.array(estimator.J)
        assert np.isfinite(after).all()
        if status in (fw.EstimatorStatus.REJECTED, fw.EstimatorStatus.REVERTED) or status is None:
            np.testing.assert_array_equal(after, before)  # nothing entered the state
        call_safely(estimator.update_absolute, dW, dT)
        assert np.isfinite(np.array(estimator.J)).all()
        assert np.isfinite(np.array(estimator.safe_inverse())).all()


@SETTINGS
@given(st.lists(st.tuples(HOSTILE_FLOATS, HOSTILE_FLOATS, HOSTILE_FLOATS), min_size=1, max_size=40))
def test_reconstruction_of_hostile_logs_never_crashes(rows):
    W = np.array(rows, dtype=float)
    T = W[::-1].copy()
    result = call_safely(fw.reconstruct, fw.BroydenEstimator(np.diag([-0.3, 1, -0.3])), W, T)
    if result is not None:
        assert np.asarray(result.J_history).shape[0] == len(rows)
        assert np.isfinite(np.asarray(result.J_history)).all()


@SETTINGS
@given(hostile_arrays(), hostile_arrays())
def test_frames_models_and_workspace_reject_bad_input_clearly(a, b):
    call_safely(fw.InsertionFrame.from_probe_axis, a)
    call_safely(fw.InsertionFrame.from_points, a, b)
    call_safely(lambda: fw.ApolloModel(probe_tip_in_frame6=a))
    call_safely(lambda: fw.ApolloModel(link_masses=a))
    call_safely(fw.TargetingWorkspace().check, a)
    call_safely(fw.WristSpringEnvironment, a, b, np.eye(3))


@SETTINGS
@given(st.lists(st.tuples(st.sampled_from(["q", "qp", "tau"]), st.integers(0, 2), HOSTILE_FLOATS),
                min_size=1, max_size=30),
       st.sampled_from([fw.Mode.FREE, fw.Mode.LOCKED, fw.Mode.ADJUSTMENT]))
def test_hostile_readings_never_give_a_bad_torque(events, mode):
    backend = fw.ScriptedBackend()
    sup = fw.Supervisor(backend)
    assert sup.enable(0.0) == fw.CommandStatus.ACCEPTED
    sup.request_mode(mode)
    state = {"q": np.array(fw.nominal_active_joints()), "qp": np.array(fw.nominal_joints()[3:]), "tau": np.zeros(3)}
    for k, (field, index, value) in enumerate(events, start=1):
        state[field][index] = value
        backend.script(q_active=state["q"], q_passive=state["qp"], tau_active=state["tau"])
        sup.tick(k * 1e-3)
        tau = np.asarray(sup.last_tick.tau_command)
        assert np.isfinite(tau).all() and (np.abs(tau) <= TORQUE_LIMITS + 1e-12).all()
        sent = np.asarray(backend.last_command)
        assert np.isfinite(sent).all() and (np.abs(sent) <= TORQUE_LIMITS + 1e-12).all()
        if not (np.isfinite(state["q"]).all() and np.isfinite(state["qp"]).all() and np.isfinite(state["tau"]).all()):
            assert sup.mode == fw.Mode.FAULT


@SETTINGS
@given(hostile_arrays(), hostile_arrays(), st.integers(-3, 40))
def test_session_commands_never_crash_or_give_a_bad_torque(goal, force, ticks):
    session = fw.SimSession()
    session.enable()
    sup = session.supervisor
    sup.request_mode(fw.Mode.ADJUSTMENT)
    call_safely(sup.set_wrist_goal, goal)
    call_safely(sup.start_tip_move, goal)
    tr = call_safely(session.run, ticks, force)
    tr = tr if tr is not None else session.run(5)
    tau = np.asarray(tr.tau_command)
    assert np.isfinite(tau).all() and (np.abs(tau) <= TORQUE_LIMITS + 1e-12).all()


@SETTINGS
@given(st.sampled_from(list(fw.InjectedFaultType.__members__.values())), st.integers(-3, 8), HOSTILE_FLOATS,
       HOSTILE_FLOATS, HOSTILE_FLOATS)
def test_fault_injection_is_validated_and_never_makes_a_bad_torque(kind, joint, t0, t1, magnitude):
    session = fw.SimSession()
    session.enable()
    call_safely(session.backend.inject, kind, joint, t0, t1, magnitude)
    tr = session.run(200)
    tau = np.asarray(tr.tau_command)
    assert np.isfinite(tau).all() and (np.abs(tau) <= TORQUE_LIMITS + 1e-12).all()


class SupervisorMachine(RuleBasedStateMachine):
    """Every mode against every event: requests, goals, moves, faults, recovery."""

    def __init__(self):
        super().__init__()
        self.backend = fw.ScriptedBackend()
        self.sup = fw.Supervisor(self.backend)
        self.sup.attach_estimator(fw.FixedEstimator(np.diag([-0.3, 1.0, -0.3])))
        self.t = 0.0
        self.faulted = False

    def tick(self, n=1):
        for _ in range(n):
            self.t += 1e-3
            self.sup.tick(self.t)

    @rule()
    def enable(self):
        status = self.sup.enable(self.t)
        if self.faulted:
            assert status == fw.CommandStatus.REJECTED_IN_FAULT
        elif status == fw.CommandStatus.ACCEPTED:
            assert self.sup.mode != fw.Mode.DISABLED

    @rule()
    def disable(self):
        self.sup.disable()
        if not self.faulted:
            assert self.sup.mode == fw.Mode.DISABLED

    @rule(mode=st.sampled_from(list(fw.Mode.__members__.values())))
    def request(self, mode):
        before = self.sup.mode
        status = self.sup.request_mode(mode)
        if before == fw.Mode.FAULT:
            assert status == fw.CommandStatus.REJECTED_IN_FAULT and self.sup.mode == fw.Mode.FAULT
        elif before == fw.Mode.DISABLED:
            assert status == fw.CommandStatus.REJECTED_DISABLED
        elif mode in (fw.Mode.FAULT, fw.Mode.DISABLED):
            assert status == fw.CommandStatus.REJECTED_INVALID
        else:
            assert status == fw.CommandStatus.ACCEPTED and self.sup.mode == mode

    @rule(dx=HOSTILE_FLOATS)
    def wrist_goal(self, dx):
        self.sup.set_wrist_goal(np.asarray(self.sup.last_tick.O_W) + np.array([0.0, dx * 1e-3, 0.0]))

    @rule(dx=st.floats(-0.01, 0.01), law=st.sampled_from([fw.TipLaw.OPEN_LOOP, fw.TipLaw.CLOSED_LOOP]))
    def tip_move(self, dx, law):
        target = np.asarray(self.sup.last_tick.O_T) + np.array([0.0, dx, 0.0])
        status = self.sup.start_tip_move(target, law)
        if status == fw.CommandStatus.ACCEPTED:
            assert self.sup.mode == fw.Mode.ADJUSTMENT and self.sup.move_active
        elif status not in (fw.CommandStatus.REJECTED_IN_FAULT, fw.CommandStatus.REJECTED_DISABLED):
            assert self.sup.mode == fw.Mode.LOCKED  # refused: the robot holds

    @rule(n=st.integers(1, 30))
    def run(self, n):
        self.tick(n)

    @rule(kind=st.sampled_from(["read", "write", "nan", "jump"]))
    def break_backend(self, kind):
        if kind == "read":
            self.backend.fail_reads = True
        elif kind == "write":
            self.backend.fail_writes = True
        elif kind == "nan":
            self.backend.script(q_active=[math.nan, 0.7, -0.7])
        else:
            self.backend.script(q_active=np.asarray(self.backend.scripted_state.q_active) + 0.2)
        was_enabled = self.sup.mode not in (fw.Mode.DISABLED, fw.Mode.FAULT)
        self.tick(2)
        if was_enabled and (kind != "write" or self.backend.lifecycle_state == fw.LifecycleState.ACTIVE):
            if kind != "write" or self.sup.mode == fw.Mode.FAULT:
                assert self.sup.mode == fw.Mode.FAULT
        self.faulted = self.sup.mode == fw.Mode.FAULT

    @rule()
    def heal_and_recover(self):
        self.backend.heal()
        status = self.sup.recover(self.t)
        if self.faulted and status == fw.CommandStatus.ACCEPTED:
            assert self.sup.mode == fw.Mode.DISABLED and self.sup.fault_cause == fw.FaultCause.NONE
        self.faulted = self.sup.mode == fw.Mode.FAULT

    @invariant()
    def torque_is_safe(self):
        tau = np.asarray(self.sup.last_tick.tau_command)
        assert np.isfinite(tau).all() and (np.abs(tau) <= TORQUE_LIMITS + 1e-12).all()
        if self.sup.mode == fw.Mode.DISABLED:
            assert not np.any(tau)

    @invariant()
    def faults_latch(self):
        if self.faulted:
            assert self.sup.mode == fw.Mode.FAULT
        if self.sup.mode == fw.Mode.FAULT:
            assert self.sup.fault_cause != fw.FaultCause.NONE


TestSupervisorMachine = SupervisorMachine.TestCase
TestSupervisorMachine.settings = settings(max_examples=40, stateful_step_count=25, deadline=None,
                                          suppress_health_check=[HealthCheck.too_slow])
