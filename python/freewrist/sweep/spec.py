"""A sweep's specification (a TOML file, docs/sweep.md) and the tasks it expands to.

A spec names a study, the named parameters it varies (a grid or a random
design), the patients, the replicate seeds and the estimators. ``expand``
turns it into a list of :class:`Task`: plain data (numbers, strings, the
scenario and controller settings as dicts and TOML text), so a task can be
pickled to any worker, and its result depends on nothing else.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..toml_files import read_toml

#: The namespaces of a parameter name (``namespace.path``), see docs/sweep.md.
NAMESPACES = ("scenario", "estimator", "controller", "protocol")

#: The keyword arguments of freewrist.replay.make_estimator (each estimator takes the ones it has).
ESTIMATOR_PARAMETERS = ("r_eps", "alpha", "lam", "alam_window", "forgetting", "process_noise",
                        "measurement_noise", "leak", "fulcrum_window")

DISTRIBUTIONS = ("uniform", "log_uniform", "integers", "choice")

# Patient k of a population with seed s is the patient of seed s * POPULATION_STRIDE + k
# (as freewrist monte-carlo has always numbered them).
POPULATION_STRIDE = 100003


class SpecError(ValueError):
    """A bad sweep spec: says which file, which field, and why."""

    def __init__(self, source, field_name: str, reason: str):
        self.source, self.field, self.reason = str(source), field_name, reason
        super().__init__(f"{source}: {field_name}: {reason}")


@dataclass(frozen=True)
class Task:
    """One unit of work: a pure function of these fields (see freewrist.sweep.studies)."""

    index: int                # position in the design (rows are sorted by it)
    task_id: str              # a hash of everything below: stable across runs and resumes
    study: str
    estimator: str | None
    patient: int | None       # index in the population (None: the study's own scenario)
    patient_seed: int | None  # the seed the patient's tissue is drawn from
    seed: int                 # the replicate seed
    params: dict              # parameter name -> value (the design point)


@dataclass
class SweepSpec:
    study: str
    name: str
    design: str                      # "grid" or "random"
    samples: int                     # random design: number of points
    design_seed: int
    parameters: dict                 # name -> list of values (grid) or a distribution table (random)
    patients: list | None            # patient indices, or None
    population_seed: int
    seeds: list
    estimators: list | None
    source: str = "<spec>"
    raw: dict = field(default_factory=dict)

    def canonical(self) -> dict:
        """What defines the sweep's results (what the hash covers), in a canonical form."""
        return {"study": self.study, "design": self.design, "samples": self.samples,
                "design_seed": self.design_seed, "parameters": self.parameters, "patients": self.patients,
                "population_seed": self.population_seed, "seeds": self.seeds, "estimators": self.estimators}

    def hash(self) -> str:
        return hashlib.sha256(_canonical_json(self.canonical()).encode()).hexdigest()


def _canonical_json(value) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=True)


# ---------------------------------------------------------------- parsing


def load_spec(path) -> SweepSpec:
    path = Path(path)
    return parse_spec(read_toml(path, "sweep spec", SpecError), str(path))


def _int_list(source, name, value, minimum=None) -> list:
    values = value if isinstance(value, list) else [value]
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, numbers.Integral):
            raise SpecError(source, name, f"must be an integer or a list of integers (got {v!r})")
        if minimum is not None and v < minimum:
            raise SpecError(source, name, f"must be >= {minimum} (got {v})")
        out.append(int(v))
    if len(set(out)) != len(out):
        raise SpecError(source, name, f"has repeated values ({out})")
    return out


def _check_value(source, name, value):
    """A parameter value must be finite data (numbers, strings, booleans, lists of them)."""
    if isinstance(value, list):
        for v in value:
            _check_value(source, name, v)
        return
    if isinstance(value, bool) or isinstance(value, str):
        return
    if isinstance(value, numbers.Real):
        if not math.isfinite(float(value)):
            raise SpecError(source, name, f"must be finite (got {value!r})")
        return
    raise SpecError(source, name, f"must be a number, a string, a boolean or a list of them (got {value!r})")


def _parse_distribution(source, name, table: dict) -> dict:
    kind = table.get("distribution")
    if kind not in DISTRIBUTIONS:
        raise SpecError(source, f"{name}.distribution", f"must be one of {', '.join(DISTRIBUTIONS)} (got {kind!r})")
    allowed = {"distribution", "values"} if kind == "choice" else {"distribution", "low", "high"}
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise SpecError(source, f"{name}.{unknown[0]}", f"unknown key for a {kind} distribution")
    if kind == "choice":
        values = table.get("values")
        if not isinstance(values, list) or not values:
            raise SpecError(source, f"{name}.values", "must be a non-empty list")
        _check_value(source, name, values)
        return {"distribution": kind, "values": values}
    for key in ("low", "high"):
        v = table.get(key)
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
            raise SpecError(source, f"{name}.{key}", f"must be a finite number (got {v!r})")
        if kind == "integers" and not isinstance(v, numbers.Integral):
            raise SpecError(source, f"{name}.{key}", f"must be an integer (got {v!r})")
    low, high = table["low"], table["high"]
    if not low < high:
        raise SpecError(source, f"{name}.high", f"must be > low ({low}) (got {high})")
    if kind == "log_uniform" and low <= 0:
        raise SpecError(source, f"{name}.low", f"must be > 0 for log_uniform (got {low})")
    return {"distribution": kind, "low": low, "high": high}


def parse_spec(raw: dict, source: str = "<spec>") -> SweepSpec:
    """Validate a spec (the parsed TOML); every error names the field."""
    from . import studies  # the registry (imports the experiments)

    if not isinstance(raw, dict):
        raise SpecError(source, "(file)", "must be a table")
    unknown = sorted(set(raw) - {"sweep", "design", "parameters"})
    if unknown:
        raise SpecError(source, unknown[0], "unknown table (expected [sweep], [design], [parameters])")
    sweep = raw.get("sweep")
    if not isinstance(sweep, dict):
        raise SpecError(source, "sweep", "the [sweep] table is required")
    allowed = {"study", "name", "patients", "population_seed", "seeds", "estimators"}
    unknown = sorted(set(sweep) - allowed)
    if unknown:
        raise SpecError(source, f"sweep.{unknown[0]}", f"unknown key (expected one of {', '.join(sorted(allowed))})")
    study_name = sweep.get("study")
    if study_name not in studies.STUDIES:
        raise SpecError(source, "sweep.study", f"must be one of {', '.join(studies.STUDIES)} (got {study_name!r})")
    study = studies.STUDIES[study_name]
    name = sweep.get("name", study_name)
    if not isinstance(name, str) or not name:
        raise SpecError(source, "sweep.name", f"must be a non-empty string (got {name!r})")

    patients = None
    if "patients" in sweep:
        if not study.has_population:
            raise SpecError(source, "sweep.patients", f"the {study_name} study has no patient population")
        p = sweep["patients"]
        if isinstance(p, numbers.Integral) and not isinstance(p, bool):
            if p < 1:
                raise SpecError(source, "sweep.patients", f"must be >= 1 (got {p})")
            patients = list(range(int(p)))
        else:
            patients = _int_list(source, "sweep.patients", p, minimum=0)
    elif study.has_population:
        patients = list(range(study.default_patients))
    population_seed = sweep.get("population_seed", 0)
    if isinstance(population_seed, bool) or not isinstance(population_seed, numbers.Integral) or population_seed < 0:
        raise SpecError(source, "sweep.population_seed", f"must be an integer >= 0 (got {population_seed!r})")
    seeds = _int_list(source, "sweep.seeds", sweep.get("seeds", list(study.default_seeds)), minimum=0)
    if not seeds:
        raise SpecError(source, "sweep.seeds", "must not be empty")
    if study.deterministic and len(seeds) > 1:
        raise SpecError(source, "sweep.seeds", f"the {study_name} study draws nothing at random: one seed only")

    estimators = None
    if study.estimators is not None:
        estimators = sweep.get("estimators", list(study.default_estimators))
        if not isinstance(estimators, list) or not estimators:
            raise SpecError(source, "sweep.estimators", "must be a non-empty list of names")
        for e in estimators:
            if e not in study.estimators:
                raise SpecError(source, "sweep.estimators",
                                f"unknown estimator {e!r} for {study_name} (expected one of {', '.join(study.estimators)})")
        if len(set(estimators)) != len(estimators):
            raise SpecError(source, "sweep.estimators", f"has repeated names ({estimators})")
    elif "estimators" in sweep:
        raise SpecError(source, "sweep.estimators", f"the {study_name} study has no estimator")

    design_table = raw.get("design", {})
    if not isinstance(design_table, dict):
        raise SpecError(source, "design", "must be a table")
    unknown = sorted(set(design_table) - {"kind", "samples", "seed"})
    if unknown:
        raise SpecError(source, f"design.{unknown[0]}", "unknown key (expected kind, samples, seed)")
    design = design_table.get("kind", "grid")
    if design not in ("grid", "random"):
        raise SpecError(source, "design.kind", f"must be 'grid' or 'random' (got {design!r})")
    samples = design_table.get("samples", 0 if design == "grid" else None)
    design_seed = design_table.get("seed", 0)
    if design == "random":
        if isinstance(samples, bool) or not isinstance(samples, numbers.Integral) or samples < 1:
            raise SpecError(source, "design.samples", f"a random design needs samples >= 1 (got {samples!r})")
    elif "samples" in design_table:
        raise SpecError(source, "design.samples", "only a random design has samples")
    if isinstance(design_seed, bool) or not isinstance(design_seed, numbers.Integral) or design_seed < 0:
        raise SpecError(source, "design.seed", f"must be an integer >= 0 (got {design_seed!r})")

    parameters_table = raw.get("parameters", {})
    if not isinstance(parameters_table, dict):
        raise SpecError(source, "parameters", "must be a table")
    parameters = {}
    for pname, value in _flatten_parameters(parameters_table):
        field_name = f"parameters.{pname}"
        namespace = pname.split(".", 1)[0]
        if namespace not in NAMESPACES or "." not in pname:
            raise SpecError(source, field_name, f"must be <namespace>.<name> with a namespace of {', '.join(NAMESPACES)}")
        if isinstance(value, dict):
            if design != "random":
                raise SpecError(source, field_name, "a distribution needs [design] kind = \"random\"")
            parameters[pname] = _parse_distribution(source, field_name, value)
        else:
            values = value if isinstance(value, list) else [value]
            if not values:
                raise SpecError(source, field_name, "must not be an empty list")
            _check_value(source, field_name, values)
            parameters[pname] = {"values": values} if design == "grid" else {"distribution": "choice", "values": values}
        study.check_parameter(source, field_name, pname, parameters[pname])
    for pname, values in study.default_axes.items():  # e.g. every fault case, both movements
        if pname not in parameters:
            parameters[pname] = ({"values": list(values)} if design == "grid"
                                 else {"distribution": "choice", "values": list(values)})

    spec = SweepSpec(study=study_name, name=name, design=design, samples=int(samples or 0),
                     design_seed=int(design_seed), parameters=parameters, patients=patients,
                     population_seed=int(population_seed), seeds=seeds, estimators=estimators, source=source,
                     raw=copy.deepcopy(raw))
    for point in design_points(spec):  # every point's scenario and controller settings build (configuration time)
        study.check_point(source, point)
    return spec


def _flatten_parameters(table: dict, prefix: str = ""):
    """[parameters] written as dotted keys ("scenario.frame.x" = ...) or as nested tables: both give
    the dotted names. A table with a ``distribution`` key is a distribution, not a level of names."""
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and "distribution" not in value:
            yield from _flatten_parameters(value, name + ".")
        else:
            yield name, value


# ---------------------------------------------------------------- design


def _draw(rng: np.random.Generator, dist: dict):
    kind = dist["distribution"]
    if kind == "uniform":
        return float(rng.uniform(dist["low"], dist["high"]))
    if kind == "log_uniform":
        return float(np.exp(rng.uniform(np.log(dist["low"]), np.log(dist["high"]))))
    if kind == "integers":
        return int(rng.integers(dist["low"], dist["high"], endpoint=True))
    return copy.deepcopy(dist["values"][int(rng.integers(len(dist["values"])))])


def design_points(spec: SweepSpec) -> list:
    """The parameter points (dicts name -> value) in design order."""
    names = sorted(spec.parameters)
    if spec.design == "grid":
        axes = [spec.parameters[n]["values"] for n in names]
        return [dict(zip(names, combo)) for combo in itertools.product(*axes)] if names else [{}]
    rng = np.random.default_rng(spec.design_seed)
    # One draw per parameter per sample, parameters in name order: a point depends on the design seed only.
    return [{n: _draw(rng, spec.parameters[n]) for n in names} for _ in range(spec.samples)]


def task_id(study: str, estimator, patient_seed, seed: int, params: dict) -> str:
    key = _canonical_json({"study": study, "estimator": estimator, "patient_seed": patient_seed, "seed": seed,
                           "params": params})
    return hashlib.sha256(key.encode()).hexdigest()[:20]


def expand(spec: SweepSpec) -> list:
    """Every task of the sweep: points x patients x seeds x estimators, in that nesting order."""
    tasks = []
    patients = spec.patients if spec.patients is not None else [None]
    estimators = spec.estimators if spec.estimators is not None else [None]
    for point in design_points(spec):
        for patient in patients:
            patient_seed = None if patient is None else spec.population_seed * POPULATION_STRIDE + patient
            for seed in spec.seeds:
                for estimator in estimators:
                    tasks.append(Task(len(tasks), task_id(spec.study, estimator, patient_seed, seed, point),
                                      spec.study, estimator, patient, patient_seed, seed, dict(point)))
    ids = [t.task_id for t in tasks]
    if len(set(ids)) != len(ids):
        raise SpecError(spec.source, "parameters", "two design points are equal (a random design drew the same"
                        " point twice, or a grid repeats a value)")
    return tasks
