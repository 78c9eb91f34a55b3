"""``freewrist reliability``: the fault campaign (docs/reliability.md).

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

Each case is data (``FaultCase``): how the session is set up before the fault,
how the fault is injected, and how its injection is shown in the backend. A new
fault is one entry of ``CASES`` (and, in C++, one ``FaultCause`` with its name
in ``kFaultCauseNames`` and its check in ``SafetyMonitor``).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import Callable, Optional

import numpy as np

from . import _core as core

T_INJECT = 0.5  # s: the session runs LOCKED (or as the case says) before the fault
T_AFTER = 0.5   # s after the injection

# The injected faults' parameters (shared by the injections and the evidence probes).
JUMP_RAD = 0.05
NOISE_STD_RAD = 0.02
NOISE_TICKS = 200          # the burst lasts 0.2 s at 1 kHz...
NOISE_PROBE_TICK = 100     # ...and is probed half-way, well after its 20-tick bound
DERATED_TORQUE_NM = 3.0
STALL_PERIODS = 5
SHOVE_N, SHOVE_TICKS = 150.0, 60


@dataclass
class Run:
    """One case's run, as its injection and its evidence probe see it."""

    session: object               # the SimSession (the scripted case: a ScriptedRun)
    t0: float                     # the first tick with the fault
    t_before: float               # the last tick before it
    stall_periods: int = 0        # the injection may stall the loop (a late tick)...
    force: Optional[np.ndarray] = None  # ...or push at W (one row per tick after the injection)
    tr: object = None             # what the run recorded from t0 on (set before the evidence is probed)


def _locked(session) -> None:
    """The default setup: the session stays LOCKED where enable() put it."""


@dataclass
class FaultCase:
    name: str
    expected: tuple           # the FaultCause names that may latch (the first detector to see it)
    max_ticks_to_fault: int   # the bound we state (and test)
    description: str
    # inject(run): schedule the fault at run.t0 (or stall, push, disable...); evidence(run) -> (injected, how):
    # the fault shown in effect in the backend, independently of what the supervisor detected.
    inject: Callable
    evidence: Callable
    setup: Callable = _locked  # setup(session): the mode (and goal) the fault meets
    # How far W may move (mm, the true W from the injection to the end of the run): the bounds we
    # state (and test). A fault caught before the controller acts on it moves nothing (< 0.1 mm).
    max_wrist_motion_mm: float = 0.1
    min_wrist_motion_mm: float = 0.0  # > 0: the scenario must move W (else it does not test what it says)
    probe_at_tick: Optional[int] = None  # probe the evidence this many ticks after the injection (a fault that ends)
    holding: bool = False      # the safe state is the motors holding the arm (a brake that never engages)
    readable_at_end: bool = True  # False: a backend in ERROR cannot be read, its last brake feedback is stale
    runner: Optional[Callable] = None  # runner(case) -> FaultOutcome; default: a fresh SimSession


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


# ---------------------------------------------------------------- injections and evidence

def _encoder_fault(kind: str, joint: int, lasts_ticks: Optional[int] = None, magnitude: float = 0.0):
    """inject(run): the encoder fault `kind` on `joint` from run.t0 (for lasts_ticks, or for good)."""
    def inject(run: Run) -> None:
        t_end = {} if lasts_ticks is None else {"t_end": run.t0 + lasts_ticks * run.session.period}
        run.session.backend.inject(getattr(core.InjectedFaultType, kind), joint=joint, t_start=run.t0,
                                   magnitude=magnitude, **t_end)
    return inject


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


def _encoder_evidence(joint: int, shows: Callable, attempts: int = 1):
    """evidence(run): the encoder's reading against the plant's true angle; shows(reading, truth,
    resolution, run) -> (the fault is in effect, extra text). A noise draw may be small: draw again."""
    def evidence(run: Run) -> tuple:
        for _ in range(attempts):
            probe = _probe_encoder(run.session, joint)
            if probe is None:
                return False, f"joint {joint}: the probe read failed"
            reading, truth, res = probe
            ok, extra = shows(reading, truth, res, run)
            text = f"joint {joint} reads {reading:.6f} rad, truly {truth:.6f} rad{extra}"
            if ok:
                return True, text
        return False, text
    return evidence


def _reads_zero(reading, truth, res, run):
    return reading == 0.0 and abs(truth) > 2 * res, ""


def _frozen_at_injection(joint: int):
    def shows(reading, truth, res, run):
        # Frozen at what it read at the injection (the supervisor's first reading after it),
        # while the joint moved on.
        frozen = float(np.asarray(run.tr.q_active)[0, joint])
        return reading == frozen and abs(reading - truth) > 2 * res, f" (read {frozen:.6f} rad at the injection)"
    return shows


def _offset_by_the_jump(reading, truth, res, run):
    return abs(reading - truth - JUMP_RAD) <= 2 * res, ""


def _off_the_truth(reading, truth, res, run):
    return abs(reading - truth) > 2 * res, ""


def _inject_type(kind: str, **kwargs):
    def inject(run: Run) -> None:
        run.session.backend.inject(getattr(core.InjectedFaultType, kind), t_start=run.t0, **kwargs)
    return inject


def _backend_error_evidence(failing: str):
    """evidence(run): the backend ended in ERROR and, recovered, `failing` ('read' or 'write') fails again."""
    def evidence(run: Run) -> tuple:
        b = run.session.backend
        if b.lifecycle_state != core.LifecycleState.ERROR:
            return False, f"the backend ended {b.lifecycle_state.name}, not ERROR"
        if b.recover() != core.HalStatus.OK:
            return False, "the backend could not be recovered to probe it"
        if failing == "read":
            status, _ = b.read(run.session.time)
            return status == core.HalStatus.ERROR, f"ended in ERROR; recovered, read() gives {status.name}"
        read_status, _ = b.read(run.session.time)
        b.activate()
        status = b.write(run.session.time, np.zeros(3))
        return (read_status == core.HalStatus.OK and status == core.HalStatus.ERROR,
                f"ended in ERROR; recovered, read() gives {read_status.name}, write() {status.name}")
    return evidence


def _derated_evidence(run: Run) -> tuple:
    b = run.session.backend
    # The supervisor asked the shoulder for more than the derated drive gives...
    asked = float(np.abs(np.asarray(run.tr.tau_command)[:, 1]).max())
    # ...and the drive, asked for twice that limit, delivers the limit (one physics step, brakes on).
    ask = 2.0 * DERATED_TORQUE_NM
    write = b.write(run.session.time, np.array([0.0, ask, 0.0]))
    status, state = b.read(run.session.time + core.SimBackendConfig().physics_step_s)
    delivered = float(state.tau_active[1]) if status == core.HalStatus.OK else float("nan")
    ok = (write == core.HalStatus.OK and asked > DERATED_TORQUE_NM + 0.1
          and abs(delivered - DERATED_TORQUE_NM) <= 1e-9)
    return ok, (f"the supervisor asked the shoulder for up to {asked:.2f} N m; asked for {ask:.2f},"
                f" the drive delivers {delivered:.2f}")


def _brake_failure_then_disable(run: Run) -> None:
    run.session.backend.inject(core.InjectedFaultType.BRAKE_FAILURE, t_start=run.session.time)  # from now on
    run.session.supervisor.disable()  # the brakes are asked to engage... and do not


def _brake_evidence(run: Run) -> tuple:
    b = run.session.backend
    status = b.set_brakes(True)
    engaged = bool(b.brakes_engaged)
    return (status == core.HalStatus.OK and not engaged and not np.asarray(run.tr.brakes_engaged).any(),
            f"asked to engage (again), the brakes report {'engaged' if engaged else 'not engaged'}")


def _stall(run: Run) -> None:
    run.stall_periods = STALL_PERIODS


def _stall_evidence(run: Run) -> tuple:
    period = run.session.period
    gap = float(np.asarray(run.tr.t)[0] - run.t_before)
    ok = abs(gap - (STALL_PERIODS + 1) * period) <= 1e-9
    return ok, f"the first tick after the stall came {gap / period:.3f} periods after the last"


def _shove(run: Run) -> None:
    run.force = np.zeros((int(round(T_AFTER / run.session.period)), 3))
    run.force[:SHOVE_TICKS, 1] = SHOVE_N


def _shove_evidence(run: Run) -> tuple:
    pushed = np.linalg.norm(np.asarray(run.tr.O_external_force), axis=1)
    ok = bool(np.all(pushed[:SHOVE_TICKS] == SHOVE_N) and not pushed[SHOVE_TICKS:].any())
    return ok, f"the backend applied {pushed.max():.1f} N at W for {int(np.count_nonzero(pushed))} ticks"


def _moving_sideways(session) -> None:
    # W is moving sideways (30 mm goal) when the fault comes.
    sup = session.supervisor
    sup.request_mode(core.Mode.ADJUSTMENT)
    sup.set_wrist_goal(sup.last_tick.O_W + np.array([0.0, 0.03, 0.0]))


def _free(session) -> None:
    session.supervisor.request_mode(core.Mode.FREE)


def _nan_reading(run: Run) -> None:
    run.session.backend.script(q_active=[np.nan, 0.7, -0.7])


def _nan_evidence(run: Run) -> tuple:
    # The backend serves the NaN, and the supervisor read it (every tick since).
    status, after = run.session.backend.read(998e-3)
    reads = int(after.sequence) - int(run.session.sequence_before) - 1
    injected = status == core.HalStatus.OK and bool(np.isnan(after.q_active[0])) and reads >= 1
    return injected, f"the backend serves q_active[0] = {after.q_active[0]}; the supervisor read it {reads} times"


CASES = [
    FaultCase("encoder dropout", ("ENCODER_JUMP",), 1, "the shoulder-pitch encoder reads 0 counts",
              inject=_encoder_fault("ENCODER_DROPOUT", 1), evidence=_encoder_evidence(1, _reads_zero)),
    # W is moving sideways when the encoder freezes: it goes on until the mismatch latches.
    FaultCase("encoder stuck", ("ENCODER_MISMATCH",), 100,
              "the shoulder-yaw encoder freezes while the robot moves W sideways (ADJUSTMENT)",
              inject=_encoder_fault("ENCODER_STUCK", 0), evidence=_encoder_evidence(0, _frozen_at_injection(0)),
              setup=_moving_sideways, max_wrist_motion_mm=5.0, min_wrist_motion_mm=0.5),
    FaultCase("encoder jump", ("ENCODER_JUMP",), 1, "the elbow reading jumps by 0.05 rad",
              inject=_encoder_fault("ENCODER_JUMP", 2, magnitude=JUMP_RAD),
              evidence=_encoder_evidence(2, _offset_by_the_jump)),
    FaultCase("encoder noise burst", ("ENCODER_JUMP",), 20, "a wrist encoder gets 0.02 rad of noise",
              inject=_encoder_fault("ENCODER_NOISE_BURST", 4, lasts_ticks=NOISE_TICKS, magnitude=NOISE_STD_RAD),
              evidence=_encoder_evidence(4, _off_the_truth, attempts=3), probe_at_tick=NOISE_PROBE_TICK),
    FaultCase("backend read error", ("BACKEND_READ_ERROR",), 1, "read() returns ERROR",
              inject=_inject_type("READ_ERROR"), evidence=_backend_error_evidence("read"), readable_at_end=False),
    FaultCase("backend write error", ("BACKEND_WRITE_ERROR",), 1, "write() returns ERROR",
              inject=_inject_type("WRITE_ERROR"), evidence=_backend_error_evidence("write"), readable_at_end=False),
    # The arm sags until the following error (limit 40 mm) latches, then the brakes stop it within 5 mm.
    FaultCase("torque saturating", ("FOLLOWING_ERROR", "VELOCITY_LIMIT"), 3000,
              "the shoulder drive is derated to 3 N m (overheated) for good: below the arm's 3.8 N m of gravity,"
              " its torque saturates and the arm sags",
              inject=_inject_type("TORQUE_DERATING", joint=1, magnitude=DERATED_TORQUE_NM),
              evidence=_derated_evidence, max_wrist_motion_mm=45.0, min_wrist_motion_mm=10.0),
    # The motors hold the arm in place of the brakes: it does not fall.
    FaultCase("brake fails to engage", ("BRAKE_FAILURE",), 1,
              "the brakes do not engage when the clinician disables the robot",
              inject=_brake_failure_then_disable, evidence=_brake_evidence, max_wrist_motion_mm=0.5, holding=True),
    FaultCase("late tick", ("WATCHDOG",), 1, "the loop stalls for 5 periods", inject=_stall, evidence=_stall_evidence),
    # FREE mode gives way to the shove until the velocity limit latches; the brakes (limited holding
    # torque) then slow the arm while the shove goes on.
    FaultCase("violent shove", ("VELOCITY_LIMIT", "ENCODER_JUMP"), 200, "a 150 N shove at W for 60 ms in FREE mode",
              inject=_shove, evidence=_shove_evidence, setup=_free, max_wrist_motion_mm=40.0, min_wrist_motion_mm=5.0),
    FaultCase("non-finite reading", ("NON_FINITE_STATE",), 1, "a NaN joint reading (scripted backend)",
              inject=_nan_reading, evidence=_nan_evidence, runner=lambda case: _run_scripted(case)),
]


# ---------------------------------------------------------------- running a case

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
    if case.runner is not None:
        return case.runner(case)
    session = _session()
    period = session.period
    sup = session.supervisor
    case.setup(session)
    session.run(int(round(T_INJECT / period)) - 1)
    run = Run(session, t0=session.time + period, t_before=session.time)  # the fault from the next tick on
    W0 = np.array(session.backend.true_wrist_position)
    case.inject(run)
    session.skip_ticks(run.stall_periods)
    n_after = int(round(T_AFTER / period))

    def run_for(start: int, n: int):
        """Ticks start .. start + n after the injection (with their rows of the push, if any)."""
        return session.run(n) if run.force is None else session.run(n, run.force[start:start + n])

    evidence = None
    if case.probe_at_tick is not None:  # probe the fault while it lasts, then run on
        run.tr = run_for(0, case.probe_at_tick)
        evidence = case.evidence(run)
        run.tr = _join(run.tr, run_for(case.probe_at_tick, n_after - case.probe_at_tick))
    else:
        run.tr = run_for(0, n_after)
    tr = run.tr
    fault_rows = np.nonzero(tr.mode == int(core.Mode.FAULT))[0]
    detected = core.FaultCause(int(tr.fault[fault_rows[0]])).name if fault_rows.size else "NONE"
    # A fault latched between ticks (disable() meeting a failed brake) counts as the first tick's.
    ticks_to_fault = int(fault_rows[0] + 1) if fault_rows.size else -1
    faulted = tr.mode == int(core.Mode.FAULT)
    # The safe state: zero torque; a brake that never engages: the motors holding the arm (never zero).
    output = np.any(tr.tau_command != 0.0, axis=1) if case.holding else np.all(tr.tau_command == 0.0, axis=1)
    safe = np.nonzero(faulted & output)[0]
    brakes = session.backend.brakes_engaged  # the truth (a failed backend's last reading may be stale)
    ticks_to_safe = int(safe[0] + 1) if safe.size else -1
    dump = sup.flight_recorder(True)
    limits = core.ApolloModel().joint_torque_max[:3]
    torques = np.abs(np.asarray(tr.tau_command))
    assert np.isfinite(torques).all() and (torques <= limits + 1e-9).all()
    motion = float(np.linalg.norm(np.asarray(tr.O_W_true) - W0, axis=1).max() * 1e3)
    # Last: the probes may change the backend (recover it, write to it).
    injected, how = evidence if evidence is not None else case.evidence(run)
    return FaultOutcome(
        name=case.name, description=case.description, injected=bool(injected), detected=detected,
        expected=" or ".join(case.expected),
        ok=_ok(case, bool(injected), detected, ticks_to_fault, motion),
        ticks_to_fault=ticks_to_fault, ticks_to_safe_state=ticks_to_safe, max_ticks_to_fault=case.max_ticks_to_fault,
        wrist_motion_mm=motion, brakes_engaged_at_end=bool(brakes), max_abs_torque_nm=float(torques.max()),
        lost_records=_lost_records(dump, period, allowed_gaps=run.stall_periods), injection_evidence=how,
        max_wrist_motion_mm=case.max_wrist_motion_mm, min_wrist_motion_mm=case.min_wrist_motion_mm,
        safe_state_held=_safe_state_held(tr.mode, tr.tau_command, ticks_to_fault - 1, ticks_to_safe - 1, case.holding,
                                         tr.brakes_engaged if case.readable_at_end and not case.holding else None))


def _ok(case: FaultCase, injected: bool, detected: str, ticks_to_fault: int, motion_mm: float) -> bool:
    return (injected and detected in case.expected and 0 < ticks_to_fault <= case.max_ticks_to_fault
            and case.min_wrist_motion_mm <= motion_mm <= case.max_wrist_motion_mm)


@dataclass
class ScriptedRun:
    """The session of a case on the scripted backend (a NaN the simulator cannot produce)."""

    backend: object
    supervisor: object
    sequence_before: int = 0  # the backend's read count before the injection


def _run_scripted(case: FaultCase) -> FaultOutcome:
    backend = core.ScriptedBackend()
    sup = core.Supervisor(backend)
    sup.enable(0.0)
    for k in range(1, 500):
        sup.tick(k * 1e-3)
    # The backend's read count before the fault (a probe at the last tick's time changes nothing).
    _, before = backend.read(499e-3)
    W0 = np.array(sup.last_tick.O_W)
    run = Run(ScriptedRun(backend, sup, int(before.sequence)), t0=500e-3, t_before=499e-3)
    case.inject(run)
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
    injected, how = case.evidence(run)
    return FaultOutcome(
        name=case.name, description=case.description, injected=injected, detected=detected,
        expected=" or ".join(case.expected), ok=_ok(case, injected, detected, ticks, motion),
        ticks_to_fault=ticks, ticks_to_safe_state=safe, max_ticks_to_fault=case.max_ticks_to_fault,
        wrist_motion_mm=motion,  # the supervisor's W (a scripted backend has no true one)
        brakes_engaged_at_end=bool(backend.brakes_engaged), max_abs_torque_nm=tau_max,
        lost_records=_lost_records(sup.flight_recorder(True), 1e-3), injection_evidence=how,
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
