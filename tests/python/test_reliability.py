"""The fault campaign: every injected fault is shown in effect in the backend,
is detected with its named cause within its stated bound, reaches the safe
state and holds it, W moves no more than the case's stated bound, and nothing
is lost."""

import dataclasses
import json

import numpy as np
import pytest

import freewrist as fw
from freewrist import reliability
from freewrist.cli import main


@pytest.fixture(scope="module")
def outcomes():
    return {o.name: o for o in reliability.run_campaign()}


@pytest.mark.parametrize("case", reliability.CASES, ids=lambda c: c.name)
def test_each_fault_is_detected_in_time_safely_and_nothing_is_lost(outcomes, case):
    o = outcomes[case.name]
    assert o.injected, o.injection_evidence  # probed in the backend, not claimed
    assert o.detected in case.expected, o
    assert 0 < o.ticks_to_fault <= case.max_ticks_to_fault
    assert o.ticks_to_safe_state >= o.ticks_to_fault
    assert o.ticks_to_safe_state <= o.ticks_to_fault + 1  # the brakes report engaged the next tick
    # FAULT latched to the end, the safe output (zero torque; a failed brake: the motors holding) never left.
    assert o.safe_state_held, o
    assert case.min_wrist_motion_mm <= o.wrist_motion_mm <= case.max_wrist_motion_mm, o
    assert o.ok, o
    assert o.lost_records == 0
    assert np.isfinite(o.max_abs_torque_nm)


def test_physical_outcomes(outcomes):
    # A failed brake: the motors keep holding the arm, it does not fall.
    assert not outcomes["brake fails to engage"].brakes_engaged_at_end
    assert outcomes["brake fails to engage"].wrist_motion_mm < 0.5
    # Encoder glitches, backend errors and bad readings are caught before the controller acts on them:
    # W does not move.
    for name in ("encoder dropout", "encoder jump", "encoder noise burst", "late tick", "backend read error",
                 "backend write error", "non-finite reading"):
        assert outcomes[name].wrist_motion_mm < 0.1, name
    # The moving cases: W moves (the scenario does what it says), within the stated bounds.
    assert 0.5 < outcomes["encoder stuck"].wrist_motion_mm < 5.0  # moving sideways until the mismatch latches
    assert 10.0 < outcomes["torque saturating"].wrist_motion_mm < 45.0  # the sag: following error limit 40 mm
    assert 5.0 < outcomes["violent shove"].wrist_motion_mm < 40.0
    assert fw.ControllerConfig().monitor.following_error_limit_m * 1e3 < 45.0  # the sag bound leaves it room
    # Everywhere else the brakes end engaged.
    for name, o in outcomes.items():
        if name != "brake fails to engage":
            assert o.brakes_engaged_at_end, name


def test_injected_is_evidence_not_a_claim():
    """With nothing injected (no fault, no stall, no push, no NaN, no disable), the probes find no
    fault in effect: the campaign says 'not injected', not ok, for every case."""
    for case in reliability.CASES:
        o = reliability.run_case(dataclasses.replace(case, inject=lambda run: None))
        assert not o.injected and not o.ok, o


def test_a_case_is_data():
    """A case carries its setup, injection and evidence: the campaign has no per-case branch."""
    import inspect
    source = inspect.getsource(reliability)
    assert "case.name ==" not in source and "case.name in" not in source
    for case in reliability.CASES:
        assert callable(case.inject) and callable(case.evidence) and callable(case.setup), case.name


def test_flight_recorder_dump_holds_the_moments_before_the_fault():
    session = fw.SimSession()
    session.enable()
    session.run(3000)
    session.backend.inject(fw.InjectedFaultType.ENCODER_JUMP, joint=2, t_start=session.time + 1e-3, magnitude=0.05)
    session.run(100)
    dump = session.supervisor.flight_recorder(True)
    assert len(dump.t) == fw.ControllerConfig().flight_recorder_ticks
    np.testing.assert_allclose(np.diff(dump.t), 1e-3, rtol=1e-9)  # consecutive: nothing lost
    modes = dump.mode
    assert modes[-1] == int(fw.Mode.FAULT) and modes[-2] == int(fw.Mode.LOCKED)  # frozen at the fault
    assert dump.fault[-1] == int(fw.FaultCause.ENCODER_JUMP)
    assert dump.I_J.shape == (len(dump.t), 9)
    # The live ring goes on; the dump stays frozen until recover().
    live = session.supervisor.flight_recorder(False)
    assert live.t[-1] > dump.t[-1]
    session.backend.clear_injected_faults()
    assert session.supervisor.recover(session.time) == fw.CommandStatus.ACCEPTED
    assert len(session.supervisor.flight_recorder(True).t) == 0


def test_fault_injection_is_validated():
    backend = fw.SimBackend()
    with pytest.raises(fw.ConfigError, match="joint"):
        backend.inject(fw.InjectedFaultType.ENCODER_JUMP, joint=9)
    with pytest.raises(fw.ConfigError, match="t_end"):
        backend.inject(fw.InjectedFaultType.READ_ERROR, t_start=2.0, t_end=1.0)
    with pytest.raises(fw.ConfigError, match="magnitude"):
        backend.inject(fw.InjectedFaultType.TORQUE_DERATING, joint=1, magnitude=-1.0)
    for _ in range(16):
        backend.inject(fw.InjectedFaultType.READ_ERROR, t_start=100.0)
    with pytest.raises(fw.ConfigError, match="full"):
        backend.inject(fw.InjectedFaultType.READ_ERROR)


def test_cli_prints_the_campaign(tmp_path, capsys):
    out = tmp_path / "campaign.json"
    assert main(["reliability", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "nothing lost" in text and "ENCODER_MISMATCH" in text
    assert len(json.loads(out.read_text())) == len(reliability.CASES)
