"""``freewrist reliability``: the fault campaign (issue 7, docs/reliability.md).

Each fault is injected, scripted in time, into a fresh simulated session (the
C++ SimBackend and supervisor), and the report says, for each: that it was
injected, what the supervisor detected (the latched cause), how many ticks it
took to latch FAULT and to reach the safe state (brakes reporting engaged and
zero torque), how far W moved meanwhile, and whether anything was lost (every
tick up to the fault must be in the flight recorder's dump: lost must be 0).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from . import _core as core

T_INJECT = 0.5  # s: the session runs LOCKED (or as the case says) before the fault
T_AFTER = 0.5   # s after the injection


@dataclass
class FaultCase:
    name: str
    expected: tuple           # the FaultCause names that may latch (the first detector to see it)
    max_ticks_to_fault: int   # the bound we state (and test)
    description: str


CASES = [
    FaultCase("encoder dropout", ("ENCODER_JUMP",), 1, "the shoulder-pitch encoder reads 0 counts"),
    FaultCase("encoder stuck", ("ENCODER_MISMATCH",), 100,
              "the shoulder-yaw encoder freezes while the robot moves W sideways (ADJUSTMENT)"),
    FaultCase("encoder jump", ("ENCODER_JUMP",), 1, "the elbow reading jumps by 0.05 rad"),
    FaultCase("encoder noise burst", ("ENCODER_JUMP",), 20, "a wrist encoder gets 0.02 rad of noise"),
    FaultCase("backend read error", ("BACKEND_READ_ERROR",), 1, "read() returns ERROR"),
    FaultCase("backend write error", ("BACKEND_WRITE_ERROR",), 1, "write() returns ERROR"),
    FaultCase("torque saturating", ("FOLLOWING_ERROR", "VELOCITY_LIMIT"), 3000,
              "the shoulder drive is derated to 3 N m (overheated) for good: below the arm's 3.8 N m of gravity,"
              " its torque saturates and the arm sags"),
    FaultCase("brake fails to engage", ("BRAKE_FAILURE",), 1,
              "the brakes do not engage when the clinician disables the robot"),
    FaultCase("late tick", ("WATCHDOG",), 1, "the loop stalls for 5 periods"),
    FaultCase("violent shove", ("VELOCITY_LIMIT", "ENCODER_JUMP"), 200, "a 150 N shove at W for 60 ms in FREE mode"),
    FaultCase("non-finite reading", ("NON_FINITE_STATE",), 1, "a NaN joint reading (scripted backend)"),
]


@dataclass
class FaultOutcome:
    name: str
    description: str
    injected: bool
    detected: str
    expected: str
    ok: bool
    ticks_to_fault: int
    ticks_to_safe_state: int
    max_ticks_to_fault: int
    wrist_motion_mm: float     # |W_true - W at injection| at most, until the end of the run
    brakes_engaged_at_end: bool
    max_abs_torque_nm: float   # over the run: always finite and within limits
    lost_records: int


def _lost_records(dump, period: float, allowed_gaps: int = 0) -> int:
    """Ticks missing from the flight recorder's dump (gaps in its time stamps)."""
    t = np.asarray(dump.t)
    if t.size < 2:
        return 0
    gaps = np.round(np.diff(t) / period).astype(int) - 1
    return int(max(0, gaps.sum() - allowed_gaps))


def _session(controller_config=None):
    session = core.SimSession(controller_config=controller_config or core.ControllerConfig())
    if session.enable() != core.CommandStatus.ACCEPTED:
        raise RuntimeError("the supervisor refused to enable")
    return session


def _inject(session, case: FaultCase, t0: float) -> int:
    """Inject the case's fault at t0; returns the periods of a deliberate stall (late tick)."""
    b = session.backend
    T = core.InjectedFaultType
    if case.name == "encoder dropout":
        b.inject(T.ENCODER_DROPOUT, joint=1, t_start=t0)
    elif case.name == "encoder stuck":
        b.inject(T.ENCODER_STUCK, joint=0, t_start=t0)
    elif case.name == "encoder jump":
        b.inject(T.ENCODER_JUMP, joint=2, t_start=t0, magnitude=0.05)
    elif case.name == "encoder noise burst":
        b.inject(T.ENCODER_NOISE_BURST, joint=4, t_start=t0, t_end=t0 + 0.2, magnitude=0.02)
    elif case.name == "backend read error":
        b.inject(T.READ_ERROR, t_start=t0)
    elif case.name == "backend write error":
        b.inject(T.WRITE_ERROR, t_start=t0)
    elif case.name == "torque saturating":
        b.inject(T.TORQUE_DERATING, joint=1, t_start=t0, magnitude=3.0)
    elif case.name == "brake fails to engage":
        b.inject(T.BRAKE_FAILURE, t_start=session.time)  # from now: the disable below meets it
    return 5 if case.name == "late tick" else 0


def run_case(case: FaultCase) -> FaultOutcome:
    if case.name == "non-finite reading":
        return _run_scripted_nan(case)
    session = _session()
    period = session.period
    sup = session.supervisor
    n_before = int(round(T_INJECT / period))
    if case.name == "encoder stuck":
        sup.request_mode(core.Mode.ADJUSTMENT)
        sup.set_wrist_goal(sup.last_tick.O_W + np.array([0.0, 0.03, 0.0]))
    if case.name == "violent shove":
        sup.request_mode(core.Mode.FREE)
    session.run(n_before - 1)
    t0 = session.time + period  # the next tick
    stall = _inject(session, case, t0)
    W0 = np.array(session.backend.true_wrist_position)
    if stall:
        session.skip_ticks(stall)
    if case.name == "brake fails to engage":
        sup.disable()  # the brakes are asked to engage... and do not
    shove = None
    n_after = int(round(T_AFTER / period))
    if case.name == "violent shove":
        shove = np.zeros((n_after, 3))
        shove[:60, 1] = 150.0
    tr = session.run(n_after, shove) if shove is not None else session.run(n_after)
    fault_rows = np.nonzero(tr.mode == int(core.Mode.FAULT))[0]
    detected = core.FaultCause(int(tr.fault[fault_rows[0]])).name if fault_rows.size else "NONE"
    # A fault latched between ticks (disable() meeting a failed brake) counts as the first tick's.
    ticks_to_fault = int(fault_rows[0] + 1) if fault_rows.size else -1
    safe = np.nonzero((tr.mode == int(core.Mode.FAULT)) & np.all(tr.tau_command == 0.0, axis=1))[0]
    if case.name == "brake fails to engage":
        # The brakes never engage: the safe state is the motors holding the arm (not zero torque).
        safe = np.nonzero((tr.mode == int(core.Mode.FAULT)) & np.any(tr.tau_command != 0.0, axis=1))[0]
    brakes = session.backend.brakes_engaged  # the truth (a failed backend's last reading may be stale)
    ticks_to_safe = int(safe[0] + 1) if safe.size else -1
    dump = sup.flight_recorder(True)
    limits = core.ApolloModel().joint_torque_max[:3]
    torques = np.abs(np.asarray(tr.tau_command))
    assert np.isfinite(torques).all() and (torques <= limits + 1e-9).all()
    return FaultOutcome(
        name=case.name, description=case.description, injected=True, detected=detected,
        expected=" or ".join(case.expected),
        ok=detected in case.expected and 0 < ticks_to_fault <= case.max_ticks_to_fault,
        ticks_to_fault=ticks_to_fault, ticks_to_safe_state=ticks_to_safe, max_ticks_to_fault=case.max_ticks_to_fault,
        wrist_motion_mm=float(np.linalg.norm(np.asarray(tr.O_W_true) - W0, axis=1).max() * 1e3),
        brakes_engaged_at_end=bool(brakes), max_abs_torque_nm=float(torques.max()),
        lost_records=_lost_records(dump, period, allowed_gaps=stall))


def _run_scripted_nan(case: FaultCase) -> FaultOutcome:
    backend = core.ScriptedBackend()
    sup = core.Supervisor(backend)
    sup.enable(0.0)
    for k in range(1, 500):
        sup.tick(k * 1e-3)
    backend.script(q_active=[np.nan, 0.7, -0.7])
    ticks, safe, tau_max = -1, -1, 0.0
    for k in range(1, 500):
        sup.tick((499 + k) * 1e-3)
        tau_max = max(tau_max, float(np.abs(sup.last_tick.tau_command).max()))
        if ticks < 0 and sup.mode == core.Mode.FAULT:
            ticks = k
        if safe < 0 and sup.mode == core.Mode.FAULT and not np.any(sup.last_tick.tau_command):
            safe = k
    detected = sup.fault_cause.name
    return FaultOutcome(case.name, case.description, True, detected, " or ".join(case.expected),
                        detected in case.expected and 0 < ticks <= case.max_ticks_to_fault, ticks, safe,
                        case.max_ticks_to_fault, 0.0, bool(backend.brakes_engaged), tau_max,
                        _lost_records(sup.flight_recorder(True), 1e-3))


def run_campaign() -> list:
    return [run_case(case) for case in CASES]


def format_campaign(outcomes: list) -> str:
    lines = [
        "| fault | injected | detected | ticks to FAULT (bound) | ticks to safe state | W moved (mm) |"
        " brakes at end | lost records |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for o in outcomes:
        mark = "" if o.ok else " **FAILED**"
        lines.append(f"| {o.name}: {o.description} | {'yes' if o.injected else 'no'} | {o.detected}{mark} |"
                     f" {o.ticks_to_fault} (<= {o.max_ticks_to_fault}) | {o.ticks_to_safe_state} |"
                     f" {o.wrist_motion_mm:.2f} | {'engaged' if o.brakes_engaged_at_end else 'NOT engaged'} |"
                     f" {o.lost_records} |")
    return "\n".join(lines)


def _command(args) -> int:
    outcomes = run_campaign()
    print("Fault campaign on the simulated Apollo (each in a fresh session, 1 kHz):")
    print(format_campaign(outcomes))
    if args.json:
        Path(args.json).write_text(json.dumps([asdict(o) for o in outcomes], indent=2), encoding="utf-8")
    failed = [o.name for o in outcomes if not o.ok or o.lost_records]
    if failed:
        print(f"FAILED: {', '.join(failed)}")
        return 1
    print("every fault detected within its bound, nothing lost")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("reliability", help="the fault campaign: each fault injected, detected, made safe")
    p.add_argument("--json", metavar="FILE", help="also write the outcomes as JSON")
    p.set_defaults(func=_command)
