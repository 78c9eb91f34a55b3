"""Property-based tests (hypothesis): hostile inputs to every public entry point
never crash the process, never give a non-finite or over-limit torque, never
corrupt an estimator's state; and a stateful test drives the supervisor through
every mode against every event."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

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


def make_estimators():
    J0 = np.diag([-0.3, 1, -0.3])
    return [fw.FixedEstimator(J0), fw.BroydenEstimator(J0), fw.AdaptiveLeverArmEstimator(J0), fw.RlsEstimator(J0),
            fw.KalmanEstimator(J0), fw.LeakyBroydenEstimator(J0), fw.FulcrumEstimator(J0)]


@SETTINGS
@given(hostile_arrays(), hostile_arrays())
def test_estimators_refuse_malformed_input_cleanly(dW, dT):
    """Any shape, dtype or object: a clear exception or a status, never a crash; J stays finite."""
    for estimator in make_estimators():
        before = np.array(estimator.J)
        status = call_safely(estimator.update, dW, dT)
        after = np.array(estimator.J)
        assert np.isfinite(after).all()
        if status in (fw.EstimatorStatus.REJECTED, fw.EstimatorStatus.REVERTED) or status is None:
            np.testing.assert_array_equal(after, before)  # nothing entered the state
        call_safely(estimator.update_absolute, dW, dT)
        assert np.isfinite(np.array(estimator.J)).all()
        assert np.isfinite(np.array(estimator.safe_inverse())).all()


# Well-shaped samples with hostile values: non-finite, subnormal, huge, and steps of the size a
# 10 ms sample has (1e-4..1e-2 m: UPDATED or SKIPPED), up to twice max_step (0.1 m: REJECTED).
SAMPLE_FLOATS = st.one_of(
    st.sampled_from([math.nan, math.inf, -math.inf, 5e-324, -5e-324, 1e308, -1e308, 0.0, -0.0]),
    st.floats(min_value=-1e-2, max_value=1e-2),
    st.floats(min_value=-0.2, max_value=0.2),
)
SAMPLES = arrays(np.float64, 3, elements=st.floats(min_value=-1e-2, max_value=1e-2)) | arrays(
    np.float64, 3, elements=SAMPLE_FLOATS)
STEP = st.floats(min_value=1e-3, max_value=1e-2) | st.floats(min_value=-1e-2, max_value=-1e-3)
BAD_VALUES = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 0.5, -0.2])
R_EPS, MAX_STEP = 1e-4, 0.1  # the estimators' defaults (checked in the test)
S = fw.EstimatorStatus
KEEP_J = (S.SKIPPED, S.REJECTED, S.REVERTED, S.PRIMED)


def expected_status(dW, dT):
    """What screening must say of a sample whatever the estimator's state: REJECTED (non-finite or
    beyond max_step), SKIPPED (|dW| < r_eps), or None (up to the estimator, or too close to a bound)."""
    if not (np.isfinite(dW).all() and np.isfinite(dT).all()):
        return S.REJECTED
    with np.errstate(over="ignore"):
        w, t = float(dW @ dW), float(dT @ dT)
    near = lambda a, b: abs(a - b) <= 1e-9 * b  # noqa: E731 (rounding of the squared norms)
    if near(w, MAX_STEP**2) or near(t, MAX_STEP**2) or near(w, R_EPS**2):
        return None
    if w > MAX_STEP**2 or t > MAX_STEP**2:
        return S.REJECTED
    return S.SKIPPED if w < R_EPS**2 else None


def check_sample(estimator, before, status, expected):
    """One sample's effect on one estimator."""
    after = np.array(estimator.J)
    assert isinstance(status, fw.EstimatorStatus)  # a well-shaped sample never raises
    assert np.isfinite(after).all() and np.isfinite(np.array(estimator.safe_inverse())).all()
    if expected is not None:
        allowed = {expected}
        if isinstance(estimator, fw.FulcrumEstimator) and expected == S.SKIPPED:
            allowed.add(S.REJECTED)  # its integrated pose may have become degenerate (|T - W| too short)
        assert status in allowed, (type(estimator).__name__, status, expected)
    if isinstance(estimator, fw.FixedEstimator):
        np.testing.assert_array_equal(after, np.array(estimator.J0))
    if status in KEEP_J:
        if isinstance(estimator, fw.LeakyBroydenEstimator) and status in (S.SKIPPED, S.REJECTED):
            # Documented: the leak (a time update) runs on every call; nothing else moves J.
            leaked = before + estimator.leak * (np.array(estimator.J_prior) - before)
            if not np.array_equal(after, before):
                np.testing.assert_array_max_ulp(after, leaked, maxulp=2)
        else:
            np.testing.assert_array_equal(after, before)  # bit for bit: nothing entered J


@st.composite
def sample_sequences(draw):
    """A sequence that always holds an accepted sample (first: consistent with J0), a rejected one
    and a skipped one (at drawn places), among well-shaped samples with hostile values."""
    samples = draw(st.lists(st.tuples(SAMPLES, SAMPLES), min_size=0, max_size=20))
    bad = draw(arrays(np.float64, 3, elements=st.floats(-1e-2, 1e-2)))
    bad[draw(st.integers(0, 2))] = draw(BAD_VALUES)
    rejected = (bad, draw(SAMPLES)) if draw(st.booleans()) else (draw(SAMPLES), bad)
    tiny = draw(arrays(np.float64, 3, elements=st.floats(-5e-5, 5e-5)))
    skipped = (tiny, draw(arrays(np.float64, 3, elements=st.floats(-0.05, 0.05))))
    for sample in (rejected, skipped):
        samples.insert(draw(st.integers(0, len(samples))), sample)
    first = np.array([draw(STEP), draw(STEP), draw(STEP)])
    return [(first, None)] + samples  # None: dT = J0 dW, filled in per estimator


@SETTINGS
@given(sample_sequences())
def test_estimators_state_stays_sane_on_hostile_samples(samples):
    """Every sample: J finite; screening as documented (non-finite or beyond max_step: REJECTED,
    |dW| < r_eps: SKIPPED) whatever the state; a SKIPPED, REJECTED or REVERTED sample leaves J bit
    for bit (the leaky estimator: but for its documented leak); the consistent first sample is
    UPDATED; a REJECTED sample never entered the state (the run without it gives the same Js)."""
    seen = set()
    for estimator in make_estimators():
        assert estimator.r_eps == R_EPS and estimator.limits.max_step_m == MAX_STEP
        J0 = np.array(estimator.J)
        history, statuses = [], []
        for k, (dW, dT) in enumerate(samples):
            if dT is None:
                dT = J0 @ dW
            before = np.array(estimator.J)
            status = estimator.update(dW, dT)
            check_sample(estimator, before, status, expected_status(dW, dT))
            if k == 0 and not isinstance(estimator, fw.FulcrumEstimator):  # fulcrum: one axis, no spread yet
                assert status == S.UPDATED, type(estimator).__name__
            history.append(np.array(estimator.J))
            statuses.append(status)
        seen.update(statuses)
        assert S.REJECTED in statuses and S.SKIPPED in statuses
        if not isinstance(estimator, (fw.KalmanEstimator, fw.LeakyBroydenEstimator)):  # no time update
            twin = type(estimator)(J0)
            kept = [i for i, status in enumerate(statuses) if status != S.REJECTED]
            for i in kept:
                dW, dT = samples[i]
                assert twin.update(dW, J0 @ dW if dT is None else dT) == statuses[i]
                np.testing.assert_array_equal(np.array(twin.J), history[i])

        # The same samples as absolute positions (update_absolute: the first PRIMED).
        estimator = type(estimator)(J0)
        W, T = np.zeros(3), np.array([0.0, 0.25, 0.0])
        for k, (dW, dT) in enumerate(samples):
            dT = J0 @ dW if dT is None else dT
            with np.errstate(all="ignore"):
                W_new, T_new = W + dW, T + dT
            finite = np.isfinite(W_new).all() and np.isfinite(T_new).all()
            before = np.array(estimator.J)
            status = estimator.update_absolute(W_new, T_new)
            check_sample(estimator, before, status, None if finite else S.REJECTED)
            if k == 0:
                assert status == (S.PRIMED if finite else S.REJECTED)
            if finite:
                W, T = W_new, T_new
    assert S.UPDATED in seen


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
def test_session_commands_refuse_malformed_input_cleanly(goal, force, ticks):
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


# Goals near W (a few cm; tip moves: 1 cm) or hostile; forces within +-20 N, some runs poisoned with NaN / Inf.
GOAL_OFFSETS = arrays(np.float64, 3, elements=st.one_of(
    st.floats(min_value=-0.05, max_value=0.05), st.floats(min_value=-0.05, max_value=0.05),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e308, 5e-324])))


@st.composite
def session_steps(draw):
    ticks = draw(st.integers(-2, 100))
    shape = draw(st.sampled_from(["none", "one", "per tick"]))
    rows = {"none": 0, "one": 1, "per tick": max(ticks, 0)}[shape]
    force = None if shape == "none" else draw(arrays(np.float64, (rows, 3), elements=st.floats(-20.0, 20.0)))
    if force is not None and force.size and draw(st.integers(0, 4)) == 0:  # one run in five, about
        force[draw(st.integers(0, rows - 1)), draw(st.integers(0, 2))] = draw(
            st.sampled_from([math.nan, math.inf, -math.inf]))
    if force is not None and shape == "one" and draw(st.booleans()):
        force = force[0]  # (3,): constant over the run
    mode = draw(st.sampled_from([fw.Mode.FREE, fw.Mode.LOCKED, fw.Mode.ADJUSTMENT, fw.Mode.ADJUSTMENT]))
    tip = draw(st.integers(0, 3)) == 0  # a tip move (refused: LOCKED) one step in four, about
    offset = draw(GOAL_OFFSETS)
    return mode, offset * 0.2 if tip else offset, tip, ticks, force


@SETTINGS
@given(st.lists(session_steps(), min_size=1, max_size=4))
def test_session_commands_never_give_a_bad_torque(steps):
    """Well-shaped goals and forces with hostile values: every tick's torque is finite and within
    its limit; a non-finite goal is never accepted; a non-finite force is refused (ConfigError) and
    runs nothing; a finite one runs every tick and is what the backend applied."""
    session = fw.SimSession()
    assert session.enable() == fw.CommandStatus.ACCEPTED
    sup = session.supervisor
    ran = 0
    for mode, offset, tip, ticks, force in steps:
        sup.request_mode(mode)
        with np.errstate(all="ignore"):
            goal = np.asarray(sup.last_tick.O_T if tip else sup.last_tick.O_W) + offset
        status = sup.start_tip_move(goal) if tip else sup.set_wrist_goal(goal)
        if not np.isfinite(goal).all():
            assert status != fw.CommandStatus.ACCEPTED
        t_before = session.time
        poisoned = force is not None and not np.isfinite(force).all()
        if ticks < 0:
            with pytest.raises(ValueError, match="n_ticks"):
                session.run(ticks, force)
        elif poisoned:
            with pytest.raises(fw.ConfigError, match="finite"):
                session.run(ticks, force)
        else:
            tr = session.run(ticks, force)
            assert len(tr.t) == ticks
            tau = np.asarray(tr.tau_command)  # every tick of the run
            assert tau.shape == (ticks, 3)
            assert np.isfinite(tau).all() and (np.abs(tau) <= TORQUE_LIMITS + 1e-12).all()
            sent = np.asarray(session.backend.applied_torque)
            assert np.isfinite(sent).all() and (np.abs(sent) <= TORQUE_LIMITS + 1e-12).all()
            if force is not None and ticks:
                np.testing.assert_array_equal(np.asarray(tr.O_external_force),
                                              np.broadcast_to(force, (ticks, 3)))
            ran += ticks
        if ticks < 0 or poisoned:
            assert session.time == t_before  # refused: nothing ran
    assert session.time == pytest.approx(ran * session.period)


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

    @initialize(start_enabled=st.booleans())
    def start(self, start_enabled):
        if start_enabled:  # most of the interesting rules need a running supervisor
            assert self.sup.enable(self.t) == fw.CommandStatus.ACCEPTED and self.sup.mode == fw.Mode.LOCKED

    def tick(self, n=1):
        for _ in range(n):
            self.t += 1e-3
            self.sup.tick(self.t)
        # A tick may latch a FAULT of its own (heal() while running moves the scripted state back to
        # the nominal pose: an encoder jump): from then on the latch must hold like any other.
        self.faulted = self.faulted or self.sup.mode == fw.Mode.FAULT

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

    # What each break must latch, when the supervisor was running on an active backend.
    CAUSE = {"read": fw.FaultCause.BACKEND_READ_ERROR, "write": fw.FaultCause.BACKEND_WRITE_ERROR,
             "nan": fw.FaultCause.NON_FINITE_STATE, "jump": fw.FaultCause.ENCODER_JUMP}
    # The monitors that run after the read but before the write in a tick: on the tick a write
    # fails, one of them may latch first (its cause is kept); never a read-side cause.
    BEFORE_WRITE = {fw.FaultCause.FOLLOWING_ERROR, fw.FaultCause.VELOCITY_LIMIT, fw.FaultCause.ENCODER_MISMATCH,
                    fw.FaultCause.NON_FINITE_COMMAND}

    def running(self):
        return self.sup.mode not in (fw.Mode.DISABLED, fw.Mode.FAULT)

    @rule(kind=st.sampled_from(["read", "write", "nan", "jump"]))
    def break_backend(self, kind):
        self.break_it(kind)

    @precondition(running)
    @rule(kind=st.sampled_from(["read", "write", "nan", "jump"]))
    def break_running_backend(self, kind):
        """The same, drawn only while the supervisor runs: every break meets the detectors often."""
        self.break_it(kind)

    def break_it(self, kind):
        """Break the backend and tick twice; returns whether the supervisor was running on a sound
        backend (then the break must latch FAULT with its own cause on the first tick)."""
        # Before the ticks: a failed read or write moves the backend to ERROR.
        was_enabled = self.running()
        was_active = self.backend.lifecycle_state == fw.LifecycleState.ACTIVE
        # The backend serves what the supervisor last read (heal() while running moves the scripted
        # state back to the nominal pose: a jump of its own, which the next tick rightly catches).
        state, seen = self.backend.scripted_state, self.sup.last_tick
        in_sync = (np.array_equal(state.q_active, seen.q_active) and np.array_equal(state.q_passive, seen.q_passive))
        checked = was_enabled and was_active and in_sync
        if kind == "read":
            self.backend.fail_reads = True
        elif kind == "write":
            self.backend.fail_writes = True
        elif kind == "nan":
            self.backend.script(q_active=[math.nan, 0.7, -0.7])
        else:
            self.backend.script(q_active=np.asarray(self.backend.scripted_state.q_active) + 0.2)
        self.tick()
        if checked:
            # Caught on the very tick that meets it, with its own cause.
            assert self.sup.mode == fw.Mode.FAULT, kind
            cause = self.sup.fault_cause
            if kind == "write":
                assert cause == self.CAUSE[kind] or cause in self.BEFORE_WRITE, cause
            else:
                assert cause == self.CAUSE[kind], (kind, cause)
            assert self.sup.last_tick.fault == cause
            if kind in ("read", "write"):
                assert self.backend.lifecycle_state == fw.LifecycleState.ERROR
            if self.backend.lifecycle_state != fw.LifecycleState.ACTIVE:
                assert not np.any(self.sup.last_tick.tau_command)  # nothing can be commanded
        self.tick()
        if checked:
            assert self.sup.mode == fw.Mode.FAULT and self.sup.fault_cause == cause  # latched, first cause kept
        self.faulted = self.sup.mode == fw.Mode.FAULT
        return checked

    @rule(then_enable=st.booleans())
    def heal_and_recover(self, then_enable):
        self.backend.heal()
        status = self.sup.recover(self.t)
        if self.faulted and status == fw.CommandStatus.ACCEPTED:
            assert self.sup.mode == fw.Mode.DISABLED and self.sup.fault_cause == fw.FaultCause.NONE
        self.faulted = self.sup.mode == fw.Mode.FAULT
        if self.sup.mode == fw.Mode.DISABLED:
            assert status == fw.CommandStatus.ACCEPTED
            # recover() also brings back a backend that failed while DISABLED.
            assert self.backend.lifecycle_state != fw.LifecycleState.ERROR
        if then_enable and self.sup.mode == fw.Mode.DISABLED:
            assert self.sup.enable(self.t) == fw.CommandStatus.ACCEPTED  # healed: it runs again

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
TestSupervisorMachine.settings = settings(max_examples=100, stateful_step_count=25, deadline=None,
                                          suppress_health_check=[HealthCheck.too_slow])


@pytest.mark.parametrize("kind", ["read", "write", "nan", "jump"])
@pytest.mark.parametrize("mode", ["LOCKED", "FREE", "ADJUSTMENT", "tip move"])
def test_each_backend_break_latches_its_cause_in_every_mode(kind, mode):
    """The machine draws its rules at random: this makes sure every break meets a running
    supervisor in every mode (break_it asserts FAULT and the cause on the tick itself)."""
    machine = SupervisorMachine()
    machine.start(start_enabled=True)
    if mode == "tip move":
        machine.tip_move(0.005, fw.TipLaw.CLOSED_LOOP)
        assert machine.sup.move_active
    else:
        machine.request(getattr(fw.Mode, mode))
        if mode == "ADJUSTMENT":
            machine.wrist_goal(5.0)
    machine.run(10)
    assert machine.running()
    assert machine.break_it(kind)  # it checked: running, on an active backend serving what it last read
    assert machine.sup.fault_cause == SupervisorMachine.CAUSE[kind]
    machine.torque_is_safe()
    machine.faults_latch()
    machine.heal_and_recover(then_enable=True)
    assert machine.running()

