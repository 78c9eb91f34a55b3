"""``freewrist reliability``: the fault campaign (issue 7, docs/reliability.md).

Each fault is injected, scripted in time, into a fresh simulated session (the
C++ SimBackend and supervisor), and the report says, for each: that it was
injected, what the supervisor detected (the latched cause), how many ticks it
took to latch FAULT and to reach the safe state (brakes reporting engaged and
zero torque), how far W moved meanwhile, and whether anything was lost (every
tick up to the fault must be in the flight recorder's dump: lost must be 0).

"Injected" is evidence, not a claim: after the run (or, for a fault with an
end, while it is active) the backend itself is probed, independently of the
supervisor: an encoder fault's reading disagrees with the plant's true angle
as the fault says, a read or write error fails again once the backend is
recovered, a derated drive delivers less than it is asked, a failed brake does
not engage when asked, the late tick's stall shows in the time stamps, the
shove in the force the backend applied, the scripted NaN in what the backend
serves (and the supervisor read it).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from types import SimpleNamespace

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
    # How far W may move (mm, the true W from the injection to the end of the run): the bounds we
    # state (and test). A fault caught before the controller acts on it moves nothing (< 0.1 mm).
    max_wrist_motion_mm: float = 0.1
    min_wrist_motion_mm: float = 0.0  # > 0: the scenario must move W (else it does not test what it says)


CASES = [
    FaultCase("encoder dropout", ("ENCODER_JUMP",), 1, "the shoulder-pitch encoder reads 0 counts"),
    # W is moving sideways (30 mm goal) when the encoder freezes: it goes on until the mismatch latches.
    FaultCase("encoder stuck", ("ENCODER_MISMATCH",), 100,
              "the shoulder-yaw encoder freezes while the robot moves W sideways (ADJUSTMENT)",
              max_wrist_motion_mm=5.0, min_wrist_motion_mm=0.5),
    FaultCase("encoder jump", ("ENCODER_JUMP",), 1, "the elbow reading jumps by 0.05 rad"),
    FaultCase("encoder noise burst", ("ENCODER_JUMP",), 20, "a wrist encoder gets 0.02 rad of noise"),
    FaultCase("backend read error", ("BACKEND_READ_ERROR",), 1, "read() returns ERROR"),
    FaultCase("backend write error", ("BACKEND_WRITE_ERROR",), 1, "write() returns ERROR"),
    # The arm sags until the following error (limit 40 mm) latches, then the brakes stop it within 5 mm.
    FaultCase("torque saturating", ("FOLLOWING_ERROR", "VELOCITY_LIMIT"), 3000,
              "the shoulder drive is derated to 3 N m (overheated) for good: below the arm's 3.8 N m of gravity,"
              " its torque saturates and the arm sags",
              max_wrist_motion_mm=45.0, min_wrist_motion_mm=10.0),
    # The motors hold the arm in place of the brakes: it does not fall.
    FaultCase("brake fails to engage", ("BRAKE_FAILURE",), 1,
              "the brakes do not engage when the clinician disables the robot", max_wrist_motion_mm=0.5),
    FaultCase("late tick", ("WATCHDOG",), 1, "the loop stalls for 5 periods"),
    # FREE mode gives way to the shove until the velocity limit latches; the brakes (limited holding
    # torque) then slow the arm while the shove goes on.
    FaultCase("violent shove", ("VELOCITY_LIMIT", "ENCODER_JUMP"), 200, "a 150 N shove at W for 60 ms in FREE mode",
              max_wrist_motion_mm=40.0, min_wrist_motion_mm=5.0),
    FaultCase("non-finite reading", ("NON_FINITE_STATE",), 1, "a NaN joint reading (scripted backend)"),
]


@dataclass
class FaultOutcome:
    name: str
    description: str
    injected: bool             # the backend showed the fault in effect (injection_evidence says how)
    detected: str
    expected: str
    ok: bool                   # injected, detected as expected within the bound, W moved within its bounds
    ticks_to_fault: int
    ticks_to_safe_state: int
    max_ticks_to_fault: int
    wrist_motion_mm: float     # |W_true - W at injection| at most, until the end of the run
    brakes_engaged_at_end: bool
    max_abs_torque_nm: float   # over the run: always finite and within limits
    lost_records: int
    injection_evidence: str = ""
    max_wrist_motion_mm: float = 0.1
    min_wrist_motion_mm: float = 0.0
    # From the first FAULT tick to the end of the run every tick is FAULT, and from the safe state on
    # every tick keeps the safe output (zero torque; a failed brake: the motors holding, never zero).
    safe_state_held: bool = False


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


# The injected faults' parameters (shared by _inject and the evidence probes).
JUMP_RAD = 0.05
NOISE_STD_RAD = 0.02
NOISE_TICKS = 200          # the burst lasts 0.2 s at 1 kHz...
NOISE_PROBE_TICK = 100     # ...and is probed half-way, well after its 20-tick bound
DERATED_TORQUE_NM = 3.0
STALL_PERIODS = 5
SHOVE_N, SHOVE_TICKS = 150.0, 60
ENCODER_JOINT = {"encoder dropout": 1, "encoder stuck": 0, "encoder jump": 2, "encoder noise burst": 4}
# A backend in ERROR cannot be read: the recorded brake feedback is stale (the truth: brakes_engaged_at_end).
UNREADABLE = ("backend read error", "backend write error")


def _inject(session, case: FaultCase, t0: float) -> int:
    """Inject the case's fault at t0; returns the periods of a deliberate stall (late tick)."""
    b = session.backend
    T = core.InjectedFaultType
    joint = ENCODER_JOINT.get(case.name, -1)
    if case.name == "encoder dropout":
        b.inject(T.ENCODER_DROPOUT, joint=joint, t_start=t0)
    elif case.name == "encoder stuck":
        b.inject(T.ENCODER_STUCK, joint=joint, t_start=t0)
    elif case.name == "encoder jump":
        b.inject(T.ENCODER_JUMP, joint=joint, t_start=t0, magnitude=JUMP_RAD)
    elif case.name == "encoder noise burst":
        b.inject(T.ENCODER_NOISE_BURST, joint=joint, t_start=t0, t_end=t0 + NOISE_TICKS * session.period,
                 magnitude=NOISE_STD_RAD)
    elif case.name == "backend read error":
        b.inject(T.READ_ERROR, t_start=t0)
    elif case.name == "backend write error":
        b.inject(T.WRITE_ERROR, t_start=t0)
    elif case.name == "torque saturating":
        b.inject(T.TORQUE_DERATING, joint=1, t_start=t0, magnitude=DERATED_TORQUE_NM)
    elif case.name == "brake fails to engage":
        b.inject(T.BRAKE_FAILURE, t_start=session.time)  # from now: the disable below meets it
    return STALL_PERIODS if case.name == "late tick" else 0


def _probe_encoder(session, joint: int):
    """Read the backend at the last tick's time (no physics step: nothing the run uses changes)
    and return (its reading of `joint`, the plant's true angle, the encoder resolution), rad;
    None when the read fails."""
    b = session.backend
    status, state = b.read(session.time)
    if status != core.HalStatus.OK:
        return None
    active = joint < 3
    reading = float(state.q_active[joint] if active else state.q_passive[joint - 3])
    truth = float(b.true_q_active[joint] if active else b.true_q_passive[joint - 3])
    return reading, truth, core.ApolloModel().encoder_resolution(joint)


def _encoder_evidence(session, case: FaultCase, tr) -> tuple:
    joint = ENCODER_JOINT[case.name]
    attempts = 3 if case.name == "encoder noise burst" else 1  # a noise draw may be small: draw again
    for _ in range(attempts):
        probe = _probe_encoder(session, joint)
        if probe is None:
            return False, f"joint {joint}: the probe read failed"
        reading, truth, res = probe
        off = reading - truth
        text = f"joint {joint} reads {reading:.6f} rad, truly {truth:.6f} rad"
        if case.name == "encoder dropout":
            ok = reading == 0.0 and abs(truth) > 2 * res
        elif case.name == "encoder stuck":
            # Frozen at what it read at the injection (the supervisor's first reading after it),
            # while the joint moved on.
            frozen = float(np.asarray(tr.q_active)[0, joint])
            ok = reading == frozen and abs(off) > 2 * res
            text += f" (read {frozen:.6f} rad at the injection)"
        elif case.name == "encoder jump":
            ok = abs(off - JUMP_RAD) <= 2 * res
        else:  # noise burst
            ok = abs(off) > 2 * res
        if ok:
            return True, text
    return False, text


def _evidence(session, case: FaultCase, tr, t_before: float) -> tuple:
    """(injected, how we know): the fault in effect in the backend, probed after the run
    (the noise burst: while it lasts), independently of what the supervisor detected."""
    b = session.backend
    period = session.period
    if case.name in ENCODER_JOINT:
        return _encoder_evidence(session, case, tr)
    if case.name in ("backend read error", "backend write error"):
        if b.lifecycle_state != core.LifecycleState.ERROR:
            return False, f"the backend ended {b.lifecycle_state.name}, not ERROR"
        if b.recover() != core.HalStatus.OK:
            return False, "the backend could not be recovered to probe it"
        if case.name == "backend read error":
            status, _ = b.read(session.time)
            return status == core.HalStatus.ERROR, f"ended in ERROR; recovered, read() gives {status.name}"
        read_status, _ = b.read(session.time)
        b.activate()
        status = b.write(session.time, np.zeros(3))
        return (read_status == core.HalStatus.OK and status == core.HalStatus.ERROR,
                f"ended in ERROR; recovered, read() gives {read_status.name}, write() {status.name}")
    if case.name == "torque saturating":
        # The supervisor asked the shoulder for more than the derated drive gives...
        asked = float(np.abs(np.asarray(tr.tau_command)[:, 1]).max())
        # ...and the drive, asked for twice that limit, delivers the limit (one physics step, brakes on).
        ask = 2.0 * DERATED_TORQUE_NM
        write = b.write(session.time, np.array([0.0, ask, 0.0]))
        status, state = b.read(session.time + core.SimBackendConfig().physics_step)
        delivered = float(state.tau_active[1]) if status == core.HalStatus.OK else float("nan")
        ok = (write == core.HalStatus.OK and asked > DERATED_TORQUE_NM + 0.1
              and abs(delivered - DERATED_TORQUE_NM) <= 1e-9)
        return ok, (f"the supervisor asked the shoulder for up to {asked:.2f} N m; asked for {ask:.2f},"
                    f" the drive delivers {delivered:.2f}")
    if case.name == "brake fails to engage":
        status = b.set_brakes(True)
        engaged = bool(b.brakes_engaged)
        return (status == core.HalStatus.OK and not engaged and not np.asarray(tr.brakes_engaged).any(),
                f"asked to engage (again), the brakes report {'engaged' if engaged else 'not engaged'}")
    if case.name == "late tick":
        gap = float(np.asarray(tr.t)[0] - t_before)
        ok = abs(gap - (STALL_PERIODS + 1) * period) <= 1e-9
        return ok, f"the first tick after the stall came {gap / period:.3f} periods after the last"
    if case.name == "violent shove":
        applied = np.asarray(tr.O_external_force)
        pushed = np.linalg.norm(applied, axis=1)
        ok = bool(np.all(pushed[:SHOVE_TICKS] == SHOVE_N) and not pushed[SHOVE_TICKS:].any())
        return ok, (f"the backend applied {pushed.max():.1f} N at W for {int(np.count_nonzero(pushed))} ticks")
    return False, "no evidence probe for this case"


FIELDS = ("t", "mode", "fault", "tau_command", "O_W_true", "O_external_force", "brakes_engaged", "q_active")


def _join(a, b) -> SimpleNamespace:
    """The fields the campaign uses of two consecutive Trajectories, as one."""
    return SimpleNamespace(**{f: np.concatenate([np.asarray(getattr(a, f)), np.asarray(getattr(b, f))])
                              for f in FIELDS})


def _safe_state_held(mode, tau, fault_row: int, safe_row: int, holding: bool, brakes=None) -> bool:
    """FAULT from the first FAULT tick to the end, and the safe output from the safe state to the
    end: zero torque (holding: the motors holding, never zero) and, when the backend can still be
    read (brakes: the recorded feedback), the brakes reporting engaged."""
    if fault_row < 0 or safe_row < 0:
        return False
    faulted = np.asarray(mode) == int(core.Mode.FAULT)
    tau = np.asarray(tau)
    output = np.any(tau != 0.0, axis=1) if holding else np.all(tau == 0.0, axis=1)
    engaged = True if brakes is None else bool(np.asarray(brakes)[safe_row:].all())
    return bool(faulted[fault_row:].all() and output[safe_row:].all() and engaged)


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
    t_before = session.time
    t0 = t_before + period  # the next tick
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
        shove[:SHOVE_TICKS, 1] = SHOVE_N
    evidence = None
    if case.name == "encoder noise burst":  # probe the burst while it lasts, then run on
        first = session.run(NOISE_PROBE_TICK)
        evidence = _encoder_evidence(session, case, first)
        tr = _join(first, session.run(n_after - NOISE_PROBE_TICK))
    else:
        tr = session.run(n_after, shove) if shove is not None else session.run(n_after)
    fault_rows = np.nonzero(tr.mode == int(core.Mode.FAULT))[0]
    detected = core.FaultCause(int(tr.fault[fault_rows[0]])).name if fault_rows.size else "NONE"
    # A fault latched between ticks (disable() meeting a failed brake) counts as the first tick's.
    ticks_to_fault = int(fault_rows[0] + 1) if fault_rows.size else -1
    holding = case.name == "brake fails to engage"
    safe = np.nonzero((tr.mode == int(core.Mode.FAULT)) & np.all(tr.tau_command == 0.0, axis=1))[0]
    if holding:
        # The brakes never engage: the safe state is the motors holding the arm (not zero torque).
        safe = np.nonzero((tr.mode == int(core.Mode.FAULT)) & np.any(tr.tau_command != 0.0, axis=1))[0]
    brakes = session.backend.brakes_engaged  # the truth (a failed backend's last reading may be stale)
    ticks_to_safe = int(safe[0] + 1) if safe.size else -1
    dump = sup.flight_recorder(True)
    limits = core.ApolloModel().joint_torque_max[:3]
    torques = np.abs(np.asarray(tr.tau_command))
    assert np.isfinite(torques).all() and (torques <= limits + 1e-9).all()
    motion = float(np.linalg.norm(np.asarray(tr.O_W_true) - W0, axis=1).max() * 1e3)
    # Last: the probes may change the backend (recover it, write to it).
    injected, how = evidence if evidence is not None else _evidence(session, case, tr, t_before)
    return FaultOutcome(
        name=case.name, description=case.description, injected=bool(injected), detected=detected,
        expected=" or ".join(case.expected),
        ok=_ok(case, bool(injected), detected, ticks_to_fault, motion),
        ticks_to_fault=ticks_to_fault, ticks_to_safe_state=ticks_to_safe, max_ticks_to_fault=case.max_ticks_to_fault,
        wrist_motion_mm=motion, brakes_engaged_at_end=bool(brakes), max_abs_torque_nm=float(torques.max()),
        lost_records=_lost_records(dump, period, allowed_gaps=stall), injection_evidence=how,
        max_wrist_motion_mm=case.max_wrist_motion_mm, min_wrist_motion_mm=case.min_wrist_motion_mm,
        safe_state_held=_safe_state_held(tr.mode, tr.tau_command, ticks_to_fault - 1, ticks_to_safe - 1, holding,
                                         None if holding or case.name in UNREADABLE else tr.brakes_engaged))


def _ok(case: FaultCase, injected: bool, detected: str, ticks_to_fault: int, motion_mm: float) -> bool:
    return (injected and detected in case.expected and 0 < ticks_to_fault <= case.max_ticks_to_fault
            and case.min_wrist_motion_mm <= motion_mm <= case.max_wrist_motion_mm)


def _run_scripted_nan(case: FaultCase) -> FaultOutcome:
    backend = core.ScriptedBackend()
    sup = core.Supervisor(backend)
    sup.enable(0.0)
    for k in range(1, 500):
        sup.tick(k * 1e-3)
    # The backend's read count before the NaN (a probe at the last tick's time changes nothing).
    _, before = backend.read(499e-3)
    W0 = np.array(sup.last_tick.O_W)
    backend.script(q_active=[np.nan, 0.7, -0.7])
    ticks, safe, tau_max, motion, modes, taus, brakes = -1, -1, 0.0, 0.0, [], [], []
    for k in range(1, 500):
        sup.tick((499 + k) * 1e-3)
        tau = np.asarray(sup.last_tick.tau_command)
        tau_max = max(tau_max, float(np.abs(tau).max()))
        motion = max(motion, float(np.linalg.norm(np.asarray(sup.last_tick.O_W) - W0) * 1e3))
        modes.append(int(sup.mode))
        taus.append(tau)
        brakes.append(bool(sup.last_tick.brakes_engaged))
        if ticks < 0 and sup.mode == core.Mode.FAULT:
            ticks = k
        if safe < 0 and sup.mode == core.Mode.FAULT and not np.any(tau):
            safe = k
    detected = sup.fault_cause.name
    # Evidence: the backend serves the NaN, and the supervisor read it (every tick since).
    status, after = backend.read(998e-3)
    reads = int(after.sequence) - int(before.sequence) - 1
    injected = status == core.HalStatus.OK and bool(np.isnan(after.q_active[0])) and reads >= 1
    return FaultOutcome(
        name=case.name, description=case.description, injected=injected, detected=detected,
        expected=" or ".join(case.expected), ok=_ok(case, injected, detected, ticks, motion),
        ticks_to_fault=ticks, ticks_to_safe_state=safe, max_ticks_to_fault=case.max_ticks_to_fault,
        wrist_motion_mm=motion,  # the supervisor's W (a scripted backend has no true one)
        brakes_engaged_at_end=bool(backend.brakes_engaged), max_abs_torque_nm=tau_max,
        lost_records=_lost_records(sup.flight_recorder(True), 1e-3),
        injection_evidence=f"the backend serves q_active[0] = {after.q_active[0]}; the supervisor read it"
                           f" {reads} times",
        max_wrist_motion_mm=case.max_wrist_motion_mm, min_wrist_motion_mm=case.min_wrist_motion_mm,
        safe_state_held=_safe_state_held(modes, np.array(taus), ticks - 1, safe - 1, False, brakes))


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
