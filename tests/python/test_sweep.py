"""freewrist sweep: specs, designs, the study tasks, executors (in-process, local processes, a real
Dask LocalCluster on the loopback), failures, resume, Ctrl-C and the rows."""

from __future__ import annotations

import copy
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest

import freewrist as fw
from freewrist import sweep
from freewrist.experiments import monte_carlo, targeting
from freewrist.sweep import engine, rows as rowlib, spec as speclib, studies, summary as summarylib
from freewrist.sweep.store import SweepStore

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"


def parse(raw):
    return sweep.parse_spec(copy.deepcopy(raw), "test.toml")


# A Monte Carlo small enough for every executor: 2 patients x 2 estimators, one 3 mm move each.
TINY_MC = {"sweep": {"study": "monte_carlo", "name": "tiny", "patients": 2, "estimators": ["broyden", "fixed-nominal"]},
           "parameters": {"protocol.targets": [[1]], "protocol.timeout_s": 4.0}}


def deterministic(table: pa.Table) -> pa.Table:
    """The rows without the timing columns, sorted, each float column as its IEEE-754 bits."""
    keep = [c for c in table.column_names if c not in sweep.TIMING_COLUMNS]
    table = table.select(sorted(keep)).sort_by([("task_index", "ascending"), ("record", "ascending")])
    columns = {}
    for name, column in zip(table.column_names, table.columns):
        if pa.types.is_floating(column.type):
            values = column.to_numpy(zero_copy_only=False).astype(np.float64)
            columns[name] = pa.array(values.view(np.int64))
        else:
            columns[name] = column.combine_chunks()
    return pa.table(columns)


def assert_same_rows(a: pa.Table, b: pa.Table):
    da, db = deterministic(a), deterministic(b)
    assert da.column_names == db.column_names
    for name in da.column_names:
        assert da.column(name).equals(db.column(name)), name


# ---------------------------------------------------------------- specs


def test_every_example_parses_and_expands():
    paths = sorted(EXAMPLES.glob("sweep_*.toml"))
    studies_seen = set()
    for path in paths:
        spec = sweep.load_spec(path)
        tasks = sweep.expand(spec)
        studies_seen.add(spec.study)
        points = len(speclib.design_points(spec))
        assert len(tasks) == points * len(spec.patients or [None]) * len(spec.seeds) * len(spec.estimators or [None])
    assert studies_seen == set(studies.STUDIES), "an example per study"


@pytest.mark.parametrize("mutate, field", [
    (lambda r: r["sweep"].update(study="nope"), "sweep.study"),
    (lambda r: r["sweep"].update(colour=1), "sweep.colour"),
    (lambda r: r.update(extra={}), "extra"),
    (lambda r: r["sweep"].update(estimators=["broyden", "magic"]), "sweep.estimators"),
    (lambda r: r["sweep"].update(patients=0), "sweep.patients"),
    (lambda r: r["sweep"].update(seeds=[1, 1]), "sweep.seeds"),
    (lambda r: r["sweep"].update(seeds=[1.5]), "sweep.seeds"),
    (lambda r: r["parameters"].update({"protocol.warp": [1]}), "parameters.protocol.warp"),
    (lambda r: r["parameters"].update({"protocol.half_side_m": [-0.003]}), "parameters.protocol.half_side_m"),
    (lambda r: r["parameters"].update({"protocol.targets": [[9]]}), "parameters.protocol.targets"),
    (lambda r: r["parameters"].update({"protocol.law": ["SIDEWAYS"]}), "parameters.protocol.law"),
    (lambda r: r["parameters"].update({"estimator.r_epsilon": [1e-4]}), "parameters.estimator.r_epsilon"),
    (lambda r: r["parameters"].update({"gains.k": [1]}), "parameters.gains.k"),
    (lambda r: r["parameters"].update({"protocol.timeout_s": [math.nan]}), "parameters.protocol.timeout_s"),
    (lambda r: r["parameters"].update({"protocol.timeout_s": []}), "parameters.protocol.timeout_s"),
    (lambda r: r["parameters"].update({"protocol.timeout_s": {"distribution": "uniform", "low": 1, "high": 2}}),
     "parameters.protocol.timeout_s"),  # a distribution in a grid
    (lambda r: r["parameters"].update({"controller.targeting.dwell_seconds": [0.2]}),
     "parameters.controller.targeting.dwell_seconds"),
    (lambda r: r["parameters"].update({"controller.targeting.min_singular_value": [-1.0]}),
     "parameters.controller.targeting.min_singular_value"),
    (lambda r: r["parameters"].update({"scenario.ring.nowhere.stiffness_n_m": [[1.0, 0.0, 1.0]]}),
     "parameters.scenario.ring.nowhere.stiffness_n_m"),
    (lambda r: r["parameters"].update({"scenario.friction.coulomb_n": [-1.0]}), "parameters.scenario.friction.coulomb_n"),
    (lambda r: r["parameters"].update({"scenario.friction.colour": [1.0]}), "parameters.scenario.friction.colour"),
    (lambda r: r["parameters"].update({"scenario.ring.*.stiffness_n_m": [[1.0, 0.0]]}),
     "parameters.scenario.ring.*.stiffness_n_m"),
    (lambda r: r.update(design={"kind": "random"}), "design.samples"),
    (lambda r: r.update(design={"kind": "latin"}), "design.kind"),
])
def test_a_bad_spec_is_refused_naming_the_field(mutate, field):
    raw = copy.deepcopy(TINY_MC)
    mutate(raw)
    with pytest.raises(sweep.SpecError) as error:
        sweep.parse_spec(raw, "test.toml")
    assert error.value.field == field, str(error.value)
    assert "test.toml" in str(error.value)


def test_a_study_refuses_what_it_has_not():
    with pytest.raises(sweep.SpecError, match="no patient population"):
        parse({"sweep": {"study": "targeting", "patients": 3}})
    with pytest.raises(sweep.SpecError, match="one seed only"):
        parse({"sweep": {"study": "reliability", "seeds": [0, 1]}})
    with pytest.raises(sweep.SpecError, match="no controller"):
        parse({"sweep": {"study": "reliability"}, "parameters": {"controller.period_s": [0.001]}})
    with pytest.raises(sweep.SpecError, match="unknown estimator"):
        parse({"sweep": {"study": "reconstruction", "estimators": ["fixed-nominal"]}})


def test_grid_is_the_product_and_random_is_seeded():
    raw = {"sweep": {"study": "monte_carlo", "patients": 3, "seeds": [0, 1], "estimators": ["broyden", "alam"]},
           "parameters": {"protocol.half_side_m": [0.002, 0.003, 0.004], "estimator.alpha": [0.3, 0.6]}}
    spec = parse(raw)
    tasks = sweep.expand(spec)
    assert len(tasks) == 3 * 2 * 3 * 2 * 2
    assert len({t.task_id for t in tasks}) == len(tasks)
    assert [t.index for t in tasks] == list(range(len(tasks)))
    assert {(t.params["protocol.half_side_m"], t.params["estimator.alpha"]) for t in tasks} == \
        {(a, b) for a in (0.002, 0.003, 0.004) for b in (0.3, 0.6)}
    # A task's id depends on what it computes, not on its position: the same in a smaller grid.
    raw2 = copy.deepcopy(raw)
    raw2["parameters"]["protocol.half_side_m"] = [0.003]
    ids2 = {t.task_id for t in sweep.expand(parse(raw2))}
    assert ids2 < {t.task_id for t in tasks}

    rnd = {"sweep": {"study": "targeting", "estimators": ["broyden"]}, "design": {"kind": "random", "samples": 50, "seed": 3},
           "parameters": {"estimator.r_eps": {"distribution": "log_uniform", "low": 1e-5, "high": 1e-3},
                          "protocol.rounds": {"distribution": "integers", "low": 1, "high": 3},
                          "protocol.law": {"distribution": "choice", "values": ["OPEN_LOOP", "CLOSED_LOOP"]}}}
    a, b = speclib.design_points(parse(rnd)), speclib.design_points(parse(rnd))
    assert a == b
    r_eps = np.array([p["estimator.r_eps"] for p in a])
    assert np.all((r_eps >= 1e-5) & (r_eps <= 1e-3)) and len(set(r_eps)) == 50
    assert {p["protocol.rounds"] for p in a} == {1, 2, 3}
    assert {p["protocol.law"] for p in a} == {"OPEN_LOOP", "CLOSED_LOOP"}
    # log-uniform: about half the draws below the geometric mean
    assert 15 <= np.sum(r_eps < 1e-4) <= 35
    other = copy.deepcopy(rnd)
    other["design"]["seed"] = 4
    assert speclib.design_points(parse(other)) != a
    assert parse(rnd).hash() != parse(other).hash()


def test_population_numbering_is_monte_carlos():
    spec = parse({"sweep": {"study": "monte_carlo", "patients": [0, 5], "population_seed": 2, "estimators": ["broyden"]}})
    assert [t.patient_seed for t in sweep.expand(spec)] == [2 * 100003, 2 * 100003 + 5]


# ---------------------------------------------------------------- the study tasks


def _task(raw, index=0):
    return sweep.expand(parse(raw))[index]


def test_monte_carlo_task_is_the_studys_patient():
    """With the defaults, a task's moves are monte_carlo.patient_moves', bit for bit."""
    raw = {"sweep": {"study": "monte_carlo", "patients": [3], "population_seed": 0, "estimators": ["broyden"]}}
    result = sweep.run_task(_task(raw))
    assert result.status == "ok", result.rows
    reference = monte_carlo.patient_moves(3, "broyden")
    assert [r["outcome"] for r in result.rows] == [r["outcome"] for r in reference]
    done = [r for r in reference if r["outcome"] in targeting.DONE]
    assert [r["error_3d_mm"] for r in result.rows if r["outcome"] in targeting.DONE] == [r["error_3d_mm"] for r in done]
    assert [r["error_mm"] for r in result.rows if r["outcome"] in targeting.DONE] == [r["error_mm"] for r in done]
    assert [monte_carlo.record_of_row(r)["unreachable_reasons"] for r in result.rows] == \
        [r["unreachable_reasons"] for r in reference]
    true_J = [[result.rows[0][f"true_J[{i}][{j}]"] for j in range(3)] for i in range(3)]
    assert true_J == reference[0]["true_J"]
    assert [r["target"] for r in result.rows] == list(range(1, 9))
    assert all(r["patient_seed"] == 3 and r["estimator"] == "broyden" for r in result.rows)


def test_a_closed_loop_task_over_a_gain_keeps_the_studys_hold_window():
    """A controller field swept on the closed loop: the moves are scored over freewrist monte-carlo's
    hold window (the dwell stretched to HOLD_S), unless the sweep sets the dwell itself."""
    def rows(parameters):
        raw = {"sweep": {"study": "monte_carlo", "patients": [2], "estimators": ["fixed-nominal"]},
               "parameters": {"protocol.law": ["CLOSED_LOOP"], "protocol.targets": [[1]], **parameters}}
        result = sweep.run_task(_task(raw))
        assert result.status == "ok", result.rows
        return result.rows

    swept = rows({"controller.targeting.closed_loop.stiffness_n_m": [300.0]})
    reference = monte_carlo.patient_moves(2, "fixed-nominal", law="CLOSED_LOOP", targets=[1])
    assert swept[0]["hold_s"] == reference[0]["hold_s"] == monte_carlo.HOLD_S
    assert swept[0]["outcome"] == reference[0]["outcome"]
    assert rows({"controller.targeting.closed_loop.stiffness_n_m": [300.0],
                 "controller.targeting.dwell_s": [0.3]})[0]["hold_s"] == pytest.approx(0.3)


def test_targeting_task_is_the_studys_square_protocol():
    raw = {"sweep": {"study": "targeting", "estimators": ["fixed-rcm"]},
           "parameters": {"protocol.rounds": 1, "protocol.targets": [[1, 5]]}}
    result = sweep.run_task(_task(raw))
    assert result.status == "ok", result.rows
    reference = targeting.square_protocol(targeting.paper_estimator("fixed-rcm"), rounds=1, target_ids=[1, 5])
    assert [r["error_mm"] for r in result.rows] == [m.error_mm for m in reference]
    assert [r["outcome"] for r in result.rows] == [m.outcome for m in reference]
    assert [r["desired_mm[0]"] for r in result.rows] == [m.desired_mm[0] for m in reference]


def test_parameters_reach_the_simulation():
    """Each namespace changes what it says it changes (against the same task without it)."""
    base = {"sweep": {"study": "monte_carlo", "patients": [1], "estimators": ["fixed-nominal"]},
            "parameters": {"protocol.targets": [[1]], "protocol.timeout_s": 4.0}}

    def rows(extra, estimator="fixed-nominal"):
        raw = copy.deepcopy(base)
        raw["sweep"]["estimators"] = [estimator]
        raw["parameters"].update(extra)
        result = sweep.run_task(_task(raw))
        assert result.status == "ok", result.rows
        return result.rows

    reference = rows({})
    # controller: a floor on J's singular values above any J refuses every move
    refused = rows({"controller.targeting.min_singular_value": [0.99]})
    assert reference[0]["outcome"] != "REFUSED" and refused[0]["outcome"] == "REFUSED"
    assert refused[0]["controller.targeting.min_singular_value"] == 0.99
    # scenario: stiffer rings change the patient's true J
    stiff = rows({"scenario.ring.*.stiffness_n_m": [[5000.0, 0.0, 5000.0]]})
    assert stiff[0]["true_J[0][0]"] != reference[0]["true_J[0][0]"]
    # estimator: another alpha, another J at the start of the move
    alpha, paper_alpha = rows({"estimator.alpha": [0.05]}, "broyden"), rows({}, "broyden")
    assert alpha[0]["J_start[0][0]"] != paper_alpha[0]["J_start[0][0]"]
    # seed: another replicate explores along another path, so Broyden starts the move from another J
    raw = copy.deepcopy(base)
    raw["sweep"].update(estimators=["broyden"], seeds=[0, 1])
    replicates = [sweep.run_task(t).rows[0] for t in sweep.expand(parse(raw))]
    assert replicates[0]["J_start[0][0]"] == paper_alpha[0]["J_start[0][0]"]
    assert replicates[1]["J_start[0][0]"] != replicates[0]["J_start[0][0]"]
    # protocol: the move asked is the protocol's
    half = rows({"protocol.half_side_m": [0.002]})
    assert half[0]["desired_mm[0]"] == pytest.approx(2.0) and reference[0]["desired_mm[0]"] == pytest.approx(3.0)


def test_the_random_population_is_experiments_population():
    from freewrist import scenarios
    from freewrist.experiments import population

    raw = {"sweep": {"study": "monte_carlo", "patients": [4], "estimators": ["fixed-nominal"]},
           "parameters": {"protocol.population": "random", "protocol.targets": [[1]], "protocol.timeout_s": 4.0}}
    result = sweep.run_task(_task(raw))
    assert result.status == "ok", result.rows
    patient = scenarios.build(population.random_patient_data(4), "random patient 4")
    true_J = [[result.rows[0][f"true_J[{i}][{j}]"] for j in range(3)] for i in range(3)]
    assert true_J == np.asarray(patient.interaction_matrix()).tolist()
    with pytest.raises(sweep.SpecError, match="population"):
        parse({**raw, "parameters": {"protocol.population": "imaginary"}})


def test_scenario_fields_by_name_index_and_star():
    from freewrist import scenarios

    raw = scenarios.read_raw("vagina")
    out = studies.apply_scenario_fields(raw, {"ring.introitus.principal_angle_deg": 5.0, "ring.1.breathing_gain": 0.1,
                                              "ring.*.creep.fraction": 0.3})
    assert [r["principal_angle_deg"] for r in out["ring"]] == [5.0, raw["ring"][1]["principal_angle_deg"]]
    assert out["ring"][1]["breathing_gain"] == 0.1 and out["ring"][0]["breathing_gain"] == raw["ring"][0]["breathing_gain"]
    assert [r["creep"]["fraction"] for r in out["ring"]] == [0.3, 0.3]
    assert raw["ring"][0]["principal_angle_deg"] == 20.0  # the input is not changed
    with pytest.raises(ValueError, match="ring.cervix"):
        studies.apply_scenario_fields(raw, {"ring.cervix.breathing_gain": 1.0})


def test_reconstruction_and_reliability_tasks_are_the_studys():
    from freewrist import reliability
    from freewrist.experiments import reconstruction

    rec = sweep.run_task(_task({"sweep": {"study": "reconstruction", "estimators": ["broyden"]},
                                "parameters": {"protocol.movement": ["movement 1"]}}))
    assert rec.status == "ok", rec.rows
    _, recording = reconstruction.record_movement("movement 1", 1)
    reference = reconstruction.reconstruct_recording(recording, "movement 1").results["broyden"]
    assert rec.rows[0]["a_posteriori.mean_mm"] == reference.statistics.mean * 1e3
    assert rec.rows[0]["a_priori.max_mm"] == reference.statistics_apriori.max * 1e3

    spec = parse({"sweep": {"study": "reliability"}})
    assert [t.params["protocol.case"] for t in sweep.expand(spec)] == [c.name for c in reliability.CASES]
    task = next(t for t in sweep.expand(spec) if t.params["protocol.case"] == "encoder jump")
    out = sweep.run_task(task)
    reference = reliability.run_case(next(c for c in reliability.CASES if c.name == "encoder jump"))
    assert out.rows[0]["detected"] == reference.detected == "ENCODER_JUMP"
    assert out.rows[0]["ticks_to_fault"] == reference.ticks_to_fault and out.rows[0]["ok"]


def test_a_failing_task_is_a_failure_row():
    task = _task(failing_raw(), failing_index())
    result = sweep.run_task(task)
    assert result.status == "failed"
    (row,) = result.rows
    assert row["task_status"] == "failed" and row["task_error_type"] and row["task_error"]
    assert row["task_id"] == task.task_id and row["patient_seed"] == task.patient_seed
    assert row["scenario.solver.max_iterations"] == 1
    assert row["task_error_type"] == "RuntimeError" and "NOT_CONVERGED" in row["task_error"]


def failing_raw():
    """A Monte Carlo where one point fails for real, in the study: an equilibrium solver allowed one
    iteration (a valid setting) does not converge, and the patient's true J cannot be computed."""
    return {"sweep": {"study": "monte_carlo", "patients": 1, "estimators": ["fixed-nominal"]},
            "parameters": {"protocol.targets": [[1]], "protocol.timeout_s": 4.0,
                           "scenario.solver.max_iterations": [1, 50]}}


def failing_index() -> int:
    return 0


# ---------------------------------------------------------------- the engine


def test_rows_are_identical_in_process_and_in_local_processes(tmp_path):
    spec = parse(TINY_MC)
    a = sweep.run_sweep(spec, tmp_path / "a", sweep.InProcessExecutor(), show_progress=False)
    b = sweep.run_sweep(spec, tmp_path / "b", sweep.LocalProcessExecutor(2), show_progress=False)
    assert a.done == b.done == 4 and a.failed == b.failed == 0
    ra, rb = sweep.read_rows(tmp_path / "a"), sweep.read_rows(tmp_path / "b")
    assert ra.num_rows == 4
    assert_same_rows(ra, rb)
    # the local processes really were other processes (two of them)
    assert len(set(rb.column("worker").to_pylist())) >= 1
    assert all(w.split(":")[1] != str(os.getpid()) for w in rb.column("worker").to_pylist())
    # CSV and Parquet hold the same rows
    csv = pacsv.read_csv(tmp_path / "b" / "rows.csv")
    assert csv.num_rows == rb.num_rows and csv.column_names == rb.column_names
    # (a NaN reads back from CSV as a null; every float round-trips exactly)
    from_csv = np.array([math.nan if v is None else v for v in csv.column("error_3d_mm").to_pylist()])
    np.testing.assert_array_equal(from_csv, rb.column("error_3d_mm").to_numpy())


def test_the_comparison_sees_a_one_bit_difference():
    table = pa.table({"task_index": [0], "record": [0], "x": [1.0]})
    other = pa.table({"task_index": [0], "record": [0], "x": [np.nextafter(1.0, 2.0)]})
    with pytest.raises(AssertionError):
        assert_same_rows(table, other)


def test_failures_resume_and_refusals(tmp_path):
    spec = parse(failing_raw())
    out = tmp_path / "run"
    first = sweep.run_sweep(spec, out, sweep.InProcessExecutor(), show_progress=False)
    assert (first.done, first.failed) == (1, 1)
    assert len(first.failures) == 1 and first.failures[0][0] == sweep.expand(spec)[failing_index()].task_id
    summary = (out / "summary.md").read_text()
    assert "1 failed" in summary and first.failures[0][0] in summary
    # the same directory without --resume is refused, a different spec too
    with pytest.raises(sweep.SweepDirError, match="--resume"):
        sweep.run_sweep(spec, out, sweep.InProcessExecutor(), show_progress=False)
    other = copy.deepcopy(failing_raw())
    other["parameters"]["protocol.timeout_s"] = 5.0
    with pytest.raises(sweep.SweepDirError, match="another spec"):
        sweep.run_sweep(parse(other), out, sweep.InProcessExecutor(), resume=True, show_progress=False)
    with pytest.raises(sweep.SweepDirError, match="nothing to resume"):
        sweep.run_sweep(spec, tmp_path / "empty", sweep.InProcessExecutor(), resume=True, show_progress=False)
    # resume: nothing to run; --retry-failed runs the failed task only
    again = sweep.run_sweep(spec, out, sweep.InProcessExecutor(), resume=True, show_progress=False)
    assert (again.skipped, again.done, again.failed) == (2, 0, 0)
    retry = sweep.run_sweep(spec, out, sweep.InProcessExecutor(), resume=True, retry_failed=True, show_progress=False)
    assert (retry.skipped, retry.done, retry.failed) == (1, 0, 1)
    assert sweep.read_rows(out).num_rows == 2


def test_an_interrupted_sweep_resumes_to_the_same_rows(tmp_path):
    spec = parse(TINY_MC)
    seen = []

    def stop_after_two(task, result):
        seen.append(task.task_id)
        if len(seen) == 2:
            raise KeyboardInterrupt

    out = tmp_path / "run"
    first = sweep.run_sweep(spec, out, sweep.InProcessExecutor(), show_progress=False, on_result=stop_after_two)
    assert first.interrupted and first.done == 2
    assert sweep.read_rows(out).num_rows == 2
    # a write cut short by a crash leaves a stray temporary: ignored and removed
    stray = out / "parts" / ".deadbeef.parquet.123.tmp"
    stray.write_bytes(b"PAR1 truncated")
    ran = []
    second = sweep.run_sweep(spec, out, sweep.InProcessExecutor(), resume=True, show_progress=False,
                             on_result=lambda task, result: ran.append(task.task_id))
    assert not stray.exists()
    assert second.skipped == 2 and second.done == 2 and not set(ran) & set(seen)
    whole = sweep.run_sweep(spec, tmp_path / "whole", sweep.InProcessExecutor(), show_progress=False)
    assert whole.done == 4
    assert_same_rows(sweep.read_rows(out), sweep.read_rows(tmp_path / "whole"))


def test_summary_is_computed_from_the_rows(tmp_path):
    spec = parse(TINY_MC)
    sweep.run_sweep(spec, tmp_path, sweep.InProcessExecutor(), show_progress=False)
    table = sweep.read_rows(tmp_path)
    summary = summarylib.summarize("monte_carlo", table)
    assert summary["group_by"] == ["estimator"]
    for group in summary["groups"]:
        mine = [r for r in table.to_pylist() if r["estimator"] == group["group"]["estimator"]]
        errors = [r["error_3d_mm"] for r in mine if not math.isnan(r["error_3d_mm"])]
        assert group["records"] == len(mine)
        if errors:
            assert group["error_3d_mm"]["median"] == float(np.median(errors))
            assert group["error_3d_mm"]["p95"] == float(np.percentile(errors, 95))
        assert sum(group["counts"].values()) == len(mine)
    assert (tmp_path / "summary.png").exists() and (tmp_path / "summary.json").exists()
    assert not any("within_half_mm_reachable" in g for g in summary["groups"])  # open loop: no such score


def test_a_closed_loop_summary_counts_the_targets_held_as_the_study_does(tmp_path):
    raw = {"sweep": {"study": "monte_carlo", "name": "held", "patients": [0, 1], "estimators": ["fixed-nominal"]},
           "parameters": {"protocol.law": ["CLOSED_LOOP"], "protocol.targets": [[1, 6]],
                          "controller.targeting.closed_loop.stiffness_n_m": [300.0, 450.0]}}
    sweep.run_sweep(parse(raw), tmp_path, sweep.InProcessExecutor(), show_progress=False)
    table = sweep.read_rows(tmp_path)
    summary = summarylib.summarize("monte_carlo", table)
    text = summarylib.summary_markdown("held", summary)
    assert "closed loop: within 0.5 mm / reachable" in text
    for group in summary["groups"]:
        mine = [r for r in table.to_pylist()
                if r["controller.targeting.closed_loop.stiffness_n_m"] == group["group"][
                    "controller.targeting.closed_loop.stiffness_n_m"]]
        s = targeting.summarize_moves([monte_carlo.record_of_row(r) for r in mine])
        assert s["reachable"] > 0 and group["within_half_mm_reachable"] == [s["within_half_mm_reachable"], s["reachable"]]


def test_a_record_field_flows_through_as_a_column():
    class Task:
        index, task_id, study, estimator, patient, patient_seed, seed = 0, "x", "monte_carlo", "broyden", 0, 0, 0
        params = {"protocol.targets": [1, 2]}

    rows = rowlib.task_rows(Task, [{"new_field": 1.5, "vector": [1, 2], "nested": {"a": 1}}], {"task_wall_s": 0.1})
    assert rows[0]["new_field"] == 1.5 and rows[0]["vector[1]"] == 2 and rows[0]["nested.a"] == 1
    assert rows[0]["protocol.targets[1]"] == 2
    with pytest.raises(ValueError, match="task_status"):
        rowlib.task_rows(Task, [{"task_status": "x"}], {})


@pytest.mark.parametrize("path", sorted(EXAMPLES.glob("sweep_*.toml")), ids=lambda p: p.stem)
def test_a_tiny_version_of_each_example_runs(path, tmp_path):
    raw = tomllib.loads(path.read_text())
    spec = sweep.load_spec(path)
    tiny = copy.deepcopy(raw)
    tiny.setdefault("parameters", {})
    for name, value in list(tiny["parameters"].items()):  # one value of every axis
        if isinstance(value, list):
            tiny["parameters"][name] = value[:1]
    if tiny.get("design", {}).get("kind") == "random":
        tiny["design"]["samples"] = 1
    if spec.estimators:
        tiny["sweep"]["estimators"] = spec.estimators[:1]
    if spec.patients is not None:
        tiny["sweep"]["patients"] = 1
    tiny["sweep"]["seeds"] = spec.seeds[:1]
    study = studies.STUDIES[spec.study]
    if "targets" in study.protocol:
        tiny["parameters"]["protocol.targets"] = [[1]]
        tiny["parameters"]["protocol.rounds"] = 1
        tiny["parameters"]["protocol.timeout_s"] = 4.0
    tiny_spec = sweep.parse_spec(tiny, str(path))
    assert len(sweep.expand(tiny_spec)) == 1
    outcome = sweep.run_sweep(tiny_spec, tmp_path, sweep.InProcessExecutor(), show_progress=False)
    assert (outcome.done, outcome.failed) == (1, 0), outcome.failures
    assert sweep.read_rows(tmp_path).num_rows >= 1


# ---------------------------------------------------------------- Ctrl-C (a real SIGINT)


def _cli(*args):
    return [sys.executable, "-m", "freewrist", *map(str, args)]


SIGINT_SPEC = """[sweep]
study = "monte_carlo"
name = "sigint"
patients = 8
estimators = ["broyden", "fixed-nominal"]
[parameters]
"protocol.targets" = [[1]]
"protocol.timeout_s" = 4.0
"""  # 16 tasks of about 0.4 s


@pytest.mark.parametrize("executor", [["--workers", "1"], ["--dask-local", "1"]], ids=["processes", "dask"])
def test_ctrl_c_stops_cleanly_and_the_sweep_resumes(tmp_path, executor):
    spec = tmp_path / "spec.toml"
    spec.write_text(SIGINT_SPEC)
    out = tmp_path / "out"
    process = subprocess.Popen(_cli("sweep", spec, "--out", out, *executor, "--quiet"),
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list((out / "parts").glob("*.parquet")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.02)
    assert process.poll() is None, process.communicate()
    os.killpg(process.pid, signal.SIGINT)  # what Ctrl-C does: the whole process group
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, (stdout, stderr)
    assert "--resume" in stderr and "Traceback" not in stderr, stderr
    finished = len(list((out / "parts").glob("*.parquet")))
    assert 1 <= finished < 16
    assert f"{finished}/16 tasks finished" in stdout
    assert pq.read_table(out / "rows.parquet").num_rows == finished
    done = subprocess.run(_cli("sweep", "--resume", "--out", out, "--workers", "2", "--quiet"),
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert f"16/16 tasks finished ({finished} before this run, {16 - finished} done" in done.stdout
    assert pq.read_table(out / "rows.parquet").num_rows == 16


def test_cli_errors_are_one_line(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[sweep]\nstudy = "monte_carlo"\n[parameters]\n"protocol.half_side_m" = [0]\n')
    done = subprocess.run(_cli("sweep", bad, "--out", tmp_path / "o", "--in-process"), capture_output=True, text=True)
    assert done.returncode == 2 and "parameters.protocol.half_side_m" in done.stderr and "Traceback" not in done.stderr
    done = subprocess.run(_cli("sweep", bad, "--workers", "2", "--dask-local", "2"), capture_output=True, text=True)
    assert done.returncode == 2 and "choose one executor" in done.stderr


# ---------------------------------------------------------------- a real Dask LocalCluster


@pytest.fixture(scope="module")
def dask_cluster():
    """Two single-threaded worker processes on the loopback, no dashboard (offline, no fixed port)."""
    distributed = pytest.importorskip("distributed")
    import logging

    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, silence_logs=logging.ERROR)
    yield cluster
    cluster.close()


def test_dask_rows_failures_and_resume(tmp_path, dask_cluster):
    spec = parse(TINY_MC)
    reference = sweep.run_sweep(spec, tmp_path / "in_process", sweep.InProcessExecutor(), show_progress=False)
    executor = sweep.DaskExecutor(scheduler=dask_cluster.scheduler_address)
    out = sweep.run_sweep(spec, tmp_path / "dask", executor, show_progress=False)
    assert out.done == reference.done == 4
    rows = sweep.read_rows(tmp_path / "dask")
    assert_same_rows(rows, sweep.read_rows(tmp_path / "in_process"))
    workers = {w.split(":")[1] for w in rows.column("worker").to_pylist()}
    assert str(os.getpid()) not in workers

    # a failing task on the cluster: recorded, the others done
    failing = parse(failing_raw())
    result = sweep.run_sweep(failing, tmp_path / "failing", sweep.DaskExecutor(scheduler=dask_cluster.scheduler_address),
                             show_progress=False)
    assert (result.done, result.failed) == (1, 1)
    table = sweep.read_rows(tmp_path / "failing")
    assert table.column("task_status").to_pylist().count("failed") == 1

    # resume on the cluster: an interrupted sweep runs only what had not finished
    seen = []

    def stop_after_one(task, _):
        seen.append(task.task_id)
        raise KeyboardInterrupt

    part = sweep.run_sweep(spec, tmp_path / "resumed", sweep.DaskExecutor(scheduler=dask_cluster.scheduler_address),
                           show_progress=False, on_result=stop_after_one)
    assert part.interrupted and part.done == 1
    ran = []
    rest = sweep.run_sweep(spec, tmp_path / "resumed", sweep.DaskExecutor(scheduler=dask_cluster.scheduler_address),
                           resume=True, show_progress=False, on_result=lambda t, r: ran.append(t.task_id))
    assert rest.skipped == 1 and rest.done == 3 and seen[0] not in ran
    assert_same_rows(sweep.read_rows(tmp_path / "resumed"), sweep.read_rows(tmp_path / "in_process"))


# ---------------------------------------------------------------- freewrist monte-carlo, the preset


def test_monte_carlo_command_is_a_preset_of_the_engine(tmp_path, capsys):
    from freewrist.cli import main

    out = tmp_path / "mc"
    args = ["monte-carlo", "--patients", "1", "--seed", "2", "--estimator", "fixed-nominal", "--out", str(out)]
    assert main([*args, "--in-process"]) == 0
    assert "Monte Carlo" in capsys.readouterr().out
    rows = sweep.read_rows(out)
    assert rows.num_rows == 8 and set(rows.column("estimator").to_pylist()) == {"fixed-nominal"}
    reference = monte_carlo.patient_moves(2 * 100003, "fixed-nominal")
    assert [r["error_3d_mm"] for r in rows.to_pylist()] == [r["error_3d_mm"] for r in reference]
    import json

    document = json.loads((out / "monte_carlo.json").read_text())
    assert [r["error_3d_mm"] for r in document["records"]] == [r["error_3d_mm"] for r in reference]
    summary = document["summary"]["OPEN_LOOP"]["fixed-nominal"]
    assert summary["refused"] == sum(r["outcome"] == "REFUSED" for r in reference)
    assert summary["done"] == sum(r["outcome"] in targeting.DONE for r in reference)
    # run again: the command starts afresh in its folder (no refusal), with local processes this time
    assert main([*args, "--workers", "2"]) == 0
    assert_same_rows(sweep.read_rows(out), rows)
    # --resume keeps the finished tasks: nothing runs again
    assert main([*args, "--in-process", "--resume"]) == 0
    assert sweep.read_rows(out).num_rows == 8


def test_executor_options_are_checked_before_any_work():
    for options, message in [({"workers": 0}, "--workers"), ({"dask_local": 0}, "--dask-local"),
                             ({"scheduler": "nope"}, "--scheduler"), ({"workers": 2, "in_process": True}, "choose one")]:
        with pytest.raises(ValueError, match=message):
            sweep.make_executor(**options)
    assert isinstance(sweep.make_executor(), sweep.LocalProcessExecutor)
    assert sweep.make_executor(workers=3).workers == 3
    assert isinstance(sweep.make_executor(in_process=True), sweep.InProcessExecutor)


def test_sigint_while_the_dask_client_waits_sets_a_flag_and_nothing_is_raised_there():
    """The Dask loop's Ctrl-C: the handler only sets a flag (raised later between results), and the
    previous handler is back afterwards."""
    from freewrist.sweep.executors import _sigint_sets_flag

    before = signal.getsignal(signal.SIGINT)
    with _sigint_sets_flag() as interrupted:
        assert not interrupted
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)  # the handler runs between bytecodes of the main thread
        assert interrupted
    assert signal.getsignal(signal.SIGINT) is before
