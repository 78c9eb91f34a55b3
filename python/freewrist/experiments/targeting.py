"""Tip targeting studies (paper Sec. 4) on the orifice simulator, and the experiment API they share.

- ``freewrist targeting``: the paper's protocol (Sec. 4.1): a 40 mm square in
  the lateral plane of the insertion frame, targets 1-4 the side midpoints
  (20 mm from the centre), 5-8 the corners (28.3 mm); each move starts from
  the centre; 3 rounds, 24 moves; open loop (Eq. 4) with the fixed RCM
  J = diag(-1.55, 1, -1.55) and Broyden (the paper's rows) and the default
  estimator from the same start; and the Table 2 protocol (10 mm moves to
  targets 1-4, ALAM against J = diag(-0.8, 1, -0.8), and the default).
- ``freewrist closed-loop``: Eq. 18 with a continuously updated J against a
  fixed one: final error, time to converge within 0.5 mm, and the path of the
  instantaneous rotation centre (Figure 13).

Every move runs in C++ (SimSession.run_until_move_ends); Python only sequences
the moves. Before targeting, the clinician sweeps the probe a little in FREE
mode (the estimator runs all along, as on the robot), then lets go.

The experiment API (stable: docs/experiments.md): :func:`paper_estimator`,
:func:`make_rig`, :func:`move` (a :class:`MoveRecord`), :func:`return_to_centre`,
:func:`summarize_moves`, :data:`DEFAULT_ESTIMATOR`.
"""

from __future__ import annotations

import collections
import functools
import json
import math
import os
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .. import _core as core
from .. import logs, protocols, replay, scenarios, tissue
from ..progress import Progress
from . import conditions as conditions_module
from . import paper
from .conditions import BASELINE, Conditions
from ..cli_args import int_in

SCENARIO = "targeting_phantom"
FIXED_RCM_J = np.array(paper.FIXED_LEVER_ARM_J)
TABLE2_FIXED_J = np.diag([-0.8, 1.0, -0.8])
NOMINAL_SCENARIO = "vagina"  # fixed-nominal: J of this scenario's unperturbed patient at the nominal pose

#: The estimator of targeting and closed loop where the paper does not name one: the best one measured
#: (the report's "Choice of the default estimator" gives the figures). The paper's rows keep theirs.
DEFAULT_ESTIMATOR = "tissue-motion"

#: How a move ends, from the study's point of view.
OUTCOMES = ("ARRIVED", "TIMEOUT", "ABORTED", "REFUSED")
#: Moves that ran to their end (arrived, or ran out of time still under control): the errors are theirs.
DONE = ("ARRIVED", "TIMEOUT")
HALF_MM = 0.5e-3

# Targets in the lateral plane (x_I, z_I) of the insertion frame, metres.
SQUARE_HALF_SIDE_M = 0.020


def square_targets(half_side: float = SQUARE_HALF_SIDE_M) -> dict:
    """Targets 1-4: side midpoints; 5-8: corners (the paper's numbering order is ours)."""
    h = half_side
    return {1: (h, 0.0), 2: (0.0, h), 3: (-h, 0.0), 4: (0.0, -h),
            5: (h, h), 6: (-h, h), 7: (-h, -h), 8: (h, -h)}


# ------------------------------------------------------------------ estimators by name

@functools.lru_cache(maxsize=None)
def _nominal_J() -> tuple:
    """J of the unperturbed (average) patient at the nominal pose (once per process)."""
    return tuple(map(tuple, scenarios.load(NOMINAL_SCENARIO).interaction_matrix()))


FIXED_MODELS = {
    "fixed-rcm": "the paper's fixed RCM, J = diag(-1.55, 1, -1.55)",
    "fixed-0.8": "Table 2's constant J = diag(-0.8, 1, -0.8)",
    "fixed-nominal": f"J of the unperturbed {NOMINAL_SCENARIO} patient at the nominal pose",
    "fixed-true": "J of the study's own scenario at the nominal pose (the truth at the centre)",
}


def estimator_names() -> list[str]:
    """Every name paper_estimator accepts: the factory's (freewrist.replay) and the studies' fixed models."""
    return list(replay.ESTIMATOR_NAMES) + list(FIXED_MODELS)


def _as_scenario(scenario):
    if scenario is None or isinstance(scenario, scenarios.Scenario):
        return scenario
    if isinstance(scenario, dict):
        return scenarios.build(scenario, scenario.get("scenario", {}).get("name", "(data)"))
    return scenarios.load(scenario)


def paper_estimator(name: str, scenario=None, **params):
    """A fresh estimator by name, with the paper's parameters (J_init = diag(-0.15, 1, -0.15), r_eps,
    alpha, lambda) and ``params`` on top (freewrist.replay.make_estimator's keywords).

    ``name``: any factory name (``replay.ESTIMATOR_NAMES``) or a fixed model of the studies
    (:data:`FIXED_MODELS`); ``fixed-true`` needs the ``scenario`` (a Scenario, a name or raw data).
    Raises ValueError naming the known names.
    """
    if name in FIXED_MODELS:
        if name == "fixed-true":
            if scenario is None:
                raise ValueError("paper_estimator('fixed-true'): needs the scenario whose J it takes")
            J = np.asarray(_as_scenario(scenario).interaction_matrix())
        else:
            J = {"fixed-rcm": FIXED_RCM_J, "fixed-0.8": TABLE2_FIXED_J}.get(name)
            J = np.array(_nominal_J()) if J is None else J
        if params:  # the factory's fixed model with the paper's parameters and these on top
            return replay.make_estimator("fixed", np.asarray(J, float), **{**paper.PARAMS, **params})
        return core.FixedEstimator(J)
    if name not in replay.ESTIMATOR_NAMES:
        raise ValueError(f"unknown estimator {name!r}: expected one of {', '.join(estimator_names())}")
    return replay.make_estimator(name, np.array(paper.J_INIT), **{**paper.PARAMS, **params})


# ------------------------------------------------------------------ the rig

@dataclass
class TargetingRig:
    """A simulated session on a scenario with an estimator, ready to target."""

    scenario: scenarios.Scenario
    session: core.SimSession
    estimator: core.JacobianEstimator
    frame: core.InsertionFrame
    W_centre: np.ndarray
    T_centre: np.ndarray
    config: core.ControllerConfig | None = None
    conditions: Conditions = BASELINE
    estimator_name: str = ""


def make_rig(estimator, scenario=None, explore_seed: int | None = 7, explore_sweep_m=(0.008, 0.012),
             config: core.ControllerConfig | None = None, conditions: Conditions = BASELINE,
             scenario_name: str | None = None) -> TargetingRig:
    """A session on the scenario with the estimator attached, LOCKED at the centre, ready to target.

    ``estimator``: an estimator object or a name for :func:`paper_estimator` (then with
    ``conditions.estimator_params``). ``scenario``: a Scenario, a built-in name or path, or raw data
    (default ``targeting_phantom``; ``scenario_name`` is the older spelling). If ``explore_seed`` is not
    None (and ``conditions.explore``), the hand first sweeps W by ``explore_sweep_m`` (lo, hi; m) in FREE
    mode while the estimator runs (protocols.movement_2_path), then lets go. ``conditions`` turn
    effects of the simulator off (freewrist.experiments.conditions); ``config``: the controller's.
    """
    if scenario is None:
        scenario = scenario_name or SCENARIO
    scenario = _as_scenario(scenario)
    if not conditions.is_baseline:
        changed = conditions.apply_to_scenario(scenario.data)
        if changed != scenario.data:
            scenario = scenarios.build(changed, f"{scenario.name} ({conditions.label()})")
    name = ""
    if isinstance(estimator, str):
        name = estimator
        estimator = paper_estimator(estimator, scenario=scenario, **dict(conditions.estimator_params))
    scenario.environment.reset()
    backend = conditions.backend_config()
    environment = scenario.environment
    explore_ticks = 0
    if explore_seed is not None and conditions.explore:
        lo, hi = explore_sweep_m
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
            raise ValueError(f"explore_sweep_m: must be (lo, hi) with 0 < lo <= hi, m (got {explore_sweep_m!r})")
        path = protocols.movement_2_path(seed=explore_seed, sweep_m=(lo, hi))
        grip = core.HandGrip()
        grip.release_at_end = True
        environment, explore_ticks = protocols.hand_guided(scenario.environment, path, backend, 0.2, grip)
    config = conditions.controller_config(config)
    session = core.SimSession(backend, controller_config=config, environment=environment)
    if session.enable() != core.CommandStatus.ACCEPTED:
        raise RuntimeError("the supervisor refused to enable")
    supervisor = session.supervisor
    supervisor.attach_estimator(estimator)
    supervisor.set_workspace(scenario.workspace())
    if explore_ticks:
        supervisor.request_mode(core.Mode.FREE)
        session.run(explore_ticks)
        supervisor.request_mode(core.Mode.LOCKED)
    session.run(1000)  # settle, LOCKED
    record = supervisor.last_tick
    return TargetingRig(scenario, session, estimator, supervisor.insertion_frame,
                        np.array(record.O_W), np.array(record.O_T), supervisor.config, conditions, name)


def return_to_centre(rig: TargetingRig, settle_s: float = 1.0, timeout_s: float = 8.0) -> None:
    """W back to the centre pose (ADJUSTMENT on W), then LOCKED: the next move starts from the centre."""
    supervisor = rig.session.supervisor
    supervisor.request_mode(core.Mode.ADJUSTMENT)
    supervisor.set_wrist_goal(rig.W_centre)
    period = rig.session.period
    for _ in range(int(timeout_s / 0.5)):
        rig.session.run(int(0.5 / period))
        if np.linalg.norm(supervisor.last_tick.O_W - rig.W_centre) < 0.3e-3:
            break
    supervisor.request_mode(core.Mode.LOCKED)
    rig.session.run(int(settle_s / period))


# ------------------------------------------------------------------ truth

@dataclass
class Reachability:
    """Whether a target can be reached, from the simulator's truth at the start of the move."""

    reachable: bool
    reasons: list            # OUTSIDE_WORKSPACE (<check>), TRUE_J_ILL_CONDITIONED, WRIST_STEP_TOO_LARGE
    true_min_singular_value: float
    true_wrist_step_m: float
    workspace_check: str
    true_J: np.ndarray       # insertion frame of the rig
    true_singular_margin: float = float("nan")  # true_min_singular_value / the refusal threshold (1: the edge)


def true_state(rig: TargetingRig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(O_W, O_T, I_J): the simulator's true wrist centre and tip, and the true J there (tissue state now,
    insertion frame of the rig), by finite differences of the equilibrium."""
    backend = rig.session.backend
    O_W, O_T = np.array(backend.true_wrist_position), np.array(backend.true_tip_position)
    axis = (O_T - O_W) / np.linalg.norm(O_T - O_W)
    J = tissue.interaction_matrix(rig.scenario.environment, O_W, axis, rig.scenario.probe_length,
                                  R_IO=np.asarray(rig.frame.R_IO), t=float(backend.sim_time))
    return O_W, O_T, J


def reachability(rig: TargetingRig, O_T_target) -> Reachability:
    """Reachable = inside the workspace, the true J's smallest singular value >= the controller's refusal
    threshold (TargetingConfig.min_singular_value), and the true wrist step |J_true^-1 (T_d - T)| within
    max_wrist_step_m: what a perfect estimator would be allowed to do."""
    config = rig.config or rig.session.supervisor.config
    threshold = float(config.targeting.min_singular_value)
    max_step = float(config.targeting.max_wrist_step_m)
    _, O_T, I_J = true_state(rig)
    O_target = np.asarray(O_T_target, float)
    check = rig.scenario.workspace().check(O_target)
    reasons = []
    if check != core.WorkspaceCheck.INSIDE:
        reasons.append(f"OUTSIDE_WORKSPACE ({check.name})")
    singular = np.linalg.svd(I_J, compute_uv=False)
    if not singular[-1] >= threshold:
        reasons.append("TRUE_J_ILL_CONDITIONED")
    I_error = np.asarray(rig.frame.vector_to_insertion(O_target - O_T))
    try:
        step = float(np.linalg.norm(np.linalg.solve(I_J, I_error)))
    except np.linalg.LinAlgError:
        step = math.inf
    if not step <= max_step:
        reasons.append("WRIST_STEP_TOO_LARGE")
    return Reachability(not reasons, reasons, float(singular[-1]), step, check.name, I_J,
                        float(singular[-1]) / threshold)


def organ_motion(scenario: scenarios.Scenario):
    """The truth of the tissue's own motion at the tip: t (s, array) -> base-frame offsets (N, 3) of a
    point attached to the organ at the tip (the breathing of the tip contact's rest point, or of the
    patient frame at gain 1 without one). Creep is not organ motion (the tissue yielding to the probe)."""
    breathing = scenario.data.get("breathing") or {}
    amplitude = np.asarray(breathing.get("amplitude_m", [0.0, 0.0, 0.0]), float)
    gain = 1.0
    for contact in scenario.data.get("point_contact") or []:
        if contact.get("arc_length_m") is None:  # at the tip
            gain = float(contact.get("breathing_gain", 1.0))
            break
    O_amplitude = scenario.frame.vector_to_base(gain * amplitude)
    frequency, phase = float(breathing.get("frequency_hz", 0.0)), float(breathing.get("phase_rad", 0.0))

    def offset(t):
        t = np.atleast_1d(np.asarray(t, float))
        return np.sin(2 * np.pi * frequency * t + phase)[:, None] * O_amplitude[None, :]
    return offset


# ------------------------------------------------------------------ one move

@dataclass
class MoveRecord:
    """One tip move, honestly accounted (units in the names; positions in the rig's insertion frame)."""

    target: int                 # the index the caller gave (the square's target number in the studies)
    law: str                    # OPEN_LOOP | CLOSED_LOOP
    status: str                 # the supervisor's answer to start_tip_move (CommandStatus name)
    outcome: str                # ARRIVED | TIMEOUT | ABORTED | REFUSED
    desired_mm: list            # I_ displacement asked (x, y, z)
    achieved_mm: list           # I_ displacement obtained at T (measured), at the end
    error_mm: float             # the paper's: |desired - achieved| in the lateral plane (measured T)
    accuracy: float             # 1 - error / |desired|
    error_3d_mm: float          # |T_end - T_target|, the full 3-D error (measured T, as the supervisor sees it)
    duration_s: float
    time_to_half_mm_s: float    # from the start until |T - T_target| entered 0.5 mm for good (NaN: never)
    J_start: list = field(default_factory=list)
    cause: str = ""             # REFUSED: the CommandStatus; ABORTED: ILL_CONDITIONED, WRIST_TRAVEL, FAULT (<cause>), MODE_CHANGE
    identified: bool = False    # an identification motion ran first (J refused the move before it)
    identification_s: float = 0.0
    target_frame: str = "BASE"  # BASE | TISSUE (closed loop: the target moves with the estimated breathing)
    wrist_travel_max_mm: float = float("nan")  # the largest |W - W_start| during the move
    supervisor_outcome: str = ""  # the C++ MoveOutcome
    reachable: bool = True
    unreachable_reasons: list = field(default_factory=list)
    true_min_singular_value: float = float("nan")
    true_singular_margin: float = float("nan")  # true_min_singular_value / the refusal threshold (1: the edge)
    true_wrist_step_mm: float = float("nan")
    workspace_check: str = ""
    error_3d_true_mm: float = float("nan")    # |T_true_end - T_target| (the simulator's exact tip)
    t_start_s: float = float("nan")
    estimator_updates: int = 0
    fallback_ticks: int = 0     # ticks the supervisor targeted with its fallback J (estimator stale)
    hold_s: float = 0.0         # the window before the end the hold errors are taken over
    hold_error_max_mm: float = float("nan")   # max |T_true - T_target| over the window (base-frame target)
    hold_error_rms_mm: float = float("nan")
    tissue_error_max_mm: float = float("nan")  # the same for a target attached to the organ (moves with it)
    tissue_error_rms_mm: float = float("nan")
    within_half_mm: bool = False  # ARRIVED and hold_error_max_mm <= 0.5 (the closed loop's score)

    @property
    def done(self) -> bool:
        return self.outcome in DONE


def _tip_law(law):
    if isinstance(law, core.TipLaw):
        return law
    key = str(law).upper().replace("-", "_")
    aliases = {"OPEN": "OPEN_LOOP", "CLOSED": "CLOSED_LOOP"}
    try:
        return getattr(core.TipLaw, aliases.get(key, key))
    except AttributeError:
        raise ValueError(f"law: expected OPEN_LOOP or CLOSED_LOOP (got {law!r})") from None


def _abort_cause(rig: TargetingRig, result) -> str:
    name = result.outcome.name
    explicit = getattr(result, "cause", None)  # a MoveResult that names its own cause
    if explicit is not None and getattr(explicit, "name", "NONE") != "NONE":
        return explicit.name
    if name == "WRIST_TRAVEL_LIMIT":
        return "WRIST_TRAVEL"
    if name == "ILL_CONDITIONED":
        targeting_config = (rig.config or rig.session.supervisor.config).targeting
        # The same outcome ends a move whose W goal left its bound (the step limit and the travel bound,
        # TipMoveController): told apart by the last goal.
        goal_bound = min(float(targeting_config.max_wrist_step_m), float(targeting_config.max_wrist_travel_m))
        if not np.linalg.norm(np.asarray(result.W_goal) - np.asarray(result.W_start)) <= goal_bound:
            return "WRIST_TRAVEL"
        return "ILL_CONDITIONED"
    if name == "FAULT":
        return f"FAULT ({rig.session.supervisor.fault_cause.name})"
    if name == "ABORTED":
        return "MODE_CHANGE"
    return name


def hold_errors(t, O_T_true, O_target, motion, t_start: float, hold_s: float) -> dict:
    """Errors of the exact tip over the hold window, the last ``hold_s`` seconds of a move (t: tick times,
    s; O_T_true (N, 3), O_target, m): against the base-frame target, and against a target attached to the
    organ (moved by motion(t) - motion(t_start), see organ_motion). Maximum and RMS, mm."""
    t = np.asarray(t, float)
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    window = t >= t[-1] - hold_s + 0.5 * period
    O_T = np.asarray(O_T_true, float)[window]
    base = np.linalg.norm(O_T - O_target, axis=1)
    tissue_target = O_target + motion(t[window]) - motion([t_start])
    attached = np.linalg.norm(O_T - tissue_target, axis=1)
    return {"hold_error_max_mm": float(base.max() * 1e3), "hold_error_rms_mm": float(np.sqrt(np.mean(base**2)) * 1e3),
            "tissue_error_max_mm": float(attached.max() * 1e3),
            "tissue_error_rms_mm": float(np.sqrt(np.mean(attached**2)) * 1e3)}


def scored_within(outcome: str, hold_error_max_mm: float) -> bool:
    """The closed loop's score: the move arrived and the exact tip stayed within 0.5 mm over the hold."""
    return bool(outcome == "ARRIVED" and hold_error_max_mm <= HALF_MM * 1e3)


def _target_frame(frame):
    if isinstance(frame, core.TargetFrame):
        return frame
    try:
        return getattr(core.TargetFrame, str(frame).upper())
    except AttributeError:
        raise ValueError(f"target_frame: expected BASE or TISSUE (got {frame!r})") from None


def _run_move(rig: TargetingRig, offset, law, index: int, tolerance, timeout: float, hold_s, target_frame="BASE"):
    law = _tip_law(law)
    target_frame = _target_frame(target_frame)
    try:
        I_offset = np.asarray(offset, float)
    except (TypeError, ValueError):
        raise ValueError(f"offset: must be 3 numbers (x, y, z in the insertion frame, m), got {offset!r}") from None
    if I_offset.shape != (3,):
        raise ValueError(f"offset: must be 3 numbers (x, y, z in the insertion frame, m), got shape {I_offset.shape}")
    for name, value in (("timeout", timeout), ("tolerance", tolerance), ("hold_s", hold_s)):
        if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"{name}: must be a finite number > 0 (got {value!r})")
    if tolerance is None:  # open loop cannot see T: its tolerance is on W, within joint friction's stick band
        tolerance = 0.3e-3 if law == core.TipLaw.OPEN_LOOP else 0.1e-3
    supervisor = rig.session.supervisor
    J_start = np.array(rig.estimator.J)
    T_start = np.array(supervisor.last_tick.O_T)
    target = T_start + np.asarray(rig.frame.vector_to_base(I_offset))
    reach = reachability(rig, target)
    common = dict(J_start=J_start.tolist(), reachable=reach.reachable, unreachable_reasons=list(reach.reasons),
                  true_min_singular_value=reach.true_min_singular_value,
                  true_singular_margin=reach.true_singular_margin,
                  true_wrist_step_mm=reach.true_wrist_step_m * 1e3, workspace_check=reach.workspace_check,
                  t_start_s=float(rig.session.time))
    common["target_frame"] = target_frame.name
    status = supervisor.start_tip_move(target, law, tolerance, timeout, target_frame)
    nan = float("nan")
    if status != core.CommandStatus.ACCEPTED:
        return MoveRecord(index, law.name, status.name, "REFUSED", (I_offset * 1e3).tolist(), [nan] * 3, nan, nan,
                          nan, 0.0, nan, cause=status.name, **common), None
    identification_s = 0.0
    if supervisor.move_result.identified:  # the identification motion first: the move's own time after it
        identification_s = identification_duration_s(supervisor.config)
    trajectory = rig.session.run_until_move_ends(
        int(round((timeout + identification_s + 1.0) / rig.session.period)))
    result = supervisor.move_result
    if result.outcome == core.MoveOutcome.REFUSED:  # still refused after the identification motion
        return MoveRecord(index, law.name, result.refusal.name, "REFUSED", (I_offset * 1e3).tolist(), [nan] * 3, nan,
                          nan, nan, 0.0, nan, cause=result.refusal.name, supervisor_outcome="REFUSED",
                          identified=True, identification_s=float(result.identification_s),
                          estimator_updates=int(result.estimator_updates), **common), trajectory
    if result.outcome == core.MoveOutcome.ACTIVE:  # cannot happen (the timeout ends it): stop it, say so
        supervisor.request_mode(core.Mode.LOCKED)
        result = supervisor.move_result
    outcome = {"ARRIVED": "ARRIVED", "TIMEOUT": "TIMEOUT"}.get(result.outcome.name, "ABORTED")
    cause = "" if outcome in DONE else _abort_cause(rig, result)

    achieved = np.asarray(rig.frame.vector_to_insertion(np.asarray(result.T_end) - T_start))
    lateral = [0, 2]
    desired_norm = np.linalg.norm(I_offset[lateral])
    error = float(np.linalg.norm(I_offset[lateral] - achieved[lateral]))
    # Hold errors from the simulator's exact tip over the last hold_s of the move.
    if hold_s is None:
        hold_s = float((rig.config or supervisor.config).targeting.dwell_s)
    O_T_true = np.asarray(trajectory.O_T_true)
    hold = hold_errors(np.asarray(trajectory.t), O_T_true, target, organ_motion(rig.scenario), float(result.t_start),
                       hold_s)
    scored = hold["tissue_error_max_mm"] if target_frame == core.TargetFrame.TISSUE else hold["hold_error_max_mm"]
    record = MoveRecord(
        target=index, law=law.name, status=status.name, outcome=outcome,
        desired_mm=(I_offset * 1e3).tolist(), achieved_mm=(achieved * 1e3).tolist(),
        error_mm=error * 1e3, accuracy=float(1.0 - error / desired_norm) if desired_norm > 0 else float("nan"),
        error_3d_mm=float(result.tip_error * 1e3), duration_s=float(result.t_end - result.t_start),
        time_to_half_mm_s=float(result.time_to_half_mm), cause=cause, supervisor_outcome=result.outcome.name,
        error_3d_true_mm=float(np.linalg.norm(O_T_true[-1] - target) * 1e3),
        estimator_updates=int(result.estimator_updates),
        fallback_ticks=int(np.count_nonzero(np.asarray(trajectory.estimator_fallback))),
        hold_s=float(hold_s), **hold, within_half_mm=scored_within(outcome, scored),
        identified=bool(result.identified), identification_s=float(result.identification_s),
        wrist_travel_max_mm=float(result.wrist_travel_max_m * 1e3), **common)
    return record, trajectory


def identification_duration_s(config) -> float:
    """How long the identification motion lasts (the controller's IdentificationConfig), s."""
    identification = config.targeting.identification
    return (3 * identification.cycles + 1) * math.pi * identification.amplitude_m / identification.max_speed_m_s



def move(rig: TargetingRig, offset, law, index: int = 0, tolerance: float | None = None, timeout: float = 30.0,
         hold_s: float | None = None, target_frame="BASE") -> MoveRecord:
    """One tip move by ``offset`` (insertion frame of the rig, m) from where the tip is, run to its end.

    ``law``: core.TipLaw or "OPEN_LOOP"/"CLOSED_LOOP"; ``index``: the caller's label of the move
    (MoveRecord.target). ``tolerance`` (m): on W for the open loop (default 0.3 mm), on T for the closed
    loop (default 0.1 mm); ``timeout`` (s). ``hold_s``: the window before the end of the move the hold
    errors are taken over (default the controller's dwell). Reachability is judged on the simulator's
    truth before the move starts; the robot holds LOCKED where the move ended. ``target_frame``:
    "BASE" (a target fixed in the base frame) or "TISSUE" (closed loop: attached to the tissue, moving
    with the breathing the estimator sees; its score is then the tissue-attached error). A move J would
    refuse first makes the identification motion (record.identified) unless the controller's
    targeting.identification is off; ``timeout`` counts from the move proper.
    """
    return _run_move(rig, offset, law, index, tolerance, timeout, hold_s, target_frame)[0]


# ------------------------------------------------------------------ honest summaries

def _rows(records) -> list[dict]:
    return [asdict(r) if isinstance(r, MoveRecord) else dict(r) for r in records]


def _quantiles(values, prefix: str) -> dict:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if not v.size:
        return {f"{prefix}_{k}": float("nan") for k in ("mean", "std", "median", "p95", "max")}
    return {f"{prefix}_mean": float(v.mean()), f"{prefix}_std": float(v.std()),
            f"{prefix}_median": float(np.median(v)), f"{prefix}_p95": float(np.percentile(v, 95)),
            f"{prefix}_max": float(v.max())}


WELL_CONDITIONED_MARGIN = 1.5  # true J's smallest singular value / the refusal threshold


def summarize_moves(records) -> dict:
    """The accounting of a set of moves (MoveRecords or their dicts).

    Counts: moves; reachable / unreachable (by reason); done (ARRIVED or TIMEOUT); aborted and refused
    (by cause); refused among the reachable moves and that rate; within 0.5 mm (closed loop: ARRIVED and
    held within 0.5 mm of the base-frame target over the hold window) among the reachable, and among the
    reachable whose true J is away from the refusal threshold (true_singular_margin >=
    WELL_CONDITIONED_MARGIN). Errors over
    done moves only: 3-D (measured and true), lateral, accuracy, hold and tissue-attached errors.
    """
    rows = _rows(records)
    reachable = [r for r in rows if r["reachable"]]
    done = [r for r in rows if r["outcome"] in DONE]

    def count(items, key):
        return dict(sorted(collections.Counter(key(r) for r in items).items()))

    refused_reachable = sum(1 for r in reachable if r["outcome"] == "REFUSED")
    within_reachable = sum(1 for r in reachable if r.get("within_half_mm"))
    # Away from the edge of reachable: the true J's smallest singular value at least
    # WELL_CONDITIONED_MARGIN x the refusal threshold (where an estimate's error decides less).
    well_conditioned = [r for r in reachable if r.get("true_singular_margin", math.nan) >= WELL_CONDITIONED_MARGIN]
    within_well_conditioned = sum(1 for r in well_conditioned if r.get("within_half_mm"))
    summary = {
        "moves": len(rows), "reachable": len(reachable), "unreachable": len(rows) - len(reachable),
        "unreachable_reasons": dict(sorted(collections.Counter(x for r in rows for x in r["unreachable_reasons"]).items())),
        "done": len(done), "arrived": sum(r["outcome"] == "ARRIVED" for r in rows),
        "timeout": sum(r["outcome"] == "TIMEOUT" for r in rows),
        "aborted": sum(r["outcome"] == "ABORTED" for r in rows),
        "aborted_causes": count([r for r in rows if r["outcome"] == "ABORTED"], lambda r: r["cause"]),
        "refused": sum(r["outcome"] == "REFUSED" for r in rows),
        "refused_causes": count([r for r in rows if r["outcome"] == "REFUSED"], lambda r: r["cause"]),
        "refused_reachable": refused_reachable,
        "refusal_rate_reachable": refused_reachable / len(reachable) if reachable else float("nan"),
        "done_reachable": sum(1 for r in reachable if r["outcome"] in DONE),
        "within_half_mm": sum(1 for r in rows if r.get("within_half_mm")),
        "within_half_mm_reachable": within_reachable,
        "within_rate_reachable": within_reachable / len(reachable) if reachable else float("nan"),
        "well_conditioned_reachable": len(well_conditioned),
        "within_half_mm_well_conditioned": within_well_conditioned,
        "fallback_moves": sum(1 for r in rows if r.get("fallback_ticks", 0) > 0),
        # the identification motion: how often it was needed, and how often the move was then made
        "identified": sum(1 for r in rows if r.get("identified")),
        "identified_reachable": sum(1 for r in reachable if r.get("identified")),
        "identified_done": sum(1 for r in rows if r.get("identified") and r["outcome"] in DONE),
        "accuracy_percent": float(100 * np.mean([r["accuracy"] for r in done])) if done else float("nan"),
        "duration_s_mean": float(np.mean([r["duration_s"] for r in done])) if done else float("nan"),
    }
    for key in ("error_3d_mm", "error_3d_true_mm", "error_mm", "hold_error_max_mm", "tissue_error_max_mm",
                "time_to_half_mm_s"):
        summary.update(_quantiles([r.get(key) for r in done], key))
    return summary


def summarize(records: list) -> dict:
    """summarize_moves overall and per class of move (20 mm sides: targets 1-4, 28.3 mm corners: 5-8)."""
    rows = _rows(records)
    return {"all": summarize_moves(rows), "sides": summarize_moves([r for r in rows if r["target"] <= 4]),
            "corners": summarize_moves([r for r in rows if r["target"] >= 5])}


def _causes(counts: dict) -> str:
    return ", ".join(f"{k.replace('REJECTED_', '').lower()} {v}" for k, v in counts.items())


def accounting_cells(s: dict) -> str:
    """'moves | reachable | done | aborted (why) | refused (why) | refused / reachable' Markdown cells."""
    aborted = f"{s['aborted']}" + (f" ({_causes(s['aborted_causes'])})" if s["aborted_causes"] else "")
    refused = f"{s['refused']}" + (f" ({_causes(s['refused_causes'])})" if s["refused_causes"] else "")
    rate = s["refusal_rate_reachable"]
    rate_text = f"{s['refused_reachable']}/{s['reachable']} ({100 * rate:.0f} %)" if s["reachable"] else "–"
    return f"{s['moves']} | {s['reachable']} | {s['done']} | {aborted} | {refused} | {rate_text}"


ACCOUNTING_HEADER = "moves | reachable | done | aborted (why) | refused (why) | refused / reachable"


# ------------------------------------------------------------------ the paper's open-loop protocols

def square_protocol(estimator, law=core.TipLaw.OPEN_LOOP, rounds: int = 3, half_side: float = SQUARE_HALF_SIDE_M,
                    scenario_name: str = SCENARIO, explore_seed: int | None = 7, progress: Progress | None = None,
                    scenario=None, target_ids=None, conditions: Conditions = BASELINE,
                    session_log: logs.SessionLog | None = None) -> list:
    """The paper's protocol: each target from the centre, `rounds` times around the square.
    session_log: each move's ticks are appended to it (and the scenario's rings set), for an MCAP log."""
    rig = make_rig(estimator, scenario=scenario or scenario_name, explore_seed=explore_seed, conditions=conditions)
    if session_log is not None:
        session_log.rings = logs.scene_rings(rig.scenario)
    targets = square_targets(half_side)
    ids = list(target_ids or targets)
    records = []
    for _ in range(rounds):
        for target_id in ids:
            x, z = targets[target_id]
            record, trajectory = _run_move(rig, [x, 0.0, z], law, target_id, None, 30.0, None)
            records.append(record)
            if session_log is not None and trajectory is not None:
                session_log.append(trajectory)
            return_to_centre(rig)
            if progress:
                progress.advance()
    return records


FIGURE11_MODELS = ("fixed-rcm", "broyden")   # the paper's rows
TABLE2_MODELS = ("fixed-0.8", "alam")


def _with_default(models) -> tuple:
    return tuple(models) + (() if DEFAULT_ESTIMATOR in models else (DEFAULT_ESTIMATOR,))


def figure11_records(estimator: str, rounds: int = 3, conditions: Conditions = BASELINE,
                     progress: Progress | None = None, session_log: logs.SessionLog | None = None) -> list:
    """Figure 11's 24 open-loop moves (20 / 28.3 mm) on the bench with one model: the MoveRecords."""
    return square_protocol(estimator, core.TipLaw.OPEN_LOOP, rounds, progress=progress, conditions=conditions,
                           session_log=session_log)


def table2_records(estimator: str, conditions: Conditions = BASELINE, progress: Progress | None = None,
                   session_log: logs.SessionLog | None = None) -> list:
    """Table 2's 10 mm open-loop moves to targets 1-4 on the bench with one model: the MoveRecords."""
    return square_protocol(estimator, core.TipLaw.OPEN_LOOP, 1, half_side=0.010, target_ids=[1, 2, 3, 4],
                           progress=progress, conditions=conditions, session_log=session_log)


def _scene_model(names) -> str:
    """The model whose moves the study's 3-D figure draws: Broyden's (the paper's updated J) when it ran."""
    return "broyden" if "broyden" in names else names[0]


def session_scene(session_log: logs.SessionLog, scenario, model: str, every: int = 10) -> dict:
    """A study's scene for its 3-D figure (base frame, m, 10 Hz): W's and T's paths of
    every move (a NaN row between moves: the returns to the centre are not drawn), the
    rotation centre from the J in use (tissue.instantaneous_centre), each move's target
    (T's set-point at its last kept tick), the rings' loops."""
    def joined(name):
        parts = [np.asarray(p, float)[::every] for p in session_log.runs(name)]
        gap = np.full((1,) + parts[0].shape[1:], np.nan) if parts else None
        return np.concatenate([x for p in parts for x in (p, gap)][:-1]) if parts else np.zeros((0, 3))

    W, T = joined("O_W"), joined("O_T")
    J = joined("I_J").reshape(len(W), 3, 3) if len(W) else np.zeros((0, 3, 3))
    centres = tissue.instantaneous_centre(J, W, T - W, scenario.probe_length) if len(W) else np.zeros((0, 3))
    targets = [np.asarray(p, float)[-1] for p in session_log.runs("O_T_setpoint") if len(p)]
    targets = np.array([x for x in targets if np.isfinite(x).all()]).reshape(-1, 3)
    return {"model": model, "scenario": scenario.name, "O_W": W, "O_T": T, "O_centre": centres,
            "O_target": targets, "rings": [(r.name, logs.ring_points(r)) for r in session_log.rings]}


def plot_scene(scene: dict, path=None):
    """The study's scene in 3-D (plotting.plot_scene_3d): the moves' W and T, the probe, the rings,
    the rotation centres, the targets. Returns the Figure (saved to path when given)."""
    from .. import plotting

    W = np.asarray(scene["O_W"], float)
    return plotting.plot_scene_3d(W, np.asarray(scene["O_T"], float), scene["rings"],
                                  np.asarray(scene["O_centre"], float)[::5], probe_every=max(1, len(W) // 16),
                                  title=f"{scene['title']}: {scene['model']}'s moves in {scene['scenario']}: W, T,"
                                        " the probe, the rings, the targets and the rotation centre from the J in"
                                        " use", path=path, targets=scene.get("O_target"))


def _write_mcap(session_log: logs.SessionLog, path: Path, comment: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    try:  # written beside it, then renamed: a write that fails leaves no half log under the name
        logs.write_mcap(partial, session_log.trajectory(), rings=session_log.rings, decimation=1, comment=comment)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def run_targeting_study(rounds: int = 3, show_progress: bool = True, conditions: Conditions = BASELINE,
                        figure11_models=None, table2_models=None, mcap_dir=None) -> dict:
    """Figure 11 (24 open-loop moves: the fixed RCM, Broyden and the default estimator) and Table 2
    (10 mm: J = -0.8, ALAM and the default estimator), under ``conditions``. results["scene"]: the
    3-D scene of Broyden's Figure-11 moves (session_scene). mcap_dir: each model's session of each
    protocol is written there as an MCAP log (figure11_<model>.mcap, table2_<model>.mcap, 100 Hz;
    docs/logs.md), listed in results["mcap"]."""
    f11 = tuple(figure11_models or _with_default(FIGURE11_MODELS))
    t2 = tuple(table2_models or _with_default(TABLE2_MODELS))
    results = {"figure11": {}, "table2": {}, "conditions": conditions.as_dict(), "default_estimator": DEFAULT_ESTIMATOR,
               "mcap": []}
    scene_model = _scene_model(f11)
    with Progress("targeting", len(f11) * rounds * 8 + len(t2) * 4, enabled=show_progress) as bar:
        for protocol, names in (("figure11", f11), ("table2", t2)):
            for name in names:
                keep = mcap_dir is not None or (protocol == "figure11" and name == scene_model)
                session_log = logs.SessionLog() if keep else None
                records = (figure11_records(name, rounds, conditions, bar, session_log) if protocol == "figure11"
                           else table2_records(name, conditions, bar, session_log))
                results[protocol][name] = {"moves": [asdict(r) for r in records], "summary": summarize(records)}
                if protocol == "figure11" and name == scene_model:
                    results["scene"] = dict(session_scene(session_log, scenarios.load(SCENARIO), name),
                                            title="Open-loop targeting (Figure 11)")
                if mcap_dir is not None:
                    path = _write_mcap(session_log, Path(mcap_dir) / f"{protocol}_{name}.mcap",
                                       f"freewrist targeting: {protocol}, {name}, {conditions.label()}")
                    results["mcap"].append(str(path))
    return results


# ------------------------------------------------------------------ closed loop (Eq. 18, Figure 13)

CLOSED_LOOP_SCENARIO = "foam_phantom"
CLOSED_LOOP_HALF_SIDE_M = 0.005
CLOSED_LOOP_MODELS = ("broyden", "fixed-rcm")  # the paper's comparison


def run_closed_loop_study(targets=(1, 5, 3, 7), show_progress: bool = True,
                          scenario_name: str = CLOSED_LOOP_SCENARIO, half_side: float = CLOSED_LOOP_HALF_SIDE_M,
                          conditions: Conditions = BASELINE, models=None, mcap_dir=None) -> dict:
    """Eq. 18 toward square targets, with the updated (Broyden) J against the fixed RCM J (and the
    default estimator). results["scene"]: the 3-D scene of Broyden's moves (session_scene);
    mcap_dir: each model's session is written there as closed_loop_<model>.mcap (100 Hz), listed in
    results["mcap"].

    On foam_phantom (the probe 5 cm in: J ~ diag(-0.24, 1, -0.24)), where the
    fixed RCM J = diag(-1.55, 1, -1.55) overestimates the lever arm ~6x, as the
    paper's fixed lever arm did in its movement 2 (16 mm of reconstruction error);
    J^-1 then scales the loop's gain down by the same factor. 5 mm moves: with a
    lever arm of -0.24, W travels 4x as far as the tip.
    """
    names = tuple(models or _with_default(CLOSED_LOOP_MODELS))
    out = {"models": list(names), "conditions": conditions.as_dict(), "mcap": []}
    scene_model = _scene_model(names)
    with Progress("closed loop", len(names) * len(targets), enabled=show_progress) as bar:
        for name in names:
            rig = make_rig(name, scenario=scenario_name, conditions=conditions)
            keep = mcap_dir is not None or name == scene_model
            session_log = logs.SessionLog(rings=logs.scene_rings(rig.scenario)) if keep else None
            square = square_targets(half_side)
            moves, centres = [], []
            for target_id in targets:
                x, z = square[target_id]
                record, trajectory = _run_move(rig, [x, 0.0, z], core.TipLaw.CLOSED_LOOP, target_id, 0.1e-3, 40.0,
                                               None)
                moves.append(asdict(record))
                if trajectory is not None:
                    centres.append(_centre_path(rig, trajectory))
                    if session_log is not None:
                        session_log.append(trajectory)
                return_to_centre(rig)
                bar.advance()
            out[name] = {"moves": moves, "summary": summarize_moves(moves),
                         "centres": np.vstack(centres) if centres else np.zeros((0, 3))}
            if name == scene_model:
                out["scene"] = dict(session_scene(session_log, rig.scenario, name), title="Closed loop at T (Eq. 18)")
            if mcap_dir is not None:
                path = _write_mcap(session_log, Path(mcap_dir) / f"closed_loop_{name}.mcap",
                                   f"freewrist closed-loop: {name}, {conditions.label()}")
                out["mcap"].append(str(path))
    done = {name: [m for m in out[name]["moves"] if m["outcome"] in DONE] for name in names}
    t_b = np.nanmean([m["time_to_half_mm_s"] for m in done["broyden"]]) if done.get("broyden") else float("nan")
    t_f = np.nanmean([m["time_to_half_mm_s"] for m in done["fixed-rcm"]]) if done.get("fixed-rcm") else float("nan")
    out["speedup"] = float(t_f / t_b) if t_b > 0 else float("nan")
    return out


def _centre_path(rig: TargetingRig, trajectory, every: int = 100) -> np.ndarray:
    """Instantaneous rotation centre along a move, from the J the controller used (10 Hz), insertion frame
    (from the orifice); samples where J is the identity laterally (no finite centre) are left out."""
    W, T = np.asarray(trajectory.O_W)[::every], np.asarray(trajectory.O_T)[::every]
    centres = tissue.instantaneous_centre(np.asarray(trajectory.I_J)[::every], W, T - W, rig.scenario.probe_length)
    centres = centres[np.all(np.isfinite(centres), axis=1)]
    if not len(centres):
        return np.zeros((0, 3))
    I_origin = np.asarray(rig.frame.point_to_insertion(rig.scenario.frame.origin))
    return np.asarray(rig.frame.point_to_insertion(centres)) - I_origin


# ------------------------------------------------------------------ outputs

_COLOURS = {"fixed-rcm": "tab:orange", "broyden": "tab:blue", "fixed-0.8": "tab:red", "alam": "tab:purple"}


def plot_figure11(results: dict, path=None, ax=None):
    """The Figure-11 bars (error at T of each move; moves not done have no bar).
    Draws on ax or a new Figure, saves to path when given, returns the Figure
    (freewrist.plotting: no pyplot, no backend switch)."""
    from .. import plotting

    fig, ax = plotting.axes_figure(ax, (12, 4))
    names = list(results["figure11"])
    width = 0.8 / len(names)
    for i, name in enumerate(names):
        moves = results["figure11"][name]["moves"]
        s = results["figure11"][name]["summary"]["all"]
        x = np.arange(len(moves)) + (i - (len(names) - 1) / 2) * width
        ax.bar(x, [m["error_mm"] if m["outcome"] in DONE else 0.0 for m in moves], width,
               color=_COLOURS.get(name, "tab:green"),
               label=f"{name}: mean accuracy {s['accuracy_percent']:.1f} % (n = {s['done']} done of {s['moves']})")
    moves = results["figure11"][names[0]]["moves"]
    ax.set_xticks(np.arange(len(moves)))
    ax.set_xticklabels([str(m["target"]) for m in moves])
    ax.set_xlabel("move (target number; 1-4: 20 mm, 5-8: 28.3 mm), 3 rounds; moves not done have no bar")
    ax.set_ylabel("|desired - achieved| at T (mm)")
    ax.set_title("Open-loop targeting (Eq. 4) on the bench (cf. the paper's Figure 11)")
    ax.legend()
    fig.tight_layout()
    return plotting.save(fig, path)


def plot_closed_loop(results: dict, path=None, fig=None):
    """(a) time to 0.5 mm of each closed-loop move per J model, a move that
    timed out drawn hatched at its duration and labelled TIMEOUT; (b) the
    instantaneous rotation centre the updated J sees (cf. the paper's
    Figure 13), equal aspect over at least a 2 cm square so its '2 cm area'
    reads off the axes. Returns the Figure (saved to path when given)."""
    from .. import plotting

    fig = plotting.new_figure((13, 5.2), fig)
    a, b = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.25, 1.0]})
    names = results["models"]
    width = 0.8 / len(names)
    timeouts = 0
    for i, name in enumerate(names):
        moves = results[name]["moves"]
        x = np.arange(len(moves)) + (i - (len(names) - 1) / 2) * width
        colour = _COLOURS.get(name, "tab:green")
        times = [m["time_to_half_mm_s"] if m["outcome"] in DONE and np.isfinite(m["time_to_half_mm_s"]) else 0.0
                 for m in moves]
        a.bar(x, times, width, color=colour, label=name)
        for xi, m in zip(x, moves):
            if m["outcome"] == "TIMEOUT" or (m["outcome"] in DONE and not np.isfinite(m["time_to_half_mm_s"])):
                a.bar(xi, m["duration_s"], width, color="none", edgecolor=colour, hatch="//", lw=1.0,
                      label="TIMEOUT: never within 0.5 mm (bar = its duration)" if timeouts == 0 else None)
                a.annotate("TIMEOUT", (xi, m["duration_s"]), xytext=(0, 3), textcoords="offset points",
                           ha="center", fontsize=7, rotation=90, color=colour)
                timeouts += 1
    a.set_xticks(np.arange(len(results[names[0]]["moves"])))
    a.set_xticklabels([f"target {m['target']}" for m in results[names[0]]["moves"]])
    a.set_ylabel("time to |T - T_d| < 0.5 mm (s)")
    a.set_title(f"(a) time to 0.5 mm: the updated J converges {results['speedup']:.1f}x faster", fontsize=10)
    a.legend(fontsize=8)
    c = results["broyden"]["centres"] * 1e3 if "broyden" in results else np.zeros((0, 3))
    if len(c):
        sc = b.scatter(c[:, 0], c[:, 1], c=np.arange(len(c)), cmap="viridis", s=8)
        fig.colorbar(sc, ax=b, label="sample (10 Hz, moves in sequence)", shrink=0.85)
        centre = np.median(c[:, :2], axis=0)
        half = max(10.0, 1.05 * float(np.max(np.abs(c[:, :2] - centre))))
        b.set_xlim(centre[0] - half, centre[0] + half)
        b.set_ylim(centre[1] - half, centre[1] + half)
        span = np.ptp(c[:, :2], axis=0)
        b.text(0.02, 0.02, f"spread: {span[0]:.1f} mm (x_I) by {span[1]:.1f} mm (y_I)", transform=b.transAxes,
               fontsize=8, va="bottom")
    b.set_aspect("equal", adjustable="box")
    b.grid(True, lw=0.4, alpha=0.5)
    b.set_xlabel("x_I of the rotation centre (mm)")
    b.set_ylabel("y_I, depth from the orifice rest point (mm)")
    fixed = results["fixed-rcm"]["centres"] if "fixed-rcm" in results else np.zeros((0, 3))
    depth = f"\n(the fixed RCM J puts it at y_I = {np.median(fixed[:, 1]) * 1e3:.0f} mm)" if len(fixed) else ""
    b.set_title(f"(b) rotation centre seen by the updated J, equal axes{depth}", fontsize=10)
    fig.suptitle("Closed loop at T (Eq. 18), updated vs fixed J (cf. the paper's Figure 13)")
    fig.tight_layout()
    return plotting.save(fig, path)


def targeting_markdown(results: dict) -> str:
    f11, t2 = results["figure11"], results["table2"]
    lines = [
        "## Open-loop targeting (paper Sec. 4.1-4.2, scenario targeting_phantom)",
        "",
        f"`freewrist targeting` (errors and accuracy over done moves only; `{DEFAULT_ESTIMATOR}` is"
        " the default estimator, targeting.DEFAULT_ESTIMATOR).",
        "",
        f"| protocol | model | {ACCOUNTING_HEADER} | mean accuracy | mean error (mm) | mean 3-D error (mm) | paper |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    refs = {"fixed-rcm": f"{paper.FIGURE11_ACCURACY['fixed']} %", "broyden": f"{paper.FIGURE11_ACCURACY['broyden']} %"}
    for name, entry in f11.items():
        s = entry["summary"]["all"]
        lines.append(f"| Figure 11, 24 moves of 20 / 28.3 mm | {name} | {accounting_cells(s)} |"
                     f" {s['accuracy_percent']:.1f} % | {s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} |"
                     f" {s['error_3d_mm_mean']:.2f} | {refs.get(name, '–')} |")
    refs = {"fixed-0.8": paper.TABLE2_10MM["fixed"], "alam": paper.TABLE2_10MM["alam"]}
    for name, entry in t2.items():
        s = entry["summary"]["all"]
        ref = refs.get(name)
        lines.append(f"| Table 2, 10 mm moves to targets 1-4 | {name} | {accounting_cells(s)} |"
                     f" {s['accuracy_percent']:.1f} % | {s['error_mm_mean']:.2f} ± {s['error_mm_std']:.2f} |"
                     f" {s['error_3d_mm_mean']:.2f} | {f'{ref[0]} mm ({ref[1]} %)' if ref else '–'} |")
    return "\n".join(lines)


def closed_loop_markdown(results: dict) -> str:
    lines = ["## Closed loop at T (paper Sec. 4.3, Eq. 18)", "", "`freewrist closed-loop`", "",
             "| J | target | outcome | final error (mm) | time to 0.5 mm (s) |", "|---|---|---|---|---|"]
    for name in results["models"]:
        for m in results[name]["moves"]:
            outcome = m["outcome"] + (f" ({m['cause'].lower()})" if m["cause"] else "")
            lines.append(f"| {name} | {m['target']} | {outcome} | {m['error_3d_mm']:.3f} |"
                         f" {m['time_to_half_mm_s']:.2f} |")
    lines += ["", f"| J | {ACCOUNTING_HEADER} | mean time to 0.5 mm (s) |",
              "|" + "---|" * (ACCOUNTING_HEADER.count("|") + 3)]
    for name in results["models"]:
        s = results[name]["summary"]
        lines.append(f"| {name} | {accounting_cells(s)} | {s['time_to_half_mm_s_mean']:.2f} |")
    extent = {name: float(np.max(np.ptp(results[name]["centres"], axis=0)) * 1e3) if len(results[name]["centres"])
              else float("nan") for name in results["models"]}
    lines += ["", f"With the updated J (Broyden) the tip converges {results['speedup']:.1f}x faster than with the"
                  f" fixed RCM J (paper: ~{paper.CLOSED_LOOP_SPEEDUP:.0f}x). The rotation centre seen by the updated"
                  f" J spans {extent.get('broyden', float('nan')):.1f} mm (paper: a ~{paper.ICR_AREA_MM:.0f} mm wide"
                  " area)."]
    return "\n".join(lines)


def _jsonable(results):
    def conv(v):
        if isinstance(v, np.ndarray):
            return conv(v.tolist())
        if isinstance(v, dict):
            return {k: conv(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [conv(x) for x in v]
        if isinstance(v, (np.floating, float)):
            return float(v) if math.isfinite(v) else None
        if isinstance(v, np.integer):
            return int(v)
        if isinstance(v, np.bool_):
            return bool(v)
        return v
    return conv(results)


def write_targeting(results: dict, out_dir: Path) -> list:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "targeting.json").write_text(json.dumps(_jsonable(results), indent=2), encoding="utf-8")
    (out_dir / "targeting.md").write_text(targeting_markdown(results) + "\n", encoding="utf-8")
    from .. import plotting

    figures = [out_dir / "figure11_targeting.png"]
    plotting.figure_or_note(plot_figure11, results, figures[0], command="targeting")
    if "scene" in results and plotting.figure_or_note(plot_scene, results["scene"], out_dir / "scene3d_targeting.png",
                                                      command="targeting"):
        figures.append(out_dir / "scene3d_targeting.png")
    return figures


def write_closed_loop(results: dict, out_dir: Path) -> list:
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "closed_loop.json").write_text(json.dumps(_jsonable(results), indent=2), encoding="utf-8")
    (out_dir / "closed_loop.md").write_text(closed_loop_markdown(results) + "\n", encoding="utf-8")
    from .. import plotting

    figures = [out_dir / "figure13_closed_loop.png"]
    plotting.figure_or_note(plot_closed_loop, results, figures[0], command="closed-loop")
    if "scene" in results and plotting.figure_or_note(plot_scene, results["scene"],
                                                      out_dir / "scene3d_closed_loop.png", command="closed-loop"):
        figures.append(out_dir / "scene3d_closed_loop.png")
    return figures


def _targeting_command(args) -> int:
    conditions = conditions_module.from_arguments(args)
    models = tuple(args.estimator) if args.estimator else None
    results = run_targeting_study(rounds=args.rounds, conditions=conditions, figure11_models=models,
                                  table2_models=models, mcap_dir=Path(args.out) / "mcap" if args.mcap else None)
    write_targeting(results, Path(args.out))
    if not conditions.is_baseline:
        print(f"conditions: {conditions.label()}\n")
    print(targeting_markdown(results))
    for path in results["mcap"]:
        print(f"MCAP log: {path}")
    print(f"\nwritten to {args.out}")
    return 0


def _closed_loop_command(args) -> int:
    conditions = conditions_module.from_arguments(args)
    models = tuple(args.estimator) if args.estimator else None
    if models and not {"broyden", "fixed-rcm"} <= set(models):
        models = tuple(dict.fromkeys(("broyden", "fixed-rcm") + models))  # the speed-up compares these two
    results = run_closed_loop_study(conditions=conditions, models=models,
                                    mcap_dir=Path(args.out) / "mcap" if args.mcap else None)
    write_closed_loop(results, Path(args.out))
    if not conditions.is_baseline:
        print(f"conditions: {conditions.label()}\n")
    print(closed_loop_markdown(results))
    for path in results["mcap"]:
        print(f"MCAP log: {path}")
    print(f"\nwritten to {args.out}")
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser("targeting", help="open-loop targeting: the paper's 24-move square and Table 2")
    p.add_argument("--rounds", type=int_in(1, 1000), default=3, help="rounds of the square (default 3: 24 moves)")
    p.add_argument("--estimator", action="append", choices=estimator_names(),
                   help="model (repeatable; default: the paper's and the default estimator)")
    p.add_argument("--out", default="out/targeting", help="output folder (default out/targeting)")
    p.add_argument("--mcap", action="store_true",
                   help="also write each model's session as an MCAP log in OUT/mcap (Foxglove; docs/logs.md)")
    conditions_module.add_arguments(p)
    p.set_defaults(func=_targeting_command)
    p = subparsers.add_parser("closed-loop", help="closed loop at T (Eq. 18): updated vs fixed J, Figure 13")
    p.add_argument("--estimator", action="append", choices=estimator_names(),
                   help="model besides broyden and fixed-rcm (repeatable; default: the default estimator)")
    p.add_argument("--out", default="out/closed_loop", help="output folder (default out/closed_loop)")
    p.add_argument("--mcap", action="store_true",
                   help="also write each model's session as an MCAP log in OUT/mcap (Foxglove; docs/logs.md)")
    conditions_module.add_arguments(p)
    p.set_defaults(func=_closed_loop_command)
