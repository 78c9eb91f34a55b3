"""``freewrist monte-carlo``: the targeting protocol over N randomised patients, open and closed loop.

No paper reports the spread of targeting error over patients. Two populations:

- ``vagina`` (default): the ``vagina`` scenario with its tissue randomised
  (seeded): wall stiffness (x0.5-2), anisotropy (ratio and principal angle),
  creep (time constant and depth), the cervix's stiffness, and where the
  orifice sits along the probe (0.17-0.23 m from W; the cervix, on which the
  tip rests, moves with it);
- ``random``: patients unlike any shipped scenario
  (freewrist.experiments.population: 1-3 rings, 150-1500 N/m, anisotropic,
  with or without a tip contact, breathing 0-2 mm at 0.15-0.4 Hz, creep).

For each estimator, the probe is swept a little in FREE mode (the estimator
runs), then the tip goes to the 8 targets of a 6 mm square (3 mm sides,
4.2 mm corners: well inside the cervix's 1 cm mobility; with the cervix
holding the tip, J is laterally ~ -0.1 and W must travel ~10x as far as the
tip), each from the centre:

- open loop (Eq. 4): scored by the 3-D error at the end of the move;
- closed loop at T (Eq. 18): a base-frame target, scored by the simulator's
  exact tip over a hold window: the move arrives only once the measured tip
  has stayed within 0.5 mm for HOLD_S seconds (the controller's dwell), and
  it counts as *within 0.5 mm* if the true tip stayed within 0.5 mm of the
  target all along that window. The error of the same tip against a target
  attached to the organ (moving with the tissue's breathing, the simulator's
  truth) is reported beside it.

Every move is accounted (targeting.summarize_moves): reachable or not (from
the simulator's truth), done (ARRIVED / TIMEOUT), aborted or refused with
its cause; errors are over done moves only. It is a preset of freewrist sweep
(study monte_carlo, docs/sweep.md): the patients run on local processes or a
Dask cluster, one row per move is kept in the output folder, and a seed
reproduces a run exactly. The per-move logic is :func:`patient_moves`.
"""

from __future__ import annotations

import copy
import json
import math
import re
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .. import _core as core
from .. import logs, scenarios
from . import conditions as conditions_module
from . import population as population_module
from .conditions import BASELINE, Conditions
from ..cli_args import int_in, seed as seed_arg
from .targeting import (DEFAULT_ESTIMATOR, DONE, WELL_CONDITIONED_MARGIN, _nominal_J, _run_move, _write_mcap,
                        accounting_cells, estimator_names, make_rig, paper_estimator, plot_scene, return_to_centre,
                        session_scene, square_targets, summarize_moves)

BASE_SCENARIO = "vagina"
# vagina: the scenario randomised per patient (the sweep's population "scenario" on scenario vagina).
POPULATIONS = ("vagina", "random")
HALF_SIDE_M = 0.003
ESTIMATORS = ["broyden", "alam", "kalman", "leaky-broyden", "tissue-motion", "fixed-nominal", "fixed-rcm"]
if DEFAULT_ESTIMATOR not in ESTIMATORS:
    ESTIMATORS.append(DEFAULT_ESTIMATOR)
LAWS = ("OPEN_LOOP", "CLOSED_LOOP")
EXPLORE_SWEEP_M = (0.015, 0.025)
OPEN_LOOP_TIMEOUT_S = 15.0
TARGETS = tuple(range(1, 9))
#: The closed loop's hold window: longer than half the period of the slowest breathing of the random
#: population (0.15 Hz: 3.3 s), so that it always holds a peak of the breathing; 5 s is also the
#: controller's longest dwell.
HOLD_S = 5.0
CLOSED_LOOP_TOLERANCE_M = 0.5e-3
CLOSED_LOOP_TIMEOUT_S = 20.0 + HOLD_S

__all__ = ["patient_scenario_data", "patient_data", "patient_moves", "run_monte_carlo", "monte_carlo_markdown",
           "POPULATIONS", "ESTIMATORS", "LAWS", "HOLD_S"]


def patient_scenario_data(seed: int, base: str = BASE_SCENARIO) -> dict:
    """The base scenario's data with this patient's tissue (deterministic in seed)."""
    rng = np.random.default_rng(seed)
    raw = copy.deepcopy(scenarios.read_raw(base))
    raw["scenario"]["name"] = f"{base}_patient_{seed}"
    raw["scenario"]["description"] = f"{base} randomised for patient {seed}"
    wrist_to_orifice = float(rng.uniform(0.17, 0.23))
    raw["frame"]["wrist_to_origin_m"] = wrist_to_orifice
    for ring in raw.get("ring", []):
        scale = float(np.exp(rng.uniform(np.log(0.5), np.log(2.0))))
        kx, ky, kz = ring["stiffness_n_m"]
        anisotropy = float(rng.uniform(1.0, 3.0))
        mean = 0.5 * (kx + kz) * scale
        ring["stiffness_n_m"] = [mean * 2 * anisotropy / (1 + anisotropy), ky, mean * 2 / (1 + anisotropy)]
        ring["principal_angle_deg"] = float(rng.uniform(-45.0, 45.0))
        if "creep" in ring:
            ring["creep"]["time_constant_s"] = float(rng.uniform(10.0, 60.0))
            ring["creep"]["fraction"] = float(rng.uniform(0.2, 0.8))
    tip_depth = core.ApolloModel().probe_length - wrist_to_orifice  # how far the tip is past the orifice
    for contact in raw.get("point_contact", []):
        # The tip rests on the cervix: the patient's anatomy sets the insertion depth.
        contact["position_m"] = [contact["position_m"][0], tip_depth, contact["position_m"][2]]
        contact["stiffness_n_m"] = [float(k * np.exp(rng.uniform(np.log(0.5), np.log(2.0))))
                                    for k in contact["stiffness_n_m"]]
    return raw


def patient_data(seed: int, population: str = "vagina", scenario: str = BASE_SCENARIO) -> dict:
    """Raw scenario data of patient ``seed`` of a population: ``vagina`` (or ``scenario``: the built-in
    ``scenario`` randomised by patient_scenario_data) or ``random`` (population.random_patient_data)."""
    if population == "vagina":
        return patient_scenario_data(seed)
    if population == "scenario":
        return patient_scenario_data(seed, scenario)
    if population == "random":
        return population_module.random_patient_data(seed)
    raise ValueError(f"population: expected one of {', '.join(POPULATIONS)} (got {population!r})")


def make_estimator(name: str):
    """An estimator of the study by name (targeting.paper_estimator)."""
    return paper_estimator(name)


def _law_name(law) -> str:
    key = getattr(law, "name", str(law)).upper().replace("-", "_")
    key = {"OPEN": "OPEN_LOOP", "CLOSED": "CLOSED_LOOP"}.get(key, key)
    if key not in LAWS:
        raise ValueError(f"law: expected one of {', '.join(LAWS)} (got {law!r})")
    return key


def closed_loop_config(hold_s: float = HOLD_S) -> core.ControllerConfig:
    """The controller with its dwell stretched to the hold window: a closed-loop move arrives only once
    the measured tip has stayed within tolerance for hold_s."""
    config = core.ControllerConfig()
    targeting_config = config.targeting
    targeting_config.dwell_s = float(hold_s)
    config.targeting = targeting_config
    return config


def patient_moves(seed: int, estimator, *, population: str = "vagina", law="OPEN_LOOP",
                  conditions: Conditions = BASELINE, half_side_m: float = HALF_SIDE_M, hold_s: float | None = None,
                  explore_sweep_m=EXPLORE_SWEEP_M, explore_seed: int | None = None, config=None,
                  estimator_params: dict | None = None, edit_scenario=None, targets=TARGETS, rounds: int = 1,
                  timeout_s: float | None = None, tolerance_m: float | None = None,
                  scenario: str = BASE_SCENARIO, target_frame: str = "BASE",
                  session_log: logs.SessionLog | None = None) -> list[dict]:
    """Patient ``seed`` of ``population``, one estimator (a name of targeting.paper_estimator, with
    ``estimator_params`` and ``conditions.estimator_params`` on top of the paper's), one law: the moves
    to ``targets`` (square_targets(half_side_m) numbers), each from the centre, ``rounds`` times, after
    the hand's FREE sweep (seed ``explore_seed``, default 1000 + seed). Returns one row per move: the
    targeting.MoveRecord's fields, the round and the patient's true J at the nominal pose.

    ``edit_scenario`` (raw -> raw) changes the patient's data after it is drawn (a sweep's scenario
    fields); ``config`` is the controller's. The closed loop's hold: the controller's dwell, stretched
    to ``hold_s`` (default HOLD_S) unless ``config`` is given (then its dwell is the hold); tolerance
    and timeout default to the law's (0.5 mm and CLOSED_LOOP_TIMEOUT_S closed; the move's and
    OPEN_LOOP_TIMEOUT_S open). ``target_frame``: BASE or TISSUE (closed loop: targets attached to the
    tissue, scored against the organ's motion). A seed reproduces the rows exactly.

    ``session_log``: each move's ticks are appended to it and the patient's rings set (the run's MCAP
    log and 3-D figure); the rows are the same with or without it.
    """
    law = _law_name(law)
    raw = patient_data(seed, population, scenario)
    if edit_scenario is not None:
        raw = edit_scenario(raw)
    patient = scenarios.build(raw, f"{population} patient {seed}")
    true_J = np.asarray(patient.interaction_matrix()).tolist()
    closed = law == "CLOSED_LOOP"
    if closed and config is None:
        config = closed_loop_config(HOLD_S if hold_s is None else hold_s)
    if isinstance(estimator, str):
        params = {**dict(conditions.estimator_params), **(estimator_params or {})}
        conditions = Conditions(**{**conditions.as_dict(), "estimator_params": tuple(params.items())})
    rig = make_rig(estimator, scenario=patient, explore_seed=1000 + seed if explore_seed is None else explore_seed,
                   explore_sweep_m=tuple(explore_sweep_m), config=config, conditions=conditions)
    if session_log is not None:
        session_log.rings = logs.scene_rings(rig.scenario)
    square = square_targets(half_side_m)
    rows = []
    for round_index in range(rounds):
        for target_id in targets:
            x, z = square[target_id]
            # targeting.move's own step, which also hands back the move's ticks
            record, trajectory = _run_move(
                rig, [x, 0.0, z], law, target_id,
                tolerance_m if tolerance_m is not None else (CLOSED_LOOP_TOLERANCE_M if closed else None),
                timeout_s if timeout_s is not None else (CLOSED_LOOP_TIMEOUT_S if closed else OPEN_LOOP_TIMEOUT_S),
                None, target_frame)
            rows.append({"round": round_index, **asdict(record), "true_J": true_J})
            if session_log is not None and trajectory is not None:
                session_log.append(trajectory)
            return_to_centre(rig)
    return rows


def run_patient(task) -> list[dict]:
    """(seed, estimator[, population, law, conditions]) -> patient_moves' rows."""
    seed, name, *rest = task
    population, law, conditions = (list(rest) + ["vagina", "OPEN_LOOP", BASELINE][len(rest):])[:3]
    return patient_moves(seed, name, population=population, law=law, conditions=conditions)


def patient_seeds(patients: int, seed: int) -> list[int]:
    return [seed * 100003 + k for k in range(patients)]


# ---------------------------------------------------------------- on the sweep engine


def sweep_spec(patients: int, seed: int, estimators, population: str, laws, conditions: Conditions) -> dict:
    """The monte_carlo study of freewrist sweep that this Monte Carlo is (docs/sweep.md)."""
    parameters = {"protocol.law": list(laws)}
    if population == "random":
        parameters["protocol.population"] = "random"
    if not conditions.is_baseline:
        parameters["protocol.conditions"] = [conditions.cli_flags()]
    return {"sweep": {"study": "monte_carlo", "name": "monte_carlo", "patients": patients, "population_seed": seed,
                      "estimators": list(estimators)}, "parameters": parameters}


_INDEX = re.compile(r"^(.*?)((?:\[\d+\])+)$")


def record_of_row(row: dict) -> dict:
    """A sweep row back as patient_moves' row (flattened lists rebuilt; None columns of lists dropped),
    with patient_seed, estimator and population."""
    out, lists = {}, {}
    for key, value in row.items():
        m = _INDEX.match(key)
        if m:
            lists.setdefault(m.group(1), []).append(([int(i) for i in re.findall(r"\d+", m.group(2))], value))
        else:
            out[key] = value
    for name, items in lists.items():
        items = [(idx, v) for idx, v in items if v is not None]
        if not items:
            out[name] = []
            continue
        depth = len(items[0][0])
        if depth == 1:
            out[name] = [v for _, v in sorted(items)]
        else:
            rows = {}
            for idx, v in sorted(items):
                rows.setdefault(idx[0], []).append(v)
            out[name] = [rows[i] for i in sorted(rows)]
    for name in ("unreachable_reasons", "desired_mm", "achieved_mm", "J_start", "true_J"):
        if out.get(name) is None:
            out[name] = []
    for key, value in list(out.items()):  # Parquet stores NaN as NaN, CSV-like nulls as None
        if value is None and key in ("error_mm", "error_3d_mm", "accuracy", "time_to_half_mm_s"):
            out[key] = math.nan
    return out


# ---------------------------------------------------------------- one run shown: its MCAP log, its 3-D figure

_SCENE_TITLES = {"OPEN_LOOP": "Monte Carlo, open loop (Eq. 4)", "CLOSED_LOOP": "Monte Carlo, closed loop at T (Eq. 18)"}


def scene_estimator(estimators) -> str:
    """The estimator whose run the 3-D figure draws: the default estimator when it ran."""
    return DEFAULT_ESTIMATOR if DEFAULT_ESTIMATOR in estimators else list(estimators)[0]


def mcap_folder(mcap_dir) -> Path:
    """The MCAP logs' folder, made and written to before the sweep: a bad one (a file, a place that
    cannot be written, no mcap package) is one error before any work, not one after the sweep."""
    import tempfile

    path = Path(mcap_dir)
    if path.exists() and not path.is_dir():
        raise ValueError(f"MCAP folder {path}: a file is there, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as e:
        raise OSError(f"MCAP folder {path}: cannot write there ({e.strerror or e})") from None
    logs._require("mcap.writer", "mcap")
    return path


def representative_runs(spec, ok_task_ids, pairs) -> dict:
    """(law, estimator) -> (task, SessionLog) for each pair asked: its first patient whose task ran, the
    sweep's own task (sweep.studies.run_monte_carlo_task) re-run in this process with a session log.
    A task is deterministic in its seeds, so these are the worker's moves; the workers stay pure and
    the rows are theirs."""
    from .. import sweep
    from ..sweep import studies

    runs = {}
    for task in sweep.expand(spec):
        key = (studies.STUDIES["monte_carlo"].settings(task.params)["law"], task.estimator)
        if key in pairs and key not in runs and task.task_id in ok_task_ids:
            session_log = logs.SessionLog()
            studies.run_monte_carlo_task(task, session_log)
            runs[key] = (task, session_log)
    return runs


def _show_runs(spec, table, estimators, laws, population, conditions, mcap_dir, scene: bool):
    """The representative runs' MCAP logs (each estimator and law, with mcap_dir) and 3-D scenes (the
    scene estimator's, per law): (scenes by law, MCAP paths)."""
    shown = scene_estimator(estimators)
    pairs = {(law, name) for law in laws for name in estimators
             if mcap_dir is not None or (scene and name == shown)}
    ok = {row["task_id"] for row in table if row["task_status"] == "ok"}
    scenes, paths = {}, []
    for (law, name), (task, session_log) in representative_runs(spec, ok, pairs).items():
        who = f"patient {task.patient} (seed {task.patient_seed})"
        if mcap_dir is not None:
            path = _write_mcap(session_log, Path(mcap_dir) / f"{law.lower()}_{name}.mcap",
                               f"freewrist monte-carlo: {population} {who}, {name}, {law}, {conditions.label()}")
            paths.append(str(path))
        if scene and name == shown:
            # The patient's scenario again, for its name and probe length (the rings are the log's own).
            patient = scenarios.build(patient_data(task.patient_seed, population), f"{population} {who}")
            scenes[law] = dict(session_scene(session_log, patient, name), title=_SCENE_TITLES[law],
                               patient=task.patient, patient_seed=task.patient_seed)
    return scenes, paths


def run_monte_carlo(patients: int = 20, seed: int = 0, estimators=None, workers: int | None = None,
                    show_progress: bool = True, population: str = "vagina", laws=("OPEN_LOOP",),
                    conditions: Conditions = BASELINE, executor=None, out_dir=None, resume: bool = False,
                    mcap_dir=None, scene: bool = True) -> dict:
    """Every patient x estimator x law on the sweep engine (freewrist.sweep, study monte_carlo), on
    ``executor`` (default: local processes, ``workers`` of them; 1: this process). The rows are kept in
    out_dir (rows.parquet, rows.csv; default: a temporary folder); without resume a previous sweep
    there is replaced, with it the finished tasks are kept. Returns the rows (as patient_moves' rows)
    and their summaries (targeting.summarize_moves) per law and estimator.

    After the sweep, the first patient of an estimator and law is re-run in this process
    (representative_runs; the rows are the sweep's either way): ``scene``: the scene estimator's run
    per law as results["scenes"][law] (targeting.session_scene), for the 3-D figure; ``mcap_dir``: each
    estimator's and law's run written there as <law>_<estimator>.mcap (100 Hz; docs/logs.md), listed in
    results["mcap"]. A bad mcap_dir fails before the sweep."""
    import tempfile
    from contextlib import nullcontext

    from .. import sweep

    if not (isinstance(patients, int) and patients >= 1):
        raise ValueError(f"patients: must be an integer >= 1 (got {patients!r})")
    estimators = list(estimators or ESTIMATORS)
    laws = [_law_name(law) for law in laws]
    for name in estimators:
        if name not in estimator_names():
            raise ValueError(f"unknown estimator {name!r}: expected one of {', '.join(estimator_names())}")
    patient_data(0, population)  # a bad population fails here, not in a worker
    if "CLOSED_LOOP" in laws:
        closed_loop_config(HOLD_S).validate()
    if mcap_dir is not None:
        mcap_dir = mcap_folder(mcap_dir)
    spec = sweep.parse_spec(sweep_spec(patients, seed, estimators, population, laws, conditions),
                            "freewrist monte-carlo")
    if executor is None:
        executor = sweep.make_executor(workers=None if workers == 1 else workers, in_process=workers == 1)
    with (tempfile.TemporaryDirectory() if out_dir is None else nullcontext(out_dir)) as where:
        outcome = sweep.run_sweep(spec, where, executor, resume=resume, replace=not resume,
                                  show_progress=show_progress, summary=False)
        table = sweep.read_rows(where).to_pylist() if outcome.rows_path else []
    scenes, mcap = {}, []
    if not outcome.interrupted and (scene or mcap_dir is not None):
        scenes, mcap = _show_runs(spec, table, estimators, laws, population, conditions, mcap_dir, scene)
    rows = []
    drop = {"patient", "estimator", *sweep.TIMING_COLUMNS}  # the task's index, and what differs from run to run
    for row in table:  # sorted by task, then move
        if row["task_status"] != "ok":
            continue
        rows.append({"patient": row["patient_seed"], "estimator": row["estimator"], "population": population,
                     **{k: v for k, v in record_of_row(row).items() if k not in drop}})
    summary = {law: {name: summarize_moves([r for r in rows if r["law"] == law and r["estimator"] == name])
                     for name in estimators} for law in laws}
    return {"patients": patients, "seed": seed, "population": population, "laws": laws,
            "workers": executor.workers, "conditions": conditions.as_dict(), "conditions_label": conditions.label(),
            "conditions_flags": conditions.cli_flags(), "estimators": estimators, "summary": summary,
            "records": rows, "failures": outcome.failures, "interrupted": outcome.interrupted,
            "sweep_dir": None if out_dir is None else str(out_dir), "scenes": scenes, "mcap": mcap}


def command_line(mc: dict) -> str:
    """The command that prints this run."""
    laws = mc["laws"]
    law = "both" if len(laws) == 2 else {"OPEN_LOOP": "open", "CLOSED_LOOP": "closed"}[laws[0]]
    parts = ["freewrist monte-carlo", f"--patients {mc['patients']}", f"--seed {mc['seed']}"]
    if mc["population"] != "vagina":
        parts.append(f"--population {mc['population']}")
    if law != "open":
        parts.append(f"--law {law}")
    if mc["estimators"] != ESTIMATORS:
        parts += [f"--estimator {e}" for e in mc["estimators"]]
    return " ".join(parts + mc["conditions_flags"])


def _f(x: float, digits: int = 2) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.{digits}f}"


def _identified(s: dict) -> str:
    return f"{s.get('identified', 0)} ({s.get('identified_done', 0)})"


def monte_carlo_markdown(mc: dict) -> str:
    who = f"{mc['patients']} randomised patients ({mc['population']})"
    conditions = "" if mc["conditions_label"] == "as shipped" else f", {mc['conditions_label']}"
    lines = []
    for law in mc["laws"]:
        summary = mc["summary"][law]
        if law == "OPEN_LOOP":
            lines += [f"## Monte Carlo, open loop: {who}, 8 moves each (seed {mc['seed']}{conditions})", "",
                      f"`{command_line(mc)}`. Errors over done moves (ARRIVED or TIMEOUT) only.", "",
                      "| estimator | moves | reachable | done | aborted (why) | refused (why) | refused / reachable |"
                      " identification motions (then done) |"
                      " median 3-D error (mm) | p95 3-D (mm) | median lateral (mm) | p95 lateral (mm) |",
                      "|---|---|---|---|---|---|---|---|---|---|---|---|"]
            for name, s in summary.items():
                lines.append(f"| {name} | {accounting_cells(s)} | {_identified(s)} | {_f(s['error_3d_mm_median'])} |"
                             f" {_f(s['error_3d_mm_p95'])} | {_f(s['error_mm_median'])} | {_f(s['error_mm_p95'])} |")
        else:
            lines += [f"## Monte Carlo, closed loop at T: {who}, 8 base-frame targets each (seed {mc['seed']}"
                      f"{conditions})", "",
                      f"`{command_line(mc)}`. Within 0.5 mm: arrived, and the simulator's exact tip stayed within"
                      f" 0.5 mm of the target over the {HOLD_S:g} s hold window; hold errors are the maximum over"
                      " that window, over done moves; tissue-attached: the same tip against a target moving with"
                      f" the organ's breathing; true J ≥ {WELL_CONDITIONED_MARGIN:g}x: the reachable targets whose"
                      f" true J's smallest singular value is at least {WELL_CONDITIONED_MARGIN:g} times the refusal"
                      " threshold (away from the edge of reachable).", "",
                      "| estimator | moves | reachable | done | aborted (why) | refused (why) | refused / reachable |"
                      " identification motions (then done) |"
                      f" within 0.5 mm / reachable | within 0.5 mm, true J ≥ {WELL_CONDITIONED_MARGIN:g}x |"
                      " hold max error median (mm) | p95 (mm) |"
                      " tissue-attached max median (mm) | p95 (mm) |",
                      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
            for name, s in summary.items():
                within = (f"{s['within_half_mm_reachable']}/{s['reachable']} ({100 * s['within_rate_reachable']:.0f} %)"
                          if s["reachable"] else "–")
                n_well = s.get("well_conditioned_reachable", 0)
                within_well = (f"{s['within_half_mm_well_conditioned']}/{n_well}"
                               f" ({100 * s['within_half_mm_well_conditioned'] / n_well:.0f} %)" if n_well else "–")
                lines.append(f"| {name} | {accounting_cells(s)} | {_identified(s)} | {within} | {within_well} |"
                             f" {_f(s['hold_error_max_mm_median'])} |"
                             f" {_f(s['hold_error_max_mm_p95'])} | {_f(s['tissue_error_max_mm_median'])} |"
                             f" {_f(s['tissue_error_max_mm_p95'])} |")
        lines.append("")
    if mc.get("failures"):
        lines.append(f"{len(mc['failures'])} tasks failed (rows with task_status = failed in {mc.get('sweep_dir')}).")
    return "\n".join(lines).rstrip()


def plot_monte_carlo(mc: dict, path=None, fig=None):
    """One box per estimator and law over its done moves, each labelled with its n.
    Draws into fig or a new Figure, saves to path when given, returns the Figure
    (freewrist.plotting: no pyplot, no backend switch)."""
    from .. import plotting

    laws = mc["laws"]
    fig = plotting.new_figure((9 * len(laws), 4.5), fig)
    axes = fig.subplots(1, len(laws), squeeze=False)
    labels = {}
    for ax, law in zip(axes[0], laws):
        names = mc["estimators"]
        key = "error_3d_mm" if law == "OPEN_LOOP" else "hold_error_max_mm"
        data = [np.array([r[key] for r in mc["records"] if r["law"] == law and r["estimator"] == n
                          and r["outcome"] in DONE and np.isfinite(r[key])]) for n in names]
        ax.boxplot([d if d.size else np.array([np.nan]) for d in data], whis=(5, 95), showfliers=True)
        ax.set_xticks(range(1, len(names) + 1))
        labels[law] = [f"{n}\nn = {d.size}" for n, d in zip(names, data)]
        ax.set_xticklabels(labels[law], fontsize=8)
        if any(d.size and np.any(d > 0) for d in data):  # a log axis with no value > 0 fails when drawn
            ax.set_yscale("log")
        if law == "OPEN_LOOP":
            ax.set_ylabel("3-D error at the end (mm), whiskers p5-p95")
            ax.set_title(f"Open loop, {mc['patients']} patients ({mc['population']}): done moves (n)")
        else:
            ax.axhline(0.5, color="0.5", ls="--", lw=0.8)
            ax.set_ylabel(f"max true tip error over the {HOLD_S:g} s hold (mm)")
            ax.set_title(f"Closed loop at T, {mc['patients']} patients ({mc['population']}): done moves (n)")
    fig.tight_layout()
    return plotting.save(fig, path)


def write_monte_carlo(mc: dict, out_dir: Path) -> list:
    from .. import plotting
    from .targeting import _jsonable

    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "monte_carlo.json").write_text(json.dumps(_jsonable(mc), indent=2), encoding="utf-8")
    (out_dir / "monte_carlo.md").write_text(monte_carlo_markdown(mc) + "\n", encoding="utf-8")
    drawn = plotting.figure_or_note(plot_monte_carlo, mc, out_dir / "monte_carlo.png", command="monte-carlo")
    figures = [out_dir / "monte_carlo.png"] if drawn else []
    for law, scene in mc.get("scenes", {}).items():
        path = out_dir / f"scene3d_monte_carlo_{law.lower()}.png"
        if plotting.figure_or_note(plot_scene, scene, path, command="monte-carlo"):
            figures.append(path)
    return figures


def _command(args) -> int:
    from ..sweep.cli import executor_of  # the sweep's executor options

    laws = {"open": ["OPEN_LOOP"], "closed": ["CLOSED_LOOP"], "both": list(LAWS)}[args.law]
    # --mcap alone: OUT/mcap, as freewrist targeting --mcap
    mcap_dir = None if args.mcap is None else Path(args.mcap) if args.mcap else Path(args.out) / "mcap"
    mc = run_monte_carlo(args.patients, args.seed, args.estimator, population=args.population, laws=laws,
                         conditions=conditions_module.from_arguments(args), executor=executor_of(args),
                         out_dir=Path(args.out), resume=args.resume, mcap_dir=mcap_dir)
    if mc["interrupted"]:
        mcap = "" if args.mcap is None else f" --mcap {args.mcap}".rstrip()
        print(f"interrupted: resume with `{command_line(mc)} --resume --out {args.out}{mcap}`", file=sys.stderr)
        return 130
    write_monte_carlo(mc, Path(args.out))
    print(monte_carlo_markdown(mc))
    for task_id, error_type, message in mc["failures"]:
        print(f"failed task {task_id}: {error_type}: {(message or '').splitlines()[0] if message else ''}")
    for path in mc["mcap"]:
        print(f"MCAP log: {path}")
    print(f"\nwritten to {args.out} (one row per move: rows.parquet, rows.csv)")
    return 0


def register(subparsers) -> None:
    from ..sweep.cli import executor_arguments

    p = subparsers.add_parser("monte-carlo", help="targeting over N randomised patients: every move accounted")
    p.add_argument("--patients", type=int_in(1, 100_000), default=20, help="number of patients (default 20)")
    p.add_argument("--seed", type=seed_arg, default=0, help="seed of the patients (default 0)")
    p.add_argument("--estimator", action="append", choices=estimator_names(), help="estimator (repeatable; default"
                   f" {', '.join(ESTIMATORS)})")
    p.add_argument("--population", choices=POPULATIONS, default="vagina",
                   help="vagina (the scenario randomised, default) or random (experiments.population)")
    p.add_argument("--law", choices=("open", "closed", "both"), default="open", help="tip law (default open)")
    p.add_argument("--out", default="out/monte_carlo", help="output folder (default out/monte_carlo)")
    p.add_argument("--resume", action="store_true", help="continue an interrupted run in --out")
    p.add_argument("--mcap", nargs="?", const="", metavar="DIR",
                   help="also write the first patient's run of each estimator and law as an MCAP log in DIR"
                        " (default OUT/mcap; Foxglove, docs/logs.md)")
    executor_arguments(p)
    conditions_module.add_arguments(p)
    p.set_defaults(func=_command)
