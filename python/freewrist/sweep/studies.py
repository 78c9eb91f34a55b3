"""Each study as a sweep task: a pure function of a :class:`~freewrist.sweep.spec.Task` that calls the
study's own API (freewrist.experiments, freewrist.reliability) and returns its records as dicts.

The records are the study's own (targeting.MoveRecord, reliability.FaultOutcome, the replay's
statistics document): their fields flow into the rows as they are, so a field a study adds appears
as a column without a change here. The parameters of a task are applied here:

- ``scenario.<path>``: a field of the scenario file (docs/tissue.md), set after the patient's tissue
  is drawn; list elements by index, by their ``name`` or ``*`` for all (``scenario.ring.introitus.
  stiffness_n_m``, ``scenario.ring.*.breathing_gain``);
- ``controller.<path>``: a field of the gains file (config/controller.toml, the C++ names), read by
  ``ControllerConfig.from_toml``;
- ``estimator.<name>``: a keyword of ``freewrist.replay.make_estimator`` (r_eps, alpha, lam, ...);
- ``protocol.<name>``: the study's own settings (each study's PROTOCOL below).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import numbers
from dataclasses import dataclass, field

import numpy as np

from .. import _core as core
from .. import protocols, reliability, replay, scenarios
from ..experiments import conditions as conditions_module
from ..experiments import monte_carlo, paper, reconstruction, targeting
from .spec import ESTIMATOR_PARAMETERS, SpecError

# A replicate r of patient s explores with the seed 1000 + s + r * REPLICATE_STRIDE (r = 0: as
# freewrist monte-carlo always did).
REPLICATE_STRIDE = 1_000_003
LAWS = ("OPEN_LOOP", "CLOSED_LOOP")


def _split(params: dict, namespace: str) -> dict:
    prefix = namespace + "."
    return {k[len(prefix):]: v for k, v in params.items() if k.startswith(prefix)}


# ---------------------------------------------------------------- scenario fields


def _set_path(data, path: list, value, where: str) -> int:
    """Set data[path] = value; list levels take an index, an element's name or '*'; a missing table is
    created. Returns the number of fields set (0 if a list level names no element)."""
    key, rest = path[0], path[1:]
    if isinstance(data, list):
        if key == "*":
            targets = list(range(len(data)))
        elif key.isdigit():
            targets = [int(key)] if int(key) < len(data) else []
        else:
            targets = [i for i, e in enumerate(data) if isinstance(e, dict) and e.get("name") == key]
        if not rest:
            for i in targets:
                data[i] = copy.deepcopy(value)
            return len(targets)
        return sum(_set_path(data[i], rest, value, where) for i in targets)
    if not isinstance(data, dict):
        return 0
    if not rest:
        data[key] = copy.deepcopy(value)
        return 1
    if key not in data:  # an optional table the file leaves out (the C++ loader checks every name)
        data[key] = {}
    return _set_path(data[key], rest, value, where)


def apply_scenario_fields(raw: dict, fields: dict, where: str = "scenario") -> dict:
    """A copy of scenario data with the fields set; a path into a missing table or list is a ValueError."""
    raw = copy.deepcopy(raw)
    for path, value in sorted(fields.items()):
        if _set_path(raw, path.split("."), value, where) == 0:
            raise ValueError(f"{where}.{path}: the scenario has no such list element")
    return raw


# ---------------------------------------------------------------- controller fields


def _nest(flat: dict) -> dict:
    out: dict = {}
    for path, value in sorted(flat.items()):
        keys = path.split(".")
        node = out
        for k in keys[:-1]:
            node = node.setdefault(k, {})
            if not isinstance(node, dict):
                raise ValueError(f"controller.{path}: {k} is a value, not a table")
        node[keys[-1]] = value
    return out


def controller_toml(fields: dict) -> str | None:
    """The gains-file text of the controller fields (None: none set, the defaults)."""
    if not fields:
        return None
    return scenarios.to_toml(_nest(fields))


def controller_config(fields: dict, source: str = "sweep controller parameters"):
    text = controller_toml(fields)
    return None if text is None else core.ControllerConfig.from_toml(text, source)


# ---------------------------------------------------------------- estimators


@functools.lru_cache(maxsize=None)
def _fixed_J(name: str) -> tuple:
    if name in ("fixed-nominal", "fixed-true"):  # fixed-true: the check's stand-in (a task takes its patient's J)
        return monte_carlo._nominal_J()
    J = {"fixed-rcm": targeting.FIXED_RCM_J, "fixed-0.8": targeting.TABLE2_FIXED_J}[name]
    return tuple(map(tuple, np.asarray(J)))


def make_estimator(name: str, overrides: dict):
    """The study's estimator by name; with overrides, the same estimator with those parameters
    (on top of the paper's) through freewrist.replay.make_estimator."""
    if not overrides:
        return monte_carlo.make_estimator(name)
    params = {**paper.PARAMS, **overrides}
    if name.startswith("fixed-"):
        return replay.make_estimator("fixed", np.array(_fixed_J(name)), **params)
    return replay.make_estimator(name, np.array(paper.J_INIT), **params)


# ---------------------------------------------------------------- records -> plain dicts


def record_dict(record) -> dict:
    """A study's record (a dataclass or a dict) as a plain dict, NumPy values as Python ones."""
    data = dataclasses.asdict(record) if dataclasses.is_dataclass(record) else dict(record)
    return {k: _plain(v) for k, v in data.items()}


def _plain(v):
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, np.generic):
        return v.item()
    return v


# ---------------------------------------------------------------- protocol checks


def _positive(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool) and np.isfinite(v) and v > 0


def _check_protocol_value(study: "Study", name: str, value):
    """None if the value is valid for the protocol setting, else the reason."""
    kind = study.protocol[name]
    if kind == "positive":
        return None if _positive(value) else f"must be a finite number > 0 (got {value!r})"
    if kind == "count":
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool) and value >= 1
        return None if ok else f"must be an integer >= 1 (got {value!r})"
    if kind == "law":
        return None if value in LAWS else f"must be one of {', '.join(LAWS)} (got {value!r})"
    if kind == "targets":
        ok = (isinstance(value, list) and value and len(set(value)) == len(value)
              and all(isinstance(t, numbers.Integral) and not isinstance(t, bool) and 1 <= t <= 8 for t in value))
        return None if ok else f"must be a list of distinct target numbers 1-8 (got {value!r})"
    if kind == "range":
        ok = isinstance(value, list) and len(value) == 2 and all(_positive(v) for v in value) and value[0] <= value[1]
        return None if ok else f"must be [low, high] with 0 < low <= high (got {value!r})"
    if kind == "conditions":
        try:
            conditions_module.from_flags(value)
        except (ValueError, TypeError) as e:
            return f"must be a list of the study commands' condition flags ({e})"
        return None
    if kind == "scenario":
        names = scenarios.available()
        return None if value in names else f"must be a built-in scenario, one of {', '.join(names)} (got {value!r})"
    if isinstance(kind, tuple):  # a choice
        return None if value in kind else f"must be one of {', '.join(map(repr, kind))} (got {value!r})"
    raise AssertionError(kind)


# ---------------------------------------------------------------- the studies


@dataclass
class Study:
    name: str
    run: object                       # Task -> list of records (dicts)
    description: str
    protocol: dict                    # setting -> kind (see _check_protocol_value)
    defaults: dict                    # setting -> default value
    namespaces: tuple                 # the parameter namespaces it takes
    estimators: tuple | None = None   # the names it accepts (None: it has no estimator)
    default_estimators: tuple = ()
    has_population: bool = False
    default_patients: int = 0
    default_seeds: tuple = (0,)
    deterministic: bool = False
    default_axes: dict = field(default_factory=dict)  # parameter -> values, a grid axis unless the spec sets it
    metrics: tuple = ()               # the summary's columns (median, p95)
    count_column: str = "outcome"     # what the summary counts per group
    scenario_of: object = None        # settings -> the built-in scenario a task starts from (default: "scenario")

    def settings(self, params: dict) -> dict:
        return {**self.defaults, **_split(params, "protocol")}

    def check_parameter(self, source, field_name, name, parameter):
        namespace, rest = name.split(".", 1)
        if namespace not in self.namespaces:
            raise SpecError(source, field_name, f"the {self.name} study takes no {namespace}.* parameter"
                            f" (it takes {', '.join(n + '.*' for n in self.namespaces)})")
        if namespace == "protocol" and rest not in self.protocol:
            raise SpecError(source, field_name, f"unknown protocol setting of {self.name}"
                            f" (expected one of {', '.join(sorted(self.protocol))})")
        if namespace == "estimator" and rest not in ESTIMATOR_PARAMETERS:
            raise SpecError(source, field_name, f"unknown estimator parameter (expected one of"
                            f" {', '.join(ESTIMATOR_PARAMETERS)})")
        if namespace == "protocol":
            values = parameter.get("values")
            if values is None and parameter["distribution"] in ("uniform", "log_uniform"):
                values = [parameter["low"], parameter["high"]]
            for v in values or []:
                reason = _check_protocol_value(self, rest, v)
                if reason:
                    raise SpecError(source, field_name, reason)

    def check_point(self, source, point: dict):
        """Build what a point configures (scenario, controller, estimator) once, so a bad value is an
        error at configuration time naming the parameter."""
        settings = self.settings(point)
        fields = _split(point, "scenario")
        if "scenario" in self.namespaces and fields:
            base = self.scenario_of(settings) if self.scenario_of else settings["scenario"]
            _check_scenario(source, base, json.dumps(fields, sort_keys=True))
        controller = _split(point, "controller")
        if controller:
            _check_controller(source, json.dumps(controller, sort_keys=True))
        estimator = _split(point, "estimator")
        if estimator:
            for name in self.estimators or ():
                try:
                    make_estimator(name, estimator)
                except (ValueError, TypeError) as e:
                    raise SpecError(source, "parameters.estimator.*", f"{name}: {e}") from None


@functools.lru_cache(maxsize=256)
def _check_scenario(source, base, fields_json):
    fields = json.loads(fields_json)
    try:
        raw = apply_scenario_fields(scenarios.read_raw(base), fields)
        scenarios.build(raw, f"{base} with {', '.join(f'scenario.{k}' for k in sorted(fields))}")
    except ValueError as e:
        # The loader names the file's field (ring[0].stiffness_n_m): the parameter ending so, when one does.
        message = str(e)
        named = [k for k in sorted(fields, key=len, reverse=True)
                 if f"scenario.{k}:" in message or f".{k.rsplit('.', 1)[-1]}:" in message
                 or f" {k.rsplit('.', 1)[-1]}:" in message]
        raise SpecError(source, f"parameters.scenario.{named[0]}" if len(named) == 1 else "parameters.scenario.*",
                        message) from None


@functools.lru_cache(maxsize=256)
def _check_controller(source, fields_json):
    fields = json.loads(fields_json)
    try:
        controller_config(fields, "[parameters] controller.*")
    except ValueError as e:
        # The loader names the gains file's field: the parameter of that name, when one is.
        named = [k for k in sorted(fields, key=len, reverse=True) if k in str(e)]
        raise SpecError(source, f"parameters.controller.{named[0]}" if named else "parameters.controller.*",
                        str(e)) from None


def _targeting_moves(task, scenario, settings, explore_seed) -> list:
    """The study's rig (targeting.make_rig) and moves (targeting.move), each from the centre."""
    params = task.params
    # By name: make_rig builds it for the scenario (fixed-true is that scenario's J), the overrides on top of
    # the paper's parameters as make_estimator does.
    overrides = conditions_module.Conditions(estimator_params=tuple(_split(params, "estimator").items()))
    rig = targeting.make_rig(task.estimator, scenario=scenario, conditions=overrides,
                             explore_seed=explore_seed, config=controller_config(_split(params, "controller")),
                             explore_sweep_m=tuple(settings["explore_sweep_m"]))
    law = getattr(core.TipLaw, settings["law"])
    square = targeting.square_targets(settings["half_side_m"])
    records = []
    for round_index in range(settings["rounds"]):
        for target_id in settings["targets"]:
            x, z = square[target_id]
            record = targeting.move(rig, [x, 0.0, z], law, target_id, tolerance=settings.get("tolerance_m"),
                                    timeout=settings["timeout_s"])
            records.append({"round": round_index, **record_dict(record)})
            targeting.return_to_centre(rig)
    return records


def run_monte_carlo_task(task, session_log=None) -> list:
    """A patient of the population (protocol.population: "scenario", the scenario's tissue randomised by
    monte_carlo.patient_scenario_data; "random", population.random_patient_data), the moves from the
    centre: monte_carlo.patient_moves, with the task's scenario fields, controller, estimator parameters
    and conditions (protocol.conditions: the study commands' flags, experiments.conditions).

    session_log (a logs.SessionLog; the workers never pass one): the moves' ticks are kept there, for
    freewrist monte-carlo's re-run of a task in its own process (its MCAP log and 3-D figure)."""
    settings = STUDIES["monte_carlo"].settings(task.params)
    fields = _split(task.params, "scenario")
    controller_fields = _split(task.params, "controller")
    if controller_fields and settings["law"] == "CLOSED_LOOP" and "targeting.dwell_s" not in controller_fields:
        # The closed loop's hold window as freewrist monte-carlo's (the dwell stretched to it), not the
        # gains' 0.2 s dwell: a sweep over gains scores its moves as the study command does.
        controller_fields = {**controller_fields, "targeting.dwell_s": monte_carlo.HOLD_S}
    return monte_carlo.patient_moves(
        task.patient_seed, task.estimator, population=settings["population"], scenario=settings["scenario"],
        law=settings["law"], conditions=conditions_module.from_flags(settings.get("conditions") or []),
        half_side_m=settings["half_side_m"], explore_sweep_m=settings["explore_sweep_m"],
        explore_seed=1000 + task.patient_seed + REPLICATE_STRIDE * task.seed,
        config=controller_config(controller_fields),
        estimator_params=_split(task.params, "estimator") or None,
        edit_scenario=(lambda raw: apply_scenario_fields(raw, fields)) if fields else None,
        targets=settings["targets"], rounds=settings["rounds"], timeout_s=settings.get("timeout_s"),
        tolerance_m=settings.get("tolerance_m"), session_log=session_log)


def _fixed_scenario(task, settings):
    fields = _split(task.params, "scenario")
    if not fields:
        return scenarios.load(settings["scenario"])
    raw = apply_scenario_fields(scenarios.read_raw(settings["scenario"]), fields)
    return scenarios.build(raw, f"{settings['scenario']} ({task.task_id})")


def run_targeting_task(task) -> list:
    """The paper's square protocol (targeting.square_protocol's moves) on the study's scenario."""
    study = STUDIES[task.study]
    settings = study.settings(task.params)
    return _targeting_moves(task, _fixed_scenario(task, settings), settings, explore_seed=task.seed)


def run_reconstruction_task(task) -> list:
    """One movement (reconstruction.MOVEMENTS) recorded with the task's seed, one estimator over it."""
    settings = STUDIES["reconstruction"].settings(task.params)
    movement = settings["movement"]
    scenario_name, build_path = reconstruction.MOVEMENTS[movement]
    fields = _split(task.params, "scenario")
    if fields:
        raw = apply_scenario_fields(scenarios.read_raw(scenario_name), fields)
        scenario = scenarios.build(raw, f"{scenario_name} ({task.task_id})")
        recording = protocols.record(scenario.environment, build_path(seed=task.seed), seed=task.seed)
    else:
        scenario_name, recording = reconstruction.record_movement(movement, task.seed)
    if recording.faults:
        raise RuntimeError(f"{movement}: the supervisor faulted during the recording")
    J0 = {key: j0 for key, _, j0 in reconstruction.STUDY_ESTIMATORS}[task.estimator]
    log = replay.ReplayLog(path=movement, kind="positions", t=recording.t, O_W=recording.O_W, O_T=recording.O_T,
                           source_samples=len(recording.t), source_period_s={}, resampled=False)
    result = replay.run_replay(log, [task.estimator], J0={task.estimator: J0},
                               **{**paper.PARAMS, **_split(task.params, "estimator")})
    document = replay.statistics_document(result)["estimators"][task.estimator]
    return [{"movement": movement, "scenario": scenario_name, "samples": len(recording.t), **_plain(document)}]


def run_reliability_task(task) -> list:
    """One fault case of the campaign (reliability.run_case)."""
    name = STUDIES["reliability"].settings(task.params)["case"]
    case = next(c for c in reliability.CASES if c.name == name)
    return [record_dict(reliability.run_case(case))]


def _reliability_cases() -> tuple:
    return tuple(c.name for c in reliability.CASES)


def _estimator_names() -> tuple:
    return tuple(replay.ESTIMATOR_NAMES) + ("fixed-rcm", "fixed-0.8", "fixed-nominal", "fixed-true")


_TARGETING_PROTOCOL = {"scenario": "scenario", "half_side_m": "positive", "targets": "targets", "rounds": "count",
                       "law": "law", "timeout_s": "positive", "tolerance_m": "positive", "explore_sweep_m": "range"}
_TARGETING_METRICS = ("error_3d_mm", "error_mm", "accuracy", "duration_s", "time_to_half_mm_s")


def _make_studies() -> dict:
    estimators = _estimator_names()
    return {
        "monte_carlo": Study(
            "monte_carlo", run_monte_carlo_task,
            "randomised patients (monte_carlo.patient_scenario_data), targeting moves from the centre",
            {**_TARGETING_PROTOCOL, "population": ("scenario", "random"), "conditions": "conditions"},
            # timeout_s and tolerance_m unset: the law's (monte_carlo.patient_moves)
            {"scenario": monte_carlo.BASE_SCENARIO, "population": "scenario", "half_side_m": monte_carlo.HALF_SIDE_M,
             "targets": list(range(1, 9)), "rounds": 1, "law": "OPEN_LOOP",
             "explore_sweep_m": list(monte_carlo.EXPLORE_SWEEP_M)},
            ("scenario", "estimator", "controller", "protocol"), estimators, tuple(monte_carlo.ESTIMATORS),
            has_population=True, default_patients=20, metrics=_TARGETING_METRICS),
        "targeting": Study(
            "targeting", run_targeting_task, "the paper's square protocol (Sec. 4.1), open loop by default",
            _TARGETING_PROTOCOL,
            {"scenario": "targeting_phantom", "half_side_m": 0.020, "targets": list(range(1, 9)), "rounds": 3,
             "law": "OPEN_LOOP", "timeout_s": 30.0, "explore_sweep_m": [0.008, 0.012]},
            ("scenario", "estimator", "controller", "protocol"), estimators, ("fixed-rcm", "broyden"),
            default_seeds=(7,), metrics=_TARGETING_METRICS),
        "closed_loop": Study(
            "closed_loop", run_targeting_task, "closed loop at the tip (Eq. 18) on foam_phantom, 5 mm moves",
            _TARGETING_PROTOCOL,
            {"scenario": "foam_phantom", "half_side_m": 0.005, "targets": [1, 5, 3, 7], "rounds": 1,
             "law": "CLOSED_LOOP", "timeout_s": 40.0, "tolerance_m": 1e-4, "explore_sweep_m": [0.008, 0.012]},
            ("scenario", "estimator", "controller", "protocol"), estimators, ("broyden", "fixed-rcm"),
            default_seeds=(7,), metrics=_TARGETING_METRICS),
        "reconstruction": Study(
            "reconstruction", run_reconstruction_task, "the paper's movements 1 and 2, each estimator over them",
            {"movement": tuple(reconstruction.MOVEMENTS)}, {}, ("scenario", "estimator", "protocol"),
            tuple(k for k, _, _ in reconstruction.STUDY_ESTIMATORS),
            tuple(k for k, _, _ in reconstruction.STUDY_ESTIMATORS), default_seeds=(1,),
            default_axes={"protocol.movement": list(reconstruction.MOVEMENTS)},
            metrics=("a_posteriori.mean_mm", "a_priori.mean_mm", "a_posteriori.max_mm"), count_column="movement",
            scenario_of=lambda settings: reconstruction.MOVEMENTS[settings["movement"]][0]),
        "reliability": Study(
            "reliability", run_reliability_task, "the fault campaign, one case per task",
            {"case": _reliability_cases()}, {}, ("protocol",), deterministic=True,
            default_axes={"protocol.case": list(_reliability_cases())},
            metrics=("ticks_to_fault", "ticks_to_safe_state", "wrist_motion_mm"), count_column="ok"),
    }


STUDIES = _make_studies()
